import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from armbench import RK4, ControllerBase, TwoLinkArm, TwoLinkParams, jacobian, simulate
from armbench.signals import constant, zero


@given(st.floats(-50, 50))
def test_mass_matrix_symmetric_positive_definite(q2):
    M = TwoLinkArm().mass_matrix(q2)
    assert np.allclose(M, M.T)
    eig = np.linalg.eigvalsh(M)
    assert eig.min() > 5e-4  # SPEC: smallest eigenvalue about 5.8e-4


def test_mass_matrix_batched():
    q2 = np.linspace(-3, 3, 12).reshape(3, 4)
    M = TwoLinkArm().mass_matrix(q2)
    assert M.shape == (3, 4, 2, 2)
    assert np.allclose(M[1, 2], TwoLinkArm().mass_matrix(q2[1, 2]))


def test_dynamics_matches_equation_1(rng):
    """xdot solves M qddot + C qdot + G = u + d (checked with the matrices, not the kernel)."""
    arm = TwoLinkArm()
    x = rng.normal(0, 2, (50, 4))
    u = rng.normal(0, 5, (50, 2))
    d = rng.normal(0, 5, (50, 2))
    xdot = arm.dynamics(x, u, d)
    qd = x[:, [1, 3]]
    qdd = xdot[:, [1, 3]]
    lhs = np.einsum("nij,nj->ni", arm.mass_matrix(x[:, 2]), qdd) + \
        np.einsum("nij,nj->ni", arm.coriolis_matrix(x), qd) + arm.friction(qd)
    assert np.allclose(lhs, u + d, atol=1e-10)
    assert np.allclose(xdot[:, [0, 2]], qd)


def test_mdot_minus_2c_quadratic_form_vanishes(rng):
    """Passivity: qdot' (Mdot - 2C) qdot = 0 (this C is not the Christoffel one, so N itself
    is not skew, but the Coriolis vector C qdot is the Christoffel vector)."""
    arm = TwoLinkArm()
    p = arm.params
    for x in rng.normal(0, 2, (20, 4)):
        b = p.p3 * math.sin(x[2]) + p.p4 * math.cos(x[2])
        mdot = np.array([[-2 * b, -b], [-b, 0.0]]) * x[3]
        N = mdot - 2 * arm.coriolis_matrix(x)
        qd = x[[1, 3]]
        assert abs(qd @ N @ qd) < 1e-12
        # Christoffel Coriolis vector: [-b (2 q1d q2d + q2d^2), b q1d^2]
        cv = np.array([-b * (2 * x[1] * x[3] + x[3] ** 2), b * x[1] ** 2])
        assert np.allclose(arm.coriolis_matrix(x) @ qd, cv)


class Zero(ControllerBase):
    name = "zero"

    def step(self, t, x, x_d, z):
        return np.zeros((x.shape[0], 2)), z


def _energy_run(params, x0):
    arm = TwoLinkArm(params)
    r = simulate(arm, Zero(), constant(0.0), zero(), 2.0, x0=x0,
                 integrator=RK4(1e-3, check=False), record_dt=None)
    return arm, r


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_kinetic_energy_never_increases(seed):
    rng = np.random.default_rng(seed)
    x0 = [0.0, rng.normal(0, 3), rng.uniform(-3, 3), rng.normal(0, 3)]
    arm, r = _energy_run(TwoLinkParams(), x0)
    ke = arm.kinetic_energy(r.x)
    assert np.all(np.diff(ke) <= 1e-12 * ke.max())


def test_energy_conserved_without_friction():
    x0 = [0.0, 2.0, 0.3, -1.5]
    arm, r = _energy_run(TwoLinkParams(fv1=0, fv2=0, fc1=0, fc2=0), x0)
    ke = arm.kinetic_energy(r.x)
    assert np.ptp(ke) / ke[0] < 1e-8


@pytest.mark.parametrize("seed", range(5))
def test_jacobian_matches_central_differences(seed):
    rng = np.random.default_rng(seed)
    arm = TwoLinkArm()
    x = rng.normal(0, 1, 4)
    x[[1, 3]] = np.sign(x[[1, 3]]) * (0.5 + np.abs(x[[1, 3]]))  # away from zero velocity
    u = rng.normal(0, 1, 2)
    lin = jacobian(arm, x, u)
    eps = 1e-6
    A = np.zeros((4, 4))
    for j in range(4):
        dx = np.zeros(4)
        dx[j] = eps
        A[:, j] = (arm.dynamics(x + dx, u) - arm.dynamics(x - dx, u)) / (2 * eps)
    B = np.zeros((4, 2))
    for j in range(2):
        du = np.zeros(2)
        du[j] = eps
        B[:, j] = (arm.dynamics(x, u + du) - arm.dynamics(x, u - du)) / (2 * eps)
    assert np.allclose(lin.A, A, rtol=1e-6, atol=1e-5)
    assert np.allclose(lin.B, B, rtol=1e-6, atol=1e-6)


def test_jacobian_at_paper_point_gives_paper_E_diagonal():
    """SPEC: the paper's E = diag(1/m11, 1/m22) at q2 = pi/2."""
    arm = TwoLinkArm()
    M = arm.mass_matrix(math.pi / 2)
    assert np.isclose(1 / M[0, 0], 38.1679, rtol=1e-4)
    assert np.isclose(1 / M[1, 1], 384.615, rtol=1e-5)
    lin = jacobian(arm)
    assert np.allclose(lin.B[[1, 3]], np.linalg.inv(M))


def test_invalid_parameters_rejected():
    with pytest.raises(ValueError, match="positive definite"):
        TwoLinkParams(p1=0.001)
    with pytest.raises(ValueError, match="fv1"):
        TwoLinkParams(fv1=-1)


@given(st.floats(-1e3, 1e3), st.floats(-0.0125, 0.0125))
def test_cos_sin_near_matches_libm(q, dq):
    # the compiled loop's shortcut for cos/sin at the RK4 stages of one step
    from armbench.plants.two_link import cos_sin_near

    qn = q + dq
    c, s = cos_sin_near(math.cos(q), math.sin(q), q, qn)
    assert abs(c - math.cos(qn)) <= 4e-16
    assert abs(s - math.sin(qn)) <= 4e-16
