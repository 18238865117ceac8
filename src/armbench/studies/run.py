"""``armbench run``: simulate every controller of a scenario and write the results."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from .. import __version__
from ..results import Result
from ..simulate import simulate
from .outputs import atomic_folder, result_record, write_json, write_timeseries
from .scenario import Scenario

__all__ = ["run_scenario", "write_run"]


def run_scenario(sc: Scenario, *, on_start: Callable[[str], None] | None = None,
                 controllers: list[str] | None = None) -> dict[str, Result]:
    """Simulate each controller of ``sc`` (or those named) on the nominal arm."""
    arm = sc.plant.build()
    ref = sc.reference.build()
    dist = sc.disturbance.build()
    integ = sc.integrator.build()
    out = {}
    for spec in sc.controllers:
        if controllers is not None and spec.name not in controllers:
            continue
        if on_start:
            on_start(spec.name)
        ctrl = spec.build(arm)
        out[spec.name] = simulate(arm, ctrl, ref, dist, sc.t_final, x0=sc.x0, integrator=integ,
                                  record_dt=sc.integrator.record_dt)
    return out


def metrics_document(sc: Scenario, results: dict[str, Result]) -> dict:
    return {
        "armbench_version": __version__,
        "scenario": sc.name,
        "scenario_hash": sc.hash(),
        "t_final": sc.t_final,
        "controllers": {n: result_record(r) for n, r in results.items()},
    }


def write_run(out: str | Path, sc: Scenario, results: dict[str, Result], *,
              figures: bool = True) -> Path:
    """Write metrics.json, timeseries_<name>.csv, scenario.toml and the comparison report
    (report.md, report.html, ``figures/*.png`` unless ``figures`` is false) into ``out``
    atomically; the folder's marker lists every file written."""
    # imported here: matplotlib is loaded only when a report is written
    from ..report.compare import write_comparison

    with atomic_folder(out, "run") as stage:
        write_json(stage / "metrics.json", metrics_document(sc, results))
        for name, r in results.items():
            write_timeseries(stage / f"timeseries_{name}.csv", r)
        (stage / "scenario.toml").write_text(sc.to_toml())
        write_comparison(stage, sc, results, figures=figures)
    return Path(out)
