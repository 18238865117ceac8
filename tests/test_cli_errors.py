"""Inputs that used to crash, and what a person sees: one line and exit 2, never a
traceback; progress and data lines readable off a terminal."""

import os

import pytest

import armbench as ab
from armbench.limits import LimitError, check_memory, memory_limit
from helpers import cli_main, run_cli, scenario_toml

PID = '[[controllers]]\nname = "pid"\ntype = "pid"\n'


def _one_line_exit_2(code, err, needle):
    assert code == 2, err
    assert err.count("\n") == 1 and err.startswith("error: ") and needle in err, err
    assert "Traceback" not in err


@pytest.mark.parametrize("body, needle", [
    ("[integrator]\nmethod = 'rk4'\nstep = 1e-300\n" + PID,
     "integrator.step: 1e-300 s gives 3e+301 steps"),
    ("[integrator]\nmin_step = 1e-300\n" + PID, "integrator.min_step: 1e-300 s gives"),
    ("[integrator]\nrecord_dt = 1e-12\nmethod = 'rk4'\nstep=1e-6\n" + PID,
     "integrator.record_dt: recording every 5e-07 s of 15 s at 2 step sizes would need"),
    ("[[disturbance.terms]]\nkind = 'noise'\nn_components = 100000000\n" + PID,
     "disturbance.terms[0].n_components: 100000000 sinusoids per channel would need"),
    ("[[disturbance.terms]]\nkind = 'noise'\nseed = -1\n" + PID,
     "disturbance.terms[0].seed: must be an integer >= 0"),
])
def test_sizes_over_the_limits_are_refused_before_allocation(tmp_path, body, needle):
    scen = tmp_path / "s.toml"
    scen.write_text('name = "x"\nt_final = 15.0\n' + body)
    _one_line_exit_2(*cli_main("run", "--no-figures", scen, "--out", tmp_path / "o")[::2], needle)
    assert not (tmp_path / "o").exists()


def test_memory_limit_is_stated_and_settable(monkeypatch):
    assert memory_limit() == 4 * 2**30
    monkeypatch.setenv("ARMBENCH_MAX_MEMORY", "1M")
    with pytest.raises(LimitError, match=r"memory limit of 1 MiB \(set ARMBENCH_MAX_MEMORY"):
        check_memory("x", 2**21, "a test")
    monkeypatch.setenv("ARMBENCH_MAX_MEMORY", "lots")
    with pytest.raises(LimitError, match="ARMBENCH_MAX_MEMORY: must be a size"):
        memory_limit()


@pytest.mark.parametrize("args, needle", [
    (["montecarlo", "--seed", "-1", "--out", "o"], "'--seed'"),
    (["montecarlo", "--scheduler", "tcp:/127.0.0.1", "--out", "o"], "--scheduler: must be an address"),
    (["montecarlo", "--scheduler", "tcp://127.0.0.1:99999", "--out", "o"], "port 1-65535"),
    (["montecarlo", "--step", "1e-300", "--out", "o"], "--step: 1e-300 s gives"),
    (["montecarlo", "--step", "nan", "--out", "o"], "--step: must be a finite number > 0"),
    (["paper", "--seed", "-3", "--out", "o"], "'--seed'"),
    (["fis", "rules", "nan", "0"], "inputs: must be finite numbers"),
    (["run", "--out", ".."], "--out '"),
])
def test_crashes_became_one_line_errors(tmp_path, args, needle):
    code, _, err = cli_main(*args, cwd=tmp_path)
    _one_line_exit_2(code, err, needle)
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_dead_worker_during_cluster_start_is_one_line(tmp_path):
    from armbench.studies.montecarlo import ClusterError, start_local_cluster

    with pytest.raises(ClusterError, match="--workers: the local Dask cluster failed to start"):
        start_local_cluster(1, {}, warm=lambda sc: os._exit(1))


