"""``ab.plot``: a run and a batch as a figure whose lines are the run's own data."""

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402

import armbench as ab  # noqa: E402


def test_a_run_is_drawn_from_its_own_arrays(tmp_path):
    arm = ab.TwoLinkArm()
    r = ab.simulate(arm, ab.PID(kp=400.0, kd=40.0), t_final=0.5, record_dt=0.01)
    fig = ab.plot(r)
    axes = fig.axes
    assert len(axes) == 6
    pos, err, tor = axes[0].lines[0], axes[1].lines[0], axes[2].lines[0]
    assert np.array_equal(pos.get_ydata(), r.x[:, 0])
    assert np.allclose(err.get_ydata(), r.e[:, 0])
    assert np.array_equal(tor.get_ydata(), r.u[:, 0])
    assert r.status.value in fig._suptitle.get_text()
    fig.savefig(tmp_path / "run.png")
    assert (tmp_path / "run.png").stat().st_size > 1000


def test_a_batch_draws_every_arm_and_one_reference():
    arm = ab.TwoLinkArm()
    b = ab.simulate_batch([arm, arm, arm], ab.PID(kp=400.0, kd=40.0), t_final=0.2,
                          record_dt=0.01)
    fig = ab.plot(b)
    assert len(fig.axes[0].lines) == 3 + 1
    assert len(fig.axes[2].lines) == 3

