"""One chunk of a Monte-Carlo study: the samples' perturbed plants, disturbances and
initial states, and every controller's runs on them, as a table of rows.

Every sample runs at the controller's step and at its check step.  It is ``diverged``
only when it diverged at both; a sample that diverged at one step only is
``not_converged`` (numerically unresolved: ``step_change`` is ``inf``, ``diverged_main``
/ ``diverged_check`` say which run diverged, and the metrics are those of the run that
stayed bounded); bounded at both, it is ``ok`` when IAE/ITAE changed by at most
``rtol`` (:func:`~armbench.studies.mc_stats.classify`).

:func:`run_chunk` is a pure function of its arguments: it runs in-process or on a Dask
worker alike.
"""

from __future__ import annotations

import math

import numpy as np

from ..integrators import RK4
from ..signals import Signal
from ..signals import program as P
from ..simulate import simulate_batch
from .mc_stats import classify
from .scenario import Scenario, ScenarioError
from .uncertainty import draw_arm

__all__ = ["METRIC_COLS", "metric_cols", "run_chunk", "sample_inputs"]


def metric_cols(nx: int = 4, nu: int = 2) -> list[str]:
    """The metric columns of a sample's row, for a plant of ``nx`` states, ``nu`` inputs."""
    return ([f"{m}_e{i + 1}" for m in ("IAE", "ITAE", "ISE", "ITSE") for i in range(nx)]
            + [f"peak_u{j + 1}" for j in range(nu)] + [f"effort_u{j + 1}" for j in range(nu)])


#: The metric columns for the two-link arm.
METRIC_COLS = metric_cols()


def _perturbed_disturbance(base: np.ndarray, amp, omega, phase) -> Signal:
    """The disturbance program with each input's channel scaled, sped up and shifted
    (``base`` has one channel per term: no term on every channel)."""
    prog = base.copy()
    for row in prog:
        j = int(row[P.CHANNEL])
        if int(row[P.KIND]) == P.SINE:
            row[P.B] *= omega[j]
            row[P.C] += phase[j]
        row[P.GAIN] *= amp[j]
    return Signal(tuple(tuple(float(v) for v in r) for r in prog))


def sample_inputs(sc: Scenario, unc: dict, seed: int, lo: int, hi: int):
    """Packed plant parameters ``(n, n_params)``, disturbances and initial states of
    samples lo..hi-1."""
    base = sc.plant.settings
    plant = sc.plant.build()
    nu = plant.n_u
    prog = sc.disturbance.build().scale(*(1.0,) * nu).program
    packed, dists, x0s, draws = [], [], [], []
    for i in range(lo, hi):
        params, dr, redraws = draw_arm(unc, seed, i, base, n_q=plant.n_q, n_u=nu)
        dr.plant_factors["redraws"] = float(redraws)
        packed.append(sc.plant.packed(params))
        dists.append(_perturbed_disturbance(prog, dr.amplitude, dr.omega, dr.phase))
        x0s.append(np.asarray(sc.x0) + np.asarray(dr.x0_offset))
        draws.append(dr)
    return np.array(packed), dists, np.array(x0s), draws


def run_chunk(scenario: dict, seed: int, lo: int, hi: int, steps: dict[str, float],
              check_steps: dict[str, float], rtol: float = 1e-3, atol: float = 1e-6,
              scenario_hash: str | None = None):
    """Simulate samples ``lo..hi-1`` for every controller; a pandas DataFrame, one row each.

    A pure function of its arguments (it runs in-process or on a Dask worker alike).
    With ``scenario_hash`` the scenario, and the content of every file it reads, must
    still be the one the plan was made from.
    """
    import pandas as pd

    sc = Scenario.from_dict(scenario)
    if scenario_hash is not None and sc.hash() != scenario_hash:
        raise ScenarioError("scenario: a file it reads changed during the Monte-Carlo run "
                            f"(hash {sc.hash()}, the plan's {scenario_hash}); rerun with --fresh")
    unc = dict(sc.uncertainty)
    packed, dists, x0s, draws = sample_inputs(sc, unc, seed, lo, hi)
    rows = []
    plant = sc.plant.build()
    nx, nu = 2 * plant.n_q, plant.n_u
    for c in sc.controllers:
        ctrl = c.build(plant)
        runs = [simulate_batch((plant, packed), ctrl, sc.reference.build(), dists, sc.t_final,
                               x0=x0s, integrator=RK4(hh, check=False), record_dt=sc.t_final)
                for hh in (steps[c.name], check_steps[c.name])]
        br, bc = runs
        a, b = (np.column_stack([r.metrics["IAE"], r.metrics["ITAE"]]) for r in runs)
        fine = a if steps[c.name] <= check_steps[c.name] else b
        change = np.max(np.abs(a - b) / np.maximum(np.abs(fine), atol / rtol), axis=1)
        for k in range(hi - lo):
            dm, dc = br.status[k].value == "diverged", bc.status[k].value == "diverged"
            ch = math.nan if dm and dc else (math.inf if dm or dc else float(change[k]))
            status = classify(dm, dc, ch, rtol)
            src = bc if dm and not dc else br     # the numbers of a run that stayed bounded
            rec = {"sample": lo + k, "controller": c.name, "status": status,
                   "diverged_at": float(br.diverged_at[k]), "step": steps[c.name],
                   "step_change": ch, "diverged_main": dm, "diverged_check": dc,
                   "diverged_at_check": float(bc.diverged_at[k])}
            for m in ("IAE", "ITAE", "ISE", "ITSE"):
                for i in range(nx):
                    rec[f"{m}_e{i + 1}"] = float(src.metrics[m][k, i])
            for j in range(nu):
                rec[f"peak_u{j + 1}"] = float(src.metrics["peak_u"][k, j])
                rec[f"effort_u{j + 1}"] = float(src.metrics["effort"][k, j])
            dr = draws[k]
            for p, f in dr.plant_factors.items():
                if isinstance(f, np.ndarray):       # one factor per link
                    for i, v in enumerate(f):
                        rec[f"factor_{p}_{i + 1}"] = float(v)
                else:
                    rec["redraws" if p == "redraws" else f"factor_{p}"] = f
            for j in range(nu):
                rec[f"d_amplitude{j + 1}"] = dr.amplitude[j]
                rec[f"d_omega{j + 1}"] = dr.omega[j]
                rec[f"d_phase{j + 1}"] = dr.phase[j]
            rows.append(rec)
    df = pd.DataFrame(rows)
    df["iae_pos"] = sum(df[f"IAE_e{2 * j + 1}"] for j in range(nx // 2))
    return df
