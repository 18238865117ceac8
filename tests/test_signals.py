import math

import numpy as np

from armbench import signals as S


def test_paper_signals():
    t = np.linspace(0, 15, 301)
    ref = S.paper_reference()
    xd = ref.state(t)
    assert np.allclose(xd[:, 0], np.sin(t)) and np.allclose(xd[:, 1], np.cos(t))
    assert np.allclose(xd[:, 2], np.cos(t)) and np.allclose(xd[:, 3], -np.sin(t))
    d = S.paper_disturbance()(t)
    on = (t >= 5) & (t < 10)
    assert np.allclose(d[on, 0], 100 * np.sin(10 * t[on]))
    assert np.allclose(d[on, 1], 100 * np.cos(12 * t[on]))
    assert np.all(d[~on] == 0)


def test_composition():
    a = S.constant((1.0, 2.0))
    b = S.sinusoid(1.0, 2.0)
    s = (a + b).scale(2.0, 0.5).window(1.0, 3.0)
    t = np.array([0.5, 1.5, 2.9, 3.0])
    v = s(t)
    assert np.all(v[[0, 3]] == 0)
    assert np.allclose(v[1], [2 * (1 + math.sin(3.0)), 0.5 * (2 + math.sin(3.0))])


def test_quintic_boundary_conditions():
    q = S.quintic(0.0, (1.0, -2.0), t_start=1.0, duration=2.0)
    t = np.array([0.0, 1.0, 2.0, 3.0, 4.0])
    v, dv = q(t), q.derivative(t)
    assert np.allclose(v[:, 0], [0, 0, 0.5, 1, 1]) and np.allclose(v[:, 1], [0, 0, -1, -2, -2])
    assert np.allclose(dv[[0, 1, 3, 4]], 0)
    # derivative is the time derivative of the value
    tt = np.linspace(1.1, 2.9, 50)
    num = (q(tt + 1e-6) - q(tt - 1e-6)) / 2e-6
    assert np.allclose(q.derivative(tt), num, atol=1e-6)


def test_step_impulse_noise():
    st = S.step(2.0, before=0.0, after=(1.0, 3.0))
    assert np.allclose(st(np.array([1.9, 2.0])), [[0, 0], [1, 3]])
    imp = S.impulse(area=(0.5, 0.0), t=1.0, width=0.01)
    t = np.linspace(0, 2, 20001)
    assert abs(np.trapezoid(imp(t)[:, 0], t) - 0.5) < 1e-3
    n1 = S.band_limited_noise(std=2.0, omega_max=30.0, seed=7)
    n2 = S.band_limited_noise(std=2.0, omega_max=30.0, seed=7)
    tt = np.linspace(0, 200, 200001)
    assert np.array_equal(n1(tt), n2(tt))
    assert abs(np.std(n1(tt)[:, 0]) - 2.0) < 0.1
    spec = np.abs(np.fft.rfft(n1(tt)[:, 1] * np.hanning(tt.size)))
    freqs = np.fft.rfftfreq(tt.size, tt[1] - tt[0]) * 2 * math.pi
    assert spec[freqs > 35].max() < 1e-3 * spec.max()
