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
    rule = ("degradation: per paired sample, its IAE(e1)+IAE(e3) over the nominal run's (the "
            "ratio; also the difference), a diverged sample counting as +inf and a not-converged "
            "one reported apart; graded by the 95 % interval of the ratio's 90th percentile: "
            "controllers whose intervals overlap share a grade")
    if short:
        return f"paired Monte-Carlo, {n} perturbed arms (see Robustness below); {rule}"
    return (f"paired Monte-Carlo, {n} samples (seed {st.robustness['plan']['seed']}) over "
            f"{_uncertainty_words(st)}; every controller sees the same samples, each run at "
            "its step and at a check step and counted diverged only if it diverges at both. "
            f"Robustness is {rule}; a grade needs at least {MIN_OK:.0%} of the samples "
            "converged. Intervals: 95 %, Wilson for fractions, order statistics for percentiles")


#: The share of a controller's samples that must be ``ok`` (bounded and converged at both
#: steps) for its degradation to be graded; below it the grade is undecided.
MIN_OK = 0.5


def degradation(st: PaperStudy, role: str) -> dict | None:
    """The role's degradation under uncertainty, per paired sample against its nominal run:
    ``ratio`` (perturbed / nominal IAE(e1)+IAE(e3)) and ``difference`` (perturbed minus
    nominal), median and 90th percentile with 95 % intervals, over the ``ok`` samples and
    the diverged ones (+inf); the not-converged ones counted apart."""
    from ..studies.mc_stats import quantile_ci, wilson

    name = st.roles.get(role, "")
    per = ((st.robustness or {}).get("samples") or {}).get(name)
    nominal = (st.features.get(name) or {}).get("iae_pos")
    if per is None or nominal is None or not nominal > 0:
        return None
    vals, stats = per["iae_pos"], per["status"]
    ok = [float(v) for v, s in zip(vals, stats, strict=True) if s == "ok" and v is not None]
    n_div = sum(s == "diverged" for s in stats)
    n_nc = sum(s == "not_converged" for s in stats)
    ratio = [v / nominal for v in ok] + [math.inf] * n_div
    diff = [v - nominal for v in ok] + [math.inf] * n_div
    n = len(stats)
    return {"nominal": float(nominal), "n": n, "ok": len(ok), "diverged": n_div,
            "not_converged": n_nc, "diverged_wilson95": list(wilson(n_div, n)),
            "ratio_median": quantile_ci(ratio, 0.5), "ratio_q90": quantile_ci(ratio, 0.9),
            "difference_median": quantile_ci(diff, 0.5), "difference_q90": quantile_ci(diff, 0.9),
            "graded": n > 0 and len(ok) + n_div >= MIN_OK * n}


def interval_grades(intervals: dict[str, tuple[float, float, float]],
                    labels=LABELS) -> tuple[dict[str, str], list[str]]:
    """Grades from ``{name: (value, lo, hi)}`` (smaller is better): in order of value, a
    name starts a new grade only where its interval lies wholly above the interval of the
    first name of the current grade; names whose intervals overlap share it.  Returns the
    labels and the order."""
    order = sorted(intervals, key=lambda k: intervals[k][0])
    out, level, head = {}, 0, None
    for k in order:
        if head is not None and intervals[k][1] > intervals[head][2]:
            level, head = level + 1, k
        elif head is None:
            head = k
        out[k] = labels[min(level, len(labels) - 1)]
    return out, order


def robustness_ranking(st: PaperStudy) -> dict:
    """``{"values": {role: text}, "labels": {role: grade}, "order": [role], "separated":
    [(a, b, bool)], "degradation": {role: dict}}``: graded by degradation
    (:func:`degradation`; the interval of the ratio's 90th percentile), roles whose
    intervals overlap sharing a grade; ``separated`` says, for each pair adjacent in the
    order, whether they have different grades."""
    values, iv, deg = {}, {}, {}
    labels: dict[str, str] = {}
    for n in st.roles:
        r = _mc(st, n)
        d = degradation(st, n)
        if r is None or "fractions" not in r or d is None:
            values[n] = "n/a (Monte-Carlo not run)"
            continue
        deg[n] = d
        q = d["ratio_q90"]
        values[n] = (f"IAE ratio perturbed / nominal ({_f(d['nominal'])}): median "
                     f"{_ci(d['ratio_median'])}, 90th percentile {_ci(q)}; difference median "
                     f"{_ci(d['difference_median'])}; ok {d['ok']}, diverged {d['diverged']}, "
                     f"not converged {d['not_converged']} (apart) of {d['n']}")
        if d["graded"]:
            iv[n] = (q["value"], q["ci95"][0], q["ci95"][1])
        else:
            labels[n] = (f"undecided ({d['not_converged']} of {d['n']} samples not converged)")
    graded, order = interval_grades(iv)
    labels.update(graded)
    for n in st.roles:
        labels.setdefault(n, "n/a")
    sep = [(a, b, graded[a] != graded[b]) for a, b in zip(order, order[1:], strict=False)]
    return {"values": values, "labels": labels, "order": order, "separated": sep,
            "degradation": deg}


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
    rows = []
    for n, d in rk["degradation"].items():
        rows.append([L(n), _f(d["nominal"]), _ci(d["ratio_median"]), _ci(d["ratio_q90"]),
                     _ci(d["difference_median"]), f"{d['ok']} / {d['diverged']} / "
                     f"{d['not_converged']}", rk["labels"][n]])
    B.append(Block("p", "Degradation, per paired sample against the controller's own nominal "
                        "run (a diverged sample +inf; not-converged samples reported apart, "
                        "never mixed in). The grade comes from the interval of the ratio's "
                        "90th percentile: controllers whose intervals overlap share a grade."))
    B.append(Block("table", (["controller", "nominal IAE(e1)+IAE(e3)", "ratio median [95 % CI]",
                              "ratio 90th percentile [95 % CI]", "difference median [95 % CI]",
                              "ok / diverged / not converged", "grade"], rows)))
    lines = [f"order by degradation (least first): {', '.join(L(n) for n in rk['order'])}"]
    for a, b, ok in rk["separated"]:
        lines.append(f"{L(a)} ahead of {L(b)}: " + (
            "a grade apart (its interval lies wholly above its grade's first at 95 %)" if ok
            else "one grade (its interval overlaps its grade's first at 95 %)"))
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
