"""Fuzzy inference speed: armbench against scikit-fuzzy, on the paper's 5x5 K1 system, and
the exact fuzzy loop before and after the max-min fast path, and before and after it was
unrolled to the systems' structure.

Run: ``python benchmarks/bench_fuzzy.py`` (``--quick`` for shorter loop runs).  Prints

* evaluations per second and the ratio to scikit-fuzzy's
  ``ControlSystemSimulation.compute()`` per point, at batch 1, 100 and 10,000, for the
  fast path (what ``FIS.evaluate`` runs for a max-min system) and the general kernel
  (``path="general"``, the inference before the fast path);
* the time per inference on a closed-loop trajectory (inputs that change slowly, as in
  the loop) and on random inputs, fast path and general kernel;
* plant-steps per second of the exact fuzzy loop (``FuzzyGainScheduler()``, RK4 at
  6.25e-5 s, no halving check, the paper's arm and scenario) at B = 1 and B = 100, with
  the general law (the loop before the fast path: the same code, unchanged), the fast
  path's loops (:func:`~armbench.controllers.fuzzy.law.fuzzy_fast_law`, before it was
  unrolled) and the unrolled law (what the controller runs), alternately, best of three
  each; and the time per inference of one system unrolled against the fast path's loops.

Timings, not assertions: nothing here is a test.
"""

from __future__ import annotations

import dataclasses
import sys
import time
from pathlib import Path

import numpy as np
from skfuzzy import control as ctrl

import armbench as ab
from armbench.controllers.fuzzy import FuzzyGainScheduler, paper_systems
from armbench.controllers.fuzzy.fast import fast_eval_batch
from armbench.controllers.fuzzy.law import fuzzy_fast_law
from armbench.controllers.fuzzy.unrolled import unrolled_system

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from helpers import skfuzzy_system  # noqa: E402  (the same rebuild the tests check)

STEP = 6.25e-5


def best_of(f, reps=3):
    best = np.inf
    for _ in range(reps):
        t0 = time.perf_counter()
        f()
        best = min(best, time.perf_counter() - t0)
    return best


class GeneralLaw(FuzzyGainScheduler):
    """The exact fuzzy controller on the general kernel: the law as it was before the
    fast path (:func:`armbench.controllers.fuzzy.law.fuzzy_law`, unchanged)."""

    def compiled(self):
        return self._general_law(1.0 if self.schedule_on == "error" else 0.0)


class LoopedLaw(FuzzyGainScheduler):
    """The exact fuzzy controller on the fast path's loops (:mod:`armbench.controllers.fuzzy.fast`),
    before they were unrolled to the systems' structure."""

    def compiled(self):
        return dataclasses.replace(super().compiled(), kernel=fuzzy_fast_law)


