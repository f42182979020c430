"""Truncated Fourier basis of harmonic balance: coefficient layouts and the time grid.

A periodic vector function of the *solution phase* ``theta = Omega t`` with
``Omega = omega / nu`` (``nu >= 1`` admits subharmonics of the excitation frequency
``omega``) is truncated to ``H`` harmonics:

.. math::

    x(\\theta) = a_0 + \\sum_{k=1}^{H} a_k \\cos k\\theta + b_k \\sin k\\theta
              = \\sum_{k=-H}^{H} X_k e^{i k \\theta}, \\qquad
    X_k = (a_k - i b_k)/2, \\; X_{-k} = \\overline{X_k}.

Two layouts are used:

* the **real vector** ``z`` (length ``n (2H+1)``), harmonic-major:
  ``z = [a_0, a_1, b_1, a_2, b_2, ..., a_H, b_H]``, each block of length ``n``; this is the
  unknown of Newton's method and of continuation;
* the **complex array** ``X`` of shape ``(2H+1, n)``, row ``H + k`` holding ``X_k``; linear
  operators (convolutions, Hill matrices) act complex-linearly on it.

Residuals are projected on the same real layout (Galerkin: ``r_0 = R_0``,
``r_{a,k} = 2 Re R_k``, ``r_{b,k} = -2 Im R_k``), so a real Jacobian is
``J_r = P J_c T`` with ``T`` the map ``z -> X`` (:meth:`HarmonicBasis.real_jacobian`).

The excitation phase of :class:`solvers.periodic.PeriodicSystem` is ``tau = nu theta``.
"""

from __future__ import annotations

import numpy as np


#: AFT oversampling of a smooth force law (samples per harmonic, at least 32 samples).
OVERSAMPLING = 8
#: ... and of a force law with kinks (``has_kinks``: dead-zone springs). Around a kink AFT
#: converges at first order in ``1 / n_time`` (the switching instant is resolved to a sample),
#: and the sampled Jacobian jumps each time a switch crosses a sample; near a fold, where
#: ``dp/ds`` is small, those jumps flip its sign: with H = 30 and 8 H (256) samples the backlash
#: oscillator of :mod:`solvers.ode.examples` shows three folds within 1.2e-4 of one true fold,
#: with 16 H (512) the two true ones (issue 13 item 19; tests/test_numerics_hardening.py).
OVERSAMPLING_KINKS = 16


def _default_n_time(harmonics: int, kinks: bool = False) -> int:
    # Oversampled power of two: aliasing of piecewise-linear forces stays small and the
    # Jacobian's harmonic differences |k - m| <= 2H never alias.
    over = OVERSAMPLING_KINKS if kinks else OVERSAMPLING
    return int(2 ** np.ceil(np.log2(max(over * harmonics, 2 * over if kinks else 32))))


def has_kinks(force_law) -> bool:
    """Whether a nonlinear force law is piecewise smooth (its ``has_kinks`` attribute)."""
    return bool(getattr(force_law, "has_kinks", False))


