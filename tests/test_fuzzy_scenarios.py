"""The fuzzy controller from scenario files: the paper default and a user's .fis files."""

import json

import numpy as np

from armbench.controllers.fuzzy import dumps_fis, paper_systems, read_fis
from armbench.controllers.fuzzy.paper import shipped_fis_paths
from helpers import run_cli, scenario_toml

BASE = scenario_toml("fis-test", 1.0, 0.0005, (0.3, 0.6))


def test_shipped_fis_files_are_the_default_systems():
    for path, fis in zip(shipped_fis_paths(), paper_systems(), strict=True):
        assert dumps_fis(read_fis(path)) == dumps_fis(fis)


def test_user_fis_in_a_scenario_equals_the_built_in_design(tmp_path):
    p = run_cli("fis", "export", "--out", str(tmp_path / "fis"))
    assert p.returncode == 0, p.stderr
    sc = tmp_path / "s.toml"
    sc.write_text(BASE + """
[[controllers]]
name = "builtin"
type = "fuzzy"
[[controllers]]
name = "user"
type = "fuzzy"
fis = ["fis/K1_scheduler.fis", "fis/K3_scheduler.fis"]
""")
    p = run_cli("run", "--no-figures", str(sc), "--out", str(tmp_path / "out"))
    assert p.returncode == 0, p.stderr
    doc = json.loads((tmp_path / "out" / "metrics.json").read_text())
    a, b = doc["controllers"]["builtin"], doc["controllers"]["user"]
    assert a["IAE"] == b["IAE"] and a["ITAE"] == b["ITAE"]
    header = (tmp_path / "out" / "timeseries_user.csv").read_text().splitlines()[0].split(",")
    assert "K1" in header and "K3" in header
    data = np.loadtxt(tmp_path / "out" / "timeseries_user.csv", delimiter=",", skiprows=1)
    k1 = data[:, header.index("K1")]
    assert np.all((k1 >= 1500) & (k1 <= 2500))


def test_missing_fis_file_is_a_one_line_error(tmp_path):
    sc = tmp_path / "s.toml"
    sc.write_text(BASE + '[[controllers]]\ntype = "fuzzy"\nfis = "nope.fis"\n')
    p = run_cli("run", "--no-figures", str(sc), "--out", str(tmp_path / "out"))
    assert p.returncode == 2 and "controllers[0].fis" in p.stderr and "not found" in p.stderr


def test_rule_activationrun_cli():
    p = run_cli("fis", "rules", "0.3", "10")
    assert p.returncode == 0
    assert "IF q1 is M AND q1dot is M THEN K1 is M" in p.stdout and "K1 =" in p.stdout
    p = run_cli("fis", "rules", "--system", "K3", "--", "-0.2", "5")
    assert p.returncode == 0 and "K3 =" in p.stdout
    p = run_cli("fis", "rules", "0.3")
    assert p.returncode == 2 and "takes 2 values" in p.stderr


def test_table_inference_from_a_scenario(tmp_path):
    sc = tmp_path / "s.toml"
    sc.write_text(BASE + '[[controllers]]\ntype = "fuzzy"\ninference = "lut"\n')
    p = run_cli("run", "--no-figures", str(sc), "--out", str(tmp_path / "bad"))
    assert p.returncode == 2 and "controllers[0].inference" in p.stderr
    assert "Traceback" not in p.stderr and not (tmp_path / "bad").exists()
    sc.write_text(BASE + '[[controllers]]\ntype = "fuzzy"\ninference = "table"\n'
                  'table_points = 257\n')
    p = run_cli("run", "--no-figures", str(sc), "--out", str(tmp_path / "out"))
    assert p.returncode == 0, p.stderr
    assert 'inference = "table"' in (tmp_path / "out" / "scenario.toml").read_text()
