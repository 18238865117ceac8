"""Compile the kernels a study needs before it runs: on every core, with progress.

A cold first run spends most of its time compiling numba kernels, one loop per (plant,
law) pair.  :func:`warm` lists the controllers a study will run, compiles (or loads from
the disk cache) exactly the loops each needs by a run of two integration steps, spreads
the controllers over worker processes (each writes what it compiles to numba's cache),
then loads them all in this process: processes the study forks afterwards inherit
them.  ``on_progress(done, total, what)`` says what is compiling and how much remains.
Where the kernels are already cached it costs a fraction of a second per controller.

Once a set of controllers has been warmed, a mark in numba's cache folder (which is
named by a hash of armbench's kernel sources, so an edited kernel starts a fresh one)
says so, and the next warm-up of the same set only loads its kernels here.  Were the
cache emptied behind the mark's back, the loads would compile here instead, one by one:
slower, never wrong.
"""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from .._system import cores, end_with_parent, forking

__all__ = ["Item", "items_for", "warm"]

#: ``(scenario as a dict, controller name, what for, arms)``: one controller to warm, run
#: on ``arms`` arms at once (1: the loop of a single run; more: the loop of a batch, the lane
#: loop where the law has one).
Item = tuple[dict, str, str, int]


def items_for(sc, names=None, prefix: str = "", arms: int = 1) -> list[Item]:
    """One item per controller of ``sc`` (or those named), labelled ``prefix + name``."""
    doc = sc.to_dict()
    return [(doc, c.name, prefix + c.name, arms) for c in sc.controllers
            if names is None or c.name in names]


def touch(item: Item) -> float:
    """Build the controller and run it for two steps on the item's arms (compiling the
    loops that run); seconds taken."""
    from ..integrators import RK4
    from ..simulate import simulate, simulate_batch
    from .scenario import Scenario

    t0 = time.perf_counter()
    doc, name, _, arms = item
    sc = Scenario.from_dict(doc)
    spec = next(c for c in sc.controllers if c.name == name)
    arm = sc.plant.build()
    ctrl = spec.build(arm)
    ts = float(getattr(ctrl, "sample_time", 0.0) or 0.0)
    h = ts if ts > 0 else 1e-3
    if arms > 1:
        simulate_batch([arm] * arms, ctrl, sc.reference.build(), sc.disturbance.build(), 2 * h,
                       x0=sc.x0, integrator=RK4(h, check=False), record_dt=None)
        return time.perf_counter() - t0
    simulate(arm, ctrl, sc.reference.build(), sc.disturbance.build(), 2 * h, x0=sc.x0,
             integrator=RK4(h, check=False), record_dt=None)
    systems = getattr(ctrl, "systems", None)
    if systems:        # the report's fuzzy figures evaluate the systems and their sets
        import numpy as np

        from ..report.fuzzy_data import mf_curves

        for k, fis in enumerate(systems[:2]):
            if len(systems) == 2 and hasattr(ctrl, "system_output"):
                ctrl.system_output(k, np.zeros((1, 2)))     # as report.fuzzy_data does
            else:
                fis.evaluate(np.zeros((1, len(fis.inputs))))
        mf_curves(systems[0].inputs[0], np.zeros(1))
    return time.perf_counter() - t0


def _touch_all(items: list[Item]) -> list[float]:
    return [touch(i) for i in items]


def _timed(fn: Callable[..., object], args: tuple) -> float:
    t0 = time.perf_counter()
    fn(*args)
    return time.perf_counter() - t0


