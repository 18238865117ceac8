"""The controller protocol.

A controller maps ``(t, x, x_d, z)`` to a torque ``u`` for a batch of arms: ``x`` and
``x_d`` have shape ``(B, 2 n_q)`` in the order ``[q1, q1dot, q2, q2dot, ...]``, ``z`` is
the controller's own state ``(B, n_states)`` and ``u`` has shape ``(B, n_u)`` (N*m).  A
``step`` with a keyword parameter ``a_d`` also receives the reference's accelerations
``(B, n_q)`` (computed-torque and sliding-mode laws need them).

``sample_time`` is ``0.0`` for a continuous controller, evaluated at every
integrator stage (Simulink semantics); then ``step`` returns ``(u, dz/dt)`` and the
engine integrates ``z`` with the plant.  A sampled controller has ``sample_time > 0``:
the engine calls ``step`` at each sample instant, holds ``u`` (zero-order hold) and
sets ``z`` to what ``step`` returned.  With ``discrete = False`` a sampled controller
returns ``dz/dt`` and the engine applies a forward-Euler update; with
``discrete = True`` it returns the next state directly.

A controller may also expose a :class:`CompiledLaw`, the same law as a numba kernel
for one arm; the engine then runs it in a compiled loop, and the built-in
controllers' ``step`` calls it too.  Python and compiled controllers follow this one
protocol.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

__all__ = ["CompiledLaw", "Controller", "ControllerBase", "check_controller"]


@runtime_checkable
class Controller(Protocol):
    """What the engine needs from a controller (see the module docstring)."""

    name: str
    sample_time: float
    discrete: bool
    n_states: int
    signal_names: tuple[str, ...]

    def reset(self, batch: int) -> np.ndarray:
        """Initial internal state, shape ``(batch, n_states)``."""

    def step(self, t: float, x: np.ndarray, x_d: np.ndarray, z: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray]:
        """``(u, z_out)``: torque ``(B, 2)`` and ``dz/dt`` or the next ``z``."""

    def signals(self, t: float, x: np.ndarray, x_d: np.ndarray, z: np.ndarray) -> np.ndarray:
        """Extra outputs to record, shape ``(B, len(signal_names))``."""


@dataclass(frozen=True, eq=False)
class CompiledLaw:
    """A control law as a numba kernel for one arm: what a controller hands the engine.

    ``kernel(t, x, xd, ad, d, z, params, ref, dist, u, zout, sig)`` writes the torque into
    ``u`` (``n_u`` values), ``dz/dt`` (continuous law) or the next state (``discrete``)
    into ``zout`` and the recorded signals into ``sig``.  It reads the state ``x`` and the
    desired state ``xd`` (``2 n_q`` values, interleaved as ``[q1, q1dot, ...]``), the
    reference's accelerations ``ad`` (``n_q``), the current disturbance ``d`` (for laws
    that measure it), its state ``z`` and ``params``; ``ref`` and ``dist`` are the signal
    programs, for laws that look ahead (MPC preview).  A kernel compiled with
    ``_nrt=False`` (it allocates nothing) is inlined into a loop without reference
    counting.

    ``scalar`` is an optional form on scalars for the lane loop
    (:mod:`armbench.engine.lanes`); ``layout`` names the blocks of ``params`` in order,
    ``(name, length)``, declared once where the law is; ``n_q`` is the number of joints
    the law is written for (``None``: any).  ``lag = (z_off, p_off)`` marks a sampled law
    whose torque reaches the plant through a first-order lag (:mod:`armbench.arena`): the
    loop applies ``u + (z[z_off + j] - u) exp(-(t - t_k) params[p_off])`` between samples,
    ``z[z_off:]`` being the lag's value at the sample ``t_k``.
    """

    kernel: Callable
    params: np.ndarray
    n_states: int = 0
    n_signals: int = 0
    discrete: bool = False
    z0: np.ndarray = field(default_factory=lambda: np.zeros(0))
    scalar: Callable | None = None
    layout: tuple[tuple[str, int], ...] = ()
    n_q: int | None = None
    lag: tuple[int, int] | None = None

    def __post_init__(self) -> None:
        if not hasattr(self.kernel, "py_func"):
            raise TypeError("CompiledLaw.kernel: must be a numba-compiled function (@njit)")
        params = np.ascontiguousarray(self.params, dtype=np.float64).reshape(-1)
        object.__setattr__(self, "params", params)
        z0 = np.ascontiguousarray(self.z0, dtype=np.float64).reshape(-1)
        object.__setattr__(self, "z0", z0)
        if z0.size != self.n_states:
            raise ValueError(f"CompiledLaw.z0: must have n_states = {self.n_states} values, "
                             f"got {z0.size}")
        if self.lag is not None and not (self.discrete and 0 <= self.lag[0] < self.n_states
                                         and 0 <= self.lag[1] < params.size):
            raise ValueError(f"CompiledLaw.lag: must point into z and params of a discrete law, "
                             f"got {self.lag}")
        if self.layout and sum(n for _, n in self.layout) != params.size:
            raise ValueError(f"CompiledLaw.layout: covers {sum(n for _, n in self.layout)} "
                             f"values, params has {params.size}")

    def param(self, name: str) -> np.ndarray:
        """The block ``name`` of ``params`` (by ``layout``)."""
        o = 0
        for n, k in self.layout:
            if n == name:
                return self.params[o:o + k]
            o += k
        raise KeyError(f"{name!r}: not in the law's layout ({', '.join(n for n, _ in self.layout)})")


class ControllerBase:
    """Defaults for a user's controller: stateless, continuous, no extra signals.

    Subclass it and implement :meth:`step`; set ``sample_time`` for a sampled one.
    """

    name: str = "controller"
    sample_time: float = 0.0
    discrete: bool = False
    n_states: int = 0
    signal_names: tuple[str, ...] = ()

    def reset(self, batch: int) -> np.ndarray:
        return np.zeros((batch, self.n_states))

    def step(self, t, x, x_d, z):  # pragma: no cover - abstract
        raise NotImplementedError

    def signals(self, t, x, x_d, z) -> np.ndarray:
        return np.zeros((x.shape[0], len(self.signal_names)))

    def compiled(self) -> CompiledLaw | None:
        """A compiled kernel of the same law, or ``None`` (the engine then calls ``step``)."""
        return None


class CompiledController(ControllerBase):
    """Base of the built-in controllers: ``step`` and ``signals`` run :meth:`compiled`."""

    def reset(self, batch: int) -> np.ndarray:
        law = self.compiled()
        return np.tile(law.z0, (batch, 1)).reshape(batch, law.n_states)

    def _run(self, t, x, x_d, z, d=None, ref=None, dist=None, a_d=None):
        law = self.compiled()
        x = np.asarray(x, dtype=float)
        nx = x.shape[-1]
        nq = nx // 2
        nu = getattr(self, "n_inputs", nq)
        x = np.ascontiguousarray(x).reshape(-1, nx)
        b = x.shape[0]
        xd = np.ascontiguousarray(np.broadcast_to(x_d, (b, nx)), dtype=float)
        ad = (np.zeros((b, nq)) if a_d is None
              else np.ascontiguousarray(np.broadcast_to(a_d, (b, nq)), dtype=float))
        z = np.ascontiguousarray(z, dtype=float).reshape(b, law.n_states)
        d = np.zeros((b, nu)) if d is None else np.ascontiguousarray(np.broadcast_to(d, (b, nu)))
        empty = np.zeros((1, 9))
        ref = empty if ref is None else ref
        dist = empty if dist is None else dist
        u = np.empty((b, nu))
        zout = np.empty((b, law.n_states))
        sig = np.empty((b, law.n_signals))
        from ..engine.specialise import apply_for

        apply_for(law)(float(t), x, xd, ad, d, z, law.params, ref, dist, u, zout, sig)
        return u, zout, sig

    def step(self, t, x, x_d, z, a_d=None):
        u, zout, _ = self._run(t, x, x_d, z, a_d=a_d)
        return u, zout

    def signals(self, t, x, x_d, z, a_d=None):
        return self._run(t, x, x_d, z, a_d=a_d)[2]


def _no_writes(ctrl, method: str, given, originals) -> None:
    for name, a, b in zip(("x", "x_d", "z"), given, originals, strict=True):
        if not np.array_equal(np.asarray(a), b, equal_nan=True):
            raise ValueError(f"{ctrl.name}: {method} writes into its argument {name} in place; "
                             "the engine owns x, x_d and z (and hands them read-only): "
                             "copy before modifying")


def check_controller(ctrl: Any, batch: int = 3, plant: Any = None) -> None:
    """Validate a controller against the protocol; raise ``TypeError`` or ``ValueError``.

    The states and torques are sized by ``plant`` (default: the controller's ``n_q``
    joints if it declares them, else two).

    Checks the attributes and their types, the shapes ``reset``, ``step`` and
    ``signals`` return for a batch, finiteness at a nominal state, that ``step`` and
    ``signals`` leave their arguments unchanged, and that a controller does not keep
    hidden per-call state (two calls give the same result).
    """
    for attr in ("name", "sample_time", "discrete", "n_states", "signal_names"):
        if not hasattr(ctrl, attr):
            raise TypeError(f"{type(ctrl).__name__}: missing attribute {attr!r}")
    ts = ctrl.sample_time
    if not (isinstance(ts, (int, float)) and math.isfinite(ts) and ts >= 0):
        raise ValueError(f"{ctrl.name}: sample_time must be a number >= 0 s, got {ts!r}")
    if ctrl.discrete and ts == 0:
        raise ValueError(f"{ctrl.name}: a discrete controller needs sample_time > 0")
    if not (isinstance(ctrl.n_states, int) and ctrl.n_states >= 0):
        raise ValueError(f"{ctrl.name}: n_states must be an integer >= 0")
    z = np.asarray(ctrl.reset(batch))
    if z.shape != (batch, ctrl.n_states):
        raise ValueError(f"{ctrl.name}: reset({batch}) must return shape "
                         f"{(batch, ctrl.n_states)}, got {z.shape}")
    nq = plant.n_q if plant is not None else getattr(ctrl, "n_q", 2)
    nu = plant.n_u if plant is not None else getattr(ctrl, "n_inputs", nq)
    rng = np.random.default_rng(0)
    x = rng.normal(0.0, 0.5, (batch, 2 * nq))
    xd = rng.normal(0.0, 0.5, (batch, 2 * nq))
    args = [x.copy(), xd.copy(), z.copy()]
    out = ctrl.step(0.0, *args)
    _no_writes(ctrl, "step", args, (x, xd, z))
    if not (isinstance(out, tuple) and len(out) == 2):
        raise TypeError(f"{ctrl.name}: step must return a tuple (u, z_out)")
    u, zo = (np.asarray(a) for a in out)
    if u.shape != (batch, nu):
        raise ValueError(f"{ctrl.name}: step must return u of shape {(batch, nu)}, got {u.shape}")
    if zo.shape != (batch, ctrl.n_states):
        raise ValueError(f"{ctrl.name}: step must return z_out of shape "
                         f"{(batch, ctrl.n_states)}, got {zo.shape}")
    if not (np.all(np.isfinite(u)) and np.all(np.isfinite(zo))):
        raise ValueError(f"{ctrl.name}: step returned non-finite values at a nominal state")
    u2, _ = ctrl.step(0.0, x.copy(), xd.copy(), z.copy())
    if not np.array_equal(u, np.asarray(u2)):
        raise ValueError(f"{ctrl.name}: step is not a function of its arguments "
                         "(two identical calls differ; keep state in z)")
    args = [x.copy(), xd.copy(), z.copy()]
    s = np.asarray(ctrl.signals(0.0, *args))
    _no_writes(ctrl, "signals", args, (x, xd, z))
    if s.shape != (batch, len(ctrl.signal_names)):
        raise ValueError(f"{ctrl.name}: signals must return shape "
                         f"{(batch, len(ctrl.signal_names))}, got {s.shape}")
