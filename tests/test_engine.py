import math

import numpy as np
import pytest

from armbench import PID, RK4, AutoRK4, ControllerBase, PIDGains, Status, preset, simulate
from armbench import metrics as M
from armbench.signals import paper_disturbance, paper_reference, zero


@pytest.mark.slow
def test_simulink_preset_diverges_after_disturbance_onset():
    r = simulate(None, PID(), integrator=preset("simulink"))
    assert r.status is Status.DIVERGED
    assert 5.0 < r.diverged_at < 5.2
    assert r.metrics is None
    s = r.summary()
    assert s["IAE"] is None and s["converged"] is False


def test_default_preset_converges():
    r = simulate(None, PID())
    assert r.status is Status.OK and r.converged
    assert r.convergence.changes[-1] <= r.convergence.rtol
    assert r.step <= 1e-3
    assert all(math.isfinite(v) for v in r.metrics["IAE"] + r.metrics["ITAE"])


def test_not_converged_is_reported():
    r = simulate(None, PID(), integrator=RK4(0.005, rtol=1e-9))
    assert r.status is Status.NOT_CONVERGED
    assert r.convergence.changes[0] > 1e-9


def test_online_metrics_equal_series_metrics():
    r = simulate(None, PID(), integrator=RK4(1e-3, check=False), record_dt=None)
    e = r.e
    assert np.allclose(r.metrics["IAE"], M.iae(r.t, e), rtol=1e-12)
    assert np.allclose(r.metrics["ITAE"], M.itae(r.t, e), rtol=1e-12)
    assert np.allclose(r.metrics["ISE"], M.ise(r.t, e), rtol=1e-12)
    assert np.allclose(r.metrics["effort"], M.effort(r.t, r.u), rtol=1e-12)
    assert np.allclose(r.metrics["peak_u"], M.peak(r.u))
    assert np.allclose(r.metrics["tv_u"], np.abs(np.diff(r.u, axis=0)).sum(0), rtol=1e-10)


def test_step_must_divide_sample_time_and_final_time():
    with pytest.raises(ValueError, match="does not divide"):
        simulate(None, PID(sample_time=0.01), integrator=RK4(0.003, check=False))
    with pytest.raises(ValueError, match="does not divide"):
        simulate(None, PID(), t_final=1.0005, integrator=RK4(1e-3, check=False))


@pytest.mark.slow
def test_sampled_pid_unstable_at_paper_rate():
    """SPEC section 6: the paper's PID sampled at 0.01 s is unstable even without d."""
    r = simulate(None, PID(sample_time=0.01), disturbance=zero(),
                 integrator=RK4(1e-3, check=False))
    assert r.status is Status.DIVERGED


class NumpyPID(ControllerBase):
    """The PID law written independently in numpy, to check the Python-driven paths."""

    n_states = 4

    def __init__(self, g1, g2, sample_time=0.0):
        self.g = (g1, g2)
        self.sample_time = sample_time
        self.name = "numpy_pid"

    def step(self, t, x, x_d, z):
        u = np.empty((x.shape[0], 2))
        zd = np.empty_like(z)
        for j, g in enumerate(self.g):
            e = x_d[:, 2 * j] - x[:, 2 * j]
            dterm = g.n * (e - z[:, 2 * j + 1])
            u[:, j] = g.kp * e + g.ki * z[:, 2 * j] + g.kd * dterm
            zd[:, 2 * j] = e
            zd[:, 2 * j + 1] = dterm
        return u, zd


@pytest.mark.parametrize("ts", [0.0, 0.002])
def test_python_controller_paths_equal_compiled(ts):
    g1, g2 = PIDGains(40.0, 20.0, 1.0, 50.0), PIDGains(10.0, 0.0, 0.5, 20.0)
    kw = dict(reference=paper_reference(), disturbance=paper_disturbance(amplitude=5.0),
              t_final=2.0, integrator=RK4(1e-3, check=False), record_dt=None)
    a = simulate(None, PID(g1, g2, sample_time=ts), **kw)
    b = simulate(None, NumpyPID(g1, g2, ts), **kw)
    assert a.status is b.status is Status.OK
    assert np.allclose(a.x, b.x, rtol=1e-10, atol=1e-12)
    assert np.allclose(a.metrics["IAE"], b.metrics["IAE"], rtol=1e-9)
    assert b.timing["controller_step_s"] > 0


def test_auto_integrator_steps():
    assert AutoRK4(1e-3, 1.25e-4).steps() == (1e-3, 5e-4, 2.5e-4, 1.25e-4)
    with pytest.raises(ValueError, match="min_step"):
        AutoRK4(1e-3, 1e-2)


