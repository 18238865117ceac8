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

__all__ = ["PID", "PIDGains", "gains_per_joint", "layout", "pid_lane", "pid_law", "pid_u"]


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
def pid_law(t, x, xd, ad, d, z, p, ref, dist, u, zout, sig):
    """One PID per joint: ``z = [I1, f1, I2, f2, ...]``; ``p = [kp, ki, kd, n]`` per joint,
    then ``umax`` per joint (:data:`LAYOUT`; as :func:`pid_u` for two joints)."""
    nq = u.shape[0]
    for j in range(nq):
        v, di, df = _joint(xd[2 * j] - x[2 * j], p[4 * j], p[4 * j + 1], p[4 * j + 2],
                           p[4 * j + 3], p[4 * nq + j], z[2 * j], z[2 * j + 1])
        u[j] = v
        zout[2 * j] = di
        zout[2 * j + 1] = df


@njit(cache=True, error_model="numpy", inline="always")
def pid_lane(p, t, x0, x1, x2, x3, r0, r1, r2, r3, z0, z1, z2, z3):
    """:func:`pid_law` of two joints on scalars, for the lane loop."""
    return pid_u(p, x0, x2, r0, r2, z0, z1, z2, z3)


def layout(n_joints: int) -> tuple[tuple[str, int], ...]:
    """The parameter layout of :func:`pid_law` for ``n_joints`` joints."""
    return tuple((f"joint{j + 1}", 4) for j in range(n_joints)) + (("u_max", n_joints),)


@dataclass(frozen=True)
class PIDSettings:
    """A scenario's ``[[controllers]]`` table for ``type = "pid"``: ``joint1``, ``joint2``,
    ... (one table of :class:`PIDGains` per joint of the plant; default the paper's gains
    on the two-link arm), ``sample_time`` (s, 0 = continuous) and ``u_max`` (N*m per joint,
    a number for every joint; ``inf`` for none)."""

    #: What an arena (:mod:`armbench.arena`) sets: its sample time and its actuator limit
    #: (which the clamping anti-windup then knows).
    ARENA_FIELDS = ("sample_time", "u_max")

    joints: tuple[PIDGains, ...] = PAPER_GAINS
    sample_time: float = 0.0
    u_max: float | tuple[float, ...] = math.inf       # one for every joint, or one per joint

    @classmethod
    def from_dict(cls, key: str, d: dict, ctx) -> PIDSettings:
        from ..config import ScenarioError, no_unknown, number, table

        nq = ctx.n_q
        names = [f"joint{j + 1}" for j in range(nq)]
        no_unknown(key, d, names + ["sample_time", "u_max"])
        gains = []
        for j, jn in enumerate(names):
            default = cls.joints[j] if nq == len(cls.joints) else None
            if jn not in d and default is None:
                raise ScenarioError(f"{key}.{jn}: required (the default gains are for two joints; "
                                    f"the plant has {nq})")
            g = table(f"{key}.{jn}", d.get(jn, {}))
            no_unknown(f"{key}.{jn}", g, ["kp", "ki", "kd", "n"])
            base = default or PIDGains(0.0)
            if default is None and "kp" not in g:
                raise ScenarioError(f"{key}.{jn}.kp: required")
            gains.append(PIDGains(
                kp=number(f"{key}.{jn}.kp", g.get("kp", base.kp)),
                ki=number(f"{key}.{jn}.ki", g.get("ki", base.ki)),
                kd=number(f"{key}.{jn}.kd", g.get("kd", base.kd)),
                n=number(f"{key}.{jn}.n", g.get("n", base.n), lo=0.0, lo_open=True)))
        ts = number(f"{key}.sample_time", d.get("sample_time", cls.sample_time), lo=0.0)
        um = d.get("u_max", [math.inf] * nq)
        if not isinstance(um, list):
            um = [um] * nq
        if len(um) != nq:
            raise ScenarioError(f"{key}.u_max: must be a list of {nq} numbers (N*m, inf for none)")
        umax = tuple(number(f"{key}.u_max[{i}]", v, lo=0.0, lo_open=True, allow_inf=True)
                     for i, v in enumerate(um))
        return cls(tuple(gains), ts, umax)

    def to_dict(self) -> dict:
        out: dict = {f"joint{j + 1}": {"kp": g.kp, "ki": g.ki, "kd": g.kd, "n": g.n}
                     for j, g in enumerate(self.joints)}
        um = self.u_max if isinstance(self.u_max, tuple) else (self.u_max,) * len(self.joints)
        return {**out, "sample_time": self.sample_time, "u_max": list(um)}


