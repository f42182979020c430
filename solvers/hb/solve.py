"""Harmonic-balance solutions at one frequency: linear (one block solve) and nonlinear (Newton).

* :func:`solve_ltv` -- linear periodic system: one structured solve of the block-banded
  operator (:class:`~solvers.hb.operator.LTVOperator`), optionally after modal truncation;
* :func:`sweep_ltv` -- the same along a sweep, with a preconditioner built once;
* :func:`solve_hb` -- with a nonlinear force: Newton's method on the AFT residual
  (:func:`~solvers.hb.residual.hb_residual`) with its analytic Jacobian and a backtracking
  (Armijo) line search.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Iterator, Optional

import numpy as np

from ..errors import SolverError
from ..fourier import fourier_coefficients, linear_interpolate, trig_interpolate
from ..nonlinear import DeadZoneSprings
from ..periodic import PeriodicSystem
from ..reduction import RigidSplit, split_rigid
from .basis import HarmonicBasis
from .operator import LTVOperator, PencilInverse, stiffness_and_forcing_harmonics
from .reduction import modal_reduction
from .residual import hb_residual
from .threads import single_blas_thread

#: Contact-stiffness scales of the linear starts tried in turn by :func:`solve_hb` (dead-zone
#: springs): full contact first, then softer ones whose response lags the forcing more, as an
#: orbit past a softened resonance does (issue 13 item 18); their mean is the full-contact one
#: (the static deflection under the mean load).
GUESS_STIFFNESS_SCALES = (1.0, 0.8, 0.6, 0.4)

_AUTO_GMRES_SIZE = 1500   # n (2H+1) above which "auto" tries GMRES before the banded LU


@dataclass
class HBSolution:
    """A periodic solution in harmonic-balance form.

    Attributes
    ----------
    z : (basis.size,) array
        Real coefficients (layout of :mod:`solvers.hb.basis`); modal coordinates if ``Phi``
        is set.
    basis : HarmonicBasis
    omega : float
        Excitation frequency [rad/s].
    residual_norm : float
        Relative residual ``|R| / scale`` at the solution.
    iterations : int
        Newton iterations (0 for a direct linear solve).
    method : str
        Linear solver used.
    Phi : (n_phys, n) array or None
        Modal basis when the problem was reduced (``x = Phi q``).
    """

    z: np.ndarray
    basis: HarmonicBasis
    omega: float
    residual_norm: float = 0.0
    iterations: int = 0
    method: str = ""
    Phi: Optional[np.ndarray] = None

    @property
    def period(self) -> float:
        """Solution period ``2 pi nu / omega`` [s]."""
        return self.basis.period(self.omega)

    def physical(self) -> np.ndarray:
        """Coefficients in the physical coordinates (``Phi`` applied block by block)."""
        if self.Phi is None:
            return self.z
        blocks = self.z.reshape(2 * self.basis.H + 1, self.basis.n)
        return (blocks @ self.Phi.T).reshape(-1)

    def physical_basis(self) -> HarmonicBasis:
        """The basis of :meth:`physical`."""
        if self.Phi is None:
            return self.basis
        b = self.basis
        return HarmonicBasis(self.Phi.shape[0], b.H, b.nu, b.n_time)

    def coefficients(self) -> np.ndarray:
        """Complex harmonics ``X_k``, ``k = 0..H`` of the physical response, (H+1, n_phys)."""
        pb = self.physical_basis()
        return pb.to_complex(self.physical())[pb.H:]

    def response(self, t: np.ndarray, derivative: int = 0) -> np.ndarray:
        """Physical response (or its time derivative of order ``derivative``) at times ``t``."""
        pb = self.physical_basis()
        Om = pb.solution_frequency(self.omega)
        return pb.evaluate(self.physical(), Om * np.asarray(t, dtype=float), derivative) \
            * Om ** derivative

    def state(self, t: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Physical displacement and velocity at time ``t``."""
        return self.response([t])[0], self.response([t], 1)[0]