def test_python_api_errors_name_the_argument():
    with pytest.raises(ValueError, match="t_final: must be a number > 0"):
        ab.simulate(None, ab.PID(), t_final=-1.0)
    with pytest.raises(ValueError, match=r"integrator.step: must be a number > 0"):
        ab.RK4(step=0.0)
    with pytest.raises(LimitError, match="integrator.step: 1e-300 s gives"):
        ab.simulate(None, ab.PID(), t_final=1.0, integrator=ab.RK4(step=1e-300, check=False))
    with pytest.raises(ValueError, match="n_components: must be an integer >= 1"):
        ab.signals.band_limited_noise(n_components=0)
    with pytest.raises(ValueError, match="x0: must be finite"):
        ab.simulate(None, ab.PID(), t_final=0.01, x0=[0, 0, float("nan"), 0])
    with pytest.raises(ValueError, match=r"x0: must have shape \(4,\)"):
        ab.simulate(None, ab.PID(), t_final=0.01, x0=[0, 0, 1])
    with pytest.raises(ValueError, match="record_dt: must be a number > 0 s or None"):
        ab.simulate(None, ab.PID(), t_final=0.01, record_dt=-1.0)
    with pytest.raises(ValueError, match="plants: must be a plant"):
        ab.simulate_batch("arm", ab.PID(), t_final=0.01)
    with pytest.raises(ValueError, match="controller: must follow the Controller protocol"):
        ab.simulate(None, "pid", t_final=0.01)
    with pytest.raises(ValueError, match="integrator: must be armbench.RK4 or armbench.AutoRK4"):
        ab.simulate(None, ab.PID(), t_final=0.01, integrator="rk4")
    with pytest.raises(ValueError, match="t_step: must be a finite time"):
        ab.signals.step(float("inf"))


def test_progress_lines_and_unwrapped_output_off_a_terminal(tmp_path):
    scen = tmp_path / "s.toml"
    scen.write_text(scenario_toml("a-scenario-name-long-enough-to-pass-eighty-columns" * 2, 0.2,
                                  0.001, (0.05, 0.1), PID, integrator="check = false\n"))
    out = tmp_path / ("deep-folder-name-" * 6) / "results"
    p = run_cli("run", "--no-figures", str(scen), "--out", str(out))
    assert p.returncode == 0, p.stderr
    assert "simulating pid (0/1)" in p.stderr and "done in" in p.stderr   # stderr is a pipe
    lines = p.stdout.splitlines()
    assert f"results written to {out}" in lines                           # one line, > 80 columns
    assert any(line.startswith("pid: ok, step 0.001 s, IAE e1..e4 = ") for line in lines)


def test_help_shows_full_option_names_and_markup_is_not_swallowed(tmp_path):
    p = run_cli("paper", "--help")
    assert "--robustness-samples" in p.stdout
    scen = tmp_path / "s.toml"
    scen.write_text(scenario_toml("m", 0.2, 0.001, (0.05, 0.1), PID, integrator="check = false\n"))
    code, out, err = cli_main("montecarlo", scen, "--samples", "1", "--out", tmp_path / "mc",
                              "--threads", "1")
    assert code == 0, err
    assert "no [uncertainty] in the scenario: every parameter uniform +-20 %" in out


@pytest.mark.parametrize("body, needle", [
    ("t_final = " + "9" * 400 + "\n" + PID, "t_final: must be a finite number, got an integer of 400"),
    ("[integrator]\nrecord_dt = 1e20\n" + PID, "integrator.record_dt: must be <= t_final"),
    ("[integrator]\nmethod = 'rk4'\nstep = 5e-324\n" + PID, "integrator.step: too small to halve"),
    ('[[controllers]]\ntype = "pid"\nsample_time = 1e18\n', "sample_time: must be <= 1e4 s"),
    ('[[controllers]]\ntype = "pid"\nsample_time = 0.0001\n', "must not exceed controllers 'pid'"),
    ('[[controllers]]\ntype = "pid"\nname = "' + "a" * 65 + '"\n', "name: must be 1 to 64 ASCII"),
    ('[[controllers]]\ntype = "fuzzy"\nmode = "matlab"\nn_points = 1000000000000\n',
     "n_points: must be an integer in [3, 100001]"),
    ("[[disturbance.terms]]\nkind = 'impulse'\narea = [5.0, 5.0]\nt = 0.05\nwidth = 0.0001\n" + PID,
     "disturbance.terms[0].width: must be >= 10 integration steps (0.01 s)"),
])
def test_values_that_crashed_or_were_silently_wrong(tmp_path, body, needle):
    scen = tmp_path / "s.toml"
    scen.write_text('name = "x"\nt_final = 1.0\n' + body if not body.startswith("t_final") else body)
    _one_line_exit_2(*cli_main("run", "--no-figures", scen, "--out", tmp_path / "o")[::2], needle)


