"""Closed-loop speed: plant-steps per second per core, fuzzy and PID loops.

Run: ``python benchmarks/bench_loop.py``.  armbench's compiled loop at B = 1, 100, 1,000
and 10,000 arms against the alternatives a user would pick: a plain numpy RK4 loop
(vectorised over the batch) and python-control's ``input_output_response`` (one arm).
A plant-step is one RK4 step of one arm.  ``fuzzy-table`` is the fuzzy controller with
lookup-table inference (``docs/fuzzy.md``).  ``user PD`` is the compiled law of
``examples/user_compiled_law.py``, written outside the package, printed as a ratio to
the built-in PID at the same batch.  ``pid sampled`` runs the arm-by-arm loop (a
sampled law has no lane form).  Timings, not assertions; armbench's rows are the best
of three runs.
"""

from __future__ import annotations

import importlib.util
import sys
import time
from pathlib import Path

import numpy as np

from armbench import PID, RK4, TwoLinkArm, simulate_batch
from armbench.controllers.fuzzy import FuzzyGainScheduler
from armbench.signals import paper_disturbance, paper_reference

H = 5e-4


def armbench_rate(ctrl, batch: int, t_final: float, repeats: int = 3) -> float:
    """Best of ``repeats`` runs (the machine's speed, not its neighbours')."""
    arm = TwoLinkArm()
    packed = np.tile(arm.packed, (batch, 1))
    kw = dict(integrator=RK4(H, check=False), record_dt=t_final)
    simulate_batch(packed[:1], ctrl, t_final=0.01, **kw)   # warm
    best = 0.0
    for _ in range(repeats):
        t0 = time.perf_counter()
        simulate_batch(packed, ctrl, t_final=t_final, **kw)
        best = max(best, batch * round(t_final / H) / (time.perf_counter() - t0))
    return best


def numpy_pid_rate(batch: int, t_final: float) -> float:
    """The same PID loop written as a plain numpy RK4 loop over the batch."""
    arm = TwoLinkArm()
    ref, dist = paper_reference(), paper_disturbance()
    g = [(86.40, 518.48, 2.54, 119.91002), (13.0, 0.0, 9.0, 9.0)]
    y = np.zeros((batch, 8))
    y[:, 2] = 1.0

    def f(t, y):
        xd = ref.state(np.array([t]))[0]
        d = dist(np.array([t]))[0]
        u = np.empty((batch, 2))
        zd = np.empty((batch, 4))
        for j, (kp, ki, kd, n) in enumerate(g):
            e = xd[2 * j] - y[:, 2 * j]
            dt_ = n * (e - y[:, 5 + 2 * j])
            u[:, j] = kp * e + ki * y[:, 4 + 2 * j] + kd * dt_
            zd[:, 2 * j] = e
            zd[:, 2 * j + 1] = dt_
        return np.concatenate([arm.dynamics(y[:, :4], u, d), zd], axis=1)

    n = round(t_final / H)
    t0 = time.perf_counter()
    for k in range(n):
        t = k * H
        k1 = f(t, y)
        k2 = f(t + H / 2, y + H / 2 * k1)
        k3 = f(t + H / 2, y + H / 2 * k2)
        k4 = f(t + H, y + H * k3)
        y = y + H / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return batch * n / (time.perf_counter() - t0)


def _hand_pd_loop():
    from numba import njit

    from armbench.plants.two_link import xdot_kernel

    @njit(error_model="numpy")
    def loop(p, n, h):
        nb = p.shape[0]
        y = np.zeros((nb, 4))
        x = np.empty(4)
        xs = np.empty(4)
        out = np.empty(4)
        ks = np.zeros((4, 4))
        pb = np.empty(p.shape[1])
        iae = np.zeros(nb)
        for _k in range(n):
            for b in range(nb):
                for i in range(4):
                    x[i] = y[b, i]
                for i in range(p.shape[1]):
                    pb[i] = p[b, i]
                for s in range(4):
                    fr = 0.0 if s == 0 else (0.5 if s < 3 else 1.0)
                    for i in range(4):
                        xs[i] = x[i] + fr * h * (ks[s - 1, i] if s > 0 else 0.0)
                    u0 = 86.4 * (0.5 - xs[0]) - 2.5 * xs[1]
                    u1 = 13.0 * (0.2 - xs[2]) - 9.0 * xs[3]
                    xdot_kernel(xs, u0, u1, 0.0, 0.0, pb, out)
                    for i in range(4):
                        ks[s, i] = out[i]
                for i in range(4):
                    y[b, i] = x[i] + h / 6 * (ks[0, i] + 2 * ks[1, i] + 2 * ks[2, i] + ks[3, i])
                iae[b] += h * abs(y[b, 0] - 0.5)
        return iae

    return loop


