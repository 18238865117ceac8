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

from .config import ScenarioError, no_unknown, number, table

__all__ = ["PRESETS", "VELOCITY_SOURCES", "Arena"]

_KNOW = ("own", "none", "measured", "preview")
VELOCITY_SOURCES = ("measured", "difference")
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
        if vel not in VELOCITY_SOURCES:
            raise ScenarioError(f"{key}.velocity: must be one of "
                                f"{', '.join(repr(k) for k in VELOCITY_SOURCES)}, got {vel!r}")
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
            from .arena_physical import PhysicalController

            return PhysicalController(ctrl, self, t_final, n_x, n_u)
        if not (self.saturates or self.noisy):
            return ctrl
        from .arena_law import ArenaController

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
