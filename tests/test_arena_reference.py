"""The arena against an independent reference simulator (tests/arena_reference.py).

First the reference's own pieces against closed forms (lag, delay, rate limit, encoder,
differenced velocity, noise tables, the integrator's stages); then the scenario's
``[arena]`` run by ``armbench.simulate`` against the reference on the same plant: the PID
(``ki = 0``: a filtered derivative of the position error, which reads no velocity) and a
PD law on the measured velocity, written here as a compiled law.
"""

import math
from dataclasses import dataclass

import numpy as np
import pytest
from numba import njit

import arena_reference as ar
import armbench as ab
from armbench.config import setting
from armbench.registry import register_controller
from armbench.studies.scenario import Scenario

# --- the reference's pieces against closed forms -------------------------------------------


def test_lag_step_response_is_the_exponential():
    ts, m, tau, c = 1e-3, 8, 2e-3, np.array([3.0, -1.5])
    u = ar.actuator_torques(np.tile(c, (25, 1)), ts, m, tau=tau)
    t = np.arange(25 * m) * (ts / m)
    expected = c * (1.0 - np.exp(-t / tau))[:, None]
    assert np.allclose(u, expected, rtol=1e-12, atol=1e-14)


def test_no_lag_is_a_zero_order_hold():
    commands = np.random.default_rng(1).standard_normal((12, 2))
    u = ar.actuator_torques(commands, 1e-3, 4)
    assert np.array_equal(u, np.repeat(commands, 4, axis=0))


@pytest.mark.parametrize("delay", [0, 1, 3])
def test_delay_shifts_the_commands_by_whole_samples(delay):
    m = 4
    commands = np.random.default_rng(2).standard_normal((15, 2))
    u = ar.actuator_torques(commands, 1e-3, m, delay=delay)
    shifted = np.vstack([np.zeros((delay, 2)), commands[: len(commands) - delay]])
    assert np.array_equal(u, np.repeat(shifted, m, axis=0))


def test_saturation_then_rate_limit():
    ts, du_max, u_max = 1e-3, 200.0, 1.5
    commands = np.tile([10.0, -10.0], (12, 1))
    u = ar.actuator_torques(commands, ts, 1, u_max=u_max, du_max=du_max)
    ramp = np.minimum(du_max * ts * np.arange(1, 13), u_max)
    assert np.allclose(u[:, 0], ramp, rtol=1e-12)
    assert np.allclose(u[:, 1], -ramp, rtol=1e-12)


def test_quantiser_at_and_around_half_a_count():
    r = 2.0 ** -6                              # exact in binary: half counts are exact
    eps = 1e-9
    for n in (-3, -1, 0, 1, 4):
        half = (n + 0.5) * r
        assert ar.quantise(half, r) == (n + 1) * r          # a tie goes up
        assert ar.quantise(half - eps, r) == n * r
        assert ar.quantise(half + eps, r) == (n + 1) * r
        assert ar.quantise(n * r, r) == n * r
    q = np.random.default_rng(3).uniform(-1.0, 1.0, 1000)
    q = q[np.abs(q / r - np.floor(q / r) - 0.5) > 1e-6]    # off the ties
    assert np.array_equal(ar.quantise(-q, r), -ar.quantise(q, r))
    assert np.all(np.abs(ar.quantise(q, r) - q) <= r / 2)
    assert np.array_equal(ar.quantise(q, 0.0), q)


@pytest.mark.parametrize("cutoff", [100.0, 20.0, math.inf])
def test_difference_velocity_of_a_ramp(cutoff):
    ts, slope = 1e-3, 0.7
    alpha = ar.lowpass_alpha(cutoff, ts)
    assert alpha == (1.0 if math.isinf(cutoff) else 1.0 - math.exp(-2 * math.pi * cutoff * ts))
    q = slope * ts * np.arange(60)
    v, q_prev, v_prev = [0.0], q[0], 0.0    # raw_0 = 0 and v_-1 = 0, so v_0 = 0
    for qk in q[1:]:
        v_prev = ar.difference_velocity(qk, q_prev, v_prev, ts, alpha)
        q_prev = qk
        v.append(v_prev)
    k = np.arange(60)
    assert np.allclose(v, slope * (1.0 - (1.0 - alpha) ** k), rtol=1e-9, atol=1e-12)


def test_noise_tables_come_from_one_generator_in_order():
    n = ar.number_of_samples(0.5, 1e-3)
    assert n == 502
    first, second = ar.noise_tables(3, n, 2)
    rng = np.random.default_rng(3)
    assert np.array_equal(first, rng.standard_normal((n, 2)))
    assert np.array_equal(second, rng.standard_normal((n, 2)))


