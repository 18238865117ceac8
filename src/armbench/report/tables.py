"""Table III (ours beside the paper's, with verdicts) and Table IV (measured features)."""

from __future__ import annotations

import math

from ..results import Status
from ..studies.paper import MAIN, PAPER_TABLE3, PAPER_TABLE4, TORQUE_LIMIT, TRACK_BAND, PaperStudy

__all__ = ["table3_rows", "table3_verdicts", "table4_rows"]

INDEXES = [("IAE", i) for i in range(4)] + [("ITAE", i) for i in range(4)]


def _ours(st: PaperStudy, role: str, kind: str, i: int) -> float | None:
    r = st.main.get(st.roles.get(role, ""))
    if r is None or r.metrics is None:
        return None
    return r.metrics[kind][i]


def table3_rows(st: PaperStudy) -> list[dict]:
    """One row per index: ours and the paper's for each role played, and their ratio
    (keys ``ROLE_ours``, ``ROLE_paper``, ``ROLE_ratio``); computed once per study."""
    if "table3_rows" not in st.derived:
        st.derived["table3_rows"] = _table3_rows(st)
    return st.derived["table3_rows"]


def table3_verdicts(st: PaperStudy) -> list[dict]:
    """Each claim the paper draws from Table III (see :func:`_table3_verdicts`);
    computed once per study."""
    if "table3_verdicts" not in st.derived:
        st.derived["table3_verdicts"] = _table3_verdicts(st)
    return st.derived["table3_verdicts"]


def _table3_rows(st: PaperStudy) -> list[dict]:
    rows = []
    for kind, i in INDEXES:
        row = {"index": f"{kind}_e{i + 1}"}
        for n in st.roles:
            ours = _ours(st, n, kind, i)
            paper = PAPER_TABLE3[n][kind][i]
            row[f"{n}_ours"] = ours
            row[f"{n}_paper"] = paper
            row[f"{n}_ratio"] = None if ours is None else ours / paper
        rows.append(row)
    return rows


def _status_note(st: PaperStudy, n: str) -> str:
    if n not in st.roles:
        return f"no controller plays the paper's {n}"
    r = st.main[st.roles[n]]
    if r.status is Status.DIVERGED:
        return f"{st.label(n)} diverged at t = {r.diverged_at:g} s"
    return ""


def _table3_verdicts(st: PaperStudy) -> list[dict]:
    """Each claim the paper draws from Table III: holds / does not hold, with the numbers.

    A claim about a role no controller plays, or one whose run diverged, cannot be
    judged; none is listed where no role is played at all.
    """
    out: list[dict] = []
    if not st.roles:
        return out
    L = st.label

    def val(n, kind, i):
        return _ours(st, n, kind, i)

    def claim(text, fn, needs=MAIN):
        missing = [n for n in needs if val(n, "IAE", 0) is None]
        if missing:
            out.append({"claim": text, "verdict": "cannot be judged",
                        "evidence": "; ".join(_status_note(st, n) or f"{L(n)} has no metrics"
                                              for n in missing)})
            return
        verdict, evidence = fn()
        loose = [L(n) for n in st.roles if st.main[st.roles[n]].status.value == "not_converged"]
        if loose:   # bounded, but the numbers moved by more than rtol when the step was halved
            evidence += (f"; {', '.join(loose)} not converged under step halving, so the "
                         "comparison rests on numbers that are not settled")
        out.append({"claim": text, "verdict": "holds" if verdict else "does not hold",
                    "evidence": evidence})

    def best_all(name):
        def fn():
            wins = []
            for kind, i in INDEXES:
                vals = {n: val(n, kind, i) for n in MAIN}
                best = min(vals, key=vals.get)
                wins.append(best == name)
            k = sum(wins)
            return k == len(INDEXES), (f"{L(name)} has the smallest value on {k} of "
                                       f"{len(INDEXES)} indexes")
        return fn

    def better(a, b, paper_count):
        def fn():
            k = sum(val(a, kind, i) < val(b, kind, i) for kind, i in INDEXES)
            return k >= paper_count, (f"{L(a)} below {L(b)} on {k} of 8 indexes "
                                      f"(the paper's table: {paper_count} of 8)")
        return fn

    def paper_count(a, b):
        return sum(PAPER_TABLE3[a][k][i] < PAPER_TABLE3[b][k][i] for k, i in INDEXES)

    claim("The proposed fuzzy controller is the most accurate: best on all eight indexes",
          best_all("fuzzy"))
    claim("PID performs better than MPC", better("pid", "mpc", paper_count("pid", "mpc")),
          ("pid", "mpc"))
    claim("Fuzzy better than PID", better("fuzzy", "pid", paper_count("fuzzy", "pid")),
          ("fuzzy", "pid"))
    claim("Fuzzy better than MPC", better("fuzzy", "mpc", paper_count("fuzzy", "mpc")),
          ("fuzzy", "mpc"))

    def magnitude():
        ratios = []
        for n in st.roles:
            for kind, i in INDEXES:
                ratios.append(val(n, kind, i) / PAPER_TABLE3[n][kind][i])
        lo, hi = min(ratios), max(ratios)
        only = "" if len(st.roles) == len(MAIN) else f" ({', '.join(map(L, st.roles))} only)"
        return (0.5 <= lo and hi <= 2.0), f"ours / paper ranges from {lo:.3g} to {hi:.3g}{only}"
    claim("Our numbers are within a factor 2 of the paper's (reproduction of magnitudes)",
          magnitude, tuple(st.roles))
    return out


