"""Paired Monte-Carlo robustness study: chunked, resumable, local or on Dask.

Sample ``i`` is one perturbed arm, disturbance and initial state, drawn from the
scenario's ``[uncertainty]`` table with ``SeedSequence([seed, i])`` (see
:mod:`armbench.studies.uncertainty`); every controller sees the same sample, so
comparisons are paired.  Samples are simulated in chunks; each finished chunk is
written atomically to ``DIR/chunks/`` so an interrupted run (Ctrl-C, a lost worker)
resumes from the chunks on disk without losing or repeating a sample.  The same
chunk function runs in-process or on Dask workers, so both give identical numbers.

Integration: each controller runs at a fixed step, by default the step at which the
nominal arm converged (the scenario's integrator), or ``step`` if given.  Convergence
is established on the nominal arm only; every sample still reports divergence.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import __version__
from ..integrators import RK4
from ..signals import Signal
from ..signals import program as P
from ..simulate import simulate, simulate_batch
from .scenario import Scenario, ScenarioError
from .uncertainty import draw_arm

__all__ = ["MonteCarloPlan", "plan", "run_chunk", "run_montecarlo"]

METRIC_COLS = [f"{m}_e{i + 1}" for m in ("IAE", "ITAE", "ISE", "ITSE") for i in range(4)] + \
    ["peak_u1", "peak_u2", "effort_u1", "effort_u2"]


@dataclass(frozen=True)
class MonteCarloPlan:
    """What a run computes; stored with the chunks so a resume checks it matches."""

    scenario: dict
    scenario_hash: str
    samples: int
    seed: int
    chunk_size: int
    steps: dict[str, float]

    def to_dict(self) -> dict:
        return {"armbench_version": __version__, "scenario_hash": self.scenario_hash,
                "samples": self.samples, "seed": self.seed, "chunk_size": self.chunk_size,
                "steps": self.steps}

    @property
    def n_chunks(self) -> int:
        return math.ceil(self.samples / self.chunk_size)

    def chunk_range(self, k: int) -> tuple[int, int]:
        return k * self.chunk_size, min(self.samples, (k + 1) * self.chunk_size)


def plan(sc: Scenario, samples: int, seed: int, chunk_size: int = 50,
         step: float | None = None) -> MonteCarloPlan:
    """Validate the settings and fix each controller's step (a nominal run if needed)."""
    if not (isinstance(samples, int) and samples >= 1):
        raise ScenarioError(f"--samples: must be an integer >= 1, got {samples!r}")
    if not (isinstance(chunk_size, int) and chunk_size >= 1):
        raise ScenarioError(f"--chunk-size: must be an integer >= 1, got {chunk_size!r}")
    if not sc.uncertainty:
        raise ScenarioError("uncertainty: the scenario declares no [uncertainty] table; "
                            "nothing to sample")
    steps = {}
    for c in sc.controllers:
        if step is not None:
            h = float(step)
        elif sc.integrator.method == "rk4":
            h = sc.integrator.step
        else:
            r = simulate(sc.plant.build(), c.build(), sc.reference.build(),
                         sc.disturbance.build(), sc.t_final, x0=sc.x0,
                         integrator=sc.integrator.build(), record_dt=0.1)
            h = r.step
        steps[c.name] = h
        for hh in (h,):
            n = round(sc.t_final / hh)
            if abs(n * hh - sc.t_final) > 1e-9 * sc.t_final:
                raise ScenarioError(f"--step: {hh:g} s must divide t_final = {sc.t_final:g} s")
    return MonteCarloPlan(sc.to_dict(), sc.hash(), samples, seed, chunk_size, steps)


def _perturbed_disturbance(base: np.ndarray, amp, omega, phase) -> Signal:
    prog = base.copy()
    for row in prog:
        j = int(row[P.CHANNEL])
        if int(row[P.KIND]) == P.SINE:
            row[P.B] *= omega[j]
            row[P.C] += phase[j]
        row[P.GAIN] *= amp[j]
    return Signal(tuple(tuple(float(v) for v in r) for r in prog))


def sample_inputs(sc: Scenario, unc: dict, seed: int, lo: int, hi: int):
    """Packed plant parameters ``(n, 9)``, disturbances and initial states of samples lo..hi-1."""
    base = sc.plant.params
    prog = sc.disturbance.build().program
    packed, dists, x0s, draws = [], [], [], []
    for i in range(lo, hi):
        params, dr, redraws = draw_arm(unc, seed, i, base)
        dr.plant_factors["redraws"] = float(redraws)
        packed.append(params.packed(sc.plant.friction_eps))
        dists.append(_perturbed_disturbance(prog, dr.amplitude, dr.omega, dr.phase))
        x0s.append(np.asarray(sc.x0) + np.asarray(dr.x0_offset))
        draws.append(dr)
    return np.array(packed), dists, np.array(x0s), draws


