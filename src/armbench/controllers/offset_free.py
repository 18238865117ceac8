"""Offset-free MPC: the linear MPC with an input-disturbance observer instead of knowing ``d``.

The prediction is :class:`~armbench.controllers.mpc.MPC`'s (the same functions of
:mod:`armbench.controllers.mpc_law`) on the model augmented with an integrating input
disturbance::

    x+ = A x + B u + E d_hat + c,     d_hat+ = d_hat

The state is measured, so the observer only estimates ``d_hat``: a reduced-order
Luenberger observer whose state estimate is the measurement,
``d_hat_k = d_hat_(k-1) + L E^+ (x_k - xhat_k)`` with ``xhat_k`` the one-step prediction
made at the last sample (with that sample's model) and ``E^+`` the least-squares inverse
of ``E``.  ``L = diag(observer_gain)``, per sample in ``[0, 1]``: for a constant ``d`` on the
exact linear model the estimation error shrinks by ``1 - L`` every sample (``L = 1``:
dead-beat, ``L = 0``: no estimation).  On the nonlinear arm ``d_hat`` is the lumped input
disturbance: the true ``d`` plus what the linear model misses.

The MPC holds ``d_hat`` over the horizon as its measured disturbance (it never reads the true
``d``, and has no preview).  With ``target = "rest"`` (default) the input weight ``r`` acts on
``u + d_hat``, the torque beyond the one that holds the arm at rest against the estimate,
which makes the set-point error vanish in steady state; with ``target = "none"`` it acts on
``u`` as in eq. (13), and the law equals MPC with ``disturbance = "measured"`` and ``d_hat``
in place of ``d`` (it then keeps a smaller offset, ``r`` pulling ``u`` towards zero).
``u_max`` (N*m, default none) saturates the move and, above all, makes the observer predict
with the saturated torque (anti-windup: the shortfall is not read as a disturbance); an
arena's ``u_max`` is handed to it.  The recorded signals ``d_hat1``, ``d_hat2`` are the
estimates (N*m).  See docs/mpc.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from ..config import ScenarioError, setting
from ..plants.linearize import discretize, jacobian
from ..plants.two_link import TwoLinkArm
from .base import CompiledController, CompiledLaw
from .offset_free_law import HEAD, N_STATES, first_move_gains, offset_free_law, pseudo_inverse

__all__ = ["OffsetFreeMPC", "OffsetFreeMPCSettings"]

MODELS = ("jacobian", "ltv", "ltv_rest")
_KIND = {"jacobian": 0.0, "ltv": 1.0, "ltv_rest": 2.0}
TARGETS = ("rest", "none")


@dataclass(frozen=True)
class OffsetFreeMPCSettings:
    """A scenario's ``[[controllers]]`` table for ``type = "offset_free_mpc"`` (the
    constructor's arguments; see the module docstring)."""

    model: str = setting("ltv_rest", choices=MODELS)
    horizon: int = setting(10, integer_range=(1, 200))
    control_horizon: int = setting(8, integer_range=(1, 200))
    sample_time: float = setting(0.001, lo=0.0, lo_open=True, doc="s")
    q: tuple[float, ...] = setting((1.0e6, 0.0, 1.0e6, 0.0), length=4, lo=0.0)
    r: tuple[float, ...] = setting((1.0, 1.0), length=2, lo=0.0, lo_open=True)
    x_op: tuple[float, ...] = setting((0.0, 0.0, math.pi / 2, 0.0), length=4)
    observer_gain: tuple[float, ...] = setting((0.5, 0.5), length=2, lo=0.0, hi=1.0,
                                               doc="per sample")
    target: str = setting("rest", choices=TARGETS)
    u_max: tuple[float, ...] = setting((math.inf, math.inf), length=2, lo=0.0, lo_open=True,
                                       allow_inf=True, doc="N*m")

    #: What an arena sets (:mod:`armbench.arena`): its sample time and its actuator limit.
    ARENA_FIELDS = ("sample_time", "u_max")

    def check(self, key: str, ctx) -> None:
        if self.control_horizon > self.horizon:
            raise ScenarioError(f"{key}.control_horizon: must be <= horizon ({self.horizon}), "
                                f"got {self.control_horizon}")


_D = OffsetFreeMPCSettings()


