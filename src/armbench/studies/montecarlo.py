"""Paired Monte-Carlo robustness study: chunked, resumable, local or on Dask.

Sample ``i`` is one perturbed arm, disturbance and initial state, drawn from the
scenario's ``[uncertainty]`` table with ``SeedSequence([seed, i])`` (see
:mod:`armbench.studies.uncertainty`); every controller sees the same sample, so
comparisons are paired.  Samples are simulated in chunks; each finished chunk is
written atomically to ``DIR/chunks/`` so an interrupted run (Ctrl-C, a lost worker)
resumes from the chunks on disk without losing or repeating a sample.  The same
chunk function runs in-process (on ``threads`` threads: the compiled loops release the
GIL) or on Dask workers, so all give identical numbers.

Integration: each controller runs at a fixed step ``h``: by default the step at which
the nominal arm converged under the scenario's step halving (where the nominal run
does not converge, the coarsest step at which it stayed bounded), or ``step`` if
given.  Every sample is checked as the nominal run was: it is run again at ``2 h``
and reported ``not_converged`` when IAE or ITAE changed by more than ``rtol``
(``step_change`` holds the change), ``diverged`` when it left the bound at both steps.
A sample that diverged at one of the two steps only is ``not_converged``: whether it
diverges is not resolved by the step (the summary counts them,
``status_changes_with_step``).  The plan records this rule (``divergence_rule``), so
chunks classified under another rule are recomputed.

Fuzzy controllers run with tabulated inference by default (``fuzzy_inference =
"table"``, :mod:`armbench.controllers.fuzzy.table`), about 25 times faster than the
exact Mamdani inference; the plan measures, on the nominal arm at the Monte-Carlo step,
how far the table moves IAE and ITAE from the exact inference, and the summary reports
it.  ``fuzzy_inference = "exact"`` runs the exact inference on every sample.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import __version__
from ..integrators import RK4
from ..simulate import simulate
from .folders import claim_output, marker_kind, write_marker
from .mc_chunks import ChunkStore, plan_fingerprint
from .mc_samples import METRIC_COLS, metric_cols, run_chunk, sample_inputs  # noqa: F401
from .scenario import Scenario, ScenarioError

__all__ = ["ClusterError", "MonteCarloPlan", "plan", "run_chunk", "run_montecarlo",
           "start_local_cluster"]

@dataclass(frozen=True)
class MonteCarloPlan:
    """What a run computes; stored with the chunks so a resume checks it matches."""

    scenario: dict
    scenario_hash: str
    samples: int
    seed: int
    chunk_size: int
    steps: dict[str, float]
    check_steps: dict[str, float]
    rtol: float = 1e-3
    atol: float = 1e-6
    fuzzy_inference: str = "table"
    table_check: dict | None = None
    notes: tuple[str, ...] = ()
    #: diverged only when the sample diverged at the step and at the check step
    divergence_rule: str = "both_steps"

    def to_dict(self) -> dict:
        return {"armbench_version": __version__, "scenario_hash": self.scenario_hash,
                "samples": self.samples, "seed": self.seed, "chunk_size": self.chunk_size,
                "steps": self.steps, "check_steps": self.check_steps, "rtol": self.rtol,
                "atol": self.atol, "fuzzy_inference": self.fuzzy_inference,
                "table_check": self.table_check, "notes": list(self.notes),
                "divergence_rule": self.divergence_rule}

    @property
    def n_chunks(self) -> int:
        return math.ceil(self.samples / self.chunk_size)

    def chunk_range(self, k: int) -> tuple[int, int]:
        return k * self.chunk_size, min(self.samples, (k + 1) * self.chunk_size)


def _with_inference(sc: Scenario, inference: str | None) -> Scenario:
    """``sc`` with every fuzzy controller set to ``inference`` (``None``: unchanged)."""
    if inference is None:
        return sc
    d = sc.to_dict()
    for c in d["controllers"]:
        if c.get("type") == "fuzzy":
            c["inference"] = inference
    return Scenario.from_dict(d)


def _divides(t_final: float, h: float) -> bool:
    n = round(t_final / h)
    return n >= 1 and abs(n * h - t_final) <= 1e-9 * t_final


def plan(sc: Scenario, samples: int, seed: int, chunk_size: int = 50,
         step: float | None = None, fuzzy_inference: str | None = "table",
         threads: int | None = None) -> MonteCarloPlan:
    """Validate the settings and fix each controller's step (a nominal run if needed).

    ``threads > 1`` runs the controllers' nominal runs in parallel threads.
    """
    if not (isinstance(samples, int) and samples >= 1):
        raise ScenarioError(f"--samples: must be an integer >= 1, got {samples!r}")
    from ..limits import LimitError, check_memory

    try:   # the per-sample rows of every controller, held together at the end
        check_memory("--samples", samples * len(sc.controllers) * 64 * 8 * 2,
                     f"{samples} samples of {len(sc.controllers)} controller(s)")
    except LimitError as exc:
        raise ScenarioError(str(exc)) from None
    if not (isinstance(chunk_size, int) and chunk_size >= 1):
        raise ScenarioError(f"--chunk-size: must be an integer >= 1, got {chunk_size!r}")
    if fuzzy_inference not in (None, "table", "exact"):
        raise ScenarioError(f"--fuzzy-inference: must be 'table' or 'exact', "
                            f"got {fuzzy_inference!r}")
    if not sc.uncertainty:
        raise ScenarioError("uncertainty: the scenario declares no [uncertainty] table; "
                            "nothing to sample")
    sc = _with_inference(sc, fuzzy_inference)
    integ = sc.integrator.build()
    if threads and threads > 1 and len(sc.controllers) > 1:
        from concurrent.futures import ThreadPoolExecutor

        with ThreadPoolExecutor(min(threads, len(sc.controllers))) as ex:
            parts = list(ex.map(lambda c: _plan_one(sc, c, step, integ), sc.controllers))
    else:
        parts = [_plan_one(sc, c, step, integ) for c in sc.controllers]
    steps = {c.name: p[0] for c, p in zip(sc.controllers, parts, strict=True)}
    checks = {c.name: p[1] for c, p in zip(sc.controllers, parts, strict=True)}
    notes = [p[2] for p in parts if p[2]]
    table_check = {c.name: p[3] for c, p in zip(sc.controllers, parts, strict=True) if p[3]}
    return MonteCarloPlan(sc.to_dict(), sc.hash(), samples, seed, chunk_size, steps, checks,
                          integ.rtol, integ.atol, fuzzy_inference or "scenario",
                          table_check or None, tuple(notes))


def _plan_one(sc: Scenario, c, step: float | None, integ):
    """One controller's step, check step, note and table check (a nominal run if needed)."""
    ctrl = c.build(sc.plant.build())
    note = None
    if step is not None:
        h = float(step)
    elif sc.integrator.method == "rk4":
        h = sc.integrator.step
    else:
        r = simulate(sc.plant.build(), ctrl, sc.reference.build(), sc.disturbance.build(),
                     sc.t_final, x0=sc.x0, integrator=integ, record_dt=sc.t_final)
        h = r.step
        if not r.convergence.converged:
            bounded = [hh for hh, ch in zip(r.convergence.steps, r.convergence.changes,
                                            strict=False) if math.isfinite(ch)]
            if bounded:
                h = bounded[0]
            note = (f"{c.name}: the nominal run does not converge under step halving "
                    f"(changes {', '.join(f'{x:.2g}' for x in r.convergence.changes)});"
                    f" samples run at {h:g} s, the coarsest bounded step, and are "
                    "checked like every sample")
    if not _divides(sc.t_final, h):
        raise ScenarioError(f"--step: {h:g} s must divide t_final = {sc.t_final:g} s")
    ts = c.sample_time
    if ts and not (_divides(ts, h) and _divides(ts, 2 * h if _divides(sc.t_final, 2 * h) else h / 2)):
        raise ScenarioError(f"--step: {h:g} s (and its check step) must divide controllers "
                            f"'{c.name}' sample_time = {ts:g} s")
    check = 2 * h if _divides(sc.t_final, 2 * h) else h / 2
    table = _table_check(sc, c, ctrl, h) if getattr(ctrl, "inference", None) == "table" else None
    return h, check, note, table


