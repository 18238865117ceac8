"""The one run function: plant <- controller <- reference, disturbance -> plant.

:func:`simulate` integrates one arm; :func:`simulate_batch` integrates ``B`` arms
(each with its own parameters, initial state and disturbance) through the same code.
A controller with a compiled law runs inside a compiled loop specialised to the plant
and the law (:mod:`armbench.engine`); a user's controller without one is called from
Python, at every integrator stage if continuous, or once per sample with the plant
sub-stepped in the compiled loop.  The integrator's step-halving check
(:mod:`armbench.engine.halving`) decides each arm's status.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from .controllers.base import Controller
from .engine import loop as _loop
from .engine.compiled import Raw, run_compiled, time_law
from .engine.halving import run_halving
from .engine.python_loop import ControllerError, run_python
from .integrators import RK4, AutoRK4
from .limits import check_memory, check_steps
from .plants.base import PlantKernel
from .plants.two_link import N_PARAMS, TwoLinkArm
from .results import Convergence, Result, Status
from .signals import Signal, paper_disturbance, paper_reference
from .signals.program import WIDTH, channels, expanded

__all__ = ["BatchResult", "ControllerError", "simulate", "simulate_batch"]

DEFAULT_X0 = (0.0, 0.0, 1.0, 0.0)

#: Use the lane loop where it applies (``False``: always the arm-by-arm loop; both give
#: the same numbers to the last bit).
LANES = True


def _ratio(a: float, b: float, name: str) -> int:
    n = round(a / b)
    if n < 1 or abs(n * b - a) > 1e-9 * max(a, b):
        raise ValueError(f"{name}: {b:g} s does not divide {a:g} s")
    return int(n)


def _pack_dist(dists: Sequence[Signal], n_u: int = 2) -> np.ndarray:
    """The disturbances' programs, one per arm (or one shared), padded to one length."""
    progs = [expanded(d.program, n_u) for d in dists]
    n = max(p.shape[0] for p in progs)
    out = np.zeros((len(progs), n, WIDTH))
    out[:, :, 6] = -math.inf
    out[:, :, 7] = math.inf
    for i, p in enumerate(progs):
        out[i, : p.shape[0]] = p
    return out


@dataclass(eq=False)
class BatchResult:
    """``B`` runs of the same controller: per-arm status, metrics and (optional) trajectories.

    ``metrics[name]`` has shape ``(B, NX)`` or ``(B, NU)`` with ``nan`` rows for diverged
    arms; ``status`` is a list of :class:`Status`; ``x``, ``u``, ``d``, ``signals`` have
    a leading batch axis and time on axis 1.
    """

    controller: str
    t: np.ndarray
    x: np.ndarray
    x_d: np.ndarray
    u: np.ndarray
    d: np.ndarray
    signals: dict[str, np.ndarray]
    status: list[Status]
    step: float
    diverged_at: np.ndarray
    convergence: list[Convergence]
    metrics: dict[str, np.ndarray]
    timing: dict[str, float]
    diagnose: Callable[[dict[str, np.ndarray]], list[tuple[str, str]]] | None = None
    state_names: tuple[str, ...] = ("q1", "q1dot", "q2", "q2dot")
    input_names: tuple[str, ...] = ("u1", "u2")
    #: The runs to the shorter final times asked for (``prefixes``), by final time.
    prefixes: dict[float, BatchResult] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.status)

    def __getitem__(self, i: int) -> Result:
        m = None
        if self.status[i] is not Status.DIVERGED:
            m = {k: [float(v) for v in a[i]] for k, a in self.metrics.items()}
        dd = self.d[i if self.d.shape[0] > 1 else 0]
        sig = {k: v[i] for k, v in self.signals.items()}
        found = self.diagnose(sig) if self.diagnose is not None else []
        return Result(self.controller, self.t, self.x[i], self.x_d, self.u[i], dd, sig,
                      self.status[i], self.step,
                      None if math.isnan(self.diverged_at[i]) else float(self.diverged_at[i]),
                      self.convergence[i], m, dict(self.timing),
                      tuple(w for _, w in found), tuple(f for f, _ in found),
                      self.state_names, self.input_names,
                      {tp: b[i] for tp, b in self.prefixes.items()})


@dataclass(frozen=True)
class _Plants:
    """The batch's plant: its kernel, names and one row of parameters per arm."""

    kernel: PlantKernel
    packed: np.ndarray
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]


def _names(pl) -> tuple[tuple[str, ...], tuple[str, ...]]:
    return tuple(pl.state_names), tuple(pl.input_names)


