"""The report's headline: what was reproduced and what was not, derived from the results.

Every line is computed from the study (claims' verdicts, ours / paper ratios, Table IV
labels, the Monte-Carlo, statuses, forensics); nothing about numbers is fixed prose.
"""

from __future__ import annotations

import math

import numpy as np

from ..results import Status
from ..studies.paper import PaperStudy
from .tables import table3_rows, table3_verdicts, table4_rows

__all__ = ["reproduced_lines"]


def _factor(lo: float, hi: float) -> str:
    if lo >= 1:
        return f"{lo:.3g} to {hi:.3g} times the paper's"
    if hi <= 1:
        return f"{1 / hi:.3g} to {1 / lo:.3g} times smaller than the paper's"
    return f"{lo:.3g} to {hi:.3g} times the paper's"


def _magnitudes(st: PaperStudy) -> list[str]:
    out = []
    rows = table3_rows(st)
    for n in st.roles:
        pairs = [(r["index"], r[f"{n}_ratio"]) for r in rows if r[f"{n}_ratio"] is not None]
        if not pairs:
            continue
        ratios = np.array([v for _, v in pairs], float)
        within2 = int(np.sum((ratios >= 0.5) & (ratios <= 2.0)))
        k = int(np.argmax(np.abs(np.log(ratios))))
        worst = pairs[k][0]
        out.append(f"Table III magnitudes, {st.label(n)}: ours are {_factor(ratios.min(), ratios.max())}"
                   f" (median ratio {np.median(ratios):.3g}); {within2} of {ratios.size} indexes "
                   f"within a factor 2; farthest: {worst} ({ratios[k]:.3g} x)")
    return out


def _claims(st: PaperStudy) -> list[str]:
    out = []
    for v in table3_verdicts(st):
        word = {"holds": "**holds**", "does not hold": "**does not hold**"}.get(v["verdict"],
                                                                             v["verdict"])
        out.append(f"Claim \"{v['claim']}\", paper-like designs (the paper's gains, our MPC at "
                   f"its defaults): {word} ({v['evidence']})")
    return out


def _tuned_claims(doc: dict | None) -> list[str]:
    """The paper's claims answered by the arena-tuned designs of the fair comparison."""
    if not doc:
        return []
    where = "the physical arena" if (doc.get("arena") or {}).get("preset") == "physical" else \
        "the comparison's arena"
    return [f"Arena-tuned designs ({where}, the fair comparison): {line}"
            for line in doc.get("claims_text") or []]


#: The fuzzy scheduler is "nearly a fixed gain" where each scheduled gain's range over the
#: main run is below this fraction of its mean.
BARELY_MOVES = 0.1


def gain_motion(st: PaperStudy) -> dict | None:
    """How far the fuzzy scheduler's gains move over the main run: per gain its min, max,
    mean and relative range ``(max - min) / mean``; ``barely``: every range below
    :data:`BARELY_MOVES`."""
    r = st.main.get(st.roles.get("fuzzy", ""))
    if r is None or not r.signals or "K1" not in r.signals:
        return None
    out = {}
    for k in ("K1", "K3"):
        x = np.asarray(r.signals.get(k, ()), dtype=float)
        x = x[np.isfinite(x)]
        if x.size == 0 or not abs(x.mean()) > 0:
            return None
        out[k] = {"min": float(x.min()), "max": float(x.max()), "mean": float(x.mean()),
                  "relative_range": float((x.max() - x.min()) / abs(x.mean()))}
    return {"gains": out, "barely": all(g["relative_range"] < BARELY_MOVES for g in out.values())}


def _gains(st: PaperStudy) -> list[str]:
    g = gain_motion(st)
    if g is None:
        return []
    parts = ", ".join(f"{k} {v['min']:.4g} to {v['max']:.4g} N*m/rad ({v['relative_range']:.1%} "
                      "of its mean)" for k, v in g["gains"].items())
    if g["barely"]:
        return [f"The fuzzy scheduler's gains barely move over the main run ({parts}): it is "
                "then nearly a fixed gain, and what it adds over one is small"]
    return [f"The fuzzy scheduler's gains over the main run: {parts}"]


def _table4(st: PaperStudy) -> list[str]:
    agree, differ, total = 0, [], 0
    for row in table4_rows(st):
        for n in st.roles:
            ours, paper = str(row["ours"][n]), str(row["paper"][n])
            if ours.startswith("n/a"):
                continue
            total += 1
            if ours == paper:
                agree += 1
            else:
                differ.append(f"{row['feature']} of {st.label(n)} (ours {ours}, paper {paper})")
    if not total:
        return []
    line = f"Table IV: {agree} of {total} of our labels agree with the paper's"
    return [line + (f"; they differ on {'; '.join(differ)}" if differ else "")]


