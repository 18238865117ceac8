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

from ..controllers.mpc import MPC
from ..integrators import RK4
from ..plants.linearize import jacobian, paper_model
from ..results import Result, Status
from ..signals import zero
from ..simulate import simulate, simulate_batch
from .scenario import Scenario, builtin_scenario
from .uncertainty import draw_arm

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
#: The paper's controllers; each is a role a scenario's controller of that type plays.
MAIN = ("fuzzy", "pid", "mpc")
#: Assumed actuator limit for "implementable" (N*m): twice the disturbance amplitude.
TORQUE_LIMIT = 200.0
TRACK_BAND = 0.05     # rad, for fast tracking and recovery
UNCERTAINTY = {p: {"dist": "uniform", "rel": 0.2}
               for p in ("p1", "p2", "p3", "p4", "fv", "fc")}


def paper_roles(sc: Scenario) -> tuple[dict[str, str], list[dict]]:
    """Which controller of ``sc`` plays each of the paper's controllers (:data:`MAIN`).

    A role is played by the controller of its type named like it, else by the only
    controller of its type.  Returns ``{role: controller name}`` (in the order of
    :data:`MAIN`) and the paper parts left out, each ``{"part", "reason"}``.
    """
    roles: dict[str, str] = {}
    why: dict[str, str] = {}
    for role in MAIN:
        of_type = [c.name for c in sc.controllers if c.type == role]
        if role in of_type:
            roles[role] = role
        elif len(of_type) == 1:
            roles[role] = of_type[0]
        elif not of_type:
            why[role] = f"the scenario has no controller of type {role}"
        else:
            why[role] = (f"the scenario has {len(of_type)} controllers of type {role} "
                         f"({', '.join(of_type)}) and none named {role}")
    left: list[dict] = []
    if not roles:
        left.append({"part": "Table III (beside the paper's numbers), its claims and Table IV",
                     "reason": "they compare the paper's fuzzy, pid and mpc controllers, and "
                               + "; ".join(why.values())})
    else:
        for role, reason in why.items():
            left.append({"part": f"the paper's {role} column of Table III and Table IV, and "
                                 f"the claims about it", "reason": reason})
    if "mpc" in why:
        left.append({"part": "the MPC variants (paper model, preview, LTV)",
                     "reason": why["mpc"]})
    if "fuzzy" in why:
        left.append({"part": "the fuzzy gains figure (Fig. 5) and the fuzzy control surfaces",
                     "reason": why["fuzzy"]})
    return roles, left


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
    robustness: dict[str, dict] = field(default_factory=dict)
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


def _sim(sc: Scenario, ctrl, *, t_final=None, disturbance=None, integrator=None):
    return simulate(sc.plant.build(), ctrl, sc.reference.build(),
                    sc.disturbance.build() if disturbance is None else disturbance,
                    sc.t_final if t_final is None else t_final, x0=sc.x0,
                    integrator=integrator if integrator is not None else sc.integrator.build(),
                    record_dt=sc.integrator.record_dt)


def _fixed(sc: Scenario, r: Result) -> RK4:
    """RK4 at the step a main run converged at (the initial step if it did not converge),
    with the halving check."""
    ig = sc.integrator
    step = r.step if r.status is Status.OK else ig.initial_step
    return RK4(step, True, ig.rtol, ig.atol, ig.bound)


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
    return {
        "E_printed_diag": [float(pm.E[1, 0]), float(pm.E[3, 1])],
        "inv_m11_m22": [float(1 / M[0, 0]), float(1 / M[1, 1])],
        "B_printed_velocity_block": pm.B[[1, 3]].tolist(),
        "Minv": Minv.tolist(),
        "B_velocity_det": float(np.linalg.det(pm.B[[1, 3]])),
        "A_printed_velocity_columns": pm.A[np.ix_([1, 3], [1, 3])].tolist(),
        "A_fd_1e-5_velocity_columns": fd[1e-5][np.ix_([1, 3], [1, 3])].tolist(),
        "A_jacobian_velocity_columns": jac.A[np.ix_([1, 3], [1, 3])].tolist(),
        "fc_over_eps": [sc.plant.params.fc1 / 1e-5, sc.plant.params.fc2 / 1e-5],
    }