def _as_plants(plants) -> _Plants:
    """A plant, a sequence of plants of one kind, ``(plant, packed (B, n_params))``, or
    the packed parameters ``(B, 9)`` of two-link arms."""
    def packed_rows(arr, kernel: PlantKernel) -> np.ndarray:
        arr = np.asarray(arr, dtype=float)
        if arr.ndim != 2 or arr.shape[1] != kernel.n_params:
            raise ValueError(f"plants: packed parameters must have shape (B, {kernel.n_params})")
        return np.ascontiguousarray(arr)

    if hasattr(plants, "kernel") and hasattr(plants, "packed"):
        return _Plants(plants.kernel, np.ascontiguousarray(plants.packed[None]), *_names(plants))
    if isinstance(plants, np.ndarray):
        two = TwoLinkArm()
        return _Plants(two.kernel, packed_rows(plants, two.kernel), *_names(two))
    if (isinstance(plants, tuple) and len(plants) == 2 and hasattr(plants[0], "kernel")
            and isinstance(plants[1], np.ndarray)):
        return _Plants(plants[0].kernel, packed_rows(plants[1], plants[0].kernel),
                       *_names(plants[0]))
    try:
        arms = list(plants)
    except TypeError:
        arms = None
    if not arms or not all(hasattr(pl, "kernel") and hasattr(pl, "packed") for pl in arms):
        raise ValueError(f"plants: must be a plant (armbench.check_plant), a sequence of them, "
                         f"(plant, packed parameters) or packed two-link parameters "
                         f"(B, {N_PARAMS}), got {type(plants).__name__}")
    k0 = arms[0].kernel
    if not all(pl.kernel is k0 or (pl.kernel.xdot is k0.xdot and pl.kernel.n_params == k0.n_params)
               for pl in arms):
        raise ValueError("plants: a batch must be one kind of plant (one kernel)")
    return _Plants(arms[0].kernel, np.ascontiguousarray(np.stack([pl.packed for pl in arms])),
                   *_names(arms[0]))


def _check_api(controller, integrator, record_dt) -> None:
    """One-line errors naming the argument, for what the engine cannot use."""
    missing = [a for a in ("name", "sample_time", "step") if not hasattr(controller, a)]
    if missing:
        raise ValueError(f"controller: must follow the Controller protocol "
                         f"(armbench.check_controller); {type(controller).__name__} has no "
                         f"{', '.join(missing)}")
    if not isinstance(integrator, (RK4, AutoRK4)):
        raise ValueError(f"integrator: must be armbench.RK4 or armbench.AutoRK4, got "
                         f"{type(integrator).__name__}")
    if record_dt is not None and not (isinstance(record_dt, (int, float))
                                      and math.isfinite(record_dt) and record_dt > 0):
        raise ValueError(f"record_dt: must be a number > 0 s or None (every step), "
                         f"got {record_dt!r}")


def _check_size(steps, t_final: float, record_dt: float | None, nb: int, python: bool,
                nsig: int, nx: int, nu: int, prefixes: tuple[float, ...] = ()) -> None:
    """Refuse runs over the step-count or memory limits (:mod:`armbench.limits`); the runs
    to ``prefixes`` are kept beside the full ones."""
    fine = min(steps)
    n = check_steps("integrator.step", t_final, fine)
    every = 1 if (record_dt is None or python) else max(1, round(record_dt / fine))
    per = 8 * (2 * nx + 2 * nu + nsig + 2) * nb * (3 if python else 1)
    share = 1.0 + sum(prefixes) / t_final
    check_memory("record_dt", per * (n / every + 2) * len(steps) * share,
                 f"recording {nb} arm(s) over {n} steps")


def _check_signals(reference: Signal, dists: list[Signal], nq: int, nu: int) -> None:
    if channels(reference.program) > nq:
        raise ValueError(f"reference: has terms for joint {channels(reference.program)}; "
                         f"the plant has {nq} joints")
    for d in dists:
        if channels(d.program) > nu:
            raise ValueError(f"disturbance: has terms for input {channels(d.program)}; "
                             f"the plant has {nu} inputs")


def _check_law(controller, law, kernel: PlantKernel) -> None:
    if law is not None and law.n_q is not None and law.n_q != kernel.n_q:
        raise ValueError(f"controller: {controller.name!r} is written for {law.n_q} joints; "
                         f"the plant has {kernel.n_q}")
    nu = getattr(controller, "n_inputs", None)
    if nu is not None and nu != kernel.n_u:
        raise ValueError(f"controller: {controller.name!r} drives {nu} inputs; "
                         f"the plant has {kernel.n_u}")


