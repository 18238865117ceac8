"""``armbench compare``: every controller family of a scenario tuned with the same budget,
then judged at equal effort and under uncertainty.

For each controller of the scenario (a family: its type and the terms its design uses,
:mod:`.spaces`) the same two-objective study (tracking ``IAE(e1)+IAE(e3)``, effort
``rms_u``; TPE, the same seed and number of trials) runs in the scenario's arena: the
same actuator limit, sample time, noise and disturbance knowledge for all.  Each
family's best design (least tracking error among its ``ok`` trials) then runs in the
paired Monte-Carlo over the scenario's ``[uncertainty]`` (the same drawn arms for all).

``DIR/compare.json`` holds, per family, ``best`` (``params``, ``status``, ``IAE`` and
``ITAE`` per state, ``iae_pos``, ``peak_u``, ``rms_u``) and ``pareto`` (a list of
``{IAE, rms_u, peak_u, params}``, ``IAE`` meaning ``IAE(e1)+IAE(e3)``), the table at
equal effort, the robustness table and the verdicts on the paper's claims.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

from ..config import ScenarioError
from .scenario import Scenario, builtin_scenario
from .tune import check_plan, make_plan, run_tune, trial_scenario, trials_frame, write_outputs

__all__ = ["builtin_fair", "equal_effort", "paper_claims", "run_compare", "tuned_scenario"]

#: The paper's controllers in a fair scenario, by name.
PAPER_NAMES = ("fuzzy", "pid", "mpc")


def builtin_fair() -> Scenario:
    """The built-in fair comparison: the paper's arm, reference and disturbance; every
    controller continuous (the MPCs sampled at 1 ms), saturated at 200 N*m, none knowing
    the disturbance."""
    return builtin_scenario("fair")


def tuned_scenario(sc: Scenario, summaries: dict[str, dict]) -> Scenario:
    """``sc`` with each controller at its family's best design (its own where none is ok)."""
    doc = sc.to_dict()
    for c in sc.controllers:
        s = summaries.get(c.name)
        if s is None or s["best"] is None:
            continue
        part = trial_scenario(doc, c.name, c.type, s["best"]["params"]).to_dict()
        new = next(x for x in part["controllers"] if x["name"] == c.name)
        doc["controllers"] = [new if x["name"] == c.name else x for x in doc["controllers"]]
    return Scenario.from_dict(doc, sc.base_dir)


def _front(s: dict) -> list[tuple[float, float]]:
    return sorted((p["rms_u"], p["IAE"]) for p in s["pareto"])


def at_effort(s: dict, level: float) -> float | None:
    """The family's least ``IAE(e1)+IAE(e3)`` using no more effort than ``level``."""
    vals = [iae for e, iae in _front(s) if e <= level * (1 + 1e-9)]
    return min(vals) if vals else None


def equal_effort(summaries: dict[str, dict]) -> dict:
    """Each family's tracking at the effort of every family's best design (``levels``)."""
    levels = sorted({s["best"]["rms_u"] for s in summaries.values() if s["best"]})
    rows = {name: [at_effort(s, lv) for lv in levels] for name, s in summaries.items()}
    return {"levels_rms_u": levels, "iae_pos": rows,
            "from": [[n for n, s in summaries.items() if s["best"] and s["best"]["rms_u"] == lv]
                     for lv in levels]}


def _pair(summaries: dict, a: str, b: str) -> dict | None:
    """``a`` against ``b`` under one effort budget: the larger of their best designs'
    efforts (each family's least tracking error using no more effort than that)."""
    sa, sb = summaries.get(a), summaries.get(b)
    if not (sa and sb and sa["best"] and sb["best"]):
        return None
    lv = max(sa["best"]["rms_u"], sb["best"]["rms_u"])
    ia, ib = at_effort(sa, lv), at_effort(sb, lv)
    if ia is None or ib is None:
        return {"a": a, "b": b, "rms_u": lv, "iae_a": ia, "iae_b": ib, "holds": None}
    return {"a": a, "b": b, "rms_u": lv, "iae_a": ia, "iae_b": ib, "holds": bool(ia < ib)}


def _robust(mc: dict | None, name: str) -> dict | None:
    if mc is None or name not in mc["controllers"]:
        return None
    r = mc["controllers"][name]
    m = r["metrics"].get("iae_pos")
    return {"n": r["n"], "diverged": r["diverged"], "not_converged": r["not_converged"],
            "median": None if m is None else m["median"], "q95": None if m is None else m["q95"]}


def paper_claims(summaries: dict[str, dict], mc: dict | None) -> list[dict]:
    """The paper's claims, judged at equal effort (tracking) and on the paired Monte-Carlo
    (robustness), for the families named as the paper's controllers."""
    out = []
    for a, b, text in (("fuzzy", "pid", "the fuzzy controller tracks better than PID"),
                       ("fuzzy", "mpc", "the fuzzy controller tracks better than MPC"),
                       ("pid", "mpc", "PID tracks better than MPC"),
                       ("fuzzy", "fixed_p", "fuzzy scheduling adds to a fixed gain")):
        p = _pair(summaries, a, b)
        if p is not None:
            out.append({"claim": text, "kind": "equal effort", **p})
    if mc is not None and "fuzzy" in mc["controllers"]:
        # ranked as `armbench montecarlo` ranks: fewest divergences, then the smallest 95th
        # percentile of IAE(e1)+IAE(e3) (not-converged samples are a numerical verdict on a
        # sample, not a failure of the controller, and count with their metrics)
        rob = {n: _robust(mc, n) for n in mc["controllers"]}
        best = mc["ranking"][0]
        out.append({"claim": "the fuzzy controller is the most robust", "kind": "Monte-Carlo",
                    "most_robust": best, "holds": best == "fuzzy",
                    "fuzzy_rank": mc["ranking"].index("fuzzy") + 1, "families": rob})
    return out


