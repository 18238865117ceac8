"""Reading .fis files strictly: every count checked against the content, every field
parsed, errors naming file, line and field; a run whose rules never fire says so."""

import json
import math

import numpy as np
import pytest

from armbench.controllers.fuzzy import (
    FisFormatError,
    Rule,
    dumps_fis,
    loads_fis,
    paper_systems,
    read_fis,
)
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


# ---------------------------------------------------------------------------------------
# What MATLAB reads: inputs with no membership functions, a one-point output range
# ---------------------------------------------------------------------------------------

# modelled on MATLAB's slcp1: inputs that only the linear output functions read
SLCP1 = """[System]
Name='slcp1'
Type='sugeno'
NumInputs=3
NumOutputs=1
NumRules=2
AndMethod='prod'
OrMethod='max'
ImpMethod='prod'
AggMethod='max'
DefuzzMethod='wtaver'

[Input1]
Name='in1'
Range=[-0.300 0.300]
NumMFs=0

[Input2]
Name='in2'
Range=[-1.000 1.000]
NumMFs=0

[Input3]
Name='len'
Range=[0.500 1.500]
NumMFs=2
MF1='small':'gaussmf',[0.200 0.500]
MF2='large':'gaussmf',[0.200 1.500]

[Output1]
Name='out'
Range=[-10.000 10.000]
NumMFs=2
MF1='outmf1':'linear',[32.166 5.835 0.000 0.000]
MF2='outmf2':'linear',[39.012 9.947 0.000 1.000]

[Rules]
0.000 0.000 1.000 , 1.000 (1.000) : 1
0.000 0.000 2.000 , 2.000 (1.000) : 1
"""

# modelled on MATLAB's sltbu_fl: Enabled/Default/Lock keys, z and s sets on one input
SLTBU = """[System]
Name='sltbu'
Type='sugeno'
NumInputs=3
NumOutputs=1
NumRules=2
AndMethod='prod'
OrMethod='max'
ImpMethod='prod'
AggMethod='max'
DefuzzMethod='wtaver'

[Input1]
Enabled=1
Name='distance'
Range=[0.000 25.000]
NumMFs=2
MF1='near':'zmf',[1.000 2.000]
MF2='far':'smf',[1.000 2.000]

[Input2]
Enabled=1
Name='control1'
Range=[-0.785 0.785]
NumMFs=0

[Input3]
Enabled=1
Name='control2'
Range=[-0.785 0.785]
NumMFs=0

[Output1]
Enabled=1
Name='control'
Range=[-0.785 0.785]
Default=nan
LockValid=0
LockRange=0
NumMFs=2
MF1='out1mf1':'linear',[0.000 0.000 1.000 0.000]
MF2='out1mf2':'linear',[0.000 1.000 0.000 0.000]

[Rules]
1.000 0.000 0.000 , 1.000 (1.000) : 1
2.000 0.000 0.000 , 2.000 (1.000) : 1
"""

# modelled on MATLAB's juggler: a Sugeno output whose range is the point [0 0]
JUGGLER = """[System]
Name='juggler'
Type='sugeno'
NumInputs=2
NumOutputs=1
NumRules=2
AndMethod='prod'
OrMethod='max'
ImpMethod='min'
AggMethod='max'
DefuzzMethod='wtaver'

[Input1]
Name='xHit'
Range=[-4.000 4.000]
NumMFs=2
MF1='in1mf1':'gbellmf',[2.000 4.000 -4.000]
MF2='in1mf2':'gbellmf',[2.000 4.000 0.000]

[Input2]
Name='projectAngle'
Range=[0.000 3.142]
NumMFs=1
MF1='in2mf1':'gbellmf',[0.785 4.000 0.000]

[Output1]
Name='theta'
Range=[0.000 0.000]
NumMFs=2
MF1='out1mf':'linear',[-0.022 -0.500 0.315]
MF2='out1mf':'linear',[0.114 -0.500 0.785]

[Rules]
1.000 1.000 , 1.000 (1.000) : 1
2.000 1.000 , 2.000 (1.000) : 1
"""


def _gauss(x, s, c):
    return math.exp(-0.5 * ((x - c) / s) ** 2)


def _bell(x, a, b, c):
    return 1.0 / (1.0 + abs((x - c) / a) ** (2 * b))


def test_inputs_without_membership_functions_are_read_and_feed_the_output_functions():
    fis = loads_fis(SLCP1)
    assert [len(v.mfs) for v in fis.inputs] == [0, 0, 2]
    x = [0.1, -0.4, 0.9]
    w = [_gauss(0.9, 0.2, 0.5), _gauss(0.9, 0.2, 1.5)]
    z = [32.166 * 0.1 + 5.835 * -0.4, 39.012 * 0.1 + 9.947 * -0.4 + 1.0]
    assert fis.evaluate([x])[0, 0] == pytest.approx((w[0] * z[0] + w[1] * z[1]) / sum(w),
                                                    rel=1e-14)
    assert dumps_fis(loads_fis(dumps_fis(fis))) == dumps_fis(fis)
    assert "NumMFs=0" in dumps_fis(fis)


