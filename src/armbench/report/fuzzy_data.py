"""What the fuzzy figures plot (control surfaces, membership functions), computed without
matplotlib.

These are the figures' only evaluations of compiled kernels.  ``armbench paper`` computes
them in the process that has the kernels loaded and hands them to the one that draws
(:mod:`armbench._preload`), which then needs no compiled code at all.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial

import numpy as np

__all__ = ["FuzzyCurves", "fuzzy_curves", "mf_curves", "paper_fuzzy", "set_axis", "surface"]

#: Points per input of a control surface.
SURFACE_POINTS = 61
#: Points along a variable's universe (2 % beyond it each side) for its sets.
SET_POINTS = 401


@dataclass(frozen=True)
class FuzzyCurves:
    """``surfaces``: ``(g0, g1, z)`` of the first two systems (first output over the first
    two inputs); ``sets``: by ``(system, variable)`` (inputs, then outputs), the
    abscissae and each set's ``(name, membership)``."""

    surfaces: tuple[tuple[np.ndarray, np.ndarray, np.ndarray], ...]
    sets: dict[tuple[int, int], tuple[np.ndarray, list[tuple[str, np.ndarray]]]]


def surface(fis, output=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The first output over a grid of the first two inputs' ranges; ``output(x)``: that
    output at the grid's points ``x (N, 2)`` (default: ``fis.evaluate``'s first column)."""
    (lo0, hi0), (lo1, hi1) = fis.inputs[0].range, fis.inputs[1].range
    g0, g1 = np.meshgrid(np.linspace(lo0, hi0, SURFACE_POINTS),
                         np.linspace(lo1, hi1, SURFACE_POINTS))
    x = np.column_stack([g0.ravel(), g1.ravel()])
    z = (fis.evaluate(x)[:, 0] if output is None else output(x)).reshape(g0.shape)
    return g0, g1, z


def set_axis(var) -> np.ndarray:
    """Where a variable's sets are drawn: its universe and 2 % beyond it each side."""
    lo, hi = var.range
    return np.linspace(lo - 0.02 * (hi - lo), hi + 0.02 * (hi - lo), SET_POINTS)


def mf_curves(var, x: np.ndarray) -> list[tuple[str, np.ndarray]]:
    """Each membership function of ``var`` at ``x`` (Sugeno output functions left out)."""
    from ..controllers.fuzzy.membership import MF_CODES, mf_value, packed_params

    out = []
    for mf in var.mfs:
        if mf.type not in MF_CODES:        # a Sugeno output function, not a set
            continue
        p = np.array(packed_params(mf.type, mf.params), dtype=float)
        code = MF_CODES[mf.type]
        out.append((mf.name, np.array([mf_value(code, p, 0, float(v)) for v in x])))
    return out


def fuzzy_curves(fuzzy_ctrl) -> FuzzyCurves:
    """Everything the fuzzy figures of ``fuzzy_ctrl`` plot."""
    systems = fuzzy_ctrl.systems
    out = getattr(fuzzy_ctrl, "system_output", None)   # the law's own inference, where it has one
    surfaces = (tuple(surface(fis, None if out is None else partial(out, k))
                      for k, fis in enumerate(systems)) if len(systems) == 2 else ())
    sets = {}
    for k, fis in enumerate(systems):
        for j, var in enumerate(fis.inputs + fis.outputs):
            x = set_axis(var)
            sets[k, j] = (x, mf_curves(var, x))
    return FuzzyCurves(surfaces, sets)


def paper_fuzzy(st):
    """The paper study's fuzzy controller (the one playing the paper's), built; ``None``
    where none plays it."""
    name = st.roles.get("fuzzy")
    for c in st.scenario.controllers:
        if c.name == name:
            return c.build()
    return None
