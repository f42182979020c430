"""Periodic steady state by time integration (brute-force shooting on the Poincare map).

From an initial state (default: the static state under the mean load and stiffness) the
system is integrated period by period of the base phase. The state ``s = (x, v / omega)`` at
the Poincare sections ``t0 + k T`` is compared with the one ``m`` periods earlier
(``m = 1 .. max_multiple`` finds subharmonic responses of period ``m T``); the error of the
section is estimated from the change ``d_k`` and its contraction ratio
``r = d_k / d_{k-1}`` as ``d_k / (1 - min(r, 0.9))`` (the distance to the fixed point of a
geometric sequence; capped because near the integrator's noise floor the ratio is random),
and the run stops when it is below ``tol`` relative to ``max |s|``. Choose ``tol`` above the
integrator's noise (about ``10 rtol``); for Floquet multipliers above 0.9 the estimate is
optimistic. One response period is
then integrated from the last section and sampled uniformly; :meth:`SteadyState.harmonics`
gives the Fourier coefficients of any output.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping, Optional

import numpy as np

from solvers.errors import SolverError
from solvers.fourier import fourier_coefficients
from solvers.ode import Phase, compile_system, integrate
from solvers.ode.model import CompiledSystem
from solvers.ode.trajectory import Events


class SteadyStateNotReached(SolverError):
    """No periodic state within ``max_periods``; ``x``, ``v``, ``t`` hold the last section
    and ``history`` the section changes."""

    def __init__(self, message, t, x, v, modes, history):
        super().__init__(message)
        self.t, self.x, self.v, self.modes, self.history = t, x, v, modes, history


@dataclass
class SteadyState:
    """One period of a periodic steady response.

    Attributes
    ----------
    t : (n_s,) array
        Uniform sample times over one response period from the section ``t[0]`` (end point
        excluded).
    x, v : (n_s, n) arrays
        The response at the samples.
    period : float
        Response period ``multiple * T`` [s].
    multiple : int
        1 for a response with the period of the excitation, ``m`` for a subharmonic one.
    n_periods : int
        Excitation periods integrated until the section repeated to ``tol``.
    error : float
        Estimated relative error of the section state when it was accepted.
    closure : float
        Relative difference of the state after the sampled period from its start.
    history : (n_periods,) array
        Relative section change ``d_k`` (multiple 1) per period: the convergence history.
    events : Events
        Contact changes during the sampled period.
    modes : (n_c,) int array
        Spring branches at ``t[0]``.
    backend : str
    outputs : mapping
        The system's output maps.
    """

    t: np.ndarray
    x: np.ndarray
    v: np.ndarray
    period: float
    multiple: int
    n_periods: int
    error: float
    closure: float
    history: np.ndarray
    events: Events
    modes: np.ndarray
    backend: str
    outputs: Mapping[str, np.ndarray] = field(default_factory=dict)

    def output(self, which) -> np.ndarray:
        """Output ``B x`` at the samples (n_s, n_out); ``which`` a name of the system's
        outputs, a matrix (n_out, n) or a row (n,)."""
        B = self.outputs[which] if isinstance(which, str) else which
        B = np.atleast_2d(np.asarray(B, dtype=float))
        return self.x @ B.T

    def harmonics(self, which, n_harmonics: int) -> np.ndarray:
        """Complex Fourier coefficients ``Y_h``, h = -H..H, index ``H + h``, with
        ``y(t) = sum_h Y_h exp(i h 2 pi (t - t[0]) / period)``; for a response with the
        excitation's period (``multiple == 1``) and ``tau(t[0]) = 0 mod 2 pi`` these are the
        coefficients in the phase ``tau``, as in :meth:`PeriodicSystem.F_fourier`."""
        y = self.output(which)
        ns = y.shape[0]
        H = int(n_harmonics)
        if not 0 <= H < ns / 2:
            raise ValueError(f"n_harmonics = {H}: must be in [0, {int(np.ceil(ns / 2)) - 1}] "
                             f"for {ns} samples per period")
        return fourier_coefficients(y, H)

    def amplitude(self, which) -> np.ndarray:
        """Half the peak-to-peak value of each output over the period."""
        y = self.output(which)
        return 0.5 * (y.max(axis=0) - y.min(axis=0))


def steady_state(system, x0=None, v0=None, backend: str = "auto", tol: float = 1e-8,
                 max_periods: int = 1000, samples: int = 64, max_multiple: int = 1,
                 t0: float = 0.0, periods_per_call: Optional[int] = None,
                 **integrate_kwargs) -> SteadyState:
    """Periodic steady state of ``system`` by integrating period by period.

    Parameters
    ----------
    system : PeriodicSystem or CompiledSystem
    x0, v0 : arrays, optional
        Initial state (default: static state at the mean stiffness, at rest).
    backend : str
        As :func:`solvers.ode.integrate`.
    tol : float
        Relative error of the Poincare section state at which it is accepted.
    max_periods : int
        Give up (:class:`SteadyStateNotReached`) after this many excitation periods.
    samples : int
        Samples per excitation period of the returned response.
    max_multiple : int
        Look for responses of period up to ``max_multiple`` excitation periods.
    t0 : float
        Start time; the sections are at ``t0 + k T``.
    periods_per_call : int, optional
        Periods per call of the integrator (default: 4, doubling up to 32).
    **integrate_kwargs
        Passed to :func:`solvers.ode.integrate` (``rtol``, ``atol``, ``options``, ``phase``
        as a float offset, ...).
    """
    model = system if isinstance(system, CompiledSystem) else compile_system(system)
    phase = integrate_kwargs.get("phase")
    if phase is not None and not Phase.from_argument(phase, model.omega).is_uniform:
        raise ValueError("steady_state needs a uniform phase (constant speed); a run-up has "
                         "no periodic steady state")
    for key in ("t_eval", "samples_per_period", "modes0"):
        if key in integrate_kwargs:
            raise ValueError(f"steady_state sets {key!r} itself")
    if samples < 2 or max_multiple < 1 or max_periods < 1:
        raise ValueError(f"samples = {samples}, max_multiple = {max_multiple}, max_periods = "
                         f"{max_periods}: need samples >= 2 and the others >= 1")
    T, w = model.period, model.omega
    x = model.static_state() if x0 is None else np.asarray(x0, dtype=float)
    v = np.zeros(model.n) if v0 is None else np.asarray(v0, dtype=float)
    t, modes = float(t0), None
    sections = [np.concatenate([x, v / w])]
    changes = {m: [] for m in range(1, max_multiple + 1)}
    chunk = periods_per_call or 4
    used_backend = backend
    found = None
    while found is None:
        done = len(sections) - 1
        if done >= max_periods:
            d = changes[1][-1] if changes[1] else np.nan
            raise SteadyStateNotReached(
                f"no periodic steady state within max_periods = {max_periods} (t = {t:.6g} s): "
                f"last relative section change {d:.3g} > tol = {tol:.3g}. The response may be "
                "lightly damped (raise max_periods), subharmonic (raise max_multiple), "
                "quasi-periodic or chaotic.", t, x, v, modes, np.array(changes[1]))
        m = min(chunk, max_periods - done)
        tr = integrate(model, (t, t + m * T), x, v, backend=backend, samples_per_period=1,
                       modes0=modes, **integrate_kwargs)
        used_backend = tr.backend
        for k in range(1, m + 1):
            sections.append(np.concatenate([tr.x[k], tr.v[k] / w]))
            found = found or _converged(sections, changes, tol)
        t, x, v, modes = tr.t_final, tr.x_final, tr.v_final, tr.modes_final
        if periods_per_call is None:
            chunk = min(2 * chunk, 32)
    mult, n_conv, err = found
    P = mult * T
    tr = integrate(model, (t, t + P), x, v, backend=backend, samples_per_period=samples,
                   modes0=modes, **integrate_kwargs)
    ns = mult * samples
    s0 = np.concatenate([tr.x[0], tr.v[0] / w])
    s1 = np.concatenate([tr.x_final, tr.v_final / w])
    closure = np.max(np.abs(s1 - s0)) / max(np.max(np.abs(s0)), 1e-300)
    ev = tr.events
    keep = ev.t < t + P
    return SteadyState(t=tr.t[:ns], x=tr.x[:ns], v=tr.v[:ns], period=P, multiple=mult,
                       n_periods=n_conv, error=err, closure=float(closure),
                       history=np.array(changes[1]),
                       events=Events(ev.t[keep], ev.spring[keep], ev.kind[keep], ev.x[keep],
                                     ev.v[keep]),
                       modes=modes.copy(), backend=used_backend, outputs=dict(tr.outputs))


def _converged(sections, changes, tol):
    """Update the section changes with the newest section; ``(multiple, k, error)`` once the
    estimated error is below ``tol``."""
    k = len(sections) - 1
    s = sections[-1]
    scale = max(np.max(np.abs(s)), 1e-300)
    hit = None
    for m, hist in changes.items():
        if k < m:
            continue
        d = np.max(np.abs(s - sections[k - m])) / scale
        hist.append(d)
        if len(hist) >= 2 and hist[-2] > 0:
            err = d / (1.0 - min(hist[-1] / hist[-2], 0.9))
        else:
            err = 10.0 * d
        if hit is None and err <= tol:
            hit = (m, k, float(err))
    return hit
