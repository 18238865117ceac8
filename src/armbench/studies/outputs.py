"""Writing results folders: atomic replacement, metrics.json, time-series CSV."""

from __future__ import annotations

import contextlib
import json
import math
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from ..results import Result

__all__ = ["atomic_folder", "clean_json", "result_record", "write_timeseries"]


class OutputError(ValueError):
    """The output folder cannot be written; the message is one line."""


@contextlib.contextmanager
def atomic_folder(out: str | Path) -> Iterator[Path]:
    """Yield a staging folder that replaces ``out`` as a whole once the block succeeds.

    On an exception the staging folder is removed and ``out`` is left as it was, so a
    folder is never a mix of old and new files nor a partial result.
    """
    out = Path(out).absolute()
    parent = out.parent
    if out.exists() and not out.is_dir():
        raise OutputError(f"--out {str(out)!r}: exists and is not a folder")
    try:
        parent.mkdir(parents=True, exist_ok=True)
        stage = Path(tempfile.mkdtemp(prefix=f".{out.name}.partial-", dir=parent))
    except OSError as exc:
        raise OutputError(f"--out {str(out)!r}: cannot be written ({exc.strerror})") from None
    try:
        yield stage
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise
    old = None
    if out.exists():
        old = parent / f".{out.name}.old-{os.getpid()}"
        os.replace(out, old)
    os.replace(stage, out)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def clean_json(v):
    """Replace non-finite floats by ``None`` so the file is strict JSON."""
    if isinstance(v, dict):
        return {k: clean_json(a) for k, a in v.items()}
    if isinstance(v, (list, tuple)):
        return [clean_json(a) for a in v]
    if isinstance(v, (float, np.floating)):
        return float(v) if math.isfinite(v) else None
    if isinstance(v, np.integer):
        return int(v)
    return v


def result_record(r: Result) -> dict:
    """The metrics.json entry of one run."""
    return clean_json(r.summary())


def write_json(path: Path, data: dict) -> None:
    path.write_text(json.dumps(clean_json(data), indent=2, allow_nan=False) + "\n")


def write_timeseries(path: Path, r: Result) -> None:
    """One CSV: t, states, references, errors, torques, disturbances, controller signals."""
    cols = {"t": r.t}
    names = ("q1", "q1dot", "q2", "q2dot")
    for i, n in enumerate(names):
        cols[n] = r.x[:, i]
    for i, n in enumerate(names):
        cols[n + "_d"] = r.x_d[:, i]
    e = r.e
    for i in range(4):
        cols[f"e{i + 1}"] = e[:, i]
    for j in range(2):
        cols[f"u{j + 1}"] = r.u[:, j]
    for j in range(2):
        cols[f"d{j + 1}"] = r.d[:, j]
    for k, v in r.signals.items():
        cols[k] = v
    data = np.column_stack(list(cols.values()))
    np.savetxt(path, data, delimiter=",", header=",".join(cols), comments="", fmt="%.10g")
