"""The physical arena: every term against its closed form (lag, delay, rate limit, quantiser,
velocity filter, noise), the ideal preset changing nothing, and its bad inputs."""

import math

import numpy as np
import pytest
from numba import njit

import armbench as ab
from armbench.arena import Arena
from armbench.arena_physical import PhysicalController, physical_tables
from armbench.config import ScenarioError
from armbench.controllers.base import CompiledLaw, ControllerBase
from armbench.studies.scenario import Scenario, builtin_scenario

TS = 1e-3


@njit(cache=True)
def _echo_law(t, x, xd, ad, d, z, p, ref, dist, u, zout, sig):
    """A constant command ``p[0:2]``; the signals are the measured state it reads."""
    u[0] = p[0]
    u[1] = p[1]
    for i in range(4):
        sig[i] = x[i]


class Echo(ControllerBase):
    """A compiled controller whose torque is constant and whose signals echo what it reads."""

    name = "echo"
    signal_names = ("q1m", "v1m", "q2m", "v2m")

    def __init__(self, c1=0.0, c2=0.0):
        self._law = CompiledLaw(_echo_law, np.array([c1, c2]), n_signals=4)

    def compiled(self):
        return self._law


def _run(arena: Arena, ctrl, t_final=0.05, x0=(0.1, 2.0, -0.3, -1.0), h=TS / 4):
    wrapped = arena.wrap(ctrl, t_final, 4, 2)
    return ab.simulate(ab.TwoLinkArm(), wrapped, t_final=t_final, x0=list(x0),
                       integrator=ab.RK4(step=h, check=False))


def test_the_lag_is_its_step_response_in_closed_form_after_the_delay():
    tau, c = 3e-3, np.array([2.0, -1.5])
    for delay in (0, 3):
        r = _run(Arena(sample_time=TS, actuator_tau=tau, delay=delay), Echo(*c))
        s = np.clip(r.t - delay * TS, 0.0, None)
        want = c[None, :] * (1.0 - np.exp(-s / tau))[:, None]
        np.testing.assert_allclose(r.u, want, rtol=0, atol=1e-12)


def test_a_delay_of_k_samples_holds_zero_then_the_command():
    r = _run(Arena(sample_time=TS, delay=4), Echo(3.0, -2.0))
    k = np.floor(r.t / TS + 1e-9)
    on = k >= 4
    np.testing.assert_array_equal(r.u[~on], 0.0)
    np.testing.assert_array_equal(r.u[on], np.broadcast_to([3.0, -2.0], (on.sum(), 2)))


def test_the_rate_limit_ramps_the_command_one_sample_at_a_time():
    du = 500.0
    r = _run(Arena(sample_time=TS, du_max=(du, 2 * du)), Echo(3.0, -2.0))
    k = np.floor(r.t / TS + 1e-9)
    want = np.stack([np.minimum(3.0, du * TS * (k + 1)), -np.minimum(2.0, 2 * du * TS * (k + 1))], 1)
    np.testing.assert_allclose(r.u, want, rtol=0, atol=1e-12)


def test_saturation_then_lag_keeps_the_applied_torque_inside_the_limit():
    r = _run(Arena(sample_time=TS, u_max=(1.0, 1.0), actuator_tau=2e-3), Echo(5.0, -5.0))
    assert np.all(np.abs(r.u) <= 1.0 + 1e-15)
    assert r.u[-1, 0] == pytest.approx(1.0 - math.exp(-0.05 / 2e-3), abs=1e-12)


def _signals(r):
    sig = getattr(r, "signals", None)
    if isinstance(sig, dict):
        return np.stack([sig[n] for n in Echo.signal_names], axis=-1)
    return np.asarray(sig)


def test_the_measurement_is_the_quantised_noisy_position_and_the_filtered_difference():
    res, std, fc, seed = 2 * math.pi / 2 ** 12, (2e-4, 1e-4), 150.0, 7
    arena = Arena(sample_time=TS, encoder_resolution=res, noise_std=std, noise_seed=seed,
                  velocity="difference", velocity_cutoff=fc)
    r = _run(arena, Echo(0.3, -0.2), t_final=0.06)
    sig = _signals(r)
    k = np.round(r.t / TS).astype(int)
    on = np.isclose(r.t, k * TS, atol=1e-12, rtol=0) & (r.t < r.t[-1] - 1e-12)
    ks, x, s = k[on], r.x[on], sig[on]
    assert np.array_equal(ks, np.arange(ks.size))
    tab = np.random.default_rng(seed).standard_normal((int(0.06 / TS + 0.5) + 2, 2))
    q = x[:, 0::2] + np.asarray(std) * tab[ks]
    qm = res * np.floor(q / res + 0.5)
    np.testing.assert_array_equal(s[:, 0::2], qm)
    alpha = 1.0 - math.exp(-2 * math.pi * fc * TS)
    v = np.zeros(2)
    for i in range(ks.size):
        raw = np.zeros(2) if i == 0 else (qm[i] - qm[i - 1]) / TS
        v = v + alpha * (raw - v)
        np.testing.assert_allclose(s[i, 1::2], v, rtol=1e-12, atol=1e-12)


