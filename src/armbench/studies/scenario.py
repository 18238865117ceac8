"""Declarative scenario files (TOML) as frozen dataclasses.

A scenario names the plant (parameter overrides), the reference and disturbance (lists
of signal terms whose keys are the arguments of the constructors in
:mod:`armbench.signals`), the integrator, the final time, the initial state and the
controllers to compare.  Loading is strict: an unknown key, a wrong type or an
out-of-range value raises :class:`ScenarioError` with a one-line message naming the
key and what is allowed.  :meth:`Scenario.to_dict` gives the resolved scenario (every
default filled in), which round-trips and is hashed (:meth:`Scenario.hash`).
"""

from __future__ import annotations

import hashlib
import json
import tomllib
from dataclasses import dataclass, field, fields
from importlib import resources
from pathlib import Path
from typing import Any

import tomli_w

from .._io import decode_text
from ..arena import Arena
from ..config import Context, ScenarioError, _plain, number, table, vector
from ..config import no_unknown as _no_unknown
from ..limits import LimitError, check_memory, check_steps
from .specs import ControllerSpec, IntegratorSpec, PlantSpec, SignalSpec

__all__ = ["ControllerSpec", "IntegratorSpec", "PlantSpec", "Scenario", "ScenarioError",
           "SignalSpec", "builtin_scenario", "load_scenario"]


#: Bytes one recorded instant of one run takes (time, states, references, torques,
#: disturbances and controller signals, with room for a few signals).
_RECORD_BYTES = 8 * 20


