"""Helpers the command-line modules share: the scenario a command runs, its input files."""

from __future__ import annotations

import os
from pathlib import Path

from ._console import UserError, warn
from ._system import cores

__all__ = ["SCENARIO_HELP", "_check_out_file", "_cores", "_inputs", "_print_notes", "_scenario"]

SCENARIO_HELP = "Scenario TOML file; default: the built-in paper scenario."


def _scenario(path: Path | None):
    from .studies.scenario import builtin_scenario, load_scenario

    if path is None:
        return builtin_scenario("paper")
    return load_scenario(path)


def _inputs(path: Path | None, sc) -> list[str]:
    """The files a run reads: the scenario file and the files it names."""
    return ([] if path is None else [str(path)]) + sc.input_files()


def _print_notes(notes: list[str]) -> None:
    for n in notes:
        warn(f"note: {n}")


_cores = cores      # (the name the commands import)


def _check_out_file(path: Path, kind: str) -> None:
    """Refuse a results file armbench could not write, or one it did not write itself."""
    import json

    if path.is_dir():
        raise UserError(f"--out {str(path)!r}: is a folder; give a file name")
    if path.exists():
        try:
            doc = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            doc = None
        if not (isinstance(doc, dict) and doc.get("armbench_kind") == kind):
            raise UserError(f"--out {str(path)!r}: exists and was not written by armbench tune "
                            f"({kind}); choose another file")
    parent = path.absolute().parent
    if not parent.is_dir():
        raise UserError(f"--out {str(path)!r}: the folder {str(parent)!r} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise UserError(f"--out {str(path)!r}: the folder {str(parent)!r} is not writable")
