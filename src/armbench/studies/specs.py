"""The parts of a scenario: plant, integrator, signals and controllers, each a frozen
dataclass read strictly from its TOML table (:mod:`armbench.config`) and written back
resolved (every default filled in)."""

from __future__ import annotations

import inspect
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

from .. import integrators as I
from .. import signals as S
from ..config import Context, ScenarioError, dump, no_unknown, number, parse, table, vector
from ..registry import controller_type, plant_type

__all__ = ["ControllerSpec", "IntegratorSpec", "PlantSpec", "SignalSpec"]


def _absolute(typ: str, base_dir: Path | None) -> str:
    """A ``file.py:Class`` type with the file's resolved path (so that the resolved
    scenario names the same file from any folder, as Monte-Carlo workers read it)."""
    where, sep, attr = typ.rpartition(":")
    if not (sep and where.endswith(".py")):
        return typ
    p = Path(where)
    if not p.is_absolute() and base_dir is not None:
        p = base_dir / p
    return f"{p.resolve()}:{attr}"


# --------------------------------------------------------------------------- plant
@dataclass(frozen=True)
class PlantSpec:
    """``[plant]``: ``type`` (default ``"two_link"``, or ``"package.module:Class"``) and
    the type's settings (for ``two_link``: :class:`~armbench.plants.two_link.TwoLinkParams`
    fields and ``friction_eps``)."""

    type: str = "two_link"
    settings: Any = None

    @classmethod
    def from_dict(cls, d: dict, base_dir: Path | None = None) -> PlantSpec:
        d = dict(table("plant", d))
        typ = d.pop("type", "two_link")
        if not isinstance(typ, str):
            raise ScenarioError(f"plant.type: must be a string, got {typ!r}")
        kind = plant_type("plant.type", typ, base_dir)
        return cls(_absolute(typ, base_dir), parse(kind.Settings, "plant", d,
                                                   Context(base_dir=base_dir)))

    def __post_init__(self) -> None:
        if self.settings is None:
            object.__setattr__(self, "settings", plant_type("plant.type", self.type).Settings())

    def to_dict(self) -> dict:
        return {"type": self.type, **dump(self.settings)}

    def build(self):
        """The nominal plant."""
        return plant_type("plant.type", self.type).from_settings(self.settings)

    def packed(self, settings=None):
        """The packed parameters of the plant with ``settings`` (default: this one's)."""
        kind = plant_type("plant.type", self.type)
        return kind.from_settings(self.settings if settings is None else settings).packed

    @property
    def params(self):
        """The two-link arm's :class:`~armbench.plants.two_link.TwoLinkParams`."""
        return self.settings.params

    @property
    def friction_eps(self) -> float:
        return self.settings.friction_eps


# ---------------------------------------------------------------------- integrator
@dataclass(frozen=True)
class IntegratorSpec:
    """``method = "auto"`` (:class:`~armbench.integrators.AutoRK4`) or ``"rk4"`` (fixed step).

    ``preset = "simulink"`` is shorthand for ``method = "rk4", step = 0.01``;
    ``preset = "default"`` for the auto method's defaults.
    """

    method: str = "auto"
    step: float = 1e-3
    initial_step: float = 1e-3
    min_step: float = 1e-5
    rtol: float = 1e-3
    atol: float = 1e-6
    bound: float = 1e4
    check: bool = True
    record_dt: float = 1e-3

    @classmethod
    def from_dict(cls, d: dict) -> IntegratorSpec:
        d = dict(table("integrator", d))
        allowed = [f.name for f in fields(cls)] + ["preset"]
        no_unknown("integrator", d, allowed)
        preset = d.pop("preset", None)
        base: dict[str, Any] = {}
        if preset is not None:
            if preset == "simulink":
                base = {"method": "rk4", "step": 0.01}
            elif preset != "default":
                raise ScenarioError(f"integrator.preset: must be 'default' or 'simulink', "
                                    f"got {preset!r}")
        base.update(d)
        method = base.get("method", "auto")
        if method not in ("auto", "rk4"):
            raise ScenarioError(f"integrator.method: must be 'auto' or 'rk4', got {method!r}")
        kw: dict[str, Any] = {"method": method}
        for n in ("step", "initial_step", "min_step", "rtol", "atol", "bound", "record_dt"):
            if n in base:
                kw[n] = number(f"integrator.{n}", base[n], lo=0.0, lo_open=True)
        if "check" in base:
            if not isinstance(base["check"], bool):
                raise ScenarioError(f"integrator.check: must be true or false, got {base['check']!r}")
            kw["check"] = base["check"]
        spec = cls(**kw)
        if spec.min_step > spec.initial_step:
            raise ScenarioError(f"integrator.min_step: must be <= initial_step "
                                f"({spec.initial_step:g}), got {spec.min_step:g}")
        return spec

    def to_dict(self) -> dict:
        return asdict(self)

    def build(self) -> I.RK4 | I.AutoRK4:
        if self.method == "rk4":
            return I.RK4(self.step, self.check, self.rtol, self.atol, self.bound)
        return I.AutoRK4(self.initial_step, self.min_step, self.rtol, self.atol, self.bound)

    @property
    def steps(self) -> tuple[float, ...]:
        return self.build().steps()


