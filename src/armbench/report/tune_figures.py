"""Figures of a tune: the optimisation history and the Pareto fronts (tracking vs effort)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .figure_pool import save

__all__ = ["history_figure", "pareto_figure"]

_STYLE = {"ok": ("o", 1.0), "not_converged": ("s", 0.6), "diverged": ("x", 0.6),
          "error": ("+", 0.6)}


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def history_figure(df, path: Path, name: str) -> None:
    """Objective per trial (log scale) with the best so far; penalised trials marked by
    status so none is hidden."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7.0, 3.6))
    for st, (mk, alpha) in _STYLE.items():
        sel = df[df["status"] == st]
        if not sel.empty:
            ax.scatter(sel["number"], sel["objective"], marker=mk, alpha=alpha, s=18,
                       label=f"{st} ({len(sel)})")
    ok = df.sort_values("number")
    best = np.minimum.accumulate(np.nan_to_num(ok["objective"].to_numpy(float), nan=np.inf))
    ax.step(ok["number"], best, where="post", color="k", lw=1.2, label="best so far")
    ax.set_yscale("log")
    ax.set_xlabel("trial")
    ax.set_ylabel("objective: IAE(e1)+IAE(e3) (penalised)")
    ax.set_title(f"{name}: optimisation history")
    ax.legend(fontsize=8)
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    save(fig, [(path, {"format": path.suffix.lstrip(".").split(".")[-1] or "png", "dpi": 120})])
    plt.close(fig)


def pareto_figure(frames: dict, path: Path, u_note: str = "") -> None:
    """Every ``ok`` trial of each family in (rms_u, IAE(e1)+IAE(e3)) and its Pareto front."""
    from ..studies.pareto import pareto_front

    plt = _plt()
    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    for i, (name, df) in enumerate(frames.items()):
        col = f"C{i % 10}"
        ok = df[df["status"] == "ok"]
        if ok.empty:
            continue
        ax.scatter(ok["rms_u"], ok["iae_pos"], s=10, alpha=0.35, color=col)
        idx = pareto_front(df)
        fr = df.loc[idx]
        ax.plot(fr["rms_u"], fr["iae_pos"], "-o", ms=4, color=col, label=f"{name} ({len(ok)} ok)")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("control effort rms_u (N·m)" + (f" — {u_note}" if u_note else ""))
    ax.set_ylabel("IAE(e1)+IAE(e3)")
    ax.set_title("Tracking against effort: every ok trial, and each family's Pareto front")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    save(fig, [(path, {"format": path.suffix.lstrip(".") or "png", "dpi": 120})])
    plt.close(fig)
