"""Figures 4-15 of the paper, and the fuzzy control surfaces, with matplotlib (Agg)."""

from __future__ import annotations

from collections.abc import Callable
from functools import partial
from pathlib import Path
from textwrap import fill

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..results import Result, Status  # noqa: E402
from ..studies.paper_features import SETTLE_BAND  # noqa: E402
from .figure_pool import draw  # noqa: E402
from .fuzzy_data import FuzzyCurves, mf_curves, set_axis, surface  # noqa: E402

__all__ = ["FIGURES", "mark_clipped", "surfaces_job", "surfaces_key", "write_figures"]

COLORS = {"fuzzy": "#d62728", "pid": "#1f77b4", "mpc": "#2ca02c"}
STATE = [("q1", "rad"), ("q1dot", "rad/s"), ("q2", "rad"), ("q2dot", "rad/s")]

#: file stem -> caption
FIGURES = {
    "fig04_disturbance": "Fig. 4: applied disturbances d1, d2 (eq. 19, on 5 <= t < 10 s)",
    "fig05_fuzzy_gains": "Fig. 5: gains K1, K3 scheduled by the fuzzy systems",
    **{f"fig{6 + i:02d}_x{i + 1}": f"Fig. {6 + i}: state x{i + 1} = {STATE[i][0]} and its reference"
       for i in range(4)},
    **{f"fig{10 + i:02d}_e{i + 1}": f"Fig. {10 + i}: error e{i + 1} = x{i + 1} - x{i + 1}d"
       for i in range(4)},
    "fig14_u1": "Fig. 14: control torque u1",
    "fig15_u2": "Fig. 15: control torque u2",
    "fig_surfaces": "Fuzzy control surfaces K1(q1, q1dot) and K3(q2, q2dot)",
    "fig02_03_membership": "Figs. 2-3: membership functions of the fuzzy schedulers' inputs "
                           "and outputs (shaded: the range the nominal run visits)",
    "fig_transient": "Transient from an initial state off the reference (no disturbance): "
                     "position errors e1, e3 behind 'fast tracking' and 'smooth control'",
}


def _label(name: str, r: Result) -> str:
    if r.status is Status.DIVERGED:
        return f"{name} (diverged at t = {r.diverged_at:.3g} s)"
    return name


def _zoom_window(r: Result) -> tuple[float, float]:
    """From just before the disturbance onset to 1 s after it (or the first second)."""
    on = (r.d != 0).any(axis=1)
    t0 = float(r.t[on][0]) if on.any() else float(r.t[0])
    return (max(float(r.t[0]), t0 - 0.1), min(float(r.t[-1]), t0 + 1.0))


def _disturbance_span(r: Result):
    on = (r.d != 0).any(axis=1)
    if not on.any():
        return None
    return float(r.t[on][0]), float(r.t[on][-1])


def _two_panel(title: str, ylabel: str, ref: Result):
    fig, (a, b) = plt.subplots(2, 1, figsize=(8.0, 5.6), gridspec_kw={"height_ratios": [3, 2]})
    a.set_title(title, fontsize=11)
    span = _disturbance_span(ref)
    for ax in (a, b):
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        if span is not None:
            ax.axvspan(*span, color="0.92", zorder=0)
    zoom = _zoom_window(ref)
    b.set_xlabel("t (s)")
    b.set_xlim(*zoom)
    b.set_title(f"zoom: {zoom[0]:g} to {zoom[1]:g} s (disturbance onset; shaded: disturbance on)",
                fontsize=9)
    return fig, a, b, zoom


