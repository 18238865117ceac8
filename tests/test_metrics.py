import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from armbench import metrics as M


def test_iae_itae_closed_forms_sine():
    t = np.linspace(0, 2 * math.pi, 200001)
    e = np.sin(t)
    assert abs(M.iae(t, e) - 4.0) < 1e-8
    assert abs(M.itae(t, e) - 4 * math.pi) < 1e-7
    assert abs(M.ise(t, e) - math.pi) < 1e-8
    # int t sin^2 t dt on [0, 2 pi] = pi^2
    assert abs(M.itse(t, e) - math.pi**2) < 1e-7
    assert abs(M.rms(t, e) - math.sqrt(0.5)) < 1e-8
    assert abs(M.peak(e) - 1.0) < 1e-9


def test_trailing_axes_and_axis_argument():
    t = np.linspace(0, 1, 1001)
    e = np.stack([t, 2 * t, -3 * t], axis=1)
    assert np.allclose(M.iae(t, e), [0.5, 1.0, 1.5])
    assert np.allclose(M.itae(t, e), [1 / 3, 2 / 3, 1.0], atol=1e-6)
    eb = np.stack([e, 2 * e])  # (batch, time, 3)
    assert np.allclose(M.iae(t, eb, axis=1), [[0.5, 1.0, 1.5], [1.0, 2.0, 3.0]])


@given(st.floats(-1e3, 1e3), st.floats(0.1, 100))
def test_constant_error(c, T):
    t = np.linspace(0, T, 11)
    e = np.full_like(t, c)
    assert math.isclose(M.iae(t, e), abs(c) * T, rel_tol=1e-12, abs_tol=1e-12)
    assert math.isclose(M.itae(t, e), abs(c) * T * T / 2, rel_tol=1e-12, abs_tol=1e-9)


def test_settling_time_and_overshoot():
    t = np.linspace(0, 10, 1001)
    e = np.exp(-t)
    ts = M.settling_time(t, e, 0.05)
    assert abs(ts - math.log(20)) < 0.011
    assert M.settling_time(t, np.zeros_like(t), 0.1) == 0.0
    assert M.settling_time(t, np.ones_like(t), 0.1) == math.inf
    y = 1 - np.exp(-t) * np.cos(3 * t)
    assert 0.3 < M.overshoot(y, 1.0) < 0.4
    assert M.overshoot(np.linspace(0, 1, 10), 1.0) == 0.0


def test_total_variation_rate():
    t = np.linspace(0, 2, 5)
    u = np.array([0.0, 1.0, 0.0, 1.0, 0.0])
    assert M.total_variation_rate(t, u) == 2.0
