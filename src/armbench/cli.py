"""The ``armbench`` command line.

Exit codes: 0 success, 2 bad input (one line on stderr, nothing half-written), 1 an
internal failure (one line; set ``ARMBENCH_DEBUG=1`` for the traceback).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Annotated

import typer

from ._cli_common import SCENARIO_HELP, _inputs, _print_notes, _scenario
from ._cli_paper import _fuzzy_ahead, _paper_compare, _warm_paper
from ._console import UserError, out, progress, say
from ._preload import Preloaded

app = typer.Typer(add_completion=False, no_args_is_help=True, rich_markup_mode=None,
                  help="Simulate, compare and stress-test controllers of a two-link arm.")

__all__ = ["UserError", "app", "main"]


_progress = progress


def _report(name: str, r) -> None:
    s = r.summary()
    iae = "n/a" if s["IAE"] is None else " ".join(f"{v:.4g}" for v in s["IAE"])
    extra = f" at t = {r.diverged_at:g} s" if r.diverged_at is not None else ""
    n = len(s["IAE"]) if s["IAE"] is not None else len(r.state_names)
    say(f"{name}: {r.status.value}{extra}, step {r.step:g} s, IAE e1..e{n} = {iae}")
    for w in r.warnings:
        say(f"{name}: warning: {w}")


def _apply_overrides(sc, preset: str | None, t_final: float | None):
    changes = {}
    if preset is not None:
        changes["integrator"] = {"preset": preset}
    if t_final is not None:
        changes["t_final"] = t_final
    if not changes:
        return sc
    d = sc.to_dict()
    if "integrator" in changes:
        d["integrator"] = {"preset": preset, "record_dt": d["integrator"]["record_dt"]}
    if "t_final" in changes:
        d["t_final"] = t_final
    from .studies.scenario import Scenario

    return Scenario.from_dict(d)


_OUT_HELP = "Results folder, replaced as a whole (never a mix of old and new files)."


@app.command()
def run(
    scenario: Annotated[Path | None, typer.Argument(help=SCENARIO_HELP)] = None,
    out_dir: Annotated[Path, typer.Option("--out", help=_OUT_HELP)] = Path("results/run"),
    preset: Annotated[str | None, typer.Option(help="Integrator preset: default or simulink.")] = None,
    t_final: Annotated[float | None, typer.Option("--t-final", help="Final time in s.")] = None,
    figures: Annotated[bool, typer.Option(help="Write the report's figures.")] = True,
) -> None:
    """Simulate every controller of a scenario; write metrics.json, CSVs, the resolved scenario
    and a comparison report (report.html, report.md, figures/)."""
    from .studies.folders import claim_output
    from .studies.run import run_scenario, write_run

    sc = _apply_overrides(_scenario(scenario), preset, t_final)
    notes: list[str] = []
    with claim_output(out_dir, "run", _inputs(scenario, sc), notes):
        _print_notes(notes)
        with _progress() as prog:
            task = prog.add_task("simulating", total=len(sc.controllers))
            results = {}
            for spec in sc.controllers:
                prog.update(task, description=f"simulating {spec.name}")
                results.update(run_scenario(sc, controllers=[spec.name]))
                prog.advance(task)
        write_run(out_dir, sc, results, figures=figures)
    for name, r in results.items():
        _report(name, r)
    say(f"results written to {out_dir}")
    say(f"report: {out_dir / 'report.html'} (and report.md{', figures/' if figures else ''})")


#: The module that writes ``armbench paper``'s folder: the report's writers, which load
#: matplotlib (about 0.4 s), in a process forked at the start (:class:`._preload.Preloaded`);
#: the fuzzy figures' values are computed here, where the kernels are loaded, so that it
#: loads none (numba's start alone costs about as much as matplotlib).
REPORT_WRITERS = "armbench.report.write"
_REPORT: list[Preloaded] = []   # forked by main() before the command line is parsed


def _report_process() -> Preloaded:
    """The report's process: the one :func:`main` forked for ``paper``, or a new one."""
    return _REPORT.pop() if _REPORT else Preloaded(REPORT_WRITERS)


