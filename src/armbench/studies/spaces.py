"""What ``armbench tune`` searches for each controller type: its design parameters and ranges.

A space is a list of :class:`Param` (a name, a range, log or linear) and a function that
writes a point of the space into the controller's scenario table.  Ranges are wide
(decades around the physically sensible values) so that no family is tuned in a box
that flatters another: gains acting on the same error have the same range (a PID's
``kp`` and the fuzzy output-gain universes both reach 1e5 N*m/rad; computed torque and
sliding mode reach a bandwidth of 1e4 rad/s).  The tuner tunes the terms a design uses:
a PID whose integral (or derivative) gains are zero on every joint keeps them zero (a P or PD design stays
one), so a fixed-gain P controller is a PID with ``ki = kd = 0``.

The fuzzy family tunes its membership functions: the universes of the inputs (symmetric,
half-widths) and of the two output gains (centre and spread), over which the paper's
evenly spaced triangles are laid out.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from ..config import ScenarioError

__all__ = ["Param", "Space", "space_for"]


@dataclass(frozen=True)
class Param:
    """One tuned number: ``lo <= value <= hi``, sampled on a log scale where ``log``."""

    name: str
    lo: float
    hi: float
    log: bool = True


@dataclass(frozen=True)
class Space:
    """The parameters of a type and how a point is written into its scenario table."""

    params: tuple[Param, ...]
    write: Callable[[dict, dict], dict]
    note: str = ""


def _pid(table: dict, nq: int) -> Space:
    uses_i = any(table.get(f"joint{j + 1}", {}).get("ki", 0.0) != 0.0 for j in range(nq))
    uses_d = any(table.get(f"joint{j + 1}", {}).get("kd", 0.0) != 0.0 for j in range(nq))
    ps = []
    for j in range(1, nq + 1):
        ps.append(Param(f"joint{j}.kp", 1.0, 1.0e5))
        if uses_i:
            ps.append(Param(f"joint{j}.ki", 1.0e-2, 1.0e5))
        if uses_d:
            ps.append(Param(f"joint{j}.kd", 1.0e-2, 1.0e3))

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
    return Space(tuple(ps), write, f"{kind}: the terms the design uses")


def _fuzzy(table: dict, nq: int) -> Space:
    ps = (Param("q_half", 0.2, 3.0), Param("qdot_half", 5.0, 500.0),
          Param("k1_centre", 1.0, 1.0e5), Param("k1_spread", 0.0, 1.8, log=False),
          Param("k3_centre", 1.0, 1.0e5), Param("k3_spread", 0.0, 1.8, log=False))

    def write(t: dict, v: dict) -> dict:
        t = {k: a for k, a in t.items() if k != "fis"}
        t["q_range"] = [-v["q_half"], v["q_half"]]
        t["qdot_range"] = [-v["qdot_half"], v["qdot_half"]]
        for k in ("k1", "k3"):
            c, s = v[f"{k}_centre"], v[f"{k}_spread"]
            t[f"{k}_range"] = [c * (1.0 - s / 2.0), c * (1.0 + s / 2.0) + 1e-9 * c]
        return t
    return Space(ps, write, "universes of the inputs and of the output gains")


def _computed_torque(table: dict, nq: int) -> Space:
    """Bandwidth and damping per joint (the error dynamics e'' + kd e' + kp e = 0):
    ``kp = wn^2``, ``kd = 2 zeta wn``."""
    ps = tuple(Param(f"{n}[{j}]", lo, hi) for n, lo, hi in (("wn", 1.0, 1.0e4),
                                                             ("zeta", 0.2, 5.0))
               for j in range(nq))

    def write(t: dict, v: dict) -> dict:
        wn = [v[f"wn[{j}]"] for j in range(nq)]
        return {**t, "kp": [w * w for w in wn],
                "kd": [2.0 * v[f"zeta[{j}]"] * w for j, w in enumerate(wn)]}
    return Space(ps, write, "bandwidth wn and damping zeta per joint (kp = wn², kd = 2 zeta wn)")


def _sliding_mode(table: dict, nq: int) -> Space:
    """The surface slope, the gain inside the boundary layer and its width per joint:
    ``k = eta phi`` (inside the layer the law is a PD, e'' = -eta (e' + lam e))."""
    ps = tuple(Param(f"{n}[{j}]", lo, hi) for n, lo, hi in (("lam", 1.0, 1.0e4),
                                                             ("eta", 1.0, 1.0e5),
                                                             ("phi", 1.0e-3, 10.0))
               for j in range(nq))

    def write(t: dict, v: dict) -> dict:
        return {**t, "lam": [v[f"lam[{j}]"] for j in range(nq)],
                "phi": [v[f"phi[{j}]"] for j in range(nq)],
                "k": [v[f"eta[{j}]"] * v[f"phi[{j}]"] for j in range(nq)]}
    return Space(ps, write, "slope lam, in-layer gain eta and layer width phi per joint "
                            "(k = eta phi)")


def _mpc(extra: tuple[Param, ...] = ()) -> Callable[[dict, int], Space]:
    def make(table: dict, nq: int) -> Space:
        ps = (Param("q_pos", 1.0, 1.0e9), Param("q_vel", 1.0e-3, 1.0e5)) + extra

        def write(t: dict, v: dict) -> dict:
            t = {**t, "q": [v["q_pos"], v["q_vel"]] * nq, "r": [1.0] * nq}
            for p in extra:
                t[p.name] = [v[p.name]] * nq
            return t
        return Space(ps, write, "position and velocity weights against r = 1"
                     + (", " + ", ".join(p.name for p in extra) if extra else ""))
    return make


def _lqr(table: dict, nq: int) -> Space:
    ps = (Param("q_pos", 1.0, 1.0e9), Param("q_vel", 1.0e-3, 1.0e5))

    def write(t: dict, v: dict) -> dict:
        return {**t, "q": [v["q_pos"], v["q_vel"]] * nq, "r": [1.0] * nq}
    return Space(ps, write, "position and velocity weights against r = 1")


_SPACES: dict[str, Callable[[dict, int], Space]] = {
    "pid": _pid,
    "fuzzy": _fuzzy,
    "mpc": _mpc(),
    "ltv_mpc": _mpc(),
    "offset_free_mpc": _mpc((Param("observer_gain", 0.01, 1.0),)),
    "computed_torque": _computed_torque,
    "sliding_mode": _sliding_mode,
    "lqr": _lqr,
}


def space_for(type_name: str, table: dict, n_q: int) -> Space:
    """The space of a built-in type, for a controller whose scenario table is ``table``."""
    make = _SPACES.get(type_name)
    if make is None:
        raise ScenarioError(f"controller type {type_name!r}: armbench tune has no search space for "
                            f"it (it tunes {', '.join(sorted(_SPACES))})")
    return make(table, n_q)
