"""The uncertain two-link planar arm of the paper (eqs. 1, 3, 4; SPEC section 1).

``M(q) qddot + C(q, qdot) qdot + G(qdot) = u + d`` with friction-only ``G`` (the arm
is horizontal).  State ``x = [q1, q1dot, q2, q2dot]`` (rad, rad/s), input and
disturbance in N*m.

The scalar function :func:`accel` is the single source of truth for the model: the
kernel :func:`xdot_kernel`, the batched numpy method :meth:`TwoLinkArm.dynamics` and
the compiled simulation loops all call it.
"""

from __future__ import annotations

import math
from dataclasses import astuple, dataclass, fields

import numpy as np
from numba import njit

from ..config import ScenarioError, setting
from .base import AuxHint, PlantKernel, joint_names

__all__ = ["KERNEL", "N_PARAMS", "TwoLinkArm", "TwoLinkParams", "accel", "cos_sin_near",
           "cos_sin_step", "xdot", "xdot_kernel", "xdot_trig"]

#: Length of the packed parameter vector: p1..p4, fv1, fv2, fc1, fc2, friction_eps.
N_PARAMS = 9


@dataclass(frozen=True)
class TwoLinkParams:
    """Physical parameters of the arm (paper, section 2.1).

    ``p1..p4`` are inertial lumped parameters (kg*m^2), ``fv1, fv2`` viscous friction
    (N*m*s/rad), ``fc1, fc2`` Coulomb friction (N*m).  Defaults are the paper's values.
    """

    p1: float = 0.0398
    p2: float = 0.0026
    p3: float = -0.0015
    p4: float = 0.0081
    fv1: float = 0.534684
    fv2: float = 0.001
    fc1: float = 0.81958
    fc2: float = 0.002

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"plant.{f.name}: must be a finite number, got {v!r}")
        for name in ("fv1", "fv2", "fc1", "fc2"):
            if getattr(self, name) < 0:
                raise ValueError(f"plant.{name}: friction must be >= 0, got {getattr(self, name)}")
        if self.p2 <= 0:
            raise ValueError(f"plant.p2: must be > 0, got {self.p2}")
        # M positive definite for every q2 <=> m22 > 0 and det(M) > 0 for all q2.
        # det = p2 (p1 - p2) ... - (p3 cos - p4 sin)^2, minimum over q2 below.
        if self.p2 * self.p1 - (self.p3**2 + self.p4**2) <= 0:
            raise ValueError(
                "plant: p1*p2 must exceed p3^2 + p4^2 so that M(q) is positive definite "
                f"for every q2 (got p1*p2={self.p1 * self.p2:.3g}, "
                f"p3^2+p4^2={self.p3**2 + self.p4**2:.3g})"
            )

    def packed(self, friction_eps: float = 0.0) -> np.ndarray:
        """Parameters as the float64 vector the kernels read (length :data:`N_PARAMS`)."""
        return np.array([*astuple(self), friction_eps], dtype=np.float64)


@njit(cache=True, error_model="numpy", inline="always")
def _sgn(v: float, eps: float) -> float:
    if eps > 0.0:
        return math.tanh(v / eps)
    if v > 0.0:
        return 1.0
    if v < 0.0:
        return -1.0
    return 0.0


@njit(cache=True, error_model="numpy", _nrt=False)  # no allocation: no reference counting
def xdot_kernel(x, u0, u1, d0, d1, p, out):
    """State derivative of one arm, written into ``out[0:4]`` (eq. 1 solved for qddot).

    ``p`` is the packed parameter vector (:meth:`TwoLinkParams.packed`).
    """
    xdot_trig(x, math.cos(x[2]), math.sin(x[2]), u0, u1, d0, d1, p, out)


@njit(cache=True, error_model="numpy", inline="always")
def cos_sin_step(c, s, dq):
    """``cos(q + dq), sin(q + dq)`` from ``c = cos(q)``, ``s = sin(q)`` for ``|dq| < 0.01``.

    The angle-addition formulas with the Taylor series of the increment (truncation
    below 1e-20, so the result is within a few units in the last place of
    ``math.cos``/``math.sin``).  Horner form, the coefficients as products: no division.
    """
    d2 = dq * dq
    sd = dq * (1.0 - d2 * (1.0 / 6.0 - d2 * (1.0 / 120.0 - d2 * (1.0 / 5040.0))))
    cd = 1.0 - d2 * (0.5 - d2 * (1.0 / 24.0 - d2 * (1.0 / 720.0)))
    return c * cd - s * sd, s * cd + c * sd


