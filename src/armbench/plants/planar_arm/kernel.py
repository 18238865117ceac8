"""Compiled dynamics of the n-link planar arm: the single source of truth of its model.

``M(q) qddot + C(q, qdot) qdot + g(q) + fv qdot + fc sgn(qdot) = u + d`` for ``n``
revolute joints about the plane's normal; ``q_i`` is link ``i``'s angle relative to
link ``i - 1``, so its absolute angle is ``theta_i = q_1 + ... + q_i``.  State
``x = [q1, q1dot, q2, q2dot, ...]`` (rad, rad/s), ``u`` and ``d`` in N*m.

Packed parameters ``p`` (``n_params(n) = 3 + 7 n`` float64 values)::

    p[0]            n, the number of links (stored as a float)
    p[1]            gravity (m/s^2, acting along -y of the plane; 0: horizontal arm)
    p[2]            friction_eps (0: sign() Coulomb friction, > 0: tanh(v / eps))
    p[3 + 7 i + k]  link i (0-based), k = 0..6:
                    m (kg), l (m), along, across (m, the centre of mass in the link's
                    frame: x along the link from its joint, y across), I (kg*m^2, about
                    the centre of mass), fv (N*m*s/rad), fc (N*m)

Work buffer ``w`` (``n_work(n) = n*n + 7 n`` values)::

    w[0 : n*n]          M, row-major (overwritten by its Cholesky factor in xdot)
    w[n*n : +n]         right-hand side, then qddot (the bias in bias_kernel)
    w[n*n + n : +2n]    link vectors l_i e_i in the world frame (x's, then y's)
    w[n*n + 3n : +2n]   centres of mass relative to their joints, world frame
    w[n*n + 5n : +2n]   m_i a_ci, the inertial forces of the Newton-Euler pass

The mass matrix comes from the composite-rigid-body algorithm and the bias
``C qdot + g`` from a recursive Newton-Euler pass with ``qddot = 0`` (gravity as an
upward acceleration of the base); ``qddot`` from an in-place Cholesky solve.  The
``xdot`` kernel and its helpers allocate nothing; the ``*_batch`` functions (used by
:class:`~armbench.plants.planar_arm.PlanarArm`) allocate one work buffer per call.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..two_link import _sgn

__all__ = ["bias_batch", "dynamics_batch", "energy_batch", "friction_batch", "mass_matrix_batch",
           "n_params", "n_work", "planar_bias", "planar_energy", "planar_friction",
           "planar_kinematics", "planar_mass_matrix", "planar_xdot"]

#: Values per link in the packed vector, and where the links start.
LINK_STRIDE = 7
HEADER = 3


def n_params(n: int) -> int:
    """Length of the packed parameter vector of an ``n``-link arm."""
    return HEADER + LINK_STRIDE * n


def n_work(n: int) -> int:
    """Length of the work buffer ``w`` of an ``n``-link arm."""
    return n * n + 7 * n


@njit(cache=True, error_model="numpy", inline="always")
def planar_kinematics(x, p, w):
    """Link vectors and centre-of-mass offsets in the world frame from the angles in
    ``x[0::2]``, written into ``w``; returns ``n``."""
    n = int(p[0])
    rl = n * n + n
    rc = rl + 2 * n
    th = 0.0
    for i in range(n):
        th += x[2 * i]
        c = math.cos(th)
        s = math.sin(th)
        k = HEADER + LINK_STRIDE * i
        ln, al, ac = p[k + 1], p[k + 2], p[k + 3]
        w[rl + i] = ln * c
        w[rl + n + i] = ln * s
        w[rc + i] = al * c - ac * s
        w[rc + n + i] = al * s + ac * c
    return n


@njit(cache=True, error_model="numpy", inline="always")
def planar_mass_matrix(p, w, n):
    """``M(q)`` into ``w[0:n*n]`` by the composite-rigid-body algorithm (after
    :func:`planar_kinematics`).

    With the subtree ``j..n-1`` summarised about joint ``j`` by its mass ``mc``, first
    moment ``h`` and rotational inertia ``J``: ``M_jj = J`` and
    ``M_ij = J + (p_j - p_i) . h`` for ``i < j``, ``p_j`` the position of joint ``j``.
    """
    rl = n * n + n
    rc = rl + 2 * n
    mc = 0.0
    hx = 0.0
    hy = 0.0
    jz = 0.0
    for j in range(n - 1, -1, -1):
        if j < n - 1:  # move the summary from joint j+1 to joint j
            dx = w[rl + j]
            dy = w[rl + n + j]
            jz += 2.0 * (dx * hx + dy * hy) + mc * (dx * dx + dy * dy)
            hx += mc * dx
            hy += mc * dy
        k = HEADER + LINK_STRIDE * j
        m = p[k]
        cx = w[rc + j]
        cy = w[rc + n + j]
        jz += p[k + 4] + m * (cx * cx + cy * cy)
        hx += m * cx
        hy += m * cy
        mc += m
        w[j * n + j] = jz
        ddx = 0.0
        ddy = 0.0
        for i in range(j - 1, -1, -1):
            ddx += w[rl + i]
            ddy += w[rl + n + i]
            v = jz + ddx * hx + ddy * hy
            w[i * n + j] = v
            w[j * n + i] = v


@njit(cache=True, error_model="numpy", inline="always")
def planar_bias(x, p, w, n):
    """``C(q, qdot) qdot + g(q)`` into ``w[n*n : n*n + n]`` by a recursive Newton-Euler
    pass with ``qddot = 0`` (after :func:`planar_kinematics`).

    Forward: the joints' and centres' accelerations (centripetal only: with parallel
    axes and no joint acceleration there is no tangential term), starting from the
    base's fictitious upward acceleration ``g``.  Backward: the joint torques
    ``tau_i = rc_i x m_i a_ci + rl_i x F_(i+1) + tau_(i+1)``.
    """
    b = n * n
    rl = b + n
    rc = rl + 2 * n
    f = rc + 2 * n
    om = 0.0
    ax = 0.0
    ay = p[1]
    for i in range(n):
        om += x[2 * i + 1]
        o2 = om * om
        m = p[HEADER + LINK_STRIDE * i]
        w[f + i] = m * (ax - o2 * w[rc + i])
        w[f + n + i] = m * (ay - o2 * w[rc + n + i])
        ax -= o2 * w[rl + i]
        ay -= o2 * w[rl + n + i]
    fx = 0.0
    fy = 0.0
    tau = 0.0
    for i in range(n - 1, -1, -1):
        tau += (w[rc + i] * w[f + n + i] - w[rc + n + i] * w[f + i]
                + w[rl + i] * fy - w[rl + n + i] * fx)
        fx += w[f + i]
        fy += w[f + n + i]
        w[b + i] = tau


@njit(cache=True, error_model="numpy", inline="always")
def planar_friction(v, p, i):
    """Friction torque of joint ``i`` at rate ``v`` (N*m)."""
    k = HEADER + LINK_STRIDE * i
    return p[k + 5] * v + p[k + 6] * _sgn(v, p[2])


@njit(cache=True, error_model="numpy", inline="always")
def _cholesky_solve(w, n):
    """Solve ``M y = r`` in place: ``M`` at ``w[0:n*n]`` becomes its lower Cholesky
    factor, ``r`` at ``w[n*n : n*n + n]`` becomes ``y``."""
    b = n * n
    for j in range(n):
        s = w[j * n + j]
        for k in range(j):
            s -= w[j * n + k] * w[j * n + k]
        d = math.sqrt(s)
        w[j * n + j] = d
        for i in range(j + 1, n):
            s = w[i * n + j]
            for k in range(j):
                s -= w[i * n + k] * w[j * n + k]
            w[i * n + j] = s / d
    for i in range(n):
        s = w[b + i]
        for k in range(i):
            s -= w[i * n + k] * w[b + k]
        w[b + i] = s / w[i * n + i]
    for i in range(n - 1, -1, -1):
        s = w[b + i]
        for k in range(i + 1, n):
            s -= w[k * n + i] * w[b + k]
        w[b + i] = s / w[i * n + i]


@njit(cache=True, error_model="numpy", inline="always")
def planar_xdot(x, u, d, p, w, out):
    """State derivative of one arm into ``out[0:2n]``; ``w`` has ``n_work(n)`` values."""
    n = planar_kinematics(x, p, w)
    planar_mass_matrix(p, w, n)
    planar_bias(x, p, w, n)
    b = n * n
    for i in range(n):
        v = x[2 * i + 1]
        w[b + i] = u[i] + d[i] - w[b + i] - planar_friction(v, p, i)
    _cholesky_solve(w, n)
    for i in range(n):
        out[2 * i] = x[2 * i + 1]
        out[2 * i + 1] = w[b + i]


@njit(cache=True, error_model="numpy", inline="always")
def planar_energy(x, p, w):
    """``(kinetic, potential)`` energy of one arm (J); the potential is zero at the
    base's height."""
    n = planar_kinematics(x, p, w)
    planar_mass_matrix(p, w, n)
    ke = 0.0
    for i in range(n):
        r = 0.0
        for j in range(n):
            r += w[i * n + j] * x[2 * j + 1]
        ke += x[2 * i + 1] * r
    rl = n * n + n
    rc = rl + 2 * n
    y = 0.0
    pe = 0.0
    for i in range(n):
        pe += p[HEADER + LINK_STRIDE * i] * (y + w[rc + n + i])
        y += w[rl + n + i]
    return 0.5 * ke, p[1] * pe


