"""Linear model predictive control as the paper describes it (eqs. 9-17; SPEC sections 2, 4).

Discrete (zero-order hold at ``sample_time``, default 0.01 s), prediction horizon
``Np = 10``, control horizon ``Nc = 8`` (moves after ``Nc`` hold the last one), cost
eq. (13) with diagonal weights ``q`` on the four outputs against the reference over the
horizon (known ahead, Note 1) and ``r`` on the torques, receding horizon on the
nonlinear plant.  See :mod:`armbench.controllers.mpc_law` for the algebra.

Models: ``"paper"`` (eq. 6 as printed), ``"jacobian"`` (the exact linearisation at the
operating point ``x_op``, default ``q2* = pi/2`` at rest), ``"ltv"`` (relinearised every
sample at the current state and last torque, with the affine term) and ``"ltv_rest"``
(relinearised every sample at the current joint angles, at rest).  Disturbance handling: ``"none"``
(default, the controller does not know ``d``), ``"measured"`` (the current ``d`` held
over the horizon) or ``"preview"`` (the true future ``d``: eq. 14's ``T`` term).

With ``u_max`` or ``du_max`` the moves solve a QP with OSQP (warm-started, one solver
per arm); a failed or infeasible solve holds the last torque and is flagged in the
``qp_fail`` signal.  Without active limits the QP equals the closed form.  These QP limits
need a fixed model (``paper``, ``jacobian``); the relinearising models solve the
unconstrained law every sample.  Saturation of the torque at the plant input is no part of
the controller and applies to every model alike.

:class:`LTVMPC` (``type = "ltv_mpc"``) is the same controller with defaults for the
relinearised model: ``ltv_rest`` at ``Ts = 1 ms`` with ``q = (1e6, 0, 1e6, 0)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from ..config import ScenarioError, setting
from ..plants.linearize import LinearModel, discretize, jacobian, paper_model
from ..plants.two_link import TwoLinkArm
from .base import CompiledController, CompiledLaw
from .mpc_law import HEAD, hessian_and_gain, ltv_model, mpc_law, prediction

__all__ = ["MPC", "DEFAULT_Q", "DEFAULT_R", "LTVMPC", "LTVMPCSettings", "MPCSettings"]

#: Default weights (see docs/mpc.md for the tuning run that chose them).
DEFAULT_Q = (1.0e3, 0.0, 1.0e3, 0.0)
DEFAULT_R = (1.0, 1.0)
_DIST = {"none": 0, "measured": 1, "preview": 2}
MODELS = ("paper", "jacobian", "ltv", "ltv_rest")
LTV_MODELS = ("ltv", "ltv_rest")
#: Defaults of :class:`LTVMPC` (docs/mpc.md, "LTV MPC").
LTV_Q = (1.0e6, 0.0, 1.0e6, 0.0)
LTV_SAMPLE_TIME = 0.001


@dataclass(frozen=True)
class MPCSettings:
    """A scenario's ``[[controllers]]`` table for ``type = "mpc"`` (the constructor's
    arguments; see the module docstring).  MPC designs on the two-link arm's model."""

    model: str = setting("jacobian", choices=MODELS)
    horizon: int = setting(10, integer_range=(1, 200))
    control_horizon: int = setting(8, integer_range=(1, 200))
    sample_time: float = setting(0.01, lo=0.0, lo_open=True, doc="s")
    q: tuple[float, ...] = setting(DEFAULT_Q, length=4, lo=0.0)
    r: tuple[float, ...] = setting(DEFAULT_R, length=2, lo=0.0, lo_open=True)
    disturbance: str = setting("none", choices=tuple(_DIST))
    x_op: tuple[float, ...] = setting((0.0, 0.0, math.pi / 2, 0.0), length=4)
    u_max: tuple[float, ...] | None = setting(None, length=2, lo=0.0, lo_open=True, doc="N*m")
    du_max: tuple[float, ...] | None = setting(None, length=2, lo=0.0, lo_open=True,
                                               doc="N*m per sample")

    def check(self, key: str, ctx) -> None:
        if self.control_horizon > self.horizon:
            raise ScenarioError(f"{key}.control_horizon: must be <= horizon ({self.horizon}), "
                                f"got {self.control_horizon}")
        for k in ("u_max", "du_max"):
            if getattr(self, k) is not None and self.model in LTV_MODELS:
                raise ScenarioError(f"{key}.{k}: QP torque limits need model 'paper' or 'jacobian' "
                                    f"(model {self.model!r} solves the unconstrained law)")

    def to_dict(self) -> dict:
        return {f.name: (list(v) if isinstance(v, tuple) else v)
                for f in fields(self) if (v := getattr(self, f.name)) is not None}


