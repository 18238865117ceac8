"""``armbench montecarlo``: the paired Monte-Carlo robustness study from the command line."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Annotated

import typer

from ._cli_common import SCENARIO_HELP, _cores, _inputs, _print_notes, _scenario
from ._console import UserError, progress, say

__all__ = ["montecarlo"]

_progress = progress


def montecarlo(
    scenario: Annotated[Path | None, typer.Argument(help=SCENARIO_HELP)] = None,
    samples: Annotated[int, typer.Option(help="Number of paired samples.", min=1)] = 100,
    seed: Annotated[int, typer.Option(help="Base seed of the draws (an integer >= 0).",
                                      min=0)] = 0,
    out_dir: Annotated[Path, typer.Option("--out", help="Results folder (chunks kept for resume).")]
    = Path("results/montecarlo"),
    chunk_size: Annotated[int, typer.Option(help="Samples per chunk (task).", min=1)] = 25,
    step: Annotated[float | None, typer.Option(
        help="Fixed RK4 step for every controller (s); default: each one's converged step on "
             "the nominal arm.")] = None,
    scheduler: Annotated[str | None, typer.Option(
        help="Dask scheduler address, e.g. tcp://127.0.0.1:8786.")] = None,
    workers: Annotated[int | None, typer.Option(
        help="Start a local Dask cluster with this many worker processes.", min=1)] = None,
    fresh: Annotated[bool, typer.Option(help="Ignore chunks of an earlier run.")] = False,
    threads: Annotated[int | None, typer.Option(
        help="Threads of the in-process run (and of the nominal runs that fix the steps); "
             "default: every core.", min=1)] = None,
    fuzzy_inference: Annotated[str, typer.Option(
        help="Fuzzy controllers' inference: 'table' (tabulated, checked against the exact "
             "inference on the nominal arm) or 'exact'.")] = "table",
) -> None:
    """Paired Monte-Carlo robustness study over the scenario's [uncertainty] table."""
    import json

    from .studies.folders import check_output, claim_output
    from .studies.mc_chunks import write_samples
    from .studies.mc_summary import summarize, summary_markdown, write_plots
    from .studies.montecarlo import plan, run_montecarlo
    from .studies.outputs import clean_json

    if fuzzy_inference not in ("table", "exact"):
        raise UserError(f"--fuzzy-inference: must be 'table' or 'exact', got {fuzzy_inference!r}")
    if step is not None and not (step > 0 and step < float("inf")):
        raise UserError(f"--step: must be a finite number > 0 s, got {step}")
    if scheduler is not None:
        _check_scheduler(scheduler)
    sc = _scenario(scenario)
    check_output(out_dir, "montecarlo", _inputs(scenario, sc))
    if not sc.uncertainty:
        from .studies.uncertainty import default_uncertainty

        sc = sc.replace(uncertainty=default_uncertainty(sc.plant.settings))
        say("no [uncertainty] in the scenario: every parameter uniform +-20 %")
    if step is not None:
        from .limits import check_steps

        check_steps("--step", sc.t_final, step)
    n_threads = threads or _cores()
    notes: list[str] = []
    with claim_output(out_dir, "montecarlo", _inputs(scenario, sc), notes):
        _print_notes(notes)
        notes.clear()
        started = None
        if workers and scheduler is None:
            # the cluster starts, and its workers load the kernels, while the plan runs
            from concurrent.futures import ThreadPoolExecutor

            from .studies.montecarlo import _with_inference, start_local_cluster

            warm = _with_inference(sc, fuzzy_inference).to_dict()
            pool = ThreadPoolExecutor(1)
            started = pool.submit(start_local_cluster, workers, warm)
            pool.shutdown(wait=False)
        try:
            pl = plan(sc, samples, seed, chunk_size, step, fuzzy_inference, threads=n_threads)
            cluster = None if started is None else _cluster(started)
        except BaseException:
            if started is not None and started.done() and started.exception() is None:
                cl, client = started.result()
                client.close()
                cl.close()
            raise
        for n in pl.notes:
            say(n)
        if scheduler is not None or workers or n_threads > 1:
            import threading

            from .studies.mc_summary import preload

            threading.Thread(target=preload, daemon=True).start()   # while the chunks compute
        with _progress() as prog:
            task = prog.add_task("monte carlo chunks", total=pl.n_chunks)

            def tick(done: int, total: int) -> None:
                prog.update(task, completed=done)

            df = run_montecarlo(pl, out_dir, scheduler=scheduler, workers=workers,
                                resume=not fresh, on_chunk=tick, threads=n_threads,
                                cluster=cluster, claimed=True, notes=notes)
        _print_notes(notes)
        write_samples(df, out_dir)
        s = summarize(df, seed)
        s["plan"] = pl.to_dict()
        (out_dir / "summary.json").write_text(json.dumps(clean_json(s), indent=2))
        (out_dir / "summary.md").write_text(summary_markdown(s))
        write_plots(df, out_dir / "figures")
    for c, r in s["controllers"].items():
        m = r["metrics"]["iae_pos"]
        txt = "all diverged" if m is None else (
            f"{s['iae_pos']} mean {m['mean']:.4g} [{m['ci95'][0]:.4g}, {m['ci95'][1]:.4g}]")
        nc = f", {r['not_converged']} not converged" if r["not_converged"] else ""
        say(f"{c}: {r['diverged']}/{r['n']} diverged{nc}; {txt}")
    say(s["verdict"])
    say(f"written: {out_dir / 'samples.parquet'}, summary.json, summary.md, figures/")


_SCHEDULER = re.compile(r"^(tcp|tls|inproc|ucx|ws|wss)://(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+)"
                        r":(\d{1,5})$")


def _check_scheduler(address: str) -> None:
    m = _SCHEDULER.match(address)
    if m is None or not 0 < int(m.group(3)) < 65536:
        raise UserError(f"--scheduler: must be an address such as tcp://127.0.0.1:8786 "
                        f"(protocol://host:port, port 1-65535), got {address!r}")


def _cluster(started):
    """The local Dask cluster started in the background (its errors are one line)."""
    return started.result()
