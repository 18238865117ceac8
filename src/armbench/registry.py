"""The plant and controller types a scenario may name.

A type is a class with a frozen settings dataclass ``Settings`` (the one copy of its
defaults, read by :mod:`armbench.config`) and a constructor from it:

* a plant class: ``from_settings(settings) -> plant`` (a :class:`~armbench.plants.base.Plant`);
* a controller class: ``from_settings(name, settings, plant) -> controller``, where
  ``plant`` is the scenario's nominal plant (for controllers that design on a model),
  and optionally ``input_files(settings) -> list[str]``, the files its settings read
  (hashed with the scenario).

A scenario names a type by its registered name (``type = "pid"``) or by where the class
is: ``type = "package.module:Class"`` (an importable module) or
``type = "file.py:Class"`` (a Python file, relative to the scenario's folder).  The
built-in types are registered below by the same ``"module:Class"`` references a user's
package would use with :func:`register_plant` and :func:`register_controller`.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib
import importlib.util
import sys
from pathlib import Path

from .config import ScenarioError

__all__ = ["CONTROLLERS", "PLANTS", "controller_type", "plant_type", "register_controller",
           "register_plant"]

#: Registered plant types: name -> ``"module:Class"`` (or the class).
PLANTS: dict[str, object] = {
    "two_link": "armbench.plants.two_link:TwoLinkArm",
    "planar_arm": "armbench.plants.planar_arm.plant:PlanarArm",
}

#: Registered controller types: name -> ``"module:Class"`` (or the class).
CONTROLLERS: dict[str, object] = {
    "pid": "armbench.controllers.pid:PID",
    "fuzzy": "armbench.controllers.fuzzy.controller:FuzzyGainScheduler",
    "mpc": "armbench.controllers.mpc:MPC",
    "ltv_mpc": "armbench.controllers.mpc:LTVMPC",
    "offset_free_mpc": "armbench.controllers.offset_free:OffsetFreeMPC",
    "computed_torque": "armbench.controllers.computed_torque:ComputedTorque",
    "sliding_mode": "armbench.controllers.sliding_mode:SlidingMode",
    "lqr": "armbench.controllers.lqr:LQR",
}


def register_plant(name: str, cls) -> None:
    """Make a plant class (or ``"module:Class"``) known to scenarios as ``type = name``."""
    PLANTS[_check_name(name)] = cls


def register_controller(name: str, cls) -> None:
    """Make a controller class (or ``"module:Class"``) known to scenarios as ``type = name``."""
    CONTROLLERS[_check_name(name)] = cls


def _check_name(name: str) -> str:
    if not (isinstance(name, str) and name and ":" not in name):
        raise ValueError(f"type name: must be a non-empty string without ':', got {name!r}")
    return name


def _load_file(path: Path):
    """Import a Python file as a module, once per content (its hash names it)."""
    data = path.read_bytes()
    modname = f"armbench_user_{path.stem}_{hashlib.sha256(data).hexdigest()[:12]}"
    if modname in sys.modules:
        return sys.modules[modname]
    spec = importlib.util.spec_from_file_location(modname, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[modname] = mod
    try:
        spec.loader.exec_module(mod)
    except BaseException:
        del sys.modules[modname]
        raise
    return mod


def resolve(key: str, ref, kinds: dict, what: str, base_dir: Path | None = None):
    """The class a type name or reference names; ``ScenarioError`` naming ``key`` if none."""
    target = kinds.get(ref, ref) if isinstance(ref, str) else ref
    if not isinstance(target, str):
        cls = target
    elif ":" not in target:
        raise ScenarioError(f"{key}: must be one of {', '.join(kinds)} or 'package.module:Class', "
                            f"got {ref!r}")
    else:
        where, _, attr = target.rpartition(":")
        try:
            if where.endswith(".py"):
                p = Path(where)
                if not p.is_absolute() and base_dir is not None:
                    p = base_dir / p
                if not p.is_file():
                    raise ScenarioError(f"{key}: file {str(p)!r} not found")
                mod = _load_file(p)
            else:
                mod = importlib.import_module(where)
        except ScenarioError:
            raise
        except Exception as exc:   # a user's module that fails to import
            raise ScenarioError(f"{key}: cannot import {where!r} ({type(exc).__name__}: "
                                f"{str(exc).splitlines()[0] if str(exc) else ''})") from None
        cls = getattr(mod, attr, None)
        if cls is None:
            raise ScenarioError(f"{key}: {where!r} has no {attr!r}")
    settings = getattr(cls, "Settings", None)
    if not (dataclasses.is_dataclass(settings) and hasattr(cls, "from_settings")):
        raise ScenarioError(f"{key}: {getattr(cls, '__name__', cls)!r} is not a {what} type "
                            "(it needs a Settings dataclass and from_settings)")
    return cls


def plant_type(key: str, ref, base_dir: Path | None = None):
    """The plant class of a scenario's ``[plant] type``."""
    return resolve(key, ref, PLANTS, "plant", base_dir)


def controller_type(key: str, ref, base_dir: Path | None = None):
    """The controller class of a scenario's ``[[controllers]] type``."""
    return resolve(key, ref, CONTROLLERS, "controller", base_dir)