@njit(cache=True, error_model="numpy", inline="always")
def cos_sin_near(c, s, q, qn):
    """``cos(qn), sin(qn)`` from ``c = cos(q)``, ``s = sin(q)`` for ``qn`` near ``q``.

    For ``|qn - q| < 0.01`` by :func:`cos_sin_step`; otherwise by
    ``math.cos``/``math.sin``.  The RK4 stages of one step differ from its start by
    such increments, so the compiled loop needs one ``sin``/``cos`` pair per step
    instead of four.
    """
    dq = qn - q
    if abs(dq) < 0.01:
        cn, sn = cos_sin_step(c, s, dq)
    else:
        cn = math.cos(qn)
        sn = math.sin(qn)
    return cn, sn


@njit(cache=True, error_model="numpy", inline="always")
def accel(w1, w2, c, s, u0, u1, d0, d1, p1, p2, p3, p4, fv1, fv2, fc1, fc2, eps):
    """Joint accelerations ``(q1ddot, q2ddot)`` given ``c = cos(q2)``, ``s = sin(q2)``
    and the joint rates: the model itself, on scalars (eq. 1 solved for qddot)."""
    m12 = p2 + p3 * c - p4 * s
    m11 = p1 + p2 + 2.0 * (p3 * c - p4 * s)
    m22 = p2
    b = p3 * s + p4 * c
    # C qdot, with C = [[-2 b w2, -b w2], [b w1, 0]]
    cq1 = -2.0 * b * w2 * w1 - b * w2 * w2
    cq2 = b * w1 * w1
    g1 = fv1 * w1 + fc1 * _sgn(w1, eps)
    g2 = fv2 * w2 + fc2 * _sgn(w2, eps)
    r1 = u0 + d0 - cq1 - g1
    r2 = u1 + d1 - cq2 - g2
    # 1 / det depends on q2 alone: computed alongside the control law, off the critical path
    inv_det = 1.0 / (m11 * m22 - m12 * m12)
    return (m22 * r1 - m12 * r2) * inv_det, (m11 * r2 - m12 * r1) * inv_det


@njit(cache=True, error_model="numpy", inline="always")
def xdot_trig(x, c, s, u0, u1, d0, d1, p, out):
    """:func:`xdot_kernel` given ``c = cos(x[2])`` and ``s = sin(x[2])`` (by :func:`accel`)."""
    a1, a2 = accel(x[1], x[3], c, s, u0, u1, d0, d1, p[0], p[1], p[2], p[3], p[4], p[5],
                   p[6], p[7], p[8])
    out[0] = x[1]
    out[1] = a1
    out[2] = x[3]
    out[3] = a2


@njit(cache=True, error_model="numpy", inline="always")
def xdot(x, u, d, p, w, out):
    """The plant protocol's kernel (:class:`armbench.plants.base.PlantKernel`): ``u`` and
    ``d`` as arrays, no work buffer (by :func:`xdot_trig`)."""
    xdot_trig(x, math.cos(x[2]), math.sin(x[2]), u[0], u[1], d[0], d[1], p, out)


@njit(cache=True, error_model="numpy", inline="always")
def aux_start(x):
    """The step's shared values: ``cos(q2), sin(q2)``."""
    return math.cos(x[2]), math.sin(x[2])


@njit(cache=True, error_model="numpy", inline="always")
def aux_near(aux, x, xs):
    """``cos, sin`` of a stage's ``q2`` from the step's (by :func:`cos_sin_near`)."""
    return cos_sin_near(aux[0], aux[1], x[2], xs[2])


@njit(cache=True, error_model="numpy", inline="always")
def xdot_aux(x, aux, u, d, p, w, out):
    """:func:`xdot` given the step's shared values."""
    xdot_trig(x, aux[0], aux[1], u[0], u[1], d[0], d[1], p, out)


