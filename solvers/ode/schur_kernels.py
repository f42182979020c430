"""Numba kernels of the Schur-complement preconditioner for CVODE's Krylov solver.

CVODE's Newton matrix for ``y = [x, v]`` with ``J = [[0, I], [-A, -Bc]]`` (``A = M^-1 K_t``,
``Bc = M^-1 C_t``) is ``P = I - gamma J = [[I, -gamma I], [gamma A, I + gamma Bc]]``.
``P z = r`` reduces to the n x n system ``S z_v = r_v - gamma A r_x`` with
``S = I + gamma Bc + gamma^2 A``, then ``z_x = r_x + gamma z_v``: half the dimension of the
dense 2n x 2n factorisation (8 times fewer operations) and exact, so preconditioned GMRES
converges in one or two iterations. A NumPy reference is in ``tests/test_ode_kernels.py``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from solvers.ode import rhs_kernels as rk
from solvers.ode.newmark_kernels import lu_factor, lu_solve


@njit(cache=True, fastmath=True)
def schur_setup(A, Bc, gamma, S, piv):
    """Factorise ``S = I + gamma Bc + gamma^2 A`` in place; False if a pivot vanished."""
    n = A.shape[0]
    g2 = gamma * gamma
    for i in range(n):
        for j in range(n):
            S[i, j] = gamma * Bc[i, j] + g2 * A[i, j]
        S[i, i] += 1.0
    return lu_factor(S, piv)


@njit(cache=True, fastmath=True)
def schur_solve(A, S, piv, gamma, r, z):
    """Solve ``(I - gamma J) z = r`` with the factors of :func:`schur_setup`."""
    n = A.shape[0]
    w = np.empty(n)
    for i in range(n):
        s = 0.0
        for j in range(n):
            s += A[i, j] * r[j]
        w[i] = r[n + i] - gamma * s
    lu_solve(S, piv, w)
    for i in range(n):
        z[n + i] = w[i]
        z[i] = r[i] + gamma * w[i]


# ---------------------------------------------------------------- modal (diagonal + low rank)
# For a modal model ``A = M^-1 K(tau)`` and ``Bc = M^-1 C`` are a diagonal (``kd``, ``cd``:
# the modal stiffness and damping) plus low-rank terms: the periodic mesh stiffness
# ``Uc V^T`` (``Uc = M^-1 U core(tau)``, rank q) and the springs ``M^-1 B^T diag(k) B``
# (rank n_c). Then ``S = Dg + L R^T`` with ``Dg = I + gamma cd + gamma^2 kd``,
# ``R = [V, B^T]`` and ``L = [gamma^2 Uc, M^-1 B^T diag(gamma^2 k + gamma c)]``, and the
# Woodbury identity solves ``S z = w`` with a p x p factorisation (p = q + n_c):
# ``z = Dg^-1 w - Dg^-1 L (I + R^T Dg^-1 L)^-1 R^T Dg^-1 w``: O(n p^2) per setup and O(n p)
# per solve instead of O(n^3) and O(n^2). Off-diagonal round-off of the modal matrices is
# left out of the preconditioner only (GMRES corrects it; the right-hand side stays exact).


@njit(cache=True, fastmath=True)
def jacobian_columns(MiU, core, Uc):
    """``Uc = MiU core`` (n, q): the columns of the low-rank mesh part of the Jacobian,
    ``-Uc V^T``, for the summed core of one phase."""
    n, r = MiU.shape
    q = core.shape[1]
    for i in range(n):
        for k in range(q):
            s = 0.0
            for l in range(r):
                s += MiU[i, l] * core[l, k]
            Uc[i, k] = s


@njit(cache=True, fastmath=True)
def modal_jacobian(tau, y, k_orders, MiU, Kc, B, S, backlash, mode, frozen, core, Uc, kact,
                   cact):
    """Low-rank parts of the Jacobian at ``(tau, y)``: ``Uc = MiU core(tau)`` (n, q) and the
    active stiffness / damping of each spring."""
    n = y.shape[0] // 2
    if Kc.shape[0] > 0:
        wk = np.empty(1 + 2 * k_orders.shape[0])
        rk.phase_weights(tau, k_orders, wk)
        rk.lowrank_core(wk, Kc, core)
        jacobian_columns(MiU, core, Uc)
    n_c = B.shape[0]
    if n_c > 0:
        f = np.empty(n_c)
        rk.spring_forces(tau, y[:n], y[n:], B, S, backlash, mode, frozen, f, kact, cact)


@njit(cache=True, fastmath=True)
def modal_setup(kd, cd, Uc, MiBt, R, kact, cact, gamma, dg, L, small, piv):
    """Build ``Dg``, ``L`` and factorise ``I + R^T Dg^-1 L`` in place (see above); False if a
    pivot vanished. The ``n p^2`` sum runs row by row (one division per row, a contiguous
    innermost loop: 200 -> 52 us per setup on assembly III, 91 modes, p = 30)."""
    n = kd.shape[0]
    q = Uc.shape[1]
    p = R.shape[1]
    g2 = gamma * gamma
    for a in range(p):
        for b in range(p):
            small[a, b] = 0.0
        small[a, a] = 1.0
    for i in range(n):
        d = 1.0 + gamma * cd[i] + g2 * kd[i]
        if d == 0.0:
            return False
        dg[i] = d
        for k in range(q):
            L[i, k] = g2 * Uc[i, k]
        for c in range(p - q):
            L[i, q + c] = MiBt[i, c] * (g2 * kact[c] + gamma * cact[c])
        inv = 1.0 / d
        for a in range(p):
            ra = R[i, a] * inv
            for b in range(p):
                small[a, b] += ra * L[i, b]
    return lu_factor(small, piv)


@njit(cache=True, fastmath=True)
def modal_solve(kd, Uc, V, MiBt, B, kact, L, R, dg, small, piv, gamma, r, z):
    """Solve ``(I - gamma J) z = r`` with the factors of :func:`modal_setup`."""
    n = kd.shape[0]
    q = Uc.shape[1]
    p = R.shape[1]
    n_c = B.shape[0]
    w = np.empty(n)
    # w = r_v - gamma A r_x, A = diag(kd) + Uc V^T + MiBt diag(kact) B
    zq = np.zeros(q)
    for j in range(n):
        for k in range(q):
            zq[k] += V[j, k] * r[j]
    bc = np.zeros(n_c)
    for c in range(n_c):
        s = 0.0
        for j in range(n):
            s += B[c, j] * r[j]
        bc[c] = kact[c] * s
    for i in range(n):
        s = kd[i] * r[i]
        for k in range(q):
            s += Uc[i, k] * zq[k]
        for c in range(n_c):
            s += MiBt[i, c] * bc[c]
        w[i] = (r[n + i] - gamma * s) / dg[i]
    if p > 0:
        t = np.zeros(p)
        for i in range(n):
            for a in range(p):
                t[a] += R[i, a] * w[i]
        lu_solve(small, piv, t)
        for i in range(n):
            s = 0.0
            for a in range(p):
                s += L[i, a] * t[a]
            w[i] -= s / dg[i]
    for i in range(n):
        z[n + i] = w[i]
        z[i] = r[i] + gamma * w[i]
