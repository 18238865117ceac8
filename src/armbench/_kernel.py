"""The compiled closed-loop integrator (fixed-step classic RK4, Simulink ode4).

One loop serves every built-in controller and any batch size: time is the outer
loop, arms the inner one, signals shared by all arms are evaluated once per stage
time.  Modes:

* ``CONTINUOUS``: the law is evaluated at every RK4 stage and its state ``z`` is
  integrated with the plant (``zout`` is ``dz/dt``).
* ``SAMPLED``: a continuous law evaluated every ``sps`` steps, output held
  (zero-order hold), its state advanced by forward Euler over the sample time.
* ``DISCRETE``: a discrete law evaluated every ``sps`` steps (``zout`` is the next
  state), output held.

Metrics are accumulated on the fly over every step (trapezoidal rule), so a run
needs no stored trajectory to be scored; trajectories are recorded every
``rec_every`` steps for plots.
"""

from __future__ import annotations

import math
import threading

import numpy as np
from numba import njit
from numba.core.compiler import Compiler

from ._laws import call_law
from .plants.two_link import N_PARAMS, accel, cos_sin_near, cos_sin_step, xdot_trig
from .signals.program import signal_eval

CONTINUOUS, SAMPLED, DISCRETE = 0, 1, 2
OK, DIVERGED = 0, 1

#: Columns of the metrics array written by the kernel.
M_IAE, M_ITAE, M_ISE, M_ITSE, M_PEAK_E = 0, 4, 8, 12, 16
M_EFFORT, M_PEAK_U, M_TV_U = 20, 22, 24
N_METRICS = 26


@njit(cache=True, error_model="numpy", inline="always")
def _accumulate(m, b, t, w, e, u0, u1, up, first):
    """Add one step to the running metrics of arm ``b`` (row ``m[b]``)."""
    for i in range(4):
        a = abs(e[i])
        m[b, M_IAE + i] += w * a
        m[b, M_ITAE + i] += w * t * a
        m[b, M_ISE + i] += w * a * a
        m[b, M_ITSE + i] += w * t * a * a
        if a > m[b, M_PEAK_E + i]:
            m[b, M_PEAK_E + i] = a
    m[b, M_EFFORT] += w * u0 * u0
    m[b, M_EFFORT + 1] += w * u1 * u1
    if abs(u0) > m[b, M_PEAK_U]:
        m[b, M_PEAK_U] = abs(u0)
    if abs(u1) > m[b, M_PEAK_U + 1]:
        m[b, M_PEAK_U + 1] = abs(u1)
    if not first:
        m[b, M_TV_U] += abs(u0 - up[b, 0])
        m[b, M_TV_U + 1] += abs(u1 - up[b, 1])


@njit(cache=True, error_model="numpy", inline="always")
def _ref_state(ref, t, out, v, dv):
    signal_eval(ref, t, v, dv, True)
    out[0] = v[0]
    out[1] = dv[0]
    out[2] = v[1]
    out[3] = dv[1]


def workspace(nb: int, nz: int, nsig: int, npar: int) -> tuple:
    """The buffers :func:`run_batch_template` works on, for ``nb`` arms."""
    z = np.zeros
    nzb, nsb = max(nz, 1), max(nsig, 1)
    return (z((nb, 4 + nz)), z((nb, 2)), z((nb, 2)), z((nb, nsb)), z((nb, 2)),
            z(4), z(nzb), z(4), z(nzb), z(4), z(4), z(4), z(2), z(2), z(2), z(2), z(2),
            z((4, 4 + nz)), z(4), z(2), z(2), z(2), z(nzb), z(nsb), z(4), z(4), z(npar))