def _table_check(sc: Scenario, spec, ctrl, h: float) -> dict:
    """How far a tabulated fuzzy controller moves the nominal run from exact inference."""
    import dataclasses

    exact = dataclasses.replace(spec, settings=dataclasses.replace(spec.settings,
                                                                   inference="exact")).build()
    runs = [simulate(sc.plant.build(), cc, sc.reference.build(), sc.disturbance.build(),
                     sc.t_final, x0=sc.x0, integrator=RK4(h, check=False), record_dt=sc.t_final)
            for cc in (ctrl, exact)]
    if any(r.status.value == "diverged" for r in runs):
        dev = math.inf
    else:
        a, b = (np.r_[r.metrics["IAE"], r.metrics["ITAE"]] for r in runs)
        dev = float(np.max(np.abs(a - b) / np.abs(b)))
    return {"nominal_max_relative_deviation": dev, "tables": ctrl.accuracy()}


# ----------------------------------------------------------------------------- storage
def _prepare(out: Path, pl: MonteCarloPlan, resume: bool) -> ChunkStore:
    """Create or check the chunk folder; invalid chunks are set aside."""
    out = Path(out)
    if marker_kind(out) is None:
        out.mkdir(parents=True, exist_ok=True)
        write_marker(out, "montecarlo")
    folder = out / "chunks"
    folder.mkdir(parents=True, exist_ok=True)
    store = ChunkStore(folder, pl, [c["name"] for c in pl.scenario["controllers"]])
    manifest = folder / "plan.json"
    want = pl.to_dict()
    try:
        have = json.loads(manifest.read_text()) if manifest.exists() else None
    except (OSError, ValueError):
        have = None                  # unreadable: the chunks' own stamps decide
    if isinstance(have, dict):
        same = plan_fingerprint(have) == store.fingerprint
        if not same and resume:
            raise ScenarioError(f"--out: {out} holds chunks of a different run "
                                "(scenario or the files it reads, samples, seed, chunk size or "
                                "steps differ); use another --out or --fresh")
    if not resume:
        for p in folder.glob("chunk-*.parquet"):
            p.unlink()
    # results of an earlier run are rewritten at the end of this one: until then, none
    for name in ("samples.parquet", "summary.json", "summary.md"):
        (out / name).unlink(missing_ok=True)
    for png in (out / "figures").glob("*.png"):
        png.unlink()
    tmp = folder / f".plan.{os.getpid()}.tmp"
    tmp.write_text(json.dumps(want, indent=2))
    os.replace(tmp, manifest)
    for p in folder.glob(".chunk-*.tmp"):
        p.unlink()
    return store


