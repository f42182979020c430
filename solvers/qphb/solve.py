"""Quasi-periodic harmonic-balance solutions: linear (one preconditioned GMRES solve), nonlinear
(Newton), and the residual of a continuation in a speed scale.

* :func:`solve_qp_ltv` -- ``M x'' + C x' + K(tau) x = F(tau)`` on ``T^d``: one linear solve
  with the operator of :mod:`solvers.qphb.operator` -- GMRES preconditioned by the exact
  inverses of its diagonal blocks (mean stiffness pencil per line), falling back to a sparse LU
  (SuperLU) when GMRES does not reach its tolerance;
* :func:`solve_qp_hb` -- with a nonlinear force: damped Newton (:func:`solvers.hb.solve.newton`)
  on the AFT residual of :mod:`solvers.qphb.aft`;
* :class:`QPHBProblem` -- ``R(z, s)`` with ``omegas = s omegas_ref``, for the pseudo-arclength
  driver :func:`solvers.continuation.continuation` (NLvib style: one residual, the existing
  driver).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Optional

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..errors import SolverError
from ..hb.solve import GUESS_STIFFNESS_SCALES, newton
from ..hb.threads import single_blas_thread
from .aft import qp_aft_terms
from .basis import QPBasis
from ..gmres import block_jacobi_gmres
from .harmonics import HarmonicSet
from .operator import QPOperator


@dataclass
class QPSolution:
    """A quasi-periodic response in multi-frequency harmonic-balance form.

    ``x(t) = Re sum_k X_k exp(i k.omegas t)`` over ``harmonics.indices`` (``k = 0`` first, its
    coefficient real; each other ``k`` stands for the pair ``+-k``, so ``|X_k|`` is the one-sided
    amplitude of the line at ``k.omegas``).

    Attributes
    ----------
    harmonics : HarmonicSet
    coefficients : (m, n) complex
        One-sided ``X_k`` as above.
    omegas : (d,) base angular frequencies [rad/s]
    residual_norm : float
        ``|R| / |F|`` of the projected balance at the solution.
    iterations : int
        Newton iterations (0 for a linear solve).
    outputs : mapping name -> (n_out, n) matrices (from the system)
    basis : QPBasis
    z : (n (2m-1),) real vector of :mod:`solvers.qphb.basis`
    """

    harmonics: HarmonicSet
    coefficients: np.ndarray
    omegas: np.ndarray
    residual_norm: float = 0.0
    iterations: int = 0
    outputs: dict = field(default_factory=dict)
    basis: Optional[QPBasis] = None
    z: Optional[np.ndarray] = None

    @property
    def frequencies(self) -> np.ndarray:
        """Line frequencies ``k . omegas`` [rad/s] (m,) (signed; |.| is the physical one)."""
        return self.harmonics.frequencies(self.omegas)

    def response(self, t, derivative: int = 0) -> np.ndarray:
        """``x(t)`` (or its time derivative) at times ``t``: (n, len(t))."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        w = self.frequencies
        E = np.exp(1j * np.outer(w, t)) * ((1j * w) ** derivative)[:, None]     # (m, T)
        return (self.coefficients.T @ E).real

    def output(self, name: str) -> np.ndarray:
        """One-sided coefficients (m, n_out) of the output ``y = B x`` named ``name``."""
        if name not in self.outputs:
            raise KeyError(f"output {name!r}: available are {sorted(self.outputs)}")
        return self.coefficients @ np.asarray(self.outputs[name]).T

    def amplitudes(self, name: Optional[str] = None) -> np.ndarray:
        """Real one-sided amplitudes (m, n_out) of an output (or of ``x``, (m, n), if None)."""
        Y = self.coefficients if name is None else self.output(name)
        return np.abs(Y)


def _scale(v) -> float:
    s = float(np.linalg.norm(v))
    return s if s > 0 else 1.0


def _as_harmonics(system, harmonics, truncation):
    if isinstance(harmonics, HarmonicSet):
        if harmonics.d != system.d:
            raise ValueError(f"harmonics has d = {harmonics.d}; the system has d = {system.d}")
        return harmonics
    return HarmonicSet(system.d, harmonics, truncation)


