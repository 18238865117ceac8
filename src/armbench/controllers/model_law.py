"""The nominal model inside a compiled law: one source of truth for the model-based laws.

Computed torque, sliding mode and LQR's feedforward all need, at some state ``x``, the
torque that gives the joint accelerations ``v`` on the *nominal* plant (the model the
controller is designed on; the simulated arm may differ)::

    u = M(q) v + h(q, qdot)

Every plant of the protocol brings only its derivative ``xdot(x, u, d, p, w, out)``, but
``qddot`` is affine in the torque (``qddot = M^-1 (u + d - h)``), so ``n + 1`` calls of it
give the model exactly::

    a0 = qddot(x, u = 0)                     = -M^-1 h
    M^-1 e_j = qddot(x, u = e_j) - a0        (column j, exact: no finite difference)
    u = M (v - a0)                           (solved, not inverted: M^-1 u = v - a0)

The solve is a Gaussian elimination with partial pivoting (:func:`gauss_solve`).  The
disturbance is taken as zero: these laws know the nominal model only, not ``d``.

The law templates here are plain Python: :func:`build_law` copies them, with a law's own
template, into a module specialised to one plant kernel (:func:`armbench.engine.specialise.build_module`:
sizes ``NQ``, ``NX``, ``NU``, ``NW`` written as constants, ``_MODEL_XDOT`` bound to the
plant's ``xdot``), compiled once per plant kernel and cached on disk.  Such a law
allocates its small work arrays, so the loops call it rather than inline it.

:func:`without_friction` gives the nominal plant with its friction removed (for
computed torque's ``friction_model = false`` and LQR's design model), and
:func:`nominal_terms` evaluates ``M`` and ``h`` in Python the same way (for design).
"""

from __future__ import annotations

import dataclasses
import math
import threading
from dataclasses import fields

import numpy as np

__all__ = ["MODEL_TEMPLATES", "build_law", "gauss_solve", "model_solve", "nominal_terms",
           "parse_settings", "check_sample_time", "per_joint", "require_fully_actuated", "without_friction"]

NQ = NX = NU = NW = 0          # sizes, bound per generated copy
_MODEL_XDOT = None             # the plant's xdot, bound per generated copy


def gauss_solve(a, b, out):
    """Solve ``a y = b`` into ``out`` (``a`` and ``b`` are overwritten): Gaussian
    elimination with partial pivoting; a singular ``a`` gives inf/nan (the engine then
    reports the run diverged)."""
    n = b.shape[0]
    for c in range(n):
        piv = c
        big = abs(a[c, c])
        for r in range(c + 1, n):
            if abs(a[r, c]) > big:
                big = abs(a[r, c])
                piv = r
        if piv != c:
            for k in range(n):
                tmp = a[c, k]
                a[c, k] = a[piv, k]
                a[piv, k] = tmp
            tmp = b[c]
            b[c] = b[piv]
            b[piv] = tmp
        for r in range(c + 1, n):
            f = a[r, c] / a[c, c]
            for k in range(c, n):
                a[r, k] -= f * a[c, k]
            b[r] -= f * b[c]
    for r in range(n - 1, -1, -1):
        s = b[r]
        for k in range(r + 1, n):
            s -= a[r, k] * out[k]
        out[r] = s / a[r, r]


def model_solve(x, p, v, u):
    """``u = M(q) v + h(q, qdot)`` of the nominal model with packed parameters ``p`` at
    the state ``x`` (``NX`` values), for accelerations ``v`` (``NQ``): written into ``u``."""
    w = np.zeros(NW)
    f = np.empty(NX)
    uz = np.zeros(NU)
    dz = np.zeros(NU)
    a0 = np.empty(NQ)
    minv = np.empty((NQ, NU))
    rhs = np.empty(NQ)
    _MODEL_XDOT(x, uz, dz, p, w, f)
    for i in range(NQ):
        a0[i] = f[2 * i + 1]
    for j in range(NU):
        uz[j] = 1.0
        _MODEL_XDOT(x, uz, dz, p, w, f)
        uz[j] = 0.0
        for i in range(NQ):
            minv[i, j] = f[2 * i + 1] - a0[i]
    for i in range(NQ):
        rhs[i] = v[i] - a0[i]
    gauss_solve(minv, rhs, u)


#: The templates every model-based law's module holds (before the law's own).
MODEL_TEMPLATES = (gauss_solve, model_solve)

_DECO = '@njit(cache=True, error_model="numpy")\n'
_LOCK = threading.RLock()
_BUILT: dict[tuple, object] = {}


def build_law(name: str, templates: tuple, entry: str, kernel, constants: dict | None = None):
    """The compiled law ``entry`` (one of ``templates``, plain-Python functions that may
    call :func:`model_solve`) specialised to a plant kernel
    (:class:`~armbench.plants.base.PlantKernel`); built once per (law, kernel)."""
    from ..engine.specialise import build_module, called

    key = (name, entry, templates, kernel.xdot, kernel.n_q, kernel.n_u, kernel.n_work,
           tuple(sorted((constants or {}).items())))
    if key in _BUILT:
        return _BUILT[key]
    with _LOCK:
        if key not in _BUILT:
            consts = {"NQ": kernel.n_q, "NX": 2 * kernel.n_q, "NU": kernel.n_u,
                      "NW": max(int(kernel.n_work), 1), **(constants or {})}
            tag = getattr(getattr(kernel.xdot, "py_func", kernel.xdot), "__name__", "plant")
            _BUILT[key] = build_module(f"{name}_{tag.strip('_')[:24]}_{kernel.n_q}",
                                       MODEL_TEMPLATES + tuple(templates), entry, consts,
                                       {"_MODEL_XDOT": called(kernel.xdot)}, _DECO)
    return _BUILT[key]


