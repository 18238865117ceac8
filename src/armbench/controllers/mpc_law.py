"""Compiled pieces of the linear MPC (eqs. 9-17): prediction matrices and the law.

Prediction over ``Np`` steps with ``Nc`` free moves (later moves hold the last one)::

    Y = Phi x + Gamma U + Psi D + c,    Y = [x(k+1); ...; x(k+Np)],  U = [u(k); ...; u(k+Nc-1)]

Cost eq. (13) with the inputs over the whole horizon, ``u_seq = T U``::

    J = (Y - R)' Qbar (Y - R) + (T U)' Rbar (T U)

with the unconstrained minimiser eq. (14), ``U = H^-1 Gamma' Qbar (R - Phi x - Psi D - c)``,
``H = Gamma' Qbar Gamma + T' Rbar T``.  The same functions build the gains once for a
fixed model and again at every sample for the relinearising (LTV) variant.

Packed parameters of :func:`mpc_law` (see :class:`~armbench.controllers.mpc.MPC`)::

    [ltv, dist_mode, Np, Nc, Ts, q(4), r(2), plant(9), x_op(4),
     Kx(2*4), Kr(2*4Np), Kd(2*2Np), kc(2)]
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..plants.linearize import jacobian_kernel, zoh_kernel
from ..plants.two_link import xdot_kernel
from ..signals.program import signal_kernel

HEAD = 24  # offset of the LTI gains in the packed parameters
DIST_NONE, DIST_MEASURED, DIST_PREVIEW = 0, 1, 2


@njit(cache=True, error_model="numpy", inline="always")
def _put(dst, r0, c0, src):
    """``dst[r0:r0 + R, c0:c0 + C] = src`` for ``src (R, C)``, element by element.

    The same copy as numpy's slice assignment, which numba compiles with a formatted
    error message whose string code took about 6 s of a cold start.
    """
    for a in range(src.shape[0]):
        for b in range(src.shape[1]):
            dst[r0 + a, c0 + b] = src[a, b]


@njit(cache=True, error_model="numpy")
def prediction(Ad, Bd, Ed, cd, np_, nc):
    """``Phi (4Np, 4)``, ``Gamma (4Np, 2Nc)``, ``Psi (4Np, 2Np)``, ``c (4Np,)``, ``T (2Np, 2Nc)``."""
    n = Ad.shape[0]
    m = Bd.shape[1]
    q = Ed.shape[1]
    phi = np.zeros((n * np_, n))
    gam = np.zeros((n * np_, m * nc))
    psi = np.zeros((n * np_, q * np_))
    cvec = np.zeros(n * np_)
    T = np.zeros((m * np_, m * nc))
    for i in range(np_):
        j = min(i, nc - 1)
        for a in range(m):
            T[m * i + a, m * j + a] = 1.0
    apow = np.eye(n)
    # powers A^0..A^Np
    pows = np.zeros((np_ + 1, n, n))
    _put(pows[0], 0, 0, apow)
    for j in range(1, np_ + 1):
        _put(pows[j], 0, 0, pows[j - 1] @ Ad)
    for j in range(1, np_ + 1):          # row block j: x(k + j)
        r0 = n * (j - 1)
        _put(phi, r0, 0, pows[j])
        acc = np.zeros(n)
        for i in range(j):               # input u(k + i), disturbance d(k + i)
            blk = pows[j - 1 - i]
            ab = blk @ Bd
            col = min(i, nc - 1)
            for a in range(n):
                for b in range(m):
                    gam[r0 + a, m * col + b] += ab[a, b]
            _put(psi, r0, q * i, blk @ Ed)
            acc += blk @ cd
        for a in range(n):
            cvec[r0 + a] = acc[a]
    return phi, gam, psi, cvec, T


@njit(cache=True, error_model="numpy")
def chol_solve(H, B):
    """Solve ``H X = B`` for symmetric positive definite ``H`` (Cholesky).

    Returns ``nan`` entries instead of raising when ``H`` is not numerically
    positive definite (an exception inside the simulation loop would be a crash).
    """
    n = H.shape[0]
    L = np.zeros((n, n))
    X = np.empty(B.shape)
    for j in range(n):
        s = H[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not (s > 0.0) or not np.isfinite(s):
            X[:] = np.nan
            return X
        L[j, j] = np.sqrt(s)
        for i in range(j + 1, n):
            s = H[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / L[j, j]
    for c in range(B.shape[1]):
        y = np.empty(n)
        for i in range(n):
            s = B[i, c]
            for k in range(i):
                s -= L[i, k] * y[k]
            y[i] = s / L[i, i]
        for i in range(n - 1, -1, -1):
            s = y[i]
            for k in range(i + 1, n):
                s -= L[k, i] * X[k, c]
            X[i, c] = s / L[i, i]
    return X


@njit(cache=True, error_model="numpy")
def hessian_and_gain(gam, T, qd, rd, np_):
    """``H`` and ``K = H^-1 Gamma' Qbar`` for diagonal weights ``qd (4,)``, ``rd (2,)``."""
    n = qd.shape[0]
    m = rd.shape[0]
    qbar = np.zeros(n * np_)
    rbar = np.zeros(m * np_)
    for j in range(np_):
        for a in range(n):
            qbar[n * j + a] = qd[a]
        for a in range(m):
            rbar[m * j + a] = rd[a]
    gq = gam.T * qbar                     # Gamma' Qbar
    H = gq @ gam + (T.T * rbar) @ T
    K = chol_solve(H, gq)
    return H, K


