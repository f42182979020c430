"""A :class:`~solvers.periodic.PeriodicSystem` turned into the plain arrays the integrators use.

:func:`compile_system` computes, once per system,

* the real Fourier stacks of ``K(tau)`` and ``F(tau)`` from the samples, with the same
  harmonics as :meth:`PeriodicSystem.K` (trigonometric interpolation, the Nyquist term of an
  even grid left out), so that the integrated equations are exactly those of the system;
  harmonics whose coefficients are below ``drop_tol`` times the largest (FFT round-off of a
  band-limited input) are dropped, which makes ``K(tau)`` cost ``(1 + 2 H) n^2``;
* the same stacks pre-multiplied by ``M^-1`` for the first-order right-hand side;
* when the periodic part of ``K`` has low rank (its variation lives on a few coupling
  springs), the factorisation ``K_m = U Kc_m V^T`` (m >= 1) by SVD (singular values below
  ``1e-13`` of the largest dropped), used where it is cheaper than the dense stack;
* for :class:`~solvers.nonlinear.DeadZoneSprings`, the rows, samples and clearances of the
  springs (samples brought to one common grid, which keeps the piecewise-linear interpolation
  exact). Any other ``nonlinear`` object is called through its Python ``force`` /
  ``jacobian`` methods (slow, and without located events).
"""

from __future__ import annotations

from dataclasses import dataclass
from math import gcd
from typing import Any, Optional

import numpy as np

from solvers.errors import SolverError
from solvers.fourier import dft, real_coefficients, resample_linear
from solvers.nonlinear import DeadZoneSprings
from solvers.periodic import PeriodicSystem
from solvers.ode import rhs_kernels as rk
from solvers.ode.trajectory import EVENT_KINDS


class NonFiniteForce(SolverError):
    """A user force law returned NaN or inf for a finite state (the backends add the time)."""

    def __init__(self, tau, f):
        super().__init__(f"the nonlinear force returned non-finite values {np.asarray(f)!r} "
                         f"at phase tau = {tau:.9g} rad for a finite state: the force law is "
                         "broken there")
        self.tau = tau


