"""A user's own controller: a computed-torque-free PD law on position and velocity.

Run: ``python examples/custom_controller.py``.  It checks the class against the
protocol, simulates it on the paper scenario and prints its IAE beside the paper's PID.
"""

import numpy as np

import armbench as ab


class PD(ab.ControllerBase):
    """``u = Kp (q_d - q) + Kd (qdot_d - qdot)`` per joint, continuous."""

    name = "pd"
    signal_names = ("u_p1",)

    def __init__(self, kp=(400.0, 60.0), kd=(10.0, 1.5)):
        self.kp = np.asarray(kp, dtype=float)
        self.kd = np.asarray(kd, dtype=float)

    def step(self, t, x, x_d, z):
        e = x_d - x
        u = self.kp * e[:, [0, 2]] + self.kd * e[:, [1, 3]]
        return u, z

    def signals(self, t, x, x_d, z):
        return self.kp[0] * (x_d[:, [0]] - x[:, [0]])


def main() -> dict:
    ctrl = PD()
    ab.check_controller(ctrl)
    integ = ab.RK4(step=1e-3)
    pd = ab.simulate(None, ctrl, t_final=15.0, integrator=integ)
    pid = ab.simulate(None, ab.PID(), t_final=15.0, integrator=integ)
    for r in (pd, pid):
        iae = ", ".join(f"{v:.3g}" for v in r.metrics["IAE"]) if r.metrics else "n/a"
        print(f"{r.controller}: {r.status.value}, IAE e1..e4 = {iae}")
    return {"pd": pd, "pid": pid}


if __name__ == "__main__":
    main()
