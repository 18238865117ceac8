"""Writing results files: metrics.json, time-series CSV (folders: :mod:`.folders`)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from ..results import Result
from .folders import OutputError, atomic_folder

__all__ = ["OutputError", "atomic_folder", "clean_json", "result_record", "write_json",
           "write_csv", "write_timeseries"]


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
    for i, n in enumerate(r.state_names):
        cols[n] = r.x[:, i]
    for i, n in enumerate(r.state_names):
        cols[n + "_d"] = r.x_d[:, i]
    e = r.e
    for i in range(e.shape[1]):
        cols[f"e{i + 1}"] = e[:, i]
    for j, n in enumerate(r.input_names):
        cols[n] = r.u[:, j]
    for j in range(r.d.shape[1]):
        cols[f"d{j + 1}"] = r.d[:, j]
    for k, v in r.signals.items():
        cols[k] = v
    write_csv(path, list(cols), np.column_stack(list(cols.values())))


#: Rows formatted at once by :func:`write_csv`.
CSV_CHUNK = 4096


def write_csv(path: Path, header: list[str], data: np.ndarray, fmt: str = "%.10g") -> None:
    """``data (N, len(header))`` as CSV, every value as ``fmt``: the file ``np.savetxt``
    writes with ``delimiter=","``, ``comments=""``, byte for byte, in a third less time
    (``CSV_CHUNK`` rows go through one ``%`` with Python floats, not row by row with
    numpy scalars)."""
    data = np.asarray(data, dtype=float).reshape(len(data), len(header))
    row = ",".join([fmt] * len(header)) + "\n"
    with open(path, "w", encoding="utf-8", newline="") as f:
        f.write(",".join(header) + "\n")
        for a in range(0, data.shape[0], CSV_CHUNK):
            block = data[a:a + CSV_CHUNK]
            f.write((row * block.shape[0]) % tuple(block.ravel().tolist()))
