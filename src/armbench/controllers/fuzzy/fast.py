"""The max-min fast path: exact centroids of max-min Mamdani systems with no allocation.

It applies to a system (:attr:`FIS.fast_path <armbench.controllers.fuzzy.FIS.fast_path>`)
whose every output is defuzzified by the centroid in ``mode = "exact"``, with min
implication and max aggregation, piecewise-linear output sets (``trimf``, ``trapmf``,
``linsmf``, ``linzmf``, vertical edges included) and no NOT consequent; the rules' AND and
OR methods, weights, don't-cares, NOT antecedents and input shapes are the general
kernel's (:func:`.kernel.fis_firing`), so any of them may be used.  What does not depend
on the input is computed once (:func:`.fast_build.build_fast`, with the packed layout).
For an input (:func:`fast_eval`): the memberships and each rule's firing strength
(weight included), and per output set its level, the largest strength of the rules that
name it (max aggregation of min-implied sets: the clipped set is ``min(level, mu)``).
Then, interval by interval, the aggregate ``max_k min(level_k, line_k)`` of the sets
that fired there is split where a set meets its level and where the largest set changes
(the crossing of two lines, found by walking from the left end: the line that overtakes
first, of those rising faster); on each piece it is one line, whose area and moment
``(b - a)(fa + fb)/2`` and ``(b - a)(fa (2a + b) + fb (a + 2b))/6`` are exact.  No
sampling and no allocation: scratch lives on the stack (:mod:`.stack`), so the law built
on it (:func:`.law.fuzzy_fast_law`) is compiled without reference counting.  Where no
rule fires for an output, or the aggregate has no area inside the universe, the output
is the system's no-fire value and its bit is set in the returned mask (the general kernel's).
"""

from __future__ import annotations

from numba import njit

from .membership import mf_value, pl_value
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

__all__ = ["ACT_MAX", "LEV_MAX", "MU_MAX", "fast_eval", "fast_eval_batch"]

# slots of one system: memberships (each input set, its complement, 1 and 0), levels (each
# output set, and one more) and the sets not zero on one interval between breakpoints
MU_MAX, LEV_MAX, ACT_MAX = 256, 128, 32

# The fast block's header (offsets from its start), then each output block's offset:
(_F_NOUT, _F_NLEV, _F_NMU, _F_PIV0, _F_N0, _F_PIV1, _F_N1, _F_CELLS, _F_NALW, _F_ALW, _F_REC,
 _F_NOT, _F_PLIN, _F_MFS, _F_OUT) = range(15)
_O_G, _O_GRID = 0, 1


@njit(cache=True, error_model="numpy", inline="always")
def _at(p, i):
    return max(int(p[i]), 0)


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
    """Area and moment of ``max(min(l1, line1), min(l2, line2))`` on ``[y0, y1]``."""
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
    """Input memberships, their complements (NOT), then 1 and 0 (don't-cares) into ``mu``."""
    nin = _at(p, fo + H_NIN)
    rng = fo + _at(p, fo + H_RANGES)
    vst = fo + _at(p, fo + H_VSTART)
    clip = p[fo + H_CLIP] > 0
    nmu = _at(p, go + _F_NMU)
    if p[go + _F_PLIN] > 0.0:
        mfs = go + _at(p, go + _F_MFS)
        for i in range(nin):
            xi = x[i]
            if clip:
                xi = min(max(xi, p[rng + 2 * i]), p[rng + 2 * i + 1])
            for j in range(_at(p, vst + i), _at(p, vst + i + 1)):
                q = mfs + 4 * j
                v = _trap(p[q], p[q + 1], p[q + 2], p[q + 3], xi)
                mu[j] = v
                if v > 1.0:     # never: an exit LLVM does not vectorise (gathers, for a few sets)
                    break
    else:
        mft = fo + _at(p, fo + H_MFTYPE)
        mfp = fo + _at(p, fo + H_MFPAR)
        for i in range(nin):
            xi = x[i]
            if clip:
                xi = min(max(xi, p[rng + 2 * i]), p[rng + 2 * i + 1])
            for j in range(_at(p, vst + i), _at(p, vst + i + 1)):
                code = int(p[mft + j])
                off = mfp + 4 * j
                if code <= 1:
                    mu[j] = pl_value(code, p[off], p[off + 1], p[off + 2], p[off + 3], xi)
                else:
                    mu[j] = mf_value(code, p, off, xi)
    if p[go + _F_NOT] > 0.0:
        for j in range(nmu):
            mu[nmu + j] = 1.0 - mu[j]
    mu[2 * nmu] = 1.0
    mu[2 * nmu + 1] = 0.0