def test_lagged_torque_at_the_integrator_stages():
    """A plant whose positions stay at 0 and whose velocities integrate the torque: a
    PD with ``kd = 0`` on a constant reference then commands ``kp q_d`` at every sample,
    and the velocity is the lag's step response integrated, ``c (t - tau (1 - e^-t/tau))``
    (RK4 on a quadrature is Simpson's rule at each step)."""

    def dynamics(x, u, d):
        out = np.zeros_like(x)
        out[1::2] = u + d
        return out

    tau, c = 2e-3, np.array([2.0, -0.5])
    run = ar.simulate_arena(dynamics, np.zeros(4), lambda t: (c, np.zeros(2)),
                            lambda t: np.zeros(2), 0.02, 1e-3, 8, 1.0, 0.0, tau=tau)
    t = run.t[:, None]
    velocity = c * (t - tau * (1.0 - np.exp(-t / tau)))
    # Simpson's error here is below 1e-9 of the largest value; a torque held over each
    # step instead of evaluated at its stages would be off by h / tau, about 6 %
    assert np.all(np.abs(run.x[:, 1::2] - velocity) <= 1e-8 * np.abs(velocity).max(axis=0))
    assert np.all(run.x[:, 0::2] == 0.0)
    assert np.allclose(run.u, c * (1.0 - np.exp(-t / tau)), rtol=1e-12, atol=1e-14)


def test_free_fall_under_a_constant_disturbance_is_exact():
    def dynamics(x, u, d):
        out = np.empty_like(x)
        out[0::2] = x[1::2]
        out[1::2] = u + d
        return out

    d = np.array([1.0, -2.0])
    run = ar.simulate_arena(dynamics, np.array([0.1, 0.3, -0.2, 0.0]),
                            lambda t: (np.zeros(2), np.zeros(2)), lambda t: d, 0.05, 1e-3, 4, 0.0, 0.0)
    t = run.t[:, None]
    assert np.allclose(run.x[:, 0::2], [0.1, -0.2] + [0.3, 0.0] * t + d * t**2 / 2, rtol=1e-12, atol=1e-15)
    assert np.all(run.u == 0.0)


# --- the arena of armbench against the reference ---------------------------------------------

TS = 1e-3
M = 8
H = TS / M
T_FINAL = 0.5
T_STEP = 0.2 + H / 4       # the disturbance's step between stage times, so none sits on it
D_STEP = 0.5               # N*m on joint 2
KP = (30.0, 2.0)           # about 28 rad/s on each joint of the paper's arm, damping 0.7
KD = (1.5, 0.1)
N_FILTER = 200.0           # 1/s, the PID's derivative filter (n Ts = 0.2)
ENCODER = 2.0 * math.pi / 2**14

#: ``[arena]`` tables, and the reference's names of the same settings.
CASES = {
    "sample_time": {},
    "delay": {"delay": 2},
    "encoder_difference": {"encoder_resolution": ENCODER, "velocity": "difference", "velocity_cutoff": 100.0},
    "lag_limits": {"actuator_tau": 2e-3, "du_max": 5e3, "u_max": 60.0},
    "lag_limits_binding": {"actuator_tau": 2e-3, "du_max": 20.0, "u_max": 0.3},
    "noise": {"noise_std": 1e-4, "velocity_noise_std": 1e-2, "noise_seed": 3},
    "all_difference": {"delay": 2, "encoder_resolution": ENCODER, "velocity": "difference",
                       "velocity_cutoff": 100.0, "actuator_tau": 2e-3, "du_max": 20.0, "u_max": 0.3,
                       "noise_std": [1e-4, 2e-4], "noise_seed": 3},
    "all_measured": {"delay": 2, "encoder_resolution": ENCODER, "actuator_tau": 2e-3, "du_max": 20.0,
                     "u_max": 0.3, "noise_std": 1e-4, "velocity_noise_std": 1e-2, "noise_seed": 3},
}
REFERENCE_NAMES = {"actuator_tau": "tau"}


@njit(cache=True, error_model="numpy", _nrt=False)
def velocity_pd_law(t, x, xd, ad, d, z, p, ref, dist, u, zout, sig):
    """``u_j = kp_j (q_dj - q_j) + kd_j (qdot_dj - qdot_j)`` on the state the law is handed;
    ``p = [kp_1, kd_1, kp_2, kd_2, ...]``."""
    for j in range(u.shape[0]):
        u[j] = p[2 * j] * (xd[2 * j] - x[2 * j]) + p[2 * j + 1] * (xd[2 * j + 1] - x[2 * j + 1])


@dataclass(frozen=True)
class VelocityPDSettings:
    """``kp``, ``kd`` per joint and ``sample_time`` (s, which the arena sets)."""

    kp: tuple[float, ...] = setting(1.0, per_joint=True, lo=0.0, doc="N*m/rad")
    kd: tuple[float, ...] = setting(0.0, per_joint=True, lo=0.0, doc="N*m*s/rad")
    sample_time: float = setting(0.0, lo=0.0, doc="s")


