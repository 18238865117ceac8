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

import numpy as np
from numba import njit

from ._laws import call_law
from .plants.two_link import xdot_kernel
from .signals.program import signal_kernel

CONTINUOUS, SAMPLED, DISCRETE = 0, 1, 2
OK, DIVERGED = 0, 1

#: Columns of the metrics array written by the kernel.
M_IAE, M_ITAE, M_ISE, M_ITSE, M_PEAK_E = 0, 4, 8, 12, 16
M_EFFORT, M_PEAK_U, M_TV_U = 20, 22, 24
N_METRICS = 26


@njit(cache=True, error_model="numpy", inline="always")
def _accumulate(m, t, w, e, u, up, first):
    for i in range(4):
        a = abs(e[i])
        m[M_IAE + i] += w * a
        m[M_ITAE + i] += w * t * a
        m[M_ISE + i] += w * a * a
        m[M_ITSE + i] += w * t * a * a
        if a > m[M_PEAK_E + i]:
            m[M_PEAK_E + i] = a
    for j in range(2):
        m[M_EFFORT + j] += w * u[j] * u[j]
        if abs(u[j]) > m[M_PEAK_U + j]:
            m[M_PEAK_U + j] = abs(u[j])
        if not first:
            m[M_TV_U + j] += abs(u[j] - up[j])


@njit(cache=True, error_model="numpy", inline="always")
def _ref_state(ref, t, out, v, dv):
    signal_kernel(ref, t, v, dv)
    out[0] = v[0]
    out[1] = dv[0]
    out[2] = v[1]
    out[3] = dv[1]


