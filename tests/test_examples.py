import runpy
from pathlib import Path

import pytest

import armbench as ab

EXAMPLES = sorted((Path(__file__).parent.parent / "examples").glob("*.py"))
SCENARIOS = sorted((Path(__file__).parent.parent / "examples").glob("*.toml"))


@pytest.mark.slow
@pytest.mark.parametrize("path", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_example_runs(path, capsys):
    ns = runpy.run_path(str(path), run_name="example")
    out = ns["main"]()
    assert "IAE" in capsys.readouterr().out or out is not None


def test_check_controller_rejects_bad_classes():
    class NoShape(ab.ControllerBase):
        name = "bad"

        def step(self, t, x, x_d, z):
            return x[:, :3], z

    with pytest.raises(ValueError, match="shape"):
        ab.check_controller(NoShape())

    class Hidden(ab.ControllerBase):
        name = "hidden"
        calls = 0

        def step(self, t, x, x_d, z):
            self.calls += 1
            return x[:, :2] * self.calls, z

    with pytest.raises(ValueError, match="not a function"):
        ab.check_controller(Hidden())
    ab.check_controller(ab.PID())


@pytest.mark.slow
@pytest.mark.parametrize("path", SCENARIOS, ids=[p.stem for p in SCENARIOS])
def test_example_scenarios_run_to_ok(path, tmp_path):
    """Each example scenario, through ``armbench run``: every controller ``ok``, a report."""
    import json

    from helpers import run_cli

    r = run_cli("run", str(path), "--out", str(tmp_path / "out"), "--no-figures")
    assert r.returncode == 0, r.stderr
    doc = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert {c: v["status"] for c, v in doc["controllers"].items()} == \
        dict.fromkeys(doc["controllers"], "ok")
    assert (tmp_path / "out" / "report.html").is_file()
    sc = ab.load_scenario(path)
    n = sc.plant.build().n_q
    head = (tmp_path / "out" / f"timeseries_{sc.controllers[0].name}.csv").read_text().split("\n")[0]
    assert f"q{n}dot" in head and f"u{n}" in head
