"""Restarted GMRES (Saad & Schultz 1986; Saad, *Iterative Methods for Sparse Linear Systems*,
2nd ed., alg. 6.9 and 9.5), right-preconditioned, with its inner loop compiled.

One Arnoldi step (:func:`arnoldi_step`) orthogonalises the new Krylov vector against the basis
by classical Gram-Schmidt twice (CGS2, "twice is enough": Giraud, Langou & Rozloznik 2005),
stores the Hessenberg column and reduces it by Givens rotations, so the least-squares residual
``|g_{j+1}|`` is known after every product. The same compiled step serves two drivers:

* :func:`gmres` -- any operator given as Python callables (``matvec``, ``precond``), real or
  complex: the products run in NumPy (the periodic harmonic balance,
  :meth:`solvers.hb.operator.LTVOperator.solve`); only the Gram-Schmidt, the rotations and the
  triangular solve are compiled, which removes the per-iteration overhead of an interpreted
  loop (:func:`scipy.sparse.linalg.gmres` spent ~1.5 ms per iteration in Python at a restart
  of 200 against a ~0.3 ms product);
* :func:`block_jacobi_gmres` -- fully compiled, for a real CSR matrix with a block-Jacobi
  preconditioner (the quasi-periodic harmonic balance, :func:`solvers.qphb.solve.solve_qp_ltv`,
  whose products cost ~0.1 ms).

Right preconditioning (``A P u = r_0``, ``x = x_0 + P u``) keeps the residual that GMRES
minimises the true one, so the stopping test ``|b - A x| <= rtol |b|`` is the caller's. The
preconditioned vectors ``P v_j`` are kept (flexible GMRES storage, Saad 1993), so the update
needs no further preconditioner application. Plain float64 or complex128 arrays.
"""

from __future__ import annotations

import numpy as np
from numba import njit


# ----------------------------------------------------------------------------- the compiled step
@njit(cache=True)
def arnoldi_step(V, Hm, cs, sn, g, j, w):
    """Arnoldi step ``j`` for the new vector ``w = A P v_j`` (overwritten).

    CGS2 against ``V[:j+1]`` into column ``j`` of ``Hm``, ``V[j+1] = w / |w|``, the earlier
    rotations and a new one on that column, ``g`` updated. The rotation of ``(a, b)`` is
    ``[[conj(c), conj(s)], [-s, c]]`` with ``c = a / r``, ``s = b / r``,
    ``r = sqrt(|a|^2 + |b|^2)`` (for real arrays the usual ``[[c, s], [-s, c]]``).

    Returns
    -------
    float
        The least-squares residual ``|g[j+1]|`` (-1.0 on a breakdown: a zero column).
    """
    Vj = V[:j + 1]
    for _ in range(2):                                   # CGS2
        h = np.conj(np.dot(Vj, np.conj(w)))
        w -= np.dot(h, Vj)
        for i in range(j + 1):
            Hm[i, j] += h[i]
    hn = np.sqrt(np.sum((w * np.conj(w)).real))
    Hm[j + 1, j] = hn
    if hn > 0.0:
        V[j + 1] = w / hn
    for i in range(j):                                   # earlier rotations on the new column
        t = np.conj(cs[i]) * Hm[i, j] + np.conj(sn[i]) * Hm[i + 1, j]
        Hm[i + 1, j] = -sn[i] * Hm[i, j] + cs[i] * Hm[i + 1, j]
        Hm[i, j] = t
    a = Hm[j, j]
    den = np.sqrt(abs(a) ** 2 + hn * hn)
    if den == 0.0:
        return -1.0
    cs[j] = a / den
    sn[j] = hn / den
    Hm[j, j] = den
    Hm[j + 1, j] = 0.0
    g[j + 1] = -sn[j] * g[j]
    g[j] = np.conj(cs[j]) * g[j]
    return abs(g[j + 1])


@njit(cache=True)
def least_squares_update(Hm, g, Z, k, x):
    """``x += Z[:k]^T y`` with ``y`` the solution of the ``k x k`` triangle ``Hm y = g``."""
    y = np.zeros(k, dtype=Hm.dtype)
    for i in range(k - 1, -1, -1):
        s = g[i]
        for q in range(i + 1, k):
            s -= Hm[i, q] * y[q]
        y[i] = s / Hm[i, i]
    x += np.dot(y, Z[:k])