@dataclass
class CompiledSystem:
    """Arrays of a periodic system prepared for the integrators (see module docstring).

    Use :func:`compile_system` to build one. ``K_stack[0]`` is the mean stiffness and
    ``K_stack[1 + 2k]``, ``K_stack[2 + 2k]`` the cosine and sine coefficients of harmonic
    ``k_orders[k]``; likewise for ``F``. The kernels see ``K`` as ``(D, U, Kc, V)``:
    ``D = K_stack`` and empty low-rank factors, or ``D = K_stack[:1]`` and
    ``K_stack[m] = U Kc[m-1] V^T``. ``Mi*`` are the same multiplied by ``M^-1``.
    """

    system: PeriodicSystem
    M: np.ndarray
    C: np.ndarray
    k_orders: np.ndarray
    K_stack: np.ndarray
    f_orders: np.ndarray
    F_stack: np.ndarray
    D: np.ndarray
    U: np.ndarray
    Kc: np.ndarray
    V: np.ndarray
    MiD: np.ndarray
    MiU: np.ndarray
    MiC: np.ndarray
    MiF: np.ndarray
    B: np.ndarray
    Bt: np.ndarray
    MiBt: np.ndarray
    S: np.ndarray
    clearance: np.ndarray
    generic: Optional[Any]
    Minv: np.ndarray

    # ------------------------------------------------------------------ sizes
    @property
    def n(self) -> int:
        return self.M.shape[0]

    @property
    def n_springs(self) -> int:
        return self.B.shape[0]

    @property
    def low_rank(self) -> int:
        """Rank used for the periodic part of K (0: dense stack)."""
        return self.U.shape[1] if self.Kc.shape[0] else 0

    @property
    def omega(self) -> float:
        return self.system.omega

    @property
    def period(self) -> float:
        return self.system.period

    # ------------------------------------------------------------------ evaluation
    def K_at(self, tau: float) -> np.ndarray:
        """Linear stiffness at phase ``tau`` as the kernels see it (equals ``system.K(tau)``
        to round-off)."""
        w = np.empty(1 + 2 * self.k_orders.size)
        rk.phase_weights(float(tau), self.k_orders, w)
        out = np.empty((self.n, self.n))
        rk.stiff_matrix(w, self.D, self.U, self.Kc, self.V, out)
        return out

    def F_at(self, tau: float) -> np.ndarray:
        """Forcing at phase ``tau``."""
        w = np.empty(1 + 2 * self.f_orders.size)
        rk.phase_weights(float(tau), self.f_orders, w)
        out = np.empty(self.n)
        rk.stack_vector(w, self.F_stack, out)
        return out

    def accel(self, tau, x, v, mode, frozen=True) -> np.ndarray:
        """Acceleration from the equations of motion at one state."""
        a = np.empty(self.n)
        rk.accel(float(tau), np.ascontiguousarray(x, dtype=float),
                 np.ascontiguousarray(v, dtype=float), self.k_orders, self.MiD, self.MiU,
                 self.Kc, self.V, self.f_orders, self.MiF, self.MiC, self.B, self.MiBt, self.S,
                 self.clearance, mode,
                 bool(frozen), a)
        if self.generic is not None:
            a -= self.Minv @ np.asarray(self.generic.force(x, v, tau), dtype=float)
        return a

    def rhs(self, tau, y, mode, frozen=True, out=None) -> np.ndarray:
        """First-order right-hand side ``[v, a]`` for ``y = [x, v]``."""
        out = np.empty(2 * self.n) if out is None else out
        rk.rhs_first_order(float(tau), y, self.k_orders, self.MiD, self.MiU, self.Kc, self.V,
                           self.f_orders, self.MiF, self.MiC, self.B, self.MiBt, self.S,
                           self.clearance, mode,
                           bool(frozen), out)
        if self.generic is not None:
            n = self.n
            f = np.asarray(self.generic.force(y[:n], y[n:], tau), float)
            if not np.all(np.isfinite(f)) and np.all(np.isfinite(y)):
                raise NonFiniteForce(tau, f)
            out[n:] -= self.Minv @ f
        return out

    def jac(self, tau, y, mode, frozen=True, out=None) -> np.ndarray:
        """Dense Jacobian (2n, 2n) of :meth:`rhs`."""
        n = self.n
        out = np.empty((2 * n, 2 * n)) if out is None else out
        rk.jac_first_order(float(tau), y, self.k_orders, self.MiD, self.MiU, self.Kc, self.V,
                           self.MiC, self.B,
                           self.MiBt, self.S, self.clearance, mode, bool(frozen), out)
        if self.generic is not None:
            dfx, dfv = self.generic.jacobian(y[:n], y[n:], tau)
            out[n:, :n] -= self.Minv @ np.asarray(dfx, float)
            out[n:, n:] -= self.Minv @ np.asarray(dfv, float)
        return out

    def exit_functions(self, tau, x, mode) -> np.ndarray:
        """Switching functions (2 n_c), positive while each spring stays on its branch."""
        g = np.empty(2 * self.n_springs)
        rk.exit_functions(float(tau), np.ascontiguousarray(x, dtype=float), self.B, self.S,
                          self.clearance, mode, g)
        return g

    def spring_state(self, tau):
        """``(k, e, c, de/dtau)`` of each spring at phase ``tau``."""
        nc = self.n_springs
        k, e, c = np.empty(nc), np.empty(nc), np.empty(nc)
        rk.spring_samples(float(tau), self.S, k, e, c)
        n_tau = self.S.shape[1]
        if n_tau == 1:
            de = np.zeros(nc)
        else:
            s = (tau % (2 * np.pi)) / (2 * np.pi) * n_tau
            i0 = int(np.floor(s)) % n_tau
            de = (self.S[1, (i0 + 1) % n_tau] - self.S[1, i0]) * n_tau / (2 * np.pi)
        return k, e, c, de

    def exit_rates(self, tau, x, v, omega, mode) -> np.ndarray:
        """Time derivatives of :meth:`exit_functions` (for the crossing direction)."""
        _, _, _, de = self.spring_state(tau)
        dd = self.B @ v - omega * de
        r = np.zeros(2 * self.n_springs)
        for j, m in enumerate(mode):
            if m == 1:
                r[2 * j] = dd[j]
            elif m == 0:
                r[2 * j] = -dd[j]
                r[2 * j + 1] = dd[j] if self.clearance[j] >= 0 else 0.0
            else:
                r[2 * j + 1] = -dd[j]
        return r

    def initial_modes(self, tau, x, v, omega) -> np.ndarray:
        """Spring modes of a state: by the sign of the deflection, ties (exactly on a
        boundary) broken by the direction of motion."""
        nc = self.n_springs
        if nc == 0:
            return np.zeros(0, dtype=np.int64)
        _, e, _, de = self.spring_state(tau)
        d = self.B @ x - e
        dd = self.B @ v - omega * de
        b = self.clearance
        mode = np.zeros(nc, dtype=np.int64)
        for j in range(nc):
            if d[j] > 0 or (d[j] == 0 and dd[j] > 0):
                mode[j] = 1
            elif b[j] >= 0 and (d[j] < -b[j] or (d[j] == -b[j] and dd[j] < 0)):
                mode[j] = -1
        return mode

    # ------------------------------------------------------------------ static state
    def static_state(self) -> np.ndarray:
        """Static deflection under the mean load with the mean stiffness (springs included:
        an active-set iteration over their branches). Raises :class:`SolverError` if the
        mean stiffness is singular on the branch reached (no static equilibrium)."""
        n, nc = self.n, self.n_springs
        K0, F0 = self.K_stack[0], self.F_stack[0]
        kbar = self.S[0].mean(axis=0) if nc else np.zeros(0)
        ebar = ((self.S[0] * self.S[1]).mean(axis=0) / np.where(kbar > 0, kbar, 1.0)
                if nc else np.zeros(0))
        mode = np.ones(nc, dtype=np.int64)
        for _ in range(4 * nc + 4):
            act = (mode != 0).astype(float)
            shift = np.where(mode == -1, self.clearance, 0.0)
            Kt = K0 + self.Bt @ ((kbar * act)[:, None] * self.B)
            rhs = F0 + self.Bt @ (kbar * act * (ebar - shift))
            x = self._solve_static(Kt, rhs, mode)
            if self.generic is not None:
                x = self._newton_generic(x, Kt, rhs)
            d = self.B @ x - ebar
            new = np.where(d > 0, 1, np.where((self.clearance >= 0) & (d < -self.clearance),
                                              -1, 0)).astype(np.int64)
            if np.array_equal(new, mode):
                return x
            mode = new
        raise SolverError("static_state: the spring branches did not settle after "
                          f"{4 * nc + 4} active-set iterations (last modes {mode.tolist()}); "
                          "give the initial state explicitly")

    def _solve_static(self, Kt, rhs, mode):
        c = np.linalg.cond(Kt) if Kt.size else 1.0
        if not np.isfinite(c) or c > 1e13:
            raise SolverError(f"static_state: mean stiffness singular (cond = {c:.3g}) with "
                              f"spring modes {mode.tolist()}: no static equilibrium under the "
                              "mean load; give x0 explicitly or add a grounding stiffness")
        return np.linalg.solve(Kt, rhs)

    def _newton_generic(self, x, Kt, rhs):
        taus = 2 * np.pi * np.arange(16) / 16
        for _ in range(50):
            f = np.mean([self.generic.force(x, np.zeros(self.n), t) for t in taus], axis=0)
            J = np.mean([self.generic.jacobian(x, np.zeros(self.n), t)[0] for t in taus],
                        axis=0)
            r = Kt @ x + f - rhs
            dx = np.linalg.solve(Kt + J, r)
            x = x - dx
            if np.max(np.abs(dx)) <= 1e-12 * max(np.max(np.abs(x)), 1e-300):
                return x
        raise SolverError("static_state: Newton on the mean nonlinear force did not converge "
                          f"in 50 iterations (last |dx| = {np.max(np.abs(dx)):.3g})")


