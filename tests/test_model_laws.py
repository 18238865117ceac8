"""The model-based laws: computed torque, sliding mode and LQR, each cross-checked against
an independent computation (the plants' Python mass matrix and bias, closed-form error
dynamics, scipy and python-control), in the engine's loops, in scenarios and in checks."""

import math

import numpy as np
import pytest
import scipy.linalg

import armbench as ab
from armbench.config import ScenarioError
from armbench.controllers.computed_torque import ComputedTorque, ComputedTorqueSettings
from armbench.controllers.lqr import LQR, LQRSettings
from armbench.controllers.model_law import nominal_terms, without_friction
from armbench.controllers.sliding_mode import SlidingMode, SlidingModeSettings
from armbench.signals import constant, paper_reference, sinusoid, zero
from armbench.studies.run import run_scenario
from armbench.studies.scenario import Scenario, load_scenario

THREE = dict(masses=[1.0, 0.8, 0.4], lengths=[0.3, 0.25, 0.15],
             coms=[[0.15, 0.01], [0.12, -0.02], [0.07, 0.0]], inertias=[0.009, 0.004, 0.001],
             viscous=[0.2, 0.1, 0.05], coulomb=[0.3, 0.2, 0.1], gravity=9.81)


@pytest.fixture(scope="module")
def two():
    return ab.TwoLinkArm()


@pytest.fixture(scope="module")
def three():
    return ab.PlanarArm(**THREE)


def _on_reference(ref, n):
    return ref.state(np.array([0.0]), n)[0]


def _m_h(plant, x):
    """``M(q)`` and ``h(q, qdot)`` from the plants' own Python methods (not the laws' route)."""
    if isinstance(plant, ab.TwoLinkArm):
        m = plant.mass_matrix(x[:, 2])
        cq = np.einsum("bij,bj->bi", plant.coriolis_matrix(x), x[:, 1::2])
        return m, cq + plant.friction(x[:, 1::2])
    return plant.mass_matrix(x[:, 0::2]), plant.bias(x) + plant.friction(x[:, 1::2])


def _random(rng, b, n):
    return rng.normal(0, 1, (b, 2 * n)), rng.normal(0, 1, (b, 2 * n)), rng.normal(0, 2, (b, n))


# -- the shared nominal model ----------------------------------------------------------

@pytest.mark.parametrize("which", ["two", "three"])
def test_nominal_terms_are_the_plants_mass_matrix_and_bias(which, request, rng):
    plant = request.getfixturevalue(which)
    x = rng.normal(0, 1, (6, 2 * plant.n_q))
    m, h = nominal_terms(plant, x)
    m_ref, h_ref = _m_h(plant, x)
    assert np.allclose(m, m_ref, rtol=1e-10, atol=1e-13) and np.allclose(h, h_ref, rtol=1e-10, atol=1e-11)
    bare = without_friction(plant, coulomb=True, viscous=True)
    assert np.allclose(nominal_terms(bare, x)[1], h_ref - plant.friction(x[:, 1::2]), atol=1e-11)


# -- computed torque -------------------------------------------------------------------

@pytest.mark.parametrize("which", ["two", "three"])
def test_ct_torque_is_m_v_plus_h(which, request, rng):
    plant = request.getfixturevalue(which)
    n = plant.n_q
    kp, kd = np.linspace(300, 500, n), np.linspace(30, 50, n)
    x, xd, ad = _random(rng, 7, n)
    m, h = _m_h(plant, x)
    v = ad + kd * (xd[:, 1::2] - x[:, 1::2]) + kp * (xd[:, 0::2] - x[:, 0::2])
    u, z = ComputedTorque(plant, kp=kp, kd=kd).step(0.0, x, xd, np.zeros((7, 0)), a_d=ad)
    assert z.shape == (7, 0)
    assert np.allclose(u, np.einsum("bij,bj->bi", m, v) + h, rtol=1e-9, atol=1e-9)
    u0, _ = ComputedTorque(plant, kp=kp, kd=kd, friction_model=False).step(0.0, x, xd, z, a_d=ad)
    assert np.allclose(u0, np.einsum("bij,bj->bi", m, v) + h - plant.friction(x[:, 1::2]),
                       rtol=1e-9, atol=1e-9)


