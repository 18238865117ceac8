"""Built-in references and disturbances (each returns a :class:`Signal`).

Per-joint arguments are sequences, one value per joint (``(joint1, joint2)`` for the
two-link arm); a scalar applies to every joint, however many the plant has.
Angles in rad, angular frequencies in rad/s, torques in N*m, times in s.
"""

from __future__ import annotations

import math

import numpy as np

from ..limits import check_memory
from . import program as _p
from .base import Signal, term

__all__ = [
    "band_limited_noise",
    "constant",
    "impulse",
    "paper_disturbance",
    "paper_reference",
    "quintic",
    "sinusoid",
    "step",
    "zero",
]


def _per_joint(v, name: str) -> float | tuple[float, ...]:
    """A scalar, or one value per joint (a non-empty sequence)."""
    arr = np.asarray(v, dtype=float)
    if arr.ndim > 1 or arr.size == 0:
        raise ValueError(f"{name}: must be a number or a list with one number per joint, got {v!r}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: must be finite, got {v!r}")
    return float(arr) if arr.ndim == 0 else tuple(float(a) for a in arr)


def _terms(kind: int, *args) -> Signal:
    """One term on every joint where every argument is a scalar, else one per joint."""
    vals = [_per_joint(a, n) for n, a in args]
    lens = {len(v) for v in vals if isinstance(v, tuple)}
    if not lens:
        return Signal((term(kind, _p.EVERY, *vals),))
    if len(lens) > 1:
        names = ", ".join(n for (n, _), v in zip(args, vals, strict=True) if isinstance(v, tuple))
        raise ValueError(f"{args[0][0]}: the per-joint lists ({names}) must have one length, "
                         f"got {sorted(lens)}")
    nj = lens.pop()
    cols = [v if isinstance(v, tuple) else (v,) * nj for v in vals]
    return Signal(tuple(term(kind, j, *(c[j] for c in cols)) for j in range(nj)))


def zero() -> Signal:
    """The zero signal."""
    return Signal(())


def constant(value=0.0) -> Signal:
    """A constant per joint."""
    return _terms(_p.CONST, ("value", value))


def step(t_step: float, before=0.0, after=1.0) -> Signal:
    """``before`` until ``t_step``, ``after`` from then on."""
    if not (isinstance(t_step, (int, float)) and math.isfinite(t_step)):
        raise ValueError(f"t_step: must be a finite time in s, got {t_step!r}")
    return constant(before).window(-math.inf, t_step) + constant(after).window(t_step)


def sinusoid(amplitude=1.0, omega=1.0, phase=0.0, offset=0.0) -> Signal:
    """``amplitude * sin(omega t + phase) + offset`` per joint."""
    return _terms(_p.SINE, ("amplitude", amplitude), ("omega", omega), ("phase", phase),
                  ("offset", offset))


def quintic(start=0.0, end=1.0, t_start: float = 0.0, duration: float = 1.0) -> Signal:
    """Smooth point-to-point motion with zero velocity and acceleration at both ends."""
    if not duration > 0:
        raise ValueError(f"duration: must be > 0 s, got {duration}")
    return _terms(_p.QUINTIC, ("start", start), ("end", end), ("t_start", t_start),
                  ("duration", duration))


def impulse(area=1.0, t: float = 0.0, width: float = 1e-3) -> Signal:
    """A rectangular pulse of ``area`` (N*m*s) and ``width`` (s) starting at ``t``.

    A fixed-step integrator cannot apply a Dirac impulse; choose ``width`` as a
    multiple of the integration step.
    """
    if not width > 0:
        raise ValueError(f"width: must be > 0 s, got {width}")
    return _terms(_p.PULSE, ("area", area), ("width", width), ("t", t))


#: Bytes one signal term takes while a signal is built (its tuple and its program row).
_ROW_BYTES = 512


def band_limited_noise(std=1.0, omega_max: float = 50.0, seed: int = 0,
                       n_components: int = 64, joints: int | None = None) -> Signal:
    """Seeded band-limited noise: a random-phase multisine.

    ``n_components`` sinusoids at ``omega_max * k / n`` (k = 1..n) with phases drawn
    from ``numpy.random.default_rng(seed)``; the standard deviation is ``std``.  Each
    joint gets its own phases: ``joints`` is their number (default: the length of
    ``std``, or 2 for a scalar; scenarios set it to the plant's joints).
    """
    v = _per_joint(std, "std")
    if joints is None:
        joints = len(v) if isinstance(v, tuple) else 2
    if isinstance(joints, bool) or not (isinstance(joints, int) and joints >= 1):
        raise ValueError(f"joints: must be an integer >= 1, got {joints!r}")
    if isinstance(v, tuple) and len(v) != joints:
        raise ValueError(f"std: must have one value per joint ({joints}), got {len(v)}")
    sd = v if isinstance(v, tuple) else (v,) * joints
    if not omega_max > 0:
        raise ValueError(f"omega_max: must be > 0 rad/s, got {omega_max}")
    if isinstance(n_components, bool) or not (isinstance(n_components, int) and n_components >= 1):
        raise ValueError(f"n_components: must be an integer >= 1, got {n_components!r}")
    if isinstance(seed, bool) or not (isinstance(seed, int) and seed >= 0):
        raise ValueError(f"seed: must be an integer >= 0, got {seed!r}")
    check_memory("n_components", 2 * n_components * _ROW_BYTES,
                 f"{n_components} sinusoids per channel")
    rng = np.random.default_rng(seed)
    phases = rng.uniform(0.0, 2 * math.pi, size=(joints, n_components))
    omegas = omega_max * np.arange(1, n_components + 1) / n_components
    rows = []
    for j in range(joints):
        amp = sd[j] * math.sqrt(2.0 / n_components)
        rows += [term(_p.SINE, j, amp, omegas[k], phases[j, k]) for k in range(n_components)]
    return Signal(tuple(rows))


def paper_reference() -> Signal:
    """``q1d = sin t``, ``q2d = cos t`` (the paper gives none; SPEC section 3)."""
    return sinusoid(amplitude=1.0, omega=1.0, phase=(0.0, math.pi / 2))


def paper_disturbance(amplitude=100.0, omega=(10.0, 12.0), t_on: float = 5.0,
                      t_off: float = 10.0) -> Signal:
    """Eq. (19): ``100 sin(10 t)`` and ``100 cos(12 t)`` on ``[5, 10)`` s."""
    if not t_off > t_on:
        raise ValueError(f"t_off: must exceed t_on = {t_on:g} s, got {t_off:g}")
    return sinusoid(amplitude, omega, phase=(0.0, math.pi / 2)).window(t_on, t_off)
