"""Reading .fis files strictly: every count checked against the content, every field
parsed, errors naming file, line and field; a run whose rules never fire says so."""

import json

import pytest

from armbench.controllers.fuzzy import FisFormatError, dumps_fis, loads_fis, paper_systems, read_fis
from helpers import cli_main, scenario_toml

GOOD = dumps_fis(paper_systems()[0])


def _cut_before(marker: str) -> str:
    return GOOD[:GOOD.index(marker)]


@pytest.mark.parametrize("text, needle", [
    (_cut_before("[Rules]"), "NumRules=25 but the file has 0 rule lines and there is no [Rules]"),
    (GOOD.rsplit("\n", 4)[0] + "\n", "NumRules=25 but the file has 22 rule lines"),
    (_cut_before("[Input2]"), "section [Input2] missing (NumInputs=2)"),
    (_cut_before("[Output1]"), "section [Output1] missing"),
    (_cut_before("MF4='H'"), "MF4 missing (NumMFs=5)"),
    (GOOD.replace("NumInputs=2", "NumInputs=two"), "line 5: NumInputs must be an integer, got 'two'"),
    (GOOD.replace("NumMFs=5", "NumMFs=5.5", 1), "NumMFs must be an integer, got '5.5'"),
    (GOOD.replace("NumMFs=5", "NumMFs=4", 1), "MF5 beyond NumMFs=4"),
    (GOOD.replace("NumOutputs=1", "NumOutputs=0"), "NumOutputs must be >= 1"),
    (GOOD.replace("1 1, 1 (1) : 1", "1 1, 1 (abc) : 1"), "rule weight must be a number in [0, 1], got 'abc'"),
    (GOOD.replace("1 1, 1 (1) : 1", "1 1, 1 (1.5) : 1"), "rule weight must be in [0, 1]"),
    (GOOD.replace("1 1, 1 (1) : 1", "1 6, 1 (1) : 1"), "index 6 of 'q1dot' is out of range"),
    (GOOD.replace("1 1, 1 (1) : 1", "1 1, -9 (1) : 1"), "index -9 of 'K1' is out of range"),
    (GOOD.replace("1 1, 1 (1) : 1", "1 1, 1 (1) : 3"), "connection must be 1 (AND) or 2 (OR)"),
    (GOOD.replace("1 1, 1 (1) : 1", "1, 1 (1) : 1"), "rule needs 2 antecedent and 1 consequent"),
    (GOOD.replace("Range=[-1.5 1.5]", "Range=[-1.5 nan]"), "Range: expected finite numbers"),
    (GOOD.replace("Range=[-1.5 1.5]", "Range=[-1.5]"), "Range must be [lo hi]"),
    (GOOD.replace("[Input2]", "[Input1]"), "section [Input1] repeated"),
    (GOOD + "\n[Input3]\nName='x'\n", "section [Input3] beyond NumInputs=2"),
])
def test_bad_fis_names_file_line_and_field(text, needle):
    with pytest.raises(FisFormatError) as exc:
        loads_fis(text, "bad.fis")
    msg = str(exc.value)
    assert needle in msg and msg.startswith("bad.fis") and "\n" not in msg


def test_good_fis_still_reads_and_round_trips():
    assert dumps_fis(loads_fis(GOOD)) == GOOD


def test_non_utf8_fis_and_scenario_are_one_line_errors(tmp_path):
    bad = tmp_path / "bad.fis"
    bad.write_bytes(GOOD.encode().replace(b"Name='q1'", b"Name='q\xe91'"))
    with pytest.raises(FisFormatError, match=r"bad.fis, line 15: not UTF-8 text \(byte 0xe9"):
        read_fis(bad)
    code, _, err = cli_main("fis", "rules", "0", "0", "--fis", bad)
    assert code == 2 and err.count("\n") == 1 and "not UTF-8" in err
    scen = tmp_path / "s.toml"
    scen.write_bytes(b'name = "caf\xe9"\n')
    code, _, err = cli_main("run", "--no-figures", scen, "--out", tmp_path / "out")
    assert code == 2 and "line 1: not UTF-8" in err
    assert not (tmp_path / "out").exists()


def test_truncated_fis_in_a_scenario_is_refused_before_anything_runs(tmp_path):
    (tmp_path / "K1.fis").write_text(_cut_before("[Rules]"))
    (tmp_path / "K3.fis").write_text(dumps_fis(paper_systems()[1]))
    scen = tmp_path / "s.toml"
    scen.write_text(scenario_toml("t", 0.1, 0.001, (0.0, 0.05), '[[controllers]]\ntype = "fuzzy"\n'
                                  'fis = ["K1.fis", "K3.fis"]\n'))
    code, _, err = cli_main("run", "--no-figures", scen, "--out", tmp_path / "out")
    assert code == 2 and "K1.fis" in err and "NumRules=25" in err
    assert not (tmp_path / "out").exists()


def test_rules_that_never_fire_are_flagged_and_printed(tmp_path):
    # every input set far outside the universe: inputs are clipped to it, nothing fires
    text = GOOD
    for lo, mid, hi in (("-2.25", "-1.5", "-0.75"), ("-1.5", "-0.75", "0"), ("-0.75", "0", "0.75"),
                        ("0", "0.75", "1.5"), ("0.75", "1.5", "2.25")):
        text = text.replace(f"[{lo} {mid} {hi}]", "[10 11 12]", 1)
    (tmp_path / "K1.fis").write_text(text)
    (tmp_path / "K3.fis").write_text(dumps_fis(paper_systems()[1]))
    scen = tmp_path / "s.toml"
    scen.write_text(scenario_toml("t", 0.1, 0.001, (0.0, 0.05), '[[controllers]]\ntype = "fuzzy"\n'
                                  'fis = ["K1.fis", "K3.fis"]\n', integrator="check = false\n"))
    code, out, err = cli_main("run", "--no-figures", scen, "--out", tmp_path / "out")
    assert code == 0, err
    assert "fuzzy: warning: fuzzy: no rule of scheduler 'K1_scheduler' fired" in out
    doc = json.loads((tmp_path / "out" / "metrics.json").read_text())["controllers"]["fuzzy"]
    assert doc["flags"] == ["rules_never_fired"] and len(doc["warnings"]) == 1
    assert "K3_scheduler" not in doc["warnings"][0]


def test_fis_rules_accepts_negative_numbers_and_refuses_nan():
    code, out, _ = cli_main("fis", "rules", "-0.5", "-20")
    assert code == 0 and "K1 = " in out
    code, _, err = cli_main("fis", "rules", "nan", "0")
    assert code == 2 and err == "error: inputs: must be finite numbers, got nan\n"