def test_ct_on_the_exact_model_tracks_to_integration_error(two):
    ref = paper_reference()
    r = ab.simulate(two, ComputedTorque(two), ref, zero(), 15.0, x0=_on_reference(ref, 2),
                    integrator=ab.RK4(1e-3, check=False))
    assert r.status is ab.Status.OK and np.max(np.abs(r.x - r.x_d)) < 1e-6


def test_ct_error_decays_as_the_closed_form_pd(two):
    """``e'' + kd e' + kp e = 0`` per joint: with ``kd^2 < 4 kp`` (joint 1, underdamped)
    and ``kd^2 = 4 kp`` (joint 2, critically damped)."""
    ref = paper_reference()
    e0, de0 = np.array([0.1, -0.2]), np.array([0.5, 1.0])
    x0 = _on_reference(ref, 2)
    x0[0::2] += e0
    x0[1::2] += de0
    kp, kd = np.array([400.0, 400.0]), np.array([16.0, 40.0])
    r = ab.simulate(two, ComputedTorque(two, kp=kp, kd=kd), ref, zero(), 1.0, x0=x0,
                    integrator=ab.RK4(5e-4, check=False))
    t, e = r.t, r.x - r.x_d
    # joint 1: zeta = 0.4, omega_n = 20
    s, w = kd[0] / 2, math.sqrt(kp[0] - kd[0] ** 2 / 4)
    e1 = np.exp(-s * t) * (e0[0] * np.cos(w * t) + (de0[0] + s * e0[0]) / w * np.sin(w * t))
    e2 = (e0[1] + (de0[1] + 20.0 * e0[1]) * t) * np.exp(-20.0 * t)
    de1 = np.exp(-s * t) * ((w * (de0[0] + s * e0[0]) / w - s * e0[0]) * np.cos(w * t)
                            - (s * (de0[0] + s * e0[0]) / w + w * e0[0]) * np.sin(w * t))
    b = de0[1] + 20.0 * e0[1]
    de2 = (b - 20.0 * (e0[1] + b * t)) * np.exp(-20.0 * t)
    for got, want in ((e[:, 0], e1), (e[:, 1], de1), (e[:, 2], e2), (e[:, 3], de2)):
        assert np.max(np.abs(got - want)) < 1e-6


def test_ct_on_a_three_link_arm_with_gravity_tracks(three):
    ref = sinusoid(amplitude=[0.5, 0.4, 0.3], omega=[1.0, 1.5, 2.0])
    r = ab.simulate(three, ComputedTorque(three), ref, zero(), 3.0, x0=_on_reference(ref, 3),
                    integrator=ab.RK4(1e-3, check=False))
    assert r.status is ab.Status.OK and np.max(np.abs(r.x - r.x_d)) < 1e-6


# -- sliding mode ----------------------------------------------------------------------

@pytest.mark.parametrize("which", ["two", "three"])
def test_smc_torque_is_the_formula(which, request, rng):
    plant = request.getfixturevalue(which)
    n = plant.n_q
    lam, k, phi = np.linspace(10, 20, n), np.linspace(50, 80, n), np.linspace(0.2, 0.6, n)
    x, xd, ad = _random(rng, 9, n)
    e, de = x[:, 0::2] - xd[:, 0::2], x[:, 1::2] - xd[:, 1::2]
    s = de + lam * e
    m, h = _m_h(plant, x)
    v = ad - lam * de - k * np.clip(s / phi, -1, 1)
    c = SlidingMode(plant, lam=lam, k=k, phi=phi)
    z = np.zeros((9, 0))
    u, _ = c.step(0.0, x, xd, z, a_d=ad)
    assert np.allclose(u, np.einsum("bij,bj->bi", m, v) + h, rtol=1e-9, atol=1e-9)
    assert np.allclose(c.signals(0.0, x, xd, z, a_d=ad), s, rtol=1e-14, atol=1e-14)
    assert c.signal_names == tuple(f"s{j + 1}" for j in range(n))


