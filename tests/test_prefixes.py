"""``simulate(..., prefixes=...)``: the runs to shorter final times, read off the full run,
are the runs of their own to the last bit (status, step, convergence record, metrics,
records, flags), whatever path makes them: the arm loop, the lane loop or a Python law."""

import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from armbench import PID, RK4, AutoRK4, PIDGains, Status, TwoLinkArm, simulate, simulate_batch
from armbench.controllers.mpc import MPC
from armbench.engine import compiled
from armbench.signals import paper_disturbance, paper_reference, zero
from armbench.studies import paper
from armbench.studies.scenario import builtin_scenario
from test_engine import NumpyPID


def same_result(a, b) -> None:
    assert a.status is b.status
    assert a.step == b.step and a.diverged_at == b.diverged_at
    assert a.convergence == b.convergence
    assert a.metrics == b.metrics
    for k in ("t", "x", "x_d", "u", "d"):
        assert np.array_equal(getattr(a, k), getattr(b, k), equal_nan=True), k
    assert a.signals.keys() == b.signals.keys()
    for k in a.signals:
        assert np.array_equal(a.signals[k], b.signals[k], equal_nan=True), k
    assert (a.flags, a.warnings) == (b.flags, b.warnings)
    assert a.summary().keys() == b.summary().keys()


def both(ctrl, t_final, tps, **kw):
    """The run with its prefixes, and each prefix and the full run made by itself."""
    r = simulate(None, ctrl, t_final=t_final, prefixes=tps, **kw)
    alone = {tp: simulate(None, ctrl, t_final=tp, **kw) for tp in tps}
    return r, simulate(None, ctrl, t_final=t_final, **kw), alone


KW = dict(reference=paper_reference(), disturbance=paper_disturbance(t_on=0.5, t_off=1.0))


@pytest.mark.parametrize("ctrl", [PID(), PID(sample_time=2e-3)], ids=["continuous", "sampled"])
def test_prefixes_are_the_runs_of_their_own(ctrl):
    r, full, alone = both(ctrl, 1.5, (0.4, 0.75, 1.2), integrator=AutoRK4(), **KW)
    same_result(r, full)
    assert sorted(r.prefixes) == [0.4, 0.75, 1.2]
    for tp, a in alone.items():
        same_result(r.prefixes[tp], a)
        assert r.prefixes[tp].timing["read_off_s"] == 1.5


def test_a_discrete_law_and_records_off_the_prefix_grid():
    """An MPC (its QP every sample, the torque held in between): the end of a prefix falls
    between two records (record_dt 0.005 s, the prefix at 0.403 s) and on a step where the
    full run samples anew, where the run that ends there scores the held torque."""
    ctrl = MPC(sample_time=1e-3)
    r, full, alone = both(ctrl, 0.6, (0.403,), integrator=RK4(5e-4), record_dt=5e-3, **KW)
    same_result(r, full)
    p = r.prefixes[0.403]
    same_result(p, alone[0.403])
    assert p.t[-1] == pytest.approx(0.403) and p.t[-2] == pytest.approx(0.4)


def test_a_prefix_that_needs_more_halving_than_the_full_run():
    """The full run settles at 5e-4 s; the run to 5.2 s (just after the disturbance onset)
    needs 2.5e-4 s, which the full run's check never tried: that step is run by itself."""
    r, full, alone = both(PID(), 15.0, (5.2,))
    same_result(r, full)
    same_result(r.prefixes[5.2], alone[5.2])
    assert len(r.prefixes[5.2].convergence.steps) > len(r.convergence.steps)


def test_divergence_before_and_after_the_prefix():
    """The paper's PID sampled at 0.01 s diverges without a disturbance (SPEC section 6):
    a prefix before that is ``ok`` or not converged, one after it diverged at the same time."""
    ctrl = PID(sample_time=0.01)
    kw = dict(disturbance=zero(), integrator=RK4(1e-3), record_dt=None)
    r = simulate(None, ctrl, t_final=6.0, **kw)
    assert r.status is Status.DIVERGED
    t_div = r.diverged_at
    early, late = round(t_div / 2, 2), round(min(t_div + 0.5, 5.9), 2)
    got = simulate(None, ctrl, t_final=6.0, prefixes=(early, late), **kw)
    same_result(got, r)
    for tp in (early, late):
        same_result(got.prefixes[tp], simulate(None, ctrl, t_final=tp, **kw))
    assert got.prefixes[late].status is Status.DIVERGED
    assert got.prefixes[early].status is not Status.DIVERGED


def test_lanes_and_python_laws_make_their_prefixes_by_themselves(monkeypatch):
    g1, g2 = PIDGains(40.0, 20.0, 1.0, 50.0), PIDGains(10.0, 0.0, 0.5, 20.0)
    kw = dict(integrator=RK4(1e-3, check=False), record_dt=None, **KW)
    calls = []
    real = compiled.run_compiled
    monkeypatch.setattr(sys.modules["armbench.simulate"], "run_compiled",
                        lambda *a, **k: calls.append(k.get("splits")) or real(*a, **k))
    arms = [TwoLinkArm()] * compiled.LANE_MIN_ARMS      # the lane loop: no split
    b = simulate_batch(arms, PID(g1, g2), t_final=1.0, prefixes=(0.5,), **kw)
    b_alone = simulate_batch(arms, PID(g1, g2), t_final=0.5, **kw)
    assert calls[0] == (500,) and calls[1] is None        # asked, then run by itself
    for i in range(len(arms)):
        same_result(b.prefixes[0.5][i], b_alone[i])
    r = simulate(None, NumpyPID(g1, g2), t_final=1.0, prefixes=(0.5,), **kw)
    same_result(r.prefixes[0.5], simulate(None, NumpyPID(g1, g2), t_final=0.5, **kw))