@njit(cache=True, error_model="numpy")
def _horizon(t, ts, np_, ref, dist, d_now, mode, R, D):
    v = np.empty(2)
    dv = np.empty(2)
    for j in range(np_):
        signal_kernel(ref, t + (j + 1) * ts, v, dv)
        R[4 * j] = v[0]
        R[4 * j + 1] = dv[0]
        R[4 * j + 2] = v[1]
        R[4 * j + 3] = dv[1]
        if mode == DIST_PREVIEW:
            signal_kernel(dist, t + j * ts, v, dv)
            D[2 * j] = v[0]
            D[2 * j + 1] = v[1]
        elif mode == DIST_MEASURED:
            D[2 * j] = d_now[0]
            D[2 * j + 1] = d_now[1]
        else:
            D[2 * j] = 0.0
            D[2 * j + 1] = 0.0


@njit(cache=True, error_model="numpy")
def ltv_model(x, u_prev, plant, ts):
    """Affine ZOH model relinearised at ``(x, u_prev)``: ``x+ = Ad x + Bd u + Ed d + cd``."""
    A = np.zeros((4, 4))
    B = np.zeros((4, 2))
    jacobian_kernel(x, u_prev[0], u_prev[1], 0.0, 0.0, plant, A, B)
    f = np.empty(4)
    xdot_kernel(x, u_prev[0], u_prev[1], 0.0, 0.0, plant, f)
    c = f - A @ x - B @ u_prev
    BE = np.zeros((4, 5))
    _put(BE, 0, 0, B)
    _put(BE, 0, 2, B)
    for i in range(4):
        BE[i, 4] = c[i]
    Ad, BEd = zoh_kernel(A, BE, ts)
    return Ad, BEd[:, 0:2].copy(), BEd[:, 2:4].copy(), BEd[:, 4].copy()


@njit(cache=True, error_model="numpy")
def mpc_law(t, x, xd, ad, d, z, p, ref, dist, u, zout, sig):
    ltv = p[0] > 0.5
    at_rest = p[0] > 1.5
    mode = int(p[1])
    np_ = int(p[2])
    nc = int(p[3])
    ts = p[4]
    R = np.empty(4 * np_)
    D = np.empty(2 * np_)
    _horizon(t, ts, np_, ref, dist, d, mode, R, D)
    if ltv:
        qd = p[5:9]
        rd = p[9:11]
        plant = p[11:20]
        if at_rest:
            xl = np.zeros(4)
            xl[0] = x[0]
            xl[2] = x[2]
            Ad, Bd, Ed, cd = ltv_model(xl, np.zeros(2), plant, ts)
        else:
            Ad, Bd, Ed, cd = ltv_model(x.copy(), z[0:2].copy(), plant, ts)
        if not (np.all(np.isfinite(Ad)) and np.all(np.isfinite(Bd)) and np.all(np.isfinite(cd))):
            u0 = np.nan
            u1 = np.nan
        else:
            phi, gam, psi, cvec, T = prediction(Ad, Bd, Ed, cd, np_, nc)
            H, K = hessian_and_gain(gam, T, qd, rd, np_)
            rhs = R - phi @ x - psi @ D - cvec
            u0 = np.dot(K[0], rhs)
            u1 = np.dot(K[1], rhs)
    else:
        o = HEAD
        kx = p[o:o + 8]
        o += 8
        kr = p[o:o + 8 * np_]
        o += 8 * np_
        kd = p[o:o + 4 * np_]
        o += 4 * np_
        kc = p[o:o + 2]
        u0 = kc[0]
        u1 = kc[1]
        for i in range(4):
            u0 += kx[i] * x[i]
            u1 += kx[4 + i] * x[i]
        for i in range(4 * np_):
            u0 += kr[i] * R[i]
            u1 += kr[4 * np_ + i] * R[i]
        for i in range(2 * np_):
            u0 += kd[i] * D[i]
            u1 += kd[2 * np_ + i] * D[i]
    u[0] = u0
    u[1] = u1
    zout[0] = u0
    zout[1] = u1