@dataclass(frozen=True, eq=False)
class LaneForm:
    """The arm on scalars, for the lane loop (:mod:`armbench.engine.lanes`): its
    :func:`accel` and the sin/cos updates; it applies where friction is ``sign()``."""

    accel: object
    near: object
    step: object

    @staticmethod
    def applies(packed: np.ndarray) -> bool:
        return bool(np.all(packed[:, 8] == 0.0))


KERNEL = PlantKernel(xdot, n_q=2, n_u=2, n_params=N_PARAMS, n_work=0,
                     aux=AuxHint(aux_start, aux_near, xdot_aux),
                     lane=LaneForm(accel, cos_sin_near, cos_sin_step))


@njit(cache=True, error_model="numpy")
def _dynamics_batch(x, u, d, p, out):
    tmp = np.empty(4)
    for i in range(x.shape[0]):
        xdot_kernel(x[i], u[i, 0], u[i, 1], d[i, 0], d[i, 1], p[i], tmp)
        for j in range(4):
            out[i, j] = tmp[j]


_P = TwoLinkParams()


@dataclass(frozen=True)
class TwoLinkSettings:
    """A scenario's ``[plant]`` for ``type = "two_link"``: :class:`TwoLinkParams` and
    ``friction_eps`` (defaults: the paper's arm, ``sign()`` friction)."""

    p1: float = setting(_P.p1, doc="kg*m^2")
    p2: float = setting(_P.p2, doc="kg*m^2")
    p3: float = setting(_P.p3, doc="kg*m^2")
    p4: float = setting(_P.p4, doc="kg*m^2")
    fv1: float = setting(_P.fv1, doc="N*m*s/rad")
    fv2: float = setting(_P.fv2, doc="N*m*s/rad")
    fc1: float = setting(_P.fc1, doc="N*m")
    fc2: float = setting(_P.fc2, doc="N*m")
    friction_eps: float = setting(0.0, lo=0.0, doc="rad/s; 0 = sign() friction")

    def check(self, key: str, ctx) -> None:
        try:
            _ = self.params
        except ValueError as exc:
            raise ScenarioError(str(exc)) from None

    @property
    def params(self) -> TwoLinkParams:
        return TwoLinkParams(*(getattr(self, f.name) for f in fields(TwoLinkParams)))

    #: Quantities an ``[uncertainty]`` table may perturb, drawn in this order, and the
    #: groups that perturb several at once (one factor).
    UNCERTAIN = ("p1", "p2", "p3", "p4", "fv1", "fv2", "fc1", "fc2")
    GROUPS = {"fv": ("fv1", "fv2"), "fc": ("fc1", "fc2")}
    NONNEGATIVE = ("fv1", "fv2", "fc1", "fc2")

    def uncertain_size(self, name: str) -> int:
        return 1

    def perturbed(self, factors: dict[str, float]) -> TwoLinkSettings:
        """The settings with each named quantity multiplied by its factor; ``ValueError``
        where that is no physical arm."""
        kw = {f.name: getattr(self, f.name) * factors.get(f.name, 1.0) for f in fields(self)}
        out = TwoLinkSettings(**kw)
        _ = out.params           # raises ValueError for no physical arm
        return out


