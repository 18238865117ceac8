"""Dispatch from a law id to the compiled control laws of the built-in controllers.

The compiled loop calls laws through :func:`call_law` rather than taking a function
argument, so that numba can cache the loop on disk (a function-typed argument
defeats its cache).  Adding a built-in law means adding one branch here.
"""

from __future__ import annotations

from numba import njit

from .controllers.fuzzy.law import fuzzy_law, fuzzy_table_law, fuzzy_table_u
from .controllers.mpc_law import mpc_law
from .controllers.pid import pid_law, pid_u

HOLD, PID, FUZZY, MPC, FUZZY_TABLE = 0, 1, 2, 3, 4


@njit(cache=True, error_model="numpy", _nrt=False)  # no allocation: no reference counting
def hold_law(t, x, xd, d, z, params, ref, dist, u, zout, sig):
    """Zero-order hold of ``u = z[0:2]``: lets Python controllers use the compiled loop."""
    u[0] = z[0]
    u[1] = z[1]
    zout[0] = z[0]
    zout[1] = z[1]


@njit(cache=True, error_model="numpy", inline="always")
def call_law(law_id, t, x, xd, d, z, params, ref, dist, u, zout, sig):
    if law_id == PID:
        pid_law(t, x, xd, d, z, params, ref, dist, u, zout, sig)
    elif law_id == FUZZY:
        fuzzy_law(t, x, xd, d, z, params, ref, dist, u, zout, sig)
    elif law_id == MPC:
        mpc_law(t, x, xd, d, z, params, ref, dist, u, zout, sig)
    elif law_id == FUZZY_TABLE:
        fuzzy_table_law(t, x, xd, d, z, params, ref, dist, u, zout, sig)
    else:
        hold_law(t, x, xd, d, z, params, ref, dist, u, zout, sig)


@njit(cache=True, error_model="numpy")
def apply_law(law_id, t, x, xd, d, z, params, ref, dist, u, zout, sig):
    """Evaluate a law for each arm of a batch (rows of every array but ``params``)."""
    for i in range(x.shape[0]):
        call_law(law_id, t, x[i], xd[i], d[i], z[i], params, ref, dist, u[i], zout[i], sig[i])


# ------------------------------------------------------------------ laws on scalars
# The laws the lane loop (:func:`armbench._kernel.run_lanes_template`) can run: the same
# law as above on scalar arguments, ``(p, t, x0..x3, r0..r3, z0..z3) -> (u1, u2, dz0..dz3)``
# (states beyond the law's own are zero and their derivatives ignored).


@njit(cache=True, error_model="numpy", inline="always")
def pid_lane(p, t, x0, x1, x2, x3, r0, r1, r2, r3, z0, z1, z2, z3):
    return pid_u(p, x0, x2, r0, r2, z0, z1, z2, z3)


@njit(cache=True, error_model="numpy", inline="always")
def fuzzy_table_lane(p, t, x0, x1, x2, x3, r0, r1, r2, r3, z0, z1, z2, z3):
    u0, u1, _k1, _k3 = fuzzy_table_u(p, x0, x1, x2, x3, r0, r1, r2, r3)
    return u0, u1, 0.0, 0.0, 0.0, 0.0


#: Law id -> (array form, scalar form) of the laws with a lane loop.
LANE_LAWS = {PID: ("pid_law", "pid_lane"), FUZZY_TABLE: ("fuzzy_table_law", "fuzzy_table_lane")}
