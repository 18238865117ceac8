"""Sliding-mode control with a boundary layer, on the nominal model (Slotine's law).

Sign convention: the error is measured minus desired, ``e = q - q_d`` (armbench's
tracking error), and per joint the sliding variable is::

    s = e' + lam e                                   (rad/s)
    u = M^(q) (qddot_d - lam e' - k sat(s / phi)) + h^(q, qdot),   sat = clip to [-1, 1]

``M^``, ``h^`` are the nominal plant's, friction included
(:mod:`armbench.controllers.model_law`); the law does not know the disturbance.  Where
the plant's acceleration differs from the commanded one by ``delta`` (model mismatch,
disturbance: ``delta = M^-1 (d - dM qddot - dh)``), ``s' = -k sat(s / phi) + delta``.
So with ``|delta_j| <= D_j < k_j``:

* outside the layer (``|s| > phi``), ``|s|`` falls at least at ``k - D`` (rad/s^2): the
  layer is reached within ``(|s(0)| - phi) / (k - D)`` s and never left;
* inside it, ``s' = -(k / phi) s + delta``: ``|s|`` settles below ``phi D / k`` (the
  exact model, ``D = 0``: ``s -> 0`` with time constant ``phi / k``);
* the error follows ``e' + lam e = s``: once ``|s| <= S``, ``|e|`` settles below
  ``S / lam`` and ``|e'|`` below ``2 S`` (the boundary-layer ultimate bound, with
  ``S = phi`` in the worst case).

A larger ``k`` rejects larger ``delta``; a thinner ``phi`` tightens the bound but the
law inside the layer is a high gain ``k / phi`` (1/s), which a sampled law or a coarse
integration step limits.  The sliding variables are recorded as signals ``s1, s2, ...``.
Continuous by default; with ``sample_time > 0`` sampled with a zero-order hold.
Stateless.  Any fully actuated plant of the protocol.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import setting
from .base import CompiledController, CompiledLaw
from .model_law import (
    build_law,
    check_sample_time,
    model_solve,
    per_joint,
    require_fully_actuated,
)

__all__ = ["SlidingMode", "SlidingModeSettings", "layout", "law_for", "smc_law"]

NQ = 0  # the plant's joints, bound per generated copy


def smc_law(t, x, xd, ad, d, z, p, ref, dist, u, zout, sig):
    """Sliding mode: ``p = [lam (NQ), k (NQ), phi (NQ), nominal packed parameters]``
    (:func:`layout`); ``sig`` gets ``s``.  A template, compiled per plant by :func:`law_for`."""
    v = np.empty(NQ)
    for j in range(NQ):
        lam = p[j]
        e = x[2 * j] - xd[2 * j]
        de = x[2 * j + 1] - xd[2 * j + 1]
        s = de + lam * e
        r = s / p[2 * NQ + j]
        if r > 1.0:
            r = 1.0
        elif r < -1.0:
            r = -1.0
        v[j] = ad[j] - lam * de - p[NQ + j] * r
        sig[j] = s
    model_solve(x, p[3 * NQ:], v, u)


def law_for(kernel):
    """:func:`smc_law` compiled for a plant kernel."""
    return build_law("smc", (smc_law,), "smc_law", kernel)


def layout(n_joints: int, n_params: int) -> tuple[tuple[str, int], ...]:
    """The parameter layout of :func:`smc_law`."""
    return (("lam", n_joints), ("k", n_joints), ("phi", n_joints), ("nominal", n_params))


@dataclass(frozen=True)
class SlidingModeSettings:
    """A scenario's ``[[controllers]]`` table for ``type = "sliding_mode"``: per joint the
    surface's slope ``lam``, the switching gain ``k`` (an acceleration) and the boundary
    layer ``phi``, and ``sample_time``."""

    lam: float | tuple[float, ...] = setting(20.0, per_joint=True, lo=0.0, lo_open=True,
                                             doc="1/s")
    k: float | tuple[float, ...] = setting(100.0, per_joint=True, lo=0.0, lo_open=True,
                                           doc="rad/s^2")
    phi: float | tuple[float, ...] = setting(1.0, per_joint=True, lo=0.0, lo_open=True,
                                             doc="rad/s")
    sample_time: float = setting(0.0, lo=0.0, doc="s; 0 = continuous")


_D = SlidingModeSettings()


class SlidingMode(CompiledController):
    """Sliding mode with a boundary layer on a nominal plant; see the module docstring.

    Parameters
    ----------
    plant:
        The nominal plant (default: the paper's two-link arm).
    lam, k, phi:
        Per joint or one for all: slope (1/s), switching gain (rad/s^2), boundary layer
        (rad/s).
    sample_time:
        ``0`` (default) continuous, else the sample time in s.
    """

    Settings = SlidingModeSettings

    def __init__(self, plant=None, lam=_D.lam, k=_D.k, phi=_D.phi,
                 sample_time: float = _D.sample_time, name: str = "sliding_mode") -> None:
        if plant is None:
            from ..plants.two_link import TwoLinkArm

            plant = TwoLinkArm()
        require_fully_actuated(plant, "sliding_mode")
        n = plant.n_q
        self.lam = per_joint("sliding_mode.lam", lam, n)
        self.k = per_joint("sliding_mode.k", k, n)
        self.phi = per_joint("sliding_mode.phi", phi, n)
        self.sample_time = check_sample_time("sliding_mode", sample_time)
        self.plant = plant
        self.name = name
        self.n_q = self.n_inputs = n
        self.n_states = 0
        self.discrete = False
        self.signal_names = tuple(f"s{j + 1}" for j in range(n))
        nominal = np.asarray(plant.packed, dtype=float)
        self._law = CompiledLaw(law_for(plant.kernel),
                                np.concatenate([self.lam, self.k, self.phi, nominal]),
                                n_signals=n, layout=layout(n, nominal.size), n_q=n)

    @classmethod
    def from_settings(cls, name: str, s: SlidingModeSettings, plant=None) -> SlidingMode:
        return cls(plant, lam=s.lam, k=s.k, phi=s.phi, sample_time=s.sample_time, name=name)

    def ultimate_bound(self, delta=0.0) -> np.ndarray:
        """Per joint, the bound ``|e|`` settles below where the acceleration mismatch
        stays within ``|delta| <= delta`` (rad/s^2): ``phi delta / (k lam)`` for
        ``delta < k`` (at most ``phi / lam``, the layer's own bound), ``inf`` (no
        guarantee) for ``delta >= k``."""
        dl = np.broadcast_to(np.asarray(delta, dtype=float), self.k.shape)
        return np.where(dl < self.k, self.phi * np.minimum(dl / self.k, 1.0) / self.lam, np.inf)

    def compiled(self) -> CompiledLaw:
        return self._law