def test_smc_reaches_the_layer_and_s_follows_its_closed_form(two):
    """Exact model: ``s' = -k sat(s / phi)``: down at ``k`` until ``|s| = phi``, then
    ``phi exp(-(k / phi) (t - t1))``."""
    ref = paper_reference()
    lam, k, phi = np.array([20.0, 10.0]), np.array([100.0, 50.0]), np.array([0.5, 0.2])
    x0 = _on_reference(ref, 2)
    x0[[0, 1, 2, 3]] += [0.05, 1.0, -0.02, -0.6]
    s0 = np.array([1.0 + 20 * 0.05, -0.6 - 10 * 0.02])
    r = ab.simulate(two, SlidingMode(two, lam=lam, k=k, phi=phi), ref, zero(), 0.5, x0=x0,
                    integrator=ab.RK4(1e-4, check=False), record_dt=None)
    assert r.status is ab.Status.OK
    t = r.t
    for j in range(2):
        s = r.signals[f"s{j + 1}"]
        t1 = (abs(s0[j]) - phi[j]) / k[j]
        ref_s = np.where(t < t1, s0[j] - np.sign(s0[j]) * k[j] * t,
                         np.sign(s0[j]) * phi[j] * np.exp(-(k[j] / phi[j]) * np.maximum(t - t1, 0)))
        assert abs(s[0] - s0[j]) < 1e-12
        assert np.max(np.abs(s - ref_s)) < 1e-6
        assert np.all(np.abs(s[t > t1 + 1e-3]) <= phi[j])
    e = np.abs((r.x - r.x_d)[:, 0::2])[t > 0.3]        # s -> 0, so e -> 0 at the rate lam
    assert np.all(np.diff(e, axis=0) < 0) and np.all(e[-1] < 1e-3)


def test_smc_keeps_the_boundary_layer_bound_under_a_bounded_mismatch(two):
    """A disturbance the law does not know, ``|M^-1 d| <= D < k``: ``|s|`` ends within
    ``phi D / k`` and ``|e|`` within :meth:`SlidingMode.ultimate_bound`."""
    c = SlidingMode(two, lam=10.0, k=100.0, phi=0.5)
    minv = np.linalg.inv(two.mass_matrix(np.linspace(-math.pi, math.pi, 721)))
    amp = np.array([0.05, 0.05])
    D = np.max(np.abs(minv) @ amp)     # a bound on |M^-1 d| over every q2
    assert D < 100.0
    ref = paper_reference()
    r = ab.simulate(two, c, ref, sinusoid(amp, [7.0, 11.0]), 4.0, x0=_on_reference(ref, 2),
                    integrator=ab.RK4(1e-3, check=False))
    late = r.t > 1.0
    s = np.column_stack([r.signals["s1"], r.signals["s2"]])[late]
    assert np.max(np.abs(s)) <= 0.5 * D / 100.0 * 1.001
    assert np.all(np.max(np.abs((r.x - r.x_d)[late][:, 0::2]), axis=0) <= c.ultimate_bound(D))
    assert np.all(c.ultimate_bound(200.0) == np.inf)


# -- LQR -------------------------------------------------------------------------------