def run_batch_template(law_id, cp, nz, nsig, mode, sps, ts, x0, z0, p, ref, dist,
              t0, h, n_steps, rec_every, bound,
              t_rec, x_rec, xd_rec, u_rec, d_rec, s_rec, metrics, status, t_div, ws):
    """Integrate ``B`` arms over ``n_steps`` steps of size ``h``; see the module docstring.

    Shapes: ``x0 (B, 4)``, ``z0 (B, nz)``, ``p (B, 9)``, ``ref (n, 9)``, ``dist (Bd, n, 9)``
    with ``Bd`` 1 (shared) or ``B``; outputs ``x_rec (B, R, 4)``, ``xd_rec (R, 4)``,
    ``u_rec (B, R, 2)``, ``d_rec (Bd, R, 2)``, ``s_rec (B, R, nsig)``,
    ``metrics (B, N_METRICS)``, ``status (B,)`` and ``t_div (B,)``.

    ``ws`` is the work space from :func:`workspace`.  The inner loop works on these
    preallocated one-arm buffers (no array is made per step), so the loop allocates
    nothing and, for a law that allocates nothing, compiles without reference counting.
    """
    nb = x0.shape[0]
    shared_d = dist.shape[0] == 1
    ny = 4 + nz if mode == CONTINUOUS else 4
    (y, uh, up, sh, dend, xa, za, xs, zs, xd0, xd1, xd2, dd0, dd1, dd2, v, dv, ks, xdt, ddt,
     u, ua, zo, sg, e, xdot, pb) = ws
    for b in range(nb):
        for i in range(4):
            y[b, i] = x0[b, i]
        for c in range(nz):
            y[b, 4 + c] = z0[b, c]
        status[b] = OK
        t_div[b] = math.nan
        for c in range(N_METRICS):
            metrics[b, c] = 0.0
    dist0 = dist[0]
    distb = dist0
    # signals at the end of a step are those at the start of the next one (dend: per arm)
    _ref_state(ref, t0, xd2, v, dv)
    if shared_d:
        signal_eval(dist0, t0, dd2, dv, False)
    else:
        for b in range(nb):
            signal_eval(dist[b], t0, dd0, dv, False)
            dend[b, 0] = dd0[0]
            dend[b, 1] = dd0[1]
    ir = 0
    for k in range(n_steps + 1):
        t = t0 + k * h
        tn = t0 + (k + 1) * h
        last = k == n_steps
        for i in range(4):
            xd0[i] = xd2[i]
        if not last:
            _ref_state(ref, t + 0.5 * h, xd1, v, dv)
            _ref_state(ref, tn, xd2, v, dv)
        if shared_d:
            dd0[0] = dd2[0]
            dd0[1] = dd2[1]
            if not last:
                signal_eval(dist0, t + 0.5 * h, dd1, dv, False)
                signal_eval(dist0, tn, dd2, dv, False)
        rec = (k % rec_every == 0) or last
        if rec:
            t_rec[ir] = t
            for i in range(4):
                xd_rec[ir, i] = xd0[i]
            if shared_d:
                d_rec[0, ir, 0] = dd0[0]
                d_rec[0, ir, 1] = dd0[1]
        sample = mode != CONTINUOUS and k % sps == 0 and not last
        w = h if (k > 0 and not last) else 0.5 * h
        for b in range(nb):
            if status[b] != OK:
                continue
            for i in range(p.shape[1]):
                pb[i] = p[b, i]
            for i in range(4):
                xa[i] = y[b, i]
            for c in range(nz):
                za[c] = y[b, 4 + c]
            if not shared_d:
                distb = dist[b]
                dd0[0] = dend[b, 0]
                dd0[1] = dend[b, 1]
                if not last:
                    signal_eval(distb, t + 0.5 * h, dd1, dv, False)
                    signal_eval(distb, tn, dd2, dv, False)
                    dend[b, 0] = dd2[0]
                    dend[b, 1] = dd2[1]
            # output at the major step t
            if mode == CONTINUOUS or sample:
                call_law(law_id, t, xa, xd0, dd0, za, cp, ref, distb,
                         u, zo, sg)
                uh[b, 0] = u[0]
                uh[b, 1] = u[1]
                for c in range(nsig):
                    sh[b, c] = sg[c]
                if mode == CONTINUOUS:
                    for c in range(nz):
                        ks[0, 4 + c] = zo[c]
                else:
                    for c in range(nz):
                        if mode == SAMPLED:
                            za[c] += ts * zo[c]
                        else:
                            za[c] = zo[c]
                        y[b, 4 + c] = za[c]
            ua[0] = uh[b, 0]
            ua[1] = uh[b, 1]
            if not (math.isfinite(ua[0]) and math.isfinite(ua[1])):
                status[b] = DIVERGED
                t_div[b] = t
                continue
            for i in range(4):
                e[i] = xa[i] - xd0[i]
            _accumulate(metrics, b, t, w, e, ua[0], ua[1], up, k == 0)
            up[b, 0] = ua[0]
            up[b, 1] = ua[1]
            if rec:
                for i in range(4):
                    x_rec[b, ir, i] = xa[i]
                u_rec[b, ir, 0] = ua[0]
                u_rec[b, ir, 1] = ua[1]
                if not shared_d:
                    d_rec[b, ir, 0] = dd0[0]
                    d_rec[b, ir, 1] = dd0[1]
                for c in range(nsig):
                    s_rec[b, ir, c] = sh[b, c]
            if last:
                continue
            # --- one RK4 step (stages written out: no helper with array arguments
            # in the hot loop, which numba's reference counting makes slow) ------
            cq = math.cos(xa[2])
            sq = math.sin(xa[2])
            xdot_trig(xa, cq, sq, ua[0], ua[1], dd0[0], dd0[1], pb, xdot)
            for i in range(4):
                ks[0, i] = xdot[i]
            for s in range(3):
                frac = 0.5 if s < 2 else 1.0
                for i in range(4):
                    xs[i] = xa[i] + frac * h * ks[s, i]
                    xdt[i] = xd1[i] if s < 2 else xd2[i]
                ddt[0] = dd1[0] if s < 2 else dd2[0]
                ddt[1] = dd1[1] if s < 2 else dd2[1]
                cqs, sqs = cos_sin_near(cq, sq, xa[2], xs[2])
                if mode == CONTINUOUS:
                    for c in range(nz):
                        zs[c] = za[c] + frac * h * ks[s, 4 + c]
                    call_law(law_id, t + 0.5 * h if s < 2 else tn, xs, xdt, ddt, zs, cp, ref,
                             distb, u, zo, sg)
                    for c in range(nz):
                        ks[s + 1, 4 + c] = zo[c]
                    xdot_trig(xs, cqs, sqs, u[0], u[1], ddt[0], ddt[1], pb, xdot)
                else:
                    xdot_trig(xs, cqs, sqs, ua[0], ua[1], ddt[0], ddt[1], pb, xdot)
                for i in range(4):
                    ks[s + 1, i] = xdot[i]
            bad = False
            for i in range(ny):
                val = y[b, i] + h / 6.0 * (ks[0, i] + 2.0 * ks[1, i] + 2.0 * ks[2, i] + ks[3, i])
                y[b, i] = val
                if not (abs(val) <= bound):
                    bad = True
            if bad:
                status[b] = DIVERGED
                t_div[b] = t + h
        if rec:
            ir += 1
    return ir


