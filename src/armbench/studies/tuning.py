"""Tuning runs for the choices the paper leaves open (MPC weights, fuzzy universes).

Each function simulates a grid on the nominal scenario and returns one row per
candidate, so the chosen default and its sensitivity can be shown together.
"""

from __future__ import annotations

import itertools

from ..controllers.fuzzy import FuzzyDesign, FuzzyGainScheduler
from ..controllers.mpc import MPC
from ..results import Status
from ..simulate import simulate
from .scenario import Scenario, builtin_scenario

__all__ = ["fuzzy_gain_sweep", "mpc_weight_sweep"]


def _row(r) -> dict:
    m = r.metrics
    return {"status": r.status.value, "diverged_at": r.diverged_at, "step": r.step,
            "IAE": None if m is None else m["IAE"], "ITAE": None if m is None else m["ITAE"],
            "iae_pos": None if m is None else m["IAE"][0] + m["IAE"][2]}


def _sim(sc: Scenario, ctrl):
    return simulate(sc.plant.build(), ctrl, sc.reference.build(), sc.disturbance.build(),
                    sc.t_final, x0=sc.x0, integrator=sc.integrator.build(),
                    record_dt=0.05)


def mpc_weight_sweep(q_pos=(1.0, 10.0, 100.0, 1000.0, 1.0e4, 1.0e5), q_vel=(0.0, 0.1, 1.0), r: float = 1.0,
                     model: str = "jacobian", sc: Scenario | None = None) -> list[dict]:
    """IAE of the MPC for weights ``q = (qp, qv, qp, qv)``, ``r = (r, r)`` (only q/r matters).

    The default is the candidate with the smallest IAE(e1) + IAE(e3) among those that
    are bounded and converged.
    """
    sc = sc if sc is not None else builtin_scenario("paper")
    rows = []
    for qp, qv in itertools.product(q_pos, q_vel):
        res = _sim(sc, MPC(model=model, q=(qp, qv, qp, qv), r=(r, r), plant=sc.plant.build()))
        rows.append({"q_pos": qp, "q_vel": qv, "r": r, **_row(res)})
    return rows


def fuzzy_gain_sweep(centres=(500.0, 1000.0, 2000.0, 4000.0, 8000.0), spreads=(0.25, 0.5, 1.0),
                     sc: Scenario | None = None, base: FuzzyDesign | None = None) -> list[dict]:
    """IAE of the fuzzy controller against the output-gain universe ``[c (1 - s/2), c (1 + s/2)]``."""
    sc = sc if sc is not None else builtin_scenario("paper")
    base = base or FuzzyDesign()
    rows = []
    for c, s in itertools.product(centres, spreads):
        k = (c * (1 - s / 2), c * (1 + s / 2))
        design = FuzzyDesign(base.q_range, base.qdot_range, k, k)
        res = _sim(sc, FuzzyGainScheduler.from_design(design))
        rows.append({"k_centre": c, "k_spread": s, "k_range": list(k), **_row(res)})
    return rows


def best(rows: list[dict]) -> dict | None:
    """The candidate with the smallest IAE(e1) + IAE(e3): among the converged ones if any,
    else among the bounded ones."""
    ok = [r for r in rows if r["status"] == Status.OK.value]
    if not ok:
        ok = [r for r in rows if r["status"] != Status.DIVERGED.value]
    return min(ok, key=lambda r: r["iae_pos"]) if ok else None