def hand_pd_rate(batch: int, n: int) -> float:
    """A hand-written numba RK4 loop, one arm at a time: the same plant kernel, a
    constant-setpoint PD law, no signals, no recording and one metric (a reading of the
    machine's speed at the moment; armbench's lane loop, vectorised over arms, passes it)."""
    loop = _hand_pd_loop()
    p = np.tile(TwoLinkArm().packed, (batch, 1))
    loop(p[:1], 2, H)
    best = 0.0
    for _ in range(3):
        t0 = time.perf_counter()
        loop(p, n, H)
        best = max(best, batch * n / (time.perf_counter() - t0))
    return best


def python_control_rate(t_final: float) -> float:
    import control

    arm = TwoLinkArm()
    ref, dist = paper_reference(), paper_disturbance()
    g = [(86.40, 518.48, 2.54, 119.91002), (13.0, 0.0, 9.0, 9.0)]

    def upd(t, y, u, params):
        xd = ref.state(np.array([t]))[0]
        d = dist(np.array([t]))[0]
        tau = np.empty(2)
        zd = np.empty(4)
        for j, (kp, ki, kd, n) in enumerate(g):
            e = xd[2 * j] - y[2 * j]
            dt_ = n * (e - y[5 + 2 * j])
            tau[j] = kp * e + ki * y[4 + 2 * j] + kd * dt_
            zd[2 * j] = e
            zd[2 * j + 1] = dt_
        return np.concatenate([arm.dynamics(y[:4], tau, d), zd])

    sys_ = control.nlsys(upd, None, states=8, inputs=0, outputs=8)
    t = np.arange(0, t_final + H / 2, H)
    x0 = np.zeros(8)
    x0[2] = 1.0
    t0 = time.perf_counter()
    control.input_output_response(sys_, t, 0, x0, solve_ivp_method="RK45",
                                  solve_ivp_kwargs={"max_step": H})
    return (t.size - 1) / (time.perf_counter() - t0)


def user_pd():
    """The user's compiled PD controller of ``examples/user_compiled_law.py``."""
    path = Path(__file__).parent.parent / "examples" / "user_compiled_law.py"
    spec = importlib.util.spec_from_file_location("user_compiled_law", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod          # dataclasses look their module up by name
    spec.loader.exec_module(mod)
    return mod.UserPD()


def main():
    print(f"step {H:g} s; plant-steps per second (one core)")
    numpy_pid_rate(2, 0.002)      # warm the compiled plant used by the numpy loop
    np_rate = numpy_pid_rate(1, 0.2)
    np_rate_b = numpy_pid_rate(1000, 0.1)
    pc_rate = python_control_rate(0.2)
    print(f"numpy RK4 loop, PID: B=1 {np_rate:,.0f}; B=1000 {np_rate_b:,.0f}")
    print(f"python-control input_output_response (RK45, max_step = step), PID, B=1: {pc_rate:,.0f}")
    print(f"hand-written numba PD loop (same plant kernel, nothing else): "
          f"B=1 {hand_pd_rate(1, 30000):,.0f}; B=1000 {hand_pd_rate(1000, 300):,.0f}")
    pid_rates = {}
    for name, ctrl in (("pid", PID()), ("user PD", user_pd()), ("pid sampled", PID(sample_time=H)),
                       ("fuzzy", FuzzyGainScheduler()),
                       ("fuzzy-table", FuzzyGainScheduler(inference="table"))):
        for batch in (1, 100, 1000, 10000):
            t_final = {1: 15.0, 100: 2.0, 1000: 0.5, 10000: 0.2}[batch]
            if name == "fuzzy":
                t_final /= 10
            r = armbench_rate(ctrl, batch, t_final)
            ref = np_rate if batch == 1 else np_rate_b
            vs_np = f"{r / ref:,.1f}x numpy PID loop, " if name == "pid" else ""
            if name == "pid":
                pid_rates[batch] = r
            vs_pid = f"{r / pid_rates[batch]:.2f}x built-in PID, " if name == "user PD" else ""
            print(f"armbench {name:>11} B={batch:>6}: {r:>12,.0f}  ({vs_np}{vs_pid}"
                  f"{r / pc_rate:,.0f}x python-control PID)")


if __name__ == "__main__":
    main()
