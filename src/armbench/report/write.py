"""Write the paper study's folder: metrics.json, Table III/IV files, figures, report."""

from __future__ import annotations

import csv
from pathlib import Path

from .. import __version__
from ..studies.outputs import atomic_folder, result_record, write_json, write_timeseries
from ..studies.paper import MAIN, PAPER_TABLE3, PaperStudy
from .compare_figures import channel_names, write_comparison_figures
from .document import build_blocks
from .figure_pool import draw, render
from .figures import surfaces_job, surfaces_key, write_figures
from .fuzzy_data import FuzzyCurves, paper_fuzzy
from .render import fmt, md_table, render_html, render_markdown
from .tables import table3_rows, table3_verdicts, table4_rows

__all__ = ["PAPER_GAINS", "PAPER_SHOWS", "covered_by_paper", "draw_fuzzy_early", "metrics_document",
           "write_paper_outputs"]


#: The comparison's figures that the paper's show, the same runs overlaid, for an arm of
#: four states and two inputs: by figure, the paper's figures and how the report names them.
PAPER_SHOWS = {
    "positions": (("fig06_x1", "fig08_x3"), "the joint positions (Figs. 6 and 8)"),
    "errors": (("fig10_e1", "fig11_e2", "fig12_e3", "fig13_e4"),
               "the tracking errors (Figs. 10-13)"),
    "inputs": (("fig14_u1", "fig15_u2"), "the control inputs (Figs. 14-15)"),
    "disturbance": (("fig04_disturbance",), "the disturbance (Fig. 4)"),
}


#: The fuzzy run's signals that the paper's Fig. 5 shows.
PAPER_GAINS = ("fig05_fuzzy_gains", frozenset({"K1", "K3"}), "the fuzzy gains K1, K3 (Fig. 5)")


def covered_by_paper(st: PaperStudy, written: list[str]
                     ) -> tuple[frozenset[str], dict[str, frozenset[str]], str | None]:
    """What the paper's ``written`` figures already show of the comparison's (not drawn
    twice): figures of :data:`PAPER_SHOWS`, signals by run, and the report's note that says
    where they are (``None``: nothing)."""
    first = next(iter(st.main.values()), None)
    if first is None or tuple(len(c) for c in channel_names(first)) != (4, 2):
        return frozenset(), {}, None
    have = set(written)
    covered = [k for k, (stems, _) in PAPER_SHOWS.items() if have.issuperset(stems)]
    said = [PAPER_SHOWS[k][1] for k in covered]
    signals: dict[str, frozenset[str]] = {}
    fz = st.roles.get("fuzzy")
    stem, keys, words = PAPER_GAINS
    if stem in have and fz in st.main and keys <= set(st.main[fz].signals):
        signals[fz] = keys
        said.append(words)
    if not said:
        return frozenset(), {}, None
    listed = said[0] if len(said) == 1 else ", ".join(said[:-1]) + " and " + said[-1]
    return frozenset(covered), signals, (f"{listed[0].upper()}{listed[1:]} of these runs are "
                                         "in the paper's figures above; they are not drawn "
                                         "again here.")


def metrics_document(st: PaperStudy) -> dict:
    """metrics.json: the schema of ``armbench run`` plus variants, numerics and the paper."""
    ctrls = {n: result_record(r) for n, r in st.main.items()}
    for n, r in st.variants.items():
        ctrls[n] = result_record(r)
    for n, r in st.short.items():
        ctrls[f"{n}_T10"] = result_record(r)
    for n, r in st.undisturbed.items():
        ctrls[f"{n}_no_disturbance"] = result_record(r)
    for n, r in st.simulink.items():
        ctrls[f"{n}_ode4_0.01"] = result_record(r)
    for n, r in st.transient.items():
        ctrls[f"{n}_transient"] = result_record(r)
    doc = {
        "armbench_version": __version__,
        "scenario": st.scenario.name,
        "scenario_hash": st.scenario.hash(),
        "t_final": st.scenario.t_final,
        "controllers": ctrls,
        "paper": {"source": "Table III of the paper (reference values, not computed)",
                  **{n: dict(v) for n, v in PAPER_TABLE3.items()}},
        "table3_verdicts": table3_verdicts(st),
        "features": st.features,
        "robustness": st.robustness,
        "forensics": st.forensics,
    }
    if st.left_out or st.roles != {n: n for n in MAIN}:   # not the paper's three controllers
        doc["paper_roles"] = dict(st.roles)
        doc["paper_left_out"] = list(st.left_out)
    return doc


def _table3_csv(path: Path, st: PaperStudy) -> None:
    rows = table3_rows(st)
    roles = tuple(st.roles)
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["index"] + [f"{n}_{k}" for n in roles for k in ("ours", "paper", "ratio")])
        for r in rows:
            w.writerow([r["index"]] + ["" if r[f"{n}_{k}"] is None else repr(float(r[f"{n}_{k}"]))
                                       for n in roles for k in ("ours", "paper", "ratio")])