def run_montecarlo(pl: MonteCarloPlan, out: Path, *, scheduler: str | None = None,
                   workers: int | None = None, resume: bool = True,
                   on_chunk: Callable[[int, int], None] | None = None, cluster=None,
                   threads: int = 1, claimed: bool = False, notes: list[str] | None = None):
    """Run (or resume) every chunk and return all per-sample rows as one DataFrame.

    In-process (no ``scheduler``, ``workers`` or ``cluster``) the chunks run on
    ``threads`` threads (the compiled loops release the GIL); every chunk is written by
    the calling thread as it completes.  ``cluster``: a ``(cluster, client)`` pair from
    :func:`start_local_cluster` to use (and close) instead of starting one.  ``out``
    is checked and locked (:func:`~armbench.studies.folders.claim_output`) unless the
    caller already holds it (``claimed``); lines about chunks set aside and folders
    recovered are appended to ``notes``.
    """
    if not claimed:
        with claim_output(out, "montecarlo", notes=notes):
            return run_montecarlo(pl, out, scheduler=scheduler, workers=workers, resume=resume,
                                  on_chunk=on_chunk, cluster=cluster, threads=threads,
                                  claimed=True, notes=notes)
    store = _prepare(Path(out), pl, resume)
    done = store.valid_chunks() if resume else set()
    if notes is not None:
        notes.extend(store.notes)
    todo = [k for k in range(pl.n_chunks) if k not in done]
    tick = on_chunk or (lambda a, b: None)
    tick(len(done), pl.n_chunks)
    if todo:
        if scheduler is None and not workers and cluster is None:
            _run_local(pl, store, todo, done, tick, threads)
        else:
            _run_dask(pl, store, todo, done, scheduler, workers, tick, cluster)
    elif cluster is not None:
        cluster[1].close()
        cluster[0].close()
    return store.load_all()


