"""Building the max-min fast path's packed block (:mod:`.fast`): what does not depend on
the input, computed once when a system is built.

Per output: the sorted breakpoints of its sets inside the universe (the ends and every
vertex inside) and, on each interval between two of them, the sets that are not zero
there with their one-sided values at the interval's ends (each set is linear on the
interval, so a vertical edge at an end is never evaluated at the jump).

The block's layout (offsets relative to its start; the header's names are in :mod:`.fast`):

* Membership slots: each input set (``mu[j]``), its complement (``mu[n_mu + j]``), then 1
and 0 (a don't-care under AND and under OR).  Level slots: each output set (all
outputs, in order), then one that no output reads (a rule silent on an output).
* Rule records, ``rec`` floats each: [connection (1 AND), weight, one membership slot
per input, one level slot per output].  The AND rules that name a set of both pivot
inputs (``i0``, ``i1``; with one input ``i1`` is the constant 1, one "set") are
grouped by the pair of sets ``(j0, j1)``: ``n0 n1 + 1`` starts at _F_CELLS, counted
in records from the first record, which follows them.  Every other rule is one of the
``n_always`` records at _F_ALW.  A rule in a cell whose pivot sets are not both
above zero fires at zero: those cells are skipped.
* Where every input set is piecewise linear (_F_PLIN), each as a trapezoid ``(a, b, c,
d)`` at _F_MFS (a ``trimf`` as ``(a, b, b, c)``: the same values).
* An output's block: [G, grid y_0..y_(G-1), entry starts s_0..s_(G-1), entries (level
slot, va, vb)...] for the G - 1 intervals between its breakpoints.
"""

from __future__ import annotations

import numpy as np

from .fast import (
    _F_ALW,
    _F_CELLS,
    _F_MFS,
    _F_N0,
    _F_N1,
    _F_NALW,
    _F_NLEV,
    _F_NMU,
    _F_NOT,
    _F_NOUT,
    _F_OUT,
    _F_PIV0,
    _F_PIV1,
    _F_PLIN,
    _F_REC,
    ACT_MAX,
    LEV_MAX,
    MU_MAX,
)
from .membership import MF_CODES, packed_params

__all__ = ["build_fast", "fast_reason"]


def fast_reason(fis) -> str | None:
    """Why ``fis`` does not take the fast path, or ``None`` where it does."""
    if fis.type != "mamdani":
        return "a Sugeno system"
    if fis.mode != "exact":
        return f"mode {fis.mode!r} (sampled defuzzification)"
    if fis.defuzz_method != "centroid":
        return f"defuzzification {fis.defuzz_method!r}"
    if fis.imp_method != "min":
        return f"implication {fis.imp_method!r}"
    if fis.agg_method != "max":
        return f"aggregation {fis.agg_method!r}"
    for o, v in enumerate(fis.outputs):
        if not v.range[1] > v.range[0]:
            return f"output {v.name!r} has a one-point range"
        for m in v.mfs:
            if MF_CODES.get(m.type, -1) not in (0, 1):
                return f"output {v.name!r} has the set {m.name!r} ({m.type}), not piecewise linear"
        if any(r.consequent[o] < 0 for r in fis.rules):
            return f"a NOT consequent of output {v.name!r}"
    if 2 * sum(len(v.mfs) for v in fis.inputs) + 2 > MU_MAX:
        return f"more than {(MU_MAX - 2) // 2} input membership functions"
    if sum(len(v.mfs) for v in fis.outputs) + 1 > LEV_MAX:
        return f"more than {LEV_MAX - 1} output sets"
    for v in fis.outputs:
        if max(len(e) for e in _intervals(v)[1]) > ACT_MAX:
            return f"more than {ACT_MAX} sets of {v.name!r} overlap"
    return None


def _trapezoid(m) -> tuple[float, float, float, float]:
    p = packed_params(m.type, m.params)
    return (p[0], p[1], p[1], p[2]) if m.type == "trimf" else p


def _intervals(v) -> tuple[list[float], list[list[tuple[int, float, float]]]]:
    """The breakpoints of output ``v`` inside its universe and, per interval, the sets not
    zero on it: ``(set index, value at the left end, value at the right end)`` (one-sided)."""
    lo, hi = v.range
    shapes = [_trapezoid(m) for m in v.mfs]
    grid = sorted({lo, hi} | {q for sh in shapes for q in sh if lo < q < hi})
    out = []
    for y0, y1 in zip(grid[:-1], grid[1:], strict=True):
        mid = 0.5 * (y0 + y1)
        row = []
        for k, (a, b, c, d) in enumerate(shapes):
            if mid < a or mid > d:
                continue
            if mid < b:
                va, vb = (y0 - a) / (b - a), (y1 - a) / (b - a)
            elif mid <= c:
                va = vb = 1.0
            else:
                va, vb = (d - y0) / (d - c), (d - y1) / (d - c)
            va, vb = min(max(va, 0.0), 1.0), min(max(vb, 0.0), 1.0)
            if va > 0.0 or vb > 0.0:
                row.append((k, va, vb))
        out.append(row)
    return grid, out