def warm(items: list[Item], processes: int | None = None,
         on_progress: Callable[[int, int, str], None] | None = None,
         extra: Sequence[tuple[str, Callable[..., object], tuple]] = (),
         follow: Callable[[str], Sequence[tuple]] | None = None,
         results: dict | None = None,
         loaded: Callable[[str], None] | None = None) -> dict[str, float]:
    """Compile every item's kernels (see the module docstring); seconds per item in the
    workers (0 where the work ran here only).  ``extra``: ``(label, function, arguments)``
    of other work that compiles kernels the study will need, run in the workers after
    the items (a top-level function; its kernels are then in the disk cache), and only
    there: not where the items are only loaded.

    ``follow(label)``: once the item (or extra work) so labelled is done, work that needs
    only its kernels, ``(key, label, function, arguments)`` each, run in the same workers while
    the others compile (a worker loads the kernels from the disk cache); what each
    returns goes into ``results[key]``.  Only where the workers compile: where the items
    are only loaded, nothing follows and ``results`` stays empty.  ``loaded(label)``: called
    here once the item so labelled has its kernels loaded in this process."""
    say = on_progress or (lambda d, n, w: None)
    total = len(items)
    if not items:
        return {}
    procs = processes if processes is not None else min(len(items), cores())
    took: dict[str, float] = {}
    mark = _mark(items, [e[0] for e in extra])
    if procs > 1 and "fork" in _methods() and not (mark is not None and mark.exists()):
        import multiprocessing as mp
        from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

        total += len(extra)
        say(0, total, "compiling kernels: " + ", ".join([i[2] for i in items] +
                                                        [e[0] for e in extra]))
        with ProcessPoolExecutor(procs, mp_context=mp.get_context("fork"),
                                 initializer=end_with_parent) as pool:
            # the longest first, so that the last to finish is not a long one started late
            with forking():
                futs = {pool.submit(touch, it): it[2] for it in sorted(items, key=_compile_rank)}
            futs.update({pool.submit(_timed, fn, args): label for label, fn, args in extra})
            after: dict = {}            # follow-up future -> (key, label)
            done = 0
            pending = set(futs)
            while pending:
                finished, pending = wait(pending, return_when=FIRST_COMPLETED)
                for f in finished:
                    if f in after:
                        key, label = after.pop(f)
                        if results is not None:
                            results[key] = f.result()
                        say(done, total, f"ran {label}")
                        continue
                    done += 1
                    took[futs[f]] = f.result()
                    say(done, total, f"compiled {futs[f]}")
                    for key, label, fn, args in (follow(futs[f]) if follow else ()):
                        g = pool.submit(fn, *args)
                        after[g] = (key, label)
                        pending.add(g)
    for k, it in enumerate(items):           # now from the disk cache, into this process
        say(k, total, f"loading {it[2]}")
        took.setdefault(it[2], 0.0)
        touch(it)
        if loaded is not None:
            loaded(it[2])
    if mark is not None:
        try:
            mark.parent.mkdir(parents=True, exist_ok=True)
            mark.touch()
        except OSError:
            pass
    say(total, total, "kernels ready")
    return took


#: Controller types by how long their kernels take to compile, longest first (measured
#: cold: an MPC's 30-35 s, against 15-20 s for exact fuzzy inference and 5-10 s for a
#: PID): the order in which :func:`warm` starts them.
_SLOW_TYPES = ("mpc", "ltv_mpc", "offset_free_mpc", "fuzzy")


def _compile_rank(item: Item) -> int:
    doc, name, arms = item[0], item[1], item[3]
    if arms > 1:            # a batch: the lane loop, two to three times an arm loop
        return -1
    ctype = next((c.get("type") for c in doc.get("controllers", ()) if c.get("name") == name),
                 None)
    return _SLOW_TYPES.index(ctype) if ctype in _SLOW_TYPES else len(_SLOW_TYPES)


def _mark(items: list[Item], extra: Sequence[str] = ()) -> Path | None:
    """The file that says these items' kernels (and the ``extra`` work's) are in numba's
    cache (``None``: no cache)."""
    import numba

    if not numba.config.CACHE_DIR:
        return None
    import llvmlite.binding as llvm

    what = [numba.__version__, llvm.get_host_cpu_name(),
            [[i[0], i[1]] + ([i[3]] if i[3] > 1 else []) for i in items]]
    if extra:
        what.append(list(extra))
    key = hashlib.sha256(json.dumps(what, sort_keys=True, default=repr).encode()).hexdigest()[:24]
    return Path(numba.config.CACHE_DIR) / "warm" / key




def _methods() -> list[str]:
    import multiprocessing as mp

    return mp.get_all_start_methods()