def claims_text(claims: list[dict]) -> list[str]:
    lines = []
    for c in claims:
        verdict = {True: "holds", False: "fails", None: "cannot be judged"}[c["holds"]]
        if c["kind"] == "equal effort":
            ia = "—" if c["iae_a"] is None else f"{c['iae_a']:.4g}"
            ib = "—" if c["iae_b"] is None else f"{c['iae_b']:.4g}"
            lines.append(f"{c['claim']}: {verdict} at equal effort (rms_u <= {c['rms_u']:.4g} "
                         f"N*m: {c['a']} {ia}, {c['b']} {ib})")
        else:
            lines.append(f"{c['claim']}: {verdict} (the paired Monte-Carlo ranks it "
                         f"{c['fuzzy_rank']} of {len(c['families'])}, by divergences then the "
                         f"95th percentile of IAE(e1)+IAE(e3); most robust: {c['most_robust']})")
    return lines


def _family(s: dict, front_max: int = 200) -> dict:
    return {"type": s["type"], "trials": s["completed"], "statuses": s["statuses"],
            "space": s["space"], "space_note": s["space_note"], "best": s["best"],
            "pareto": s["pareto"][:front_max], "trial_wall_s": s["trial_wall_s"]}


def run_compare(sc: Scenario, out: str | Path, *, trials: int = 100, samples: int = 100,
                jobs: int = 1, client=None, seed: int = 0, figures: bool = True,
                inputs=(), on_progress: Callable | None = None,
                families: list[str] | None = None) -> dict:
    """Tune every family (or those named), run the tuned designs' Monte-Carlo, write
    ``compare.json`` and the report into ``out``; returns the document."""
    from ..report.fair import write_report
    from .folders import claim_output, marker_kind, write_marker
    from .outputs import clean_json

    say = on_progress or (lambda *a, **k: None)
    have = [c.name for c in sc.controllers]
    unknown = [f for f in families or () if f not in have]
    if unknown:
        raise ScenarioError(f"--families: no controller named {', '.join(map(repr, unknown))} in "
                            f"the scenario (it has {', '.join(have)})")
    names = [n for n in have if families is None or n in families]
    if not names:
        raise ScenarioError("--families: none of the scenario's controllers")
    plans = {n: make_plan(sc, n, trials, "tpe", True, seed) for n in names}
    notes: list[str] = []
    with claim_output(out, "compare", inputs, notes) as od:
        od.mkdir(exist_ok=True)
        if marker_kind(od) is None:
            write_marker(od, "compare")
        sums, frames = {}, {}
        for n in names:
            tdir = od / "tune" / n
            tdir.mkdir(parents=True, exist_ok=True)
            check_plan(tdir, plans[n])
            study = run_tune(plans[n], tdir, jobs=jobs, client=client,
                             on_trial=lambda d, t, n=n: say(f"tuning {n}", d, t))
            sums[n] = write_outputs(study, plans[n], tdir, figures=False)
            frames[n] = trials_frame(study, plans[n])
        tuned = tuned_scenario(sc, sums)
        (od / "tuned.toml").write_text(tuned.to_toml())
        mc = None
        if samples:
            say("Monte-Carlo of the tuned designs")
            mc = _montecarlo(tuned, od / "montecarlo", samples, seed, jobs)
        doc = {"armbench_kind": "compare", "scenario": sc.name, "scenario_hash": sc.hash(),
               "arena": sc.arena.to_dict(), "budget": {"trials_per_family": trials,
                                                       "sampler": "tpe (two objectives)",
                                                       "seed": seed,
                                                       "montecarlo_samples": samples},
               "families": {n: _family(s) for n, s in sums.items()},
               "equal_effort": equal_effort(sums),
               "robustness": None if mc is None else
               {n: _robust(mc, n) for n in mc["controllers"]},
               "montecarlo": mc, "notes": list(sc.notes) + notes}
        doc["claims"] = paper_claims(sums, mc)
        doc["claims_text"] = claims_text(doc["claims"])
        tmp = od / ".compare.json.tmp"
        tmp.write_text(json.dumps(clean_json(doc), indent=2))
        tmp.replace(od / "compare.json")
        write_report(od, sc, doc, frames, figures=figures)
    return doc


def _montecarlo(sc: Scenario, folder: Path, samples: int, seed: int, jobs: int) -> dict:
    from .mc_chunks import write_samples
    from .mc_summary import summarize
    from .montecarlo import plan, run_montecarlo

    if not sc.uncertainty:
        from .uncertainty import default_uncertainty

        sc = sc.replace(uncertainty=default_uncertainty(sc.plant.settings))
    pl = plan(sc, samples, seed, threads=jobs)
    df = run_montecarlo(pl, folder, threads=jobs)
    write_samples(df, folder)
    s = summarize(df, seed)
    s["plan_notes"] = list(pl.notes)
    (folder / "summary.json").write_text(json.dumps(_plain(s), indent=2))
    return s


def _plain(v):
    from .outputs import clean_json

    return clean_json(v)