def run_chunk(scenario: dict, seed: int, lo: int, hi: int, steps: dict[str, float]):
    """Simulate samples ``lo..hi-1`` for every controller; a pandas DataFrame, one row each.

    A pure function of its arguments (it runs in-process or on a Dask worker alike).
    """
    import pandas as pd

    sc = Scenario.from_dict(scenario)
    unc = dict(sc.uncertainty)
    packed, dists, x0s, draws = sample_inputs(sc, unc, seed, lo, hi)
    rows = []
    for c in sc.controllers:
        br = simulate_batch(packed, c.build(), sc.reference.build(), dists, sc.t_final,
                            x0=x0s, integrator=RK4(steps[c.name], check=False),
                            record_dt=sc.t_final)
        for k in range(hi - lo):
            rec = {"sample": lo + k, "controller": c.name, "status": br.status[k].value,
                   "diverged_at": float(br.diverged_at[k]), "step": steps[c.name]}
            for m in ("IAE", "ITAE", "ISE", "ITSE"):
                for i in range(4):
                    rec[f"{m}_e{i + 1}"] = float(br.metrics[m][k, i])
            for j in range(2):
                rec[f"peak_u{j + 1}"] = float(br.metrics["peak_u"][k, j])
                rec[f"effort_u{j + 1}"] = float(br.metrics["effort"][k, j])
            dr = draws[k]
            for p, f in dr.plant_factors.items():
                rec["redraws" if p == "redraws" else f"factor_{p}"] = f
            for j in range(2):
                rec[f"d_amplitude{j + 1}"] = dr.amplitude[j]
                rec[f"d_omega{j + 1}"] = dr.omega[j]
                rec[f"d_phase{j + 1}"] = dr.phase[j]
            rows.append(rec)
    df = pd.DataFrame(rows)
    df["iae_pos"] = df["IAE_e1"] + df["IAE_e3"]
    return df


# ----------------------------------------------------------------------------- storage
def _chunk_path(folder: Path, k: int) -> Path:
    return folder / f"chunk-{k:05d}.parquet"


def _write_chunk(folder: Path, k: int, df) -> None:
    tmp = folder / f".chunk-{k:05d}.{os.getpid()}.tmp"
    df.to_parquet(tmp, index=False)
    os.replace(tmp, _chunk_path(folder, k))


def _prepare(folder: Path, pl: MonteCarloPlan, resume: bool) -> set[int]:
    """Create or check the chunk folder; returns the chunks already done."""
    folder.mkdir(parents=True, exist_ok=True)
    manifest = folder / "plan.json"
    want = pl.to_dict()
    if manifest.exists():
        have = json.loads(manifest.read_text())
        same = {k: have.get(k) for k in want if k != "armbench_version"} == \
            {k: v for k, v in want.items() if k != "armbench_version"}
        if not same:
            if not resume:
                for p in folder.glob("chunk-*.parquet"):
                    p.unlink()
            else:
                raise ScenarioError(f"--resume: {folder} holds chunks of a different run "
                                    "(scenario, samples, seed, chunk size or steps differ); "
                                    "use another --out or --fresh")
    if not resume:
        for p in folder.glob("chunk-*.parquet"):
            p.unlink()
    manifest.write_text(json.dumps(want, indent=2))
    for p in folder.glob(".chunk-*.tmp"):
        p.unlink()
    return {int(p.stem.split("-")[1]) for p in folder.glob("chunk-*.parquet")
            if int(p.stem.split("-")[1]) < pl.n_chunks}


def run_montecarlo(pl: MonteCarloPlan, out: Path, *, scheduler: str | None = None,
                   workers: int | None = None, resume: bool = True,
                   on_chunk: Callable[[int, int], None] | None = None):
    """Run (or resume) every chunk and return all per-sample rows as one DataFrame."""
    import pandas as pd

    folder = Path(out) / "chunks"
    done = _prepare(folder, pl, resume)
    todo = [k for k in range(pl.n_chunks) if k not in done]
    tick = on_chunk or (lambda a, b: None)
    tick(len(done), pl.n_chunks)
    if todo:
        if scheduler is None and not workers:
            for k in todo:
                lo, hi = pl.chunk_range(k)
                _write_chunk(folder, k, run_chunk(pl.scenario, pl.seed, lo, hi, pl.steps))
                done.add(k)
                tick(len(done), pl.n_chunks)
        else:
            _run_dask(pl, folder, todo, done, scheduler, workers, tick)
    frames = [pd.read_parquet(_chunk_path(folder, k)) for k in range(pl.n_chunks)]
    df = pd.concat(frames, ignore_index=True)
    return df.sort_values(["controller", "sample"], kind="stable").reset_index(drop=True)


def _run_dask(pl, folder, todo, done, scheduler, workers, tick) -> None:
    from distributed import Client, LocalCluster, as_completed

    cluster = None
    if scheduler is not None:
        client = Client(scheduler, timeout="20s")
    else:
        cluster = LocalCluster(n_workers=int(workers), threads_per_worker=1, processes=True,
                               host="127.0.0.1", dashboard_address=None)
        client = Client(cluster)
    try:
        futs = {}
        for k in todo:
            lo, hi = pl.chunk_range(k)
            f = client.submit(run_chunk, pl.scenario, pl.seed, lo, hi, pl.steps,
                              key=f"armbench-chunk-{pl.scenario_hash}-{pl.seed}-{k}",
                              retries=3, pure=False)
            futs[f] = k
        for f in as_completed(futs):
            k = futs[f]
            _write_chunk(folder, k, f.result())
            done.add(k)
            tick(len(done), pl.n_chunks)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()

