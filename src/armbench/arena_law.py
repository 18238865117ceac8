"""The ideal arena's law: the inner compiled law with its torque saturated at the plant's
input and, with ``[arena] noise``, its measurements noisy (:class:`armbench.arena.Arena`;
``docs/scenarios.md``), and :class:`ArenaController`, the controller that runs it."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    pass

__all__ = ["ArenaController", "arena_law", "noise_table"]

def noise_table(arena, t_final: float, n_x: int) -> np.ndarray:
    """The noise's knots ``(n, n_x)``, ``1 / noise_rate`` apart from t = 0 past ``t_final``."""
    n = int(math.ceil(t_final * arena.noise_rate)) + 2
    rng = np.random.default_rng(arena.noise_seed)
    return rng.standard_normal((n, n_x)) * np.asarray(arena.noise, dtype=float)


def noise_at(p, off, t, x, out):
    """``out = x + noise(t)``: the knots are ``p[off + 2:]`` (``n_x`` per knot), the rate
    ``p[off]`` (Hz), the number of knots ``p[off + 1]``; linear between knots."""
    nx = x.shape[0]
    rate = p[off]
    nk = int(p[off + 1])
    s = t * rate
    if s < 0.0:
        s = 0.0
    k = int(math.floor(s))
    if k > nk - 2:
        k = nk - 2
    f = s - k
    if f > 1.0:
        f = 1.0
    base = off + 2 + k * nx
    for i in range(nx):
        out[i] = x[i] + (1.0 - f) * p[base + i] + f * p[base + nx + i]


def clip_u(u, p, off):
    """Saturate ``u`` at ``+-p[off + j]``; a nan stays nan (and the run reports it)."""
    for j in range(u.shape[0]):
        hi = p[off + j]
        if u[j] > hi:
            u[j] = hi
        elif u[j] < -hi:
            u[j] = -hi


def clip1(v, hi):
    if v > hi:
        return hi
    if v < -hi:
        return -hi
    return v


# Templates for :func:`arena_law` (copied unchanged by armbench.engine.specialise; the
# names in capitals are bound per inner law).
_INNER = _INNER_U = _NOISE = _CLIP = _CLIP1 = None
U_OFF = N_OFF = NX = 0


def saturated_law(t, x, xd, ad, d, z, p, ref, dist, u, zout, sig):
    """The inner law, its torque saturated (``p``: the inner law's, then ``u_max``)."""
    _INNER(t, x, xd, ad, d, z, p, ref, dist, u, zout, sig)
    _CLIP(u, p, U_OFF)


def noisy_law(t, x, xd, ad, d, z, p, ref, dist, u, zout, sig):
    """The inner law on a noisy measurement, its torque saturated."""
    xn = np.empty(NX)
    _NOISE(p, N_OFF, t, x, xn)
    _INNER(t, xn, xd, ad, d, z, p, ref, dist, u, zout, sig)
    _CLIP(u, p, U_OFF)


def saturated_lane(p, t, x0, x1, x2, x3, r0, r1, r2, r3, z0, z1, z2, z3):
    """The inner law's scalar form (two inputs), its torques saturated."""
    out = _INNER_U(p, t, x0, x1, x2, x3, r0, r1, r2, r3, z0, z1, z2, z3)
    return (_CLIP1(out[0], p[U_OFF]), _CLIP1(out[1], p[U_OFF + 1])) + out[2:]


_MADE: dict = {}


