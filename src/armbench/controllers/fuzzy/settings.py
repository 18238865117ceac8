"""A scenario's ``[[controllers]]`` table for ``type = "fuzzy"``: :class:`FuzzySettings`."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ...config import ScenarioError, integer, no_unknown, number
from .paper import DEFAULT_DESIGN

__all__ = ["FuzzySettings"]

_RANGES = ("q_range", "qdot_range", "k1_range", "k3_range")


@dataclass(frozen=True)
class FuzzySettings:
    """The universes of the paper's schedulers (``q_range``, ``qdot_range``,
    ``k1_range``, ``k3_range``: ``[lo, hi]``) or one or two MATLAB ``.fis`` files
    (``fis``, relative to the scenario); ``schedule_on`` (``"state"``, ``"error"``),
    ``sample_time`` (s), ``mode`` (``"exact"``, ``"matlab"``: MATLAB's sampled
    defuzzification on ``n_points``), ``inference`` (``"exact"``, ``"table"`` on
    ``table_points`` per input)."""

    q_range: tuple[float, float] | None = DEFAULT_DESIGN.q_range
    qdot_range: tuple[float, float] | None = DEFAULT_DESIGN.qdot_range
    k1_range: tuple[float, float] | None = DEFAULT_DESIGN.k1_range
    k3_range: tuple[float, float] | None = DEFAULT_DESIGN.k3_range
    fis: tuple[str, ...] | None = None
    schedule_on: str = "state"
    mode: str = "exact"
    n_points: int = 101
    sample_time: float = 0.0
    inference: str = "exact"
    table_points: int = 513

    @classmethod
    def from_dict(cls, key: str, d: dict, ctx) -> FuzzySettings:
        no_unknown(key, d, [*_RANGES, "fis", "schedule_on", "sample_time", "mode", "n_points",
                            "inference", "table_points"])
        if ctx.n_q != 2:
            raise ScenarioError(f"{key}.type: 'fuzzy' schedules the two joints of eq. (8); the "
                                f"plant has {ctx.n_q}")
        kw: dict = {}
        if "fis" in d:
            files = d["fis"]
            if isinstance(files, str):
                files = [files]
            if not (isinstance(files, list) and 1 <= len(files) <= 2
                    and all(isinstance(f, str) for f in files)):
                raise ScenarioError(f"{key}.fis: must be a path or a list of one or two paths")
            paths = []
            for f in files:
                p = Path(f)
                if not p.is_absolute() and ctx.base_dir is not None:
                    p = ctx.base_dir / p
                if not p.is_file():
                    raise ScenarioError(f"{key}.fis: file {str(p)!r} not found")
                paths.append(str(p.resolve()))
            for k in _RANGES:
                if k in d:
                    raise ScenarioError(f"{key}.{k}: not allowed with fis (the file defines the "
                                        "universes)")
            kw["fis"] = tuple(paths)
            kw.update({k: None for k in _RANGES})
        else:
            for k in _RANGES:
                v = d.get(k, list(getattr(cls, k)))
                if not (isinstance(v, list) and len(v) == 2):
                    raise ScenarioError(f"{key}.{k}: must be [lo, hi]")
                lo = number(f"{key}.{k}[0]", v[0])
                hi = number(f"{key}.{k}[1]", v[1])
                if not hi > lo:
                    raise ScenarioError(f"{key}.{k}: needs hi > lo, got [{lo:g}, {hi:g}]")
                kw[k] = (lo, hi)
        for k, allowed in (("schedule_on", ("state", "error")), ("mode", ("exact", "matlab")),
                           ("inference", ("exact", "table"))):
            v = d.get(k, getattr(cls, k))
            if v not in allowed:
                raise ScenarioError(f"{key}.{k}: must be {' or '.join(repr(a) for a in allowed)}, "
                                    f"got {v!r}")
            kw[k] = v
        kw["n_points"] = integer(f"{key}.n_points", d.get("n_points", cls.n_points), 3, 100_001)
        kw["sample_time"] = number(f"{key}.sample_time", d.get("sample_time", cls.sample_time),
                                   lo=0.0)
        kw["table_points"] = integer(f"{key}.table_points", d.get("table_points", cls.table_points),
                                     3, 4097)
        return cls(**kw)

    def to_dict(self) -> dict:
        out: dict = {}
        if self.fis is not None:
            out["fis"] = list(self.fis)
        else:
            out.update({k: list(getattr(self, k)) for k in _RANGES})
        for k in ("schedule_on", "mode", "n_points", "sample_time", "inference", "table_points"):
            out[k] = getattr(self, k)
        return out

    def input_files(self) -> list[str]:
        return list(self.fis or ())
