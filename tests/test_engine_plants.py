"""The engine on any plant: the n-link arm against the two-link arm, references'
accelerations, the loop generator's checks and the plant/law compatibility errors."""

import math

import numpy as np
import pytest
from numba import njit

import armbench as ab
from armbench.controllers.base import CompiledLaw
from armbench.engine import loop as L
from armbench.engine.specialise import build_module
from armbench.plants.base import check_plant
from armbench.plants.planar_arm import PlanarArm
from armbench.signals import paper_disturbance, paper_reference, quintic, sinusoid

# the paper's arm as a planar arm (p1..p4 = 0.0398, 0.0026, -0.0015, 0.0081)
PAPER_AS_PLANAR = dict(masses=[1.0, 0.75], lengths=[0.2, 0.2], coms=[[0.08, 0.0], [-0.010, 0.054]],
                       inertias=[0.0034, 0.000338], viscous=[0.534684, 0.001],
                       coulomb=[0.81958, 0.002])


def three_link(**kw):
    d = dict(masses=[1.2, 0.8, 0.4], lengths=[0.3, 0.25, 0.15],
             coms=[[0.15, 0.0], [0.12, 0.01], [0.07, 0.0]], inertias=[0.009, 0.0042, 0.0008],
             viscous=[0.05, 0.04, 0.02], coulomb=[0.0, 0.0, 0.0], gravity=9.81)
    d.update(kw)
    return PlanarArm(**d)


def three_pid(**kw):
    g = (ab.PIDGains(400.0, 200.0, 40.0), ab.PIDGains(200.0, 100.0, 20.0), ab.PIDGains(60.0, 30.0, 6.0))
    return ab.PID(joints=g, **kw)


def test_the_two_link_arm_follows_the_plant_protocol():
    check_plant(ab.TwoLinkArm())
    check_plant(ab.TwoLinkArm(friction_eps=0.01))


@pytest.mark.parametrize("ctrl", [ab.PID(), ab.PID(sample_time=1e-3)], ids=["continuous", "sampled"])
def test_planar_arm_of_two_links_runs_as_the_paper_arm(ctrl):
    """The generic loop (plain xdot, no sin/cos hint) against the two-link loop: the same
    model by other arithmetic, so the same numbers to rounding."""
    integ = ab.RK4(1e-3, check=False)
    a = ab.simulate(ab.TwoLinkArm(), ctrl, t_final=2.0, integrator=integ)
    b = ab.simulate(PlanarArm(**PAPER_AS_PLANAR), ctrl, t_final=2.0, integrator=integ)
    assert a.status is b.status
    assert b.state_names == ("q1", "q1dot", "q2", "q2dot")
    np.testing.assert_allclose(b.x, a.x, rtol=1e-7, atol=1e-9)
    for k in ("IAE", "ITAE", "effort"):
        np.testing.assert_allclose(b.metrics[k], a.metrics[k], rtol=1e-7)


def test_three_link_arm_tracks_a_reference_per_joint():
    ref = quintic(start=[0.0, 0.0, 0.0], end=[0.8, -0.5, 0.3], t_start=0.2, duration=1.0)
    r = ab.simulate(three_link(), three_pid(), ref, ab.signals.zero(), 2.0, x0=np.zeros(6))
    assert r.status is ab.Status.OK
    assert r.x.shape[1] == 6 and r.u.shape[1] == 3 and len(r.metrics["IAE"]) == 6
    assert np.max(np.abs(r.e[-1, 0::2])) < 1e-2          # near the end point
    assert r.state_names[-1] == "q3dot" and r.input_names == ("u1", "u2", "u3")


@njit(cache=False, error_model="numpy", _nrt=False)
def _pd_law(t, x, xd, ad, d, z, p, ref, dist, u, zout, sig):
    """A PD law on three joints, ``p = [kp (3), kd (3), record]``; with ``record`` set it
    records the reference accelerations it is handed as its signals."""
    for j in range(u.shape[0]):
        u[j] = p[j] * (xd[2 * j] - x[2 * j]) + p[3 + j] * (xd[2 * j + 1] - x[2 * j + 1])
        if p[6] > 0.5:
            sig[j] = ad[j]


KP, KD = np.array([100.0, 50.0, 15.0]), np.array([8.0, 4.0, 1.0])


class _PyPD(ab.ControllerBase):
    name = "pd"

    def step(self, t, x, x_d, z):
        e = x_d - x
        return KP * e[:, 0::2] + KD * e[:, 1::2], z


class _CompiledPD(_PyPD):
    def compiled(self):
        return CompiledLaw(_pd_law, np.r_[KP, KD, 0.0], n_q=3)


