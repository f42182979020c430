"""One interface, several integrators: :func:`integrate` and the backend registry."""

from __future__ import annotations

import importlib
import time
import warnings
from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np
from threadpoolctl import threadpool_limits

from solvers.errors import SolverError
from solvers.ode.model import CompiledSystem, compile_system
from solvers.ode.phase import Phase
from solvers.ode.trajectory import Trajectory

#: Backends by name (``"auto"`` picks ``"cvode"`` if scikits.odes imports, else ``"scipy"``).
BACKENDS = ("cvode", "scipy", "newmark")

#: Output samples per period when neither ``t_eval`` nor ``samples_per_period`` is given.
DEFAULT_SAMPLES_PER_PERIOD = 32

#: Default step limit, as a fraction of the local period, when springs are present (so that
#: a contact change is not stepped over without a sign change of its exit function).
EVENT_MAX_STEP_FRACTION = 1.0 / 16.0


class BackendFallbackWarning(UserWarning):
    """``backend="auto"`` could not use CVODE and fell back to scipy."""


def cvode_available() -> tuple[bool, str]:
    """Whether scikits.odes (SUNDIALS CVODE) imports here, and why not."""
    try:
        mod = importlib.import_module("scikits.odes")
        getattr(mod, "ode")
    except Exception as exc:  # ImportError, or a broken build raising anything else
        return False, f"{type(exc).__name__}: {exc}"
    return True, ""


def cvode_libraries() -> list[str]:
    """The SUNDIALS shared libraries this process has loaded for CVODE, by path.

    Imports scikits.odes' CVODE module (which loads them) and reads the process's memory map,
    so it answers on Linux only (an empty list elsewhere, or without scikits.odes). Which
    build runs matters for speed: Debian 12's ``libsundials`` 6.4.1 is compiled without
    optimisation, ``scripts/setup.sh`` links an ``-O2`` build of the same version when it can.
    """
    try:
        importlib.import_module("scikits.odes.sundials.cvode")
        with open("/proc/self/maps") as maps:
            paths = {line.split()[-1] for line in maps if "/libsundials_" in line}
    except Exception:  # no scikits.odes, or no /proc: nothing to report
        return []
    return sorted(paths)


def resolve_backend(backend: str) -> str:
    """Backend name to use for ``backend`` (resolving ``"auto"`` with a notice)."""
    if backend == "auto":
        ok, why = cvode_available()
        if ok:
            return "cvode"
        warnings.warn(f"scikits.odes (SUNDIALS CVODE) is not importable ({why}); "
                      "backend='auto' uses scipy BDF. Install scikits.odes==2.7.0 (the "
                      "'sundials' extra) for CVODE.", BackendFallbackWarning, stacklevel=3)
        return "scipy"
    if backend not in BACKENDS:
        raise ValueError(f"backend = {backend!r}: one of 'auto', {', '.join(map(repr, BACKENDS))}")
    if backend == "cvode":
        ok, why = cvode_available()
        if not ok:
            raise SolverError(f"backend='cvode' needs scikits.odes (SUNDIALS CVODE), which is "
                              f"not importable here ({why}); install scikits.odes==2.7.0 (the "
                              "'sundials' extra) or use backend='scipy'")
    return backend


def _backend_module(name: str):
    return importlib.import_module(f"solvers.ode.backend_{name}")


@dataclass
class RunSpec:
    """Everything a backend needs for one run (built by :func:`integrate`)."""

    model: CompiledSystem
    phase: Phase
    t0: float
    t1: float
    y0: np.ndarray
    modes0: np.ndarray
    t_out: np.ndarray
    rtol: float
    atol: np.ndarray
    max_step: float
    events: bool
    event_tol: float
    max_norm: float
    options: dict = field(default_factory=dict)
    progress: Optional[Callable[[float], None]] = None
    dense_output: bool = False

    @property
    def n(self) -> int:
        return self.model.n


