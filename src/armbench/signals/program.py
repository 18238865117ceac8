"""Compiled evaluation of reference and disturbance signals.

Every built-in signal compiles to a *program*: a float64 array of terms, one row
each, ``[kind, channel, a, b, c, d, t_on, t_off, gain]``.  A term contributes
``gain * f(t)`` (and its time derivative) to ``channel`` while ``t_on <= t < t_off``.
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

__all__ = ["CONST", "PULSE", "QUINTIC", "SINE", "WIDTH", "evaluate", "signal_kernel"]

CONST, SINE, QUINTIC, PULSE = 0, 1, 2, 3
WIDTH = 9
KIND, CHANNEL, A, B, C, D, T_ON, T_OFF, GAIN = range(WIDTH)


@njit(cache=True, error_model="numpy")
def signal_kernel(prog, t, val, der):
    """Evaluate a program at time ``t``: values into ``val[0:2]``, derivatives into ``der[0:2]``."""
    val[0] = 0.0
    val[1] = 0.0
    der[0] = 0.0
    der[1] = 0.0
    for i in range(prog.shape[0]):
        row = prog[i]
        if t < row[6] or t >= row[7]:
            continue
        kind = int(row[0])
        ch = int(row[1])
        g = row[8]
        if kind == 0:
            val[ch] += g * row[2]
        elif kind == 1:
            arg = row[3] * t + row[4]
            val[ch] += g * (row[2] * math.sin(arg) + row[5])
            der[ch] += g * row[2] * row[3] * math.cos(arg)
        elif kind == 2:
            dur = row[5]
            s = (t - row[4]) / dur
            if s <= 0.0:
                val[ch] += g * row[2]
            elif s >= 1.0:
                val[ch] += g * row[3]
            else:
                delta = row[3] - row[2]
                s3 = s * s * s
                val[ch] += g * (row[2] + delta * s3 * (10.0 - 15.0 * s + 6.0 * s * s))
                der[ch] += g * delta * 30.0 * s * s * (1.0 - s) * (1.0 - s) / dur
        elif kind == 3:
            if row[4] <= t < row[4] + row[3]:
                val[ch] += g * row[2] / row[3]


@njit(cache=True, error_model="numpy")
def _evaluate_many(prog, t, val, der):
    v = np.empty(2)
    dv = np.empty(2)
    for k in range(t.shape[0]):
        signal_kernel(prog, t[k], v, dv)
        val[k, 0] = v[0]
        val[k, 1] = v[1]
        der[k, 0] = dv[0]
        der[k, 1] = dv[1]


def evaluate(prog: np.ndarray, t) -> tuple[np.ndarray, np.ndarray]:
    """Values and time derivatives of a program at times ``t``: two arrays ``(..., 2)``."""
    t = np.asarray(t, dtype=float)
    flat = np.ascontiguousarray(t.reshape(-1))
    val = np.empty((flat.size, 2))
    der = np.empty((flat.size, 2))
    prog = np.ascontiguousarray(prog, dtype=np.float64).reshape(-1, WIDTH)
    _evaluate_many(prog, flat, val, der)
    return val.reshape(t.shape + (2,)), der.reshape(t.shape + (2,))
