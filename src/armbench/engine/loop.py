"""The arm-by-arm compiled loop (fixed-step classic RK4, Simulink ode4), as a template.

The functions here are plain Python: :mod:`armbench.engine.specialise` copies them,
unchanged, into one module per (plant, law) pair, where the names in capitals and
the hooks below are bound, and compiles them there.  Time is the outer loop, arms the
inner one; signals shared by all arms are evaluated once per stage time.  Modes:

* ``CONTINUOUS``: the law is evaluated at every RK4 stage and its state ``z`` is
  integrated with the plant (``zout`` is ``dz/dt``).
* ``SAMPLED``: a continuous law evaluated every ``sps`` steps, output held
  (zero-order hold), its state advanced by forward Euler over the sample time.
* ``DISCRETE``: a discrete law evaluated every ``sps`` steps (``zout`` is the next
  state), output held.

Metrics are accumulated on the fly over every step (trapezoidal rule), so a run needs
no stored trajectory to be scored; trajectories are recorded every ``rec_every``
steps for plots.

Bound in each generated copy (placeholders here):

* sizes ``NQ`` (joints), ``NX = 2 NQ`` (states), ``NU`` (inputs, and disturbance
  channels) and the metric offsets of :func:`metric_layout` (``M_IAE`` ...);
* ``_LAW(t, x, xd, ad, d, z, p, ref, dist, u, zout, sig)``, the control law;
* ``LAG_Z``, ``LAG_P``: for a sampled law with an actuator lag (``CompiledLaw.lag``), the
  offsets of the lag's value at the sample in ``z`` and of its rate ``1 / tau`` in the law's
  parameters (``LAG_Z = -1``: no lag, the torque held);
* the plant's ``_AUX0(x) -> aux`` at a step's start, ``_AUXS(aux, x, xs) -> aux`` at a
  stage and ``_XDOT(x, aux, u, d, p, w, out)`` (:class:`armbench.plants.base.AuxHint`;
  for plants without one, hooks that compute nothing and call the plain ``xdot``).
"""

from __future__ import annotations

import math

import numpy as np

from ..signals.program import signal_eval, signal_eval2

CONTINUOUS, SAMPLED, DISCRETE = 0, 1, 2
OK, DIVERGED = 0, 1

NQ = NX = NU = 0                                       # sizes, bound per copy
LAG_Z, LAG_P = -1, 0                                   # the actuator lag, bound per copy
M_IAE = M_ITAE = M_ISE = M_ITSE = M_PEAK_E = M_EFFORT = M_PEAK_U = M_TV_U = 0
_LAW = _AUX0 = _AUXS = _XDOT = _PLANT_XDOT = None      # functions, bound per copy

#: Per state (``NX`` columns each), then per input (``NU`` columns each).
STATE_METRICS = ("IAE", "ITAE", "ISE", "ITSE", "peak_error")
INPUT_METRICS = ("effort", "peak_u", "tv_u")


def metric_layout(nx: int, nu: int) -> dict[str, tuple[int, int]]:
    """Metric name -> ``(first column, count)`` in the metrics array of a run."""
    out, o = {}, 0
    for name in STATE_METRICS:
        out[name] = (o, nx)
        o += nx
    for name in INPUT_METRICS:
        out[name] = (o, nu)
        o += nu
    return out


def n_metrics(nx: int, nu: int) -> int:
    return (len(STATE_METRICS)) * nx + len(INPUT_METRICS) * nu


def no_aux_start(x):
    """The plain plant's step values: none."""
    return 0.0


def no_aux_near(aux, x, xs):
    return 0.0


def plain_xdot(x, aux, u, d, p, w, out):
    """The plain plant's derivative behind the hook that takes the step's values."""
    _PLANT_XDOT(x, u, d, p, w, out)