def _store(results, pl, store: ChunkStore, done, tick) -> None:
    """Write each ``(chunk, rows)`` of ``results`` as it arrives, and count it done."""
    for k, df in results:
        store.write(k, df)
        done.add(k)
        tick(len(done), pl.n_chunks)


def _run_local(pl, store, todo, done, tick, threads: int) -> None:
    def one(k):
        lo, hi = pl.chunk_range(k)
        return run_chunk(pl.scenario, pl.seed, lo, hi, pl.steps, pl.check_steps, pl.rtol,
                         pl.atol, pl.scenario_hash)

    if threads <= 1 or len(todo) <= 1:
        _store(((k, one(k)) for k in todo), pl, store, done, tick)
        return
    from concurrent.futures import ThreadPoolExecutor, as_completed

    warm_worker(pl.scenario)          # kernels and tables once, before the threads race
    ex = ThreadPoolExecutor(threads)
    try:
        futs = {ex.submit(one, k): k for k in todo}
        _store(((futs[f], f.result()) for f in as_completed(futs)), pl, store, done, tick)
    finally:
        # on an interrupt: drop the chunks not started; those running finish unwritten
        ex.shutdown(wait=False, cancel_futures=True)


def warm_worker(scenario: dict) -> None:
    """Load the compiled kernels and build the scenario's controllers (tables included)."""
    from ..engine.specialise import warm

    sc = Scenario.from_dict(scenario)
    plant = sc.plant.build()
    for c in sc.controllers:
        law = c.build(plant).compiled()
        if law is None:            # a controller called from Python: nothing to load
            continue
        warm(plant.kernel, law)


class ClusterError(RuntimeError):
    """A Dask cluster that cannot be started or reached; the message is one line."""


def start_local_cluster(workers: int, scenario: dict | None = None, warm=None):
    """A loopback LocalCluster and its client; with ``scenario`` the workers are warmed
    (by ``warm(scenario)``, default :func:`warm_worker`).  Raises :class:`ClusterError`
    when a worker dies or the cluster fails while starting."""
    from distributed import Client, LocalCluster

    cluster = client = None
    try:
        cluster = LocalCluster(n_workers=int(workers), threads_per_worker=1, processes=True,
                               host="127.0.0.1", dashboard_address=None)
        client = Client(cluster)
        if scenario is not None:
            client.run(warm or warm_worker, scenario)
            if len(client.scheduler_info()["workers"]) < int(workers):
                raise RuntimeError("a worker died while loading the kernels")
    except Exception as exc:
        for c in (client, cluster):
            if c is not None:
                with contextlib.suppress(Exception):
                    c.close()
        raise ClusterError(f"--workers: the local Dask cluster failed to start "
                           f"({type(exc).__name__}: {' '.join(str(exc).split())}); "
                           "rerun, or use fewer --workers") from None
    return cluster, client


def _run_dask(pl, store, todo, done, scheduler, workers, tick, started=None) -> None:
    from distributed import Client, as_completed

    cluster = None
    if started is not None:
        cluster, client = started
    elif scheduler is not None:
        try:
            client = Client(scheduler, timeout="20s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise ClusterError(f"--scheduler {scheduler!r}: cannot connect "
                               f"({' '.join(str(exc).split())})") from None
    else:
        cluster, client = start_local_cluster(workers)
    try:
        futs = {}
        for k in todo:
            lo, hi = pl.chunk_range(k)
            f = client.submit(run_chunk, pl.scenario, pl.seed, lo, hi, pl.steps,
                              pl.check_steps, pl.rtol, pl.atol, pl.scenario_hash,
                              key=f"armbench-chunk-{pl.scenario_hash}-{pl.seed}-{k}",
                              retries=3, pure=False)
            futs[f] = k
        _store(((futs[f], f.result()) for f in as_completed(futs)), pl, store, done, tick)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