# ----------------------------------------------------------------------------- Python operators
def gmres(matvec, b, precond=None, x0=None, rtol: float = 1e-12, restart: int = 200,
          max_products: int = 400):
    """``(x, residual, products)``: restarted, right-preconditioned GMRES on ``A x = b``.

    Parameters
    ----------
    matvec : callable
        ``v -> A v`` on flat arrays of ``b``'s dtype.
    b : (N,) float or complex array
    precond : callable, optional
        ``v -> P v``, an approximate inverse of ``A`` (identity if omitted).
    x0 : (N,) array, optional
        Starting guess (zero if omitted).
    rtol : float
        Stop when ``|b - A x| <= rtol |b|`` (the least-squares estimate, confirmed by the true
        residual at the end of each cycle).
    restart : int
        Krylov dimension before a restart.
    max_products : int
        Arnoldi steps in all (the residual products of the restarts not counted).

    Returns
    -------
    x : (N,) array
    residual : float
        True relative residual ``|b - A x| / |b|`` (inf on a breakdown or non-finite iterate).
    products : int
        Arnoldi steps taken.
    """
    b = np.ascontiguousarray(b)
    dtype = np.result_type(b.dtype, np.float64)
    b = b.astype(dtype, copy=False)
    N = b.size
    bn = float(np.linalg.norm(b)) or 1.0
    restart = max(1, min(int(restart), N))
    if x0 is None:
        x = np.zeros(N, dtype)
        r = b.copy()
    else:
        x = np.array(x0, dtype=dtype).reshape(-1)
        r = b - matvec(x)
    V = np.empty((restart + 1, N), dtype)
    Z = np.empty((restart, N), dtype)
    Hm = np.zeros((restart + 1, restart), dtype)
    cs, sn = np.zeros(restart, dtype), np.zeros(restart, dtype)
    g = np.zeros(restart + 1, dtype)
    its = 0
    while True:
        beta = float(np.linalg.norm(r))
        if not np.isfinite(beta):
            return x, np.inf, its
        if beta <= rtol * bn or its >= max_products:
            return x, beta / bn, its
        Hm[:] = 0.0
        g[:] = 0.0
        g[0] = beta
        V[0] = r / beta
        k = 0
        for j in range(min(restart, max_products - its)):
            Z[j] = V[j] if precond is None else precond(V[j])
            w = np.array(matvec(Z[j]), dtype=dtype).reshape(-1)
            est = arnoldi_step(V, Hm, cs, sn, g, j, w)
            its += 1
            k = j + 1
            if est < 0.0:
                return x, np.inf, its
            if est <= rtol * bn:                # (a happy breakdown gives est = 0)
                break
        least_squares_update(Hm, g, Z, k, x)
        r = b - matvec(x)


# ----------------------------------------------------------------------------- compiled CSR driver
@njit(cache=True)
def _csr_matvec(indptr, indices, data, x, out):
    for i in range(out.size):
        s = 0.0
        for p in range(indptr[i], indptr[i + 1]):
            s += data[p] * x[indices[p]]
        out[i] = s


@njit(cache=True)
def _block_apply(Pinv, n, v, out):
    nb = Pinv.shape[1]
    for i in range(n):
        s = 0.0
        for j in range(n):
            s += Pinv[0, i, j] * v[j]
        out[i] = s
    for k in range(1, Pinv.shape[0]):
        a = n + (k - 1) * nb
        for i in range(nb):
            s = 0.0
            for j in range(nb):
                s += Pinv[k, i, j] * v[a + j]
            out[a + i] = s


@njit(cache=True)
def _norm(v):
    s = 0.0
    for i in range(v.size):
        s += v[i] * v[i]
    return np.sqrt(s)


@njit(cache=True)
def block_jacobi_gmres(indptr, indices, data, Pinv, n, b, rtol, restart, cycles):
    """``(x, residual, iterations)`` of ``A x = b`` (``A`` in CSR ``indptr, indices, data``)
    by restarted GMRES(``restart``), at most ``cycles`` restarts, right-preconditioned by block
    inverses: the mean line's ``n x n`` block (stored padded in ``Pinv[0]``) and each other
    line's ``2n x 2n`` cos/sin block ``Pinv[k]`` (the real harmonic-balance layout of
    :mod:`solvers.qphb.basis`); stops when the residual estimate is below ``rtol |b|``.
    ``residual`` is the true relative residual (inf on a breakdown). Plain float64 arrays."""
    N = b.size
    bn = _norm(b)
    if bn == 0.0:
        bn = 1.0
    x = np.zeros(N)
    r = b.copy()
    w = np.empty(N)
    V = np.empty((restart + 1, N))
    Z = np.empty((restart, N))
    Hm = np.zeros((restart + 1, restart))
    cs = np.zeros(restart)
    sn = np.zeros(restart)
    g = np.zeros(restart + 1)
    its = 0
    for _ in range(cycles):
        beta = _norm(r)
        if beta <= rtol * bn:
            break
        Hm[:, :] = 0.0
        g[:] = 0.0
        g[0] = beta
        for i in range(N):
            V[0, i] = r[i] / beta
        k = 0
        for j in range(restart):
            _block_apply(Pinv, n, V[j], Z[j])
            _csr_matvec(indptr, indices, data, Z[j], w)
            est = arnoldi_step(V, Hm, cs, sn, g, j, w)
            its += 1
            k = j + 1
            if est < 0.0:
                return x, np.inf, its
            if est <= rtol * bn:                # (a happy breakdown gives est = 0)
                break
        least_squares_update(Hm, g, Z, k, x)
        _csr_matvec(indptr, indices, data, x, w)
        for q in range(N):
            r[q] = b[q] - w[q]
    res = _norm(r) / bn
    if not np.isfinite(res):
        res = np.inf
    return x, res, its