_D = MPCSettings()


class MPC(CompiledController):
    """Linear MPC; see the module docstring for the options."""

    Settings = MPCSettings
    type_name = "mpc"

    @classmethod
    def from_settings(cls, name: str, s: MPCSettings, plant=None) -> MPC:
        if plant is not None and getattr(plant, "type_name", None) != "two_link":
            raise ScenarioError(f"controllers '{name}': type '{cls.type_name}' designs on the "
                                f"two-link arm's model; the plant is {type(plant).__name__}")
        return cls(model=s.model, horizon=s.horizon, control_horizon=s.control_horizon,
                   sample_time=s.sample_time, q=s.q, r=s.r, disturbance=s.disturbance,
                   x_op=s.x_op, u_max=s.u_max, du_max=s.du_max, plant=plant, name=name)

    n_states = 2
    discrete = True

    def __init__(self, model: str = _D.model, horizon: int = _D.horizon,
                 control_horizon: int = _D.control_horizon, sample_time: float = _D.sample_time,
                 q=_D.q, r=_D.r, disturbance: str = _D.disturbance, x_op=_D.x_op,
                 u_max=_D.u_max, du_max=_D.du_max,
                 plant: TwoLinkArm | None = None, name: str = "mpc") -> None:
        if not isinstance(model, str) or model not in MODELS:
            raise ValueError(f"mpc.model: must be one of {', '.join(MODELS)}, got {model!r}")
        if not (isinstance(horizon, int) and horizon >= 1):
            raise ValueError(f"mpc.horizon: must be an integer >= 1, got {horizon!r}")
        if not (isinstance(control_horizon, int) and 1 <= control_horizon <= horizon):
            raise ValueError(f"mpc.control_horizon: must be an integer in [1, {horizon}], "
                             f"got {control_horizon!r}")
        if not (sample_time > 0 and math.isfinite(sample_time)):
            raise ValueError(f"mpc.sample_time: must be > 0 s, got {sample_time}")
        if disturbance not in _DIST:
            raise ValueError(f"mpc.disturbance: must be one of {', '.join(_DIST)}, got {disturbance!r}")
        q = np.asarray(q, dtype=float)
        r = np.asarray(r, dtype=float)
        if q.shape != (4,) or np.any(q < 0) or not np.all(np.isfinite(q)):
            raise ValueError(f"mpc.q: must be 4 weights >= 0, got {q.tolist()}")
        if r.shape != (2,) or np.any(r <= 0) or not np.all(np.isfinite(r)):
            raise ValueError(f"mpc.r: must be 2 weights > 0, got {r.tolist()}")
        self.model_name = model
        self.np_, self.nc = horizon, control_horizon
        self.sample_time = float(sample_time)
        self.q, self.r = q, r
        self.disturbance = disturbance
        self.x_op = np.asarray(x_op, dtype=float)
        self.plant = plant if plant is not None else TwoLinkArm()
        self.name = name
        self.u_max = None if u_max is None else np.broadcast_to(np.asarray(u_max, float), (2,)).copy()
        self.du_max = None if du_max is None else np.broadcast_to(np.asarray(du_max, float), (2,)).copy()
        for nm, v in (("u_max", self.u_max), ("du_max", self.du_max)):
            if v is not None and not np.all(v > 0):
                raise ValueError(f"mpc.{nm}: limits must be > 0, got {v.tolist()}")
        self.constrained = self.u_max is not None or self.du_max is not None
        if self.constrained and model in LTV_MODELS:
            raise ValueError("mpc: QP torque limits (u_max, du_max) are available for the 'paper' and "
                             "'jacobian' models")
        self.signal_names = ("qp_fail",) if self.constrained else ()
        self._build()
        self._ref = None
        self._dist = None
        self._solvers: list = []

    # ------------------------------------------------------------------ model
    def linear_model(self) -> LinearModel:
        """The continuous model the predictions use (for ``ltv``: at ``x_op``)."""
        if self.model_name == "paper":
            return paper_model()
        return jacobian(self.plant, self.x_op)

    def _build(self) -> None:
        head = np.zeros(HEAD)
        head[0] = {"ltv": 1.0, "ltv_rest": 2.0}.get(self.model_name, 0.0)
        head[1] = _DIST[self.disturbance]
        head[2], head[3], head[4] = self.np_, self.nc, self.sample_time
        head[5:9], head[9:11] = self.q, self.r
        head[11:20] = self.plant.packed
        head[20:24] = self.x_op
        cont = self.linear_model()
        d = discretize(cont, self.sample_time)
        # absolute prediction for the paper model; deviation form around x_op otherwise
        x_ref = np.zeros(4) if self.model_name == "paper" else self.x_op
        cd = x_ref - d.A @ x_ref
        self.discrete_model = d
        phi, gam, psi, cvec, T = prediction(d.A, d.B, d.E, cd, self.np_, self.nc)
        H, K = hessian_and_gain(gam, T, self.q, self.r, self.np_)
        self._mats = dict(phi=phi, gam=gam, psi=psi, c=cvec, T=T, H=H, K=K)
        K0 = K[:2]
        kx = -K0 @ phi
        kr = K0
        kd = -K0 @ psi
        kc = -K0 @ cvec
        params = np.concatenate([head, kx.ravel(), kr.ravel(), kd.ravel(), kc])
        self._law = CompiledLaw(mpc_law, params, n_states=2, n_signals=0, discrete=True,
                                z0=np.zeros(2), n_q=2)

    def compiled(self) -> CompiledLaw | None:
        return None if self.constrained else self._law

    def reset(self, batch: int) -> np.ndarray:
        self._solvers = []
        return np.zeros((batch, 2))

    # ----------------------------------------------------------- closed form
    def qp_matrices(self, x, R, D):
        """``(H, g)`` of ``min 0.5 U'HU + g'U`` (the LTI models); ``U`` the ``Nc`` moves."""
        m = self._mats
        qbar = np.tile(self.q, self.np_)
        resid = m["phi"] @ x + m["psi"] @ D + m["c"] - R
        return 2 * m["H"], 2 * m["gam"].T @ (qbar * resid)

    def moves(self, x, R, D) -> np.ndarray:
        """The unconstrained optimal moves ``U (2 Nc,)`` (eq. 14) for one arm."""
        if self.model_name.startswith("ltv"):
            raise ValueError("moves: use the compiled law for the ltv models")
        m = self._mats
        return m["K"] @ (R - m["phi"] @ x - m["psi"] @ D - m["c"])

    # ------------------------------------------------------------ python path
    def bind(self, reference, disturbance) -> None:
        """Called by the engine: the signals the horizon is read from."""
        self._ref = reference
        self._dist = disturbance

    def horizon_signals(self, t: float, d_now=None) -> tuple[np.ndarray, np.ndarray]:
        """``R (4 Np,)`` and ``D (2 Np,)`` at time ``t``, as the compiled law builds them."""
        ts = self.sample_time
        tj = t + ts * np.arange(1, self.np_ + 1)
        R = self._ref.state(tj).ravel()
        if self.disturbance == "preview":
            if self._dist is None:
                raise ValueError("mpc: preview needs one shared disturbance signal")
            D = self._dist(t + ts * np.arange(self.np_)).ravel()
        elif self.disturbance == "measured":
            d = self._dist(np.array([t]))[0] if d_now is None else d_now
            D = np.tile(d, self.np_)
        else:
            D = np.zeros(2 * self.np_)
        return R, D

    def _solver(self, i: int):
        import osqp
        import scipy.sparse as sp

        while len(self._solvers) <= i:
            nc = self.nc
            H = sp.csc_matrix(2 * self._mats["H"])
            rows = []
            if self.u_max is not None:
                rows.append(sp.eye(2 * nc))
            if self.du_max is not None:
                Dm = sp.eye(2 * nc) - sp.eye(2 * nc, k=-2)
                rows.append(Dm)
            A = sp.csc_matrix(sp.vstack(rows))
            s = osqp.OSQP()
            s.setup(P=H, q=np.zeros(2 * nc), A=A, l=-np.inf * np.ones(A.shape[0]),
                    u=np.inf * np.ones(A.shape[0]), warm_starting=True, verbose=False,
                    eps_abs=1e-9, eps_rel=1e-9, max_iter=20000, polishing=False)
            self._solvers.append(s)
        return self._solvers[i]

    def _bounds(self, u_prev):
        nc = self.nc
        lo, hi = [], []
        if self.u_max is not None:
            lo.append(np.tile(-self.u_max, nc))
            hi.append(np.tile(self.u_max, nc))
        if self.du_max is not None:
            step = self.du_max * self.sample_time
            first_lo = u_prev - step
            first_hi = u_prev + step
            lo.append(np.concatenate([first_lo, np.tile(-step, nc - 1)]))
            hi.append(np.concatenate([first_hi, np.tile(step, nc - 1)]))
        return np.concatenate(lo), np.concatenate(hi)

    def solve_qp(self, i: int, x, R, D, u_prev) -> tuple[np.ndarray, bool]:
        """Constrained moves for arm ``i``; ``(U, ok)``."""
        _, g = self.qp_matrices(x, R, D)
        s = self._solver(i)
        lo, hi = self._bounds(u_prev)
        s.update(q=g, l=lo, u=hi)
        res = s.solve(raise_error=False)
        ok = res.info.status_val in (1, 2) and res.x is not None and np.all(np.isfinite(res.x))
        return (res.x if ok else None), bool(ok)

    def step(self, t, x, x_d, z):
        if not self.constrained:
            return super().step(t, x, x_d, z)
        x = np.asarray(x, dtype=float)
        u = np.empty((x.shape[0], 2))
        self._fail = np.zeros(x.shape[0])
        R, D = self.horizon_signals(t)
        for i in range(x.shape[0]):
            U, ok = self.solve_qp(i, x[i], R, D, z[i])
            if ok:
                u[i] = U[:2]
            else:
                u[i] = z[i]
                self._fail[i] = 1.0
        return u, u.copy()

    def signals(self, t, x, x_d, z):
        if not self.constrained:
            return np.zeros((np.asarray(x).shape[0], 0))
        return getattr(self, "_fail", np.zeros(np.asarray(x).shape[0]))[:, None]


