"""A fuzzy system as a lookup table: its exact output on a grid, interpolated bilinearly.

The standard way to deploy a fuzzy controller (MATLAB's "implement a fuzzy PID
controller as a lookup table"): the surface of a two-input system is tabulated once
from the exact inference and read back by bilinear interpolation, which costs a few
nanoseconds instead of a full Mamdani inference.  The table is an approximation: its
largest deviation from the exact inference is measured when it is built
(:attr:`FisTable.max_error`, at every cell centre, where bilinear error peaks) and
reported with every result that uses it.

Packed layout of one table (read by :func:`table_eval`)::

    [lo1, hi1, lo2, hi2, n1, n2, scale1, scale2, default, has_flags, 2 / period, shift,
     values (n1 * n2, row-major in input 1), flags (n1 * n2, only if has_flags)]

Interpolation: where both inputs' membership functions are evenly spaced triangles
or trapezoids whose vertices fall on the grid, every ``period`` grid squares per
membership cell on both axes, each square is split into two triangles along the
diagonals of its membership cell and interpolated linearly.  With min-AND rules the
exact surface has its creases on exactly those lines (equal memberships of the two
inputs) and on the cell's mid-lines (grid lines when ``period`` is even), so the table
is then smooth inside every triangle and its error falls with the square of the grid
spacing.  Otherwise the table is interpolated bilinearly.

Inputs are clipped to the universes (as the exact engine does), so a table needs
``clip_inputs``.  A node where no rule fired holds the system's default output and
a flag; a point whose cell touches a flagged node reports no-fire.
"""

from __future__ import annotations

import math
import threading

import numpy as np
from numba import njit

from .mamdani import FIS
from .membership import MF_CODES, PIECEWISE_LINEAR

__all__ = ["FisTable", "T_HEADER", "build_table", "table_eval"]

T_HEADER = 12


@njit(cache=True, error_model="numpy", inline="always")
def _cell(p, off, x1, x2):
    """Grid square ``(i, j)`` and position ``(a, b)`` in it of the (clipped) inputs."""
    lo1 = p[off]
    lo2 = p[off + 2]
    f1 = (min(max(x1, lo1), p[off + 1]) - lo1) * p[off + 6]
    f2 = (min(max(x2, lo2), p[off + 3]) - lo2) * p[off + 7]
    i = min(int(f1), int(p[off + 4]) - 2)
    j = min(int(f2), int(p[off + 5]) - 2)
    return i, j, f1 - i, f2 - j


@njit(cache=True, error_model="numpy", inline="always")
def table_eval(p, off, x1, x2):
    """Interpolated output of the table at ``p[off:]`` (NaN for a NaN input).

    Written with a single return and no tuple result: numba then inlines it into
    the simulation loop without overhead.
    """
    val = math.nan
    if x1 == x1 and x2 == x2:
        i, j, a, b = _cell(p, off, x1, x2)
        n2 = int(p[off + 5])
        base = off + T_HEADER + i * n2 + j
        v00 = p[base]
        v01 = p[base + 1]
        v10 = p[base + n2]
        v11 = p[base + n2 + 1]
        inv_half = p[off + 10]                # 2 / period, 0 for bilinear
        if inv_half == 0.0:
            v0 = v00 + b * (v01 - v00)
            v1 = v10 + b * (v11 - v10)
            val = v0 + a * (v1 - v0)
        else:
            # two triangles per square, the diagonal along the creases of min-AND rules
            # (the diagonals of each membership cell, see _period).  A square split
            # along its other diagonal is this one mirrored in input 1.  Written
            # without branches on the position (they would be mispredicted).
            shift = int(p[off + 11])            # log2(period / 2), -1 if not a power of 2
            if shift >= 0:
                rising = (((i ^ j) >> shift) & 1) == 0
            else:
                rising = (int((i + 0.5) * inv_half) & 1) == (int((j + 0.5) * inv_half) & 1)
            if not rising:
                a = 1.0 - a
                v00, v10 = v10, v00
                v01, v11 = v11, v01
            lo = min(a, b)
            side = v10 if a >= b else v01
            val = v00 + (v11 - v00) * lo + (side - v00) * (max(a, b) - lo)
    return val


