"""armbench tune and compare: Optuna studies that resume, penalise and report honestly."""

import json

import numpy as np
import pandas as pd
import pytest

from armbench import cli
from armbench.config import ScenarioError
from armbench.studies.scenario import Scenario, builtin_scenario
from armbench.studies.spaces import space_for
from armbench.studies.tune import (
    PENALTY_DIVERGED,
    PENALTY_NOT_CONVERGED,
    evaluate,
    make_plan,
    objective,
    open_study,
    pareto_front,
    run_tune,
    trial_scenario,
    trials_frame,
    write_outputs,
)


def _scenario(t_final=1.0) -> Scenario:
    d = builtin_scenario("paper").to_dict()
    d.update(t_final=t_final, x0=[0.2, 0.0, 1.0, 0.0])
    d["arena"] = {"u_max": 100.0}
    d["controllers"] = [{"name": "p", "type": "pid", "joint1": {"kp": 500.0, "ki": 0.0, "kd": 0.0},
                         "joint2": {"kp": 500.0, "ki": 0.0, "kd": 0.0}},
                        {"name": "pid", "type": "pid"}]
    return Scenario.from_dict(d)


def test_a_p_design_tunes_only_its_proportional_gains():
    sc = _scenario()
    p = space_for("pid", sc.to_dict()["controllers"][0], 2)
    assert [q.name for q in p.params] == ["joint1.kp", "joint2.kp"]
    full = space_for("pid", sc.to_dict()["controllers"][1], 2)
    assert len(full.params) == 6
    t = trial_scenario(make_plan(sc, "p", 3).scenario, "p", "pid", {"joint1.kp": 7.0,
                                                                 "joint2.kp": 9.0})
    s = t.controllers[0].settings
    assert (s.joints[0].kp, s.joints[1].kp, s.joints[0].ki, s.joints[0].kd) == (7.0, 9.0, 0.0, 0.0)
    assert s.u_max == (100.0, 100.0)            # the arena's limit reaches the trial


def test_a_trial_is_the_scenario_run_of_its_design():
    sc = _scenario()
    plan = make_plan(sc, "p", 3)
    r = evaluate(plan.scenario, "p", "pid", {"joint1.kp": 500.0, "joint2.kp": 500.0})
    from armbench.studies.run import run_scenario

    ref = run_scenario(sc, controllers=["p"])["p"]
    assert r["status"] == ref.status.value
    assert r["iae_pos"] == pytest.approx(ref.metrics["IAE"][0] + ref.metrics["IAE"][2], rel=1e-12)
    assert r["peak_u"] <= 100.0
    assert r["rms_u"] == pytest.approx(np.sqrt(sum(ref.metrics["effort"]) / 1.0), rel=1e-12)


def test_penalties_order_ok_before_not_converged_before_diverged():
    ok = objective({"status": "ok", "iae_pos": 3.0, "rms_u": 5.0}, True)
    nc = objective({"status": "not_converged", "iae_pos": 3.0, "rms_u": 5.0}, True)
    early = objective({"status": "diverged", "diverged_at": 0.1, "t_final": 1.0}, False)
    late = objective({"status": "diverged", "diverged_at": 0.9, "t_final": 1.0}, False)
    err = objective({"status": "error"}, False)
    assert ok == (3.0, 5.0) and nc[0] == 3.0 + PENALTY_NOT_CONVERGED and nc[1] > 1e3
    assert PENALTY_DIVERGED < late[0] < early[0] < err[0]


def test_the_pareto_front_is_the_non_dominated_ok_trials():
    rng = np.random.default_rng(1)
    pts = rng.random((60, 2))
    df = pd.DataFrame({"iae_pos": pts[:, 0], "rms_u": pts[:, 1],
                       "status": ["ok"] * 55 + ["diverged"] * 5})
    got = set(pareto_front(df).tolist())
    want = {i for i in range(55) if not any(
        (pts[j] <= pts[i]).all() and (pts[j] < pts[i]).any() for j in range(55))}
    assert got == want


def test_an_interrupted_tune_resumes_to_its_budget(tmp_path):
    sc = _scenario()
    plan = make_plan(sc, "p", 4, seed=5)
    study = run_tune(plan, tmp_path, jobs=2)
    first = trials_frame(study, plan)
    assert (first["state"] == "COMPLETE").sum() == 4
    # an interruption leaves a trial running: it is failed and asked again on resume
    stale = open_study(plan, tmp_path).ask()
    stale.suggest_float("joint1.kp", 1.0, 1e5, log=True)
    stale.suggest_float("joint2.kp", 1.0, 1e5, log=True)
    plan6 = make_plan(sc, "p", 6, seed=5)
    study = run_tune(plan6, tmp_path, jobs=1)
    df = trials_frame(study, plan6)
    done = df[df["state"] == "COMPLETE"]
    assert len(done) == 6 and (df["state"] == "FAIL").sum() == 1
    # the four earlier trials are kept as they were
    pd.testing.assert_frame_equal(done.iloc[:4][["param.joint1.kp", "iae_pos"]].reset_index(drop=True),
                                  first[["param.joint1.kp", "iae_pos"]].reset_index(drop=True))
    # and the stale trial's point was asked again
    kp = df.loc[df["state"] == "FAIL", "param.joint1.kp"].iloc[0]
    assert kp in done["param.joint1.kp"].to_numpy()
    s = write_outputs(study, plan6, tmp_path, figures=False)
    assert s["completed"] == 6 and (tmp_path / "trials.parquet").exists()
    assert s["best"]["iae_pos"] == pytest.approx(done[done["status"] == "ok"]["iae_pos"].min())