def _check_prefixes(prefixes, t_final: float) -> tuple[float, ...]:
    try:
        pre = tuple(float(v) for v in prefixes)
    except (TypeError, ValueError):
        raise ValueError(f"prefixes: must be final times (s), got {prefixes!r}") from None
    for v in pre:
        if not (math.isfinite(v) and 0 < v < t_final):
            raise ValueError(f"prefixes: each must be > 0 and < t_final ({t_final:g} s), "
                             f"got {v:g}")
    if len(set(pre)) != len(pre):
        raise ValueError(f"prefixes: each final time once, got {list(pre)}")
    return tuple(sorted(pre))


def simulate_batch(plants, controller: Controller, reference: Signal | None = None,
                   disturbance: Signal | Sequence[Signal] | None = None, t_final: float = 15.0,
                   *, x0=None, integrator: RK4 | AutoRK4 | None = None,
                   record_dt: float | None = 1e-3, prefixes: Sequence[float] = ()
                   ) -> BatchResult:
    """Simulate ``B`` arms under one controller design.

    Parameters
    ----------
    plants:
        A plant (:class:`~armbench.plants.base.Plant`: :class:`TwoLinkArm`,
        :class:`~armbench.plants.PlanarArm`, a user's), a sequence of plants of one kind,
        ``(plant, packed)`` with ``packed (B, n_params)``, or packed two-link parameters
        ``(B, 9)``.
    controller:
        Any :class:`~armbench.controllers.base.Controller`.
    reference, disturbance:
        Signals (defaults: the paper's, SPEC section 3); ``disturbance`` may be one
        signal per arm.
    t_final:
        Final time (s); a multiple of the integration step.
    x0:
        Initial state ``(2 n_q,)`` or ``(B, 2 n_q)``; default ``[0, 0, 1, 0]`` for two
        joints, zero otherwise.
    integrator:
        :class:`RK4` or :class:`AutoRK4` (default).
    record_dt:
        Spacing of the recorded trajectories (s), rounded to a multiple of the step;
        ``None`` records every step.  Metrics always use every step.
    prefixes:
        Shorter final times (s) to run to as well: ``result.prefixes[tp]`` is the result
        with ``t_final = tp`` (every number the same to the last bit, its own step-halving
        check), read off the full run as it passes ``tp`` at each step the two checks
        share, so it costs little more than the full run (run by itself where it cannot
        be read off: a controller without a compiled law, the lane loop, or a step the
        full run's check did not try).
    """
    if not (isinstance(t_final, (int, float)) and math.isfinite(t_final) and t_final > 0):
        raise ValueError(f"t_final: must be a number > 0 s, got {t_final!r}")
    pre = _check_prefixes(prefixes, t_final)
    integrator = integrator if integrator is not None else AutoRK4()
    _check_api(controller, integrator, record_dt)
    pl = _as_plants(plants)
    kernel, p = pl.kernel, pl.packed
    nq, nx, nu = kernel.n_q, kernel.n_x, kernel.n_u
    reference = reference if reference is not None else paper_reference()
    if disturbance is None:
        disturbance = paper_disturbance()
    dists = [disturbance] if isinstance(disturbance, Signal) else list(disturbance)
    nb = p.shape[0]
    if len(dists) not in (1, nb):
        raise ValueError(f"disturbance: give one signal or one per arm ({nb}), got {len(dists)}")
    _check_signals(reference, dists, nq, nu)
    if x0 is None:
        x0 = DEFAULT_X0 if nx == 4 else np.zeros(nx)
    x0 = np.asarray(x0, dtype=float)
    if x0.shape not in ((nx,), (1, nx), (nb, nx)):
        raise ValueError(f"x0: must have shape ({nx},) or ({nb}, {nx}) "
                         f"({', '.join(pl.state_names)} per arm), got {x0.shape}")
    x0 = np.array(np.broadcast_to(x0, (nb, nx)), order="C")     # a writable copy: one signature
    if not np.all(np.isfinite(x0)):
        raise ValueError("x0: must be finite")
    ts = float(controller.sample_time)
    law = controller.compiled() if hasattr(controller, "compiled") else None
    _check_law(controller, law, kernel)
    ref = expanded(reference.program, nq)
    dprog = _pack_dist(dists, nu)
    if hasattr(controller, "bind"):
        controller.bind(reference, dists[0] if len(dists) == 1 else None)

    def run(h: float, t_end: float = t_final, cuts: tuple[float, ...] = ()):
        n = _ratio(t_end, h, "integrator.step (t_final)")
        rec_every = 1 if record_dt is None else max(1, round(record_dt / h))
        sps = _ratio(ts, h, "integrator.step (controller sample_time)") if ts > 0 else 1
        if law is None:
            raw = run_python(controller, kernel, x0, p, reference, dists, dprog, h, n,
                             rec_every, integrator.bound)
            return (raw, [None] * len(cuts)) if cuts else raw
        if ts == 0:
            mode = _loop.CONTINUOUS
        else:
            mode = _loop.DISCRETE if law.discrete else _loop.SAMPLED
        steps = tuple(_ratio(tp, h, "integrator.step (prefixes)") for tp in cuts)
        return run_compiled(kernel, law, mode, sps, ts, x0, p, ref, dprog, h, n, rec_every,
                            integrator.bound, lanes=LANES, splits=steps if cuts else None)

    def timed(halving):
        """The controller's time per evaluation, on states of the run the check chose
        (only that run's is reported: timing the others was 6 % of the paper study)."""
        raw = halving[1]
        if law is not None and math.isnan(raw.controller_step_s):
            raw.controller_step_s = time_law(kernel, law, raw, ref, dprog)
        return halving

    parts: dict[float, list[Raw | None]] = {}     # by step: the prefixes read off the full run

    def run_full(h: float) -> Raw:
        if not pre:
            return run(h)
        raw, parts[h] = run(h, t_final, pre)
        return raw

    def run_prefix(c: int) -> Callable[[float], Raw]:
        def one(h: float) -> Raw:
            got = parts.get(h, [None] * len(pre))[c]
            return got if got is not None else run(h, pre[c])
        return one

    _check_size(integrator.steps(), t_final, record_dt, nb, law is None,
                len(getattr(controller, "signal_names", ())), nx, nu, pre)
    wall0 = time.perf_counter()
    out = _batch_result(controller, pl, timed(run_halving(integrator, run_full, nx, nu)),
                        t_final, wall0)
    for c, tp in enumerate(pre):
        wall0 = time.perf_counter()
        out.prefixes[tp] = _batch_result(controller, pl,
                                         timed(run_halving(integrator, run_prefix(c), nx, nu)),
                                         tp, wall0, read_off=t_final)
    return out