@dataclass(frozen=True)
class LTVMPCSettings(MPCSettings):
    """``type = "ltv_mpc"``: :class:`MPCSettings` with the relinearised models only and
    their defaults (``ltv_rest``, ``Ts = 1 ms``, ``q = (1e6, 0, 1e6, 0)``)."""

    model: str = setting("ltv_rest", choices=LTV_MODELS)
    sample_time: float = setting(LTV_SAMPLE_TIME, lo=0.0, lo_open=True, doc="s")
    q: tuple[float, ...] = setting(LTV_Q, length=4, lo=0.0)


_L = LTVMPCSettings()


class LTVMPC(MPC):
    """Linear MPC relinearised every sample (``ltv_rest`` by default): :class:`MPC` with the
    defaults of :class:`LTVMPCSettings`."""

    Settings = LTVMPCSettings
    type_name = "ltv_mpc"

    def __init__(self, model: str = _L.model, horizon: int = _L.horizon,
                 control_horizon: int = _L.control_horizon, sample_time: float = _L.sample_time,
                 q=_L.q, r=_L.r, disturbance: str = _L.disturbance, x_op=_L.x_op,
                 u_max=_L.u_max, du_max=_L.du_max,
                 plant: TwoLinkArm | None = None, name: str = "ltv_mpc") -> None:
        if not isinstance(model, str) or model not in LTV_MODELS:
            raise ValueError(f"ltv_mpc.model: must be one of {', '.join(LTV_MODELS)}, got {model!r}")
        super().__init__(model=model, horizon=horizon, control_horizon=control_horizon,
                         sample_time=sample_time, q=q, r=r, disturbance=disturbance, x_op=x_op,
                         u_max=u_max, du_max=du_max, plant=plant, name=name)


def ltv_gain_check(x, u_prev, plant: TwoLinkArm, ts: float):
    """The LTV model at ``(x, u_prev)`` (for tests and inspection)."""
    return ltv_model(np.asarray(x, float), np.asarray(u_prev, float), plant.packed, ts)

