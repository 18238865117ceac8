"""The max-min fast path: exact centroids of max-min Mamdani systems with no allocation.

It applies to a system (:attr:`FIS.fast_path <armbench.controllers.fuzzy.FIS.fast_path>`)
whose every output is defuzzified by the centroid in ``mode = "exact"``, with min
implication and max aggregation, piecewise-linear output sets (``trimf``, ``trapmf``,
``linsmf``, ``linzmf``, vertical edges included) and no NOT consequent; the rules' AND and
OR methods, weights, don't-cares, NOT antecedents and input shapes are the general
kernel's (:func:`.kernel.fis_firing`), so any of them may be used.

What does not depend on the input is computed once, when the system is built
(:func:`build_fast`): per output, the sorted breakpoints of its sets inside the universe
(the ends and every vertex inside) and, on each interval between two of them, the sets
that are not zero there with their one-sided values at the interval's ends (each set is
linear on the interval, so a vertical edge at an end is never evaluated at the jump).

For an input (:func:`fast_eval`): the memberships and each rule's firing strength
(weight included), and per output set its level, the largest strength of the rules that
name it (max aggregation of min-implied sets: the clipped set is ``min(level, mu)``).
Then, interval by interval, the aggregate ``max_k min(level_k, line_k)`` of the sets
that fired there is split where a set meets its level and where the largest set changes
(the crossing of two lines, found by walking from the left end: the line that overtakes
first, of those rising faster); on each piece it is one line, whose area and moment
``(b - a)(fa + fb)/2`` and ``(b - a)(fa (2a + b) + fb (a + 2b))/6`` are exact.  No
sampling and no allocation: scratch lives on the stack (:mod:`.stack`), so the law built
on it (:func:`.law.fuzzy_fast_law`) is compiled without reference counting.

Where no rule fires for an output, or the aggregate has no area inside the universe,
the output is the system's no-fire value and its bit is set in the returned mask, as in
the general kernel.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .membership import MF_CODES, mf_value, packed_params, pl_value
from .packed import (
    AGG_MAX,
    AND_MIN,
    DF_CENTROID,
    H_AND,
    H_CLIP,
    H_DEFAULT,
    H_MFPAR,
    H_MFTYPE,
    H_NIN,
    H_NOUT,
    H_OR,
    H_RANGES,
    H_VSTART,
    IMP_MIN,
    OR_MAX,
)
from .stack import stack_empty

__all__ = ["ACT_MAX", "LEV_MAX", "MU_MAX", "build_fast", "fast_eval", "fast_eval_batch",
           "fast_reason"]

MU_MAX = 256    # membership slots of one system: each input set, its complement, 1 and 0
LEV_MAX = 128   # level slots of one system: each output set, all outputs together, and one more
ACT_MAX = 32    # sets not zero on one interval between an output's breakpoints

# The fast block, offsets relative to its start.  Header:
(_F_NOUT, _F_NLEV, _F_NMU, _F_PIV0, _F_NPIV, _F_PSTART, _F_NALW, _F_ALW, _F_REC, _F_NOT,
 _F_PLIN, _F_MFS) = range(12)
_F_OUT = 12     # then the offset of each output's block
# * rule records, ``rec`` floats each: [connection (1 AND), weight, one membership slot per
#   input, one level slot per output].  AND rules whose antecedent on the pivot input names
#   a set are grouped by that set (``n_pivot + 1`` starts at _F_PSTART, counted in records
#   from the record after them); every other rule is one of the ``n_always`` records at
#   _F_ALW.  Membership slots: each input set (``mu``), its complement (``n_mu + j``), then
#   1 and 0 (a don't-care under AND and under OR).  Level slots: each output set, then one
#   that no output reads (no consequent).
# * where every input set is piecewise linear (_F_PLIN), each set as a trapezoid
#   ``(a, b, c, d)`` at _F_MFS (a ``trimf`` as ``(a, b, b, c)``, the same values).
# * an output's block: [G, grid y_0..y_(G-1), entry starts s_0..s_(G-1), entries
#   (level slot, va, vb)...] for the G - 1 intervals between its breakpoints.
_O_G, _O_GRID = 0, 1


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


def _pivot(fis) -> int:
    """The input whose sets split the AND rules best: the most rules naming one of its
    sets, then the most sets."""
    def score(i):
        named = sum(1 for r in fis.rules if r.connection == 1 and r.antecedent[i] > 0)
        return (named, len(fis.inputs[i].mfs), -i)
    return max(range(len(fis.inputs)), key=score)


def build_fast(fis) -> np.ndarray:
    """The fast block of ``fis`` (layout above); call only where :func:`fast_reason` is None."""
    nin, nout = len(fis.inputs), len(fis.outputs)
    vstart = np.cumsum([0] + [len(v.mfs) for v in fis.inputs])
    nmu = int(vstart[-1])
    nlev = sum(len(v.mfs) for v in fis.outputs)
    lbase = np.cumsum([0] + [len(v.mfs) for v in fis.outputs])
    piv = _pivot(fis)
    one, zero = 2 * nmu, 2 * nmu + 1

    def record(r):
        dont = one if r.connection == 1 else zero
        ants = [dont if k == 0 else (vstart[i] + k - 1 if k > 0 else nmu + vstart[i] - k - 1)
                for i, k in enumerate(r.antecedent)]
        levs = [lbase[o] + k - 1 if k > 0 else nlev for o, k in enumerate(r.consequent)]
        return [float(r.connection == 1), float(r.weight)] + [float(v) for v in ants + levs]

    groups: list[list[list[float]]] = [[] for _ in fis.inputs[piv].mfs]
    always = []
    for r in fis.rules:
        if r.connection == 1 and r.antecedent[piv] > 0:
            groups[r.antecedent[piv] - 1].append(record(r))
        else:
            always.append(record(r))
    rec = 2 + nin + nout
    pstart = np.cumsum([0] + [len(g) for g in groups]).astype(float)
    recs = np.array([x for g in groups for rr in g for x in rr] + [x for rr in always for x in rr],
                    dtype=float)
    plin = all(MF_CODES[m.type] in (0, 1) for v in fis.inputs for m in v.mfs)
    mfs = np.array([x for v in fis.inputs for m in v.mfs for x in _trapezoid(m)] if plin else [],
                   dtype=float)
    has_not = any(k < 0 for r in fis.rules for k in r.antecedent)
    head = np.zeros(_F_OUT + nout)
    head[[_F_NOUT, _F_NLEV, _F_NMU, _F_PIV0, _F_NPIV, _F_NALW, _F_REC, _F_NOT, _F_PLIN]] = [
        nout, nlev, nmu, vstart[piv], len(groups), len(always), rec, float(has_not), float(plin)]
    off = head.size
    head[_F_PSTART] = off
    head[_F_ALW] = off + pstart.size + rec * int(pstart[-1])
    off += pstart.size + recs.size
    head[_F_MFS] = off
    off += mfs.size
    blocks = [pstart, recs, mfs]
    for o, v in enumerate(fis.outputs):
        grid, rows = _intervals(v)
        g = len(grid)
        starts = np.cumsum([0] + [len(r) for r in rows]).astype(float)
        ent = np.array([x for r in rows for (k, va, vb) in r for x in (lbase[o] + k, va, vb)],
                       dtype=float)
        blk = np.concatenate([[float(g)], np.array(grid, dtype=float), starts, ent])
        head[_F_OUT + o] = float(off)
        blocks.append(blk)
        off += blk.size
    return np.concatenate([head] + blocks)


# ------------------------------------------------------------------ compiled evaluation
@njit(cache=True, error_model="numpy", inline="always")
def _piece(ya, yb, fa, fb):
    """Area and moment of the line from ``(ya, fa)`` to ``(yb, fb)``."""
    w = yb - ya
    return 0.5 * w * (fa + fb), w / 6.0 * (fa * (2.0 * ya + yb) + fb * (ya + 2.0 * yb))


@njit(cache=True, error_model="numpy", inline="always")
def _one(y0, y1, va, vb, lev):
    """Area and moment of ``min(lev, line)`` on ``[y0, y1]``, the line from ``va`` to ``vb``."""
    fa = min(lev, va)
    fb = min(lev, vb)
    if (va - lev) * (vb - lev) < 0.0:
        yc = y0 + (lev - va) / (vb - va) * (y1 - y0)
        a1, m1 = _piece(y0, yc, fa, lev)
        a2, m2 = _piece(yc, y1, lev, fb)
        return a1 + a2, m1 + m2
    return _piece(y0, y1, fa, fb)


@njit(cache=True, error_model="numpy", inline="always")
def _max2(ya, yb, f1a, f1b, f2a, f2b):
    """Area and moment of the larger of two lines on ``[ya, yb]`` (values at the ends)."""
    da = f1a - f2a
    db = f1b - f2b
    if da * db < 0.0:
        s = da / (da - db)
        yc = ya + (yb - ya) * s
        gc = f1a + (f1b - f1a) * s
        a1, m1 = _piece(ya, yc, max(f1a, f2a), gc)
        a2, m2 = _piece(yc, yb, gc, max(f1b, f2b))
        return a1 + a2, m1 + m2
    return _piece(ya, yb, max(f1a, f2a), max(f1b, f2b))


@njit(cache=True, error_model="numpy", inline="always")
def _two(y0, y1, va1, vb1, l1, va2, vb2, l2):
    """Area and moment of ``max(min(l1, line1), min(l2, line2))`` on ``[y0, y1]``: split
    where each line meets its level, then the larger of two lines on each piece."""
    t1 = (l1 - va1) / (vb1 - va1) if (va1 - l1) * (vb1 - l1) < 0.0 else 1.0
    t2 = (l2 - va2) / (vb2 - va2) if (va2 - l2) * (vb2 - l2) < 0.0 else 1.0
    if t2 < t1:
        t1, t2 = t2, t1
    w = y1 - y0
    d1 = vb1 - va1
    d2 = vb2 - va2
    f1a = min(l1, va1)
    f2a = min(l2, va2)
    area = 0.0
    mom = 0.0
    ya = y0
    if t1 < 1.0:
        yb = y0 + w * t1
        f1b = min(l1, va1 + d1 * t1)
        f2b = min(l2, va2 + d2 * t1)
        a, m = _max2(ya, yb, f1a, f1b, f2a, f2b)
        area += a
        mom += m
        ya, f1a, f2a = yb, f1b, f2b
        if t2 < 1.0 and t2 > t1:
            yb = y0 + w * t2
            f1b = min(l1, va1 + d1 * t2)
            f2b = min(l2, va2 + d2 * t2)
            a, m = _max2(ya, yb, f1a, f1b, f2a, f2b)
            area += a
            mom += m
            ya, f1a, f2a = yb, f1b, f2b
    a, m = _max2(ya, y1, f1a, min(l1, vb1), f2a, min(l2, vb2))
    return area + a, mom + m


@njit(cache=True, error_model="numpy", inline="always")
def _envelope(ya, yb, fs, ft, m):
    """Area and moment of the upper envelope of ``m`` lines on ``[ya, yb]`` (line ``k``
    from ``fs[k]`` at ``ya`` to ``ft[k]`` at ``yb``): from the left end, follow the largest
    line until the first line rising faster overtakes it.  Each switch goes to a line with
    a larger ``ft``, so there are at most ``m - 1``."""
    cur = 0
    for k in range(1, m):
        if fs[k] > fs[cur] or (fs[k] == fs[cur] and ft[k] > ft[cur]):
            cur = k
    area = 0.0
    mom = 0.0
    sa = 0.0
    w = yb - ya
    ys = ya
    gs = fs[cur]
    for _ in range(m):
        best = 1.0
        nxt = -1
        for k in range(m):
            if ft[k] > ft[cur]:
                num = fs[cur] - fs[k]
                s = num / (num + (ft[k] - ft[cur])) if num > 0.0 else 0.0
                s = min(max(s, sa), 1.0)
                if s < best or (s == best and nxt >= 0 and ft[k] > ft[nxt]):
                    best = s
                    nxt = k
        if nxt < 0:
            break
        ye = ya + w * best
        ge = fs[cur] + (ft[cur] - fs[cur]) * best
        a, mo = _piece(ys, ye, gs, ge)
        area += a
        mom += mo
        sa = best
        ys = ye
        cur = nxt
        gs = fs[cur] + (ft[cur] - fs[cur]) * best
    a, mo = _piece(ys, yb, gs, ft[cur])
    return area + a, mom + mo


@njit(cache=True, error_model="numpy", _nrt=False)
def _many(y0, y1, va, vb, lv, m, cut, fs, ft):
    """Area and moment of ``max_k min(lv[k], line_k)`` on ``[y0, y1]`` (``m >= 3`` sets)."""
    nc = 0
    for k in range(m):
        if (va[k] - lv[k]) * (vb[k] - lv[k]) < 0.0:
            c = (lv[k] - va[k]) / (vb[k] - va[k])
            j = nc - 1                   # insertion into the sorted cuts
            while j >= 0 and cut[j] > c:
                cut[j + 1] = cut[j]
                j -= 1
            cut[j + 1] = c
            nc += 1
    area = 0.0
    mom = 0.0
    ta = 0.0
    w = y1 - y0
    ya = y0
    for i in range(nc + 1):
        tb = cut[i] if i < nc else 1.0
        if not tb > ta:
            continue
        yb = y0 + w * tb if i < nc else y1
        for k in range(m):
            d = vb[k] - va[k]
            fs[k] = min(lv[k], va[k] + d * ta)
            ft[k] = min(lv[k], va[k] + d * tb if i < nc else vb[k])
        a, mo = _envelope(ya, yb, fs, ft, m)
        area += a
        mom += mo
        ta = tb
        ya = yb
    return area, mom


@njit(cache=True, error_model="numpy", inline="always")
def _trap(a, b, c, d, x):
    """:func:`.membership.pl_value` of a trapmf (a trimf as ``(a, b, b, c)``: the same values)."""
    if x < a or x > d:
        return 0.0
    if x < b:
        return (x - a) / (b - a)
    if x <= c:
        return 1.0
    if x < d:
        return (d - x) / (d - c)
    return 1.0 if c == d else 0.0


@njit(cache=True, error_model="numpy", inline="always")
def _memberships(p, fo, go, x, mu):
    """Input memberships (as :func:`.kernel.fis_firing`), their complements (NOT
    antecedents), then 1 and 0 (don't-cares under AND and OR) into ``mu``."""
    nin = int(p[fo + H_NIN])
    rng = fo + int(p[fo + H_RANGES])
    vst = fo + int(p[fo + H_VSTART])
    clip = p[fo + H_CLIP] > 0
    plin = p[go + _F_PLIN] > 0.0
    mfs = go + int(p[go + _F_MFS])
    mft = fo + int(p[fo + H_MFTYPE])
    mfp = fo + int(p[fo + H_MFPAR])
    for i in range(nin):
        xi = x[i]
        if clip:
            xi = min(max(xi, p[rng + 2 * i]), p[rng + 2 * i + 1])
        j0 = int(p[vst + i])
        j1 = int(p[vst + i + 1])
        if plin:
            for j in range(j0, j1):
                q = mfs + 4 * j
                mu[j] = _trap(p[q], p[q + 1], p[q + 2], p[q + 3], xi)
        else:
            for j in range(j0, j1):
                code = int(p[mft + j])
                off = mfp + 4 * j
                if code <= 1:
                    mu[j] = pl_value(code, p[off], p[off + 1], p[off + 2], p[off + 3], xi)
                else:
                    mu[j] = mf_value(code, p, off, xi)
    nmu = int(p[go + _F_NMU])
    if p[go + _F_NOT] > 0.0:
        for j in range(nmu):
            mu[nmu + j] = 1.0 - mu[j]
    mu[2 * nmu] = 1.0
    mu[2 * nmu + 1] = 0.0


@njit(cache=True, error_model="numpy", inline="always")
def _fire(p, fo, go, mu, lev):
    """Each output set's level: the largest firing strength (weight included) of the rules
    naming it.  An AND rule whose pivot set is zero fires at zero and is skipped.  The
    general kernel's arithmetic: ``1 min m0 min m1 ...`` or ``1 * m0 * m1 ...`` in input
    order (``min(m0, m1)`` and ``m0 * m1`` with two inputs: the same values)."""
    nin = int(p[fo + H_NIN])
    nout = int(p[fo + H_NOUT])
    andm = int(p[fo + H_AND])
    orm = int(p[fo + H_OR])
    for j in range(int(p[go + _F_NLEV]) + 1):
        lev[j] = 0.0
    rec = int(p[go + _F_REC])
    ps = go + int(p[go + _F_PSTART])
    piv0 = int(p[go + _F_PIV0])
    npiv = int(p[go + _F_NPIV])
    first = ps + npiv + 1
    if nin == 2 and nout == 1:
        for jj in range(npiv):
            if mu[piv0 + jj] > 0.0:
                for q in range(first + rec * int(p[ps + jj]), first + rec * int(p[ps + jj + 1]),
                               rec):
                    m0 = mu[int(p[q + 2])]
                    m1 = mu[int(p[q + 3])]
                    a = p[q + 1] * (min(m0, m1) if andm == AND_MIN else m0 * m1)
                    c = int(p[q + 4])
                    lev[c] = max(lev[c], a)
    else:
        for jj in range(npiv):
            if mu[piv0 + jj] > 0.0:
                for q in range(first + rec * int(p[ps + jj]), first + rec * int(p[ps + jj + 1]),
                               rec):
                    acc = 1.0
                    for i in range(nin):
                        m = mu[int(p[q + 2 + i])]
                        acc = min(acc, m) if andm == AND_MIN else acc * m
                    a = p[q + 1] * acc
                    for o in range(nout):
                        c = int(p[q + 2 + nin + o])
                        lev[c] = max(lev[c], a)
    q0 = go + int(p[go + _F_ALW])
    for q in range(q0, q0 + rec * int(p[go + _F_NALW]), rec):
        is_and = p[q] > 0.5
        acc = 1.0 if is_and else 0.0
        for i in range(nin):
            m = mu[int(p[q + 2 + i])]
            if is_and:
                acc = min(acc, m) if andm == AND_MIN else acc * m
            else:
                acc = max(acc, m) if orm == OR_MAX else acc + m - acc * m
        a = p[q + 1] * acc
        for o in range(nout):
            c = int(p[q + 2 + nin + o])
            lev[c] = max(lev[c], a)


@njit(cache=True, error_model="numpy", inline="always")
def _centroid(p, go, o, lev, va, vb, lv, fs, ft, cut):
    """Moment and area of output ``o``'s aggregate, interval by interval."""
    ob = go + int(p[go + _F_OUT + o])
    g = int(p[ob + _O_G])
    grid = ob + _O_GRID
    starts = grid + g
    ent = starts + g
    area = 0.0
    mom = 0.0
    for j in range(g - 1):
        m = 0
        for q in range(ent + 3 * int(p[starts + j]), ent + 3 * int(p[starts + j + 1]), 3):
            lk = lev[int(p[q])]
            if lk > 0.0:
                va[m] = p[q + 1]
                vb[m] = p[q + 2]
                lv[m] = lk
                m += 1
        if m == 0:
            continue
        if m == 1:
            a1, m1 = _one(p[grid + j], p[grid + j + 1], va[0], vb[0], lv[0])
        elif m == 2:
            a1, m1 = _two(p[grid + j], p[grid + j + 1], va[0], vb[0], lv[0], va[1], vb[1], lv[1])
        else:
            a1, m1 = _many(p[grid + j], p[grid + j + 1], va, vb, lv, m, cut, fs, ft)
        area += a1
        mom += m1
    return mom, area


@njit(cache=True, error_model="numpy", _nrt=False)  # no allocation: no reference counting
def fast_eval(p, fo, go, x, out):
    """Evaluate the system packed at ``p[fo:]`` with its fast block at ``p[go:]`` for the
    input ``x``; writes the outputs into ``out`` and returns the no-fire bit mask."""
    mu = stack_empty(MU_MAX)
    lev = stack_empty(LEV_MAX)
    va = stack_empty(ACT_MAX)
    vb = stack_empty(ACT_MAX)
    lv = stack_empty(ACT_MAX)
    fs = stack_empty(ACT_MAX)
    ft = stack_empty(ACT_MAX)
    cut = stack_empty(ACT_MAX)
    _memberships(p, fo, go, x, mu)
    _fire(p, fo, go, mu, lev)
    mask = 0
    for o in range(int(p[fo + H_NOUT])):
        mom, area = _centroid(p, go, o, lev, va, vb, lv, fs, ft, cut)
        if area > 0.0:
            out[o] = mom / area
        else:
            out[o] = p[fo + int(p[fo + H_DEFAULT]) + o]
            mask |= 1 << o
    return mask


@njit(cache=True, error_model="numpy")
def fast_eval_batch(p, go, x, out, nofire):
    """Rows of ``x (N, n_in)`` into ``out (N, n_out)`` by :func:`fast_eval` (system at
    ``p[0:]``, fast block at ``p[go:]``); ``nofire (N,)`` gets the masks."""
    for i in range(x.shape[0]):
        nofire[i] = fast_eval(p, 0, go, x[i], out[i])


# codes this module relies on (checked where the block is built)
assert AGG_MAX == 0 and DF_CENTROID == 0 and IMP_MIN == 0
