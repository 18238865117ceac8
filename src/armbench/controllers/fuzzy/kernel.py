"""Compiled Mamdani inference on a packed fuzzy system (see :func:`pack`).

``fis_eval(flat, x, out)`` evaluates one input vector; the exact centroid integrates
the piecewise-linear aggregate in closed form between its breakpoints (membership
vertices, crossings of a clipping level, and crossings between implied sets), so
it is exact for ``trimf``/``trapmf`` outputs with min or prod implication and max or
sum aggregation.  Other cases, and the MATLAB-compatible mode, use an output grid.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .membership import mf_value, pl_value

# header layout of a packed system
H_NIN, H_NOUT, H_NRULES, H_AND, H_OR, H_IMP, H_AGG, H_DEFUZZ, H_MODE, H_NPTS, H_CLIP = range(11)
H_NMF, H_RANGES, H_VSTART, H_MFTYPE, H_MFPAR, H_ANT, H_CONS, H_W, H_CONN, H_DEFAULT = range(11, 21)
H_EXACT = 21
H_WORK = 22
HEADER = 24

AND_MIN, AND_PROD = 0, 1
OR_MAX, OR_PROBOR = 0, 1
IMP_MIN, IMP_PROD = 0, 1
AGG_MAX, AGG_SUM, AGG_PROBOR = 0, 1, 2
DF_CENTROID, DF_BISECTOR, DF_MOM, DF_SOM, DF_LOM = 0, 1, 2, 3, 4
MODE_EXACT, MODE_MATLAB = 0, 1


@njit(cache=True, error_model="numpy", inline="always")
def _mf(flat, var, k, x):
    start = int(flat[int(flat[H_VSTART]) + var])
    j = start + k
    code = int(flat[int(flat[H_MFTYPE]) + j])
    return mf_value(code, flat, int(flat[H_MFPAR]) + 4 * j, x)


@njit(cache=True, error_model="numpy", inline="always")
def fis_firing(flat, x, alpha, mu):
    """Firing strength of each rule (weight included) for one input ``x``.

    ``mu`` is scratch for the input memberships (length: number of input MFs).
    """
    nin = int(flat[H_NIN])
    nr = int(flat[H_NRULES])
    rng = int(flat[H_RANGES])
    ant = int(flat[H_ANT])
    vst = int(flat[H_VSTART])
    andm = int(flat[H_AND])
    orm = int(flat[H_OR])
    clip = flat[H_CLIP] > 0
    wo = int(flat[H_W])
    co = int(flat[H_CONN])
    mft = int(flat[H_MFTYPE])
    mfp = int(flat[H_MFPAR])
    for i in range(nin):
        xi = x[i]
        if clip:
            xi = min(max(xi, flat[rng + 2 * i]), flat[rng + 2 * i + 1])
        s0 = int(flat[vst + i])
        s1 = int(flat[vst + i + 1])
        for j in range(s0, s1):
            code = int(flat[mft + j])
            off = mfp + 4 * j
            if code <= 1:
                mu[j] = pl_value(code, flat[off], flat[off + 1], flat[off + 2], flat[off + 3], xi)
            else:
                mu[j] = mf_value(code, flat, off, xi)
    for r in range(nr):
        is_and = flat[co + r] == 1.0
        acc = 1.0 if is_and else 0.0
        used = False
        for i in range(nin):
            k = int(flat[ant + r * nin + i])
            if k == 0:
                continue
            m = mu[int(flat[vst + i]) + abs(k) - 1]
            if k < 0:
                m = 1.0 - m
            used = True
            if is_and:
                acc = min(acc, m) if andm == AND_MIN else acc * m
            else:
                acc = max(acc, m) if orm == OR_MAX else acc + m - acc * m
        alpha[r] = flat[wo + r] * acc if used else 0.0


@njit(cache=True, error_model="numpy")
def _isort(a, n):
    for i in range(1, n):
        v = a[i]
        j = i - 1
        while j >= 0 and a[j] > v:
            a[j + 1] = a[j]
            j -= 1
        a[j + 1] = v


@njit(cache=True, error_model="numpy", inline="always")
def _implied(flat, var, k, sign, level, imp, y):
    k = int(k)
    mu = _mf(flat, var, k, y)
    if sign < 0:
        mu = 1.0 - mu
    return min(level, mu) if imp == IMP_MIN else level * mu


@njit(cache=True, error_model="numpy", inline="always")
def _aggregate(flat, var, tk, ts, tl, nt, imp, agg, y):
    g = 0.0
    for j in range(nt):
        v = _implied(flat, var, int(tk[j]), ts[j], tl[j], imp, y)
        if agg == AGG_MAX:
            g = max(g, v)
        elif agg == AGG_SUM:
            g += v
        else:
            g = g + v - g * v
    return g


@njit(cache=True, error_model="numpy", inline="always")
def _terms(flat, o, alpha, tk, ts, tl):
    """Implied sets of output ``o``: (mf index, sign, level); grouped for max aggregation."""
    int(flat[H_NIN])
    nout = int(flat[H_NOUT])
    nr = int(flat[H_NRULES])
    cons = int(flat[H_CONS])
    agg = int(flat[H_AGG])
    nt = 0
    for r in range(nr):
        k = int(flat[cons + r * nout + o])
        if k == 0 or alpha[r] <= 0.0:
            continue
        kk = float(abs(k) - 1)
        sg = 1.0 if k > 0 else -1.0
        found = -1
        if agg == AGG_MAX:
            for j in range(nt):
                if tk[j] == kk and ts[j] == sg:
                    found = j
                    break
        if found >= 0:
            tl[found] = max(tl[found], alpha[r])
        else:
            tk[nt] = kk
            ts[nt] = sg
            tl[nt] = alpha[r]
            nt += 1
    return nt


@njit(cache=True, error_model="numpy", inline="always")
def _term_at(tp, j, imp, y):
    o = 7 * j
    mu = pl_value(int(tp[o]), tp[o + 1], tp[o + 2], tp[o + 3], tp[o + 4], y)
    if tp[o + 5] < 0:
        mu = 1.0 - mu
    lev = tp[o + 6]
    return min(lev, mu) if imp == IMP_MIN else lev * mu


@njit(cache=True, error_model="numpy", inline="always")
def _agg_at(tp, nt, imp, agg, y):
    g = 0.0
    for j in range(nt):
        v = _term_at(tp, j, imp, y)
        if agg == AGG_MAX:
            if v > g:
                g = v
        else:
            g += v
    return g


@njit(cache=True, error_model="numpy", inline="always")
def _output_setup(flat, o):
    """Variable index, universe ends, implication and aggregation of output ``o``."""
    var = int(flat[H_NIN]) + o
    rng = int(flat[H_RANGES]) + 2 * var
    return var, flat[rng], flat[rng + 1], int(flat[H_IMP]), int(flat[H_AGG])


@njit(cache=True, error_model="numpy", inline="always")
def _exact_centroid(flat, o, tk, ts, tl, nt, pts, extra):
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
            m = tl[j] if ts[j] > 0 else 1.0 - tl[j]
            if 0.0 < m < 1.0:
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
def _grid_defuzz(flat, o, tk, ts, tl, nt, method, matlab, npts):
    var, lo, hi, imp, agg = _output_setup(flat, o)
    ys = np.empty(npts)
    gs = np.empty(npts)
    for i in range(npts):
        ys[i] = lo + (hi - lo) * i / (npts - 1)
        gs[i] = _aggregate(flat, var, tk, ts, tl, nt, imp, agg, ys[i])
    gmax = gs.max()
    if gmax <= 0.0:
        return np.nan
    if method == DF_CENTROID:
        if matlab:
            return np.sum(ys * gs) / np.sum(gs)
        num = 0.0
        den = 0.0
        for i in range(npts - 1):
            w = ys[i + 1] - ys[i]
            a, b, fa, fb = ys[i], ys[i + 1], gs[i], gs[i + 1]
            den += 0.5 * w * (fa + fb)
            num += w / 6.0 * (2.0 * a * fa + a * fb + b * fa + 2.0 * b * fb)
        return num / den
    if method == DF_BISECTOR:
        total = np.sum(gs)
        acc = 0.0
        for i in range(npts):
            acc += gs[i]
            if acc >= 0.5 * total:
                return ys[i]
        return ys[npts - 1]
    # maxima
    tol = 0.0 if matlab else 1e-12
    s = 0.0
    c = 0
    first = np.nan
    last = np.nan
    for i in range(npts):
        if gs[i] >= gmax - tol:
            if c == 0:
                first = ys[i]
            last = ys[i]
            s += ys[i]
            c += 1
    if method == DF_MOM:
        return s / c
    if method == DF_SOM:
        return first
    return last


def work_size(n_rules: int, n_terms: int, n_mu: int) -> int:
    """Scratch floats :func:`fis_eval` needs for ``n_rules`` rules, at most ``n_terms`` terms."""
    npts = 2 + 8 * n_terms
    nextra = npts * max(n_terms * (n_terms - 1) // 2, 1) + npts * n_terms + 7 * n_terms
    return 4 * n_rules + n_mu + 2 * (npts + nextra)


@njit(cache=True, error_model="numpy")
def fis_eval(flat, x, out, work):
    """Evaluate one input vector with scratch ``work`` (length ``flat[H_WORK]``).

    Returns a bit mask of the outputs where no rule fired; those outputs get the
    system's default value.
    """
    nr = int(flat[H_NRULES])
    nout = int(flat[H_NOUT])
    alpha = work[0:nr]
    tk = work[nr:2 * nr]
    ts = work[2 * nr:3 * nr]
    tl = work[3 * nr:4 * nr]
    nmu = int(flat[int(flat[H_VSTART]) + int(flat[H_NIN])])
    mu = work[4 * nr:4 * nr + nmu]
    rest = work[4 * nr + nmu:]
    fis_firing(flat, x, alpha, mu)
    method = int(flat[H_DEFUZZ])
    matlab = int(flat[H_MODE]) == MODE_MATLAB
    npts = int(flat[H_NPTS])
    mask = 0
    for o in range(nout):
        nt = _terms(flat, o, alpha, tk, ts, tl)
        val = np.nan
        if nt > 0:
            exact_ok = flat[int(flat[H_EXACT]) + o] > 0
            if method == DF_CENTROID and not matlab and exact_ok:
                half = rest.shape[0] // 2
                mom, area = _exact_centroid(flat, o, tk, ts, tl, nt, rest[:half], rest[half:])
                if area > 0.0:
                    val = mom / area
            else:
                val = _grid_defuzz(flat, o, tk, ts, tl, nt, method, matlab, npts)
        if np.isnan(val):
            val = flat[int(flat[H_DEFAULT]) + o]
            mask |= 1 << o
        out[o] = val
    return mask


@njit(cache=True, error_model="numpy")
def fis_eval_batch(flat, x, out, nofire):
    """Rows of ``x (N, n_in)`` into ``out (N, n_out)``; ``nofire (N,)`` gets the masks."""
    work = np.empty(int(flat[H_WORK]))
    for i in range(x.shape[0]):
        nofire[i] = fis_eval(flat, x[i], out[i], work)


@njit(cache=True, error_model="numpy")
def fis_firing_batch(flat, x, alpha):
    mu = np.empty(int(flat[int(flat[H_VSTART]) + int(flat[H_NIN])]))
    for i in range(x.shape[0]):
        fis_firing(flat, x[i], alpha[i], mu)


@njit(cache=True, error_model="numpy")
def fis_aggregate_batch(flat, x, o, ys, g):
    """The aggregated output set of output ``o`` on the grid ``ys``, per input row."""
    nr = int(flat[H_NRULES])
    alpha = np.empty(nr)
    tk = np.empty(nr)
    ts = np.empty(nr)
    tl = np.empty(nr)
    var = int(flat[H_NIN]) + o
    imp = int(flat[H_IMP])
    agg = int(flat[H_AGG])
    mu = np.empty(int(flat[int(flat[H_VSTART]) + int(flat[H_NIN])]))
    for i in range(x.shape[0]):
        fis_firing(flat, x[i], alpha, mu)
        nt = _terms(flat, o, alpha, tk, ts, tl)
        for k in range(ys.shape[0]):
            g[i, k] = _aggregate(flat, var, tk, ts, tl, nt, imp, agg, ys[k])
