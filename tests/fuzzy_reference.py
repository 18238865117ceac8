"""Independent brute-force reference evaluator for MATLAB-style fuzzy inference systems.

Written from the mathematics and the MATLAB Fuzzy Logic Toolbox documentation only, as a
cross-check for the engine under test; it imports nothing from ``armbench`` and consumes
any duck-typed system object with the attributes below.

System objects (duck-typed)
---------------------------
``fis.type``            "mamdani" | "sugeno" (missing -> "mamdani")
``fis.inputs/outputs``  sequences of variables with ``.name``, ``.range`` (lo, hi) and
                        ``.mfs`` (MFs with ``.name``, ``.type``, ``.params``)
``fis.rules``           rules with ``.antecedent`` (one int per input: 1-based MF index,
                        0 = don't care, negative = NOT), ``.consequent`` (one int per
                        output, 0 = the rule says nothing for that output), ``.weight``,
                        ``.connection`` (1 = AND, 2 = OR)
``fis.and_method`` min|prod, ``or_method`` max|probor, ``imp_method`` min|prod,
``agg_method`` max|sum|probor, ``defuzz_method`` centroid|bisector|mom|som|lom (Mamdani)
or wtaver|wtsum (Sugeno).  Inputs are clipped to their ranges before fuzzification.

Public functions
----------------
``mf(mf_type, params, x)``                     membership values (vectorised)
``sugeno_level(mf_type, params, inputs)``      Sugeno rule output level z
``firing(fis, x)``                             weighted firing strength of every rule
``aggregate(fis, x, output, ys)``              Mamdani aggregated output set on ``ys``
``evaluate_exactish(fis, x, n=2_000_001)``     continuous-limit defuzzification
``evaluate_matlab101(fis, x, n_points=101)``   MATLAB's sampled defuzzification
``defuzz_samples(ys, g, method)``              MATLAB-style defuzz of sampled values
``parse_fis_text(text)``                       minimal MATLAB .fis reader (for fixtures)
``MATLAB_EXAMPLES``                            documented example systems and outputs

Readings of MATLAB semantics that the documentation leaves open are marked "READING".
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Sequence
from types import SimpleNamespace

import numpy as np

__all__ = [
    "MATLAB_EXAMPLES",
    "aggregate",
    "defuzz_samples",
    "evaluate_exactish",
    "evaluate_matlab101",
    "firing",
    "mf",
    "parse_fis_text",
    "sugeno_level",
]

# ---------------------------------------------------------------------------------------
# Membership functions (MATLAB parameter order)
# ---------------------------------------------------------------------------------------


def _trimf(x: np.ndarray, a: float, b: float, c: float) -> np.ndarray:
    # Documented: f = max(min((x-a)/(b-a), (c-x)/(c-b)), 0).
    # READING for a == b or b == c (vertical edge): the slope on a zero-width side is
    # skipped and f(b) = 1, so a == b gives 1 at x == a == b and 0 for x < a; a == b == c
    # is the crisp point {b}.  Values at and beyond the feet are 0.
    if not a <= b <= c:
        raise ValueError(f"trimf needs a <= b <= c, got {[a, b, c]}")
    y = np.zeros_like(x)
    if a != b:
        m = (a < x) & (x < b)
        y[m] = (x[m] - a) / (b - a)
    if b != c:
        m = (b < x) & (x < c)
        y[m] = (c - x[m]) / (c - b)
    y[x == b] = 1.0
    return y


def _trapmf(x: np.ndarray, a: float, b: float, c: float, d: float) -> np.ndarray:
    # Documented: f = max(min((x-a)/(b-a), 1, (d-x)/(d-c)), 0).
    # READING for a == b / c == d: the shoulder point has value 1 (x >= b on the left,
    # x <= c on the right) and 0 strictly beyond the foot.  b > c is allowed (the two
    # ramps then meet below 1), as min() of the two sides implies.
    if not (a <= b and c <= d):
        raise ValueError(f"trapmf needs a <= b and c <= d, got {[a, b, c, d]}")
    y1 = (x >= b).astype(float)
    if a != b:
        m = (a <= x) & (x < b)
        y1[m] = (x[m] - a) / (b - a)
    y2 = (x <= c).astype(float)
    if c != d:
        m = (c < x) & (x <= d)
        y2[m] = (d - x[m]) / (d - c)
    return np.minimum(y1, y2)


def _gauss(x: np.ndarray, sigma: float, c: float) -> np.ndarray:
    # f = exp(-(x-c)^2 / (2 sigma^2)); READING: sigma == 0 is the crisp point {c}.
    if sigma == 0:
        return (x == c).astype(float)
    return np.exp(-((x - c) ** 2) / (2.0 * sigma * sigma))


def _gaussmf(x: np.ndarray, sigma: float, c: float) -> np.ndarray:
    return _gauss(x, sigma, c)


def _gauss2mf(x: np.ndarray, s1: float, c1: float, s2: float, c2: float) -> np.ndarray:
    # Left Gaussian (s1, c1) for x < c1, right Gaussian (s2, c2) for x > c2, 1 elsewhere;
    # the product form gives a maximum below 1 when c1 > c2, as documented.
    f1 = np.where(x < c1, _gauss(x, s1, c1), 1.0)
    f2 = np.where(x > c2, _gauss(x, s2, c2), 1.0)
    return f1 * f2


def _gbellmf(x: np.ndarray, a: float, b: float, c: float) -> np.ndarray:
    # f = 1 / (1 + |(x-c)/a|^(2b))
    if a == 0:
        raise ValueError("gbellmf needs a != 0")
    return 1.0 / (1.0 + np.abs((x - c) / a) ** (2.0 * b))


def _sig(x: np.ndarray, a: float, c: float) -> np.ndarray:
    # f = 1 / (1 + exp(-a (x - c)))
    return 1.0 / (1.0 + np.exp(-a * (x - c)))


def _sigmf(x: np.ndarray, a: float, c: float) -> np.ndarray:
    return _sig(x, a, c)


def _dsigmf(x: np.ndarray, a1: float, c1: float, a2: float, c2: float) -> np.ndarray:
    # READING: the older dsigmf page defines the MF as f1(x; a1, c1) - f2(x; a2, c2); the
    # current page says only "difference".  We use |f1 - f2| as the brief asks.  The
    # two agree wherever f1 >= f2, which includes the documented unimodal use (a1 and a2
    # with the same sign, c1 < c2).  Tests should avoid parameters where f2 > f1.
    return np.abs(_sig(x, a1, c1) - _sig(x, a2, c2))


def _psigmf(x: np.ndarray, a1: float, c1: float, a2: float, c2: float) -> np.ndarray:
    return _sig(x, a1, c1) * _sig(x, a2, c2)


def _smf(x: np.ndarray, a: float, b: float) -> np.ndarray:
    # Documented: 0 (x <= a); 2((x-a)/(b-a))^2 (a <= x <= m); 1 - 2((x-b)/(b-a))^2
    # (m <= x <= b); 1 (x >= b), with m = (a+b)/2.
    # READING (undocumented): a >= b is the step x >= (a+b)/2.
    if a >= b:
        return (x >= 0.5 * (a + b)).astype(float)
    mid, d = 0.5 * (a + b), b - a
    y = (x > b).astype(float)
    m = (a < x) & (x <= mid)
    y[m] = 2.0 * ((x[m] - a) / d) ** 2
    m = (mid < x) & (x <= b)
    y[m] = 1.0 - 2.0 * ((x[m] - b) / d) ** 2
    return y


def _zmf(x: np.ndarray, a: float, b: float) -> np.ndarray:
    # Documented: 1 (x <= a); 1 - 2((x-a)/(b-a))^2 (a <= x <= m); 2((x-b)/(b-a))^2
    # (m <= x <= b); 0 (x >= b).  READING (undocumented): a >= b is the step x <= (a+b)/2.
    if a >= b:
        return (x <= 0.5 * (a + b)).astype(float)
    mid, d = 0.5 * (a + b), b - a
    y = (x <= a).astype(float)
    m = (a < x) & (x <= mid)
    y[m] = 1.0 - 2.0 * ((x[m] - a) / d) ** 2
    m = (mid < x) & (x <= b)
    y[m] = 2.0 * ((x[m] - b) / d) ** 2
    return y


def _pimf(x: np.ndarray, a: float, b: float, c: float, d: float) -> np.ndarray:
    # Documented as the product of smf([a b]) and zmf([c d]).
    return _smf(x, a, b) * _zmf(x, c, d)


def _linsmf(x: np.ndarray, a: float, b: float) -> np.ndarray:
    # Documented (R2022a+): a < b: 0 (x < a), (x-a)/(b-a) (a <= x <= b), 1 (x > b);
    # a == b: 0 (x < a), 1 (x >= a).
    if a > b:
        raise ValueError(f"linsmf needs a <= b, got {[a, b]}")
    if a == b:
        return (x >= a).astype(float)
    return np.clip((x - a) / (b - a), 0.0, 1.0)


def _linzmf(x: np.ndarray, a: float, b: float) -> np.ndarray:
    # Documented (R2022a+): a < b: 1 (x < a), (b-x)/(b-a) (a <= x <= b), 0 (x > b);
    # a == b: 1 (x < a), 0 (x >= a).  (Note the asymmetry with linsmf at x == a.)
    if a > b:
        raise ValueError(f"linzmf needs a <= b, got {[a, b]}")
    if a == b:
        return (x < a).astype(float)
    return np.clip((b - x) / (b - a), 0.0, 1.0)


_MF_TABLE: dict[str, tuple[int, Callable[..., np.ndarray]]] = {
    "trimf": (3, _trimf),
    "trapmf": (4, _trapmf),
    "gaussmf": (2, _gaussmf),
    "gauss2mf": (4, _gauss2mf),
    "gbellmf": (3, _gbellmf),
    "sigmf": (2, _sigmf),
    "dsigmf": (4, _dsigmf),
    "psigmf": (4, _psigmf),
    "zmf": (2, _zmf),
    "smf": (2, _smf),
    "pimf": (4, _pimf),
    "linsmf": (2, _linsmf),
    "linzmf": (2, _linzmf),
}


def mf(mf_type: str, params: Sequence[float], x: float | Sequence[float] | np.ndarray) -> np.ndarray:
    """Membership values of a MATLAB membership function at ``x`` (same shape as ``x``).

    ``params`` is in MATLAB's order: trimf [a b c], trapmf [a b c d], gaussmf [sigma c],
    gauss2mf [sig1 c1 sig2 c2], gbellmf [a b c], sigmf [a c], dsigmf/psigmf
    [a1 c1 a2 c2], zmf/smf/linsmf/linzmf [a b], pimf [a b c d].  Sugeno output "MFs"
    ("constant", "linear") are not functions of one variable: see :func:`sugeno_level`.
    """
    t = str(mf_type).lower()
    if t in ("constant", "linear"):
        raise ValueError(f"{t!r} is a Sugeno output level, use sugeno_level()")
    if t not in _MF_TABLE:
        raise ValueError(f"unknown membership function type {mf_type!r}")
    nparams, fn = _MF_TABLE[t]
    p = [float(v) for v in params]
    if len(p) != nparams:
        raise ValueError(f"{t} needs {nparams} parameters, got {len(p)}")
    xa = np.asarray(x, dtype=float)
    shape = xa.shape
    with np.errstate(all="ignore"):
        y = fn(np.array(xa.reshape(-1), dtype=float), *p)
    return np.asarray(y, dtype=float).reshape(shape)


def sugeno_level(mf_type: str, params: Sequence[float], inputs: Sequence[float]) -> float:
    """Output level z of a Sugeno rule: constant [c] -> c; linear [a1 ... an c] -> a.x + c."""
    t = str(mf_type).lower()
    p = [float(v) for v in params]
    xs = [float(v) for v in inputs]
    if t == "constant":
        if len(p) != 1:
            raise ValueError(f"constant output needs 1 parameter, got {len(p)}")
        return p[0]
    if t == "linear":
        if len(p) != len(xs) + 1:
            raise ValueError(f"linear output needs {len(xs) + 1} parameters, got {len(p)}")
        return math.fsum(a * v for a, v in zip(p[:-1], xs, strict=True)) + p[-1]
    raise ValueError(f"Sugeno output type must be constant or linear, got {mf_type!r}")


# ---------------------------------------------------------------------------------------
# Rule evaluation
# ---------------------------------------------------------------------------------------


def _kind(fis: object) -> str:
    return str(getattr(fis, "type", None) or "mamdani").lower()


def _method(fis: object, name: str, default: str) -> str:
    return str(getattr(fis, name, None) or default).lower()


def _clip_inputs(fis: object, x: Sequence[float]) -> list[float]:
    xs = [float(v) for v in np.asarray(x, dtype=float).reshape(-1)]
    if len(xs) != len(fis.inputs):
        raise ValueError(f"expected {len(fis.inputs)} inputs, got {len(xs)}")
    out = []
    for v, var in zip(xs, fis.inputs, strict=True):
        lo, hi = (float(r) for r in var.range)
        out.append(min(max(v, lo), hi))
    return out


def _probor(a: float, b: float) -> float:
    return a + b - a * b


def firing(fis: object, x: Sequence[float]) -> np.ndarray:
    """Weighted firing strength of every rule for one input vector ``x``.

    Inputs are clipped to their ranges first.  An antecedent k > 0 contributes mu_k(x_i),
    k < 0 contributes 1 - mu_|k|(x_i) (NOT), k == 0 (don't care) contributes nothing,
    which is the same as 1 under AND (min/prod) and 0 under OR (max/probor); a rule whose
    antecedents are all 0 therefore fires at its weight under AND and at 0 under OR.
    The result is weight * combined degree.
    """
    xs = _clip_inputs(fis, x)
    and_m = _method(fis, "and_method", "min")
    or_m = _method(fis, "or_method", "max")
    out = np.zeros(len(fis.rules))
    for r, rule in enumerate(fis.rules):
        ante = [int(k) for k in rule.antecedent]
        if len(ante) != len(fis.inputs):
            raise ValueError(f"rule {r}: antecedent has {len(ante)} entries, need {len(fis.inputs)}")
        degrees = []
        for i, k in enumerate(ante):
            if k == 0:
                continue
            m = fis.inputs[i].mfs[abs(k) - 1]
            mu = float(mf(m.type, m.params, xs[i]))
            degrees.append(1.0 - mu if k < 0 else mu)
        conn = int(getattr(rule, "connection", 1))
        if conn == 1:
            v = 1.0
            for d in degrees:
                if and_m == "min":
                    v = min(v, d)
                elif and_m == "prod":
                    v = v * d
                else:
                    raise ValueError(f"unknown and_method {and_m!r}")
        elif conn == 2:
            v = 0.0
            for d in degrees:
                if or_m == "max":
                    v = max(v, d)
                elif or_m == "probor":
                    v = _probor(v, d)
                else:
                    raise ValueError(f"unknown or_method {or_m!r}")
        else:
            raise ValueError(f"rule {r}: connection must be 1 (AND) or 2 (OR), got {conn}")
        out[r] = float(getattr(rule, "weight", 1.0)) * v
    return out


def aggregate(fis: object, x: Sequence[float], output: int, ys: float | Sequence[float] | np.ndarray,
              w: np.ndarray | None = None) -> np.ndarray:
    """Mamdani aggregated output fuzzy set of output ``output`` (0-based) at points ``ys``.

    Each rule with a nonzero consequent k for this output contributes imp(w, mu_k(y))
    (imp = min or prod; NOT consequents use 1 - mu_|k|); contributions are combined with
    max, sum (not clipped to 1, as MATLAB's sum) or probor.  ``w`` may pass precomputed
    firing strengths.
    """
    if w is None:
        w = firing(fis, x)
    imp = _method(fis, "imp_method", "min")
    agg = _method(fis, "agg_method", "max")
    yv = np.asarray(ys, dtype=float)
    shape = yv.shape
    yv = yv.reshape(-1)
    var = fis.outputs[output]
    out = np.zeros_like(yv)
    for r, rule in enumerate(fis.rules):
        k = int(rule.consequent[output])
        if k == 0:
            continue
        m = var.mfs[abs(k) - 1]
        mu = mf(m.type, m.params, yv)
        if k < 0:
            mu = 1.0 - mu
        if imp == "min":
            part = np.minimum(w[r], mu)
        elif imp == "prod":
            part = w[r] * mu
        else:
            raise ValueError(f"unknown imp_method {imp!r}")
        if agg == "max":
            out = np.maximum(out, part)
        elif agg == "sum":
            out = out + part
        elif agg == "probor":
            out = out + part - out * part
        else:
            raise ValueError(f"unknown agg_method {agg!r}")
    return out.reshape(shape)


def _fires(fis: object, w: np.ndarray, output: int) -> bool:
    return any(int(rule.consequent[output]) != 0 and w[r] > 0 for r, rule in enumerate(fis.rules))


# ---------------------------------------------------------------------------------------
# Sugeno
# ---------------------------------------------------------------------------------------


def _sugeno(fis: object, x: Sequence[float], linear_inputs: str) -> np.ndarray:
    w = firing(fis, x)
    if linear_inputs == "clipped":
        xs = _clip_inputs(fis, x)
    elif linear_inputs == "raw":
        xs = [float(v) for v in np.asarray(x, dtype=float).reshape(-1)]
    else:
        raise ValueError("linear_inputs must be 'clipped' or 'raw'")
    method = _method(fis, "defuzz_method", "wtaver")
    out = np.full(len(fis.outputs), np.nan)
    for o, var in enumerate(fis.outputs):
        num, den = [], []
        for r, rule in enumerate(fis.rules):
            k = int(rule.consequent[o])
            if k == 0:
                continue
            if k < 0:
                raise ValueError("NOT consequents are not defined for Sugeno outputs")
            m = var.mfs[k - 1]
            num.append(w[r] * sugeno_level(m.type, m.params, xs))
            den.append(w[r])
        total_w = math.fsum(den)
        if not total_w > 0:
            continue
        if method == "wtaver":
            out[o] = math.fsum(num) / total_w
        elif method == "wtsum":
            out[o] = math.fsum(num)
        else:
            raise ValueError(f"unknown Sugeno defuzz_method {method!r}")
    return out


# ---------------------------------------------------------------------------------------
# Continuous-limit Mamdani defuzzification
# ---------------------------------------------------------------------------------------


def _structural_points(t: str, p: list[float]) -> list[float]:
    """Points where an MF may jump or kink, and the centres of smooth peaks."""
    if t in ("trimf", "trapmf", "linsmf", "linzmf"):
        return list(p)
    if t in ("smf", "zmf"):
        return [p[0], p[1], 0.5 * (p[0] + p[1])]
    if t == "pimf":
        return [p[0], p[1], 0.5 * (p[0] + p[1]), p[2], p[3], 0.5 * (p[2] + p[3])]
    if t in ("gaussmf", "sigmf"):
        return [p[1]]
    if t == "gbellmf":
        return [p[2]]
    if t in ("gauss2mf", "dsigmf", "psigmf"):
        return [p[1], p[3]]
    return []


def _level_points(t: str, p: list[float], level: float) -> list[float]:
    """Points y with mu(y) == level (where imp = min clips the MF at ``level``)."""
    if not 0.0 < level < 1.0:
        return []
    lv = level
    if t == "trimf":
        return [p[0] + lv * (p[1] - p[0]), p[2] - lv * (p[2] - p[1])]
    if t == "trapmf":
        return [p[0] + lv * (p[1] - p[0]), p[3] - lv * (p[3] - p[2])]
    if t == "linsmf":
        return [p[0] + lv * (p[1] - p[0])]
    if t == "linzmf":
        return [p[1] - lv * (p[1] - p[0])]
    if t in ("smf", "zmf", "pimf"):
        pts = []
        for a, b, rising in ((p[0], p[1], t != "zmf"), (p[-2], p[-1], t == "zmf")):
            if t == "pimf" and not rising:
                a, b = p[2], p[3]
            d = b - a
            if d <= 0:
                continue
            s = lv if rising else 1.0 - lv   # solve smf(y) = s on [a, b]
            y = a + d * math.sqrt(s / 2.0) if s <= 0.5 else b - d * math.sqrt((1.0 - s) / 2.0)
            pts.append(y)
        return pts
    if t == "gaussmf":
        r = abs(p[0]) * math.sqrt(-2.0 * math.log(lv))
        return [p[1] - r, p[1] + r]
    if t == "gauss2mf":
        q = math.sqrt(-2.0 * math.log(lv))
        return [p[1] - abs(p[0]) * q, p[3] + abs(p[2]) * q]
    if t == "gbellmf":
        if p[1] == 0:
            return []
        r = abs(p[0]) * (1.0 / lv - 1.0) ** (1.0 / (2.0 * p[1]))
        return [p[2] - r, p[2] + r]
    if t == "sigmf":
        if p[0] == 0:
            return []
        return [p[1] - math.log(1.0 / lv - 1.0) / p[0]]
    return []


def _parts(fis: object, output: int, w: np.ndarray) -> list[tuple[Callable[[np.ndarray], np.ndarray], float]]:
    """The implied sets of output ``output`` that can be nonzero, as (mu, level): mu the
    consequent MF as a function of y (``1 - mu`` for a NOT consequent), level its rule's
    firing strength."""
    out = []
    for r, rule in enumerate(fis.rules):
        k = int(rule.consequent[output])
        if k == 0 or not float(w[r]) > 0.0:
            continue
        m = fis.outputs[output].mfs[abs(k) - 1]

        def mu(ys: np.ndarray, m=m, k=k) -> np.ndarray:
            v = mf(m.type, m.params, ys)
            return 1.0 - v if k < 0 else v

        out.append((mu, float(w[r])))
    return out


def _root(f: Callable[[float], float], a: float, b: float) -> float:
    """A sign change of ``f`` between ``a`` (f(a) > 0) and ``b`` (f(b) < 0), bisected to
    rounding (the point of a jump, where f jumps across zero)."""
    for _ in range(200):
        mid = 0.5 * (a + b)
        if mid in (a, b):
            break
        v = f(mid)
        if v == 0.0:
            return mid
        if v > 0.0:
            a = mid
        else:
            b = mid
    return 0.5 * (a + b)


def _kink_points(fis: object, output: int, w: np.ndarray, grid: np.ndarray) -> list[float]:
    """Points where g has a kink that no closed form lists, found on ``grid``: where an
    implied set crosses its clip level (imp = min; dsigmf, psigmf and a check on the
    closed forms) and, for max aggregation, where the set on top changes (two sets
    crossing, or one crossing another's clip level).  Each sign change between two grid
    points is bisected to rounding; two crossings inside one grid cell are missed."""
    imp = _method(fis, "imp_method", "min")
    agg = _method(fis, "agg_method", "max")
    parts = _parts(fis, output, w)
    pts: list[float] = []
    vals = []
    for mu, lv in parts:
        m = mu(grid)
        if imp == "min":
            d = m - lv
            for i in np.flatnonzero(d[:-1] * d[1:] < 0.0):
                s = 1.0 if d[i] > 0 else -1.0
                pts.append(_root(lambda y, mu=mu, lv=lv, s=s: s * (float(mu(np.array([y]))[0]) - lv),
                                 float(grid[i]), float(grid[i + 1])))
            vals.append(np.minimum(m, lv))
        else:
            vals.append(lv * m)
    if agg == "max" and len(parts) > 1:
        v = np.array(vals)
        top = np.where(v.max(axis=0) > 0.0, v.argmax(axis=0), -1)
        change = np.flatnonzero((top[:-1] != top[1:]) & (top[:-1] >= 0) & (top[1:] >= 0))
        for i in change:
            p, q = int(top[i]), int(top[i + 1])

            def part(y: float, j: int) -> float:
                mu, lv = parts[j]
                m = float(mu(np.array([y]))[0])
                return min(m, lv) if imp == "min" else lv * m

            pts.append(_root(lambda y, p=p, q=q: part(y, p) - part(y, q),
                             float(grid[i]), float(grid[i + 1])))
    return pts


def _nodes(fis: object, output: int, w: np.ndarray, n: int) -> np.ndarray:
    lo, hi = (float(r) for r in fis.outputs[output].range)
    imp = _method(fis, "imp_method", "min")
    extra: list[float] = []
    for r, rule in enumerate(fis.rules):
        k = int(rule.consequent[output])
        if k == 0:
            continue
        m = fis.outputs[output].mfs[abs(k) - 1]
        t, p = str(m.type).lower(), [float(v) for v in m.params]
        extra += _structural_points(t, p)
        if imp == "min":
            extra += _level_points(t, p, float(w[r]) if k > 0 else 1.0 - float(w[r]))
    grid = np.linspace(lo, hi, n)
    extra += _kink_points(fis, output, w, grid)
    extra_a = np.array([e for e in extra if math.isfinite(e) and lo < e < hi], dtype=float)
    return np.union1d(grid, extra_a)


_MAX_TOL = 1e-14      # relative tolerance defining "the maximum" of the aggregate
_LOOSE_TOL = 1e-9     # relative tolerance for candidate maxima that get refined
_MAX_RUNS = 2000


def _golden_max(g: Callable[[float], float], a: float, b: float) -> tuple[float, float]:
    phi = (math.sqrt(5.0) - 1.0) / 2.0
    c, d = b - phi * (b - a), a + phi * (b - a)
    gc, gd = g(c), g(d)
    best = (c, gc) if gc >= gd else (d, gd)
    for _ in range(100):
        if gc >= gd:
            b, d, gd = d, c, gc
            c = b - phi * (b - a)
            gc = g(c)
        else:
            a, c, gc = c, d, gd
            d = a + phi * (b - a)
            gd = g(d)
        for y, v in ((c, gc), (d, gd)):
            if v > best[1]:
                best = (y, v)
        if b - a <= 4e-16 * max(1.0, abs(a), abs(b)):
            break
    return best


def _bisect_edge(g: Callable[[float], float], thr: float, below: float, above: float) -> float:
    for _ in range(200):
        mid = 0.5 * (below + above)
        if mid in (below, above):
            break
        if g(mid) >= thr:
            above = mid
        else:
            below = mid
    return above


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    idx = np.flatnonzero(mask)
    if idx.size == 0:
        return []
    cut = np.flatnonzero(np.diff(idx) > 1)
    starts = np.concatenate(([idx[0]], idx[cut + 1]))
    ends = np.concatenate((idx[cut], [idx[-1]]))
    return [(int(s), int(e)) for s, e in zip(starts, ends, strict=True)]


def _max_intervals(g1: Callable[[float], float], nodes: np.ndarray,
                   gn: np.ndarray) -> list[tuple[float, float]] | None:
    """The set where the aggregate attains its maximum, as a list of [l, r] intervals."""
    gmax0 = float(gn.max())
    if not gmax0 > 0:
        return None
    last = nodes.size - 1
    peak_y, peak_v = [], []
    for s, e in _runs(gn >= gmax0 * (1.0 - _LOOSE_TOL))[:_MAX_RUNS]:
        y, v = _golden_max(g1, float(nodes[max(s - 1, 0)]), float(nodes[min(e + 1, last)]))
        peak_y.append(y)
        peak_v.append(v)
    gmax = max([gmax0, *peak_v])
    thr = gmax - _MAX_TOL * gmax
    pts = np.concatenate((nodes, np.array(peak_y, dtype=float)))
    vals = np.concatenate((gn, np.array(peak_v, dtype=float)))
    order = np.argsort(pts, kind="stable")
    pts, vals = pts[order], vals[order]
    out = []
    for s, e in _runs(vals >= thr):
        left = float(pts[s]) if s == 0 else _bisect_edge(g1, thr, float(pts[s - 1]), float(pts[s]))
        right = float(pts[e]) if e == pts.size - 1 else _bisect_edge(g1, thr, float(pts[e + 1]),
                                                                      float(pts[e]))
        out.append((left, right))
    return out


def _from_max_set(intervals: list[tuple[float, float]], method: str, som_lom: str,
                  span: float = 0.0) -> float:
    if method == "mom":
        # READING: a maximising set of positive length (beyond 1e-6 of the range, i.e. more
        # than the width rounding gives an isolated maximum) is averaged by length; a set
        # of isolated maxima by the plain mean of its points
        lengths = np.array([r - lft for lft, r in intervals])
        mids = np.array([0.5 * (lft + r) for lft, r in intervals])
        total = float(lengths.sum())
        if total > 1e-6 * span:
            return float((lengths * mids).sum() / total)
        return float(mids.mean())
    if som_lom == "signed":
        return intervals[0][0] if method == "som" else intervals[-1][1]
    if som_lom != "magnitude":
        raise ValueError("som_lom must be 'signed' or 'magnitude'")
    if method == "som" and any(lft <= 0.0 <= r for lft, r in intervals):
        return 0.0
    ends = np.array([v for iv in intervals for v in iv])
    mag = np.abs(ends)
    return float(ends[int(np.argmin(mag))] if method == "som" else ends[int(np.argmax(mag))])


_GL2 = 0.5 / math.sqrt(3.0)   # 2-point Gauss-Legendre nodes on a cell: middle -+ _GL2 * width


def _gl_cells(g: Callable[[np.ndarray], np.ndarray], a: np.ndarray,
              h: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """2-point Gauss-Legendre nodes and values on the cells [a, a + h]: (y1, y2, g1, g2)."""
    mid = a + 0.5 * h
    y1, y2 = mid - _GL2 * h, mid + _GL2 * h
    gv = g(np.concatenate((y1, y2)))
    return y1, y2, gv[:a.size], gv[a.size:]


def _defuzz_continuous(g: Callable[[np.ndarray], np.ndarray], nodes: np.ndarray, method: str,
                       som_lom: str) -> float:
    if method in ("centroid", "bisector"):
        h = np.diff(nodes)
        y1, y2, g1, g2 = _gl_cells(g, nodes[:-1], h)
        cell = 0.5 * h * (g1 + g2)
        area = float(cell.sum())
        if not area > 0:
            return math.nan
        if method == "centroid":
            y0 = 0.5 * (nodes[0] + nodes[-1])
            return y0 + float((0.5 * h * (g1 * (y1 - y0) + g2 * (y2 - y0))).sum()) / area
        cum = np.cumsum(cell)
        half = 0.5 * area
        k = int(np.searchsorted(cum, half * (1.0 - 1e-12), side="left"))
        k = min(k, cell.size - 1)
        before = float(cum[k - 1]) if k > 0 else 0.0
        a, hk, want = float(nodes[k]), float(h[k]), half - before
        if not want > 0.0:
            return a
        if want >= float(cell[k]):
            return a + hk
        lo_t, hi_t = 0.0, hk          # the running integral inside the cell, by bisection
        for _ in range(200):
            t = 0.5 * (lo_t + hi_t)
            if t in (lo_t, hi_t):
                break
            _, _, u1, u2 = _gl_cells(g, np.array([a]), np.array([t]))
            if 0.5 * t * float(u1[0] + u2[0]) < want:
                lo_t = t
            else:
                hi_t = t
        return a + 0.5 * (lo_t + hi_t)
    if method in ("mom", "som", "lom"):
        intervals = _max_intervals(lambda y: float(g(np.array([y]))[0]), nodes, g(nodes))
        if intervals is None:
            return math.nan
        return _from_max_set(intervals, method, som_lom, float(nodes[-1] - nodes[0]))
    raise ValueError(f"unknown Mamdani defuzz_method {method!r}")


def _mamdani_exact(fis: object, x: Sequence[float], n: int, som_lom: str) -> np.ndarray:
    w = firing(fis, x)
    method = _method(fis, "defuzz_method", "centroid")
    out = np.full(len(fis.outputs), np.nan)
    for o in range(len(fis.outputs)):
        if not _fires(fis, w, o):
            continue
        g = _agg_closure(fis, x, o, w)
        out[o] = _defuzz_continuous(g, _nodes(fis, o, w, n), method, som_lom)
    return out


def _agg_closure(fis: object, x: Sequence[float], output: int,
                 w: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
    def g(ys: np.ndarray) -> np.ndarray:
        return aggregate(fis, x, output, ys, w=w)

    return g


def evaluate_exactish(fis: object, x: Sequence[float], n: int = 2_000_001, *, som_lom: str = "signed",
                      linear_inputs: str = "clipped",
                      error_estimate: bool = False) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """Outputs of ``fis`` at the input vector ``x`` in the continuous limit (one per output).

    Sugeno: wtaver = sum(w z) / sum(w), wtsum = sum(w z), over the rules whose consequent
    for that output is nonzero.  READING: MATLAB's evalfis computes z from the input
    vector it is given and does not clip (evalfisOptions only warns that out-of-range
    inputs give "unexpected firing strengths"); this project clips inputs before
    fuzzification, so by default z uses the *clipped* inputs too
    (``linear_inputs="clipped"``); pass ``"raw"`` to use the values as given.

    Mamdani: the aggregated set g on [lo, hi] is integrated on a node set made of a
    uniform grid of ``n`` points plus every "structural" point of every consequent MF
    that can fire (the MF parameters where piecewise MFs jump or kink, smf/zmf/pimf
    midpoints, the centres of smooth MFs) plus, for imp = min, the points where each
    consequent MF crosses its rule's clipping level (closed forms, and numerically:
    sign changes of mu - level between grid points, bisected), plus, for max
    aggregation, the points where the implied set on top changes (two sets crossing,
    or one crossing another's level: sign changes between grid points, bisected).
    Every jump of g lies at a node, because the MFs only jump at their parameters and
    min/max/sum/probor/prod of functions that are continuous on a cell are continuous
    there; every kink lies at a node too, except where two kinks fall inside one grid
    cell with no sign change at its ends (a near-tangent crossing).

    centroid: composite 2-point Gauss-Legendre rule on the cells (the rule never
        evaluates g at a node, so point values at vertical edges do not matter, as for
        the exact integral).  Error bound: on a cell of width h_k on which g is C^4 the
        error is at most M4 h_k^5 / 4320; on a cell with a kink no node lists (the
        near-tangent case above) at most L h_k^2 / 2, with L a Lipschitz constant of g.
        With h = (hi - lo) / (n - 1) and K such cells::

            |dA| <= (hi - lo) M4 h^4 / 4320 + K L h^2 / 2

        and the same with M4 -> M4 R + 4 M3, L -> L R + max g for the first moment taken
        about the range middle (R = (hi - lo) / 2), so
        |d centroid| <= (|dM| + R |dA|) / A.  With n = 100_001 the first term is below
        1e-20 (hi - lo)^5 M4; measured over the generated systems of
        tests/test_fuzzy_differential.py, n = 100_001 and n = 2_000_001 agree to 1e-15
        of the range, and the engine's exact centroid agrees to 1e-14.
    bisector: the smallest y with F(y) = A / 2 (F = running integral; READING: if A / 2
        falls on a flat zero gap the left end of the gap is returned, as MATLAB's
        "first sample where the running sum reaches half" does), from the running cell
        integrals and, inside the crossing cell, bisection on the 2-point rule over
        [cell start, y]; error about |dF| / g(y*) with |dF| bounded like |dA| above
        (n = 100_001 and n = 2_000_001 agree to 1.1e-11 of the range over the same
        systems).
    mom, som, lom: the maximum set S = {y : g(y) >= max g (1 - 1e-14)} is found on the
        nodes; every candidate run (nodes within 1e-9 of the maximum) is refined by a
        golden-section search, and every boundary of S is located by bisection to
        machine precision.  som = inf S, lom = sup S (``som_lom="signed"``, the
        documented "smallest/largest value"); mom = mean of S, i.e. the measure-weighted
        mean of its intervals (midpoint of a single plateau, mean of the points if S
        has measure zero).  Accuracy: exact up to the 1e-14 tolerance for plateaus and
        vertical edges; for a smooth peak of curvature c the argmax is fixed to about
        sqrt(2e-14 / c).  ``som_lom="magnitude"`` picks the element of S with the
        smallest / largest |y| instead (what MATLAB's defuzz.m appears to do, see
        :func:`defuzz_samples`).

    Where no rule with a nonzero consequent fires for an output, or its aggregate has
    zero area, the output is nan.  With ``error_estimate=True`` the function also
    returns |value(n) - value((n - 1) // 2 + 1)| / 3 per output (for the centroid and
    the bisector a Richardson estimate as if the rule were O(h^2), an overestimate for
    the O(h^4) Gauss rule; plain difference for mom/som/lom).
    """
    if _kind(fis) == "sugeno":
        values = _sugeno(fis, x, linear_inputs)
        return (values, np.zeros_like(values)) if error_estimate else values
    if _kind(fis) != "mamdani":
        raise ValueError(f"unknown FIS type {_kind(fis)!r}")
    values = _mamdani_exact(fis, x, n, som_lom)
    if not error_estimate:
        return values
    coarse = _mamdani_exact(fis, x, (n - 1) // 2 + 1, som_lom)
    scale = 1.0 / 3.0 if _method(fis, "defuzz_method", "centroid") in ("centroid", "bisector") else 1.0
    return values, np.abs(values - coarse) * scale


# ---------------------------------------------------------------------------------------
# MATLAB's sampled defuzzification
# ---------------------------------------------------------------------------------------


def defuzz_samples(ys: np.ndarray, g: np.ndarray, method: str, *, som_lom: str = "signed") -> float:
    """Defuzzify sampled values the way MATLAB's discrete defuzzification does.

    centroid = sum(y g) / sum(g); bisector = the first sample y_k at which the running
    sum of g reaches half the total; mom = mean of the samples where g equals its
    maximum exactly; som / lom = first / last such sample.  Returns nan if sum(g) == 0.

    READING: ``som_lom="signed"`` follows the documentation ("smallest / largest value
    for which the output fuzzy set is maximum").  A MATLAB Answers thread (368956,
    "function defuzz with the 'mom' option") reports defuzz(-1:0.5:1,
    [0.1 0.8 0.8 0.8 0.1]) giving som = 0, lom = -0.5, mom = 0, i.e. som/lom chosen by
    smallest/largest *magnitude* (first one on ties); ``som_lom="magnitude"``
    reproduces that.  The two agree when the output range does not contain negative
    values.  Which of the two evalfis uses is not documented.

    Exact ties are fragile under sampling: when half the area is reached exactly at the
    start of a zero gap (e.g. two mirror-image sets), the sampled bisector may land on
    either side of the gap depending on rounding; the continuous reading in
    :func:`evaluate_exactish` is the left end of the gap.
    """
    ys = np.asarray(ys, dtype=float)
    g = np.asarray(g, dtype=float)
    running = np.cumsum(g)          # sequential sums, as a left-to-right loop makes them
    total = float(running[-1])
    if not total > 0:
        return math.nan
    if method == "centroid":
        return float((ys * g).sum() / total)
    if method == "bisector":
        k = int(np.flatnonzero(running >= total / 2.0)[0])
        return float(ys[k])
    at_max = ys[g == g.max()]
    if method == "mom":
        return float(at_max.mean())
    if method not in ("som", "lom"):
        raise ValueError(f"unknown Mamdani defuzz_method {method!r}")
    if som_lom == "signed":
        return float(at_max[0] if method == "som" else at_max[-1])
    if som_lom != "magnitude":
        raise ValueError("som_lom must be 'signed' or 'magnitude'")
    mag = np.abs(at_max)
    return float(at_max[int(np.argmin(mag))] if method == "som" else at_max[int(np.argmax(mag))])


def evaluate_matlab101(fis: object, x: Sequence[float], n_points: int = 101, *, som_lom: str = "signed",
                       linear_inputs: str = "clipped", no_fire: str = "nan") -> np.ndarray:
    """Outputs as MATLAB's evalfis computes them with ``NumSamplePoints = n_points``.

    Mamdani: the aggregate is sampled on linspace(lo, hi, n_points) and defuzzified by
    :func:`defuzz_samples`.  Sugeno: same as :func:`evaluate_exactish` (no sampling).
    Where no rule fires for an output, or the sampled area is zero, the output is nan
    (``no_fire="nan"``) or the middle of the output range (``no_fire="midpoint"``, what
    the evalfis documentation says MATLAB returns).
    """
    if no_fire not in ("nan", "midpoint"):
        raise ValueError("no_fire must be 'nan' or 'midpoint'")
    if _kind(fis) == "sugeno":
        out = _sugeno(fis, x, linear_inputs)
    elif _kind(fis) == "mamdani":
        w = firing(fis, x)
        method = _method(fis, "defuzz_method", "centroid")
        out = np.full(len(fis.outputs), np.nan)
        for o, var in enumerate(fis.outputs):
            if not _fires(fis, w, o):
                continue
            lo, hi = (float(r) for r in var.range)
            ys = np.linspace(lo, hi, int(n_points))
            out[o] = defuzz_samples(ys, aggregate(fis, x, o, ys, w=w), method, som_lom=som_lom)
    else:
        raise ValueError(f"unknown FIS type {_kind(fis)!r}")
    if no_fire == "midpoint":
        for o, var in enumerate(fis.outputs):
            if math.isnan(out[o]):
                out[o] = 0.5 * (float(var.range[0]) + float(var.range[1]))
    return out


# ---------------------------------------------------------------------------------------
# Minimal .fis reader (for the fixtures and the self-check; independent of the engine)
# ---------------------------------------------------------------------------------------

_MF_LINE = re.compile(r"MF\d+\s*=\s*'([^']*)'\s*:\s*'([^']*)'\s*,\s*\[([^\]]*)\]")


def _fis_value(v: str) -> str:
    v = v.strip()
    return v[1:-1] if len(v) >= 2 and v[0] == v[-1] == "'" else v


def parse_fis_text(text: str) -> SimpleNamespace:
    """Parse MATLAB .fis text into a duck-typed system (SimpleNamespace objects)."""
    sections: dict[str, list[str]] = {}
    current = None
    for raw in text.splitlines():
        line = raw.split("%", 1)[0].strip()
        if not line:
            continue
        if line.startswith("[") and line.endswith("]"):
            current = line[1:-1]
            sections[current] = []
        elif current is not None:
            sections[current].append(line)

    def kv(name: str) -> dict[str, str]:
        out = {}
        for line in sections.get(name, []):
            if "=" in line and not line.startswith("MF"):
                key, val = line.split("=", 1)
                out[key.strip()] = _fis_value(val)
        return out

    def variable(name: str) -> SimpleNamespace:
        d = kv(name)
        lo, hi = (float(v) for v in d["Range"].strip("[]").split())
        mfs = []
        for line in sections[name]:
            m = _MF_LINE.match(line)
            if m:
                params = tuple(float(v) for v in m.group(3).replace(",", " ").split())
                mfs.append(SimpleNamespace(name=m.group(1), type=m.group(2), params=params))
        return SimpleNamespace(name=d.get("Name", name), range=(lo, hi), mfs=tuple(mfs))

    system = kv("System")
    n_in, n_out = int(system.get("NumInputs", 0)), int(system.get("NumOutputs", 0))
    inputs = tuple(variable(f"Input{i + 1}") for i in range(n_in))
    outputs = tuple(variable(f"Output{i + 1}") for i in range(n_out))
    rules = []
    for line in sections.get("Rules", []):
        m = re.match(r"^([-\d\s]+),([-\d\s]+)\(([^)]*)\)\s*:\s*(\d+)", line)
        if not m:
            raise ValueError(f"cannot parse rule line {line!r}")
        rules.append(SimpleNamespace(antecedent=tuple(int(v) for v in m.group(1).split()),
                                     consequent=tuple(int(v) for v in m.group(2).split()),
                                     weight=float(m.group(3)), connection=int(m.group(4))))
    kind = system.get("Type", "mamdani").lower()
    return SimpleNamespace(
        name=system.get("Name", ""), type=kind, inputs=inputs, outputs=outputs, rules=tuple(rules),
        and_method=system.get("AndMethod", "min"), or_method=system.get("OrMethod", "max"),
        imp_method=system.get("ImpMethod", "min" if kind == "mamdani" else "prod"),
        agg_method=system.get("AggMethod", "max" if kind == "mamdani" else "sum"),
        defuzz_method=system.get("DefuzzMethod", "centroid" if kind == "mamdani" else "wtaver"))


# ---------------------------------------------------------------------------------------
# Documented MATLAB examples
# ---------------------------------------------------------------------------------------

_TIPPER_FIS = """\
[System]
Name='tipper'
Type='mamdani'
Version=2.0
NumInputs=2
NumOutputs=1
NumRules=3
AndMethod='min'
OrMethod='max'
ImpMethod='min'
AggMethod='max'
DefuzzMethod='centroid'

[Input1]
Name='service'
Range=[0 10]
NumMFs=3
MF1='poor':'gaussmf',[1.5 0]
MF2='good':'gaussmf',[1.5 5]
MF3='excellent':'gaussmf',[1.5 10]

[Input2]
Name='food'
Range=[0 10]
NumMFs=2
MF1='rancid':'trapmf',[0 0 1 3]
MF2='delicious':'trapmf',[7 9 10 10]

[Output1]
Name='tip'
Range=[0 30]
NumMFs=3
MF1='cheap':'trimf',[0 5 10]
MF2='average':'trimf',[10 15 20]
MF3='generous':'trimf',[20 25 30]

[Rules]
1 1, 1 (1) : 2
2 0, 2 (1) : 1
3 2, 3 (1) : 2
"""

_DEFUZZ_TRAP_FIS = """\
[System]
Name='defuzz_trapmf_example'
Type='mamdani'
Version=2.0
NumInputs=1
NumOutputs=1
NumRules=1
AndMethod='min'
OrMethod='max'
ImpMethod='min'
AggMethod='max'
DefuzzMethod='centroid'

[Input1]
Name='in'
Range=[0 1]
NumMFs=1
MF1='all':'trapmf',[0 0 1 1]

[Output1]
Name='out'
Range=[-10 10]
NumMFs=1
MF1='trap':'trapmf',[-10 -8 -4 7]

[Rules]
1, 1 (1) : 1
"""

MATLAB_EXAMPLES: list[dict] = [
    {
        "name": "tipper",
        "source": "MATLAB evalfis reference page, https://www.mathworks.com/help/fuzzy/mamfis.evalfis.html "
                  "(examples 'Evaluate Fuzzy Inference System' and 'Evaluate FIS for Multiple Input "
                  "Combinations'); system: 'Generate MATLAB Code for Building Fuzzy Systems', "
                  "https://mathworks.com/help/fuzzy/generate-matlab-code-for-building-fuzzy-systems.html "
                  "(service gaussmf [1.5 0]/[1.5 5]/[1.5 10], food trapmf [0 0 1 3]/[7 9 10 10], "
                  "tip on [0 30]) and the three tipping rules of 'Build Fuzzy Systems at the Command Line'",
        "fis_text": _TIPPER_FIS,
        "inputs": [[2.0, 1.0], [4.0, 5.0], [7.0, 8.0]],
        "expected": [[7.0169], [14.4585], [20.3414]],
        "tolerance": 1e-4,
        "n_points": 101,
        "notes": "Printed by evalfis(fis,[2 1]) and evalfis(fis,[2 1;4 5;7 8]) with the default 101 "
                 "output samples (compare with evaluate_matlab101; the continuous centroid differs in "
                 "the 2nd-3rd decimal).  The output MF parameters (cheap trimf [0 5 10], average "
                 "[10 15 20], generous [20 25 30]) were not visible in the stored excerpt of the "
                 "generated-code page; they are the well-known tipper.fis values and reproduce all "
                 "three printed outputs to 4 decimals.  Older toolbox versions shipped tipper with food "
                 "trapmf [-2 0 1 3]/[7 9 10 12] and the old docs printed evalfis([1 2],fis) = 5.5586 "
                 "(quoted in MATLAB Answers 343909); that value is not used here.  Rules: "
                 "'1 1, 1 (1) : 2' (poor OR rancid -> cheap), '2 0, 2 (1) : 1' (good -> average), "
                 "'3 2, 3 (1) : 2' (excellent OR delicious -> generous).",
    },
    {
        "name": "tipper_old_docs",
        "source": "MATLAB Answers 343909, 'How to get an output value for a Mamdani fuzzy system using "
                  "evalfis() command', https://uk.mathworks.com/matlabcentral/answers/343909 (the question "
                  "quotes the older evalfis/tipper documentation: 'evalfis([1 2],fis) ans = 5.5586')",
        "fis_text": _TIPPER_FIS,
        "inputs": [[1.0, 2.0]],
        "expected": [[5.5586]],
        "tolerance": 1e-4,
        "n_points": 101,
        "notes": "Second-hand: a documentation sentence quoted in a forum question, from the era of "
                 "evalfis(input, fis) argument order and of the command-line-built tipper whose food MFs "
                 "were trapmf [-2 0 1 3] and [7 9 10 12].  At food = 2 both food MF versions give the "
                 "same degrees (rancid 0.5, delicious 0), so the current tipper reproduces 5.5586 too "
                 "(the R package FuzzyR, a port, prints 5.558586 for the same call).",
    },
    {
        "name": "defuzz_trapmf_centroid",
        "source": "MATLAB defuzz reference page, https://uk.mathworks.com/help/fuzzy/defuzz.html "
                  "(x = -10:0.1:10; mf = trapmf(x,[-10 -8 -4 7]); defuzz(x,mf,'centroid'))",
        "fis_text": _DEFUZZ_TRAP_FIS,
        "inputs": [[0.5]],
        "expected": [[-3.2857]],
        "tolerance": 1e-4,
        "n_points": 201,
        "notes": "The documentation example calls defuzz directly; this one-rule system (input MF is 1 "
                 "on the whole input range, so the rule fires at 1 and min implication returns the "
                 "consequent unchanged) reproduces it when evaluated with 201 output samples "
                 "(x = -10:0.1:10).  The exact centroid of trapmf [-10 -8 -4 7] is -23/7 = -3.285714..., "
                 "so evaluate_exactish agrees to the same tolerance.  Only the centroid is printed in "
                 "the documentation.",
    },
]


# ---------------------------------------------------------------------------------------
# Self-check
# ---------------------------------------------------------------------------------------


def _one_rule_fis(out_type: str, out_params: Sequence[float], *, weight: float = 1.0,
                  method: str = "centroid", imp: str = "min",
                  out_range: tuple[float, float] = (0.0, 10.0)) -> SimpleNamespace:
    var_in = SimpleNamespace(name="in", range=(0.0, 1.0),
                             mfs=(SimpleNamespace(name="all", type="trapmf", params=(0.0, 0.0, 1.0, 1.0)),))
    var_out = SimpleNamespace(name="out", range=out_range,
                              mfs=(SimpleNamespace(name="o", type=out_type, params=tuple(out_params)),))
    rule = SimpleNamespace(antecedent=(1,), consequent=(1,), weight=weight, connection=1)
    return SimpleNamespace(type="mamdani", inputs=(var_in,), outputs=(var_out,), rules=(rule,),
                           and_method="min", or_method="max", imp_method=imp, agg_method="max",
                           defuzz_method=method)


def _check(label: str, got: float, want: float, tol: float) -> None:
    ok = abs(got - want) <= tol
    print(f"{'ok  ' if ok else 'FAIL'} {label}: got {got:.10g}, want {want:.10g} (tol {tol:g})")
    if not ok:
        raise SystemExit(1)


def _self_check() -> None:
    # membership functions
    _check("trimf [4 4 8] at 4", float(mf("trimf", [4, 4, 8], 4.0)), 1.0, 0)
    _check("trimf [4 4 8] at 3.999", float(mf("trimf", [4, 4, 8], 3.999)), 0.0, 0)
    _check("trapmf [2 4 6 6] at 6", float(mf("trapmf", [2, 4, 6, 6], 6.0)), 1.0, 0)
    _check("trapmf [2 4 6 6] at 6.001", float(mf("trapmf", [2, 4, 6, 6], 6.001)), 0.0, 0)
    _check("smf [1 8] at midpoint", float(mf("smf", [1, 8], 4.5)), 0.5, 1e-15)
    _check("zmf [3 7] at midpoint", float(mf("zmf", [3, 7], 5.0)), 0.5, 1e-15)
    _check("gbellmf [2 4 6] at c+a", float(mf("gbellmf", [2, 4, 6], 8.0)), 0.5, 1e-15)
    _check("pimf [1 4 5 10] at 4.5", float(mf("pimf", [1, 4, 5, 10], 4.5)), 1.0, 0)
    _check("linsmf [4 4] at 4", float(mf("linsmf", [4, 4], 4.0)), 1.0, 0)
    _check("linzmf [4 4] at 4", float(mf("linzmf", [4, 4], 4.0)), 0.0, 0)
    _check("gauss2mf [1 3 2 5] at 4", float(mf("gauss2mf", [1, 3, 2, 5], 4.0)), 1.0, 0)

    # firing: a don't-care AND rule fires at its weight, a don't-care OR rule at 0
    sys1 = _one_rule_fis("trimf", [0, 5, 10])
    dc_and = SimpleNamespace(antecedent=(0,), consequent=(1,), weight=0.3, connection=1)
    dc_or = SimpleNamespace(antecedent=(0,), consequent=(1,), weight=0.3, connection=2)
    not_rule = SimpleNamespace(antecedent=(-1,), consequent=(1,), weight=1.0, connection=1)
    sys_dc = SimpleNamespace(**{**vars(sys1), "rules": (dc_and, dc_or, not_rule)})
    w = firing(sys_dc, [0.7])
    _check("don't-care AND rule fires at weight", float(w[0]), 0.3, 0)
    _check("don't-care OR rule fires at 0", float(w[1]), 0.0, 0)
    _check("NOT of a full MF fires at 0", float(w[2]), 0.0, 0)

    # continuous-limit defuzzification of single implied sets
    tri = _one_rule_fis("trimf", [4, 4, 8])
    _check("centroid trimf [4 4 8]", float(evaluate_exactish(tri, [0.5])[0]), 16.0 / 3.0, 1e-9)
    tri_b = _one_rule_fis("trimf", [4, 4, 8], method="bisector")
    _check("bisector trimf [4 4 8]", float(evaluate_exactish(tri_b, [0.5])[0]),
           8.0 - 2.0 * math.sqrt(2.0), 1e-9)
    trap = _one_rule_fis("trapmf", [2, 4, 6, 6])
    _check("centroid trapmf [2 4 6 6]", float(evaluate_exactish(trap, [0.5])[0]), 40.0 / 9.0, 1e-9)
    for meth, want in (("som", 4.0), ("lom", 6.0), ("mom", 5.0)):
        s = _one_rule_fis("trapmf", [2, 4, 6, 6], method=meth)
        _check(f"{meth} trapmf [2 4 6 6] plateau", float(evaluate_exactish(s, [0.5])[0]), want, 1e-12)
    for meth, want in (("som", 2.5), ("lom", 7.5), ("mom", 5.0), ("bisector", 5.0), ("centroid", 5.0)):
        s = _one_rule_fis("trimf", [0, 5, 10], weight=0.5, method=meth)
        _check(f"{meth} trimf [0 5 10] clipped at 0.5", float(evaluate_exactish(s, [0.5])[0]), want, 1e-9)
    s = _one_rule_fis("trimf", [4, 4, 8], weight=1.0, method="lom")
    _check("lom at a vertical edge (single max point)", float(evaluate_exactish(s, [0.5])[0]), 4.0, 1e-12)
    s = _one_rule_fis("gaussmf", [1.0, 3.3], method="mom", imp="prod")
    _check("mom of a smooth peak", float(evaluate_exactish(s, [0.5])[0]), 3.3, 1e-6)
    vals, est = evaluate_exactish(tri, [0.5], error_estimate=True)
    _check("error estimate is tiny", float(est[0]), 0.0, 1e-9)

    # MATLAB-style sampling
    _check("matlab101 centroid trimf [4 4 8]", float(evaluate_matlab101(tri, [0.5])[0]),
           float((np.linspace(0, 10, 101) * mf("trimf", [4, 4, 8], np.linspace(0, 10, 101))).sum()
                 / mf("trimf", [4, 4, 8], np.linspace(0, 10, 101)).sum()), 1e-12)
    x5 = np.linspace(-1, 1, 5)
    g5 = np.array([0.1, 0.8, 0.8, 0.8, 0.1])
    _check("defuzz som signed", defuzz_samples(x5, g5, "som"), -0.5, 0)
    _check("defuzz som magnitude (Answers 368956)",
           defuzz_samples(x5, g5, "som", som_lom="magnitude"), 0.0, 0)
    _check("defuzz lom magnitude (Answers 368956)",
           defuzz_samples(x5, g5, "lom", som_lom="magnitude"), -0.5, 0)

    # no rule fires -> nan
    zero = _one_rule_fis("trimf", [0, 5, 10], weight=0.0)
    _check("no rule fires -> nan", float(np.isnan(evaluate_exactish(zero, [0.5])[0])), 1.0, 0)

    # Sugeno
    sug = SimpleNamespace(
        type="sugeno",
        inputs=(SimpleNamespace(name="a", range=(0.0, 10.0),
                                mfs=(SimpleNamespace(name="lo", type="trimf", params=(0.0, 0.0, 10.0)),
                                     SimpleNamespace(name="hi", type="trimf", params=(0.0, 10.0, 10.0)))),),
        outputs=(SimpleNamespace(name="z", range=(0.0, 100.0),
                                 mfs=(SimpleNamespace(name="c", type="constant", params=(10.0,)),
                                      SimpleNamespace(name="l", type="linear", params=(2.0, 1.0)))),),
        rules=(SimpleNamespace(antecedent=(1,), consequent=(1,), weight=1.0, connection=1),
               SimpleNamespace(antecedent=(2,), consequent=(2,), weight=1.0, connection=1)),
        and_method="min", or_method="max", imp_method="prod", agg_method="sum", defuzz_method="wtaver")
    # x = 2.5: w = (0.75, 0.25), z = (10, 6) -> (7.5 + 1.5) / 1 = 9
    _check("sugeno wtaver", float(evaluate_exactish(sug, [2.5])[0]), 9.0, 1e-12)
    sug.defuzz_method = "wtsum"
    _check("sugeno wtsum", float(evaluate_matlab101(sug, [2.5])[0]), 9.0, 1e-12)
    # x = 20 is clipped to 10: w = (0, 1), z = 2*10 + 1 = 21 (clipped) or 41 (raw)
    _check("sugeno linear on clipped input", float(evaluate_exactish(sug, [20.0])[0]), 21.0, 1e-12)
    _check("sugeno linear on raw input",
           float(evaluate_exactish(sug, [20.0], linear_inputs="raw")[0]), 41.0, 1e-12)

    # documented MATLAB examples
    for ex in MATLAB_EXAMPLES:
        system = parse_fis_text(ex["fis_text"])
        for xin, want in zip(ex["inputs"], ex["expected"], strict=True):
            got = evaluate_matlab101(system, xin, n_points=ex["n_points"])
            exact = evaluate_exactish(system, xin)
            for o, wv in enumerate(want):
                label = f"{ex['name']} {xin} (matlab, {ex['n_points']} points)"
                _check(label, float(got[o]), wv, ex["tolerance"])
                print(f"     continuous limit: {float(exact[o]):.6f}")
    print("all self-checks passed")


if __name__ == "__main__":
    _self_check()
