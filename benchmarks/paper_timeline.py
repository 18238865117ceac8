"""Where the warm core paper study's runs go: each run's start, end and length on each
worker process, as ``armbench paper`` runs them (the same jobs, order and pool).

Run::

    python benchmarks/paper_timeline.py [--workers 2]

The kernels are compiled (or loaded) first and not timed.  Timings, not assertions.
"""

from __future__ import annotations

import argparse
import os
import time

import armbench.studies.paper as paper
from armbench.studies.scenario import builtin_scenario
from armbench.studies.warmup import items_for, warm

_T0 = [0.0]
_job = paper._job


def _timed(*args):
    t = time.time()
    r = _job(*args)
    return os.getpid(), t - _T0[0], time.time() - _T0[0], r


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--workers", type=int, default=2)
    a = ap.parse_args()
    sc = builtin_scenario("paper")
    warm(items_for(sc))
    paper._job = _timed                     # forked workers inherit it
    jobs = paper.run_order(paper.paper_jobs(sc), sc)
    _T0[0] = time.time()
    res = paper._run_jobs(jobs, sc, a.workers, lambda k: None)
    end = time.time() - _T0[0]
    print(f"{'worker':>8s} {'start':>6s} {'end':>6s} {'s':>6s}  run")
    busy = 0.0
    for pid, t0, t1, key in sorted((v[0], v[1], v[2], k) for k, v in res.items()):
        busy += t1 - t0
        print(f"{pid:8d} {t0:6.2f} {t1:6.2f} {t1 - t0:6.2f}  {key}")
    print(f"all runs: {end:.2f} s wall, {busy:.2f} s in runs over {a.workers} workers "
          f"({busy / (a.workers * end):.0%} busy)")


if __name__ == "__main__":
    main()
