"""Scenarios and the studies that run them."""

from .run import run_scenario, write_run
from .scenario import Scenario, ScenarioError, builtin_scenario, load_scenario

__all__ = ["Scenario", "ScenarioError", "builtin_scenario", "load_scenario", "run_scenario",
           "write_run"]
