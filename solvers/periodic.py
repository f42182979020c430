"""The periodic second-order system that every solver in :mod:`solvers` consumes.

.. math::

    M \\ddot x + C \\dot x + K(\\tau) x + f_{nl}(x, \\dot x, \\tau) = F(\\tau),
    \\qquad \\tau = \\omega t \\pmod{2\\pi}

``K(tau)`` and ``F(tau)`` are given as samples on a uniform grid of one period of the base
phase ``tau``; their Fourier coefficients and values between samples are those of
:mod:`solvers.fourier` (trigonometric interpolation). ``omega`` is the base angular
frequency (rad/s). The optional nonlinear force is a plain object with ``force(x, v, tau)``
and ``jacobian(x, v, tau) -> (dF/dx, dF/dv)``. ``outputs`` maps names to matrices that turn the
state ``x`` into quantities of interest (``y = B @ x``).

Nothing here knows where the matrices came from.

Example: a damped Mathieu oscillator ``x'' + 2 zeta x' + (delta + 2 q cos 2t) x = 0``
with base frequency 2 (period pi) is::

    import numpy as np
    from solvers.periodic import PeriodicSystem
    tau = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    delta, q, zeta = 1.0, 0.3, 0.01
    sys = PeriodicSystem(
        M=np.eye(1), C=2 * zeta * np.eye(1),
        K_samples=(delta + 2 * q * np.cos(tau))[:, None, None],
        F_samples=np.zeros((64, 1)), omega=2.0,
    )
    sys.K(0.3)          # K at phase 0.3 rad
    sys.K_fourier(4)    # complex coefficients K_h, h = -4..4
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping, Optional, Protocol

import numpy as np

from .fourier import fourier_coefficients, trig_interpolate  # noqa: F401  (re-exported)


class NonlinearForce(Protocol):
    """A force law ``f_nl(x, v, tau)`` added on the left-hand side of the equations."""

    def force(self, x: np.ndarray, v: np.ndarray, tau: float) -> np.ndarray: ...

    def jacobian(self, x: np.ndarray, v: np.ndarray, tau: float) -> tuple[np.ndarray, np.ndarray]: ...


@dataclass
class PeriodicSystem:
    """Linear periodic (LTV) second-order system, optionally with a nonlinear force.

    Parameters
    ----------
    M, C : (n, n) arrays
        Mass and damping matrices (constant).
    K_samples : (n_tau, n, n) array
        Stiffness at ``tau_k = 2 pi k / n_tau``, k = 0..n_tau-1.
    F_samples : (n_tau, n) array
        Forcing at the same phases.
    omega : float
        Base angular frequency [rad/s]; ``tau = omega t``.
    nonlinear : object, optional
        See :class:`NonlinearForce`.
    outputs : mapping of str to (n_out, n) arrays
        Output maps ``y = B x``.
    dof_names : list of str, optional
        Names of the coordinates, for reports.
    """

    M: np.ndarray
    C: np.ndarray
    K_samples: np.ndarray
    F_samples: np.ndarray
    omega: float
    nonlinear: Optional[Any] = None
    outputs: Mapping[str, np.ndarray] = field(default_factory=dict)
    dof_names: Optional[list] = None

    def __post_init__(self) -> None:
        self.M = np.atleast_2d(np.asarray(self.M, dtype=float))
        self.C = np.atleast_2d(np.asarray(self.C, dtype=float))
        self.K_samples = np.asarray(self.K_samples, dtype=float)
        self.F_samples = np.asarray(self.F_samples, dtype=float)
        n = self.M.shape[0]
        if self.K_samples.ndim == 2:
            self.K_samples = self.K_samples[None, :, :]
        if self.F_samples.ndim == 1:
            self.F_samples = self.F_samples[None, :]
        if self.M.shape != (n, n) or self.C.shape != (n, n):
            raise ValueError(f"M and C must be ({n}, {n}); got {self.M.shape} and {self.C.shape}")
        if self.K_samples.shape[1:] != (n, n):
            raise ValueError(f"K_samples must be (n_tau, {n}, {n}); got {self.K_samples.shape}")
        if self.F_samples.shape[1] != n:
            raise ValueError(f"F_samples must be (n_tau, {n}); got {self.F_samples.shape}")
        if not np.isfinite(self.omega) or self.omega <= 0:
            raise ValueError(f"omega = {self.omega!r} must be a positive finite frequency [rad/s]")
        for name, arr in (("M", self.M), ("C", self.C), ("K_samples", self.K_samples),
                          ("F_samples", self.F_samples)):
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"{name} contains NaN or inf")

    # ------------------------------------------------------------------ basic facts
    @property
    def n(self) -> int:
        """Number of coordinates."""
        return self.M.shape[0]

    @property
    def period(self) -> float:
        """Period of the base phase in time, ``2 pi / omega`` [s]."""
        return 2.0 * np.pi / self.omega

    # ------------------------------------------------------------------ Fourier view
    def K_fourier(self, harmonics: int) -> np.ndarray:
        """Complex Fourier coefficients ``K_h``, h = -H..H, with ``K(tau) = sum K_h e^{i h tau}``.

        Returns an array (2H+1, n, n); index ``H + h`` holds ``K_h``. Harmonics above the
        sampling's Nyquist limit are zero.
        """
        return fourier_coefficients(self.K_samples, harmonics)

    def F_fourier(self, harmonics: int) -> np.ndarray:
        """Complex Fourier coefficients ``F_h``, h = -H..H (array (2H+1, n))."""
        return fourier_coefficients(self.F_samples, harmonics)

    def K_mean(self) -> np.ndarray:
        """Time-averaged stiffness <K(tau)> (the LTI stiffness)."""
        return self.K_samples.mean(axis=0)

    # ------------------------------------------------------------------ evaluation
    def K(self, tau: float) -> np.ndarray:
        """Stiffness at phase ``tau`` by trigonometric interpolation of the samples."""
        return trig_interpolate(self.K_samples, tau)

    def F(self, tau: float) -> np.ndarray:
        """Forcing at phase ``tau`` by trigonometric interpolation of the samples."""
        return trig_interpolate(self.F_samples, tau)

    def averaged(self) -> "PeriodicSystem":
        """The LTI system: constant ``<K>``, the forcing kept as it is."""
        return PeriodicSystem(self.M, self.C, self.K_mean()[None], self.F_samples, self.omega,
                              self.nonlinear, dict(self.outputs), self.dof_names)
