"""CVODE's callbacks for modal models, each one compiled call on the model packed in two flat
buffers.

A numba call from Python pays for the type check of every argument: the modal right-hand
side as one kernel of its arrays (before the pack) took 19 arguments and spent about 7 us of
each call on them (1.7 us on its work, 43 modes), and CVODE calls it, the preconditioner
solve and the root function some five times per step. Here the model's arrays, the
preconditioner's factors and the scratch space lie in one float64 buffer ``F`` and one
int64 buffer ``I`` (sizes, offsets, orders, pivots, the springs' modes and call counters, see
:class:`ModalPack`), and each callback is one call of five or six arguments that unpacks
views and runs the kernels of :mod:`solvers.ode.rhs_kernels` and
:mod:`solvers.ode.schur_kernels`, with no allocation.

Low-rank stiffness with a diagonal core: when every layer of the core ``Kc[m]`` (r x r) of
the periodic stiffness ``U (sum_m w_m Kc[m]) V^T`` is diagonal to ``DIAGONAL_CORE_TOL``
(a line mesh: one rank-one term per slice, 30 slices on assembly III), the core at a phase
costs ``2 H r`` instead of ``2 H r^2`` and its product ``n r`` less; the off-diagonal
entries left out are round-off of the factorisation (assembly III: 7e-13 of the largest
entry at 91 modes), as for the modal matrices (``MODAL_RHS_TOL`` in
:mod:`solvers.ode.backend_cvode`). A NumPy check against the unpacked kernels is in
``tests/test_ode_kernels.py``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from solvers.ode import rhs_kernels as rk
from solvers.ode import schur_kernels as sk
from solvers.ode.newmark_kernels import lu_solve

#: Largest off-diagonal entry of the low-rank core layers, relative to the largest entry, for
#: the diagonal-core kernels (the same bound as the modal right-hand side's, see above).
DIAGONAL_CORE_TOL = 1e-10

# int header: sizes and flags
_N, _R, _Q, _NC, _NM, _NKO, _NFO, _NT, _P, _DIAG, _FROZEN, _NEXIT = range(12)
# call counters (right-hand side, Jacobian refresh, root, preconditioner solve)
_CNT = 12
CNT_RHS, CNT_JAC, CNT_ROOT, CNT_PSOLVE = range(4)
# float scalars
_OMEGA, _TAU0, _MAXNORM, _CACHE_TAU = range(4)
# float array slots
(_KD, _CD, _MIU, _KC, _V, _MIF, _B, _MIBT, _S, _CL, _CORE, _UC, _KACT, _CACT, _DG, _L, _RR,
 _SMALL, _WK, _WF, _ACC, _ZQ, _F, _KK, _NSLOT) = range(25)
# int array slots (after the float offsets)
_KO, _FO, _PIV, _MODE, _NISLOT = range(5)
_OFF = _CNT + 4                       # float offsets start here
_IOFF = _OFF + _NSLOT                 # int offsets start here
_IHDR = _IOFF + _NISLOT


def diagonal_core(Kc, tol=DIAGONAL_CORE_TOL) -> bool:
    """Whether every layer of the low-rank core is square and diagonal to ``tol`` (relative to
    the largest entry)."""
    if Kc.ndim != 3 or Kc.shape[0] == 0 or Kc.shape[1] != Kc.shape[2]:
        return False
    big = float(np.max(np.abs(Kc)))
    if big == 0.0:
        return True
    off = Kc * (1.0 - np.eye(Kc.shape[1]))[None]
    return bool(np.max(np.abs(off)) <= tol * big)


class ModalPack:
    """The packed buffers of a modal model for the callbacks below.

    Parameters: the model's kernel arrays (``k_orders``, the mean modal stiffness and damping
    diagonals ``kd``, ``cd``, the low-rank factors ``MiU``, ``Kc``, ``V``, the force stack
    ``f_orders``, ``MiF``, the springs ``B``, ``MiBt``, ``S``, ``clearance``), the phase
    ``tau = omega t + tau0``, the initial spring modes, ``frozen`` (event-driven modes),
    ``n_exit`` (exit root functions, 0 or 2 n_c) and ``max_norm`` (blow-up root). ``mode`` is a
    view into ``I``: switching it in place switches the kernels' modes.
    """

    def __init__(self, k_orders, kd, cd, MiU, Kc, V, f_orders, MiF, B, MiBt, S, clearance,
                 omega, tau0, modes, frozen, n_exit, max_norm):
        n = kd.shape[0]
        nm = Kc.shape[0]
        r, q = (Kc.shape[1], Kc.shape[2]) if nm else (0, 0)
        nc = B.shape[0]
        diag = nm > 0 and diagonal_core(Kc)
        self.diagonal_core = diag
        p = q + nc
        kc = np.ascontiguousarray([np.diag(k) for k in Kc]) if diag else Kc
        core_size = r if diag else r * q
        floats = [kd, cd, MiU, kc, V, MiF, B, MiBt, S, clearance, np.zeros(core_size),
                  np.zeros(n * q), np.zeros(nc), np.zeros(nc), np.zeros(n), np.zeros(n * p),
                  np.concatenate([V, _bt(B, n)], axis=1), np.zeros(p * p),
                  np.zeros(1 + 2 * len(k_orders)), np.zeros(1 + 2 * len(f_orders)),
                  np.zeros(n), np.zeros(q + r),
                  np.zeros(nc), np.zeros(3 * nc)]
        ints = [np.asarray(k_orders, dtype=np.int64), np.asarray(f_orders, dtype=np.int64),
                np.zeros(p, dtype=np.int64), np.asarray(modes, dtype=np.int64)]
        assert len(floats) == _NSLOT and len(ints) == _NISLOT
        offs, o = [], 4
        for a in floats:
            offs.append(o)
            o += np.asarray(a).size
        F = np.zeros(o)
        F[_OMEGA], F[_TAU0], F[_MAXNORM], F[_CACHE_TAU] = omega, tau0, max_norm, -1e300
        for off, a in zip(offs, floats):
            a = np.asarray(a, dtype=float).ravel()
            F[off:off + a.size] = a
        ioffs, io = [], _IHDR
        for a in ints:
            ioffs.append(io)
            io += a.size
        I = np.zeros(io, dtype=np.int64)
        I[:_CNT] = [n, r, q, nc, nm, len(k_orders), len(f_orders), S.shape[1], p, int(diag),
                    int(bool(frozen)), int(n_exit)]
        I[_OFF:_OFF + _NSLOT] = offs
        I[_IOFF:_IOFF + _NISLOT] = ioffs
        for off, a in zip(ioffs, ints):
            I[off:off + a.size] = a
        self.F, self.I = F, I
        self.mode = I[ioffs[_MODE]:ioffs[_MODE] + nc]

    def counts(self):
        """``(n_rhs, n_jac, n_root, n_psolve)`` so far."""
        return tuple(int(c) for c in self.I[_CNT:_CNT + 4])


def _bt(B, n):
    """``B^T`` (n, n_c) as a contiguous array (the springs' rows as columns)."""
    return np.ascontiguousarray(np.asarray(B, dtype=float).reshape(-1, n).T)


@njit(cache=True)
def _f1(F, I, slot, size):
    o = I[_OFF + slot]
    return F[o:o + size]


@njit(cache=True)
def _f2(F, I, slot, a, b):
    o = I[_OFF + slot]
    return F[o:o + a * b].reshape((a, b))


@njit(cache=True)
def _f3(F, I, slot, a, b, c):
    o = I[_OFF + slot]
    return F[o:o + a * b * c].reshape((a, b, c))


@njit(cache=True)
def _i1(I, slot, size):
    o = I[_IOFF + slot]
    return I[o:o + size]


@njit(cache=True, fastmath=True)
def _update_core(tau, F, I):
    """The core at ``tau`` (kept for the last phase in ``F[_CACHE_TAU]``)."""
    if tau == F[_CACHE_TAU]:
        return
    nm, r, q = I[_NM], I[_R], I[_Q]
    wk = _f1(F, I, _WK, 1 + 2 * I[_NKO])
    rk.phase_weights(tau, _i1(I, _KO, I[_NKO]), wk)
    if I[_DIAG] == 1:
        kc = _f2(F, I, _KC, nm, r)
        core = _f1(F, I, _CORE, r)
        for i in range(r):
            core[i] = 0.0
        for m in range(nm):
            wm = wk[1 + m]
            for i in range(r):
                core[i] += wm * kc[m, i]
    else:
        rk.lowrank_core(wk, _f3(F, I, _KC, nm, r, q), _f2(F, I, _CORE, r, q))
    F[_CACHE_TAU] = tau


@njit(cache=True, fastmath=True)
def modal_rhs(t, y, ydot, F, I):
    """``ydot = f(t, y)``: :func:`~solvers.ode.rhs_kernels.rhs_first_order_cached` with the
    mean stiffness and damping as the diagonals ``kd``, ``cd``, on the packed model (the
    diagonal core in :func:`_update_core`)."""
    I[_CNT + CNT_RHS] += 1
    n, r, q, nc, nm = I[_N], I[_R], I[_Q], I[_NC], I[_NM]
    tau = F[_OMEGA] * t + F[_TAU0]
    x = y[:n]
    v = y[n:]
    a = _f1(F, I, _ACC, n)
    wf = _f1(F, I, _WF, 1 + 2 * I[_NFO])
    rk.phase_weights(tau, _i1(I, _FO, I[_NFO]), wf)
    rk.stack_vector(wf, _f2(F, I, _MIF, 1 + 2 * I[_NFO], n), a)
    if nm > 0:
        _update_core(tau, F, I)
        MiU = _f2(F, I, _MIU, n, r)
        V = _f2(F, I, _V, n, q)
        zq = _f1(F, I, _ZQ, q)
        for k in range(q):
            zq[k] = 0.0
        for j in range(n):
            xj = x[j]
            for k in range(q):
                zq[k] += V[j, k] * xj
        if I[_DIAG] == 1:
            core = _f1(F, I, _CORE, r)
            for k in range(r):
                zq[k] *= core[k]
            for i in range(n):
                s = 0.0
                for k in range(r):
                    s += MiU[i, k] * zq[k]
                a[i] -= s
        else:
            core = _f2(F, I, _CORE, r, q)
            c = _f1(F, I, _ZQ, q + r)[q:]
            for l in range(r):
                s = 0.0
                for k in range(q):
                    s += core[l, k] * zq[k]
                c[l] = s
            for i in range(n):
                s = 0.0
                for l in range(r):
                    s += MiU[i, l] * c[l]
                a[i] -= s
    if nc > 0:
        f = _f1(F, I, _F, nc)
        kk = _f1(F, I, _KK, 3 * nc)
        rk.spring_forces(tau, x, v, _f2(F, I, _B, nc, n), _f3(F, I, _S, 3, I[_NT], nc),
                         _f1(F, I, _CL, nc), _i1(I, _MODE, nc), I[_FROZEN] == 1, f,
                         kk[:nc], kk[nc:2 * nc])
        MiBt = _f2(F, I, _MIBT, n, nc)
        for i in range(n):
            s = 0.0
            for j in range(nc):
                s += MiBt[i, j] * f[j]
            a[i] -= s
    kd = _f1(F, I, _KD, n)
    cd = _f1(F, I, _CD, n)
    for i in range(n):
        ydot[i] = v[i]
        ydot[n + i] = a[i] - (kd[i] * x[i] + cd[i] * v[i])


@njit(cache=True, fastmath=True)
def modal_root(t, y, g, F, I):
    """CVODE's root functions (:func:`~solvers.ode.rhs_kernels.root_functions`)."""
    I[_CNT + CNT_ROOT] += 1
    n, nc = I[_N], I[_NC]
    rk.root_functions(F[_OMEGA] * t + F[_TAU0], y, _f2(F, I, _B, nc, n),
                      _f3(F, I, _S, 3, I[_NT], nc), _f1(F, I, _CL, nc), _i1(I, _MODE, nc),
                      I[_NEXIT], F[_MAXNORM], g)


@njit(cache=True, fastmath=True)
def modal_psetup(t, y, jok, gamma, F, I):
    """Preconditioner setup (:func:`~solvers.ode.schur_kernels.modal_jacobian` unless
    ``jok``, then :func:`~solvers.ode.schur_kernels.modal_setup`): 0, or 1 if a pivot
    vanished (recoverable: CVODE retries with a smaller step)."""
    n, r, q, nc, nm, p = I[_N], I[_R], I[_Q], I[_NC], I[_NM], I[_P]
    Uc = _f2(F, I, _UC, n, q)
    kact = _f1(F, I, _KACT, nc)
    cact = _f1(F, I, _CACT, nc)
    if not jok:
        I[_CNT + CNT_JAC] += 1
        tau = F[_OMEGA] * t + F[_TAU0]
        if nm > 0:
            _update_core(tau, F, I)
            MiU = _f2(F, I, _MIU, n, r)
            if I[_DIAG] == 1:
                core = _f1(F, I, _CORE, r)
                for i in range(n):
                    for k in range(q):
                        Uc[i, k] = MiU[i, k] * core[k]
            else:
                sk.jacobian_columns(MiU, _f2(F, I, _CORE, r, q), Uc)
        if nc > 0:
            f = _f1(F, I, _F, nc)
            rk.spring_forces(tau, y[:n], y[n:], _f2(F, I, _B, nc, n),
                             _f3(F, I, _S, 3, I[_NT], nc), _f1(F, I, _CL, nc),
                             _i1(I, _MODE, nc), I[_FROZEN] == 1, f, kact, cact)
    ok = sk.modal_setup(_f1(F, I, _KD, n), _f1(F, I, _CD, n), Uc, _f2(F, I, _MIBT, n, nc),
                        _f2(F, I, _RR, n, p), kact, cact, gamma, _f1(F, I, _DG, n),
                        _f2(F, I, _L, n, p), _f2(F, I, _SMALL, p, p), _i1(I, _PIV, p))
    return 0 if ok else 1


@njit(cache=True, fastmath=True)
def modal_psolve(r, z, gamma, F, I):
    """Preconditioner solve: :func:`mesh_only_solve` without springs, else
    :func:`~solvers.ode.schur_kernels.modal_solve`."""
    I[_CNT + CNT_PSOLVE] += 1
    n, q, nc, p = I[_N], I[_Q], I[_NC], I[_P]
    if nc == 0:
        mesh_only_solve(_f1(F, I, _KD, n), _f2(F, I, _UC, n, q), _f2(F, I, _V, n, q),
                        _f1(F, I, _DG, n), _f2(F, I, _SMALL, p, p), _i1(I, _PIV, p), gamma,
                        r, z, _f1(F, I, _ACC, n), _f1(F, I, _ZQ, q + I[_R])[:q])
        return
    sk.modal_solve(_f1(F, I, _KD, n), _f2(F, I, _UC, n, q), _f2(F, I, _V, n, q),
                   _f2(F, I, _MIBT, n, nc), _f2(F, I, _B, nc, n), _f1(F, I, _KACT, nc),
                   _f2(F, I, _L, n, p), _f2(F, I, _RR, n, p), _f1(F, I, _DG, n),
                   _f2(F, I, _SMALL, p, p), _i1(I, _PIV, p), gamma, r, z)


@njit(cache=True, fastmath=True)
def mesh_only_solve(kd, Uc, V, dg, small, piv, gamma, r, z, b0, t):
    """``(I - gamma J) z = r`` for a modal model without springs in ``2 n q + q^2``
    operations (half of the general Woodbury solve), with the factors of
    :func:`~solvers.ode.schur_kernels.modal_setup` (``small = K = I + gamma^2 V^T Dg^-1 Uc``).

    With ``A = diag(kd) + Uc V^T`` the velocity block is ``S z_v = Dg b0 - gamma Uc V^T r_x``,
    ``b0 = Dg^-1 (r_v - gamma kd r_x)``, ``S = Dg + gamma^2 Uc V^T``. By the Woodbury identity
    ``S^-1 Dg b0 = b0 - gamma^2 Dg^-1 Uc K^-1 V^T b0``, and ``S Dg^-1 Uc = Uc K`` gives
    ``S^-1 Uc = Dg^-1 Uc K^-1``, so that
    ``z_v = b0 - Dg^-1 Uc K^-1 V^T (gamma^2 b0 + gamma r_x)``: one pass with ``V`` and one with
    ``Uc``. ``b0`` (n) and ``t`` (q) are scratch.
    """
    n = kd.shape[0]
    q = V.shape[1]
    g2 = gamma * gamma
    for k in range(q):
        t[k] = 0.0
    for i in range(n):
        b = (r[n + i] - gamma * kd[i] * r[i]) / dg[i]
        b0[i] = b
        si = g2 * b + gamma * r[i]
        for k in range(q):
            t[k] += V[i, k] * si
    if q > 0:
        lu_solve(small, piv, t)
    for i in range(n):
        s = 0.0
        for k in range(q):
            s += Uc[i, k] * t[k]
        zv = b0[i] - s / dg[i]
        z[n + i] = zv
        z[i] = r[i] + gamma * zv
