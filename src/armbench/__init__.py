"""armbench: simulate, compare and stress-test controllers of robot manipulators.

The closed loop::

    reference --x_d--> controller --u--> plant --x--> metrics
                           ^               ^   |
                           +------x--------+---+
                                  disturbance d

Conventions (everywhere): state ``x = [q1, q1dot, q2, q2dot, ...]`` (rad, rad/s, two
per joint), torque ``u = [u1, u2, ...]`` and disturbance ``d`` (N*m, one per input),
time in s, tracking error ``e = x - x_d``.  Plants (:class:`Plant`) and controllers
(:class:`Controller`, optionally with a :class:`CompiledLaw`) are plug-ins: the engine
compiles one loop for each pair (docs/architecture.md).  Functions take arrays with
leading batch axes; results keep time on axis 0 (one arm) or axis 1 (a batch).
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("armbench")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0+source"

from ._numba_cache import configure as _configure_cache

_configure_cache()

from . import fuzzy, metrics, signals

# controllers
from .controllers import PID, CompiledLaw, Controller, ControllerBase, PIDGains, check_controller

# integration
from .integrators import RK4, AutoRK4, preset
from .plants import (
    LinearModel,
    PlanarArm,
    Plant,
    PlantKernel,
    TwoLinkArm,
    TwoLinkParams,
    check_plant,
    discretize,
    jacobian,
    paper_model,
)
from .plot import plot
from .registry import register_controller, register_plant
from .results import Convergence, Result, Status
from .simulate import BatchResult, simulate, simulate_batch

# studies
from .studies import Scenario, ScenarioError, builtin_scenario, load_scenario, run_scenario

__all__ = [
    "PID",
    "RK4",
    "AutoRK4",
    "BatchResult",
    "CompiledLaw",
    "Controller",
    "ControllerBase",
    "Convergence",
    "LinearModel",
    "PIDGains",
    "PlanarArm",
    "Plant",
    "PlantKernel",
    "Result",
    "Scenario",
    "ScenarioError",
    "Status",
    "TwoLinkArm",
    "TwoLinkParams",
    "__version__",
    "builtin_scenario",
    "check_controller",
    "check_plant",
    "discretize",
    "fuzzy",
    "jacobian",
    "load_scenario",
    "metrics",
    "paper_model",
    "plot",
    "preset",
    "register_controller",
    "register_plant",
    "run_scenario",
    "signals",
    "simulate",
    "simulate_batch",
]
