"""Write the paper study's folder: metrics.json, Table III/IV files, figures, report."""

from __future__ import annotations

import csv
from pathlib import Path

from .. import __version__
from ..studies.outputs import atomic_folder, result_record, write_json, write_timeseries
from ..studies.paper import MAIN, PAPER_TABLE3, PaperStudy
from .document import build_blocks
from .figure_pool import draw
from .fuzzy_data import FuzzyCurves
from .paper_figures import (  # noqa: F401  (called by name in the report's process)
    PAPER_GAINS,
    PAPER_SHOWS,
    covered_by_paper,
    draw_figures_early,
    draw_fuzzy_early,
    figure_queue,
    take_early,
)
from .render import fmt, md_table, render_html, render_markdown
from .tables import table3_rows, table3_verdicts, table4_rows

__all__ = ["PAPER_GAINS", "PAPER_SHOWS", "covered_by_paper", "draw_figures_early", "draw_fuzzy_early",
           "metrics_document", "write_paper_outputs"]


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


def write_paper_outputs(st: PaperStudy, out: str | Path, *, figures: bool = True,
                        compare: tuple[dict, Path] | None = None,
                        fuzzy: FuzzyCurves | None = None, early: str | None = None) -> Path:
    """Write everything into ``out``, replacing it as a whole; ``compare``: the fair
    comparison's document and folder, copied into ``out/compare``; ``fuzzy``: the fuzzy
    figures' values (:func:`.fuzzy_data.fuzzy_curves` of :func:`.fuzzy_data.paper_fuzzy`,
    computed here where ``None``); ``early``: the token of the figures and time series
    :func:`.paper_figures.draw_figures_early` drew from these very runs (the caller's word
    for it), written as they are."""
    done = take_early(early) if figures else None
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
        if done is not None:        # the figures and the time series, drawn and written ahead
            files, written, compared, note = done
            for rel, data in files.items():
                (stage / rel).parent.mkdir(parents=True, exist_ok=True)
                (stage / rel).write_bytes(data)
        elif figures:
            queue, written, compared, note = figure_queue(st, stage, fuzzy)
            draw(queue, meanwhile=series)            # the time series while the figures draw
        else:
            series()
        blocks = build_blocks(st, figures=written, comparison_figures=compared,
                              comparison_note=note)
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