# ------------------------------------------------------------------------- signals
_KINDS = {
    "constant": S.constant,
    "step": S.step,
    "sinusoid": S.sinusoid,
    "quintic": S.quintic,
    "impulse": S.impulse,
    "noise": S.band_limited_noise,
    "paper_reference": S.paper_reference,
    "paper_disturbance": S.paper_disturbance,
}


@dataclass(frozen=True)
class SignalSpec:
    """A sum of terms; each term is ``{kind = ..., <constructor arguments>, window, scale}``."""

    terms: tuple[tuple[tuple[str, Any], ...], ...] = ()
    joints: int = field(default=2, compare=False)

    @classmethod
    def from_dict(cls, key: str, d: dict, joints: int = 2) -> SignalSpec:
        d = table(key, d)
        no_unknown(key, d, ["terms"])
        terms = d.get("terms", [])
        if not isinstance(terms, list):
            raise ScenarioError(f"{key}.terms: must be an array of tables")
        out = []
        for i, t in enumerate(terms):
            tk = f"{key}.terms[{i}]"
            t = table(tk, t)
            kind = t.get("kind")
            if not isinstance(kind, str) or kind not in _KINDS:
                raise ScenarioError(f"{tk}.kind: must be one of {', '.join(_KINDS)}, got {kind!r}")
            fn = _KINDS[kind]
            params = {k: v for k, v in inspect.signature(fn).parameters.items() if k != "joints"}
            no_unknown(tk, t, ["kind", "window", "scale", *params])
            args: dict[str, Any] = {}
            for name, prm in params.items():
                if name not in t:
                    if prm.default is inspect.Parameter.empty:
                        raise ScenarioError(f"{tk}.{name}: required for kind {kind!r}")
                    dv = prm.default
                    args[name] = list(dv) if isinstance(dv, tuple) else dv
                    continue
                v = t[name]
                if name in ("seed", "n_components"):
                    if isinstance(v, bool) or not isinstance(v, int):
                        raise ScenarioError(f"{tk}.{name}: must be an integer, got {v!r}")
                    args[name] = v
                elif isinstance(v, list) and prm.annotation not in ("float", float):
                    args[name] = list(vector(f"{tk}.{name}", v, joints))
                else:
                    args[name] = number(f"{tk}.{name}", v, allow_inf=name == "t_off")
            if "window" in t:
                w = t["window"]
                if not (isinstance(w, list) and len(w) == 2):
                    raise ScenarioError(f"{tk}.window: must be [t_on, t_off]")
                w = [number(f"{tk}.window[0]", w[0], allow_inf=True),
                     number(f"{tk}.window[1]", w[1], allow_inf=True)]
                if not w[1] > w[0]:
                    raise ScenarioError(f"{tk}.window: t_off must exceed t_on, got {w}")
                args["window"] = w
            if "scale" in t:
                args["scale"] = list(vector(f"{tk}.scale", t["scale"], joints))
            row = {"kind": kind, **args}
            try:
                cls._build_term(row, joints)
            except (ValueError, TypeError) as exc:
                raise ScenarioError(f"{tk}.{exc}") from None
            out.append(tuple(row.items()))
        return cls(tuple(out), joints)

    @staticmethod
    def _build_term(row: dict, joints: int) -> S.Signal:
        args = {k: v for k, v in row.items() if k not in ("kind", "window", "scale")}
        fn = _KINDS[row["kind"]]
        if "joints" in inspect.signature(fn).parameters:
            args["joints"] = joints
        sig = fn(**args)
        if "window" in row:
            sig = sig.window(*row["window"])
        if "scale" in row:
            sig = sig.scale(*row["scale"])
        return sig

    def build(self) -> S.Signal:
        sig = S.zero()
        for t in self.terms:
            sig = sig + self._build_term(dict(t), self.joints)
        return sig

    def to_dict(self) -> dict:
        return {"terms": [dict(t) for t in self.terms]}