def _robustness(sc: Scenario, names, n: int, seed: int, step: float) -> dict:
    """Paired perturbed arms (each parameter uniform +-20 %): IAE sums per controller."""
    base = sc.plant.settings
    packed = []
    for i in range(n):
        params, _, _ = draw_arm(UNCERTAINTY, seed, i, base)
        packed.append(sc.plant.packed(params))
    packed = np.array(packed)
    out = {}
    for name in names:
        br = simulate_batch(packed, _ctrl(sc, name), sc.reference.build(), sc.disturbance.build(),
                            sc.t_final, x0=sc.x0, integrator=RK4(step, check=False),
                            record_dt=0.05)
        iae = br.metrics["IAE"][:, [0, 2]].sum(axis=1)
        out[name] = {"iae_pos": iae.tolist(),
                     "diverged": int(sum(s is Status.DIVERGED for s in br.status)),
                     "n": n, "step": step}
    return out


def _spectrum_fraction(t, u, f_cut: float) -> float:
    """Fraction of the (mean-removed) power of u above f_cut Hz."""
    u = np.asarray(u) - np.mean(u)
    if not np.all(np.isfinite(u)) or np.allclose(u, 0):
        return math.nan
    dt = t[1] - t[0]
    P = np.abs(np.fft.rfft(u)) ** 2
    f = np.fft.rfftfreq(u.size, dt)
    return float(P[f > f_cut].sum() / P.sum())


def _features(st: PaperStudy) -> dict:
    """Table IV, measured; each definition is stated in the report."""
    feats: dict[str, dict] = {}
    for name in st.roles.values():
        r = st.main[name]
        if r.status is Status.DIVERGED:
            feats[name] = {"diverged": True, "diverged_at": r.diverged_at}
            continue
        t, e, u = r.t, r.e, r.u
        m = r.metrics
        rec: dict = {"diverged": False}
        rec["iae_pos"] = m["IAE"][0] + m["IAE"][2]
        rec["itae_pos"] = m["ITAE"][0] + m["ITAE"][2]
        und = st.undisturbed.get(name)
        if und is not None and und.metrics is not None:
            rec["iae_pos_undisturbed"] = und.metrics["IAE"][0] + und.metrics["IAE"][2]
            rec["disturbance_ratio"] = rec["iae_pos"] / max(rec["iae_pos_undisturbed"], 1e-12)
        rb = st.robustness.get(name)
        if rb:
            arr = np.array(rb["iae_pos"], dtype=float)
            rec["perturbed_median_ratio"] = float(np.nanmedian(arr) / rec["iae_pos"])
            rec["perturbed_max_ratio"] = float(np.nanmax(arr) / rec["iae_pos"])
            rec["perturbed_diverged"] = rb["diverged"]
        rec["tv_u_per_s"] = [v / (t[-1] - t[0]) for v in m["tv_u"]]
        rec["hf_fraction"] = [_spectrum_fraction(t, u[:, j], 25.0) for j in range(2)]
        calm = (t >= 0.5) & (t < 5.0)
        rec["peak_pos_error_calm"] = float(np.max(np.abs(e[calm][:, [0, 2]])))
        def settle(mask, t0, t=t, e=e):
            tt, ee = t[mask], np.max(np.abs(e[mask][:, [0, 2]]), axis=1)
            if tt.size == 0:
                return math.nan
            out = ee > TRACK_BAND
            if not out.any():
                return 0.0
            last = np.flatnonzero(out)[-1]
            return math.inf if last == tt.size - 1 else float(tt[last + 1] - t0)
        rec["settle_time"] = settle(t < 5.0, 0.0)
        rec["recovery_time"] = settle(t >= 10.0, 10.0)
        rec["peak_u"] = m["peak_u"]
        rec["rms_u"] = [math.sqrt(v / (t[-1] - t[0])) for v in m["effort"]]
        feats[name] = rec
    return feats


