"""What ``armbench tune`` searches for each controller type: its design parameters and ranges.

A space is a list of :class:`Param` (a name, a range, log or linear), a function that
writes a point of the space into the controller's scenario table, and the controller's
own design as a point of the space (``design``; the study's first trial, so that a tuned
best is never worse than it), with any further designs to try first (``extra``).  Ranges
are wide (decades around the physically sensible values) so that no family is tuned in a
box that flatters another: gains acting on the same error have the same range (a PID's
``kp`` and the fuzzy output-gain universes both reach 1e5 N*m/rad; computed torque and
sliding mode reach a bandwidth of 1e4 rad/s).  The tuner tunes the terms a design uses:
a PID whose integral (or derivative) gains are zero on every joint keeps them zero (a P
or PD design stays one), so a fixed-gain P controller is a PID with ``ki = kd = 0``.

The fuzzy family tunes its membership functions: the universes of the inputs (symmetric,
half-widths) and of the two output gains (centre and spread), over which the paper's
evenly spaced triangles are laid out.

A controller type declares its own space with a classmethod
``search_space(table, n_q) -> Space``; :func:`space_for` asks the class first and falls
back to the built-in types' spaces below.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from ..config import ScenarioError

__all__ = ["Param", "Space", "arena_bandwidth", "bandwidth_design", "space_for"]

#: A value within this fraction of its range (log scale for log parameters) is at a bound.
AT_BOUND = 0.05


@dataclass(frozen=True)
class Param:
    """One tuned number: ``lo <= value <= hi``, sampled on a log scale where ``log``."""

    name: str
    lo: float
    hi: float
    log: bool = True

    def clip(self, v: float) -> float:
        """``v`` within the bounds (a log parameter's non-positive value at ``lo``)."""
        if not math.isfinite(v) or (self.log and v <= 0.0):
            return self.lo if not v > self.hi else self.hi
        return min(max(float(v), self.lo), self.hi)

    def position(self, v: float) -> float:
        """Where ``v`` lies in the range, 0 at ``lo`` and 1 at ``hi`` (on a log scale where
        ``log``)."""
        if self.log:
            return math.log(v / self.lo) / math.log(self.hi / self.lo)
        return (v - self.lo) / (self.hi - self.lo)


@dataclass(frozen=True)
class Space:
    """The parameters of a type and how a point is written into its scenario table;
    ``design``: the controller's own design as a point (``None``: none can be expressed),
    ``extra``: further points, tried after it."""

    params: tuple[Param, ...]
    write: Callable[[dict, dict], dict]
    note: str = ""
    design: dict | None = None
    extra: tuple[dict, ...] = ()

    def clip(self, point: dict) -> tuple[dict, list[str]]:
        """``point`` within the bounds, and a note for each value that was moved."""
        out, moved = {}, []
        for p in self.params:
            v = float(point[p.name])
            out[p.name] = c = p.clip(v)
            if c != v:
                moved.append(f"{p.name} {v:.4g} clipped to {c:.4g}")
        return out, moved

    def start_points(self) -> tuple[list[tuple[str, dict]], list[str]]:
        """The points a study tries first, labelled ``default`` and ``extra<k>``, each
        clipped into the bounds, and notes on what was clipped or left out."""
        names = {p.name for p in self.params}
        points, notes = [], []
        todo = [("default", self.design)] + [(f"extra{k}", e) for k, e in enumerate(self.extra)]
        for label, pt in todo:
            if pt is None:
                notes.append(f"{label}: the design is not a point of the search space")
                continue
            missing = sorted(names - set(pt))
            if missing:
                notes.append(f"{label}: not tried (no value for {', '.join(missing)})")
                continue
            clipped, moved = self.clip(pt)
            if moved:
                notes.append(f"{label} design: " + "; ".join(moved) + " (the search's bounds)")
            points.append((label, clipped))
        return points, notes

    def at_bound(self, point: dict, frac: float = AT_BOUND) -> list[str]:
        """The parameters of ``point`` within ``frac`` of a bound of their range."""
        out = []
        for p in self.params:
            v = point.get(p.name)
            if v is not None and not frac < p.position(p.clip(v)) < 1.0 - frac:
                out.append(p.name)
        return out


def _per(v, n: int) -> list[float]:
    """A per-joint setting (one number for all, or a list) as ``n`` numbers."""
    vals = list(v) if isinstance(v, (list, tuple)) else [v]
    return [float(a) for a in (vals * n if len(vals) == 1 else vals)]


def _pid(table: dict, nq: int) -> Space:
    joints = [table.get(f"joint{j + 1}", {}) for j in range(nq)]
    uses_i = any(g.get("ki", 0.0) != 0.0 for g in joints)
    uses_d = any(g.get("kd", 0.0) != 0.0 for g in joints)
    ranges = {"kp": (1.0e-2, 1.0e5), "ki": (1.0e-2, 1.0e5), "kd": (1.0e-2, 1.0e3)}
    terms = ["kp"] + ["ki"] * uses_i + ["kd"] * uses_d
    ps = tuple(Param(f"joint{j + 1}.{k}", *ranges[k]) for j in range(nq) for k in terms)
    design = {f"joint{j + 1}.{k}": float(g.get(k, math.nan)) for j, g in enumerate(joints)
              for k in terms}

    def write(t: dict, v: dict) -> dict:
        t = {**t}
        for j in range(1, nq + 1):
            g = {**t.get(f"joint{j}", {})}
            for k in ("kp", "ki", "kd"):
                if f"joint{j}.{k}" in v:
                    g[k] = v[f"joint{j}.{k}"]
            t[f"joint{j}"] = g
        return t
    kind = "PID" if uses_i and uses_d else ("P" if not (uses_i or uses_d) else
                                           "PI" if uses_i else "PD")
    return Space(ps, write, f"{kind}: the terms the design uses", design)


def _fuzzy(table: dict, nq: int) -> Space:
    ps = (Param("q_half", 0.2, 3.0), Param("qdot_half", 5.0, 500.0),
          Param("k1_centre", 1.0, 1.0e5), Param("k1_spread", 0.0, 1.8, log=False),
          Param("k3_centre", 1.0, 1.0e5), Param("k3_spread", 0.0, 1.8, log=False))
    design = None
    if not table.get("fis") and all(table.get(f"{k}_range") for k in ("q", "qdot", "k1", "k3")):
        design = {f"{k}_half": (table[f"{k}_range"][1] - table[f"{k}_range"][0]) / 2.0
                  for k in ("q", "qdot")}
        for k in ("k1", "k3"):
            lo, hi = table[f"{k}_range"]
            design.update({f"{k}_centre": (lo + hi) / 2.0, f"{k}_spread": 2.0 * (hi - lo) / (lo + hi)})

    def write(t: dict, v: dict) -> dict:
        t = {k: a for k, a in t.items() if k != "fis"}
        t["q_range"] = [-v["q_half"], v["q_half"]]
        t["qdot_range"] = [-v["qdot_half"], v["qdot_half"]]
        for k in ("k1", "k3"):
            c, s = v[f"{k}_centre"], v[f"{k}_spread"]
            t[f"{k}_range"] = [c * (1.0 - s / 2.0), c * (1.0 + s / 2.0) + 1e-9 * c]
        return t
    return Space(ps, write, "universes of the inputs and of the output gains", design)


def _computed_torque(table: dict, nq: int) -> Space:
    """Bandwidth and damping per joint (the error dynamics e'' + kd e' + kp e = 0):
    ``kp = wn^2``, ``kd = 2 zeta wn``."""
    ps = tuple(Param(f"{n}[{j}]", lo, hi) for n, lo, hi in (("wn", 1.0, 1.0e4),
                                                             ("zeta", 0.2, 5.0))
               for j in range(nq))
    wn = [math.sqrt(v) for v in _per(table.get("kp", math.nan), nq)]
    design = {**{f"wn[{j}]": w for j, w in enumerate(wn)},
              **{f"zeta[{j}]": d / (2.0 * w) for j, (d, w) in
                 enumerate(zip(_per(table.get("kd", math.nan), nq), wn, strict=True))}}

    def write(t: dict, v: dict) -> dict:
        wn = [v[f"wn[{j}]"] for j in range(nq)]
        return {**t, "kp": [w * w for w in wn],
                "kd": [2.0 * v[f"zeta[{j}]"] * w for j, w in enumerate(wn)]}
    return Space(ps, write, "bandwidth wn and damping zeta per joint (kp = wn², kd = 2 zeta wn)",
                 design)


#: The hand design of sliding mode tried after the controller's own: a steep surface, a
#: switching gain above the mismatch and disturbance accelerations, a wide boundary layer.
SLIDING_HAND = {"lam": 1000.0, "k": 1.0e5, "phi": 10.0}


def _sliding_mode(table: dict, nq: int) -> Space:
    """The surface slope ``lam`` (1/s), the switching gain ``k`` (rad/s^2, which must
    dominate the model mismatch and the disturbance) and the boundary layer ``phi``
    (rad/s) per joint."""
    ranges = (("lam", 1.0, 1.0e4), ("k", 1.0, 1.0e7), ("phi", 1.0e-3, 1.0e4))
    ps = tuple(Param(f"{n}[{j}]", lo, hi) for n, lo, hi in ranges for j in range(nq))
    design = {f"{n}[{j}]": v for n, *_ in ranges
              for j, v in enumerate(_per(table.get(n, math.nan), nq))}
    hand = {f"{n}[{j}]": SLIDING_HAND[n] for n, *_ in ranges for j in range(nq)}

    def write(t: dict, v: dict) -> dict:
        return {**t, **{n: [v[f"{n}[{j}]"] for j in range(nq)] for n, *_ in ranges}}
    return Space(ps, write, "slope lam, switching gain k and boundary layer phi per joint "
                            "(the hand design lam 1000, k 1e5, phi 10 tried second)",
                 design, (hand,))


def _weights(table: dict, nq: int) -> dict:
    """An MPC's or LQR's position and velocity weights against ``r`` (joint 1's)."""
    q, r = _per(table.get("q", math.nan), 2 * nq), _per(table.get("r", math.nan), nq)
    return {"q_pos": q[0] / r[0], "q_vel": q[1] / r[0]}


def _mpc(extra: tuple[Param, ...] = ()) -> Callable[[dict, int], Space]:
    def make(table: dict, nq: int) -> Space:
        ps = (Param("q_pos", 1.0, 1.0e9), Param("q_vel", 1.0e-3, 1.0e5)) + extra
        design = {**_weights(table, nq),
                  **{p.name: _per(table.get(p.name, math.nan), nq)[0] for p in extra}}

        def write(t: dict, v: dict) -> dict:
            t = {**t, "q": [v["q_pos"], v["q_vel"]] * nq, "r": [1.0] * nq}
            for p in extra:
                t[p.name] = [v[p.name]] * nq
            return t
        return Space(ps, write, "position and velocity weights against r = 1"
                     + (", " + ", ".join(p.name for p in extra) if extra else ""), design)
    return make


def _lqr(table: dict, nq: int) -> Space:
    ps = (Param("q_pos", 1.0, 1.0e9), Param("q_vel", 1.0e-3, 1.0e5))

    def write(t: dict, v: dict) -> dict:
        return {**t, "q": [v["q_pos"], v["q_vel"]] * nq, "r": [1.0] * nq}
    return Space(ps, write, "position and velocity weights against r = 1",
                 _weights(table, nq))


#: The built-in types' spaces, by class (``module:Class``).
_SPACES: dict[str, Callable[[dict, int], Space]] = {
    "armbench.controllers.pid:PID": _pid,
    "armbench.controllers.fuzzy.controller:FuzzyGainScheduler": _fuzzy,
    "armbench.controllers.mpc:MPC": _mpc(),
    "armbench.controllers.mpc:LTVMPC": _mpc(),
    "armbench.controllers.offset_free:OffsetFreeMPC": _mpc((Param("observer_gain", 0.01, 1.0),)),
    "armbench.controllers.computed_torque:ComputedTorque": _computed_torque,
    "armbench.controllers.sliding_mode:SlidingMode": _sliding_mode,
    "armbench.controllers.lqr:LQR": _lqr,
}


def _defaults(cls) -> dict:
    """The type's default settings as a table (empty where its settings have no defaults)."""
    from ..config import dump

    try:
        return dump(cls.Settings())
    except (TypeError, ValueError):
        return {}


def space_for(type_name: str, table: dict, n_q: int) -> Space:
    """The search space of a controller of type ``type_name`` (a registered name or
    ``"module:Class"`` / ``"file.py:Class"``) whose scenario table is ``table`` (missing
    keys read as the type's defaults): the class's own ``search_space(table, n_q)`` where
    it declares one, else the built-in type's."""
    from ..registry import controller_type

    cls = controller_type("type", type_name)
    table = {**_defaults(cls), **table}
    own = getattr(cls, "search_space", None)
    make = own if own is not None else _SPACES.get(f"{cls.__module__}:{cls.__qualname__}")
    if make is None:
        raise ScenarioError(f"controller type {type_name!r}: has no search space (give its class a "
                            "classmethod search_space(table, n_q) returning a "
                            "armbench.studies.spaces.Space)")
    space = make(table, n_q)
    if not isinstance(space, Space):
        raise ScenarioError(f"controller type {type_name!r}: search_space must return a Space, "
                            f"got {type(space).__name__}")
    return space


# --- the arena's bandwidth design ----------------------------------------------------------
#
# In a physical arena the loop's lag (half a sample of hold, the delay, the actuator's lag,
# the velocity filter) bounds the bandwidth any design can use, and a search that starts
# from a design built for a continuous loop may never find a stable one (its gains are
# decades too high).  So each built-in family also tries, after its own design, the
# design at the bandwidth the arena allows (:func:`arena_bandwidth`), from the plant's
# inertia at the initial state.

#: The phase the loop's lag may cost at crossover (rad); a critically damped PD loop
#: crosses over near 2.2 wn, so ``wn = PHASE_AT_CROSSOVER / (2.2 T)``.
PHASE_AT_CROSSOVER = 0.3


def arena_bandwidth(arena) -> float | None:
    """The natural frequency (rad/s) a critically damped loop can have in ``arena``:
    ``PHASE_AT_CROSSOVER / (2.2 T)`` with ``T`` the loop's lag (``Ts (delay + 1/2)``, the
    actuator's time constant, and the velocity filter's ``1 / (2 pi fc)`` where the velocity
    is differenced); ``None`` in an arena without physical terms."""
    if not getattr(arena, "physical", False):
        return None
    lag = (arena.sample_time or 0.0) * (arena.delay + 0.5) + (arena.actuator_tau or 0.0)
    if arena.velocity == "difference" and arena.velocity_cutoff:
        lag += 1.0 / (2.0 * math.pi * arena.velocity_cutoff)
    return PHASE_AT_CROSSOVER / (2.2 * lag) if lag > 0 else None


def _inertia(arm, x0) -> list[float] | None:
    """The diagonal of the plant's inertia matrix at the initial state (``None``: the
    plant gives none)."""
    import numpy as np

    mm = getattr(arm, "mass_matrix", None)
    if mm is None:
        return None
    q = np.asarray(x0, dtype=float)[0::2]
    try:
        m = np.asarray(mm(q[1]) if len(q) == 2 and arm.__class__.__name__ == "TwoLinkArm"
                       else mm(q), dtype=float)
    except (TypeError, ValueError):
        return None
    return [float(v) for v in np.diag(m)] if m.ndim == 2 else None


def _bw_pid(space: Space, j: list[float], wn: float) -> dict:
    names = {p.name for p in space.params}
    out = {}
    for i, ji in enumerate(j):
        kp = ji * wn * wn
        vals = {"kp": kp, "kd": 2.0 * ji * wn, "ki": kp * wn / 10.0}
        out.update({f"joint{i + 1}.{k}": v for k, v in vals.items()
                    if f"joint{i + 1}.{k}" in names})
    return out


def _bw_fuzzy(space: Space, j: list[float], wn: float) -> dict | None:
    if space.design is None or len(j) != 2:
        return None
    return {**space.design, "k1_centre": j[0] * wn * wn, "k3_centre": j[1] * wn * wn}


def _bw_ct(space: Space, j: list[float], wn: float) -> dict:
    return {**{f"wn[{i}]": wn for i in range(len(j))}, **{f"zeta[{i}]": 1.0 for i in range(len(j))}}


def _bw_sliding(space: Space, j: list[float], wn: float) -> dict:
    # inside the boundary layer the law is linear, u'' = -(k / phi) (e' + lam e): a
    # critically damped loop at wn has k / phi = 2 wn and lam = wn / 2; the switching gain
    # stays the hand design's, above the mismatch it must dominate
    k = SLIDING_HAND["k"]
    n = len(j)
    return {**{f"lam[{i}]": wn / 2.0 for i in range(n)}, **{f"k[{i}]": k for i in range(n)},
            **{f"phi[{i}]": k / (2.0 * wn) for i in range(n)}}


_BANDWIDTH = {
    "armbench.controllers.pid:PID": _bw_pid,
    "armbench.controllers.fuzzy.controller:FuzzyGainScheduler": _bw_fuzzy,
    "armbench.controllers.computed_torque:ComputedTorque": _bw_ct,
    "armbench.controllers.sliding_mode:SlidingMode": _bw_sliding,
}


def bandwidth_design(type_name: str, space: Space, arena, arm, x0) -> dict | None:
    """The built-in family's design at the arena's bandwidth (:func:`arena_bandwidth`),
    as a point of ``space``; ``None`` where the arena has no physical term, the type is
    not a built-in one with such a design, or the plant gives no inertia."""
    from ..registry import controller_type

    wn = arena_bandwidth(arena)
    if wn is None:
        return None
    cls = controller_type("type", type_name)
    make = _BANDWIDTH.get(f"{cls.__module__}:{cls.__qualname__}")
    j = _inertia(arm, x0)
    if make is None or j is None:
        return None
    return make(space, j, wn)
