"""Offset-free MPC (input-disturbance observer) and the LTV MPC type."""

import math

import cvxpy as cp
import numpy as np
import pytest
import scipy.linalg

import armbench
from armbench import RK4, Status, TwoLinkArm, check_controller, jacobian, simulate
from armbench.config import ScenarioError
from armbench.controllers.mpc import LTVMPC, MPC, LTVMPCSettings, ltv_gain_check
from armbench.controllers.offset_free import OffsetFreeMPC, OffsetFreeMPCSettings
from armbench.registry import controller_type
from armbench.signals import constant, paper_reference, sinusoid
from armbench.studies.run import run_scenario

D_TRUE = np.array([30.0, -20.0])
X_SET = np.array([0.0, 0.0, 1.0, 0.0])          # the set point held (and the initial state)


def _law(ctrl, t, x, z, d=None, ref=None):
    """One evaluation of the compiled law for one arm: ``(u, z_next, signals)``."""
    u, zo, sig = ctrl._run(t, np.asarray(x, float)[None], np.zeros((1, 4)), np.asarray(z)[None],
                           d=None if d is None else np.asarray(d, float)[None],
                           ref=None if ref is None else ref.program)
    return u[0], zo[0], sig[0]


def _model(ctrl, x):
    """``(Ad, Bd, Ed, cd)`` of the model ``ctrl`` predicts with at ``x``."""
    if ctrl.model_name == "jacobian":
        d = ctrl.discrete_model
        return d.A, d.B, d.E, ctrl.x_op - d.A @ ctrl.x_op
    return ltv_gain_check([x[0], 0.0, x[2], 0.0], [0.0, 0.0], ctrl.plant, ctrl.sample_time)


@pytest.mark.parametrize("model", ["jacobian", "ltv_rest"])
def test_observer_is_exact_on_the_linear_model(model):
    """Plant = the controller's own model with a constant input disturbance: the estimate's
    error shrinks by exactly ``1 - L`` per sample and ends at d."""
    gain = np.array([0.5, 0.3])
    x_set = np.array([0.0, 0.0, math.pi / 2, 0.0]) if model == "jacobian" else X_SET
    ctrl = OffsetFreeMPC(model=model, observer_gain=gain)
    ref = constant([x_set[0], x_set[2]])
    x, z = x_set.copy(), ctrl.compiled().z0.copy()
    errs = []
    for k in range(300):
        u, z, sig = _law(ctrl, k * ctrl.sample_time, x, z, ref=ref)
        errs.append(sig - D_TRUE)
        Ad, Bd, Ed, cd = _model(ctrl, x)
        x = Ad @ x + Bd @ u + Ed @ D_TRUE + cd
    errs = np.array(errs)
    assert np.allclose(errs[0], -D_TRUE)                 # no estimate before a prediction
    ratio = errs[1:20] / errs[:19]
    assert np.allclose(ratio, 1 - gain, rtol=1e-6, atol=0)
    assert np.allclose(z[3:5], D_TRUE, rtol=1e-10, atol=0)
    assert np.abs(x - x_set).max() < 1e-10              # and the set point is held exactly


def _hold(ctrl, t_final=3.0):
    r = simulate(None, ctrl, reference=constant([X_SET[0], X_SET[2]]), disturbance=constant(D_TRUE),
                 t_final=t_final, x0=X_SET, integrator=RK4(1e-4, check=False), record_dt=1e-3)
    assert r.status is Status.OK
    tail = r.t > t_final - 0.5
    return r, np.abs(r.x[tail] - r.x_d[tail])[:, [0, 2]].max(0)