def test_lqr_gain_is_the_riccati_gain_and_control_lqr(two):
    import control

    c = LQR(two, q=[500.0, 1e-3, 200.0, 1e-4], r=[1.0, 2.0], q_op=[0.0, 0.7])
    d = c.fixed
    exact = ab.jacobian(two, d.x_op, d.u_op)           # the plant's exact Jacobian
    assert np.allclose(d.A, exact.A, rtol=1e-7, atol=1e-7) and np.allclose(d.B, exact.B, rtol=1e-12)
    Q, R = np.diag(c.q), np.diag(c.r)
    P = scipy.linalg.solve_continuous_are(d.A, d.B, Q, R)
    assert np.allclose(d.K, np.linalg.solve(R, d.B.T @ P), rtol=1e-10, atol=1e-12)
    K, _, _ = control.lqr(d.A, d.B, Q, R)
    assert np.allclose(d.K, K, rtol=1e-8, atol=1e-10)
    assert np.max(np.linalg.eigvals(d.A - d.B @ d.K).real) < 0
    assert np.array_equal(d.u_op, [0.0, 0.0])           # a horizontal arm at rest needs none


def test_lqr_on_a_three_link_arm_holds_it_against_gravity(three, rng):
    c = LQR(three, q_op=[0.3, -0.5, 0.8])
    d = c.fixed
    assert np.allclose(three.dynamics(d.x_op, d.u_op), 0.0, atol=1e-10)
    assert np.allclose(d.u_op, three.bias(d.x_op), rtol=1e-10)      # gravity at rest
    assert np.max(np.linalg.eigvals(d.A - d.B @ d.K).real) < 0
    # the design model's A: the plant's dynamics without Coulomb friction, differentiated
    model = without_friction(three, coulomb=True)
    dx = 1e-5 * np.eye(6)[2]
    col = (model.dynamics(d.x_op + dx, d.u_op) - model.dynamics(d.x_op - dx, d.u_op)) / 2e-5
    assert np.allclose(d.A[:, 2], col, rtol=1e-6, atol=1e-6)
    damping = -np.linalg.solve(three.mass_matrix(d.x_op[0::2]), np.diag(THREE["viscous"]))
    assert np.allclose(d.A[1::2, 1::2], damping, rtol=1e-6, atol=1e-6)   # Coriolis: none at rest
    # regulation where Coulomb friction (which LQR leaves to the feedback) cannot stick the arm
    smooth = ab.PlanarArm(**{**THREE, "coulomb": [0.0, 0.0, 0.0]})
    x0 = d.x_op + np.array([0.05, 0, -0.05, 0, 0.05, 0])
    r = ab.simulate(smooth, LQR(smooth, q_op=[0.3, -0.5, 0.8]), constant(d.x_op[0::2].tolist()),
                    zero(), 3.0, x0=x0, integrator=ab.RK4(1e-3, check=False))
    assert r.status is ab.Status.OK and np.max(np.abs(r.x[-1] - d.x_op)) < 1e-3


def _law_gain(c, x):
    """The compiled law's ``K`` at the state ``x`` (feedforward off: ``u`` is affine in ``x_d``)."""
    nx = x.size
    xd = np.vstack([x, x + np.eye(nx)])
    u, _ = c.step(0.0, np.tile(x, (nx + 1, 1)), xd, np.zeros((nx + 1, 0)))
    return (u[1:] - u[0]).T, u[0]


def test_lqr_schedule_equals_the_fixed_designs_at_grid_points_and_interpolates(two):
    kw = dict(q=[800.0, 0.0, 300.0, 0.0], r=[1.0, 0.5])
    s = LQR(two, schedule="q2", n_grid=13, feedforward=False, **kw)
    assert s.angles[0] == -math.pi and s.angles[-1] == math.pi
    for i in (0, 3, 6, 12):
        fixed = LQR(two, q_op=[0.4, s.angles[i]], **kw)      # q1 does not enter the model
        assert np.allclose(s.k_table[i], fixed.fixed.K, rtol=1e-9, atol=1e-9)
        x = np.array([1.3, 0.2, s.angles[i], -0.1])
        K, u0 = _law_gain(s, x)
        assert np.allclose(K, fixed.fixed.K, rtol=1e-9, atol=1e-7) and np.allclose(u0, 0.0)
    a = 0.5 * (s.angles[4] + s.angles[5])
    K, _ = _law_gain(s, np.array([0.0, 0.0, a, 0.0]))
    assert np.allclose(K, 0.5 * (s.k_table[4] + s.k_table[5]), rtol=1e-9, atol=1e-7)
    assert np.allclose(K, s.gain(a)[0], rtol=1e-12, atol=1e-9)
    wrapped, _ = _law_gain(s, np.array([0.0, 0.0, a + 4 * math.pi, 0.0]))   # wrapped to [-pi, pi]
    assert np.allclose(wrapped, K, rtol=1e-9, atol=1e-7)
    assert not np.allclose(s.k_table[0], s.k_table[3], rtol=1e-3)          # it does schedule