def accumulate(m, b, t, w, e, ua, up, first):
    """Add one step to the running metrics of arm ``b`` (row ``m[b]``)."""
    for i in range(NX):
        a = abs(e[i])
        m[b, M_IAE + i] += w * a
        m[b, M_ITAE + i] += w * t * a
        m[b, M_ISE + i] += w * a * a
        m[b, M_ITSE + i] += w * t * a * a
        if a > m[b, M_PEAK_E + i]:
            m[b, M_PEAK_E + i] = a
    for j in range(NU):
        m[b, M_EFFORT + j] += w * ua[j] * ua[j]
        if abs(ua[j]) > m[b, M_PEAK_U + j]:
            m[b, M_PEAK_U + j] = abs(ua[j])
        if not first:
            m[b, M_TV_U + j] += abs(ua[j] - up[b, j])


def ref_state(ref, t, out, acc, v, dv):
    """The reference as a desired state ``out`` (interleaved) and its accelerations."""
    signal_eval2(ref, t, v, dv, acc)
    for j in range(NQ):
        out[2 * j] = v[j]
        out[2 * j + 1] = dv[j]


def step_times(t, h, tn, m):
    """The time of a step's start (``m`` 0), middle (1) or end (2)."""
    if m == 1:
        return t + 0.5 * h
    return t if m == 0 else tn


def step_signals(k, last, ref, dist, t, h, tn, shared_d, status, xd0, xd1, xd2, ad0, ad1, ad2,
                 dg, v, dv, dd, dvd):
    """The reference (``xd*``, ``ad*``) and disturbances (``dg[g, m]``, per program ``g``:
    one shared, or one per running arm) at step ``k``'s middle and end, and on the first
    step also its start; a step starts where the previous one ended.  Each signal is
    evaluated at one place in the loop: every inlined copy costs numba's compiler
    more than its evaluation costs the loop."""
    if k > 0:
        for i in range(NX):
            xd0[i] = xd2[i]
        for j in range(NQ):
            ad0[j] = ad2[j]
        for g in range(dist.shape[0]):
            for j in range(NU):
                dg[g, 0, j] = dg[g, 2, j]
    for m in range(0 if k == 0 else 1, 1 if last else 3):
        ts = step_times(t, h, tn, m)
        ref_state(ref, ts, xd0 if m == 0 else (xd1 if m == 1 else xd2),
                  ad0 if m == 0 else (ad1 if m == 1 else ad2), v, dv)
        for g in range(dist.shape[0]):
            if shared_d or status[g] == OK:
                signal_eval(dist[g], ts, dd, dvd, False)
                for j in range(NU):
                    dg[g, m, j] = dd[j]


def workspace(nb: int, nz: int, nsig: int, npar: int, nq: int, nu: int, nwork: int,
              nd: int = 1) -> tuple:
    """The buffers :func:`run_batch` works on, for ``nb`` arms and ``nd`` disturbance
    programs (1: shared, or one per arm)."""
    z = np.zeros
    nx = 2 * nq
    nzb, nsb = max(nz, 1), max(nsig, 1)
    return (z((nb, nx + nz)), z((nb, nu)), z((nb, nu)), z((nb, nsb)), z((nd, 3, nu)),
            z(nx), z(nzb), z(nx), z(nzb), z(nx), z(nx), z(nx), z(nq), z(nq), z(nq),
            z(nu), z(nu), z(nu), z(nq), z(nq), z(nu),
            z((4, nx + nz)), z(nx), z(nq), z(nu), z(nu), z(nu), z(nzb), z(nsb), z(nx), z(nx),
            z(npar), z(max(nwork, 1)), z(nu))


