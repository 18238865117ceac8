"""The paper's claims judged with their uncertainty: ``holds``, ``fails`` or ``undecided``.

A tracking claim "a tracks better than b" is judged at equal effort (the larger of the
two best designs' efforts ``rms_u``, each family at its least ``IAE(e1)+IAE(e3)`` within
it) on every seed: it holds where a's per-seed values ``[min, max]`` lie wholly below b's,
fails where wholly above, and is undecided where the intervals overlap.  The robustness
claim is judged on the paired Monte-Carlo's intervals: the Wilson interval of each
family's divergence fraction, then the order-statistic interval of its 90th percentile of
``IAE(e1)+IAE(e3)`` (a diverged sample counting as infinite).  Every claim is undecided
where a family it rests on was tuned below the adequacy rule or on fewer than
:data:`MIN_SEEDS` seeds.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

__all__ = ["MIN_SEEDS", "at_effort", "claims_text", "equal_effort", "interval_verdict",
           "paper_claims", "robust_verdict", "with_ideal"]

#: Seeds below which the spread of a family's tuning is not known.
MIN_SEEDS = 3
_HOLDS = {"holds": True, "fails": False, "undecided": None}
_TRACKING = (("fuzzy", "pid", "the fuzzy controller tracks better than PID"),
             ("fuzzy", "mpc", "the fuzzy controller tracks better than MPC"),
             ("pid", "mpc", "PID tracks better than MPC"),
             ("fuzzy", "fixed_p", "fuzzy scheduling adds to a fixed gain"))


def at_effort(s: dict, level: float) -> float | None:
    """The family's least ``IAE(e1)+IAE(e3)`` using no more effort than ``level``."""
    vals = [p["IAE"] for p in s["pareto"] if p["rms_u"] <= level * (1 + 1e-9)]
    return min(vals) if vals else None


def equal_effort(summaries: dict[str, dict]) -> dict:
    """Each family's tracking at the effort of every family's best design (``levels``)."""
    levels = sorted({s["best"]["rms_u"] for s in summaries.values() if s["best"]})
    rows = {name: [at_effort(s, lv) for lv in levels] for name, s in summaries.items()}
    return {"levels_rms_u": levels, "iae_pos": rows,
            "from": [[n for n, s in summaries.items() if s["best"] and s["best"]["rms_u"] == lv]
                     for lv in levels]}


def _interval(vals: Sequence[float | None]) -> tuple[float, float] | None:
    """``[min, max]`` of the values, a missing one (``None``) counting as infinite."""
    xs = [math.inf if v is None else float(v) for v in vals]
    return (min(xs), max(xs)) if xs else None


def interval_verdict(a: Sequence[float | None], b: Sequence[float | None]) -> str:
    """``holds`` where every value of ``a`` is below every value of ``b`` (smaller is
    better), ``fails`` where every one is above, else ``undecided``."""
    ia, ib = _interval(a), _interval(b)
    if ia is None or ib is None:
        return "undecided"
    if ia[1] < ib[0]:
        return "holds"
    if ia[0] > ib[1]:
        return "fails"
    return "undecided"


def _pair(summaries: dict, a: str, b: str) -> dict | None:
    """``a`` against ``b`` under one effort budget, pooled and on each seed."""
    sa, sb = summaries.get(a), summaries.get(b)
    if not (sa and sb):
        return None
    if not (sa["best"] and sb["best"]):
        none = [n for n, s in ((a, sa), (b, sb)) if not s["best"]]
        return {"a": a, "b": b, "rms_u": None, "iae_a": None, "iae_b": None, "seeds_a": [],
                "seeds_b": [], "interval_a": [None, None], "interval_b": [None, None],
                "verdict": "undecided",
                "reason": "; ".join(f"{n}: no ok design in its trials" for n in none)}
    lv = max(sa["best"]["rms_u"], sb["best"]["rms_u"])
    va = [at_effort({"pareto": f}, lv) for f in sa["seed_fronts"]]
    vb = [at_effort({"pareto": f}, lv) for f in sb["seed_fronts"]]
    verdict = interval_verdict(va, vb)
    return {"a": a, "b": b, "rms_u": lv, "iae_a": at_effort(sa, lv), "iae_b": at_effort(sb, lv),
            "seeds_a": va, "seeds_b": vb, "interval_a": list(_interval(va)),
            "interval_b": list(_interval(vb)), "verdict": verdict}


def robust_entry(mc: dict, name: str) -> dict | None:
    """A family's Monte-Carlo counts and the intervals the robustness claim is judged on."""
    if mc is None or name not in mc["controllers"]:
        return None
    r = mc["controllers"][name]
    m = r["metrics"].get("iae_pos")
    q90 = r.get("iae_pos_q90") or {}
    div = (r.get("fractions") or {}).get("diverged") or {}
    return {"n": r["n"], "diverged": r["diverged"], "not_converged": r["not_converged"],
            "median": None if m is None else m["median"], "q95": None if m is None else m["q95"],
            "diverged_wilson95": div.get("wilson95"), "q90": q90.get("value"),
            "q90_ci95": q90.get("ci95")}


def _beats(x: dict, y: dict) -> str:
    """``better``, ``worse`` or ``undecided``: ``x`` against ``y`` on the divergence
    fractions' intervals, then (where those overlap) on the 90th percentiles'."""
    for key in ("diverged_wilson95", "q90_ci95"):
        ix, iy = x.get(key), y.get(key)
        if not ix or not iy or None in ix or None in iy:
            continue
        if ix[1] < iy[0]:
            return "better"
        if ix[0] > iy[1]:
            return "worse"
    return "undecided"