def _job(scenario: dict, kind: str, name: str, opts: dict):
    """One run of the study (a top-level function, so it can run in a worker process)."""
    sc = Scenario.from_dict(scenario)
    if kind == "mpc_variant":
        ctrl = MPC(name=name, plant=sc.plant.build(), **opts["mpc"])
    else:
        ctrl = _ctrl(sc, name)
    integ = None if opts.get("step") is None else RK4(opts["step"], True, sc.integrator.rtol,
                                                      sc.integrator.atol, sc.integrator.bound)
    if kind == "simulink":
        integ = RK4(0.01, True, sc.integrator.rtol, sc.integrator.atol, sc.integrator.bound)
    return _sim(sc, ctrl, t_final=opts.get("t_final"),
                disturbance=zero() if kind == "undisturbed" else None, integrator=integ)


def _run_jobs(jobs, sc: Scenario, workers: int, tick):
    """Run ``(key, kind, name, opts)`` jobs; results by key, in a pool when workers > 1."""
    out = {}
    if workers <= 1 or len(jobs) <= 1:
        for key, kind, name, opts in jobs:
            tick(key)
            out[key] = _job(sc.to_dict(), kind, name, opts)
        return out
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed

    ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else None
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
        futs = {pool.submit(_job, sc.to_dict(), kind, name, opts): key
                for key, kind, name, opts in jobs}
        for f in as_completed(futs):
            out[futs[f]] = f.result()
            tick(futs[f])
    return out


def run_paper_study(sc: Scenario | None = None, *, robustness_samples: int = 8, seed: int = 0,
                    variants: bool = True, workers: int | None = None,
                    on_step: Callable[[str], None] | None = None) -> PaperStudy:
    """Run the whole study (see the module docstring); ``on_step`` reports progress.

    Independent runs go to ``workers`` processes (default: the machine's cores, at most 4).
    """
    import os

    sc = sc if sc is not None else builtin_scenario("paper")
    tick = on_step or (lambda s: None)
    workers = workers if workers is not None else min(4, os.cpu_count() or 1)
    names = [c.name for c in sc.controllers]
    main = _run_jobs([(n, "main", n, {}) for n in names], sc, workers, tick)
    main = {n: main[n] for n in names}
    st = PaperStudy(sc, main)
    if variants:
        jobs = []
        mpc_name = st.roles.get("mpc")
        if mpc_name is not None:
            base = _ctrl(sc, mpc_name)
            mpc_kw = dict(horizon=base.np_, control_horizon=base.nc, sample_time=base.sample_time,
                          q=tuple(base.q), r=tuple(base.r))
            step = _fixed(sc, main[mpc_name]).step
            for vname, kw in (("mpc_paper_model", dict(model="paper")),
                              ("mpc_preview", dict(model="jacobian", disturbance="preview")),
                              ("mpc_ltv_rest", dict(model="ltv_rest")),
                              ("mpc_ltv_rest_preview", dict(model="ltv_rest",
                                                            disturbance="preview"))):
                jobs.append((("variant", vname), "mpc_variant", vname,
                             {"mpc": {**mpc_kw, **kw}, "step": step}))
        t_short = 10.0 if sc.t_final > 10.0 else None
        for n in names:
            step = _fixed(sc, main[n]).step      # variants at the main run's step, checked
            if t_short is not None:
                jobs.append((("short", n), "short", n, {"t_final": t_short, "step": step}))
            jobs.append((("undisturbed", n), "undisturbed", n, {"step": step}))
            jobs.append((("simulink", n), "simulink", n, {}))
        res = _run_jobs(jobs, sc, workers, lambda k: tick(f"{k[1]} ({k[0]})"))
        for (group, n), r in sorted(res.items(), key=lambda kv: [j[0] for j in jobs].index(kv[0])):
            {"variant": st.variants, "short": st.short, "undisturbed": st.undisturbed,
             "simulink": st.simulink}[group][n] = r
        if robustness_samples > 0:
            steps = [r.step for r in main.values() if r.status is Status.OK]
            step = min(steps) if steps else 1e-3
            tick(f"robustness ({robustness_samples} perturbed arms)")
            st.robustness = _robustness(sc, names, robustness_samples, seed, max(step, 2.5e-4))
        st.forensics = _linear_forensics(sc)
    st.features = _features(st)
    return st