def switch_mode(mode: np.ndarray, index: int):
    """New mode after exit function ``index`` (slot ``index % 2`` of spring ``index // 2``)
    turned negative: returns ``(spring, new_mode, kind)``."""
    j, slot = divmod(int(index), 2)
    m = int(mode[j])
    if m == 1 and slot == 0:
        return j, 0, EVENT_KINDS[0]
    if m == 0 and slot == 0:
        return j, 1, EVENT_KINDS[1]
    if m == 0 and slot == 1:
        return j, -1, EVENT_KINDS[2]
    if m == -1 and slot == 1:
        return j, 0, EVENT_KINDS[3]
    raise SolverError(f"internal: exit function {index} is inactive in mode {m} of spring {j}")


def compile_system(system: PeriodicSystem, k_harmonics: Optional[int] = None,
                   drop_tol: float = 1e-13, low_rank: Optional[bool] = None) -> CompiledSystem:
    """Prepare ``system`` for the integrators (see the module docstring).

    Parameters
    ----------
    system : PeriodicSystem
    k_harmonics : int, optional
        Keep only harmonics up to this order in ``K`` and ``F`` (default: all that the
        sampling resolves, i.e. exactly :meth:`PeriodicSystem.K`).
    drop_tol : float
        Relative size under which a harmonic is dropped as round-off.
    low_rank : bool, optional
        Factor the periodic part of ``K`` (default: when it saves work).
    """
    if not isinstance(system, PeriodicSystem):
        raise TypeError(f"system must be a PeriodicSystem, got {type(system).__name__}")
    n = system.n
    M = np.ascontiguousarray(system.M, dtype=float)
    cM = np.linalg.cond(M)
    if not np.isfinite(cM) or cM > 1e13:
        raise ValueError(f"M: singular or ill-conditioned (cond = {cM:.3g}); the integrators "
                         "need an invertible mass matrix")
    Minv = np.linalg.inv(M)
    k_orders, K_stack = _real_stack(system.K_samples, k_harmonics, drop_tol)
    f_orders, F_stack = _real_stack(system.F_samples, k_harmonics, drop_tol)
    C = np.ascontiguousarray(system.C, dtype=float)
    nl = system.nonlinear
    generic = None
    if isinstance(nl, DeadZoneSprings):
        if nl.B.shape[1] != n:
            raise ValueError(f"nonlinear.B has {nl.B.shape[1]} columns, system has {n} DOF")
        B = np.ascontiguousarray(nl.B, dtype=float)
        S = _common_grid(nl.k_samples, nl.e_samples, nl.c_samples)
        clearance = np.where(np.isfinite(nl.backlash), nl.backlash, -1.0)
    else:
        B = np.zeros((0, n))
        S = np.zeros((3, 1, 0))
        clearance = np.zeros(0)
        if nl is not None:
            if not (hasattr(nl, "force") and hasattr(nl, "jacobian")):
                raise ValueError("system.nonlinear must have force(x, v, tau) and "
                                 "jacobian(x, v, tau)")
            generic = nl
    Bt = np.ascontiguousarray(B.T)
    D, U, Kc, V = _split_low_rank(K_stack, low_rank)
    c = np.ascontiguousarray
    return CompiledSystem(
        system=system, M=M, C=C, k_orders=k_orders, K_stack=K_stack, f_orders=f_orders,
        F_stack=F_stack, D=D, U=U, Kc=Kc, V=V, MiD=c(np.einsum("ij,mjk->mik", Minv, D)),
        MiU=c(Minv @ U), MiC=np.ascontiguousarray(Minv @ C),
        MiF=np.ascontiguousarray(np.einsum("ij,mj->mi", Minv, F_stack)),
        B=B, Bt=Bt, MiBt=np.ascontiguousarray(Minv @ Bt), S=np.ascontiguousarray(S),
        clearance=np.ascontiguousarray(clearance, dtype=float), generic=generic, Minv=Minv)