def _finite_ylim(ax, arrays, pad=0.08):
    """y-limits on the 0.5-99.5 percentiles of the finite values; what they cut off is
    marked (:func:`mark_clipped`)."""
    parts = [np.ravel(v[np.isfinite(v)]) for v in arrays if np.size(v)]
    vals = np.concatenate(parts) if parts else np.zeros(0)
    if vals.size:
        lo, hi = np.percentile(vals, [0.5, 99.5])
        span = hi - lo or 1.0
        ax.set_ylim(lo - pad * span, hi + pad * span)
        mark_clipped(ax)


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Start and end (exclusive) of each run of True in ``mask``."""
    d = np.diff(np.r_[0, mask.astype(np.int8), 0])
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1), strict=True))


def mark_clipped(ax) -> list[str]:
    """Mark every excursion of a line beyond the axes' y-limits (within its x-limits): a
    triangle at the edge at the excursion's peak, and a note with the clipped trace's
    true min and max.  Returns the notes (empty when nothing is clipped)."""
    lo, hi = ax.get_ylim()
    x0, x1 = ax.get_xlim()
    notes = []
    for line in list(ax.get_lines()):
        if line.get_gid() == "clip-marker":
            continue
        x = np.asarray(line.get_xdata(), dtype=float)
        y = np.asarray(line.get_ydata(), dtype=float)
        if x.size != y.size or x.size < 2:
            continue
        keep = (x >= x0) & (x <= x1) & np.isfinite(y)
        x, y = x[keep], y[keep]
        if not y.size or (y.min() >= lo and y.max() <= hi):
            continue
        for mask, edge, mk, pick in ((y > hi, hi, "^", np.argmax), (y < lo, lo, "v", np.argmin)):
            xs = [x[a + pick(y[a:b])] for a, b in _runs(mask)]
            if xs:
                ax.plot(xs, [edge] * len(xs), mk, color=line.get_color(), ms=5, clip_on=False,
                        gid="clip-marker", zorder=5)
        label = line.get_label()
        label = "" if label.startswith("_") else f"{label} "
        notes.append(f"{label}clipped: min = {y.min():.3g}, max = {y.max():.3g}")
    if notes:
        ax.text(0.01, 0.98, "\n".join(notes), transform=ax.transAxes, fontsize=7, va="top",
                ha="left", bbox={"facecolor": "white", "alpha": 0.8, "edgecolor": "0.7"},
                gid="clip-note")
    return notes


def _series(results: dict[str, Result], key, title, ylabel, ref=None):
    fig, a, b, zoom = _two_panel(title, ylabel, next(iter(results.values())))
    pairs = []
    for name, r in results.items():
        y = key(r)
        pairs.append((r.t, y))
        for ax in (a, b):
            ax.plot(r.t, y, color=COLORS.get(name), lw=1.0, label=_label(name, r))
    if ref is not None:
        for ax in (a, b):
            ax.plot(ref[0], ref[1], "k--", lw=0.9, label="reference")
        pairs.append(ref)
    _finite_ylim(a, [y for _, y in pairs])
    _finite_ylim(b, [y[(t >= zoom[0]) & (t <= zoom[1])] for t, y in pairs])
    a.legend(fontsize=8, loc="upper right")
    fig.tight_layout()
    return fig


def _surfaces(fuzzy_ctrl, curves: FuzzyCurves | None = None):
    from mpl_toolkits.mplot3d import Axes3D  # noqa: F401

    fig = plt.figure(figsize=(10, 4.4))
    for k, fis in enumerate(fuzzy_ctrl.systems[:2]):
        ax = fig.add_subplot(1, 2, k + 1, projection="3d")
        g0, g1, z = curves.surfaces[k] if curves is not None else surface(fis)
        ax.plot_surface(g0, g1, z, cmap="viridis", linewidth=0, antialiased=True)
        ax.set_xlabel(f"{fis.inputs[0].name} (rad)")
        ax.set_ylabel(f"{fis.inputs[1].name} (rad/s)")
        ax.set_zlabel(f"{fis.outputs[0].name} (N*m/rad)")
        ax.set_title(f"{fis.outputs[0].name}: {fis.name}", fontsize=10)
    fig.tight_layout()
    return fig


def _membership(fuzzy_ctrl, run: Result | None, curves: FuzzyCurves | None = None):
    """Every input's and output's membership functions (Figs. 2-3), one panel each;
    ``curves``: what :func:`.fuzzy_data.fuzzy_curves` computed (here where ``None``)."""
    systems = fuzzy_ctrl.systems
    ncol = max(len(s.inputs) + len(s.outputs) for s in systems)
    fig, axes = plt.subplots(len(systems), ncol, figsize=(3.6 * ncol, 2.6 * len(systems)),
                             squeeze=False)
    on_error = getattr(fuzzy_ctrl, "schedule_on", "state") == "error"
    for k, fis in enumerate(systems):
        for j, var in enumerate(fis.inputs + fis.outputs):
            ax = axes[k][j]
            lo, hi = var.range
            if curves is not None:
                x, sets = curves.sets[k, j]
            else:
                x = set_axis(var)
                sets = mf_curves(var, x)
            for name, y in sets:
                ax.plot(x, y, lw=1.2, label=name)
            is_input = j < len(fis.inputs)
            if run is not None and run.status is not Status.DIVERGED:
                if is_input and len(systems) == 2 and len(fis.inputs) == 2:
                    v = (run.e if on_error else run.x)[:, 2 * k + j]
                elif not is_input and var.name in run.signals:
                    v = run.signals[var.name]
                else:
                    v = None
                if v is not None and np.isfinite(v).all():
                    ax.axvspan(max(v.min(), lo), min(v.max(), hi), color="0.85", zorder=0)
                    ax.set_title(f"{var.name}: visited [{v.min():.3g}, {v.max():.3g}]",
                                 fontsize=9)
            if not ax.get_title():
                ax.set_title(var.name, fontsize=9)
            ax.set_ylim(-0.05, 1.1)
            ax.set_xlabel(f"{var.name} ({'input' if is_input else 'output'}, {fis.name})",
                          fontsize=8)
            ax.grid(alpha=0.3)
            if j == 0:
                ax.set_ylabel("membership")
                ax.legend(fontsize=7, loc="center right")
        for j in range(len(fis.inputs) + len(fis.outputs), ncol):
            axes[k][j].set_visible(False)
    fig.suptitle(fill(FIGURES["fig02_03_membership"], 110), fontsize=10)
    fig.tight_layout()
    return fig


def _transient(runs: dict[str, Result]):
    """The position errors of the transient runs: the whole run, and its first second."""
    first = next(iter(runs.values()))
    joints = list(range(0, first.e.shape[1], 2))
    zoom = min(1.0, float(first.t[-1]))
    fig, axes = plt.subplots(len(joints), 2, figsize=(11.0, 2.8 * len(joints)), squeeze=False)
    for row, i in zip(axes, joints, strict=True):
        e0 = first.e[0, i]
        for k, ax in enumerate(row):
            for name, r in runs.items():
                ax.plot(r.t, r.e[:, i], color=COLORS.get(name), lw=0.9, label=_label(name, r))
            for s in (1, -1):
                ax.axhline(s * SETTLE_BAND * abs(e0), color="k", lw=0.6, ls=":")
            ax.axhline(0, color="k", lw=0.6)
            ax.grid(alpha=0.3)
            if k:
                ax.set_xlim(0, zoom)
                ax.set_title(f"first {zoom:g} s", fontsize=9)
            else:
                ax.set_ylabel(f"e{i + 1} ({STATE[i][1]})")
                ax.set_title(f"e{i + 1} from e{i + 1}(0) = {e0:.3g}; dotted: "
                             f"{SETTLE_BAND:.0%} of |e(0)|", fontsize=9)
    axes[0, 0].legend(fontsize=8, loc="upper right")
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    fig.suptitle(fill(FIGURES["fig_transient"], 110), fontsize=10)
    fig.tight_layout()
    return fig


def _disturbance(first: Result):
    """Fig. 4: the disturbance, whole and zoomed on its onset."""
    fig, a, b, _ = _two_panel(FIGURES["fig04_disturbance"], "torque (N*m)", first)
    for j, c in enumerate(("#9467bd", "#8c564b")):
        for ax in (a, b):
            ax.plot(first.t, first.d[:, j], color=c, lw=0.9, label=f"d{j + 1}")
    a.legend(fontsize=8, loc="upper right")
    fig.tight_layout()
    return fig


def _gains(fz: Result):
    """Fig. 5: the scheduled gains K1, K3."""
    fig, a, b, _ = _two_panel(FIGURES["fig05_fuzzy_gains"], "gain (N*m/rad)", fz)
    for nm, c in (("K1", "#d62728"), ("K3", "#ff7f0e")):
        for ax in (a, b):
            ax.plot(fz.t, fz.signals[nm], color=c, lw=1.0, label=nm)
    a.legend(fontsize=8, loc="upper right")
    fig.tight_layout()
    return fig


#: The order in which :func:`write_figures` lists the figures it wrote.
_ORDER = ["fig04_disturbance", "fig05_fuzzy_gains", *[f"fig{6 + i:02d}_x{i + 1}" for i in range(4)],
          *[f"fig{10 + i:02d}_e{i + 1}" for i in range(4)], "fig14_u1", "fig15_u2", "fig_surfaces",
          "fig02_03_membership", "fig_transient"]


def _saves(folder: Path, stem: str) -> tuple[tuple[Path, dict], ...]:
    """Where a figure of :func:`write_figures` is written, and how."""
    return (folder / f"{stem}.png", {"dpi": 110}), (folder / f"{stem}.svg", {})


def surfaces_job(fuzzy_ctrl, curves: FuzzyCurves | None, folder: Path = Path()):
    """The control surfaces' figure (a :data:`.figure_pool.Job`; ``None`` where
    ``fuzzy_ctrl`` has not two systems); it needs no run."""
    if fuzzy_ctrl is None or len(fuzzy_ctrl.systems) != 2:
        return None
    return partial(_surfaces, fuzzy_ctrl, curves), _saves(folder, "fig_surfaces")


def surfaces_key(fuzzy_ctrl, curves: FuzzyCurves | None) -> str | None:
    """What the control surfaces' figure shows, as a digest: the same digest, the same
    figure (``None``: the values are not at hand, so no digest)."""
    if curves is None or fuzzy_ctrl is None or len(fuzzy_ctrl.systems) != 2:
        return None
    import hashlib

    h = hashlib.sha256()
    for fis in fuzzy_ctrl.systems[:2]:
        h.update(repr((fis.name, [v.name for v in fis.inputs[:2]], fis.outputs[0].name)).encode())
    for arrays in curves.surfaces:
        for a in arrays:
            h.update(repr((a.shape, a.dtype.str)).encode())
            h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


def write_figures(results: dict[str, Result], folder: Path, fuzzy_ctrl=None,
                  fuzzy_name: str | None = "fuzzy",
                  transient: dict[str, Result] | None = None,
                  queue: list | None = None, curves: FuzzyCurves | None = None,
                  drawn: dict[str, list[bytes]] | None = None) -> list[Path]:
    """Write every figure as PNG and SVG into ``folder`` (on every core:
    :mod:`.figure_pool`); returns the PNG paths.
    ``fuzzy_name``: the run whose gains Fig. 5 shows (``None``: no Fig. 5);
    ``transient``: the runs from off the reference (none: no transient figure);
    ``queue``: a list to append the figures to instead of drawing them (for one
    :func:`.figure_pool.draw` of several sets); ``curves``: the fuzzy figures' values
    (:func:`.fuzzy_data.fuzzy_curves` of ``fuzzy_ctrl``; computed in the figures' workers
    where ``None``); ``drawn``: figures drawn already (:func:`.figure_pool.render` of
    their job, by stem), written as they are."""
    folder.mkdir(parents=True, exist_ok=True)
    first = next(iter(results.values()))
    figs: dict[str, Callable[[], object]] = {}
    surf = surfaces_job(fuzzy_ctrl, curves)
    if surf is not None:                                                # the slowest first
        figs["fig_surfaces"] = surf[0]
    fz = None if fuzzy_name is None else results.get(fuzzy_name)
    if fuzzy_ctrl is not None:
        figs["fig02_03_membership"] = partial(_membership, fuzzy_ctrl, fz, curves)
    if transient:             # the next slowest: started last, it would end alone
        figs["fig_transient"] = partial(_transient, transient)
    figs["fig04_disturbance"] = partial(_disturbance, first)
    if fz is not None and "K1" in fz.signals:
        figs["fig05_fuzzy_gains"] = partial(_gains, fz)
    for i, (nm, unit) in enumerate(STATE):
        figs[f"fig{6 + i:02d}_x{i + 1}"] = partial(
            _series, results, lambda r, i=i: r.x[:, i], FIGURES[f"fig{6 + i:02d}_x{i + 1}"],
            f"{nm} ({unit})", ref=(first.t, first.x_d[:, i]))
        figs[f"fig{10 + i:02d}_e{i + 1}"] = partial(
            _series, results, lambda r, i=i: r.e[:, i], FIGURES[f"fig{10 + i:02d}_e{i + 1}"],
            f"e{i + 1} ({unit})")
    for j in range(2):
        figs[f"fig{14 + j}_u{j + 1}"] = partial(
            _series, results, lambda r, j=j: r.u[:, j], FIGURES[f"fig{14 + j}_u{j + 1}"],
            f"u{j + 1} (N*m)")
    jobs = []
    for stem, build in figs.items():
        saves = _saves(folder, stem)
        if drawn and stem in drawn and len(drawn[stem]) == len(saves):
            for (path, _), data in zip(saves, drawn[stem], strict=True):
                path.write_bytes(data)
        else:
            jobs.append((build, saves))
    if queue is None:
        draw(jobs)
    else:
        queue.extend(jobs)
    return sorted((folder / f"{stem}.png" for stem in figs), key=lambda p: _ORDER.index(p.stem))
