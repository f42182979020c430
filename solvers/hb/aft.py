"""Alternating frequency-time (AFT) evaluation of a nonlinear force and of its Jacobian.

The harmonics of ``x`` are turned into samples ``x(theta_j)``, ``v(theta_j) = Omega x'(theta_j)``
on the basis' AFT grid, the force law is evaluated there, and the samples are transformed back.
The Jacobian goes through the same grid: with ``Jx(t) = df/dx`` and ``Jv(t) = df/dv`` sampled,

.. math::

    \\frac{\\partial F_k}{\\partial X_m} = \\hat G_{k-m} + i m \\Omega \\hat V_{k-m},

where ``G_h``, ``V_h`` are the discrete Fourier coefficients of ``Jx`` and ``Jv``; this is the
exact derivative of the discrete (sampled) residual, not an approximation of it.

:class:`solvers.nonlinear.DeadZoneSprings` is evaluated vectorised over the grid with the same
formulas as its own ``force``/``jacobian`` (linear interpolation of ``k, c, e`` in ``tau``); any
other force law is called sample by sample through its ``force`` and ``jacobian`` methods.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from ..dead_zone import branch_deflection_array, contact_branch_array
from ..fourier import dft, linear_interpolate
from ..nonlinear import DeadZoneSprings
from .basis import HarmonicBasis


@dataclass
class AFTTerms:
    """Nonlinear force harmonics and Jacobian harmonics at one iterate.

    Attributes
    ----------
    F : (2H+1, n) complex
        Harmonics of ``f_nl(x(t), v(t), tau(t))``.
    Gx, Gv : (4H+1, n, n) complex or None
        Harmonics ``h = -2H..2H`` (row ``2H + h``) of ``df/dx`` and ``df/dv``; ``Gv`` is None
        when the force does not depend on the velocity.
    jv_xprime : (2H+1, n) complex or None
        Harmonics of ``Jv(t) x'(theta)`` (``x' = dx/dtheta``), for ``dF/d omega``.
    """

    F: np.ndarray
    Gx: Optional[np.ndarray]
    Gv: Optional[np.ndarray]
    jv_xprime: Optional[np.ndarray]


def _jacobian_harmonics(samples: np.ndarray, H: int) -> np.ndarray:
    """DFT coefficients ``h = -2H..2H`` of samples (n_time, ...)."""
    spec = dft(samples)
    h = np.arange(-2 * H, 2 * H + 1)
    return spec[np.mod(h, samples.shape[0])]


def _coverage(s: np.ndarray) -> np.ndarray:
    """Fraction of each periodic sample cell ``[theta_j - d/2, theta_j + d/2]`` where ``s > 0``.

    ``s`` (n_time, m) is interpolated linearly between samples; the crossing is located inside
    the half-cells adjacent to a sign change, so the fraction is second-order accurate in the
    sample spacing (the plain indicator ``s_j > 0`` is only first-order).
    """
    prev = np.roll(s, 1, axis=0)
    nxt = np.roll(s, -1, axis=0)

    def half(a, b):
        # part of u in [0.5, 1] (segment a -> b, b at u = 1) where the linear s > 0, over 0.5
        mid = 0.5 * (a + b)
        with np.errstate(divide="ignore", invalid="ignore"):
            u = a / (a - b)                         # root of a + u (b - a)
        both = np.where((mid > 0) & (b > 0), 1.0, 0.0)
        change = (mid > 0) != (b > 0)
        frac = np.where(b > 0, (1.0 - u) / 0.5, (u - 0.5) / 0.5)
        return np.where(change, np.clip(frac, 0.0, 1.0), both)

    left = half(prev, s)                # [theta_j - d/2, theta_j]
    right = half(nxt, s)                # [theta_j, theta_j + d/2] (mirror image)
    return 0.5 * (left + right)


def dead_zone_samples(nl: DeadZoneSprings, x: np.ndarray, v: np.ndarray, tau: np.ndarray,
                      coverage: bool = False):
    """Vectorised :class:`DeadZoneSprings` at many phases.

    Parameters
    ----------
    nl : DeadZoneSprings
    x, v : (m, n) arrays
        Coordinates and velocities at the phases ``tau`` (m,).

    Returns
    -------
    f : (m, n) generalized forces ``B^T f_spring``;
    gx, gv : (m, n_c) contact stiffness and damping ``k_j active_j``, ``c_j active_j``
        (so that ``df/dx = B^T diag(gx) B``, ``df/dv = B^T diag(gv) B``).

    With ``coverage=True`` (phases must be the uniform AFT grid) ``active_j`` is replaced by the
    fraction of each sample cell in contact (:func:`_coverage`): the Jacobian harmonics then
    approximate those of the true, discontinuous Jacobian to second order in the sample
    spacing, as Hill's method needs; the default indicator is the exact derivative of the
    sampled force, as Newton's method needs.
    """
    B = nl.B
    k = linear_interpolate(nl.k_samples, tau)
    e = linear_interpolate(nl.e_samples, tau)
    c = linear_interpolate(nl.c_samples, tau)
    d = x @ B.T - e
    b = nl.backlash[None, :]
    branch = contact_branch_array(d, b)
    active = branch != 0
    h = branch_deflection_array(d, b, branch)
    fs = k * h + np.where(active, c * (v @ B.T), 0.0)
    if coverage:
        fin = np.isfinite(b)
        act = _coverage(d) + np.where(fin, _coverage(-(d + np.where(fin, b, 0.0))), 0.0)
    else:
        act = active.astype(float)
    gx = k * act
    gv = c * act
    return fs @ B, gx, gv


def aft_terms(nonlinear, basis: HarmonicBasis, X: np.ndarray, omega: float,
              jacobian: bool = True, d_omega: bool = False, coverage: bool = False) -> AFTTerms:
    """Harmonics of the nonlinear force (and its Jacobian) for complex coefficients ``X``.

    Parameters
    ----------
    nonlinear : DeadZoneSprings or object with ``force`` and ``jacobian``
    basis : HarmonicBasis
    X : (2H+1, n) complex array
    omega : float
        Excitation frequency [rad/s] (``Omega = omega / nu`` scales the velocity).
    jacobian, d_omega : bool
        Whether to return the Jacobian harmonics / the velocity sensitivity for ``dF/d omega``.
    coverage : bool
        Dead-zone springs only: Jacobian from the contact fraction of each sample cell (see
        :func:`dead_zone_samples`); for Hill's method.
    """
    H = basis.H
    Om = basis.solution_frequency(omega)
    x = basis.samples_complex(X)
    xp = basis.samples_complex(X, derivative=1)
    v = Om * xp
    tau = basis.tau
    if isinstance(nonlinear, DeadZoneSprings):
        f, gx, gv = dead_zone_samples(nonlinear, x, v, tau, coverage=coverage)
        B = nonlinear.B
        has_v = bool(np.any(nonlinear.c_samples))
        F = basis.harmonics_of(f)
        Gx = Gv = jvx = None
        if jacobian:
            gh = _jacobian_harmonics(gx, H)
            Gx = np.einsum("ci,hc,cj->hij", B, gh, B)
            if has_v:
                Gv = np.einsum("ci,hc,cj->hij", B, _jacobian_harmonics(gv, H), B)
        if d_omega and has_v:
            jvx = basis.harmonics_of((gv * (xp @ B.T)) @ B)
        return AFTTerms(F, Gx, Gv, jvx)
    n_t, n = x.shape
    f = np.empty((n_t, n))
    Jx = np.empty((n_t, n, n)) if (jacobian or d_omega) else None
    Jv = np.empty((n_t, n, n)) if (jacobian or d_omega) else None
    for j in range(n_t):
        f[j] = nonlinear.force(x[j], v[j], tau[j])
        if Jx is not None:
            a, b = nonlinear.jacobian(x[j], v[j], tau[j])
            Jx[j], Jv[j] = a, b
    F = basis.harmonics_of(f)
    Gx = Gv = jvx = None
    has_v = Jv is not None and bool(np.any(Jv))
    if jacobian:
        Gx = _jacobian_harmonics(Jx, H)
        if has_v:
            Gv = _jacobian_harmonics(Jv, H)
    if d_omega and has_v:
        jvx = basis.harmonics_of(np.einsum("tij,tj->ti", Jv, xp))
    return AFTTerms(F, Gx, Gv, jvx)


def convolution_blocks(G: np.ndarray, H: int) -> np.ndarray:
    """Dense (2H+1, n, 2H+1, n) array with block (k, m) = ``G_{k-m}`` from harmonics (4H+1, n, n)."""
    k = np.arange(2 * H + 1)
    D = k[:, None] - k[None, :] + 2 * H
    return np.transpose(G[D], (0, 2, 1, 3))
