"""One family of ``armbench compare``: its studies over several seeds, merged.

Each seed is its own Optuna study (``<folder>/seed<k>/``, resumable), started from the
controller's own design (:meth:`.spaces.Space.start_points`).  The family's design is the
best ``ok`` trial over all seeds; the seeds' bests give the spread a claim must exceed.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from .budget import Budget
from .pareto import pareto_front
from .scenario import Scenario
from .tune import check_plan, make_plan, run_tune, trials_frame, write_outputs
from .tune_results import params_of

__all__ = ["family_entry", "merge_seeds", "tune_family"]


def tune_family(sc: Scenario, name: str, budget: Budget, seeds: int, seed: int, folder: Path, *,
                jobs: int = 1, client=None, say: Callable | None = None) -> tuple[dict, object]:
    """Tune the family ``name`` with ``seeds`` studies (seeds ``seed``, ``seed + 1``, ...) in
    ``folder/seed<k>/``; returns the merged summary (:func:`merge_seeds`) and its trials
    (one table, a ``seed`` column added)."""
    say = say or (lambda *a, **k: None)
    plans = [make_plan(sc, name, budget, "tpe", True, seed + k) for k in range(seeds)]
    sums, frames = [], []
    for k, plan in enumerate(plans):
        d = folder / f"seed{k}"
        d.mkdir(parents=True, exist_ok=True)
        check_plan(d, plan)
        study = run_tune(plan, d, jobs=jobs, client=client,
                         on_trial=lambda n, t, k=k: say(f"tuning {name} (seed {k})", n, t))
        sums.append(write_outputs(study, plan, d, figures=False))
        frames.append(trials_frame(study, plan).assign(seed=plan.seed))
    dim = len(plans[0].space().params)
    return merge_seeds(sums, frames, budget, dim), frames


def merge_seeds(sums: list[dict], frames: list, budget: Budget, dim: int) -> dict:
    """The family over its seeds' summaries: ``best`` (the best ``ok`` trial of any seed,
    with its ``seed``), ``seeds`` (each seed's best), ``default`` (the design's own trial),
    ``at_bound``, the Pareto front of every seed's trials together, the counts summed."""
    import pandas as pd

    first = sums[0]
    ok = [(s["best"]["iae_pos"], k) for k, s in enumerate(sums) if s["best"] is not None]
    best = None
    at_bound: list[str] = []
    if ok:
        k = min(ok)[1]
        best = {**sums[k]["best"], "seed": sums[k]["seed"]}
        at_bound = sums[k]["at_bound"]
    statuses: dict[str, int] = {}
    for s in sums:
        for st, n in s["statuses"].items():
            statuses[st] = statuses.get(st, 0) + n
    df = pd.concat(frames, ignore_index=True)
    front = [{"IAE": float(df.loc[i, "iae_pos"]), "rms_u": float(df.loc[i, "rms_u"]),
              "peak_u": float(df.loc[i, "peak_u"]), "trial": int(df.loc[i, "number"]),
              "seed": int(df.loc[i, "seed"]), "params": params_of(df.loc[i])}
             for i in pareto_front(df)]
    return {"type": first["type"], "completed": sum(s["completed"] for s in sums),
            "statuses": statuses, "space": first["space"], "space_note": first["space_note"],
            "start_notes": first["start_notes"], "best": best, "default": first["default"],
            "seeds": [{**_seed(s), "converged": _converged(f, budget, dim)}
                      for s, f in zip(sums, frames, strict=True)],
            "seed_fronts": [s["pareto"] for s in sums],
            "at_bound": at_bound, "pareto": front, "dimension": dim,
            "rule_minimum": budget.minimum(dim),
            "below_rule": any(budget.below_rule(s["completed"], dim) for s in sums),
            "trial_wall_s": sum(s["trial_wall_s"] for s in sums)}


def _converged(df, budget: Budget, dim: int) -> bool | None:
    """Whether a seed's study met the adequacy rule (``None``: a fixed budget, no rule)."""
    if not budget.adaptive:
        return None
    done = df[df["state"] == "COMPLETE"].sort_values("number")
    return budget.converged(list(done["objective"]), dim, list(done["status"] == "ok"))


def _seed(s: dict) -> dict:
    b = s["best"]
    return {"seed": s["seed"], "iae_pos": None if b is None else b["iae_pos"],
            "trials": s["completed"], "params": None if b is None else b["params"],
            "trial": None if b is None else b["trial"]}


def family_entry(s: dict, front_max: int = 200) -> dict:
    """The family as ``compare.json`` holds it (``families.<name>``)."""
    vals = [v["iae_pos"] for v in s["seeds"] if v["iae_pos"] is not None]
    d = s["default"]
    return {"type": s["type"], "trials": s["completed"], "statuses": s["statuses"],
            "space": s["space"], "space_note": s["space_note"], "start_notes": s["start_notes"],
            "best": s["best"],
            "default": None if d is None else {"iae_pos": d["iae_pos"], "status": d["status"],
                                               "params": d["params"]},
            "seeds": s["seeds"],
            "spread": {"min": min(vals), "max": max(vals), "ok_seeds": len(vals)} if vals else None,
            "at_bound": s["at_bound"], "dimension": s["dimension"],
            "rule_minimum": s["rule_minimum"], "below_rule": s["below_rule"],
            "pareto": s["pareto"][:front_max], "trial_wall_s": s["trial_wall_s"]}