def test_cmaes_is_one_objective_and_unknown_controllers_are_refused():
    sc = _scenario()
    with pytest.raises(ScenarioError, match="cmaes"):
        make_plan(sc, "p", 3, sampler="cmaes", pareto=True)
    with pytest.raises(ScenarioError, match="--controller"):
        make_plan(sc, "nope", 3)


def test_the_cli_tunes_and_refuses_another_study_in_the_folder(tmp_path, capsys):
    f = tmp_path / "s.toml"
    f.write_text(_scenario().to_toml())
    out = tmp_path / "t"
    with pytest.raises(SystemExit) as e:
        cli.main(["tune", str(f), "--controller", "p", "--trials", "3", "--out", str(out),
                  "--jobs", "1", "--no-figures"])
    assert e.value.code == 0
    doc = json.loads((out / "tune.json").read_text())
    assert doc["completed"] == 3 and doc["best"]["peak_u"] <= 100.0
    with pytest.raises(SystemExit) as e:
        cli.main(["tune", str(f), "--controller", "pid", "--trials", "3", "--out", str(out)])
    assert e.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("error: --out") and "another" in err[-1]


@pytest.mark.slow
def test_compare_writes_every_family_and_no_design_exceeds_the_limit(tmp_path):
    from armbench.studies.fair import run_compare

    sc = _scenario(t_final=2.0)
    doc = run_compare(sc, tmp_path / "c", trials=4, samples=4, jobs=2, figures=True)
    saved = json.loads((tmp_path / "c" / "compare.json").read_text())
    assert set(saved["families"]) == {"p", "pid"}
    for f in saved["families"].values():
        b = f["best"]
        assert set(b) >= {"params", "status", "IAE", "ITAE", "peak_u", "rms_u"}
        assert b["peak_u"] <= 100.0 + 1e-9
        assert all(set(p) >= {"IAE", "rms_u", "params"} for p in f["pareto"])
    assert (tmp_path / "c" / "figures" / "pareto.png").stat().st_size > 1000
    assert "Tracking at equal effort" in (tmp_path / "c" / "report.md").read_text()
    assert doc["montecarlo"]["n_samples"] == 4


@pytest.mark.slow
def test_trials_run_on_a_dask_cluster(tmp_path):
    from armbench.studies.montecarlo import start_local_cluster

    sc = _scenario()
    plan = make_plan(sc, "p", 3, seed=2)
    cl, client = start_local_cluster(1)           # a worker process on loopback
    try:
        study = run_tune(plan, tmp_path, jobs=2, client=client)
    finally:
        client.close()
        cl.close()
    df = trials_frame(study, plan)
    assert (df["state"] == "COMPLETE").sum() == 3 and df["iae_pos"].notna().all()
    # the same trial on the local thread gives the same numbers
    row = df.iloc[0]
    again = evaluate(plan.scenario, "p", "pid", {"joint1.kp": row["param.joint1.kp"],
                                                 "joint2.kp": row["param.joint2.kp"]})
    assert again["iae_pos"] == row["iae_pos"]


def test_a_seeded_study_is_the_same_whatever_the_jobs_and_the_timing(tmp_path, monkeypatch):
    """Trial k is asked knowing exactly trials 0..k-jobs, told in order: the trials do not
    depend on which finished first (they did when each was told as it finished)."""
    import random
    import time

    import armbench.studies.tune as tune

    def fake(plan_doc, controller, type_name, values):
        time.sleep(random.random() * 0.02)           # finishing order: chance
        kp1, kp2 = values["joint1.kp"], values["joint2.kp"]
        return {"status": "ok", "iae_pos": float(np.log(kp1 / 300.0) ** 2 +
                                                 np.log(kp2 / 3000.0) ** 2),
                "rms_u": 1.0, "peak_u": 1.0, "step": 1e-3, "t_final": 1.0}

    monkeypatch.setattr(tune, "evaluate", fake)
    sc = _scenario()
    plan = make_plan(sc, "p", 12, seed=3)
    got = {1: [], 3: []}
    for k, jobs in enumerate((1, 3, 3, 1, 3)):
        (tmp_path / str(k)).mkdir()
        study = run_tune(plan, tmp_path / str(k), jobs=jobs)
        df = trials_frame(study, plan)
        assert (df["state"] == "COMPLETE").sum() == 12
        got[jobs].append(df[["param.joint1.kp", "param.joint2.kp", "objective"]].to_numpy())
    for runs in got.values():
        for g in runs[1:]:
            np.testing.assert_array_equal(g, runs[0])
    assert not np.array_equal(got[1][0], got[3][0])   # three ahead: other points after the startup
