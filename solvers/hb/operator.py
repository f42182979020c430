"""The linear periodic (LTV) part of the harmonic-balance residual and its structured solve.

For ``M x'' + C x' + K(tau) x = F(tau)`` with ``x = sum_k X_k e^{i k theta}``,
``theta = Omega t``, ``Omega = omega / nu`` and ``tau = nu theta``, the harmonic-balance
equations are, for ``k = -H..H``,

.. math::

    \\left(-(k\\Omega)^2 M + i k\\Omega C\\right) X_k
    + \\sum_{h} K_h X_{k - \\nu h} = F_{k/\\nu},

with ``K_h`` the Fourier coefficients of ``K(tau)`` and ``F_{k/nu}`` zero unless ``nu | k``.
The stiffness enters as a convolution: in the harmonic index the operator is block-Toeplitz
plus block-diagonal, and **block-banded** with half-bandwidth ``nu * p`` where ``p`` is the
highest harmonic of ``K``. Harmonics in different residue classes ``k mod nu`` never couple,
so each class is solved on its own with half-bandwidth ``p`` blocks.

The matrix-free product (:meth:`LTVOperator.apply`) forms the stiffness part in the time domain
for ``p >= 3`` (``K(tau_j) x(tau_j)`` on ``T >= 2H + nu p + 1`` points between an inverse FFT
and an FFT: exact, no product harmonic aliases onto ``|k| <= H``), at ``T n^2`` real
multiply-adds against ``(2H+1)(2p+1) n^2`` complex ones for the convolution of the harmonics.

Solvers (:meth:`LTVOperator.solve`):

* ``"banded"``: LAPACK banded LU with partial pivoting (``scipy.linalg.solve_banded``) per
  residue class: exact, cost ``O((2H+1) n^3 p^2)``;
* ``"gmres"``: matrix-free GMRES (:func:`solvers.gmres.gmres`, compiled Arnoldi steps),
  preconditioned by the pencil inverse or the exact inverse of the block diagonal
  ``-(k Omega)^2 M + i k Omega C + K_0``; falls back to ``"banded"`` if it stalls;
* ``"dense"``: ``numpy.linalg.solve`` on the assembled matrix (reference only).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla
import scipy.fft as sfft
from numba import njit

from ..errors import SolverError
from ..gmres import gmres
from .basis import HarmonicBasis

_ZERO_HARMONIC = 1e-14   # relative size under which a stiffness harmonic is treated as absent
#: GMRES restart length: the strongly modulated stiffness of multi-mesh models (planetary sets)
#: needs ~100 products; restarting every 40 discards the Krylov space and costs 20-30 % more
#: time there (benchmarks/planetary.py). Solves converging within 40 products are unchanged.
_RESTART = 200
_MAX_PRODUCTS = 400      # GMRES products before the banded fallback (10 restarts of 40 before)
#: Highest stiffness harmonic from which :meth:`LTVOperator.apply` multiplies by ``K(tau)`` in
#: the time domain (FFT) instead of convolving the harmonics: below it the convolution's few
#: shifted products are cheaper than two FFTs.
_TIME_DOMAIN_MIN_P = 3


class StiffnessHarmonics(tuple):
    """``(p, K_h, F)`` of :func:`stiffness_and_forcing_harmonics`, with a cache of ``K(tau)`` on
    the time-domain product's grid (:meth:`LTVOperator.stiffness_on_grid`), so that the
    operators of a sweep that share the harmonics share the grid too."""

    def __new__(cls, p, Kh, F):
        out = super().__new__(cls, (p, Kh, F))
        out.grid_cache = {}
        return out


def stiffness_and_forcing_harmonics(system, basis: HarmonicBasis):
    """``(p, K_h, F)``: the stiffness harmonics that couple inside the truncation (exact zeros at
    the top trimmed), shape (2p+1, n, n), and the forcing in the complex layout (2H+1, n)
    (a :class:`StiffnessHarmonics`)."""
    H, nu = basis.H, basis.nu
    hmax = (system.K_samples.shape[0] - 1) // 2
    p = min(hmax, (2 * H) // nu)
    Kh = system.K_fourier(p)
    scale = max(np.abs(system.K_samples).max(), np.finfo(float).tiny)
    while p > 0 and np.abs(Kh[0]).max() <= _ZERO_HARMONIC * scale \
            and np.abs(Kh[-1]).max() <= _ZERO_HARMONIC * scale:
        Kh = Kh[1:-1]
        p -= 1
    hF = (system.F_samples.shape[0] - 1) // 2
    qF = min(hF, H // nu)
    Fh = system.F_fourier(qF)
    Fc = np.zeros((2 * H + 1, basis.n), dtype=complex)
    for h in range(-qF, qF + 1):
        Fc[H + nu * h] = Fh[qF + h]
    return StiffnessHarmonics(p, Kh, Fc)


@njit(cache=True, fastmath=True)
def _stiffness_times(Kt, x, y):
    """``y_j = K_j x_j`` for real ``Kt`` (T, n, n) and complex ``x``, ``y`` (T, n) (compiled:
    a stacked ``numpy.matmul`` of these small blocks ran at a quarter of the speed)."""
    T, n = x.shape
    a = np.empty(n)
    b = np.empty(n)
    for t in range(T):
        for j in range(n):
            a[j] = x[t, j].real
            b[j] = x[t, j].imag
        for i in range(n):
            sr = 0.0
            si = 0.0
            for j in range(n):
                k = Kt[t, i, j]
                sr += k * a[j]
                si += k * b[j]
            y[t, i] = complex(sr, si)


class LTVOperator:
    """Complex block operator of the linear part at one frequency.

    Parameters
    ----------
    system : PeriodicSystem
        Supplies ``M, C, K(tau), F(tau), omega``; ``system.nonlinear`` is ignored here.
    basis : HarmonicBasis
        Harmonic truncation (``n`` must equal ``system.n``).
    harmonics : tuple, optional
        ``stiffness_and_forcing_harmonics(system, basis)`` computed beforehand (reused in sweeps
        where only ``omega`` changes).
    """

    def __init__(self, system, basis: HarmonicBasis, harmonics=None):
        if basis.n != system.n:
            raise ValueError(f"basis.n = {basis.n} but system.n = {system.n}")
        self.basis = basis
        self.omega = float(system.omega)
        H, nu = basis.H, basis.nu
        Om = basis.solution_frequency(self.omega)
        k = basis.k.astype(float)
        self._M, self._C = system.M, system.C
        self.s = 1j * k * Om                  # Laplace variable of each harmonic
        self._D = None
        if harmonics is None:
            harmonics = stiffness_and_forcing_harmonics(system, basis)
        self.p, self.Kh, self.F = harmonics
        self._grid_cache = getattr(harmonics, "grid_cache", None)
        p = self.p
        n = basis.n
        self._KcatT = None     # all K_h side by side (the harmonic-domain product)
        self._Kt = None        # K(tau) on the product grid (the time-domain product)
        # the stiffness product in the time domain where it is cheaper: T n^2 real
        # multiply-adds on T >= 2H + nu p + 1 points (exact: no product harmonic aliases onto
        # |k| <= H) against (2H+1)(2p+1) n^2 complex ones of the harmonic-domain convolution
        self._grid = sfft.next_fast_len(2 * H + nu * p + 1)
        self._time_domain = p >= _TIME_DOMAIN_MIN_P

    @property
    def D(self) -> np.ndarray:
        """Dynamic-stiffness blocks ``s_k^2 M + s_k C``, shape (2H+1, n, n) complex."""
        if self._D is None:
            s = self.s[:, None, None]
            self._D = s ** 2 * self._M + s * self._C
        return self._D

    # ------------------------------------------------------------------ products
    def apply(self, X: np.ndarray) -> np.ndarray:
        """``A X`` for a complex array (2H+1, n)."""
        s = self.s[:, None]
        Y = s * (s * (X @ self._M.T) + X @ self._C.T)
        self._add_convolution(Y, X)
        return Y

    def _add_convolution(self, Y, X):
        if self._time_domain:
            self._add_convolution_time(Y, X)
            return
        H, nu, p = self.basis.H, self.basis.nu, self.p
        L = 2 * H + 1
        n = X.shape[1]
        if self._KcatT is None:
            self._KcatT = np.ascontiguousarray(np.transpose(self.Kh, (2, 0, 1)).reshape(
                n, (2 * p + 1) * n))
        Z = (X @ self._KcatT).reshape(L, 2 * p + 1, n)      # Z[m, p + h] = K_h X_m
        for h in range(-p, p + 1):
            s = nu * h
            if abs(s) >= L:
                continue
            if s >= 0:
                Y[s:] += Z[: L - s, p + h]
            else:
                Y[: L + s] += Z[-s:, p + h]

    def stiffness_on_grid(self) -> np.ndarray:
        """``K(tau_j)`` (real, (T, n, n)) at ``theta_j = 2 pi j / T`` of the time-domain
        product, from the kept harmonics ``K_h`` (``K = sum_h K_h e^{i nu h theta}``)."""
        if self._Kt is None:
            T, nu, p = self._grid, self.basis.nu, self.p
            cache = self._grid_cache
            key = (T, nu)
            if cache is not None and key in cache:
                self._Kt = cache[key]
                return self._Kt
            A = np.zeros((T,) + self.Kh.shape[1:], complex)
            for h in range(-p, p + 1):
                A[(nu * h) % T] = self.Kh[p + h]
            self._Kt = np.ascontiguousarray((T * sfft.ifft(A, axis=0)).real)
            if cache is not None:
                cache[key] = self._Kt
        return self._Kt

    def _add_convolution_time(self, Y, X):
        """``Y_k += sum_h K_h X_{k - nu h}`` through the time domain: ``x(theta_j)`` by an
        inverse FFT of the zero-padded harmonics, ``K(theta_j) x(theta_j)`` point by point,
        and the harmonics ``|k| <= H`` of the product by an FFT (exact on ``T`` points)."""
        H, T = self.basis.H, self._grid
        L, n = X.shape
        Kt = self.stiffness_on_grid()
        Xp = np.zeros((T, n), complex)
        Xp[:H + 1] = X[H:]
        Xp[T - H:] = X[:H]
        x = sfft.ifft(Xp, axis=0)                           # x_j / T
        y = np.empty_like(x)
        _stiffness_times(Kt, x, y)
        Yf = sfft.fft(y, axis=0)
        Y[H:] += Yf[:H + 1]
        Y[:H] += Yf[T - H:]

    def apply_domega(self, X: np.ndarray) -> np.ndarray:
        """``(dA/d omega) X``: only the dynamic-stiffness blocks depend on ``omega``."""
        b = self.basis
        ds = (1j * b.k.astype(float) / b.nu)[:, None]     # d s_k / d omega
        s = self.s[:, None]
        return ds * (2.0 * s * (X @ self._M.T) + X @ self._C.T)

    def dense(self) -> np.ndarray:
        """Assembled operator, shape (2H+1, n, 2H+1, n) complex."""
        H, n, nu, p = self.basis.H, self.basis.n, self.basis.nu, self.p
        L = 2 * H + 1
        A = np.zeros((L, n, L, n), dtype=complex)
        idx = np.arange(L)
        A[idx, :, idx, :] = self.D
        for h in range(-p, p + 1):
            s = nu * h
            rows = idx[(idx - s >= 0) & (idx - s < L)]
            A[rows, :, rows - s, :] += self.Kh[p + h]
        return A

    # ------------------------------------------------------------------ solves
    def solve(self, rhs: np.ndarray | None = None, method: str = "banded",
              rtol: float = 1e-12, pencil: "PencilInverse | None" = None,
              x0: np.ndarray | None = None) -> np.ndarray:
        """Solve ``A X = rhs`` (default: the forcing). Returns ``X`` (2H+1, n) complex.

        Parameters
        ----------
        rhs : (2H+1, n) complex array, optional
        method : {"banded", "gmres", "dense"}
        rtol : float
            Relative residual target of ``"gmres"``.
        pencil : PencilInverse, optional
            ``"gmres"`` preconditioner built once for ``(M, C, <K>)`` (reused across frequencies);
            default: the block inverses, computed here.
        x0 : (2H+1, n) complex array, optional
            ``"gmres"`` starting guess (e.g. the previous point of a sweep).

        Raises
        ------
        SolverError
            If the operator is singular at this frequency.
        """
        rhs = self.F if rhs is None else np.asarray(rhs, dtype=complex)
        if method == "dense":
            N = self.basis.size
            try:
                return np.linalg.solve(self.dense().reshape(N, N), rhs.reshape(-1)).reshape(rhs.shape)
            except np.linalg.LinAlgError as exc:
                raise SolverError(f"harmonic balance at omega = {self.omega:.9g}: "
                                  f"dense operator singular ({exc})") from None
        if method == "banded":
            return self._solve_banded(rhs)
        if method == "gmres":
            X, ok = self._solve_gmres(rhs, rtol, pencil, x0)
            return X if ok else self._solve_banded(rhs)
        raise ValueError(f"method = {method!r}: expected 'banded', 'gmres' or 'dense'")

    def _classes(self):
        H, nu = self.basis.H, self.basis.nu
        k = self.basis.k
        return [np.nonzero(np.mod(k, nu) == r)[0] for r in range(nu)]

    def banded_class(self, rows: np.ndarray) -> tuple[np.ndarray, int]:
        """LAPACK band storage of the operator restricted to one residue class.

        Returns ``(ab, l)`` with ``l = u`` the scalar half-bandwidth.
        """
        n, p = self.basis.n, self.p
        m = len(rows)
        pb = min(p, m - 1)
        u = pb * n + n - 1
        ab = np.zeros((2 * u + 1, m * n), dtype=complex)
        a = np.arange(n)
        diff = a[:, None] - a[None, :]
        for d in range(-pb, pb + 1):
            J = np.arange(max(0, -d), min(m, m - d))
            ridx = (u + d * n + diff)[None, :, :]
            cidx = J[:, None, None] * n + a[None, None, :]
            if d == 0:
                ab[ridx, cidx] = self.D[rows[J]] + self.Kh[self.p][None]
            else:
                ab[ridx, cidx] = self.Kh[self.p + d][None]
        return ab, u

    def _solve_banded(self, rhs):
        X = np.zeros_like(rhs, dtype=complex)
        for rows in self._classes():
            b = rhs[rows]
            if not np.any(b):
                continue
            ab, u = self.banded_class(rows)
            try:
                sol = sla.solve_banded((u, u), ab, b.reshape(-1), overwrite_ab=True,
                                       check_finite=False)
            except np.linalg.LinAlgError as exc:
                raise SolverError(f"harmonic balance at omega = {self.omega:.9g}: "
                                  f"banded operator singular ({exc})") from None
            X[rows] = sol.reshape(len(rows), -1)
        return X

    def block_diagonal_inverse(self) -> np.ndarray:
        """Inverses of ``D_k + K_0``, shape (2H+1, n, n) (conjugate pairs computed once)."""
        H = self.basis.H
        blocks = self.D[H:] + self.Kh[self.p][None]
        try:
            inv_pos = np.linalg.inv(blocks)
        except np.linalg.LinAlgError:
            raise SolverError(f"harmonic balance at omega = {self.omega:.9g}: a diagonal block "
                              "-(k Omega)^2 M + i k Omega C + K_0 is singular") from None
        return np.concatenate([np.conj(inv_pos[:0:-1]), inv_pos], axis=0)

    def _solve_gmres(self, rhs, rtol, pencil=None, x0=None):
        shape = rhs.shape
        N = rhs.size
        if pencil is not None:
            s_k = self.s

            def precond(v):
                return pencil.apply(s_k, v.reshape(shape)).reshape(-1)
        else:
            try:
                Pinv = self.block_diagonal_inverse()
            except SolverError:
                return None, False

            def precond(v):
                return np.matmul(Pinv, v.reshape(shape)[:, :, None]).reshape(-1)

        def matvec(v):
            return self.apply(v.reshape(shape)).reshape(-1)

        b = rhs.reshape(-1)
        start = precond(b) if x0 is None else np.asarray(x0, dtype=complex).reshape(-1)
        x, res, _ = gmres(matvec, b, precond, x0=start, rtol=rtol, restart=min(N, _RESTART),
                          max_products=_MAX_PRODUCTS)
        if not np.isfinite(res) or res > 10 * rtol or not np.all(np.isfinite(x)):
            return None, False
        return x.reshape(shape), True


class PencilInverse:
    """``(K_0 + s C + s^2 M)^{-1}`` for many ``s`` from one eigendecomposition.

    With the companion matrix ``A = [[0, I], [-M^{-1} K_0, -M^{-1} C]] = V diag(lam) V^{-1}``,

    .. math:: (K_0 + sC + s^2 M)^{-1} = [I\\;0]\\, V (s - \\Lambda)^{-1} V^{-1} [0; M^{-1}],

    so every harmonic of every frequency of a sweep costs two ``n x 2n`` products. Used as the
    GMRES preconditioner (GMRES corrects any inaccuracy of it).

    Parameters
    ----------
    M, C, K0 : (n, n) arrays
    cond_max : float
        Largest accepted condition number of ``V``.

    Raises
    ------
    SolverError
        If ``A`` is (nearly) defective -- e.g. an undamped rigid-body mode -- so ``V`` is
        ill-conditioned; use the block inverses then.
    """

    def __init__(self, M, C, K0, cond_max: float = 1e8):
        M, C, K0 = (np.asarray(a, dtype=float) for a in (M, C, K0))
        n = M.shape[0]
        Minv = np.linalg.inv(M)
        A = np.zeros((2 * n, 2 * n))
        A[:n, n:] = np.eye(n)
        A[n:, :n] = -Minv @ K0
        A[n:, n:] = -Minv @ C
        lam, V = sla.eig(A)
        cond = np.linalg.cond(V)
        if not np.isfinite(cond) or cond > cond_max:
            raise SolverError(f"pencil preconditioner: eigenvector matrix condition {cond:.2e} "
                              f"> {cond_max:.1e} (defective (K0, C, M) pencil)")
        self.M, self.C, self.K0 = M, C, K0
        self.lam = lam
        self.W = np.ascontiguousarray(V[:n, :].T)                         # (2n, n): X -> ...
        self.U = np.ascontiguousarray((np.linalg.inv(V)[:, n:] @ Minv).T)  # (n, 2n)

    def matches(self, system) -> bool:
        """Whether ``system`` has this ``M``, ``C`` and mean stiffness."""
        return (np.array_equal(system.M, self.M) and np.array_equal(system.C, self.C)
                and np.allclose(system.K_mean(), self.K0, rtol=1e-14, atol=0.0))

    def apply(self, s: np.ndarray, X: np.ndarray) -> np.ndarray:
        """Rows ``(K0 + s_k C + s_k^2 M)^{-1} X_k`` for ``s`` (L,) and ``X`` (L, n)."""
        Y = X @ self.U
        Y /= s[:, None] - self.lam[None, :]
        return Y @ self.W
