"""The robust fuzzy control law, eq. (8): ``u_j = -K_(2j-1) e_(2j-1)``, ``e = x - x_d``.

The gains come from Mamdani schedulers evaluated at every call.  Packed parameters of
:func:`fuzzy_law`: ``[schedule_on, n_systems, len_1, fis_1..., (len_2, fis_2...)]`` where
``schedule_on`` is 0 for the states (the paper: inputs x1..x4) or 1 for the errors, and
``n_systems`` is 2 (K1 from (x1, x2), K3 from (x3, x4)) or 1 (one system with four
inputs and two outputs).  Signals: ``K1``, ``K3`` and ``no_fire`` (bit mask).

:func:`fuzzy_fast_law` is the same law where every system takes the max-min fast path
(:mod:`.fast`); it allocates nothing.  Its parameters: ``[schedule_on, n_systems,
(offset of system i, offset of its fast block) per system, system 1 with its block,
...]``, the offsets counted from the start.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .fast import fast_eval
from .kernel import H_WORK, fis_eval
from .stack import stack_empty
from .table import table_eval, table_nofire


@njit(cache=True, error_model="numpy")
def fuzzy_law(t, x, xd, ad, d, z, p, ref, dist, u, zout, sig):
    on_error = p[0] > 0.5
    nsys = int(p[1])
    s = np.empty(4)
    for i in range(4):
        s[i] = x[i] - xd[i] if on_error else x[i]
    k = np.empty(2)
    mask = 0
    if nsys == 2:
        n1 = int(p[2])
        f1 = p[3:3 + n1]
        n2 = int(p[3 + n1])
        f2 = p[4 + n1:4 + n1 + n2]
        o = np.empty(1)
        work = np.empty(int(max(f1[H_WORK], f2[H_WORK])))
        mask |= fis_eval(f1, s[0:2], o, work)
        k[0] = o[0]
        m2 = fis_eval(f2, s[2:4], o, work)
        mask |= m2 << 1
        k[1] = o[0]
    else:
        n1 = int(p[2])
        f1 = p[3:3 + n1]
        work = np.empty(int(f1[H_WORK]))
        mask = fis_eval(f1, s, k, work)
    u[0] = -k[0] * (x[0] - xd[0])
    u[1] = -k[1] * (x[2] - xd[2])
    sig[0] = k[0]
    sig[1] = k[1]
    sig[2] = float(mask)


@njit(cache=True, error_model="numpy", _nrt=False)  # no allocation: no reference counting
def fuzzy_fast_law(t, x, xd, ad, d, z, p, ref, dist, u, zout, sig):
    """:func:`fuzzy_law` with the fast path's inference (:func:`.fast.fast_eval`, one call
    per system: measured faster than one call looping over both)."""
    on_error = p[0] > 0.5
    s = stack_empty(4)
    k = stack_empty(2)
    for i in range(4):
        s[i] = x[i] - xd[i] if on_error else x[i]
    if int(p[1]) == 2:
        mask = fast_eval(p, int(p[2]), int(p[3]), s[0:2], k[0:1])
        mask |= fast_eval(p, int(p[4]), int(p[5]), s[2:4], k[1:2]) << 1
    else:
        mask = fast_eval(p, int(p[2]), int(p[3]), s, k)
    u[0] = -k[0] * (x[0] - xd[0])
    u[1] = -k[1] * (x[2] - xd[2])
    sig[0] = k[0]
    sig[1] = k[1]
    sig[2] = float(mask)


_SYSTEM1 = _SYSTEM2 = None      # the systems' unrolled inferences, written per law (.unrolled)


def fuzzy_unrolled_law(t, x, xd, ad, d, z, p, ref, dist, u, zout, sig):
    """:func:`fuzzy_fast_law` of two systems (two inputs, one output each) with each
    system's inference unrolled to its structure: a template, which
    :func:`.unrolled.unrolled_law` copies into a module of its own beside the generated
    ``_SYSTEM1`` and ``_SYSTEM2`` (:func:`.unrolled.system_source`), and compiles there."""
    on_error = p[0] > 0.5
    s0 = x[0] - xd[0] if on_error else x[0]
    s1 = x[1] - xd[1] if on_error else x[1]
    s2 = x[2] - xd[2] if on_error else x[2]
    s3 = x[3] - xd[3] if on_error else x[3]
    m1, k1 = _SYSTEM1(p, int(p[2]), int(p[3]), s0, s1)
    m3, k3 = _SYSTEM2(p, int(p[4]), int(p[5]), s2, s3)
    u[0] = -k1 * (x[0] - xd[0])
    u[1] = -k3 * (x[2] - xd[2])
    sig[0] = k1
    sig[1] = k3
    sig[2] = float(m1 | (m3 << 1))


def fuzzy_unrolled_eval(p, system, x, out, nofire):
    """Rows of ``x (N, 2)`` through system ``system`` (1 or 2) of the unrolled law: its
    output into ``out (N,)`` and its no-fire bit into ``nofire (N,)`` (a template, beside
    :func:`fuzzy_unrolled_law`)."""
    for i in range(x.shape[0]):
        if system == 1:
            m, y = _SYSTEM1(p, int(p[2]), int(p[3]), x[i, 0], x[i, 1])
        else:
            m, y = _SYSTEM2(p, int(p[4]), int(p[5]), x[i, 0], x[i, 1])
        out[i] = y
        nofire[i] = m


@njit(cache=True, error_model="numpy", inline="always")
def _table_inputs(p, x0, x1, x2, x3, r0, r1, r2, r3):
    if p[0] > 0.5:
        return x0 - r0, x1 - r1, x2 - r2, x3 - r3
    return x0, x1, x2, x3


@njit(cache=True, error_model="numpy", inline="always")
def fuzzy_table_u(p, x0, x1, x2, x3, r0, r1, r2, r3):
    """Eq. (8) on scalars with table schedulers: ``(u1, u2, K1, K3)``.

    Packed parameters: ``[schedule_on, len_1, table_1..., table_2...]``.
    """
    y1, y2, y3, y4 = _table_inputs(p, x0, x1, x2, x3, r0, r1, r2, r3)
    k1 = table_eval(p, 2, y1, y2)
    k3 = table_eval(p, 2 + int(p[1]), y3, y4)
    return -k1 * (x0 - r0), -k3 * (x2 - r2), k1, k3


@njit(cache=True, error_model="numpy", inline="always")
def fuzzy_table_lane(p, t, x0, x1, x2, x3, r0, r1, r2, r3, z0, z1, z2, z3):
    """:func:`fuzzy_table_law` on scalars, for the lane loop."""
    u0, u1, _k1, _k3 = fuzzy_table_u(p, x0, x1, x2, x3, r0, r1, r2, r3)
    return u0, u1, 0.0, 0.0, 0.0, 0.0


@njit(cache=True, error_model="numpy", _nrt=False)  # no allocation: no reference counting
def fuzzy_table_law(t, x, xd, ad, d, z, p, ref, dist, u, zout, sig):
    """Eq. (8) with each scheduler read from its lookup table (:mod:`.table`), by
    :func:`fuzzy_table_u`; signals ``K1``, ``K3`` and the no-fire mask."""
    u0, u1, k1, k3 = fuzzy_table_u(p, x[0], x[1], x[2], x[3], xd[0], xd[1], xd[2], xd[3])
    u[0] = u0
    u[1] = u1
    y1, y2, y3, y4 = _table_inputs(p, x[0], x[1], x[2], x[3], xd[0], xd[1], xd[2], xd[3])
    off2 = 2 + int(p[1])
    sig[0] = k1
    sig[1] = k3
    sig[2] = float(table_nofire(p, 2, y1, y2) | (table_nofire(p, off2, y3, y4) << 1))
