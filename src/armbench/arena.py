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

Physical terms (a controller as a real robot runs it; each needs ``sample_time > 0``)::

    [arena]
    preset = "physical"        # the defaults below ("ideal": today's continuous, noise-free
                               # arena; keys given beside a preset override it)
    sample_time = 0.001        # s: every controller sampled at Ts, zero-order hold
    delay = 1                  # samples between a measurement and its torque taking effect
    encoder_resolution = 2.4e-5    # rad: each q quantised, r * floor(q / r + 0.5) (0: none)
    noise_std = 0.0            # rad, one or per joint: Gaussian, one draw per sample
    velocity_noise_std = 0.0   # rad/s, one or per joint ("measured" velocity only)
    noise_seed = 0             # the same noise sequence for every controller (paired)
    velocity = "difference"    # "measured": true qdot + noise; "difference": backward
                               # difference of the measured q through a first-order low-pass
    velocity_cutoff = 200.0    # Hz, the low-pass's cutoff (inf: the raw difference)
    actuator_tau = 0.001       # s: first-order lag of the applied torque (0: none)
    du_max = 1e6               # N*m/s, one or per input: rate limit of the command (default: none)

At each sample ``t_k = k Ts`` the controller reads ``q_m = quant(q(t_k) + noise_std n_k)``
and ``v_m`` (``qdot(t_k) + velocity_noise_std n'_k``, or ``v_k = v_(k-1) + alpha (raw_k -
v_(k-1))`` with ``raw_k = (q_m,k - q_m,k-1) / Ts``, ``raw_0 = 0``, ``v_(-1) = 0`` and
``alpha = 1 - exp(-2 pi f_c Ts)``), and computes ``u_c,k``.  The command that enters the
actuator at sample ``k`` is ``u_c,(k - delay)`` (zero before), saturated at ``u_max`` and
rate-limited, ``c_k = clip(sat, c_(k-1) -+ du_max Ts)`` with ``c_(-1) = 0``.  The plant
receives ``u_a(t) = c_k + (a_k - c_k) exp(-(t - t_k) / tau)`` on ``[t_k, t_(k+1))``,
``a_(k+1) = u_a(t_(k+1))``, ``a_0 = 0``: the exact response of the first-order lag to the
held command, evaluated at every integrator stage.  The noise tables are drawn once from
``noise_seed`` (positions, then velocities: ``default_rng(seed).standard_normal((n, n_q))``
each, ``n = floor(t_final / Ts + 0.5) + 2``).  The metrics score ``u_a``, the torque the
plant receives.  Every term runs inside the compiled loop (:func:`physical_law`, its state
carried with the controller's: the delay line, the last measurement, the filter, the
command and the lag's value at the sample); a controller with only a Python ``step`` is
refused in a physical arena.

The arena is part of the scenario (its hash, its resolved ``scenario.toml``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numpy as np

from .config import ScenarioError, no_unknown, number, table

__all__ = ["PRESETS", "Arena", "ArenaController", "arena_law", "noise_table", "physical_law_for"]

_KNOW = ("own", "none", "measured", "preview")
_VELOCITY = ("measured", "difference")
#: The physical terms and their "off" values.
PHYSICAL_OFF = {"delay": 0, "encoder_resolution": 0.0, "noise_std": None,
                "velocity_noise_std": None, "velocity": "measured", "velocity_cutoff": math.inf,
                "actuator_tau": 0.0, "du_max": None}
#: ``[arena] preset``: the values a preset gives (keys given beside it override them).
PRESETS = {
    "ideal": {"sample_time": 0.0},
    "physical": {"sample_time": 1.0e-3, "delay": 1, "encoder_resolution": 2.0 * math.pi / 2 ** 18,
                 "velocity": "difference", "velocity_cutoff": 200.0, "actuator_tau": 1.0e-3},
}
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
    preset: str | None = None
    delay: int = 0
    encoder_resolution: float = 0.0
    noise_std: tuple[float, ...] | None = None
    velocity_noise_std: tuple[float, ...] | None = None
    velocity: str = "measured"
    velocity_cutoff: float = math.inf
    actuator_tau: float = 0.0
    du_max: tuple[float, ...] | None = None

    @classmethod
    def from_dict(cls, key: str, d, n_x: int, n_u: int) -> Arena:
        d = table(key, d)
        no_unknown(key, d, [f.name for f in fields(cls)])
        preset = d.get("preset")
        if preset is not None and preset not in PRESETS:
            raise ScenarioError(f"{key}.preset: must be one of "
                                f"{', '.join(repr(k) for k in PRESETS)}, got {preset!r}")
        if preset == "ideal":
            given = [k for k in PHYSICAL_OFF if k in d]
            if given or "noise" in d:
                bad = (given or ["noise"])[0]
                raise ScenarioError(f"{key}.{bad}: not allowed with preset = 'ideal' (the "
                                    "continuous, noise-free arena); drop the preset or the key")
        d = {**PRESETS.get(preset, {}), **d}
        n_q = n_x // 2
        um = _per(f"{key}.u_max", d.get("u_max"), n_u, "N*m per input", lo_open=True)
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
        delay = d.get("delay", 0)
        if isinstance(delay, bool) or not isinstance(delay, int) or not 0 <= delay <= 1000:
            raise ScenarioError(f"{key}.delay: must be an integer from 0 to 1000 (samples), "
                                f"got {delay!r}")
        res = number(f"{key}.encoder_resolution", d.get("encoder_resolution", 0.0), lo=0.0, hi=1.0)
        nstd = _per(f"{key}.noise_std", d.get("noise_std"), n_q, "rad per joint",
                    allow_inf=False)
        vstd = _per(f"{key}.velocity_noise_std", d.get("velocity_noise_std"), n_q,
                    "rad/s per joint", allow_inf=False)
        vel = d.get("velocity", "measured")
        if vel not in _VELOCITY:
            raise ScenarioError(f"{key}.velocity: must be one of "
                                f"{', '.join(repr(k) for k in _VELOCITY)}, got {vel!r}")
        fc = number(f"{key}.velocity_cutoff", d.get("velocity_cutoff", math.inf), lo=0.0,
                    lo_open=True, allow_inf=True)
        tau = number(f"{key}.actuator_tau", d.get("actuator_tau", 0.0), lo=0.0, hi=10.0)
        du = _per(f"{key}.du_max", d.get("du_max"), n_u, "N*m/s per input", lo_open=True)
        a = cls(um, ts, nz, rate, seed, know, preset, delay, res, nstd, vstd, vel, fc, tau, du)
        if a.physical:
            term = a.physical_terms()[0]
            if not (ts or 0.0) > 0.0:
                raise ScenarioError(f"{key}.{term}: a physical term needs {key}.sample_time > 0 "
                                    "(the controllers sampled, as on a real robot)")
            if nz is not None:
                raise ScenarioError(f"{key}.noise: not with the physical terms ({term}); use "
                                    f"{key}.noise_std (rad, drawn once per sample)")
            if vstd is not None and any(v > 0 for v in vstd) and vel != "measured":
                raise ScenarioError(f"{key}.velocity_noise_std: applies to velocity = "
                                    "'measured' only (a difference inherits the position noise)")
            if nstd is None:        # written out, so that the resolved table reads back equal
                a = replace(a, noise_std=(0.0,) * n_q)
        return a

    def to_dict(self) -> dict:
        out: dict = {"noise_rate": self.noise_rate, "noise_seed": self.noise_seed,
                     "disturbance": self.disturbance}
        if self.u_max is not None:
            out["u_max"] = list(self.u_max)
        if self.sample_time is not None:
            out["sample_time"] = self.sample_time
        if self.noise is not None:
            out["noise"] = list(self.noise)
        if self.preset is not None:
            out["preset"] = self.preset
        if self.physical:
            out.update(delay=self.delay, encoder_resolution=self.encoder_resolution,
                       noise_std=list(self.noise_std or ()),
                       velocity=self.velocity, velocity_cutoff=self.velocity_cutoff,
                       actuator_tau=self.actuator_tau)
            if self.velocity_noise_std is not None:
                out["velocity_noise_std"] = list(self.velocity_noise_std)
            if self.du_max is not None:
                out["du_max"] = list(self.du_max)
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

    def physical_terms(self) -> list[str]:
        """The physical terms this arena applies (by key), in the table's order."""
        on = {"delay": self.delay > 0, "encoder_resolution": self.encoder_resolution > 0,
              "noise_std": any(v > 0 for v in self.noise_std or ()),
              "velocity_noise_std": any(v > 0 for v in self.velocity_noise_std or ()),
              "velocity": self.velocity != "measured", "actuator_tau": self.actuator_tau > 0,
              "du_max": any(math.isfinite(v) for v in self.du_max or ())}
        return [k for k, v in on.items() if v]

    @property
    def physical(self) -> bool:
        """Whether a physical term applies: every controller then runs in
        :func:`physical_law` (sampled, delayed, quantised, filtered, lagged)."""
        return bool(self.physical_terms())

    def ideal(self) -> Arena:
        """This arena with every physical term off and every controller continuous (the
        MPCs keep their own sample time); the limit and the disturbance knowledge stay."""
        return replace(self, preset="ideal", sample_time=0.0, noise=None, **PHYSICAL_OFF)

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
        if self.physical:
            return PhysicalController(ctrl, self, t_final, n_x, n_u)
        if not (self.saturates or self.noisy):
            return ctrl
        return ArenaController(ctrl, self, t_final, n_x, n_u)


def _per(key: str, v, n: int, what: str, lo_open: bool = False,
         allow_inf: bool = True) -> tuple[float, ...] | None:
    """A number or a list of ``n`` numbers >= 0 (``> 0`` with ``lo_open``)."""
    if v is None:
        return None
    vals = v if isinstance(v, list) else [v] * n
    if len(vals) != n:
        raise ScenarioError(f"{key}: must be a number or a list of {n} numbers ({what}), "
                            f"got {len(vals)}")
    return tuple(number(f"{key}[{i}]", x, lo=0.0, lo_open=lo_open, allow_inf=allow_inf)
                 for i, x in enumerate(vals))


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


# ---------------------------------------------------------------------- physical arena
# Template for :func:`physical_law_for` (copied unchanged by armbench.engine.specialise):
# the sizes, the offsets into ``p`` (``P_*``, after the inner law's parameters) and into
# ``z`` (``Z_*``, after the inner law's state) and the switches are bound per inner law.
NQ = NU = NZI = NZB = DELAY = VEL = 0
INNER_DISCRETE = NOISE = VNOISE = QUANT = False
P_TS = P_ROWS = P_UMAX = P_DU = P_RES = P_ALPHA = P_GAIN = P_NSTD = P_VSTD = P_TAB = P_VTAB = 0
Z_BUF = Z_QP = Z_V = Z_FIRST = Z_C = Z_A = 0


def physical_law(t, x, xd, ad, d, z, p, ref, dist, u, zout, sig):
    """The inner law at a sample, as a real robot runs it (the module docstring): the
    measurement, the velocity estimate, the inner law, the delay line, saturation, the
    rate limit and the lag's value at this sample (which the loop continues between
    samples: ``CompiledLaw.lag``)."""
    ts = p[P_TS]
    k = int(math.floor(t / ts + 0.5))
    rows = int(p[P_ROWS])
    if k > rows - 1:
        k = rows - 1
    if k < 0:
        k = 0
    first = z[Z_FIRST] == 0.0
    xm = np.empty(NX)
    for j in range(NQ):
        q = x[2 * j]
        if NOISE:
            q += p[P_NSTD + j] * p[P_TAB + k * NQ + j]
        if QUANT:
            q = p[P_RES] * math.floor(q / p[P_RES] + 0.5)
        xm[2 * j] = q
        if VEL == 0:
            v = x[2 * j + 1]
            if VNOISE:
                v += p[P_VSTD + j] * p[P_VTAB + k * NQ + j]
        else:
            qp = q if first else z[Z_QP + j]
            vf = 0.0 if first else z[Z_V + j]
            v = vf + p[P_ALPHA] * ((q - qp) / ts - vf)
        zout[Z_QP + j] = q
        zout[Z_V + j] = v
        xm[2 * j + 1] = v
    zi = np.empty(NZB)
    zo = np.empty(NZB)
    for c in range(NZI):
        zi[c] = z[c]
    uc = np.empty(NU)
    _INNER(t, xm, xd, ad, d, zi, p, ref, dist, uc, zo, sig)
    for c in range(NZI):
        zout[c] = zo[c] if INNER_DISCRETE else zi[c] + ts * zo[c]
    for j in range(NU):
        cmd = uc[j]
        if DELAY > 0:
            cmd = z[Z_BUF + j]
            for s in range(DELAY - 1):
                zout[Z_BUF + s * NU + j] = z[Z_BUF + (s + 1) * NU + j]
            zout[Z_BUF + (DELAY - 1) * NU + j] = uc[j]
        hi = p[P_UMAX + j]
        if cmd > hi:
            cmd = hi
        elif cmd < -hi:
            cmd = -hi
        cp = z[Z_C + j]
        step = p[P_DU + j] * ts
        if cmd > cp + step:
            cmd = cp + step
        elif cmd < cp - step:
            cmd = cp - step
        zout[Z_A + j] = cp + (z[Z_A + j] - cp) * p[P_GAIN]
        zout[Z_C + j] = cmd
        u[j] = cmd
    zout[Z_FIRST] = 1.0


def physical_tables(arena: Arena, t_final: float, n_q: int) -> tuple[np.ndarray, np.ndarray]:
    """The noise tables ``(n, n_q)`` of positions and velocities, one row per sample (unit
    variance; scaled by ``noise_std`` and ``velocity_noise_std`` in the law)."""
    n = int(math.floor(t_final / arena.sample_time + 0.5)) + 2
    rng = np.random.default_rng(arena.noise_seed)
    return rng.standard_normal((n, n_q)), rng.standard_normal((n, n_q))


def physical_law_for(law, arena: Arena, t_final: float, n_x: int, n_u: int):
    """The compiled law ``law`` in a physical ``arena``: a discrete law sampled at the
    arena's ``sample_time`` whose state carries the inner law's, then the delay line,
    the last measured positions and velocity estimates, a started flag, the command held
    and the lag's value at the sample (``lag`` points the loop to the last two)."""
    from .controllers.base import CompiledLaw
    from .engine.specialise import build_module, inlined, nrt_free

    n_q = n_x // 2
    ts = float(arena.sample_time)
    inf = (math.inf,) * n_u
    ptab, vtab = physical_tables(arena, t_final, n_q)
    noise, vnoise = ("noise_std" in arena.physical_terms(),
                     "velocity_noise_std" in arena.physical_terms())
    tau = arena.actuator_tau
    blocks = [("arena_sample_time", [ts]), ("arena_rows", [float(ptab.shape[0])]),
              ("arena_u_max", arena.u_max or inf), ("arena_du_max", arena.du_max or inf),
              ("arena_encoder", [arena.encoder_resolution]),
              ("arena_alpha", [1.0 - math.exp(-2.0 * math.pi * arena.velocity_cutoff * ts)]),
              ("arena_lag_gain", [math.exp(-ts / tau) if tau > 0 else 0.0]),
              ("arena_lag_rate", [1.0 / tau if tau > 0 else math.inf]),
              ("arena_noise_std", arena.noise_std or (0.0,) * n_q),
              ("arena_velocity_noise_std", arena.velocity_noise_std or (0.0,) * n_q)]
    if noise:
        blocks.append(("arena_noise", ptab.ravel()))
    if vnoise:
        blocks.append(("arena_velocity_noise", vtab.ravel()))
    offs, o = {}, law.params.size
    for name, vals in blocks:
        offs[name] = o
        o += len(vals)
    params = np.concatenate([law.params] + [np.asarray(v, dtype=float) for _, v in blocks])
    nzi, dl = law.n_states, arena.delay
    z_buf = nzi
    z_qp = z_buf + dl * n_u
    z_v = z_qp + n_q
    z_first = z_v + n_q
    z_c = z_first + 1
    z_a = z_c + n_u
    n_states = z_a + n_u
    consts = {"NQ": n_q, "NX": n_x, "NU": n_u, "NZI": nzi, "NZB": max(nzi, 1), "DELAY": dl,
              "VEL": _VELOCITY.index(arena.velocity), "INNER_DISCRETE": bool(law.discrete),
              "NOISE": noise, "VNOISE": vnoise, "QUANT": arena.encoder_resolution > 0,
              "P_TS": offs["arena_sample_time"], "P_ROWS": offs["arena_rows"],
              "P_UMAX": offs["arena_u_max"], "P_DU": offs["arena_du_max"],
              "P_RES": offs["arena_encoder"], "P_ALPHA": offs["arena_alpha"],
              "P_GAIN": offs["arena_lag_gain"], "P_NSTD": offs["arena_noise_std"],
              "P_VSTD": offs["arena_velocity_noise_std"], "P_TAB": offs.get("arena_noise", 0),
              "P_VTAB": offs.get("arena_velocity_noise", 0), "Z_BUF": z_buf, "Z_QP": z_qp,
              "Z_V": z_v, "Z_FIRST": z_first, "Z_C": z_c, "Z_A": z_a}
    key = (law.kernel, tuple(sorted(consts.items())))
    if key not in _MADE:
        inner = inlined(law.kernel) if nrt_free(law.kernel) else law.kernel
        _MADE[key] = build_module("arena_physical_law", (physical_law,), "physical_law", consts,
                                  {"_INNER": inner}, '@njit(cache=True, error_model="numpy")\n')
    layout = ()
    if law.layout:
        layout = law.layout + tuple((n, len(v)) for n, v in blocks)
    z0 = np.concatenate([law.z0, np.zeros(n_states - nzi)])
    lag = (z_a, offs["arena_lag_rate"]) if tau > 0 else None
    return CompiledLaw(kernel=_MADE[key], params=params, n_states=n_states,
                       n_signals=law.n_signals, discrete=True, z0=z0, layout=layout,
                       n_q=law.n_q, lag=lag)


class PhysicalController:
    """A controller in a physical arena: sampled at the arena's sample time, on measured
    states, its torque delayed, saturated, rate-limited and lagged
    (:func:`physical_law_for`).  Everything else is the inner controller's."""

    discrete = True

    def __init__(self, inner, arena: Arena, t_final: float, n_x: int, n_u: int) -> None:
        from .config import ScenarioError as _Err

        self.inner = inner
        self.arena = arena
        law = inner.compiled() if hasattr(inner, "compiled") else None
        if law is None:
            raise _Err(f"controllers '{inner.name}': has no compiled law, and a physical arena "
                       f"({', '.join(arena.physical_terms())}) runs inside the compiled loop; "
                       "give it a compiled() law or use an arena without physical terms")
        own = float(getattr(inner, "sample_time", 0.0) or 0.0)
        if own > 0 and not math.isclose(own, arena.sample_time, rel_tol=1e-12):
            raise _Err(f"controllers '{inner.name}': samples at {own:g} s and its type does not "
                       f"let the arena set it; the physical arena samples every controller at "
                       f"arena.sample_time = {arena.sample_time:g} s")
        self.sample_time = float(arena.sample_time)
        self._law = physical_law_for(law, arena, t_final, n_x, n_u)
        self.n_states = self._law.n_states

    def __getattr__(self, name):
        if name == "inner":
            raise AttributeError(name)
        return getattr(self.inner, name)

    def compiled(self):
        return self._law

    def reset(self, batch: int):
        return np.tile(self._law.z0, (batch, 1)).reshape(batch, self.n_states)

    def step(self, t, x, x_d, z, a_d=None):
        from .controllers.base import CompiledController

        u, zo, _ = CompiledController._run(self, t, x, x_d, z, a_d=a_d)
        return u, zo

    def signals(self, t, x, x_d, z, a_d=None):
        from .controllers.base import CompiledController

        return CompiledController._run(self, t, x, x_d, z, a_d=a_d)[2]
