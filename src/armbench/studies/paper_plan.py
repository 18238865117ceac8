"""What the paper study runs for a scenario: which controller plays each of the paper's,
which runs can be made (a run must end on a step), and what is left out and why."""

from __future__ import annotations

from .paper_features import TRANSIENT_T, TRANSIENT_X0
from .scenario import Scenario

__all__ = ["MAIN", "SHORT_T", "SIMULINK_STEP", "paper_roles", "short_time", "transient_time"]

#: The paper's controllers; each is a role a scenario's controller of that type plays.
MAIN = ("fuzzy", "pid", "mpc")
#: Final time of the shorter runs (s): the other reading of the unstated final time (SPEC).
SHORT_T = 10.0
#: The paper's numerics: Simulink's ode4 at this fixed step (s).
SIMULINK_STEP = 0.01


def _whole(t: float, h: float) -> bool:
    """Whether ``t`` is a whole number of steps ``h`` (as ``simulate`` requires of a
    final time and of a sample time)."""
    n = round(t / h)
    return n >= 1 and abs(n * h - t) <= 1e-9 * max(t, h)


def short_time(sc: Scenario) -> float | None:
    """The final time of the study's shorter runs (:data:`SHORT_T`), or ``None`` where it
    has none: ``t_final`` not beyond it, or it not a whole number of the integrator's
    steps (a run must end on a step)."""
    if not sc.t_final > SHORT_T:
        return None
    return SHORT_T if _whole(SHORT_T, sc.integrator.build().steps()[0]) else None


def transient_time(sc: Scenario) -> float | None:
    """The final time of the transient runs (:data:`TRANSIENT_T`, or ``t_final`` if
    shorter), or ``None`` where it is not a whole number of the integrator's steps."""
    t = min(TRANSIENT_T, sc.t_final)
    return t if _whole(t, sc.integrator.build().steps()[0]) else None


def _simulink_unmade(sc: Scenario, name: str) -> str | None:
    """Why controller ``name`` cannot run at the paper's numerics (ode4 at
    :data:`SIMULINK_STEP`, checked at half of it), or ``None``."""
    ts = float(next(c for c in sc.controllers if c.name == name).sample_time or 0.0)
    if not _whole(sc.t_final, SIMULINK_STEP):
        return f"t_final = {sc.t_final:g} s is not a whole number of its {SIMULINK_STEP:g} s steps"
    if ts > 0 and not _whole(ts, SIMULINK_STEP):
        return f"its sample_time = {ts:g} s is not a whole number of its {SIMULINK_STEP:g} s steps"
    return None


def paper_roles(sc: Scenario) -> tuple[dict[str, str], list[dict]]:
    """Which controller of ``sc`` plays each of the paper's controllers (:data:`MAIN`).

    A role is played by the controller of its type named like it, else by the only
    controller of its type.  Returns ``{role: controller name}`` (in the order of
    :data:`MAIN`) and the paper parts left out, each ``{"part", "reason"}``.
    """
    roles: dict[str, str] = {}
    why: dict[str, str] = {}
    for role in MAIN:
        of_type = [c.name for c in sc.controllers if c.type == role]
        if role in of_type:
            roles[role] = role
        elif len(of_type) == 1:
            roles[role] = of_type[0]
        elif not of_type:
            why[role] = f"the scenario has no controller of type {role}"
        else:
            why[role] = (f"the scenario has {len(of_type)} controllers of type {role} "
                         f"({', '.join(of_type)}) and none named {role}")
    left: list[dict] = []
    if not roles:
        left.append({"part": "Table III (beside the paper's numbers), its claims and Table IV",
                     "reason": "they compare the paper's fuzzy, pid and mpc controllers, and "
                               + "; ".join(why.values())})
    else:
        for role, reason in why.items():
            left.append({"part": f"the paper's {role} column of Table III and Table IV, and "
                                 f"the claims about it", "reason": reason})
    if "mpc" in why:
        left.append({"part": "the MPC variants (paper model, preview, LTV)",
                     "reason": why["mpc"]})
    if "fuzzy" in why:
        left.append({"part": "the fuzzy gains figure (Fig. 5) and the fuzzy control surfaces",
                     "reason": why["fuzzy"]})
    h = sc.integrator.build().steps()[0]
    if sc.t_final > SHORT_T and short_time(sc) is None:
        left.append({"part": f"the runs to T = {SHORT_T:g} s",
                     "reason": f"{SHORT_T:g} s is not a whole number of the integrator's "
                               f"step ({h:g} s)"})
    if len(sc.x0) == len(TRANSIENT_X0) and transient_time(sc) is None:
        left.append({"part": "the transient runs from off the reference (Table IV's fast "
                             "tracking and overshoot)",
                     "reason": f"{min(TRANSIENT_T, sc.t_final):g} s is not a whole number of "
                               f"the integrator's step ({h:g} s)"})
    for c in sc.controllers:
        why_not = _simulink_unmade(sc, c.name)
        if why_not is not None:
            left.append({"part": f"{c.name} at the paper's numerics (ode4 at "
                                 f"{SIMULINK_STEP:g} s)", "reason": why_not})
    return roles, left
