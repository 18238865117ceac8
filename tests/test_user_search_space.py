"""A user's controller type declares its own search space and is tuned like a built-in:
its parameters are the ones searched, its design is the study's first trial, and a
space of the wrong kind is refused with the type's name."""

import pytest

from armbench.config import ScenarioError
from armbench.controllers.pid import PID
from armbench.registry import CONTROLLERS
from armbench.studies.scenario import Scenario
from armbench.studies.spaces import Param, Space, space_for
from armbench.studies.tune import make_plan, run_tune, trials_frame


class OneGainPD(PID):
    """A PD on both joints with one gain ``g``: ``kp = g``, ``kd = g / 20``."""

    @classmethod
    def search_space(cls, table: dict, n_q: int) -> Space:
        def write(t: dict, v: dict) -> dict:
            g = v["g"]
            return {**t, **{f"joint{j + 1}": {"kp": g, "ki": 0.0, "kd": g / 20.0}
                            for j in range(n_q)}}
        return Space((Param("g", 1.0, 1.0e4),), write, "one gain", {"g": 300.0})


class BadSpace(PID):
    @classmethod
    def search_space(cls, table: dict, n_q: int):
        return {"g": (1.0, 10.0)}


@pytest.fixture(autouse=True)
def _types(monkeypatch):
    """The two types registered for this file's tests only (the registry's built-ins are
    module references; these are classes)."""
    monkeypatch.setitem(CONTROLLERS, "test_one_gain_pd", OneGainPD)
    monkeypatch.setitem(CONTROLLERS, "test_bad_space", BadSpace)


def _scenario(type_name: str) -> Scenario:
    return Scenario.from_dict({
        "t_final": 0.5, "x0": [0.0, 0.0, 1.0, 0.0],
        "reference": {"terms": [{"kind": "sinusoid", "amplitude": [1.0, 1.0],
                                 "omega": [1.0, 1.0], "phase": [0.0, 1.5707963267948966]}]},
        "controllers": [{"name": "mine", "type": type_name}]})


def test_the_types_own_space_is_the_one_searched(tmp_path):
    sc = _scenario("test_one_gain_pd")
    plan = make_plan(sc, "mine", 3, seed=1)
    assert [p.name for p in plan.space().params] == ["g"]
    study = run_tune(plan, tmp_path, jobs=1)
    df = trials_frame(study, plan)
    assert len(df) == 3
    first = min(study.trials, key=lambda t: t.number)
    assert first.params == {"g": 300.0}          # the type's own design, tried first
    assert all(1.0 <= t.params["g"] <= 1.0e4 for t in study.trials)


def test_a_space_of_the_wrong_kind_is_refused_with_the_type():
    with pytest.raises(ScenarioError, match="test_bad_space.*must return a Space"):
        space_for("test_bad_space", {}, 2)
