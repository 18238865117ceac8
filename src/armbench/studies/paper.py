"""The paper study: Table III beside the paper's, Table IV measured, variants, numerics.

:func:`run_paper_study` simulates the built-in paper scenario (or a given one) and
returns a :class:`PaperStudy` holding every run; :mod:`armbench.report` turns it into
tables, figures and the report.  Nothing here is copied from the paper except
:data:`PAPER_TABLE3`, which is shown beside our numbers as the reference.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .._system import end_with_parent, forking
from ..controllers.mpc import MPC
from ..integrators import RK4
from ..plants.linearize import jacobian, paper_model
from ..results import Result
from ..signals import zero
from ..simulate import simulate
from .paper_features import TRANSIENT_X0, features
from .paper_plan import (  # noqa: F401  (MAIN, paper_roles: this module's names too)
    MAIN,
    SHORT_T,
    SIMULINK_STEP,
    _simulink_unmade,
    paper_roles,
    short_time,
    transient_time,
)
from .scenario import Scenario, builtin_scenario

__all__ = ["PAPER_TABLE3", "PaperStudy", "paper_roles", "run_paper_study"]

#: Table III of the paper (IAE e1..e4, ITAE e1..e4), shown as a reference only.
PAPER_TABLE3 = {
    "fuzzy": {"IAE": [0.0516, 1.2341, 0.0054, 0.5925], "ITAE": [0.3640, 2.1127, 0.0100, 0.7368]},
    "pid": {"IAE": [0.1844, 3.0799, 0.0346, 2.7256], "ITAE": [1.2736, 12.6453, 0.1519, 8.8323]},
    "mpc": {"IAE": [0.7888, 6.3274, 0.4098, 1.8284], "ITAE": [6.7910, 44.3817, 4.0461, 11.6603]},
}
#: Table IV of the paper: the claimed features.
PAPER_TABLE4 = {
    "robustness": {"fuzzy": "high", "mpc": "low", "pid": "medium"},
    "accuracy": {"fuzzy": "high", "mpc": "low", "pid": "medium"},
    "chattering": {"fuzzy": "free", "mpc": "free", "pid": "free"},
    "smooth control": {"fuzzy": "yes", "mpc": "yes", "pid": "yes"},
    "fast tracking": {"fuzzy": "yes", "mpc": "yes", "pid": "no"},
    "feedback": {"fuzzy": "position", "mpc": "position, velocity", "pid": "position, velocity"},
    "implementable": {"fuzzy": "yes", "mpc": "yes", "pid": "yes"},
}
#: Assumed actuator limit for "implementable" (N*m): twice the disturbance amplitude.
TORQUE_LIMIT = 200.0
#: Paired Monte-Carlo samples of the robustness feature (``run_paper_study``'s default).
ROBUSTNESS_SAMPLES = 200
#: Finite-difference perturbation the paper's eq. (6) A matrix is explained by.
FD_EPS = 1e-5


@dataclass
class PaperStudy:
    """Every run of the study, by name; see :func:`run_paper_study`.  ``roles``: the
    controller playing each of the paper's (:func:`paper_roles`, computed by default);
    ``left_out``: the paper parts left out for want of one."""

    scenario: Scenario
    main: dict[str, Result]
    variants: dict[str, Result] = field(default_factory=dict)
    short: dict[str, Result] = field(default_factory=dict)        # T = 10 s
    undisturbed: dict[str, Result] = field(default_factory=dict)
    simulink: dict[str, Result] = field(default_factory=dict)
    #: from TRANSIENT_X0 (off the reference), no disturbance, TRANSIENT_T s
    transient: dict[str, Result] = field(default_factory=dict)
    #: the paired Monte-Carlo summary (:func:`~armbench.studies.paper_mc.paper_montecarlo`)
    robustness: dict = field(default_factory=dict)
    forensics: dict = field(default_factory=dict)
    features: dict = field(default_factory=dict)
    roles: dict[str, str] | None = None
    left_out: list[dict] = field(default_factory=list)
    #: Tables derived from the runs, computed once (:mod:`armbench.report.tables`).
    derived: dict = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.roles is None:
            self.roles, self.left_out = paper_roles(self.scenario)

    def label(self, role: str) -> str:
        """``role``, with the playing controller's name where it differs."""
        name = self.roles.get(role, role)
        return role if name == role else f"{role} ({name})"


def _ctrl(sc: Scenario, name: str):
    for c in sc.controllers:
        if c.name == name:
            return c.build(sc.plant.build())
    raise KeyError(name)


