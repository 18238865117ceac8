"""The paper report's measures against closed forms: divergence rule, intervals,
chattering, transient, forensics, clipped figures, variants' integrator."""

import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import pytest  # noqa: E402

from armbench.studies.mc_stats import classify, quantile_ci, status_fractions, wilson  # noqa: E402
from armbench.studies.mc_summary import summarize  # noqa: E402
from armbench.studies.paper_features import hf_fraction, transient, tv_over_rms  # noqa: E402


# ------------------------------------------------------------------ divergence rule
@pytest.mark.parametrize("main, check, change, want", [
    (True, True, math.nan, "diverged"),
    (True, False, math.inf, "not_converged"),     # diverged at the step only
    (False, True, math.inf, "not_converged"),     # diverged at the check step only
    (False, False, 5e-4, "ok"),
    (False, False, 2e-3, "not_converged"),
])
def test_divergence_needs_both_steps(main, check, change, want):
    assert classify(main, check, change, 1e-3) == want


def _rows(statuses, mains, checks, iae):
    rows = []
    for i, (s, m, c, v) in enumerate(zip(statuses, mains, checks, iae, strict=True)):
        rows.append({"sample": i, "controller": "a", "status": s, "step": 1e-3,
                     "step_change": math.nan if s == "diverged" else (math.inf if m or c else 0.0),
                     "diverged_main": m, "diverged_check": c, "iae_pos": v,
                     "IAE_e1": v / 2, "IAE_e3": v / 2, "ITAE_e1": v, "ITAE_e3": v})
    return pd.DataFrame(rows)


def test_summary_counts_status_changes_with_step():
    mains = [True, True, False, False, False, False]
    checks = [True, False, True, False, False, False]
    st = [classify(m, c, 0.0, 1e-3) for m, c in zip(mains, checks, strict=True)]
    df = _rows(st, mains, checks, [math.nan, 2.0, 3.0, 1.0, 4.0, 5.0])
    s = summarize(df, 0)
    r = s["controllers"]["a"]
    assert s["status_changes_with_step"] == 2 == r["status_changes_with_step"]
    assert r["diverged_at_step_only"] == 1 and r["diverged_at_check_step_only"] == 1
    assert r["diverged"] == 1 and r["not_converged"] == 2
    assert r["fractions"]["ok"]["k"] == 3 and r["fractions"]["diverged"]["fraction"] == 1 / 6
    # diverged counts as +inf: the median of {1, 2, 3, 4, 5, inf} is the 3rd value
    assert r["iae_pos_median"]["value"] == 3.0
    assert r["iae_pos_q90"]["value"] == math.inf


# ------------------------------------------------------------------ intervals
def test_wilson_known_values():
    lo, hi = wilson(0, 10)
    assert lo == 0.0 and hi == pytest.approx(0.27753, abs=1e-5)
    lo, hi = wilson(5, 10)
    assert (lo, hi) == (pytest.approx(0.23659, abs=1e-5), pytest.approx(0.76341, abs=1e-5))
    lo, hi = wilson(308, 1000)      # the bounds invert the score test: (ph - p)^2 = z^2 p q / n
    for b in (lo, hi):
        assert (0.308 - b) ** 2 == pytest.approx(1.959964 ** 2 * b * (1 - b) / 1000, rel=1e-5)
    assert lo < 0.308 < hi
    f = status_fractions(["ok"] * 7 + ["diverged"] * 3)
    assert f["diverged"]["wilson95"] == list(wilson(3, 10)) and f["not_converged"]["k"] == 0


def test_median_interval_order_statistics():
    """n = 100, p = 0.5: the textbook ranks 40 and 61, coverage 0.9648."""
    q = quantile_ci(np.arange(1.0, 101.0)[::-1], 0.5)
    assert q["ci95"] == [40.0, 61.0]
    assert q["coverage"] == pytest.approx(0.9648, abs=1e-4)
    q = quantile_ci([1.0, 2.0, 3.0], 0.9)       # too few samples for an upper bound
    assert q["ci95"][1] == math.inf


# ------------------------------------------------------------------ chattering
def test_hf_fraction_two_tones_and_constant():
    t = np.arange(0, 10, 1e-3)
    u = 2.0 + 3 * np.sin(2 * np.pi * 2 * t) + np.sin(2 * np.pi * 50 * t)
    # power: constant 4, 2 Hz tone 4.5, 50 Hz tone 0.5 -> 0.5 / 9 above 20 Hz
    assert hf_fraction(t, u, 20.0) == pytest.approx(0.5 / 9, rel=1e-3)
    assert hf_fraction(t, 5 * np.sin(2 * np.pi * 3 * t), 20.0) < 1e-6
    assert hf_fraction(t, 1000 * u, 20.0) == pytest.approx(hf_fraction(t, u, 20.0))  # relative
    assert math.isnan(hf_fraction(t, np.zeros_like(t)))