def run_batch(cp, nz, nsig, mode, sps, ts, x0, z0, p, ref, dist, t0, h, n_steps, k_from, k_to,
              ir0, rec_every, bound, t_rec, x_rec, xd_rec, u_rec, d_rec, s_rec, metrics, status,
              t_div, ws):
    """Integrate ``B`` arms over ``n_steps`` steps of size ``h``; see the module docstring.

    A call does the steps ``k_from <= k < k_to`` of the run (``0`` and ``n_steps + 1``: all
    of it; step ``n_steps`` only scores and records the end point) and returns the next
    record row, from ``ir0``.  A call from ``k_from > 0`` goes on where a call that stopped
    there left the arms, the metrics, the records and ``ws``, so a run made of several
    calls is the same run to the last bit; and a call of step ``k`` alone with ``n_steps
    = k``, on copies of that state, ends the run there, as a run of ``k`` steps would
    (``engine.compiled.run_compiled``'s ``splits``).

    Shapes: ``x0 (B, NX)``, ``z0 (B, nz)``, ``p (B, n_params)``, ``ref (n, 9)``,
    ``dist (Bd, n, 9)`` with ``Bd`` 1 (shared) or ``B``; outputs ``x_rec (B, R, NX)``,
    ``xd_rec (R, NX)``, ``u_rec (B, R, NU)``, ``d_rec (Bd, R, NU)``, ``s_rec (B, R, nsig)``,
    ``metrics (B, n_metrics)``, ``status (B,)`` and ``t_div (B,)``.

    ``ws`` is the work space from :func:`workspace`.  The inner loop works on these
    preallocated one-arm buffers (no array is made per step), so the loop allocates
    nothing and, for a law that allocates nothing, compiles without reference counting.
    """
    nb = x0.shape[0]
    shared_d = dist.shape[0] == 1
    ny = NX + nz if mode == CONTINUOUS else NX
    (y, uh, up, sh, dg, xa, za, xs, zs, xd0, xd1, xd2, ad0, ad1, ad2, dd0, dd1, dd2,
     v, dv, dvd, ks, xdt, adt, ddt, u, ua, zo, sg, e, xdot, pb, pw, us) = ws
    if k_from == 0:
        for b in range(nb):
            for i in range(NX):
                y[b, i] = x0[b, i]
            for c in range(nz):
                y[b, NX + c] = z0[b, c]
            status[b] = OK
            t_div[b] = math.nan
            for c in range(metrics.shape[1]):
                metrics[b, c] = 0.0
    distb = dist[0]
    ir = ir0
    for k in range(k_from, k_to):
        t = t0 + k * h
        tn = t0 + (k + 1) * h
        last = k == n_steps
        step_signals(k, last, ref, dist, t, h, tn, shared_d, status, xd0, xd1, xd2, ad0, ad1,
                     ad2, dg, v, dv, dd0, dvd)
        if shared_d:
            for j in range(NU):
                dd0[j] = dg[0, 0, j]
                dd1[j] = dg[0, 1, j]
                dd2[j] = dg[0, 2, j]
        rec = (k % rec_every == 0) or last
        if rec:
            t_rec[ir] = t
            for i in range(NX):
                xd_rec[ir, i] = xd0[i]
            if shared_d:
                for j in range(NU):
                    d_rec[0, ir, j] = dd0[j]
        sample = mode != CONTINUOUS and k % sps == 0 and not last
        w = h if (k > 0 and not last) else 0.5 * h
        for b in range(nb):
            if status[b] != OK:
                continue
            for i in range(p.shape[1]):
                pb[i] = p[b, i]
            for i in range(NX):
                xa[i] = y[b, i]
            for c in range(nz):
                za[c] = y[b, NX + c]
            if not shared_d:
                distb = dist[b]
                for j in range(NU):
                    dd0[j] = dg[b, 0, j]
                    dd1[j] = dg[b, 1, j]
                    dd2[j] = dg[b, 2, j]
            # output at the major step t
            if mode == CONTINUOUS or sample:
                _LAW(t, xa, xd0, ad0, dd0, za, cp, ref, distb, u, zo, sg)
                for j in range(NU):
                    uh[b, j] = u[j]
                for c in range(nsig):
                    sh[b, c] = sg[c]
                if mode == CONTINUOUS:
                    for c in range(nz):
                        ks[0, NX + c] = zo[c]
                else:
                    for c in range(nz):
                        if mode == SAMPLED:
                            za[c] += ts * zo[c]
                        else:
                            za[c] = zo[c]
                        y[b, NX + c] = za[c]
            finite = True
            for j in range(NU):
                ua[j] = uh[b, j]
                finite = finite and math.isfinite(ua[j])
            lag_t = 0.0
            if LAG_Z >= 0:
                # the lag's exact response to the held command, from its value at the sample
                # (the end point is no sample: the lag goes on from the last one)
                k_s = k - k % sps if not (last and k % sps == 0 and k > 0) else k - sps
                lag_t = t - (t0 + k_s * h)
                lag_g = math.exp(-lag_t * cp[LAG_P])
                for j in range(NU):
                    ua[j] = uh[b, j] + (za[LAG_Z + j] - uh[b, j]) * lag_g
            if not finite:
                status[b] = DIVERGED
                t_div[b] = t
                continue
            for i in range(NX):
                e[i] = xa[i] - xd0[i]
            accumulate(metrics, b, t, w, e, ua, up, k == 0)
            for j in range(NU):
                up[b, j] = ua[j]
            if rec:
                for i in range(NX):
                    x_rec[b, ir, i] = xa[i]
                for j in range(NU):
                    u_rec[b, ir, j] = ua[j]
                if not shared_d:
                    for j in range(NU):
                        d_rec[b, ir, j] = dd0[j]
                for c in range(nsig):
                    s_rec[b, ir, c] = sh[b, c]
            if last:
                continue
            # --- one RK4 step, its four stages in one loop: the plant (and the law)
            # at one place each, since numba's compiler copies a function into every
            # place it is called (no helper with array arguments in the hot loop,
            # which numba's reference counting makes slow) ---------------------------
            aux = _AUX0(xa)
            for s in range(4):
                frac = 0.5 if s < 3 else 1.0
                for i in range(NX):
                    xs[i] = xa[i] if s == 0 else xa[i] + frac * h * ks[s - 1, i]
                for j in range(NU):
                    ddt[j] = dd0[j] if s == 0 else (dd1[j] if s < 3 else dd2[j])
                auxs = aux if s == 0 else _AUXS(aux, xa, xs)
                if mode == CONTINUOUS and s > 0:
                    for i in range(NX):
                        xdt[i] = xd1[i] if s < 3 else xd2[i]
                    for j in range(NQ):
                        adt[j] = ad1[j] if s < 3 else ad2[j]
                    for c in range(nz):
                        zs[c] = za[c] + frac * h * ks[s - 1, NX + c]
                    _LAW(t + 0.5 * h if s < 3 else tn, xs, xdt, adt, ddt, zs, cp, ref, distb,
                         u, zo, sg)
                    for c in range(nz):
                        ks[s, NX + c] = zo[c]
                    for j in range(NU):
                        us[j] = u[j]
                elif LAG_Z >= 0 and s > 0:
                    lag_g = math.exp(-(lag_t + frac * h) * cp[LAG_P])
                    for j in range(NU):
                        us[j] = uh[b, j] + (za[LAG_Z + j] - uh[b, j]) * lag_g
                else:
                    for j in range(NU):
                        us[j] = ua[j]
                _XDOT(xs, auxs, us, ddt, pb, pw, xdot)
                for i in range(NX):
                    ks[s, i] = xdot[i]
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


def apply_law(t, x, xd, ad, d, z, params, ref, dist, u, zout, sig):
    """Evaluate the law for each arm of a batch (rows of every array but ``params``)."""
    for i in range(x.shape[0]):
        _LAW(t, x[i], xd[i], ad[i], d[i], z[i], params, ref, dist, u[i], zout[i], sig[i])


def xdot_batch(x, u, d, p, w, out):
    """The plant's derivative for each arm of a batch (rows of every array but ``w``)."""
    for i in range(x.shape[0]):
        _XDOT(x[i], _AUX0(x[i]), u[i], d[i], p[i], w, out[i])


#: The functions each generated loop module holds, in order.
LOOP_TEMPLATES = (accumulate, ref_state, step_times, step_signals, run_batch)
#: The hooks of a plant without an aux hint (:class:`armbench.plants.base.AuxHint`).
PLAIN_PLANT = (no_aux_start, no_aux_near, plain_xdot)
LAW_TEMPLATES = (apply_law,)
PLANT_TEMPLATES = (xdot_batch,)
