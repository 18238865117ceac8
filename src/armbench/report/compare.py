"""The comparison report of any scenario: every controller, any plant size.

:func:`write_comparison` writes ``report.md``, ``report.html`` (CSS inline, figures as
files in ``figures/``) and the figures (:mod:`.compare_figures`); :func:`comparison_blocks`
gives the same sections for another report to include.  Sizes, state and input names
come from the results themselves (:func:`~.compare_figures.channel_names`).
"""

from __future__ import annotations

import math
from pathlib import Path

from .. import __version__
from ..results import Result, Status
from .compare_figures import channel_names, diverged_text, write_comparison_figures
from .render import Block, fmt, render_html, render_markdown

__all__ = ["comparison_blocks", "write_comparison"]

#: Indexes of the tracking error e = x - x_d, per state: key, label, definition.
STATE_INDEXES = (("IAE", "IAE", "int |e| dt"), ("ITAE", "ITAE", "int t |e| dt"),
                 ("ISE", "ISE", "int e^2 dt"), ("peak_error", "peak |e|", "max |e|"))
#: Indexes of the control input u, per input.
INPUT_INDEXES = (("effort", "effort", "int u^2 dt"), ("peak_u", "peak |u|", "max |u|"),
                 ("tv_u", "total variation of u", "sum |u[k+1] - u[k]|"))


def _num(v) -> str:
    """A finite number in 4 significant digits; anything else as an em dash."""
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        return "—"
    return fmt(float(v))


def _compact(v) -> str:
    """A scenario value in one line: ``k = v`` pairs, lists in brackets, numbers ``%g``."""
    if isinstance(v, dict):
        return ", ".join(f"{k} = {_inner(a)}" for k, a in v.items())
    return _inner(v)


def _inner(v) -> str:
    if isinstance(v, dict):
        return "{" + _compact(v) + "}"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_inner(a) for a in v) + "]"
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)


def _term(t: dict) -> str:
    args = _compact({k: v for k, v in t.items() if k != "kind"})
    return f"{t.get('kind', '?')}: {args}" if args else str(t.get("kind", "?"))


def _status_text(r: Result) -> str:
    return diverged_text(r) or r.status.value


def _plant_type(sc) -> str:
    d = sc.to_dict().get("plant", {})
    typ = d.get("type") if isinstance(d, dict) else None
    if typ is None:
        typ = getattr(sc.plant, "type", None)
    return str(typ) if typ is not None else type(sc.plant.build()).__name__


def _scenario_blocks(sc, h: str) -> list[Block]:
    d = sc.to_dict()
    plant = {k: v for k, v in d.get("plant", {}).items() if k != "type"}
    sig = {}
    for key in ("reference", "disturbance"):
        terms = d.get(key, {}).get("terms", [])
        sig[key] = "; ".join(_term(t) for t in terms) or "none (zero)"
    rows = [["name", f"`{sc.name}`"], ["hash", f"`{sc.hash()}`"],
            ["plant type", _plant_type(sc)], ["t_final", f"{sc.t_final:g} s"],
            ["x0", _inner(d.get("x0", []))], ["integrator", _compact(d.get("integrator", {}))],
            ["reference", sig["reference"]], ["disturbance", sig["disturbance"]]]
    ctrl_rows = [[f"`{c.get('name')}`", c.get("type", "?"),
                  _compact({k: v for k, v in c.items() if k not in ("name", "type")}) or "—"]
                 for c in d.get("controllers", [])]
    out = [Block(h, "Scenario"), Block("table", (["item", "value"], rows))]
    if plant:
        out += [Block("p", "Plant parameters, as the resolved scenario gives them:"),
                Block("table", (["parameter", "value"], [[k, _inner(v)] for k, v in plant.items()]))]
    if ctrl_rows:
        out.append(Block("table", (["controller", "type", "settings"], ctrl_rows)))
    return out


def _run_rows(results: dict[str, Result]) -> list[list[str]]:
    rows = []
    for name, r in results.items():
        c = r.convergence
        steps = ", ".join(f"{s:g}" for s in c.steps) or "—"
        changes = ", ".join(_num(v) for v in c.changes) or "—"
        wall = r.timing.get("wall_s") if r.timing else None
        rows.append([name, f"**{_status_text(r)}**", r.status.message, f"{r.step:g}", steps,
                     changes, f"{c.rtol:g}", _num(wall)])
    return rows


def _index_table(results: dict[str, Result], key: str, cols: list[str]):
    """Rows of one index per controller; the smallest value of each column in bold."""
    vals = {}
    for name, r in results.items():
        v = None if r.metrics is None else r.metrics.get(key)
        vals[name] = [None] * len(cols) if v is None else \
            [float(v[j]) if j < len(v) else None for j in range(len(cols))]
    best = []
    for j in range(len(cols)):
        col = [v[j] for v in vals.values() if v[j] is not None and math.isfinite(v[j])]
        best.append(min(col) if len(col) >= 2 else None)
    body = []
    for name, r in results.items():
        cells = []
        for j, v in enumerate(vals[name]):
            txt = _num(v)
            cells.append(f"**{txt}**" if best[j] is not None and v == best[j] else txt)
        body.append([name, _status_text(r), *cells])
    return ["controller", "status", *cols], body


