"""Composable signals, one channel per joint.

A :class:`Signal` is immutable; ``a + b`` sums two signals, ``s.window(t0, t1)`` keeps
it on ``[t0, t1)`` only and ``s.scale(k1, k2, ...)`` scales each joint's channel.  A term
given one value for every joint stays on every channel, however many the plant has.  Every signal
compiles to a program (:mod:`armbench.signals.program`) that numpy code and the
compiled simulation loop evaluate alike.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import program as _p

__all__ = ["Signal"]


@dataclass(frozen=True)
class Signal:
    """A signal as a program of terms (see :mod:`armbench.signals.program`)."""

    terms: tuple[tuple[float, ...], ...] = ()

    @property
    def program(self) -> np.ndarray:
        """The term array ``(n_terms, WIDTH)``; an empty signal is one zero term."""
        if not self.terms:
            return np.zeros((1, _p.WIDTH))
        return np.array(self.terms, dtype=np.float64)

    def __add__(self, other: Signal) -> Signal:
        if not isinstance(other, Signal):
            return NotImplemented
        return Signal(self.terms + other.terms)

    def window(self, t_on: float, t_off: float = math.inf) -> Signal:
        """The signal on ``t_on <= t < t_off`` and zero elsewhere (intersects earlier windows)."""
        if not t_off > t_on:
            raise ValueError(f"window: t_off must exceed t_on, got [{t_on}, {t_off})")
        out = []
        for row in self.terms:
            r = list(row)
            r[_p.T_ON] = max(r[_p.T_ON], t_on)
            r[_p.T_OFF] = min(r[_p.T_OFF], t_off)
            out.append(tuple(r))
        return Signal(tuple(out))

    def scale(self, *k: float) -> Signal:
        """Each joint's channel multiplied by its factor (one factor per joint)."""
        if not k:
            raise ValueError("scale: give one factor per joint")
        out = []
        for row in self.terms:
            ch = int(row[_p.CHANNEL])
            if ch >= len(k):
                raise ValueError(f"scale: {len(k)} factors for a signal on joint {ch + 1}")
            for j in ([ch] if ch >= 0 else range(len(k))):
                r = list(row)
                r[_p.CHANNEL] = float(j)
                r[_p.GAIN] *= k[j]
                out.append(tuple(r))
        return Signal(tuple(out))

    @property
    def n_channels(self) -> int:
        """The joints this signal needs (0 where every term is on every joint)."""
        return _p.channels(self.program)

    def __call__(self, t, n_joints: int = 2) -> np.ndarray:
        """Values at times ``t``, shape ``(..., n_joints)``."""
        return _p.evaluate(self.program, t, n_joints)[0]

    def derivative(self, t, n_joints: int = 2) -> np.ndarray:
        """Time derivatives at times ``t``, shape ``(..., n_joints)``."""
        return _p.evaluate(self.program, t, n_joints)[1]

    def second_derivative(self, t, n_joints: int = 2) -> np.ndarray:
        """Second time derivatives at times ``t``, shape ``(..., n_joints)``."""
        return _p.evaluate(self.program, t, n_joints)[2]

    def state(self, t, n_joints: int = 2) -> np.ndarray:
        """As a desired state ``[q1d, q1d', q2d, q2d', ...]``, shape ``(..., 2 n_joints)``."""
        v, d, _ = _p.evaluate(self.program, t, n_joints)
        out = np.empty(v.shape[:-1] + (2 * n_joints,))
        out[..., 0::2] = v
        out[..., 1::2] = d
        return out


def term(kind: int, channel: int, a=0.0, b=0.0, c=0.0, d=0.0) -> tuple[float, ...]:
    """One program row, always on, unit gain."""
    return (float(kind), float(channel), float(a), float(b), float(c), float(d),
            -math.inf, math.inf, 1.0)