class HarmonicBasis:
    """Bookkeeping for ``H`` harmonics of ``Omega = omega / nu`` on ``n`` coordinates.

    Parameters
    ----------
    n : int
        Number of coordinates.
    harmonics : int
        Highest harmonic ``H >= 0`` of the solution frequency ``Omega``.
    nu : int, optional
        Subharmonic order: the solution has period ``nu`` excitation periods (default 1).
    n_time : int, optional
        Number of samples per solution period for alternating frequency-time (AFT).
        Must exceed ``4 H`` (no aliasing of Jacobian harmonics); default: a power of two
        ``>= 8 H`` (at least 32), raised to ``>= 16 H`` for a force law with kinks by
        :meth:`for_force` (which :func:`~solvers.hb.solve.solve_hb` and the continuation's
        :class:`~solvers.continuation.HBProblem` apply; a given ``n_time`` is kept).
    """

    def __init__(self, n: int, harmonics: int, nu: int = 1, n_time: int | None = None):
        if int(n) < 1:
            raise ValueError(f"n = {n!r}: must be >= 1")
        if int(harmonics) < 0:
            raise ValueError(f"harmonics = {harmonics!r}: must be >= 0")
        if int(nu) < 1 or int(nu) != nu:
            raise ValueError(f"nu = {nu!r}: must be an integer >= 1")
        self.n = int(n)
        self.H = int(harmonics)
        self.nu = int(nu)
        self.n_time_given = n_time is not None
        self.n_time = _default_n_time(self.H) if n_time is None else int(n_time)
        if self.n_time <= 4 * self.H:
            raise ValueError(f"n_time = {self.n_time}: must be > 4 H = {4 * self.H}")

    # ------------------------------------------------------------------ sizes and grids
    @property
    def size(self) -> int:
        """Length ``n (2H+1)`` of the real coefficient vector."""
        return self.n * (2 * self.H + 1)

    @property
    def k(self) -> np.ndarray:
        """Harmonic indices ``-H..H`` (complex layout rows)."""
        return np.arange(-self.H, self.H + 1)

    @property
    def theta(self) -> np.ndarray:
        """AFT sample phases ``theta_j = 2 pi j / n_time`` over one solution period."""
        return 2.0 * np.pi * np.arange(self.n_time) / self.n_time

    @property
    def tau(self) -> np.ndarray:
        """Excitation phases ``tau_j = nu theta_j (mod 2 pi)`` at the AFT samples."""
        return np.mod(self.nu * self.theta, 2.0 * np.pi)

    def solution_frequency(self, omega: float) -> float:
        """``Omega = omega / nu`` [rad/s]."""
        return float(omega) / self.nu

    def period(self, omega: float) -> float:
        """Solution period ``2 pi nu / omega`` [s]."""
        return 2.0 * np.pi * self.nu / float(omega)

    def for_force(self, force_law) -> "HarmonicBasis":
        """This basis, or with the default AFT grid of a force law with kinks
        (:data:`OVERSAMPLING_KINKS`) when ``n_time`` was not given and ``force_law`` has kinks.
        The coefficient layout is the same."""
        if self.n_time_given or not has_kinks(force_law):
            return self
        n_time = _default_n_time(self.H, kinks=True)
        if n_time <= self.n_time:
            return self
        out = HarmonicBasis(self.n, self.H, self.nu, n_time)
        out.n_time_given = False
        return out

    def with_harmonics(self, harmonics: int) -> "HarmonicBasis":
        """Same ``n``, ``nu``, a new ``H`` (and the default AFT grid for it)."""
        return HarmonicBasis(self.n, harmonics, self.nu)

    # ------------------------------------------------------------------ layouts
    def to_complex(self, z: np.ndarray) -> np.ndarray:
        """Real vector ``z`` -> complex array ``X`` (2H+1, n)."""
        z = np.asarray(z, dtype=float)
        if z.shape != (self.size,):
            raise ValueError(f"z has shape {z.shape}; expected ({self.size},)")
        H, n = self.H, self.n
        blocks = z.reshape(2 * H + 1, n)
        X = np.empty((2 * H + 1, n), dtype=complex)
        X[H] = blocks[0]
        if H:
            a, b = blocks[1::2], blocks[2::2]
            X[H + 1:] = 0.5 * (a - 1j * b)
            X[:H] = np.conj(X[H + 1:])[::-1]
        return X

    def to_real(self, X: np.ndarray) -> np.ndarray:
        """Complex array ``X`` (conjugate-symmetric) -> real vector ``z``."""
        X = np.asarray(X)
        H, n = self.H, self.n
        if X.shape != (2 * H + 1, n):
            raise ValueError(f"X has shape {X.shape}; expected ({2 * H + 1}, {n})")
        out = np.empty((2 * H + 1, n))
        out[0] = X[H].real
        out[1::2] = 2.0 * X[H + 1:].real
        out[2::2] = -2.0 * X[H + 1:].imag
        return out.reshape(-1)

    def project(self, R: np.ndarray) -> np.ndarray:
        """Galerkin projection of complex residual harmonics ``R`` (2H+1, n) on the real layout.

        Identical to :meth:`to_real`; named for its use on residuals.
        """
        return self.to_real(R)

    def real_jacobian(self, Jc: np.ndarray) -> np.ndarray:
        """``J_r = P J_c T`` for a complex-linear operator on the full harmonic array.

        Parameters
        ----------
        Jc : (2H+1, n, 2H+1, n) complex array
            ``Jc[H+k, :, H+m, :]`` maps ``X_m`` into residual harmonic ``k``.

        Returns
        -------
        (size, size) float array
            Derivative of the projected residual with respect to ``z``.
        """
        H, n = self.H, self.n
        Jc = np.asarray(Jc).reshape(2 * H + 1, n, 2 * H + 1, n)
        # columns: J_c T
        JT = np.empty((H + 1, n, 2 * H + 1, n), dtype=complex)   # only rows k >= 0 are needed
        rows = Jc[H:]
        JT[:, :, 0] = rows[:, :, H]
        if H:
            pos = rows[:, :, H + 1:]
            neg = rows[:, :, H - 1::-1]
            JT[:, :, 1::2] = 0.5 * (pos + neg)
            JT[:, :, 2::2] = 0.5j * (neg - pos)
        out = np.empty((2 * H + 1, n, 2 * H + 1, n))
        out[0] = JT[0].real
        out[1::2] = 2.0 * JT[1:].real
        out[2::2] = -2.0 * JT[1:].imag
        return out.reshape(self.size, self.size)

    # ------------------------------------------------------------------ time domain
    def samples(self, z: np.ndarray, derivative: int = 0) -> np.ndarray:
        """``d^j x / d theta^j`` at the AFT phases, shape (n_time, n)."""
        return self.samples_complex(self.to_complex(z), derivative)

    def samples_complex(self, X: np.ndarray, derivative: int = 0) -> np.ndarray:
        """As :meth:`samples` from the complex array ``X``."""
        H = self.H
        spec = np.zeros((self.n_time // 2 + 1, self.n), dtype=complex)
        factor = (1j * np.arange(H + 1)) ** derivative
        spec[:H + 1] = X[H:] * factor[:, None]
        return np.fft.irfft(spec, n=self.n_time, axis=0) * self.n_time

    def harmonics_of(self, samples: np.ndarray) -> np.ndarray:
        """Complex harmonics ``k = -H..H`` of real samples (n_time, ...) on the AFT grid."""
        samples = np.asarray(samples, dtype=float)
        if samples.shape[0] != self.n_time:
            raise ValueError(f"samples have {samples.shape[0]} rows; expected {self.n_time}")
        spec = np.fft.rfft(samples, axis=0)[: self.H + 1] / self.n_time
        out = np.empty((2 * self.H + 1,) + samples.shape[1:], dtype=complex)
        out[self.H:] = spec
        out[: self.H] = np.conj(spec[1:])[::-1]
        return out

    def evaluate(self, z: np.ndarray, theta: np.ndarray, derivative: int = 0) -> np.ndarray:
        """``d^j x / d theta^j`` at arbitrary phases ``theta`` (array), shape (len(theta), n)."""
        X = self.to_complex(z)
        theta = np.atleast_1d(np.asarray(theta, dtype=float))
        k = self.k
        phase = np.exp(1j * np.outer(theta, k)) * ((1j * k) ** derivative)[None, :]
        return (phase @ X).real

    def harmonic_amplitudes(self, z: np.ndarray) -> np.ndarray:
        """Amplitude ``sqrt(a_k^2 + b_k^2)`` of each harmonic ``k = 0..H`` per coordinate, (H+1, n).

        Harmonic 0 is ``|a_0|``.
        """
        blocks = np.asarray(z, dtype=float).reshape(2 * self.H + 1, self.n)
        amp = np.empty((self.H + 1, self.n))
        amp[0] = np.abs(blocks[0])
        amp[1:] = np.hypot(blocks[1::2], blocks[2::2])
        return amp

    def resample(self, z: np.ndarray, harmonics: int) -> np.ndarray:
        """Coefficients for another ``H``: truncated or zero-padded."""
        H2 = int(harmonics)
        blocks = np.asarray(z, dtype=float).reshape(2 * self.H + 1, self.n)
        out = np.zeros((2 * H2 + 1, self.n))
        m = min(self.H, H2)
        out[: 2 * m + 1] = blocks[: 2 * m + 1]
        return out.reshape(-1)

    def from_state(self, x0: np.ndarray) -> np.ndarray:
        """A constant (harmonic 0 only) coefficient vector equal to ``x0``."""
        z = np.zeros(self.size)
        z[: self.n] = x0
        return z