class OffsetFreeMPC(CompiledController):
    """Offset-free linear MPC; see the module docstring."""

    Settings = OffsetFreeMPCSettings
    n_states = N_STATES
    discrete = True
    signal_names = ("d_hat1", "d_hat2")

    @classmethod
    def from_settings(cls, name: str, s: OffsetFreeMPCSettings, plant=None) -> OffsetFreeMPC:
        if plant is not None and getattr(plant, "type_name", None) != "two_link":
            raise ScenarioError(f"controllers '{name}': type 'offset_free_mpc' designs on the "
                                f"two-link arm's model; the plant is {type(plant).__name__}")
        return cls(**{f.name: getattr(s, f.name) for f in fields(s)}, plant=plant, name=name)

    def __init__(self, model: str = _D.model, horizon: int = _D.horizon,
                 control_horizon: int = _D.control_horizon, sample_time: float = _D.sample_time,
                 q=_D.q, r=_D.r, x_op=_D.x_op, observer_gain=_D.observer_gain,
                 target: str = _D.target, u_max=_D.u_max, plant: TwoLinkArm | None = None,
                 name: str = "offset_free_mpc") -> None:
        if not isinstance(model, str) or model not in MODELS:
            raise ValueError(f"offset_free_mpc.model: must be one of {', '.join(MODELS)}, got {model!r}")
        if not (isinstance(horizon, int) and horizon >= 1):
            raise ValueError(f"offset_free_mpc.horizon: must be an integer >= 1, got {horizon!r}")
        if not (isinstance(control_horizon, int) and 1 <= control_horizon <= horizon):
            raise ValueError(f"offset_free_mpc.control_horizon: must be an integer in [1, {horizon}], "
                             f"got {control_horizon!r}")
        if not (sample_time > 0 and math.isfinite(sample_time)):
            raise ValueError(f"offset_free_mpc.sample_time: must be > 0 s, got {sample_time}")
        if target not in TARGETS:
            raise ValueError(f"offset_free_mpc.target: must be one of {', '.join(TARGETS)}, "
                             f"got {target!r}")
        q = np.asarray(q, dtype=float)
        r = np.asarray(r, dtype=float)
        gain = np.broadcast_to(np.asarray(observer_gain, dtype=float), (2,)).copy()
        if q.shape != (4,) or np.any(q < 0) or not np.all(np.isfinite(q)):
            raise ValueError(f"offset_free_mpc.q: must be 4 weights >= 0, got {q.tolist()}")
        if r.shape != (2,) or np.any(r <= 0) or not np.all(np.isfinite(r)):
            raise ValueError(f"offset_free_mpc.r: must be 2 weights > 0, got {r.tolist()}")
        umax = np.broadcast_to(np.asarray(u_max, dtype=float), (2,)).copy()
        if not np.all(umax > 0):
            raise ValueError(f"offset_free_mpc.u_max: limits must be > 0 N*m (inf for none), "
                             f"got {umax.tolist()}")
        if not np.all((gain >= 0) & (gain <= 1)):
            raise ValueError(f"offset_free_mpc.observer_gain: must be in [0, 1] per sample, "
                             f"got {gain.tolist()}")
        self.model_name = model
        self.np_, self.nc = horizon, control_horizon
        self.sample_time = float(sample_time)
        self.q, self.r = q, r
        self.x_op = np.asarray(x_op, dtype=float)
        self.observer_gain = gain
        self.target = target
        self.u_max = tuple(float(v) for v in umax)
        self.plant = plant if plant is not None else TwoLinkArm()
        self.name = name
        self._law = self._build()

    def _build(self) -> CompiledLaw:
        np_ = self.np_
        head = np.concatenate([[_KIND[self.model_name], np_, self.nc, self.sample_time],
                               self.q, self.r, self.plant.packed, self.observer_gain,
                               [1.0 if self.target == "rest" else 0.0], self.u_max])
        if head.size != HEAD:      # the law reads the matrices from HEAD on
            raise RuntimeError(f"offset_free_mpc: head of {head.size} values, the law expects {HEAD}")
        # the fixed model (deviation form around x_op, as MPC's "jacobian"); unused by the ltv models
        d = discretize(jacobian(self.plant, self.x_op), self.sample_time)
        cd = self.x_op - d.A @ self.x_op
        self.discrete_model = d
        gains = first_move_gains(d.A, d.B, d.E, cd, np_, self.nc, self.q, self.r)
        mats = (d.A, d.B, d.E, cd, *gains)
        names = ("Ad", "Bd", "Ed", "cd", "Kx", "Kr", "Kd", "kc", "ku")
        layout = (("head", HEAD), *((n, np.size(m)) for n, m in zip(names, mats, strict=True)))
        params = np.concatenate([head, *(np.ravel(m) for m in mats)])
        z0 = np.zeros(N_STATES)
        z0[9:17] = pseudo_inverse(d.E).ravel()
        return CompiledLaw(offset_free_law, params, n_states=N_STATES, n_signals=2, discrete=True,
                           z0=z0, layout=layout, n_q=2)

    def compiled(self) -> CompiledLaw:
        return self._law
