"""``armbench tune``: one controller of a scenario tuned on Optuna, resumable, step-checked.

Each trial writes a point of the controller's search space (:mod:`.spaces`) into the
scenario, rebuilds it (so the arena's limit, sample time, noise and knowledge apply to
the trial exactly as to the scenario's own runs) and simulates the nominal arm with the
scenario's integrator: every trial is step-checked.  The objective is the position
tracking ``IAE(e1) + IAE(e3) + ...`` (``iae_pos``); with ``pareto`` also the control
effort ``rms_u = sqrt(sum_j int u_j^2 dt / T)`` (N*m), for a Pareto front.  Trials that
diverge or do not converge are kept, with penalised objectives (:func:`objective`).

The study's first trials are the controller's own design and the space's extra designs
(:meth:`.spaces.Space.start_points`), so its best is never worse than them.  It runs a
fixed number of trials or, with a :class:`.budget.Budget` rule, until the rule says it
has converged.

The study lives in ``DIR/study.db`` (SQLite): an interrupted tune resumes where it
stopped (trials that were running are failed and asked again).  Trials run in parallel
on threads (the compiled loops release the GIL) or on a Dask cluster.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait
from dataclasses import dataclass, replace
from pathlib import Path

from ..config import ScenarioError
from ..results import Status
from .budget import Budget
from .pareto import pareto_front
from .scenario import Scenario
from .spaces import Space, bandwidth_design, space_for
from .tune_results import summary, trials_frame

__all__ = ["TunePlan", "evaluate", "make_plan", "objective", "pareto_front", "run_tune",
           "trials_frame"]

#: Added to the objective of a trial that stayed bounded but did not converge.
PENALTY_NOT_CONVERGED = 10.0
#: Objective of a diverged trial: ``PENALTY_DIVERGED * (2 - t_div / T)`` (earlier is worse).
PENALTY_DIVERGED = 1.0e3
#: Objective of a trial whose design could not be built or run.
PENALTY_ERROR = 1.0e4
SAMPLERS = ("tpe", "cmaes")


@dataclass(frozen=True)
class TunePlan:
    """What a tune does; stored in ``DIR/tune_plan.json`` and checked on resume.
    ``trials``: the most trials; ``stop``: the adequacy rule that may stop it sooner
    (``None``: exactly ``trials``)."""

    scenario: dict
    controller: str
    type_name: str
    trials: int
    sampler: str = "tpe"
    pareto: bool = False
    seed: int = 0
    stop: Budget | None = None

    def space(self) -> Space:
        """The type's space; in a physical arena, with the design at the arena's bandwidth
        (:func:`.spaces.bandwidth_design`) among the points tried first."""
        import dataclasses

        sc = Scenario.from_dict(self.scenario)
        table = _table(self.scenario, self.controller)
        arm = sc.plant.build()
        space = space_for(self.type_name, table, arm.n_q)
        bw = bandwidth_design(self.type_name, space, sc.arena, arm, sc.x0)
        if bw is not None:
            space = dataclasses.replace(space, extra=space.extra + (bw,))
        return space

    def key(self) -> dict:
        space = self.space()
        return {"scenario": self.scenario, "controller": self.controller,
                "type": self.type_name, "sampler": self.sampler, "pareto": self.pareto,
                "seed": self.seed, "space": [[p.name, p.lo, p.hi, p.log] for p in space.params],
                "start": space.start_points()[0]}


def _table(doc: dict, name: str) -> dict:
    for c in doc["controllers"]:
        if c["name"] == name:
            return {k: v for k, v in c.items() if k not in ("name", "type")}
    raise ScenarioError(f"--controller: no controller named {name!r} in the scenario "
                        f"(it has {', '.join(c['name'] for c in doc['controllers'])})")


def make_plan(sc: Scenario, controller: str, trials: int | Budget, sampler: str = "tpe",
              pareto: bool = False, seed: int = 0) -> TunePlan:
    """The plan of a tune: ``trials`` a number, or a :class:`.budget.Budget` (fixed, or
    the adequacy rule)."""
    if sampler not in SAMPLERS:
        raise ScenarioError(f"--sampler: must be one of {', '.join(SAMPLERS)}, got {sampler!r}")
    if sampler == "cmaes" and pareto:
        raise ScenarioError("--sampler: cmaes optimises one objective; use tpe for a Pareto front")
    doc = sc.to_dict()
    spec = next((c for c in sc.controllers if c.name == controller), None)
    if spec is None:
        raise ScenarioError(f"--controller: no controller named {controller!r} in the scenario "
                            f"(it has {', '.join(c.name for c in sc.controllers)})")
    budget = trials if isinstance(trials, Budget) else Budget(fixed=trials)
    doc["controllers"] = [c for c in doc["controllers"] if c["name"] == controller]
    plan = TunePlan(doc, controller, spec.type, 0, sampler, pareto, seed,
                    None if budget.fixed is not None else budget)
    try:
        dim = len(plan.space().params)      # refuses a type without a space now, not in a trial
    except ScenarioError as exc:
        raise ScenarioError(f"--controller: {controller!r}: {exc}") from None
    return replace(plan, trials=budget.most(dim))


def trial_scenario(plan_doc: dict, controller: str, type_name: str, values: dict) -> Scenario:
    """The scenario with the controller's table at the point ``values``."""
    doc = json.loads(json.dumps(plan_doc))
    sc0 = Scenario.from_dict(doc)
    space = space_for(type_name, _table(doc, controller), sc0.plant.build().n_q)
    for c in doc["controllers"]:
        if c["name"] == controller:
            base = {k: v for k, v in c.items() if k not in ("name", "type")}
            c.clear()
            c.update({"name": controller, "type": type_name, **space.write(base, values)})
    return Scenario.from_dict(doc)


