"""Parameter and scenario uncertainty: declared distributions, paired draws.

A scenario's ``[uncertainty]`` table maps a quantity to a distribution::

    p1 = { dist = "uniform", rel = 0.2 }     # factor uniform on [0.8, 1.2]
    fv = { dist = "normal", rel = 0.1 }      # factor ~ N(1, 0.1) (fv1 and fv2 together)
    fc1 = { dist = "lognormal", sigma = 0.2 } # factor ~ exp(N(0, 0.2))
    disturbance_amplitude = { dist = "uniform", rel = 0.2 }
    disturbance_omega = { dist = "uniform", rel = 0.1 }
    disturbance_phase = { dist = "uniform", abs = 3.14159 }   # added, rad
    x0 = { dist = "normal", abs = 0.05 }     # added to every state component

Factors multiply the nominal value; ``abs`` spreads are added.  Draws come from one
``numpy.random.Generator`` seeded per sample (``SeedSequence(seed).spawn``), so
sample ``i`` is the same arm and disturbance for every controller and every chunking.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..config import ScenarioError, number

__all__ = ["QUANTITIES", "Draws", "default_uncertainty", "draw", "draw_arm", "quantities",
           "resolve_uncertainty"]

_SIGNALS = ("disturbance_amplitude", "disturbance_omega", "disturbance_phase", "x0")
_DISTS = {"uniform": ("rel", "abs"), "normal": ("rel", "abs"), "lognormal": ("sigma",)}


def _two_link():
    from ..plants.two_link import TwoLinkSettings

    return TwoLinkSettings()


def quantities(plant_settings=None) -> tuple[str, ...]:
    """The quantities an ``[uncertainty]`` table may name for a plant's settings, in the
    order they are drawn: the plant's (its ``UNCERTAIN`` and ``GROUPS``), then the
    disturbance's and the initial state's."""
    s = plant_settings if plant_settings is not None else _two_link()
    return tuple(getattr(s, "UNCERTAIN", ())) + tuple(getattr(s, "GROUPS", {})) + _SIGNALS


#: The quantities of the two-link arm.
QUANTITIES = quantities()


def default_uncertainty(plant_settings=None, rel: float = 0.2) -> dict:
    """Every parameter of the plant uniform within ``+-rel`` (grouped ones together)."""
    s = plant_settings if plant_settings is not None else _two_link()
    groups = dict(getattr(s, "GROUPS", {}))
    grouped = {p for members in groups.values() for p in members}
    names = [q for q in getattr(s, "UNCERTAIN", ()) if q not in grouped] + list(groups)
    return {q: {"dist": "uniform", "rel": rel} for q in names}


def resolve_uncertainty(d: Any, plant_settings=None, n_q: int = 2, n_u: int = 2) -> dict:
    """Validate an ``[uncertainty]`` table; returns it with every spread explicit."""
    if not isinstance(d, dict):
        raise ScenarioError("uncertainty: must be a table")
    allowed_q = quantities(plant_settings)
    out = {}
    for q, spec in d.items():
        key = f"uncertainty.{q}"
        if q not in allowed_q:
            raise ScenarioError(f"{key}: unknown quantity (allowed: {', '.join(allowed_q)})")
        if not isinstance(spec, dict):
            raise ScenarioError(f"{key}: must be a table like {{ dist = \"uniform\", rel = 0.1 }}")
        dist = spec.get("dist")
        if not isinstance(dist, str) or dist not in _DISTS:
            raise ScenarioError(f"{key}.dist: must be one of {', '.join(_DISTS)}, got {dist!r}")
        allowed = _DISTS[dist]
        for k in spec:
            if k not in ("dist", *allowed):
                raise ScenarioError(f"{key}.{k}: unknown key for dist {dist!r} "
                                    f"(allowed: {', '.join(allowed)})")
        spreads = [k for k in allowed if k in spec]
        if len(spreads) != 1:
            raise ScenarioError(f"{key}: give exactly one of {', '.join(allowed)}")
        s = spreads[0]
        hi = 0.99 if (dist == "uniform" and s == "rel") else None
        val = number(f"{key}.{s}", spec[s], lo=0.0, hi=hi)
        if s == "abs" and q not in ("disturbance_phase", "x0"):
            raise ScenarioError(f"{key}.abs: {q} takes a relative spread (rel) or lognormal sigma")
        if s != "abs" and q in ("disturbance_phase", "x0"):
            raise ScenarioError(f"{key}: {q} takes an absolute spread (abs)")
        out[q] = {"dist": dist, s: val}
    return out


@dataclass(frozen=True)
class Draws:
    """One sample's perturbations: plant factors, disturbance factors, offsets."""

    plant_factors: dict[str, Any]
    amplitude: tuple[float, ...]
    omega: tuple[float, ...]
    phase: tuple[float, ...]
    x0_offset: tuple[float, ...]


