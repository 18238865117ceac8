"""Compiled evaluation of reference and disturbance signals.

Every built-in signal compiles to a *program*: a float64 array of terms, one row
each, ``[kind, channel, a, b, c, d, t_on, t_off, gain]``.  A term contributes
``gain * f(t)`` (and its time derivatives) to ``channel`` while ``t_on <= t < t_off``;
channel ``-1`` (:data:`EVERY`) is every channel, as many as the evaluation asks for
(one per joint of the plant).
The same evaluator serves numpy callers and the compiled simulation loop, so a
signal is defined in one place.

Kinds (parameters ``a, b, c, d``):

* ``CONST``  value ``a``.
* ``SINE``   ``a * sin(b * t + c) + d`` (amplitude, omega in rad/s, phase in rad, offset).
* ``QUINTIC`` smooth point-to-point from ``a`` to ``b``, starting at ``c`` and lasting ``d`` s
  (``10 s^3 - 15 s^4 + 6 s^5``, zero velocity and acceleration at both ends).
* ``PULSE``  rectangular pulse of area ``a`` and width ``b`` starting at ``c`` (an impulse).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["CONST", "EVERY", "PULSE", "QUINTIC", "SINE", "WIDTH", "channels", "evaluate", "signal_eval",
           "signal_eval2", "signal_kernel"]

CONST, SINE, QUINTIC, PULSE = 0, 1, 2, 3
EVERY = -1
WIDTH = 9
KIND, CHANNEL, A, B, C, D, T_ON, T_OFF, GAIN = range(WIDTH)


@njit(cache=True, error_model="numpy", _nrt=False)  # no allocation: no reference counting
def signal_kernel(prog, t, val, der):
    """Evaluate a program at time ``t``: values into ``val``, derivatives into ``der``
    (one entry per channel; the program's channels must be below ``val.shape[0]``)."""
    signal_eval(prog, t, val, der, True)


@njit(cache=True, error_model="numpy", inline="always")
def signal_eval(prog, t, val, der, deriv):
    """:func:`signal_kernel`; ``deriv`` false skips the derivatives (``der`` is then zero)."""
    for c in range(val.shape[0]):
        val[c] = 0.0
        der[c] = 0.0
    for i in range(prog.shape[0]):
        if t < prog[i, 6] or t >= prog[i, 7]:
            continue
        kind = int(prog[i, 0])
        ch = int(prog[i, 1])
        g = prog[i, 8]
        a = prog[i, 2]
        b = prog[i, 3]
        c = prog[i, 4]
        d = prog[i, 5]
        va = 0.0
        da = 0.0
        if kind == 0:
            va = g * a
        elif kind == 1:
            arg = b * t + c
            va = g * (a * math.sin(arg) + d)
            if deriv:
                da = g * a * b * math.cos(arg)
        elif kind == 2:
            s = (t - c) / d
            if s <= 0.0:
                va = g * a
            elif s >= 1.0:
                va = g * b
            else:
                delta = b - a
                s3 = s * s * s
                va = g * (a + delta * s3 * (10.0 - 15.0 * s + 6.0 * s * s))
                if deriv:
                    da = g * delta * 30.0 * s * s * (1.0 - s) * (1.0 - s) / d
        elif kind == 3:
            if c <= t < c + b:
                va = g * a / b
        if ch >= 0:
            val[ch] += va
            der[ch] += da
        else:
            for j in range(val.shape[0]):
                val[j] += va
                der[j] += da


@njit(cache=True, error_model="numpy", inline="always")
def signal_eval2(prog, t, val, der, acc):
    """:func:`signal_kernel` with second derivatives into ``acc`` (a pulse has none:
    its derivatives are zero between its edges), in one pass.  Values and first
    derivatives are computed by the same arithmetic as :func:`signal_eval`."""
    for c in range(val.shape[0]):
        val[c] = 0.0
        der[c] = 0.0
        acc[c] = 0.0
    for i in range(prog.shape[0]):
        if t < prog[i, 6] or t >= prog[i, 7]:
            continue
        kind = int(prog[i, 0])
        ch = int(prog[i, 1])
        g = prog[i, 8]
        a = prog[i, 2]
        b = prog[i, 3]
        c = prog[i, 4]
        d = prog[i, 5]
        va = 0.0
        da = 0.0
        aa = 0.0
        if kind == 0:
            va = g * a
        elif kind == 1:
            arg = b * t + c
            sn = math.sin(arg)
            va = g * (a * sn + d)
            da = g * a * b * math.cos(arg)
            aa = -g * a * b * b * sn
        elif kind == 2:
            s = (t - c) / d
            if s <= 0.0:
                va = g * a
            elif s >= 1.0:
                va = g * b
            else:
                delta = b - a
                s3 = s * s * s
                va = g * (a + delta * s3 * (10.0 - 15.0 * s + 6.0 * s * s))
                da = g * delta * 30.0 * s * s * (1.0 - s) * (1.0 - s) / d
                aa = g * delta * 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s) / (d * d)
        elif kind == 3:
            if c <= t < c + b:
                va = g * a / b
        if ch >= 0:
            val[ch] += va
            der[ch] += da
            acc[ch] += aa
        else:
            for j in range(val.shape[0]):
                val[j] += va
                der[j] += da
                acc[j] += aa


def channels(prog: np.ndarray) -> int:
    """The number of channels a program needs (one more than its highest channel; 0
    where every term is on every channel)."""
    prog = np.asarray(prog, dtype=float).reshape(-1, WIDTH)
    return int(max(np.max(prog[:, CHANNEL]), -1.0)) + 1 if prog.size else 0


@njit(cache=True, error_model="numpy")
def _evaluate_many(prog, t, val, der, acc):
    nc = val.shape[1]
    v = np.empty(nc)
    dv = np.empty(nc)
    av = np.empty(nc)
    for k in range(t.shape[0]):
        signal_eval2(prog, t[k], v, dv, av)
        for c in range(nc):
            val[k, c] = v[c]
            der[k, c] = dv[c]
            acc[k, c] = av[c]


def evaluate(prog: np.ndarray, t, n_channels: int = 2) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Values, first and second time derivatives of a program at times ``t``: three
    arrays ``(..., n_channels)``."""
    prog = np.ascontiguousarray(prog, dtype=np.float64).reshape(-1, WIDTH)
    if channels(prog) > n_channels:
        raise ValueError(f"signal: has terms for joint {channels(prog)}, "
                         f"more than the {n_channels} asked for")
    t = np.asarray(t, dtype=float)
    flat = np.ascontiguousarray(t.reshape(-1))
    val = np.empty((flat.size, n_channels))
    der = np.empty((flat.size, n_channels))
    acc = np.empty((flat.size, n_channels))
    _evaluate_many(prog, flat, val, der, acc)
    shape = t.shape + (n_channels,)
    return val.reshape(shape), der.reshape(shape), acc.reshape(shape)