# ------------------------------------------------------------------ the lane loop
# For the laws that have a form on scalars (``_laws.LANE_LAWS``: PID, the table fuzzy
# law), a second loop keeps the arms in lanes, one arm per column of a blocked
# ``(row, arm)`` buffer, and does one whole RK4 step of every arm in one loop over the arms with no
# branch on the arm.  Compiled with the arrays declared free of aliasing, that loop is
# vectorised (four or eight arms per instruction, the table reads as gathers).  It does
# the same arithmetic in the same order as :func:`run_batch_template`, so its results
# are bit-identical (tested).  What differs per arm is done around it, arm by arm: the
# disturbance and the one sin/cos per step before, and after it the recording, the
# status and the rare step whose stage increments are too large for the angle-addition
# series (redone with :func:`cos_sin_near`, as the other loop does).

_LAW_U = _LAW = None      # the law in scalar and array form, bound in each generated copy
LANE_ROWS = 8             # state rows per arm: x (4) and a law state of up to 4
# The lane buffer holds blocks of LB arms; in each block, row r of arm i is at r * LB + i.
# The rows' distances are then constants, which LLVM needs to vectorise the loop.
LB = 64
R_Y, R_YN, R_P, R_CS, R_D, R_MS, R_U, R_UP = 0, 8, 16, 25, 27, 33, 59, 61
LANE_STRIDE = 63 * LB


