"""Compiled law of the linear MPC (see :mod:`armbench.controllers.mpc`)."""

from __future__ import annotations

from numba import njit


@njit(cache=True, error_model="numpy")
def mpc_law(t, x, xd, d, z, p, ref, dist, u, zout, sig):
    u[0] = 0.0
    u[1] = 0.0
