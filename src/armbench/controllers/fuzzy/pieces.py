"""The pieces of an aggregate: breakpoints, per-term shapes, linear pieces (:mod:`.defuzz`)."""

from __future__ import annotations

import numpy as np
from numba import njit

from .levels import smooth_level_points
from .packed import (
    AGG_MAX,
    AGG_SUM,
    H_MFPAR,
    H_MFTYPE,
    H_VSTART,
    IMP_MIN,
    _implied,
    _isort,
    _output_setup,
    _term_at,
)

__all__ = ["_breakpoints", "_combine", "_gather", "_linear_pieces", "_with_crossings",
           "clip_points"]



@njit(cache=True, error_model="numpy", inline="always")
def _widths(pts, n, lo, hi, c, w, left, right):
    """Append ``c - k w`` (if ``left``) and ``c + k w`` (if ``right``), k = 1, 3, 6, 12,
    where inside the range; returns the new count."""
    for k in (1.0, 3.0, 6.0, 12.0):
        for side, on in ((-1.0, left), (1.0, right)):
            y = c + side * k * w
            if on > 0.0 and lo < y < hi:
                pts[n] = y
                n += 1
    return n


@njit(cache=True, error_model="numpy", inline="always")
def clip_points(flat, off, code, sign, level, lo, hi, pts, n):
    """Append where a piecewise-linear set (trimf code 0, trapmf code 1, parameters at
    ``flat[off:]``) meets its clip ``level`` under min implication (``1 - level`` for a
    NOT consequent), inside the range; returns the new count."""
    m = level if sign > 0 else 1.0 - level
    if 0.0 < m < 1.0:
        nv = 3 if code == 0 else 4
        a, b = flat[off], flat[off + 1]
        if b > a:
            y = a + m * (b - a)
            if lo < y < hi:
                pts[n] = y
                n += 1
        c, d = flat[off + nv - 2], flat[off + nv - 1]
        if d > c:
            y = d - m * (d - c)
            if lo < y < hi:
                pts[n] = y
                n += 1
    return n


@njit(cache=True, error_model="numpy")
def _breakpoints(flat, o, tk, ts, tl, nt):
    """Sorted points inside which every implied set of output ``o`` is smooth: the range
    ends, every parameter of the sets' functions inside the range (with the midpoints of
    z, s and pi shapes) and, for min implication, the points where a set meets its clip
    level (:func:`clip_points`, :func:`smooth_level_points`)."""
    var, lo, hi, imp, agg = _output_setup(flat, o)
    start = int(flat[int(flat[H_VSTART]) + var])
    mft = int(flat[H_MFTYPE])
    mfp = int(flat[H_MFPAR])
    pts = np.empty(2 + 32 * max(nt, 1))
    n = 0
    pts[n] = lo
    pts[n + 1] = hi
    n = 2
    for j in range(nt):
        idx = start + int(tk[j])
        code = int(flat[mft + idx])
        off = mfp + 4 * idx
        for v in range(4):
            vv = flat[off + v]
            if lo < vv < hi:
                pts[n] = vv
                n += 1
        if code == 6 or code == 7 or code == 10:
            for v in range(0, 4, 2):
                vv = 0.5 * (flat[off + v] + flat[off + v + 1])
                if lo < vv < hi:
                    pts[n] = vv
                    n += 1
        if code == 2 or code == 4 or code == 5:   # one centre: gaussmf/gbellmf (p1, p2), sigmf p1
            c = flat[off + 1] if code != 4 else flat[off + 2]
            if lo < c < hi:
                pts[n] = c
                n += 1
        # smooth shapes: points 1, 3, 6 and 12 widths from each centre, so the quadrature
        # and the search for maxima see a narrow set however wide the range
        if code == 2:
            n = _widths(pts, n, lo, hi, flat[off + 1], abs(flat[off]), 1.0, 1.0)
        elif code == 3:
            n = _widths(pts, n, lo, hi, flat[off + 1], abs(flat[off]), 1.0, 0.0)
            n = _widths(pts, n, lo, hi, flat[off + 3], abs(flat[off + 2]), 0.0, 1.0)
        elif code == 4:
            n = _widths(pts, n, lo, hi, flat[off + 2], abs(flat[off]), 1.0, 1.0)
        elif code == 5 and flat[off] != 0.0:
            n = _widths(pts, n, lo, hi, flat[off + 1], 1.0 / abs(flat[off]), 1.0, 1.0)
        elif (code == 8 or code == 9) and flat[off] != 0.0 and flat[off + 2] != 0.0:
            n = _widths(pts, n, lo, hi, flat[off + 1], 1.0 / abs(flat[off]), 1.0, 1.0)
            n = _widths(pts, n, lo, hi, flat[off + 3], 1.0 / abs(flat[off + 2]), 1.0, 1.0)
        if imp == IMP_MIN:
            if code <= 1:
                n = clip_points(flat, off, code, ts[j], tl[j], lo, hi, pts, n)
            else:
                n = smooth_level_points(flat, off, code, ts[j], tl[j], lo, hi, pts, n)
    _isort(pts, n)
    return pts[:n]


@njit(cache=True, error_model="numpy", inline="always")
def _top(flat, var, tk, ts, tl, nt, imp, y, vals):
    """The implied sets' values at ``y`` into ``vals``; the first set of the largest
    positive value (-1 where all are zero)."""
    best = -1
    bv = 0.0
    for j in range(nt):
        v = _implied(flat, var, tk[j], ts[j], tl[j], imp, y)
        vals[j] = v
        if v > bv:
            bv = v
            best = j
    return best


