"""Generated bad scenario and .fis files through the command line: every one ends with
exit 0 or exit 2 and, on bad input, one error line on stderr; never a traceback, and no
file outside ``--out`` changes."""

import contextlib
import tempfile
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from armbench.controllers.fuzzy import dumps_fis, paper_systems
from helpers import cli_main, scenario_toml, tree

SCENARIO = scenario_toml("fuzz", 0.02, 0.001, (0.005, 0.015), """
[[disturbance.terms]]
kind = "noise"
std = [1.0, 2.0]
n_components = 8
seed = 3
window = [0.0, 0.01]
[plant]
p1 = 0.0398
[[controllers]]
name = "pid"
type = "pid"
[controllers.joint1]
kp = 86.4
[[controllers]]
name = "fuzzy"
type = "fuzzy"
fis = ["K1.fis", "K3.fis"]
[[controllers]]
name = "mpc"
type = "mpc"
sample_time = 0.01
q = [1e3, 1, 1e3, 1]
[uncertainty]
p1 = { dist = "uniform", rel = 0.2 }
""", integrator="check = false\nrecord_dt = 0.001\n")
FIS = [dumps_fis(f) for f in paper_systems()]

VALUES = ["-1", "0", "1e-300", "1e300", "nan", "inf", "-inf", '"two"', "1e8", "100000000",
          "true", "[]", "[1, 2]", "[1, 2, 3]", "{}", "0.0035", "-0.0", "2", "0.5", "''", "abc",
          '"pid"', '"fuzzy"', '"mpc"', '"nosuch"', '"missing.fis"', '"K3.fis"', "'mamdani'",
          "'sugeno'", "[0 0]", "(1)", "5 5, 5 (1) : 1", "0, 0 (0) : 2", "9 9, 9 (1) : 1"]
KEYS = ["bogus", "t_final", "step", "kind", "type", "fis", "n_components", "record_dt",
        "NumRules", "NumMFs", "NumInputs", "Range", "MF1", "name", "window", "seed"]


@st.composite
def mutated(draw, text: str) -> bytes:
    """``text`` with one to three edits: lines dropped, repeated, cut; values, keys and
    bytes replaced."""
    lines = text.split("\n")
    for _ in range(draw(st.integers(1, 3))):
        i = draw(st.integers(0, len(lines) - 1))
        op = draw(st.sampled_from(["drop", "repeat", "value", "key", "swap", "cut"]))
        if op == "drop" and len(lines) > 1:
            del lines[i]
        elif op == "repeat":
            lines.insert(i, lines[i])
        elif op == "value" and "=" in lines[i]:
            k = lines[i].split("=", 1)[0]
            lines[i] = f"{k}={draw(st.sampled_from(VALUES))}"
        elif op == "value":
            lines[i] = draw(st.sampled_from(VALUES))
        elif op == "key" and "=" in lines[i]:
            lines[i] = draw(st.sampled_from(KEYS)) + "=" + lines[i].split("=", 1)[1]
        elif op == "swap":
            j = draw(st.integers(0, len(lines) - 1))
            lines[i], lines[j] = lines[j], lines[i]
        elif op == "cut":
            lines = lines[:i] or [""]
    data = "\n".join(lines).encode()
    if draw(st.booleans()) and draw(st.integers(0, 9)) == 0:       # now and then: not UTF-8
        k = draw(st.integers(0, len(data)))
        data = data[:k] + b"\xff\xfe" + data[k:]
    return data


@contextlib.contextmanager
def project(scenario: bytes, k1: bytes):
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        (d / "s.toml").write_bytes(scenario)
        (d / "K1.fis").write_bytes(k1)
        (d / "K3.fis").write_text(FIS[1])
        yield d


def _judge(code, err):
    """Exit 0 or 2; besides progress lines (``[  t s] ...``) and notes, stderr holds
    nothing on success and exactly one ``error:`` line on bad input."""
    assert code in (0, 2), err
    assert "Traceback" not in err, err
    said = [ln for ln in err.splitlines() if not ln.startswith(("[", "note: "))]
    assert said == ([] if code == 0 else said[:1]) and len(said) == (code == 2), err
    if code == 2:
        assert said[0].startswith("error: "), err


FUZZ = settings(max_examples=120, deadline=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


@FUZZ
@given(mutated(SCENARIO))
def test_generated_bad_scenarios_exit_0_or_2_with_one_line(data):
    with project(data, FIS[0].encode()) as d:
        before = tree(d)
        code, _, err = cli_main("check", "s.toml", cwd=d)
        _judge(code, err)
        assert tree(d) == before


@FUZZ
@given(mutated(FIS[0]))
def test_generated_bad_fis_files_exit_0_or_2_with_one_line(data):
    with project(SCENARIO.encode(), data) as d:
        before = tree(d)
        for args in (("fis", "rules", "0.1", "-3", "--fis", "K1.fis"), ("check", "s.toml")):
            code, _, err = cli_main(*args, cwd=d)
            _judge(code, err)
        assert tree(d) == before


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mutated(SCENARIO), st.booleans())
def test_generated_scenarios_run_or_refuse_without_touching_other_files(data, existing):
    with project(data, FIS[0].encode()) as d:
        if existing:       # an earlier run's results: replaced whole, or left as they were
            assert cli_main("run", "--out", "out", "--t-final", "0.002", "--no-figures", cwd=d)[0] == 0
        before = tree(d)
        code, _, err = cli_main("run", "s.toml", "--out", "out", "--t-final", "0.002", "--no-figures",
                                cwd=d)
        _judge(code, err)
        after = tree(d)
        outside = {k: v for k, v in after.items() if not k.startswith("out/")}
        assert outside == {k: v for k, v in before.items() if not k.startswith("out/")}
        if code == 0:
            assert {"out/.armbench.json", "out/metrics.json", "out/scenario.toml"} <= set(after)
        else:
            assert {k: v for k, v in after.items() if k.startswith("out/")} == \
                {k: v for k, v in before.items() if k.startswith("out/")}