@app.command()
def paper(
    out_dir: Annotated[Path, typer.Option("--out", help=_OUT_HELP)] = Path("results/paper"),
    scenario: Annotated[Path | None, typer.Option(
        "--scenario", help="A scenario file to use instead of the built-in paper scenario.")] = None,
    robustness_samples: Annotated[int, typer.Option(
        help="Paired Monte-Carlo samples behind Table IV's robustness (0 to skip).", min=0,
        max=10000)] = 200,
    compare_trials: Annotated[str, typer.Option(
        help="Trials per seed of each family of the fair comparison of the paper's "
             "controllers (the built-in fair scenario, in its physical arena and the ideal "
             "one): 'auto' (the adequacy rule), a fixed number (below the rule: no verdicts), "
             "or 0 to skip.")] = "auto",
    compare_seeds: Annotated[int, typer.Option(
        help="Independent tuning studies (seeds) per family of the fair comparison; claims "
             "need at least 3.", min=1, max=100)] = 3,
    seed: Annotated[int, typer.Option(help="Seed of the perturbed arms (an integer >= 0).",
                                      min=0)] = 0,
    figures: Annotated[bool, typer.Option(help="Write the figures.")] = True,
) -> None:
    """Reproduce the paper's study: Table III beside the paper's, Table IV measured, figures, report."""
    from rich.table import Table

    from .report.fuzzy_data import fuzzy_curves, paper_fuzzy
    from .report.tables import table3_rows, table3_verdicts
    from .studies.budget import parse_trials
    from .studies.folders import claim_output
    from .studies.paper import progress_total, run_paper_study
    from .studies.scenario import builtin_scenario, load_scenario

    budget = None if compare_trials.strip() == "0" else parse_trials(compare_trials,
                                                                       "--compare-trials")
    sc = builtin_scenario("paper") if scenario is None else load_scenario(scenario)
    if sc.t_final < 1.0:
        raise UserError(f"--scenario: the paper study needs t_final >= 1 s, got {sc.t_final:g}")
    n_steps = progress_total(sc) + (1 if robustness_samples else 0)
    notes: list[str] = []
    with claim_output(out_dir, "paper", _inputs(scenario, sc), notes):
        # the report's writers load (matplotlib) in a process of their own, while this one
        # starts numba and loads the kernels; it ends (its call interrupted, on an error)
        # before the folder's lock is let go, so it never writes on without it
        with _report_process() as report:
            _print_notes(notes)
            with _progress() as prog:
                task = prog.add_task("paper study", total=n_steps)

                def tick(msg: str) -> None:
                    prog.advance(task)
                    prog.update(task, description=f"{msg}: done")

                early: dict = {}
                kept: dict = {}         # the fuzzy figures' values, computed once loaded
                _warm_paper(sc, robustness_samples, budget is not None, prog, task, early,
                            loaded=_fuzzy_ahead(sc, report, kept) if figures else None)
                st = run_paper_study(sc, robustness_samples=robustness_samples, seed=seed,
                                     on_step=tick, done=early)
                fair = (_paper_compare(budget, compare_seeds, seed, prog, task)
                        if budget is not None else None)
                prog.update(task, description="writing figures and report")
                try:
                    fz = paper_fuzzy(st) if figures else None
                    curves = None
                    if fz is not None:
                        curves = kept["curves"] if "curves" in kept else fuzzy_curves(fz)
                    report.call("write_paper_outputs", st, out_dir, figures=figures,
                                compare=fair, fuzzy=curves)
                finally:
                    if fair is not None:       # the temporary folder _paper_compare made
                        import shutil

                        shutil.rmtree(fair[1].parent, ignore_errors=True)
    if st.roles:
        table = Table(title="Table III: ours (paper)")
        table.add_column("index")
        for n in st.roles:
            table.add_column(st.label(n), justify="right")
        for row in table3_rows(st):
            cells = []
            for n in st.roles:
                o = row[f"{n}_ours"]
                cells.append(("diverged" if o is None else f"{o:.4g}")
                             + f" ({row[f'{n}_paper']:.4g})")
            table.add_row(row["index"], *cells)
        out.print(table)
    if fair is not None:
        say("the paper's claims, arena-tuned designs (the fair comparison):")
        for line in fair[0].get("claims_text") or []:
            say(f"- {line}")
    say("the paper's claims, paper-like designs (Table III):")
    for v in table3_verdicts(st):
        say(f"- {v['claim']}: {v['verdict']} ({v['evidence']})")
    for x in st.left_out:
        say(f"left out: {x['part']}, since {x['reason']}")
    for n, r in st.main.items():
        extra = f" at t = {r.diverged_at:g} s" if r.diverged_at is not None else ""
        say(f"{n}: {r.status.value}{extra}, step {r.step:g} s")
        for w in r.warnings:
            say(f"{n}: warning: {w}")
    tables = ", table3.*, table4.md" if st.roles else ""
    say(f"report: {out_dir / 'report.html'} (and report.md, metrics.json{tables})")


from .cli_montecarlo import montecarlo  # noqa: E402
from .cli_tune import compare, tune  # noqa: E402

app.command()(montecarlo)
app.command()(tune)
app.command()(compare)