def test_pid_output_limits_with_clamping_anti_windup():
    """Clamping: the integrator stops while the output is saturated and the error pushes
    further into saturation, and runs again as soon as the error reverses."""
    ctrl = PID(PIDGains(100.0, 50.0, 0.0, 10.0), PIDGains(1.0, 0.0, 0.0, 10.0), u_max=(5.0, 5.0))
    z = np.array([[2.0, 0.0, 0.0, 0.0]])
    up = np.array([[0.0, 0.0, 0.0, 0.0]])     # error +1 rad on joint 1: saturates at +5
    xd = np.array([[1.0, 0.0, 0.0, 0.0]])
    u, zd = ctrl.step(0.0, up, xd, z)
    assert u[0, 0] == 5.0 and zd[0, 0] == 0.0
    down = np.array([[2.0, 0.0, 0.0, 0.0]])   # error -1 rad while saturated at +5? no: -5
    u, zd = ctrl.step(0.0, down, xd, np.array([[20.0, 0.0, 0.0, 0.0]]))
    # 100 * (-1) + 50 * 20 = 900 -> saturated at +5, error negative: integrate (unwind)
    assert u[0, 0] == 5.0 and zd[0, 0] == -1.0
    kw = dict(t_final=4.0, integrator=RK4(5e-4, check=False), record_dt=None)
    lim = simulate(None, PID(u_max=(150.0, 150.0)), **kw)
    assert lim.status is Status.OK
    assert np.all(np.abs(lim.u) <= 150.0 + 1e-12)


_ALLOCATING_LAW = """
import numpy as np
from numba.core.runtime import rtsys
from armbench import RK4, Status, TwoLinkArm, simulate
from armbench.controllers.mpc import MPC
from armbench.engine.specialise import loop_for
from armbench.signals import constant, paper_disturbance
from armbench.simulate import simulate_batch

arm, c = TwoLinkArm(), MPC()
fix = RK4(1e-3, check=False)
simulate(arm, c, t_final=0.02, integrator=fix)
assert loop_for(arm.kernel, c.compiled()).targetoptions["_nrt"] is False
before = rtsys.get_allocation_stats()
r = simulate(arm, c, t_final=0.5, integrator=fix)
b = simulate_batch([arm, arm], c, disturbance=[paper_disturbance(), constant([1.0, -2.0])],
                   t_final=0.5, integrator=fix)
after = rtsys.get_allocation_stats()
assert r.status is Status.OK and list(b.status) == [Status.OK, Status.OK]
np.testing.assert_array_equal(b.x[0], r.x)      # the shared disturbance's arm, per arm
print(after.alloc - before.alloc, after.free - before.free)
"""


def test_a_law_that_allocates_is_called_from_a_loop_without_reference_counting():
    """The MPC's law allocates its horizon; the arm loop calls it, compiled beforehand for
    the loop's argument types, and counts no references itself (which cost the MPC's loop
    3.8x).  What the law allocates it frees, on a shared and on per-arm disturbances
    (numba's allocation counts, which only a process started with them on keeps)."""
    import os
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-c", _ALLOCATING_LAW], capture_output=True, text=True,
                       env=dict(os.environ, NUMBA_NRT_STATS="1"))
    assert r.returncode == 0, r.stderr
    made, freed = map(int, r.stdout.split())
    assert made == freed and made >= 2 * 3 * 50      # two arrays a sample, 50 samples a run


def _pd_free(t, x, xd, ad, d, z, p, ref, dist, u, zout, sig):
    u[0] = p[0] * (xd[0] - x[0]) + p[1] * (xd[1] - x[1])
    u[1] = p[2] * (xd[2] - x[2]) + p[3] * (xd[3] - x[3])


def _pd_alloc(t, x, xd, ad, d, z, p, ref, dist, u, zout, sig):
    e = np.empty(4)
    for i in range(4):
        e[i] = xd[i] - x[i]
    u[0] = p[0] * e[0] + p[1] * e[1]
    u[1] = p[2] * e[2] + p[3] * e[3]


def test_a_users_allocating_law_runs_as_an_inlined_one_would():
    """A law that allocates, with or without its own declared signature, gives in the
    loop exactly what the same arithmetic inlined does."""
    from numba import njit

    from armbench import CompiledLaw, TwoLinkArm
    from armbench.controllers.base import CompiledController

    a1, a2 = "float64[:]", "float64[:,:]"
    sig = f"void(float64, {a1}, {a1}, {a1}, {a1}, {a1}, {a1}, {a2}, {a2}, {a1}, {a1}, {a1})"
    kernels = (njit(_nrt=False)(_pd_free), njit(_pd_alloc), njit(sig)(_pd_alloc))
    runs = []
    for k in kernels:
        class PD(CompiledController):
            name = "pd"

            def compiled(self, k=k):
                return CompiledLaw(k, np.array([40.0, 4.0, 40.0, 4.0]), n_q=2)

        r = simulate(TwoLinkArm(), PD(), t_final=0.3, integrator=RK4(1e-3, check=False))
        runs.append(np.concatenate([r.x, r.u], axis=1))
    for got in runs[1:]:
        np.testing.assert_array_equal(got, runs[0])
