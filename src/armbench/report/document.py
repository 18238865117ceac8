"""The paper study's report: one list of blocks (:mod:`.render` renders them as Markdown
and as a self-contained HTML page, images embedded).  The paper's parts cover the
controllers playing its fuzzy, pid and mpc (:func:`~armbench.studies.paper.paper_roles`);
the comparison section (:mod:`.compare`) covers every controller."""

from __future__ import annotations

import math

from .. import __version__
from ..results import Status
from ..studies.paper import TORQUE_LIMIT, PaperStudy
from ..studies.paper_features import TRANSIENT_T, TRANSIENT_X0
from .compare import comparison_blocks
from .figures import FIGURES
from .render import Block, fmt, md_table, render_html, render_markdown
from .reproduced import reproduced_lines
from .robustness import robustness_blocks
from .tables import table3_rows, table3_verdicts, table4_rows

__all__ = ["Block", "build_blocks", "render_html", "render_markdown"]

_md_table = md_table      # the name write.py and older callers use


def _status_line(name: str, r) -> str:
    if r.status is Status.DIVERGED:
        return f"{name}: **diverged** at t = {r.diverged_at:.4g} s (step {r.step:g} s)"
    ch = r.convergence.changes
    last = fmt(ch[-1] if ch else None, 2)
    return (f"{name}: {r.status.value}, step {r.step:g} s (relative change of IAE/ITAE at the "
            f"last halving: {last}, tolerance {r.convergence.rtol:g})")


def _mc_words(st: PaperStudy) -> str:
    mc = st.robustness or {}
    if not mc.get("n_samples"):
        return "Monte-Carlo not run"
    declared = (mc.get("uncertainty") or {}).get("declared")
    what = "the scenario's [uncertainty]" if declared else "every plant parameter uniform +-20 %"
    return f"{what}; {mc['n_samples']} paired samples, seed {mc['plan']['seed']}"


def _assumptions(st: PaperStudy) -> list[list[str]]:
    sc = st.scenario
    d = {c.name: c.to_dict() for c in sc.controllers}
    fz = d.get(st.roles.get("fuzzy", ""), {})
    mp = d.get(st.roles.get("mpc", ""), {})
    rows = [
        ["reference trajectory", "not given", "q1d = sin t, q2d = cos t", "reference.terms"],
        ["initial state", "not given", f"x0 = {list(sc.x0)}", "x0"],
        ["final time", "not given", f"T = {sc.t_final:g} s (T = 10 s as a variant)", "t_final"],
        ["ITAE definition", "eq. (7) prints ITAE = IAE (typo)", "ITAE = int t |e| dt", "—"],
        ["gravity", "G(q) printed as friction only", "none: horizontal arm, friction only", "—"],
        ["sign(0)", "not discussed", "0 (sign friction; smoothing optional)", "plant.friction_eps"],
        ["integration", "ode4 at 0.01 s", "RK4 with the step halved until IAE/ITAE change "
         f"< {sc.integrator.rtol:g}; ode4 at 0.01 s in the numerics section", "integrator"],
        ["fuzzy membership functions", "figures only (Figs. 2-3)",
         "five evenly spaced triangles VS..VH, outer two centred on the universe ends", "—"],
        ["fuzzy universes", "figures only",
         f"q {fz.get('q_range')}, qdot {fz.get('qdot_range')}, K1 {fz.get('k1_range')}, "
         f"K3 {fz.get('k3_range')}", "controllers.fuzzy"],
        ["fuzzy scheduler inputs", "states x1..x4", f"{fz.get('schedule_on', 'state')}s",
         "controllers.fuzzy.schedule_on"],
        ["fuzzy inference", "Mamdani", "min AND, min implication, max aggregation, exact "
         "centroid; inputs clipped to universes", "controllers.fuzzy.mode"],
        ["PID block", "Simulink PID with filter N", "continuous parallel form, derivative "
         "of the position error through N/(s+N)", "controllers.pid"],
        ["MPC model", "eq. (6) (linearised)", f"exact Jacobian at x_op = {mp.get('x_op')}; "
         "the printed eq. (6) model is run as a variant (it diverges)", "controllers.mpc.model"],
        ["MPC weights", "not given", f"q = {mp.get('q')}, r = {mp.get('r')} (docs/mpc.md)",
         "controllers.mpc.q, r"],
        ["MPC sample time", "not given", f"Ts = {mp.get('sample_time')} s",
         "controllers.mpc.sample_time"],
        ["MPC disturbance knowledge", "eq. (14) uses the future d",
         f"{mp.get('disturbance', 'none')} (like PID and fuzzy); preview as a variant",
         "controllers.mpc.disturbance"],
        ["actuator limit", "not given", f"{TORQUE_LIMIT:g} N*m, only to judge 'implementable'",
         "—"],
        ["uncertainty (robustness)", "'uncertain' parameters, no distribution",
         _mc_words(st), "uncertainty"],
        ["transient (fast tracking, overshoot)", "not given",
         f"x0 = [{', '.join(f'{v:g}' for v in TRANSIENT_X0)}], no disturbance, "
         f"{min(TRANSIENT_T, sc.t_final):g} s", "—"],
    ]
    needs = {"fuzzy": "fuzzy", "mpc": "mpc", "pid": "pid"}   # rows about one role's settings
    return [r for r in rows if needs.get(r[0].split()[0].lower(), "") in ("", *st.roles)]