def _runs(k: int) -> str:
    return f"{k} sample run{'' if k == 1 else 's'}"


def _robustness(st: PaperStudy) -> list[str]:
    from .robustness import robustness_ranking

    mc = st.robustness or {}
    rk = robustness_ranking(st)
    parts = []
    for n, d in rk["degradation"].items():
        q = d["ratio_q90"]
        parts.append(f"{st.label(n)} {rk['labels'][n]} (IAE ratio to nominal: 90th percentile "
                     f"{q['value']:.4g} [{q['ci95'][0]:.4g}, {q['ci95'][1]:.4g}]; "
                     f"{d['diverged']} diverged, {d['not_converged']} not converged, apart)")
    if not parts:
        return []
    pl = mc.get("plan") or {}
    loose = [f"{st.label(n)}'s samples run at {pl['steps'][st.roles[n]]:g} s, the coarsest step "
             "its nominal run stayed bounded at, since that run never converges under step "
             "halving" for n in st.roles
             if any(x.startswith(f"{st.roles[n]}: the nominal run does not converge")
                    for x in pl.get("notes") or ())]
    return [f"Robustness as degradation, paired Monte-Carlo of {mc['n_samples']} perturbed arms "
            "(grades from intervals: overlapping ones share a grade): " + "; ".join(parts)
            + f"; {_runs(mc.get('status_changes_with_step', 0))} diverged at one of the two "
            "steps only (counted not converged)" + "".join(f"; {x}" for x in loose)]


def _not_reproduced(st: PaperStudy) -> list[str]:
    out = []
    for n, r in st.main.items():
        if r.status is Status.DIVERGED:
            out.append(f"Not reproduced: {n} diverged at t = {r.diverged_at:.4g} s")
        elif r.status is Status.NOT_CONVERGED:
            ch = r.convergence.changes
            last = ch[-1] if ch else math.nan
            out.append(f"Not settled: {n}'s numbers still changed by {last:.2g} (relative) at "
                       f"the finest step tried ({r.step:g} s, tolerance {r.convergence.rtol:g}),"
                       " so its Table III entries carry that uncertainty")
    pm = st.variants.get("mpc_paper_model")
    if pm is not None:
        if pm.status is Status.DIVERGED:
            out.append("Not reproduced: MPC on the paper's printed eq. (6) model diverges on the "
                       f"nonlinear plant (t = {pm.diverged_at:.4g} s); our MPC uses the exact "
                       "Jacobian instead")
        else:
            out.append(f"MPC on the paper's printed eq. (6) model: {pm.status.value}")
    if st.simulink:
        div = [n for n, r in st.simulink.items() if r.status is Status.DIVERGED]
        out.append(f"At the paper's numerics (ode4 at 0.01 s), {len(div)} of {len(st.simulink)} "
                   f"runs diverge{': ' + ', '.join(div) if div else ''}; our numbers come from "
                   "converged steps")
    f = st.forensics
    if f.get("A_from_B_matches"):
        m = np.array(f["A_from_B_matches"], bool)
        ratio = np.array(f["A_printed_over_from_B"], float)
        names = [["A22", "A24"], ["A42", "A44"]]
        off = [f"{names[i][j]} by a factor of about {10.0 ** round(math.log10(abs(ratio[i, j]))):g}"
               f" ({ratio[i, j]:.3g})" for i in range(2) for j in range(2)
               if not m[i, j] and math.isfinite(ratio[i, j]) and ratio[i, j] != 0]
        out.append(f"Eq. (6): the printed A follows from the printed B as -B diag(fv + fc/"
                   f"{f['fd_eps']:g}): {int(m.sum())} of 4 velocity entries match within 1 %"
                   + (f"; off: {', '.join(off)}" if off else ""))
    for x in st.left_out:
        out.append(f"Left out: {x['part']}, since {x['reason']}")
    out.append("Not given by the paper, so assumed (see Assumptions): reference trajectory, "
               "initial state, final time, membership functions, MPC weights and sample time")
    return out


def reproduced_lines(st: PaperStudy, compare: dict | None = None) -> list[str]:
    """The headline list: the paper's claims (answered by the arena-tuned designs of the
    fair comparison ``compare`` where it ran, then by the paper-like designs), magnitudes,
    Table IV, robustness, the scheduler's gains, what was not reproduced."""
    if not st.roles:
        return _not_reproduced(st)
    return (_tuned_claims(compare) + _claims(st) + _magnitudes(st) + _table4(st)
            + _robustness(st) + _gains(st) + _not_reproduced(st))