def test_lqr_feedforward_is_the_nominal_inverse_dynamics(two, three, rng):
    for plant in (two, three):
        n = plant.n_q
        c = LQR(plant)
        xd = rng.normal(0, 1, (5, 2 * n))
        ad = rng.normal(0, 1, (5, n))
        u, _ = c.step(0.0, xd, xd, np.zeros((5, 0)), a_d=ad)
        m, h = _m_h(plant, xd)
        assert np.allclose(u, np.einsum("bij,bj->bi", m, ad) + h, rtol=1e-9, atol=1e-9)


def test_lqr_tracks_the_paper_reference_without_disturbance(two):
    for c in (LQR(two), LQR(two, schedule="q2")):
        r = ab.simulate(two, c, paper_reference(), zero(), 15.0, integrator=ab.RK4(5e-4, check=False))
        assert r.status is ab.Status.OK
        assert max(r.metrics["IAE"][0::2]) < 0.01 and np.max(np.abs((r.x - r.x_d)[r.t > 2])) < 1e-3


@pytest.mark.slow
def test_lqr_on_the_paper_arm_converges_under_the_default_integrator(two):
    r = ab.simulate(two, LQR(two, schedule="q2"), paper_reference(), zero(), 15.0)
    assert r.status is ab.Status.OK and max(r.metrics["IAE"][0::2]) < 0.01


def test_lqr_refuses_a_model_it_cannot_linearise(two):
    class MyArm(ab.TwoLinkArm):           # armbench does not know how to remove its friction
        pass

    with pytest.raises(ValueError, match="not smooth at rest"):
        LQR(MyArm())
    smooth = MyArm(ab.TwoLinkParams(fc1=0.0, fc2=0.0))
    assert np.allclose(LQR(smooth).fixed.K, LQR(two).fixed.K, rtol=1e-7)
    with pytest.raises(ValueError, match="no stabilising LQR solution"):
        LQR(two, q=[1.0, 0.0, 0.0, 0.0])


# -- the protocol, scenarios and settings ----------------------------------------------

@pytest.mark.parametrize("cls", [ComputedTorque, SlidingMode, LQR])
def test_each_law_passes_check_controller(cls, two, three):
    for plant in (two, three):
        c = cls(plant)
        ab.check_controller(c, plant=plant)
        law = c.compiled()
        assert law.n_q == plant.n_q and sum(n for _, n in law.layout) == law.params.size
        assert np.array_equal(law.param("nominal"), plant.packed)


TOML = """name = "laws"
t_final = 1.0
{x0}
[integrator]
method = "rk4"
step = 1e-3
check = false
{plant}
[[reference.terms]]
kind = "sinusoid"
amplitude = {amp}
[[controllers]]
name = "ct"
type = "computed_torque"
kp = {kp}
friction_model = false
[[controllers]]
name = "smc"
type = "sliding_mode"
phi = 0.5
sample_time = 0.002
[[controllers]]
name = "lqr"
type = "lqr"
q = [2000.0, 0.0]
schedule = "q2"
n_grid = 19
"""