def _forcing_scale(op: LTVOperator, basis: HarmonicBasis) -> float:
    s = float(np.linalg.norm(basis.project(op.F)))
    return s if s > 0 else 1.0


def solve_ltv(system: PeriodicSystem, harmonics: int, nu: int = 1, method: str = "auto",
              modes: Optional[int] = None, rtol: float = 1e-12) -> HBSolution:
    """Periodic response of a linear periodic system by one structured block solve.

    Parameters
    ----------
    system : PeriodicSystem
        Must have no nonlinear force.
    harmonics : int
        ``H``.
    nu : int
        Solution period in excitation periods (forced linear responses have ``nu = 1``).
    method : {"auto", "banded", "gmres", "dense"}
        See :meth:`LTVOperator.solve`; ``"auto"``: banded LU, GMRES first for large ``n (2H+1)``.
    modes : int, optional
        Project on this many modes of the mean system first (see :mod:`solvers.hb.reduction`).
        In a sweep, reduce once with :func:`~solvers.hb.reduction.modal_reduction` instead.
    rtol : float
        GMRES relative residual target.

    Returns
    -------
    HBSolution

    Notes
    -----
    Rigid-body motions of the mean that every sample keeps free (a free torsional pair) make
    the ``k = 0`` block singular. They are split off exactly (:func:`solvers.reduction.split_rigid`):
    the elastic part is solved on the elastic modes, the rigid part is ``-F_{r,k} / (k Omega)^2``
    with the stated condition ``U^T M <x> = 0`` (zero mean rigid displacement), so every
    ``method`` gives the same answer. A mean load on such a motion is a :class:`SolverError`.
    """
    if system.nonlinear is not None:
        raise ValueError("solve_ltv: system has a nonlinear force; use solve_hb")
    Phi = None
    if modes is not None:
        system, Phi = modal_reduction(system, modes)
    split = split_rigid(system)
    if split is not None:
        return _solve_split(system, split, harmonics, nu, method, rtol, Phi)
    basis = HarmonicBasis(system.n, harmonics, nu)
    if method == "auto":
        method = "gmres" if basis.size > _AUTO_GMRES_SIZE else "banded"
    with single_blas_thread():
        op = LTVOperator(system, basis)
        X = op.solve(method=method, rtol=rtol)
        X = 0.5 * (X + np.conj(X[::-1]))            # exact conjugate symmetry
        res = np.linalg.norm(basis.project(op.apply(X) - op.F)) / _forcing_scale(op, basis)
    return HBSolution(basis.to_real(X), basis, system.omega, float(res), 0, method, Phi)


