"""Floquet stability of linear periodic systems and of periodic solutions.

For ``M x'' + C x' + K(tau) x = 0`` (``tau = omega t``), with state ``y = [x, x']`` and
``y' = A(t) y``, the **monodromy matrix** ``Phi = Y(T)``, ``Y' = A Y``, ``Y(0) = I``, over the
solution period ``T = 2 pi nu / omega`` has the Floquet **multipliers** ``mu`` as eigenvalues;
the **exponents** are ``lam = log(mu) / T`` (imaginary part in ``(-pi/T, pi/T]``). The solution
is asymptotically stable iff ``max |mu| < 1``.

* :func:`monodromy` -- all ``2n`` columns at once as one matrix ODE: fixed-step Gauss-Legendre
  (order ``2s``) in numba (:mod:`solvers.floquet_kernels`), the sixth-order Magnus integrator
  (:class:`MagnusMonodromy`: exponentials, so the steps follow the coefficients rather than
  the oscillation; reusable over frequencies), or scipy DOP853 on the stacked system with the
  same numba right-hand side;
* :func:`flow`, :func:`monodromy_orbit`, :func:`shoot_periodic` -- linearisation about a
  trajectory of a system with a piecewise-smooth force (integration restarted at each switch;
  no saltation since the force is continuous; DOP853, or for dead-zone springs compiled Magnus
  steps on each contact pattern), and periodic orbits by shooting;
* :func:`hill` -- Hill's method: eigenvalues of the quadratic problem built from the
  harmonic-balance Jacobian; of the ``2n (2H+1)`` eigenvalues, the ``2n`` whose eigenvectors
  have their harmonic centroid closest to 0 are the Floquet exponents (or, ``select="strip"``,
  those with smallest ``|Im lam|``);
* :func:`classify_crossing` -- fold (real multiplier through +1), period doubling (-1),
  Neimark-Sacker (complex pair) between two sets of multipliers;
* :func:`find_boundaries` -- parameter values where a multiplier is +1 or -1 (transition
  curves), by scanning ``det(Phi -+ I)`` and Brent's method.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np
import scipy.linalg as sla
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from . import floquet_kernels as fk
from .errors import SolverError
from .fourier import real_coefficients
from .hb.basis import HarmonicBasis
from .hb.residual import hill_blocks
from .hb.threads import single_blas_thread

_MODES = {"trig": 0, "hold": 1, "linear": 2}


# ---------------------------------------------------------------------------- results
@dataclass
class FloquetResult:
    """Floquet multipliers and exponents.

    Attributes
    ----------
    multipliers : (2n,) complex, sorted by decreasing modulus
    exponents : (2n,) complex, same order, ``Im`` in ``(-pi/T, pi/T]``
    period : float
        ``T`` [s].
    method : str
    """

    multipliers: np.ndarray
    exponents: np.ndarray
    period: float
    method: str

    @property
    def max_abs(self) -> float:
        """Stability margin measure ``max |mu|`` (< 1: asymptotically stable)."""
        return float(np.max(np.abs(self.multipliers)))

    @property
    def max_real_exponent(self) -> float:
        """``max Re lam = log(max |mu|) / T``."""
        return float(np.max(self.exponents.real))

    def is_stable(self, tol: float = 1e-9) -> bool:
        """``max |mu| < 1 + tol``."""
        return self.max_abs < 1.0 + tol


def _result(mult: np.ndarray, T: float, method: str, exponents: Optional[np.ndarray] = None):
    mult = np.asarray(mult, dtype=complex)
    if exponents is None:
        with np.errstate(divide="ignore"):
            exponents = np.log(mult) / T
    exponents = _to_strip(np.asarray(exponents, dtype=complex), T)
    order = np.lexsort((-mult.imag, -np.abs(mult)))
    return FloquetResult(mult[order], exponents[order], T, method)


def _to_strip(lam: np.ndarray, T: float) -> np.ndarray:
    w = 2 * np.pi / T
    shift = np.round(lam.imag / w)
    out = lam - 1j * w * shift
    # (-w/2, w/2]: move -w/2 to +w/2
    return np.where(out.imag <= -0.5 * w * (1 - 1e-12), out + 1j * w, out)


def multipliers(Phi: np.ndarray, period: float, method: str = "monodromy") -> FloquetResult:
    """Floquet multipliers and exponents from a monodromy matrix."""
    return _result(np.linalg.eigvals(Phi), period, method)


# ---------------------------------------------------------------------------- monodromy
@functools.lru_cache(maxsize=16)
def _tableau(stages: int):
    x, w = np.polynomial.legendre.leggauss(stages)
    c = 0.5 * (x + 1.0)
    b = 0.5 * w
    a = np.empty((stages, stages))
    P = np.polynomial.Polynomial
    for j in range(stages):
        lj = P([1.0])
        for m in range(stages):
            if m != j:
                lj = lj * P([-c[m], 1.0]) / (c[j] - c[m])
        Lj = lj.integ()
        a[:, j] = Lj(c) - Lj(0.0)
    return a, b, c


def gauss_legendre_tableau(stages: int):
    """Butcher tableau ``(a, b, c)`` of the ``stages``-stage Gauss-Legendre method (order 2s)."""
    a, b, c = _tableau(int(stages))
    return a.copy(), b.copy(), c.copy()


def _coefficients(system, interpolation: str):
    if system.nonlinear is not None:
        raise ValueError("monodromy: the system has a nonlinear force; use monodromy_orbit")
    if interpolation not in _MODES:
        raise ValueError(f"interpolation = {interpolation!r}: expected one of {list(_MODES)}")
    Minv = np.linalg.inv(system.M)
    S = np.ascontiguousarray(np.einsum("ij,tjk->tik", Minv, system.K_samples))
    Q = np.ascontiguousarray(Minv @ system.C)
    Pc, Ps = real_coefficients(S)
    return _MODES[interpolation], Pc, Ps, S, Q


def _default_steps(S, Q, omega, T, p):
    lam = max(float(np.max(np.abs(np.linalg.eigvals(S)))), 0.0)
    fast = np.sqrt(lam) + float(np.max(np.abs(np.linalg.eigvals(Q)))) + p * omega
    return max(16, int(np.ceil(T * fast / 0.15)))


class MagnusMonodromy:
    """Monodromy matrices of one linear periodic system at any base frequency by the
    sixth-order Magnus integrator (:func:`solvers.floquet_kernels.magnus_propagate`).

    In ``tau = omega t`` the coefficients do not depend on ``omega``: the stiffness at the
    integrator's nodes is evaluated once per step count and reused at every frequency (a speed
    sweep changes only the step length). Steps per period (``steps`` None): the exponential
    carries the oscillation, so a step only has to follow the coefficients, ``2p`` steps for
    stiffness harmonics up to ``p`` (trig; the samples for hold / linear), and keep
    ``h ||A|| <= 1/2`` with ``||A|| ~ r + |Q|`` in the scaled state ``[r x, x']`` (``r`` the
    largest frozen-time natural frequency). Measured on assembly III's 12-mode stability model
    (``tests/test_floquet_magnus.py``): multipliers within 5e-8 of 8th-order Gauss-Legendre with
    4000 steps from 200 to 20000 rpm, at 32..130 steps per period.

    Parameters
    ----------
    system : PeriodicSystem
        Linear; its ``omega`` is not used.
    interpolation : {"trig", "hold", "linear"}
        As :func:`monodromy`.
    """

    def __init__(self, system, interpolation: str = "trig"):
        self.mode, self.Pc, self.Ps, self.S, self.Q = _coefficients(system, interpolation)
        self.n = system.n
        lam = max(float(np.max(np.abs(np.linalg.eigvals(self.S)))), 0.0)
        self.r = float(np.sqrt(lam)) if lam > 0 else 1.0
        self.fast = self.r + float(np.max(np.abs(np.linalg.eigvals(self.Q))))
        self.p = self.Pc.shape[0] - 1 if self.mode == 0 else self.S.shape[0]
        self._nodes = {}

    def steps(self, omega: float, nu: int = 1) -> int:
        """Default steps over ``nu`` periods at ``omega``."""
        T = 2 * np.pi * nu / float(omega)
        return max(32, 2 * self.p * nu, int(np.ceil(T * self.fast / 0.25)))

    def _grid(self, nu: int, steps: int):
        key = (nu, steps)
        if key not in self._nodes:
            if len(self._nodes) > 8:
                self._nodes.clear()
            if self.mode == 0:
                tb = np.array([0.0, 2 * np.pi * nu])
                sub = steps
            else:
                n_int = nu * self.S.shape[0]
                tb = 2 * np.pi * np.arange(n_int + 1) / self.S.shape[0]
                sub = max(1, int(np.ceil(steps / n_int)))
            h = np.repeat(np.diff(tb) / sub, sub)
            t0 = np.concatenate([tb[i] + h[i * sub] * np.arange(sub) for i in range(tb.size - 1)])
            g = np.sqrt(15.0) / 10.0
            tau = t0[:, None] + h[:, None] * np.array([0.5 - g, 0.5, 0.5 + g])[None, :]
            Pn = fk.stiffness_nodes(np.ascontiguousarray(tau), self.mode, self.Pc, self.Ps,
                                    self.S)
            self._nodes[key] = (Pn, np.ascontiguousarray(h))
        return self._nodes[key]

    def __call__(self, omega: float, nu: int = 1, steps: Optional[int] = None) -> np.ndarray:
        """Monodromy matrix (2n, 2n) over ``T = 2 pi nu / omega``."""
        omega = float(omega)
        steps = self.steps(omega, nu) if steps is None else int(steps)
        Pn, h = self._grid(int(nu), steps)
        n, r = self.n, self.r
        Y = np.eye(2 * n)
        with single_blas_thread():
            fk.magnus_propagate(Pn, h, omega, self.Q, r, Y)
        if not np.all(np.isfinite(Y)):
            raise SolverError(f"monodromy at omega = {omega:.9g}: integration overflowed")
        Y[:n] /= r                       # back from the scaled state [r x, x']
        Y[:, :n] *= r
        return Y

    def propagators(self, omega: float, samples: int, steps: Optional[int] = None):
        """Propagators ``Y(t_k)``, ``t_k = k T / samples``, k = 1..samples, over one period
        ``T = 2 pi / omega`` (``Y(T)``, the monodromy matrix, is the last), by the same steps
        as :meth:`__call__` rounded up to a whole number per sample (trig interpolation only).

        Returns
        -------
        Y : (samples, 2n, 2n) ndarray
        steps : int
            The steps taken.
        """
        if self.mode != 0:
            raise ValueError("MagnusMonodromy.propagators: interpolation='trig' only")
        omega = float(omega)
        steps = self.steps(omega) if steps is None else int(steps)
        sub = max(1, -(-steps // int(samples)))
        Pn, h = self._grid(1, sub * samples)
        n, r = self.n, self.r
        Y = np.eye(2 * n)
        out = np.empty((samples, 2 * n, 2 * n))
        with single_blas_thread():
            for k in range(samples):
                fk.magnus_propagate(Pn[k * sub:(k + 1) * sub], h[k * sub:(k + 1) * sub], omega,
                                    self.Q, r, Y)
                out[k] = Y
        if not np.all(np.isfinite(out)):
            raise SolverError(f"propagators at omega = {omega:.9g}: integration overflowed")
        out[:, :n] /= r                  # back from the scaled state [r x, x']
        out[:, :, :n] *= r
        return out, sub * samples


def monodromy(system, nu: int = 1, interpolation: str = "trig", steps: Optional[int] = None,
              stages: int = 4, method: str = "gauss", rtol: float = 1e-12) -> np.ndarray:
    """Monodromy matrix of the linear periodic system over ``T = 2 pi nu / omega``.

    Parameters
    ----------
    system : PeriodicSystem
        Linear (no nonlinear force).
    nu : int
        Number of excitation periods.
    interpolation : {"trig", "hold", "linear"}
        How ``K(tau)`` is read from its samples: trigonometric interpolation (the meaning used by
        :class:`~solvers.periodic.PeriodicSystem` and harmonic balance), piecewise constant
        (sample ``j`` on ``[tau_j, tau_{j+1})``), or piecewise linear.
    steps : int, optional
        Gauss-Legendre steps per period (default from the fastest time scale, ``h w <= 0.15``).
    stages : int
        Gauss-Legendre stages (order ``2 stages``).
    method : {"gauss", "magnus", "dop853"}
        ``"gauss"``: ``stages``-stage Gauss-Legendre; ``"magnus"``: the sixth-order Magnus
        integrator (:class:`MagnusMonodromy`: exponentials of the three-node Magnus
        expansion, so the steps follow the coefficients rather than the oscillation; by default
        about 20 times fewer than Gauss-Legendre's); ``"dop853"``: scipy.
    rtol : float
        Relative tolerance of DOP853.

    Returns
    -------
    (2n, 2n) array
    """
    mode, Pc, Ps, S, Q = _coefficients(system, interpolation)
    omega = float(system.omega)
    n = system.n
    T = 2 * np.pi * nu / omega
    if method == "dop853":
        y0 = np.eye(2 * n).reshape(-1)
        sol = solve_ivp(fk.matrix_rhs, (0.0, T), y0, method="DOP853", rtol=rtol,
                        atol=rtol * 1e-3, args=(omega, mode, Pc, Ps, S, Q, 2 * n))
        if not sol.success:
            raise SolverError(f"monodromy at omega = {omega:.9g}: DOP853 failed ({sol.message})")
        return sol.y[:, -1].reshape(2 * n, 2 * n)
    if method not in ("gauss", "magnus"):
        raise ValueError(f"method = {method!r}: expected 'gauss', 'magnus' or 'dop853'")
    if method == "magnus":
        return MagnusMonodromy(system, interpolation)(omega, nu, steps)
    p = Pc.shape[0] - 1 if mode == 0 else S.shape[0]
    if steps is None:
        steps = _default_steps(S, Q, omega, T, p)
    if mode == 0:
        tb = np.array([0.0, T])
        sub = int(steps)
    else:
        n_int = nu * S.shape[0]
        tb = (2 * np.pi / omega) * np.arange(n_int + 1) / S.shape[0]
        sub = max(1, int(np.ceil(steps / n_int)))
    a, b, c = _tableau(int(stages))
    Y = np.eye(2 * n)
    with single_blas_thread():
        fk.gauss_integrate(tb, sub, omega, mode, Pc, Ps, S, Q, a, b, c, Y)
    if not np.all(np.isfinite(Y)):
        raise SolverError(f"monodromy at omega = {omega:.9g}: integration overflowed")
    return Y


def floquet_ltv(system, nu: int = 1, **kwargs) -> FloquetResult:
    """Multipliers and exponents of a linear periodic system (see :func:`monodromy`)."""
    T = 2 * np.pi * nu / system.omega
    return multipliers(monodromy(system, nu, **kwargs), T,
                       "monodromy-" + kwargs.get("method", "gauss"))


def flow(system, y0: np.ndarray, period: float, rtol: float = 1e-11, method: str = "dop853"):
    """State after ``period`` and the monodromy (variational) matrix of the full system.

    ``method="magnus"`` (linear systems and :class:`~solvers.nonlinear.DeadZoneSprings`):
    compiled sixth-order Magnus steps on each contact pattern, switches located on the
    switching functions (:func:`solvers.floquet_kernels.dead_zone_magnus_flow`; ``rtol`` is
    not used: the steps follow the spring samples and ``h ||A|| <= 1/4``, measured within 1e-8
    of DOP853 at ``rtol = 1e-11`` in ``tests/test_floquet_magnus.py``). The default,
    ``"dop853"``, is described below.

    The equations of motion and the variational equations ``Y' = A(t, y(t)) Y`` are integrated
    together with DOP853 from ``y0 = [x0, v0]`` at ``t = 0``. Integration stops and restarts at
    every zero of the force law's switching functions (``nonlinear.gaps(x, tau)``, if it has
    them), so each piece is smooth; no saltation matrix is needed because the force is
    continuous across the switches.

    Returns
    -------
    y(T) : (2n,) array
    Y(T) : (2n, 2n) array
    """
    n = system.n
    nl = system.nonlinear
    omega = float(system.omega)
    T = float(period)
    Minv = np.linalg.inv(system.M)
    Kc = system.K_fourier((system.K_samples.shape[0] - 1) // 2)
    Fc = system.F_fourier((system.F_samples.shape[0] - 1) // 2)
    hK = np.arange(-((Kc.shape[0] - 1) // 2), (Kc.shape[0] - 1) // 2 + 1)
    hF = np.arange(-((Fc.shape[0] - 1) // 2), (Fc.shape[0] - 1) // 2 + 1)

    if method == "magnus":
        return _magnus_flow(system, np.asarray(y0, float), T, Minv, Kc, hK, Fc, hF)
    if method != "dop853":
        raise ValueError(f"method = {method!r}: expected 'dop853' or 'magnus'")
    rhs = _compiled_rhs(system, Minv, Kc, hK, Fc, hF)

    def rhs_python(t, y):
        x, v = y[:n], y[n:2 * n]
        Y = y[2 * n:].reshape(2 * n, 2 * n)
        tau = omega * t
        K = np.tensordot(np.exp(1j * hK * tau), Kc, axes=(0, 0)).real
        F = np.tensordot(np.exp(1j * hF * tau), Fc, axes=(0, 0)).real
        f = system.C @ v + K @ x - F
        Jx, Jv = K, system.C
        if nl is not None:
            f = f + nl.force(x, v, tau)
            ax, av = nl.jacobian(x, v, tau)
            Jx, Jv = K + ax, system.C + av
        A = np.zeros((2 * n, 2 * n))
        A[:n, n:] = np.eye(n)
        A[n:, :n] = -Minv @ Jx
        A[n:, n:] = -Minv @ Jv
        return np.concatenate([v, -Minv @ f, (A @ Y).reshape(-1)])

    fast_gap = getattr(rhs, "gap", None)
    if rhs is None:
        rhs = rhs_python
    gaps = getattr(nl, "gaps", None)
    n_ev = 0 if gaps is None else len(gaps(np.zeros(n), 0.0))
    y = np.concatenate([np.asarray(y0, float), np.eye(2 * n).reshape(-1)])
    t, skip = 0.0, -1
    for _segment in range(100000):
        events = []
        for i in range(n_ev):
            def ev(tt, yy, i=i, t_start=t, skip=skip):
                if i == skip and tt == t_start:
                    return np.nan   # the switch just handled: no sign change at the restart
                if fast_gap is not None:
                    return fast_gap(yy[:n], omega * tt, i)
                return gaps(yy[:n], omega * tt)[i]
            ev.terminal = True
            events.append(ev)
        sol = solve_ivp(rhs, (t, T), y, method="DOP853", rtol=rtol, atol=rtol * 1e-3,
                        events=events or None)
        if not sol.success:
            raise SolverError(f"flow at omega = {omega:.9g}, t = {t:.6g}: {sol.message}")
        if sol.status == 1:
            skip = next(i for i in range(n_ev) if sol.t_events[i].size)
            t = float(sol.t_events[skip][0])
            y = sol.y_events[skip][0]
            if T - t > 1e-13 * T:
                continue
        else:
            y = sol.y[:, -1]
        return y[:2 * n], y[2 * n:].reshape(2 * n, 2 * n)
    raise SolverError(f"flow at omega = {omega:.9g}: more than 100000 switches in one period")


def _dead_zone_arrays(system):
    """``(B, k, e, c, clearance)`` of the compiled kernels for a linear system (no springs) or
    :class:`~solvers.nonlinear.DeadZoneSprings`; None for other force laws."""
    from .nonlinear import DeadZoneSprings
    nl = system.nonlinear
    n = system.n
    if nl is None:
        return np.zeros((0, n)), np.zeros((1, 0)), np.zeros((1, 0)), np.zeros((1, 0)), np.zeros(0)
    if type(nl) is not DeadZoneSprings:
        return None
    B = np.ascontiguousarray(nl.B, dtype=float)
    ks, es, cs = (np.ascontiguousarray(a, dtype=float)
                  for a in (nl.k_samples, nl.e_samples, nl.c_samples))
    clear = np.ascontiguousarray(np.broadcast_to(nl.backlash, (B.shape[0],)), dtype=float)
    return B, ks, es, cs, clear


def _magnus_flow(system, y0, T, Minv, Kc, hK, Fc, hF):
    """:func:`flow` by :func:`solvers.floquet_kernels.dead_zone_magnus_flow`."""
    arrays = _dead_zone_arrays(system)
    if arrays is None:
        raise ValueError("flow: method 'magnus' needs a linear system or DeadZoneSprings")
    B, ks, es, cs, clear = arrays
    n = system.n
    omega = float(system.omega)
    Kcos, Ksin = _trig_real(Kc, hK)
    Fcos, Fsin = _trig_real(Fc, hF)
    C = np.ascontiguousarray(system.C, dtype=float)
    # scales: r the largest natural frequency with every spring engaged at its stiffest,
    # s so that the forcing column of the augmented matrix is of the order of r
    Kmax = Kcos[0] + (B.T * ks.max(axis=0, initial=0.0)) @ B
    r = float(np.sqrt(max(np.max(np.abs(np.linalg.eigvals(Minv @ Kmax))), 1e-300)))
    fast = r + float(np.max(np.abs(np.linalg.eigvals(Minv @ (C + (B.T * cs.max(
        axis=0, initial=0.0)) @ B)))))
    Fmax = np.abs(Minv @ (np.abs(Fcos).sum(axis=0) + np.abs(Fsin).sum(axis=0)
                          + (B.T * (ks * np.abs(es)).max(axis=0, initial=0.0)).sum(axis=1)))
    s = float(Fmax.max()) / r if Fmax.max() > 0 else 1.0
    period = 2 * np.pi / omega
    n_tau = ks.shape[0] if B.shape[0] else max(system.K_samples.shape[0], 1)
    ks_, es_, cs_ = ((ks, es, cs) if B.shape[0] else
                     (np.zeros((n_tau, 0)), np.zeros((n_tau, 0)), np.zeros((n_tau, 0))))
    nu = T / period
    if abs(nu - round(nu)) > 1e-9 * max(nu, 1.0):
        raise ValueError(f"flow: method 'magnus' needs a whole number of periods (T / (2 pi / "
                         f"omega) = {nu:.9g})")
    p = max(int(np.max(np.abs(hK))), int(np.max(np.abs(hF))), 1)
    sub = max(1, int(np.ceil(max(period * fast / 0.25, 2 * p, 32) / n_tau)))
    z = np.concatenate([r * y0[:n], y0[n:2 * n], [s]])
    Y = np.eye(2 * n)
    with single_blas_thread():
        count = fk.dead_zone_magnus_flow(z, T, omega, np.ascontiguousarray(Minv), C, Kcos, Ksin,
                                         Fcos, Fsin, B, ks_, es_, cs_, clear, r, s, sub, Y)
    if count < 0:
        raise SolverError(f"flow at omega = {omega:.9g}: more than 100000 switches in one period")
    if not (np.all(np.isfinite(z)) and np.all(np.isfinite(Y))):
        raise SolverError(f"flow at omega = {omega:.9g}: integration overflowed")
    y = np.concatenate([z[:n] / r, z[n:2 * n]])
    Y[:n] /= r
    Y[:, :n] *= r
    return y, Y


def _trig_real(Xc, h):
    """``sum_h Re(X_h e^{i h tau})`` as ``sum_{h>=0} Xcos[h] cos(h tau) + Xsin[h] sin(h tau)``
    (exact for any coefficients ``Xc`` (2p+1, ...) at harmonics ``h = -p..p``)."""
    p = int(np.max(np.abs(h)))
    shape = (p + 1,) + Xc.shape[1:]
    cos, sin = np.zeros(shape), np.zeros(shape)
    for j, hh in enumerate(h):
        a = abs(int(hh))
        cos[a] += Xc[j].real
        sin[a] += -np.sign(hh) * Xc[j].imag
    return np.ascontiguousarray(cos), np.ascontiguousarray(sin)


def _compiled_rhs(system, Minv, Kc, hK, Fc, hF):
    """The compiled right-hand side of :func:`flow`
    (:func:`solvers.floquet_kernels.dead_zone_flow_rhs`) for a linear system or one with
    :class:`solvers.nonlinear.DeadZoneSprings`; None for other force laws (Python then)."""
    from .floquet_kernels import dead_zone_flow_rhs, dead_zone_gap
    nl = system.nonlinear
    arrays = _dead_zone_arrays(system)
    if arrays is None:
        return None
    B, ks, es, cs, clear = arrays
    Kcos, Ksin = _trig_real(Kc, hK)
    Fcos, Fsin = _trig_real(Fc, hF)
    C = np.ascontiguousarray(system.C, dtype=float)
    Mi = np.ascontiguousarray(Minv, dtype=float)
    omega = float(system.omega)

    def rhs(t, y):
        return dead_zone_flow_rhs(t, y, omega, Mi, C, Kcos, Ksin, Fcos, Fsin, B, ks, es, cs,
                                  clear)

    if nl is not None:
        def gap(x, tau, i):
            return dead_zone_gap(x, tau, B, es, clear, i)
        rhs.gap = gap
    return rhs


def monodromy_orbit(system, solution, rtol: float = 1e-11, method: str = "dop853") -> np.ndarray:
    """Monodromy matrix along the trajectory that starts at a harmonic-balance state.

    ``solution`` is an :class:`~solvers.hb.solve.HBSolution` in physical coordinates; see
    :func:`flow` (``method``: "dop853" or the compiled "magnus"). The result carries the HB
    orbit's error; :func:`shoot_periodic` removes it.
    """
    if solution.Phi is not None:
        raise ValueError("monodromy_orbit needs a solution in physical coordinates")
    return flow(system, np.concatenate(solution.state(0.0)), solution.period, rtol,
                method)[1]


def shoot_periodic(system, y0: np.ndarray, period: float, tol: float = 1e-10,
                   maxiter: int = 20, rtol: float = 1e-12):
    """Periodic orbit by single shooting: Newton on ``y(T; y0) - y0`` with ``dy(T)/dy0`` the
    monodromy matrix (:func:`flow`). Returns ``(y0, Phi)`` at the converged orbit.

    Raises
    ------
    SolverError
        No convergence (message: omega, iteration, defect), or ``Phi - I`` singular.
    """
    y = np.array(y0, float)
    scale = max(float(np.abs(y).max()), 1e-300)
    for it in range(maxiter + 1):
        yT, Phi = flow(system, y, period, rtol)
        defect = float(np.abs(yT - y).max())
        if defect <= tol * scale:
            return y, Phi
        if it == maxiter:
            break
        try:
            y = y - np.linalg.solve(Phi - np.eye(y.size), yT - y)
        except np.linalg.LinAlgError:
            raise SolverError(f"shooting at omega = {system.omega:.9g}: Phi - I singular at "
                              f"iteration {it} (a multiplier is 1)") from None
    raise SolverError(f"shooting at omega = {system.omega:.9g}: no convergence in {maxiter} "
                      f"iterations (defect {defect:.3e})")


# ---------------------------------------------------------------------------- Hill
def hill(system, basis: HarmonicBasis, z: np.ndarray, select: str = "centroid",
         return_all: bool = False, coverage: bool = True):
    """Floquet exponents by Hill's method from the harmonic-balance Jacobian.

    Parameters
    ----------
    system : PeriodicSystem
    basis : HarmonicBasis
    z : array
        Harmonic coefficients of the periodic solution (any values for a linear system).
    select : {"centroid", "strip"}
        Eigenvalue selection: eigenvectors most concentrated on the central harmonics (harmonic
        centroid nearest 0), or smallest ``|Im lam|``.
    return_all : bool
        Also return all eigenvalues (array) for inspection.
    coverage : bool
        For dead-zone springs, build the Jacobian harmonics from the contact fraction of each
        AFT cell (second order in the switching times; see :func:`solvers.hb.hill_blocks`).

    Returns
    -------
    FloquetResult (and the eigenvalues if ``return_all``)
    """
    n, H = basis.n, basis.H
    L = 2 * H + 1
    N = L * n
    with single_blas_thread():
        Mb, Cb, Kb = hill_blocks(system, basis, z, coverage=coverage)
        Minv = np.linalg.inv(system.M)
        MiK = np.einsum("ij,kjml->kiml", Minv, Kb).reshape(N, N)
        MiC = np.einsum("ij,kjml->kiml", Minv, Cb).reshape(N, N)
        A = np.zeros((2 * N, 2 * N), dtype=complex)
        A[:N, N:] = np.eye(N)
        A[N:, :N] = -MiK
        A[N:, N:] = -MiC
        lam, V = _hill_eig(A, basis)
    if not np.all(np.isfinite(lam)):
        raise SolverError(f"Hill's method at omega = {system.omega:.9g}: eigenvalues not finite")
    k = basis.k.astype(float)
    w = (np.abs(V[:N]) ** 2).reshape(L, n, 2 * N).sum(axis=1)      # (L, 2N)
    centroid = (k[:, None] * w).sum(axis=0) / w.sum(axis=0)
    Om = basis.solution_frequency(system.omega)
    if select == "centroid":
        order = np.lexsort((np.abs(lam.imag), np.abs(centroid)))
        order = _one_per_family(lam, order, 2 * n, Om)
    elif select == "strip":
        order = np.argsort(np.abs(lam.imag))
    else:
        raise ValueError(f"select = {select!r}: expected 'centroid' or 'strip'")
    chosen = lam[order[: 2 * n]]
    T = 2 * np.pi / Om
    res = _result(np.exp(chosen * T), T, "hill-" + select, exponents=chosen)
    return (res, lam) if return_all else res


def _real_harmonic_transform(basis: HarmonicBasis):
    """``T`` (L, L) taking real cosine/sine coefficients ``(a_k, b_k)`` of a real signal to its
    complex harmonics ``X_{+-k} = a_k -+ i b_k`` (rows and columns in the order of
    ``basis.k``), and ``T^-1``."""
    k = basis.k
    L = k.size
    pos = {int(kk): j for j, kk in enumerate(k)}
    T = np.zeros((L, L), complex)
    Ti = np.zeros((L, L), complex)
    for j, kk in enumerate(k):
        kk = int(kk)
        if kk == 0:
            T[j, j] = Ti[j, j] = 1.0
        elif kk > 0:
            m = pos[-kk]                    # column j: a_k, column m: b_k
            T[j, j], T[j, m], T[m, j], T[m, m] = 1.0, -1j, 1.0, 1j
            Ti[j, j], Ti[j, m], Ti[m, j], Ti[m, m] = 0.5, 0.5, 0.5j, -0.5j
    return T, Ti


def _hill_eig(A: np.ndarray, basis: HarmonicBasis):
    """Eigenvalues and right eigenvectors of Hill's first-order matrix ``A`` (2N, 2N).

    The perturbation equation is real, so ``A`` commutes with the conjugation of real signals
    (``A[-k, -l] = conj A[k, l]`` blockwise) and ``T^-1 A T`` is real in the cosine/sine
    coefficients (:func:`_real_harmonic_transform`): the real QR algorithm (about four times
    cheaper than the complex one) gives the same spectrum, and ``T`` takes its eigenvectors
    back to complex harmonics. A matrix that is not of that form (imaginary part above
    ``1e-12`` of its largest entry after the transform) is solved as it is."""
    L, n = 2 * basis.H + 1, basis.n
    T, Ti = _real_harmonic_transform(basis)
    A6 = A.reshape(2, L, n, 2, L, n)
    Ar = np.einsum("ab,xbiycj,cd->xaiydj", Ti, A6, T, optimize=True).reshape(A.shape)
    if np.abs(Ar.imag).max() > 1e-12 * max(np.abs(Ar).max(), 1e-300):
        return sla.eig(A, check_finite=False)
    lam, Vr = sla.eig(np.ascontiguousarray(Ar.real), check_finite=False, overwrite_a=True)
    V = np.einsum("ab,xbic->xaic", T, Vr.reshape(2, L, n, -1), optimize=True)
    return lam, V.reshape(Vr.shape)


def _one_per_family(lam, order, m, Om, tol=1e-4):
    """The first ``m`` of ``order`` without two copies ``lam + i k Om`` (``k != 0``) of one
    exponent: at a period doubling the copies ``sigma -+ i Om / 2`` of a real negative multiplier
    have the same centroid magnitude 1/2, and taking both would leave out another exponent.
    ``tol`` (relative to ``Om``) is above the truncation error of the copies (~1e-7 at H = 6);
    a complex pair within it of the strip edge has equal moduli, so dropping one member of it
    leaves ``max |mu|`` unchanged."""
    out = []
    for j in order:
        dup = False
        for c in out:
            d = lam[j] - lam[c]
            k = np.round(d.imag / Om)
            if k != 0 and abs(d - 1j * k * Om) <= tol * Om:
                dup = True
                break
        if not dup:
            out.append(j)
            if len(out) == m:
                break
    if len(out) < m:
        out += [j for j in order if j not in out][: m - len(out)]
    return np.array(out)


def hill_solution(system, solution, select: str = "centroid") -> FloquetResult:
    """:func:`hill` for an :class:`~solvers.hb.solve.HBSolution` of ``system``."""
    return hill(system, solution.basis, solution.z, select)


# ---------------------------------------------------------------------------- bifurcations
def classify_crossing(mu_a: np.ndarray, mu_b: np.ndarray, angle_tol: float = 1e-3) -> list[str]:
    """Bifurcations between two consecutive sets of multipliers.

    The number of multipliers outside the unit circle is compared; the multipliers that crossed
    are the outside ones (of the side with more) nearest the circle. Their angle gives the type:
    ``"fold"`` (real, +1; also branch points), ``"period-doubling"`` (real, -1),
    ``"neimark-sacker"`` (complex pair, reported once).

    Returns
    -------
    list of str (empty if nothing crossed)
    """
    mu_a, mu_b = np.asarray(mu_a), np.asarray(mu_b)
    na, nb = int(np.sum(np.abs(mu_a) > 1)), int(np.sum(np.abs(mu_b) > 1))
    if na == nb:
        return []
    mu = mu_b if nb > na else mu_a
    out = mu[np.abs(mu) > 1]
    crossed = out[np.argsort(np.abs(out))][: abs(nb - na)]
    kinds = []
    pairs = 0
    for m in crossed:
        ang = abs(np.angle(m))
        if ang < angle_tol:
            kinds.append("fold")
        elif ang > np.pi - angle_tol:
            kinds.append("period-doubling")
        else:
            pairs += 1
    kinds += ["neimark-sacker"] * ((pairs + 1) // 2)
    return kinds


# ---------------------------------------------------------------------------- boundaries
def boundary_function(Phi: np.ndarray, kind: str) -> float:
    """``det(Phi - I)`` (kind ``"+1"``) or ``det(Phi + I)`` (kind ``"-1"``): zero when a
    multiplier equals +1 / -1; changes sign when a real multiplier crosses it."""
    s = {"+1": -1.0, "-1": 1.0}.get(kind)
    if s is None:
        raise ValueError(f"kind = {kind!r}: expected '+1' or '-1'")
    return float(np.linalg.det(Phi + s * np.eye(Phi.shape[0])).real)


def find_boundaries(phi_at: Callable[[float], np.ndarray], grid: np.ndarray,
                    kinds=("+1", "-1"), xtol: float = 1e-13) -> dict:
    """Parameter values where a multiplier equals +1 or -1 (transition curves).

    Parameters
    ----------
    phi_at : callable
        ``p -> monodromy matrix``.
    grid : array
        Increasing scan values; consecutive boundaries of the same kind must be at least one
        grid interval apart (otherwise a pair of roots is missed).
    kinds : sequence of {"+1", "-1"}
    xtol : float
        Absolute tolerance of Brent's method on ``p``.

    Returns
    -------
    dict kind -> increasing array of roots
    """
    grid = np.asarray(grid, dtype=float)
    cache = {}

    def phi(p):      # each monodromy once: Brent's end points are grid points
        p = float(p)
        if p not in cache:
            cache[p] = phi_at(p)
        return cache[p]

    phis = [phi(p) for p in grid]
    out = {}
    for kind in kinds:
        g = np.array([boundary_function(P, kind) for P in phis])
        roots = []
        for i in range(len(grid) - 1):
            if g[i] == 0.0:
                roots.append(grid[i])
            elif g[i] * g[i + 1] < 0:
                roots.append(brentq(lambda p: boundary_function(phi(p), kind), grid[i],
                                    grid[i + 1], xtol=xtol, rtol=4 * np.finfo(float).eps))
        out[kind] = np.array(roots)
    return out
