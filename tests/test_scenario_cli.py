import json
from pathlib import Path

import pytest

from armbench import Scenario, ScenarioError, builtin_scenario, load_scenario
from armbench.cli import main
from helpers import run_cli, scenario_toml

MINI = scenario_toml("mini", 1.0, 0.001, (0.5, 0.8),
                     '[[controllers]]\nname = "pid"\ntype = "pid"\n')


def test_builtin_round_trip_and_hash():
    sc = builtin_scenario("paper")
    again = Scenario.from_dict(__import__("tomllib").loads(sc.to_toml()))
    assert again.to_dict() == sc.to_dict()
    assert again.hash() == sc.hash()
    other = sc.replace(t_final=10.0)
    assert other.hash() != sc.hash()


@pytest.mark.parametrize("patch, key", [
    ("t_final = -1.0", "t_final: must be > 0"),
    ("bogus = 1", "bogus: unknown key"),
    ('[plant]\np1 = "heavy"', "plant.p1: must be a number"),
    ("[integrator]\nmethod = 'rk4'\nstep = 0.0", "integrator.step: must be > 0"),
    ("[integrator]\nmethod = 'rk4'\nstep = 0.0035", "integrator.step: 0.0035 s must divide"),
    ("[integrator]\nmethod = 'euler'", "integrator.method: must be 'auto' or 'rk4'"),
])
def test_bad_values_give_one_line_naming_the_key(tmp_path, patch, key):
    base = 'name = "x"\n[[controllers]]\ntype = "pid"\n'
    # put top-level keys first, tables after
    text = (patch + "\n" + base) if not patch.startswith("[") else (base.replace(
        "[[controllers]]", patch + "\n[[controllers]]"))
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(ScenarioError) as exc:
        load_scenario(f)
    assert key in str(exc.value)
    assert "\n" not in str(exc.value)


def test_bad_controller_and_signal_keys(tmp_path):
    cases = {
        '[[controllers]]\ntype = "lqg"\n': "controllers[0].type: must be one of",
        '[[controllers]]\ntype = "pid"\n[controllers.joint1]\nkp = 1\nfoo = 2\n':
            "controllers[0].joint1.foo: unknown key",
        '[[controllers]]\ntype = "pid"\nsample_time = 0.003\n[integrator]\nmethod="rk4"\n'
        'step = 0.002\n': "must divide",
        '[[reference.terms]]\nkind = "sinusoid"\nomega = [1, 2, 3]\n[[controllers]]\ntype="pid"\n':
            "reference.terms[0].omega: must be a list of 2 numbers",
        '[[disturbance.terms]]\nkind = "noise"\nseed = 1.5\n[[controllers]]\ntype="pid"\n':
            "disturbance.terms[0].seed: must be an integer",
    }
    for text, msg in cases.items():
        f = tmp_path / "bad.toml"
        f.write_text(text)
        with pytest.raises(ScenarioError, match=msg.replace("[", r"\[").replace("]", r"\]")):
            load_scenario(f)


def test_cli_run_writes_outputs(tmp_path):
    sc = tmp_path / "mini.toml"
    sc.write_text(MINI)
    out = tmp_path / "res"
    p = run_cli("run", str(sc), "--out", str(out))
    assert p.returncode == 0, p.stderr
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["scenario_hash"] == load_scenario(sc).hash()
    rec = doc["controllers"]["pid"]
    assert rec["status"] in ("ok", "not_converged") and len(rec["IAE"]) == 4
    assert len(rec["ITAE"]) == 4 and isinstance(rec["converged"], bool)
    header = (out / "timeseries_pid.csv").read_text().splitlines()[0]
    assert header.startswith("t,q1,q1dot,q2,q2dot")
    assert load_scenario(out / "scenario.toml").hash() == doc["scenario_hash"]


def test_cli_bad_input_exit_2_and_nothing_written(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(MINI.replace("t_final = 1.0", "t_final = -3"))
    out = tmp_path / "res"
    p = run_cli("run", str(bad), "--out", str(out))
    assert p.returncode == 2
    assert p.stderr.strip().count("\n") == 0 and "t_final" in p.stderr
    assert "Traceback" not in p.stderr
    assert not out.exists()
    assert not list(tmp_path.glob(".res*"))
    p = run_cli("run", "--no-such-option")
    assert p.returncode == 2 and "Traceback" not in p.stderr
    p = run_cli("run", str(tmp_path / "missing.toml"))
    assert p.returncode == 2 and "cannot be read" in p.stderr


def test_cli_simulink_preset_reports_divergence(tmp_path):
    sc = tmp_path / "mini.toml"
    sc.write_text(MINI.replace("t_final = 1.0", "t_final = 6.0").replace(
        "t_on = 0.5\nt_off = 0.8", "t_on = 5.0\nt_off = 10.0"))
    out = tmp_path / "res"
    main_rc = run_cli("run", str(sc), "--preset", "simulink", "--out", str(out))
    assert main_rc.returncode == 0, main_rc.stderr
    doc = json.loads((out / "metrics.json").read_text())
    rec = doc["controllers"]["pid"]
    assert rec["status"] == "diverged" and rec["IAE"] is None
    assert 5.0 < rec["diverged_at"] < 5.2


def test_help_everywhere():
    for args in (["--help"], ["run", "--help"]):
        p = run_cli(*args)
        assert p.returncode == 0 and "Usage" in p.stdout


def test_main_function_exit_codes(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["run", str(tmp_path / "nope.toml")])
    assert exc.value.code == 2
    assert Path(tmp_path / "nope.toml").exists() is False
