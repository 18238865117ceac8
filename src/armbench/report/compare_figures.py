"""Figures of the comparison report, sized from the data (matplotlib, Agg).

One panel per joint (positions against the reference), per state (tracking errors),
per input (control inputs, disturbance) and per recorded controller signal.  A run
that diverged is drawn up to its divergence, with a dotted line at that time.
"""

from __future__ import annotations

import math
import re
from functools import partial
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..results import Result, Status  # noqa: E402
from .figure_pool import draw  # noqa: E402

__all__ = ["CHANNEL_FIGURES", "channel_names", "diverged_text", "write_comparison_figures"]


def channel_names(r: Result) -> tuple[list[str], list[str]]:
    """State and input names of ``r``: its own (``state_names``, ``input_names``) where it
    has them, else ``q1, q1dot, q2, q2dot, ...`` (states interleaved) and ``u1, u2, ...``."""
    n_x, n_u = np.shape(r.x)[1], np.shape(r.u)[1]
    states = getattr(r, "state_names", None)
    inputs = getattr(r, "input_names", None)
    if not states or len(states) != n_x:
        states = [f"q{i // 2 + 1}" + ("dot" if i % 2 else "") for i in range(n_x)]
    if not inputs or len(inputs) != n_u:
        inputs = [f"u{j + 1}" for j in range(n_u)]
    return [str(s) for s in states], [str(u) for u in inputs]


def diverged_text(r: Result) -> str | None:
    """``"diverged at t = ... s"`` for a diverged run, else ``None``."""
    if r.status is not Status.DIVERGED:
        return None
    t = r.diverged_at
    if t is None or not math.isfinite(t):
        return "diverged"
    return f"diverged at t = {t:.4g} s"


def slug(name: str, taken: set[str]) -> str:
    """A file-name stem for ``name`` not in ``taken`` (added to it)."""
    base = re.sub(r"[^A-Za-z0-9_-]+", "_", name).strip("_") or "controller"
    stem, k = base, 2
    while stem in taken:
        stem, k = f"{base}_{k}", k + 1
    taken.add(stem)
    return stem


def _colors(results: dict[str, Result]) -> dict[str, str]:
    cycle = plt.rcParams["axes.prop_cycle"].by_key().get("color", ["C0"])
    return {n: cycle[i % len(cycle)] for i, n in enumerate(results)}


def _label(name: str, r: Result) -> str:
    d = diverged_text(r)
    return name if d is None else f"{name} ({d})"


def _span(r: Result):
    """First and last time the disturbance is non-zero, or ``None``."""
    d = np.asarray(r.d, dtype=float)
    on = (np.isfinite(d) & (d != 0)).any(axis=1) if d.ndim == 2 and d.size else np.zeros(0, bool)
    if not on.any():
        return None
    return float(r.t[on][0]), float(r.t[on][-1])


def _ylim(ax, arrays, pad=0.08) -> None:
    parts = [np.ravel(v[np.isfinite(v)]) for v in arrays if np.size(v)]
    vals = np.concatenate(parts) if parts else np.zeros(0)
    if vals.size:
        lo, hi = np.percentile(vals, [0.5, 99.5])
        span = hi - lo or max(abs(hi), 1.0)
        ax.set_ylim(lo - pad * span, hi + pad * span)


def _grid(n: int, title: str, ref: Result, cols: int = 1):
    rows = max(1, math.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(8.5 if cols == 1 else 11.0, 1.0 + 2.1 * rows),
                             sharex=True, squeeze=False)
    fig.suptitle(title, fontsize=11)
    span = _span(ref)
    flat = list(axes.ravel())
    for ax in flat:
        ax.grid(alpha=0.3)
        if span is not None:
            ax.axvspan(*span, color="0.92", zorder=0)
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    for ax in flat[n:]:
        ax.set_visible(False)
    return fig, flat[:n]


def _overlay(results, colors, panels, value, ylabels, title, ref=None, cols=1):
    """One panel per channel ``k``; every run's ``value(r, k)``, and ``ref(k)`` dashed."""
    first = next(iter(results.values()))
    fig, axes = _grid(len(panels), title, _best_source(results), cols)
    for ax, k, yl in zip(axes, panels, ylabels, strict=True):
        ys = []
        for name, r in results.items():
            y = np.asarray(value(r, k), dtype=float)
            ys.append(y)
            ax.plot(r.t, y, color=colors[name], lw=1.0, label=_label(name, r))
            if r.status is Status.DIVERGED and r.diverged_at is not None \
                    and math.isfinite(r.diverged_at):
                ax.axvline(r.diverged_at, color=colors[name], ls=":", lw=1.0)
        if ref is not None:
            y = np.asarray(ref(k), dtype=float)
            ax.plot(first.t, y, "k--", lw=0.9, label="reference")
            ys.append(y)
        _ylim(ax, ys)
        ax.set_ylabel(yl)
    axes[0].legend(fontsize=8, loc="upper right")
    return fig


