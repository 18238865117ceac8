"""The paper study's report: one list of blocks rendered as Markdown and as a
self-contained HTML page (images embedded, no external resources)."""

from __future__ import annotations

import base64
import html
import math
from dataclasses import dataclass
from pathlib import Path

from .. import __version__
from ..results import Status
from ..studies.paper import MAIN, TORQUE_LIMIT, PaperStudy
from .figures import FIGURES
from .tables import table3_rows, table3_verdicts, table4_rows

__all__ = ["Block", "build_blocks", "render_html", "render_markdown"]


@dataclass
class Block:
    kind: str            # "h1", "h2", "p", "table", "img", "list"
    content: object
    extra: object = None


def fmt(v, digits=4) -> str:
    if v is None:
        return "—"
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf"
        return f"{v:.{digits}g}"
    return str(v)


def _status_line(name: str, r) -> str:
    if r.status is Status.DIVERGED:
        return f"{name}: **diverged** at t = {r.diverged_at:.4g} s (step {r.step:g} s)"
    ch = r.convergence.changes
    last = fmt(ch[-1] if ch else None, 2)
    return (f"{name}: {r.status.value}, step {r.step:g} s (relative change of IAE/ITAE at the "
            f"last halving: {last}, tolerance {r.convergence.rtol:g})")


def _assumptions(st: PaperStudy) -> list[list[str]]:
    sc = st.scenario
    d = {c.name: dict(c.settings) for c in sc.controllers}
    fz = d.get("fuzzy", {})
    mp = d.get("mpc", {})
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
    ]
    return rows


def build_blocks(st: PaperStudy, figure_dir: str = "figures") -> list[Block]:
    sc = st.scenario
    B: list[Block] = []
    B.append(Block("h1", "Reproduction: fuzzy gain scheduling, MPC and PID on an uncertain "
                         "two-link arm"))
    B.append(Block("p", f"armbench {__version__} · scenario `{sc.name}` · hash "
                        f"`{sc.hash()}` · T = {sc.t_final:g} s"))
    B.append(Block("list", [_status_line(n, r) for n, r in st.main.items()]))
    # Table III
    B.append(Block("h2", "Table III: IAE and ITAE, ours beside the paper's"))
    head = ["index"] + [f"{n} {w}" for n in MAIN for w in ("ours", "paper", "ratio")]
    body = []
    for row in table3_rows(st):
        body.append([row["index"]] + [fmt(row[f"{n}_{w}"]) for n in MAIN
                                      for w in ("ours", "paper", "ratio")])
    B.append(Block("table", (head, body)))
    B.append(Block("p", "The paper's numbers are shown as a reference; ours are measured. "
                        "Ratio = ours / paper."))
    B.append(Block("h2", "The paper's claims from Table III"))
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
    head = ["feature", "definition"] + [f"{n}: measured" for n in MAIN] + \
        [f"{n}: ours / paper" for n in MAIN]
    body = []
    for row in t4:
        body.append([row["feature"], row["definition"]] + [row["values"][n] for n in MAIN] +
                    [f"{row['ours'][n]} / {row['paper'][n]}" for n in MAIN])
    B.append(Block("table", (head, body)))
    # Assumptions
    B.append(Block("h2", "Assumptions: where the paper is silent"))
    B.append(Block("table", (["item", "paper", "used here", "scenario key"], _assumptions(st))))
    # Figures
    B.append(Block("h2", "Figures"))
    for stem, cap in FIGURES.items():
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
    # Forensics
    if st.forensics:
        f = st.forensics

        def mat(m, d=4):
            return "[" + "; ".join(", ".join(fmt(v, d) for v in row) for row in m) + "]"
        B.append(Block("h2", "Linear-model forensics (eq. 6)"))
        B.append(Block("list", [
            f"E as printed: diag({fmt(f['E_printed_diag'][0])}, {fmt(f['E_printed_diag'][1])}); "
            f"1/m11 and 1/m22 at q2 = pi/2: {fmt(f['inv_m11_m22'][0])}, "
            f"{fmt(f['inv_m11_m22'][1])}: E is the reciprocal of M's diagonal, not M^-1 "
            "(it drops the coupling).",
            f"B as printed (velocity rows): {mat(f['B_printed_velocity_block'])}, determinant "
            f"{fmt(f['B_velocity_det'])} (indefinite); M^-1 at q2 = pi/2: {mat(f['Minv'])}: "
            "B equals M^-1 at no q2.",
            f"A as printed (velocity rows and columns): {mat(f['A_printed_velocity_columns'], 3)}; "
            f"a one-sided finite difference with perturbation 1e-5 across sign(): "
            f"{mat(f['A_fd_1e-5_velocity_columns'], 3)}; the exact Jacobian (no Coulomb slope): "
            f"{mat(f['A_jacobian_velocity_columns'], 3)}. fc/1e-5 = "
            f"{fmt(f['fc_over_eps'][0], 3)}, {fmt(f['fc_over_eps'][1], 3)}: entries of the "
            "printed size arise only from differentiating the Coulomb jump; our finite "
            "difference reproduces their order of magnitude, not their values (the paper's "
            "perturbation scheme is not given).",
        ]))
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
    B.append(Block("p", "Rerun: `armbench paper --out DIR`; every number here is in "
                        "`metrics.json`."))
    return B


