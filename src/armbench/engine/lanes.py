"""The lane loop, as a template: the arms in vector lanes.

For a continuous law with a form on scalars (``CompiledLaw.scalar``) on a plant with a
lane form (``PlantKernel.lane``: the two-link arm), this loop keeps the arms in lanes,
one arm per column of a blocked ``(row, arm)`` buffer, and does one whole RK4 step of
every arm in one loop over the arms with no branch on the arm.  Compiled with the
arrays declared free of aliasing, that loop is vectorised (four or eight arms per
instruction, a table reads as gathers).  It does the same arithmetic in the same order
as :func:`armbench.engine.loop.run_batch`, so its results are bit-identical (tested).
What differs per arm is done around it, arm by arm: the disturbance and the one
sin/cos per step before, and after it the recording, the status and the rare step
whose stage increments are too large for the angle-addition series (redone with the
plant's exact ``near`` form, as the other loop does).

The lane form's shape is that of the two-link arm: four states, two inputs, a scalar
law ``(p, t, x0..x3, r0..r3, z0..z3) -> (u1, u2, dz0..dz3)`` (states beyond the law's
own are zero and their derivatives ignored; it sees no reference acceleration), the
plant's ``accel(w1, w2, c, s, u0, u1, d0, d1, p1..p8, eps)`` with ``c, s`` the cosine
and sine of ``q2`` and its ``near``/``step`` updates of them.

As :mod:`armbench.engine.loop`, the functions are plain Python that
:mod:`armbench.engine.specialise` copies into one module per (plant, law) pair, with
the names in capitals (the buffer's row offsets from :func:`lane_offsets`) and the
hooks bound there.
"""

from __future__ import annotations

import math

import numpy as np

from .loop import DIVERGED, OK, ref_state, step_signals, step_times

#: State rows per arm: x (4) and a law state of up to 4.
LANE_ROWS = 8
#: The lane buffer holds blocks of LB arms; in each block, row r of arm i is at
#: ``r * LB + i``.  The rows' distances are then constants, which LLVM needs to
#: vectorise the loop.
LB = 64

# bound per copy: the row offsets, sizes, metric columns and the hooks
R_Y = R_YN = R_P = R_CS = R_D = R_MS = R_U = R_UP = LANE_STRIDE = 0
N_PARAMS = N_METRICS = 0
M_IAE = M_ITAE = M_ISE = M_ITSE = M_PEAK_E = M_EFFORT = M_PEAK_U = M_TV_U = 0
_LAW = _LAW_U = _ACCEL = _CS_NEAR = _CS_STEP = None


def lane_offsets(n_params: int, n_metrics: int) -> dict[str, int]:
    """Row offsets of one arm's values in a block: its state ``R_Y`` and next state
    ``R_YN`` (``LANE_ROWS`` each), parameters ``R_P``, the step's cosine and sine
    ``R_CS``, disturbances at a step's start, middle and end ``R_D``, metrics ``R_MS``,
    torque ``R_U`` and previous torque ``R_UP``; ``LANE_STRIDE`` is a block's size."""
    sizes = (("R_Y", LANE_ROWS), ("R_YN", LANE_ROWS), ("R_P", n_params), ("R_CS", 2),
             ("R_D", 6), ("R_MS", n_metrics), ("R_U", 2), ("R_UP", 2))
    out, o = {}, 0
    for name, n in sizes:
        out[name] = o
        o += n
    out["LANE_STRIDE"] = o * LB
    return out


