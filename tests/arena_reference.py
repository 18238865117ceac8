"""Independent reference simulator of the physical arena: a sampled PD (or filtered PD)
law behind a sensor and an actuator, on a plant given as its state derivative.

Written from the arena's mathematics only, as a cross-check for the engine under test;
it imports nothing from ``armbench`` (the plant comes in as ``dynamics(x, u, d)``).

The mathematics (sample time ``Ts``, sample instants ``t_k = k Ts``)
--------------------------------------------------------------------
Sensor, at each ``t_k``:

* noise tables ``N, N2 = rng.standard_normal((n_samples, n_q))``, drawn in that order from
  one ``numpy.random.default_rng(noise_seed)``, ``n_samples = floor(t_final / Ts + 0.5) + 2``;
* positions ``q_m,k = quantise(q(t_k) + noise_std N_k, r)``, ``quantise(y, r) =
  r floor(y / r + 0.5)`` (``r = 0``: none);
* velocities, ``"measured"``: ``v_k = qdot(t_k) + velocity_noise_std N2_k``;
  ``"difference"``: ``raw_k = (q_m,k - q_m,k-1) / Ts`` (``raw_0 = 0``), low-passed
  ``v_k = v_k-1 + alpha (raw_k - v_k-1)``, ``alpha = 1 - exp(-2 pi f_c Ts)``, ``v_-1 = 0``.

Law, on ``x_m = [q1m, v1m, q2m, v2m, ...]`` and the reference at ``t_k``, per joint:

* ``n is None``: ``u_c = kp (q_d - q_m) + kd (qdot_d - v_m)``;
* ``n > 0`` (a PID with ``ki = 0``, forward-Euler filter state ``f``, ``f_0 = 0``):
  ``e = q_d - q_m``, ``u_c = kp e + kd n (e - f)``, ``f_k+1 = f_k + Ts n (e - f_k)``.

Actuator, at each ``t_k``: the command ``u_c,k-D`` (zero for ``k < D``), saturated
``s_k = clip(., -u_max, u_max)``, rate-limited ``c_k = clip(s_k, c_k-1 - du_max Ts,
c_k-1 + du_max Ts)`` (``c_-1 = 0``), then a first-order lag: on ``[t_k, t_k+1)``
``u_a(t) = c_k + (a_k - c_k) exp(-(t - t_k) / tau)``, ``a_k+1 = u_a(t_k+1^-)``, ``a_0 = 0``
(``tau = 0``: ``u_a = c_k``, a zero-order hold).

Plant: classic RK4 at ``h = Ts / m``, ``u_a`` in closed form at each stage's time.
Units: rad, rad/s, N*m, N*m/s, s, Hz.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

__all__ = [
    "ArenaRun",
    "actuator_torques",
    "clip_rate",
    "difference_velocity",
    "lag_next",
    "lag_torque",
    "lowpass_alpha",
    "noise_tables",
    "number_of_samples",
    "quantise",
    "simulate_arena",
]


@dataclass(frozen=True)
class ArenaRun:
    """A reference run: ``t`` (s, every integrator step, ``(n + 1,)``), ``x`` (the plant's
    state there, ``(n + 1, 2 n_q)``) and ``u`` (the applied torque ``u_a`` there, N*m,
    ``(n + 1, n_u)``; at a sample instant the value from that instant on, at ``t_final``
    the left limit ``u_a(t_final^-)``: the last torque held, no sample taken there)."""

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray


def number_of_samples(t_final: float, sample_time: float) -> int:
    """Rows of each noise table: ``floor(t_final / Ts + 0.5) + 2``."""
    return math.floor(t_final / sample_time + 0.5) + 2


def noise_tables(noise_seed: int, n_samples: int, n_q: int) -> tuple[np.ndarray, np.ndarray]:
    """The position and velocity noise tables ``(N, N2)``, standard normal, drawn in that
    order from one generator seeded with ``noise_seed``."""
    rng = np.random.default_rng(noise_seed)
    first = rng.standard_normal((n_samples, n_q))
    second = rng.standard_normal((n_samples, n_q))
    return first, second


def quantise(q, resolution: float):
    """An encoder of ``resolution`` rad: ``r floor(q / r + 0.5)``; ``r = 0`` passes ``q``."""
    q = np.asarray(q, dtype=float)
    if resolution == 0.0:
        return q
    return resolution * np.floor(q / resolution + 0.5)


def lowpass_alpha(cutoff: float, sample_time: float) -> float:
    """The first-order low-pass gain ``1 - exp(-2 pi f_c Ts)`` (``f_c = inf``: 1)."""
    if math.isinf(cutoff):
        return 1.0
    return 1.0 - math.exp(-2.0 * math.pi * cutoff * sample_time)


def difference_velocity(q_m, q_m_prev, v_prev, sample_time: float, alpha: float):
    """One sample of the differenced, low-passed velocity: ``v_prev + alpha (raw - v_prev)``
    with ``raw = (q_m - q_m_prev) / Ts``."""
    raw = (np.asarray(q_m, dtype=float) - q_m_prev) / sample_time
    return v_prev + alpha * (raw - v_prev)


def clip_rate(s, c_prev, du_max: float, sample_time: float):
    """The rate limit: ``s`` within ``du_max Ts`` of the previous output ``c_prev``."""
    step = du_max * sample_time
    return np.clip(s, c_prev - step, c_prev + step)


def lag_torque(c, a, offset: float, tau: float):
    """The lag's output ``offset`` s after a sample instant where it was ``a``, its
    input held at ``c``: ``c + (a - c) exp(-offset / tau)`` (``tau = 0``: ``c``)."""
    c = np.asarray(c, dtype=float)
    if tau == 0.0:
        return c
    return c + (a - c) * math.exp(-offset / tau)


def lag_next(c, a, sample_time: float, tau: float):
    """The lag's output at the next sample instant (its left limit there)."""
    return lag_torque(c, a, sample_time, tau)