def _best_source(results: dict[str, Result]) -> Result:
    """The run with the most finite samples of ``d`` (the disturbance is the same input to
    every run; a diverged run's record stops at its divergence)."""
    return max(results.values(), key=lambda r: int(np.isfinite(np.asarray(r.d, float)).sum()))


def _saved(build, folder: Path, subdir: str, stem: str, caption: str, out: list,
           jobs: list) -> None:
    """Queue ``build()``'s figure for ``folder/subdir/stem.png`` (drawn by :func:`.figure_pool.draw`)."""
    def make():
        fig = build()
        fig.tight_layout()
        return fig
    jobs.append((make, ((folder / subdir / f"{stem}.png", {"dpi": 100}),)))
    out.append((f"{subdir}/{stem}.png", caption))


#: The figures of every channel of a kind; ``covered`` of :func:`write_comparison_figures`
#: names those another part of the report already shows.
CHANNEL_FIGURES = ("positions", "errors", "inputs", "disturbance")


def write_comparison_figures(folder: Path, results: dict[str, Result],
                             subdir: str = "figures", queue: list | None = None,
                             covered: frozenset[str] = frozenset(),
                             covered_signals: dict[str, frozenset[str]] | None = None
                             ) -> list[tuple[str, str]]:
    """Write the figures into ``folder/subdir`` (on every core: :mod:`.figure_pool`);
    ``(path relative to folder, caption)`` each.  ``queue``: a list to append the figures
    to instead of drawing them; ``covered``: figures of :data:`CHANNEL_FIGURES` the report
    shows elsewhere, the same runs and channels, so not drawn a second time;
    ``covered_signals``: by run, the recorded signals it shows elsewhere (a run's signals
    figure has the others, and is not drawn where none is left)."""
    out: list[tuple[str, str]] = []
    jobs: list = []
    if not results:
        return out
    folder = Path(folder)
    (folder / subdir).mkdir(parents=True, exist_ok=True)
    first = next(iter(results.values()))
    states, inputs = channel_names(first)
    colors = _colors(results)
    on = _span(_best_source(results)) is not None
    shade, note = ("; shaded: disturbance on", " (shaded: disturbance on)") if on else ("", "")
    pos = list(range(0, len(states), 2))
    if pos and "positions" not in covered:
        _saved(partial(_overlay, results, colors, pos, lambda r, i: r.x[:, i],
                       [states[i] for i in pos], "Joint positions and their reference",
                       ref=lambda i: first.x_d[:, i]),
               folder, subdir, "positions", "Joint positions, one panel per joint, and the "
               f"reference (dashed{shade})", out, jobs)
    if states and "errors" not in covered:
        err = [f"e({s})" for s in states]
        _saved(partial(_overlay, results, colors, list(range(len(states))),
                       lambda r, i: r.x[:, i] - r.x_d[:, i], err, "Tracking errors e = x - x_d",
                       cols=2 if len(states) > 1 else 1),
               folder, subdir, "errors", "Tracking errors e = x - x_d, one panel per state"
               + note, out, jobs)
    if inputs and "inputs" not in covered:
        _saved(partial(_overlay, results, colors, list(range(len(inputs))), lambda r, j: r.u[:, j],
                       inputs, "Control inputs"),
               folder, subdir, "inputs", "Control inputs, one panel per input" + note, out, jobs)
    src = _best_source(results)
    if inputs and _span(src) is not None and "disturbance" not in covered:
        def disturbance():
            fig, axes = _grid(len(inputs), "Disturbance", src)
            for j, ax in enumerate(axes):
                ax.plot(src.t, src.d[:, j], color="k", lw=1.0)
                _ylim(ax, [np.asarray(src.d[:, j], dtype=float)])
                ax.set_ylabel(f"d on {inputs[j]}")
            return fig
        _saved(disturbance, folder, subdir, "disturbance",
               "Disturbance on each input (shaded: non-zero)", out, jobs)
    taken = {"positions", "errors", "inputs", "disturbance"}
    for name, r in results.items():
        shown = (covered_signals or {}).get(name, frozenset())
        keys = [k for k in r.signals if k not in shown]
        if not keys:
            continue
        _saved(partial(_overlay, {name: r}, colors, keys, lambda r, k: r.signals[k], keys,
                       f"Signals recorded by {name}"),
               folder, subdir, "signals_" + slug(name, taken),
               f"Signals recorded by the controller {name}", out, jobs)
    if queue is None:
        draw(jobs)
    else:
        queue.extend(jobs)
    return out

