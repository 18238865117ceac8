"""Table IV's features, measured: the numbers behind each label (definitions in the report).

- accuracy: IAE(e1) + IAE(e3) (and ITAE) of the nominal run;
- chattering: the share of the torque's power above :data:`HF_CUTOFF` Hz
  (:func:`hf_fraction`), and the total variation per second relative to the RMS torque;
- fast tracking and smooth control: a transient from an initial state off the reference
  (:data:`TRANSIENT_X0`, no disturbance, :data:`TRANSIENT_T` s): rise time, settling time
  within :data:`SETTLE_BAND` of the initial error, and overshoot (:func:`transient`);
- robustness: the paired Monte-Carlo (:mod:`.paper_mc`);
- implementable: peak and RMS torque of the nominal run.
"""

from __future__ import annotations

import math

import numpy as np

from ..results import Result, Status

__all__ = ["FAST_SETTLE", "HF_CUTOFF", "HF_FREE", "RISE_FRACTION", "SETTLE_BAND", "SMOOTH_OVERSHOOT",
           "TRANSIENT_T", "TRANSIENT_X0", "features", "hf_fraction", "transient", "tv_over_rms"]

#: Initial state of the transient run: for q1d = sin t, q2d = cos t (x_d(0) = [0, 1, 1, 0])
#: both positions start off the reference (e1(0) = +0.5 rad, e3(0) = -1 rad).
TRANSIENT_X0 = (0.5, 0.0, 0.0, 0.0)
TRANSIENT_T = 5.0          # s: ends where the paper's disturbance starts
SETTLE_BAND = 0.02         # settled: |e_i| within 2 % of |e_i(0)| from then on
RISE_FRACTION = 0.1        # rise time: until |e_i| first falls to 10 % of |e_i(0)|
FAST_SETTLE = 1.0          # s: "fast tracking" if both joints settle within this
SMOOTH_OVERSHOOT = 0.05    # "smooth control" if the overshoot is at most 5 % on both joints
HF_CUTOFF = 20.0           # Hz
HF_FREE = 0.01             # "chattering free" if under 1 % of the torque's power is above it


def hf_fraction(t, u, f_cut: float = HF_CUTOFF) -> float:
    """Share of the power of ``u`` (uniformly sampled at ``t``) above ``f_cut`` Hz.

    The periodogram of ``u`` (mean kept: a constant torque is part of the control's
    power) with a Hann window, so the jump between the ends of the record does not leak
    into high frequencies; ``nan`` for a non-finite or all-zero signal.
    """
    u = np.asarray(u, dtype=float)
    if u.size < 4 or not np.all(np.isfinite(u)) or not np.any(u):
        return math.nan
    dt = float(t[1] - t[0])
    P = np.abs(np.fft.rfft(u * np.hanning(u.size))) ** 2
    P[1:] *= 2.0                       # one-sided (the ratio ignores the constant factor)
    f = np.fft.rfftfreq(u.size, dt)
    return float(P[f > f_cut].sum() / P.sum())


def tv_over_rms(t, u) -> float:
    """Total variation of ``u`` per second divided by its RMS (1/s): how many times per
    second the torque travels its own RMS size."""
    u = np.asarray(u, dtype=float)
    dur = float(t[-1] - t[0])
    rms = math.sqrt(float(np.mean(u ** 2)))
    if dur <= 0 or rms == 0 or not math.isfinite(rms):
        return math.nan
    return float(np.sum(np.abs(np.diff(u)))) / dur / rms