@settings(max_examples=25, deadline=None)
@given(k=st.integers(1, 399), rec=st.sampled_from([1, 3, 7, 50]),
       ts=st.sampled_from([0.0, 2.5e-3]), kp=st.floats(5.0, 400.0))
def test_every_prefix_is_its_own_run(k, rec, ts, kp):
    """Any step of a run ends a run there: every record spacing, continuous and sampled."""
    h = 2.5e-4
    ctrl = PID(PIDGains(kp, 10.0, 1.0, 50.0), sample_time=ts)
    kw = dict(integrator=RK4(h, check=False), record_dt=rec * h, **KW)
    tp = k * h
    r = simulate(None, ctrl, t_final=0.1, prefixes=(tp,), **kw)
    same_result(r.prefixes[tp], simulate(None, ctrl, t_final=tp, **kw))


@pytest.mark.parametrize("bad, match", [((15.0,), "< t_final"), ((0.0,), "> 0"),
                                        ((-1.0,), "> 0"), ((2.0, 2.0), "once"),
                                        (("x",), "final times"), ((float("nan"),), "> 0")])
def test_bad_prefixes_are_named(bad, match):
    with pytest.raises(ValueError, match=f"prefixes: .*{match}"):
        simulate(None, PID(), t_final=15.0, prefixes=bad)
    with pytest.raises(ValueError, match="prefixes"):
        simulate(None, PID(), t_final=1.0, prefixes=(0.10005,),
                 integrator=RK4(1e-3, check=False))


def test_the_paper_studys_short_runs_come_with_its_main_runs():
    sc = builtin_scenario("paper")
    jobs = paper.paper_jobs(sc)
    assert not [j for j in jobs if j[1] == "short"]
    assert all(j[3] == {"prefixes": [paper.SHORT_T]} for j in jobs if j[1] == "main")
    assert paper.paper_jobs(sc, variants=False)[0][3] == {}


def test_the_memory_limit_counts_the_prefixes_records(monkeypatch):
    """The prefixes' records are kept beside the full run's: a run that fits alone can be
    refused with them, by the same one-line limit error."""
    from armbench.limits import LimitError

    kw = dict(t_final=1.0, integrator=RK4(1e-3, check=False), record_dt=None)
    monkeypatch.setenv("ARMBENCH_MAX_MEMORY", "150000")      # the run alone: 112 kB
    simulate(None, PID(), **kw)
    with pytest.raises(LimitError, match="record_dt: recording 1 arm"):
        simulate(None, PID(), prefixes=(0.9,), **kw)


def _pid_only(**integrator) -> "paper.Scenario":
    d = builtin_scenario("paper").to_dict()
    d["controllers"] = [c for c in d["controllers"] if c["type"] == "pid"]
    d["integrator"].update(integrator)
    return paper.Scenario.from_dict(d)


def test_runs_that_cannot_end_on_a_step_are_left_out_with_the_reason():
    """At a step of 0.003 s neither 10 s (the shorter runs) nor 5 s (the transient) is a
    whole number of steps: the study leaves them out and says why, instead of failing."""
    sc = _pid_only(step=0.003, initial_step=0.003)
    assert paper.short_time(sc) is None and paper.transient_time(sc) is None
    jobs = paper.paper_jobs(sc)
    assert [j[1] for j in jobs] == ["main", "undisturbed", "simulink", "forensics"]
    assert jobs[0][3] == {}
    parts = [x["part"] for x in paper.paper_roles(sc)[1]]
    assert "the runs to T = 10 s" in parts
    assert any(p.startswith("the transient runs") for p in parts)
    reasons = {x["part"]: x["reason"] for x in paper.paper_roles(sc)[1]}
    assert "0.003 s" in reasons["the runs to T = 10 s"]


def test_a_controller_sampled_off_the_paper_numerics_grid_skips_only_that_run():
    d = builtin_scenario("paper").to_dict()
    for c in d["controllers"]:
        if c["type"] == "pid":
            c["sample_time"] = 0.002
    sc = paper.Scenario.from_dict(d)
    kinds = {(j[1], j[2]) for j in paper.paper_jobs(sc)}
    assert ("simulink", "pid") not in kinds and ("simulink", "fuzzy") in kinds
    left = {x["part"]: x["reason"] for x in paper.paper_roles(sc)[1]}
    assert "sample_time = 0.002 s" in left["pid at the paper's numerics (ode4 at 0.01 s)"]


def test_the_progress_total_is_the_number_of_runs_reported_done():
    sc = _pid_only()
    said = []
    st = paper.run_paper_study(sc, robustness_samples=0, workers=1, on_step=said.append)
    assert len(said) == paper.progress_total(sc) == 4       # main, T = 10, undisturbed, ode4
    assert "pid (short)" in said and set(st.short) == {"pid"}
    same_result(st.short["pid"], paper._sim(sc, paper._ctrl(sc, "pid"), t_final=10.0))
