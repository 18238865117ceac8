"""What a user waits for: `armbench paper` warm and cold, and the loops it runs, against a
baseline tree of armbench (the code a user has today), as ratios.

Run::

    python benchmarks/bench_paper.py --baseline /path/to/old/src [--repeats 3] [--cold] [--core]

``--baseline`` is the ``src`` folder of another armbench checkout (e.g. one made with
``git worktree add /tmp/old <rev>``); without it only this tree is timed.  Each run is a
fresh process (``python -m armbench paper``), new and baseline alternating, each with its
own kernel cache; warm means its cache already holds the kernels (one run first fills it),
cold means an empty cache (``--cold``: a fresh cache folder per run).  The paper run is
timed as the core study (``--robustness-samples 0 --compare-trials 0``) and as the
default, which adds the fair comparison's tuning and the paired Monte-Carlo (``--core``:
the core study only).  Loop speeds are plant-steps per second at B = 1 (one RK4 step of
one arm), best of ``--repeats``.  Timings, not assertions.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent.parent / "src"

LOOPS = r"""
import json, sys, time
import numpy as np
import armbench as ab
from armbench.controllers.fuzzy import FuzzyGainScheduler
out = {}
for name, make, h in (("pid", lambda: ab.PID(), 5e-4),
                      ("fuzzy exact", lambda: FuzzyGainScheduler(), 6.25e-5),
                      ("fuzzy table", lambda: FuzzyGainScheduler(inference="table"), 5e-4)):
    c = make()
    kw = dict(integrator=ab.RK4(h, check=False), record_dt=1.0)
    ab.simulate(ab.TwoLinkArm(), c, t_final=0.01, **kw)
    best = 0.0
    for _ in range(int(sys.argv[1])):
        t0 = time.perf_counter()
        ab.simulate(ab.TwoLinkArm(), c, t_final=3.0, **kw)
        best = max(best, round(3.0 / h) / (time.perf_counter() - t0))
    out[name] = best
print(json.dumps(out))
"""


def _env(src: Path, cache: Path) -> dict:
    env = dict(os.environ, PYTHONPATH=str(src), NUMBA_CACHE_DIR=str(cache))
    env.pop("XDG_CACHE_HOME", None)
    return env


def paper_s(src: Path, cache: Path, extra: list[str]) -> float:
    out = Path(tempfile.mkdtemp(prefix="bench-paper-")) / "p"
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "armbench", "paper", "--out", str(out), *extra],
                   env=_env(src, cache), check=True, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL, cwd=tempfile.gettempdir())
    return time.perf_counter() - t0


def loops(src: Path, cache: Path, repeats: int) -> dict:
    r = subprocess.run([sys.executable, "-c", LOOPS, str(repeats)], env=_env(src, cache),
                       check=True, capture_output=True, text=True, cwd=tempfile.gettempdir())
    return json.loads(r.stdout.strip().splitlines()[-1])


def _accepts(src: Path, cache: Path, flag: str) -> bool:
    r = subprocess.run([sys.executable, "-m", "armbench", "paper", "--help"],
                       env=_env(src, cache), capture_output=True, text=True,
                       cwd=tempfile.gettempdir())
    return flag in r.stdout


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--baseline", type=Path, help="src folder of the armbench to compare with")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--cold", action="store_true", help="also time cold runs (empty caches)")
    ap.add_argument("--core", action="store_true",
                    help="time the core study only (no comparison, no Monte-Carlo)")
    a = ap.parse_args()
    trees = {"new": HERE}
    if a.baseline is not None:
        trees["baseline"] = a.baseline.resolve()
    caches = {k: Path(tempfile.mkdtemp(prefix=f"bench-cache-{k}-")) for k in trees}
    res: dict = {k: {} for k in trees}
    cores = {}
    for k, src in trees.items():
        cores[k] = ["--robustness-samples", "0"]
        if _accepts(src, caches[k], "--compare-trials"):
            cores[k] += ["--compare-trials", "0"]
    for k, src in trees.items():          # fill each cache once
        paper_s(src, caches[k], cores[k] if a.core else [])
    for _ in range(a.repeats):
        for k, src in trees.items():
            core = cores[k]
            runs = [("paper warm, core study", core)]
            if not a.core:
                runs.append(("paper warm, default", []))
            for label, extra in runs:
                res[k].setdefault(label, []).append(paper_s(src, caches[k], extra))
            if a.cold:
                cold = Path(tempfile.mkdtemp(prefix=f"bench-cold-{k}-"))
                res[k].setdefault("paper cold, core study", []).append(paper_s(src, cold, core))
    for k, src in trees.items():
        res[k]["loops"] = loops(src, caches[k], a.repeats)
    print(f"{'':34s}" + "".join(f"{k:>14s}" for k in trees) + ("      ratio" if len(trees) > 1 else ""))
    for label in [x for x in res["new"] if x != "loops"]:
        vals = [min(res[k][label]) if label in res[k] else float("nan") for k in trees]
        line = f"{label + ' (s, best)':34s}" + "".join(f"{v:14.2f}" for v in vals)
        if len(vals) > 1:
            line += f"   {vals[1] / vals[0]:8.2f}x faster"
        print(line)
    for name in res["new"]["loops"]:
        vals = [res[k]["loops"].get(name, float("nan")) for k in trees]
        line = f"{name + ' (plant-steps/s, B=1)':34s}" + "".join(f"{v:14.3g}" for v in vals)
        if len(vals) > 1:
            line += f"   {vals[0] / vals[1]:8.2f}x faster"
        print(line)
    print(json.dumps(res, indent=1), file=sys.stderr)


if __name__ == "__main__":
    main()
