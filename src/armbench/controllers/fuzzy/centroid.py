"""Exact and adaptive centroids of an aggregate (see :mod:`.defuzz` for when each applies)."""

from __future__ import annotations

import numpy as np
from numba import njit

from .packed import (
    AGG_MAX,
    AGG_SUM,
    EXACT_ADAPTIVE,
    H_EXACT,
    H_MFPAR,
    H_MFTYPE,
    H_VSTART,
    IMP_MIN,
    _agg_at,
    _aggregate,
    _isort,
    _output_setup,
    _term_at,
)
from .pieces import _breakpoints, _combine, _linear_pieces, _with_crossings, clip_points

__all__ = ["QUAD_RTOL", "_area_to", "adaptive_centroid", "exact_centroid", "pl_general_centroid"]

QUAD_RTOL = 1e-13

_NGL = 40
_GLX = np.zeros((_NGL + 1, _NGL))
_GLW = np.zeros((_NGL + 1, _NGL))
for _n in range(1, _NGL + 1):
    _x, _w = np.polynomial.legendre.leggauss(_n)
    _GLX[_n, :_n] = _x
    _GLW[_n, :_n] = _w

# Gauss-Kronrod 7/15 on [-1, 1]: Kronrod nodes (positive half, last = 0) and weights;
# the Gauss nodes are every second Kronrod node from the second.
_XGK = np.array([0.991455371120812639206854697526329, 0.949107912342758524526189684047851,
                 0.864864423359769072789712788640926, 0.741531185599394439863864773280788,
                 0.586087235467691130294144845693013, 0.405845151377397166906606412076961,
                 0.207784955007898467600689403773245, 0.0])
_WGK = np.array([0.022935322010529224963732008058970, 0.063092092629978553290700663189204,
                 0.104790010322250183839876322541518, 0.140653259715525918745189590510238,
                 0.169004726639267902826583426598550, 0.190350578064785409913256402421014,
                 0.204432940075298892414161999234649, 0.209482141084727828012999174891714])
_WG = np.array([0.129484966168869693270611432679082, 0.279705391489276667901467771423780,
                0.381830050505118944950369775488975, 0.417959183673469387755102040816327])


@njit(cache=True, error_model="numpy", inline="always")
def exact_centroid(flat, o, tk, ts, tl, nt, pts, extra):
    """Exact centroid moment and area of the aggregate of output ``o`` (piecewise-linear case).

    Breakpoints: the universe ends, every membership vertex inside it, the points where
    a clipped set meets its level, and (max aggregation) the crossings between implied
    sets inside each interval.  Between consecutive breakpoints the aggregate is
    linear, so the trapezoid sums below are exact.  ``pts`` and ``extra`` are scratch
    (sizes in :func:`work_size`).
    """
    var, lo, hi, imp, agg = _output_setup(flat, o)
    start = int(flat[int(flat[H_VSTART]) + var])
    mft = int(flat[H_MFTYPE])
    mfp = int(flat[H_MFPAR])
    # per-term shape, sign and level, gathered once: tp = [code, a, b, c, d, sign, level] * nt
    tp = extra[extra.shape[0] - 7 * nt:]
    n = 0
    pts[n] = lo
    n += 1
    pts[n] = hi
    n += 1
    for j in range(nt):
        idx = start + int(tk[j])
        code = int(flat[mft + idx])
        off = mfp + 4 * idx
        o7 = 7 * j
        tp[o7] = code
        for v in range(4):
            tp[o7 + 1 + v] = flat[off + v]
        tp[o7 + 5] = ts[j]
        tp[o7 + 6] = tl[j]
        nv = 3 if code == 0 else 4
        for v in range(nv):
            vv = flat[off + v]
            if lo < vv < hi:
                pts[n] = vv
                n += 1
        if imp == IMP_MIN:
            n = clip_points(flat, off, code, ts[j], tl[j], lo, hi, pts, n)
    _isort(pts, n)
    # aggregate at the breakpoints; for max aggregation also the crossings between sets
    vals = extra[extra.shape[0] - 7 * nt - n * nt:extra.shape[0] - 7 * nt]
    for i in range(n):
        for p in range(nt):
            vals[i * nt + p] = _term_at(tp, p, imp, pts[i])
    ne = 0
    if agg == AGG_MAX and nt > 1:
        for i in range(n - 1):
            a = pts[i]
            b = pts[i + 1]
            if b <= a:
                continue
            for p in range(nt):
                fap = vals[i * nt + p]
                fbp = vals[(i + 1) * nt + p]
                if fap == 0.0 and fbp == 0.0:
                    continue
                for q in range(p + 1, nt):
                    da = fap - vals[i * nt + q]
                    db = fbp - vals[(i + 1) * nt + q]
                    if da * db < 0.0:
                        extra[ne] = a + (b - a) * da / (da - db)
                        ne += 1
    area = 0.0
    moment = 0.0
    if ne == 0:
        ga = 0.0
        for p in range(nt):
            v = vals[p]
            ga = max(ga, v) if agg == AGG_MAX else ga + v
        for i in range(n - 1):
            a = pts[i]
            b = pts[i + 1]
            gb = 0.0
            for p in range(nt):
                v = vals[(i + 1) * nt + p]
                gb = max(gb, v) if agg == AGG_MAX else gb + v
            w = b - a
            if w > 0.0:
                area += 0.5 * w * (ga + gb)
                moment += w / 6.0 * (2.0 * a * ga + a * gb + b * ga + 2.0 * b * gb)
            ga = gb
        return moment, area
    for i in range(ne):
        pts[n] = extra[i]
        n += 1
    _isort(pts, n)
    ga = _agg_at(tp, nt, imp, agg, pts[0])
    for i in range(n - 1):
        a = pts[i]
        b = pts[i + 1]
        w = b - a
        if w <= 0.0:
            continue
        gb = _agg_at(tp, nt, imp, agg, b)
        area += 0.5 * w * (ga + gb)
        moment += w / 6.0 * (2.0 * a * ga + a * gb + b * ga + 2.0 * b * gb)
        ga = gb
    return moment, area