def _sim(sc: Scenario, ctrl, *, t_final=None, disturbance=None, integrator=None, x0=None,
         prefixes=()):
    return simulate(sc.plant.build(), ctrl, sc.reference.build(),
                    sc.disturbance.build() if disturbance is None else disturbance,
                    sc.t_final if t_final is None else t_final,
                    x0=sc.x0 if x0 is None else x0,
                    integrator=integrator if integrator is not None else sc.integrator.build(),
                    record_dt=sc.integrator.record_dt, prefixes=prefixes)


def friction_explained_A(B_velocity, fv, fc, eps: float = FD_EPS) -> np.ndarray:
    """The velocity columns of A that a one-sided finite difference of step ``eps``
    across the Coulomb ``sign()`` terms gives with ``B`` in place of ``M^-1``:
    ``-B diag(fv + fc / eps)`` (``B_velocity``: the velocity rows of B, 2 x 2)."""
    f = np.asarray(fv, dtype=float) + np.asarray(fc, dtype=float) / eps
    return -np.asarray(B_velocity, dtype=float) * f[None, :]


def _linear_forensics(sc: Scenario) -> dict:
    """What the paper's eq. (6) matrices are, checked against the plant."""
    arm = sc.plant.build()
    M = arm.mass_matrix(math.pi / 2)
    Minv = np.linalg.inv(M)
    pm = paper_model()
    x0 = np.array([0.0, 0.0, math.pi / 2, 0.0])
    fd = {}
    for eps in (1e-5,):
        A = np.zeros((4, 4))
        for j in range(4):
            dx = np.zeros(4)
            dx[j] = eps
            A[:, j] = (arm.dynamics(x0 + dx) - arm.dynamics(x0)) / eps
        fd[eps] = A
    jac = jacobian(arm, x0)
    p = sc.plant.params
    a_printed = pm.A[np.ix_([1, 3], [1, 3])]
    a_from_b = friction_explained_A(pm.B[[1, 3]], [p.fv1, p.fv2], [p.fc1, p.fc2])
    ratio = a_printed / a_from_b
    return {
        "E_printed_diag": [float(pm.E[1, 0]), float(pm.E[3, 1])],
        "inv_m11_m22": [float(1 / M[0, 0]), float(1 / M[1, 1])],
        "B_printed_velocity_block": pm.B[[1, 3]].tolist(),
        "Minv": Minv.tolist(),
        "B_velocity_det": float(np.linalg.det(pm.B[[1, 3]])),
        "A_printed_velocity_columns": pm.A[np.ix_([1, 3], [1, 3])].tolist(),
        "A_fd_1e-5_velocity_columns": fd[1e-5][np.ix_([1, 3], [1, 3])].tolist(),
        "A_jacobian_velocity_columns": jac.A[np.ix_([1, 3], [1, 3])].tolist(),
        "fc_over_eps": [p.fc1 / FD_EPS, p.fc2 / FD_EPS],
        "fd_eps": FD_EPS,
        "A_from_B_velocity_columns": a_from_b.tolist(),
        "A_printed_over_from_B": ratio.tolist(),
        "A_from_B_matches": (np.abs(ratio - 1.0) <= 0.01).tolist(),
    }


def warm_forensics(scenario: dict) -> None:
    """The linear forensics once, for :func:`.warmup.warm` (which runs it in a worker
    while others compile: its kernel then comes from the disk cache)."""
    _linear_forensics(Scenario.from_dict(scenario))


def _job(scenario: dict, kind: str, name: str, opts: dict):
    """One run of the study (a top-level function, so it can run in a worker process);
    kind ``forensics``: the linear models' forensics instead."""
    sc = Scenario.from_dict(scenario)
    if kind == "forensics":
        return _linear_forensics(sc)
    if kind == "mpc_variant":
        ctrl = MPC(name=name, plant=sc.plant.build(), **opts["mpc"])
    else:
        ctrl = _ctrl(sc, name)
    integ = None        # every run but the paper's numerics: the main runs' integrator
    if kind == "simulink":
        integ = RK4(SIMULINK_STEP, True, sc.integrator.rtol, sc.integrator.atol,
                    sc.integrator.bound)
    return _sim(sc, ctrl, t_final=opts.get("t_final"),
                disturbance=zero() if kind in ("undisturbed", "transient") else None,
                integrator=integ, x0=opts.get("x0"), prefixes=opts.get("prefixes", ()))