@njit(cache=True, error_model="numpy")
def run_batch(law_id, cp, nz, nsig, mode, sps, ts, x0, z0, p, ref, dist,
              t0, h, n_steps, rec_every, bound,
              t_rec, x_rec, xd_rec, u_rec, d_rec, s_rec, metrics, status, t_div):
    """Integrate ``B`` arms over ``n_steps`` steps of size ``h``; see the module docstring.

    Shapes: ``x0 (B, 4)``, ``z0 (B, nz)``, ``p (B, 9)``, ``ref (n, 9)``, ``dist (Bd, n, 9)``
    with ``Bd`` 1 (shared) or ``B``; outputs ``x_rec (B, R, 4)``, ``xd_rec (R, 4)``,
    ``u_rec (B, R, 2)``, ``d_rec (Bd, R, 2)``, ``s_rec (B, R, nsig)``,
    ``metrics (B, N_METRICS)``, ``status (B,)`` and ``t_div (B,)``.
    """
    nb = x0.shape[0]
    shared_d = dist.shape[0] == 1
    ny = 4 + nz if mode == CONTINUOUS else 4
    y = np.empty((nb, 4 + nz))
    for b in range(nb):
        y[b, :4] = x0[b]
        y[b, 4:] = z0[b]
        status[b] = OK
        t_div[b] = math.nan
        for c in range(N_METRICS):
            metrics[b, c] = 0.0
    uh = np.zeros((nb, 2))          # held (sampled) or last-evaluated output
    up = np.zeros((nb, 2))          # output at the previous major step
    sh = np.zeros((nb, max(nsig, 1)))
    xd3 = np.empty((3, 4))
    d3 = np.empty((3, 2))
    v = np.empty(2)
    dv = np.empty(2)
    k1 = np.empty(4 + nz)
    k2 = np.empty(4 + nz)
    k3 = np.empty(4 + nz)
    k4 = np.empty(4 + nz)
    ys = np.empty(4 + nz)
    u = np.empty(2)
    zo = np.empty(max(nz, 1))
    sg = np.empty(max(nsig, 1))
    dd = np.empty(2)
    e = np.empty(4)
    xdot = np.empty(4)
    ir = 0
    for k in range(n_steps + 1):
        t = t0 + k * h
        last = k == n_steps
        _ref_state(ref, t, xd3[0], v, dv)
        if not last:
            _ref_state(ref, t + 0.5 * h, xd3[1], v, dv)
            _ref_state(ref, t + h, xd3[2], v, dv)
        if shared_d:
            signal_kernel(dist[0], t, d3[0], dv)
            if not last:
                signal_kernel(dist[0], t + 0.5 * h, d3[1], dv)
                signal_kernel(dist[0], t + h, d3[2], dv)
        rec = (k % rec_every == 0) or last
        if rec:
            t_rec[ir] = t
            xd_rec[ir] = xd3[0]
        sample = mode != CONTINUOUS and k % sps == 0 and not last
        w = h if (k > 0 and not last) else 0.5 * h
        for b in range(nb):
            if status[b] != OK:
                continue
            pb = p[b]
            if not shared_d:
                signal_kernel(dist[b], t, d3[0], dv)
                if not last:
                    signal_kernel(dist[b], t + 0.5 * h, d3[1], dv)
                    signal_kernel(dist[b], t + h, d3[2], dv)
            # output at the major step t
            if mode == CONTINUOUS:
                call_law(law_id, t, y[b, :4], xd3[0], d3[0], y[b, 4:], cp, ref, dist[0 if shared_d else b],
                    u, zo, sg)
                uh[b, 0] = u[0]
                uh[b, 1] = u[1]
                for c in range(nsig):
                    sh[b, c] = sg[c]
                for c in range(nz):
                    k1[4 + c] = zo[c]
            elif sample:
                call_law(law_id, t, y[b, :4], xd3[0], d3[0], y[b, 4:], cp, ref, dist[0 if shared_d else b],
                    u, zo, sg)
                uh[b, 0] = u[0]
                uh[b, 1] = u[1]
                for c in range(nsig):
                    sh[b, c] = sg[c]
                for c in range(nz):
                    if mode == SAMPLED:
                        y[b, 4 + c] += ts * zo[c]
                    else:
                        y[b, 4 + c] = zo[c]
            if not (math.isfinite(uh[b, 0]) and math.isfinite(uh[b, 1])):
                status[b] = DIVERGED
                t_div[b] = t
                continue
            for i in range(4):
                e[i] = y[b, i] - xd3[0, i]
            _accumulate(metrics[b], t, w, e, uh[b], up[b], k == 0)
            up[b, 0] = uh[b, 0]
            up[b, 1] = uh[b, 1]
            if rec:
                for i in range(4):
                    x_rec[b, ir, i] = y[b, i]
                u_rec[b, ir, 0] = uh[b, 0]
                u_rec[b, ir, 1] = uh[b, 1]
                if shared_d:
                    if b == 0:
                        d_rec[0, ir, 0] = d3[0, 0]
                        d_rec[0, ir, 1] = d3[0, 1]
                else:
                    d_rec[b, ir, 0] = d3[0, 0]
                    d_rec[b, ir, 1] = d3[0, 1]
                for c in range(nsig):
                    s_rec[b, ir, c] = sh[b, c]
            if last:
                continue
            # --- one RK4 step -------------------------------------------------
            xdot_kernel(y[b], uh[b, 0], uh[b, 1], d3[0, 0], d3[0, 1], pb, xdot)
            for i in range(4):
                k1[i] = xdot[i]
            for s in range(3):
                frac = 0.5 if s < 2 else 1.0
                kp = k1 if s == 0 else (k2 if s == 1 else k3)
                ko = k2 if s == 0 else (k3 if s == 1 else k4)
                ti = 1 if s < 2 else 2
                for i in range(ny):
                    ys[i] = y[b, i] + frac * h * kp[i]
                if mode == CONTINUOUS:
                    call_law(law_id, t + frac * h, ys[:4], xd3[ti], d3[ti], ys[4:], cp, ref,
                        dist[0 if shared_d else b], u, zo, sg)
                    for c in range(nz):
                        ko[4 + c] = zo[c]
                    dd[0] = u[0]
                    dd[1] = u[1]
                else:
                    dd[0] = uh[b, 0]
                    dd[1] = uh[b, 1]
                xdot_kernel(ys, dd[0], dd[1], d3[ti, 0], d3[ti, 1], pb, xdot)
                for i in range(4):
                    ko[i] = xdot[i]
            bad = False
            for i in range(ny):
                y[b, i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
                if not (abs(y[b, i]) <= bound):
                    bad = True
            if bad:
                status[b] = DIVERGED
                t_div[b] = t + h
        if rec:
            ir += 1
    return ir
