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
           "signal_eval2", "signal_kernel", "expanded"]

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
def _zero2(a, b):
    """Zero two buffers of one length (two channels, the common case, written out: a
    loop here costs the compiled loops a tenth of their speed on one arm)."""
    n = a.shape[0]
    if n == 2:
        a[0] = 0.0
        a[1] = 0.0
        b[0] = 0.0
        b[1] = 0.0
    else:
        for c in range(n):
            a[c] = 0.0
            b[c] = 0.0


@njit(cache=True, error_model="numpy", inline="always")
def signal_eval(prog, t, val, der, deriv):
    """:func:`signal_kernel`; ``deriv`` false skips the derivatives (``der`` is then zero).
    Every term must name its channel (:func:`expanded`: no :data:`EVERY`)."""
    _zero2(val, der)
    _terms(prog, t, val, der, der, deriv, False)


@njit(cache=True, error_model="numpy", inline="always")
def signal_eval2(prog, t, val, der, acc):
    """:func:`signal_kernel` with second derivatives into ``acc`` (a pulse has none:
    its derivatives are zero between its edges), in the same pass."""
    _zero2(val, der)
    _zero2(acc, acc)
    _terms(prog, t, val, der, acc, True, True)


@njit(cache=True, error_model="numpy", inline="always")
def _terms(prog, t, val, der, acc, deriv, second):
    """Add every term's value (and derivatives, where asked) at ``t``: the one place
    the signals' arithmetic is written."""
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
        if kind == 0:
            val[ch] += g * a
        elif kind == 1:
            arg = b * t + c
            sn = math.sin(arg)
            val[ch] += g * (a * sn + d)
            if deriv:
                der[ch] += g * a * b * math.cos(arg)
            if second:
                acc[ch] -= g * a * b * b * sn
        elif kind == 2:
            s = (t - c) / d
            if s <= 0.0:
                val[ch] += g * a
            elif s >= 1.0:
                val[ch] += g * b
            else:
                delta = b - a
                s3 = s * s * s
                val[ch] += g * (a + delta * s3 * (10.0 - 15.0 * s + 6.0 * s * s))
                if deriv:
                    der[ch] += g * delta * 30.0 * s * s * (1.0 - s) * (1.0 - s) / d
                if second:
                    acc[ch] += g * delta * 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s) / (d * d)
        elif kind == 3:
            if c <= t < c + b:
                val[ch] += g * a / b


def expanded(prog: np.ndarray, n_channels: int) -> np.ndarray:
    """The program with each term on every channel (:data:`EVERY`) written as one term
    per channel, in place: what the compiled evaluators read."""
    prog = np.asarray(prog, dtype=np.float64).reshape(-1, WIDTH)
    rows = []
    for row in prog:
        if int(row[CHANNEL]) >= 0:
            rows.append(row)
            continue
        for j in range(n_channels):
            r = row.copy()
            r[CHANNEL] = float(j)
            rows.append(r)
    out = np.array(rows, dtype=np.float64).reshape(-1, WIDTH)
    return out if out.size else np.zeros((1, WIDTH))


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
    prog = expanded(prog, n_channels)
    t = np.asarray(t, dtype=float)
    flat = np.ascontiguousarray(t.reshape(-1))
    val = np.empty((flat.size, n_channels))
    der = np.empty((flat.size, n_channels))
    acc = np.empty((flat.size, n_channels))
    _evaluate_many(prog, flat, val, der, acc)
    shape = t.shape + (n_channels,)
    return val.reshape(shape), der.reshape(shape), acc.reshape(shape)