def _batch_result(controller, pl: _Plants, halving, t_final: float, wall0: float,
                  read_off: float | None = None) -> BatchResult:
    """A :class:`BatchResult` from :func:`.engine.halving.run_halving`'s result;
    ``read_off``: the final time of the run it was read off (``timing["read_off_s"]``: its
    wall time then counts only what it did not share)."""
    h, raw, convs, status = halving
    nx, nu = pl.kernel.n_x, pl.kernel.n_u
    wall = time.perf_counter() - wall0
    mets = {}
    for name, (o, k) in _loop.metric_layout(nx, nu).items():
        arr = raw.metrics[:, o:o + k].copy()
        arr[raw.status != _loop.OK] = np.nan
        mets[name] = arr
    names = tuple(getattr(controller, "signal_names", ()))
    sig = {nm: raw.s[:, :, i] for i, nm in enumerate(names)}
    timing = {"wall_s": wall, "controller_step_s": raw.controller_step_s,
              "steps_per_run": float(round(t_final / h))}
    if read_off is not None:
        timing["read_off_s"] = float(read_off)
    return BatchResult(controller.name, raw.t, raw.x, raw.xd, raw.u, raw.d, sig, status, h,
                       raw.t_div, convs, mets, timing, getattr(controller, "diagnose", None),
                       pl.state_names, pl.input_names)


def simulate(plant=None, controller: Controller | None = None, reference: Signal | None = None,
             disturbance: Signal | None = None, t_final: float = 15.0, *, x0=None,
             integrator: RK4 | AutoRK4 | None = None, record_dt: float | None = 1e-3,
             prefixes: Sequence[float] = ()) -> Result:
    """Simulate one arm in closed loop and return a :class:`~armbench.results.Result`.

    See :func:`simulate_batch` for the parameters; ``plant`` defaults to the paper's arm.
    """
    if controller is None:
        raise ValueError("controller: required")
    plant = plant if plant is not None else TwoLinkArm()
    br = simulate_batch(plant, controller, reference, disturbance, t_final, x0=x0,
                        integrator=integrator, record_dt=record_dt, prefixes=prefixes)
    return br[0]
