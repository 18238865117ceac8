"""Controllers: the protocol, PID, the robust fuzzy scheduler and MPC."""

from .base import CompiledLaw, Controller, ControllerBase, check_controller
from .pid import PID, PIDGains

__all__ = ["PID", "CompiledLaw", "Controller", "ControllerBase", "PIDGains", "check_controller"]