def test_offset_free_on_the_arm_removes_the_offset_plain_mpc_keeps():
    of, e_of = _hold(OffsetFreeMPC())
    for k in ("d_hat1", "d_hat2"):
        tail = of.signals[k][of.t > 2.5]
        assert np.allclose(tail, D_TRUE[int(k[-1]) - 1], rtol=1e-3, atol=0), k
    assert np.all(e_of < 1e-4)
    _, e_mpc = _hold(LTVMPC(disturbance="none"))
    assert np.all(e_mpc > 1e-2)                          # about 0.033 rad and 0.030 rad
    _, e_none = _hold(OffsetFreeMPC(target="none"))      # r pulls u towards 0: a smaller offset
    assert e_none[0] > 1e-3 and np.all(e_none < e_mpc)


@pytest.mark.parametrize("model", ["jacobian", "ltv_rest"])
def test_fixed_estimate_equals_mpc_with_the_measured_disturbance(model):
    kw = dict(model=model, q=(50.0, 0.5, 80.0, 0.2), r=(0.3, 0.7), sample_time=0.01)
    of = OffsetFreeMPC(target="none", **kw)
    mpc = MPC(disturbance="measured", **kw)
    free = MPC(disturbance="none", **kw)
    rest = OffsetFreeMPC(target="rest", **kw)
    ref = paper_reference()
    rng = np.random.default_rng(3)
    for _ in range(4):
        x = rng.normal(0, 0.5, 4) + (of.x_op if model == "jacobian" else 0.0)
        t = rng.uniform(0, 10)
        z = of.compiled().z0.copy()
        z[3:5] = D_TRUE                                  # d_hat = d, no update at this sample
        u_of, z_next, sig = _law(of, t, x, z, ref=ref)
        u_mpc, _, _ = _law(mpc, t, x, np.zeros(2), d=D_TRUE, ref=ref)
        assert np.allclose(u_of, u_mpc, rtol=1e-9, atol=1e-9)
        assert np.array_equal(z_next[3:5], D_TRUE) and np.array_equal(sig, D_TRUE)
        # with the input target: the move without d, less d_hat (E = B for these models)
        u_rest, _, _ = _law(rest, t, x, z, ref=ref)
        u_free, _, _ = _law(free, t, x, np.zeros(2), ref=ref)
        assert np.allclose(u_rest, u_free - D_TRUE, rtol=1e-9, atol=1e-9)


def _cvxpy_first_move(arm, x, R, q, r, ts, np_, nc):
    """The ltv_rest QP built independently: the Jacobian at rest at the current angles,
    the affine term from the plant's dynamics, scipy's matrix exponential, cvxpy."""
    xl = np.array([x[0], 0.0, x[2], 0.0])
    lin = jacobian(arm, xl)
    c = arm.dynamics(xl[None], np.zeros((1, 2)), np.zeros((1, 2)))[0] - lin.A @ xl
    aug = np.zeros((7, 7))
    aug[:4, :4], aug[:4, 4:6], aug[:4, 6] = lin.A, lin.B, c
    ex = scipy.linalg.expm(aug * ts)
    Ad, Bd, cd = ex[:4, :4], ex[:4, 4:6], ex[:4, 6]
    U = cp.Variable((nc, 2))
    cost, xk = 0, x
    for i in range(np_):
        ui = U[min(i, nc - 1)]
        xk = Ad @ xk + Bd @ ui + cd
        cost += cp.sum(cp.multiply(q, cp.square(xk - R[4 * i:4 * i + 4])))
        cost += cp.sum(cp.multiply(r, cp.square(ui)))
    cp.Problem(cp.Minimize(cost)).solve(solver=cp.CLARABEL, tol_gap_abs=1e-12, tol_gap_rel=1e-12,
                                        tol_feas=1e-12)
    return U.value[0]


@pytest.mark.parametrize("q, r, ts, nc", [((50.0, 0.5, 80.0, 0.2), (0.3, 0.7), 0.01, 8),
                                          ((1e6, 0.0, 1e6, 0.0), (1.0, 1.0), 0.001, 8),
                                          ((1e3, 1.0, 1e3, 1.0), (1.0, 2.0), 0.005, 3)])
