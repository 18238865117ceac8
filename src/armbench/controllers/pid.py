"""PID per joint, Simulink's parallel form with a derivative filter (eq. 18, SPEC section 4).

On the position error ``e = q_d - q`` of each joint::

    u = Kp e + Ki I + Kd N (e - f),   I' = e,   f' = N (e - f)

Continuous by default (evaluated at every integrator stage); with ``sample_time > 0``
it is sampled with a zero-order hold and forward-Euler states (Simulink's discrete
PID default).  Optional output limits use clamping anti-windup: the integrator stops
while the output is saturated and the error would push it further.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from .base import CompiledController, CompiledLaw

__all__ = ["PID", "PIDGains", "pid_law", "pid_u"]


@dataclass(frozen=True)
class PIDGains:
    """Gains of one joint: ``kp`` (N*m/rad), ``ki`` (N*m/(rad*s)), ``kd`` (N*m*s/rad), ``n`` (1/s)."""

    kp: float
    ki: float = 0.0
    kd: float = 0.0
    n: float = 100.0

    def __post_init__(self) -> None:
        for name in ("kp", "ki", "kd"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v)):
                raise ValueError(f"pid.{name}: must be a finite number, got {v!r}")
        if not (isinstance(self.n, (int, float)) and self.n > 0 and math.isfinite(self.n)):
            raise ValueError(f"pid.n: derivative filter coefficient must be > 0, got {self.n!r}")


#: The paper's gains (section 4).
PAPER_GAINS = (PIDGains(86.40, 518.48, 2.54, 119.91002), PIDGains(13.0, 0.0, 9.0, 9.0))


@njit(cache=True, error_model="numpy", inline="always")
def _joint(e, kp, ki, kd, n, umax, integ, filt):
    """One joint: ``(u, dI/dt, df/dt)`` for error ``e`` and states ``integ``, ``filt``."""
    dterm = n * (e - filt)
    v = kp * e + ki * integ + kd * dterm
    di = e
    if v > umax:
        v = umax
        if e > 0.0:
            di = 0.0
    elif v < -umax:
        v = -umax
        if e < 0.0:
            di = 0.0
    return v, di, dterm


@njit(cache=True, error_model="numpy", inline="always")
def pid_u(p, x0, x2, r0, r2, z0, z1, z2, z3):
    """The law on scalars: ``(u1, u2, dz0, dz1, dz2, dz3)`` for positions ``x0, x2``,
    references ``r0, r2`` and states ``z = [I1, f1, I2, f2]``."""
    u0, d0, d1 = _joint(r0 - x0, p[0], p[1], p[2], p[3], p[8], z0, z1)
    u1, d2, d3 = _joint(r2 - x2, p[4], p[5], p[6], p[7], p[9], z2, z3)
    return u0, u1, d0, d1, d2, d3


@njit(cache=True, error_model="numpy", _nrt=False)  # no allocation: no reference counting
def pid_law(t, x, xd, d, z, p, ref, dist, u, zout, sig):
    """``z = [I1, f1, I2, f2]``; ``p = [kp, ki, kd, n] * 2 + [umax1, umax2]`` (by :func:`pid_u`)."""
    u0, u1, d0, d1, d2, d3 = pid_u(p, x[0], x[2], xd[0], xd[2], z[0], z[1], z[2], z[3])
    u[0] = u0
    u[1] = u1
    zout[0] = d0
    zout[1] = d1
    zout[2] = d2
    zout[3] = d3


class PID(CompiledController):
    """Two independent joint PIDs; defaults are the paper's gains, continuous, no limits.

    Parameters
    ----------
    joint1, joint2:
        Gains of each joint.
    sample_time:
        ``0`` for the continuous block (default), else the sample time in s.
    u_max:
        Output limits per joint (N*m); ``inf`` for none.
    """

    n_states = 4
    signal_names = ()

    def __init__(self, joint1: PIDGains = PAPER_GAINS[0], joint2: PIDGains = PAPER_GAINS[1],
                 sample_time: float = 0.0, u_max=(math.inf, math.inf), name: str = "pid") -> None:
        if not (sample_time >= 0 and math.isfinite(sample_time)):
            raise ValueError(f"pid.sample_time: must be >= 0 s, got {sample_time}")
        um = np.broadcast_to(np.asarray(u_max, dtype=float), (2,))
        if np.any(~(um > 0)):
            raise ValueError(f"pid.u_max: limits must be > 0 N*m, got {u_max}")
        self.gains = (joint1, joint2)
        self.sample_time = float(sample_time)
        self.discrete = False
        self.u_max = (float(um[0]), float(um[1]))
        self.name = name
        params = []
        for g in self.gains:
            params += [g.kp, g.ki, g.kd, g.n]
        self._law = CompiledLaw(1, np.array(params + list(self.u_max)), n_states=4,
                                n_signals=0, discrete=False, z0=np.zeros(4))

    def compiled(self) -> CompiledLaw:
        return self._law