class _Actuator:
    """Delay line, saturation, rate limit and lag of every input; ``a`` is ``u_a(t_k)``."""

    def __init__(self, n_u: int, sample_time: float, delay: int, u_max, du_max: float,
                 tau: float) -> None:
        self.sample_time, self.delay, self.du_max, self.tau = sample_time, delay, du_max, tau
        self.u_max = np.broadcast_to(np.asarray(u_max, dtype=float), (n_u,))
        self.commands: list[np.ndarray] = []
        self.zero = np.zeros(n_u)
        self.c = np.zeros(n_u)
        self.a = np.zeros(n_u)

    def sample(self, command) -> None:
        """Take the law's command at this sample instant; set ``c`` for the interval."""
        self.commands.append(np.asarray(command, dtype=float))
        k = len(self.commands) - 1
        entering = self.commands[k - self.delay] if k >= self.delay else self.zero
        s = np.clip(entering, -self.u_max, self.u_max)
        self.c = clip_rate(s, self.c, self.du_max, self.sample_time)

    def torque(self, offset: float) -> np.ndarray:
        """``u_a`` at ``offset`` s into the current sample interval."""
        return lag_torque(self.c, self.a, offset, self.tau)

    def advance(self) -> None:
        """Move the lag's state to the next sample instant."""
        self.a = lag_next(self.c, self.a, self.sample_time, self.tau)


def actuator_torques(commands, sample_time: float, m: int, *, delay: int = 0, u_max=math.inf,
                     du_max: float = math.inf, tau: float = 0.0) -> np.ndarray:
    """The applied torque at every step ``i h`` (``h = Ts / m``) of an open-loop command
    sequence ``commands`` ``(K, n_u)`` (one row per sample): ``(K m, n_u)``."""
    commands = np.asarray(commands, dtype=float)
    act = _Actuator(commands.shape[1], sample_time, delay, u_max, du_max, tau)
    h = sample_time / m
    out = np.empty((commands.shape[0] * m, commands.shape[1]))
    for k, command in enumerate(commands):
        act.sample(command)
        for j in range(m):
            out[k * m + j] = act.torque(j * h)
        act.advance()
    return out