def test_ltv_rest_first_move_equals_independent_qp(q, r, ts, nc):
    arm = TwoLinkArm()
    ref = sinusoid([0.7, -0.4], [1.3, 2.0], [0.2, 1.0], [0.1, 1.2])
    ltv = LTVMPC(q=q, r=r, sample_time=ts, control_horizon=nc)
    of = OffsetFreeMPC(q=q, r=r, sample_time=ts, control_horizon=nc, target="none")
    ltv.bind(ref, None)
    rng = np.random.default_rng(7)
    for _ in range(3):
        x = rng.normal(0, 0.6, 4)
        t = rng.uniform(0, 5)
        R, _ = ltv.horizon_signals(t)
        want = _cvxpy_first_move(arm, x, R, np.array(q), np.array(r), ts, ltv.np_, nc)
        tol = dict(rtol=1e-6, atol=1e-6 * max(1.0, np.abs(want).max()))
        assert np.allclose(_law(ltv, t, x, np.zeros(2), ref=ref)[0], want, **tol)
        assert np.allclose(_law(of, t, x, of.compiled().z0, ref=ref)[0], want, **tol)


@pytest.mark.slow
def test_ltv_mpc_on_the_paper_scenario():
    r = simulate(None, LTVMPC())
    iae = r.metrics["IAE"]
    assert r.status is Status.OK, r.status
    assert iae[0] + iae[2] < 1.0                     # measured: 0.418 + 0.535


@pytest.mark.slow
def test_offset_free_mpc_on_the_paper_scenario():
    r = simulate(None, OffsetFreeMPC())
    iae = r.metrics["IAE"]
    assert r.status is Status.OK, r.status
    assert iae[0] + iae[2] < 0.1                     # measured: 0.0101 + 0.0131


def test_ltv_mpc_defaults_and_settings():
    s = LTVMPCSettings()
    assert (s.model, s.sample_time, s.q, s.r) == ("ltv_rest", 0.001, (1e6, 0.0, 1e6, 0.0), (1.0, 1.0))
    c = LTVMPC()
    assert (c.model_name, c.sample_time, c.name) == ("ltv_rest", 0.001, "ltv_mpc")
    assert np.array_equal(c.compiled().params,
                          MPC(model="ltv_rest", sample_time=0.001, q=(1e6, 0, 1e6, 0),
                              name="ltv_mpc").compiled().params)
    with pytest.raises(ValueError, match="ltv_mpc.model: must be one of ltv, ltv_rest"):
        LTVMPC(model="jacobian")
    with pytest.raises(ValueError, match="QP torque limits"):
        LTVMPC(u_max=(10.0, 10.0))


@pytest.mark.parametrize("type_name, cls", [("ltv_mpc", LTVMPC), ("offset_free_mpc", OffsetFreeMPC),
                                            ("mpc", MPC)])
def test_registry_types_build_from_settings(type_name, cls):
    kind = controller_type("type", type_name)
    assert kind is cls
    arm = TwoLinkArm()
    ctrl = kind.from_settings("c", kind.Settings(), arm)
    assert isinstance(ctrl, cls) and ctrl.name == "c" and ctrl.plant is arm
    check_controller(ctrl, plant=arm)
    with pytest.raises(ScenarioError, match=f"type '{type_name}' designs on the two-link arm"):
        kind.from_settings("c", kind.Settings(), object())


@pytest.mark.parametrize("model", ["jacobian", "ltv", "ltv_rest"])
def test_check_controller(model):
    arm = TwoLinkArm()
    check_controller(OffsetFreeMPC(model=model, plant=arm), plant=arm)
    if model != "jacobian":
        check_controller(LTVMPC(model=model, plant=arm), plant=arm)


SCENARIO = """
name = "observers"
t_final = 0.5
[integrator]
method = "rk4"
step = 1e-4
check = false
[[disturbance.terms]]
kind = "constant"
value = [30.0, -20.0]
[[controllers]]
name = "of"
type = "offset_free_mpc"
{of}
[[controllers]]
name = "ltv"
type = "ltv_mpc"
{ltv}
"""