def _table3_md(st: PaperStudy) -> str:
    roles = tuple(st.roles)
    head = ["index"] + [f"{st.label(n)} {k}" for n in roles for k in ("ours", "paper", "ratio")]
    body = [[r["index"]] + [fmt(r[f"{n}_{k}"]) for n in roles for k in ("ours", "paper", "ratio")]
            for r in table3_rows(st)]
    out = ["# Table III: IAE and ITAE, ours beside the paper's", "", md_table(head, body), "",
           "## Claims", "",
           md_table(["claim", "verdict", "evidence"],
                     [[v["claim"], v["verdict"], v["evidence"]] for v in table3_verdicts(st)])]
    return "\n".join(out) + "\n"


def _table4_md(st: PaperStudy) -> str:
    rows = table4_rows(st)
    out = ["# Table IV: features, measured", ""]
    for r in rows:
        out.append(f"## {r['feature']}")
        out.append("")
        out.append(f"Definition: {r['definition']}")
        out.append("")
        out.append(md_table(["controller", "measured", "ours", "paper"],
                            [[st.label(n), r["values"][n], r["ours"][n], r["paper"][n]]
                             for n in st.roles]))
        out.append("")
    return "\n".join(out)


#: Figures drawn before the study's runs ended (:func:`draw_fuzzy_early`), in memory:
#: by stem, ``(digest of what it shows, the bytes of each file)``.
_EARLY: dict[str, tuple[str, list[bytes]]] = {}


def draw_fuzzy_early(fuzzy_ctrl, curves: FuzzyCurves) -> None:
    """Draw the figures that need no run, only the fuzzy controller (its control surfaces),
    and keep them for :func:`write_paper_outputs`, which writes them as they are if it is
    handed the same controller's same values.  ``armbench paper`` calls it (in the
    report's process) while this process would otherwise wait for the runs."""
    _EARLY.clear()
    job, key = surfaces_job(fuzzy_ctrl, curves), surfaces_key(fuzzy_ctrl, curves)
    if job is not None and key is not None:
        _EARLY["fig_surfaces"] = (key, render(job))


def _early_for(fuzzy_ctrl, curves: FuzzyCurves | None) -> dict[str, list[bytes]]:
    """What :func:`draw_fuzzy_early` drew of these values (then forgotten)."""
    key = surfaces_key(fuzzy_ctrl, curves)
    early = {stem: data for stem, (k, data) in _EARLY.items() if key is not None and k == key}
    _EARLY.clear()
    return early


def write_paper_outputs(st: PaperStudy, out: str | Path, *, figures: bool = True,
                        compare: tuple[dict, Path] | None = None,
                        fuzzy: FuzzyCurves | None = None) -> Path:
    """Write everything into ``out``, replacing it as a whole; ``compare``: the fair
    comparison's document and folder, copied into ``out/compare``; ``fuzzy``: the fuzzy
    figures' values (:func:`.fuzzy_data.fuzzy_curves` of :func:`.fuzzy_data.paper_fuzzy`,
    computed here where ``None``)."""
    with atomic_folder(out, "paper") as stage:
        write_json(stage / "metrics.json", metrics_document(st))
        if st.roles:        # the paper's tables, for the controllers playing its own
            _table3_csv(stage / "table3.csv", st)
            (stage / "table3.md").write_text(_table3_md(st))
            (stage / "table4.md").write_text(_table4_md(st))
        (stage / "scenario.toml").write_text(st.scenario.to_toml())

        def series() -> None:
            for n, r in st.main.items():
                write_timeseries(stage / f"timeseries_{n}.csv", r)

        written, compared, note = [], None, None
        if figures:
            fz_name = st.roles.get("fuzzy")
            fz = paper_fuzzy(st)
            queue: list = []          # both sets in one pool of workers
            written = [p.stem for p in write_figures(st.main, stage / "figures", fz, fz_name,
                                                     transient=st.transient, queue=queue,
                                                     curves=fuzzy, drawn=_early_for(fz, fuzzy))]
            covered, signals, note = covered_by_paper(st, written)
            compared = write_comparison_figures(stage, st.main, "figures/comparison", queue,
                                                covered=covered, covered_signals=signals)
            draw(queue, meanwhile=series)            # the time series while the figures draw
        else:
            _EARLY.clear()
            series()
        blocks = build_blocks(st, figures=written, comparison_figures=compared,
                              comparison_note=note,
                              compare=None if compare is None else compare[0])
        if compare is not None:
            import shutil

            from .fair import paper_section

            doc, folder = compare
            shutil.copytree(folder, stage / "compare", ignore=shutil.ignore_patterns(
                "study.db", ".*.lock", "chunks"))
            at = next((i for i, b in enumerate(blocks) if b.kind == "h2" and i > 3), len(blocks))
            blocks[at:at] = paper_section(doc)
        (stage / "report.md").write_text(render_markdown(blocks))
        (stage / "report.html").write_text(render_html(blocks, stage))
    return Path(out)
