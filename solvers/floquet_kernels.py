"""Numba kernels of :mod:`solvers.floquet`: the matrix ODE ``Y' = A(t) Y`` of a linear periodic
second-order system and its fixed-step Gauss-Legendre integration.

``A(t) = [[0, I], [-P(tau), -Q]]`` with ``tau = omega t``, ``P(tau) = M^{-1} K(tau)``,
``Q = M^{-1} C``. ``P`` is evaluated in one of three ways (``mode``):

* 0 -- trigonometric: ``P = Pc[0] + sum_h Pc[h] cos(h tau) + Ps[h] sin(h tau)``;
* 1 -- hold: sample ``floor(tau n_tau / 2 pi)`` of ``S`` (piecewise constant);
* 2 -- linear: linear interpolation between the samples ``S``.

The s-stage Gauss-Legendre method (order 2s, A-stable) is applied to the linear ODE: per step
the stage equations ``(I - h a_ij A_i) K_j = A_i Y`` are one linear solve of size ``s m``.
Steps never straddle the breakpoints ``tb`` (sample boundaries for modes 1 and 2), so the
coefficients are smooth inside every step. Plain float64 arrays only.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .dead_zone import branch_deflection, contact_branch

TWO_PI = 2.0 * np.pi


@njit(cache=True, fastmath=True)
def stiffness_at(tau, mode, Pc, Ps, S, out):
    """``P(tau)`` into ``out`` (n, n) (see module docstring for ``mode``)."""
    n = out.shape[0]
    if mode == 0:
        for i in range(n):
            for j in range(n):
                out[i, j] = Pc[0, i, j]
        for h in range(1, Pc.shape[0]):
            ch = np.cos(h * tau)
            sh = np.sin(h * tau)
            for i in range(n):
                for j in range(n):
                    out[i, j] += Pc[h, i, j] * ch + Ps[h, i, j] * sh
        return
    n_tau = S.shape[0]
    s = (tau % TWO_PI) / TWO_PI * n_tau
    fl = np.floor(s)
    i0 = int(fl) % n_tau
    if mode == 1:
        for i in range(n):
            for j in range(n):
                out[i, j] = S[i0, i, j]
        return
    w = s - fl
    i1 = (i0 + 1) % n_tau
    for i in range(n):
        for j in range(n):
            out[i, j] = (1.0 - w) * S[i0, i, j] + w * S[i1, i, j]


@njit(cache=True, fastmath=True)
def system_matrix(t, omega, mode, Pc, Ps, S, Q, A):
    """``A(t)`` into ``A`` (2n, 2n)."""
    n = Q.shape[0]
    P = np.empty((n, n))
    stiffness_at(omega * t, mode, Pc, Ps, S, P)
    for i in range(2 * n):
        for j in range(2 * n):
            A[i, j] = 0.0
    for i in range(n):
        A[i, n + i] = 1.0
        for j in range(n):
            A[n + i, j] = -P[i, j]
            A[n + i, n + j] = -Q[i, j]


@njit(cache=True, fastmath=True)
def matrix_rhs(t, y, omega, mode, Pc, Ps, S, Q, ncol):
    """Flattened ``A(t) Y`` for ``Y = y.reshape(2n, ncol)`` (right-hand side for scipy)."""
    m = 2 * Q.shape[0]
    A = np.empty((m, m))
    system_matrix(t, omega, mode, Pc, Ps, S, Q, A)
    Y = y.reshape(m, ncol)
    return (A @ Y).reshape(-1)


@njit(cache=True, fastmath=True)
def gauss_integrate(tb, substeps, omega, mode, Pc, Ps, S, Q, a, b, c, Y):
    """Integrate ``Y' = A(t) Y`` over ``[tb[0], tb[-1]]`` in place.

    Parameters
    ----------
    tb : (nb+1,) breakpoints; each interval gets ``substeps`` equal steps.
    a, b, c : Gauss-Legendre tableau (s, s), (s,), (s,).
    Y : (m, ncol) state, overwritten with the result.
    """
    m = Y.shape[0]
    ncol = Y.shape[1]
    s = b.shape[0]
    Ai = np.empty((s, m, m))
    G = np.empty((s * m, s * m))
    R = np.empty((s * m, ncol))
    Atmp = np.empty((m, m))
    for iv in range(tb.shape[0] - 1):
        h = (tb[iv + 1] - tb[iv]) / substeps
        for k in range(substeps):
            t0 = tb[iv] + k * h
            for i in range(s):
                system_matrix(t0 + c[i] * h, omega, mode, Pc, Ps, S, Q, Atmp)
                Ai[i] = Atmp
            for i in range(s):
                AY = Ai[i] @ Y
                for p in range(m):
                    for q in range(ncol):
                        R[i * m + p, q] = AY[p, q]
                for j in range(s):
                    f = -h * a[i, j]
                    for p in range(m):
                        for q in range(m):
                            G[i * m + p, j * m + q] = f * Ai[i, p, q]
                for p in range(m):
                    G[i * m + p, i * m + p] += 1.0
            K = np.linalg.solve(G, R)
            for i in range(s):
                for p in range(m):
                    for q in range(ncol):
                        Y[p, q] += h * b[i] * K[i * m + p, q]


@njit(cache=True)
def dead_zone_flow_rhs(t, y, omega, Minv, C, Kcos, Ksin, Fcos, Fsin, B, ks, es, cs, clear):
    """Right-hand side of :func:`solvers.floquet.flow` for dead-zone springs
    (:class:`solvers.nonlinear.DeadZoneSprings`, the law of :mod:`solvers.dead_zone`): the
    equations of motion ``M x'' + C x' + K(tau) x + B^T f(B x - e(tau), B v, tau) = F(tau)`` and
    their variational equations ``Y' = A(t, y) Y`` in one vector ``[x, v, vec Y]``.

    ``K``, ``F`` as real trigonometric sums (``Kcos[h] cos(h tau) + Ksin[h] sin(h tau)``), the
    spring samples ``ks, es, cs`` (n_tau, n_c) read by periodic linear interpolation (as
    :func:`solvers.fourier.linear_interpolate`)."""
    n = Minv.shape[0]
    m = 2 * n
    tau = omega * t
    K = np.zeros((n, n))
    F = np.zeros(n)
    for h in range(Kcos.shape[0]):
        c, s = np.cos(h * tau), np.sin(h * tau)
        K += Kcos[h] * c + Ksin[h] * s
    for h in range(Fcos.shape[0]):
        c, s = np.cos(h * tau), np.sin(h * tau)
        F += Fcos[h] * c + Fsin[h] * s
    x = y[:n]
    v = y[n:m]
    n_tau = ks.shape[0]
    ph = (tau % (2 * np.pi)) / (2 * np.pi) * n_tau
    fl = np.floor(ph)
    i0 = int(fl) % n_tau
    i1 = (i0 + 1) % n_tau
    w = ph - fl
    Jx = K.copy()
    Jv = C.copy()
    f = C @ v + K @ x - F
    for j in range(B.shape[0]):
        k = (1 - w) * ks[i0, j] + w * ks[i1, j]
        e = (1 - w) * es[i0, j] + w * es[i1, j]
        cd = (1 - w) * cs[i0, j] + w * cs[i1, j]
        d = 0.0
        bv = 0.0
        for a in range(n):
            d += B[j, a] * x[a]
            bv += B[j, a] * v[a]
        d -= e
        br = contact_branch(d, clear[j])
        if br != 0:
            fj = k * branch_deflection(d, clear[j], br) + cd * bv
            for a in range(n):
                f[a] += B[j, a] * fj
                for b in range(n):
                    Jx[a, b] += k * B[j, a] * B[j, b]
                    Jv[a, b] += cd * B[j, a] * B[j, b]
    out = np.empty_like(y)
    out[:n] = v
    out[n:m] = -(Minv @ f)
    MJx = Minv @ Jx
    MJv = Minv @ Jv
    Y = y[m:].reshape(m, m)
    dY = np.empty((m, m))
    dY[:n] = Y[n:]
    dY[n:] = -(MJx @ Y[:n] + MJv @ Y[n:])
    out[m:] = dY.reshape(-1)
    return out


@njit(cache=True)
def dead_zone_gap(x, tau, B, es, clear, i):
    """Switching function ``i`` of :meth:`solvers.nonlinear.DeadZoneSprings.gaps` (``delta_j``
    for ``i = j < n_c``, ``delta_j + b_j`` for ``i = n_c + j``; 1 without a back side)."""
    nc = B.shape[0]
    j = i % nc
    n_tau = es.shape[0]
    ph = (tau % (2 * np.pi)) / (2 * np.pi) * n_tau
    fl = np.floor(ph)
    i0 = int(fl) % n_tau
    w = ph - fl
    d = -((1 - w) * es[i0, j] + w * es[(i0 + 1) % n_tau, j])
    for a in range(x.shape[0]):
        d += B[j, a] * x[a]
    if i < nc:
        return d
    return d + clear[j] if np.isfinite(clear[j]) else 1.0