@pytest.mark.parametrize("n", [2, 3])
def test_each_type_runs_through_a_scenario(tmp_path, n):
    plant = "" if n == 2 else "[plant]\ntype = \"planar_arm\"\n" + "".join(
        f"{k} = {v!r}\n" for k, v in THREE.items())
    (tmp_path / "s.toml").write_text(TOML.format(
        x0="x0 = [0.0, 1.0, 0.0, 0.0]" if n == 2 else "", plant=plant.replace("'", '"'),
        amp=[0.5] * n, kp=[300.0 + 50 * j for j in range(n)]))
    sc = load_scenario(tmp_path / "s.toml")
    ct, smc, lqr = (spec.settings for spec in sc.controllers)
    assert ct.kp == tuple(300.0 + 50 * j for j in range(n)) and ct.friction_model is False
    assert smc.phi == (0.5,) * n and lqr.q == (2000.0, 0.0) * n and lqr.schedule_joint == 2
    assert Scenario.from_dict(sc.to_dict()).to_dict() == sc.to_dict()
    res = run_scenario(sc)
    for name in ("ct", "smc", "lqr"):
        assert res[name].status is ab.Status.OK, name
        assert max(res[name].metrics["IAE"]) < 0.5, (name, res[name].metrics["IAE"])


@pytest.mark.parametrize("table, msg", [
    ({"type": "computed_torque", "kp": -1.0}, r"controllers\[0\].kp: must be > 0, got -1"),
    ({"type": "computed_torque", "kd": [40.0]}, r"controllers\[0\].kd: must be a list of 2 numbers"),
    ({"type": "computed_torque", "friction_model": "yes"},
     r"controllers\[0\].friction_model: must be true or false"),
    ({"type": "sliding_mode", "phi": 0.0}, r"controllers\[0\].phi: must be > 0"),
    ({"type": "sliding_mode", "k": [10.0, -1.0]}, r"controllers\[0\].k\[1\]: must be > 0"),
    ({"type": "lqr", "q": [1.0, 2.0, 3.0]}, r"controllers\[0\].q: must be a \[position, rate\] pair"),
    ({"type": "lqr", "q": [1.0, -2.0]}, r"controllers\[0\].q\[1\]: must be >= 0"),
    ({"type": "lqr", "r": 0.0}, r"controllers\[0\].r: must be > 0"),
    ({"type": "lqr", "schedule": "q3"}, r"controllers\[0\].schedule: must be one of 'fixed', 'q2'"),
    ({"type": "lqr", "schedule_joint": 3}, r"controllers\[0\].schedule_joint: must be a joint"),
    ({"type": "lqr", "n_grid": 2}, r"controllers\[0\].n_grid: must be an integer in \[3, 3601\]"),
    ({"type": "lqr", "feedforward": 1}, r"controllers\[0\].feedforward: must be true or false"),
    ({"type": "lqr", "gain": 1.0}, r"controllers\[0\].gain: unknown key"),
])
def test_bad_settings_are_one_line_errors_naming_the_field(table, msg):
    with pytest.raises(ScenarioError, match=msg) as exc:
        Scenario.from_dict({"controllers": [table]})
    assert "\n" not in str(exc.value)


def test_settings_defaults_are_the_constructors(two):
    assert ComputedTorque(two).compiled().params.tolist() == \
        ComputedTorque.from_settings("c", ComputedTorqueSettings(), two).compiled().params.tolist()
    assert SlidingMode(two).compiled().params.tolist() == \
        SlidingMode.from_settings("s", SlidingModeSettings(), two).compiled().params.tolist()
    assert np.array_equal(LQR(two).compiled().params,
                          LQR.from_settings("l", LQRSettings(), two).compiled().params)
    with pytest.raises(ScenarioError, match="friction_model"):
        Scenario.from_dict({"controllers": [{"type": "computed_torque", "friction_model": False}]}) \
            .controllers[0].build(type("P", (ab.TwoLinkArm,), {})())
