"""Where compile time goes: every numba compilation, its duration and the test that caused it.

As a pytest plugin (numba's compile events, one JSON file per process, each worker its own)::

    NUMBA_CACHE_DIR=$(mktemp -d) PYTHONPATH=benchmarks python -m pytest -p compile_profile

then the summary, by generated module and function, and by test file::

    python benchmarks/compile_profile.py compile-profile-*.json

An empty ``NUMBA_CACHE_DIR`` makes the run cold (every kernel compiled).  Compilations in
processes the tests start (the command line, Dask workers, forked pools) are not seen.
Timings, not assertions.
"""

from __future__ import annotations

import collections
import json
import os
import re
import sys
import time

_ROWS: list = []
_STACK: list = []
_TEST = [None]


def _install() -> None:
    from numba.core import event

    class _Listener(event.Listener):
        def on_start(self, ev):
            _STACK.append(time.perf_counter())

        def on_end(self, ev):
            t0 = _STACK.pop()
            fn = getattr((ev.data or {}).get("dispatcher"), "py_func", None)
            name = f"{getattr(fn, '__module__', '?')}:{getattr(fn, '__qualname__', '?')}"
            _ROWS.append((time.perf_counter() - t0, len(_STACK), name, _TEST[0]))

    event.register("numba:compile", _Listener())


def pytest_configure(config):
    _install()


def pytest_runtest_setup(item):
    _TEST[0] = item.nodeid


def pytest_sessionfinish(session):
    worker = os.environ.get("PYTEST_XDIST_WORKER", "main")
    with open(f"compile-profile-{worker}.json", "w") as f:
        json.dump(_ROWS, f)


def summary(paths: list[str]) -> None:
    rows = [r for p in paths for r in json.load(open(p))]
    top = [r for r in rows if r[1] == 0]            # nested compilations are inside these
    print(f"{len(top)} compilations, {sum(r[0] for r in top):.1f} s in all")
    by_fn: dict = collections.defaultdict(lambda: [0.0, 0])
    by_file: dict = collections.defaultdict(float)
    for d, _, name, test in top:
        key = re.sub(r"_[0-9a-f]{16}", "", name)    # generated modules: one name per kind
        by_fn[key][0] += d
        by_fn[key][1] += 1
        by_file[(test or "?").split("::")[0]] += d
    print("\n   s   n  function (generated modules by kind)")
    for k, (d, n) in sorted(by_fn.items(), key=lambda kv: -kv[1][0])[:40]:
        print(f"{d:6.1f} {n:3d}  {k}")
    print("\n   s  test file")
    for k, d in sorted(by_file.items(), key=lambda kv: -kv[1])[:25]:
        print(f"{d:6.1f}  {k}")


if __name__ == "__main__":
    summary(sys.argv[1:])
