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

from ._laws import call_law
from .plants.two_link import cos_sin_near, xdot_trig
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
                if shared_d:
                    if b == 0:
                        d_rec[0, ir, 0] = dd0[0]
                        d_rec[0, ir, 1] = dd0[1]
                else:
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


def _generated_source(law_name: str, nrt_free: bool) -> str:
    import inspect

    src = inspect.getsource(run_batch_template)
    src = src.replace("def run_batch_template(", "def run_batch(")
    src = src.replace("call_law(law_id, ", "_LAW(")
    if nrt_free:
        law = f"njit(inline=\"always\", error_model=\"numpy\")(_laws.{law_name}.py_func)"
        deco = '@njit(cache=True, error_model="numpy", nogil=True, _nrt=False)\n'
    else:
        law = f"_laws.{law_name}"
        deco = '@njit(cache=True, error_model="numpy", nogil=True)\n'
    return ("# Generated by armbench from armbench._kernel.run_batch_template; do not edit.\n"
            "import math\n\nimport numpy as np\nfrom numba import njit\n\n"
            "from armbench._kernel import *  # noqa: F403\n"
            "from armbench._kernel import _accumulate, _ref_state  # noqa: F401\n"
            "from armbench.plants.two_link import cos_sin_near, xdot_trig  # noqa: F401\n"
            "from armbench.signals.program import signal_eval  # noqa: F401\n"
            "from armbench import _laws\n\n"
            f"_LAW = {law}\n\n\n" + deco + src)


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


def _make_kernel(law_id: int):
    import importlib.util
    from pathlib import Path

    import numba

    from . import _laws

    names = {_laws.HOLD: "hold_law", _laws.PID: "pid_law", _laws.FUZZY: "fuzzy_law",
             _laws.MPC: "mpc_law", _laws.FUZZY_TABLE: "fuzzy_table_law"}
    fn = run_batch
    try:
        folder = Path(numba.config.CACHE_DIR or "") / "generated"
        if not numba.config.CACHE_DIR:
            raise OSError("no cache folder")
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / f"armbench_loop_{names[law_id]}.py"
        nrt_free = getattr(_laws, names[law_id]).targetoptions.get("_nrt") is False
        text = _generated_source(names[law_id], nrt_free)
        if not path.exists() or path.read_text() != text:
            import os

            tmp = path.with_suffix(f".{os.getpid()}.tmp")   # processes may race here
            tmp.write_text(text)
            tmp.replace(path)
        import sys

        modname = f"armbench_loop_{names[law_id]}"
        spec = importlib.util.spec_from_file_location(modname, path)
        mod = importlib.util.module_from_spec(spec)
        sys.modules[modname] = mod       # numba's cache re-imports the module by name
        spec.loader.exec_module(mod)
        fn = mod.run_batch
    except (OSError, KeyError):
        pass
    return fn