@njit(cache=True, error_model="numpy", inline="always")
def _fire(p, fo, go, mu, lev):
    """Each output set's level: the largest firing strength (weight included) of the rules
    naming it, with the general kernel's arithmetic (``1 min m0 min m1 ...`` or
    ``1 * m0 * m1 ...`` in input order; with two inputs ``min(m0, m1)`` and ``m0 * m1``,
    the same values)."""
    nin = _at(p, fo + H_NIN)
    nout = _at(p, fo + H_NOUT)
    andm = int(p[fo + H_AND])
    orm = int(p[fo + H_OR])
    for j in range(_at(p, go + _F_NLEV) + 1):
        lev[j] = 0.0
    rec = _at(p, go + _F_REC)
    cs = go + _at(p, go + _F_CELLS)
    piv0 = _at(p, go + _F_PIV0)
    piv1 = _at(p, go + _F_PIV1)
    n0 = _at(p, go + _F_N0)
    n1 = _at(p, go + _F_N1)
    first = cs + n0 * n1 + 1
    for j0 in range(n0):
        m0 = mu[piv0 + j0]
        if not m0 > 0.0:
            continue
        for j1 in range(n1):
            m1 = mu[piv1 + j1]
            if not m1 > 0.0:
                continue
            c0 = cs + j0 * n1 + j1
            r0 = _at(p, c0)
            r1 = _at(p, c0 + 1)
            if nin == 2 and nout == 1:      # the antecedents are the pivots' sets
                acc = min(m0, m1) if andm == AND_MIN else m0 * m1
                for r in range(r0, r1):
                    q = first + 5 * r
                    c = _at(p, q + 4)
                    lev[c] = max(lev[c], p[q + 1] * acc)
            else:
                for r in range(r0, r1):
                    q = first + rec * r
                    acc = 1.0
                    for i in range(nin):
                        m = mu[_at(p, q + 2 + i)]
                        acc = min(acc, m) if andm == AND_MIN else acc * m
                    a = p[q + 1] * acc
                    for o in range(nout):
                        c = _at(p, q + 2 + nin + o)
                        lev[c] = max(lev[c], a)
    qa = go + _at(p, go + _F_ALW)
    for r in range(_at(p, go + _F_NALW)):
        q = qa + rec * r
        is_and = p[q] > 0.5
        acc = 1.0 if is_and else 0.0
        for i in range(nin):
            m = mu[_at(p, q + 2 + i)]
            if is_and:
                acc = min(acc, m) if andm == AND_MIN else acc * m
            else:
                acc = max(acc, m) if orm == OR_MAX else acc + m - acc * m
        a = p[q + 1] * acc
        for o in range(nout):
            c = _at(p, q + 2 + nin + o)
            lev[c] = max(lev[c], a)


@njit(cache=True, error_model="numpy", inline="always")
def _centroid(p, go, o, lev, va, vb, lv, fs, ft, cut):
    """Moment and area of output ``o``'s aggregate, interval by interval."""
    ob = go + _at(p, go + _F_OUT + o)
    g = _at(p, ob + _O_G)
    grid = ob + _O_GRID
    starts = grid + g
    ent = starts + g
    area = 0.0
    mom = 0.0
    for j in range(g - 1):
        m = 0
        for e in range(_at(p, starts + j), _at(p, starts + j + 1)):
            q = ent + 3 * e
            lk = lev[_at(p, q)]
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
    fo = max(fo, 0)
    go = max(go, 0)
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
    for o in range(_at(p, fo + H_NOUT)):
        mom, area = _centroid(p, go, o, lev, va, vb, lv, fs, ft, cut)
        if area > 0.0:
            out[o] = mom / area
        else:
            out[o] = p[fo + _at(p, fo + H_DEFAULT) + o]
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
