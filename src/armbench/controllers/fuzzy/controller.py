"""The robust fuzzy gain-scheduled controller (eq. 8, Tables I-II; SPEC section 4)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..base import CompiledController, CompiledLaw
from .fis import read_fis
from .law import fuzzy_fast_law, fuzzy_law, fuzzy_table_lane, fuzzy_table_law
from .mamdani import FIS
from .paper import DEFAULT_DESIGN, FuzzyDesign, paper_systems
from .settings import FuzzySettings
from .table import build_table
from .unrolled import unrolled_eval, unrolled_law

__all__ = ["FuzzyGainScheduler"]


class FuzzyGainScheduler(CompiledController):
    """``u1 = -K1 e1``, ``u2 = -K3 e3`` with gains from Mamdani schedulers.

    Parameters
    ----------
    systems:
        Two single-output systems (K1 from ``(x1, x2)``, K3 from ``(x3, x4)``) or one
        system with four inputs ``x1..x4`` and two outputs ``(K1, K3)``.  Default:
        :func:`~armbench.controllers.fuzzy.paper.paper_systems`.
    schedule_on:
        ``"state"`` (the paper: the scheduler reads the states) or ``"error"``.
    sample_time:
        ``0`` for the continuous block (default) or a sample time in s.
    inference:
        ``"exact"`` (default): full Mamdani inference at every call (on the max-min fast
        path, :mod:`~armbench.controllers.fuzzy.fast`, where every system allows it:
        :attr:`fast_path`).  ``"table"``: each scheduler tabulated on ``table_points``
        per input and interpolated (:mod:`~armbench.controllers.fuzzy.table`; two
        systems of two inputs only), the fuzzy loop about 4 times faster than the fast
        path for one arm and 10 times for 25 arms or more; :meth:`accuracy` gives each
        table's measured deviation.
    """

    n_states = 0
    signal_names = ("K1", "K3", "no_fire")

    def __init__(self, systems: tuple[FIS, ...] | None = None,
                 schedule_on: str = FuzzySettings.schedule_on,
                 sample_time: float = FuzzySettings.sample_time, name: str = "fuzzy",
                 inference: str = FuzzySettings.inference,
                 table_points: int = FuzzySettings.table_points) -> None:
        systems = tuple(systems) if systems is not None else paper_systems()
        if schedule_on not in ("state", "error"):
            raise ValueError(f"fuzzy.schedule_on: must be 'state' or 'error', got {schedule_on!r}")
        if not (sample_time >= 0 and math.isfinite(sample_time)):
            raise ValueError(f"fuzzy.sample_time: must be >= 0 s, got {sample_time}")
        if len(systems) == 2:
            for i, s in enumerate(systems):
                if len(s.inputs) != 2 or len(s.outputs) != 1:
                    raise ValueError(f"fuzzy.systems[{i}]: each of two systems needs 2 inputs "
                                     f"and 1 output, {s.name!r} has {len(s.inputs)} and "
                                     f"{len(s.outputs)}")
        elif len(systems) == 1:
            s = systems[0]
            if len(s.inputs) != 4 or len(s.outputs) != 2:
                raise ValueError(f"fuzzy.systems: a single system needs 4 inputs (x1..x4) and "
                                 f"2 outputs (K1, K3), {s.name!r} has {len(s.inputs)} and "
                                 f"{len(s.outputs)}")
        else:
            raise ValueError("fuzzy.systems: give one or two systems")
        if inference not in ("exact", "table"):
            raise ValueError(f"fuzzy.inference: must be 'exact' or 'table', got {inference!r}")
        self.systems = systems
        self.schedule_on = schedule_on
        self.sample_time = float(sample_time)
        self.discrete = False
        self.name = name
        self.inference = inference
        on = 1.0 if schedule_on == "error" else 0.0
        if inference == "table":
            if len(systems) != 2:
                raise ValueError("fuzzy.inference: 'table' needs two systems of two inputs")
            self.tables = tuple(build_table(s, table_points) for s in systems)
            t1, t2 = (t.packed for t in self.tables)
            self._law = CompiledLaw(fuzzy_table_law, np.concatenate([[on, float(t1.size)], t1, t2]),
                                    n_states=0, n_signals=3, scalar=fuzzy_table_lane,
                                    layout=(("schedule_on", 1), ("table1_size", 1),
                                            ("table1", t1.size), ("table2", t2.size)), n_q=2)
            return
        self.tables = ()
        fast = all(s.fast_path for s in systems)
        self._law = self._fast_law(on) if fast else self._general_law(on)

    def _general_law(self, on: float) -> CompiledLaw:
        """The law on the general kernel (:func:`.law.fuzzy_law`)."""
        parts = [np.array([on, float(len(self.systems))])]
        for s in self.systems:
            parts += [np.array([float(s.packed.size)]), s.packed]
        lay = [("schedule_on", 1), ("n_systems", 1)]
        for i, sy in enumerate(self.systems):
            lay += [(f"system{i + 1}_size", 1), (f"system{i + 1}", sy.packed.size)]
        return CompiledLaw(fuzzy_law, np.concatenate(parts), n_states=0, n_signals=3,
                           layout=tuple(lay), n_q=2)

    def _fast_law(self, on: float) -> CompiledLaw:
        """The law on the max-min fast path: :func:`.law.fuzzy_fast_law`, unrolled to the
        systems' structure where :func:`.unrolled.unrolled_law` can."""
        ns = len(self.systems)
        offsets = []
        at = 2 + 2 * ns
        for s in self.systems:
            offsets += [float(at), float(at + s.packed.size)]
            at += s.fast_packed.size
        params = np.concatenate([[on, float(ns)], offsets] + [s.fast_packed for s in self.systems])
        lay = [("schedule_on", 1), ("n_systems", 1), ("offsets", 2 * ns)]
        lay += [(f"system{i + 1}", s.fast_packed.size) for i, s in enumerate(self.systems)]
        kernel = unrolled_law(params) or fuzzy_fast_law
        return CompiledLaw(kernel, params, n_states=0, n_signals=3, layout=tuple(lay), n_q=2)

    @property
    def fast_path(self) -> bool:
        """Whether exact inference runs on the max-min fast path (every system's
        :attr:`~armbench.controllers.fuzzy.FIS.fast_path`; never with table inference)."""
        return self.inference == "exact" and (self._law.kernel is fuzzy_fast_law
                                              or self.unrolled)

    @property
    def unrolled(self) -> bool:
        """Whether the fast path runs unrolled to the systems' structure
        (:mod:`.unrolled`: two systems of two inputs and one output, of a structure not
        too large; the same numbers, about twice as fast in a closed loop)."""
        return getattr(self._law.kernel, "__name__", "") == "fuzzy_unrolled_law"

    def __getstate__(self) -> dict:
        """Pickled without an unrolled law, which lives in a generated module that another
        process may not have loaded: it is built again there (:meth:`__setstate__`)."""
        state = dict(self.__dict__)
        if self.unrolled:
            state["_law"] = None
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        if self._law is None:
            self._law = self._fast_law(1.0 if self.schedule_on == "error" else 0.0)

    @classmethod
    def from_design(cls, design: FuzzyDesign = DEFAULT_DESIGN, **kw) -> FuzzyGainScheduler:
        """The paper's tables with the universes of ``design``."""
        fis_opts = {k: kw.pop(k) for k in ("mode", "n_points") if k in kw}
        return cls(paper_systems(design, **fis_opts), **kw)

    def accuracy(self) -> dict | None:
        """Largest deviation of each table from the exact inference (``None`` when exact)."""
        if self.inference != "table":
            return None
        return {t.name: {"points": list(t.points), "max_abs_error": t.max_error,
                         "relative_to_range": t.relative_error} for t in self.tables}

    @classmethod
    def from_fis(cls, *paths: str | Path, **kw) -> FuzzyGainScheduler:
        """Schedulers read from MATLAB .fis files (one or two)."""
        return cls(tuple(read_fis(p) for p in paths), **kw)

    Settings = FuzzySettings

    @classmethod
    def from_settings(cls, name: str, s: FuzzySettings, plant=None) -> FuzzyGainScheduler:
        from ...config import ScenarioError

        opts = {"mode": s.mode, "n_points": s.n_points}
        kw = {"schedule_on": s.schedule_on, "sample_time": s.sample_time, "name": name,
              "inference": s.inference, "table_points": s.table_points}
        try:
            if s.fis is not None:
                return cls(tuple(read_fis(p, **opts) for p in s.fis), **kw)
            design = FuzzyDesign(s.q_range, s.qdot_range, s.k1_range, s.k3_range)
            return cls.from_design(design, **opts, **kw)
        except ValueError as e:
            raise ScenarioError(f"controllers.{name}: {e}") from None

    @staticmethod
    def input_files(s: FuzzySettings) -> list[str]:
        return s.input_files()

    def compiled(self) -> CompiledLaw:
        return self._law

    def diagnose(self, signals: dict[str, np.ndarray]) -> list[tuple[str, str]]:
        """``(flag, warning)`` pairs from one run's recorded signals: flag
        ``rules_never_fired`` for a scheduler none of whose rules fired at any recorded
        instant (its gain sat at the no-fire value throughout)."""
        nf = np.asarray(signals.get("no_fire", np.zeros(0)), dtype=float)
        nf = nf[np.isfinite(nf)].astype(np.int64)
        if nf.size == 0:
            return []
        if len(self.systems) == 2:
            names = [(s.name, s.no_fire[0]) for s in self.systems]
        else:
            names = [(v.name, nfv) for v, nfv in zip(self.systems[0].outputs,
                                                     self.systems[0].no_fire, strict=True)]
        return [("rules_never_fired",
                 f"{self.name}: no rule of scheduler {nm!r} fired at any recorded instant; "
                 f"its gain stayed at the no-fire value {value:g}")
                for bit, (nm, value) in enumerate(names) if np.all((nf >> bit) & 1)]

    def gains(self, x) -> np.ndarray:
        """Scheduled gains ``(N, 2)`` = ``(K1, K3)`` at states ``x (N, 4)``."""
        x = np.asarray(x, dtype=float).reshape(-1, 4)
        if self.inference == "table":
            return np.column_stack([self.tables[0].evaluate(x[:, 0:2]),
                                    self.tables[1].evaluate(x[:, 2:4])])
        if len(self.systems) == 2:
            return np.column_stack([self.system_output(0, x[:, 0:2]),
                                    self.system_output(1, x[:, 2:4])])
        return self.systems[0].evaluate(x)

    def system_output(self, k: int, x) -> np.ndarray:
        """The output of system ``k`` (0 or 1 of two) at inputs ``x (N, 2)``, by exact
        inference: on the law's unrolled functions where it runs them (:attr:`unrolled`;
        the same numbers as ``systems[k].evaluate(x)``, and nothing more to compile),
        else by ``systems[k].evaluate``."""
        if len(self.systems) != 2 or k not in (0, 1):
            raise ValueError(f"fuzzy.system_output: k must be 0 or 1 of two systems, got {k!r}"
                             f" of {len(self.systems)}")
        x = self.systems[k]._inputs(x)           # shape and finiteness, as evaluate checks
        if not (self.unrolled and self.inference == "exact"):
            return self.systems[k].evaluate(x)[:, 0]
        out = np.empty(x.shape[0])
        nofire = np.empty(x.shape[0], dtype=np.int64)
        unrolled_eval(self._law.kernel)(self._law.params, k + 1, x, out, nofire)
        return out
