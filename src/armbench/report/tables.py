"""Table III (ours beside the paper's, with verdicts) and Table IV (measured features)."""

from __future__ import annotations

import math

from ..results import Status
from ..studies.paper import MAIN, PAPER_TABLE3, PAPER_TABLE4, TORQUE_LIMIT, PaperStudy
from ..studies.paper_features import (
    FAST_SETTLE,
    HF_CUTOFF,
    HF_FREE,
    RISE_FRACTION,
    SETTLE_BAND,
    SMOOTH_OVERSHOOT,
    TRANSIENT_T,
)
from .robustness import robustness_definition, robustness_ranking

__all__ = ["table3_rows", "table3_verdicts", "table4_rows"]


def _transient_start(st: PaperStudy) -> str:
    """Where the transient run starts, in words (its initial errors from the first run)."""
    for n in st.roles.values():
        tr = (st.features.get(n) or {}).get("transient")
        if tr and tr.get("joints"):
            e0 = ", ".join(f"e{2 * i + 1}(0) = {j['e0']:.3g} rad" for i, j in enumerate(tr["joints"]))
            return (f"from x0 = [{', '.join(f'{v:g}' for v in tr['x0'])}] ({e0}; no "
                    f"disturbance, {tr['t_final']:g} s)")
    return "from an initial state off the reference (not run)"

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


def _pct(v) -> str:
    return "n/a" if v is None or not math.isfinite(v) else f"{v:.1%}"


def _sec(v, t_final: float = TRANSIENT_T) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "n/a"
    return f"> {t_final:g} (not settled)" if math.isinf(v) else f"{v:.3g}"


def _transient_cells(rec: dict) -> tuple[str, str, str | None, str | None]:
    """(overshoot text, timing text, smooth label, fast label) of a controller's transient."""
    tr = rec.get("transient")
    if tr is None:
        return "n/a (no transient run)", "n/a (no transient run)", None, None
    if tr["status"] == "diverged":
        txt = f"transient diverged at t = {tr['diverged_at']:.3g} s"
        return txt, txt, "n/a (diverged)", "n/a (diverged)"
    js = tr["joints"]
    note = " (not converged)" if tr["status"] == "not_converged" else ""
    over = ", ".join(_pct(j["overshoot"]) + ("" if math.isnan(j["overshoot_time"]) else
                                             f" (at t = {j['overshoot_time']:.3g} s)")
                     for j in js) + note
    tf = tr["t_final"]
    timing = (f"rise {', '.join(_sec(j['rise_time'], tf) for j in js)} s; settle "
              f"{', '.join(_sec(j['settle_time'], tf) for j in js)} s{note}")
    ok_over = [j["overshoot"] for j in js if math.isfinite(j["overshoot"])]
    ok_set = [j["settle_time"] for j in js if not math.isnan(j["settle_time"])]
    smooth = ("yes" if max(ok_over) <= SMOOTH_OVERSHOOT else "no") if ok_over else "n/a"
    fast = ("yes" if max(ok_set) <= FAST_SETTLE else "no") if ok_set else "n/a"
    return over, timing, smooth, fast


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

    rb = robustness_ranking(st)
    rows.append({"feature": "robustness", "definition": robustness_definition(st, short=True),
                 "values": {n: rb["values"][n] for n in roles},
                 "ours": rb["labels"], "paper": PAPER_TABLE4["robustness"]})
    acc = {n: rec_of(n).get("iae_pos") for n in roles}
    rows.append({
        "feature": "accuracy",
        "definition": "IAE(e1) + IAE(e3) on the nominal scenario; ranked: smallest = high",
        "values": {n: f"{num(n, 'iae_pos')} (ITAE {num(n, 'itae_pos')})" for n in roles},
        "ours": _rank(acc), "paper": PAPER_TABLE4["accuracy"]})
    ch = {}
    for n in roles:
        hf = rec_of(n).get("hf_fraction")
        ch[n] = "n/a (diverged)" if hf is None else (
            "free" if max(hf) < HF_FREE else "chattering")
    rows.append({
        "feature": "chattering",
        "definition": f"share of the power of the torque u above {HF_CUTOFF:g} Hz, per joint "
                      "(periodogram of the recorded u, Hann window, constant part kept, so "
                      f"relative to the control's own power); free if below {HF_FREE:.0%} on "
                      "both joints; also the total variation of u per second divided by its "
                      "RMS (1/s)",
        "values": {n: f"HF {num(n, 'hf_fraction', '{:.2%}')}; TV/s/RMS "
                      f"{num(n, 'tv_per_s_over_rms')} 1/s" for n in roles},
        "ours": ch, "paper": PAPER_TABLE4["chattering"]})
    cells = {n: _transient_cells(rec_of(n)) for n in roles}
    start = _transient_start(st)
    rows.append({
        "feature": "smooth control",
        "definition": f"overshoot of the transient {start}: the peak excursion of e1 and e3 past "
                      "zero (opposite the initial error) over the run, relative to the initial "
                      f"error |e(0)|; yes if at most {SMOOTH_OVERSHOOT:.0%} on both joints",
        "values": {n: f"overshoot {cells[n][0]}" for n in roles},
        "ours": {n: cells[n][2] or "n/a" for n in roles}, "paper": PAPER_TABLE4["smooth control"]})
    rows.append({
        "feature": "fast tracking",
        "definition": f"the same transient {start}: rise time (until |e| first falls to "
                      f"{RISE_FRACTION:.0%} of |e(0)|) and settling time (|e| within "
                      f"{SETTLE_BAND:.0%} of |e(0)| from then on) of e1 and e3; yes if both "
                      f"settle within {FAST_SETTLE:g} s",
        "values": {n: cells[n][1] for n in roles},
        "ours": {n: cells[n][3] or "n/a" for n in roles}, "paper": PAPER_TABLE4["fast tracking"]})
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
