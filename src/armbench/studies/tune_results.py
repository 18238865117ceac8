"""The tables of a tune: one row per trial, the best ``ok`` trial, the Pareto front and
the summary written to ``tune.json``."""

from __future__ import annotations

import math

import numpy as np

from ..results import Status
from .pareto import pareto_front

__all__ = ["best_row", "params_of", "summary", "trials_frame"]


def trials_frame(study, plan):
    """The trial table: one row per trial (number, state, objectives, status, metrics,
    ``design`` (``default``, ``extra<k>`` for the start points, else empty), parameters
    ``param.<name>``)."""
    import pandas as pd

    rows = []
    for t in study.get_trials(deepcopy=False):
        a = t.user_attrs
        row = {"number": t.number, "state": t.state.name, "status": a.get("status"),
               "objective": t.values[0] if t.values else math.nan,
               "iae_pos": a.get("iae_pos"), "itae_pos": a.get("itae_pos"),
               "rms_u": a.get("rms_u"), "peak_u": a.get("peak_u"), "step": a.get("step"),
               "diverged_at": a.get("diverged_at"), "wall_s": a.get("wall_s"),
               "error": a.get("error"), "design": a.get("design")}
        for i in range(4):
            for k in ("IAE", "ITAE"):
                vals = a.get(k) or []
                row[f"{k}_e{i + 1}"] = vals[i] if i < len(vals) else None
        for k, v in t.params.items():
            row[f"param.{k}"] = v
        rows.append(row)
    df = pd.DataFrame(rows)
    for c in df.columns:
        if c not in ("state", "status", "error", "design"):
            df[c] = pd.to_numeric(df[c], errors="coerce")
    return df


def best_row(df):
    """The ``ok`` trial of least ``iae_pos`` (``None`` where no trial is ``ok``)."""
    ok = df[df["status"] == Status.OK.value]
    if ok.empty:
        return None
    return ok.loc[ok["iae_pos"].idxmin()]


def params_of(row) -> dict:
    """The parameters of a trial's row (``param.<name>`` columns), by name."""
    return {k[6:]: float(v) for k, v in row.items() if k.startswith("param.") and np.isfinite(v)}


def default_of(df) -> dict | None:
    """The trial of the controller's own design: ``trial``, ``status``, ``iae_pos``
    (``None`` where it has none), ``params``; ``None`` where the study has none."""
    rows = df[(df["design"] == "default") & (df["state"] == "COMPLETE")]
    if rows.empty:
        return None
    r = rows.iloc[0]
    iae = float(r["iae_pos"]) if np.isfinite(r["iae_pos"]) else None
    return {"trial": int(r["number"]), "status": r["status"], "iae_pos": iae,
            "params": params_of(r)}


def summary(study, plan) -> dict:
    """``best`` (params, status, IAE, ITAE, iae_pos, peak_u, rms_u), ``default`` (the
    design's own trial), ``at_bound`` (the best's parameters at a bound of the space) and
    the ``pareto`` list."""
    df = trials_frame(study, plan)
    space = plan.space()
    b = best_row(df)
    best = None
    if b is not None:
        best = {"trial": int(b["number"]), "params": params_of(b), "status": b["status"],
                "IAE": [float(b[f"IAE_e{i}"]) for i in range(1, 5) if np.isfinite(b[f"IAE_e{i}"])],
                "ITAE": [float(b[f"ITAE_e{i}"]) for i in range(1, 5)
                         if np.isfinite(b[f"ITAE_e{i}"])],
                "iae_pos": float(b["iae_pos"]), "peak_u": float(b["peak_u"]),
                "rms_u": float(b["rms_u"]), "step": float(b["step"])}
    front = [{"IAE": float(df.loc[i, "iae_pos"]), "rms_u": float(df.loc[i, "rms_u"]),
              "peak_u": float(df.loc[i, "peak_u"]), "trial": int(df.loc[i, "number"]),
              "params": params_of(df.loc[i])} for i in pareto_front(df)]
    counts = df["status"].value_counts(dropna=False).to_dict()
    return {"controller": plan.controller, "type": plan.type_name, "trials": int(len(df)),
            "completed": int((df["state"] == "COMPLETE").sum()), "sampler": plan.sampler,
            "objective": "iae_pos, rms_u" if plan.pareto else "iae_pos", "seed": plan.seed,
            "space": [{"name": p.name, "lo": p.lo, "hi": p.hi, "log": p.log}
                      for p in space.params],
            "space_note": space.note, "start_notes": space.start_points()[1],
            "statuses": {str(k): int(v) for k, v in counts.items()},
            "best": best, "default": default_of(df),
            "at_bound": [] if best is None else space.at_bound(best["params"]), "pareto": front,
            "trial_wall_s": float(np.nansum(df["wall_s"].to_numpy(dtype=float)))}
