"""The loop for a controller without a compiled law: ``step`` called from Python.

A continuous controller is called at every RK4 stage, on the whole batch at once.  A
sampled one is called once per sample; between samples its output is held by the
compiled loop (the hold law below), which sub-steps the plant.  Metrics are computed
from the full series (every step recorded, then decimated for the result).
"""

from __future__ import annotations

import inspect
import math
import time

import numpy as np
from numba import njit

from .. import metrics as M
from ..controllers.base import CompiledLaw
from ..signals.program import expanded
from . import loop as _loop
from .compiled import Raw, run_compiled
from .specialise import batch_xdot_for

__all__ = ["ControllerError", "hold_law", "run_python", "series_metrics"]


class ControllerError(RuntimeError):
    """A user's controller broke the controller protocol during a run."""


@njit(cache=True, error_model="numpy", _nrt=False)  # no allocation: no reference counting
def hold_law(t, x, xd, ad, d, z, p, ref, dist, u, zout, sig):
    """Zero-order hold of ``u = z``: lets Python controllers use the compiled loop."""
    for j in range(u.shape[0]):
        u[j] = z[j]
        zout[j] = z[j]


def series_metrics(t, e, u) -> np.ndarray:
    """The loop's metric row computed from full series ``e (n, NX)``, ``u (n, NU)``."""
    lay = _loop.metric_layout(e.shape[1], u.shape[1])
    row = np.zeros(_loop.n_metrics(e.shape[1], u.shape[1]))
    values = {"IAE": M.iae(t, e), "ITAE": M.itae(t, e), "ISE": M.ise(t, e), "ITSE": M.itse(t, e),
              "peak_error": M.peak(e), "effort": M.effort(t, u), "peak_u": M.peak(u),
              "tv_u": np.sum(np.abs(np.diff(u, axis=0)), axis=0)}
    for name, (o, k) in lay.items():
        row[o:o + k] = values[name]
    return row


def _frozen(a: np.ndarray) -> np.ndarray:
    """A read-only copy: a controller cannot corrupt the engine's arrays through it."""
    out = np.array(a, dtype=float)
    out.flags.writeable = False
    return out


def _takes_acceleration(ctrl) -> bool:
    try:
        return "a_d" in inspect.signature(ctrl.step).parameters
    except (TypeError, ValueError):
        return False


