"""Table IV's robustness from the paired Monte-Carlo: the ranking, its definition and the
section of the report with every interval."""

from __future__ import annotations

import math

from ..studies.paper import PaperStudy
from .render import Block

__all__ = ["robustness_blocks", "robustness_definition", "robustness_ranking"]

LABELS = ("high", "medium", "low")


def _mc(st: PaperStudy, role: str) -> dict | None:
    return ((st.robustness or {}).get("controllers") or {}).get(st.roles.get(role, ""))


def _f(v: float, d: int = 4) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "—"
    if math.isinf(v):
        return "inf" if v > 0 else "-inf"
    return f"{v:.{d}g}"


def _ci(q: dict) -> str:
    return f"{_f(q['value'])} [{_f(q['ci95'][0])}, {_f(q['ci95'][1])}]"


def _frac(f: dict, k: str) -> str:
    w = f[k]["wilson95"]
    return f"{f[k]['fraction']:.1%} [{w[0]:.1%}, {w[1]:.1%}]"


def _uncertainty_words(st: PaperStudy) -> str:
    u = (st.robustness or {}).get("uncertainty") or {}
    table = u.get("table") or {}
    parts = []
    for q, spec in table.items():
        spread = ", ".join(f"{k} {v:g}" for k, v in spec.items() if k != "dist")
        parts.append(f"{q} {spec.get('dist')} ({spread})")
    src = "the scenario's [uncertainty]" if u.get("declared") else (
        "no [uncertainty] in the scenario, so every plant parameter uniform +-20 %")
    return f"{src}: {'; '.join(parts)}" if parts else src


def robustness_definition(st: PaperStudy, short: bool = False) -> str:
    """How robustness is measured; ``short``: the Table IV cell (the section has the rest)."""
    n = (st.robustness or {}).get("n_samples")
    if not n:
        return "paired Monte-Carlo over the scenario's uncertainty (not run: 0 samples)"
    if short:
        return (f"paired Monte-Carlo, {n} perturbed arms (see Robustness below); a sample is "
                "diverged only if it diverges at its step and at the check step; ranked by the "
                "fraction diverged, then by the 90th percentile of IAE(e1)+IAE(e3) over every "
                "sample (diverged = +inf): first = high; 95 % intervals")
    return (f"paired Monte-Carlo, {n} samples (seed {st.robustness['plan']['seed']}) over "
            f"{_uncertainty_words(st)}; every controller sees the same samples, each run at "
            "its step and at a check step and counted diverged only if it diverges at both. "
            "Ranked by the fraction diverged, then by the 90th percentile of IAE(e1)+IAE(e3) "
            "over every sample (a diverged one counting as +inf): first = high. Intervals: "
            "95 %, Wilson for fractions, order statistics for percentiles")


def robustness_ranking(st: PaperStudy) -> dict:
    """``{"values": {role: text}, "labels": {role: label}, "order": [role], "separated":
    [(a, b, bool)]}``: ``separated`` says, for each pair adjacent in the order, whether
    the better one is ahead at 95 % (Wilson intervals of the diverged fraction, or else
    the intervals of the 90th percentile, do not overlap)."""
    values, key = {}, {}
    for n in st.roles:
        r = _mc(st, n)
        if r is None or "fractions" not in r:
            values[n] = "n/a (Monte-Carlo not run)"
            continue
        f = r["fractions"]
        values[n] = (f"ok {_frac(f, 'ok')}, not converged {_frac(f, 'not_converged')}, "
                     f"diverged {_frac(f, 'diverged')} of {r['n']}; IAE(e1)+IAE(e3) median "
                     f"{_ci(r['iae_pos_median'])}, 90th percentile {_ci(r['iae_pos_q90'])}; "
                     f"{r.get('status_changes_with_step', 0)} diverged at one step only")
        key[n] = (f["diverged"]["fraction"], r["iae_pos_q90"]["value"])
    order = sorted(key, key=key.get)
    labels = {n: LABELS[min(i, len(LABELS) - 1)] for i, n in enumerate(order)}
    for n in st.roles:
        labels.setdefault(n, "n/a")
    sep = []
    for a, b in zip(order, order[1:], strict=False):
        ra, rb = _mc(st, a), _mc(st, b)
        wa, wb = ra["fractions"]["diverged"]["wilson95"], rb["fractions"]["diverged"]["wilson95"]
        qa, qb = ra["iae_pos_q90"]["ci95"], rb["iae_pos_q90"]["ci95"]
        sep.append((a, b, wa[1] < wb[0] or qa[1] < qb[0]))
    return {"values": values, "labels": labels, "order": order, "separated": sep}


def robustness_blocks(st: PaperStudy) -> list[Block]:
    """The Monte-Carlo behind Table IV's robustness: every interval, the numerics."""
    mc = st.robustness or {}
    if not mc.get("n_samples"):
        return []
    L = st.label
    pl = mc.get("plan") or {}
    B = [Block("h2", f"Robustness: paired Monte-Carlo ({mc['n_samples']} samples)"),
         Block("p", robustness_definition(st) + ". The same code as `armbench montecarlo` "
               "(its plan, per-sample runs and summary); the per-sample IAE(e1)+IAE(e3) and "
               "status are in `metrics.json` under `robustness.samples`.")]
    body = []
    for n in st.roles:
        r = _mc(st, n)
        if r is None or "fractions" not in r:
            continue
        name = st.roles[n]
        f = r["fractions"]
        body.append([L(n), str(r["n"]), _frac(f, "ok"), _frac(f, "not_converged"),
                     _frac(f, "diverged"),
                     f"{r.get('status_changes_with_step', 0)} ({r.get('diverged_at_step_only', 0)}"
                     f" at the step, {r.get('diverged_at_check_step_only', 0)} at the check step)",
                     _ci(r["iae_pos_median"]), _ci(r["iae_pos_q90"]),
                     f"{_f((pl.get('steps') or {}).get(name))} / "
                     f"{_f((pl.get('check_steps') or {}).get(name))} s"])
    B.append(Block("table", (["controller", "samples", "ok", "not converged", "diverged",
                              "diverged at one step only", "IAE(e1)+IAE(e3) median [95 % CI]",
                              "90th percentile [95 % CI]", "step / check step"], body)))
    rk = robustness_ranking(st)
    lines = [f"ranking (most robust first): {', '.join(L(n) for n in rk['order'])}"]
    for a, b, ok in rk["separated"]:
        lines.append(f"{L(a)} ahead of {L(b)}: " + ("separated at 95 %" if ok else
                     "not separated at 95 % (the intervals overlap)"))
    lines.append(f"samples whose divergence depends on the step (diverged at one of the two "
                 f"steps only, counted not converged): {mc.get('status_changes_with_step', 0)} "
                 "controller runs in all")
    lines += [f"note: {x}" for x in pl.get("notes") or []]
    if pl.get("fuzzy_inference") == "table":
        for c, tc in (pl.get("table_check") or {}).items():
            lines.append(f"{c}: fuzzy inference by lookup table in the Monte-Carlo; on the "
                         "nominal arm it moves IAE and ITAE by at most "
                         f"{tc['nominal_max_relative_deviation']:.2g} (relative) from the "
                         "exact inference")
    B.append(Block("list", lines))
    return B