@njit(cache=True, error_model="numpy")
def pl_general_centroid(flat, o, tk, ts, tl, nt):
    """Moment and area of the aggregate of piecewise-linear sets, exact with vertical
    edges and for probor aggregation: Gauss-Legendre on every linear piece, with enough
    nodes for the aggregate's degree (see the module docstring)."""
    var, lo, hi, imp, agg = _output_setup(flat, o)
    ps, pt, vs, vt = _linear_pieces(flat, o, tk, ts, tl, nt)
    vals = np.empty(nt)
    ngl = min(_NGL, (nt + 3) // 2) if agg != AGG_MAX and agg != AGG_SUM else 2
    area = 0.0
    moment = 0.0
    for k in range(ps.shape[0]):
        s = ps[k]
        h = pt[k] - s
        for g_i in range(ngl):
            u = 0.5 + 0.5 * _GLX[ngl, g_i]
            y = s + h * u
            for p in range(nt):
                vals[p] = vs[k, p] + (vt[k, p] - vs[k, p]) * u
            g = _combine(vals, nt, agg)
            area += 0.5 * h * _GLW[ngl, g_i] * g
            moment += 0.5 * h * _GLW[ngl, g_i] * y * g
    return moment, area


@njit(cache=True, error_model="numpy")
def _gk(flat, var, tk, ts, tl, nt, imp, agg, a, b):
    """Gauss-Kronrod 7/15 on [a, b]: (area, moment, error of area, error of moment)."""
    c = 0.5 * (a + b)
    h = 0.5 * (b - a)
    fc = _aggregate(flat, var, tk, ts, tl, nt, imp, agg, c)
    ka = _WGK[7] * fc
    km = _WGK[7] * fc * c
    ga = _WG[3] * fc
    gm = _WG[3] * fc * c
    for j in range(7):
        y1 = c - h * _XGK[j]
        y2 = c + h * _XGK[j]
        f1 = _aggregate(flat, var, tk, ts, tl, nt, imp, agg, y1)
        f2 = _aggregate(flat, var, tk, ts, tl, nt, imp, agg, y2)
        ka += _WGK[j] * (f1 + f2)
        km += _WGK[j] * (f1 * y1 + f2 * y2)
        if j % 2 == 1:
            ga += _WG[j // 2] * (f1 + f2)
            gm += _WG[j // 2] * (f1 * y1 + f2 * y2)
    return h * ka, h * km, abs(h * (ka - ga)), abs(h * (km - gm))


@njit(cache=True, error_model="numpy")
def _adaptive_pieces(flat, o, tk, ts, tl, nt, lo_, hi_):
    """Adaptive Gauss-Kronrod pieces of [lo_, hi_]: arrays ``(a, b, area, moment)`` and the
    estimated errors of the totals ``(err_area, err_moment)``.  The pieces start from the
    breakpoints and, for max aggregation, the points where the set on top changes: the
    error estimate does not see a kink inside a piece."""
    var, lo, hi, imp, agg = _output_setup(flat, o)
    if agg == AGG_MAX and nt > 1:
        # the kinks where the set on top changes are breakpoints too: for piecewise-linear
        # sets the ends of their linear pieces (crossings included), else found numerically
        if int(flat[int(flat[H_EXACT]) + o]) == EXACT_ADAPTIVE:
            bp = _with_crossings(flat, var, tk, ts, tl, nt, imp,
                                 _breakpoints(flat, o, tk, ts, tl, nt))
        else:
            ps, pt, vs, vt = _linear_pieces(flat, o, tk, ts, tl, nt)
            bp = np.concatenate((ps, pt))
            bp.sort()
    else:
        bp = _breakpoints(flat, o, tk, ts, tl, nt)
    cap = 4096
    pa = np.empty(cap)
    pb = np.empty(cap)
    ar = np.empty(cap)
    mo = np.empty(cap)
    ea = np.empty(cap)
    em = np.empty(cap)
    n = 0
    prev = lo_
    for i in range(bp.shape[0] + 1):
        nxt = bp[i] if i < bp.shape[0] else hi_
        if nxt > hi_:
            nxt = hi_
        if nxt > prev and n < cap:
            pa[n] = prev
            pb[n] = nxt
            ar[n], mo[n], ea[n], em[n] = _gk(flat, var, tk, ts, tl, nt, imp, agg, prev, nxt)
            n += 1
            prev = nxt
    scale = max(abs(lo), abs(hi), hi - lo)
    for _ in range(cap):
        area = 0.0
        err_a = 0.0
        err_m = 0.0
        worst = -1
        wv = 0.0
        for k in range(n):
            area += ar[k]
            err_a += ea[k]
            err_m += em[k]
            v = ea[k] * scale + em[k]
            if v > wv:
                wv = v
                worst = k
        tol = QUAD_RTOL * max(abs(area), 1e-300)
        if (err_a <= tol and err_m <= tol * scale) or worst < 0 or n >= cap:
            break
        a = pa[worst]
        b = pb[worst]
        m = 0.5 * (a + b)
        if not (a < m < b):
            ea[worst] = 0.0
            em[worst] = 0.0
            continue
        pb[worst] = m
        ar[worst], mo[worst], ea[worst], em[worst] = _gk(flat, var, tk, ts, tl, nt, imp, agg, a, m)
        pa[n] = m
        pb[n] = b
        ar[n], mo[n], ea[n], em[n] = _gk(flat, var, tk, ts, tl, nt, imp, agg, m, b)
        n += 1
    err_a = 0.0
    err_m = 0.0
    for k in range(n):
        err_a += ea[k]
        err_m += em[k]
    return pa[:n], pb[:n], ar[:n], mo[:n], err_a, err_m


@njit(cache=True, error_model="numpy")
def adaptive_centroid(flat, o, tk, ts, tl, nt):
    """Moment, area and the error estimate of the centroid (in output units)."""
    var, lo, hi, imp, agg = _output_setup(flat, o)
    pa, pb, ar, mo, err_a, err_m = _adaptive_pieces(flat, o, tk, ts, tl, nt, lo, hi)
    area = 0.0
    moment = 0.0
    order = np.argsort(pa)
    for k in order:
        area += ar[k]
        moment += mo[k]
    err = np.inf
    if area > 0.0:
        err = (err_m + abs(moment / area) * err_a) / area
    return moment, area, err


@njit(cache=True, error_model="numpy")
def _area_to(flat, o, tk, ts, tl, nt, y):
    var, lo, hi, imp, agg = _output_setup(flat, o)
    pa, pb, ar, mo, err_a, err_m = _adaptive_pieces(flat, o, tk, ts, tl, nt, lo, y)
    s = 0.0
    for k in range(ar.shape[0]):
        s += ar[k]
    return s