def integrate(system, t_span, x0=None, v0=None, backend: str = "auto", rtol: float = 1e-8,
              atol=None, max_step: Optional[float] = None, t_eval=None,
              samples_per_period: Optional[int] = None, phase=None, events: bool = True,
              event_tol: Optional[float] = None, max_norm: Optional[float] = None,
              return_acceleration: bool = False, dense_output: bool = False,
              options: Optional[dict] = None,
              progress: Optional[Callable[[float], None]] = None, modes0=None) -> Trajectory:
    """Integrate ``M x'' + C x' + K(tau) x + f_nl(x, x', tau) = F(tau)`` over ``t_span``.

    Parameters
    ----------
    system : PeriodicSystem or CompiledSystem
        The equations (a :class:`CompiledSystem` from :func:`compile_system` saves the
        preparation when integrating the same system many times).
    t_span : (t0, t1)
        Time interval [s], ``t1 > t0``.
    x0, v0 : (n,) arrays, optional
        Initial state; default: the static state under the mean load and mean stiffness
        (:meth:`CompiledSystem.static_state`) at rest.
    backend : {"auto", "cvode", "scipy", "newmark"}
        ``"cvode"``: SUNDIALS CVODE (BDF, dense direct solver) through scikits.odes;
        ``"scipy"``: scipy.integrate's BDF (default) / Radau / LSODA / RK45 / DOP853;
        ``"newmark"``: fixed-step generalized-alpha in numba. ``"auto"``: cvode if
        scikits.odes imports, else scipy with a :class:`BackendFallbackWarning`.
    rtol, atol : float, float or (2n,) array
        Error tolerances of the adaptive backends on ``y = [x, v]``. Default ``atol``:
        ``1e-3 rtol`` times a displacement scale (the largest of the initial state, the
        static deflection and the forcing over the stiffness), and ``omega`` times it for the
        velocities. The newmark backend has a fixed step instead (``options["step"]``).
    max_step : float, optional
        Largest internal step [s]. Default: unbounded, or 1/16 of the local period when the
        system has springs (events are found from sign changes at step ends).
    t_eval : array, optional
        Output times in ``[t0, t1]`` (sorted).
    samples_per_period : int, optional
        Output at the phases ``tau(t0) + 2 pi k / samples_per_period`` (1 gives the Poincare
        section through the initial phase). Default when ``t_eval`` is not given: 32.
    phase : None, float, callable, (tau_fn, omega_fn) or Phase
        ``tau(t)`` of the coefficients: ``omega t`` (None), ``omega t + phase`` (float), or a
        user phase for run-ups, with ``omega_fn = dtau/dt`` (see :class:`Phase`).
    events : bool
        With springs (:class:`~solvers.nonlinear.DeadZoneSprings`): locate every contact
        change, stop there and restart on the new branch (recommended). ``False``: integrate
        the piecewise-linear law through its kinks.
    event_tol : float, optional
        Time tolerance of the event location for scipy and newmark [s] (default
        ``1e-12`` period); CVODE uses its own (about ``100 eps t``).
    max_norm : float, optional
        Stop with :class:`~solvers.ode.trajectory.IntegrationFailed` when ``max |x|``
        exceeds this (default ``1e6`` times the displacement scale): a blow-up.
    return_acceleration : bool
        Also return ``a`` from the equations of motion at the samples.
    dense_output : bool
        Keep the integrator's interpolants: ``Trajectory.dense(t)`` gives ``[x, v]`` anywhere
        in ``t_span`` (scipy backend only; scikits.odes does not expose CVODE's
        interpolant, and newmark's output is ``t_eval``).
    options : dict, optional
        Backend options (see each backend's ``OPTIONS``).
    progress : callable ``t -> None``, optional
        Called now and then with the time reached (may raise KeyboardInterrupt to stop).
    modes0 : (n_c,) int array, optional
        Initial spring branches (+1, 0, -1), to continue a run exactly on a boundary
        (``Trajectory.modes_final``); default from the initial state.

    Returns
    -------
    Trajectory

    Raises
    ------
    IntegrationFailed
        (a :class:`~solvers.errors.SolverError`) with the time, step and reason; its
        ``trajectory`` holds the samples up to the failure.
    IntegrationInterrupted
        (a :class:`KeyboardInterrupt`) on Ctrl-C; its ``trajectory`` holds the partial run.
    """
    model = system if isinstance(system, CompiledSystem) else compile_system(system)
    name = resolve_backend(backend)
    spec = make_spec(model, t_span, x0, v0, rtol, atol, max_step, t_eval, samples_per_period,
                     phase, events, event_tol, max_norm, options, progress, modes0)
    if dense_output:
        if name != "scipy":
            raise ValueError(f"dense_output: only the scipy backend keeps interpolants (not "
                             f"{name!r}); use t_eval")
        spec.dense_output = True
    mod = _backend_module(name)
    unknown = set(spec.options) - set(mod.OPTIONS)
    if unknown:
        raise ValueError(f"options {sorted(unknown)} not known to backend {name!r}; it takes "
                         f"{sorted(mod.OPTIONS)}")
    spec.options = {**mod.OPTIONS, **spec.options}
    start = time.perf_counter()
    with threadpool_limits(limits=1, user_api="blas"):
        traj = mod.run(spec)
        if return_acceleration:
            traj.a = accelerations(model, spec.phase, traj.t, traj.x, traj.v)
    traj.stats["wall_time"] = time.perf_counter() - start
    return traj