def _solution(system, basis, z, res, it):
    return QPSolution(basis.harmonics, basis.one_sided(z), system.omegas.copy(), float(res), it,
                      dict(system.outputs), basis, z)


QP_GMRES_RTOL = 1e-12      # relative residual of the GMRES solve (solve_qp_ltv docstring)
_GMRES_RESTART = 60
_GMRES_CYCLES = 5
METHODS = ("auto", "gmres", "lu")


class QPSolveFallback(RuntimeWarning):
    """GMRES did not reach its tolerance; the point was solved by the sparse LU instead."""


def block_inverses(op: QPOperator, J):
    """The inverses (m, 2n, 2n) of the diagonal blocks of ``J``
    (:meth:`~solvers.qphb.operator.QPOperator.diagonal_blocks`; the mean line's ``n x n`` one
    padded with the identity into ``[0]``), or None if one is singular."""
    n = op.basis.n
    nb = 2 * n
    D0, D = op.diagonal_blocks(J)
    B = np.empty((D.shape[0] + 1, nb, nb))
    B[1:] = D
    B[0] = np.eye(nb)
    B[0, :n, :n] = D0
    try:
        Bi = np.linalg.inv(B)
    except np.linalg.LinAlgError:
        return None
    if not np.isfinite(Bi).all():
        return None
    return Bi


def _solve_gmres(op: QPOperator, J, b, rtol: float):
    """``(z, residual, why)``: GMRES on ``J z = b`` (``J`` CSR) preconditioned by the diagonal
    blocks (:func:`solvers.gmres.block_jacobi_gmres`); ``z`` None and ``why`` the
    reason where it did not reach ``rtol`` (true residual)."""
    Pinv = block_inverses(op, J)
    if Pinv is None:
        return None, np.inf, "a diagonal block of the operator is singular"
    restart = min(b.size, _GMRES_RESTART)
    x, res, its = block_jacobi_gmres(J.indptr, J.indices, J.data, Pinv, op.basis.n,
                                     np.ascontiguousarray(b, dtype=float), float(rtol),
                                     restart, _GMRES_CYCLES)
    if not np.isfinite(res):
        return None, res, "breakdown or non-finite iterate"
    if res > 10 * rtol:
        return None, res, (f"relative residual {res:.2e} after {its} iterations (restart "
                           f"{restart}) > {10 * rtol:.1e}")
    return x, res, ""