def skfuzzy_rows(fis, rng):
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
        reps = max(1, 20_000 // batch)
        line = f"armbench batch {batch:>6}:"
        for path in ("auto", "general"):
            fis.evaluate(x, path=path)  # compile / warm
            t = best_of(lambda x=x, reps=reps, path=path:
                        [fis.evaluate(x, path=path) for _ in range(reps)]) / (reps * batch)
            name = "fast path" if path == "auto" else "general"
            line += f"  {name} {1 / t:>11,.0f} evals/s ({t_sk / t:>8,.0f}x compute())"
        if batch <= 100:
            sim_arr = ctrl.ControlSystemSimulation(system, clip_to_bounds=True, cache=False)
            try:
                sim_arr.input["q1"], sim_arr.input["q1dot"] = x[:, 0], x[:, 1]
                ta = best_of(sim_arr.compute, reps=1) / batch
                line += f", skfuzzy array mode {ta * 1e6:,.0f} us per point"
            except Exception as exc:  # array mode is not available in every version
                line += f" (skfuzzy array mode failed: {type(exc).__name__})"
        print(line)


def inference_rows(rng):
    """Time per inference, both systems, on the loop's own inputs and on random ones."""
    run = ab.simulate(ab.TwoLinkArm(), FuzzyGainScheduler(), t_final=15,
                      integrator=ab.RK4(STEP, check=False), record_dt=STEP * 4)
    for name, cols in (("trajectory", None), ("random", True)):
        line = f"time per inference, {name} inputs:"
        for i, fis in enumerate(paper_systems()):
            x = np.ascontiguousarray(run.x[:, 2 * i:2 * i + 2])
            if cols:
                x = rng.uniform([-1.6, -320], [1.6, 320], x.shape)
            for path in ("auto", "general"):
                fis.evaluate(x[:10], path=path)
                t = best_of(lambda x=x, path=path, fis=fis: fis.evaluate(x, path=path), 5) / x.shape[0]
                line += f"  {fis.name} {'fast' if path == 'auto' else 'general'} {t * 1e9:.0f} ns"
        print(line)


def unrolled_row(fis, rng):
    """One inference of ``fis``, unrolled against the fast path's loops, each in a compiled
    loop over a million inputs (no Python call per point)."""
    from numba import njit

    p, go = fis.fast_packed, fis.packed.size
    one = unrolled_system(p, 0, go)

    @njit
    def unrolled(p, go, x, out):
        for i in range(x.shape[0]):
            out[i] = one(p, 0, go, x[i, 0], x[i, 1])[1]

    x = rng.uniform([-1.6, -320], [1.6, 320], (1_000_000, 2))
    a, b = np.empty(len(x)), np.empty((len(x), 1))
    nf = np.zeros(len(x), dtype=np.int64)
    unrolled(p, go, x[:2], a)
    fast_eval_batch(p, 0, go, x[:2], b, nf)
    tu = best_of(lambda: unrolled(p, go, x, a)) / len(x)
    tl = best_of(lambda: fast_eval_batch(p, 0, go, x, b, nf)) / len(x)
    assert np.array_equal(a, b[:, 0])
    print(f"one inference, {fis.name}: unrolled {tu * 1e9:.0f} ns, the fast path's loops "
          f"{tl * 1e9:.0f} ns ({tl / tu:.2f}x)")


def loop_rate(controller, batch: int, t_final: float) -> float:
    arm = ab.TwoLinkArm()
    packed = np.tile(arm.packed, (batch, 1))
    kw = dict(integrator=ab.RK4(STEP, check=False), record_dt=0.05)
    ab.simulate_batch(packed[:1], controller, t_final=0.05, **kw)     # compile / warm
    t0 = time.perf_counter()
    ab.simulate_batch(packed, controller, t_final=t_final, **kw)
    return batch * round(t_final / STEP) / (time.perf_counter() - t0)


def loop_rows(quick: bool):
    laws = {"general law": GeneralLaw(), "fast path's loops": LoopedLaw(),
            "unrolled": FuzzyGainScheduler()}
    assert laws["unrolled"].unrolled
    for batch, t_final in ((1, 3.0 if quick else 15.0), (100, 0.15 if quick else 0.6)):
        best = dict.fromkeys(laws, 0.0)
        for _ in range(3):                      # alternately: the machine's speed drifts
            for name, c in laws.items():
                best[name] = max(best[name], loop_rate(c, batch, t_final))
        general, looped, unrolled = best.values()
        print(f"exact fuzzy loop, B = {batch:>3}: " +
              ", ".join(f"{n} {v:,.0f} plant-steps/s" for n, v in best.items()) +
              f"; unrolled / loops {unrolled / looped:.2f}x, / general {unrolled / general:.1f}x")


def main():
    rng = np.random.default_rng(0)
    skfuzzy_rows(paper_systems()[0], rng)
    inference_rows(rng)
    for fis in paper_systems():
        unrolled_row(fis, rng)
    loop_rows("--quick" in sys.argv)


if __name__ == "__main__":
    main()
