"""``armbench compare``: every controller family of a scenario tuned with the same budget,
then judged at equal effort and under uncertainty, in the scenario's arena and in the
ideal arena.

For each controller of the scenario (a family: its type and the terms its design uses,
:mod:`.spaces`) the same two-objective study (tracking ``IAE(e1)+IAE(e3)``, effort
``rms_u``; TPE) runs on several seeds (:mod:`.families`), each started from the
controller's own design, under the same budget (:mod:`.budget`: a fixed number of trials
or the adequacy rule) in the scenario's arena: the same actuator limit, sample time, noise
and disturbance knowledge for all.  Each family's best design (least tracking error among
the ``ok`` trials of all its seeds) then runs in the paired Monte-Carlo over the
scenario's ``[uncertainty]`` (the same drawn arms for all).  The same comparison runs in
the ideal arena (every physical term off, every controller continuous; the limit and the
disturbance knowledge kept), and the claims (:mod:`.claims`) are judged in both.

``DIR/compare.json`` holds, per family, ``best``, ``default``, ``seeds``, ``at_bound`` and
``pareto``, the table at equal effort, the robustness table, the budget's rule, the ideal
arena's comparison and the verdicts on the paper's claims.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable
from pathlib import Path

from ..config import ScenarioError
from .budget import Budget, parse_trials
from .claims import claims_text, equal_effort, paper_claims, robust_entry, with_ideal
from .families import family_entry, tune_family
from .scenario import Scenario, builtin_scenario
from .tune import make_plan, trial_scenario

__all__ = ["builtin_fair", "equal_effort", "ideal_scenario", "paper_claims", "run_compare",
           "tuned_scenario"]

#: The paper's controllers in a fair scenario, by name.
PAPER_NAMES = ("fuzzy", "pid", "mpc")


def builtin_fair() -> Scenario:
    """The built-in fair comparison: the paper's arm, reference and disturbance; every
    controller continuous (the MPCs sampled at 1 ms), saturated at 200 N*m, none knowing
    the disturbance."""
    return builtin_scenario("fair")


def ideal_scenario(sc: Scenario) -> Scenario:
    """``sc`` in the ideal arena: every physical term off and every controller continuous,
    the actuator limit and the disturbance knowledge kept."""
    ideal = getattr(sc.arena, "ideal", None)
    arena = ideal() if callable(ideal) else dataclasses.replace(sc.arena, sample_time=0.0)
    doc = sc.to_dict()
    doc["arena"] = arena.to_dict()
    return Scenario.from_dict(doc, sc.base_dir)


def _same_runs(sc: Scenario, ideal: Scenario) -> bool:
    """Whether the ideal arena changes nothing of ``sc``'s runs: the same controller
    settings, and ``sc``'s arena adds no noise and no physical term."""
    a, b = sc.to_dict(), ideal.to_dict()
    a.pop("arena", None)
    b.pop("arena", None)
    return a == b and not sc.arena.noisy and not getattr(sc.arena, "physical", False)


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


def _names(sc: Scenario, families: list[str] | None) -> list[str]:
    have = [c.name for c in sc.controllers]
    unknown = [f for f in families or () if f not in have]
    if unknown:
        raise ScenarioError(f"--families: no controller named {', '.join(map(repr, unknown))} in "
                            f"the scenario (it has {', '.join(have)})")
    names = [n for n in have if families is None or n in families]
    if not names:
        raise ScenarioError("--families: none of the scenario's controllers")
    return names


@dataclasses.dataclass(frozen=True)
class _Setup:
    """What every arena's comparison shares."""

    names: list[str]
    budget: Budget
    seeds: int
    samples: int
    seed: int
    jobs: int
    client: object
    say: Callable


def _arena_run(sc: Scenario, folder: Path, st: _Setup, label: str = "") -> dict:
    """Tune every family on every seed in ``sc``'s arena, then the paired Monte-Carlo of
    the best designs: ``sums`` (merged per family), ``frames`` (each seed's trials), ``mc``."""
    sums, frames = {}, {}
    for n in st.names:
        sums[n], frames[n] = tune_family(
            sc, n, st.budget, st.seeds, st.seed, folder / "tune" / n, jobs=st.jobs,
            client=st.client, say=lambda m, d=None, t=None: st.say(label + m, d, t))
    tuned = tuned_scenario(sc, sums)
    (folder / "tuned.toml").write_text(tuned.to_toml())
    mc = None
    if st.samples:
        st.say(f"{label}Monte-Carlo of the tuned designs")
        mc = _montecarlo(tuned, folder / "montecarlo", st.samples, st.seed, st.jobs)
    return {"sums": sums, "frames": frames, "mc": mc, "arena": sc.arena.to_dict()}