def solve_qp_ltv(system, harmonics, truncation: str = "total",
                 operator: Optional[QPOperator] = None, method: str = "auto",
                 rtol: float = QP_GMRES_RTOL) -> QPSolution:
    """Quasi-periodic response of a linear system on ``T^d`` by one linear solve.

    The operator ``J`` (:class:`~solvers.qphb.operator.QPOperator`) is ~10 % full when two
    base phases each modulate the stiffness with a few harmonics (every harmonic couples every
    line with its neighbours along it), so a sparse LU fills in and costs about as much as a
    dense one. Instead ``"gmres"``
    (Saad & Schultz 1986) is preconditioned by the exact inverses of ``J``'s diagonal blocks --
    per line ``k`` the mean-stiffness pencil ``K_0 - (k.w)^2 M`` with ``+-(k.w) C`` in its
    2n x 2n cos/sin form (the block-Jacobi preconditioner of the single-frequency route,
    :meth:`solvers.hb.operator.HarmonicOperator.block_diagonal_inverse`): the stiffness
    modulation is the only thing left for GMRES, which converges in a few ten iterations
    whatever the speed (a resonance sits in the diagonal blocks). Converged to a relative
    residual ``rtol`` (checked on the true residual) it equals the direct solve to about
    ``cond(D^{-1} J) rtol``; where it does not converge the point is solved by the sparse LU
    and a :class:`QPSolveFallback` warning says where and why.

    Parameters
    ----------
    system : QuasiPeriodicSystem
        Without a nonlinear force.
    harmonics : HarmonicSet or int or (d,) ints
        The set, or its orders (with ``truncation``).
    truncation : {"total", "box"}
    operator : QPOperator, optional
        Built once for this system and set (reused along a speed sweep: only ``omegas``
        changes).
    method : {"auto", "gmres", "lu"}
        ``"auto"``: GMRES with the LU fallback; ``"gmres"``: GMRES only (a
        :class:`~solvers.errors.SolverError` where it does not converge); ``"lu"``: the sparse
        LU only (the direct reference).
    rtol : float
        GMRES relative residual target (default :data:`QP_GMRES_RTOL`: the result equals the
        direct solve to ~1e-12 on the test systems, 1e-11 gives ~1e-11).

    Warns
    -----
    QPSolveFallback
        ``"auto"`` where GMRES did not converge and the sparse LU solved the point.

    Raises
    ------
    SolverError
        If GMRES did not converge with ``method="gmres"``; if the operator is singular (a line
        on a resonance of an undamped system, or a mean stiffness with a free rigid-body motion:
        reduce it away first).
    """
    if system.nonlinear is not None:
        raise ValueError("solve_qp_ltv: system has a nonlinear force; use solve_qp_hb")
    if method not in METHODS:
        raise ValueError(f"method = {method!r}: expected one of {', '.join(METHODS)}")
    if not (np.isfinite(rtol) and 0 < rtol < 1):
        raise ValueError(f"rtol = {rtol!r}: expected a number in (0, 1)")
    hs = _as_harmonics(system, harmonics, truncation)
    op = operator if operator is not None else QPOperator(system, QPBasis(system.n, hs))
    basis = op.basis
    with single_blas_thread():
        z = None
        if method != "lu":
            J = op.matrix_csr(system.omegas)
            z, res, why = _solve_gmres(op, J, op.rhs, rtol)
            if z is None and method == "gmres":
                raise SolverError(f"quasi-periodic harmonic balance at omegas = "
                                  f"{system.omegas.tolist()}: GMRES did not converge ({why})")
        if z is None:
            J = op.matrix(system.omegas).tocsc()
            try:
                lu = spla.splu(J)
            except RuntimeError as exc:
                raise SolverError(f"quasi-periodic harmonic balance at omegas = "
                                  f"{system.omegas.tolist()}: operator singular ({exc})") from None
            z = lu.solve(op.rhs)
            if not np.all(np.isfinite(z)):
                raise SolverError(f"quasi-periodic harmonic balance at omegas = "
                                  f"{system.omegas.tolist()}: operator singular (non-finite "
                                  f"solution)")
            if method != "lu":
                warnings.warn(f"quasi-periodic harmonic balance at omegas = "
                              f"{system.omegas.tolist()}: GMRES did not converge ({why}); "
                              f"solved by the sparse LU instead", QPSolveFallback, stacklevel=2)
            res = np.linalg.norm(J @ z - op.rhs) / _scale(op.rhs)
    return _solution(system, basis, z, res, 0)


def sweep_qp_ltv(system, scales, harmonics, truncation: str = "total"):
    """Linear quasi-periodic responses along a speed sweep ``omegas = s * system.omegas``
    (a generator of :class:`QPSolution`, one per ``s`` in ``scales``).

    The operator's frequency-independent part and its sparsity pattern are built once
    (:class:`~solvers.qphb.operator.QPOperator`); each point costs one preconditioned GMRES
    solve (:func:`solve_qp_ltv`).
    """
    hs = _as_harmonics(system, harmonics, truncation)
    op = QPOperator(system, QPBasis(system.n, hs))
    for s in scales:
        s = float(s)
        if not np.isfinite(s) or s <= 0:
            raise ValueError(f"speed scale {s!r} must be a positive finite number")
        yield solve_qp_ltv(system.with_omegas(s * system.omegas), hs, operator=op)