def test_sltbu_like_file_with_enabled_and_lock_keys():
    fis = loads_fis(SLTBU)
    for d, c1, c2 in ((0.5, 0.3, -0.2), (1.3, 0.3, -0.2), (1.8, -0.7, 0.1), (20.0, 0.2, 0.4)):
        near = 1.0 if d <= 1 else (1 - 2 * (d - 1) ** 2 if d <= 1.5 else 2 * (d - 2) ** 2 if d < 2
                                   else 0.0)
        far = 1.0 - near
        want = (near * c2 + far * c1) / (near + far)
        assert fis.evaluate([[d, c1, c2]])[0, 0] == pytest.approx(want, abs=1e-15)


@pytest.mark.parametrize("rule", ["1.000 0.000 1.000 , 1.000 (1.000) : 1",
                                  "0.000 -1 1.000 , 1.000 (1.000) : 1"])
def test_a_rule_naming_a_set_of_an_input_without_sets_is_refused(rule):
    text = SLCP1.replace("0.000 0.000 2.000 , 2.000 (1.000) : 1", rule)
    with pytest.raises(FisFormatError) as exc:
        loads_fis(text, "slcp1.fis")
    msg = str(exc.value)
    var = "in1" if rule.startswith("1") else "in2"
    assert msg.startswith("slcp1.fis, line 39: rule 2 names set") and f"input '{var}'" in msg
    assert "no membership functions (NumMFs=0)" in msg and "\n" not in msg


def test_the_python_api_refuses_such_a_rule_too():
    fis = loads_fis(SLCP1)
    with pytest.raises(ValueError, match=r"rule 1: names set 2 of input 'in2', which has no "
                                         r"membership functions .* its index must be 0"):
        fis.with_(rules=(Rule((0, 2, 1), (1,)),))


def test_a_mamdani_system_with_an_input_without_sets_takes_both_paths_alike():
    fis = loads_fis(GOOD.replace("NumInputs=2", "NumInputs=3").replace(
        "[Output1]", "[Input3]\nName='spare'\nRange=[0 1]\nNumMFs=0\n\n[Output1]").replace(
        ", ", " 0, "))
    assert fis.fast_path and len(fis.inputs[2].mfs) == 0
    rng = np.random.default_rng(3)
    x = np.column_stack([rng.uniform(-1.5, 1.5, 200), rng.uniform(-300, 300, 200),
                         rng.uniform(0, 1, 200)])
    base = paper_systems()[0].evaluate(x[:, :2], path="general")
    np.testing.assert_array_equal(fis.evaluate(x, path="general"), base)
    np.testing.assert_array_equal(fis.evaluate(x), paper_systems()[0].evaluate(x[:, :2]))


def test_a_sugeno_output_with_a_one_point_range_is_read_and_evaluated():
    fis = loads_fis(JUGGLER)
    assert fis.outputs[0].range == (0.0, 0.0) and fis.no_fire == (0.0,)
    for xh, ang in ((-2.0, 0.5), (0.7, 1.2), (3.9, 0.05)):
        w = [_bell(xh, 2, 4, -4) * _bell(ang, 0.785, 4, 0), _bell(xh, 2, 4, 0) * _bell(ang, 0.785, 4, 0)]
        z = [-0.022 * xh - 0.5 * ang + 0.315, 0.114 * xh - 0.5 * ang + 0.785]
        got, nofire = fis.evaluate_full([[xh, ang]])
        assert got[0, 0] == pytest.approx((w[0] * z[0] + w[1] * z[1]) / sum(w), rel=1e-13)
        assert not nofire[0, 0]
    assert dumps_fis(loads_fis(dumps_fis(fis))) == dumps_fis(fis)


@pytest.mark.parametrize("defuzz", ["centroid", "bisector", "mom", "som", "lom"])
@pytest.mark.parametrize("mode", ["exact", "matlab"])
def test_a_mamdani_output_with_a_one_point_range_is_that_point(defuzz, mode):
    """MATLAB samples the range [c c] at c only, so every defuzzifier gives c."""
    text = GOOD.replace("Range=[1500 2500]", "Range=[2000 2000]").replace(
        "DefuzzMethod='centroid'", f"DefuzzMethod='{defuzz}'")
    fis = loads_fis(text, mode=mode)
    assert not fis.fast_path
    if mode == "exact" and defuzz == "centroid":
        assert fis.fast_path_reason == "output 'K1' has a one-point range"
    got, nofire = fis.evaluate_full([[0.3, -20.0], [-1.5, 300.0], [1.4, 10.0]])
    assert np.all(got == 2000.0) and not nofire.any()
    # where no rule fires the output is its no-fire value (by default the range's middle)
    silent = loads_fis(text.replace("Range=[-1.5 1.5]", "Range=[5 6]"), mode=mode)
    got, nofire = silent.with_(no_fire=(1234.0,)).evaluate_full([[5.5, 0.0]])
    assert got[0, 0] == 1234.0 and nofire[0, 0]


def test_a_one_point_input_range_is_refused():
    with pytest.raises(FisFormatError, match=r"input 'q1': range must be \[lo, hi\] with hi > lo, "
                                             r"got \[1\.5, 1\.5\] \(a one-point range is accepted "
                                             r"for outputs only\)"):
        loads_fis(GOOD.replace("Range=[-1.5 1.5]", "Range=[1.5 1.5]"), "bad.fis")
    no_sets = (_cut_before("[Output1]").replace("NumRules=25", "NumRules=0")
               + "[Output1]\nName='K1'\nRange=[1500 2500]\nNumMFs=0\n\n[Rules]\n")
    with pytest.raises(FisFormatError, match=r"output 'K1' needs at least one membership function"):
        loads_fis(no_sets, "bad.fis")
