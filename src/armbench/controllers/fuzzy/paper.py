"""The paper's fuzzy gain scheduler: Tables I and II and armbench's membership functions.

The paper shows its membership functions only as figures (Figs. 2-3).  armbench uses
five evenly spaced triangles per variable, labelled VS, S, M, H, VH from the low end
of the universe to the high end, the outer two centred on the universe's ends so
that (with inputs clipped to the universe) they act as shoulders.  The universes are
arguments; :data:`DEFAULT_DESIGN` holds the defaults, chosen and justified in
``docs/fuzzy.md``.  Tables are read row = first input's label, column = second's.
"""

from __future__ import annotations

from dataclasses import dataclass

from .mamdani import FIS, MF, Rule, Variable

__all__ = ["DEFAULT_DESIGN", "LABELS", "TABLE_I", "TABLE_II", "FuzzyDesign", "paper_systems",
           "even_triangles"]

LABELS = ("VS", "S", "M", "H", "VH")

#: Table I: output 1 (K1) from input 1 (q1, rows) and input 2 (q1dot, columns).
TABLE_I = (
    ("VS", "S", "M", "H", "VH"),
    ("VS", "S", "M", "H", "VH"),
    ("S", "S", "M", "H", "VH"),
    ("S", "M", "H", "H", "VH"),
    ("M", "M", "H", "VH", "VH"),
)
#: Table II: output 2 (K3) from input 3 (q2, rows) and input 4 (q2dot, columns).
TABLE_II = (
    ("VS", "M", "S", "M", "VH"),
    ("S", "H", "M", "VS", "S"),
    ("VS", "S", "S", "VS", "M"),
    ("S", "M", "H", "H", "VS"),
    ("H", "M", "VH", "VH", "VH"),
)


def even_triangles(lo: float, hi: float, labels=LABELS) -> tuple[MF, ...]:
    """Evenly spaced triangles over ``[lo, hi]``, the outer two centred on the ends."""
    n = len(labels)
    step = (hi - lo) / (n - 1)
    return tuple(MF(lab, "trimf", (lo + (i - 1) * step, lo + i * step, lo + (i + 1) * step))
                 for i, lab in enumerate(labels))


@dataclass(frozen=True)
class FuzzyDesign:
    """Universes of the scheduler: ``q`` in rad, ``qdot`` in rad/s, gains in N*m/rad."""

    q_range: tuple[float, float] = (-1.5, 1.5)
    qdot_range: tuple[float, float] = (-300.0, 300.0)
    k1_range: tuple[float, float] = (1500.0, 2500.0)
    k3_range: tuple[float, float] = (1500.0, 2500.0)


DEFAULT_DESIGN = FuzzyDesign()


def _system(name: str, table, in_names, out_name, q_range, qdot_range, k_range, **opts) -> FIS:
    idx = {lab: i + 1 for i, lab in enumerate(LABELS)}
    rules = tuple(Rule((r + 1, c + 1), (idx[table[r][c]],))
                  for r in range(5) for c in range(5))
    return FIS(name,
               (Variable(in_names[0], q_range, even_triangles(*q_range)),
                Variable(in_names[1], qdot_range, even_triangles(*qdot_range))),
               (Variable(out_name, k_range, even_triangles(*k_range)),),
               rules, **opts)


def paper_systems(design: FuzzyDesign = DEFAULT_DESIGN, **opts) -> tuple[FIS, FIS]:
    """The two Mamdani systems: K1 from (q1, q1dot) by Table I, K3 from (q2, q2dot) by Table II."""
    k1 = _system("K1_scheduler", TABLE_I, ("q1", "q1dot"), "K1", design.q_range,
                 design.qdot_range, design.k1_range, **opts)
    k3 = _system("K3_scheduler", TABLE_II, ("q2", "q2dot"), "K3", design.q_range,
                 design.qdot_range, design.k3_range, **opts)
    return k1, k3


def shipped_fis_paths() -> tuple[str, str]:
    """Paths of the .fis files of the default schedulers shipped with armbench."""
    from importlib import resources

    base = resources.files("armbench.controllers.fuzzy") / "data"
    return (str(base / "K1_scheduler.fis"), str(base / "K3_scheduler.fis"))
