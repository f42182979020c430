"""Piecewise-linear force laws for :class:`solvers.periodic.PeriodicSystem`.

:class:`DeadZoneSprings` is a set of ``n_c`` unilateral springs with a clearance: spring ``j``
measures the relative displacement ``delta_j = B_j x - e_j(tau)`` along the row ``B_j`` and
pushes back with

.. math::

    f_j = k_j(\\tau)\\, h(\\delta_j), \\qquad
    h(\\delta) = \\begin{cases} \\delta & \\delta > 0 \\\\ 0 & -b_j \\le \\delta \\le 0 \\\\
    \\delta + b_j & \\delta < -b_j \\end{cases}

(front contact, separation, back contact; the law of :mod:`solvers.dead_zone`). ``b_j = inf`` gives a spring that can only lose
contact. A viscous part ``c_j(tau) B_j v`` acts while in contact. The generalized force added on
the left-hand side is ``B^T f``. ``k``, ``c`` and ``e`` are periodic in ``tau`` and given as samples
on the same uniform grid as the system's ``K_samples``; they are evaluated by linear
interpolation between samples (they may jump, as stiffness does where contact begins).
"""

from __future__ import annotations

import numpy as np

from .dead_zone import branch_deflection_array, contact_branch_array
from .fourier import linear_interpolate


class DeadZoneSprings:
    """Unilateral springs with clearance (contact loss and back-side contact).

    Parameters
    ----------
    B : (n_c, n) array
        Rows mapping the state to each spring's relative displacement.
    k_samples : (n_tau, n_c) array
        Stiffness of each spring over one period of the phase.
    e_samples : (n_tau, n_c) array, optional
        Imposed relative displacement (initial separation) of each spring; zero if omitted.
    backlash : (n_c,) array or float, optional
        Clearance to back-side contact, >= 0; ``inf`` (default) means no back side.
    c_samples : (n_tau, n_c) array, optional
        Viscous coefficient acting while the spring is in contact.
    """

    #: Piecewise linear: harmonic balance uses the finer AFT grid of
    #: :data:`solvers.hb.basis.OVERSAMPLING_KINKS`.
    has_kinks = True


    def __init__(self, B, k_samples, e_samples=None, backlash=np.inf, c_samples=None):
        self.B = np.atleast_2d(np.asarray(B, dtype=float))
        n_c = self.B.shape[0]
        self.k_samples = self._periodic(k_samples, n_c, "k_samples")
        n_tau = self.k_samples.shape[0]
        self.e_samples = (np.zeros((n_tau, n_c)) if e_samples is None
                          else self._periodic(e_samples, n_c, "e_samples"))
        self.c_samples = (np.zeros((n_tau, n_c)) if c_samples is None
                          else self._periodic(c_samples, n_c, "c_samples"))
        b = np.broadcast_to(np.asarray(backlash, dtype=float), (n_c,)).copy()
        if np.any(np.isnan(b)) or np.any(b < 0):
            raise ValueError(f"backlash = {b!r} must be >= 0 (inf for none)")
        self.backlash = b
        if np.any(self.k_samples < 0):
            raise ValueError("k_samples must be >= 0")

    @staticmethod
    def _periodic(a, n_c, name):
        a = np.asarray(a, dtype=float)
        if a.ndim == 1:
            a = a[None, :]
        if a.shape[1] != n_c:
            raise ValueError(f"{name} must be (n_tau, {n_c}); got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{name} contains NaN or inf")
        return a

    @property
    def n_springs(self) -> int:
        return self.B.shape[0]

    def _at(self, samples, tau):
        return linear_interpolate(samples, float(tau))

    def stiffness(self, tau: float) -> np.ndarray:
        """Spring stiffnesses k_j(tau)."""
        return self._at(self.k_samples, tau)

    def separation(self, tau: float) -> np.ndarray:
        """Imposed relative displacements e_j(tau)."""
        return self._at(self.e_samples, tau)

    def deflection(self, x: np.ndarray, tau: float) -> np.ndarray:
        """Relative displacements delta_j = B_j x - e_j(tau)."""
        return self.B @ x - self.separation(tau)

    def state(self, delta: np.ndarray) -> np.ndarray:
        """+1 front contact, 0 separated, -1 back contact, per spring."""
        return contact_branch_array(delta, self.backlash)

    def gaps(self, x: np.ndarray, tau: float) -> np.ndarray:
        """Switching functions (2 n_c): ``delta_j`` and ``delta_j + b_j``; contact changes where one
        crosses zero. Back-side functions of springs without back side are returned as 1."""
        d = self.deflection(x, tau)
        back = np.where(np.isfinite(self.backlash), d + np.where(np.isfinite(self.backlash),
                                                                  self.backlash, 0.0), 1.0)
        return np.concatenate([d, back])

    def spring_forces(self, x, v, tau):
        """Force in each spring, f_j (positive pushes the bodies apart along B_j)."""
        d = self.deflection(x, tau)
        k = self.stiffness(tau)
        c = self._at(self.c_samples, tau)
        branch = contact_branch_array(d, self.backlash)
        h = branch_deflection_array(d, self.backlash, branch)
        return k * h + np.where(branch != 0, c * (self.B @ v), 0.0)

    def force(self, x: np.ndarray, v: np.ndarray, tau: float) -> np.ndarray:
        """Generalized force ``B^T f`` (left-hand side)."""
        return self.B.T @ self.spring_forces(x, v, tau)

    def jacobian(self, x: np.ndarray, v: np.ndarray, tau: float):
        """``(dF/dx, dF/dv)`` of :meth:`force`, each (n, n)."""
        d = self.deflection(x, tau)
        active = (contact_branch_array(d, self.backlash) != 0).astype(float)
        k = self.stiffness(tau) * active
        c = self._at(self.c_samples, tau) * active
        return self.B.T @ (k[:, None] * self.B), self.B.T @ (c[:, None] * self.B)