class TwoLinkArm:
    """The paper's arm; every method broadcasts over leading batch axes.

    Parameters
    ----------
    params:
        Physical parameters (defaults: the paper's).
    friction_eps:
        ``0`` (default) keeps the paper's ``sign()`` Coulomb friction; ``eps > 0``
        replaces it by ``tanh(v / eps)`` (rad/s).
    """

    n_states = 4
    n_inputs = 2
    n_q = 2
    n_u = 2
    state_names = joint_names(2)
    input_names = ("u1", "u2")
    kernel = KERNEL
    type_name = "two_link"
    mass_matrix_of_q = False         # mass_matrix takes q2 alone (the paper's eq. 3)

    def __init__(self, params: TwoLinkParams | None = None, friction_eps: float = 0.0) -> None:
        if not (friction_eps >= 0.0 and math.isfinite(friction_eps)):
            raise ValueError(f"plant.friction_eps: must be >= 0, got {friction_eps}")
        self.params = params if params is not None else TwoLinkParams()
        self.friction_eps = float(friction_eps)

    def __repr__(self) -> str:
        return f"TwoLinkArm({self.params!r}, friction_eps={self.friction_eps})"

    Settings = TwoLinkSettings

    @classmethod
    def from_settings(cls, s: TwoLinkSettings) -> TwoLinkArm:
        return cls(s.params, s.friction_eps)

    @property
    def packed(self) -> np.ndarray:
        """Packed parameter vector for the compiled kernels."""
        return self.params.packed(self.friction_eps)

    def mass_matrix(self, q2) -> np.ndarray:
        """Inertia matrix ``M(q2)``, shape ``(..., 2, 2)`` (kg*m^2, eq. 3)."""
        q2 = np.asarray(q2, dtype=float)
        p = self.params
        m12 = p.p2 + p.p3 * np.cos(q2) - p.p4 * np.sin(q2)
        m11 = p.p1 + p.p2 + 2 * (p.p3 * np.cos(q2) - p.p4 * np.sin(q2))
        m22 = np.full_like(q2, p.p2)
        return np.stack([np.stack([m11, m12], -1), np.stack([m12, m22], -1)], -2)

    def coriolis_matrix(self, x) -> np.ndarray:
        """Centrifugal and Coriolis matrix ``C(q, qdot)``, shape ``(..., 2, 2)`` (eq. 4)."""
        x = np.asarray(x, dtype=float)
        p = self.params
        b = p.p3 * np.sin(x[..., 2]) + p.p4 * np.cos(x[..., 2])
        w1, w2 = x[..., 1], x[..., 3]
        row1 = np.stack([-2 * b * w2, -b * w2], -1)
        row2 = np.stack([b * w1, np.zeros_like(w1)], -1)
        return np.stack([row1, row2], -2)

    def friction(self, qdot) -> np.ndarray:
        """Friction torque ``G(qdot)``, shape ``(..., 2)`` (N*m, eq. 4)."""
        qdot = np.asarray(qdot, dtype=float)
        p = self.params
        if self.friction_eps > 0:
            sg = np.tanh(qdot / self.friction_eps)
        else:
            sg = np.sign(qdot)
        return np.stack([p.fv1 * qdot[..., 0] + p.fc1 * sg[..., 0],
                         p.fv2 * qdot[..., 1] + p.fc2 * sg[..., 1]], -1)

    def kinetic_energy(self, x) -> np.ndarray:
        """``0.5 qdot' M(q2) qdot`` (J), shape ``(...)``."""
        x = np.asarray(x, dtype=float)
        qd = x[..., [1, 3]]
        return 0.5 * np.einsum("...i,...ij,...j->...", qd, self.mass_matrix(x[..., 2]), qd)

    def dynamics(self, x, u=None, d=None) -> np.ndarray:
        """State derivative ``xdot``, shape ``(..., 4)``; ``u`` and ``d`` default to zero."""
        x = np.asarray(x, dtype=float)
        shape = x.shape[:-1]
        if x.shape[-1] != 4:
            raise ValueError(f"x: last axis must have length 4, got shape {x.shape}")
        u = np.zeros(shape + (2,)) if u is None else np.asarray(u, dtype=float)
        d = np.zeros(shape + (2,)) if d is None else np.asarray(d, dtype=float)
        shape = np.broadcast_shapes(shape, u.shape[:-1], d.shape[:-1])
        xb = np.ascontiguousarray(np.broadcast_to(x, shape + (4,)).reshape(-1, 4))
        ub = np.ascontiguousarray(np.broadcast_to(u, shape + (2,)).reshape(-1, 2))
        db = np.ascontiguousarray(np.broadcast_to(d, shape + (2,)).reshape(-1, 2))
        pb = np.ascontiguousarray(np.broadcast_to(self.packed, (xb.shape[0], N_PARAMS)))
        out = np.empty_like(xb)
        _dynamics_batch(xb, ub, db, pb, out)
        return out.reshape(shape + (4,))