class QPResidual:
    """``R(z) = J z + P F_nl(z) - P F`` and its Jacobian for one system and set (dense)."""

    def __init__(self, system, basis: QPBasis, operator: Optional[QPOperator] = None):
        self.system = system
        self.basis = basis.for_force(system.nonlinear)
        self.op = operator if operator is not None else QPOperator(system, self.basis)
        if self.op.basis.grid != self.basis.grid:
            self.op.basis = self.basis                   # same layout, finer AFT grid
        self.scale = _scale(self.op.rhs)

    def __call__(self, z, jac=True, omegas=None, d_scale: Optional[float] = None):
        om = self.system.omegas if omegas is None else np.asarray(omegas, float)
        J = self.op.matrix(om)
        r = J @ z - self.op.rhs
        Jd = J.toarray() if jac else None
        rs = None
        if d_scale is not None:
            rs = self.op.d_matrix_d_scale(om, d_scale) @ z
        nl = self.system.nonlinear
        if nl is not None:
            t = qp_aft_terms(nl, self.basis, self.basis.to_complex(z), om, jacobian=jac,
                             scale=d_scale)
            r = r + self.basis.to_real(t.F)
            if jac:
                Jd = Jd + t.J
            if d_scale is not None and t.F_scale is not None:
                rs = rs + t.F_scale
        return r, Jd, rs


def _dead_zone_law(nl, d):
    from ..nonlinear import DeadZoneSprings
    from .forces import TorusDeadZoneSprings
    if isinstance(nl, DeadZoneSprings) and d == 1:
        return TorusDeadZoneSprings.from_springs(nl)
    return nl if isinstance(nl, TorusDeadZoneSprings) else None


def linear_start(system, basis: QPBasis, stiffness_scale: float = 1.0) -> np.ndarray:
    """A Newton start: the linear response with every dead-zone spring engaged (front contact,
    stiffness ``stiffness_scale k`` acting on ``B x - e(tau)``, the torus analogue of
    :func:`solvers.hb.solve.contact_guess`), or without the nonlinear force for other laws.
    The engaged system is sampled on the finer of the two torus grids (per axis); zeros if its
    operator is singular."""
    from ..quasi_periodic import QuasiPeriodicSystem, torus_interpolate
    from .forces import torus_linear_interpolate
    law = _dead_zone_law(system.nonlinear, system.d)
    K, F = system.K_samples, system.F_samples
    if law is not None:
        grid = tuple(max(a, b, c) for a, b, c in
                     zip(system.K_grid, system.F_grid, law.k_samples.shape[:-1]))
        axes = [2 * np.pi * np.arange(N) / N for N in grid]
        ph = np.stack([a.reshape(-1) for a in np.meshgrid(*axes, indexing="ij")], axis=1)
        k = stiffness_scale * torus_linear_interpolate(law.k_samples, law.d, ph)
        e = torus_linear_interpolate(law.e_samples, law.d, ph)
        K = (torus_interpolate(system.K_samples, system.d, ph)
             + np.einsum("ci,gc,cj->gij", law.B, k, law.B)).reshape(grid + (system.n, system.n))
        F = (torus_interpolate(system.F_samples, system.d, ph)
             + (k * e) @ law.B).reshape(grid + (system.n,))
    lin = QuasiPeriodicSystem(system.M, system.C, K, F, system.omegas)
    try:
        op = QPOperator(lin, QPBasis(system.n, basis.harmonics, basis.grid))
        z = spla.splu(op.matrix(system.omegas).tocsc()).solve(op.rhs)
    except RuntimeError:
        return np.zeros(basis.size)
    return z if np.all(np.isfinite(z)) else np.zeros(basis.size)