# ----------------------------------------------------------------------- controllers
_NAME_CHARS = "letters, digits, '-' or '_'"


@dataclass(frozen=True)
class ControllerSpec:
    """``{name = ..., type = "pid" | "fuzzy" | "mpc" | "package.module:Class", <settings>}``."""

    name: str
    type: str
    settings: Any = None
    base_dir: Path | None = field(default=None, compare=False)
    #: The scenario's arena and ``(t_final, n_x, n_u)`` (:mod:`armbench.arena`): set by the
    #: scenario, applied by :meth:`build`.
    arena: Any = field(default=None, compare=False, repr=False)
    shape: tuple = field(default=(), compare=False, repr=False)

    @classmethod
    def from_dict(cls, key: str, d: dict, base_dir: Path | None = None,
                  ctx: Context | None = None) -> ControllerSpec:
        d = dict(table(key, d))
        typ = d.pop("type", None)
        if not isinstance(typ, str):
            raise ScenarioError(f"{key}.type: must be a string (a type name or "
                                f"'package.module:Class'), got {typ!r}")
        kind = controller_type(f"{key}.type", typ, base_dir)
        name = d.pop("name", typ.rpartition(":")[2])
        typ = _absolute(typ, base_dir)
        if not isinstance(name, str) or not name.replace("_", "").replace("-", "").isalnum() \
                or not name.isascii() or len(name) > 64:
            raise ScenarioError(f"{key}.name: must be 1 to 64 ASCII {_NAME_CHARS}, got {name!r}")
        ctx = ctx or Context(base_dir=base_dir)
        return cls(name, typ, parse(kind.Settings, key, d, ctx), base_dir)

    @property
    def kind(self):
        return controller_type("type", self.type, self.base_dir)

    def to_dict(self) -> dict:
        return {"name": self.name, "type": self.type, **dump(self.settings)}

    @property
    def sample_time(self) -> float:
        return float(getattr(self.settings, "sample_time", 0.0) or 0.0)

    def input_files(self) -> list[str]:
        """The files this controller reads: its settings' (``.fis``) and a ``.py`` type's."""
        out = []
        where = self.type.rpartition(":")[0]
        if where.endswith(".py"):
            out.append(str(Path(where).resolve()))
        files = getattr(self.kind, "input_files", None)
        return out + (list(files(self.settings)) if files is not None else [])

    def in_arena(self, arena, t_final: float, n_x: int, n_u: int,
                 notes: list[str] | None = None) -> ControllerSpec:
        """This controller in the scenario's arena: its settings take the arena's sample time,
        limit and disturbance knowledge where its type allows, and :meth:`build` wraps it."""
        from dataclasses import replace

        key = f"controllers '{self.name}'"
        return replace(self, settings=arena.settings_for(self.kind, self.settings, key, notes),
                       arena=arena, shape=(t_final, n_x, n_u))

    def build(self, plant=None):
        """The controller, designed (where its type designs on a model, as MPC does) on
        ``plant``: the scenario's nominal plant (default: the paper's arm), in the
        scenario's arena (saturated, noisy) where it has one."""
        try:
            ctrl = self.kind.from_settings(self.name, self.settings, plant)
            if self.arena is not None:
                ctrl = self.arena.wrap(ctrl, *self.shape)
            return ctrl
        except ValueError as exc:
            if isinstance(exc, ScenarioError):
                raise
            raise ScenarioError(f"controllers '{self.name}': {exc}") from None
