"""How many trials a tuning study runs: a fixed number, or the adequacy rule.

The rule scales the budget with the search's dimension and stops on convergence: at
least ``max(floor, per_dim * dim)`` trials, at most twice that (within ``cap``), and it
stops once at least
``min_ok`` trials ran ``ok`` and no trial in the last ``window`` (a fraction) of the trials
improved the best ``ok`` objective by more than ``tol`` of it.  A fixed budget below the
rule's minimum is reported as such: claims resting on it are undecided.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from ..config import ScenarioError

__all__ = ["Budget", "parse_trials"]


@dataclass(frozen=True)
class Budget:
    """``fixed`` trials per study, or (``fixed = None``) the adequacy rule's numbers."""

    fixed: int | None = None
    floor: int = 20
    per_dim: int = 8
    cap: int = 200
    window: float = 0.4
    tol: float = 0.01
    min_ok: int = 5

    @property
    def adaptive(self) -> bool:
        return self.fixed is None

    def minimum(self, dim: int) -> int:
        """The rule's least number of trials for a search of ``dim`` parameters."""
        return min(self.cap, max(self.floor, self.per_dim * dim))

    def most(self, dim: int) -> int:
        """The trials a study of ``dim`` parameters runs at most: the fixed number, or
        twice the rule's minimum (within ``cap``)."""
        return self.fixed if self.fixed is not None else min(self.cap, 2 * self.minimum(dim))

    def below_rule(self, trials: int, dim: int) -> bool:
        """Whether ``trials`` is fewer than the rule asks of a ``dim``-parameter search."""
        return trials < self.minimum(dim)

    def converged(self, values: Sequence[float], dim: int,
                  ok: Sequence[bool] | None = None) -> bool:
        """Whether the objectives ``values`` (in trial order) satisfy the rule: at least the
        minimum, and no improvement above ``tol`` of the best in the last ``window``.  With
        ``ok`` (whether each trial's run was ``ok``) only the ``ok`` trials count: a study
        with fewer than ``min_ok`` of them has not converged."""
        n = len(values)
        if self.fixed is not None or n < self.minimum(dim):
            return False
        before = n - math.ceil(self.window * n)
        if before <= 0:
            return False
        if ok is not None:
            if sum(ok) < self.min_ok:
                return False
            values = [v if k else math.inf for v, k in zip(values, ok, strict=True)]
        best = min(values)
        if not math.isfinite(best):
            return False
        return min(values[:before]) - best <= self.tol * abs(best)

    def rule(self) -> dict:
        """The rule and its numbers, for ``compare.json``."""
        text = (f"at least max({self.floor}, {self.per_dim} x dimension) trials, at most twice "
                f"that (and {self.cap}); stop once at least {self.min_ok} trials are ok and the last "
                f"{self.window:.0%} of the trials improved the best ok objective by no more than "
                f"{self.tol:.0%} of it")
        out = {"floor": self.floor, "per_dim": self.per_dim, "cap": self.cap,
               "window": self.window, "tol": self.tol, "min_ok": self.min_ok, "text": text}
        if self.fixed is not None:
            return {"rule": "fixed", "trials": self.fixed, "adequacy": out}
        return {"rule": "adaptive", **out}


def parse_trials(text: str | int, key: str = "--trials") -> Budget:
    """``"auto"`` (the adequacy rule) or a fixed number of trials ``>= 1``."""
    if isinstance(text, int) and not isinstance(text, bool):
        n = text
    elif isinstance(text, str) and text.strip().lower() == "auto":
        return Budget()
    else:
        try:
            n = int(str(text).strip())
        except ValueError:
            raise ScenarioError(f"{key}: must be 'auto' or a number of trials, got {text!r}") from None
    if not 1 <= n <= 100_000:
        raise ScenarioError(f"{key}: must be 'auto' or from 1 to 100000, got {n}")
    return Budget(fixed=n)