def _split_low_rank(K_stack, low_rank, rel_tol=1e-13):
    """``(D, U, Kc, V)``: the dense stack alone, or its mean plus ``U Kc[m] V^T`` for the
    harmonics (SVD of the harmonics side by side / stacked)."""
    n = K_stack.shape[1]
    harm = K_stack[1:]
    dense = (np.ascontiguousarray(K_stack), np.zeros((n, 0)), np.zeros((0, 0, 0)),
             np.zeros((n, 0)))
    if harm.shape[0] == 0 or low_rank is False:
        return dense
    Uf, su, _ = np.linalg.svd(np.concatenate(list(harm), axis=1), full_matrices=False)
    _, sv, Vt = np.linalg.svd(np.concatenate(list(harm), axis=0), full_matrices=False)
    r = int(np.sum(su > rel_tol * su[0]))
    q = int(np.sum(sv > rel_tol * sv[0]))
    m = harm.shape[0]
    if low_rank is None and n * (r + q) + m * r * q >= 0.7 * m * n * n:
        return dense
    U, V = Uf[:, :r], Vt[:q].T
    Kc = np.einsum("ir,mij,jq->mrq", U, harm, V)
    c = np.ascontiguousarray
    return c(K_stack[:1]), c(U), c(Kc), c(V)


def _real_stack(samples, harmonics, drop_tol):
    """Real Fourier stack of periodic samples (n_tau, ...) -> (orders, stack)
    (:func:`solvers.fourier.real_coefficients`; orders below ``drop_tol`` of the largest
    coefficient are dropped)."""
    a, b = real_coefficients(samples, harmonics)
    hmax = a.shape[0] - 1
    blocks = [a[0]]
    orders = []
    scale = np.max(np.abs(dft(samples)[: hmax + 1])) if samples.size else 0.0
    for h in range(1, hmax + 1):
        c, s = a[h], b[h]
        if scale > 0 and max(np.max(np.abs(c)), np.max(np.abs(s))) > drop_tol * scale:
            orders.append(h)
            blocks += [c, s]
    return np.array(orders, dtype=np.int64), np.ascontiguousarray(np.array(blocks, dtype=float))


def _common_grid(*arrays):
    """Bring periodic samples on different uniform grids to their least common grid (exact
    for periodic linear interpolation, whose breakpoints are kept); stack (3, n_tau, n_c)."""
    sizes = [a.shape[0] for a in arrays]
    L = 1
    for s in sizes:
        L = L * s // gcd(L, s)
    if L * arrays[0].shape[1] > 10_000_000:
        raise ValueError(f"spring sample grids {sizes} have no common grid of reasonable size; "
                         "sample k, e and c on the same phase grid")
    return np.stack([resample_linear(a, L) for a in arrays])