@njit(cache=True, error_model="numpy", inline="always")
def table_nofire(p, off, x1, x2):
    """1 if the input's grid square touches a node where no rule fired, else 0."""
    flag = 0
    if p[off + 9] > 0.0 and x1 == x1 and x2 == x2:
        i, j, a, b = _cell(p, off, x1, x2)
        n1 = int(p[off + 4])
        n2 = int(p[off + 5])
        fb = off + T_HEADER + n1 * n2 + i * n2 + j
        if p[fb] + p[fb + 1] + p[fb + n2] + p[fb + n2 + 1] > 0.0:
            flag = 1
    return flag


@njit(cache=True, error_model="numpy")
def table_eval_batch(p, off, x, out, flags):
    for k in range(x.shape[0]):
        out[k] = table_eval(p, off, x[k, 0], x[k, 1])
        flags[k] = table_nofire(p, off, x[k, 0], x[k, 1])


class FisTable:
    """A tabulated two-input, one-output system and its measured accuracy.

    ``max_error`` is the largest absolute deviation from the exact inference over the
    cell centres (computed on first use); ``output_range`` is the output universe's
    width, for scale.
    """

    def __init__(self, fis: FIS, points: tuple[int, int], packed: np.ndarray) -> None:
        self.fis = fis
        self.name = fis.name
        self.points = points
        self.packed = packed
        lo, hi = fis.outputs[0].range
        self.output_range = float(hi - lo)
        self._max_error: float | None = None

    @property
    def max_error(self) -> float:
        if self._max_error is None:
            (lo1, hi1), (lo2, hi2) = self.fis.inputs[0].range, self.fis.inputs[1].range
            g1 = np.linspace(lo1, hi1, self.points[0])
            g2 = np.linspace(lo2, hi2, self.points[1])
            c1 = 0.5 * (g1[1:] + g1[:-1])
            c2 = 0.5 * (g2[1:] + g2[:-1])
            centres = np.column_stack([np.repeat(c1, c2.size), np.tile(c2, c1.size)])
            exact = self.fis.evaluate(centres)[:, 0]
            self._max_error = float(np.max(np.abs(self.evaluate(centres) - exact)))
        return self._max_error

    @property
    def relative_error(self) -> float:
        if not self.output_range > 0.0:        # a one-point output range: a constant output
            return 0.0 if self.max_error == 0.0 else math.inf
        return self.max_error / self.output_range

    def evaluate(self, x) -> np.ndarray:
        """Interpolated outputs at inputs ``x (N, 2)``, shape ``(N,)``."""
        x = np.ascontiguousarray(np.asarray(x, dtype=float).reshape(-1, 2))
        out = np.empty(x.shape[0])
        flags = np.empty(x.shape[0], dtype=np.int64)
        table_eval_batch(self.packed, 0, x, out, flags)
        return out


def build_table(fis: FIS, points: int = 513) -> FisTable:
    """Tabulate ``fis`` (two inputs, one output, inputs clipped) on ``points`` per input.

    With ``points - 1`` a multiple of (number of membership functions - 1) the grid
    contains every vertex of evenly spaced input sets, where the surface has kinks.
    """
    key = (fis.name, fis.packed.tobytes(), points)
    with _LOCK:                       # threads may build controllers at once
        if key not in _CACHE:
            if len(_CACHE) >= 16:
                _CACHE.pop(next(iter(_CACHE)))
            _CACHE[key] = _load_or_build(fis, points)
        return _CACHE[key]


_CACHE: dict[tuple, FisTable] = {}
_LOCK = threading.RLock()


def _disk_path(fis: FIS, points: int):
    """Where a built table is kept between runs (``None``: no cache folder).

    Next to the compiled kernels, named by a hash of the system, the grid and the
    sources of the fuzzy engine, so a change to any of them builds afresh.
    """
    import hashlib
    from pathlib import Path

    import numba

    if not numba.config.CACHE_DIR:
        return None
    h = hashlib.sha256()
    for f in sorted(Path(__file__).parent.glob("*.py")):
        h.update(f.read_bytes())
    h.update(fis.name.encode())
    h.update(fis.packed.tobytes())
    h.update(str(points).encode())
    return Path(numba.config.CACHE_DIR) / "fuzzy-tables" / f"{h.hexdigest()[:24]}.npz"


