"""LQR on the nominal plant linearised at rest, optionally gain-scheduled on one joint angle.

Design (in Python, once): the nominal plant's *design model* is the nominal plant with
its Coulomb friction removed (``fc = 0``; viscous friction, inertia, Coriolis and
gravity kept; :func:`armbench.controllers.model_law.without_friction`).  Coulomb
friction's value at rest is zero (``sign(0) = tanh(0) = 0``) but its slope there is
infinite (``sign``) or ``fc / eps`` (``tanh(v / eps)``), far too steep to design on, so
it is left out: the Jacobian below is exactly that of the plant with the Coulomb term's
derivative excluded.  At the operating point ``x* = (q*, 0)``:

* ``u*`` holds it: ``qddot`` is affine in ``u``, so ``u* = h(q*, 0)`` (gravity, zero
  for a horizontal arm) from ``n + 1`` evaluations of ``dynamics``
  (:func:`~armbench.controllers.model_law.nominal_terms`);
* ``A = df/dx`` by central differences of ``plant.dynamics`` (step 1e-6; checked
  against a step of 1e-4, which exposes a dynamics not smooth at ``x*``);
  ``B = df/du = [0; M^-1]`` exactly (the affine columns);
* ``K = R^-1 B' P`` with ``P`` from :func:`scipy.linalg.solve_continuous_are` for
  diagonal ``Q`` (one weight per state, ``[q1, q1dot, q2, ...]``) and ``R`` (one per
  input); ``A - B K`` is checked Hurwitz.

Law (compiled, stateless): ``u = u_ff + K (x_d - x)`` with ``u_ff`` the nominal plant's
inverse dynamics at the reference, ``M^(q_d) qddot_d + h^(q_d, qdot_d)`` (friction
included; :mod:`~armbench.controllers.model_law`) where ``feedforward = true``
(default), else the operating-point torque ``u*``.

Scheduling: ``schedule = "fixed"`` designs one ``K`` at ``q_op``; ``"q2"`` designs one
at each of ``n_grid`` angles of joint ``schedule_joint`` (default 2) over
``[-pi, pi]`` (the other joints at their ``q_op``) and interpolates ``K`` (and ``u*``)
linearly at the measured angle of that joint, wrapped to ``[-pi, pi]``.  For the
two-link arm, whose model depends on ``q2`` alone, this schedule covers every state at
rest exactly; for other plants (the n-link arm, whose inertia depends on every relative
angle but the first and whose gravity on every absolute angle) it is an approximation.

The design is continuous; with ``sample_time > 0`` the same gains are sampled with a
zero-order hold (no discrete redesign).  The law does not know the disturbance.  Any
fully actuated plant of the protocol.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from ..config import ScenarioError, setting
from .base import CompiledController, CompiledLaw
from .model_law import (
    build_law,
    check_sample_time,
    model_solve,
    nominal_terms,
    parse_settings,
    per_joint,
    require_fully_actuated,
    without_friction,
)

__all__ = ["LQR", "LQRSettings", "Design", "layout", "law_for", "lqr_law"]

NX = NU = 0  # sizes, bound per generated copy
SCHEDULES = ("fixed", "q2")
HEAD = 4          # feedforward, scheduled, schedule joint (0-based), grid size


def lqr_law(t, x, xd, ad, d, z, p, ref, dist, u, zout, sig):
    """``u = u_ff + K (x_d - x)``; ``p`` by :func:`layout`: ``[feedforward, scheduled,
    joint, G]``, ``G`` gain matrices ``(NU, NX)`` row-major, ``G`` torques ``u*`` and the
    nominal packed parameters.  A template, compiled per plant by :func:`law_for`."""
    g = int(p[3])
    ko = HEAD
    uo = ko + g * NU * NX
    po = uo + g * NU
    i0 = 0
    i1 = 0
    f = 0.0
    if g > 1:
        a = x[2 * int(p[2])]
        a = a - 2.0 * math.pi * math.floor((a + math.pi) / (2.0 * math.pi))
        s = (a + math.pi) / (2.0 * math.pi) * (g - 1)
        i0 = int(math.floor(s))
        if i0 > g - 2:
            i0 = g - 2
        if i0 < 0:
            i0 = 0
        f = s - i0
        i1 = i0 + 1
    if p[0] != 0.0:
        model_solve(xd, p[po:], ad, u)
    else:
        for j in range(NU):
            u[j] = (1.0 - f) * p[uo + i0 * NU + j] + f * p[uo + i1 * NU + j]
    for j in range(NU):
        acc = 0.0
        for i in range(NX):
            kij = (1.0 - f) * p[ko + (i0 * NU + j) * NX + i] + f * p[ko + (i1 * NU + j) * NX + i]
            acc += kij * (xd[i] - x[i])
        u[j] += acc


def law_for(kernel):
    """:func:`lqr_law` compiled for a plant kernel."""
    return build_law("lqr", (lqr_law,), "lqr_law", kernel, {"HEAD": HEAD})


def layout(n_grid: int, n_x: int, n_u: int, n_params: int) -> tuple[tuple[str, int], ...]:
    """The parameter layout of :func:`lqr_law` for ``n_grid`` designs (1: fixed)."""
    return (("head", HEAD), ("k", n_grid * n_u * n_x), ("u_op", n_grid * n_u),
            ("nominal", n_params))


def _parse_q(key: str, v, ctx) -> tuple[float, ...]:
    """``q``: a ``[position, rate]`` pair for every joint, ``n`` such pairs, or ``2 n``
    numbers in the state's order."""
    from ..config import number

    n = ctx.n_q
    if isinstance(v, (list, tuple)) and v and all(isinstance(a, (list, tuple)) for a in v):
        if len(v) != n or any(len(a) != 2 for a in v):
            raise ScenarioError(f"{key}: must be {n} [position, rate] pairs, got {list(v)!r}")
        v = [a for pair in v for a in pair]
    if not isinstance(v, (list, tuple)) or len(v) not in (2, 2 * n):
        raise ScenarioError(f"{key}: must be a [position, rate] pair for every joint or "
                            f"{2 * n} weights (q1, q1dot, ...), got {v!r}")
    vals = tuple(number(f"{key}[{i}]", a, lo=0.0) for i, a in enumerate(v))
    return vals * n if len(vals) == 2 else vals