def run_python(ctrl, plant, x0, p, ref_sig, dist_sigs, dprog, h, n, rec_every, bound) -> Raw:
    """Run a Python-driven controller on ``B`` arms of the plant kernel ``plant``; records
    every step, then decimates."""
    nb = x0.shape[0]
    nq, nx, nu = plant.n_q, plant.n_x, plant.n_u
    ts = float(ctrl.sample_time)
    t = np.arange(n + 1) * h
    xd_all = ref_sig.state(t, nq)
    ad_all = ref_sig.second_derivative(t, nq)
    d_all = np.stack([ds(t, nu) for ds in dist_sigs])           # (Bd, n+1, NU)
    dist_b = np.broadcast_to(d_all, (nb, n + 1, nu))
    xs = np.full((nb, n + 1, nx), np.nan)
    us = np.full((nb, n + 1, nu), np.nan)
    nsig = len(ctrl.signal_names)
    ss = np.full((nb, n + 1, nsig), np.nan)
    status = np.zeros(nb, dtype=np.int64)
    t_div = np.full(nb, math.nan)
    z = np.asarray(ctrl.reset(nb), dtype=float).reshape(nb, ctrl.n_states)
    y = np.array(x0, dtype=float)
    alive = np.ones(nb, dtype=bool)
    ctrl_time = 0.0
    n_calls = 0
    wants_ad = _takes_acceleration(ctrl)

    def call(tk, x, xd, z, ad):
        nonlocal ctrl_time, n_calls
        x, xd, z = (_frozen(a) for a in (x, xd, z))
        kw = {"a_d": _frozen(np.broadcast_to(ad, (nb, nq)))} if wants_ad else {}
        t0 = time.perf_counter()
        try:
            u, zo = ctrl.step(tk, x, xd, z, **kw)
        except ValueError as exc:
            if "read-only" in str(exc):
                raise ControllerError(f"controller {ctrl.name!r}: step writes into its arguments "
                                      "x, x_d or z, which the engine owns; copy them first "
                                      f"({exc})") from None
            raise
        ctrl_time += time.perf_counter() - t0
        n_calls += 1
        u = np.array(u, dtype=float)
        if u.shape != (nb, nu):
            raise ControllerError(f"controller {ctrl.name!r}: step returned u of shape {u.shape}; "
                                  f"the plant takes {(nb, nu)} ({nu} inputs per arm)")
        return u, np.array(zo, dtype=float)

    def signals(tk, x, xd, z):
        return np.asarray(ctrl.signals(tk, _frozen(x), _frozen(xd), _frozen(z)))

    if ts == 0.0:
        xdot_batch = batch_xdot_for(plant)
        work = np.zeros(max(plant.n_work, 1))

        def f(tk, yk, xd, dk, ad):
            u, zd = call(tk, yk[:, :nx], xd, yk[:, nx:], ad)
            out = np.empty((nb, nx))
            xdot_batch(np.ascontiguousarray(yk[:, :nx]), np.ascontiguousarray(u),
                       np.ascontiguousarray(dk), p, work, out)
            return np.concatenate([out, zd], axis=1), u

        yk = np.concatenate([y, z], axis=1)
        for k in range(n + 1):
            tk = k * h
            k1, u = f(tk, yk, xd_all[k][None], dist_b[:, k], ad_all[k])
            xs[alive, k] = yk[alive, :nx]
            us[alive, k] = u[alive]
            if nsig:
                ss[alive, k] = signals(tk, yk[:, :nx], xd_all[k][None].repeat(nb, 0),
                                       yk[:, nx:])[alive]
            if k == n:
                break
            xm = ref_sig.state(tk + h / 2, nq)[None]
            am = ref_sig.second_derivative(tk + h / 2, nq)
            dm = np.stack([ds(tk + h / 2, nu) for ds in dist_sigs])
            dm = np.broadcast_to(dm, (nb, nu))
            k2, _ = f(tk + h / 2, yk + h / 2 * k1, xm, dm, am)
            k3, _ = f(tk + h / 2, yk + h / 2 * k2, xm, dm, am)
            k4, _ = f(tk + h, yk + h * k3, xd_all[k + 1][None], dist_b[:, k + 1], ad_all[k + 1])
            yk = yk + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            bad = alive & ~np.all(np.abs(yk) <= bound, axis=1)
            status[bad] = _loop.DIVERGED
            t_div[bad] = tk + h
            alive &= ~bad
            yk[~alive] = 0.0
            if not alive.any():
                break
    else:
        sps = max(1, round(ts / h))
        ref = expanded(ref_sig.program, nq)
        hold = CompiledLaw(hold_law, np.zeros(1), n_states=nu, discrete=True, z0=np.zeros(nu))
        k = 0
        while k < n:
            tk = k * h
            xd_k = np.broadcast_to(xd_all[k], (nb, nx))
            u, zo = call(tk, y, xd_k, z, ad_all[k])
            if nsig:
                sig = signals(tk, y, xd_k, z)
            z = zo if ctrl.discrete else z + ts * zo
            m = min(sps, n - k)
            part = _hold_chunk(plant, hold, u, y, p, ref, dprog, tk, h, m, bound)
            xs[:, k:k + m + 1] = np.where(alive[:, None, None], part.x, np.nan)
            us[:, k:k + m] = np.where(alive[:, None, None], part.u[:, :m], np.nan)
            if nsig:
                ss[:, k:k + m] = sig[:, None, :]
            newly = alive & (part.status != _loop.OK)
            status[newly] = _loop.DIVERGED
            t_div[newly] = part.t_div[newly]
            alive &= ~newly
            y = np.where(alive[:, None], part.x[:, -1], 0.0)
            k += m
        us[:, n] = us[:, n - 1]
        if nsig:
            ss[:, n] = ss[:, n - 1]
    metrics = np.full((nb, _loop.n_metrics(nx, nu)), np.nan)
    for b in range(nb):
        if status[b] == _loop.OK:
            metrics[b] = series_metrics(t, xs[b] - xd_all, us[b])
    keep = np.unique(np.r_[np.arange(0, n + 1, rec_every), n])
    return Raw(t[keep], xs[:, keep], xd_all[keep], us[:, keep], d_all[:, keep], ss[:, keep],
               metrics, status, t_div, ctrl_time / max(n_calls, 1))


def _hold_chunk(plant, hold, u, y, p, ref, dprog, t0, h, m, bound) -> Raw:
    """``m`` steps from ``y`` with the torque ``u`` held, every step recorded."""
    z0 = np.ascontiguousarray(np.broadcast_to(u, (y.shape[0], plant.n_u)), dtype=float)
    return run_compiled(plant, hold, _loop.DISCRETE, m + 1, m * h,
                        np.ascontiguousarray(y, dtype=float), p, ref, dprog, h, m, 1, bound,
                        lanes=False, t0=t0, z0=z0)