@app.command()
def check(
    scenario: Annotated[Path, typer.Argument(help="Scenario TOML file to validate.")],
) -> None:
    """Validate a scenario and every file it reads, and build its controllers; simulate nothing."""
    from .studies.scenario import load_scenario

    sc = load_scenario(scenario)
    for spec in sc.controllers:
        spec.build(sc.plant.build())
    ctrls = ", ".join(f"{c.name} ({c.type})" for c in sc.controllers)
    steps = sc.integrator.steps
    say(f"{scenario}: ok: scenario {sc.name!r}, t_final {sc.t_final:g} s, controllers {ctrls}, "
        f"steps {max(steps):g}..{min(steps):g} s, hash {sc.hash()}")


@app.command()
def version() -> None:
    """Print the armbench version."""
    from . import __version__

    say(__version__)


def _line(msg: str) -> None:
    """One line on stderr, never wrapped."""
    print(" ".join(str(msg).split()), file=sys.stderr, flush=True)


def _input_errors() -> tuple[type[BaseException], ...]:
    """Exceptions that mean bad input (or a broken environment the user must fix): exit 2."""
    from .controllers.fuzzy import FisFormatError
    from .limits import LimitError
    from .simulate import ControllerError
    from .studies.folders import OutputError
    from .studies.montecarlo import ClusterError
    from .studies.scenario import ScenarioError

    return (ScenarioError, OutputError, UserError, FisFormatError, LimitError, ClusterError,
            ControllerError)


def _terminate(signum, frame) -> None:
    """SIGTERM ends a run as Ctrl-C does: staging folders removed, locks released."""
    raise KeyboardInterrupt


#: What an interrupted command keeps, by command (the others keep nothing: their folder
#: is written whole at the end, or not at all).
_RESUMES = {"montecarlo": " (completed Monte-Carlo chunks are kept; rerun to resume)",
            "tune": " (completed trials are kept in its study; rerun to resume)",
            "compare": " (completed trials are kept in its studies; rerun to resume)"}


def main(argv: list[str] | None = None) -> None:
    """Entry point: maps bad input to exit 2 and internal failures to exit 1."""
    import signal
    import threading

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _terminate)
    args = sys.argv[1:] if argv is None else list(argv)
    if args in ([], ["fis"]):            # no command: the help, as --help prints it
        args = args + ["--help"]
    if args in (["--version"], ["-V"]):
        from . import __version__

        say(__version__)
        sys.exit(0)
    if args[:1] == ["paper"] and not {"--help", "-h"} & set(args):
        _REPORT[:] = [Preloaded(REPORT_WRITERS)]    # its import beside the parsing (typer's)
    try:
        try:
            rv = app(args=args, standalone_mode=False)
            if isinstance(rv, int) and rv != 0:   # click reports an abort (Ctrl-C) this way
                _line("interrupted" + _RESUMES.get(args[0] if args else "", ""))
                sys.exit(130)
        except typer.Exit as exc:
            sys.exit(exc.exit_code)
        except (typer.Abort, KeyboardInterrupt):
            _line("aborted")
            sys.exit(130)
        except Exception as exc:
            if isinstance(exc, _input_errors()):
                _line(f"error: {exc}")
                sys.exit(2)
            if isinstance(exc, OSError) and exc.errno is not None:   # a disk full, a folder gone
                where = f" {exc.filename}" if exc.filename else ""
                _line(f"error: cannot write or read{where}: {exc.strerror}")
                sys.exit(2)
            if hasattr(exc, "format_message") and hasattr(exc, "exit_code"):  # usage errors
                _line(f"error: {exc.format_message()}")
                sys.exit(exc.exit_code)
            if os.environ.get("ARMBENCH_DEBUG"):
                raise
            _line(f"internal error: {type(exc).__name__}: {exc} (set ARMBENCH_DEBUG=1 for details)")
            sys.exit(1)
    finally:
        while _REPORT:                  # not taken by the command (its input was bad)
            _REPORT.pop().close(interrupt=True)
    sys.exit(0)


def script() -> None:
    """The command line's entry point (``armbench``, ``python -m armbench``): :func:`main`,
    then, once the output is flushed and the exit handlers have run, the process ends
    without tearing the interpreter down.  The teardown frees every loaded kernel one by
    one (numba's and LLVM's finalizers: about 0.3 s after ``armbench paper``) and writes
    nothing; every file armbench writes is closed before its command returns."""
    import atexit

    try:
        main()
        code = 0
    except SystemExit as exc:
        code = exc.code
    if code is None:
        code = 0
    elif not isinstance(code, int):          # sys.exit("message"): the message, exit 1
        print(code, file=sys.stderr)
        code = 1
    try:
        atexit._run_exitfuncs()
    finally:
        for f in (sys.stdout, sys.stderr):
            try:
                f.flush()
            except (OSError, ValueError):    # a closed pipe: nothing more can be said
                pass
        os._exit(code)


from .cli_fis import fis_app  # noqa: E402  (registers the fis commands)

app.add_typer(fis_app, name="fis")
