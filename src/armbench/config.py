"""Settings as frozen dataclasses, read from and written to TOML tables.

Each plant and controller type declares one frozen dataclass of its settings: the one
copy of its defaults, read by scenarios, the CLI, Monte-Carlo and the report.  A
field's metadata (from :func:`setting`) says how a scenario value is checked; reading
is strict: an unknown key, a wrong type or a value out of range raises
:class:`ScenarioError` with a one-line message naming the key and what is allowed.

A settings class may define ``check(self, key, ctx)`` for rules across fields, and
``from_dict(cls, key, d, ctx)`` / ``to_dict(self)`` where its table is not one key per
field; :func:`parse` and :func:`dump` call them where present.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import MISSING, dataclass, fields
from pathlib import Path
from typing import Any

__all__ = ["Context", "ScenarioError", "dump", "no_unknown", "number", "parse", "setting", "table",
           "vector"]


class ScenarioError(ValueError):
    """A scenario value that is not allowed; the message is one line naming the key."""


@dataclass(frozen=True)
class Context:
    """What settings may depend on: the plant's joints and inputs, the scenario's folder."""

    n_q: int = 2
    n_u: int = 2
    base_dir: Path | None = None


def number(key: str, v: Any, *, lo: float | None = None, lo_open: bool = False,
           hi: float | None = None, allow_inf: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ScenarioError(f"{key}: must be a number, got {v!r}")
    try:
        v = float(v)
    except OverflowError:
        raise ScenarioError(f"{key}: must be a finite number, got an integer of "
                            f"{len(str(v))} digits") from None
    if math.isnan(v) or (math.isinf(v) and not allow_inf):
        raise ScenarioError(f"{key}: must be a finite number, got {v!r}")
    if lo is not None and (v < lo or (lo_open and v == lo)):
        raise ScenarioError(f"{key}: must be {'>' if lo_open else '>='} {lo:g}, got {v:g}")
    if hi is not None and v > hi:
        raise ScenarioError(f"{key}: must be <= {hi:g}, got {v:g}")
    return v


def integer(key: str, v: Any, lo: int, hi: int) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        raise ScenarioError(f"{key}: must be an integer in [{lo}, {hi}], got {v!r}")
    return v


def table(key: str, v: Any) -> dict:
    if not isinstance(v, dict):
        raise ScenarioError(f"{key}: must be a table, got {type(v).__name__}")
    return v


def no_unknown(key: str, d: dict, allowed) -> None:
    for k in d:
        if k not in allowed:
            where = f"{key}.{k}" if key else k
            raise ScenarioError(f"{where}: unknown key (allowed: {', '.join(sorted(allowed))})")


def vector(key: str, v: Any, n: int, **limits) -> tuple[float, ...]:
    if not isinstance(v, list) or len(v) != n:
        raise ScenarioError(f"{key}: must be a list of {n} numbers, got {v!r}")
    return tuple(number(f"{key}[{i}]", a, **limits) for i, a in enumerate(v))


def setting(default: Any = MISSING, *, doc: str = "", lo: float | None = None,
            lo_open: bool = False, hi: float | None = None, allow_inf: bool = False,
            choices: tuple[str, ...] | None = None, length: int | None = None,
            per_joint: bool = False, integer_range: tuple[int, int] | None = None):
    """A settings field: its default and how a scenario value is checked.

    ``choices`` makes it a string from a set; ``integer_range`` an integer in a range;
    ``length`` a list of that many numbers, ``per_joint`` one per joint of the plant (a
    scalar in the scenario applies to every joint); else a number within ``lo``/``hi``.
    """
    meta = {"doc": doc, "lo": lo, "lo_open": lo_open, "hi": hi, "allow_inf": allow_inf,
            "choices": choices, "length": length, "per_joint": per_joint,
            "integer_range": integer_range}
    if isinstance(default, (list, dict)):
        raise TypeError("setting: a mutable default must be a tuple")
    return dataclasses.field(default=default, metadata=meta)


def _value(key: str, f: dataclasses.Field, v: Any, ctx: Context) -> Any:
    m = f.metadata
    limits = {"lo": m["lo"], "lo_open": m["lo_open"], "hi": m["hi"], "allow_inf": m["allow_inf"]}
    if m["choices"] is not None:
        if not isinstance(v, str) or v not in m["choices"]:
            raise ScenarioError(f"{key}: must be one of {', '.join(repr(c) for c in m['choices'])}, "
                                f"got {v!r}")
        return v
    if m["integer_range"] is not None:
        return integer(key, v, *m["integer_range"])
    if m["per_joint"] or m["length"] is not None:
        n = ctx.n_q if m["per_joint"] else m["length"]
        if m["per_joint"] and not isinstance(v, list):
            return (number(key, v, **limits),) * n
        return vector(key, v, n, **limits)
    return number(key, v, **limits)


def _default(f: dataclasses.Field, ctx: Context) -> Any:
    v = f.default
    if f.metadata.get("per_joint") and not isinstance(v, tuple):
        return (v,) * ctx.n_q
    return v


def parse(cls, key: str, d: Any, ctx: Context | None = None):
    """A settings object of ``cls`` from a scenario table (missing keys: the defaults)."""
    ctx = ctx or Context()
    if hasattr(cls, "from_dict"):
        return cls.from_dict(key, table(key, d), ctx)
    d = table(key, d)
    fs = [f for f in fields(cls) if f.init]
    no_unknown(key, d, [f.name for f in fs])
    kw = {}
    for f in fs:
        if f.name in d:
            kw[f.name] = _value(f"{key}.{f.name}", f, d[f.name], ctx)
        elif f.default is MISSING:
            raise ScenarioError(f"{key}.{f.name}: required")
        else:
            kw[f.name] = _default(f, ctx)
    try:
        obj = cls(**kw)
    except (TypeError, ValueError) as exc:
        msg = str(exc)
        raise ScenarioError(msg if msg.startswith(key) else f"{key}: {msg}") from None
    if hasattr(obj, "check"):
        obj.check(key, ctx)
    return obj


def dump(obj) -> dict:
    """The settings as a TOML-ready table (what :func:`parse` reads back)."""
    if hasattr(obj, "to_dict"):
        return obj.to_dict()
    return {f.name: _plain(getattr(obj, f.name)) for f in fields(obj) if f.init}


def _plain(v):
    if dataclasses.is_dataclass(v) and not isinstance(v, type):
        return dump(v)
    if isinstance(v, dict):
        return {k: _plain(a) for k, a in v.items()}
    if isinstance(v, (list, tuple)):
        return [_plain(a) for a in v]
    return v