def evaluate(plan_doc: dict, controller: str, type_name: str, values: dict) -> dict:
    """One trial: the nominal run of the design ``values``; status, metrics and the time."""
    from ..simulate import simulate

    t0 = time.perf_counter()
    try:
        sc = trial_scenario(plan_doc, controller, type_name, values)
        arm = sc.plant.build()
        ctrl = sc.controllers[0].build(arm)
        r = simulate(arm, ctrl, sc.reference.build(), sc.disturbance.build(), sc.t_final,
                     x0=sc.x0, integrator=sc.integrator.build(), record_dt=sc.t_final / 50)
    except (ValueError, ArithmeticError) as exc:
        return {"status": "error", "error": f"{type(exc).__name__}: {exc}",
                "wall_s": time.perf_counter() - t0}
    out = {"status": r.status.value, "step": r.step, "diverged_at": r.diverged_at,
           "wall_s": time.perf_counter() - t0, "t_final": sc.t_final}
    if r.metrics is not None:
        m = r.metrics
        out.update(IAE=list(m["IAE"]), ITAE=list(m["ITAE"]),
                   iae_pos=float(sum(m["IAE"][0::2])), itae_pos=float(sum(m["ITAE"][0::2])),
                   peak_u=float(max(m["peak_u"])),
                   rms_u=float(math.sqrt(sum(m["effort"]) / sc.t_final)))
    return out


def objective(res: dict, pareto: bool) -> tuple[float, ...]:
    """The (penalised) objectives of a trial's result: ``iae_pos`` (and ``rms_u``)."""
    st = res["status"]
    if st == Status.OK.value:
        j = res["iae_pos"]
    elif st == Status.NOT_CONVERGED.value and "iae_pos" in res:
        j = res["iae_pos"] + PENALTY_NOT_CONVERGED
    elif st == Status.DIVERGED.value:
        frac = (res.get("diverged_at") or 0.0) / res.get("t_final", 1.0)
        j = PENALTY_DIVERGED * (2.0 - min(max(frac, 0.0), 1.0))
    else:
        j = PENALTY_ERROR
    if not (isinstance(j, float) and math.isfinite(j)):
        j = PENALTY_ERROR
    if not pareto:
        return (j,)
    e = res.get("rms_u", PENALTY_ERROR)
    return (j, e if st == Status.OK.value and math.isfinite(e) else PENALTY_ERROR)


def check_plan(out: Path, plan: TunePlan) -> None:
    """A resumed study must be the same study: refuse another scenario, controller or sampler
    (``out/tune_plan.json`` records it)."""
    f = out / "tune_plan.json"
    key = json.loads(json.dumps(plan.key()))
    if f.exists():
        try:
            have = json.loads(f.read_text())
        except ValueError:
            have = None
        if have != key:
            raise ScenarioError(f"--out {str(out)!r}: holds a tune of another scenario, "
                                "controller or sampler; choose another folder")
        return
    _replace(f, lambda p: p.write_text(json.dumps(key, indent=2)))


def _sampler(plan: TunePlan, dim: int):
    import optuna

    if plan.sampler == "cmaes":
        return optuna.samplers.CmaEsSampler(seed=plan.seed, warn_independent_sampling=False)
    least = plan.trials if plan.stop is None else plan.stop.minimum(dim)
    return optuna.samplers.TPESampler(seed=plan.seed, multivariate=True, group=False,
                                      n_startup_trials=max(5, min(20, least // 5)))


def _suggest(trial, space: Space) -> dict:
    return {p.name: trial.suggest_float(p.name, p.lo, p.hi, log=p.log) for p in space.params}


def open_study(plan: TunePlan, out: Path):
    """The study in ``out/study.db`` (created or loaded), with its stale trials failed and
    asked again; a new study's first trials are the space's start points (the design)."""
    import optuna
    from optuna.trial import TrialState

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    space = plan.space()
    storage = optuna.storages.RDBStorage(f"sqlite:///{out / 'study.db'}")
    study = optuna.create_study(storage=storage, study_name=plan.controller,
                                directions=["minimize"] * (2 if plan.pareto else 1),
                                sampler=_sampler(plan, len(space.params)), load_if_exists=True)
    if not study.get_trials(deepcopy=False):
        for label, point in space.start_points()[0]:
            study.enqueue_trial(point, user_attrs={"design": label})
    for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING, TrialState.WAITING)):
        if t.state == TrialState.RUNNING:
            study.tell(t.number, state=TrialState.FAIL)
            study.enqueue_trial(t.params, skip_if_exists=False,
                                user_attrs={k: v for k, v in t.user_attrs.items() if k == "design"})
    return study


def _completed(study) -> tuple[list[float], list[bool]]:
    """The first objective of each completed trial, in trial order, and whether its run
    was ``ok``."""
    from optuna.trial import TrialState

    done = sorted(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)),
                  key=lambda t: t.number)
    return ([t.values[0] for t in done],
            [t.user_attrs.get("status") == Status.OK.value for t in done])


