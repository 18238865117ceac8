"""The n-link planar arm: the paper's arm as its n = 2 case, MuJoCo at n = 3, the
identities of Lagrangian mechanics, the plant protocol, validation and broadcasting."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from numba import njit

from armbench.plants.base import PlantKernel, check_plant
from armbench.plants.planar_arm import PlanarArm
from armbench.plants.planar_arm.kernel import n_params, n_work, planar_xdot
from armbench.plants.two_link import TwoLinkArm

#: The paper's arm (p1..p4 = 0.0398, 0.0026, -0.0015, 0.0081) from link data.
PAPER = dict(masses=[1.0, 0.75], lengths=[0.2, 0.2], coms=[[0.08, 0.0], [-0.010, 0.054]],
             inertias=[0.0034, 0.000338], viscous=[0.534684, 0.001], coulomb=[0.81958, 0.002])


def random_arm(rng, n, gravity=9.81, friction=True, friction_eps=0.0):
    return PlanarArm(masses=rng.uniform(0.3, 3.0, n), lengths=rng.uniform(0.1, 1.0, n),
                     coms=rng.normal(0.0, 0.15, (n, 2)), inertias=rng.uniform(0.005, 0.2, n),
                     viscous=rng.uniform(0, 1, n) if friction else None,
                     coulomb=rng.uniform(0, 1, n) if friction else None,
                     gravity=gravity, friction_eps=friction_eps)


def close_rows(a, b, tol):
    """``|a - b| <= tol * (1 + the largest |b| of the row)``, elementwise."""
    scale = 1.0 + np.max(np.abs(b), axis=-1, keepdims=True)
    return np.all(np.abs(a - b) <= tol * scale)


# -- 1. the paper's arm ----------------------------------------------------------------

def test_two_links_are_the_papers_arm(rng):
    arm, ref = PlanarArm(**PAPER), TwoLinkArm()
    x = rng.normal(0, 2, (500, 4))
    x[::7, 1] = 0.0                      # sign(0) of the Coulomb term at rest, too
    u = rng.normal(0, 5, (500, 2))
    d = rng.normal(0, 1, (500, 2))
    m = arm.mass_matrix(x[:, 0::2])
    assert np.max(np.abs(m - ref.mass_matrix(x[:, 2]))) < 1e-12
    a = -0.0015 * np.cos(x[:, 2]) - 0.0081 * np.sin(x[:, 2])          # p3 cos q2 - p4 sin q2
    assert np.allclose(m[:, 0, 0], 0.0398 + 0.0026 + 2 * a, rtol=0, atol=1e-15)
    assert np.allclose(m[:, 0, 1], 0.0026 + a, rtol=0, atol=1e-15)
    assert np.allclose(m[:, 1, 1], 0.0026, rtol=0, atol=1e-15)
    assert close_rows(arm.dynamics(x, u, d), ref.dynamics(x, u, d), 1e-12)
    eps = PlanarArm(**PAPER, friction_eps=0.05)
    assert close_rows(eps.dynamics(x, u, d), TwoLinkArm(friction_eps=0.05).dynamics(x, u, d), 1e-12)
    assert np.allclose(arm.friction(x[:, 1::2]), ref.friction(x[:, 1::2]), rtol=1e-14, atol=0)
    assert np.allclose(arm.kinetic_energy(x), ref.kinetic_energy(x), rtol=1e-12, atol=1e-15)
    assert np.all(arm.potential_energy(x) == 0.0)


# -- 2. MuJoCo -------------------------------------------------------------------------

def _f(v):
    return repr(float(v))


def mjcf(arm, damping):
    """A chain of hinges about z; joint i+1 at (l_i, 0, 0) of body i; no geoms, so no
    contacts.  Only izz enters planar motion; ixx = iyy = izz keeps MuJoCo's inertia
    triangle inequality."""
    body = ""
    for i in range(arm.n):
        pos = "0 0 0" if i == 0 else f"{_f(arm.lengths[i - 1])} 0 0"
        iz = _f(arm.inertias[i])
        body += (f'<body pos="{pos}"><joint type="hinge" axis="0 0 1" damping="{_f(damping[i])}" '
                 f'armature="0" frictionloss="0"/>'
                 f'<inertial pos="{_f(arm.coms[i, 0])} {_f(arm.coms[i, 1])} 0" mass="{_f(arm.masses[i])}" '
                 f'diaginertia="{iz} {iz} {iz}"/>')
    body += "</body>" * arm.n
    return (f'<mujoco><compiler angle="radian"/><option gravity="0 {_f(-arm.gravity)} 0"/>'
            f"<worldbody>{body}</worldbody></mujoco>")


def full_inertia(mujoco, model, data):
    out = np.zeros((model.nv, model.nv))
    try:
        mujoco.mj_fullM(model, data, out)          # MuJoCo >= 3.3
    except TypeError:
        mujoco.mj_fullM(model, out, data.qM)
    return out


@pytest.mark.parametrize("gravity", [0.0, 9.81])
@pytest.mark.parametrize("friction", ["none", "damping", "outside"])
def test_three_links_match_mujoco(gravity, friction):
    mujoco = pytest.importorskip("mujoco")
    rng = np.random.default_rng(7)
    arm = random_arm(rng, 3, gravity=gravity, friction=friction != "none")
    if friction == "damping":   # MuJoCo's joint damping is our viscous friction
        arm = PlanarArm(**{**arm.to_dict(), "coulomb": None})
    damping = arm.viscous if friction == "damping" else np.zeros(3)
    model = mujoco.MjModel.from_xml_string(mjcf(arm, damping))
    data = mujoco.MjData(model)
    for _ in range(8):
        x = rng.normal(0, 2, 6)
        u = rng.normal(0, 3, 3)
        d = rng.normal(0, 1, 3)
        data.qpos[:] = x[0::2]
        data.qvel[:] = x[1::2]
        data.qfrc_applied[:] = u + d - (arm.friction(x[1::2]) if friction == "outside" else 0.0)
        mujoco.mj_forward(model, data)
        m = arm.mass_matrix(x[0::2])
        assert np.max(np.abs(full_inertia(mujoco, model, data) - m)) < 1e-9 * max(1.0, np.abs(m).max())
        assert np.max(np.abs(data.qfrc_bias - arm.bias(x))) < 1e-9 * max(1.0, np.abs(data.qfrc_bias).max())
        qdd = arm.dynamics(x, u, d)[1::2]
        assert np.max(np.abs(data.qacc - qdd)) < 1e-9 * max(1.0, np.abs(qdd).max())


# -- 3. physics identities ---------------------------------------------------------------

ARM4 = random_arm(np.random.default_rng(3), 4)


@given(st.lists(st.floats(-50, 50), min_size=4, max_size=4))
def test_mass_matrix_symmetric_positive_definite(q):
    m = ARM4.mass_matrix(np.array(q))
    assert m.shape == (4, 4)
    assert np.array_equal(m, m.T)
    assert np.linalg.eigvalsh(m).min() > 0


link = st.tuples(st.floats(0.05, 5), st.floats(0.05, 2), st.floats(-0.5, 0.5), st.floats(-0.5, 0.5),
                 st.floats(1e-4, 0.5), st.floats(0, 2), st.floats(0, 2))


@given(st.lists(link, min_size=1, max_size=5), st.sampled_from([0.0, 9.81]), st.integers(0, 2**32 - 1))
def test_dynamics_solve_the_equation_of_motion(links, gravity, seed):
    m, ln, al, ac, inertia, fv, fc = (np.array(v) for v in zip(*links, strict=True))
    arm = PlanarArm(masses=m, lengths=ln, coms=np.column_stack([al, ac]), inertias=inertia,
                    viscous=fv, coulomb=fc, gravity=gravity)
    rng = np.random.default_rng(seed)
    n = len(links)
    x = rng.normal(0, 2, (4, 2 * n))
    u = rng.normal(0, 3, (4, n))
    f = arm.dynamics(x, u)
    lhs = np.einsum("bij,bj->bi", arm.mass_matrix(x[:, 0::2]), f[:, 1::2]) + arm.bias(x) + \
        arm.friction(x[:, 1::2])
    assert close_rows(lhs, u, 1e-9)


def test_bias_is_the_lagrangian_one(rng):
    """``C qdot + g = Mdot qdot - d/dq (qdot' M qdot / 2) + dV/dq``, by central differences."""
    arm, h = ARM4, 1e-6
    for x in rng.normal(0, 1.5, (10, 8)):
        q, qd = x[0::2], x[1::2]
        mdot = (arm.mass_matrix(q + h * qd) - arm.mass_matrix(q - h * qd)) / (2 * h)
        dke, dv = np.empty(4), np.empty(4)
        for i in range(4):
            e = np.zeros(8)
            e[2 * i] = h
            dke[i] = (arm.kinetic_energy(x + e) - arm.kinetic_energy(x - e)) / (2 * h)
            dv[i] = (arm.potential_energy(x + e) - arm.potential_energy(x - e)) / (2 * h)
        b = mdot @ qd - dke + dv
        assert np.allclose(arm.bias(x), b, rtol=1e-6, atol=1e-6)


def test_mdot_minus_2c_quadratic_form_vanishes(rng):
    arm, h = random_arm(rng, 4, gravity=0.0), 1e-6
    for x in rng.normal(0, 2, (20, 8)):
        q, qd = x[0::2], x[1::2]
        mdot = (arm.mass_matrix(q + h * qd) - arm.mass_matrix(q - h * qd)) / (2 * h)
        b = arm.bias(x)
        assert abs(qd @ (0.5 * mdot @ qd - b)) < 1e-7 * (1 + abs(qd @ b))


@pytest.mark.parametrize("gravity", [0.0, 9.81])
def test_power_balance(rng, gravity):
    """``dE/dt = qdot . (u + d - friction)`` along ``xdot = dynamics``."""
    arm, h = random_arm(rng, 5, gravity=gravity, friction_eps=0.1), 1e-6
    x = rng.normal(0, 1.5, (20, 10))
    u = rng.normal(0, 3, (20, 5))
    d = rng.normal(0, 1, (20, 5))
    f = arm.dynamics(x, u, d)

    def energy(z):
        return arm.kinetic_energy(z) + arm.potential_energy(z)

    rate = (energy(x + h * f) - energy(x - h * f)) / (2 * h)
    power = np.sum(x[:, 1::2] * (u + d - arm.friction(x[:, 1::2])), axis=-1)
    assert np.allclose(rate, power, rtol=1e-6, atol=1e-6)


def test_rk4_conserves_energy_without_friction(rng):
    arm = random_arm(rng, 3, gravity=9.81, friction=False)
    x = rng.normal(0, 1, (4, 6))
    e0 = arm.kinetic_energy(x) + arm.potential_energy(x)
    dt = 1e-3
    for _ in range(1000):
        k1 = arm.dynamics(x)
        k2 = arm.dynamics(x + 0.5 * dt * k1)
        k3 = arm.dynamics(x + 0.5 * dt * k2)
        k4 = arm.dynamics(x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    e1 = arm.kinetic_energy(x) + arm.potential_energy(x)
    assert np.allclose(e1, e0, rtol=1e-6, atol=1e-6)


# -- 4. the protocol and validation ----------------------------------------------------------

@pytest.mark.parametrize("n", [1, 2, 3, 5])
@pytest.mark.parametrize("gravity", [0.0, 9.81])
def test_check_plant(n, gravity):
    arm = random_arm(np.random.default_rng(n), n, gravity=gravity)
    check_plant(arm)
    k = arm.kernel
    assert isinstance(k, PlantKernel) and k.aux is None and k.lane is None
    assert (k.n_q, k.n_u, k.n_params, k.n_work) == (n, n, 3 + 7 * n, n * n + 7 * n)
    assert (k.n_params, k.n_work) == (n_params(n), n_work(n))
    assert (arm.n_q, arm.n_u, arm.n_states, arm.n_inputs) == (n, n, 2 * n, n)
    assert arm.state_names[-2:] == (f"q{n}", f"q{n}dot") and arm.input_names[-1] == f"u{n}"


def test_packed_layout():
    arm = PlanarArm(**PAPER, gravity=9.81, friction_eps=0.01)
    p = arm.packed
    assert p.dtype == np.float64 and p.shape == (17,)
    assert list(p[:3]) == [2, 9.81, 0.01]
    assert list(p[10:]) == [0.75, 0.2, -0.010, 0.054, 0.000338, 0.001, 0.002]
    p[0] = 99                            # a copy: the arm is unchanged
    assert arm.packed[0] == 2


def test_kernel_allocates_nothing():
    @njit(_nrt=False)
    def call(x, u, d, p, w, out):
        planar_xdot(x, u, d, p, w, out)

    arm = PlanarArm(**PAPER)
    x = np.array([0.3, -1.0, 0.7, 2.0])
    out = np.empty(4)
    call(x, np.ones(2), np.zeros(2), arm.packed, np.zeros(arm.kernel.n_work), out)
    assert np.allclose(out, arm.dynamics(x, np.ones(2)), rtol=1e-15, atol=0)


def test_to_dict_round_trip_and_repr():
    arm = PlanarArm(**PAPER, gravity=9.81)
    d = arm.to_dict()
    assert list(d) == ["masses", "lengths", "coms", "inertias", "viscous", "coulomb", "gravity",
                       "friction_eps"]
    assert all(type(v) in (list, float) for v in d.values())
    again = PlanarArm(**d)
    assert np.array_equal(again.packed, arm.packed)
    assert repr(again) == repr(arm) and repr(arm).startswith("PlanarArm(masses=[1.0, 0.75]")
    assert np.all(PlanarArm(**{**PAPER, "viscous": None, "coulomb": None}).packed[8::7] == 0)


BAD = [
    ({"masses": [1.0, -1.0]}, "plant.masses[1]: must be > 0 kg, got -1"),
    ({"lengths": [0.2]}, "plant.lengths: must be a sequence of 2 values"),
    ({"lengths": [0.2, 0.0]}, "plant.lengths[1]: must be > 0 m, got 0"),
    ({"inertias": [0.0, 1.0]}, "plant.inertias[0]: must be > 0 kg*m^2"),
    ({"inertias": [float("nan"), 1.0]}, "plant.inertias[0]: must be > 0"),
    ({"viscous": [0.1, -0.5]}, "plant.viscous[1]: must be >= 0 N*m*s/rad, got -0.5"),
    ({"coulomb": [0.1, 0.2, 0.3]}, "plant.coulomb: must be a sequence of 2 values"),
    ({"coms": [[0.1, 0.0]]}, "plant.coms: must be 2 [along, across] pairs"),
    ({"coms": [[0.1, 0.0], [float("inf"), 0.0]]}, "plant.coms[1]: must be a finite"),
    ({"masses": []}, "plant.masses: must have at least one value"),
    ({"masses": "heavy"}, "plant.masses: must be a sequence"),
    ({"masses": [[1.0], [2.0, 3.0]]}, "plant.masses: must be a sequence"),
    ({"masses": 1.0}, "plant.masses: must be a sequence"),
    ({"gravity": -9.81}, "plant.gravity: must be a finite number >= 0 m/s^2"),
    ({"gravity": "down"}, "plant.gravity: must be a finite number"),
    ({"friction_eps": float("nan")}, "plant.friction_eps: must be a finite number >= 0"),
]


@pytest.mark.parametrize(("change", "message"), BAD)
def test_bad_parameters_give_one_line(change, message):
    with pytest.raises(ValueError) as err:
        PlanarArm(**{**PAPER, **change})
    text = str(err.value)
    assert "\n" not in text and text.startswith(message), text


def test_bad_shapes_of_states():
    arm = PlanarArm(**PAPER)
    for call, arg in ((arm.dynamics, np.zeros(3)), (arm.mass_matrix, np.zeros(3)), (arm.bias, 0.0),
                      (arm.friction, np.zeros((2, 3)))):
        with pytest.raises(ValueError, match="last axis must have length"):
            call(arg)


# -- 5. broadcasting ----------------------------------------------------------------------

def test_broadcasting(rng):
    arm = random_arm(rng, 3)
    x = rng.normal(0, 1, (4, 5, 6))
    u = rng.normal(0, 1, (4, 5, 3))
    d = rng.normal(0, 1, 3)
    f = arm.dynamics(x, u, d)
    assert f.shape == (4, 5, 6)
    assert np.array_equal(arm.dynamics(x[2, 3], u[2, 3], d), f[2, 3])
    assert np.array_equal(arm.dynamics(x[2, 3]), arm.dynamics(x, None, None)[2, 3])
    assert arm.dynamics(x[0, 0], u).shape == (4, 5, 6)      # one state, many inputs
    assert arm.dynamics(np.zeros((0, 6))).shape == (0, 6)
    assert arm.mass_matrix(x[..., 0::2]).shape == (4, 5, 3, 3)
    assert np.array_equal(arm.mass_matrix(x[1, 2, 0::2]), arm.mass_matrix(x[..., 0::2])[1, 2])
    assert arm.bias(x).shape == (4, 5, 3) and arm.friction(x[..., 1::2]).shape == (4, 5, 3)
    assert arm.kinetic_energy(x).shape == (4, 5) and arm.potential_energy(x[0, 0]).shape == ()
    assert np.array_equal(arm.kinetic_energy(x)[3, 1], arm.kinetic_energy(x[3, 1]))