def _section(run: dict) -> dict:
    """One arena's comparison as ``compare.json`` holds it."""
    mc = run["mc"]
    return {"arena": run["arena"],
            "families": {n: family_entry(s) for n, s in run["sums"].items()},
            "equal_effort": equal_effort(run["sums"]),
            "robustness": None if mc is None else {n: robust_entry(mc, n) for n in mc["controllers"]},
            "montecarlo": mc}


def _budget_doc(st: _Setup, runs: dict[str, dict]) -> dict:
    rule = st.budget.rule()
    trials = {arena: {n: [v["trials"] for v in s["seeds"]] for n, s in run["sums"].items()}
              for arena, run in runs.items()}
    below = sorted({n for run in runs.values() for n, s in run["sums"].items() if s["below_rule"]})
    return {**rule, "trials_per_family": st.budget.fixed if st.budget.fixed is not None else "auto",
            "sampler": "tpe (two objectives)", "seed": st.seed, "seeds": st.seeds,
            "montecarlo_samples": st.samples, "trials": trials, "below_rule": below}


def run_compare(sc: Scenario, out: str | Path, *, trials: int | str = "auto", seeds: int = 3,
                ideal: bool = True, samples: int = 100, jobs: int = 1, client=None, seed: int = 0,
                figures: bool = True, inputs=(), on_progress: Callable | None = None,
                families: list[str] | None = None) -> dict:
    """Tune every family (or those named) on ``seeds`` seeds with the budget ``trials``
    (a number, or ``"auto"``: the adequacy rule) in the scenario's arena and (``ideal``) in
    the ideal arena, run the tuned designs' Monte-Carlo, write ``compare.json`` and the
    report into ``out``; returns the document."""
    from ..report.fair import write_report
    from .folders import claim_output, marker_kind, write_marker
    from .outputs import clean_json

    budget = parse_trials(trials)
    if not (isinstance(seeds, int) and seeds >= 1):
        raise ScenarioError(f"--seeds: must be an integer >= 1, got {seeds!r}")
    names = _names(sc, families)
    for n in names:
        make_plan(sc, n, budget)            # a type without a search space is refused now
    st = _Setup(names, budget, seeds, samples, seed, jobs, client,
                on_progress or (lambda *a, **k: None))
    notes: list[str] = []
    with claim_output(out, "compare", inputs, notes) as od:
        od.mkdir(exist_ok=True)
        if marker_kind(od) is None:
            write_marker(od, "compare")
        runs = {"physical": _arena_run(sc, od, st)}
        if ideal:
            sci = ideal_scenario(sc)
            if _same_runs(sc, sci):
                notes.append("the ideal arena runs every design as the scenario's arena does: its "
                             "comparison is the same")
                runs["ideal"] = runs["physical"]
            else:
                (od / "ideal").mkdir(exist_ok=True)
                runs["ideal"] = _arena_run(sci, od / "ideal", st, "ideal arena: ")
        phys = runs["physical"]
        doc = {"armbench_kind": "compare", "scenario": sc.name, "scenario_hash": sc.hash(),
               "budget": _budget_doc(st, runs), **_section(phys)}
        for n, s in phys["sums"].items():
            notes.extend(f"{n}: {line}" for line in s["start_notes"])
        doc["notes"] = list(sc.notes) + notes
        claims = paper_claims(phys["sums"], phys["mc"])
        doc["ideal"] = None
        if "ideal" in runs:
            doc["ideal"] = _section(runs["ideal"])
            doc["ideal"]["claims"] = paper_claims(runs["ideal"]["sums"], runs["ideal"]["mc"])
            claims = with_ideal(claims, doc["ideal"]["claims"])
        doc["claims"] = claims
        doc["claims_text"] = claims_text(claims)
        doc["claims_changing_with_arena"] = [c["claim"] for c in claims
                                             if c.get("changes_with_arena")]
        tmp = od / ".compare.json.tmp"
        tmp.write_text(json.dumps(clean_json(doc), indent=2))
        tmp.replace(od / "compare.json")
        write_report(od, sc, doc, _report_frames(phys), figures=figures)
    return doc


def _report_frames(run: dict) -> dict:
    """Per family, every seed's trials (a ``seed`` column) for the report's figures."""
    import pandas as pd

    return {n: pd.concat(fs, ignore_index=True) for n, fs in run["frames"].items()}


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
