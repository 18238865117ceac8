"""The n-link planar arm: :class:`PlanarArm`, a plant of the engine's protocol.

``M(q) qddot + C(q, qdot) qdot + g(q) + fv qdot + fc sgn(qdot) = u + d`` with ``n``
revolute joints about the plane's normal and relative joint angles (see
:mod:`armbench.plants.planar_arm.kernel`, which holds the model and its packed
layout; every method here calls its compiled kernels).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from ..base import PlantKernel, joint_names
from . import kernel as K

__all__ = ["PlanarArm"]

# field -> (lower bound, strict, unit) of each per-link value
_LIMITS = {
    "masses": (0.0, True, "kg"),
    "lengths": (0.0, True, "m"),
    "inertias": (0.0, True, "kg*m^2 (about the centre of mass)"),
    "viscous": (0.0, False, "N*m*s/rad"),
    "coulomb": (0.0, False, "N*m"),
}


def _show(value: Any) -> str:
    text = " ".join(repr(value).split())
    return text if len(text) <= 60 else text[:57] + "..."


def _num(v: float) -> str:
    return f"{v:.12g}"


def _array(name: str, value: Any, shape: tuple[int, ...], what: str) -> np.ndarray:
    """``value`` as a float array of ``shape`` (``-1``: any length >= 1), or ValueError."""
    try:
        a = np.asarray(value)
    except (TypeError, ValueError):
        a = np.asarray(None)
    if a.dtype.kind not in "iuf":
        raise ValueError(f"plant.{name}: must be {what} (numbers), got {_show(value)}")
    if a.ndim != len(shape) or any(s != -1 and s != t for s, t in zip(shape, a.shape, strict=True)):
        raise ValueError(f"plant.{name}: must be {what}, got shape {a.shape}")
    a = np.array(a, dtype=np.float64)
    a.setflags(write=False)
    return a


def _scalar(name: str, value: Any, unit: str) -> float:
    ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)
    if not (ok and math.isfinite(value) and value >= 0):
        raise ValueError(f"plant.{name}: must be a finite number >= 0 {unit}, got {_show(value)}")
    return float(value)


_KERNELS: dict[int, PlantKernel] = {}


def _kernel(n: int) -> PlantKernel:
    """One kernel handle per number of links (arms of one size share their loops)."""
    if n not in _KERNELS:
        _KERNELS[n] = PlantKernel(xdot=K.planar_xdot, n_q=n, n_u=n, n_params=K.n_params(n),
                                  n_work=K.n_work(n))
    return _KERNELS[n]


_PER_LINK = ("masses", "lengths", "inertias", "viscous", "coulomb")


@dataclass(frozen=True)
class PlanarArmSettings:
    """A scenario's ``[plant]`` for ``type = "planar_arm"``: the constructor's arguments
    of :class:`PlanarArm` (``masses``, ``lengths``, ``coms``, ``inertias`` required;
    friction zero and the plane horizontal by default)."""

    masses: tuple[float, ...]
    lengths: tuple[float, ...]
    coms: tuple[tuple[float, float], ...]
    inertias: tuple[float, ...]
    viscous: tuple[float, ...] | None = None
    coulomb: tuple[float, ...] | None = None
    gravity: float = 0.0
    friction_eps: float = 0.0

    @classmethod
    def from_dict(cls, key: str, d: dict, ctx) -> PlanarArmSettings:
        from ...config import ScenarioError, no_unknown, number

        no_unknown(key, d, [f.name for f in fields(cls)])
        for k in ("masses", "lengths", "coms", "inertias"):
            if k not in d:
                raise ScenarioError(f"{key}.{k}: required for type 'planar_arm' (one per link)")

        def nums(k, v):
            if not isinstance(v, list) or not v:
                raise ScenarioError(f"{key}.{k}: must be a list of numbers, one per link")
            return tuple(number(f"{key}.{k}[{i}]", a) for i, a in enumerate(v))

        kw: dict[str, Any] = {k: nums(k, d[k]) for k in _PER_LINK if k in d}
        coms = d["coms"]
        if not isinstance(coms, list) or not all(isinstance(c, list) and len(c) == 2 for c in coms):
            raise ScenarioError(f"{key}.coms: must be a list of [along, across] pairs (m), one per link")
        kw["coms"] = tuple((number(f"{key}.coms[{i}][0]", a), number(f"{key}.coms[{i}][1]", b))
                           for i, (a, b) in enumerate(coms))
        for k in ("gravity", "friction_eps"):
            if k in d:
                kw[k] = number(f"{key}.{k}", d[k], lo=0.0)
        out = cls(**kw)
        try:
            out.build()
        except ValueError as exc:
            raise ScenarioError(str(exc)) from None
        return out

    def to_dict(self) -> dict:
        n = len(self.masses)
        zeros = [0.0] * n
        return {"masses": list(self.masses), "lengths": list(self.lengths),
                "coms": [list(c) for c in self.coms], "inertias": list(self.inertias),
                "viscous": list(self.viscous) if self.viscous is not None else zeros,
                "coulomb": list(self.coulomb) if self.coulomb is not None else zeros,
                "gravity": self.gravity, "friction_eps": self.friction_eps}

    def build(self) -> PlanarArm:
        return PlanarArm(**self.to_dict())

    #: Quantities an ``[uncertainty]`` table may perturb (one factor per link each).
    UNCERTAIN = _PER_LINK
    GROUPS = {}  # noqa: RUF012
    NONNEGATIVE = ("viscous", "coulomb")

    def uncertain_size(self, name: str) -> int:
        return len(self.masses)

    def perturbed(self, factors: dict) -> PlanarArmSettings:
        """Each per-link quantity times its factors; ``ValueError`` where that is no arm."""
        d = self.to_dict()
        kw = {k: tuple(float(v) * float(f) for v, f in
                       zip(d[k], np.broadcast_to(factors.get(k, 1.0), (len(d[k]),)), strict=True))
              for k in _PER_LINK}
        out = PlanarArmSettings(**{**d, **kw, "coms": tuple(tuple(c) for c in d["coms"])})
        out.build()
        return out


class PlanarArm:
    """An arm of ``n`` links in a plane; every method broadcasts over leading batch axes.

    Parameters
    ----------
    masses:
        Link masses, ``n`` values > 0 (kg).
    lengths:
        Link lengths, joint to joint, ``n`` values > 0 (m).
    coms:
        Centres of mass, ``(n, 2)``: ``[along, across]`` in the link's frame, along the
        link from its joint and across it (m).
    inertias:
        Rotational inertias about the centres of mass, normal to the plane, ``n``
        values > 0 (kg*m^2).
    viscous, coulomb:
        Joint friction, ``n`` values >= 0 each (N*m*s/rad, N*m); default zero.
    gravity:
        Acceleration of gravity along the plane's ``-y`` (m/s^2); ``0`` (default): the
        arm moves in a horizontal plane.
    friction_eps:
        ``0`` (default): ``sign()`` Coulomb friction; ``eps > 0``: ``tanh(v / eps)``
        (rad/s).
    """

    def __init__(self, masses, lengths, coms, inertias, viscous=None, coulomb=None,
                 gravity: float = 0.0, friction_eps: float = 0.0) -> None:
        m = _array("masses", masses, (-1,), "a sequence of one value per link")
        n = m.shape[0]
        if n < 1:
            raise ValueError("plant.masses: must have at least one value (one per link), got none")
        per_link = f"a sequence of {n} values (one per link, as masses)"
        vals = {"masses": m,
                "lengths": _array("lengths", lengths, (n,), per_link),
                "inertias": _array("inertias", inertias, (n,), per_link),
                "viscous": _array("viscous", np.zeros(n) if viscous is None else viscous, (n,), per_link),
                "coulomb": _array("coulomb", np.zeros(n) if coulomb is None else coulomb, (n,), per_link)}
        c = _array("coms", coms, (n, 2), f"{n} [along, across] pairs (one per link, as masses)")
        for i, row in enumerate(c):
            if not np.all(np.isfinite(row)):
                raise ValueError(f"plant.coms[{i}]: must be a finite [along, across] pair (m), "
                                 f"got {_show(row.tolist())}")
        for name, (low, strict, unit) in _LIMITS.items():
            for i, v in enumerate(vals[name]):
                if not (math.isfinite(v) and (v > low if strict else v >= low)):
                    op = ">" if strict else ">="
                    raise ValueError(f"plant.{name}[{i}]: must be {op} {_num(low)} {unit}, got {_num(v)}")
        self.n = n
        self.masses = m
        self.lengths = vals["lengths"]
        self.coms = c
        self.inertias = vals["inertias"]
        self.viscous = vals["viscous"]
        self.coulomb = vals["coulomb"]
        self.gravity = _scalar("gravity", gravity, "m/s^2 (0: horizontal plane)")
        self.friction_eps = _scalar("friction_eps", friction_eps, "rad/s (0: sign() friction)")
        self.n_q = self.n_u = self.n_inputs = n
        self.n_states = 2 * n
        self.state_names = joint_names(n)
        self.input_names = tuple(f"u{j}" for j in range(1, n + 1))
        links = np.column_stack([m, self.lengths, c, self.inertias, self.viscous, self.coulomb])
        packed = np.concatenate([[n, self.gravity, self.friction_eps], links.ravel()])
        packed.setflags(write=False)
        self._packed = packed
        self._kernel = _kernel(n)

    type_name = "planar_arm"
    Settings = PlanarArmSettings

    @classmethod
    def from_settings(cls, s: PlanarArmSettings) -> PlanarArm:
        return s.build()

    # -- the protocol ------------------------------------------------------------------

    @property
    def packed(self) -> np.ndarray:
        """Packed parameter vector for the compiled kernels (layout: :mod:`.kernel`)."""
        return self._packed.copy()

    @property
    def kernel(self) -> PlantKernel:
        """The compiled form: :func:`~.kernel.planar_xdot` and its sizes."""
        return self._kernel

    def to_dict(self) -> dict[str, Any]:
        """The constructor's arguments as plain lists and floats (``PlanarArm(**d)``)."""
        return {"masses": self.masses.tolist(), "lengths": self.lengths.tolist(),
                "coms": self.coms.tolist(), "inertias": self.inertias.tolist(),
                "viscous": self.viscous.tolist(), "coulomb": self.coulomb.tolist(),
                "gravity": self.gravity, "friction_eps": self.friction_eps}

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.to_dict().items())
        return f"PlanarArm({args})"

    # -- batched numerics --------------------------------------------------------------

    def _rows(self, a, last: int, name: str) -> np.ndarray:
        a = np.asarray(a, dtype=float)
        if a.ndim == 0 or a.shape[-1] != last:
            raise ValueError(f"{name}: last axis must have length {last}, got shape {a.shape}")
        return a

    @staticmethod
    def _flat(a: np.ndarray, shape: tuple[int, ...], last: int) -> np.ndarray:
        # C-contiguous and writable, so that the kernels compile one variant only
        flat = np.broadcast_to(a, shape + (last,)).reshape(-1, last)
        return np.require(flat, np.float64, ("C", "W"))

    def _params(self, rows: int) -> np.ndarray:
        return np.repeat(self._packed[None, :], rows, axis=0)

    def mass_matrix(self, q) -> np.ndarray:
        """Inertia matrix ``M(q)``: ``(..., n)`` to ``(..., n, n)`` (kg*m^2)."""
        n = self.n
        q = self._rows(q, n, "q")
        qb = self._flat(q, q.shape[:-1], n)
        out = np.empty((qb.shape[0], n, n))
        K.mass_matrix_batch(qb, self._params(qb.shape[0]), out)
        return out.reshape(q.shape + (n,))

    def bias(self, x) -> np.ndarray:
        """``C(q, qdot) qdot + g(q)``: ``(..., 2n)`` to ``(..., n)`` (N*m)."""
        n = self.n
        x = self._rows(x, 2 * n, "x")
        xb = self._flat(x, x.shape[:-1], 2 * n)
        out = np.empty((xb.shape[0], n))
        K.bias_batch(xb, self._params(xb.shape[0]), out)
        return out.reshape(x.shape[:-1] + (n,))

    def friction(self, qdot) -> np.ndarray:
        """Joint friction ``fv qdot + fc sgn(qdot)``: ``(..., n)`` to ``(..., n)`` (N*m)."""
        n = self.n
        qdot = self._rows(qdot, n, "qdot")
        vb = self._flat(qdot, qdot.shape[:-1], n)
        out = np.empty_like(vb)
        K.friction_batch(vb, self._params(vb.shape[0]), out)
        return out.reshape(qdot.shape)

    def _energies(self, x) -> np.ndarray:
        n = self.n
        x = self._rows(x, 2 * n, "x")
        xb = self._flat(x, x.shape[:-1], 2 * n)
        out = np.empty((xb.shape[0], 2))
        K.energy_batch(xb, self._params(xb.shape[0]), out)
        return out.reshape(x.shape[:-1] + (2,))

    def kinetic_energy(self, x) -> np.ndarray:
        """``0.5 qdot' M(q) qdot`` (J), shape ``(...)``."""
        return self._energies(x)[..., 0]

    def potential_energy(self, x) -> np.ndarray:
        """Gravitational energy, zero at the base's height and when ``gravity = 0`` (J)."""
        return self._energies(x)[..., 1]

    def dynamics(self, x, u=None, d=None) -> np.ndarray:
        """State derivative ``xdot``, ``(..., 2n)``; ``u`` and ``d`` (``(..., n)``, N*m)
        default to zero and broadcast against ``x``."""
        n = self.n
        x = self._rows(x, 2 * n, "x")
        shape = x.shape[:-1]
        u = np.zeros(shape + (n,)) if u is None else self._rows(u, n, "u")
        d = np.zeros(shape + (n,)) if d is None else self._rows(d, n, "d")
        shape = np.broadcast_shapes(shape, u.shape[:-1], d.shape[:-1])
        xb = self._flat(x, shape, 2 * n)
        ub = self._flat(u, shape, n)
        db = self._flat(d, shape, n)
        out = np.empty_like(xb)
        K.dynamics_batch(xb, ub, db, self._params(xb.shape[0]), out)
        return out.reshape(shape + (2 * n,))
