"""Plant and controller types in scenarios: built-in names, a user's module or file,
the three-link arm, settings as frozen dataclasses with one copy of their defaults."""

import dataclasses
import sys
import textwrap

import pytest

import armbench as ab
from armbench.config import Context, ScenarioError, dump, parse
from armbench.controllers.mpc import MPC, MPCSettings
from armbench.controllers.pid import PID, PIDSettings
from armbench.registry import CONTROLLERS, PLANTS, controller_type, plant_type
from armbench.studies.scenario import Scenario, load_scenario

THREE = {"type": "planar_arm", "masses": [1.0, 0.8, 0.4], "lengths": [0.3, 0.25, 0.15],
         "coms": [[0.15, 0.0], [0.12, 0.0], [0.07, 0.0]], "inertias": [0.009, 0.004, 0.001]}
GAINS = {f"joint{j}": {"kp": 100.0, "kd": 5.0} for j in (1, 2, 3)}


def test_builtins_are_registered_as_module_references():
    assert all(isinstance(v, str) and ":" in v for v in (*PLANTS.values(), *CONTROLLERS.values()))
    assert controller_type("t", "pid") is PID and plant_type("t", "two_link") is ab.TwoLinkArm


def test_settings_hold_the_constructors_defaults():
    """The one copy of the defaults: a controller built from default settings is the
    constructor's default one."""
    assert MPC.__init__.__defaults__[:3] == (MPCSettings.model, MPCSettings.horizon,
                                           MPCSettings.control_horizon)
    a = PID.from_settings("pid", PIDSettings())
    assert a.compiled().params.tolist() == PID().compiled().params.tolist()
    assert dataclasses.is_dataclass(MPCSettings) and MPCSettings.__dataclass_params__.frozen


def test_the_paper_scenario_resolves_with_plant_type_two_link():
    sc = ab.builtin_scenario("paper")
    d = sc.to_dict()
    assert d["plant"]["type"] == "two_link" and d["plant"]["p1"] == 0.0398
    assert Scenario.from_dict(d).to_dict() == d


def test_a_three_link_scenario_is_sized_by_its_plant():
    sc = Scenario.from_dict({"plant": THREE, "controllers": [{"type": "pid", **GAINS}],
                             "reference": {"terms": [{"kind": "sinusoid", "amplitude": [0.1, 0.2, 0.3]}]}})
    assert sc.x0 == (0.0,) * 6 and sc.plant.build().n_q == 3
    assert Scenario.from_dict(sc.to_dict()).to_dict() == sc.to_dict()
    assert sc.to_dict()["controllers"][0]["u_max"] == [float("inf")] * 3
    with pytest.raises(ScenarioError,
                       match=r"controllers\[0\].joint1: required \(the default gains are for two"):
        Scenario.from_dict({"plant": THREE, "controllers": [{"type": "pid"}]})
    with pytest.raises(ScenarioError, match=r"x0: must be a list of 6 numbers"):
        Scenario.from_dict({"plant": THREE, "x0": [0, 0, 1, 0], "controllers": [{"type": "pid", **GAINS}]})
    with pytest.raises(ScenarioError, match=r"reference.terms\[0\].amplitude: must be a list of 3"):
        Scenario.from_dict({"plant": THREE, "controllers": [{"type": "pid", **GAINS}],
                            "reference": {"terms": [{"kind": "sinusoid", "amplitude": [0.1, 0.2]}]}})
    with pytest.raises(ScenarioError, match="'fuzzy' schedules the two joints"):
        Scenario.from_dict({"plant": THREE, "controllers": [{"type": "fuzzy"}]})
    with pytest.raises(ScenarioError, match="'mpc' designs on the two-link arm"):
        Scenario.from_dict({"plant": THREE, "controllers": [{"type": "mpc"}]}).controllers[0].build(
            Scenario.from_dict({"plant": THREE, "controllers": [{"type": "mpc"}]}).plant.build())
    with pytest.raises(ScenarioError, match=r"plant.masses\[1\]: must be > 0"):
        Scenario.from_dict({"plant": {**THREE, "masses": [1.0, -1.0, 1.0]},
                            "controllers": [{"type": "pid", **GAINS}]})
    with pytest.raises(ScenarioError, match="uncertainty.p1: unknown quantity"):
        Scenario.from_dict({"plant": THREE, "controllers": [{"type": "pid", **GAINS}],
                            "uncertainty": {"p1": {"dist": "uniform", "rel": 0.1}}})


