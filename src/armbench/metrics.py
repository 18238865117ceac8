"""Performance indexes as pure functions of sampled signals (SPEC section 5).

Every integral uses the trapezoidal rule over the samples given.  ``t`` has shape
``(n,)``; ``e`` and ``u`` have time on ``axis`` (0 by default) and any other axes
(joints, states, batch) are kept.  Eq. (7) of the paper prints ITAE equal to IAE; the
standard ``ITAE = int t |e| dt`` is used.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "effort",
    "iae",
    "ise",
    "itae",
    "itse",
    "overshoot",
    "peak",
    "rms",
    "settling_time",
    "total_variation_rate",
]


def _trapz(t, f, axis):
    t = np.asarray(t, dtype=float)
    f = np.moveaxis(np.asarray(f, dtype=float), axis, -1)
    if f.shape[-1] != t.shape[0]:
        raise ValueError(f"signal has {f.shape[-1]} samples on axis {axis}, t has {t.shape[0]}")
    return np.trapezoid(f, t, axis=-1)


def _tshape(t, e, axis):
    e = np.asarray(e, dtype=float)
    shape = [1] * e.ndim
    shape[axis] = -1
    return np.asarray(t, dtype=float).reshape(shape)


def iae(t, e, axis: int = 0):
    """Integral of the absolute error, ``int |e| dt``."""
    return _trapz(t, np.abs(e), axis)


def itae(t, e, axis: int = 0):
    """Integral of time times absolute error, ``int t |e| dt``."""
    return _trapz(t, _tshape(t, e, axis) * np.abs(e), axis)


def ise(t, e, axis: int = 0):
    """Integral of the squared error, ``int e^2 dt``."""
    return _trapz(t, np.square(e), axis)


def itse(t, e, axis: int = 0):
    """Integral of time times squared error, ``int t e^2 dt``."""
    return _trapz(t, _tshape(t, e, axis) * np.square(e), axis)


def rms(t, e, axis: int = 0):
    """Root mean square over the time span, ``sqrt(ISE / (t_end - t_start))``."""
    t = np.asarray(t, dtype=float)
    return np.sqrt(ise(t, e, axis) / (t[-1] - t[0]))


def peak(e, axis: int = 0):
    """Largest absolute value over time."""
    return np.max(np.abs(e), axis=axis)


def effort(t, u, axis: int = 0):
    """Control effort ``int u^2 dt`` (N^2 m^2 s)."""
    return ise(t, u, axis)


def total_variation_rate(t, u, axis: int = 0):
    """Total variation of ``u`` per second, ``sum |u[k+1] - u[k]| / (t_end - t_start)``.

    A chattering signal has a large value; a smooth one stays near its mean slope.
    """
    t = np.asarray(t, dtype=float)
    return np.sum(np.abs(np.diff(u, axis=axis)), axis=axis) / (t[-1] - t[0])


def overshoot(y, target, axis: int = 0):
    """Largest excursion of ``y - target`` beyond zero in the direction of the move.

    For a move from ``y[0]`` towards ``target`` (a final value), the overshoot is
    ``max(0, max((y - target) * sign(target - y[0])))``, in the units of ``y``.
    """
    y = np.moveaxis(np.asarray(y, dtype=float), axis, 0)
    target = np.asarray(target, dtype=float)
    direction = np.sign(target - y[0])
    return np.maximum(0.0, np.max((y - target) * direction, axis=0))


def settling_time(t, e, band: float, axis: int = 0):
    """First time after which ``|e|`` stays within ``band`` until the end.

    ``t[0]`` if it never leaves the band, ``inf`` if it is outside at the last sample.
    """
    t = np.asarray(t, dtype=float)
    a = np.moveaxis(np.abs(np.asarray(e, dtype=float)), axis, 0)
    outside = a > band
    # index of the last sample outside the band, per trailing element
    any_out = outside.any(axis=0)
    last_out = a.shape[0] - 1 - np.argmax(outside[::-1], axis=0)
    idx = np.where(any_out, last_out + 1, 0)
    ts = np.where(idx >= a.shape[0], np.inf, t[np.minimum(idx, a.shape[0] - 1)])
    return ts
