"""MPC: closed form against an independent QP solve, move blocking, constraints, status."""

import math

import cvxpy as cp
import numpy as np
import pytest

from armbench import RK4, Status, discretize, jacobian, simulate
from armbench.controllers.mpc import MPC
from armbench.signals import paper_disturbance, paper_reference


def _cvxpy_moves(mpc: MPC, x, R, D, u_max=None):
    """The same problem written from the definitions: simulate the model step by step."""
    d = mpc.discrete_model
    x_ref = np.zeros(4) if mpc.model_name == "paper" else mpc.x_op
    U = cp.Variable((mpc.nc, 2))
    cost = 0
    xk = x
    cons = []
    for i in range(mpc.np_):
        ui = U[min(i, mpc.nc - 1)]
        xk = x_ref + d.A @ (xk - x_ref) + d.B @ ui + d.E @ D[2 * i:2 * i + 2]
        err = xk - R[4 * i:4 * i + 4]
        cost += cp.sum(cp.multiply(mpc.q, cp.square(err))) + cp.sum(cp.multiply(mpc.r, cp.square(ui)))
    if u_max is not None:
        cons = [cp.abs(U[:, j]) <= u_max[j] for j in range(2)]
    cp.Problem(cp.Minimize(cost), cons).solve(solver=cp.CLARABEL, tol_gap_abs=1e-12,
                                               tol_gap_rel=1e-12, tol_feas=1e-12)
    return U.value.ravel()


@pytest.mark.parametrize("model, nc", [("jacobian", 8), ("jacobian", 3), ("paper", 8), ("jacobian", 10)])
def test_closed_form_equals_qp(model, nc):
    mpc = MPC(model=model, control_horizon=nc, q=(50.0, 0.5, 80.0, 0.2), r=(0.3, 0.7))
    rng = np.random.default_rng(nc)
    for _ in range(4):
        x = rng.normal(0, 0.5, 4) + (mpc.x_op if model != "paper" else 0)
        R = rng.normal(0, 0.5, 4 * mpc.np_)
        D = rng.normal(0, 2.0, 2 * mpc.np_)
        ours = mpc.moves(x, R, D)
        ref = _cvxpy_moves(mpc, x, R, D)
        assert np.allclose(ours, ref, rtol=1e-6, atol=1e-6 * max(1, np.abs(ref).max()))


def test_compiled_law_matches_closed_form():
    mpc = MPC(disturbance="preview", q=(50.0, 0.5, 80.0, 0.2), r=(0.3, 0.7))
    mpc.bind(paper_reference(), paper_disturbance())
    x = np.array([[0.1, -0.2, 1.4, 0.3]])
    t = 5.37
    R, D = mpc.horizon_signals(t)
    from armbench.engine.specialise import apply_for

    law = mpc.compiled()
    u = np.empty((1, 2))
    zo = np.empty((1, 2))
    apply_for(law)(t, x, np.zeros((1, 4)), np.zeros((1, 2)), np.zeros((1, 2)), np.zeros((1, 2)),
                   law.params, paper_reference().program, paper_disturbance().program, u, zo,
                   np.empty((1, 0)))
    assert np.allclose(u[0], mpc.moves(x[0], R, D)[:2], rtol=1e-10)


def test_move_blocking_holds_last_move():
    mpc = MPC(control_horizon=3)
    T = mpc._mats["T"]
    assert T.shape == (20, 6)
    seq = T @ np.arange(6.0)
    assert np.allclose(seq[:6], np.arange(6.0))
    assert np.allclose(seq[6:].reshape(-1, 2), [[4.0, 5.0]] * 7)


