"""A user's compiled controller, written outside armbench: a PD law on every joint.

The law is a numba function of the engine's law signature; the controller hands it to
the engine as a :class:`armbench.CompiledLaw`, with a form on scalars for the lane
loop, and declares its scenario settings as a frozen dataclass.  armbench compiles one
loop for this law and the plant it runs on, exactly as for its own controllers.

Run: ``python examples/user_compiled_law.py`` (a run in the compiled loop beside the
built-in PID), ``python -m armbench run examples/user_law_scenario.toml`` (in a
scenario) or ``python -m armbench montecarlo examples/user_law_scenario.toml`` (in a
Monte-Carlo study).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

import armbench as ab
from armbench.config import setting


@njit(cache=True, error_model="numpy", _nrt=False)   # allocates nothing: inlined in the loop
def pd_law(t, x, xd, ad, d, z, p, ref, dist, u, zout, sig):
    """``u_j = kp_j (q_dj - q_j) + kd_j (qdot_dj - qdot_j)``, limited to ``+-u_max``;
    ``p = [kp_1, kd_1, kp_2, kd_2, ..., u_max]``."""
    nq = u.shape[0]
    umax = p[2 * nq]
    for j in range(nq):
        v = p[2 * j] * (xd[2 * j] - x[2 * j]) + p[2 * j + 1] * (xd[2 * j + 1] - x[2 * j + 1])
        u[j] = min(max(v, -umax), umax)


@njit(cache=True, error_model="numpy", inline="always")
def pd_lane(p, t, x0, x1, x2, x3, r0, r1, r2, r3, z0, z1, z2, z3):
    """The same law for two joints on scalars: ``(u1, u2, dz0..dz3)`` (no state)."""
    umax = p[4]
    u0 = min(max(p[0] * (r0 - x0) + p[1] * (r1 - x1), -umax), umax)
    u1 = min(max(p[2] * (r2 - x2) + p[3] * (r3 - x3), -umax), umax)
    return u0, u1, 0.0, 0.0, 0.0, 0.0


@dataclass(frozen=True)
class PDSettings:
    """Scenario keys: ``kp``, ``kd`` (one per joint, or one for all) and ``u_max``."""

    kp: tuple[float, ...] = setting(400.0, per_joint=True, lo=0.0, doc="N*m/rad")
    kd: tuple[float, ...] = setting(10.0, per_joint=True, lo=0.0, doc="N*m*s/rad")
    u_max: float = setting(math.inf, lo=0.0, lo_open=True, allow_inf=True, doc="N*m")


class UserPD(ab.ControllerBase):
    """A PD law on every joint of any arm, run in the compiled loop."""

    Settings = PDSettings

    def __init__(self, kp=(400.0, 60.0), kd=(10.0, 1.5), u_max: float = math.inf,
                 name: str = "user_pd") -> None:
        kp, kd = np.asarray(kp, dtype=float), np.asarray(kd, dtype=float)
        if kp.shape != kd.shape or kp.ndim != 1:
            raise ValueError("user_pd.kd: must have one gain per joint, as kp")
        self.name = name
        self.n_q = kp.size
        params = np.append(np.column_stack([kp, kd]).ravel(), u_max)
        self._law = ab.CompiledLaw(pd_law, params, scalar=pd_lane if kp.size == 2 else None,
                                   layout=(("gains", 2 * kp.size), ("u_max", 1)), n_q=kp.size)

    @classmethod
    def from_settings(cls, name: str, s: PDSettings, plant=None) -> UserPD:
        return cls(s.kp, s.kd, s.u_max, name=name)

    def compiled(self) -> ab.CompiledLaw:
        return self._law

    def step(self, t, x, x_d, z):
        """The same law from Python (what ``check_controller`` and users call)."""
        nq = self.n_q
        p = self._law.params
        e = np.asarray(x_d, dtype=float) - np.asarray(x, dtype=float)
        u = p[0:2 * nq:2] * e[:, 0::2] + p[1:2 * nq:2] * e[:, 1::2]
        return np.clip(u, -p[-1], p[-1]), np.zeros((x.shape[0], 0))


def main() -> dict:
    ctrl = UserPD()
    ab.check_controller(ctrl)
    integ = ab.RK4(step=1e-3)
    mine = ab.simulate(None, ctrl, t_final=15.0, integrator=integ)
    pid = ab.simulate(None, ab.PID(), t_final=15.0, integrator=integ)
    for r in (mine, pid):
        iae = ", ".join(f"{v:.3g}" for v in r.metrics["IAE"]) if r.metrics else "n/a"
        print(f"{r.controller}: {r.status.value}, IAE e1..e4 = {iae}")
    return {"user_pd": mine, "pid": pid}


if __name__ == "__main__":
    main()
