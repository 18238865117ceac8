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
that fired there is integrated in closed form (:mod:`.fast_geom`).  No
sampling and no allocation: scratch lives on the stack (:mod:`.stack`), so the law built
on it (:func:`.law.fuzzy_fast_law`) is compiled without reference counting.  Where no
rule fires for an output, or the aggregate has no area inside the universe, the output
is the system's no-fire value and its bit is set in the returned mask (the general kernel's).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .fast_geom import _many, _one, _two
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

# Every index below is unsigned (np.uint64, constants included: an unsigned and a signed
# integer would make a float): numba then indexes without the wrap-around of negative
# indices it adds to every signed access, which cost more than the work in these loops.
U = np.uint64
_0, _1, _2, _3, _4, _5 = (U(k) for k in range(6))
_NIN, _NOUT, _RNG, _VST, _CLIP, _AND, _OR, _MFT, _MFP, _DEF = (
    U(k) for k in (H_NIN, H_NOUT, H_RANGES, H_VSTART, H_CLIP, H_AND, H_OR, H_MFTYPE, H_MFPAR,
                   H_DEFAULT))
(_FNLEV, _FNMU, _FPIV0, _FN0, _FPIV1, _FN1, _FCELLS, _FNALW, _FALW, _FREC, _FNOT, _FPLIN,
 _FMFS, _FOUT) = (U(k) for k in (_F_NLEV, _F_NMU, _F_PIV0, _F_N0, _F_PIV1, _F_N1, _F_CELLS,
                                 _F_NALW, _F_ALW, _F_REC, _F_NOT, _F_PLIN, _F_MFS, _F_OUT))
_OG, _OGRID = U(_O_G), U(_O_GRID)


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
    nin = U(p[fo + _NIN])
    rng = fo + U(p[fo + _RNG])
    vst = fo + U(p[fo + _VST])
    clip = p[fo + _CLIP] > 0
    nmu = U(p[go + _FNMU])
    plin = p[go + _FPLIN] > 0.0
    mfs = go + U(p[go + _FMFS])
    for i in range(nin):
        xi = x[i]
        if clip:
            xi = min(max(xi, p[rng + _2 * i]), p[rng + _2 * i + _1])
        for j in range(U(p[vst + i]), U(p[vst + i + _1])):
            if plin:
                q = mfs + _4 * j
                v = _trap(p[q], p[q + _1], p[q + _2], p[q + _3], xi)
            else:
                code = int(p[fo + U(p[fo + _MFT]) + j])
                off = int(fo + U(p[fo + _MFP]) + _4 * j)
                if code <= 1:
                    v = pl_value(code, p[off], p[off + 1], p[off + 2], p[off + 3], xi)
                else:
                    v = mf_value(code, p, off, xi)
            mu[j] = v
            if v > 1.0:     # never: an exit, so that LLVM does not vectorise a few sets
                break
    if p[go + _FNOT] > 0.0:
        for j in range(nmu):
            mu[nmu + j] = 1.0 - mu[j]
    mu[_2 * nmu] = 1.0
    mu[_2 * nmu + _1] = 0.0


@njit(cache=True, error_model="numpy", inline="always")
def _fire(p, fo, go, mu, lev):
    """Each output set's level: the largest firing strength (weight included) of the rules
    naming it, with the general kernel's arithmetic (``1 min m0 min m1 ...`` or
    ``1 * m0 * m1 ...`` in input order; with two inputs ``min(m0, m1)`` and ``m0 * m1``,
    the same values).  A rule in a cell of pivot sets not both above zero fires at zero."""
    nin = U(p[fo + _NIN])
    nout = U(p[fo + _NOUT])
    andm = int(p[fo + _AND])
    orm = int(p[fo + _OR])
    for j in range(U(p[go + _FNLEV]) + _1):
        lev[j] = 0.0
    rec = U(p[go + _FREC])
    cs = go + U(p[go + _FCELLS])
    piv0 = U(p[go + _FPIV0])
    piv1 = U(p[go + _FPIV1])
    n0 = U(p[go + _FN0])
    n1 = U(p[go + _FN1])
    first = cs + n0 * n1 + _1
    two_one = nin == _2 and nout == _1
    for j0 in range(n0):
        m0 = mu[piv0 + j0]
        if not m0 > 0.0:
            continue
        for j1 in range(n1):
            m1 = mu[piv1 + j1]
            if not m1 > 0.0:
                continue
            c0 = cs + j0 * n1 + j1
            if two_one:                     # the antecedents are the pivots' sets
                acc = min(m0, m1) if andm == AND_MIN else m0 * m1
                for r in range(U(p[c0]), U(p[c0 + _1])):
                    q = first + _5 * r
                    c = U(p[q + _4])
                    lev[c] = max(lev[c], p[q + _1] * acc)
                continue
            for r in range(U(p[c0]), U(p[c0 + _1])):
                q = first + rec * r
                acc = 1.0
                for i in range(nin):
                    m = mu[U(p[q + _2 + i])]
                    acc = min(acc, m) if andm == AND_MIN else acc * m
                a = p[q + _1] * acc
                for o in range(nout):
                    c = U(p[q + _2 + nin + o])
                    lev[c] = max(lev[c], a)
    qa = go + U(p[go + _FALW])
    for r in range(U(p[go + _FNALW])):
        q = qa + rec * r
        is_and = p[q] > 0.5
        acc = 1.0 if is_and else 0.0
        for i in range(nin):
            m = mu[U(p[q + _2 + i])]
            if is_and:
                acc = min(acc, m) if andm == AND_MIN else acc * m
            else:
                acc = max(acc, m) if orm == OR_MAX else acc + m - acc * m
        a = p[q + _1] * acc
        for o in range(nout):
            c = U(p[q + _2 + nin + o])
            lev[c] = max(lev[c], a)


