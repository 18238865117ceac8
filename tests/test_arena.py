"""The arena: one actuator limit, sample time, noise and disturbance knowledge for all."""

import sys

import numpy as np
import pytest

import armbench as ab
from armbench.arena import Arena
from armbench.arena_law import ArenaController, noise_table
from armbench.config import ScenarioError
from armbench.controllers.base import ControllerBase
from armbench.controllers.pid import PID, PIDGains
from armbench.studies.scenario import Scenario, builtin_scenario

sim = sys.modules["armbench.simulate"]
HOT = dict(joints=(PIDGains(5000.0, 0.0, 50.0), PIDGains(5000.0, 0.0, 50.0)))


def _doc(arena: dict, controllers=None) -> dict:
    d = builtin_scenario("paper").to_dict()
    d["t_final"] = 2.0
    d["arena"] = arena
    if controllers is not None:
        d["controllers"] = controllers
    return d


class ClippedPID(ControllerBase):
    """The independent saturation: a Python controller that calls the PID and clips."""

    def __init__(self, inner, u_max):
        self.inner, self.u_max = inner, u_max
        self.name, self.n_states = "clipped", inner.n_states

    def reset(self, batch):
        return self.inner.reset(batch)

    def step(self, t, x, x_d, z):
        u, zo = self.inner.step(t, x, x_d, z)
        return np.clip(u, -self.u_max, self.u_max), zo


def test_saturation_bounds_the_torque_and_matches_an_independent_clip():
    arena = Arena(u_max=(50.0, 30.0))
    wrapped = arena.wrap(PID(**HOT), 2.0, 4, 2)
    integ = ab.RK4(step=2e-4, check=False)
    x0 = [0.3, 0.0, 1.2, 0.0]
    a = ab.simulate(ab.TwoLinkArm(), wrapped, t_final=2.0, integrator=integ, x0=x0)
    b = ab.simulate(ab.TwoLinkArm(), ClippedPID(PID(**HOT), np.array([50.0, 30.0])),
                    t_final=2.0, integrator=integ, x0=x0)
    free = ab.simulate(ab.TwoLinkArm(), PID(**HOT), t_final=2.0, integrator=integ, x0=x0)
    assert free.metrics["peak_u"][0] > 50.0           # the limit is active
    assert a.metrics["peak_u"][0] == pytest.approx(50.0, rel=0, abs=1e-12)
    assert a.metrics["peak_u"][1] <= 30.0 + 1e-12
    np.testing.assert_allclose(a.metrics["IAE"], b.metrics["IAE"], rtol=1e-9)
    np.testing.assert_allclose(a.u, b.u, rtol=1e-9, atol=1e-9)


def test_saturation_in_the_lane_loop_equals_the_arm_loop(monkeypatch):
    wrapped = Arena(u_max=(40.0, 40.0)).wrap(PID(**HOT), 1.0, 4, 2)
    assert wrapped.compiled().scalar is not None
    integ = ab.RK4(step=1e-3, check=False)
    runs = []
    for lanes in (True, False):
        monkeypatch.setattr(sim, "LANES", lanes)
        runs.append(ab.simulate_batch(np.tile(ab.TwoLinkArm().packed, (3, 1)), wrapped,
                                      t_final=1.0, integrator=integ,
                                      x0=[[0.3, 0, 1.2, 0], [0, 0, 1, 0], [-0.2, 1, 0.5, 0]]))
    assert runs[0].metrics["peak_u"].max() == 40.0
    for k in ("IAE", "ITAE", "peak_u"):
        np.testing.assert_array_equal(runs[0].metrics[k], runs[1].metrics[k])