# -------------------------------------------------------------------------- scenario
@dataclass(frozen=True)
class Scenario:
    """A complete study setting; see the module docstring."""

    name: str = "scenario"
    t_final: float = 15.0
    x0: tuple[float, ...] = (0.0, 0.0, 1.0, 0.0)
    plant: PlantSpec = field(default_factory=PlantSpec)
    integrator: IntegratorSpec = field(default_factory=IntegratorSpec)
    reference: SignalSpec = field(default_factory=SignalSpec)
    disturbance: SignalSpec = field(default_factory=SignalSpec)
    controllers: tuple[ControllerSpec, ...] = ()
    uncertainty: tuple[tuple[str, Any], ...] = ()
    base_dir: Path | None = field(default=None, compare=False, repr=False)
    arena: Arena = field(default_factory=Arena)
    #: What the arena changed that a reader should know (one line each).
    notes: tuple[str, ...] = field(default=(), compare=False, repr=False)

    @classmethod
    def from_dict(cls, d: dict, base_dir: Path | None = None) -> Scenario:
        d = table("scenario", d)
        _no_unknown("", d, [f.name for f in fields(cls) if f.name not in ("base_dir", "notes")])
        name = d.get("name", "scenario")
        if not isinstance(name, str):
            raise ScenarioError(f"name: must be a string, got {name!r}")
        t_final = number("t_final", d.get("t_final", 15.0), lo=0.0, lo_open=True, hi=1e4)
        plant = PlantSpec.from_dict(d.get("plant", {}), base_dir)
        arm = plant.build()
        nq, nu = arm.n_q, arm.n_u
        if "x0" in d:
            x0 = vector("x0", d["x0"], 2 * nq)
        else:
            x0 = (0.0, 0.0, 1.0, 0.0) if nq == 2 else (0.0,) * (2 * nq)
        integ = IntegratorSpec.from_dict(d.get("integrator", {}))
        ref = SignalSpec.from_dict("reference", d.get("reference", {}), nq)
        dist = SignalSpec.from_dict("disturbance", d.get("disturbance", {}), nu)
        ctrls = d.get("controllers", [])
        if not isinstance(ctrls, list) or not ctrls:
            raise ScenarioError("controllers: must be a non-empty array of tables [[controllers]]")
        ctx = Context(n_q=nq, n_u=nu, base_dir=base_dir)
        specs = tuple(ControllerSpec.from_dict(f"controllers[{i}]", c, base_dir, ctx)
                      for i, c in enumerate(ctrls))
        names = [c.name for c in specs]
        dup = {n for n in names if names.count(n) > 1}
        if dup:
            raise ScenarioError(f"controllers: names must be unique, repeated: {', '.join(sorted(dup))}")
        from .uncertainty import resolve_uncertainty

        unc = resolve_uncertainty(d.get("uncertainty", {}), plant.settings, nq, nu)
        arena = Arena.from_dict("arena", d.get("arena", {}), 2 * nq, nu)
        notes: list[str] = []
        if not arena.empty:
            specs = tuple(c.in_arena(arena, t_final, 2 * nq, nu, notes) for c in specs)
        sc = cls(name, t_final, x0, plant, integ, ref, dist, specs, tuple(unc.items()), base_dir,
                 arena, tuple(notes))
        sc._check_steps()
        return sc

    def _check_steps(self) -> None:
        steps = self.integrator.steps
        fine = min(steps)
        rk4 = self.integrator.method == "rk4"
        key = "integrator.step" if rk4 else "integrator.initial_step"
        if not fine > 0.0:       # a step so small that halving it underflows to zero
            given = self.integrator.step if rk4 else self.integrator.min_step
            raise ScenarioError(f"{'integrator.step' if rk4 else 'integrator.min_step'}: too "
                                f"small to halve, got {given:g} s")
        if self.integrator.record_dt > self.t_final:
            raise ScenarioError(f"integrator.record_dt: must be <= t_final = {self.t_final:g} s, "
                                f"got {self.integrator.record_dt:g}")
        for c in self.controllers:
            ts = c.sample_time
            if ts > 1e4:
                raise ScenarioError(f"controllers '{c.name}' sample_time: must be <= 1e4 s "
                                    f"(the longest t_final), got {ts:g}")
            for h in steps:
                if ts and ts < h * (1 - 1e-9):
                    raise ScenarioError(f"{key}: {h:g} s must not exceed controllers "
                                        f"'{c.name}' sample_time = {ts:g} s")
        self._check_impulses(max(steps))
        try:
            rk4 = self.integrator.method == "rk4"
            check_steps("integrator.step" if rk4 else "integrator.min_step", self.t_final, fine,
                        self.integrator.step if rk4 else self.integrator.min_step)
            n_rec = self.t_final / max(self.integrator.record_dt, fine) + 2
            check_memory("integrator.record_dt", n_rec * _RECORD_BYTES * len(steps),
                         f"recording every {max(self.integrator.record_dt, fine):g} s of "
                         f"{self.t_final:g} s at {len(steps)} step sizes")
        except LimitError as exc:
            raise ScenarioError(str(exc)) from None
        for h in steps:
            n = round(self.t_final / h)
            if abs(n * h - self.t_final) > 1e-9 * self.t_final:
                raise ScenarioError(f"{key}: {h:g} s must divide t_final = "
                                    f"{self.t_final:g} s")
            for c in self.controllers:
                ts = c.sample_time
                if ts and abs(round(ts / h) * h - ts) > 1e-9 * ts:
                    raise ScenarioError(f"{key}: {h:g} s must divide "
                                        f"controllers '{c.name}' sample_time = {ts:g} s")

    def _check_impulses(self, coarse: float) -> None:
        """An impulse narrower than a few steps is missed or mis-weighted by RK4, and the
        halving check cannot see it (every step misses it alike): refused."""
        for key, sig in (("reference", self.reference), ("disturbance", self.disturbance)):
            for i, t in enumerate(sig.terms):
                row = dict(t)
                if row["kind"] == "impulse" and row["width"] < 10 * coarse * (1 - 1e-9):
                    raise ScenarioError(f"{key}.terms[{i}].width: must be >= 10 integration steps "
                                        f"({10 * coarse:g} s) to be resolved, got {row['width']:g} s")

    def to_dict(self) -> dict:
        out = {
            "name": self.name,
            "t_final": self.t_final,
            "x0": list(self.x0),
            "plant": self.plant.to_dict(),
            "integrator": self.integrator.to_dict(),
            "reference": self.reference.to_dict(),
            "disturbance": self.disturbance.to_dict(),
            "controllers": [c.to_dict() for c in self.controllers],
        }
        if self.uncertainty:
            out["uncertainty"] = _plain(dict(self.uncertainty))
        if not self.arena.empty:
            out["arena"] = self.arena.to_dict()
        return out

    def to_toml(self) -> str:
        return tomli_w.dumps(self.to_dict())

    def input_files(self) -> list[str]:
        """The files the scenario reads (``.fis`` files, Python files of types), as
        resolved paths."""
        out = []
        where = self.plant.type.rpartition(":")[0]
        if where.endswith(".py"):
            out.append(str(Path(where).resolve()))
        return out + [f for c in self.controllers for f in c.input_files()]

    def hash(self) -> str:
        """Stable hash of the resolved scenario and of the content of every file it reads
        (16 hex digits of SHA-256): editing a ``.fis`` file changes the hash."""
        doc: Any = self.to_dict()
        files = self.input_files()
        if files:
            doc = {"scenario": doc, "files": {f: _file_digest(f) for f in files}}
        blob = json.dumps(doc, sort_keys=True, separators=(",", ":"), allow_nan=True)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]

    def replace(self, **changes) -> Scenario:
        """A copy with top-level fields changed, validated again."""
        d = self.to_dict()
        for k, v in changes.items():
            if isinstance(v, dict) and isinstance(d.get(k), dict):
                d[k] = {**d[k], **v}
            else:
                d[k] = v
        return Scenario.from_dict(d, self.base_dir)


def _file_digest(path: str) -> str:
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError as exc:
        raise ScenarioError(f"file {path!r}: cannot be read ({exc.strerror})") from None


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file; raises :class:`ScenarioError` on bad input."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ScenarioError(f"scenario file {str(path)!r}: cannot be read ({exc.strerror})") from None
    text = decode_text(data, f"scenario file {str(path)!r}", ScenarioError)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"scenario file {str(path)!r}: not valid TOML ({exc})") from None
    return Scenario.from_dict(data, base_dir=path.parent)


def builtin_scenario(name: str = "paper") -> Scenario:
    """A scenario shipped with armbench (``paper``)."""
    files = resources.files("armbench") / "scenarios"
    target = files / f"{name}.toml"
    if not target.is_file():
        avail = sorted(p.name[:-5] for p in files.iterdir() if p.name.endswith(".toml"))
        raise ScenarioError(f"scenario: no built-in scenario {name!r} (available: {', '.join(avail)})")
    return Scenario.from_dict(tomllib.loads(target.read_text()))