def transient(t, e, band: float = SETTLE_BAND, rise: float = RISE_FRACTION) -> dict:
    """Rise time, settling time and overshoot of an error ``e(t)`` that starts at ``e(0)``.

    ``rise_time``: the first time ``|e| <= rise |e(0)|``; ``settle_time``: the time from
    which ``|e| <= band |e(0)|`` holds to the end (0 if always, ``inf`` if not at the
    end); ``overshoot``: the peak excursion of ``e`` past zero (opposite the sign of
    ``e(0)``) over the whole record, relative to ``|e(0)|`` (0 if it never crosses), and
    ``overshoot_time``, when that peak occurs.
    """
    t = np.asarray(t, dtype=float)
    e = np.asarray(e, dtype=float)
    e0 = float(e[0])
    if abs(e0) < 1e-9:
        return {"e0": e0, "rise_time": math.nan, "settle_time": math.nan, "overshoot": math.nan,
                "overshoot_time": math.nan}
    a = np.abs(e)
    below = np.flatnonzero(a <= rise * abs(e0))
    rise_t = float(t[below[0]] - t[0]) if below.size else math.inf
    out = np.flatnonzero(a > band * abs(e0))
    if not out.size:
        settle = 0.0
    elif out[-1] == a.size - 1:
        settle = math.inf
    else:
        settle = float(t[out[-1] + 1] - t[0])
    opposite = -math.copysign(1.0, e0) * e
    k = int(np.argmax(opposite))
    past = float(opposite[k])
    return {"e0": e0, "rise_time": rise_t, "settle_time": settle,
            "overshoot": max(0.0, past) / abs(e0),
            "overshoot_time": float(t[k] - t[0]) if past > 0 else math.nan}


def _transient_record(r: Result | None) -> dict | None:
    if r is None:
        return None
    if r.status is Status.DIVERGED:
        return {"status": "diverged", "diverged_at": r.diverged_at, "step": r.step}
    joints = [transient(r.t, r.e[:, i]) for i in range(0, r.e.shape[1], 2)]
    return {"status": r.status.value, "step": r.step, "t_final": float(r.t[-1]),
            "x0": [float(v) for v in r.x[0]], "joints": joints,
            "peak_u": r.metrics["peak_u"] if r.metrics else None}


def _robust_record(mc: dict, name: str) -> dict | None:
    rec = (mc.get("controllers") or {}).get(name)
    if not rec or "fractions" not in rec:
        return None
    pl = mc.get("plan") or {}
    return {"n": rec["n"], "fractions": rec["fractions"],
            "status_changes_with_step": rec.get("status_changes_with_step"),
            "iae_pos_median": rec["iae_pos_median"], "iae_pos_q90": rec["iae_pos_q90"],
            "step": (pl.get("steps") or {}).get(name),
            "check_step": (pl.get("check_steps") or {}).get(name)}


def features(st) -> dict:
    """Table IV, measured, per controller playing one of the paper's (a
    :class:`~armbench.studies.paper.PaperStudy`); each definition is in the report."""
    feats: dict[str, dict] = {}
    for name in st.roles.values():
        r = st.main[name]
        rec: dict = {"diverged": r.status is Status.DIVERGED}
        rec["transient"] = _transient_record(st.transient.get(name))
        rec["robustness"] = _robust_record(st.robustness, name) if st.robustness else None
        if r.status is Status.DIVERGED:
            rec["diverged_at"] = r.diverged_at
            feats[name] = rec
            continue
        t, u, m = r.t, r.u, r.metrics
        rec["iae_pos"] = m["IAE"][0] + m["IAE"][2]
        rec["itae_pos"] = m["ITAE"][0] + m["ITAE"][2]
        rec["hf_cutoff_hz"] = HF_CUTOFF
        rec["hf_fraction"] = [hf_fraction(t, u[:, j]) for j in range(u.shape[1])]
        rec["tv_u_per_s"] = [v / (t[-1] - t[0]) for v in m["tv_u"]]
        rec["tv_per_s_over_rms"] = [tv_over_rms(t, u[:, j]) for j in range(u.shape[1])]
        rec["peak_u"] = m["peak_u"]
        rec["rms_u"] = [math.sqrt(v / (t[-1] - t[0])) for v in m["effort"]]
        feats[name] = rec
    return feats