@dataclass(frozen=True)
class LQRSettings:
    """A scenario's ``[[controllers]]`` table for ``type = "lqr"`` (see the module
    docstring): weights ``q`` (per state) and ``r`` (per input), the operating point
    ``q_op``, the schedule, ``feedforward`` and ``sample_time``."""

    q: tuple[float, ...] = setting((1000.0, 0.0), doc="1/rad^2, 1/(rad/s)^2: a [position, rate] "
                                                     "pair for every joint, or 2n weights")
    r: float | tuple[float, ...] = setting(1.0, per_joint=True, lo=0.0, lo_open=True,
                                           doc="1/(N*m)^2 per input")
    q_op: float | tuple[float, ...] = setting(0.0, per_joint=True, doc="rad")
    schedule: str = setting("fixed", choices=SCHEDULES)
    schedule_joint: int = setting(2, integer_range=(1, 1000), doc="1-based joint")
    n_grid: int = setting(37, integer_range=(3, 3601), doc="angles over [-pi, pi]")
    feedforward: bool = setting(True, doc="true: nominal inverse dynamics at the reference")
    sample_time: float = setting(0.0, lo=0.0, doc="s; 0 = continuous")

    @classmethod
    def from_dict(cls, key: str, d: dict, ctx) -> LQRSettings:
        return parse_settings(cls, key, d, ctx, {"q": _parse_q})

    def check(self, key: str, ctx) -> None:
        if self.schedule_joint > ctx.n_q:
            raise ScenarioError(f"{key}.schedule_joint: must be a joint of the plant (1 to "
                                f"{ctx.n_q}), got {self.schedule_joint}")


_D = LQRSettings()


@dataclass(frozen=True, eq=False)
class Design:
    """One LQR design: at ``x_op`` held by ``u_op``, the linear model ``(A, B)``, the
    gain ``K`` and the Riccati solution ``P``."""

    x_op: np.ndarray
    u_op: np.ndarray
    A: np.ndarray
    B: np.ndarray
    K: np.ndarray
    P: np.ndarray


