"""The lane loop (arms in vector lanes) against the arm-by-arm loop: the same numbers.

Both loops integrate the same model with the same laws; the lane loop only orders the
work differently, so every output must agree to the last bit, including divergence,
the rare steps it redoes exactly, blocks of arms beyond the first and the recording.
"""

import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from armbench import PID, RK4, PIDGains, TwoLinkArm
from armbench.controllers.fuzzy import FuzzyGainScheduler
from armbench.engine.compiled import lanes_apply
from armbench.engine.loop import CONTINUOUS, SAMPLED
from armbench.signals import paper_disturbance, paper_reference

SIM = sys.modules["armbench.simulate"]
ENG = sys.modules["armbench.engine.compiled"]


def _both(monkeypatch, *args, **kw):
    monkeypatch.setattr(ENG, "LANE_MIN_ARMS", 1)     # the lane loop for any number of arms
    out = []
    for lanes in (False, True):
        monkeypatch.setattr(SIM, "LANES", lanes)
        out.append(SIM.simulate_batch(*args, **kw))
    return out


def _assert_same(a, b):
    assert [s.value for s in a.status] == [s.value for s in b.status]
    assert np.array_equal(a.diverged_at, b.diverged_at, equal_nan=True)
    for k in a.metrics:
        assert np.array_equal(a.metrics[k], b.metrics[k], equal_nan=True), k
    for name in ("t", "x", "x_d", "u", "d"):
        assert np.array_equal(getattr(a, name), getattr(b, name), equal_nan=True), name
    assert a.signals.keys() == b.signals.keys()
    for k in a.signals:
        assert np.array_equal(a.signals[k], b.signals[k], equal_nan=True), k


def _arms(n, rng, spread):
    base = TwoLinkArm().packed
    p = np.tile(base, (n, 1))
    p[:, :8] *= 1.0 + spread * rng.uniform(-1, 1, size=(n, 8))
    p[:, 2] = base[2] * (1.0 + spread * rng.uniform(-1, 1, size=n))
    return p


CONTROLLERS = {
    "pid": lambda: PID(),
    "pid-limited": lambda: PID(PIDGains(86.4, 518.48, 2.54, 119.9), PIDGains(13.0, 0.0, 9.0, 9.0),
                               u_max=(40.0, 8.0)),
    "fuzzy-table": lambda: FuzzyGainScheduler(inference="table"),
    "fuzzy-table-errors": lambda: FuzzyGainScheduler(inference="table", schedule_on="error"),
}


@pytest.mark.parametrize("name", sorted(CONTROLLERS))
def test_lanes_equal_arm_loop_per_arm_disturbances(monkeypatch, name):
    """70 arms (two lane blocks), each with its own parameters and disturbance."""
    rng = np.random.default_rng(7)
    n = 70
    p = _arms(n, rng, 0.3)
    amp = rng.uniform(20, 300, size=(n, 2))
    dists = [paper_disturbance(amp[i], t_on=0.2, t_off=0.9) for i in range(n)]
    x0 = np.column_stack([rng.uniform(-1, 1, n), np.zeros(n), rng.uniform(0, 2, n), np.zeros(n)])
    a, b = _both(monkeypatch, p, CONTROLLERS[name](), paper_reference(), dists, 1.2, x0=x0,
                 integrator=RK4(2e-3, check=False), record_dt=0.01)
    _assert_same(a, b)


@pytest.mark.parametrize("name", ["pid", "fuzzy-table"])
def test_lanes_equal_arm_loop_coarse_steps_and_divergence(monkeypatch, name):
    """Coarse steps: stage increments outside the angle-addition series (redone exactly)
    and arms that diverge, under a shared disturbance."""
    rng = np.random.default_rng(3)
    p = _arms(9, rng, 0.5)
    for h in (0.01, 4e-3):
        a, b = _both(monkeypatch, p, CONTROLLERS[name](), paper_reference(), paper_disturbance(),
                     6.0, integrator=RK4(h, check=False), record_dt=0.05)
        _assert_same(a, b)
    assert any(s.value == "diverged" for s in a.status) or name != "pid"


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(n=st.integers(1, 6), seed=st.integers(0, 2**31), h=st.sampled_from([5e-4, 2e-3, 5e-3]),
       name=st.sampled_from(sorted(CONTROLLERS)), rec=st.integers(1, 7))
def test_lanes_equal_arm_loop_property(monkeypatch, n, seed, h, name, rec):
    rng = np.random.default_rng(seed)
    p = _arms(n, rng, 0.4)
    x0 = np.column_stack([rng.uniform(-2, 2, n), rng.uniform(-3, 3, n), rng.uniform(-2, 2, n),
                          rng.uniform(-3, 3, n)])
    a, b = _both(monkeypatch, p, CONTROLLERS[name](), paper_reference(), paper_disturbance(),
                 0.3, x0=x0, integrator=RK4(h / 5, check=False), record_dt=rec * h / 5)
    _assert_same(a, b)


def test_lanes_used_only_where_they_apply():
    law = PID().compiled()
    plant = TwoLinkArm().kernel
    p = np.tile(TwoLinkArm().packed, (2, 1))
    assert lanes_apply(plant, law, CONTINUOUS, p, True)
    assert not lanes_apply(plant, law, CONTINUOUS, p, False)
    assert not lanes_apply(plant, law, SAMPLED, p, True)
    p[1, 8] = 0.01                      # tanh friction: the arm-by-arm loop
    assert not lanes_apply(plant, law, CONTINUOUS, p, True)
    assert not lanes_apply(plant, FuzzyGainScheduler().compiled(), CONTINUOUS, p[:1], True)


def test_fewer_arms_than_a_vector_run_in_the_arm_loop(monkeypatch):
    """Below LANE_MIN_ARMS arms the arm loop runs (the same numbers, a cheaper compile);
    from it on, the lane loop."""
    used = []
    real = ENG.lanes_for
    monkeypatch.setattr(ENG, "lanes_for", lambda *a: used.append(1) or real(*a))
    for n in (1, ENG.LANE_MIN_ARMS - 1, ENG.LANE_MIN_ARMS):
        used.clear()
        SIM.simulate_batch(np.tile(TwoLinkArm().packed, (n, 1)), PID(), t_final=0.01,
                           integrator=RK4(1e-3, check=False))
        assert bool(used) == (n >= ENG.LANE_MIN_ARMS), n


@pytest.mark.parametrize("name", ["pid", "fuzzy-table"])
def test_lanes_equal_arm_loop_in_groups(monkeypatch, name):
    """150 arms in groups of 100 (the first of two lane blocks, the second partial)."""
    monkeypatch.setattr(ENG, "LANE_GROUP", 100)
    rng = np.random.default_rng(11)
    p = _arms(150, rng, 0.3)
    dists = [paper_disturbance(a, t_on=0.1, t_off=0.3) for a in rng.uniform(50, 400, size=150)]
    a, b = _both(monkeypatch, p, CONTROLLERS[name](), paper_reference(), dists, 0.5,
                 integrator=RK4(1e-3, check=False), record_dt=0.01)
    _assert_same(a, b)
    a, b = _both(monkeypatch, p, CONTROLLERS[name](), paper_reference(), paper_disturbance(), 0.5,
                 integrator=RK4(1e-3, check=False), record_dt=0.01)
    _assert_same(a, b)