def test_noise_is_the_interpolated_table_and_reaches_the_law_only():
    arena = Arena(noise=(1e-2, 1e-1, 2e-2, 2e-1), noise_rate=100.0, noise_seed=3)
    tab = noise_table(arena, 1.0, 4)
    assert tab.shape == (102, 4)
    ctrl = arena.wrap(PID(), 1.0, 4, 2)
    x = np.array([[0.1, 0.2, 0.9, -0.1]])
    xd = np.array([[0.0, 1.0, 1.0, 0.0]])
    z = ctrl.reset(1)
    for t in (0.0, 0.013, 0.5, 0.999):
        u, _ = ctrl.step(t, x, xd, z)
        knots = np.arange(tab.shape[0]) / 100.0
        noisy = x[0] + np.array([np.interp(t, knots, tab[:, i]) for i in range(4)])
        u_ref, _ = PID().step(t, noisy[None], xd, z)
        np.testing.assert_allclose(u, u_ref, rtol=1e-12, atol=1e-12)
    # the plant's own state carries no noise: the recorded trajectory is smooth at t = 0
    r = ab.simulate(ab.TwoLinkArm(), ctrl, t_final=1.0, integrator=ab.RK4(step=1e-3))
    assert r.x[0].tolist() == [0.0, 0.0, 1.0, 0.0]


def test_noisy_runs_converge_under_step_halving():
    sc = Scenario.from_dict(_doc({"noise": [1e-3, 1e-2, 1e-3, 1e-2]},
                                 [{"name": "pid", "type": "pid"}]))
    from armbench.studies.run import run_scenario

    r = run_scenario(sc)["pid"]
    assert r.status is ab.Status.OK


def test_a_python_controller_is_saturated_too():
    class Bang(ControllerBase):
        name = "bang"

        def step(self, t, x, x_d, z):
            return np.full((x.shape[0], 2), 1e3), z

    w = Arena(u_max=(10.0, 10.0)).wrap(Bang(), 0.5, 4, 2)
    assert isinstance(w, ArenaController) and w.compiled() is None
    r = ab.simulate(ab.TwoLinkArm(), w, t_final=0.5, integrator=ab.RK4(step=1e-3, check=False))
    assert max(r.metrics["peak_u"]) == pytest.approx(10.0)


def test_the_arena_sets_the_settings_every_controller_may_use():
    d = _doc({"u_max": 200.0, "sample_time": 0.001, "disturbance": "none"},
             [{"name": "pid", "type": "pid"},
              {"name": "mpc", "type": "mpc", "disturbance": "preview"}])
    sc = Scenario.from_dict(d)
    pid, mpc = (c.settings for c in sc.controllers)
    assert pid.sample_time == 0.001 and pid.u_max == (200.0, 200.0)
    assert mpc.sample_time == 0.001 and mpc.disturbance == "none"
    assert mpc.u_max is None                     # saturation, not a QP constraint
    again = Scenario.from_dict(sc.to_dict())
    assert again.hash() == sc.hash() and again.arena == sc.arena
    cont = Scenario.from_dict(_doc({"sample_time": 0.0}, d["controllers"]))
    assert cont.controllers[1].settings.sample_time == 0.01        # MPC must be sampled
    assert any("must be sampled" in n for n in cont.notes)


@pytest.mark.parametrize("arena, key", [
    ({"u_max": -1.0}, "arena.u_max[0]"),
    ({"u_max": [1.0, 2.0, 3.0]}, "arena.u_max"),
    ({"noise": [1.0]}, "arena.noise"),
    ({"noise_rate": 0.0}, "arena.noise_rate"),
    ({"disturbance": "oracle"}, "arena.disturbance"),
    ({"sample_time": -0.1}, "arena.sample_time"),
    ({"colour": 1}, "arena.colour"),
])
def test_bad_arenas_are_refused_naming_the_field(arena, key):
    with pytest.raises(ScenarioError) as e:
        Scenario.from_dict(_doc(arena))
    assert str(e.value).startswith(key) and "\n" not in str(e.value)


def test_an_empty_arena_changes_nothing():
    sc = builtin_scenario("paper")
    assert sc.arena.empty and "arena" not in sc.to_dict()
    ctrl = sc.controllers[1].build(sc.plant.build())
    assert isinstance(ctrl, PID)
