"""Figures 4-15 of the paper, and the fuzzy control surfaces, with matplotlib (Agg)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..results import Result, Status  # noqa: E402

__all__ = ["FIGURES", "write_figures"]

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
    parts = [np.ravel(v[np.isfinite(v)]) for v in arrays if np.size(v)]
    vals = np.concatenate(parts) if parts else np.zeros(0)
    if vals.size:
        lo, hi = np.percentile(vals, [0.5, 99.5])
        span = hi - lo or 1.0
        ax.set_ylim(lo - pad * span, hi + pad * span)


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


def _surfaces(fuzzy_ctrl):
    from mpl_toolkits.mplot3d import Axes3D  # noqa: F401

    fig = plt.figure(figsize=(10, 4.4))
    for k, fis in enumerate(fuzzy_ctrl.systems[:2]):
        ax = fig.add_subplot(1, 2, k + 1, projection="3d")
        (lo0, hi0), (lo1, hi1) = fis.inputs[0].range, fis.inputs[1].range
        g0, g1 = np.meshgrid(np.linspace(lo0, hi0, 61), np.linspace(lo1, hi1, 61))
        z = fis.evaluate(np.column_stack([g0.ravel(), g1.ravel()]))[:, 0].reshape(g0.shape)
        ax.plot_surface(g0, g1, z, cmap="viridis", linewidth=0, antialiased=True)
        ax.set_xlabel(f"{fis.inputs[0].name} (rad)")
        ax.set_ylabel(f"{fis.inputs[1].name} (rad/s)")
        ax.set_zlabel(f"{fis.outputs[0].name} (N*m/rad)")
        ax.set_title(f"{fis.outputs[0].name}: {fis.name}", fontsize=10)
    fig.tight_layout()
    return fig


def write_figures(results: dict[str, Result], folder: Path, fuzzy_ctrl=None,
                  fuzzy_name: str | None = "fuzzy") -> list[Path]:
    """Write every figure as PNG and SVG into ``folder``; returns the PNG paths.
    ``fuzzy_name``: the run whose gains Fig. 5 shows (``None``: no Fig. 5)."""
    folder.mkdir(parents=True, exist_ok=True)
    first = next(iter(results.values()))
    figs = {}
    fig, a, b, _ = _two_panel(FIGURES["fig04_disturbance"], "torque (N*m)", first)
    for j, c in enumerate(("#9467bd", "#8c564b")):
        for ax in (a, b):
            ax.plot(first.t, first.d[:, j], color=c, lw=0.9, label=f"d{j + 1}")
    a.legend(fontsize=8, loc="upper right")
    fig.tight_layout()
    figs["fig04_disturbance"] = fig
    fz = None if fuzzy_name is None else results.get(fuzzy_name)
    if fz is not None and "K1" in fz.signals:
        fig, a, b, _ = _two_panel(FIGURES["fig05_fuzzy_gains"], "gain (N*m/rad)", fz)
        for nm, c in (("K1", "#d62728"), ("K3", "#ff7f0e")):
            for ax in (a, b):
                ax.plot(fz.t, fz.signals[nm], color=c, lw=1.0, label=nm)
        a.legend(fontsize=8, loc="upper right")
        fig.tight_layout()
        figs["fig05_fuzzy_gains"] = fig
    for i, (nm, unit) in enumerate(STATE):
        figs[f"fig{6 + i:02d}_x{i + 1}"] = _series(
            results, lambda r, i=i: r.x[:, i], FIGURES[f"fig{6 + i:02d}_x{i + 1}"],
            f"{nm} ({unit})", ref=(first.t, first.x_d[:, i]))
        figs[f"fig{10 + i:02d}_e{i + 1}"] = _series(
            results, lambda r, i=i: r.e[:, i], FIGURES[f"fig{10 + i:02d}_e{i + 1}"],
            f"e{i + 1} ({unit})")
    for j in range(2):
        figs[f"fig{14 + j}_u{j + 1}"] = _series(
            results, lambda r, j=j: r.u[:, j], FIGURES[f"fig{14 + j}_u{j + 1}"], f"u{j + 1} (N*m)")
    if fuzzy_ctrl is not None and len(fuzzy_ctrl.systems) == 2:
        figs["fig_surfaces"] = _surfaces(fuzzy_ctrl)
    paths = []
    for stem, fig in figs.items():
        png = folder / f"{stem}.png"
        fig.savefig(png, dpi=110)
        fig.savefig(folder / f"{stem}.svg")
        plt.close(fig)
        paths.append(png)
    return paths