def _jacobian_x(model, x, u, step: float) -> np.ndarray:
    nx = x.size
    dx = step * np.eye(nx)
    f = np.asarray(model.dynamics(np.vstack([x + dx, x - dx]), u[None, :]))
    return ((f[:nx] - f[nx:]) / (2.0 * step)).T


class LQR(CompiledController):
    """LQR tracking on a nominal plant; see the module docstring.

    Parameters
    ----------
    plant:
        The nominal plant (default: the paper's two-link arm).
    q, r:
        Diagonal weights: ``q`` ``2 n`` values in the state's order or a ``[position,
        rate]`` pair for every joint; ``r`` one per input or one for all.
    q_op:
        The operating point's joint angles (rad), one per joint or one for all.
    schedule, schedule_joint, n_grid:
        ``"fixed"`` or ``"q2"`` (scheduled on joint ``schedule_joint``, 1-based, over
        ``n_grid`` angles).
    feedforward:
        ``u_ff`` the nominal inverse dynamics at the reference (default), else ``u*``.
    sample_time:
        ``0`` (default) continuous, else the sample time in s.
    """

    Settings = LQRSettings
    signal_names = ()

    def __init__(self, plant=None, q=_D.q, r=_D.r, q_op=_D.q_op, schedule: str = _D.schedule,
                 schedule_joint: int = _D.schedule_joint, n_grid: int = _D.n_grid,
                 feedforward: bool = _D.feedforward, sample_time: float = _D.sample_time,
                 name: str = "lqr") -> None:
        if plant is None:
            from ..plants.two_link import TwoLinkArm

            plant = TwoLinkArm()
        require_fully_actuated(plant, "lqr")
        n = plant.n_q
        qw = np.asarray(q, dtype=float).reshape(-1)
        if qw.size == 2:
            qw = np.tile(qw, n)
        if qw.shape != (2 * n,) or not np.all(np.isfinite(qw)) or np.any(qw < 0):
            raise ValueError(f"lqr.q: must be {2 * n} weights >= 0 (or a [position, rate] pair), "
                             f"got {np.asarray(q).tolist()}")
        self.q = qw
        self.r = per_joint("lqr.r", r, plant.n_u)
        qo = np.asarray(q_op, dtype=float).reshape(-1)
        qo = np.full(n, qo[0]) if qo.size == 1 else qo
        if qo.shape != (n,) or not np.all(np.isfinite(qo)):
            raise ValueError(f"lqr.q_op: must be one angle per joint ({n}), got {np.asarray(q_op).tolist()}")
        self.q_op = qo
        if schedule not in SCHEDULES:
            raise ValueError(f"lqr.schedule: must be one of {', '.join(SCHEDULES)}, got {schedule!r}")
        if not (isinstance(schedule_joint, int) and 1 <= schedule_joint <= n):
            raise ValueError(f"lqr.schedule_joint: must be a joint of the plant (1 to {n}), "
                             f"got {schedule_joint!r}")
        if not (isinstance(n_grid, int) and n_grid >= 3):
            raise ValueError(f"lqr.n_grid: must be an integer >= 3, got {n_grid!r}")
        if not isinstance(feedforward, bool):
            raise ValueError(f"lqr.feedforward: must be true or false, got {feedforward!r}")
        self.schedule, self.schedule_joint, self.n_grid = schedule, schedule_joint, n_grid
        self.feedforward = feedforward
        self.sample_time = check_sample_time("lqr", sample_time)
        self.plant = plant
        self.model = without_friction(plant, coulomb=True, viscous=False)
        if self.model is None:          # a user's plant: designed on as given, if smooth
            self.model = plant
        self.name = name
        self.n_q, self.n_inputs = n, plant.n_u
        self.n_states = 0
        self.discrete = False
        self.fixed = self.design(self.q_op)
        if schedule == "fixed":
            self.angles = np.zeros(0)
            designs = [self.fixed]
        else:
            self.angles = np.linspace(-math.pi, math.pi, n_grid)
            designs = []
            for a in self.angles:
                qa = self.q_op.copy()
                qa[schedule_joint - 1] = a
                designs.append(self.design(qa))
        self.designs = designs
        self.k_table = np.stack([dz.K for dz in designs])
        self.u_table = np.stack([dz.u_op for dz in designs])
        g = len(designs)
        head = np.array([1.0 if feedforward else 0.0, 1.0 if g > 1 else 0.0,
                         schedule_joint - 1.0, float(g)])
        nominal = np.asarray(plant.packed, dtype=float)
        params = np.concatenate([head, self.k_table.ravel(), self.u_table.ravel(), nominal])
        self._law = CompiledLaw(law_for(plant.kernel), params,
                                layout=layout(g, 2 * n, plant.n_u, nominal.size), n_q=n)

    @classmethod
    def from_settings(cls, name: str, s: LQRSettings, plant=None) -> LQR:
        return cls(plant, q=s.q, r=s.r, q_op=s.q_op, schedule=s.schedule,
                   schedule_joint=s.schedule_joint, n_grid=s.n_grid, feedforward=s.feedforward,
                   sample_time=s.sample_time, name=name)

    # ------------------------------------------------------------------ design
    def linearise(self, q_op) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(x*, u*, A, B)`` of the design model at rest at the angles ``q_op``."""
        n = self.n_q
        x = np.zeros(2 * n)
        x[0::2] = np.asarray(q_op, dtype=float)
        m, h = nominal_terms(self.model, x)
        u = h
        held = np.asarray(self.model.dynamics(x, u))
        if not np.all(np.abs(held) <= 1e-8 * (1.0 + np.max(np.abs(np.linalg.solve(m, h))))):
            raise ValueError(f"lqr: the torque {u.tolist()} does not hold the plant at rest at "
                             f"q_op = {x[0::2].tolist()}")
        A = _jacobian_x(self.model, x, u, 1e-6)
        coarse = _jacobian_x(self.model, x, u, 1e-4)
        if np.max(np.abs(A - coarse)) > 1e-4 * (1.0 + np.max(np.abs(A))):
            raise ValueError("lqr: the design model's dynamics are not smooth at rest at q_op = "
                             f"{x[0::2].tolist()} (Coulomb friction?); give the plant a "
                             "without_friction(coulomb=..., viscous=...) method")
        B = np.zeros((2 * n, self.n_inputs))
        B[1::2] = np.linalg.inv(m)
        return x, u, A, B

    def design(self, q_op) -> Design:
        """The LQR design at rest at the angles ``q_op`` (``ValueError`` where the Riccati
        equation has no stabilising solution)."""
        x, u, A, B = self.linearise(q_op)
        Q, R = np.diag(self.q), np.diag(self.r)
        where = f"at q_op = {[float(round(v, 6)) for v in x[0::2]]}"
        hint = "every joint's position weight in q must be > 0 (an unweighted mode is not stabilised)"
        try:
            P = scipy.linalg.solve_continuous_are(A, B, Q, R)
        except (np.linalg.LinAlgError, ValueError) as exc:
            raise ValueError(f"lqr: no stabilising LQR solution {where} ({exc}); {hint}") from None
        K = np.linalg.solve(R, B.T @ P)
        eig = np.linalg.eigvals(A - B @ K)
        if not np.max(eig.real) < -1e-9 * (1.0 + np.max(np.abs(eig))):
            raise ValueError(f"lqr: no stabilising LQR solution {where} (the closed loop has an "
                             f"eigenvalue {complex(eig[np.argmax(eig.real)]):.3g}); {hint}")
        return Design(x, u, A, B, K, P)

    def gain(self, angle: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """``(K, u*)`` the law uses where the scheduling joint is at ``angle`` (rad; as
        the compiled law interpolates them); the fixed design for ``schedule = "fixed"``."""
        if self.schedule == "fixed":
            return self.fixed.K, self.fixed.u_op
        a = float(angle) - 2 * math.pi * math.floor((float(angle) + math.pi) / (2 * math.pi))
        s = (a + math.pi) / (2 * math.pi) * (self.n_grid - 1)
        i0 = min(max(int(math.floor(s)), 0), self.n_grid - 2)
        f = s - i0
        return ((1 - f) * self.k_table[i0] + f * self.k_table[i0 + 1],
                (1 - f) * self.u_table[i0] + f * self.u_table[i0 + 1])

    def compiled(self) -> CompiledLaw:
        return self._law