@njit(cache=True, error_model="numpy", inline="always")
def _centroid(p, go, o, lev, va, vb, lv, fs, ft, cut):
    """Moment and area of output ``o``'s aggregate, interval by interval."""
    ob = go + U(p[go + _FOUT + o])
    g = U(p[ob + _OG])
    grid = ob + _OGRID
    starts = grid + g
    ent = starts + g
    area = 0.0
    mom = 0.0
    for j in range(g - _1):
        m = _0
        for e in range(U(p[starts + j]), U(p[starts + j + _1])):
            q = ent + _3 * e
            lk = lev[U(p[q])]
            if lk > 0.0:
                va[m] = p[q + _1]
                vb[m] = p[q + _2]
                lv[m] = lk
                m += _1
        if m == _0:
            continue
        y0 = p[grid + j]
        y1 = p[grid + j + _1]
        if m == _1:
            a1, m1 = _one(y0, y1, va[0], vb[0], lv[0])
        elif m == _2:
            a1, m1 = _two(y0, y1, va[0], vb[0], lv[0], va[1], vb[1], lv[1])
        else:
            a1, m1 = _many(y0, y1, va, vb, lv, np.int64(m), cut, fs, ft)
        area += a1
        mom += m1
    return mom, area


@njit(cache=True, error_model="numpy", _nrt=False)  # no allocation: no reference counting
def fast_eval(p, fo, go, x, out):
    """Evaluate the system packed at ``p[fo:]`` with its fast block at ``p[go:]`` for the
    input ``x``; writes the outputs into ``out`` and returns the no-fire bit mask."""
    uf = U(max(fo, 0))
    ug = U(max(go, 0))
    mu = stack_empty(MU_MAX)
    lev = stack_empty(LEV_MAX)
    va = stack_empty(ACT_MAX)
    vb = stack_empty(ACT_MAX)
    lv = stack_empty(ACT_MAX)
    fs = stack_empty(ACT_MAX)
    ft = stack_empty(ACT_MAX)
    cut = stack_empty(ACT_MAX)
    _memberships(p, uf, ug, x, mu)
    _fire(p, uf, ug, mu, lev)
    mask = 0
    for oi in range(int(p[uf + _NOUT])):
        mom, area = _centroid(p, ug, U(oi), lev, va, vb, lv, fs, ft, cut)
        if area > 0.0:
            out[oi] = mom / area
        else:
            out[oi] = p[uf + U(p[uf + _DEF]) + U(oi)]
            mask |= 1 << oi
    return mask


@njit(cache=True, error_model="numpy")
def fast_eval_batch(p, fo, go, x, out, nofire):
    """Rows of ``x (N, n_in)`` into ``out (N, n_out)`` by :func:`fast_eval` (system at
    ``p[fo:]``, fast block at ``p[go:]``); ``nofire (N,)`` gets the masks.  (``fo`` is an
    argument, not the constant 0, so that this and the control loops share one compiled
    :func:`fast_eval`: numba would compile a second one for a literal.)"""
    for i in range(x.shape[0]):
        nofire[i] = fast_eval(p, fo, go, x[i], out[i])


# codes this module relies on (checked where the block is built)
assert AGG_MAX == 0 and DF_CENTROID == 0 and IMP_MIN == 0
