"""Periodic steady state by shooting: one linear solve (LTV) or Newton on the period map (NLTV).

For ``M x'' + C x' + K(tau) x + f_nl(x, x', tau) = F(tau)``, ``tau = omega t``, the periodic
orbit through the section ``t = 0`` is the fixed point of the period map ``P(y0) = y(T; y0)``,
``y = [x, v]``:

* **linear** (no nonlinear force): ``P(y0) = Phi y0 + y_p(T)`` with the monodromy matrix
  ``Phi`` and the forced response from rest ``y_p``, so ``y0 = (I - Phi)^{-1} y_p(T)``. Both come
  from one integration of the matrix ODE of the *augmented* system (a constant coordinate
  ``x_{n+1} = 1`` that carries the forcing, ``K_aug = [[K, -F], [0, 0]]``) with the
  sixth-order Magnus integrator of :class:`solvers.floquet.MagnusMonodromy` (the default: its
  exponential carries the oscillation, so its steps follow the coefficients, not the fastest
  mode) or the fixed-step Gauss-Legendre kernel of :mod:`solvers.floquet_kernels` (order 8,
  A-stable; ``propagator="gauss"``), ``K`` and ``F`` read by trigonometric interpolation of
  their samples -- the meaning of the integrators of :mod:`solvers.ode` and of harmonic
  balance. The propagators at the output samples are kept on
  the way, so the sampled orbit is ``Y(t_k) [y0, 1]`` without a second integration. The Floquet
  multipliers are the eigenvalues of ``Phi``. ``I - Phi`` singular (a multiplier 1: a
  rigid-body mode, or an exact parametric boundary) is a :class:`SolverError`.
* **Newton** (a nonlinear force, e.g. :class:`~solvers.nonlinear.DeadZoneSprings`): Newton on
  ``P(y0) - y0`` with the Jacobian ``Phi - I`` from the variational equations
  (:func:`solvers.floquet.flow`, DOP853 restarted at every contact switch), from a given state
  (e.g. a harmonic-balance solution) or from a short transient (:func:`solvers.ode.integrate`);
  the converged orbit is then sampled with :func:`solvers.ode.integrate` (events located) and its
  multipliers are the eigenvalues of the last ``Phi``.
* **transient**: :func:`solvers.steady_state.steady_state` (integrate until the section
  repeats), for cross-checks and for responses that are not of the excitation's period.

All return a :class:`PeriodicOrbit`, a :class:`~solvers.steady_state.SteadyState` with the
multipliers, the monodromy matrix and the method added.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from solvers import floquet_kernels as fk
from solvers.errors import SolverError
from solvers.floquet import MagnusMonodromy, flow, gauss_legendre_tableau
from solvers.fourier import real_coefficients, trig_interpolate
from solvers.hb.threads import single_blas_thread
from solvers.ode import compile_system, integrate
from solvers.ode.model import CompiledSystem
from solvers.ode.trajectory import Events
from solvers.periodic import PeriodicSystem
from solvers.reduction import split_rigid
from solvers.steady_state import SteadyState, steady_state

METHODS = ("auto", "linear", "newton", "transient")

#: Integrators of the linear method's propagators, and the one ``propagator=None`` takes.
PROPAGATORS = ("magnus", "gauss")
DEFAULT_PROPAGATOR = "magnus"

#: The Magnus propagators take this many times the steps of
#: :meth:`solvers.floquet.MagnusMonodromy.steps` (the stability chart's rule, made for
#: multipliers): sixth order, so each doubling divides the error by ~64. Measured against
#: Gauss-Legendre at ``h_omega = 0.1`` on the free pair of ``tests/test_numerics_hardening.py``
#: (orbit error / peak-to-peak): 2e-9 at 1x, 3e-11 at 2x, 5e-13 at 4x, 5e-14 at 8x; on the
#: shipped spur pair (512 samples) 4e-12 at 4x, in 0.08 s against 0.32 s for Gauss-Legendre.
MAGNUS_STEP_FACTOR = 4

#: ``I - Phi`` is taken as singular when its condition number exceeds this.
SINGULAR_COND = 1e10


@dataclass
class PeriodicOrbit(SteadyState):
    """A :class:`~solvers.steady_state.SteadyState` found by shooting.

    Extra attributes
    ----------------
    multipliers : (2n,) complex array
        Floquet multipliers of the orbit, by decreasing modulus (empty for
        ``method="transient"``).
    monodromy : (2n, 2n) array or None
        ``Phi = dy(T)/dy(0)``, ``y = [x, v]``.
    method : str
        ``"linear"``, ``"newton"`` or ``"transient"``.
    iterations : int
        Newton iterations (0 for the linear solve).
    wall_time : float
        Seconds spent.

    For shooting, ``n_periods`` counts the period integrations (transient, Newton evaluations and
    the sampling), ``error`` is the relative defect ``|P(y0) - y0| / |y0|`` of the accepted
    section (scaled state ``(x, v / omega)``) and ``history`` the defect per Newton iteration.
    """

    multipliers: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=complex))
    monodromy: Optional[np.ndarray] = None
    method: str = ""
    iterations: int = 0
    wall_time: float = 0.0

    @property
    def max_multiplier(self) -> float:
        """``max |mu|`` (< 1: asymptotically stable orbit); NaN when not computed."""
        return float(np.max(np.abs(self.multipliers))) if self.multipliers.size else np.nan

    def is_stable(self, tol: float = 1e-9) -> bool:
        """``max |mu| < 1 + tol``."""
        return self.max_multiplier < 1.0 + tol


def periodic_orbit(system, *, method: str = "auto", backend: str = "auto", rtol: float = 1e-10,
                   x0=None, v0=None, tol: float = 1e-10, max_iter: int = 20,
                   transient_periods: int = 10, samples: int = 64,
                   propagator: Optional[str] = None, h_omega: float = 0.5, stages: int = 4,
                   **integrate_kwargs) -> PeriodicOrbit:
    """Periodic steady state of ``system`` (excitation period ``T``), sections at ``t = 0``.

    Parameters
    ----------
    system : PeriodicSystem or CompiledSystem
    method : {"auto", "linear", "newton", "transient"}
        ``"auto"``: ``"linear"`` without a nonlinear force, else ``"newton"``.
    backend : str
        Integrator of :func:`solvers.ode.integrate` for the transient start, the sampling of a
        Newton orbit and ``method="transient"`` (the linear method uses the Gauss-Legendre
        kernel and no backend).
    rtol : float
        Relative tolerance of the adaptive integrations (integrate and the variational flow).
    x0, v0 : arrays, optional
        Newton / transient start (e.g. a harmonic-balance state at ``t = 0``); default for Newton:
        the state after ``transient_periods`` periods from the static state.
    tol : float
        Newton: accept when the relative defect of the scaled section state is below ``tol``.
        Transient: as :func:`~solvers.steady_state.steady_state`.
    max_iter : int
        Newton iterations (transient: ``max_periods = max_iter`` if given as such; see
        ``integrate_kwargs``).
    transient_periods : int
        Periods of time integration before Newton when no start is given.
    samples : int
        Samples per period of the returned orbit.
    propagator : {"magnus", "gauss"}, optional
        Linear method: the integrator of the propagators (None: :data:`DEFAULT_PROPAGATOR`).
        ``"magnus"`` (the default): sixth order,
        :meth:`solvers.floquet.MagnusMonodromy.propagators`, :data:`MAGNUS_STEP_FACTOR` times
        the steps of its stability rule and at least one per output sample; on the shipped spur
        pair (11 modes, 512 samples) within 1e-10 of Gauss-Legendre at ``h_omega = 0.5`` per
        coordinate's peak-to-peak at a quarter of its time (``tests/test_shooting.py``,
        ``benchmarks/dte_steady_state.py``). ``"gauss"``: order ``2 stages`` with ``h_omega``.
    h_omega : float
        Linear method, ``propagator="gauss"``: Gauss-Legendre step times the fastest rate of
        the system (``sqrt(max |eig M^-1 K|) + max |eig M^-1 C| + H_max omega``). With 4
        stages (order 8) 0.5 gives orbit and multipliers within 1e-14 of a run at 0.05 on
        ``random_ltv(n=11)`` (7e-13 at 1.2; :mod:`solvers.floquet` uses 0.15 for its
        monodromy).
    stages : int
        Gauss-Legendre stages (order ``2 stages``).
    **integrate_kwargs
        Passed to :func:`solvers.ode.integrate` (``atol``, ``options``, ...) or, for
        ``method="transient"``, to :func:`~solvers.steady_state.steady_state` (``max_periods``,
        ...).

    Raises
    ------
    SolverError
        ``I - Phi`` singular (message: the multiplier near 1 and omega), or Newton not converged
        (message: omega, iteration, defect).
    """
    import time
    start = time.perf_counter()
    model = system if isinstance(system, CompiledSystem) else compile_system(system)
    psys = model.system
    if method not in METHODS:
        raise ValueError(f"method = {method!r}: one of {', '.join(map(repr, METHODS))}")
    if samples < 2:
        raise ValueError(f"samples = {samples}: need >= 2")
    propagator = DEFAULT_PROPAGATOR if propagator is None else propagator
    if propagator not in PROPAGATORS:
        raise ValueError(f"propagator = {propagator!r}: one of "
                         f"{', '.join(map(repr, PROPAGATORS))}")
    if method == "auto":
        method = "linear" if psys.nonlinear is None else "newton"
    if method == "transient":
        ss = steady_state(model, x0=x0, v0=v0, backend=backend, tol=tol, samples=samples,
                          rtol=rtol, **integrate_kwargs)
        out = _wrap(ss, None, "transient", 0)
    else:
        for key in ("phase", "t_eval", "samples_per_period", "modes0", "t0"):
            if integrate_kwargs.get(key) is not None:
                raise ValueError(f"periodic_orbit(method={method!r}) takes sections at t = 0 "
                                 f"with tau = omega t; {key!r} is not supported")
        if method == "linear":
            if psys.nonlinear is not None:
                raise ValueError("method='linear': the system has a nonlinear force; use "
                                 "method='newton'")
            split = split_rigid(psys)
            prop = (propagator, h_omega, stages)
            out = _linear(psys, samples, prop) if split is None else \
                _linear_split(psys, split, samples, prop)
        else:
            out = _newton(model, backend, rtol, x0, v0, tol, max_iter, transient_periods,
                          samples, integrate_kwargs)
    out.wall_time = time.perf_counter() - start
    return out


# ---------------------------------------------------------------------------- linear
def augmented(system: PeriodicSystem) -> PeriodicSystem:
    """The homogeneous system of ``n + 1`` coordinates whose last one is constant
    (``x_{n+1}'' = 0``) and carries the forcing: ``K_aug = [[K, -F], [0, 0]]``,
    ``M_aug = diag(M, 1)``, ``C_aug = diag(C, 0)``. With ``x_{n+1} = 1`` its solutions are those of
    the forced system; its monodromy holds ``Phi`` and the forced response from rest."""
    n = system.n
    n_tau = max(system.K_samples.shape[0], system.F_samples.shape[0])
    if n_tau % system.K_samples.shape[0] or n_tau % system.F_samples.shape[0]:
        raise ValueError(f"K and F sample counts {system.K_samples.shape[0]}, "
                         f"{system.F_samples.shape[0]}: one must divide the other")
    Ks = _resample(system.K_samples, n_tau)
    Fs = _resample(system.F_samples, n_tau)
    K = np.zeros((n_tau, n + 1, n + 1))
    K[:, :n, :n] = Ks
    K[:, :n, n] = -Fs
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = system.M
    M[n, n] = 1.0
    C = np.zeros((n + 1, n + 1))
    C[:n, :n] = system.C
    return PeriodicSystem(M, C, K, np.zeros((n_tau, n + 1)), system.omega)


def _resample(samples, n_tau):
    """The trigonometric interpolant of ``samples`` (:func:`solvers.fourier.trig_interpolate`)
    on ``n_tau`` points (a multiple of their count: the interpolant is unchanged)."""
    if samples.shape[0] == n_tau:
        return samples
    return trig_interpolate(samples, 2 * np.pi * np.arange(n_tau) / n_tau)


def _trig_stacks(S):
    """Cosine/sine stacks (:func:`solvers.fourier.real_coefficients`) of samples ``S``
    (n_tau, n, n), the harmonics that are FFT round-off dropped (as the integrators do)."""
    Pc, Ps = real_coefficients(S)
    big = np.max(np.abs(np.concatenate([Pc, Ps], axis=1)), axis=(1, 2))
    keep = np.flatnonzero(big > 1e-14 * max(big.max(), 1e-300))
    last = int(keep.max()) if keep.size else 0
    return np.ascontiguousarray(Pc[:last + 1]), np.ascontiguousarray(Ps[:last + 1])


def propagators(system: PeriodicSystem, samples: int, h_omega: float = 0.5, stages: int = 4,
                propagator: Optional[str] = None):
    """Propagators ``Y(t_k)``, ``t_k = k T / samples``, k = 1..samples, of the augmented system
    (:func:`augmented`), state ``[x, x_{n+1}, v, v_{n+1}]``; ``Y(T)`` is the last; and the
    steps taken (``propagator`` None: :data:`DEFAULT_PROPAGATOR`). ``"gauss"``: one pass of the Gauss-Legendre kernel with at least
    ``T w_fast / h_omega`` steps per period; ``"magnus"``: the sixth-order Magnus integrator
    (:meth:`solvers.floquet.MagnusMonodromy.propagators`, its own step rule)."""
    aug = augmented(system)
    if (DEFAULT_PROPAGATOR if propagator is None else propagator) == "magnus":
        magnus = MagnusMonodromy(aug)
        omega = float(system.omega)
        return magnus.propagators(omega, samples, MAGNUS_STEP_FACTOR * magnus.steps(omega))
    Minv = np.linalg.inv(aug.M)
    S = np.ascontiguousarray(np.einsum("ij,tjk->tik", Minv, aug.K_samples))
    Q = np.ascontiguousarray(Minv @ aug.C)
    Pc, Ps = _trig_stacks(S)
    omega = float(system.omega)
    T = 2 * np.pi / omega
    lam = float(np.max(np.abs(np.linalg.eigvals(S[:, :system.n, :system.n]))))
    fast = np.sqrt(max(lam, 0.0)) + float(np.max(np.abs(np.linalg.eigvals(Q))) if Q.size
                                          else 0.0) + (Pc.shape[0] - 1) * omega
    steps = max(16, int(np.ceil(T * fast / h_omega)))
    sub = max(1, int(np.ceil(steps / samples)))
    a, b, c = gauss_legendre_tableau(stages)
    m = 2 * aug.n
    Y = np.eye(m)
    out = np.empty((samples, m, m))
    dummy = np.zeros((1, aug.n, aug.n))
    with single_blas_thread():
        for k in range(samples):
            tb = np.array([k * T / samples, (k + 1) * T / samples])
            fk.gauss_integrate(tb, sub, omega, 0, Pc, Ps, dummy, Q, a, b, c, Y)
            out[k] = Y
    if not np.all(np.isfinite(out)):
        raise SolverError(f"shooting at omega = {omega:.9g}: the propagator overflowed")
    return out, sub * samples


def _linear(system: PeriodicSystem, samples: int, prop) -> PeriodicOrbit:
    """Linear shooting; ``prop = (propagator, h_omega, stages)``."""
    propagator, h_omega, stages = prop
    n = system.n
    omega = float(system.omega)
    T = system.period
    Ys, steps = propagators(system, samples, h_omega, stages, propagator)
    idx = np.r_[0:n, n + 1:2 * n + 1]          # [x, v] inside [x, x_{n+1}, v, v_{n+1}]
    YT = Ys[-1]
    Phi = YT[np.ix_(idx, idx)]
    yp = YT[idx, n]
    mu = np.linalg.eigvals(Phi)
    order = np.lexsort((-mu.imag, -np.abs(mu)))
    mu = mu[order]
    A = np.eye(2 * n) - Phi
    cond = np.linalg.cond(A)
    if not np.isfinite(cond) or cond > SINGULAR_COND:
        j = int(np.argmin(np.abs(mu - 1.0)))
        raise SolverError(
            f"shooting at omega = {omega:.9g}: I - Phi is singular (cond = {cond:.3g}): "
            f"Floquet multiplier {mu[j]:.12g} (|mu - 1| = {abs(mu[j] - 1):.3g}) equals 1 -- a "
            "rigid-body mode (singular mean stiffness: constrain or project it out) or an exact "
            "parametric boundary; no unique periodic orbit")
    y0 = np.linalg.solve(A, yp)
    z0 = np.concatenate([y0[:n], [1.0], y0[n:], [0.0]])
    Z = np.concatenate([z0[None], (Ys[:-1] @ z0)], axis=0)
    x, v = Z[:, :n], Z[:, n + 1:2 * n + 1]
    zT = YT @ z0
    yT = np.concatenate([zT[:n], zT[n + 1:2 * n + 1]])
    closure = _rel(yT, y0, omega, n)
    t = np.arange(samples) * T / samples
    return PeriodicOrbit(t=t, x=x, v=v, period=T, multiple=1, n_periods=1, error=closure,
                         closure=closure, history=np.zeros(0), events=Events.empty(n),
                         modes=np.zeros(0, dtype=np.int64),
                         backend="magnus6" if propagator == "magnus" else f"gauss{2 * stages}",
                         outputs=dict(system.outputs), multipliers=mu, monodromy=Phi,
                         method="linear", iterations=0)


def _linear_split(system, split, samples, prop) -> PeriodicOrbit:
    """:func:`_linear` for a system with free rigid-body motions (a free torsional pair): the
    elastic part by shooting, the rigid part in closed form with zero mean
    (:class:`~solvers.reduction.RigidSplit`); the monodromy is the exact one of the whole system,
    with the multipliers 1 (twice per rigid motion: a Jordan block) of the free motions."""
    el = _linear(split.elastic, samples, prop)
    T, omega = system.period, float(system.omega)
    r = split.n_rigid
    hmax = (split.f_rigid.shape[0] - 1) // 2
    Fh = real_coefficients(split.f_rigid, hmax) if hmax else None
    theta = omega * el.t
    qr = np.zeros((samples, r))
    vr = np.zeros((samples, r))
    if Fh is not None:
        a, b = Fh
        for h in range(1, hmax + 1):
            c, s_ = np.cos(h * theta)[:, None], np.sin(h * theta)[:, None]
            w2 = (h * omega) ** 2
            qr -= (a[h] * c + b[h] * s_) / w2
            vr -= (-a[h] * s_ + b[h] * c) * (h * omega) / w2
    x = split.physical(qr, el.x)
    v = split.physical(vr, el.v)
    n, m = system.n, split.Phi.shape[1]
    W = np.concatenate([split.U, split.Phi], axis=1)          # x = W q, q = W^T M x
    Pq = np.zeros((2 * n, 2 * n))
    Pq[:r, :r] = np.eye(r)
    Pq[:r, n:n + r] = T * np.eye(r)
    Pq[n:n + r, n:n + r] = np.eye(r)
    Pe = el.monodromy
    ie = np.r_[r:n, n + r:2 * n]
    Pq[np.ix_(ie, ie)] = Pe
    S = np.zeros((2 * n, 2 * n))
    S[:n, :n] = W
    S[n:, n:] = W
    Sinv = np.zeros((2 * n, 2 * n))
    WtM = W.T @ system.M
    Sinv[:n, :n] = WtM
    Sinv[n:, n:] = WtM
    Phi = S @ Pq @ Sinv
    mu = np.concatenate([el.multipliers, np.ones(2 * r, dtype=complex)])
    mu = mu[np.lexsort((-mu.imag, -np.abs(mu)))]
    del m
    return PeriodicOrbit(t=el.t, x=x, v=v, period=T, multiple=1, n_periods=1, error=el.error,
                         closure=el.closure, history=np.zeros(0), events=Events.empty(n),
                         modes=np.zeros(0, dtype=np.int64), backend=el.backend,
                         outputs=dict(system.outputs), multipliers=mu, monodromy=Phi,
                         method="linear", iterations=0)


def _rel(a, b, omega, n):
    """Relative max-norm difference of two states in the scaled form ``(x, v / omega)``."""
    s = np.concatenate([b[:n], b[n:] / omega])
    d = np.concatenate([a[:n] - b[:n], (a[n:] - b[n:]) / omega])
    return float(np.max(np.abs(d)) / max(np.max(np.abs(s)), 1e-300))


# ---------------------------------------------------------------------------- Newton
def _newton(model, backend, rtol, x0, v0, tol, max_iter, transient_periods, samples,
            integrate_kwargs) -> PeriodicOrbit:
    psys = model.system
    n = model.n
    omega = float(psys.omega)
    T = model.period
    n_periods = 0
    if x0 is None and v0 is None and transient_periods > 0:
        tr = integrate(model, (0.0, transient_periods * T), backend=backend, rtol=rtol,
                       samples_per_period=1, **integrate_kwargs)
        y = np.concatenate([tr.x_final, tr.v_final])
        n_periods += transient_periods
    else:
        x = model.static_state() if x0 is None else np.asarray(x0, dtype=float)
        v = np.zeros(n) if v0 is None else np.asarray(v0, dtype=float)
        y = np.concatenate([x, v])
    W = np.concatenate([np.ones(n), np.full(n, 1.0 / omega)])    # scaled state weights
    history = []
    fl_rtol = min(rtol, 1e-10)
    yT, Phi = flow(psys, y, T, fl_rtol)
    n_periods += 1
    for it in range(max_iter + 1):
        r = yT - y
        defect = float(np.max(np.abs(W * r)) / max(np.max(np.abs(W * y)), 1e-300))
        history.append(defect)
        if defect <= tol:
            break
        if it == max_iter:
            raise SolverError(f"shooting at omega = {omega:.9g}: Newton did not converge in "
                              f"{max_iter} iterations (iteration {it}: relative defect "
                              f"{defect:.3e} > tol = {tol:.3g})")
        try:
            dy = np.linalg.solve(Phi - np.eye(2 * n), -r)
        except np.linalg.LinAlgError:
            raise SolverError(f"shooting at omega = {omega:.9g}: Phi - I singular at Newton "
                              f"iteration {it} (a multiplier is 1; defect {defect:.3e})") from None
        # damped step: halve while the defect grows (piecewise-smooth period map)
        lam = 1.0
        for _ in range(6):
            y_try = y + lam * dy
            yT_try, Phi_try = flow(psys, y_try, T, fl_rtol)
            n_periods += 1
            r_try = yT_try - y_try
            d_try = float(np.max(np.abs(W * r_try)) / max(np.max(np.abs(W * y_try)), 1e-300))
            if d_try < defect or d_try <= tol:
                break
            lam *= 0.5
        y, yT, Phi = y_try, yT_try, Phi_try
    mu = np.linalg.eigvals(Phi)
    mu = mu[np.lexsort((-mu.imag, -np.abs(mu)))]
    tr = integrate(model, (0.0, T), y[:n], y[n:], backend=backend, rtol=rtol,
                   samples_per_period=samples, **integrate_kwargs)
    n_periods += 1
    yS = np.concatenate([tr.x_final, tr.v_final])
    closure = _rel(yS, y, omega, n)
    ev = tr.events
    keep = ev.t < T
    return PeriodicOrbit(t=tr.t[:samples], x=tr.x[:samples], v=tr.v[:samples], period=T,
                         multiple=1, n_periods=n_periods, error=history[-1], closure=closure,
                         history=np.array(history),
                         events=Events(ev.t[keep], ev.spring[keep], ev.kind[keep], ev.x[keep],
                                       ev.v[keep]),
                         modes=model.initial_modes(0.0, y[:n], y[n:], omega),
                         backend=tr.backend, outputs=dict(tr.outputs), multipliers=mu,
                         monodromy=Phi, method="newton", iterations=len(history) - 1)


def _wrap(ss: SteadyState, Phi, method, iterations) -> PeriodicOrbit:
    return PeriodicOrbit(t=ss.t, x=ss.x, v=ss.v, period=ss.period, multiple=ss.multiple,
                         n_periods=ss.n_periods, error=ss.error, closure=ss.closure,
                         history=ss.history, events=ss.events, modes=ss.modes,
                         backend=ss.backend, outputs=dict(ss.outputs), monodromy=Phi,
                         method=method, iterations=iterations)