def simulate_arena(dynamics: Callable, x0, ref: Callable, dist: Callable, t_final: float,
                   Ts: float, m: int, kp, kd, *, n: float | None = None, delay: int = 0,
                   encoder_resolution: float = 0.0, noise_std=0.0, velocity_noise_std=0.0,
                   noise_seed: int = 0, velocity: str = "measured",
                   velocity_cutoff: float = math.inf, u_max=math.inf, du_max: float = math.inf,
                   tau: float = 0.0) -> ArenaRun:
    """Simulate the sampled law in the arena (module docstring) from ``x0`` to ``t_final``.

    Parameters
    ----------
    dynamics:
        ``dynamics(x, u, d) -> xdot``, the plant (``x`` interleaved ``[q1, q1dot, ...]``).
    x0:
        Initial state, ``(2 n_q,)`` (rad, rad/s).
    ref, dist:
        ``ref(t) -> (q_d, qdot_d)`` (rad, rad/s) and ``dist(t) -> d`` (N*m), of time (s).
    t_final, Ts, m:
        Final time and sample time (s; ``t_final`` a multiple of ``Ts``) and integrator
        steps per sample.
    kp, kd, n:
        Gains per joint (N*m/rad, N*m*s/rad); ``n`` (1/s) ``None`` for the law on the
        measured velocity, else the filtered derivative of the position error.
    delay, encoder_resolution, noise_std, velocity_noise_std, noise_seed, velocity,
    velocity_cutoff, u_max, du_max, tau:
        The arena: samples, rad, rad (a number or one per joint), rad/s, seed,
        ``"measured"`` or ``"difference"``, Hz, N*m (a number or one per input), N*m/s, s.
        ``velocity_noise_std`` applies to ``"measured"`` only.
    """
    if velocity not in ("measured", "difference"):
        raise ValueError(f"velocity: 'measured' or 'difference', got {velocity!r}")
    x0 = np.asarray(x0, dtype=float)
    n_q = x0.size // 2
    n_k = round(t_final / Ts)
    if n_k < 1 or not math.isclose(n_k * Ts, t_final, rel_tol=1e-12):
        raise ValueError(f"t_final: must be a positive multiple of Ts = {Ts}, got {t_final}")
    h = Ts / m
    kp = np.broadcast_to(np.asarray(kp, dtype=float), (n_q,))
    kd = np.broadcast_to(np.asarray(kd, dtype=float), (n_q,))
    noise_std = np.broadcast_to(np.asarray(noise_std, dtype=float), (n_q,))
    velocity_noise_std = np.broadcast_to(np.asarray(velocity_noise_std, dtype=float), (n_q,))
    table_q, table_v = noise_tables(noise_seed, number_of_samples(t_final, Ts), n_q)
    alpha = lowpass_alpha(velocity_cutoff, Ts)
    act = _Actuator(n_q, Ts, delay, u_max, du_max, tau)

    n_steps = n_k * m
    t = np.arange(n_steps + 1) * h
    xs = np.empty((n_steps + 1, x0.size))
    us = np.empty((n_steps + 1, n_q))
    xs[0] = x0
    q_prev = v_prev = filt = None
    for k in range(n_k):
        x = xs[k * m]
        q_m = quantise(x[0::2] + noise_std * table_q[k], encoder_resolution)
        if velocity == "measured":
            v_m = x[1::2] + velocity_noise_std * table_v[k]
        elif k == 0:                           # raw_0 = 0 and v_-1 = 0
            v_m = np.zeros(n_q)
        else:
            v_m = difference_velocity(q_m, q_prev, v_prev, Ts, alpha)
        q_prev, v_prev = q_m, v_m
        q_d, qdot_d = (np.asarray(r, dtype=float) for r in ref(k * Ts))
        if n is None:
            command = kp * (q_d - q_m) + kd * (qdot_d - v_m)
        else:
            e = q_d - q_m
            filt = np.zeros(n_q) if filt is None else filt
            dterm = n * (e - filt)
            command = kp * e + kd * dterm
            filt = filt + Ts * dterm
        act.sample(command)
        for j in range(m):
            i = k * m + j
            ti = i * h
            u0, u_half, u1 = act.torque(j * h), act.torque((j + 0.5) * h), act.torque((j + 1) * h)
            x = xs[i]
            k1 = dynamics(x, u0, dist(ti))
            k2 = dynamics(x + 0.5 * h * k1, u_half, dist(ti + 0.5 * h))
            k3 = dynamics(x + 0.5 * h * k2, u_half, dist(ti + 0.5 * h))
            k4 = dynamics(x + h * k3, u1, dist(ti + h))
            xs[i + 1] = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
            us[i] = u0
        us[-1] = act.torque(Ts)                 # at t_final: held, not sampled anew
        act.advance()
    return ArenaRun(t=t, x=xs, u=us)
