"""The paper study's figures: what they are (:func:`figure_queue`), and the ones drawn
before the study's last runs end.

``armbench paper`` hands the report's process (:mod:`armbench._preload`) what the
figures need as soon as it is there, and the process draws while the remaining runs run:
the control surfaces once the fuzzy controller's kernels are loaded
(:func:`draw_fuzzy_early`: they need no run), then every other figure and the time series
once the runs the figures show are done (:func:`draw_figures_early`: the main runs and
the transients; the runs without the disturbance, the variants and the paper's numerics
run on meanwhile, and keep the cores: the figures' workers run at the lowest priority).
What is drawn ahead is kept in memory, not written: the study's
folder is written whole, at the end, by :func:`.write.write_paper_outputs`, which takes
it (:func:`take_early`) only for the same values.
"""

from __future__ import annotations

import io
from pathlib import Path

from ..studies.outputs import write_timeseries
from ..studies.paper import PaperStudy
from .compare_figures import channel_names, write_comparison_figures
from .figure_pool import render, render_all
from .figures import surfaces_job, surfaces_key, write_figures
from .fuzzy_data import FuzzyCurves, paper_fuzzy

__all__ = ["PAPER_GAINS", "PAPER_SHOWS", "covered_by_paper", "draw_figures_early",
           "draw_fuzzy_early", "figure_queue", "take_early"]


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


def figure_queue(st, root: Path, curves: FuzzyCurves | None = None,
                 drawn: dict[str, list[bytes]] | None = None) -> tuple[list, list[str], list, str | None]:
    """The study's figures under ``root``: the jobs to draw (:data:`.figure_pool.Job`;
    ``drawn``, by stem, are written as they are instead), the stems of the paper's
    figures, the comparison's figures and the report's note on what they leave out.
    ``st`` needs its ``main`` and ``transient`` runs, ``roles`` and scenario only."""
    fz = paper_fuzzy(st)
    if drawn is None:
        drawn = early_surfaces(fz, curves)
    queue: list = []          # both sets in one pool of workers
    written = [p.stem for p in write_figures(st.main, root / "figures", fz, st.roles.get("fuzzy"),
                                             transient=st.transient, queue=queue,
                                             curves=curves, drawn=drawn)]
    covered, signals, note = covered_by_paper(st, written)
    compared = write_comparison_figures(root, st.main, "figures/comparison", queue,
                                        covered=covered, covered_signals=signals)
    return queue, written, compared, note


#: The control surfaces drawn ahead (:func:`draw_fuzzy_early`), in memory:
#: by stem, ``(digest of what it shows, the bytes of each file)``.
_EARLY: dict[str, tuple[str, list[bytes]]] = {}
#: The figures and time series drawn ahead (:func:`draw_figures_early`): by the caller's
#: token, ``(bytes by path relative to the folder, figure stems, comparison figures, note)``.
_FIGURES: dict[str, tuple[dict[str, bytes], list[str], list, str | None]] = {}


def draw_fuzzy_early(fuzzy_ctrl, curves: FuzzyCurves) -> None:
    """Draw the figures that need no run, only the fuzzy controller (its control surfaces),
    and keep them for the figures drawn later, which take them for the same controller's
    same values (:func:`early_surfaces`)."""
    _EARLY.clear()
    job, key = surfaces_job(fuzzy_ctrl, curves), surfaces_key(fuzzy_ctrl, curves)
    if job is not None and key is not None:
        _EARLY["fig_surfaces"] = (key, render(job))


def early_surfaces(fuzzy_ctrl, curves: FuzzyCurves | None) -> dict[str, list[bytes]]:
    """What :func:`draw_fuzzy_early` drew of these values (then forgotten)."""
    key = surfaces_key(fuzzy_ctrl, curves)
    early = {stem: data for stem, (k, data) in _EARLY.items() if key is not None and k == key}
    _EARLY.clear()
    return early


def draw_figures_early(part, curves: FuzzyCurves | None, token: str) -> None:
    """Draw every figure of the study ``part`` (its main runs and transients: what the
    figures show) and write its time series, on every core, into memory, kept under
    ``token`` for :func:`take_early`.  The figures' workers run at the lowest priority:
    the study's other runs (and the commands after them) keep the cores, and the figures
    take what they leave, then the whole of them once they are done."""
    _FIGURES.clear()
    surfaces = early_surfaces(paper_fuzzy(part), curves)
    queue, written, compared, note = figure_queue(part, Path(), curves, drawn={})
    files: dict[str, bytes] = {}
    todo = []
    for job in queue:
        saves = job[1]
        data = surfaces.get(Path(saves[0][0]).stem)
        if data is not None and len(data) == len(saves):     # drawn already, as it is
            files.update({str(path): b for (path, _), b in zip(saves, data, strict=True)})
        else:
            todo.append(job)

    def series() -> None:
        for n, r in part.main.items():
            buf = io.StringIO(newline="")
            write_timeseries(buf, r)
            files[f"timeseries_{n}.csv"] = buf.getvalue().encode("utf-8")

    drawn = render_all(todo, meanwhile=series, low_priority=True)   # the runs first
    for (_, saves), data in zip(todo, drawn, strict=True):
        files.update({str(path): b for (path, _), b in zip(saves, data, strict=True)})
    _FIGURES[token] = (files, written, compared, note)


def take_early(token: str | None):
    """What :func:`draw_figures_early` drew under ``token`` (``None``: nothing), then
    forgotten, with anything else drawn ahead."""
    done = _FIGURES.pop(token, None) if token is not None else None
    _FIGURES.clear()
    _EARLY.clear()
    return done
