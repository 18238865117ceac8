"""Integration settings: fixed-step RK4 and the step-refining default.

Both run the classic four-stage Runge-Kutta method (Simulink's ode4) at a fixed step
and check convergence by halving the step:

* :class:`RK4` runs at ``step`` and once more at ``step / 2``; the run is
  ``not_converged`` if IAE or ITAE of any state changed by more than ``rtol``.
  ``RK4(step=0.01)`` is exactly the paper's setting (preset ``simulink``).
* :class:`AutoRK4` (preset ``default``) halves the step from ``initial_step`` until
  two successive runs agree within ``rtol`` and reports the finer one.

A relative change is ``|a - b| / max(|b|, atol / rtol)`` over the eight IAE and ITAE
values (so an index below ``atol / rtol`` is judged against the absolute ``atol``).
A run has diverged when a state is non-finite or its magnitude exceeds ``bound``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["PRESETS", "RK4", "AutoRK4", "preset"]


def _check_positive(name: str, v: float) -> None:
    if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
        raise ValueError(f"integrator.{name}: must be a number > 0, got {v!r}")


@dataclass(frozen=True)
class RK4:
    """Fixed-step RK4 at ``step`` (s), with a halving check unless ``check`` is false."""

    step: float = 1e-3
    check: bool = True
    rtol: float = 1e-3
    atol: float = 1e-6
    bound: float = 1e4

    def __post_init__(self) -> None:
        for n in ("step", "rtol", "atol", "bound"):
            _check_positive(n, getattr(self, n))

    def steps(self):
        return (self.step, self.step / 2) if self.check else (self.step,)


@dataclass(frozen=True)
class AutoRK4:
    """RK4 with the step halved from ``initial_step`` down to ``min_step`` until converged."""

    initial_step: float = 1e-3
    min_step: float = 1e-5
    rtol: float = 1e-3
    atol: float = 1e-6
    bound: float = 1e4

    def __post_init__(self) -> None:
        for n in ("initial_step", "min_step", "rtol", "atol", "bound"):
            _check_positive(n, getattr(self, n))
        if self.min_step > self.initial_step:
            raise ValueError(f"integrator.min_step: must be <= initial_step "
                             f"({self.initial_step}), got {self.min_step}")

    def steps(self):
        h = self.initial_step
        out = [h]
        while h / 2 >= self.min_step * (1 - 1e-9):
            h /= 2
            out.append(h)
        return tuple(out)


PRESETS = {"default": AutoRK4(), "simulink": RK4(step=0.01)}


def preset(name: str) -> RK4 | AutoRK4:
    """The integrator named ``name`` (``default`` or ``simulink``)."""
    try:
        return PRESETS[name]
    except KeyError:
        raise ValueError(f"integrator.preset: must be one of {sorted(PRESETS)}, got {name!r}") from None
