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

__all__ = ["CONST", "PULSE", "QUINTIC", "SINE", "WIDTH", "evaluate", "signal_eval", "signal_kernel"]

CONST, SINE, QUINTIC, PULSE = 0, 1, 2, 3
WIDTH = 9
KIND, CHANNEL, A, B, C, D, T_ON, T_OFF, GAIN = range(WIDTH)


@njit(cache=True, error_model="numpy", _nrt=False)  # no allocation: no reference counting
def signal_kernel(prog, t, val, der):
    """Evaluate a program at time ``t``: values into ``val[0:2]``, derivatives into ``der[0:2]``."""
    signal_eval(prog, t, val, der, True)


@njit(cache=True, error_model="numpy", inline="always")
def signal_eval(prog, t, val, der, deriv):
    """:func:`signal_kernel`; ``deriv`` false skips the derivatives (``der`` is then zero)."""
    val[0] = 0.0
    val[1] = 0.0
    der[0] = 0.0
    der[1] = 0.0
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
            val[ch] += g * (a * math.sin(arg) + d)
            if deriv:
                der[ch] += g * a * b * math.cos(arg)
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
        elif kind == 3:
            if c <= t < c + b:
                val[ch] += g * a / b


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