def _scenario(tmp_path, of="", ltv=""):
    p = tmp_path / "s.toml"
    p.write_text(SCENARIO.format(of=of, ltv=ltv))
    return armbench.load_scenario(p)


def test_scenario_types_load_and_run(tmp_path):
    sc = _scenario(tmp_path, of='observer_gain = [0.8, 0.4]\nmodel = "ltv"', ltv="horizon = 12")
    of, ltv = (c.build(sc.plant.build()) for c in sc.controllers)
    assert isinstance(of, OffsetFreeMPC) and of.model_name == "ltv"
    assert np.array_equal(of.observer_gain, [0.8, 0.4])
    assert isinstance(ltv, LTVMPC) and ltv.np_ == 12 and ltv.model_name == "ltv_rest"
    assert sc.to_dict()["controllers"][0]["observer_gain"] == [0.8, 0.4]
    res = run_scenario(sc)
    assert set(res) == {"of", "ltv"}
    assert all(r.status is Status.OK for r in res.values())
    assert np.allclose(res["of"].signals["d_hat1"][-1], 30.0, rtol=1e-2)


@pytest.mark.parametrize("of, ltv, match", [
    ("observer_gain = [2.0, 0.5]", "", r"controllers\[0\]\.observer_gain\[0\]: must be <= 1"),
    ('model = "paper"', "", r"controllers\[0\]\.model: must be one of"),
    ('target = "zero"', "", r"controllers\[0\]\.target: must be one of"),
    ("control_horizon = 20", "", r"controllers\[0\]\.control_horizon: must be <= horizon"),
    ("disturbance = \"measured\"", "", r"controllers\[0\]\.disturbance: unknown key"),
    ("", 'model = "jacobian"', r"controllers\[1\]\.model: must be one of 'ltv', 'ltv_rest'"),
    ("", "u_max = [50.0, 50.0]", r"controllers\[1\]\.u_max: QP torque limits need model"),
    ("", "q = [1.0, 2.0]", r"controllers\[1\]\.q: must"),
])
def test_bad_settings_name_the_field(tmp_path, of, ltv, match):
    with pytest.raises(ScenarioError, match=match) as info:
        _scenario(tmp_path, of=of, ltv=ltv)
    assert "\n" not in str(info.value)


def test_settings_dataclasses_mirror_constructors():
    import inspect

    for cls, st in ((OffsetFreeMPC, OffsetFreeMPCSettings), (LTVMPC, LTVMPCSettings)):
        sig = inspect.signature(cls.__init__).parameters
        for f in st.__dataclass_fields__.values():
            assert sig[f.name].default == f.default, (cls.__name__, f.name)


def test_arena_saturation_works_with_every_model():
    """The arena's actuator limit saturates every model's torque at the plant's input; the
    offset-free MPC is handed the limit and predicts with the saturated torque (without it,
    the shortfall winds the estimate up: IAE(e3) about 18 instead of 0.08 here)."""
    from armbench.studies.scenario import Scenario

    limit = np.array([20.0, 5.0])
    sc = Scenario.from_dict({
        "t_final": 1.0, "integrator": {"method": "rk4", "step": 1e-4, "check": False},
        "arena": {"u_max": limit.tolist()},
        "controllers": [{"name": "rest", "type": "ltv_mpc"},
                        {"name": "ltv", "type": "ltv_mpc", "model": "ltv"},
                        {"name": "of", "type": "offset_free_mpc"}]})
    assert sc.controllers[2].settings.u_max == tuple(limit)
    res = run_scenario(sc)
    for name, r in res.items():
        assert r.status is Status.OK, name
        assert np.all(np.abs(r.u) <= limit + 1e-12) and np.allclose(np.abs(r.u).max(0), limit), name
    assert res["of"].metrics["IAE"][2] < 0.2
