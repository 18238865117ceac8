"""The Pareto front of a tune's trials in (tracking, effort)."""

from __future__ import annotations

import numpy as np

__all__ = ["pareto_front"]


def pareto_front(df) -> np.ndarray:
    """Row indices of the ``ok`` trials not dominated in (iae_pos, rms_u), by rms_u."""
    ok = df[(df["status"] == "ok")]
    pts = ok[["iae_pos", "rms_u"]].to_numpy()
    keep = []
    for i, (a, b) in enumerate(pts):
        dom = np.any((pts[:, 0] <= a) & (pts[:, 1] <= b) & ((pts[:, 0] < a) | (pts[:, 1] < b)))
        if not dom:
            keep.append(i)
    idx = ok.index.to_numpy()[keep]
    return idx[np.argsort(df.loc[idx, "rms_u"].to_numpy())]
