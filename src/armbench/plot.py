"""``plot(result)``: a run (or a batch of runs) as a matplotlib figure.

One row per joint; columns: the position against its reference, the tracking error
``e = x - x_d`` and the torque.  A :class:`~armbench.simulate.BatchResult` draws every
arm (its reference once).  matplotlib is imported only when a figure is drawn.
"""

from __future__ import annotations

import numpy as np

__all__ = ["plot"]


def _arms(result) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, list]:
    """``t``, ``x (B, n, nx)``, ``x_d (n, nx)``, ``u (B, n, nu)`` and the statuses."""
    from .results import Result

    if isinstance(result, Result):
        return result.t, result.x[None], result.x_d, result.u[None], [result.status]
    if getattr(result, "x", None) is None:
        raise ValueError("plot: the batch recorded no trajectories (simulate_batch with "
                         "record_dt=None); rerun it with a record_dt")
    xd = result.x_d if result.x_d.ndim == 2 else result.x_d[0]
    return result.t, result.x, xd, result.u, list(result.status)


def plot(result, *, title: str | None = None):
    """A figure of ``result`` (a :class:`~armbench.results.Result` or a
    :class:`~armbench.simulate.BatchResult` with trajectories): per joint, the position
    and its reference, the error and the torque against time.  Returns the
    :class:`matplotlib.figure.Figure` (``fig.savefig(path)`` to write it)."""
    import matplotlib.pyplot as plt

    t, x, xd, u, statuses = _arms(result)
    nq = x.shape[2] // 2
    names = list(result.state_names)
    inputs = list(result.input_names)
    fig, axes = plt.subplots(nq, 3, figsize=(11, 2.4 * nq + 0.6), sharex=True, squeeze=False)
    many = x.shape[0] > 1
    lw, alpha = (0.7, 0.5) if many else (1.2, 1.0)
    for j in range(nq):
        a, b, c = axes[j]
        for k in range(x.shape[0]):
            a.plot(t, x[k, :, 2 * j], lw=lw, alpha=alpha, color="C0")
            b.plot(t, x[k, :, 2 * j] - xd[:, 2 * j], lw=lw, alpha=alpha, color="C3")
            c.plot(t, u[k, :, j], lw=lw, alpha=alpha, color="C2")
        a.plot(t, xd[:, 2 * j], "k--", lw=1.0, label="reference")
        a.set_ylabel(f"{names[2 * j]} (rad)")
        b.set_ylabel(f"e of {names[2 * j]} (rad)")
        c.set_ylabel(f"{inputs[j]} (N·m)")
        a.legend(fontsize=8, loc="upper right")
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    counts = {}
    for s in statuses:
        counts[s.value] = counts.get(s.value, 0) + 1
    status = ", ".join(f"{n} {k}" for k, n in counts.items()) if many else statuses[0].value
    fig.suptitle(title or f"{result.controller}: {status}")
    fig.tight_layout()
    return fig
