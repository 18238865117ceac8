"""The physical arena's law: every controller sampled at the arena's sample time, on
quantised, noisy measurements (the velocity measured or differenced and filtered), its
torque delayed, saturated, rate-limited and lagged (:class:`armbench.arena.Arena`'s
physical terms; ``docs/scenarios.md``).  The template law below runs inside the compiled
loop, specialised per inner law by :mod:`armbench.engine.specialise`."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    pass

__all__ = ["PhysicalController", "physical_law", "physical_law_for", "physical_tables"]

_MADE: dict = {}

# Template for :func:`physical_law_for` (copied unchanged by armbench.engine.specialise):
# the sizes, the offsets into ``p`` (``P_*``, after the inner law's parameters) and into
# ``z`` (``Z_*``, after the inner law's state) and the switches are bound per inner law.
_INNER = None
NQ = NX = NU = NZI = NZB = DELAY = VEL = 0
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


def physical_tables(arena, t_final: float, n_q: int) -> tuple[np.ndarray, np.ndarray]:
    """The noise tables ``(n, n_q)`` of positions and velocities, one row per sample (unit
    variance; scaled by ``noise_std`` and ``velocity_noise_std`` in the law)."""
    n = int(math.floor(t_final / arena.sample_time + 0.5)) + 2
    rng = np.random.default_rng(arena.noise_seed)
    return rng.standard_normal((n, n_q)), rng.standard_normal((n, n_q))


def physical_law_for(law, arena, t_final: float, n_x: int, n_u: int):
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
              "VEL": int(arena.velocity == "difference"), "INNER_DISCRETE": bool(law.discrete),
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

    def __init__(self, inner, arena, t_final: float, n_x: int, n_u: int) -> None:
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
