"""PID against python-control on a linear plant (the arm with p3 = p4 = 0, no Coulomb)."""

import control
import numpy as np

from armbench import PID, RK4, PIDGains, TwoLinkArm, TwoLinkParams, simulate
from armbench.signals import sinusoid, zero


def test_pid_matches_python_control():
    params = TwoLinkParams(p3=0.0, p4=0.0, fc1=0.0, fc2=0.0)
    arm = TwoLinkArm(params)
    M = arm.mass_matrix(0.0)
    Minv = np.linalg.inv(M)
    Fv = np.diag([params.fv1, params.fv2])
    A = np.zeros((4, 4))
    A[0, 1] = A[2, 3] = 1.0
    A[np.ix_([1, 3], [1, 3])] = -Minv @ Fv
    B = np.zeros((4, 2))
    B[[1, 3]] = Minv
    C = np.zeros((2, 4))
    C[0, 0] = C[1, 2] = 1.0
    plant = control.ss(A, B, C, np.zeros((2, 2)))
    g = (PIDGains(86.4, 518.48, 2.54, 119.91002), PIDGains(13.0, 0.0, 9.0, 9.0))
    blocks = []
    for gj in g:
        blocks.append(control.ss([[0, 0], [0, -gj.n]], [[1], [gj.n]],
                                 [[gj.ki, -gj.kd * gj.n]], [[gj.kp + gj.kd * gj.n]]))
    pid = control.append(*blocks)
    loop = control.feedback(plant * pid, np.eye(2))
    T = 3.0
    t = np.linspace(0, T, 3001)
    ref = sinusoid(amplitude=(0.5, 0.3), omega=(2.0, 3.0))
    r = ref(t).T
    resp = control.forced_response(loop, t, r)
    ours = simulate(arm, PID(*g), ref, zero(), T, x0=np.zeros(4),
                    integrator=RK4(1e-4, check=False), record_dt=1e-3)
    assert np.allclose(ours.t, t)
    err = np.abs(ours.x[:, [0, 2]] - resp.outputs.T).max()
    assert err < 1e-4 * np.abs(resp.outputs).max()


def test_the_gains_as_numbers_or_one_per_joint():
    import numpy as np
    import pytest

    import armbench as ab
    from armbench.controllers.pid import PIDGains

    pd = ab.PID(kp=400.0, kd=40.0)
    same = ab.PID(joints=(PIDGains(400.0, 0.0, 40.0),) * 2)
    assert np.array_equal(pd.compiled().params, same.compiled().params)
    three = ab.PID(kp=[50.0, 40.0, 30.0], ki=1.0)
    assert three.n_q == 3 and [g.kp for g in three.gains] == [50.0, 40.0, 30.0]
    assert all(g.ki == 1.0 and g.kd == 0.0 and g.n == 100.0 for g in three.gains)
    with pytest.raises(ValueError, match=r"pid\.kd: must be a number or one per joint \(3\)"):
        ab.PID(kp=[1.0, 2.0, 3.0], kd=[1.0, 2.0])
    with pytest.raises(ValueError, match=r"pid\.kp: required"):
        ab.PID(kd=2.0)
    with pytest.raises(ValueError, match="either as joints or as kp"):
        ab.PID(kp=1.0, joints=(PIDGains(1.0),) * 2)