def test_unknown_types_name_the_key_and_the_choices():
    with pytest.raises(ScenarioError, match=r"plant.type: must be one of two_link, planar_arm or 'package"):
        Scenario.from_dict({"plant": {"type": "cartpole"}, "controllers": [{"type": "pid"}]})
    with pytest.raises(ScenarioError, match=r"controllers\[0\].type: cannot import 'no_such_pkg.mod'"):
        Scenario.from_dict({"controllers": [{"type": "no_such_pkg.mod:Ctrl"}]})
    with pytest.raises(ScenarioError, match=r"'dict' is not a controller type"):
        Scenario.from_dict({"controllers": [{"type": "builtins:dict"}]})


USER = textwrap.dedent('''
    from dataclasses import dataclass
    import numpy as np
    import armbench as ab
    from armbench.config import setting

    @dataclass(frozen=True)
    class Settings:
        gain: float = setting(50.0, lo=0.0, lo_open=True)

    class Spring(ab.ControllerBase):
        Settings = Settings

        def __init__(self, gain, name):
            self.gain, self.name = gain, name

        @classmethod
        def from_settings(cls, name, s, plant=None):
            return cls(s.gain, name)

        def step(self, t, x, x_d, z):
            return self.gain * (x_d - x)[:, 0::2], z
''')


@pytest.mark.parametrize("how", ["module", "file"])
def test_a_users_type_by_module_or_file(tmp_path, monkeypatch, how):
    (tmp_path / "my_ctrls.py").write_text(USER)
    if how == "module":
        monkeypatch.syspath_prepend(str(tmp_path))
        typ = "my_ctrls:Spring"
    else:
        typ = "my_ctrls.py:Spring"
    (tmp_path / "s.toml").write_text(f'name = "u"\nt_final = 0.1\n[integrator]\nmethod = "rk4"\n'
                                     f'check = false\n[[controllers]]\nname = "spring"\n'
                                     f'type = "{typ}"\ngain = 80.0\n')
    sc = load_scenario(tmp_path / "s.toml")
    c = sc.controllers[0].build(sc.plant.build())
    assert c.gain == 80.0 and c.name == "spring"
    with pytest.raises(ScenarioError, match=r"controllers\[0\].gain: must be > 0"):
        Scenario.from_dict({"controllers": [{"type": sc.controllers[0].type, "gain": -1.0}]},
                           tmp_path)
    if how == "file":                 # the file is an input: its content is in the hash
        h = sc.hash()
        (tmp_path / "my_ctrls.py").write_text(USER + "\n# edited\n")
        assert load_scenario(tmp_path / "s.toml").hash() != h
    sys.modules.pop("my_ctrls", None)


def test_generic_settings_parse_and_dump():
    s = parse(MPCSettings, "c", {"horizon": 12, "q": [1, 2, 3, 4]}, Context())
    assert s.horizon == 12 and s.q == (1.0, 2.0, 3.0, 4.0) and s.u_max is None
    assert "u_max" not in dump(s) and parse(MPCSettings, "c", dump(s)) == s
    for bad, msg in (({"horizon": 0}, r"c.horizon: must be an integer in \[1, 200\]"),
                     ({"model": "x"}, r"c.model: must be one of 'paper'"),
                     ({"r": [1.0, 0.0]}, r"c.r\[1\]: must be > 0"),
                     ({"control_horizon": 11}, "c.control_horizon: must be <= horizon"),
                     ({"nope": 1}, "c.nope: unknown key")):
        with pytest.raises(ScenarioError, match=msg):
            parse(MPCSettings, "c", bad)