def make_spec(model, t_span, x0, v0, rtol, atol, max_step, t_eval, samples_per_period, phase,
              events, event_tol, max_norm, options, progress, modes0) -> RunSpec:
    """Validate the arguments of :func:`integrate` and fill in the defaults."""
    n = model.n
    ph = Phase.from_argument(phase, model.omega)
    t0, t1 = (float(t) for t in t_span)
    if not (np.isfinite(t0) and np.isfinite(t1) and t1 > t0):
        raise ValueError(f"t_span = {t_span!r}: need finite t0 < t1 (forward in time)")
    T = ph.period_at(t0)
    static = None
    if x0 is None:
        static = model.static_state()
        x0 = static
    x0 = _vector(x0, n, "x0")
    v0 = np.zeros(n) if v0 is None else _vector(v0, n, "v0")
    if not np.isfinite(rtol) or not 1e-15 <= rtol < 1:
        raise ValueError(f"rtol = {rtol!r}: must be in [1e-15, 1)")
    if t_eval is not None:
        t_out = np.asarray(t_eval, dtype=float).ravel()
        if t_out.size and (np.any(np.diff(t_out) < 0) or t_out[0] < t0 or t_out[-1] > t1):
            raise ValueError(f"t_eval: must be sorted and within t_span = [{t0}, {t1}]")
    else:
        spp = DEFAULT_SAMPLES_PER_PERIOD if samples_per_period is None else samples_per_period
        t_out = ph.section_times(t0, t1, spp)
    w0 = ph.omega(t0)
    scale = _displacement_scale(model, x0, v0, w0, static)
    if atol is None:
        atol = np.concatenate([np.full(n, 1e-3 * rtol * scale),
                               np.full(n, 1e-3 * rtol * scale * w0)])
    else:
        atol = np.broadcast_to(np.asarray(atol, dtype=float), (2 * n,)).copy()
        if np.any(~np.isfinite(atol)) or np.any(atol <= 0):
            raise ValueError("atol: must be positive and finite")
    has_springs = model.n_springs > 0
    if max_step is None:
        max_step = T * EVENT_MAX_STEP_FRACTION if has_springs else np.inf
    elif not max_step > 0:
        raise ValueError(f"max_step = {max_step!r}: must be > 0 [s]")
    if event_tol is None:
        event_tol = 1e-12 * T
    if max_norm is None:
        max_norm = 1e6 * scale if scale > 0 else np.inf
    max_norm = min(float(max_norm), 1e300)     # kernels run with fastmath: no inf
    tau0 = float(ph.tau(t0))
    if modes0 is None:
        modes0 = model.initial_modes(tau0, x0, v0, w0)
    modes0 = np.array(modes0, dtype=np.int64).reshape(model.n_springs)
    if np.any(np.abs(modes0) > 1):
        raise ValueError(f"modes0 = {modes0.tolist()}: entries must be +1, 0 or -1")
    return RunSpec(model=model, phase=ph, t0=t0, t1=t1, y0=np.concatenate([x0, v0]),
                   modes0=modes0, t_out=t_out, rtol=float(rtol), atol=atol,
                   max_step=float(max_step), events=bool(events) and has_springs,
                   event_tol=float(event_tol), max_norm=float(max_norm),
                   options=dict(options or {}), progress=progress)


def accelerations(model: CompiledSystem, phase: Phase, t, x, v) -> np.ndarray:
    """Accelerations from the equations of motion at sampled states (branches from the signs
    of the deflections)."""
    out = np.empty_like(x)
    mode = np.zeros(model.n_springs, dtype=np.int64)
    for k in range(len(t)):
        out[k] = model.accel(phase.tau(t[k]), x[k], v[k], mode, frozen=False)
    return out


def _vector(a, n, name):
    a = np.asarray(a, dtype=float).ravel()
    if a.shape != (n,):
        raise ValueError(f"{name}: shape {a.shape}, expected ({n},)")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: contains NaN or inf")
    return a


def _displacement_scale(model, x0, v0, omega, static):
    """A displacement magnitude for default tolerances and the blow-up threshold."""
    if static is None:
        try:
            static = model.static_state()
        except SolverError:
            static = np.zeros(model.n)
    kn = np.max(np.abs(model.K_stack[0])) + omega ** 2 * np.max(np.abs(model.M))
    if model.n_springs:
        kn += np.max(np.abs(model.S[0])) * np.max(np.abs(model.B)) ** 2
    forced = np.max(np.abs(model.F_stack)) / kn if kn > 0 else 0.0
    gaps = np.max(np.abs(model.clearance)) if model.n_springs else 0.0
    s = max(np.max(np.abs(x0)), np.max(np.abs(static)), np.max(np.abs(v0)) / omega, forced,
            gaps)
    return float(s) if np.isfinite(s) else 0.0