def _run_jobs(jobs, sc: Scenario, workers: int, tick, started=None):
    """Run ``(key, kind, name, opts)`` jobs; results by key, in a pool when workers > 1.
    ``started()`` is called once the pool's processes are started (forked), or before
    the first job where there is no pool."""
    out = {}
    if workers <= 1 or len(jobs) <= 1:
        if started is not None:
            started()
        for key, kind, name, opts in jobs:
            tick(key)
            out[key] = _job(sc.to_dict(), kind, name, opts)
        return out
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed

    ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else None
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx,
                             initializer=end_with_parent) as pool:
        with forking():
            futs = {pool.submit(_job, sc.to_dict(), kind, name, opts): key
                    for key, kind, name, opts in jobs}      # forks every worker (fork start)
        if started is not None:
            started()
        for f in as_completed(futs):
            out[futs[f]] = f.result()
            tick(futs[f])
    return out


#: Rough warm cost in seconds of each run of the built-in study on this project's 2-core
#: machine (``python benchmarks/paper_timeline.py``), by (kind, controller type): only the
#: order of the pool's queue, which changes no result.  Fuzzy runs pay the exact inference,
#: runs without the disturbance halve to the finest step (Coulomb friction at velocity
#: reversals, docs/numerics.md), the sampled MPCs solve a QP at every sample.
_COST = {("undisturbed", "fuzzy"): 1.45, ("main", "fuzzy"): 0.36, ("undisturbed", None): 0.55,
         ("transient", "fuzzy"): 0.27, ("main", "mpc"): 0.52, ("mpc_variant", "mpc"): 0.5,
         ("undisturbed", "mpc"): 0.14, ("transient", None): 0.05, ("main", None): 0.03,
         ("simulink", None): 0.01}
#: MPC variants that cost less than the others: relinearised at rest without preview
#: (fewer QP iterations), and the paper's model, which diverges within a second.
_VARIANT_COST = {"mpc_ltv_rest": 0.27, "mpc_paper_model": 0.01}
_MPC_TYPES = ("mpc", "ltv_mpc", "offset_free_mpc")


def _cost_rank(kind: str, ctype: str, name: str = "") -> tuple[int, float]:
    """Sort key of a run by its expected cost, largest first (:data:`_COST`), so that the
    last runs of the pool are short ones and no worker ends alone with a long one.  The
    forensics go first: on a first run they compile a kernel of their own (about 3 s)."""
    if kind == "forensics":
        return 0, 0.0
    group = "mpc" if ctype in _MPC_TYPES else ctype if ctype == "fuzzy" else None
    if kind == "mpc_variant":
        cost = _VARIANT_COST.get(name, _COST[kind, "mpc"])
    else:
        cost = _COST.get((kind, group), _COST.get((kind, None), 0.1))
    return 1, -cost


def run_order(jobs: list[tuple], sc: Scenario) -> list[tuple]:
    """``jobs`` (:func:`paper_jobs`) in the order the pool starts them: by
    :func:`_cost_rank`, the dearest first (the order changes no result)."""
    kinds = {c.name: c.type for c in sc.controllers}
    return sorted(jobs, key=lambda j: _cost_rank(j[1], kinds.get(j[2], "mpc"), j[2]))


def paper_jobs(sc: Scenario, variants: bool = True, only: str | None = None,
               build: bool = True) -> list[tuple]:
    """The study's independent jobs, ``(key, kind, controller name, options)`` each: the
    arguments of :func:`_job` but the scenario.  ``only``: the jobs of that controller
    alone (its runs, and the MPC variants for the MPC; nothing else is built).
    ``build=False``: the same jobs, but the MPC variants' options are left ``None`` (the
    MPC, whose settings they copy, is not built), for counting them."""
    names = [c.name for c in sc.controllers if only is None or c.name == only]
    roles, _ = paper_roles(sc)
    t_short = short_time(sc) if variants else None
    # the T = 10 s run of each controller is read off its main run (``simulate``'s
    # ``prefixes``: the same numbers as a run of its own, for next to nothing)
    jobs: list[tuple] = [(n, "main", n, {"prefixes": [t_short]} if t_short else {})
                         for n in names]
    t_tr = transient_time(sc)
    if len(sc.x0) == len(TRANSIENT_X0) and t_tr:   # the transient: fast tracking, overshoot
        for n in roles.values():
            if only is None or n == only:
                jobs.append((("transient", n), "transient", n,
                             {"t_final": t_tr, "x0": list(TRANSIENT_X0)}))
    if variants:
        mpc_name = roles.get("mpc")
        if mpc_name is not None and (only is None or only == mpc_name):
            mpc_kw = None
            if build:
                base = _ctrl(sc, mpc_name)
                mpc_kw = dict(horizon=base.np_, control_horizon=base.nc,
                              sample_time=base.sample_time, q=tuple(base.q), r=tuple(base.r))
            for vname, kw in (("mpc_paper_model", dict(model="paper")),
                              ("mpc_preview", dict(model="jacobian", disturbance="preview")),
                              ("mpc_ltv_rest", dict(model="ltv_rest")),
                              ("mpc_ltv_rest_preview", dict(model="ltv_rest",
                                                            disturbance="preview"))):
                jobs.append((("variant", vname), "mpc_variant", vname,
                             {"mpc": None if mpc_kw is None else {**mpc_kw, **kw}}))
        for n in names:
            jobs.append((("undisturbed", n), "undisturbed", n, {}))
            if _simulink_unmade(sc, n) is None:
                jobs.append((("simulink", n), "simulink", n, {}))
        if only is None:
            jobs.append((("forensics", ""), "forensics", "", {}))   # in the pool, with the runs
    return jobs


