"""Running a compiled law on a plant kernel: the buffers, the choice of loop, the timing."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from . import lanes as _lanes
from . import loop as _loop
from .specialise import apply_for, lanes_for, loop_for

__all__ = ["LANE_GROUP", "LANE_MIN_ARMS", "Raw", "run_compiled", "time_law"]

#: Arms per call of the lane loop: its buffers (about 0.5 kB per arm) then stay in the
#: processor's cache.
LANE_GROUP = 512
#: Fewer arms than this run in the arm-by-arm loop even where the lane loop applies: the
#: lanes pay only once a vector (four or eight arms) is full, and measured (PID and the
#: table fuzzy law on the paper's arm, 1 to 8 arms) the arm loop is as fast or faster
#: below eight.  The two loops give the same numbers to the last bit, so the choice
#: changes no result, only which loop is compiled: a single run does not compile the
#: lane loop, which takes two to three times as long to compile.
LANE_MIN_ARMS = 8


@dataclass
class Raw:
    """What one loop run returns, before statuses and metrics are named."""

    t: np.ndarray
    x: np.ndarray        # (B, R, NX)
    xd: np.ndarray       # (R, NX)
    u: np.ndarray        # (B, R, NU)
    d: np.ndarray        # (Bd, R, NU)
    s: np.ndarray        # (B, R, nsig)
    metrics: np.ndarray  # (B, n_metrics)
    status: np.ndarray   # (B,)
    t_div: np.ndarray    # (B,)
    controller_step_s: float


def lanes_apply(plant, law, mode: int, p: np.ndarray, enabled: bool) -> bool:
    """Whether the lane loop can run this pair: a continuous law with a scalar form and at
    most four states, on a plant with a lane form that applies to these parameters."""
    return (enabled and law.scalar is not None and plant.lane is not None
            and mode == _loop.CONTINUOUS and law.n_states <= _lanes.LANE_ROWS - 4
            and plant.lane.applies(p))


def _records(nb: int, nr: int, nx: int, nu: int, nd: int, nsig: int) -> tuple:
    """``t, x, xd, u, d, s`` record buffers of ``nr`` rows (``nan`` where never written:
    after a divergence)."""
    return (np.empty(nr), np.full((nb, nr, nx), np.nan), np.zeros((nr, nx)),
            np.full((nb, nr, nu), np.nan), np.zeros((nd, nr, nu)), np.full((nb, nr, nsig), np.nan))


def _n_records(n: int, rec_every: int) -> int:
    """Rows a run of ``n`` steps records: every ``rec_every``-th step and the last."""
    return n // rec_every + (1 if n % rec_every == 0 else 2)


def run_compiled(plant, law, mode, sps, ts, x0, p, ref, dist, h, n, rec_every, bound,
                 lanes: bool = True, t0: float = 0.0, z0: np.ndarray | None = None,
                 splits: tuple[int, ...] | None = None) -> Raw | tuple[Raw, list[Raw | None]]:
    """Integrate the arms ``x0 (B, NX)`` with parameters ``p (B, n_params)`` under ``law``
    (its state starting at ``law.z0``, or at ``z0 (B, n_states)``).

    ``splits`` (steps, increasing, each ``0 < k < n``): also the runs of ``k`` steps, read
    off this one as it passes (the arm loop runs to the step, a copy of its state ends a
    run there, and the original goes on); returns ``(run, [run of k steps, ...])``, each
    the same to the last bit as ``run_compiled`` with ``n = k``, or ``None`` where the
    lane loop runs (it does not stop part way: such a run is then made by itself)."""
    nb = x0.shape[0]
    nx, nu = plant.n_x, plant.n_u
    # C arrays (the same objects when they are): the types a called law is compiled for
    ref, dist = np.ascontiguousarray(ref, dtype=float), np.ascontiguousarray(dist, dtype=float)
    nr = _n_records(n, rec_every)
    nd, nsig = dist.shape[0], law.n_signals
    t_rec, x_rec, xd_rec, u_rec, d_rec, s_rec = recs = _records(nb, nr, nx, nu, nd, nsig)
    metrics = np.zeros((nb, _loop.n_metrics(nx, nu)))
    status = np.zeros(nb, dtype=np.int64)
    t_div = np.zeros(nb)
    if z0 is None:
        z0 = np.ascontiguousarray(np.tile(law.z0, (nb, 1)).reshape(nb, law.n_states))
    cuts = tuple(splits or ())
    if any(not 0 < k < n for k in cuts) or list(cuts) != sorted(set(cuts)):
        raise ValueError(f"splits: must be increasing steps between 0 and {n} (exclusive), "
                         f"got {cuts}")
    use = nb >= LANE_MIN_ARMS and lanes_apply(plant, law, mode, p, lanes)
    fn = lanes_for(plant, law) if use else None
    parts: list[Raw | None] = [None] * len(cuts)
    if fn is not None:
        # groups of arms small enough for the processor's cache, each run over all steps
        stride = _lanes.lane_offsets(plant.n_params, metrics.shape[1])["LANE_STRIDE"]
        ws = _lanes.lane_workspace(min(nb, LANE_GROUP), law.n_signals, stride,
                                   min(dist.shape[0], LANE_GROUP))
        ir = nr
        for g in range(0, nb, LANE_GROUP):
            sl = slice(g, min(nb, g + LANE_GROUP))
            ds = sl if dist.shape[0] > 1 else slice(0, 1)
            ir = fn(law.params, law.n_states, law.n_signals, x0[sl], z0[sl], p[sl], ref,
                    dist[ds], t0, h, n, rec_every, bound, t_rec, x_rec[sl], xd_rec, u_rec[sl],
                    d_rec[ds], s_rec[sl], metrics[sl], status[sl], t_div[sl], *ws)
    else:
        ws = _loop.workspace(nb, law.n_states, law.n_signals, p.shape[1], plant.n_q, nu,
                             plant.n_work, dist.shape[0])
        loop = loop_for(plant, law)
        head = (law.params, law.n_states, law.n_signals, mode, sps, ts, x0, z0, p, ref, dist, t0,
                h)
        k, ir = 0, 0
        for c, cut in enumerate(cuts):
            ir = loop(*head, n, k, cut, ir, rec_every, bound, *recs, metrics, status, t_div, ws)
            k = cut
            # the run that ends here: its end point, on copies of everything
            end = _records(nb, 1, nx, nu, nd, nsig)
            m2, st2, td2 = metrics.copy(), status.copy(), t_div.copy()
            if loop(*head, cut, cut, cut + 1, 0, rec_every, bound, *end, m2, st2, td2,
                    tuple(a.copy() for a in ws)) != 1:
                raise RuntimeError("the loop did not record the end of a split run")
            rows = [np.concatenate((a[..., :ir, :], b), axis=-2) if a.ndim > 1
                    else np.r_[a[:ir], b] for a, b in zip(recs, end, strict=True)]
            if rows[0].size != _n_records(cut, rec_every):
                raise RuntimeError("a split run recorded the wrong number of instants")
            parts[c] = Raw(*rows, m2, st2, td2, math.nan)
        ir = loop(*head, n, k, n + 1, ir, rec_every, bound, *recs, metrics, status, t_div, ws)
    if ir != nr:
        raise RuntimeError(f"the loop recorded {ir} instants, {nr} expected")
    raw = Raw(t_rec, x_rec, xd_rec, u_rec, d_rec, s_rec, metrics, status, t_div, math.nan)
    return raw if splits is None else (raw, parts)


def time_law(plant, law, raw: Raw, ref, dist, reps: int = 256) -> float:
    """Seconds per evaluation of a compiled law, on states taken from a run."""
    good = np.flatnonzero(np.all(np.isfinite(raw.x[0]), axis=1))
    if raw.status[0] != _loop.OK:
        good = good[raw.t[good] < raw.t_div[0] - 0.05]
    if good.size == 0:
        return math.nan
    idx = good[np.linspace(0, good.size - 1, reps).astype(int)]
    x = np.ascontiguousarray(raw.x[0, idx])
    xd = np.ascontiguousarray(raw.xd[idx])
    ad = np.zeros((reps, plant.n_q))
    d = np.ascontiguousarray(raw.d[0, idx])
    z = np.ascontiguousarray(np.tile(law.z0, (reps, 1)).reshape(reps, law.n_states))
    u = np.empty((reps, plant.n_u))
    zo = np.empty((reps, law.n_states))
    sg = np.empty((reps, law.n_signals))
    fn = apply_for(law)
    best = math.inf
    for _ in range(3):
        t0 = time.perf_counter()
        try:
            fn(0.0, x, xd, ad, d, z, law.params, ref, dist[0], u, zo, sg)
        except Exception:  # a law that cannot be evaluated on these states
            return math.nan
        best = min(best, (time.perf_counter() - t0) / reps)
    return best
