"""The chunks of a Monte-Carlo run on disk: written atomically, validated on every read.

Each chunk file ``chunks/chunk-<k>.parquet`` carries, in its Parquet metadata, the
fingerprint of the plan that computed it and the sample range it holds.  On resume
every chunk is validated (readable, its plan, its chunk number, its rows: one per
sample and controller, no more, no fewer); an invalid one is moved to
``chunks/set-aside/`` with the reason in its name, and recomputed.  ``samples.parquet``
is written only from validated chunks, and atomically.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import os
from pathlib import Path

__all__ = ["ChunkStore", "plan_fingerprint", "write_samples"]

_META = b"armbench_chunk"


def plan_fingerprint(plan: dict) -> str:
    """16 hex digits identifying what a plan computes (its version aside)."""
    core = {k: v for k, v in plan.items() if k != "armbench_version"}
    blob = json.dumps(core, sort_keys=True, separators=(",", ":"), allow_nan=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


class ChunkStore:
    """The chunk folder of one plan: ``folder``, ``fingerprint``, the expected rows."""

    def __init__(self, folder: Path, plan, controllers: list[str]) -> None:
        self.folder = Path(folder)
        self.plan = plan
        self.fingerprint = plan_fingerprint(plan.to_dict())
        self.controllers = list(controllers)
        self.notes: list[str] = []

    def path(self, k: int) -> Path:
        return self.folder / f"chunk-{k:05d}.parquet"

    # --------------------------------------------------------------- writing
    def write(self, k: int, df) -> None:
        """Write chunk ``k`` atomically, stamped with the plan and its range."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        problem = self._check_rows(k, df)
        if problem:
            raise RuntimeError(f"chunk {k}: computed rows are wrong ({problem})")
        lo, hi = self.plan.chunk_range(k)
        table = pa.Table.from_pandas(df, preserve_index=False)
        meta = dict(table.schema.metadata or {})
        meta[_META] = json.dumps({"plan": self.fingerprint, "chunk": k, "lo": lo, "hi": hi}).encode()
        table = table.replace_schema_metadata(meta)
        tmp = self.folder / f".chunk-{k:05d}.{os.getpid()}.tmp"
        pq.write_table(table, tmp)
        os.replace(tmp, self.path(k))

    # ------------------------------------------------------------ validation
    def _check_rows(self, k: int, df) -> str | None:
        import numpy as np

        from .mc_samples import metric_cols

        n = len(self.plan.scenario.get("x0", [0.0] * 4))
        cols = metric_cols(n, n // 2)       # the plant's size (one input per joint)
        lo, hi = self.plan.chunk_range(k)
        want = (hi - lo) * len(self.controllers)
        for col in ("sample", "controller", "status", "step", "step_change", "iae_pos",
                    *cols):
            if col not in df.columns:
                return f"no column {col!r}"
        numeric = ["sample", "step", "step_change", "iae_pos", *cols]
        for col in numeric:
            if df[col].dtype.kind not in "fiu":
                return f"column {col!r} is not numeric"
        bad = set(df["status"]) - {"ok", "not_converged", "diverged"}
        if bad:
            return f"unknown status {sorted(map(str, bad))[0]!r}"
        alive = (df["status"] != "diverged").to_numpy()
        vals = df.loc[alive, ["iae_pos", *cols]].to_numpy(dtype=float)
        if not np.all(np.isfinite(vals)):
            return "non-finite metrics in a run that did not diverge"
        if len(df) != want:
            return f"{len(df)} rows, expected {want}"
        got = set(zip(df["sample"].astype(int), df["controller"], strict=True))
        expected = {(i, c) for i in range(lo, hi) for c in self.controllers}
        if got != expected:
            return f"samples or controllers differ from {lo}..{hi - 1} x {len(self.controllers)}"
        return None

    def read(self, k: int):
        """Chunk ``k`` as a DataFrame, or ``(None, reason)`` when it is not valid."""
        import pyarrow.parquet as pq

        try:
            table = pq.read_table(self.path(k))
        except Exception as exc:   # truncated, empty, not Parquet
            return None, f"unreadable ({type(exc).__name__})"
        raw = (table.schema.metadata or {}).get(_META)
        try:
            meta = json.loads(raw) if raw else None
        except ValueError:
            meta = None
        if not isinstance(meta, dict):
            return None, "no plan stamp (written by another version or another program)"
        if meta.get("plan") != self.fingerprint:
            return None, "computed under another plan (scenario, seed, samples or steps)"
        if meta.get("chunk") != k:
            return None, f"holds chunk {meta.get('chunk')}, not {k}"
        df = table.to_pandas()
        problem = self._check_rows(k, df)
        if problem:
            return None, problem
        return df, None

    def set_aside(self, k: int, reason: str) -> None:
        aside = self.folder / "set-aside"
        aside.mkdir(exist_ok=True)
        stamp = _dt.datetime.now().strftime("%Y%m%dT%H%M%S")
        dest = aside / f"chunk-{k:05d}.{stamp}.{os.getpid()}.parquet"
        os.replace(self.path(k), dest)
        self.notes.append(f"chunk {k} set aside ({reason}): moved to "
                          f"{dest.relative_to(self.folder.parent)} and recomputed")

    def valid_chunks(self) -> set[int]:
        """The chunks on disk that are valid; invalid ones are set aside."""
        done = set()
        for p in sorted(self.folder.glob("chunk-*.parquet")):
            try:
                k = int(p.stem.split("-")[1])
            except (IndexError, ValueError):
                continue
            if k >= self.plan.n_chunks:
                continue
            _, reason = self.read(k)
            if reason is None:
                done.add(k)
            else:
                self.set_aside(k, reason)
        return done

    def load_all(self):
        """Every chunk, validated, as one DataFrame sorted by controller and sample."""
        import pandas as pd

        frames = []
        for k in range(self.plan.n_chunks):
            df, reason = self.read(k)
            if reason is not None:
                raise RuntimeError(f"chunk {k} is not valid after the run ({reason}); "
                                   "rerun to recompute it")
            frames.append(df)
        df = pd.concat(frames, ignore_index=True)
        return df.sort_values(["controller", "sample"], kind="stable").reset_index(drop=True)


def write_samples(df, out: Path) -> Path:
    """``out/samples.parquet`` written atomically."""
    path = Path(out) / "samples.parquet"
    tmp = path.with_name(f".samples.{os.getpid()}.tmp")
    df.to_parquet(tmp, index=False)
    os.replace(tmp, path)
    return path