class VelocityPD(ab.ControllerBase):
    """A sampled PD on the measured positions and velocities, as a compiled law."""

    Settings = VelocityPDSettings

    def __init__(self, kp, kd, sample_time: float = 0.0, name: str = "velocity_pd") -> None:
        kp, kd = np.asarray(kp, dtype=float), np.asarray(kd, dtype=float)
        self.name, self.n_q, self.sample_time = name, kp.size, sample_time
        self._law = ab.CompiledLaw(velocity_pd_law, np.column_stack([kp, kd]).ravel(), n_q=kp.size)

    @classmethod
    def from_settings(cls, name, s, plant=None):
        return cls(s.kp, s.kd, s.sample_time, name=name)

    def compiled(self):
        return self._law

    def step(self, t, x, x_d, z):
        p = self._law.params
        e = np.asarray(x_d, dtype=float) - np.asarray(x, dtype=float)
        return p[0::2] * e[:, 0::2] + p[1::2] * e[:, 1::2], np.zeros((len(x), 0))


# registered by reference, as the built-ins are
register_controller("arena_reference_velocity_pd", "test_arena_reference:VelocityPD")

CONTROLLERS = {
    "pid": {"type": "pid", "joint1": {"kp": KP[0], "ki": 0.0, "kd": KD[0], "n": N_FILTER},
            "joint2": {"kp": KP[1], "ki": 0.0, "kd": KD[1], "n": N_FILTER}},
    "velocity_pd": {"type": "arena_reference_velocity_pd", "kp": list(KP), "kd": list(KD)},
}


def scenario(arena: dict, controller: dict) -> Scenario:
    return Scenario.from_dict({
        "t_final": T_FINAL,
        "x0": [0.0, 0.4, 0.0, 0.4],            # on the reference
        "integrator": {"method": "rk4", "step": H, "check": False},
        "reference": {"terms": [{"kind": "sinusoid", "amplitude": [0.2, 0.2], "omega": [2.0, 2.0],
                                 "phase": [0.0, 0.0]}]},
        "disturbance": {"terms": [{"kind": "step", "t_step": T_STEP, "after": [0.0, D_STEP]}]},
        "arena": {"sample_time": TS, **arena},
        "controllers": [controller],
    })


def reference(t):
    return 0.2 * np.sin(2.0 * t) * np.ones(2), 0.4 * np.cos(2.0 * t) * np.ones(2)


def disturbance(t):
    return np.array([0.0, D_STEP if t >= T_STEP else 0.0])


def both_runs(case: str, law: str):
    """armbench's run of the case, recorded at every step, and the reference's."""
    arena = CASES[case]
    sc = scenario(arena, CONTROLLERS[law])
    arm = sc.plant.build()
    ctrl = sc.controllers[0].build(arm)
    ours = ab.simulate(arm, ctrl, sc.reference.build(), sc.disturbance.build(), sc.t_final, x0=sc.x0,
                       integrator=sc.integrator.build(), record_dt=None)
    settings = {REFERENCE_NAMES.get(k, k): v for k, v in arena.items()}
    ref = ar.simulate_arena(ab.TwoLinkArm().dynamics, sc.x0, reference, disturbance, T_FINAL, TS, M, KP, KD,
                            n=N_FILTER if law == "pid" else None, **settings)
    return ours, ref, arena


def assert_close(ours, ref, what):
    scale = np.maximum(np.abs(ref).max(axis=0), 1e-12)
    worst = (np.abs(ours - ref) / scale).max(axis=0)
    assert np.all(worst <= 1e-9), f"{what}: worst relative difference per column {worst}"


@pytest.mark.slow
@pytest.mark.parametrize("law", list(CONTROLLERS))
@pytest.mark.parametrize("case", list(CASES))
def test_arena_matches_the_reference(case, law):
    ours, ref, arena = both_runs(case, law)
    assert ours.status == ab.Status.OK
    assert ours.t.shape == ref.t.shape and np.allclose(ours.t, ref.t, rtol=0.0, atol=1e-12)
    assert_close(ours.x, ref.x, "state")
    assert_close(ours.u[:-1], ref.u[:-1], "applied torque before t_final")
    if arena.get("u_max", math.inf) < 1.0:      # the binding limits do bind
        assert np.isclose(np.abs(ref.u).max(), arena["u_max"])
        settings = {REFERENCE_NAMES.get(k, k): v for k, v in arena.items() if k != "du_max"}
        free = ar.simulate_arena(ab.TwoLinkArm().dynamics, ref.x[0], reference, disturbance, T_FINAL, TS,
                                 M, KP, KD, n=N_FILTER if law == "pid" else None, **settings)
        assert np.abs(free.u - ref.u).max() > 1e-3


@pytest.mark.slow
@pytest.mark.parametrize("case", ["sample_time", "lag_limits"])
def test_torque_recorded_at_t_final_is_the_held_one(case):
    """At ``t_final`` no sample is taken: the torque there is ``u_a(t_final^-)``, the held
    command through the lag (``c + (a - c) exp(-Ts / tau)``; ``c`` without a lag)."""
    ours, ref, _ = both_runs(case, "pid")
    assert_close(ours.u[-1:], ref.u[-1:], "applied torque at t_final")