def _warning_lines(results: dict[str, Result]) -> list[str]:
    lines = []
    for name, r in results.items():
        d = diverged_text(r)
        if d is not None:
            lines.append(f"{name}: {d}; the indexes are not computed and the figures stop there")
        elif r.status is Status.NOT_CONVERGED:
            lines.append(f"{name}: not converged: {r.status.message}")
        for f in sorted(set(r.flags)):
            lines.append(f"{name}: flag `{f}`")
        for w in r.warnings:
            lines.append(f"{name}: warning: {w}")
    return lines


def status_lines(results: dict[str, Result]) -> list[str]:
    """One line per run: status (with the divergence time), step and the last halving."""
    out = []
    for name, r in results.items():
        ch = r.convergence.changes
        last = _num(ch[-1]) if ch else "—"
        if r.status is Status.DIVERGED:
            out.append(f"{name}: **{_status_text(r)}** (step {r.step:g} s)")
            continue
        out.append(f"{name}: **{_status_text(r)}**, step {r.step:g} s (relative change of the "
                   f"indexes at the last halving: {last}, tolerance {r.convergence.rtol:g})")
    return out


def comparison_blocks(sc, results: dict[str, Result],
                      figures: list[tuple[str, str]] | None = None, *, h: str = "h2",
                      no_figures_note: str = "Figures were not written (`--no-figures`).",
                      shown_elsewhere: str | None = None) -> list[Block]:
    """The comparison's sections, headed by ``h`` blocks; ``figures``: ``(path, caption)``
    as :func:`~.compare_figures.write_comparison_figures` returns them (``None``: none);
    ``shown_elsewhere``: where the report shows the figures it did not draw (its
    ``covered``), said before the others."""
    B = _scenario_blocks(sc, h)
    if not results:
        return B + [Block("p", "No controller was simulated.")]
    states, inputs = channel_names(next(iter(results.values())))
    B += [Block(h, "Runs: status, integration step and convergence"),
          Block("table", (["controller", "status", "meaning", "step (s)", "steps tried (s)",
                           "relative change at each halving", "tolerance", "wall time (s)"],
                          _run_rows(results))),
          Block("p", "Steps tried: the integration steps of the step-halving check; a run is ok "
                     "when halving the step changed its indexes by less than the tolerance. "
                     "The indexes below come from the step shown.")]
    B.append(Block(h, "Tracking indexes per state"))
    B.append(Block("p", f"Error e = x - x_d for each of the {len(states)} states; **bold**: the "
                        "smallest value of each column (among at least two runs with numbers). "
                        "A diverged run has no indexes."))
    for key, label, definition in STATE_INDEXES:
        B.append(Block("p", f"**{label}** = {definition}"))
        B.append(Block("table", _index_table(results, key, [f"e({s})" for s in states])))
    B.append(Block(h, "Control indexes per input"))
    B.append(Block("p", f"Each of the {len(inputs)} inputs u; **bold**: the smallest value."))
    for key, label, definition in INPUT_INDEXES:
        B.append(Block("p", f"**{label}** = {definition}"))
        B.append(Block("table", _index_table(results, key, inputs)))
    B.append(Block(h, "Warnings and flags"))
    lines = _warning_lines(results)
    B.append(Block("list", lines) if lines else
             Block("p", "No run reported a warning or a flag, and none diverged."))
    B.append(Block(h, "Figures"))
    if figures is None:
        B.append(Block("p", no_figures_note))
    else:
        if shown_elsewhere is not None:
            B.append(Block("p", shown_elsewhere))
        elif not any(p.rsplit("/", 1)[-1] == "disturbance.png" for p, _ in figures):
            B.append(Block("p", "No disturbance was applied (it is zero throughout), so it has "
                                "no figure."))
        B += [Block("img", p, cap) for p, cap in figures]
    return B


def write_comparison(folder: Path, sc, results: dict[str, Result], *,
                     figures: bool = True) -> list[str]:
    """Write ``report.md``, ``report.html`` and ``figures/*.png`` into ``folder``;
    returns the files written, relative to ``folder``."""
    folder = Path(folder)
    figs = write_comparison_figures(folder, results) if figures else None
    blocks = [Block("h1", f"Controller comparison: scenario `{sc.name}`"),
              Block("p", f"armbench {__version__} · scenario `{sc.name}` · hash `{sc.hash()}` · "
                         f"T = {sc.t_final:g} s · {len(results)} controllers"),
              Block("list", status_lines(results))]
    blocks += comparison_blocks(sc, results, figs)
    (folder / "report.md").write_text(render_markdown(blocks), encoding="utf-8")
    (folder / "report.html").write_text(
        render_html(blocks, folder, title=f"armbench: comparison of scenario {sc.name}",
                    embed=False), encoding="utf-8")
    return ["report.md", "report.html", *(p for p, _ in figs or [])]