def paper_follow(sc: Scenario, label: str) -> list[tuple]:
    """The study's jobs that need only the controller named ``label``, as follow-ups for
    :func:`.warmup.warm`: ``(key, what, function, arguments)`` each; their results, by
    key, are :func:`run_paper_study`'s ``done``."""
    if label not in {c.name for c in sc.controllers}:
        return []
    doc = sc.to_dict()
    return [(key, key if isinstance(key, str) else f"{key[1]} ({key[0]})", _job,
             (doc, kind, name, opts)) for key, kind, name, opts in paper_jobs(sc, only=label)]


def _label(key) -> str | None:
    """What the command line says when a run is done (the transients it does not count)."""
    if not isinstance(key, tuple):
        return key
    return None if key[0] in ("transient", "forensics") else f"{key[1]} ({key[0]})"


def progress_total(sc: Scenario, variants: bool = True) -> int:
    """How many runs :func:`run_paper_study` reports done (its ``on_step`` calls, the
    Monte-Carlo aside): every job's labelled run, and the T = 10 s runs that come with
    the main ones."""
    jobs = paper_jobs(sc, variants, build=False)
    return (sum(1 for key, *_ in jobs if _label(key) is not None)
            + sum(1 for *_, opts in jobs if opts.get("prefixes")))


def run_paper_study(sc: Scenario | None = None, *, robustness_samples: int = ROBUSTNESS_SAMPLES,
                    seed: int = 0, variants: bool = True, workers: int | None = None,
                    on_step: Callable[[str], None] | None = None,
                    done: dict | None = None,
                    on_started: Callable[[], None] | None = None) -> PaperStudy:
    """Run the whole study (see the module docstring); ``on_step`` reports progress.
    ``done``: results of jobs of :func:`paper_jobs` already run (by key), not run again.
    ``on_started()``: called once the runs' worker processes are started, while they run
    (this process only waits for them then).

    Independent runs go to ``workers`` processes (default: the machine's cores, at most 4);
    the ``robustness_samples`` paired Monte-Carlo samples (0: none) to as many threads.
    Every run but the paper's numerics (ode4 at 0.01 s) uses the scenario's integrator,
    with its full step-halving check.
    """
    import os

    sc = sc if sc is not None else builtin_scenario("paper")
    tick = on_step or (lambda s: None)
    workers = workers if workers is not None else min(4, os.cpu_count() or 1)
    names = [c.name for c in sc.controllers]
    jobs = paper_jobs(sc, variants)
    done = dict(done or {})

    label = _label

    with_short = {key for key, _, _, opts in jobs if opts.get("prefixes")}

    def finished(key) -> None:
        if label(key) is not None:
            tick(label(key))
        if key in with_short:               # its T = 10 s run came with it
            tick(f"{key} (short)")

    # every run in one pool, the longest first (the order changes no result)
    for key in done:
        finished(key)
    todo = [j for j in jobs if j[0] not in done]
    res = _run_jobs(run_order(todo, sc), sc, workers, finished, on_started)
    res.update(done)
    st = PaperStudy(sc, {n: res[n] for n in names})
    groups = {"variant": st.variants, "undisturbed": st.undisturbed,
              "simulink": st.simulink, "transient": st.transient}
    for key, *_ in jobs:
        if isinstance(key, tuple) and key[0] in groups:
            groups[key[0]][key[1]] = res[key]
    for n, r in st.main.items():
        if SHORT_T in r.prefixes:
            st.short[n] = r.prefixes[SHORT_T]
    if variants:
        if robustness_samples > 0 and sc.controllers:
            from .paper_mc import paper_montecarlo

            st.robustness = paper_montecarlo(sc, robustness_samples, seed, threads=workers)
            tick(f"robustness ({robustness_samples} paired Monte-Carlo samples)")
        st.forensics = res[("forensics", "")]
    st.features = features(st)
    return st