def rigid_harmonics(split: RigidSplit, basis: HarmonicBasis, omega: float) -> np.ndarray:
    """Complex harmonics (2H+1, r) of the free rigid coordinates ``q_r'' = U^T F(tau)`` with
    zero mean (the condition of :class:`~solvers.reduction.RigidSplit`)."""
    H, nu = basis.H, basis.nu
    r = split.n_rigid
    Q = np.zeros((2 * H + 1, r), dtype=complex)
    qF = min((split.f_rigid.shape[0] - 1) // 2, H // nu)
    Fh = fourier_coefficients(split.f_rigid, qF)
    Om = basis.solution_frequency(omega)
    for h in range(-qF, qF + 1):
        if h:
            Q[H + nu * h] = -Fh[qF + h] / (nu * h * Om) ** 2
    return Q


def _solve_split(system, split, harmonics, nu, method, rtol, Phi):
    el = solve_ltv(split.elastic, harmonics, nu, method=method, rtol=rtol)
    basis = HarmonicBasis(system.n, harmonics, nu)
    Xe = el.basis.to_complex(el.z)
    X = split.physical(rigid_harmonics(split, basis, system.omega), Xe)
    X = 0.5 * (X + np.conj(X[::-1]))
    with single_blas_thread():
        op = LTVOperator(system, basis)
        res = np.linalg.norm(basis.project(op.apply(X) - op.F)) / _forcing_scale(op, basis)
    return HBSolution(basis.to_real(X), basis, system.omega, float(res), 0, el.method, Phi)


def sweep_ltv(system_at, params, harmonics: int, nu: int = 1, method: str = "gmres",
              rtol: float = 1e-12, warm_start: bool = False,
              pencil: Optional[PencilInverse] = None,
              pencil_for=None) -> Iterator[HBSolution]:
    """Linear periodic responses along a parameter sweep (a generator of :class:`HBSolution`).

    Parameters
    ----------
    system_at : callable or PeriodicSystem
        ``p -> PeriodicSystem``; a system stands for ``omega_sweep(system)`` (``p`` = omega).
    params : sequence of float
    harmonics, nu : int
    method : {"gmres", "banded", "dense"}
    rtol : float
        GMRES relative residual target.
    warm_start : bool
        Start GMRES from the previous point's solution (default: from the preconditioned
        forcing, which was faster in the benchmark sweep).
    pencil : PencilInverse, optional
        A preconditioner already built for ``(M, C, <K>)`` (shared with another solver of the
        same system, e.g. :class:`LTVFrequencySolver` at another ``H``); used while it matches.
    pencil_for : callable, optional
        ``p -> PencilInverse or None``: the preconditioner at ``p``, chosen by the caller (where
        ``C`` or ``<K>`` change with ``p``, e.g. speed-dependent gyroscopic and centripetal
        terms, one pencil of a nearby ``p`` serves a range of them: GMRES corrects the rest;
        None: the block inverses). Replaces ``pencil`` and the rebuild on a change.

    Notes
    -----
    With ``"gmres"`` the preconditioner is a :class:`~solvers.hb.operator.PencilInverse` of
    ``(M, C, <K>)``, built once and rebuilt only when those change (block inverses at every point
    if the pencil is defective), so a frequency point costs a few matrix-free iterations.
    """
    if isinstance(system_at, PeriodicSystem):
        base = system_at

        def system_at(p):
            return dataclasses.replace(base, omega=float(p))

    failed, X_prev, prev, harm = False, None, None, None
    with single_blas_thread():
        for p in params:
            system = system_at(p)
            if system.nonlinear is not None:
                raise ValueError("sweep_ltv: system has a nonlinear force")
            basis = HarmonicBasis(system.n, harmonics, nu)
            if prev is None or not (np.array_equal(system.K_samples, prev.K_samples)
                                    and np.array_equal(system.F_samples, prev.F_samples)):
                harm = stiffness_and_forcing_harmonics(system, basis)
            prev = system
            op = LTVOperator(system, basis, harm)
            if method == "gmres" and pencil_for is not None:
                pencil = pencil_for(p)
            elif method == "gmres" and not failed and (pencil is None
                                                       or not pencil.matches(system)):
                try:
                    pencil = PencilInverse(system.M, system.C, system.K_mean())
                except SolverError:
                    pencil, failed = None, True
            x0 = X_prev if (warm_start and X_prev is not None and X_prev.shape == op.F.shape) \
                else None
            X = op.solve(method=method, rtol=rtol, pencil=pencil, x0=x0)
            X = 0.5 * (X + np.conj(X[::-1]))
            X_prev = X
            res = np.linalg.norm(basis.project(op.apply(X) - op.F)) / _forcing_scale(op, basis)
            yield HBSolution(basis.to_real(X), basis, system.omega, float(res), 0, method)


class LTVFrequencySolver:
    """Harmonic-balance solves of one linear periodic system at any ``omega`` (GMRES): the
    stiffness and forcing harmonics and the :class:`~solvers.hb.operator.PencilInverse`
    preconditioner of ``(M, C, <K>)`` are built once (the pencil may be shared with another
    harmonic count: it does not depend on ``H``).

    Used for the raised-``H`` check of a sweep: started from the padded coefficients of the
    ``H`` solution, GMRES needs only the few iterations that the added harmonics ask for.
    """

    def __init__(self, system: PeriodicSystem, harmonics: int, nu: int = 1,
                 rtol: float = 1e-12, pencil: Optional[PencilInverse] = None):
        if system.nonlinear is not None:
            raise ValueError("LTVFrequencySolver: system has a nonlinear force")
        self.system, self.rtol = system, rtol
        self.basis = HarmonicBasis(system.n, harmonics, nu)
        self.harm = stiffness_and_forcing_harmonics(system, self.basis)
        if pencil is None:
            try:
                pencil = PencilInverse(system.M, system.C, system.K_mean())
            except SolverError:
                pencil = None
        self.pencil = pencil

    def solve(self, omega: float, x0: Optional[np.ndarray] = None) -> HBSolution:
        """The solution at ``omega``; ``x0`` complex coefficients (2H'+1, n) of any ``H'``
        (padded with zeros or cut to this ``H``)."""
        system = dataclasses.replace(self.system, omega=float(omega))
        basis = self.basis
        op = LTVOperator(system, basis, self.harm)
        guess = None
        if x0 is not None:
            x0 = np.asarray(x0, complex)
            H, H0 = basis.H, (x0.shape[0] - 1) // 2
            guess = np.zeros(op.F.shape, complex)
            m = min(H, H0)
            guess[H - m: H + m + 1] = x0[H0 - m: H0 + m + 1]
        X = op.solve(method="gmres", rtol=self.rtol, pencil=self.pencil, x0=guess)
        X = 0.5 * (X + np.conj(X[::-1]))
        res = np.linalg.norm(basis.project(op.apply(X) - op.F)) / _forcing_scale(op, basis)
        return HBSolution(basis.to_real(X), basis, system.omega, float(res), 0, "gmres")


def contact_guess(system: PeriodicSystem, basis: HarmonicBasis,
                  stiffness_scale: float = 1.0) -> np.ndarray:
    """Starting coefficients: the linear response with every dead-zone spring engaged.

    For :class:`DeadZoneSprings` the springs are replaced by linear ones acting on
    ``B x - e(tau)`` (front contact), of stiffness ``stiffness_scale k``; otherwise the
    nonlinear force is dropped. A scale below 1 stands for the softer effective stiffness of a
    mesh that loses contact part of the time: its linear response lags the forcing as an orbit
    past the (softened) resonance does.
    """
    nl = system.nonlinear
    lin = dataclasses.replace(system, nonlinear=None)
    if isinstance(nl, DeadZoneSprings):
        n_tau = max(nl.k_samples.shape[0], system.K_samples.shape[0], system.F_samples.shape[0])
        tau = 2 * np.pi * np.arange(n_tau) / n_tau
        k = stiffness_scale * linear_interpolate(nl.k_samples, tau)
        e = linear_interpolate(nl.e_samples, tau)
        Kt = trig_interpolate(system.K_samples, tau) + np.einsum("ci,tc,cj->tij", nl.B, k, nl.B)
        Ft = trig_interpolate(system.F_samples, tau) + (k * e) @ nl.B
        lin = dataclasses.replace(lin, K_samples=Kt, F_samples=Ft)
    try:
        op = LTVOperator(lin, basis)
        X = op.solve(method="banded")
    except SolverError:
        return np.zeros(basis.size)
    return basis.to_real(0.5 * (X + np.conj(X[::-1])))


def solve_hb(system: PeriodicSystem, harmonics: int | HarmonicBasis, z0: Optional[np.ndarray] = None,
             nu: int = 1, tol: float = 1e-10, maxiter: int = 60, n_time: Optional[int] = None,
             method: str = "auto") -> HBSolution:
    """Periodic solution by harmonic balance (Newton with line search on the AFT residual).

    Parameters
    ----------
    system : PeriodicSystem
        Linear systems are passed to :func:`solve_ltv`.
    harmonics : int or HarmonicBasis
        ``H``, or a ready basis (then ``nu`` and ``n_time`` are taken from it).
    z0 : array, optional
        Starting coefficients; default :func:`contact_guess`, and if Newton fails from it, the
        softer linear starts of :data:`GUESS_STIFFNESS_SCALES` in turn (the error then says the
        point may lie past a fold and continuation is needed).
    nu : int
        Subharmonic order of the sought solution.
    tol : float
        Stop when ``|R| <= tol * |F|`` (``F``: projected forcing harmonics).
    maxiter : int
        Newton iterations.
    n_time : int, optional
        AFT samples per period (see :class:`HarmonicBasis`; default finer for a force law with
        kinks, :meth:`HarmonicBasis.for_force`).
    method : str
        Linear solver for a linear system (see :func:`solve_ltv`).

    Raises
    ------
    SolverError
        No convergence within ``maxiter`` (message: omega, residual, iteration), or a singular
        Jacobian.
    """
    basis = harmonics if isinstance(harmonics, HarmonicBasis) else \
        HarmonicBasis(system.n, harmonics, nu, n_time)
    basis = basis.for_force(system.nonlinear)
    if system.nonlinear is None and z0 is None:
        return solve_ltv(system, basis.H, basis.nu, method=method)
    where = f"omega = {system.omega:.9g}"
    with single_blas_thread():
        op = LTVOperator(system, basis)
        scale = _forcing_scale(op, basis)

        def fun(zz, jac):
            return hb_residual(system, basis, zz, jac, operator=op)[:2]
        if z0 is not None:
            z, res, it = newton(fun, np.array(z0, dtype=float), tol * scale, maxiter, where=where)
            return HBSolution(z, basis, system.omega, res / scale, it, "newton")
        scales = GUESS_STIFFNESS_SCALES if isinstance(system.nonlinear, DeadZoneSprings) else (1.0,)
        first, mean = None, None
        for g in scales:
            guess = contact_guess(system, basis, g)
            if mean is None:
                mean = guess[:basis.n].copy()
            guess[:basis.n] = mean
            try:
                z, res, it = newton(fun, guess, tol * scale, maxiter, where=where)
                return HBSolution(z, basis, system.omega, res / scale, it, "newton")
            except SolverError as exc:
                first = first or exc
    raise SolverError(f"{first}; also from the linear starts with the contact stiffness scaled "
                      f"by {', '.join(f'{g:g}' for g in scales[1:])} (responses that lag the "
                      "forcing more)" * (len(scales) > 1) + ": the point may lie past a fold "
                      "of the frequency response, where this start is on another branch; give "
                      "z0 from a neighbouring solution or follow the branch by continuation "
                      "(solvers.continuation)") from None


def newton(fun, z, atol, maxiter, where="", armijo=1e-4, min_step=2.0 ** -12):
    """Damped Newton: ``fun(z, jac) -> (r, J)``; backtracking on ``|r|``.

    Returns ``(z, |r|, iterations)``. Raises :class:`SolverError` saying ``where``, the residual
    and the iteration on failure.
    """
    r, J = fun(z, True)
    nr = float(np.linalg.norm(r))
    for it in range(maxiter + 1):
        if not np.isfinite(nr):
            raise SolverError(f"harmonic balance at {where}: residual not finite at iteration {it}")
        if nr <= atol:
            return z, nr, it
        if it == maxiter:
            break
        try:
            dz = np.linalg.solve(J, -r)
        except np.linalg.LinAlgError:
            raise SolverError(f"harmonic balance at {where}: singular Jacobian at iteration {it} "
                              f"(|R| = {nr:.3e})") from None
        alpha, best = 1.0, None
        while alpha >= min_step:
            zt = z + alpha * dz
            rt, _ = fun(zt, False)
            nt = float(np.linalg.norm(rt))
            if best is None or nt < best[1]:
                best = (zt, nt)
            if nt <= (1.0 - armijo * alpha) * nr:
                break
            alpha *= 0.5
        z = best[0]
        r, J = fun(z, True)
        nr = float(np.linalg.norm(r))
    raise SolverError(f"harmonic balance at {where}: no convergence in {maxiter} Newton iterations "
                      f"(|R| = {nr:.3e} > {atol:.3e})")
