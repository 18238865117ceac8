"""The pieces of an aggregate: breakpoints, per-term shapes, linear pieces (:mod:`.defuzz`)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .membership import _mf_smooth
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
           "clip_points", "smooth_level_points"]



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


@njit(cache=True, error_model="numpy", inline="always")
def _put(pts, n, y, lo, hi):
    """Append ``y`` where inside the range; returns the new count."""
    if lo < y < hi:
        pts[n] = y
        n += 1
    return n


@njit(cache=True, error_model="numpy", inline="always")
def _smf_at(a, b, m):
    """The point of ``[a, b]`` where ``smf(a, b)`` (rising from 0 to 1) equals ``m``."""
    if m <= 0.5:
        return a + (b - a) * math.sqrt(0.5 * m)
    return b - (b - a) * math.sqrt(0.5 * (1.0 - m))


@njit(cache=True, error_model="numpy")
def _bracketed_levels(code, p0, p1, p2, p3, m, lo, hi, pts, n, cap):
    """Where a sum or product of two sigmoids (dsigmf code 8, psigmf code 9) equals ``m``
    inside the range, at most ``cap`` points: its value minus ``m`` sampled 16 times on
    every interval between the range ends, the centres and 1, 3, 6, 12, 24 and 48 widths
    from each centre (so every crossing not closer than 1/16 of such an interval to
    another is bracketed), each sign change bisected to rounding.  Beyond 48 widths from
    both centres the sigmoids are within ``exp(-48)`` of their limits."""
    grid = np.empty(28)
    g = 0
    grid[g] = lo
    grid[g + 1] = hi
    g = 2
    for c, a in ((p1, p0), (p3, p2)):
        g = _put(grid, g, c, lo, hi)
        if a != 0.0:
            w = 1.0 / abs(a)
            for k in (1.0, 3.0, 6.0, 12.0, 24.0, 48.0):
                g = _put(grid, g, c - k * w, lo, hi)
                g = _put(grid, g, c + k * w, lo, hi)
    _isort(grid, g)
    found = 0
    ya = lo
    fa = _mf_smooth(code, p0, p1, p2, p3, ya) - m
    for i in range(g - 1):
        s = grid[i]
        h = grid[i + 1] - s
        if not h > 0.0:
            continue
        for k in range(1, 17):
            yb = s + h * k / 16.0 if k < 16 else grid[i + 1]
            fb = _mf_smooth(code, p0, p1, p2, p3, yb) - m
            if found < cap:
                if fb == 0.0:
                    if lo < yb < hi:
                        pts[n] = yb
                        n += 1
                        found += 1
                elif fa != 0.0 and (fa < 0.0) != (fb < 0.0):
                    u = ya
                    v = yb
                    fu = fa
                    for _ in range(200):
                        mid = 0.5 * (u + v)
                        if not (u < mid < v):
                            break
                        fm = _mf_smooth(code, p0, p1, p2, p3, mid) - m
                        if fm == 0.0:
                            u = v = mid
                            break
                        if (fm < 0.0) == (fu < 0.0):
                            u = mid
                            fu = fm
                        else:
                            v = mid
                    n = _put(pts, n, 0.5 * (u + v), lo, hi)
                    found += 1
            ya = yb
            fa = fb
    return n


@njit(cache=True, error_model="numpy")
def smooth_level_points(flat, off, code, sign, level, lo, hi, pts, n):
    """Append where a smooth set (codes 2-10, parameters at ``flat[off:]``) meets its clip
    ``level`` under min implication (``1 - level`` for a NOT consequent), inside the
    range; returns the new count.  There ``min(mu, level)`` has a kink, so these points
    are breakpoints of the quadrature.  Solved in closed form on every monotone piece of
    the shape (Gaussian, bell, sigmoid, z/s/pi, both sides of gauss2mf and the middle of
    one whose centres are crossed); dsigmf and psigmf by a bracketed search
    (:func:`_bracketed_levels`).  At most 8 points per set."""
    m = level if sign > 0 else 1.0 - level
    if not 0.0 < m < 1.0:
        return n
    p0 = flat[off]
    p1 = flat[off + 1]
    p2 = flat[off + 2]
    p3 = flat[off + 3]
    if code == 2:                                   # gaussmf [sigma, c]
        r = abs(p0) * math.sqrt(-2.0 * math.log(m))
        n = _put(pts, n, p1 - r, lo, hi)
        n = _put(pts, n, p1 + r, lo, hi)
    elif code == 3:                                 # gauss2mf [s1, c1, s2, c2]
        q2 = -2.0 * math.log(m)
        q = math.sqrt(q2)
        y = p1 - abs(p0) * q                        # left side alone (y < c1, y <= c2)
        if y <= p3:
            n = _put(pts, n, y, lo, hi)
        y = p3 + abs(p2) * q                        # right side alone (y > c2, y >= c1)
        if y >= p1:
            n = _put(pts, n, y, lo, hi)
        if p3 < p1:                                 # c2 < y < c1: both sides, a quadratic
            d = p1 - p3                             # in u = y - c2
            i1 = 1.0 / (p0 * p0)
            i2 = 1.0 / (p2 * p2)
            qa = i1 + i2
            qb = -2.0 * d * i1
            qc = d * d * i1 - q2
            disc = qb * qb - 4.0 * qa * qc
            if disc >= 0.0:
                sq = math.sqrt(disc)
                r1 = (-qb - sq) / (2.0 * qa)
                r2 = (-qb + sq) / (2.0 * qa)
                for u in (r1, r2):
                    if 0.0 < u < d:
                        n = _put(pts, n, p3 + u, lo, hi)
    elif code == 4:                                 # gbellmf [a, b, c]
        if p1 != 0.0:
            r = abs(p0) * (1.0 / m - 1.0) ** (1.0 / (2.0 * p1))
            n = _put(pts, n, p2 - r, lo, hi)
            n = _put(pts, n, p2 + r, lo, hi)
    elif code == 5:                                 # sigmf [a, c]
        if p0 != 0.0:
            n = _put(pts, n, p1 - math.log(1.0 / m - 1.0) / p0, lo, hi)
    elif code == 6:                                 # zmf [a, b] = 1 - smf(a, b)
        n = _put(pts, n, _smf_at(p0, p1, 1.0 - m), lo, hi)
    elif code == 7:                                 # smf [a, b]
        n = _put(pts, n, _smf_at(p0, p1, m), lo, hi)
    elif code == 10:                                # pimf [a, b, c, d] = smf(a, b) zmf(c, d)
        if p1 > p0:
            n = _put(pts, n, _smf_at(p0, p1, m), lo, hi)
        if p3 > p2:
            n = _put(pts, n, _smf_at(p2, p3, 1.0 - m), lo, hi)
    elif code == 8 or code == 9:
        n = _bracketed_levels(code, p0, p1, p2, p3, m, lo, hi, pts, n, 8)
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