def solve_qp_hb(system, harmonics, z0=None, truncation: str = "total", grid=None,
                tol: float = 1e-10, maxiter: int = 40) -> QPSolution:
    """Quasi-periodic response with a nonlinear force: Newton on the AFT residual.

    Parameters
    ----------
    system : QuasiPeriodicSystem
        ``system.nonlinear``: a law of :mod:`solvers.qphb.forces`, any object with
        ``samples(x, v, tau)`` (vectorised, see there), or ``force``/``jacobian`` with a (d,)
        phase vector (slow).
    harmonics : HarmonicSet or orders
    z0 : real vector, optional
        Start (layout of :mod:`solvers.qphb.basis`); default :func:`linear_start` (dead-zone
        springs engaged; if Newton fails, the softer contact starts of
        :data:`GUESS_STIFFNESS_SCALES` in turn; other laws dropped).
    grid : tuple of d ints, optional
        AFT grid (default: :func:`solvers.qphb.basis.default_grid`, finer for kinks).
    tol : float
        Newton tolerance on ``|R| / |F|``.
    """
    hs = _as_harmonics(system, harmonics, truncation)
    basis = QPBasis(system.n, hs, grid)
    res = QPResidual(system, basis)
    basis = res.basis
    s = res.scale
    where = f"omegas = {system.omegas.tolist()}"

    def fun(zz, jac):
        return tuple(a / s if a is not None else None for a in res(zz, jac)[:2])

    with single_blas_thread():
        if z0 is not None:
            z, nr, it = newton(fun, np.asarray(z0, dtype=float), tol, maxiter, where=where)
            return _solution(system, basis, z, nr, it)
        scales = GUESS_STIFFNESS_SCALES if _dead_zone_law(system.nonlinear, system.d) is not None \
            else (1.0,)
        first = None
        for g in scales:
            try:
                z, nr, it = newton(fun, linear_start(system, basis, g), tol, maxiter, where=where)
                break
            except SolverError as exc:
                first = first or exc
        else:
            raise SolverError(f"{first} (also from the softer contact starts "
                              f"{', '.join(f'{g:g}' for g in scales[1:])})" if len(scales) > 1
                              else str(first)) from None
    return _solution(system, basis, z, nr, it)


class QPHBProblem:
    """Quasi-periodic harmonic balance of ``system.with_omegas(s * omegas_ref)`` as a
    continuation problem ``fun(z, s, jac) -> (R, dR/dz, dR/ds)`` for
    :func:`solvers.continuation.continuation` (``dR/ds`` analytic).

    Parameters
    ----------
    system : QuasiPeriodicSystem
        Its ``omegas`` are ``omegas_ref`` (``s = 1``).
    harmonics : HarmonicSet or orders
    truncation, grid : as :func:`solve_qp_hb`
    """

    def __init__(self, system, harmonics, truncation: str = "total", grid=None):
        hs = _as_harmonics(system, harmonics, truncation)
        self.omegas_ref = system.omegas.copy()
        self.residual = QPResidual(system, QPBasis(system.n, hs, grid))
        self.basis = self.residual.basis

    def __call__(self, z, s, jac=True):
        s = float(s)
        r, J, rs = self.residual(z, jac, omegas=s * self.omegas_ref,
                                 d_scale=s if jac else None)
        sc = self.residual.scale
        return r / sc, (None if J is None else J / sc), (None if rs is None else rs / sc)

    def stability(self, z, s) -> np.ndarray:
        """Pseudo-multipliers ``exp(lam T_1)`` of the quasi-periodic Hill estimate
        (:func:`solvers.qphb.stability.qp_hill`), ``T_1 = 2 pi / omega_1`` at this speed, for
        the continuation driver's ``stability`` callback: ``|mu| < 1`` iff ``Re lam < 0``, so its
        stable flag and a real exponent through zero (``"multiplier+1"``) mean what they say; the
        angles of complex ones (period doubling, Neimark-Sacker) have no meaning on a torus."""
        from .stability import qp_hill
        sol = self.solution(z, s)
        st = qp_hill(self.residual.system.with_omegas(sol.omegas), sol)
        return np.exp(st.exponents * (2 * np.pi / sol.omegas[0]))

    def solution(self, z, s) -> QPSolution:
        """The :class:`QPSolution` of a branch point."""
        sys = self.residual.system.with_omegas(float(s) * self.omegas_ref)
        r = self(z, s, jac=False)[0]
        return _solution(sys, self.basis, np.asarray(z, float), float(np.linalg.norm(r)), 0)
