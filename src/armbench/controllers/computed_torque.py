"""Computed torque: inverse dynamics on the nominal model plus PD (feedback linearisation).

On the position error ``e = q_d - q`` of each joint, with the reference's acceleration
``qddot_d``::

    v = qddot_d + Kd (qdot_d - qdot) + Kp (q_d - q)
    u = M^(q) v + h^(q, qdot)

``M^`` and ``h^`` are the nominal plant's (the scenario's ``[plant]``, the plant given to
:meth:`ComputedTorque.from_settings`), evaluated from its compiled ``xdot`` by
:mod:`armbench.controllers.model_law`; ``h^`` holds Coriolis, centrifugal, gravity and,
with ``friction_model = true`` (default), the nominal friction.  Where the model is
exact and there is no disturbance, each joint's error obeys ``e'' + Kd e' + Kp e = 0``;
a model mismatch or a disturbance ``d`` enters as ``M^-1 (d - dM qddot - dh)``, which
the PD alone rejects.  The law does not know ``d``.

Continuous by default (evaluated at every integrator stage); with ``sample_time > 0``
it is sampled with a zero-order hold.  Stateless.  Any fully actuated plant of the
protocol (the two-link arm, :class:`~armbench.plants.PlanarArm` of any size, a user's).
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
    parse_settings,
    per_joint,
    require_fully_actuated,
    without_friction,
)

__all__ = ["ComputedTorque", "ComputedTorqueSettings", "ct_law", "layout", "law_for"]

NQ = 0  # the plant's joints, bound per generated copy


def ct_law(t, x, xd, ad, d, z, p, ref, dist, u, zout, sig):
    """Computed torque: ``p = [kp (NQ), kd (NQ), nominal packed parameters]``
    (:func:`layout`); a template, compiled per plant by :func:`law_for`."""
    v = np.empty(NQ)
    for j in range(NQ):
        v[j] = (ad[j] + p[NQ + j] * (xd[2 * j + 1] - x[2 * j + 1])
                + p[j] * (xd[2 * j] - x[2 * j]))
    model_solve(x, p[2 * NQ:], v, u)


def law_for(kernel):
    """:func:`ct_law` compiled for a plant kernel."""
    return build_law("ct", (ct_law,), "ct_law", kernel)


def layout(n_joints: int, n_params: int) -> tuple[tuple[str, int], ...]:
    """The parameter layout of :func:`ct_law`."""
    return (("kp", n_joints), ("kd", n_joints), ("nominal", n_params))


@dataclass(frozen=True)
class ComputedTorqueSettings:
    """A scenario's ``[[controllers]]`` table for ``type = "computed_torque"``: the PD
    gains per joint (default ``omega_n = 20 rad/s``, ``zeta = 1``), ``sample_time`` and
    whether the nominal model includes the plant's friction."""

    kp: float | tuple[float, ...] = setting(400.0, per_joint=True, lo=0.0, lo_open=True,
                                            doc="1/s^2 (rad/s^2 per rad)")
    kd: float | tuple[float, ...] = setting(40.0, per_joint=True, lo=0.0, lo_open=True,
                                            doc="1/s (rad/s^2 per rad/s)")
    sample_time: float = setting(0.0, lo=0.0, doc="s; 0 = continuous")
    friction_model: bool = setting(True, doc="true: h^ includes the nominal friction")

    @classmethod
    def from_dict(cls, key: str, d: dict, ctx) -> ComputedTorqueSettings:
        return parse_settings(cls, key, d, ctx)


_D = ComputedTorqueSettings()


class ComputedTorque(CompiledController):
    """Computed torque on a nominal plant; see the module docstring.

    Parameters
    ----------
    plant:
        The nominal plant the law inverts (default: the paper's two-link arm).
    kp, kd:
        PD gains on the acceleration, one per joint or one for all (1/s^2, 1/s).
    sample_time:
        ``0`` (default) continuous, else the sample time in s.
    friction_model:
        Whether ``h^`` includes the nominal plant's friction (default true).
    """

    Settings = ComputedTorqueSettings
    signal_names = ()

    def __init__(self, plant=None, kp=_D.kp, kd=_D.kd, sample_time: float = _D.sample_time,
                 friction_model: bool = _D.friction_model, name: str = "computed_torque") -> None:
        if plant is None:
            from ..plants.two_link import TwoLinkArm

            plant = TwoLinkArm()
        require_fully_actuated(plant, "computed_torque")
        n = plant.n_q
        self.kp = per_joint("computed_torque.kp", kp, n)
        self.kd = per_joint("computed_torque.kd", kd, n)
        self.sample_time = check_sample_time("computed_torque", sample_time)
        if not isinstance(friction_model, bool):
            raise ValueError(f"computed_torque.friction_model: must be true or false, got {friction_model!r}")
        self.friction_model = friction_model
        model = plant
        if not friction_model:
            model = without_friction(plant, coulomb=True, viscous=True)
            if model is None:
                raise ValueError("computed_torque.friction_model: false needs a plant whose friction "
                                 "armbench can remove (two_link, planar_arm, or one with a "
                                 f"without_friction method); {type(plant).__name__} has none")
        self.plant = plant
        self.model = model
        self.name = name
        self.n_q = self.n_inputs = n
        self.n_states = 0
        self.discrete = False
        k = plant.kernel
        nominal = np.asarray(model.packed, dtype=float)
        self._law = CompiledLaw(law_for(k), np.concatenate([self.kp, self.kd, nominal]),
                                layout=layout(n, nominal.size), n_q=n)

    @classmethod
    def from_settings(cls, name: str, s: ComputedTorqueSettings, plant=None) -> ComputedTorque:
        return cls(plant, kp=s.kp, kd=s.kd, sample_time=s.sample_time,
                   friction_model=s.friction_model, name=name)

    def compiled(self) -> CompiledLaw:
        return self._law