def test_tv_over_rms_sine():
    """A sin(2 pi f t): total variation 4 A f per second, RMS A / sqrt 2."""
    t = np.linspace(0, 2, 200001)
    assert tv_over_rms(t, 7 * np.sin(2 * np.pi * 3 * t)) == pytest.approx(4 * math.sqrt(2) * 3,
                                                                           rel=1e-3)


# ------------------------------------------------------------------ transient
def test_overshoot_of_second_order_error():
    """e(0) = 1, e'(0) = 0 of an underdamped second-order loop: overshoot
    exp(-pi zeta / sqrt(1 - zeta^2))."""
    zeta, wn = 0.3, 10.0
    wd = wn * math.sqrt(1 - zeta ** 2)
    t = np.linspace(0, 5, 500001)
    for sign in (1.0, -0.5):
        e = sign * np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta ** 2)
                                              * np.sin(wd * t))
        tr = transient(t, e)
        assert tr["overshoot"] == pytest.approx(math.exp(-math.pi * zeta / math.sqrt(1 - zeta ** 2)),
                                                rel=1e-4)
        assert tr["e0"] == sign


def test_first_order_rise_and_settle():
    tau = 0.2
    t = np.linspace(0, 3, 300001)
    tr = transient(t, 0.5 * np.exp(-t / tau))
    assert tr["overshoot"] == 0.0
    assert tr["rise_time"] == pytest.approx(tau * math.log(10), abs=1e-4)
    assert tr["settle_time"] == pytest.approx(tau * math.log(50), abs=1e-4)
    assert transient(t, 0.5 * np.ones_like(t))["settle_time"] == math.inf


# ------------------------------------------------------------------ forensics
def test_printed_A_follows_from_printed_B():
    from armbench.plants.linearize import paper_model
    from armbench.plants.two_link import TwoLinkParams
    from armbench.studies.paper import _linear_forensics, friction_explained_A
    from armbench.studies.scenario import builtin_scenario

    p = TwoLinkParams()
    pm = paper_model()
    a = friction_explained_A(pm.B[[1, 3]], [p.fv1, p.fv2], [p.fc1, p.fc2])
    np.testing.assert_allclose(a, [[-2.710e6, 1.929e4], [7.905e6, -1.332e3]], rtol=1e-3)
    f = _linear_forensics(builtin_scenario("paper"))
    assert f["A_from_B_matches"] == [[True, True], [True, False]]
    assert f["A_printed_over_from_B"][1][1] == pytest.approx(100, rel=0.01)
    np.testing.assert_allclose(f["A_from_B_velocity_columns"], a)


# ------------------------------------------------------------------ figures
def test_clipped_traces_are_marked():
    from armbench.report.figures import mark_clipped

    fig, ax = plt.subplots()
    t = np.linspace(0, 1, 101)
    y = np.sin(2 * np.pi * t)
    y[50] = 40.0
    ax.plot(t, y, label="pid")
    ax.set_ylim(-1.5, 1.5)
    notes = mark_clipped(ax)
    assert notes == ["pid clipped: min = -1, max = 40"]
    markers = [ln for ln in ax.get_lines() if ln.get_gid() == "clip-marker"]
    assert len(markers) == 1 and list(markers[0].get_xdata()) == [t[50]]
    assert any(tx.get_gid() == "clip-note" for tx in ax.texts)
    ax.set_ylim(-50, 50)
    assert mark_clipped(ax) == []
    plt.close(fig)


def test_membership_figure_shows_every_set():
    from armbench.fuzzy import FuzzyGainScheduler
    from armbench.report.figures import _membership

    ctrl = FuzzyGainScheduler()
    fig = _membership(ctrl, None)
    panels = [ax for ax in fig.axes if ax.get_visible()]
    assert len(panels) == 6                          # 2 systems x (2 inputs + 1 output)
    for ax in panels:
        assert len(ax.get_lines()) == 5              # VS .. VH
        assert max(max(ln.get_ydata()) for ln in ax.get_lines()) == pytest.approx(1.0)
    plt.close(fig)


# ------------------------------------------------------------------ variants' integrator
def test_variants_use_the_main_runs_integrator(monkeypatch):
    import armbench.studies.paper as paper
    from armbench.integrators import RK4
    from armbench.studies.scenario import builtin_scenario

    seen = []
    monkeypatch.setattr(paper, "simulate", lambda *a, **kw: seen.append(kw) or None)
    sc = builtin_scenario("paper")
    for kind, opts in (("short", {"t_final": 10.0}), ("undisturbed", {}), ("main", {}),
                       ("transient", {"t_final": 5.0, "x0": [0.5, 0, 0, 0]})):
        paper._job(sc.to_dict(), kind, "pid", opts)
    paper._job(sc.to_dict(), "mpc_variant", "mpc_preview",
               {"mpc": {"model": "jacobian", "disturbance": "preview"}})
    assert all(kw["integrator"] == sc.integrator.build() for kw in seen)
    assert seen[3]["x0"] == [0.5, 0, 0, 0]
    paper._job(sc.to_dict(), "simulink", "pid", {})
    assert seen[-1]["integrator"] == RK4(0.01, True, sc.integrator.rtol, sc.integrator.atol,
                                         sc.integrator.bound)