def run_tune(plan: TunePlan, out: Path, *, jobs: int = 1, client=None,
             on_trial: Callable[[int, int], None] | None = None):
    """Run the study to ``plan.trials`` completed trials (counting those of an earlier run),
    or until ``plan.stop`` says it has converged; ``client``: a Dask client (else ``jobs``
    threads).  Returns the study.

    The sampler sees the same trials at each ask whatever the timing: trial ``k`` is asked
    once trial ``k - jobs`` has finished, knowing exactly trials ``0 .. k - jobs`` (told in
    trial order: one that finishes early waits for its turn).  So the same seed and
    ``jobs`` give the same study; telling each trial as it finished made the later trials
    depend on which had finished first.  The stop rule is checked as each trial is told,
    on the trials told: once it holds no trial is asked, and those already asked finish."""
    study = open_study(plan, out)
    space = plan.space()
    history, oks = _completed(study)
    dim = len(space.params)
    todo = plan.trials - len(history)
    done = plan.trials - max(todo, 0)
    stopped = plan.stop is not None and plan.stop.converged(history, dim, oks)
    if on_trial:
        on_trial(done, plan.trials)
    if todo <= 0 or stopped:
        return study
    pool = None if client is not None else ThreadPoolExecutor(max(1, jobs))
    width = ahead = max(1, jobs)
    running: dict = {}          # future -> its index in ``order``
    order: list = []            # the trials asked by this run, in order
    results: dict = {}          # index -> result, finished but not yet told
    told = 0                    # order[:told] are told

    def submit() -> None:
        trial = study.ask()
        values = _suggest(trial, space)
        args = (plan.scenario, plan.controller, plan.type_name, values)
        fut = client.submit(evaluate, *args, pure=False) if client is not None else \
            pool.submit(evaluate, *args)
        running[fut] = len(order)
        order.append(trial)

    def tell_next() -> None:
        nonlocal told, stopped
        trial, res = order[told], results.pop(told)
        for k, v in _attrs(res).items():
            trial.set_user_attr(k, v)
        values = objective(res, plan.pareto)
        study.tell(trial, values)
        told += 1
        history.append(values[0])
        oks.append(res["status"] == Status.OK.value)
        stopped = stopped or (plan.stop is not None and plan.stop.converged(history, dim, oks))

    try:
        while (len(order) < todo and not stopped) or running:
            while len(order) < todo and len(running) < width and not stopped:
                before = len(order) - ahead         # must be told before the next ask
                if before >= 0:
                    if any(i not in results for i in range(told, before + 1)):
                        break                       # not all finished yet
                    while told <= before:
                        tell_next()
                    if stopped:
                        break
                submit()
            if not running:
                break
            if client is not None:
                from dask.distributed import wait as dwait

                fin = dwait(list(running), return_when="FIRST_COMPLETED").done
            else:
                fin = wait(list(running), return_when=FIRST_COMPLETED).done
            for fut in fin:
                results[running.pop(fut)] = fut.result()
                done += 1
                if on_trial:
                    on_trial(done, plan.trials)
        while told < len(order):
            tell_next()
    finally:
        for fut in running:        # interrupted: the trial is failed and asked again on resume
            fut.cancel()
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)
        while told < len(order) and told in results:     # finished ones are kept
            tell_next()
    return study


def _attrs(res: dict) -> dict:
    out = {}
    for k, v in res.items():
        if isinstance(v, float) and not math.isfinite(v):
            v = None
        out[k] = v
    return out


def write_outputs(study, plan: TunePlan, out: Path, figures: bool = True) -> dict:
    """``trials.parquet``, ``tune.json``, ``best.toml`` and the figures, each replaced whole."""
    from .outputs import clean_json

    df = trials_frame(study, plan)
    _replace(out / "trials.parquet", lambda p: df.to_parquet(p, index=False))
    s = summary(study, plan)
    _replace(out / "tune.json", lambda p: p.write_text(json.dumps(clean_json(s), indent=2)))
    if s["best"] is not None:
        sc = trial_scenario(plan.scenario, plan.controller, plan.type_name, s["best"]["params"])
        _replace(out / "best.toml", lambda p: p.write_text(sc.to_toml()))
    if figures:
        from ..report.tune_figures import history_figure, pareto_figure

        (out / "figures").mkdir(exist_ok=True)
        _replace(out / "figures" / "history.png", lambda p: history_figure(df, p, plan.controller))
        _replace(out / "figures" / "pareto.png",
                 lambda p: pareto_figure({plan.controller: df}, p))
    return s


def _replace(path: Path, write: Callable[[Path], None]) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp{path.suffix}")
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
