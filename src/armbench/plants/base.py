"""The plant protocol: what the engine needs from a plant, and :func:`check_plant`.

A plant is a mechanical system of ``n_q`` joints driven by ``n_u`` inputs.  Its state
interleaves each joint's position and rate, ``x = [q1, q1dot, q2, q2dot, ...]``
(rad, rad/s; ``2 n_q`` values); the input ``u`` and the disturbance ``d`` are torques
(N*m, ``n_u`` values each, added: ``M(q) qddot + h(q, qdot) = u + d``).

A plant brings its own compiled kernel, a :class:`PlantKernel`: a numba function
``xdot(x, u, d, p, w, out)`` writing the state derivative of one arm into ``out``
from its packed parameters ``p`` (``n_params`` values, one row per arm in a batch)
and a work buffer ``w`` (``n_work`` values the engine allocates once), with optional
faster forms the engine uses where they apply:

* ``aux``: a :class:`AuxHint`, values computed once per integration step and updated
  cheaply at its stages (the two-link arm's one ``sin``/``cos`` of ``q2`` per step);
* ``lane``: a form on scalars for the lane loop (:mod:`armbench.engine.lanes`).

The kernel functions must allocate nothing (``_nrt=False``-compatible) and be
compiled with ``inline="always"`` or as plain ``@njit``; the engine compiles one loop
per (plant kernel, law) pair with them called directly.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

__all__ = ["AuxHint", "Plant", "PlantKernel", "check_plant", "joint_names"]


@dataclass(frozen=True, eq=False)
class AuxHint:
    """Values shared by the stages of one integration step.

    ``start(x) -> aux`` at the step's start, ``near(aux, x, xs) -> aux`` at a stage state
    ``xs`` near ``x``, and ``xdot(x, aux, u, d, p, w, out)`` the derivative given them;
    the results must be those of the plain ``xdot`` to rounding.
    """

    start: Callable
    near: Callable
    xdot: Callable


@dataclass(frozen=True, eq=False)
class PlantKernel:
    """The compiled form of a plant (see the module docstring)."""

    xdot: Callable
    n_q: int
    n_u: int
    n_params: int
    n_work: int = 0
    aux: AuxHint | None = None
    lane: Any = None

    @property
    def n_x(self) -> int:
        return 2 * self.n_q


def joint_names(n_q: int) -> tuple[str, ...]:
    """``("q1", "q1dot", "q2", "q2dot", ...)``: the state names of ``n_q`` joints."""
    out: list[str] = []
    for j in range(1, n_q + 1):
        out += [f"q{j}", f"q{j}dot"]
    return tuple(out)


@runtime_checkable
class Plant(Protocol):
    """What the engine needs from a plant (see the module docstring)."""

    n_q: int
    n_u: int
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]

    @property
    def packed(self) -> np.ndarray:
        """The parameter vector the kernel reads, ``(n_params,)``."""

    @property
    def kernel(self) -> PlantKernel:
        """The compiled form of the plant."""

    def dynamics(self, x, u=None, d=None) -> np.ndarray:
        """State derivative, batched over leading axes: ``(..., 2 n_q)``."""


def check_plant(plant: Any, batch: int = 5, seed: int = 0) -> None:
    """Validate a plant against the protocol; raise ``TypeError`` or ``ValueError``.

    Checks the sizes and names, the packed parameters, that ``dynamics`` broadcasts
    and is finite at random states, that the compiled kernel (plain and, if given, its
    ``aux`` form) agrees with ``dynamics``, that ``qdot`` is the derivative of ``q``, and
    where the plant has a ``mass_matrix(q)`` (``(B, n_q)`` to ``(B, n_q, n_q)``), that it
    is symmetric positive definite.
    """
    name = type(plant).__name__
    for attr in ("n_q", "n_u", "state_names", "input_names", "packed", "kernel", "dynamics"):
        if not hasattr(plant, attr):
            raise TypeError(f"{name}: missing attribute {attr!r} (the Plant protocol)")
    nq, nu = plant.n_q, plant.n_u
    if not (isinstance(nq, int) and nq >= 1 and isinstance(nu, int) and nu >= 1):
        raise ValueError(f"{name}: n_q and n_u must be integers >= 1, got {nq!r}, {nu!r}")
    if len(plant.state_names) != 2 * nq or len(plant.input_names) != nu:
        raise ValueError(f"{name}: state_names must have {2 * nq} names and input_names {nu}")
    k = plant.kernel
    if not isinstance(k, PlantKernel):
        raise TypeError(f"{name}: kernel must be a PlantKernel, got {type(k).__name__}")
    if (k.n_q, k.n_u) != (nq, nu):
        raise ValueError(f"{name}: kernel sizes {(k.n_q, k.n_u)} differ from the plant's {(nq, nu)}")
    p = np.asarray(plant.packed, dtype=float)
    if p.shape != (k.n_params,) or not np.all(np.isfinite(p)):
        raise ValueError(f"{name}: packed must be {k.n_params} finite values, got shape {p.shape}")
    rng = np.random.default_rng(seed)
    x = rng.normal(0.0, 1.0, (batch, 2 * nq))
    u = rng.normal(0.0, 1.0, (batch, nu))
    d = rng.normal(0.0, 0.5, (batch, nu))
    f = np.asarray(plant.dynamics(x, u, d))
    if f.shape != (batch, 2 * nq):
        raise ValueError(f"{name}: dynamics must return shape {(batch, 2 * nq)}, got {f.shape}")
    if not np.all(np.isfinite(f)):
        raise ValueError(f"{name}: dynamics returned non-finite values at random states")
    if not np.array_equal(f[:, 0::2], x[:, 1::2]):
        raise ValueError(f"{name}: dynamics must return each joint's rate as its position's derivative")
    f1 = np.asarray(plant.dynamics(x[0], u[0], d[0]))
    if f1.shape != (2 * nq,) or not np.allclose(f1, f[0], rtol=1e-12, atol=1e-12):
        raise ValueError(f"{name}: dynamics must broadcast: one state gives one row of a batch")
    w = np.zeros(max(k.n_work, 1))
    out = np.empty(2 * nq)
    for b in range(batch):
        k.xdot(x[b], u[b], d[b], p, w, out)
        if not np.allclose(out, f[b], rtol=1e-9, atol=1e-9):
            raise ValueError(f"{name}: kernel.xdot differs from dynamics at a random state "
                             f"(largest difference {np.max(np.abs(out - f[b])):.3g})")
    if k.aux is not None:
        _check_aux(name, k, x, u, d, p, w, f)
    if hasattr(plant, "mass_matrix") and getattr(plant, "mass_matrix_of_q", True):
        m = np.asarray(plant.mass_matrix(x[:, 0::2]))
        if m.shape != (batch, nq, nq):
            raise ValueError(f"{name}: mass_matrix must map (B, {nq}) to (B, {nq}, {nq}), got {m.shape}")
        if not np.allclose(m, np.swapaxes(m, 1, 2), rtol=1e-12, atol=1e-15):
            raise ValueError(f"{name}: mass_matrix is not symmetric")
        if not np.all(np.linalg.eigvalsh(m) > 0):
            raise ValueError(f"{name}: mass_matrix is not positive definite at a random state")


def _check_aux(name, k: PlantKernel, x, u, d, p, w, f) -> None:
    out = np.empty(x.shape[1])
    for b in range(x.shape[0]):
        aux = k.aux.start(x[b])
        k.aux.xdot(x[b], aux, u[b], d[b], p, w, out)
        if not np.allclose(out, f[b], rtol=1e-12, atol=1e-12):
            raise ValueError(f"{name}: kernel.aux.xdot differs from dynamics at a random state")
        xs = x[b] + 1e-3 * f[b]
        aux_s = k.aux.near(aux, x[b], xs)
        k.aux.xdot(xs, aux_s, u[b], d[b], p, w, out)
        ref = np.empty_like(out)
        k.xdot(xs, u[b], d[b], p, w, ref)
        if not np.allclose(out, ref, rtol=1e-12, atol=1e-12 * max(1.0, math.fsum(abs(ref)))):
            raise ValueError(f"{name}: kernel.aux.near gives another derivative than xdot")