def test_byte_order_mark_help_and_version(tmp_path):
    scen = tmp_path / "s.toml"
    scen.write_bytes("\ufeff".encode() + b'name = "bom"\n' + PID.encode())
    code, out, err = cli_main("check", scen)
    assert code == 0 and "scenario 'bom'" in out, err
    code, out, _ = cli_main()
    assert code == 0 and out.startswith("Usage: ") and "montecarlo" in out
    code, out, _ = cli_main("--version")
    assert code == 0 and out.strip() == ab.__version__


def test_paper_maps_controllers_to_the_paper_by_type(tmp_path):
    import json

    scen = tmp_path / "s.toml"
    scen.write_text('name = "swap"\nt_final = 1.0\n[integrator]\nmethod = "rk4"\n'
                    'check = false\n[[controllers]]\nname = "fuzzy"\ntype = "pid"\n'
                    '[[controllers]]\nname = "pid"\ntype = "fuzzy"\n')
    code, out, err = cli_main("paper", "--scenario", scen, "--out", tmp_path / "o",
                              "--robustness-samples", "0", "--compare-trials", "0", "--no-figures")
    assert code == 0, err
    doc = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert doc["paper_roles"] == {"fuzzy": "pid", "pid": "fuzzy"}
    assert "no controller of type mpc" in json.dumps(doc["paper_left_out"])
    assert "fuzzy (pid)" in out and "left out:" in out


def test_montecarlo_limits(tmp_path):
    _one_line_exit_2(*cli_main("montecarlo", "--samples", "1000000000000", "--out",
                               tmp_path / "o")[::2], "--samples: 1000000000000 samples")
    scen = tmp_path / "s.toml"
    scen.write_text('name = "x"\nt_final = 1.0\n[[controllers]]\ntype = "mpc"\nsample_time = 0.01\n')
    _one_line_exit_2(*cli_main("montecarlo", scen, "--step", "0.004", "--out", tmp_path / "o2")[::2],
                     "must divide controllers 'mpc' sample_time = 0.01 s")


def _script(*argv: str, extra: str = ""):
    """``cli.script()`` (the command line's entry) in a fresh interpreter."""
    import subprocess
    import sys

    code = ("import atexit, sys\nfrom armbench import cli\n" + extra +
            f"sys.argv = ['armbench', *{list(argv)!r}]\ncli.script()\nprint('not reached')\n")
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)


def test_script_ends_with_the_commands_code_its_output_and_exit_handlers():
    """The entry point ends the process itself (no interpreter teardown): what was printed
    reaches a pipe, exit handlers still run, and the exit code is the command's."""
    r = _script("version", extra="atexit.register(lambda: print('handler ran'))\n")
    assert r.returncode == 0, r.stderr
    assert r.stdout.split("\n")[:2] == [ab.__version__, "handler ran"]
    r = _script("run", "/no/such/scenario.toml")
    _one_line_exit_2(r.returncode, r.stderr, "/no/such/scenario.toml")
    assert "not reached" not in r.stdout


def test_report_tables_import_without_matplotlib():
    """``armbench paper`` imports the writers (matplotlib) in a process of its own, not in
    the one that runs the study."""
    import subprocess
    import sys

    code = ("import importlib, sys, armbench.cli, armbench.report.tables\n"
            "print(any(m.startswith('matplotlib') for m in sys.modules))\n"
            "importlib.import_module(armbench.cli.REPORT_WRITERS)\n"
            "print('matplotlib.pyplot' in sys.modules)\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.stdout.split() == ["False", "True"], r.stderr     # and the writers load it


@pytest.mark.parametrize("command, kept", [("paper", None), ("run", None),
                                           ("montecarlo", "Monte-Carlo chunks"),
                                           ("tune", "trials"), ("compare", "trials")])
def test_an_interrupt_says_what_is_kept_by_the_command(monkeypatch, capsys, command, kept):
    """Ctrl-C (click's abort, reported as a return code): exit 130 and one line that says
    what a rerun resumes from, only for the commands that keep anything."""
    import armbench.cli as cli

    monkeypatch.setattr(cli, "app", lambda args, standalone_mode: 1)
    with pytest.raises(SystemExit) as e:
        cli.main([command, "x.toml"])
    assert e.value.code == 130
    err = capsys.readouterr().err.strip()
    assert err.startswith("interrupted")
    assert (kept in err) if kept else err == "interrupted"
