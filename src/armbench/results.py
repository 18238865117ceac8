"""Typed simulation results."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum

import numpy as np

__all__ = ["Convergence", "Result", "Status"]

METRIC_NAMES = ("IAE", "ITAE", "ISE", "ITSE", "peak_error", "effort", "peak_u", "tv_u")


class Status(Enum):
    """Outcome of a run; each member carries its meaning."""

    OK = "ok"
    DIVERGED = "diverged"
    NOT_CONVERGED = "not_converged"

    @property
    def message(self) -> str:
        return {
            "ok": "bounded, and the indexes changed by less than the tolerance when the step was halved",
            "diverged": "a state became non-finite or left the divergence bound",
            "not_converged": "bounded, but the indexes changed by more than the tolerance "
                             "when the step was halved",
        }[self.value]


@dataclass(frozen=True)
class Convergence:
    """The step-halving check: the steps tried and the largest relative change seen."""

    steps: tuple[float, ...]
    changes: tuple[float, ...]
    rtol: float
    converged: bool

    def to_dict(self) -> dict:
        return {"steps": list(self.steps), "relative_changes": list(self.changes),
                "rtol": self.rtol, "converged": self.converged}


@dataclass(eq=False)
class Result:
    """One closed-loop run of one arm.

    Arrays have time on axis 0: ``t (n,)``, ``x, x_d, e (n, 2 n_q)`` with ``e = x - x_d``
    (states named by ``state_names``, interleaved ``[q1, q1dot, q2, ...]``),
    ``u, d (n, n_u)`` (named by ``input_names``); ``signals`` maps each controller
    signal name (e.g. ``K1``) to ``(n,)``.  ``metrics`` holds the indexes integrated over
    every integration step (``IAE``, ``ITAE``, ``ISE``, ``ITSE``, ``peak_error`` per state; ``effort``,
    ``peak_u``, ``tv_u`` per joint), or ``None`` where the run diverged.  ``warnings``
    are what the controller found wrong with its own run, in words, and ``flags`` their
    short names (e.g. ``rules_never_fired``: a fuzzy scheduler none of whose rules fired).
    """

    controller: str
    t: np.ndarray
    x: np.ndarray
    x_d: np.ndarray
    u: np.ndarray
    d: np.ndarray
    signals: dict[str, np.ndarray]
    status: Status
    step: float
    diverged_at: float | None
    convergence: Convergence
    metrics: dict[str, list[float]] | None
    timing: dict[str, float] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()
    flags: tuple[str, ...] = ()
    state_names: tuple[str, ...] = ("q1", "q1dot", "q2", "q2dot")
    input_names: tuple[str, ...] = ("u1", "u2")
    #: The runs to shorter final times asked for with it (``simulate``'s ``prefixes``),
    #: by final time.
    prefixes: dict[float, Result] = field(default_factory=dict)

    @property
    def e(self) -> np.ndarray:
        """Tracking error ``x - x_d``, shape ``(n, 2 n_q)``."""
        return self.x - self.x_d

    @property
    def converged(self) -> bool:
        return self.status is Status.OK

    def summary(self) -> dict:
        """JSON-ready record: status, step, convergence, metrics (``None`` if diverged)."""
        out = {
            "status": self.status.value,
            "message": self.status.message,
            "converged": self.converged,
            "step": self.step,
            "convergence": self.convergence.to_dict(),
            "diverged_at": self.diverged_at,
            "timing": dict(self.timing),
            "record_dt": float(self.t[1] - self.t[0]) if self.t.size > 1 else None,
            "flags": sorted(set(self.flags)),
            "warnings": list(self.warnings),
        }
        names = METRIC_NAMES
        for n in names:
            out[n] = None if self.metrics is None else list(self.metrics[n])
        if self.metrics is not None:
            tf = float(self.t[-1] - self.t[0])
            out["RMS"] = [float(np.sqrt(v / tf)) for v in self.metrics["ISE"]]
            out["tv_u_per_s"] = [v / tf for v in self.metrics["tv_u"]]
        else:
            out["RMS"] = None
            out["tv_u_per_s"] = None
        return out
