"""``armbench tune`` and ``armbench compare``: tuning on Optuna and the fair comparison."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Annotated

import typer

from ._cli_common import _check_out_file, _cores, _inputs, _print_notes, _scenario
from ._console import UserError, out, progress, say

__all__ = ["compare", "tune"]

_SWEEPS = ("mpc", "fuzzy")


def _client(scheduler: str | None):
    if scheduler is None:
        return None
    from .cli_montecarlo import _check_scheduler
    from .studies.montecarlo import ClusterError

    _check_scheduler(scheduler)
    try:
        from dask.distributed import Client

        return Client(scheduler, timeout=10)
    except (OSError, TimeoutError) as exc:
        raise ClusterError(f"--scheduler {scheduler}: cannot connect ({exc})") from None


def tune(
    scenario: Annotated[str, typer.Argument(
        help="Scenario TOML file (or 'mpc' / 'fuzzy': the sensitivity sweeps behind the "
             "defaults on the paper scenario).")],
    controller: Annotated[str | None, typer.Option(help="Name of the controller to tune.")] = None,
    trials: Annotated[int, typer.Option(help="Trials in all (a resumed tune counts those "
                                             "done).", min=1, max=100_000)] = 100,
    out_dir: Annotated[Path | None, typer.Option(
        "--out", help="Results folder (the study resumes from it); for a sweep, a JSON file.")]
    = None,
    sampler: Annotated[str, typer.Option(help="tpe (default) or cmaes.")] = "tpe",
    pareto: Annotated[bool, typer.Option(help="Two objectives (tracking, effort): a Pareto "
                                              "front.")] = False,
    jobs: Annotated[int | None, typer.Option(help="Trials run at once (threads); default "
                                                  "every core.", min=1)] = None,
    scheduler: Annotated[str | None, typer.Option(
        help="Dask scheduler address: run the trials on its workers.")] = None,
    seed: Annotated[int, typer.Option(help="Seed of the sampler.", min=0)] = 0,
    figures: Annotated[bool, typer.Option(help="Write the figures.")] = True,
) -> None:
    """Tune one controller of a scenario on Optuna (SQLite study in --out, resumable)."""
    if scenario in _SWEEPS and not Path(scenario).exists():
        return _sweep(scenario, out_dir)
    if controller is None:
        raise UserError("--controller: required (the name of the controller to tune)")
    if out_dir is None:
        raise UserError("--out: required (the folder of the study)")
    from .studies.folders import check_output, claim_output, marker_kind, write_marker
    from .studies.tune import check_plan, make_plan, run_tune, write_outputs

    path = Path(scenario)
    sc = _scenario(path)
    plan = make_plan(sc, controller, trials, sampler, pareto, seed)
    check_output(out_dir, "tune", _inputs(path, sc))
    notes: list[str] = []
    client = _client(scheduler)
    with claim_output(out_dir, "tune", _inputs(path, sc), notes) as od:
        _print_notes(notes)
        od.mkdir(exist_ok=True)
        if marker_kind(od) is None:
            write_marker(od, "tune")
        check_plan(od, plan)
        with progress() as prog:
            task = prog.add_task(f"tuning {controller}", total=trials)
            study = run_tune(plan, od, jobs=jobs or _cores(), client=client,
                             on_trial=lambda d, n: prog.update(task, completed=d))
        s = write_outputs(study, plan, od, figures=figures)
    if client is not None:
        client.close()
    b = s["best"]
    say(f"{controller}: {s['completed']} trials ({', '.join(f'{k} {v}' for k, v in s['statuses'].items())})")
    if b is None:
        say(f"{controller}: no trial is ok")
    else:
        say(f"{controller}: best trial {b['trial']}: IAE(e1)+IAE(e3) = {b['iae_pos']:.4g}, "
            f"rms_u {b['rms_u']:.4g} N*m, peak_u {b['peak_u']:.4g} N*m; "
            + ", ".join(f"{k} = {v:.4g}" for k, v in b["params"].items()))
    say(f"written: {od / 'tune.json'}, trials.parquet, best.toml, study.db"
        + (", figures/" if figures else ""))


def _sweep(which: str, out_file: Path | None) -> None:
    """The sensitivity sweeps on the nominal paper scenario (the runs behind the defaults)."""
    import json

    from rich.table import Table

    from .studies.outputs import clean_json
    from .studies.tuning import best, fuzzy_gain_sweep, mpc_weight_sweep

    if out_file is not None:
        _check_out_file(out_file, f"tune_{which}")
    with progress() as prog:
        prog.add_task(f"sweeping {which}", total=None)
        rows = mpc_weight_sweep() if which == "mpc" else fuzzy_gain_sweep()
    keys = ["q_pos", "q_vel", "r"] if which == "mpc" else ["k_centre", "k_spread", "k_range"]
    table = Table(title=f"{which} sweep (IAE e1..e4)")
    for k in keys + ["status", "step", "IAE e1..e4", "IAE(e1)+IAE(e3)"]:
        table.add_column(k)
    for r in rows:
        iae = "—" if r["IAE"] is None else ", ".join(f"{v:.3g}" for v in r["IAE"])
        pos = "—" if r["iae_pos"] is None else f"{r['iae_pos']:.4g}"
        st = r["status"] + (f" at {r['diverged_at']:.3g} s" if r["diverged_at"] else "")
        table.add_row(*[str(r[k]) for k in keys], st, f"{r['step']:g}", iae, pos)
    out.print(table)
    b = best(rows)
    if b is not None:
        say("best: " + ", ".join(f"{k} = {b[k]}" for k in keys))
    if out_file is not None:
        doc = {"armbench_kind": f"tune_{which}", "rows": rows, "best": b}
        tmp = out_file.with_name(f".{out_file.name}.{os.getpid()}.tmp")
        tmp.write_text(json.dumps(clean_json(doc), indent=2))
        os.replace(tmp, out_file)
        say(f"written: {out_file}")


def compare(
    scenario: Annotated[Path | None, typer.Argument(
        help="Scenario TOML file; default: the built-in fair comparison (the paper's arm, "
             "u_max = 200 N*m, every family).")] = None,
    trials: Annotated[str, typer.Option(
        help="Trials per seed of each family: 'auto' (the adequacy rule: at least max(20, 8 x "
             "the search's dimension), at most twice that, stopping once converged) or a fixed number.")]
    = "auto",
    seeds: Annotated[int, typer.Option(help="Independent studies (seeds) per family; claims need "
                                            "at least 3.", min=1, max=100)] = 3,
    ideal: Annotated[bool, typer.Option(help="Also compare in the ideal arena (every physical "
                                             "term off, every controller continuous).")] = True,
    out_dir: Annotated[Path, typer.Option("--out", help="Results folder (resumable).")]
    = Path("results/compare"),
    samples: Annotated[int, typer.Option(help="Paired Monte-Carlo samples per tuned design "
                                              "(0: none).", min=0)] = 100,
    jobs: Annotated[int | None, typer.Option(help="Trials run at once (threads); default "
                                                  "every core.", min=1)] = None,
    scheduler: Annotated[str | None, typer.Option(help="Dask scheduler address.")] = None,
    seed: Annotated[int, typer.Option(help="Seed of the samplers and the draws.", min=0)] = 0,
    figures: Annotated[bool, typer.Option(help="Write the figures.")] = True,
    families: Annotated[str | None, typer.Option(
        help="Comma-separated controller names to compare (default: every one).")] = None,
) -> None:
    """Tune every controller family of a scenario with the same budget and objective in the
    same arena (on several seeds, and again in the ideal arena), then run each tuned design
    in the paired Monte-Carlo; writes compare.json and a report."""
    from .studies.budget import parse_trials
    from .studies.fair import builtin_fair, run_compare

    budget = parse_trials(trials)
    sc = builtin_fair() if scenario is None else _scenario(scenario)
    client = _client(scheduler)
    try:
        with progress() as prog:
            task = prog.add_task("comparing", total=None)

            def tick(msg: str, done: int | None = None, total: int | None = None) -> None:
                if total:
                    msg += f" (trial {done or 0} of at most {total})"
                prog.update(task, description=msg, completed=done or 0, total=total)

            doc = run_compare(sc, out_dir, trials=budget.fixed or "auto", seeds=seeds,
                              ideal=ideal, samples=samples,
                              jobs=jobs or _cores(), client=client, seed=seed, figures=figures,
                              inputs=_inputs(scenario, sc), on_progress=tick,
                              families=None if families is None else
                              [f.strip() for f in families.split(",") if f.strip()])
    finally:
        if client is not None:
            client.close()
    for name, f in doc["families"].items():
        b = f["best"]
        sp = f["spread"]
        if b is None:
            say(f"{name}: no ok design in {f['trials']} trials")
        else:
            say(f"{name}: best IAE(e1)+IAE(e3) {b['iae_pos']:.4g} ({b['status']}; seeds "
                f"[{sp['min']:.4g}, {sp['max']:.4g}]), rms_u {b['rms_u']:.4g}, peak_u "
                f"{b['peak_u']:.4g} N*m, {f['trials']} trials"
                + (f"; at a bound: {', '.join(f['at_bound'])}" if f["at_bound"] else ""))
    for line in doc.get("claims_text", []):
        say(line)
    say(f"written: {Path(out_dir) / 'compare.json'}, report.md, report.html")
