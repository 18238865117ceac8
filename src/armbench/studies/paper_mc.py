"""The paper study's robustness: the paired Monte-Carlo of ``armbench montecarlo``.

The same plan (:func:`~armbench.studies.montecarlo.plan`: each controller's step from
its nominal run, fuzzy inference by lookup table checked against the exact one), the
same per-sample function (:func:`~armbench.studies.mc_samples.run_chunk`: every sample
at its step and at the check step) and the same summary
(:func:`~armbench.studies.mc_summary.summarize`), run in-process without a chunk folder.
The draws come from the scenario's ``[uncertainty]`` table, or, where it has none, every
plant parameter uniform within +-20 % (as ``armbench montecarlo`` does).
"""

from __future__ import annotations

import math

from .scenario import Scenario

__all__ = ["CHUNK", "paper_montecarlo"]

#: Samples per chunk (one call of :func:`run_chunk`).
CHUNK = 25


def paper_montecarlo(sc: Scenario, samples: int, seed: int = 0, threads: int = 1) -> dict:
    """Run ``samples`` paired samples; the summary, the plan, and per controller its
    samples' ``iae_pos`` and ``status`` (JSON-ready)."""
    import pandas as pd

    from .mc_summary import summarize
    from .montecarlo import plan, run_chunk, warm_worker
    from .uncertainty import default_uncertainty

    declared = bool(sc.uncertainty)
    if not declared:
        sc = sc.replace(uncertainty=default_uncertainty(sc.plant.settings))
    pl = plan(sc, samples, seed, CHUNK, None, "table", threads=threads)

    def one(k: int):
        lo, hi = pl.chunk_range(k)
        return run_chunk(pl.scenario, pl.seed, lo, hi, pl.steps, pl.check_steps, pl.rtol,
                         pl.atol, pl.scenario_hash)

    ks = range(pl.n_chunks)
    if threads > 1 and pl.n_chunks > 1:
        from concurrent.futures import ThreadPoolExecutor

        warm_worker(pl.scenario)          # kernels and tables once, before the threads race
        with ThreadPoolExecutor(threads) as ex:
            frames = list(ex.map(one, ks))
    else:
        frames = [one(k) for k in ks]
    df = pd.concat(frames, ignore_index=True)
    df = df.sort_values(["controller", "sample"], kind="stable").reset_index(drop=True)
    s = summarize(df, seed)
    s["plan"] = pl.to_dict()
    s["uncertainty"] = {"declared": declared, "table": dict(sc.uncertainty)}
    per = {}
    for c in dict.fromkeys(df["controller"]):
        d = df[df["controller"] == c]
        per[c] = {"iae_pos": [None if not math.isfinite(v) else float(v)
                              for v in d["iae_pos"].to_numpy(dtype=float)],
                  "status": list(d["status"]),
                  "diverged_main": [bool(v) for v in d["diverged_main"]],
                  "diverged_check": [bool(v) for v in d["diverged_check"]]}
    s["samples"] = per
    return s
