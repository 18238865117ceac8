"""Fuzzy inference speed: armbench against scikit-fuzzy, on the paper's 5x5 K1 system.

Run: ``python benchmarks/bench_fuzzy.py``.  Prints evaluations per second and the
ratio to scikit-fuzzy's ``ControlSystemSimulation.compute()`` per point, at batch 1,
100 and 10,000.  Timings, not assertions: nothing here is a test.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
from skfuzzy import control as ctrl

from armbench.controllers.fuzzy import paper_systems

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from helpers import skfuzzy_system  # noqa: E402  (the same rebuild the tests check)


def best_of(f, reps=3):
    best = np.inf
    for _ in range(reps):
        t0 = time.perf_counter()
        f()
        best = min(best, time.perf_counter() - t0)
    return best


def main():
    fis = paper_systems()[0]
    rng = np.random.default_rng(0)
    system = skfuzzy_system(fis)
    # no result cache: each point is computed (skfuzzy caches repeated inputs by default)
    sim = ctrl.ControlSystemSimulation(system, cache=False)
    pts = rng.uniform([-1.4, -250], [1.4, 250], (20, 2))

    def sk_compute():
        for x in pts:
            sim.input["q1"], sim.input["q1dot"] = x
            sim.compute()
    t_sk = best_of(sk_compute) / len(pts)
    print(f"skfuzzy compute(), one simulation object reused: {t_sk * 1e3:.2f} ms per point")

    def sk_fresh():
        for x in pts[:5]:
            s = ctrl.ControlSystemSimulation(system, cache=False)
            s.input["q1"], s.input["q1dot"] = x
            s.compute()
    t_fresh = best_of(sk_fresh) / 5
    print(f"skfuzzy compute(), a new simulation object per point: {t_fresh * 1e3:.2f} ms per point")
    for batch in (1, 100, 10_000):
        x = rng.uniform([-1.4, -250], [1.4, 250], (batch, 2))
        fis.evaluate(x)  # compile / warm
        reps = max(1, 20_000 // batch)
        t = best_of(lambda x=x, reps=reps: [fis.evaluate(x) for _ in range(reps)]) / (reps * batch)
        line = f"armbench batch {batch:>6}: {1 / t:>12,.0f} evals/s, {t_sk / t:>10,.0f}x compute()"
        if batch <= 100:
            sim_arr = ctrl.ControlSystemSimulation(system, clip_to_bounds=True, cache=False)
            try:
                sim_arr.input["q1"], sim_arr.input["q1dot"] = x[:, 0], x[:, 1]
                ta = best_of(sim_arr.compute, reps=1) / batch
                line += f", {ta / t:>8,.0f}x skfuzzy array mode"
            except Exception as exc:  # array mode is not available in every version
                line += f" (skfuzzy array mode failed: {type(exc).__name__})"
        print(line)


if __name__ == "__main__":
    main()