def test_measured_velocity_gets_its_own_noise_and_the_tables_are_paired():
    arena = Arena(sample_time=TS, velocity_noise_std=(0.5, 0.0), noise_seed=3)
    a, b = _run(arena, Echo(0.1, 0.1)), _run(arena, Echo(-0.4, 0.2))
    _, vt = physical_tables(arena, 0.05, 2)
    for r in (a, b):
        sig = _signals(r)
        k = np.round(r.t / TS).astype(int)
        on = np.isclose(r.t, k * TS, atol=1e-12, rtol=0) & (r.t < r.t[-1] - 1e-12)
        np.testing.assert_allclose(sig[on][:, 1] - r.x[on][:, 1], 0.5 * vt[k[on], 0],
                                   rtol=1e-9, atol=1e-12)
        np.testing.assert_array_equal(sig[on][:, 3], r.x[on][:, 3])


def _fair(arena: dict, t_final=3.0) -> dict:
    d = builtin_scenario("fair").to_dict()
    d["t_final"] = t_final
    d["arena"] = arena
    d["controllers"] = [{"name": "pd", "type": "pid", "joint1": {"kp": 40.0, "ki": 0.0, "kd": 1.0},
                         "joint2": {"kp": 3.0, "ki": 0.0, "kd": 0.1}}]
    d.pop("uncertainty", None)
    return d


def _sim(doc):
    sc = Scenario.from_dict(doc)
    arm = sc.plant.build()
    return ab.simulate(arm, sc.controllers[0].build(arm), sc.reference.build(),
                       sc.disturbance.build(), sc.t_final, x0=sc.x0,
                       integrator=sc.integrator.build())


def test_the_ideal_preset_is_the_arena_without_physics_to_the_last_bit():
    a = _sim(_fair({"preset": "ideal", "u_max": 200.0, "disturbance": "none"}))
    b = _sim(_fair({"sample_time": 0.0, "u_max": 200.0, "disturbance": "none"}))
    assert a.status == b.status
    for k in ("IAE", "ITAE", "effort"):
        np.testing.assert_array_equal(a.metrics[k], b.metrics[k])
    ideal = Scenario.from_dict(_fair({"preset": "physical", "u_max": 200.0})).arena.ideal()
    assert not ideal.physical and ideal.sample_time == 0.0 and ideal.u_max == (200.0, 200.0)


def test_a_moderate_design_converges_under_step_halving_in_the_physical_arena():
    r = _sim(_fair({"preset": "physical", "u_max": 200.0, "disturbance": "none"}))
    assert r.status == ab.Status.OK, r.status
    assert np.all(np.abs(r.u) <= 200.0)


def test_the_physical_preset_and_its_table():
    sc = Scenario.from_dict(_fair({"preset": "physical", "u_max": 200.0}))
    a = sc.arena
    assert (a.sample_time, a.delay, a.velocity, a.actuator_tau) == (1e-3, 1, "difference", 1e-3)
    assert a.encoder_resolution == pytest.approx(2 * math.pi / 2 ** 18)
    doc = a.to_dict()
    for k in ("sample_time", "delay", "encoder_resolution", "noise_std", "velocity",
              "actuator_tau", "u_max"):
        assert k in doc
    again = Scenario.from_dict({**sc.to_dict()})
    assert again.arena == a and again.hash() == sc.hash()
    ctrl = sc.controllers[0].build(sc.plant.build())
    assert isinstance(ctrl, PhysicalController) and ctrl.sample_time == 1e-3 and ctrl.discrete


@pytest.mark.parametrize("arena, key", [
    ({"delay": 1}, "arena.delay"),
    ({"sample_time": 0.0, "actuator_tau": 1e-3}, "arena.actuator_tau"),
    ({"sample_time": 1e-3, "delay": -1}, "arena.delay"),
    ({"sample_time": 1e-3, "delay": 1.5}, "arena.delay"),
    ({"sample_time": 1e-3, "velocity": "guess"}, "arena.velocity"),
    ({"sample_time": 1e-3, "velocity_cutoff": 0.0}, "arena.velocity_cutoff"),
    ({"sample_time": 1e-3, "encoder_resolution": -1.0}, "arena.encoder_resolution"),
    ({"sample_time": 1e-3, "noise_std": [1e-3, 1e-3, 1e-3]}, "arena.noise_std"),
    ({"sample_time": 1e-3, "du_max": 0.0}, "arena.du_max[0]"),
    ({"preset": "ideal", "delay": 1}, "arena.delay"),
    ({"preset": "lab"}, "arena.preset"),
    ({"sample_time": 1e-3, "delay": 1, "noise": 1e-3}, "arena.noise"),
    ({"sample_time": 1e-3, "velocity": "difference", "velocity_noise_std": 0.1},
     "arena.velocity_noise_std"),
])
def test_bad_physical_arenas_are_refused_naming_the_field(arena, key):
    with pytest.raises(ScenarioError) as e:
        Scenario.from_dict(_fair(arena))
    assert str(e.value).startswith(key), str(e.value)


class PythonPD(ControllerBase):
    name = "py"

    def step(self, t, x, x_d, z):
        return -10.0 * (x[:, 0::2] - x_d[:, 0::2]), z


def test_a_python_controller_is_refused_in_a_physical_arena_with_the_reason():
    with pytest.raises(ScenarioError, match="compiled law"):
        Arena(sample_time=TS, delay=1).wrap(PythonPD(), 1.0, 4, 2)
