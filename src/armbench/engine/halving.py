"""The step-halving check: run at a step, halve it, and stop when the indexes settle.

A run is ``ok`` when it stayed bounded and its IAE and ITAE changed by less than the
integrator's ``rtol`` (relative to ``max(|value|, atol / rtol)``) when the step was
halved; ``not_converged`` when bounded but still changing at the finest step tried;
``diverged`` when a state left the bound or became non-finite.  A fixed-step
:class:`~armbench.integrators.RK4` with ``check`` runs its step and its half and reports
the change.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from ..integrators import RK4
from ..results import Convergence, Status
from . import loop as _loop
from .compiled import Raw

__all__ = ["relative_change", "run_halving"]


def relative_change(a: np.ndarray, b: np.ndarray, cols: np.ndarray, atol: float,
                    rtol: float) -> np.ndarray:
    """Largest change of the metric columns ``cols`` per arm between two runs, relative
    to ``max(|b|, atol / rtol)``: values below ``atol / rtol`` are judged against ``atol``."""
    return np.max(np.abs(a[:, cols] - b[:, cols]) /
                  np.maximum(np.abs(b[:, cols]), atol / rtol), axis=1)


def run_halving(integrator, run: Callable[[float], Raw], nx: int, nu: int
                ) -> tuple[float, Raw, list[Convergence], list[Status]]:
    """Run at the integrator's steps until the indexes settle; the chosen step and run,
    and per arm its convergence record and status."""
    lay = _loop.metric_layout(nx, nu)
    cols = np.r_[lay["IAE"][0]:lay["IAE"][0] + nx, lay["ITAE"][0]:lay["ITAE"][0] + nx]
    fixed = isinstance(integrator, RK4)
    runs: list[tuple[float, Raw]] = []
    chosen: int | None = None
    for i, h in enumerate(integrator.steps()):
        runs.append((h, run(h)))
        if fixed:
            chosen = 0
            continue
        if i == 0:
            continue
        prev, cur = runs[-2][1], runs[-1][1]
        both_ok = (prev.status == _loop.OK) & (cur.status == _loop.OK)
        ch = relative_change(prev.metrics, cur.metrics, cols, integrator.atol, integrator.rtol)
        done = np.where(cur.status == _loop.OK, both_ok & (ch <= integrator.rtol), True)
        if np.all(done):
            chosen = i
            break
    if chosen is None:
        chosen = len(runs) - 1
    h, raw = runs[chosen]
    convs, status = [], []
    for b in range(raw.status.shape[0]):
        hs, chs = [], []
        for j in range(1, len(runs)):
            hs.append(runs[j - 1][0])
            a, c = runs[j - 1][1], runs[j][1]
            if a.status[b] == _loop.OK and c.status[b] == _loop.OK:
                chs.append(float(relative_change(a.metrics[b:b + 1], c.metrics[b:b + 1], cols,
                                                 integrator.atol, integrator.rtol)[0]))
            else:
                chs.append(math.inf)
        hs.append(runs[-1][0])
        if fixed:
            relevant = chs[0] if chs else 0.0
        else:
            relevant = chs[chosen - 1] if chosen >= 1 else math.inf
        ok = raw.status[b] == _loop.OK
        conv = ok and relevant <= integrator.rtol
        convs.append(Convergence(tuple(hs), tuple(chs), integrator.rtol, bool(conv)))
        if not ok:
            status.append(Status.DIVERGED)
        else:
            status.append(Status.OK if conv else Status.NOT_CONVERGED)
    return h, raw, convs, status
