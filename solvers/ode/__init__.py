"""Time integration of :class:`~solvers.periodic.PeriodicSystem`: one interface, several
backends (like ``scipy.integrate``).

>>> from solvers.ode import integrate
>>> traj = integrate(system, (0.0, 50 * system.period), backend="auto")   # doctest: +SKIP

Backends: ``"cvode"`` (SUNDIALS CVODE through scikits.odes), ``"scipy"`` (BDF, Radau, ...),
``"newmark"`` (fixed-step generalized-alpha in numba); ``"auto"`` takes cvode when
scikits.odes imports, else scipy with a :class:`BackendFallbackWarning`. Contact changes of
:class:`~solvers.nonlinear.DeadZoneSprings` are located and the run restarts on the new
branch. See ``docs/solvers_ode.md``.
"""

from solvers.ode.api import (BACKENDS, BackendFallbackWarning, cvode_available, cvode_libraries,
                             integrate, resolve_backend)
from solvers.ode.model import CompiledSystem, compile_system
from solvers.ode.phase import Phase
from solvers.ode.trajectory import (EVENT_KINDS, Events, IntegrationFailed,
                                    IntegrationInterrupted, Trajectory)

__all__ = ["integrate", "compile_system", "CompiledSystem", "Phase", "Trajectory", "Events",
           "IntegrationFailed", "IntegrationInterrupted", "BackendFallbackWarning",
           "cvode_available", "cvode_libraries", "resolve_backend", "BACKENDS", "EVENT_KINDS"]
