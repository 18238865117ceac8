"""Controller types known to scenario files: how settings resolve and build."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from .pid import PAPER_GAINS, PID, PIDGains

__all__ = ["TYPES"]


@dataclass(frozen=True)
class ControllerType:
    resolve: Callable[[str, dict, Path | None], dict]
    build: Callable[[str, dict], Any]


def _resolve_pid(key: str, d: dict, base_dir: Path | None) -> dict:
    from ..studies.scenario import ScenarioError, _no_unknown, _number, _table

    _no_unknown(key, d, ["joint1", "joint2", "sample_time", "u_max"])
    out: dict[str, Any] = {}
    for j, default in zip(("joint1", "joint2"), PAPER_GAINS):
        g = _table(f"{key}.{j}", d.get(j, {}))
        _no_unknown(f"{key}.{j}", g, ["kp", "ki", "kd", "n"])
        gains = {
            "kp": _number(f"{key}.{j}.kp", g.get("kp", default.kp)),
            "ki": _number(f"{key}.{j}.ki", g.get("ki", default.ki)),
            "kd": _number(f"{key}.{j}.kd", g.get("kd", default.kd)),
            "n": _number(f"{key}.{j}.n", g.get("n", default.n), lo=0.0, lo_open=True),
        }
        out[j] = gains
    out["sample_time"] = _number(f"{key}.sample_time", d.get("sample_time", 0.0), lo=0.0)
    um = d.get("u_max", [math.inf, math.inf])
    if not (isinstance(um, list) and len(um) == 2):
        raise ScenarioError(f"{key}.u_max: must be a list of 2 numbers (N*m, inf for none)")
    out["u_max"] = [_number(f"{key}.u_max[{i}]", v, lo=0.0, lo_open=True, allow_inf=True)
                    for i, v in enumerate(um)]
    return out


def _build_pid(name: str, s: dict) -> PID:
    return PID(PIDGains(**s["joint1"]), PIDGains(**s["joint2"]), s["sample_time"],
               tuple(s["u_max"]), name=name)


TYPES: dict[str, ControllerType] = {
    "pid": ControllerType(_resolve_pid, _build_pid),
}