def _load_or_build(fis: FIS, points: int) -> FisTable:
    """A table from the disk cache, or built (and its accuracy measured) and stored."""
    import os

    path = _disk_path(fis, points)
    if path is not None and path.exists():
        try:
            with np.load(path) as z:
                t = FisTable(fis, (points, points), z["packed"])
                t._max_error = float(z["max_error"])
            return t
        except (OSError, KeyError, ValueError):
            pass
    t = _build(fis, points)
    if path is not None:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_name(f".{path.stem}.{os.getpid()}.npz")   # processes may race
            np.savez(tmp, packed=t.packed, max_error=t.max_error)
            os.replace(tmp, path)
        except OSError:
            pass
    return t


def _vertex_period(var, grid: np.ndarray) -> int:
    """Grid squares between consecutive membership vertices of ``var`` if all are evenly
    spaced and on the grid; 0 otherwise."""
    if not all(MF_CODES[m.type] in PIECEWISE_LINEAR for m in var.mfs):
        return 0
    lo, hi = var.range
    verts = sorted({float(v) for m in var.mfs for v in m.params if lo - 1e-12 <= v <= hi + 1e-12})
    verts = sorted(set([lo, hi] + verts))
    h = grid[1] - grid[0]
    steps = np.diff(np.array(verts)) / h
    if steps.size == 0 or not np.allclose(steps, np.round(steps), atol=1e-6):
        return 0
    k = np.round(steps).astype(int)
    if not np.all(k == k[0]) or k[0] < 2 or k[0] % 2:
        return 0
    return int(k[0])


def _inv_half(period: int) -> float:
    return 2.0 / period if period else 0.0


def _shift(period: int) -> float:
    """``log2(period / 2)`` where that is an integer (the parity of a cell is then a bit
    of its index), else -1."""
    half = period // 2
    return float(half.bit_length() - 1) if period and half & (half - 1) == 0 else -1.0


def _period(fis: FIS, g1: np.ndarray, g2: np.ndarray) -> int:
    """Common period of both inputs' membership cells, in grid squares (0: none)."""
    if fis.and_method != "min" or any(r.connection != 1 for r in fis.rules):
        return 0
    p1 = _vertex_period(fis.inputs[0], g1)
    p2 = _vertex_period(fis.inputs[1], g2)
    return p1 if p1 == p2 and p1 > 0 else 0


def _build(fis: FIS, points: int) -> FisTable:
    if len(fis.inputs) != 2 or len(fis.outputs) != 1:
        raise ValueError(f"fuzzy.inference: 'table' needs systems with 2 inputs and 1 output; "
                         f"{fis.name!r} has {len(fis.inputs)} and {len(fis.outputs)}")
    if not fis.clip_inputs:
        raise ValueError(f"fuzzy.inference: 'table' needs inputs clipped to their universes "
                         f"({fis.name!r} has clip_inputs off)")
    if not (isinstance(points, int) and 3 <= points <= 4097):
        raise ValueError(f"fuzzy.table_points: must be an integer in [3, 4097], got {points!r}")
    (lo1, hi1), (lo2, hi2) = fis.inputs[0].range, fis.inputs[1].range
    g1 = np.linspace(lo1, hi1, points)
    g2 = np.linspace(lo2, hi2, points)
    grid = np.column_stack([np.repeat(g1, points), np.tile(g2, points)])
    vals, nofire = fis.evaluate_full(grid)
    vals = vals[:, 0]
    flags = nofire[:, 0].astype(float)
    has_flags = bool(flags.any())
    period = _period(fis, g1, g2)
    header = [lo1, hi1, lo2, hi2, points, points, (points - 1) / (hi1 - lo1),
              (points - 1) / (hi2 - lo2), float(fis.no_fire[0]), float(has_flags),
              _inv_half(period), _shift(period)]
    packed = np.concatenate([np.array(header, dtype=float), vals] + ([flags] if has_flags else []))
    return FisTable(fis, (points, points), packed)