def per_joint(name: str, v, n: int, *, lo_open: bool = True) -> np.ndarray:
    """``v`` (one number, or one per joint) as ``n`` finite numbers > 0 (``>= 0`` where
    not ``lo_open``), or ``ValueError`` naming ``name``."""
    a = np.asarray(v, dtype=float).reshape(-1)
    if a.size == 1:
        a = np.full(n, a[0])
    bad = np.any(a <= 0) if lo_open else np.any(a < 0)
    if a.shape != (n,) or not np.all(np.isfinite(a)) or bad:
        raise ValueError(f"{name}: must be one number {'>' if lo_open else '>='} 0 per joint ({n}) "
                         f"or one for all, got {np.asarray(v).tolist()}")
    return a


def check_sample_time(what: str, ts) -> float:
    """``ts`` as a sample time (s, ``>= 0``), or ``ValueError`` naming ``what``."""
    if isinstance(ts, bool) or not (isinstance(ts, (int, float)) and math.isfinite(ts) and ts >= 0):
        raise ValueError(f"{what}.sample_time: must be >= 0 s (0: continuous), got {ts!r}")
    return float(ts)


def require_fully_actuated(plant, what: str) -> None:
    """``ValueError`` unless the plant has one input per joint (inverse dynamics needs it)."""
    if plant.n_u != plant.n_q:
        raise ValueError(f"{what}: needs one input per joint (inverse dynamics); the plant has "
                         f"{plant.n_q} joints and {plant.n_u} inputs")


def without_friction(plant, *, coulomb: bool = True, viscous: bool = False):
    """The plant with its Coulomb (and, if ``viscous``, its viscous) friction set to zero,
    or ``None`` where armbench does not know how.

    Known: :class:`~armbench.plants.two_link.TwoLinkArm` (``fc1, fc2``; ``fv1, fv2``),
    :class:`~armbench.plants.PlanarArm` (``coulomb``; ``viscous``), and any plant with a
    method ``without_friction(coulomb=..., viscous=...)`` returning such a copy.
    """
    hook = getattr(plant, "without_friction", None)
    if callable(hook):
        return hook(coulomb=coulomb, viscous=viscous)
    from ..plants.planar_arm import PlanarArm
    from ..plants.two_link import TwoLinkArm

    if type(plant) is TwoLinkArm:
        kw = {}
        if coulomb:
            kw.update(fc1=0.0, fc2=0.0)
        if viscous:
            kw.update(fv1=0.0, fv2=0.0)
        return TwoLinkArm(dataclasses.replace(plant.params, **kw), plant.friction_eps)
    if type(plant) is PlanarArm:
        d = plant.to_dict()
        if coulomb:
            d["coulomb"] = [0.0] * plant.n
        if viscous:
            d["viscous"] = [0.0] * plant.n
        return PlanarArm(**d)
    return None


def nominal_terms(plant, x) -> tuple[np.ndarray, np.ndarray]:
    """``(M, h)`` of a plant at the states ``x (..., 2n)`` from its ``dynamics`` (as
    :func:`model_solve` does): ``M (..., n, n)``, ``h (..., n)`` with
    ``M qddot + h = u + d``."""
    x = np.asarray(x, dtype=float)
    nq, nu = plant.n_q, plant.n_u
    a0 = np.asarray(plant.dynamics(x))[..., 1::2]
    cols = []
    for j in range(nu):
        e = np.zeros(x.shape[:-1] + (nu,))
        e[..., j] = 1.0
        cols.append(np.asarray(plant.dynamics(x, e))[..., 1::2] - a0)
    minv = np.stack(cols, -1).reshape(x.shape[:-1] + (nq, nu))
    m = np.linalg.inv(minv)
    h = -np.einsum("...ij,...j->...i", m, a0)
    return m, h


def parse_settings(cls, key: str, d: dict, ctx, special: dict | None = None):
    """A settings object of ``cls`` from a scenario table, as :func:`armbench.config.parse`
    reads one (each field by its :func:`~armbench.config.setting` metadata), and also:
    a field whose default is a ``bool`` reads ``true``/``false``; a field in ``special``
    is read by ``special[name](key, value, ctx)`` (its default, too)."""
    from ..config import ScenarioError, _default, _value, no_unknown

    special = special or {}
    fs = [f for f in fields(cls) if f.init]
    no_unknown(key, d, [f.name for f in fs])
    kw = {}
    for f in fs:
        k = f"{key}.{f.name}"
        if f.name in special:
            kw[f.name] = special[f.name](k, d.get(f.name, f.default), ctx)
        elif f.name not in d:
            kw[f.name] = _default(f, ctx)
        elif isinstance(f.default, bool):
            if not isinstance(d[f.name], bool):
                raise ScenarioError(f"{k}: must be true or false, got {d[f.name]!r}")
            kw[f.name] = d[f.name]
        else:
            kw[f.name] = _value(k, f, d[f.name], ctx)
    try:
        obj = cls(**kw)
    except (TypeError, ValueError) as exc:
        msg = str(exc)
        raise ScenarioError(msg if msg.startswith(key) else f"{key}: {msg}") from None
    if hasattr(obj, "check"):
        obj.check(key, ctx)
    return obj
