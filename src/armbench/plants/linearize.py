"""Linear models of the arm (eqs. 5, 6; SPEC section 2) and their discretisation.

* :func:`paper_model` - A, B, E exactly as printed in eq. (6).  Its large entries of A
  are what a finite-difference linearisation with perturbation 1e-5 gives across the
  Coulomb ``sign()`` terms; ``E = diag(1/m11, 1/m22)`` at ``q2 = pi/2``; B equals
  ``M^-1`` at no ``q2``.  Kept because it is the paper's.
* :func:`jacobian` - the exact Jacobian of the plant at any state and input; the
  Coulomb terms contribute no slope (they are not differentiable at zero velocity).
* :func:`discretize` - zero-order hold by the matrix exponential.

The Jacobian and the matrix exponential are numba kernels, so the relinearising MPC
uses the same code inside the compiled loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from .two_link import TwoLinkArm, _sgn

__all__ = ["LinearModel", "discretize", "jacobian", "paper_model"]


@dataclass(frozen=True, eq=False)
class LinearModel:
    """``xdot = A x + B u + E d`` (continuous) or ``x+ = A x + B u + E d`` (``dt > 0``)."""

    A: np.ndarray
    B: np.ndarray
    E: np.ndarray
    dt: float = 0.0
    name: str = ""

    @property
    def C(self) -> np.ndarray:
        return np.eye(4)


def paper_model() -> LinearModel:
    """Eq. (6) as printed."""
    A = np.array([[0, 1, 0, 0],
                  [0, -2.70e6, -4.07e-8, 1.92e4],
                  [0, 0, 0, 1],
                  [0, 7.90e6, 2.60e-7, -1.33e5]], dtype=float)
    B = np.array([[0, 0], [33.064, -96.453], [0, 0], [-96.453, 6.6598]], dtype=float)
    E = np.array([[0, 0], [38.1679, 0], [0, 0], [0, 384.615]], dtype=float)
    return LinearModel(A, B, E, 0.0, "paper")


@njit(cache=True, error_model="numpy")
def jacobian_kernel(x, u0, u1, d0, d1, p, A, B):
    """``A = df/dx`` and ``B = df/du`` (= ``df/dd``) of the plant at ``(x, u, d)``.

    Coulomb friction is not differentiable at zero velocity: its value enters, its
    slope is taken as zero (or that of the smoothed ``tanh`` when ``eps > 0``).
    """
    q2, w1, w2 = x[2], x[1], x[3]
    c = math.cos(q2)
    s = math.sin(q2)
    p1, p2, p3, p4 = p[0], p[1], p[2], p[3]
    fv1, fv2 = p[4], p[5]
    a = p3 * c - p4 * s            # d b / d q2
    bb = p3 * s + p4 * c
    m11 = p1 + p2 + 2.0 * a
    m12 = p2 + a
    m22 = p2
    det = m11 * m22 - m12 * m12
    i11 = m22 / det
    i12 = -m12 / det
    i22 = m11 / det
    # Coulomb friction: its value enters the residual; its slope is zero (sign) or
    # that of the smoothed tanh(v / eps)
    eps = p[8]
    g1 = p[6] * _sgn(w1, eps)
    g2 = p[7] * _sgn(w2, eps)
    s1 = 0.0
    s2 = 0.0
    if eps > 0.0:
        s1 = p[6] * (1.0 - math.tanh(w1 / eps) ** 2) / eps
        s2 = p[7] * (1.0 - math.tanh(w2 / eps) ** 2) / eps
    # residual r = u + d - C qdot - Fv qdot - Fc sign(qdot)
    r1 = u0 + d0 + 2.0 * bb * w1 * w2 + bb * w2 * w2 - fv1 * w1 - g1
    r2 = u1 + d1 - bb * w1 * w1 - fv2 * w2 - g2
    # dr/dx (columns q1, w1, q2, w2)
    dr1 = (0.0, 2.0 * bb * w2 - fv1 - s1, 2.0 * a * w1 * w2 + a * w2 * w2,
           2.0 * bb * w1 + 2.0 * bb * w2)
    dr2 = (0.0, -2.0 * bb * w1, -a * w1 * w1, -fv2 - s2)
    # d(M^-1)/dq2 = -M^-1 M' M^-1, with M' = [[-2 bb, -bb], [-bb, 0]]
    dm11, dm12 = -2.0 * bb, -bb
    t11 = dm11 * i11 + dm12 * i12
    t12 = dm11 * i12 + dm12 * i22
    t21 = dm12 * i11
    t22 = dm12 * i12
    di11 = -(i11 * t11 + i12 * t21)
    di12 = -(i11 * t12 + i12 * t22)
    di22 = -(i12 * t12 + i22 * t22)
    for i in range(4):
        for j in range(4):
            A[i, j] = 0.0
    A[0, 1] = 1.0
    A[2, 3] = 1.0
    for j in range(4):
        A[1, j] = i11 * dr1[j] + i12 * dr2[j]
        A[3, j] = i12 * dr1[j] + i22 * dr2[j]
    A[1, 2] += di11 * r1 + di12 * r2
    A[3, 2] += di12 * r1 + di22 * r2
    B[0, 0] = 0.0
    B[0, 1] = 0.0
    B[2, 0] = 0.0
    B[2, 1] = 0.0
    B[1, 0] = i11
    B[1, 1] = i12
    B[3, 0] = i12
    B[3, 1] = i22


def jacobian(arm: TwoLinkArm | None = None, x=(0.0, 0.0, math.pi / 2, 0.0), u=(0.0, 0.0),
             d=(0.0, 0.0)) -> LinearModel:
    """Exact linearisation at ``(x, u, d)`` (default operating point ``q2* = pi/2`` at rest)."""
    arm = arm if arm is not None else TwoLinkArm()
    A = np.zeros((4, 4))
    B = np.zeros((4, 2))
    jacobian_kernel(np.asarray(x, dtype=float), float(u[0]), float(u[1]), float(d[0]),
                    float(d[1]), arm.packed, A, B)
    return LinearModel(A, B, B.copy(), 0.0, "jacobian")


@njit(cache=True, error_model="numpy")
def expm_kernel(a):
    """Matrix exponential by scaling and squaring with a degree-18 Taylor series."""
    n = a.shape[0]
    norm = 0.0
    for i in range(n):
        rs = 0.0
        for j in range(n):
            rs += abs(a[i, j])
        norm = max(norm, rs)
    sq = 0
    if norm > 0.25:
        sq = int(math.ceil(math.log2(norm / 0.25)))
    x = a / (2.0 ** sq)
    out = np.eye(n)
    term = np.eye(n)
    for k in range(1, 19):
        term = term @ x / k
        out = out + term
    for _ in range(sq):
        out = out @ out
    return out


@njit(cache=True, error_model="numpy")
def zoh_kernel(A, B, dt):
    """``(Ad, Bd)`` of the zero-order-hold discretisation of ``(A, B)`` at ``dt``."""
    n, m = B.shape
    aug = np.zeros((n + m, n + m))
    for i in range(n):      # element by element (no slice assignment: mpc_law._put)
        for j in range(n):
            aug[i, j] = A[i, j] * dt
        for j in range(m):
            aug[i, n + j] = B[i, j] * dt
    ex = expm_kernel(aug)
    return ex[:n, :n].copy(), ex[:n, n:].copy()


def discretize(model: LinearModel, dt: float) -> LinearModel:
    """ZOH discretisation at ``dt`` (s) of a continuous model (inputs u and d both held)."""
    if not dt > 0:
        raise ValueError(f"dt: must be > 0 s, got {dt}")
    if model.dt:
        raise ValueError("discretize: the model is already discrete")
    BE = np.hstack([model.B, model.E])
    Ad, BEd = zoh_kernel(np.ascontiguousarray(model.A), np.ascontiguousarray(BE), dt)
    return LinearModel(Ad, BEd[:, :2].copy(), BEd[:, 2:].copy(), dt, model.name)