def gains_per_joint(kp, ki=None, kd=None, n=None) -> tuple[PIDGains, ...]:
    """One :class:`PIDGains` per joint from gains given as numbers (the same for every
    joint) or sequences (one per joint; every sequence of one length, which is the number
    of joints; two joints where every gain is a number)."""
    if kp is None:
        raise ValueError("pid.kp: required where the gains are given as kp, ki, kd, n")
    given = {"kp": kp, "ki": 0.0 if ki is None else ki, "kd": 0.0 if kd is None else kd,
             "n": 100.0 if n is None else n}
    lengths = {k: len(v) for k, v in given.items() if isinstance(v, (list, tuple, np.ndarray))}
    nq = next(iter(lengths.values()), 2)
    for k, m in lengths.items():
        if m != nq or m == 0:
            raise ValueError(f"pid.{k}: must be a number or one per joint ({nq}), got {m}")
    per = {k: list(v) if k in lengths else [v] * nq for k, v in given.items()}
    return tuple(PIDGains(per["kp"][j], per["ki"][j], per["kd"][j], per["n"][j])
                 for j in range(nq))


class PID(CompiledController):
    """One independent PID per joint; defaults are the paper's gains, continuous, no limits.

    Parameters
    ----------
    joint1, joint2:
        Gains of each joint of a two-joint arm.
    sample_time:
        ``0`` for the continuous block (default), else the sample time in s.
    u_max:
        Output limits per joint (N*m); ``inf`` for none.
    joints:
        The gains of every joint, for an arm of any number of joints (in place of
        ``joint1``, ``joint2``).
    kp, ki, kd, n:
        The gains as numbers, each one for every joint or a sequence of one per joint
        (in place of ``joint1``, ``joint2`` and ``joints``): ``PID(kp=400, kd=40)`` is a PD
        on both joints of a two-joint arm, ``PID(kp=[50, 40, 30])`` a P on three joints.
        ``ki`` and ``kd`` default to 0, ``n`` to 100 1/s.
    """

    signal_names = ()

    def __init__(self, joint1: PIDGains = PAPER_GAINS[0], joint2: PIDGains = PAPER_GAINS[1],
                 sample_time: float = PIDSettings.sample_time, u_max=PIDSettings.u_max,
                 name: str = "pid",
                 *, joints: tuple[PIDGains, ...] | None = None, kp=None, ki=None, kd=None,
                 n=None) -> None:
        if any(v is not None for v in (kp, ki, kd, n)):
            if joints is not None:
                raise ValueError("pid: give the gains either as joints or as kp, ki, kd, n")
            joints = gains_per_joint(kp, ki, kd, n)
        if not (sample_time >= 0 and math.isfinite(sample_time)):
            raise ValueError(f"pid.sample_time: must be >= 0 s, got {sample_time}")
        gains = tuple(joints) if joints is not None else (joint1, joint2)
        if not gains or not all(isinstance(g, PIDGains) for g in gains):
            raise ValueError("pid.joints: must be one PIDGains per joint")
        nq = len(gains)
        um = np.asarray(u_max, dtype=float)
        if um.ndim == 0 or um.size == 1:
            um = np.full(nq, float(um.reshape(-1)[0]))
        if um.shape != (nq,):
            raise ValueError(f"pid.u_max: must have one limit per joint ({nq}), got {um.size}")
        if np.any(~(um > 0)):
            raise ValueError(f"pid.u_max: limits must be > 0 N*m, got {list(um)}")
        self.gains = gains
        self.n_q = nq
        self.n_inputs = nq
        self.n_states = 2 * nq
        self.sample_time = float(sample_time)
        self.discrete = False
        self.u_max = tuple(float(v) for v in um)
        self.name = name
        params = []
        for g in self.gains:
            params += [g.kp, g.ki, g.kd, g.n]
        self._law = CompiledLaw(pid_law, np.array(params + list(self.u_max)), n_states=2 * nq,
                                n_signals=0, discrete=False, z0=np.zeros(2 * nq),
                                scalar=pid_lane if nq == 2 else None, layout=layout(nq), n_q=nq)

    Settings = PIDSettings

    @classmethod
    def from_settings(cls, name: str, s: PIDSettings, plant=None) -> PID:
        return cls(sample_time=s.sample_time, u_max=s.u_max, name=name, joints=s.joints)

    def compiled(self) -> CompiledLaw:
        return self._law