def _pivots(fis) -> tuple[int, int | None]:
    """The two inputs whose sets split the AND rules best (the most rules naming a set of
    both), the first with the more sets; the second is ``None`` with one input."""
    nin = len(fis.inputs)
    if nin == 1:
        return 0, None
    best = None
    for i in range(nin):
        for k in range(i + 1, nin):
            named = sum(1 for r in fis.rules
                        if r.connection == 1 and r.antecedent[i] > 0 and r.antecedent[k] > 0)
            key = (named, len(fis.inputs[i].mfs) * len(fis.inputs[k].mfs), -i, -k)
            if best is None or key > best[0]:
                best = (key, i, k)
    _, i, k = best
    return (i, k) if len(fis.inputs[i].mfs) >= len(fis.inputs[k].mfs) else (k, i)


def build_fast(fis) -> np.ndarray:
    """The fast block of ``fis`` (layout above); call only where :func:`fast_reason` is None."""
    nin, nout = len(fis.inputs), len(fis.outputs)
    vstart = np.cumsum([0] + [len(v.mfs) for v in fis.inputs])
    nmu = int(vstart[-1])
    nlev = sum(len(v.mfs) for v in fis.outputs)
    lbase = np.cumsum([0] + [len(v.mfs) for v in fis.outputs])
    i0, i1 = _pivots(fis)
    one, zero = 2 * nmu, 2 * nmu + 1
    n0 = len(fis.inputs[i0].mfs)
    n1 = 1 if i1 is None else len(fis.inputs[i1].mfs)

    def record(r):
        dont = one if r.connection == 1 else zero
        ants = [dont if k == 0 else (vstart[i] + k - 1 if k > 0 else nmu + vstart[i] - k - 1)
                for i, k in enumerate(r.antecedent)]
        levs = [lbase[o] + k - 1 if k > 0 else nlev for o, k in enumerate(r.consequent)]
        return [float(r.connection == 1), float(r.weight)] + [float(v) for v in ants + levs]

    cells: list[list[list[float]]] = [[] for _ in range(n0 * n1)]
    always = []
    for r in fis.rules:
        k0 = r.antecedent[i0]
        k1 = 1 if i1 is None else r.antecedent[i1]
        if r.connection == 1 and k0 > 0 and k1 > 0:
            cells[(k0 - 1) * n1 + k1 - 1].append(record(r))
        else:
            always.append(record(r))
    rec = 2 + nin + nout
    starts = np.cumsum([0] + [len(c) for c in cells]).astype(float)
    recs = np.array([x for c in cells for rr in c for x in rr] + [x for rr in always for x in rr],
                    dtype=float)
    plin = all(MF_CODES[m.type] in (0, 1) for v in fis.inputs for m in v.mfs)
    mfs = np.array([x for v in fis.inputs for m in v.mfs for x in _trapezoid(m)] if plin else [],
                   dtype=float)
    has_not = any(k < 0 for r in fis.rules for k in r.antecedent)
    head = np.zeros(_F_OUT + nout)
    head[[_F_NOUT, _F_NLEV, _F_NMU, _F_PIV0, _F_N0, _F_PIV1, _F_N1, _F_NALW, _F_REC, _F_NOT,
          _F_PLIN]] = [nout, nlev, nmu, vstart[i0], n0, one if i1 is None else vstart[i1], n1,
                       len(always), rec, float(has_not), float(plin)]
    off = head.size
    head[_F_CELLS] = off
    head[_F_ALW] = off + starts.size + rec * int(starts[-1])
    off += starts.size + recs.size
    head[_F_MFS] = off
    off += mfs.size
    blocks = [starts, recs, mfs]
    for o, v in enumerate(fis.outputs):
        grid, rows = _intervals(v)
        g = len(grid)
        st = np.cumsum([0] + [len(r) for r in rows]).astype(float)
        ent = np.array([x for r in rows for (k, va, vb) in r for x in (lbase[o] + k, va, vb)],
                       dtype=float)
        blk = np.concatenate([[float(g)], np.array(grid, dtype=float), st, ent])
        head[_F_OUT + o] = float(off)
        blocks.append(blk)
        off += blk.size
    return np.concatenate([head] + blocks)
