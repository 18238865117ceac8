"""One arena for every controller of a scenario: the actuator limit, the sample time, the
measurement noise and what the controllers may know.

A scenario's ``[arena]`` table::

    [arena]
    u_max = 200.0              # N*m, one for every input or one per input; saturation at the
                               # plant's input, whatever the controller asks (default: none)
    sample_time = 0.001        # s: every controller sampled at Ts (0: every one continuous;
                               # absent: each controller's own)
    noise = [1e-3, 1e-2, 1e-3, 1e-2]   # standard deviation per measured state (default: none)
    noise_rate = 1000.0        # Hz: the noise is a piecewise-linear interpolation of
                               # independent Gaussian samples this far apart
    noise_seed = 0
    disturbance = "none"       # what every controller knows of the disturbance:
                               # "none", "measured", "preview" or "own" (each its own setting)

How it applies:

* **Saturation** ``u = clip(u_c, -u_max, u_max)`` is applied to the torque every controller
  computes, before the plant (and before the metrics, which therefore score the torque the
  plant receives).  Controllers that can use the limit know it: types whose settings list
  ``"u_max"`` in their ``ARENA_FIELDS`` get it (the PID's clamping anti-windup).
* **The sample time** replaces ``sample_time`` in the settings of every controller whose type
  lists it.  A controller that must be sampled (MPC) keeps its own where the arena asks for
  continuous control; the scenario's notes say so.
* **Noise** is added to the state every controller reads (never to the plant's state).  It is
  a deterministic function of time: Gaussian samples ``noise_rate`` apart, drawn once from the
  seed, joined linearly.  Being a function of time, it is the same at every integration step,
  so the step-halving check still converges (with steps that divide ``1 / noise_rate``); every
  controller and every Monte-Carlo sample sees the same realisation (paired comparison).
* **Disturbance knowledge** replaces ``disturbance`` in the settings of types that list it.

The arena is part of the scenario (its hash, its resolved ``scenario.toml``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numpy as np

from .config import ScenarioError, no_unknown, number, table

__all__ = ["Arena", "ArenaController", "arena_law", "noise_table"]

_KNOW = ("own", "none", "measured", "preview")
#: Settings fields the arena sets by default, where a type declares no ``ARENA_FIELDS``.
DEFAULT_FIELDS = ("sample_time", "disturbance")


@dataclass(frozen=True)
class Arena:
    """The ``[arena]`` table (see the module docstring); the defaults change nothing."""

    u_max: tuple[float, ...] | None = None
    sample_time: float | None = None
    noise: tuple[float, ...] | None = None
    noise_rate: float = 1000.0
    noise_seed: int = 0
    disturbance: str = "own"

    @classmethod
    def from_dict(cls, key: str, d, n_x: int, n_u: int) -> Arena:
        d = table(key, d)
        no_unknown(key, d, [f.name for f in fields(cls)])
        um = d.get("u_max")
        if um is not None:
            um = um if isinstance(um, list) else [um] * n_u
            if len(um) != n_u:
                raise ScenarioError(f"{key}.u_max: must be a number or a list of {n_u} numbers "
                                    f"(N*m per input), got {len(um)}")
            um = tuple(number(f"{key}.u_max[{i}]", v, lo=0.0, lo_open=True, allow_inf=True)
                       for i, v in enumerate(um))
        ts = d.get("sample_time")
        if ts is not None:
            ts = number(f"{key}.sample_time", ts, lo=0.0, hi=1e4)
        nz = d.get("noise")
        if nz is not None:
            nz = nz if isinstance(nz, list) else [nz] * n_x
            if len(nz) != n_x:
                raise ScenarioError(f"{key}.noise: must be a number or a list of {n_x} numbers "
                                    f"(standard deviation per state), got {len(nz)}")
            nz = tuple(number(f"{key}.noise[{i}]", v, lo=0.0) for i, v in enumerate(nz))
        rate = number(f"{key}.noise_rate", d.get("noise_rate", cls.noise_rate), lo=0.0,
                      lo_open=True, hi=1e6)
        seed = d.get("noise_seed", 0)
        if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2 ** 63:
            raise ScenarioError(f"{key}.noise_seed: must be an integer >= 0, got {seed!r}")
        know = d.get("disturbance", "own")
        if know not in _KNOW:
            raise ScenarioError(f"{key}.disturbance: must be one of "
                                f"{', '.join(repr(k) for k in _KNOW)}, got {know!r}")
        return cls(um, ts, nz, rate, seed, know)

    def to_dict(self) -> dict:
        out: dict = {"noise_rate": self.noise_rate, "noise_seed": self.noise_seed,
                     "disturbance": self.disturbance}
        if self.u_max is not None:
            out["u_max"] = list(self.u_max)
        if self.sample_time is not None:
            out["sample_time"] = self.sample_time
        if self.noise is not None:
            out["noise"] = list(self.noise)
        return out

    @property
    def empty(self) -> bool:
        return self == Arena()

    @property
    def saturates(self) -> bool:
        return self.u_max is not None and any(math.isfinite(v) for v in self.u_max)

    @property
    def noisy(self) -> bool:
        return self.noise is not None and any(v > 0 for v in self.noise)

    # ------------------------------------------------------------------ settings
    def settings_for(self, kind, settings, key: str, notes: list[str] | None = None):
        """``settings`` with the arena's sample time, limit and disturbance knowledge in the
        fields the type lists (``Settings.ARENA_FIELDS``, default ``sample_time`` and
        ``disturbance``)."""
        names = {f.name: f for f in fields(settings)} if _is_dc(settings) else {}
        allowed = getattr(type(settings), "ARENA_FIELDS", DEFAULT_FIELDS)
        change: dict = {}
        if self.sample_time is not None and "sample_time" in names and "sample_time" in allowed:
            meta = names["sample_time"].metadata
            if self.sample_time == 0.0 and meta.get("lo_open"):
                if notes is not None:
                    notes.append(f"{key}: must be sampled; keeps its sample time "
                                 f"{settings.sample_time:g} s in a continuous arena")
            else:
                change["sample_time"] = self.sample_time
        if self.disturbance != "own" and "disturbance" in names and "disturbance" in allowed:
            choices = names["disturbance"].metadata.get("choices") or _KNOW
            if self.disturbance not in choices:
                raise ScenarioError(f"arena.disturbance: {key} cannot use {self.disturbance!r} "
                                    f"(it allows {', '.join(choices)})")
            change["disturbance"] = self.disturbance
        if self.u_max is not None and "u_max" in names and "u_max" in allowed:
            change["u_max"] = tuple(self.u_max)
        if not change:
            return settings
        try:
            return replace(settings, **change)
        except (TypeError, ValueError) as exc:
            raise ScenarioError(f"arena: {key}: {exc}") from None

    # ------------------------------------------------------------------ controllers
    def wrap(self, ctrl, t_final: float, n_x: int, n_u: int):
        """The controller in this arena: its torque saturated and its measurements noisy
        (the controller itself where the arena does neither)."""
        if not (self.saturates or self.noisy):
            return ctrl
        return ArenaController(ctrl, self, t_final, n_x, n_u)


def _is_dc(obj) -> bool:
    import dataclasses

    return dataclasses.is_dataclass(obj) and not isinstance(obj, type)


def noise_table(arena: Arena, t_final: float, n_x: int) -> np.ndarray:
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


def arena_law(law, arena: Arena, t_final: float, n_x: int, n_u: int):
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

    def __init__(self, inner, arena: Arena, t_final: float, n_x: int, n_u: int) -> None:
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