def _rank(values: dict[str, float], labels=("high", "medium", "low")) -> dict[str, str]:
    finite = {k: v for k, v in values.items() if v is not None and math.isfinite(v)}
    order = sorted(finite, key=finite.get)
    out = {k: labels[min(i, len(labels) - 1)] for i, k in enumerate(order)}
    for k in values:
        out.setdefault(k, "low (diverged)" if values[k] is None else "n/a")
    return out


def table4_rows(st: PaperStudy) -> list[dict]:
    """Each feature: its definition, our numbers per controller, our label, the paper's claim."""
    feats = st.features
    roles = tuple(st.roles)

    def rec_of(n):      # the features of the controller playing role n
        return feats.get(st.roles[n], {})
    rows = []

    def num(n, key, fmt="{:.3g}"):
        v = rec_of(n).get(key)
        if v is None:
            return "diverged" if rec_of(n).get("diverged") else "n/a"
        if isinstance(v, list):
            return ", ".join(fmt.format(a) for a in v)
        return fmt.format(v)

    # robustness
    score = {}
    for n in roles:
        rec = rec_of(n)
        if rec.get("diverged"):
            score[n] = None
            continue
        parts = [rec.get("disturbance_ratio"), rec.get("perturbed_max_ratio")]
        parts = [p for p in parts if p is not None and math.isfinite(p)]
        score[n] = max(parts) if parts else None
        if rec.get("perturbed_diverged"):
            score[n] = math.inf
    lab = _rank(score)
    rows.append({
        "feature": "robustness",
        "definition": "largest of (a) IAE(e1)+IAE(e3) with the disturbance / without it and "
                      "(b) the worst IAE(e1)+IAE(e3) over perturbed arms (every parameter "
                      "uniform +-20 %) / nominal; ranked: smallest = high",
        "values": {n: (f"d-ratio {num(n, 'disturbance_ratio')}, perturbed max ratio "
                       f"{num(n, 'perturbed_max_ratio')}, diverged "
                       f"{rec_of(n).get('perturbed_diverged', 'n/a')}") for n in roles},
        "ours": lab, "paper": PAPER_TABLE4["robustness"]})
    acc = {n: rec_of(n).get("iae_pos") for n in roles}
    rows.append({
        "feature": "accuracy",
        "definition": "IAE(e1) + IAE(e3) on the nominal scenario; ranked: smallest = high",
        "values": {n: f"{num(n, 'iae_pos')} (ITAE {num(n, 'itae_pos')})" for n in roles},
        "ours": _rank(acc), "paper": PAPER_TABLE4["accuracy"]})
    ch = {}
    for n in roles:
        hf = rec_of(n).get("hf_fraction")
        ch[n] = "n/a (diverged)" if hf is None else ("free" if max(hf) < 0.01 else "chattering")
    rows.append({
        "feature": "chattering",
        "definition": "fraction of the power of u (mean removed) above 25 Hz, per joint; "
                      "free if below 1 %; also the total variation of u per second",
        "values": {n: f"HF {num(n, 'hf_fraction', '{:.2%}')}; TV/s {num(n, 'tv_u_per_s')}"
                   for n in roles},
        "ours": ch, "paper": PAPER_TABLE4["chattering"]})
    sm = {}
    for n in roles:
        v = rec_of(n).get("peak_pos_error_calm")
        sm[n] = "n/a (diverged)" if v is None else ("yes" if v < 0.05 else "no")
    rows.append({
        "feature": "smooth control",
        "definition": "peak position error |e1|, |e3| on 0.5 <= t < 5 s (no disturbance, after "
                      "the start) below 0.05 rad (5 % of the reference amplitude)",
        "values": {n: f"{num(n, 'peak_pos_error_calm')} rad" for n in roles},
        "ours": sm, "paper": PAPER_TABLE4["smooth control"]})
    ft = {}
    for n in roles:
        rec = rec_of(n)
        if rec.get("diverged"):
            ft[n] = "n/a (diverged)"
            continue
        ft[n] = "yes" if (rec["settle_time"] < 1.0 and rec["recovery_time"] < 1.0) else "no"
    rows.append({
        "feature": "fast tracking",
        "definition": f"time for |e1| and |e3| to enter and stay within {TRACK_BAND} rad, from "
                      "t = 0 (until 5 s) and after the disturbance ends (from 10 s); yes if both "
                      "under 1 s",
        "values": {n: f"settle {num(n, 'settle_time')} s, recover {num(n, 'recovery_time')} s"
                   for n in roles},
        "ours": ft, "paper": PAPER_TABLE4["fast tracking"]})
    rows.append({
        "feature": "feedback",
        "definition": "the signals each controller reads",
        "values": {n: v for n, v in {
            "fuzzy": "law: q1, q2; scheduler inputs: q1, q1dot, q2, q2dot (Tables I-II use the "
                     "velocities)",
            "pid": "q1, q2 (derivative of the position error, filtered)",
            "mpc": "full state q1, q1dot, q2, q2dot"}.items() if n in roles},
        "ours": {n: v for n, v in {"fuzzy": "position, velocity", "pid": "position",
                                   "mpc": "position, velocity"}.items() if n in roles},
        "paper": PAPER_TABLE4["feedback"]})
    im = {}
    for n in roles:
        pu = rec_of(n).get("peak_u")
        im[n] = "n/a (diverged)" if pu is None else ("yes" if max(pu) <= TORQUE_LIMIT else "no")
    rows.append({
        "feature": "implementable",
        "definition": f"peak |u| within an assumed actuator limit of {TORQUE_LIMIT:g} N*m (twice "
                      "the disturbance amplitude; the paper gives no limit); RMS torque shown",
        "values": {n: f"peak {num(n, 'peak_u')} N*m, RMS {num(n, 'rms_u')} N*m" for n in roles},
        "ours": im, "paper": PAPER_TABLE4["implementable"]})
    return rows