def _md_table(head, body) -> str:
    esc = [[str(c).replace("|", "\\|") for c in row] for row in [head] + body]
    lines = ["| " + " | ".join(esc[0]) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(r) + " |" for r in esc[1:]]
    return "\n".join(lines)


def render_markdown(blocks: list[Block]) -> str:
    out = []
    for b in blocks:
        if b.kind == "h1":
            out.append(f"# {b.content}")
        elif b.kind == "h2":
            out.append(f"## {b.content}")
        elif b.kind == "p":
            out.append(str(b.content))
        elif b.kind == "list":
            out.append("\n".join(f"- {x}" for x in b.content))
        elif b.kind == "table":
            out.append(_md_table(*b.content))
        elif b.kind == "img":
            out.append(f"![{b.extra}]({b.content})\n\n*{b.extra}*")
    return "\n\n".join(out) + "\n"


def _inline_md(s: str) -> str:
    s = html.escape(s)
    parts = s.split("`")
    s = "".join(f"<code>{p}</code>" if i % 2 else p for i, p in enumerate(parts))
    parts = s.split("**")
    return "".join(f"<strong>{p}</strong>" if i % 2 else p for i, p in enumerate(parts))


CSS = """body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;max-width:1100px;
margin:2em auto;padding:0 1em;color:#222;line-height:1.45}
h1{font-size:1.6em}h2{margin-top:2em;border-bottom:1px solid #ddd;padding-bottom:.2em}
table{border-collapse:collapse;font-size:.86em;margin:1em 0;display:block;overflow-x:auto}
th,td{border:1px solid #ccc;padding:.3em .5em;vertical-align:top}th{background:#f4f4f4}
tr:nth-child(even) td{background:#fafafa}figure{margin:1.5em 0}img{max-width:100%}
figcaption{font-size:.9em;color:#555}code{background:#f2f2f2;padding:0 .2em}
.holds{color:#1a7f37;font-weight:600}.fails{color:#b42318;font-weight:600}"""


def render_html(blocks: list[Block], base: Path) -> str:
    body = []
    for b in blocks:
        if b.kind in ("h1", "h2"):
            body.append(f"<{b.kind}>{_inline_md(b.content)}</{b.kind}>")
        elif b.kind == "p":
            body.append(f"<p>{_inline_md(str(b.content))}</p>")
        elif b.kind == "list":
            body.append("<ul>" + "".join(f"<li>{_inline_md(x)}</li>" for x in b.content) + "</ul>")
        elif b.kind == "table":
            head, rows = b.content
            th = "".join(f"<th>{_inline_md(str(h))}</th>" for h in head)
            trs = []
            for r in rows:
                tds = []
                for c in r:
                    cls = ' class="holds"' if c == "holds" else (
                        ' class="fails"' if c == "does not hold" else "")
                    tds.append(f"<td{cls}>{_inline_md(str(c))}</td>")
                trs.append("<tr>" + "".join(tds) + "</tr>")
            body.append(f"<table><thead><tr>{th}</tr></thead><tbody>{''.join(trs)}</tbody></table>")
        elif b.kind == "img":
            p = base / b.content
            if not p.exists():
                continue
            data = base64.b64encode(p.read_bytes()).decode()
            body.append(f'<figure><img alt="{html.escape(b.extra)}" '
                        f'src="data:image/png;base64,{data}"><figcaption>'
                        f"{html.escape(b.extra)}</figcaption></figure>")
    return ("<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\">"
            "<title>armbench: paper reproduction</title>"
            f"<style>{CSS}</style></head><body>{''.join(body)}</body></html>\n")