def _roles_blocks(st: PaperStudy) -> list[Block]:
    """Which controller plays each of the paper's, and the paper parts left out."""
    B: list[Block] = []
    renamed = {r: n for r, n in st.roles.items() if r != n}
    others = [n for n in st.main if n not in st.roles.values()]
    if not (renamed or others or st.left_out):
        return B
    B.append(Block("h2", "The paper's controllers in this scenario"))
    lines = [f"the paper's {r} is played by `{n}`" for r, n in st.roles.items()]
    if others:
        lines.append("not in the paper's tables (covered by the comparison section): "
                     + ", ".join(f"`{n}`" for n in others))
    B.append(Block("list", lines or ["no controller plays one of the paper's"]))
    if st.left_out:
        B.append(Block("p", "Parts of the paper's study left out:"))
        B.append(Block("list", [f"{x['part']}: left out, since {x['reason']}"
                                for x in st.left_out]))
    return B


def build_blocks(st: PaperStudy, figure_dir: str = "figures",
                 figures: list[str] | None = None,
                 comparison_figures: list[tuple[str, str]] | None = None,
                 comparison_note: str | None = None,
                 compare: dict | None = None) -> list[Block]:
    """The report; ``figures``: the paper figure stems written (``None``: all of them),
    ``comparison_figures``: those of the comparison section (``None``: none written),
    ``comparison_note``: which of its figures are the paper's (none: it drew them all);
    ``compare``: the fair comparison's document, whose arena-tuned designs answer the
    paper's claims first."""
    sc = st.scenario
    roles = tuple(st.roles)
    B: list[Block] = []
    B.append(Block("h1", "Reproduction: fuzzy gain scheduling, MPC and PID on an uncertain "
                         "two-link arm"))
    B.append(Block("p", f"armbench {__version__} · scenario `{sc.name}` · hash "
                        f"`{sc.hash()}` · T = {sc.t_final:g} s"))
    B.append(Block("h2", "What was reproduced and what was not"))
    B.append(Block("list", reproduced_lines(st, compare)))
    B.append(Block("p", "Status of the main runs:"))
    B.append(Block("list", [_status_line(n, r) for n, r in st.main.items()]))
    B += _roles_blocks(st)
    if roles:
        B += _paper_tables(st)
    B += _rest(st, figure_dir, figures, comparison_figures, comparison_note)
    return B