@pytest.mark.parametrize("ts", [0.0, 1e-3])
def test_compiled_and_python_controllers_agree_on_three_links(ts):
    """One PD law, compiled and called from Python (continuous: every stage; sampled:
    held by the compiled loop): the two loops give the same run to rounding."""
    py, comp = _PyPD(), _CompiledPD()
    py.sample_time = comp.sample_time = ts
    ref = sinusoid(amplitude=[0.3, 0.2, 0.1], omega=[1.0, 2.0, 3.0])
    integ = ab.RK4(2e-4, check=False)
    a, b = (ab.simulate(three_link(), c, ref, ab.signals.zero(), 0.5, x0=np.zeros(6),
                        integrator=integ) for c in (py, comp))
    assert a.status is b.status is ab.Status.OK
    np.testing.assert_allclose(a.x, b.x, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(a.metrics["IAE"], b.metrics["IAE"], rtol=1e-9)
    ab.check_controller(py, plant=three_link())


def test_laws_see_the_reference_acceleration():
    class Probe(ab.ControllerBase):
        name = "probe"
        signal_names = ("a1", "a2", "a3")

        def compiled(self):        # no gains: the arm stays at rest, the law records ad
            return CompiledLaw(_pd_law, np.r_[np.zeros(6), 1.0], n_signals=3)

    ref = sinusoid(amplitude=[0.3, 0.2, 0.1], omega=[1.0, 2.0, 3.0]) + \
        quintic(start=0.0, end=1.0, t_start=0.1, duration=0.5)
    r = ab.simulate(three_link(), Probe(), ref, ab.signals.zero(), 1.0, x0=np.zeros(6),
                    integrator=ab.RK4(1e-3, check=False), record_dt=0.01)
    want = ref.second_derivative(r.t, 3)
    got = np.column_stack([r.signals[k] for k in ("a1", "a2", "a3")])
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
    # the closed forms: -a w^2 sin(w t) plus the quintic's 60 s (1 - s)(1 - 2 s) / T^2
    s = np.clip((r.t - 0.1) / 0.5, 0.0, 1.0)
    q = 60.0 * s * (1 - s) * (1 - 2 * s) / 0.25
    np.testing.assert_allclose(want[:, 1], -0.2 * 4.0 * np.sin(2.0 * r.t) + q, atol=1e-9)


def test_python_controllers_may_ask_for_the_reference_acceleration():
    seen = []

    class CT(ab.ControllerBase):
        name = "ct"

        def step(self, t, x, x_d, z, a_d=None):
            seen.append(np.array(a_d[0]))
            return np.zeros((x.shape[0], 2)), z

    ab.simulate(None, CT(), paper_reference(), ab.signals.zero(), 0.01,
                integrator=ab.RK4(1e-3, check=False))
    np.testing.assert_allclose(seen[0], [-math.sin(0.0), -math.cos(0.0)], atol=1e-15)


def test_a_law_for_two_joints_is_refused_on_three():
    with pytest.raises(ValueError, match="written for 2 joints; the plant has 3"):
        ab.simulate(three_link(), ab.PID(), x0=np.zeros(6), t_final=0.1)
    with pytest.raises(ValueError, match="reference: has terms for joint 3; the plant has 2"):
        ab.simulate(None, ab.PID(), sinusoid(amplitude=[1.0, 1.0, 1.0]), t_final=0.1)
    with pytest.raises(ValueError, match=r"x0: must have shape \(6,\)"):
        ab.simulate(three_link(), three_pid(), t_final=0.1, disturbance=ab.signals.zero(),
                    x0=[0.0, 0.0, 1.0, 0.0])


def test_scalar_signals_apply_to_every_joint():
    s = sinusoid(amplitude=0.5, omega=2.0)
    t = np.linspace(0, 1, 5)
    v = s(t, 3)
    assert v.shape == (5, 3) and np.all(v == v[:, :1])
    assert s.scale(1.0, 2.0, 3.0)(t, 3)[:, 2] == pytest.approx(3 * v[:, 0])


def test_generator_refuses_what_it_does_not_bind():
    def template(x):
        return UNBOUND_SIZE * x  # noqa: F821

    with pytest.raises(RuntimeError, match="uses UNBOUND_SIZE, which the generated module does not bind"):
        build_module("t", (template,), "template", {}, {}, "@njit\n")
    with pytest.raises(RuntimeError, match="_LAW is bound to nothing"):
        build_module("t", (L.apply_law,), "apply_law", {}, {"_LAW": None}, "@njit\n")
    with pytest.raises(RuntimeError, match="alias _XDOT names nothing_here"):
        build_module("t", (L.apply_law,), "apply_law", {}, {"_LAW": L}, "@njit\n",
                     {"_XDOT": "nothing_here"})


def test_generated_loops_hold_the_templates_unedited(tmp_path):
    import inspect
    import sys

    ab.simulate(three_link(), three_pid(), t_final=0.01, x0=np.zeros(6),
                disturbance=ab.signals.zero(), integrator=ab.RK4(1e-3, check=False))
    mods = [m for n, m in sys.modules.items() if n.startswith("armbench_gen_loop_pid_law")]
    assert mods
    text = inspect.getsource(mods[0])
    assert inspect.getsource(L.run_batch) in text and "NX = " in text


def test_per_arm_disturbances_on_three_links():
    arms = [three_link(), three_link(masses=[1.0, 0.9, 0.5])]
    d = [paper_disturbance(a, t_on=0.1, t_off=0.2).scale(0.01, 0.01) for a in (1.0, 2.0)]
    d = [ab.signals.Signal(x.terms) for x in d]
    br = ab.simulate_batch(arms, three_pid(), ab.signals.zero(), d, 0.3, x0=np.zeros(6),
                           integrator=ab.RK4(1e-3, check=False))
    assert [s.value for s in br.status] == ["ok", "ok"]
    assert br.d.shape[0] == 2 and br.d.shape[2] == 3


def test_a_term_on_every_joint_runs_as_one_per_joint():
    """A scalar reference on a three-link arm is the per-joint one, to the last bit."""
    integ = ab.RK4(1e-3, check=False)
    a, b = (ab.simulate(three_link(), three_pid(), ref, ab.signals.zero(), 0.3, x0=np.zeros(6),
                        integrator=integ)
            for ref in (sinusoid(amplitude=0.2, omega=3.0),
                        sinusoid(amplitude=[0.2] * 3, omega=[3.0] * 3)))
    assert np.array_equal(a.x, b.x) and np.array_equal(a.x_d, b.x_d)
    assert a.metrics == b.metrics