def _one(rng: np.random.Generator, spec: dict, size: int) -> np.ndarray:
    dist = spec["dist"]
    if dist == "uniform":
        if "rel" in spec:
            return 1.0 + rng.uniform(-spec["rel"], spec["rel"], size)
        return rng.uniform(-spec["abs"], spec["abs"], size)
    if dist == "normal":
        if "rel" in spec:
            return 1.0 + rng.normal(0.0, spec["rel"], size)
        return rng.normal(0.0, spec["abs"], size)
    return np.exp(rng.normal(0.0, spec["sigma"], size))


def draw(unc: dict, seed: int, index: int, attempt: int = 0, plant_settings=None,
         n_q: int = 2, n_u: int = 2) -> Draws:
    """The perturbations of sample ``index`` for base ``seed`` (independent of chunking).

    ``attempt > 0`` gives the redraws used by :func:`draw_arm`.
    """
    ps = plant_settings if plant_settings is not None else _two_link()
    key = [seed, index] if attempt == 0 else [seed, index, attempt]
    rng = np.random.default_rng(np.random.SeedSequence(key))
    own = tuple(getattr(ps, "UNCERTAIN", ()))
    groups = dict(getattr(ps, "GROUPS", {}))
    factors: dict[str, Any] = {p: 1.0 for p in own}
    amp = om = (1.0,) * n_u
    ph = (0.0,) * n_u
    x0 = (0.0,) * (2 * n_q)
    # a fixed order, so adding a quantity never changes the draws of the others' order
    for q in quantities(ps):
        if q not in unc:
            continue
        spec = unc[q]
        if q in own:
            size = ps.uncertain_size(q)
            v = _one(rng, spec, size)
            factors[q] = float(v[0]) if size == 1 else v
        elif q in groups:
            v = float(_one(rng, spec, 1)[0])
            for p in groups[q]:
                factors[p] *= v
        elif q == "disturbance_amplitude":
            amp = tuple(float(a) for a in _one(rng, spec, n_u))
        elif q == "disturbance_omega":
            om = tuple(float(a) for a in _one(rng, spec, n_u))
        elif q == "disturbance_phase":
            ph = tuple(float(a) for a in _one(rng, spec, n_u))
        elif q == "x0":
            x0 = tuple(float(a) for a in _one(rng, spec, 2 * n_q))
    for p in getattr(ps, "NONNEGATIVE", ()):
        factors[p] = np.maximum(factors[p], 0.0) if isinstance(factors[p], np.ndarray) \
            else max(factors[p], 0.0)
    return Draws(factors, amp, om, ph, x0)


def draw_arm(unc: dict, seed: int, index: int, base, max_attempts: int = 100,
             n_q: int = 2, n_u: int = 2):
    """A physically valid perturbed plant for sample ``index``: ``(settings, draws,
    redraws)`` from the plant's settings ``base``.

    A draw that is no physical arm (for the two-link arm: an inertia matrix not
    positive definite for every ``q2``) is redrawn, deterministically, and the number
    of redraws is returned so that it can be reported: the sampled distribution is the
    declared one truncated to physical arms.
    """
    for attempt in range(max_attempts):
        dr = draw(unc, seed, index, attempt, base, n_q, n_u)
        if not hasattr(base, "perturbed"):       # a plant that declares no uncertain parameters
            return base, dr, attempt
        try:
            return base.perturbed(dr.plant_factors), dr, attempt
        except ValueError:
            continue
    raise ScenarioError(f"uncertainty: sample {index} found no physical arm in {max_attempts} "
                        "draws; narrow the distributions")