@njit(cache=True, error_model="numpy")
def dynamics_batch(x, u, d, p, out):
    """:func:`planar_xdot` of each row: ``x (B, 2n)``, ``u, d (B, n)``, ``p (B, n_params)``."""
    n = x.shape[1] // 2
    w = np.empty(n * n + 7 * n)
    for r in range(x.shape[0]):
        planar_xdot(x[r], u[r], d[r], p[r], w, out[r])


@njit(cache=True, error_model="numpy")
def mass_matrix_batch(q, p, out):
    """``M(q)`` of each row: ``q (B, n)``, ``p (B, n_params)``, ``out (B, n, n)``."""
    n = q.shape[1]
    w = np.empty(n * n + 7 * n)
    xr = np.zeros(2 * n)
    for r in range(q.shape[0]):
        for i in range(n):
            xr[2 * i] = q[r, i]
        planar_kinematics(xr, p[r], w)
        planar_mass_matrix(p[r], w, n)
        for i in range(n):
            for j in range(n):
                out[r, i, j] = w[i * n + j]


@njit(cache=True, error_model="numpy")
def bias_batch(x, p, out):
    """``C qdot + g`` of each row: ``x (B, 2n)``, ``p (B, n_params)``, ``out (B, n)``."""
    n = x.shape[1] // 2
    w = np.empty(n * n + 7 * n)
    for r in range(x.shape[0]):
        planar_kinematics(x[r], p[r], w)
        planar_bias(x[r], p[r], w, n)
        for i in range(n):
            out[r, i] = w[n * n + i]


@njit(cache=True, error_model="numpy")
def friction_batch(qdot, p, out):
    """Friction torques of each row: ``qdot (B, n)``, ``p (B, n_params)``, ``out (B, n)``."""
    for r in range(qdot.shape[0]):
        for i in range(qdot.shape[1]):
            out[r, i] = planar_friction(qdot[r, i], p[r], i)


@njit(cache=True, error_model="numpy")
def energy_batch(x, p, out):
    """Kinetic and potential energy of each row: ``x (B, 2n)``, ``out (B, 2)``."""
    n = x.shape[1] // 2
    w = np.empty(n * n + 7 * n)
    for r in range(x.shape[0]):
        ke, pe = planar_energy(x[r], p[r], w)
        out[r, 0] = ke
        out[r, 1] = pe