def lane_workspace(nb: int, nsig: int, stride: int, nd: int = 1) -> tuple:
    """The buffers :func:`run_lanes` works on, for ``nb`` arms and ``nd`` disturbance
    programs (1: shared, or one per arm)."""
    z = np.zeros
    nblk = -(-nb // LB)
    return (z(nblk * stride), np.zeros(nb, np.int64),
            z(4), z(4), z(4), z(2), z(2), z(2), z(2), z(2), z(2), z(4), z(4), z(2), z(4),
            z(max(nsig, 1)), z((nd, 3, 2)), z(2))


def at(b, row):
    """Index of arm ``b``'s value in ``row`` of the lane buffer."""
    return (b // LB) * LANE_STRIDE + row * LB + b % LB


def _u(i):
    """An index as unsigned: numba then adds no negative-index wrap-around, which would
    hide the address pattern from LLVM's vectoriser."""
    return np.uint64(i)


def _add_if(w, i, v, cond):
    i = _u(i)
    w[i] = w[i] + v if cond else w[i]


def _max_if(w, i, v, cond):
    i = _u(i)
    w[i] = v if cond & (v > w[i]) else w[i]


def _rows4(w, i, r):
    return (w[_u(i + r * LB)], w[_u(i + (r + 1) * LB)], w[_u(i + (r + 2) * LB)],
            w[_u(i + (r + 3) * LB)])


def _rows6(w, i, r):
    a0, a1, a2, a3 = _rows4(w, i, r)
    return a0, a1, a2, a3, w[_u(i + (r + 4) * LB)], w[_u(i + (r + 5) * LB)]


def _rows8(w, i, r):
    a0, a1, a2, a3 = _rows4(w, i, r)
    b0, b1, b2, b3 = _rows4(w, i, r + 4)
    return a0, a1, a2, a3, b0, b1, b2, b3


def lane_stage(exact, cp, fh, x, z, k, c, s, tt, r, d0, d1, par):
    """One later RK4 stage: the state ``x + fh k`` (and law state ``z + fh k``), its sin/cos
    from the step's ``c, s``, the law at ``tt`` and reference ``r``, and the derivatives
    there; with whether the ``q2`` increment was outside the series (``exact`` false)."""
    x0, x1, x2, x3 = x
    z0, z1, z2, z3 = z
    k0, k1, k2, k3, kz0, kz1, kz2, kz3 = k
    p1, p2, p3, p4, fv1, fv2, fc1, fc2 = par
    y0 = x0 + fh * k0
    y1 = x1 + fh * k1
    y2 = x2 + fh * k2
    y3 = x3 + fh * k3
    w0 = z0 + fh * kz0
    w1 = z1 + fh * kz1
    w2 = z2 + fh * kz2
    w3 = z3 + fh * kz3
    far = False
    if exact:
        cs, ss = _CS_NEAR(c, s, x2, y2)
    else:
        far = not (abs(y2 - x2) < 0.01)
        cs, ss = _CS_STEP(c, s, y2 - x2)
    r0, r1, r2, r3 = r
    v0, v1, e0, e1, e2, e3 = _LAW_U(cp, tt, y0, y1, y2, y3, r0, r1, r2, r3, w0, w1, w2, w3)
    b1, b3 = _ACCEL(y1, y3, cs, ss, v0, v1, d0, d1, p1, p2, p3, p4, fv1, fv2, fc1, fc2, 0.0)
    return y1, b1, y3, b3, e0, e1, e2, e3, far


def lane_step(exact, cp, h, t, tn, x, z, c, s, out0, dist, refs, par, bound, nz):
    """One RK4 step of one arm from its stage-0 law output ``out0``: the new state,
    whether a stage increment of ``q2`` was outside the sin/cos series (``exact`` false:
    the series was used anyway) and whether the new state left ``bound``.  ``dist`` is
    the disturbance at the step's start, middle and end, ``refs`` the reference at its
    middle and end, ``par`` the arm's parameters.  The same arithmetic as the stages of
    :func:`run_batch_template`.  (Tuples keep the call under 30 arguments, which numba
    can inline.)"""
    x0, x1, x2, x3 = x
    z0, z1, z2, z3 = z
    u0, u1, dz0, dz1, dz2, dz3 = out0
    da0, da1, db0, db1, dc0, dc1 = dist
    r10, r11, r12, r13, r20, r21, r22, r23 = refs
    p1, p2, p3, p4, fv1, fv2, fc1, fc2 = par
    a1, a3 = _ACCEL(x1, x3, c, s, u0, u1, da0, da1, p1, p2, p3, p4, fv1, fv2, fc1, fc2, 0.0)
    hh = 0.5 * h
    mid = (r10, r11, r12, r13)
    k20, k21, k22, k23, e0, e1, e2, e3, far2 = lane_stage(
        exact, cp, hh, x, z, (x1, a1, x3, a3, dz0, dz1, dz2, dz3), c, s, t + hh, mid, db0, db1, par)
    k30, k31, k32, k33, f0, f1, f2, f3, far3 = lane_stage(
        exact, cp, hh, x, z, (k20, k21, k22, k23, e0, e1, e2, e3), c, s, t + hh, mid, db0, db1, par)
    y1, b1, y3, b3, g0, g1, g2, g3, far4 = lane_stage(
        exact, cp, 1.0 * h, x, z, (k30, k31, k32, k33, f0, f1, f2, f3), c, s, tn,
        (r20, r21, r22, r23), dc0, dc1, par)
    far = far2 | far3 | far4
    h6 = h / 6.0
    n0 = x0 + h6 * (x1 + 2.0 * k20 + 2.0 * k30 + y1)
    n1 = x1 + h6 * (a1 + 2.0 * k21 + 2.0 * k31 + b1)
    n2 = x2 + h6 * (x3 + 2.0 * k22 + 2.0 * k32 + y3)
    n3 = x3 + h6 * (a3 + 2.0 * k23 + 2.0 * k33 + b3)
    n4 = z0 + h6 * (dz0 + 2.0 * e0 + 2.0 * f0 + g0)
    n5 = z1 + h6 * (dz1 + 2.0 * e1 + 2.0 * f1 + g1)
    n6 = z2 + h6 * (dz2 + 2.0 * e2 + 2.0 * f2 + g2)
    n7 = z3 + h6 * (dz3 + 2.0 * e3 + 2.0 * f3 + g3)
    bad = ((not (abs(n0) <= bound)) | (not (abs(n1) <= bound)) | (not (abs(n2) <= bound))
           | (not (abs(n3) <= bound)) | ((nz > 0) & (not (abs(n4) <= bound)))
           | ((nz > 1) & (not (abs(n5) <= bound))) | ((nz > 2) & (not (abs(n6) <= bound)))
           | ((nz > 3) & (not (abs(n7) <= bound))))
    return n0, n1, n2, n3, n4, n5, n6, n7, far, bad


def run_lanes(cp, nz, nsig, x0, z0, p, ref, dist, t0, h, n_steps, rec_every, bound,
                       t_rec, x_rec, xd_rec, u_rec, d_rec, s_rec, metrics, status, t_div,
                       W, FL, xd0, xd1, xd2, ad0, ad1, ad2, v, dv, dd, xa, za, u, zo, sg,
                       dg, dvd):
    """:func:`run_batch_template` for a continuous law with a scalar form (same arguments
    less the law id and the mode, and the buffers of :func:`lane_workspace` in place of
    ``ws``: as separate arguments, each declared free of aliasing); the plant's friction
    must be the paper's ``sign()`` (``friction_eps`` zero)."""
    nb = x0.shape[0]
    shared_d = dist.shape[0] == 1
    for b in range(nb):
        for i in range(4):
            W[at(b, R_Y + i)] = x0[b, i]
        for c in range(LANE_ROWS - 4):
            W[at(b, R_Y + 4 + c)] = z0[b, c] if c < nz else 0.0
        for i in range(N_PARAMS):
            W[at(b, R_P + i)] = p[b, i]
        status[b] = OK
        t_div[b] = math.nan
        for c in range(N_METRICS):
            W[at(b, R_MS + c)] = 0.0
    ir = 0
    for k in range(n_steps + 1):
        t = t0 + k * h
        tn = t0 + (k + 1) * h
        last = k == n_steps
        first = k == 0
        step_signals(k, last, ref, dist, t, h, tn, shared_d, status, xd0, xd1, xd2, ad0, ad1,
                     ad2, dg, v, dv, dd, dvd)
        rec = (k % rec_every == 0) or last
        w = h if (k > 0 and not last) else 0.5 * h
        # per arm, before the lanes: the disturbance at the step's start, middle and end,
        # and the step's sin/cos
        for b in range(nb):
            if shared_d or status[b] == OK:
                g = 0 if shared_d else b
                W[at(b, R_D + 0)] = dg[g, 0, 0]
                W[at(b, R_D + 1)] = dg[g, 0, 1]
                W[at(b, R_D + 2)] = dg[g, 1, 0]
                W[at(b, R_D + 3)] = dg[g, 1, 1]
                W[at(b, R_D + 4)] = dg[g, 2, 0]
                W[at(b, R_D + 5)] = dg[g, 2, 1]
            W[at(b, R_CS + 0)] = math.cos(W[at(b, R_Y + 2)])
            W[at(b, R_CS + 1)] = math.sin(W[at(b, R_Y + 2)])
        r00, r01, r02, r03 = xd0[0], xd0[1], xd0[2], xd0[3]
        r10, r11, r12, r13 = xd1[0], xd1[1], xd1[2], xd1[3]
        r20, r21, r22, r23 = xd2[0], xd2[1], xd2[2], xd2[3]
        refs = (r10, r11, r12, r13, r20, r21, r22, r23)
        wt = w * t
        # the lanes: every arm's output, metrics and step, without a branch on the arm
        for o in range(0, nb, LB):
            base = (o // LB) * LANE_STRIDE
            for bi in range(min(LB, nb - o)):
                b = o + bi
                i0 = base + bi
                ok = status[_u(b)] == OK
                q0 = W[_u(i0 + (R_Y + 0) * LB)]
                q1 = W[_u(i0 + (R_Y + 1) * LB)]
                q2 = W[_u(i0 + (R_Y + 2) * LB)]
                q3 = W[_u(i0 + (R_Y + 3) * LB)]
                s0 = W[_u(i0 + (R_Y + 4) * LB)]
                s1 = W[_u(i0 + (R_Y + 5) * LB)]
                s2 = W[_u(i0 + (R_Y + 6) * LB)]
                s3 = W[_u(i0 + (R_Y + 7) * LB)]
                u0, u1, dz0, dz1, dz2, dz3 = _LAW_U(cp, t, q0, q1, q2, q3, r00, r01, r02, r03,
                                                    s0, s1, s2, s3)
                fin = math.isfinite(u0) & math.isfinite(u1)
                good = ok & fin
                a0 = abs(q0 - r00)
                a1 = abs(q1 - r01)
                a2 = abs(q2 - r02)
                a3 = abs(q3 - r03)
                # (selects, not branches: a value changes only where the arm is good)
                _add_if(W, i0 + (R_MS + M_IAE) * LB, w * a0, good)
                _add_if(W, i0 + (R_MS + M_IAE + 1) * LB, w * a1, good)
                _add_if(W, i0 + (R_MS + M_IAE + 2) * LB, w * a2, good)
                _add_if(W, i0 + (R_MS + M_IAE + 3) * LB, w * a3, good)
                _add_if(W, i0 + (R_MS + M_ITAE) * LB, wt * a0, good)
                _add_if(W, i0 + (R_MS + M_ITAE + 1) * LB, wt * a1, good)
                _add_if(W, i0 + (R_MS + M_ITAE + 2) * LB, wt * a2, good)
                _add_if(W, i0 + (R_MS + M_ITAE + 3) * LB, wt * a3, good)
                _add_if(W, i0 + (R_MS + M_ISE) * LB, w * a0 * a0, good)
                _add_if(W, i0 + (R_MS + M_ISE + 1) * LB, w * a1 * a1, good)
                _add_if(W, i0 + (R_MS + M_ISE + 2) * LB, w * a2 * a2, good)
                _add_if(W, i0 + (R_MS + M_ISE + 3) * LB, w * a3 * a3, good)
                _add_if(W, i0 + (R_MS + M_ITSE) * LB, wt * a0 * a0, good)
                _add_if(W, i0 + (R_MS + M_ITSE + 1) * LB, wt * a1 * a1, good)
                _add_if(W, i0 + (R_MS + M_ITSE + 2) * LB, wt * a2 * a2, good)
                _add_if(W, i0 + (R_MS + M_ITSE + 3) * LB, wt * a3 * a3, good)
                _max_if(W, i0 + (R_MS + M_PEAK_E) * LB, a0, good)
                _max_if(W, i0 + (R_MS + M_PEAK_E + 1) * LB, a1, good)
                _max_if(W, i0 + (R_MS + M_PEAK_E + 2) * LB, a2, good)
                _max_if(W, i0 + (R_MS + M_PEAK_E + 3) * LB, a3, good)
                _add_if(W, i0 + (R_MS + M_EFFORT) * LB, w * u0 * u0, good)
                _add_if(W, i0 + (R_MS + M_EFFORT + 1) * LB, w * u1 * u1, good)
                _max_if(W, i0 + (R_MS + M_PEAK_U) * LB, abs(u0), good)
                _max_if(W, i0 + (R_MS + M_PEAK_U + 1) * LB, abs(u1), good)
                tv = good & (not first)
                _add_if(W, i0 + (R_MS + M_TV_U) * LB, abs(u0 - W[_u(i0 + (R_UP + 0) * LB)]), tv)
                _add_if(W, i0 + (R_MS + M_TV_U + 1) * LB, abs(u1 - W[_u(i0 + (R_UP + 1) * LB)]), tv)
                W[_u(i0 + (R_UP + 0) * LB)] = u0 if good else W[_u(i0 + (R_UP + 0) * LB)]
                W[_u(i0 + (R_UP + 1) * LB)] = u1 if good else W[_u(i0 + (R_UP + 1) * LB)]
                W[_u(i0 + (R_U + 0) * LB)] = u0
                W[_u(i0 + (R_U + 1) * LB)] = u1
                n0, n1, n2, n3, n4, n5, n6, n7, far, bad = lane_step(
                    False, cp, h, t, tn, (q0, q1, q2, q3), (s0, s1, s2, s3),
                    W[_u(i0 + R_CS * LB)], W[_u(i0 + (R_CS + 1) * LB)], (u0, u1, dz0, dz1, dz2, dz3),
                    _rows6(W, i0, R_D), refs, _rows8(W, i0, R_P), bound, nz)
                W[_u(i0 + (R_YN + 0) * LB)] = n0
                W[_u(i0 + (R_YN + 1) * LB)] = n1
                W[_u(i0 + (R_YN + 2) * LB)] = n2
                W[_u(i0 + (R_YN + 3) * LB)] = n3
                W[_u(i0 + (R_YN + 4) * LB)] = n4
                W[_u(i0 + (R_YN + 5) * LB)] = n5
                W[_u(i0 + (R_YN + 6) * LB)] = n6
                W[_u(i0 + (R_YN + 7) * LB)] = n7
                FL[_u(b)] = (0 if fin else 1) | (2 if far else 0) | (4 if bad else 0)
        # per arm, after the lanes: recording, status, the steps to redo
        if rec:
            t_rec[ir] = t
            for i in range(4):
                xd_rec[ir, i] = xd0[i]
            if shared_d:
                d_rec[0, ir, 0] = W[at(0, R_D)]
                d_rec[0, ir, 1] = W[at(0, R_D + 1)]
        for b in range(nb):
            if status[b] != OK:
                continue
            f = FL[b]
            if f & 1:
                status[b] = DIVERGED
                t_div[b] = t
                continue
            if rec:
                for i in range(4):
                    x_rec[b, ir, i] = W[at(b, R_Y + i)]
                u_rec[b, ir, 0] = W[at(b, R_U + 0)]
                u_rec[b, ir, 1] = W[at(b, R_U + 1)]
                if not shared_d:
                    d_rec[b, ir, 0] = W[at(b, R_D + 0)]
                    d_rec[b, ir, 1] = W[at(b, R_D + 1)]
                if nsig > 0:
                    for i in range(4):
                        xa[i] = W[at(b, R_Y + i)]
                    for c in range(nz):
                        za[c] = W[at(b, R_Y + 4 + c)]
                    dd[0] = W[at(b, R_D + 0)]
                    dd[1] = W[at(b, R_D + 1)]
                    _LAW(t, xa, xd0, ad0, dd, za, cp, ref, dist[0 if shared_d else b], u, zo, sg)
                    for c in range(nsig):
                        s_rec[b, ir, c] = sg[c]
            if last:
                continue
            if f & 2:       # a stage outside the series: this arm's step again, exactly
                i0 = at(b, 0)
                q0, q1, q2, q3 = _rows4(W, i0, R_Y)
                s0, s1, s2, s3 = _rows4(W, i0, R_Y + 4)
                u0, u1, dz0, dz1, dz2, dz3 = _LAW_U(cp, t, q0, q1, q2, q3, r00, r01, r02, r03,
                                                    s0, s1, s2, s3)
                n0, n1, n2, n3, n4, n5, n6, n7, far, bad = lane_step(
                    True, cp, h, t, tn, (q0, q1, q2, q3), (s0, s1, s2, s3),
                    W[_u(i0 + R_CS * LB)], W[_u(i0 + (R_CS + 1) * LB)], (u0, u1, dz0, dz1, dz2, dz3),
                    _rows6(W, i0, R_D), refs, _rows8(W, i0, R_P), bound, nz)
                for i, val in enumerate((n0, n1, n2, n3, n4, n5, n6, n7)):
                    W[_u(i0 + (R_YN + i) * LB)] = val
                f = 4 if bad else 0
            for i in range(LANE_ROWS):
                W[at(b, R_Y + i)] = W[at(b, R_YN + i)]
            if f & 4:
                status[b] = DIVERGED
                t_div[b] = t + h
        if rec:
            ir += 1
    for b in range(nb):
        for c in range(N_METRICS):
            metrics[b, c] = W[at(b, R_MS + c)]
    return ir


#: The functions each generated lane module holds, in order.
LANE_TEMPLATES = (ref_state, step_times, step_signals, at, _u, _add_if, _max_if, _rows4, _rows6,
                  _rows8, lane_stage, lane_step, run_lanes)