def test_constrained_equals_closed_form_when_inactive_and_respects_limits():
    free = MPC(q=(50.0, 0.5, 80.0, 0.2), r=(0.3, 0.7))
    loose = MPC(q=(50.0, 0.5, 80.0, 0.2), r=(0.3, 0.7), u_max=(1e6, 1e6))
    tight = MPC(q=(50.0, 0.5, 80.0, 0.2), r=(0.3, 0.7), u_max=(2.0, 1.0))
    rng = np.random.default_rng(1)
    for _i in range(5):
        x = rng.normal(0, 0.5, 4) + free.x_op
        R = rng.normal(0, 1.0, 40)
        D = np.zeros(20)
        U, ok = loose.solve_qp(0, x, R, D, np.zeros(2))
        assert ok and np.allclose(U, free.moves(x, R, D), rtol=1e-5, atol=1e-6)
        Ut, ok = tight.solve_qp(0, x, R, D, np.zeros(2))
        assert ok
        assert np.all(np.abs(Ut.reshape(-1, 2)) <= np.array([2.0, 1.0]) + 1e-6)
        ref = _cvxpy_moves(tight, x, R, D, u_max=(2.0, 1.0))
        assert np.allclose(Ut, ref, atol=1e-4)


def test_rate_limits_respected_in_closed_loop():
    mpc = MPC(u_max=(30.0, 10.0), du_max=(500.0, 200.0))
    r = simulate(None, mpc, disturbance=paper_disturbance(amplitude=0.0), t_final=2.0,
                 integrator=RK4(1e-3, check=False), record_dt=None)
    assert r.status is Status.OK
    assert np.all(np.abs(r.u) <= np.array([30.0, 10.0]) + 1e-6)
    du = np.abs(np.diff(r.u[::10], axis=0))
    assert np.all(du <= np.array([500.0, 200.0]) * 0.01 + 1e-6)
    assert "qp_fail" in r.signals and np.all(r.signals["qp_fail"] == 0)


@pytest.mark.slow
def test_paper_model_mpc_reported_diverged():
    r = simulate(None, MPC(model="paper"), integrator=RK4(1e-3))
    assert r.status is Status.DIVERGED and r.diverged_at is not None
    assert r.summary()["IAE"] is None


def test_jacobian_mpc_bounded_on_paper_scenario():
    r = simulate(None, MPC(model="jacobian"), integrator=RK4(1e-3))
    assert r.status is not Status.DIVERGED
    assert all(math.isfinite(v) for v in r.metrics["IAE"])
    assert r.timing["controller_step_s"] > 0


def test_ltv_model_at_rest_equals_discretised_jacobian():
    from armbench import TwoLinkArm
    from armbench.controllers.mpc import ltv_gain_check

    arm = TwoLinkArm()
    Ad, Bd, Ed, cd = ltv_gain_check([0.2, 0.0, 1.0, 0.0], [0.0, 0.0], arm, 0.01)
    d = discretize(jacobian(arm, (0.2, 0.0, 1.0, 0.0)), 0.01)
    assert np.allclose(Ad, d.A) and np.allclose(Bd, d.B) and np.allclose(cd, 0)


def test_failed_qp_holds_last_move_and_is_flagged():
    class Starved(MPC):
        """OSQP allowed one iteration: every solve fails."""

        def _solver(self, i):
            s = super()._solver(i)
            s.update_settings(max_iter=1, polishing=False, check_termination=1)
            return s

    mpc = Starved(u_max=(5.0, 5.0))
    mpc.bind(paper_reference(), paper_disturbance())
    z = np.array([[1.5, -2.0]])
    u, zn = mpc.step(0.0, np.array([[0.0, 0.0, 1.0, 0.0]]), np.zeros((1, 4)), z)
    assert np.array_equal(u, z) and np.array_equal(zn, z)
    assert mpc.signals(0.0, np.zeros((1, 4)), np.zeros((1, 4)), z)[0, 0] == 1.0


def test_scenario_mpc_is_designed_on_the_scenario_plant():
    from armbench.studies.scenario import Scenario

    sc = Scenario.from_dict({"name": "heavy", "plant": {"p1": 0.06, "p2": 0.004},
                             "controllers": [{"name": "mpc", "type": "mpc"}]})
    arm = sc.plant.build()
    ctrl = sc.controllers[0].build(arm)
    assert ctrl.plant.params == arm.params and ctrl.plant.params.p1 == 0.06
    default = sc.controllers[0].build()
    assert not np.array_equal(ctrl.compiled().params, default.compiled().params)
