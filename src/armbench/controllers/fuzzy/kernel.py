"""Compiled fuzzy inference on a packed system (layout: :mod:`.packed`).

``fis_eval(flat, x, out, work)`` evaluates one input vector: rule firing (MATLAB's
semantics: NOT is ``1 - mu``, a don't-care counts as 1 under AND and 0 under OR),
then, per output, Mamdani implication, aggregation and defuzzification
(:mod:`.defuzz`: exact or MATLAB's discrete rule) or Sugeno's weighted average.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .defuzz import (
    adaptive_centroid,
    exact_centroid,
    exact_other,
    grid_defuzz,
    pl_general_centroid,
    pl_maxima,
)
from .membership import mf_value, pl_value
from .packed import (
    AGG_MAX,
    AGG_PROBOR,
    AND_MIN,
    DF_BISECTOR,
    DF_CENTROID,
    DF_WTSUM,
    EXACT_ADAPTIVE,
    EXACT_PL,
    EXACT_PL_GENERAL,
    H_AGG,
    H_AND,
    H_ANT,
    H_CLIP,
    H_CONN,
    H_CONS,
    H_DEFAULT,
    H_DEFUZZ,
    H_EXACT,
    H_IMP,
    H_MFPAR,
    H_MFTYPE,
    H_MODE,
    H_NIN,
    H_NOUT,
    H_NPTS,
    H_NRULES,
    H_OR,
    H_RANGES,
    H_SUG,
    H_TYPE,
    H_VSTART,
    H_W,
    H_WORK,
    MODE_MATLAB,
    OR_MAX,
    TYPE_SUGENO,
    _aggregate,
)

__all__ = ["H_WORK", "fis_aggregate_batch", "fis_eval", "fis_eval_batch", "fis_firing",
           "fis_firing_batch", "work_size"]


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
        # a don't-care (0) counts as 1 under AND and 0 under OR (MATLAB), so it is skipped;
        # a rule of don't-cares alone fires at its weight under AND and not at all under OR
        is_and = flat[co + r] == 1.0
        acc = 1.0 if is_and else 0.0
        for i in range(nin):
            k = int(flat[ant + r * nin + i])
            if k == 0:
                continue
            m = mu[int(flat[vst + i]) + abs(k) - 1]
            if k < 0:
                m = 1.0 - m
            if is_and:
                acc = min(acc, m) if andm == AND_MIN else acc * m
            else:
                acc = max(acc, m) if orm == OR_MAX else acc + m - acc * m
        alpha[r] = flat[wo + r] * acc


@njit(cache=True, error_model="numpy", inline="always")
def _terms(flat, o, alpha, tk, ts, tl):
    """Implied sets of output ``o``: (mf index, sign, level); grouped for max aggregation."""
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
def _mamdani(flat, o, alpha, tk, ts, tl, rest, method, matlab, npts):
    """Output ``o`` of a Mamdani system (``nan`` when no rule fired; the point of a one-point
    universe ``[c, c]`` when one did, as MATLAB's samples, all at ``c``, give).  The
    closed-form centroid of continuous piecewise-linear sets is inlined; every other case
    is a call."""
    nt = _terms(flat, o, alpha, tk, ts, tl)
    if nt == 0:
        return np.nan
    rng = int(flat[H_RANGES]) + 2 * (int(flat[H_NIN]) + o)
    if not flat[rng + 1] > flat[rng]:
        return flat[rng]           # a one-point universe: every defuzzifier gives its point
    how = int(flat[int(flat[H_EXACT]) + o])
    if how == EXACT_PL and method == DF_CENTROID and not matlab:
        half = rest.shape[0] // 2
        mom, area = exact_centroid(flat, o, tk, ts, tl, nt, rest[:half], rest[half:])
        return mom / area if area > 0.0 else np.nan
    return _mamdani_other(flat, o, tk, ts, tl, nt, method, matlab, npts, how)


@njit(cache=True, error_model="numpy")
def _mamdani_other(flat, o, tk, ts, tl, nt, method, matlab, npts, how):
    if matlab:
        return grid_defuzz(flat, o, tk, ts, tl, nt, method, True, npts)
    if method != DF_CENTROID:
        if (method != DF_BISECTOR and how != EXACT_ADAPTIVE
                and int(flat[H_AGG]) != AGG_PROBOR):
            return pl_maxima(flat, o, tk, ts, tl, nt, method)
        return exact_other(flat, o, tk, ts, tl, nt, method)
    if how == EXACT_PL_GENERAL:
        mom, area = pl_general_centroid(flat, o, tk, ts, tl, nt)
    else:
        mom, area, _ = adaptive_centroid(flat, o, tk, ts, tl, nt)
    return mom / area if area > 0.0 else np.nan


@njit(cache=True, error_model="numpy", inline="always")
def _sugeno(flat, x, o, alpha, method):
    """Output ``o`` of a Sugeno system: the weighted average (or sum) of the rules' output
    functions ``z = c`` or ``z = a . x + c`` at the (clipped) inputs."""
    nin = int(flat[H_NIN])
    nout = int(flat[H_NOUT])
    nr = int(flat[H_NRULES])
    cons = int(flat[H_CONS])
    sug = int(flat[H_SUG])
    var = nin + o
    start = int(flat[int(flat[H_VSTART]) + var])
    rng = int(flat[H_RANGES])
    clip = flat[H_CLIP] > 0
    num = 0.0
    den = 0.0
    for r in range(nr):
        k = int(flat[cons + r * nout + o])
        if k == 0 or alpha[r] <= 0.0:
            continue
        if k < 0:
            return np.nan  # refused when the system is built
        off = sug + (start + k - 1 - int(flat[int(flat[H_VSTART]) + nin])) * (nin + 1)
        z = flat[off + nin]
        for i in range(nin):
            xi = x[i]
            if clip:
                xi = min(max(xi, flat[rng + 2 * i]), flat[rng + 2 * i + 1])
            z += flat[off + i] * xi
        num += alpha[r] * z
        den += alpha[r]
    if den <= 0.0:
        return np.nan
    return num if method == DF_WTSUM else num / den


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
    sugeno = int(flat[H_TYPE]) == TYPE_SUGENO
    mask = 0
    for o in range(nout):
        if sugeno:
            val = _sugeno(flat, x, o, alpha, method)
        else:
            val = _mamdani(flat, o, alpha, tk, ts, tl, rest, method, matlab, npts)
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