def arena_law(law, arena, t_final: float, n_x: int, n_u: int):
    """The compiled law ``law`` in ``arena`` (a :class:`CompiledLaw` of the same state)."""
    from numba import njit

    from .controllers.base import CompiledLaw
    from .engine.specialise import build_module, inlined, nrt_free

    um = np.asarray(arena.u_max if arena.u_max is not None else (math.inf,) * n_u, dtype=float)
    u_off = law.params.size
    extra = [um]
    n_off = u_off + n_u
    if arena.noisy:
        tab = noise_table(arena, t_final, n_x)
        extra.append(np.r_[arena.noise_rate, tab.shape[0], tab.ravel()])
    params = np.concatenate([law.params, *extra])
    free = nrt_free(law.kernel) and not arena.noisy
    key = (law.kernel, law.scalar, arena.noisy, u_off, n_x, n_u)
    if key not in _MADE:
        deco = ('@njit(cache=True, error_model="numpy", _nrt=False)\n' if free
                else '@njit(cache=True, error_model="numpy")\n')
        inner = inlined(law.kernel) if nrt_free(law.kernel) else law.kernel
        bound = {"_INNER": inner, "_CLIP": njit(inline="always")(clip_u),
                 "_NOISE": njit(inline="always", error_model="numpy")(noise_at)}
        consts = {"U_OFF": u_off, "N_OFF": n_off, "NX": n_x}
        entry = "noisy_law" if arena.noisy else "saturated_law"
        tmpl = noisy_law if arena.noisy else saturated_law
        kernel = build_module(f"arena_{entry}", (tmpl,), entry, consts, bound, deco)
        scalar = None
        if law.scalar is not None and not arena.noisy and n_u == 2:
            scalar = build_module("arena_lane", (saturated_lane,), "saturated_lane",
                                  {"U_OFF": u_off},
                                  {"_INNER_U": law.scalar, "_CLIP1": njit(inline="always")(clip1)},
                                  '@njit(cache=True, error_model="numpy", inline="always")\n')
        _MADE[key] = (kernel, scalar)
    kernel, scalar = _MADE[key]
    layout = law.layout + (("arena_u_max", n_u),) if law.layout else ()
    if layout and arena.noisy:
        layout = layout + (("arena_noise", params.size - n_off),)
    return CompiledLaw(kernel, params, law.n_states, law.n_signals, law.discrete, law.z0, scalar,
                       layout, law.n_q)


class ArenaController:
    """A controller in an arena: the same law, its torque saturated at the plant's input
    and its measurements noisy.  Everything else is the inner controller's."""

    def __init__(self, inner, arena, t_final: float, n_x: int, n_u: int) -> None:
        self.inner = inner
        self.arena = arena
        self._shape = (t_final, n_x, n_u)
        law = inner.compiled() if hasattr(inner, "compiled") else None
        self._law = None if law is None else arena_law(law, arena, t_final, n_x, n_u)
        self._um = np.asarray(arena.u_max if arena.u_max is not None else (math.inf,) * n_u)
        self._tab = noise_table(arena, t_final, n_x) if arena.noisy else None

    def __getattr__(self, name):
        if name == "inner":
            raise AttributeError(name)
        return getattr(self.inner, name)

    def compiled(self):
        return self._law

    def _measured(self, t: float, x):
        if self._tab is None:
            return x
        x = np.asarray(x, dtype=float)
        p = np.r_[self.arena.noise_rate, self._tab.shape[0], self._tab.ravel()]
        out = np.empty_like(x)
        nb = x.reshape(-1, x.shape[-1])
        o = out.reshape(nb.shape)
        for i in range(nb.shape[0]):
            noise_at(p, 0, float(t), nb[i], o[i])
        return out

    def _compiled_run(self, t, x, x_d, z):
        from .controllers.base import CompiledController

        return CompiledController._run(self, t, x, x_d, z)

    def step(self, t, x, x_d, z, a_d=None):
        import inspect

        if self._law is not None:
            u, zo, _ = self._compiled_run(t, x, x_d, z)
            return u, zo
        kw = {}
        if a_d is not None and "a_d" in inspect.signature(self.inner.step).parameters:
            kw["a_d"] = a_d
        u, zo = self.inner.step(t, self._measured(t, x), x_d, z, **kw)
        return np.clip(np.asarray(u, dtype=float), -self._um, self._um), zo

    def signals(self, t, x, x_d, z):
        if self._law is not None:
            return self._compiled_run(t, x, x_d, z)[2]
        return self.inner.signals(t, self._measured(t, x), x_d, z)

    def reset(self, batch: int):
        return self.inner.reset(batch)
