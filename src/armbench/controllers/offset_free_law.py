"""Compiled law of the offset-free MPC: an input-disturbance observer in front of the MPC.

The prediction and the gains are :mod:`armbench.controllers.mpc_law`'s (one source of
truth); this module adds the observer and the input target.  At sample ``k`` with the
measured state ``x_k``::

    d_k  = d_(k-1) + L E_(k-1)^+ (x_k - xhat_k)           (no update at the first sample)
    u_k  = first move of the MPC with D = [d_k; ...; d_k] and the input target u_s,
           saturated at +-u_max
    xhat_(k+1) = A_k x_k + B_k u_k + E_k d_k + c_k          (the one-step prediction)

``L = diag(observer_gain)``, ``E^+ = (E'E)^-1 E'``, ``A_k, B_k, E_k, c_k`` the model the MPC
used at that sample (fixed for ``jacobian``, relinearised for ``ltv``/``ltv_rest``).  With
``target`` on, the input weight ``r`` acts on ``u - u_s``, ``u_s = -d_k`` (the torque that
holds the arm at rest against the estimate), which makes the law offset-free at a set point.
The prediction uses the saturated torque, the one the plant receives: without it a torque
limit would wind the estimate up (the shortfall read as a disturbance).

Packed parameters of :func:`offset_free_law` (layout ``LAYOUT`` in
:class:`~armbench.controllers.offset_free.OffsetFreeMPC`)::

    [model, Np, Nc, Ts, q(4), r(2), plant(9), L(2), target, u_max(2),
     Ad(16), Bd(8), Ed(8), cd(4), Kx(8), Kr(8Np), Kd(4Np), kc(2), ku(4)]

State ``z`` (``N_STATES = 17``): ``[started, u_prev(2), d_hat(2), xhat(4), E^+(8)]``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .mpc_law import DIST_MEASURED, _horizon, chol_solve, hessian_and_gain, ltv_model, prediction

HEAD = 24          # offset of the fixed model's matrices in the packed parameters
N_STATES = 17
MODEL_FIXED, MODEL_LTV, MODEL_LTV_REST = 0, 1, 2


@njit(cache=True, error_model="numpy")
def first_move_gains(Ad, Bd, Ed, cd, np_, nc, qd, rd):
    """Gains of the first move ``u = Kx x + Kr R + Kd D + kc + ku u_s`` of the MPC on the
    model ``x+ = Ad x + Bd u + Ed d + cd`` when ``r`` weighs ``u - u_s`` (``u_s`` held over
    the horizon; ``u_s = 0`` is eq. (14)).  Returns ``Kx (2, 4)``, ``Kr (2, 4Np)``,
    ``Kd (2, 2Np)``, ``kc (2,)``, ``ku (2, 2)``."""
    phi, gam, psi, cvec, T = prediction(Ad, Bd, Ed, cd, np_, nc)
    H, K = hessian_and_gain(gam, T, qd, rd, np_)
    m = rd.shape[0]
    # d/dU of the target term: T' Rbar [u_s; ...; u_s]
    tr = np.zeros((m * nc, m))
    for j in range(np_):
        for a in range(m):
            for c in range(m * nc):
                tr[c, a] += T[m * j + a, c] * rd[a]
    ku = chol_solve(H, tr)[0:m].copy()
    K0 = K[0:m].copy()
    return -K0 @ phi, K0, -K0 @ psi, -K0 @ cvec, ku


@njit(cache=True, error_model="numpy")
def pseudo_inverse(E):
    """``(E'E)^-1 E'`` (``nan`` where ``E'E`` is singular)."""
    return chol_solve(E.T @ E, E.T.copy())


@njit(cache=True, error_model="numpy")
def offset_free_law(t, x, xd, ad, d, z, p, ref, dist, u, zout, sig):
    kind = int(p[0])
    np_ = int(p[1])
    nc = int(p[2])
    ts = p[3]
    qd = p[4:8]
    rd = p[8:10]
    plant = p[10:19]
    gain = p[19:21]
    target = p[21] > 0.5
    umax = p[22:24]
    u_prev = z[1:3].copy()
    dh = z[3:5].copy()
    if z[0] > 0.5:                      # observer update from the last prediction
        ep = z[9:17].reshape((2, 4))
        innov = x - z[5:9]
        dh += gain * (ep @ innov)
    if kind == MODEL_FIXED:
        o = HEAD
        Ad = p[o:o + 16].copy().reshape((4, 4))
        Bd = p[o + 16:o + 24].copy().reshape((4, 2))
        Ed = p[o + 24:o + 32].copy().reshape((4, 2))
        cd = p[o + 32:o + 36].copy()
        o += 36
        kx = p[o:o + 8].copy().reshape((2, 4))
        o += 8
        kr = p[o:o + 8 * np_].copy().reshape((2, 4 * np_))
        o += 8 * np_
        kd = p[o:o + 4 * np_].copy().reshape((2, 2 * np_))
        o += 4 * np_
        kc = p[o:o + 2].copy()
        ku = p[o + 2:o + 6].copy().reshape((2, 2))
    else:
        if kind == MODEL_LTV_REST:
            xl = np.zeros(4)
            xl[0] = x[0]
            xl[2] = x[2]
            Ad, Bd, Ed, cd = ltv_model(xl, np.zeros(2), plant, ts)
        else:                           # at the state and the last total torque u + d_hat
            Ad, Bd, Ed, cd = ltv_model(x.copy(), u_prev + dh, plant, ts)
        kx, kr, kd, kc, ku = first_move_gains(Ad, Bd, Ed, cd, np_, nc, qd, rd)
    R = np.empty(4 * np_)
    D = np.empty(2 * np_)
    _horizon(t, ts, np_, ref, dist, dh, DIST_MEASURED, R, D)
    us = -dh if target else np.zeros(2)
    un = kx @ x + kr @ R + kd @ D + kc + ku @ us
    for j in range(2):
        if un[j] > umax[j]:
            un[j] = umax[j]
        elif un[j] < -umax[j]:
            un[j] = -umax[j]
    xh = Ad @ x + Bd @ un + Ed @ dh + cd
    ep = pseudo_inverse(Ed)
    if not (np.all(np.isfinite(un)) and np.all(np.isfinite(xh)) and np.all(np.isfinite(ep))):
        un[:] = np.nan
    u[0] = un[0]
    u[1] = un[1]
    zout[0] = 1.0
    for j in range(2):          # element by element (no slice assignment: mpc_law._put)
        zout[1 + j] = un[j]
        zout[3 + j] = dh[j]
    for i in range(4):
        zout[5 + i] = xh[i]
    for i in range(ep.shape[0]):    # ep.ravel(), row by row
        for j in range(ep.shape[1]):
            zout[9 + ep.shape[1] * i + j] = ep[i, j]
    sig[0] = dh[0]
    sig[1] = dh[1]