def _paper_tables(st: PaperStudy) -> list[Block]:
    """Table III, its claims, why the numbers differ, Table IV (the roles played)."""
    roles = tuple(st.roles)
    L = st.label
    B: list[Block] = []
    B.append(Block("h2", "Table III: IAE and ITAE, ours beside the paper's"))
    head = ["index"] + [f"{L(n)} {w}" for n in roles for w in ("ours", "paper", "ratio")]
    body = []
    for row in table3_rows(st):
        body.append([row["index"]] + [fmt(row[f"{n}_{w}"]) for n in roles
                                      for w in ("ours", "paper", "ratio")])
    B.append(Block("table", (head, body)))
    B.append(Block("p", "The paper's numbers are shown as a reference; ours are measured. "
                        "Ratio = ours / paper."))
    B.append(Block("h2", "The paper's claims from Table III: the paper-like designs"))
    B.append(Block("p", "These verdicts are for the paper-like designs (the paper's gains and "
                        "our MPC at its defaults, continuous and noise-free); the paper's claims "
                        "are answered by the arena-tuned designs of the fair comparison (its "
                        "section below, and the summary above)."))
    B.append(Block("table", (["claim", "verdict", "evidence"],
                             [[v["claim"], v["verdict"], v["evidence"]]
                              for v in table3_verdicts(st)])))
    B.append(Block("h2", "Why our numbers differ from the paper's"))
    B.append(Block("list", [
        "The paper's reference trajectory, initial state, final time, fuzzy membership "
        "functions and MPC weights are not given; the values used are listed under "
        "Assumptions, and every one is a scenario key.",
        "With the paper's PID gains and this plant, the position errors under a 100 N*m "
        "disturbance are an order of magnitude larger than the paper's Table III; position-only "
        "proportional action of gain K gives IAE(e1) of roughly 335/K, so the paper's "
        "fuzzy IAE(e1) = 0.0516 would need gains near 6500 N*m/rad.",
        "The paper's eq. (6) model is a finite-difference artefact of the Coulomb sign() "
        "terms (see Linear-model forensics); an MPC built on it diverges on the nonlinear "
        "plant, so our MPC uses the exact Jacobian and the eq. (6) MPC is reported as a variant.",
        "At the paper's own numerics (ode4 at 0.01 s) runs diverge or give step-dependent "
        "numbers (see Numerics); ours come from the step-halving check, and a run whose "
        "numbers never settled is marked not_converged rather than ok.",
    ]))
    # Table IV
    B.append(Block("h2", "Table IV: the features, measured"))
    t4 = table4_rows(st)
    head = ["feature", "definition"] + [f"{L(n)}: measured" for n in roles] + \
        [f"{L(n)}: ours / paper" for n in roles]
    body = []
    for row in t4:
        body.append([row["feature"], row["definition"]] + [row["values"][n] for n in roles] +
                    [f"{row['ours'][n]} / {row['paper'][n]}" for n in roles])
    B.append(Block("table", (head, body)))
    B += robustness_blocks(st)
    return B


def _rest(st: PaperStudy, figure_dir: str, figures: list[str] | None,
          comparison_figures: list[tuple[str, str]] | None,
          comparison_note: str | None = None) -> list[Block]:
    """Assumptions, figures, numerics, forensics, variants and the comparison section."""
    sc = st.scenario
    B: list[Block] = []
    # Assumptions
    B.append(Block("h2", "Assumptions: where the paper is silent"))
    B.append(Block("table", (["item", "paper", "used here", "scenario key"], _assumptions(st))))
    # Figures
    B.append(Block("h2", "Figures"))
    if figures is not None and not figures:
        B.append(Block("p", "Figures were not written (`--no-figures`)."))
    for stem, cap in FIGURES.items():
        if figures is None or stem in figures:
            B.append(Block("img", f"{figure_dir}/{stem}.png", cap))
    # Numerics
    if st.simulink:
        B.append(Block("h2", "Numerics: the paper's ode4 at 0.01 s against converged steps"))
        body = []
        for n, r in st.simulink.items():
            conv = st.main.get(n)
            iae = "—" if r.metrics is None else ", ".join(fmt(v, 3) for v in r.metrics["IAE"])
            iae_c = "—" if conv is None or conv.metrics is None else \
                ", ".join(fmt(v, 3) for v in conv.metrics["IAE"])
            st_txt = r.status.value + (f" at t = {r.diverged_at:.4g} s"
                                       if r.status is Status.DIVERGED else "")
            ch = r.convergence.changes
            body.append([n, st_txt, fmt(ch[0] if ch else None, 3), iae,
                         f"{conv.step:g} s ({conv.status.value})" if conv else "—", iae_c])
        B.append(Block("table", (["controller", "ode4 at 0.01 s", "change when halved",
                                  "IAE e1..e4 (0.01 s)", "main run: step (status)",
                                  "IAE e1..e4 (main run)"], body)))
        B.append(Block("p", "A run is 'diverged' when a state leaves the bound "
                            f"{sc.integrator.bound:g} or becomes non-finite; 'not_converged' when "
                            "halving the step changes IAE or ITAE by more than the tolerance."))
    B += forensics_blocks(st.forensics)
    # Variants
    if st.variants or st.short or st.undisturbed:
        B.append(Block("h2", "Variants"))
        body = []
        for group, runs in (("MPC variant", st.variants), ("T = 10 s", st.short),
                            ("no disturbance", st.undisturbed)):
            for n, r in runs.items():
                iae = "—" if r.metrics is None else ", ".join(fmt(v, 3) for v in r.metrics["IAE"])
                itae = "—" if r.metrics is None else ", ".join(fmt(v, 3) for v in r.metrics["ITAE"])
                stt = r.status.value + (f" at t = {r.diverged_at:.4g} s"
                                        if r.status is Status.DIVERGED else "")
                body.append([group, n, stt, iae, itae])
        B.append(Block("table", (["variant", "controller", "status", "IAE e1..e4", "ITAE e1..e4"],
                                 body)))
    B.append(Block("h2", "Every controller: the comparison"))
    B += comparison_blocks(sc, st.main, comparison_figures, h="h3",
                           shown_elsewhere=comparison_note)
    B.append(Block("p", "Rerun: `armbench paper --out DIR`; every number here is in "
                        "`metrics.json`."))
    return B


