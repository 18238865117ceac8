"""Mamdani fuzzy inference systems: a frozen description and a compiled evaluator.

A :class:`FIS` holds variables, membership functions and rules the way MATLAB's
Fuzzy Logic Toolbox does (rule indices are 1-based; 0 means "any", a negative index
means NOT).  :meth:`FIS.evaluate` maps inputs ``(N, n_inputs)`` to outputs
``(N, n_outputs)`` with no per-point Python loop.

Defined behaviour at the edges: inputs outside a universe are clipped to it
(``clip_inputs``); where no rule fires for an output, the output takes its
``no_fire`` value (default: the middle of its universe) and :meth:`evaluate_full`
reports it in a mask, never a crash, a ``nan`` or a silent zero.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from . import fast as F
from . import fast_build as FB
from . import kernel as K
from . import packed as P
from .membership import MF_CODES, PIECEWISE_LINEAR, packed_params, validate_mf

__all__ = ["FIS", "MF", "Rule", "Variable"]

_AND = {"min": P.AND_MIN, "prod": P.AND_PROD}
_OR = {"max": P.OR_MAX, "probor": P.OR_PROBOR}
_IMP = {"min": P.IMP_MIN, "prod": P.IMP_PROD}
_AGG = {"max": P.AGG_MAX, "sum": P.AGG_SUM, "probor": P.AGG_PROBOR}
_DEFUZZ = {"centroid": P.DF_CENTROID, "bisector": P.DF_BISECTOR, "mom": P.DF_MOM,
           "som": P.DF_SOM, "lom": P.DF_LOM}
_SUGENO_DEFUZZ = {"wtaver": P.DF_WTAVER, "wtsum": P.DF_WTSUM}
_MODES = {"exact": P.MODE_EXACT, "matlab": P.MODE_MATLAB}
_TYPES = {"mamdani": P.TYPE_MAMDANI, "sugeno": P.TYPE_SUGENO}
#: Sugeno output functions (not membership functions): ``constant [c]``, ``linear [a.. c]``.
SUGENO_OUTPUTS = ("constant", "linear")


@dataclass(frozen=True)
class MF:
    """A membership function: ``type`` is one of :data:`MF_CODES`, MATLAB parameters."""

    name: str
    type: str
    params: tuple[float, ...]

    def __post_init__(self) -> None:
        if self.type in SUGENO_OUTPUTS:
            p = tuple(float(v) for v in self.params)
            if not p or not all(math.isfinite(v) for v in p) or (self.type == "constant"
                                                                  and len(p) != 1):
                raise ValueError(f"mf {self.name!r}: {self.type} takes "
                                 f"{'one number' if self.type == 'constant' else 'finite numbers'}"
                                 f", got {p}")
            object.__setattr__(self, "params", p)
            return
        object.__setattr__(self, "params", validate_mf(self.type, self.params, f"mf {self.name!r}"))


@dataclass(frozen=True)
class Variable:
    """An input or output variable with its universe ``range`` and membership functions.

    In a :class:`FIS` an input may have no membership functions (it then takes part in no
    rule, as in MATLAB's ``slcp1``) and an output may have a one-point range ``[c, c]``
    (MATLAB's ``juggler``): a Sugeno output does not use its range, a Mamdani output on
    one point is ``c`` wherever a rule fires for it.
    """

    name: str
    range: tuple[float, float]
    mfs: tuple[MF, ...]

    def __post_init__(self) -> None:
        lo, hi = (float(v) for v in self.range)
        if not (math.isfinite(lo) and math.isfinite(hi) and hi >= lo):
            raise ValueError(f"variable {self.name!r}: range must be [lo, hi] with lo <= hi, "
                             f"got {self.range}")
        object.__setattr__(self, "range", (lo, hi))
        object.__setattr__(self, "mfs", tuple(self.mfs))


@dataclass(frozen=True)
class Rule:
    """``antecedent`` (one index per input) and ``consequent`` (one per output).

    Indices are 1-based membership-function numbers, 0 for "any"/"none", negative for
    NOT; ``connection`` is 1 for AND, 2 for OR (as in .fis files).
    """

    antecedent: tuple[int, ...]
    consequent: tuple[int, ...]
    weight: float = 1.0
    connection: int = 1


@dataclass(frozen=True, eq=False)
class FIS:
    """A Mamdani or Sugeno system; defaults are MATLAB's (min, max, min, max, centroid).

    ``type = "sugeno"``: output functions ``constant`` or ``linear`` (one coefficient per
    input, then the constant), ``defuzz_method`` ``wtaver`` (default) or ``wtsum``;
    implication and aggregation play no part.  ``mode = "exact"`` is exact to rounding
    for piecewise-linear output sets and to ``defuzz.QUAD_RTOL`` (adaptive quadrature)
    otherwise; ``mode = "matlab"`` is MATLAB's ``n_points``-sample rule.
    """

    name: str
    inputs: tuple[Variable, ...]
    outputs: tuple[Variable, ...]
    rules: tuple[Rule, ...]
    and_method: str = "min"
    or_method: str = "max"
    imp_method: str = "min"
    agg_method: str = "max"
    defuzz_method: str = "centroid"
    mode: str = "exact"
    n_points: int = 101
    clip_inputs: bool = True
    no_fire: tuple[float, ...] | None = None
    type: str = "mamdani"
    _flat: np.ndarray = field(default=None, repr=False, compare=False)  # type: ignore[assignment]
    _fast: np.ndarray | None = field(default=None, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "inputs", tuple(self.inputs))
        object.__setattr__(self, "outputs", tuple(self.outputs))
        object.__setattr__(self, "rules", tuple(self.rules))
        if self.type not in _TYPES:
            raise ValueError(f"fis {self.name!r}: type must be mamdani or sugeno, got {self.type!r}")
        sugeno = self.type == "sugeno"
        if sugeno and self.defuzz_method == "centroid":   # the dataclass default
            object.__setattr__(self, "defuzz_method", "wtaver")
        for key, table, v in (("and_method", _AND, self.and_method),
                              ("or_method", _OR, self.or_method),
                              ("imp_method", _IMP, self.imp_method),
                              ("agg_method", _AGG, self.agg_method),
                              ("defuzz_method", _SUGENO_DEFUZZ if sugeno else _DEFUZZ,
                               self.defuzz_method),
                              ("mode", _MODES, self.mode)):
            if v not in table:
                raise ValueError(f"fis {self.name!r}: {key} must be one of "
                                 f"{', '.join(table)}, got {v!r}")
        if not self.inputs or not self.outputs:
            raise ValueError(f"fis {self.name!r}: needs at least one input and one output")
        for v in self.inputs:
            if not v.range[1] > v.range[0]:
                raise ValueError(f"fis {self.name!r}: input {v.name!r}: range must be [lo, hi] "
                                 f"with hi > lo, got {list(v.range)} (a one-point range is "
                                 "accepted for outputs only)")
        for v in self.outputs:
            if not v.mfs:
                raise ValueError(f"fis {self.name!r}: output {v.name!r} needs at least one "
                                 f"{'output function' if sugeno else 'membership function'}")
        if not (isinstance(self.n_points, int) and self.n_points >= 3):
            raise ValueError(f"fis {self.name!r}: n_points must be an integer >= 3")
        for i, r in enumerate(self.rules):
            where = f"fis {self.name!r} rule {i + 1}"
            if len(r.antecedent) != len(self.inputs) or len(r.consequent) != len(self.outputs):
                raise ValueError(f"{where}: needs {len(self.inputs)} antecedent and "
                                 f"{len(self.outputs)} consequent indices")
            for v, k in zip(self.inputs + self.outputs, r.antecedent + r.consequent, strict=False):
                if k != 0 and not v.mfs:
                    raise ValueError(f"{where}: names set {k} of input {v.name!r}, which has no "
                                     "membership functions (such an input takes part in no "
                                     "rule: its index must be 0)")
                if abs(k) > len(v.mfs):
                    raise ValueError(f"{where}: index {k} exceeds the {len(v.mfs)} "
                                     f"membership functions of {v.name!r}")
            if r.connection not in (1, 2):
                raise ValueError(f"{where}: connection must be 1 (AND) or 2 (OR)")
            if not (0.0 <= r.weight <= 1.0):
                raise ValueError(f"{where}: weight must be in [0, 1], got {r.weight}")
        for v in self.outputs:
            for m in v.mfs:
                if sugeno != (m.type in SUGENO_OUTPUTS):
                    want = "constant or linear" if sugeno else "membership functions"
                    raise ValueError(f"fis {self.name!r}: output {v.name!r} of a {self.type} "
                                     f"system needs {want}, {m.name!r} is {m.type}")
                if m.type == "linear" and len(m.params) != len(self.inputs) + 1:
                    raise ValueError(f"fis {self.name!r}: linear output {m.name!r} needs "
                                     f"{len(self.inputs) + 1} coefficients (one per input, then "
                                     f"the constant), got {len(m.params)}")
        for v in self.inputs:
            for m in v.mfs:
                if m.type in SUGENO_OUTPUTS:
                    raise ValueError(f"fis {self.name!r}: input {v.name!r} needs membership "
                                     f"functions, {m.name!r} is {m.type}")
        if sugeno and any(k < 0 for r in self.rules for k in r.consequent):
            raise ValueError(f"fis {self.name!r}: a Sugeno rule cannot negate its output")
        nf = self.no_fire
        if nf is None:
            nf = tuple(0.5 * (v.range[0] + v.range[1]) for v in self.outputs)
        nf = tuple(float(v) for v in nf)
        if len(nf) != len(self.outputs) or not all(math.isfinite(v) for v in nf):
            raise ValueError(f"fis {self.name!r}: no_fire needs one finite value per output")
        object.__setattr__(self, "no_fire", nf)
        object.__setattr__(self, "_flat", self._pack())
        reason = FB.fast_reason(self)
        object.__setattr__(self, "_fast", None if reason is not None else
                           np.concatenate([self._flat, FB.build_fast(self)]))

    # ---------------------------------------------------------------- packing
    def _pack(self) -> np.ndarray:
        variables = self.inputs + self.outputs
        nin, nout, nr = len(self.inputs), len(self.outputs), len(self.rules)
        nmf = sum(len(v.mfs) for v in variables)
        parts: list[np.ndarray] = []
        header = np.zeros(P.HEADER)
        sugeno = self.type == "sugeno"
        defuzz = (_SUGENO_DEFUZZ if sugeno else _DEFUZZ)[self.defuzz_method]
        header[:P.H_NMF + 1] = [nin, nout, nr, _AND[self.and_method], _OR[self.or_method],
                                _IMP[self.imp_method], _AGG[self.agg_method], defuzz,
                                _MODES[self.mode], self.n_points,
                                1.0 if self.clip_inputs else 0.0, nmf]
        header[P.H_TYPE] = _TYPES[self.type]
        ranges = np.array([b for v in variables for b in v.range])
        vstart = np.cumsum([0] + [len(v.mfs) for v in variables])[:-1].astype(float)
        mftype = np.array([MF_CODES.get(m.type, -1) for v in variables for m in v.mfs],
                          dtype=float)
        mfpar = np.zeros((nmf, 4))
        for j, m in enumerate(m for v in variables for m in v.mfs):
            if m.type not in SUGENO_OUTPUTS:
                mfpar[j] = packed_params(m.type, m.params)
        # Sugeno output functions: one row of (n_in coefficients, constant) per output MF
        sug = [([0.0] * nin + [m.params[0]]) if m.type == "constant" else list(m.params)
               for v in self.outputs for m in v.mfs] if sugeno else [[0.0]]
        ant = np.array([r.antecedent for r in self.rules], dtype=float).reshape(nr, nin)
        cons = np.array([r.consequent for r in self.rules], dtype=float).reshape(nr, nout)
        w = np.array([r.weight for r in self.rules], dtype=float)
        conn = np.array([r.connection for r in self.rules], dtype=float)
        exact = np.array([float(self._exactness(v)) for v in self.outputs])
        blocks = [(P.H_RANGES, ranges), (P.H_VSTART, vstart), (P.H_MFTYPE, mftype),
                  (P.H_MFPAR, mfpar.ravel()), (P.H_ANT, ant.ravel()), (P.H_CONS, cons.ravel()),
                  (P.H_W, w), (P.H_CONN, conn), (P.H_DEFAULT, np.array(self.no_fire)),
                  (P.H_EXACT, exact), (P.H_SUG, np.array(sug, dtype=float).ravel())]
        n_terms = nr
        if self.agg_method == "max":  # terms are the distinct signed consequents
            n_terms = max(len({r.consequent[o] for r in self.rules} - {0})
                          for o in range(nout))
        header[P.H_WORK] = K.work_size(nr, max(n_terms, 1), sum(len(v.mfs) for v in self.inputs))
        off = P.HEADER
        for slot, arr in blocks:
            header[slot] = off
            parts.append(arr)
            off += arr.size
        return np.concatenate([header] + parts)

    def _exactness(self, v: Variable) -> int:
        """How the exact centroid of output ``v`` is computed (:mod:`.defuzz`)."""
        if self.type == "sugeno" or not all(MF_CODES[m.type] in PIECEWISE_LINEAR for m in v.mfs):
            return P.EXACT_ADAPTIVE
        lo, hi = v.range
        vertical = any(lo <= p[i] <= hi and p[i] == p[i + 1]
                       for m in v.mfs for p in [packed_params(m.type, m.params)]
                       for i in ((0, 1) if m.type == "trimf" else (0, 2)))
        if self.agg_method == "probor" or vertical:
            return P.EXACT_PL_GENERAL
        return P.EXACT_PL

    def exactness(self) -> list[str]:
        """For each output, what ``mode="exact"`` computes: ``"closed form"`` (piecewise-
        linear sets) or ``"adaptive quadrature"`` (relative error below
        :data:`~armbench.controllers.fuzzy.defuzz.QUAD_RTOL`), or ``"closed form (Sugeno)"``."""
        if self.type == "sugeno":
            return ["closed form (Sugeno)"] * len(self.outputs)
        names = {P.EXACT_PL: "closed form", P.EXACT_PL_GENERAL: "closed form",
                 P.EXACT_ADAPTIVE: "adaptive quadrature"}
        return [names[self._exactness(v)] for v in self.outputs]

    @property
    def packed(self) -> np.ndarray:
        """The float64 vector the compiled kernels read."""
        return self._flat

    @property
    def fast_path(self) -> bool:
        """Whether exact inference takes the max-min fast path (:mod:`.fast`): centroid,
        min implication, max aggregation, piecewise-linear output sets, no NOT consequent
        (:attr:`fast_path_reason` says why not)."""
        return self._fast is not None

    @property
    def fast_path_reason(self) -> str | None:
        """Why the system does not take the fast path (``None`` where it does)."""
        return FB.fast_reason(self)

    @property
    def fast_packed(self) -> np.ndarray | None:
        """:attr:`packed` followed by the fast path's block (``None`` without the fast path);
        the block starts at ``packed.size``."""
        return self._fast

    def with_(self, **changes) -> FIS:
        """A copy with fields changed (for example ``mode="matlab"``)."""
        return replace(self, _flat=None, _fast=None, **changes)

    # ------------------------------------------------------------- evaluation
    def _inputs(self, x) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        if x.ndim == 1:
            x = x[None]
        if x.ndim != 2 or x.shape[1] != len(self.inputs):
            raise ValueError(f"fis {self.name!r}: inputs must have shape (N, {len(self.inputs)}),"
                             f" got {x.shape}")
        if not np.all(np.isfinite(x)):
            raise ValueError(f"fis {self.name!r}: inputs must be finite")
        return np.ascontiguousarray(x)

    def evaluate_full(self, x, path: str = "auto") -> tuple[np.ndarray, np.ndarray]:
        """Outputs ``(N, n_outputs)`` and a boolean mask ``(N, n_outputs)``: no rule fired.

        ``path``: ``"auto"`` (the fast path where :attr:`fast_path`, else the general
        kernel), ``"general"`` (the general kernel always) or ``"fast"`` (refused
        without the fast path).
        """
        if path not in ("auto", "fast", "general"):
            raise ValueError(f"fis {self.name!r}: path must be auto, fast or general, got {path!r}")
        if path == "fast" and self._fast is None:
            raise ValueError(f"fis {self.name!r}: no fast path ({self.fast_path_reason})")
        x = self._inputs(x)
        out = np.empty((x.shape[0], len(self.outputs)))
        masks = np.empty(x.shape[0], dtype=np.int64)
        if path != "general" and self._fast is not None:
            F.fast_eval_batch(self._fast, 0, self._flat.size, x, out, masks)
        else:
            K.fis_eval_batch(self._flat, x, out, masks)
        bits = (masks[:, None] >> np.arange(len(self.outputs))[None]) & 1
        return out, bits.astype(bool)

    def evaluate(self, x, path: str = "auto") -> np.ndarray:
        """Crisp outputs ``(N, n_outputs)`` for inputs ``(N, n_inputs)`` (``path``: see
        :meth:`evaluate_full`)."""
        return self.evaluate_full(x, path)[0]

    def activations(self, x) -> np.ndarray:
        """Firing strength of every rule, weight included: ``(N, n_rules)``."""
        x = self._inputs(x)
        alpha = np.empty((x.shape[0], len(self.rules)))
        K.fis_firing_batch(self._flat, x, alpha)
        return alpha

    def aggregate(self, x, output: int = 0, ys=None) -> tuple[np.ndarray, np.ndarray]:
        """The aggregated output set on a grid: ``(ys, g)`` with ``g (N, len(ys))`` (Mamdani)."""
        if self.type == "sugeno":
            raise ValueError(f"fis {self.name!r}: a Sugeno system has no aggregated output set")
        x = self._inputs(x)
        lo, hi = self.outputs[output].range
        ys = np.linspace(lo, hi, 1001) if ys is None else np.asarray(ys, dtype=float)
        g = np.empty((x.shape[0], ys.size))
        K.fis_aggregate_batch(self._flat, x, output, np.ascontiguousarray(ys), g)
        return ys, g

    def rule_text(self, i: int) -> str:
        """Rule ``i`` (0-based) in words: ``IF q1 is VS AND q1dot is S THEN K1 is VS (1)``."""
        r = self.rules[i]
        conj = " AND " if r.connection == 1 else " OR "

        def lab(v: Variable, k: int) -> str:
            s = v.mfs[abs(k) - 1].name
            return f"{v.name} is {'not ' if k < 0 else ''}{s}"

        ants = [lab(v, k) for v, k in zip(self.inputs, r.antecedent, strict=False) if k != 0]
        cons = [lab(v, k) for v, k in zip(self.outputs, r.consequent, strict=False) if k != 0]
        return f"IF {conj.join(ants)} THEN {', '.join(cons)} ({r.weight:g})"

    def activation_report(self, x) -> list[dict]:
        """For one input vector: each rule that fired, its text and strength, strongest first."""
        x = self._inputs(x)
        if x.shape[0] != 1:
            raise ValueError("activation_report: give one input vector")
        alpha = self.activations(x)[0]
        out, nofire = self.evaluate_full(x)
        rows = [{"rule": i + 1, "text": self.rule_text(i), "strength": float(a)}
                for i, a in enumerate(alpha) if a > 0]
        rows.sort(key=lambda r: -r["strength"])
        return rows