def robust_verdict(rob: dict[str, dict], who: str = "fuzzy") -> tuple[str, dict]:
    """Whether ``who`` is the most robust: ``holds`` where it is better than every other
    family, ``fails`` where one is better than it, else ``undecided``; and each pair's
    outcome."""
    against = {n: _beats(rob[who], r) for n, r in rob.items() if n != who}
    if not against:
        return "undecided", against          # nothing to be more robust than
    if any(v == "worse" for v in against.values()):
        return "fails", against
    if all(v == "better" for v in against.values()):
        return "holds", against
    return "undecided", against


def _adequacy(s: dict) -> str | None:
    """Why a family's tuning cannot decide a claim (``None``: it can)."""
    if len(s["seeds"]) < MIN_SEEDS:
        return f"{len(s['seeds'])} seed(s), fewer than {MIN_SEEDS}: the spread of the tuning is unknown"
    if s["below_rule"]:
        least = min(v["trials"] for v in s["seeds"])
        return (f"the budget ({least} trials) is below the adequacy rule's minimum "
                f"({s['rule_minimum']} trials for {s['dimension']} parameters)")
    open_ = [v["seed"] for v in s["seeds"] if v.get("converged") is False]
    if open_:
        return (f"its studies of seed(s) {', '.join(str(k) for k in open_)} reached the cap "
                "without meeting the adequacy rule")
    return None


def _decide(claim: dict, families: list[str], summaries: dict) -> dict:
    reasons = [f"{n}: {r}" for n in families if n in summaries and (r := _adequacy(summaries[n]))]
    if claim.get("reason"):
        reasons.insert(0, claim["reason"])
    if reasons:
        claim = {**claim, "verdict": "undecided", "spread_verdict": claim["verdict"],
                 "reason": "; ".join(reasons)}
    return {**claim, "holds": _HOLDS[claim["verdict"]]}


def paper_claims(summaries: dict[str, dict], mc: dict | None) -> list[dict]:
    """The paper's claims, judged at equal effort over the seeds (tracking) and on the
    paired Monte-Carlo's intervals (robustness), for the families named as the paper's."""
    out = []
    for a, b, text in _TRACKING:
        p = _pair(summaries, a, b)
        if p is not None:
            out.append(_decide({"claim": text, "kind": "equal effort", **p}, [a, b], summaries))
    if mc is not None and "fuzzy" in mc["controllers"]:
        # ranked as `armbench montecarlo` ranks: fewest divergences, then the smallest 95th
        # percentile of IAE(e1)+IAE(e3); judged on the intervals
        rob = {n: robust_entry(mc, n) for n in mc["controllers"]}
        verdict, against = robust_verdict(rob)
        claim = {"claim": "the fuzzy controller is the most robust", "kind": "Monte-Carlo",
                 "most_robust": mc["ranking"][0], "fuzzy_rank": mc["ranking"].index("fuzzy") + 1,
                 "verdict": verdict, "against": against, "families": rob}
        out.append(_decide(claim, list(rob), summaries))
    return out


def with_ideal(claims: list[dict], ideal: list[dict] | None) -> list[dict]:
    """Each claim with its verdict in the ideal arena (``ideal_verdict``, ``None`` where it
    was not judged there), the numbers there (``ideal``) and ``changes_with_arena``."""
    there = {c["claim"]: c for c in ideal or ()}
    out = []
    for c in claims:
        i = there.get(c["claim"])
        keep = ("rms_u", "iae_a", "iae_b", "interval_a", "interval_b", "most_robust",
                "fuzzy_rank", "against", "reason")
        out.append({**c, "ideal_verdict": None if i is None else i["verdict"],
                    "ideal": None if i is None else {k: i[k] for k in keep if k in i},
                    "changes_with_arena": i is not None and i["verdict"] != c["verdict"]})
    return out


def _num(v) -> str:
    return "—" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{v:.4g}"


def _claim_numbers(c: dict) -> str:
    if c["kind"] == "equal effort":
        ia, ib = c["interval_a"], c["interval_b"]
        return (f"rms_u <= {_num(c['rms_u'])} N*m: {c['a']} {_num(c['iae_a'])} (seeds "
                f"[{_num(ia[0])}, {_num(ia[1])}]), {c['b']} {_num(c['iae_b'])} (seeds "
                f"[{_num(ib[0])}, {_num(ib[1])}])")
    open_ = [n for n, v in c["against"].items() if v == "undecided"]
    worse = [n for n, v in c["against"].items() if v == "worse"]
    return (f"ranked {c['fuzzy_rank']} of {len(c['families'])} by divergences then the 95th "
            f"percentile; most robust: {c['most_robust']}"
            + (f"; more robust than fuzzy beyond the intervals: {', '.join(worse)}" if worse else "")
            + (f"; intervals overlapping fuzzy's: {', '.join(open_)}" if open_ else ""))


def claims_text(claims: list[dict]) -> list[str]:
    """Each claim in plain words: its verdict, its numbers, why it is undecided, and its
    verdict in the ideal arena where that was judged."""
    lines = []
    for c in claims:
        where = "at equal effort" if c["kind"] == "equal effort" else "on the paired Monte-Carlo"
        line = f"{c['claim']}: {c['verdict']} {where} ({_claim_numbers(c)})"
        if c.get("reason"):
            line += f"; undecided because {c['reason']}"
        if c.get("ideal_verdict") is not None:
            line += (f"; in the ideal arena: {c['ideal_verdict']}"
                     + (" (it changes with the arena)" if c["changes_with_arena"] else ""))
        lines.append(line)
    return lines