def _decade(r: float) -> str:
    """The power of ten nearest to ``r`` (in absolute value), e.g. ``100``."""
    return f"{10.0 ** round(math.log10(abs(r))):g}" if r and math.isfinite(r) else fmt(r)


def _mat(m, d=4) -> str:
    return "[" + "; ".join(", ".join(fmt(v, d) for v in row) for row in m) + "]"


def forensics_blocks(f: dict) -> list[Block]:
    """Eq. (6) checked: E and B against M, and A computed from the printed B."""
    if not f:
        return []
    B = [Block("h2", "Linear-model forensics (eq. 6)")]
    lines = [
        f"E as printed: diag({fmt(f['E_printed_diag'][0])}, {fmt(f['E_printed_diag'][1])}); "
        f"1/m11 and 1/m22 at q2 = pi/2: {fmt(f['inv_m11_m22'][0])}, "
        f"{fmt(f['inv_m11_m22'][1])}: E is the reciprocal of M's diagonal, not M^-1 "
        "(it drops the coupling).",
        f"B as printed (velocity rows): {_mat(f['B_printed_velocity_block'])}, determinant "
        f"{fmt(f['B_velocity_det'])} (indefinite); M^-1 at q2 = pi/2: {_mat(f['Minv'])}: "
        "B equals M^-1 at no q2."]
    if "A_from_B_velocity_columns" in f:
        names = [["A22", "A24"], ["A42", "A44"]]
        ratio, match = f["A_printed_over_from_B"], f["A_from_B_matches"]
        ok = [names[i][j] for i in range(2) for j in range(2) if match[i][j]]
        off = [f"{names[i][j]} is off by a factor of about {_decade(ratio[i][j])} (printed / "
               f"computed = {fmt(ratio[i][j], 3)})"
               for i in range(2) for j in range(2) if not match[i][j]]
        eps = f["fd_eps"]
        lines.append(
            f"The printed A follows from the printed B: its velocity columns computed as "
            f"-B diag(fv1 + fc1/{eps:g}, fv2 + fc2/{eps:g}) (fc/{eps:g} = "
            f"{fmt(f['fc_over_eps'][0], 3)}, {fmt(f['fc_over_eps'][1], 3)}) are "
            f"{_mat(f['A_from_B_velocity_columns'], 4)}; printed: "
            f"{_mat(f['A_printed_velocity_columns'], 4)}. "
            + (f"{', '.join(ok)} match within 1 %" if ok else "no entry matches within 1 %")
            + (f"; {', '.join(off)}" if off else "")
            + f". So A is a one-sided finite difference with perturbation {eps:g} across the "
              "Coulomb sign() terms, taken with the printed B in place of M^-1.")
    lines.append(
        f"For comparison, the same finite difference on the plant (true M^-1): "
        f"{_mat(f['A_fd_1e-5_velocity_columns'], 3)}; the exact Jacobian (no Coulomb slope): "
        f"{_mat(f['A_jacobian_velocity_columns'], 3)}.")
    B.append(Block("list", lines))
    return B