def lane_workspace(nb: int, nsig: int) -> tuple:
    """The buffers :func:`run_lanes_template` works on, for ``nb`` arms."""
    z = np.zeros
    nblk = -(-nb // LB)
    return (z(nblk * LANE_STRIDE), np.zeros(nb, np.int64),
            z(4), z(4), z(4), z(2), z(2), z(2), z(4), z(4), z(2), z(4), z(max(nsig, 1)))


@njit(cache=True, error_model="numpy", inline="always")
def _at(b, row):
    """Index of arm ``b``'s value in ``row`` of the lane buffer."""
    return (b // LB) * LANE_STRIDE + row * LB + b % LB


@njit(cache=True, error_model="numpy", inline="always")
def _u(i):
    """An index as unsigned: numba then adds no negative-index wrap-around, which would
    hide the address pattern from LLVM's vectoriser."""
    return np.uint64(i)


@njit(cache=True, error_model="numpy", inline="always")
def _add_if(w, i, v, cond):
    i = _u(i)
    w[i] = w[i] + v if cond else w[i]


@njit(cache=True, error_model="numpy", inline="always")
def _max_if(w, i, v, cond):
    i = _u(i)
    w[i] = v if cond & (v > w[i]) else w[i]


@njit(cache=True, error_model="numpy", inline="always")
def _rows4(w, i, r):
    return (w[_u(i + r * LB)], w[_u(i + (r + 1) * LB)], w[_u(i + (r + 2) * LB)],
            w[_u(i + (r + 3) * LB)])


@njit(cache=True, error_model="numpy", inline="always")
def _rows6(w, i, r):
    a0, a1, a2, a3 = _rows4(w, i, r)
    return a0, a1, a2, a3, w[_u(i + (r + 4) * LB)], w[_u(i + (r + 5) * LB)]


@njit(cache=True, error_model="numpy", inline="always")
def _rows8(w, i, r):
    a0, a1, a2, a3 = _rows4(w, i, r)
    b0, b1, b2, b3 = _rows4(w, i, r + 4)
    return a0, a1, a2, a3, b0, b1, b2, b3


def _lane_stage_template(exact, cp, fh, x, z, k, c, s, tt, r, d0, d1, par):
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
        cs, ss = cos_sin_near(c, s, x2, y2)
    else:
        far = not (abs(y2 - x2) < 0.01)
        cs, ss = cos_sin_step(c, s, y2 - x2)
    r0, r1, r2, r3 = r
    v0, v1, e0, e1, e2, e3 = _LAW_U(cp, tt, y0, y1, y2, y3, r0, r1, r2, r3, w0, w1, w2, w3)
    b1, b3 = accel(y1, y3, cs, ss, v0, v1, d0, d1, p1, p2, p3, p4, fv1, fv2, fc1, fc2, 0.0)
    return y1, b1, y3, b3, e0, e1, e2, e3, far


def _lane_step_template(exact, cp, h, t, tn, x, z, c, s, out0, dist, refs, par, bound, nz):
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
    a1, a3 = accel(x1, x3, c, s, u0, u1, da0, da1, p1, p2, p3, p4, fv1, fv2, fc1, fc2, 0.0)
    hh = 0.5 * h
    mid = (r10, r11, r12, r13)
    k20, k21, k22, k23, e0, e1, e2, e3, far2 = _lane_stage_template(
        exact, cp, hh, x, z, (x1, a1, x3, a3, dz0, dz1, dz2, dz3), c, s, t + hh, mid, db0, db1, par)
    k30, k31, k32, k33, f0, f1, f2, f3, far3 = _lane_stage_template(
        exact, cp, hh, x, z, (k20, k21, k22, k23, e0, e1, e2, e3), c, s, t + hh, mid, db0, db1, par)
    y1, b1, y3, b3, g0, g1, g2, g3, far4 = _lane_stage_template(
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


def run_lanes_template(cp, nz, nsig, x0, z0, p, ref, dist, t0, h, n_steps, rec_every, bound,
                       t_rec, x_rec, xd_rec, u_rec, d_rec, s_rec, metrics, status, t_div,
                       W, FL, xd0, xd1, xd2, v, dv, dd, xa, za, u, zo, sg):
    """:func:`run_batch_template` for a continuous law with a scalar form (same arguments
    less the law id and the mode, and the buffers of :func:`lane_workspace` in place of
    ``ws``: as separate arguments, each declared free of aliasing); the plant's friction
    must be the paper's ``sign()`` (``friction_eps`` zero)."""
    nb = x0.shape[0]
    shared_d = dist.shape[0] == 1
    for b in range(nb):
        for i in range(4):
            W[_at(b, R_Y + i)] = x0[b, i]
        for c in range(LANE_ROWS - 4):
            W[_at(b, R_Y + 4 + c)] = z0[b, c] if c < nz else 0.0
        for i in range(N_PARAMS):
            W[_at(b, R_P + i)] = p[b, i]
        status[b] = OK
        t_div[b] = math.nan
        for c in range(N_METRICS):
            W[_at(b, R_MS + c)] = 0.0
    _ref_state(ref, t0, xd2, v, dv)
    for b in range(nb):
        signal_eval(dist[0 if shared_d else b], t0, dd, dv, False)
        W[_at(b, R_D + 4)] = dd[0]
        W[_at(b, R_D + 5)] = dd[1]
    ir = 0
    for k in range(n_steps + 1):
        t = t0 + k * h
        tn = t0 + (k + 1) * h
        last = k == n_steps
        first = k == 0
        for i in range(4):
            xd0[i] = xd2[i]
        if not last:
            _ref_state(ref, t + 0.5 * h, xd1, v, dv)
            _ref_state(ref, tn, xd2, v, dv)
        rec = (k % rec_every == 0) or last
        w = h if (k > 0 and not last) else 0.5 * h
        # per arm, before the lanes: the disturbance and the step's sin/cos
        m0 = m1 = e0 = e1 = 0.0
        if shared_d and not last:
            signal_eval(dist[0], t + 0.5 * h, dd, dv, False)
            m0, m1 = dd[0], dd[1]
            signal_eval(dist[0], tn, dd, dv, False)
            e0, e1 = dd[0], dd[1]
        for b in range(nb):
            W[_at(b, R_D + 0)] = W[_at(b, R_D + 4)]
            W[_at(b, R_D + 1)] = W[_at(b, R_D + 5)]
            if not last:
                if shared_d:
                    W[_at(b, R_D + 2)] = m0
                    W[_at(b, R_D + 3)] = m1
                    W[_at(b, R_D + 4)] = e0
                    W[_at(b, R_D + 5)] = e1
                elif status[b] == OK:
                    signal_eval(dist[b], t + 0.5 * h, dd, dv, False)
                    W[_at(b, R_D + 2)] = dd[0]
                    W[_at(b, R_D + 3)] = dd[1]
                    signal_eval(dist[b], tn, dd, dv, False)
                    W[_at(b, R_D + 4)] = dd[0]
                    W[_at(b, R_D + 5)] = dd[1]
            W[_at(b, R_CS + 0)] = math.cos(W[_at(b, R_Y + 2)])
            W[_at(b, R_CS + 1)] = math.sin(W[_at(b, R_Y + 2)])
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
                n0, n1, n2, n3, n4, n5, n6, n7, far, bad = _lane_step_template(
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
                d_rec[0, ir, 0] = W[_at(0, R_D)]
                d_rec[0, ir, 1] = W[_at(0, R_D + 1)]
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
                    x_rec[b, ir, i] = W[_at(b, R_Y + i)]
                u_rec[b, ir, 0] = W[_at(b, R_U + 0)]
                u_rec[b, ir, 1] = W[_at(b, R_U + 1)]
                if not shared_d:
                    d_rec[b, ir, 0] = W[_at(b, R_D + 0)]
                    d_rec[b, ir, 1] = W[_at(b, R_D + 1)]
                if nsig > 0:
                    for i in range(4):
                        xa[i] = W[_at(b, R_Y + i)]
                    for c in range(nz):
                        za[c] = W[_at(b, R_Y + 4 + c)]
                    dd[0] = W[_at(b, R_D + 0)]
                    dd[1] = W[_at(b, R_D + 1)]
                    _LAW(t, xa, xd0, dd, za, cp, ref, dist[0 if shared_d else b], u, zo, sg)
                    for c in range(nsig):
                        s_rec[b, ir, c] = sg[c]
            if last:
                continue
            if f & 2:       # a stage outside the series: this arm's step again, exactly
                i0 = _at(b, 0)
                q0, q1, q2, q3 = _rows4(W, i0, R_Y)
                s0, s1, s2, s3 = _rows4(W, i0, R_Y + 4)
                u0, u1, dz0, dz1, dz2, dz3 = _LAW_U(cp, t, q0, q1, q2, q3, r00, r01, r02, r03,
                                                    s0, s1, s2, s3)
                n0, n1, n2, n3, n4, n5, n6, n7, far, bad = _lane_step_template(
                    True, cp, h, t, tn, (q0, q1, q2, q3), (s0, s1, s2, s3),
                    W[_u(i0 + R_CS * LB)], W[_u(i0 + (R_CS + 1) * LB)], (u0, u1, dz0, dz1, dz2, dz3),
                    _rows6(W, i0, R_D), refs, _rows8(W, i0, R_P), bound, nz)
                for i, val in enumerate((n0, n1, n2, n3, n4, n5, n6, n7)):
                    W[_u(i0 + (R_YN + i) * LB)] = val
                f = 4 if bad else 0
            for i in range(LANE_ROWS):
                W[_at(b, R_Y + i)] = W[_at(b, R_YN + i)]
            if f & 4:
                status[b] = DIVERGED
                t_div[b] = t + h
        if rec:
            ir += 1
    for b in range(nb):
        for c in range(N_METRICS):
            metrics[b, c] = W[_at(b, R_MS + c)]
    return ir


# ------------------------------------------------------------------ one loop per law
# The loop above is the single source.  For speed each built-in law gets its own
# compiled copy in which the law is called directly: a call that could reach every law
# makes numba reference-count the array arguments at every step.  The copies are
# written as modules into the cache folder, so numba can cache them.
#
# A law that allocates nothing (compiled with ``_nrt=False``: PID, hold, the table
# fuzzy law) gets a loop compiled without reference counting, with the law and the
# plant inlined into it.  A call to a compiled function passes every array argument as
# a seven-to-nine-word structure, which costs more than a PID law; inlining removes
# that, and without reference counting the inlined code adds no atomic increments.
# Laws that allocate (exact fuzzy inference, MPC) are called as functions from a loop
# with reference counting.

_GENERATED: dict[int, object] = {}
run_batch = njit(cache=True, error_model="numpy", nogil=True)(run_batch_template)


_HEADER = ("# Generated by armbench from armbench._kernel; do not edit.\n"
           "import math\n\nimport numpy as np\nfrom numba import njit\n\n"
           "from armbench._kernel import *  # noqa: F403\n"
           "from armbench._kernel import (NoAliasCompiler, _accumulate, _add_if, _at, _u,  # noqa: F401\n"
           "    _max_if, _ref_state, _rows4, _rows6, _rows8)\n"
           "from armbench.plants.two_link import accel, cos_sin_near, cos_sin_step, xdot_trig  # noqa\n"
           "from armbench.signals.program import signal_eval  # noqa: F401\n"
           "from armbench import _laws\n\n")


def _generated_source(law_name: str, nrt_free: bool) -> str:
    import inspect

    src = inspect.getsource(run_batch_template)
    src = src.replace("def run_batch_template(", "def run_batch(")
    src = src.replace("call_law(law_id, ", "_LAW(")
    if nrt_free:
        law = f"njit(inline=\"always\", error_model=\"numpy\")(_laws.{law_name}.py_func)"
        deco = ('@njit(cache=True, error_model="numpy", nogil=True, _nrt=False, '
                'pipeline_class=NoAliasCompiler)\n')
    else:
        law = f"_laws.{law_name}"
        deco = '@njit(cache=True, error_model="numpy", nogil=True, pipeline_class=NoAliasCompiler)\n'
    return _HEADER + f"_LAW = {law}\n\n\n" + deco + src


def _lane_source(law_name: str, lane_name: str) -> str:
    import inspect

    stage = inspect.getsource(_lane_stage_template).replace("def _lane_stage_template(",
                                                            "def _lane_stage(")
    step = inspect.getsource(_lane_step_template).replace("def _lane_step_template(",
                                                          "def _lane_step(")
    loop = inspect.getsource(run_lanes_template).replace("def run_lanes_template(",
                                                         "def run_lanes(")
    loop = loop.replace("_lane_step_template(", "_lane_step(")
    step = step.replace("_lane_stage_template(", "_lane_stage(")
    return (_HEADER
            + f"_LAW = njit(inline=\"always\", error_model=\"numpy\")(_laws.{law_name}.py_func)\n"
            + f"_LAW_U = _laws.{lane_name}\n\n\n"
            + '@njit(cache=True, error_model="numpy", inline="always")\n' + stage + "\n\n"
            + '@njit(cache=True, error_model="numpy", inline="always")\n' + step + "\n\n"
            + '@njit(cache=True, error_model="numpy", nogil=True, _nrt=False, '
              'pipeline_class=NoAliasCompiler)\n' + loop)


class NoAliasCompiler(Compiler):
    """numba's compiler with every array argument declared free of aliasing (LLVM
    ``noalias``), as C's ``restrict``: the loops' arrays never overlap, and knowing it
    lets LLVM keep values in registers and vectorise the lane loop."""

    def define_pipelines(self):
        self.state.flags.noalias = True
        return super().define_pipelines()


def kernel_for(law_id: int):
    """The compiled loop specialised to one law (the generic loop if that cannot be made).

    The loops release the GIL, so threads may run them in parallel; this function may be
    called from several threads.
    """
    if law_id in _GENERATED:
        return _GENERATED[law_id]
    with _LOCK:
        if law_id not in _GENERATED:
            _GENERATED[law_id] = _make_kernel(law_id)
    return _GENERATED[law_id]


_LOCK = threading.Lock()


def lane_kernel_for(law_id: int):
    """The lane loop (:func:`run_lanes_template`) of a law, or ``None`` if it has none."""
    if law_id in _LANES:
        return _LANES[law_id]
    with _LOCK:
        if law_id not in _LANES:
            from . import _laws

            names = _laws.LANE_LAWS.get(law_id)
            fn = None if names is None else _load_generated(
                f"armbench_lanes_{names[1]}", _lane_source(*names), "run_lanes")
            if fn is not None:
                _first_call(fn)
            _LANES[law_id] = fn
    return _LANES[law_id]


def _first_call(fn) -> None:
    """Compile (or load from the cache) a lane loop by a call on no arms.

    Where the processor has AVX-512, LLVM is told to use eight-wide vectors for it
    (LLVM's own choice on these processors is four: it prefers 256-bit vectors to
    keep the clock up, but this loop measures about 1.25x faster at eight).  LLVM's
    options are global to the process, so the option is set and reset around this
    compilation under numba's compiler lock.  The width changes no result: each lane
    does the same arithmetic.
    """
    import llvmlite.binding as llvm
    from numba.core.compiler_lock import global_compiler_lock

    z = np.zeros
    args = (z(1), 0, 0, z((0, 4)), z((0, 0)), z((0, N_PARAMS)), z((1, 9)), z((0, 1, 9)), 0.0,
            1e-3, 0, 1, 1e6, z(1), z((0, 1, 4)), z((1, 4)), z((0, 1, 2)), z((0, 1, 2)),
            z((0, 1, 0)), z((0, N_METRICS)), np.zeros(0, np.int64), z(0)) + lane_workspace(0, 0)
    wide = "+avx512f" in llvm.get_host_cpu_features().flatten().split(",")
    with global_compiler_lock:
        if wide:
            llvm.set_option("armbench", "-force-vector-width=8")
        try:
            fn(*args)
        finally:
            if wide:
                llvm.set_option("armbench", "-force-vector-width=0")


_LANES: dict[int, object] = {}


def _load_generated(modname: str, text: str, fname: str):
    """Write ``text`` as a module into the cache folder, import it and return ``fname``
    from it (``None`` where there is no cache folder)."""
    import importlib.util
    import os
    import sys
    from pathlib import Path

    import numba

    if not numba.config.CACHE_DIR:
        return None
    try:
        folder = Path(numba.config.CACHE_DIR) / "generated"
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / f"{modname}.py"
        if not path.exists() or path.read_text() != text:
            tmp = path.with_suffix(f".{os.getpid()}.tmp")   # processes may race here
            tmp.write_text(text)
            tmp.replace(path)
    except OSError:
        return None
    spec = importlib.util.spec_from_file_location(modname, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[modname] = mod       # numba's cache re-imports the module by name
    spec.loader.exec_module(mod)
    return getattr(mod, fname)


def _make_kernel(law_id: int):
    from . import _laws

    names = {_laws.HOLD: "hold_law", _laws.PID: "pid_law", _laws.FUZZY: "fuzzy_law",
             _laws.MPC: "mpc_law", _laws.FUZZY_TABLE: "fuzzy_table_law"}
    if law_id not in names:
        return run_batch
    nrt_free = getattr(_laws, names[law_id]).targetoptions.get("_nrt") is False
    fn = _load_generated(f"armbench_loop_{names[law_id]}",
                         _generated_source(names[law_id], nrt_free), "run_batch")
    return run_batch if fn is None else fn