@njit(cache=True, error_model="numpy")
def _with_crossings(flat, var, tk, ts, tl, nt, imp, bp):
    """``bp`` with the points where the largest implied set changes (max aggregation):
    there the aggregate has a kink, where two sets cross or where one crosses another's
    clip level.  Each breakpoint interval is sampled at 8 equal steps; where the set on
    top at one sample is not the one on top at the next, the difference of the two is
    bisected to rounding (it changes sign between the samples).  Returns the sorted
    points."""
    per = 8
    nb = bp.shape[0]
    out = np.empty(nb + max(nb - 1, 0) * per)
    n = 0
    for i in range(nb):
        out[n] = bp[i]
        n += 1
    va = np.empty(max(nt, 1))
    vb = np.empty(max(nt, 1))
    for i in range(nb - 1):
        a = bp[i]
        w = bp[i + 1] - a
        if not w > 0.0:
            continue
        ya = a
        pa = _top(flat, var, tk, ts, tl, nt, imp, ya, va)
        for k in range(1, per + 1):
            yb = a + w * k / per if k < per else bp[i + 1]
            pb = _top(flat, var, tk, ts, tl, nt, imp, yb, vb)
            if pa >= 0 and pb >= 0 and pa != pb:
                d1 = va[pa] - va[pb]
                d2 = vb[pa] - vb[pb]
                if d1 == 0.0:
                    y = ya
                elif d2 == 0.0:
                    y = yb
                else:
                    u = ya
                    v = yb
                    for _ in range(200):
                        mid = 0.5 * (u + v)
                        if not (u < mid < v):
                            break
                        dm = (_implied(flat, var, tk[pa], ts[pa], tl[pa], imp, mid)
                              - _implied(flat, var, tk[pb], ts[pb], tl[pb], imp, mid))
                        if dm == 0.0:
                            u = v = mid
                            break
                        if dm > 0.0:
                            u = mid
                        else:
                            v = mid
                    y = 0.5 * (u + v)
                if a < y < bp[i + 1]:
                    out[n] = y
                    n += 1
            ya = yb
            pa = pb
            for j in range(nt):
                va[j] = vb[j]
    _isort(out, n)
    return out[:n]


@njit(cache=True, error_model="numpy")
def _gather(flat, o, tk, ts, tl, nt):
    """Per-term shape, sign and level: ``[code, a, b, c, d, sign, level] * nt``."""
    var = _output_setup(flat, o)[0]
    start = int(flat[int(flat[H_VSTART]) + var])
    mft = int(flat[H_MFTYPE])
    mfp = int(flat[H_MFPAR])
    tp = np.empty(7 * max(nt, 1))
    for j in range(nt):
        idx = start + int(tk[j])
        tp[7 * j] = flat[mft + idx]
        for v in range(4):
            tp[7 * j + 1 + v] = flat[mfp + 4 * idx + v]
        tp[7 * j + 5] = ts[j]
        tp[7 * j + 6] = tl[j]
    return tp


@njit(cache=True, error_model="numpy")
def _combine(vals, nt, agg):
    g = 0.0
    for p in range(nt):
        v = vals[p]
        if agg == AGG_MAX:
            if v > g:
                g = v
        elif agg == AGG_SUM:
            g += v
        else:
            g = g + v - g * v
    return g


@njit(cache=True, error_model="numpy")
def _linear_pieces(flat, o, tk, ts, tl, nt):
    """The pieces on which every implied set of output ``o`` is linear: ``(s, t, vs, vt)``
    with each set's one-sided limits ``vs[k, p]`` at ``s[k]`` and ``vt[k, p]`` at ``t[k]``.

    Pieces lie between breakpoints and, for max aggregation, the crossings between sets,
    so the aggregate is linear on each (max, sum) or a polynomial of the sets (probor).
    The limits come from two interior points of each breakpoint interval, so a jump at a
    vertical edge never leaks into the neighbouring interval.
    """
    var, lo, hi, imp, agg = _output_setup(flat, o)
    pts = _breakpoints(flat, o, tk, ts, tl, nt)
    tp = _gather(flat, o, tk, ts, tl, nt)
    fa = np.empty(nt)
    fb = np.empty(nt)
    cut = np.empty(2 + nt * (nt - 1) // 2)
    cap = max(pts.shape[0] - 1, 1) * (cut.shape[0] - 1)
    ps = np.empty(cap)
    pt = np.empty(cap)
    vs = np.empty((cap, nt))
    vt = np.empty((cap, nt))
    n = 0
    for i in range(pts.shape[0] - 1):
        a = pts[i]
        b = pts[i + 1]
        w = b - a
        if not w > 0.0:
            continue
        for p in range(nt):
            f1 = _term_at(tp, p, imp, a + w / 3.0)
            f2 = _term_at(tp, p, imp, a + 2.0 * w / 3.0)
            fa[p] = 2.0 * f1 - f2
            fb[p] = 2.0 * f2 - f1
        nc = 0
        cut[nc] = a
        nc += 1
        if agg == AGG_MAX:
            for p in range(nt):
                for q in range(p + 1, nt):
                    da = fa[p] - fa[q]
                    db = fb[p] - fb[q]
                    if da * db < 0.0:
                        cut[nc] = a + w * da / (da - db)
                        nc += 1
        cut[nc] = b
        nc += 1
        _isort(cut, nc)
        for k in range(nc - 1):
            if not cut[k + 1] > cut[k]:
                continue
            ps[n] = cut[k]
            pt[n] = cut[k + 1]
            us = (cut[k] - a) / w
            ut = (cut[k + 1] - a) / w
            for p in range(nt):
                vs[n, p] = fa[p] + (fb[p] - fa[p]) * us
                vt[n, p] = fa[p] + (fb[p] - fa[p]) * ut
            n += 1
    return ps[:n], pt[:n], vs[:n], vt[:n]
