"""Modal reduction of a periodic second-order system on the elastic modes of its mean: the one
Galerkin projection used by time integration, harmonic balance, Floquet stability and the
first-order instability estimates.

For :class:`~solvers.periodic.PeriodicSystem` ``M x'' + C x' + K(tau) x + f_nl = F(tau)``:

* **Mean stiffness** (:func:`mean_stiffness`): ``<K> = mean_k K(tau_k)``, plus, for
  :class:`~solvers.nonlinear.DeadZoneSprings`, the engaged springs ``B^T <k> B``.
* **Modes** (:func:`mean_modes`): the undamped modes of ``(<K>, M)`` on the free coordinates
  (:func:`solvers.eigen.undamped_modes`), mass-normalised, ascending; zero on held
  coordinates.
* **Rigid-body modes**: eigenvalues ``lambda <= RIGID_TOL lambda_max``. A rigid mode ``u0`` can
  be removed exactly only if every sample keeps it free; :func:`rigid_leak` measures
  ``max_k |K(tau_k) u0| / (lambda_max |M u0|)`` (the springs engaged) and ``|C u0| /
  (omega_max |M u0|)`` (the contact damping engaged) -- in the same units as the eigenvalue
  test, so **one tolerance**, :data:`RIGID_TOL`, decides both what is rigid and whether it
  decouples (:func:`check_rigid`).
* **Galerkin projection** (:func:`project`): ``x = Phi q``: ``Phi^T M Phi`` (``I`` for
  mass-normalised modes), ``Phi^T C Phi``, ``Phi^T K(tau_k) Phi`` (symmetrised), ``Phi^T F``,
  output rows ``B Phi``, contact-spring rows ``B Phi`` (other force laws are wrapped,
  :class:`ProjectedForce`).
* **Truncation** (:func:`select_modes`): by count and/or by frequency; its quasi-static error on
  one output (:func:`truncation_error`).
* **Modal damping** (:func:`modal_damping_matrix`): ``C_zeta = M Phi diag(2 zeta omega_k)
  Phi^T M`` on the elastic modes of the mean: projected on those modes it is exactly
  ``2 zeta omega_k`` on the diagonal, and zero on rigid-body modes.

Nothing here knows where the matrices came from.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .eigen import undamped_modes
from .errors import SolverError
from .nonlinear import DeadZoneSprings
from .periodic import PeriodicSystem

#: Rigid-body tolerance, relative to the largest eigenvalue of ``(<K>, M)``: a mode is rigid
#: when ``lambda <= RIGID_TOL lambda_max``, and it decouples when its leak (module docstring)
#: is below the same value. Round-off puts rigid eigenvalues and leaks at ~1e-16..1e-11 of
#: ``lambda_max``; the softest elastic modes of the models met so far sit at >= 4e-8.
RIGID_TOL = 1e-10


class ProjectedForce:
    """``Phi^T f(Phi q, Phi v, tau)`` for a generic force law ``f``."""

    def __init__(self, force_law, Phi: np.ndarray):
        self.inner = force_law
        self.Phi = Phi

    def force(self, q, v, tau):
        """Reduced force."""
        return self.Phi.T @ self.inner.force(self.Phi @ q, self.Phi @ v, tau)

    def jacobian(self, q, v, tau):
        """Reduced Jacobians ``Phi^T (df/dx) Phi``, ``Phi^T (df/dv) Phi``."""
        a, b = self.inner.jacobian(self.Phi @ q, self.Phi @ v, tau)
        return self.Phi.T @ a @ self.Phi, self.Phi.T @ b @ self.Phi


@dataclass
class MeanModes:
    """Undamped modes of the mean system ``(<K>, M)``.

    Attributes
    ----------
    omega : (m,) array
        Elastic natural angular frequencies [rad/s], ascending.
    shapes : (n, m) array
        Mass-normalised elastic shapes (zero on held coordinates).
    rigid : (n, n_rigid) array
        Mass-normalised rigid-body shapes.
    lam_max : float
        Largest eigenvalue ``omega_max^2`` (the scale of :data:`RIGID_TOL`).
    """

    omega: np.ndarray
    shapes: np.ndarray
    rigid: np.ndarray
    lam_max: float

    @property
    def n_rigid(self) -> int:
        return int(self.rigid.shape[1])

    @property
    def n_elastic(self) -> int:
        return int(self.omega.size)

    @property
    def frequencies_hz(self) -> np.ndarray:
        return self.omega / (2 * math.pi)


def mean_stiffness(system: PeriodicSystem) -> np.ndarray:
    """``<K>`` plus the engaged contact springs ``B^T <k> B`` (module docstring)."""
    K0 = system.K_mean()
    nl = system.nonlinear
    if isinstance(nl, DeadZoneSprings):
        K0 = K0 + nl.B.T @ (nl.k_samples.mean(axis=0)[:, None] * nl.B)
    return K0


def modes_of(K0: np.ndarray, M: np.ndarray, free=None, rigid_tol: float = RIGID_TOL) -> MeanModes:
    """The modes of ``(K0, M)`` on the coordinates ``free`` (default all), embedded in all
    coordinates (see :class:`MeanModes`)."""
    n = M.shape[0]
    free = np.arange(n) if free is None else np.asarray(free, dtype=np.int64)
    Kf, Mf = K0[np.ix_(free, free)], M[np.ix_(free, free)]
    md = undamped_modes(Kf, Mf, rigid_tol=rigid_tol)
    shapes = np.zeros((n, md.shapes.shape[1]))
    shapes[free] = md.shapes
    nr = md.n_rigid
    lam_max = float(md.omega[-1] ** 2) if md.omega.size else 0.0
    return MeanModes(md.omega[nr:].copy(), shapes[:, nr:], shapes[:, :nr], lam_max)


def mean_modes(system: PeriodicSystem, free=None, rigid_tol: float = RIGID_TOL) -> MeanModes:
    """Modes of the mean system ``(mean_stiffness(system), M)`` on the coordinates ``free``."""
    return modes_of(mean_stiffness(system), system.M, free, rigid_tol)


def rigid_leak(system: PeriodicSystem, modes: MeanModes) -> tuple[float, float]:
    """``(stiffness leak, damping leak)`` of the rigid modes (module docstring); ``(0, 0)``
    without rigid modes."""
    U = modes.rigid
    if U.shape[1] == 0:
        return 0.0, 0.0
    mu = max(float(np.abs(system.M @ U).max()), 1e-300)
    lam = max(modes.lam_max, 1e-300)
    KU = np.matmul(system.K_samples, U)
    CU = system.C @ U
    nl = system.nonlinear
    if isinstance(nl, DeadZoneSprings):
        BU = nl.B @ U
        KU = KU + np.einsum("ci,tc,cr->tir", nl.B, nl.k_samples, BU)
        CU = CU[None] + np.einsum("ci,tc,cr->tir", nl.B, nl.c_samples, BU)
    k_leak = float(np.abs(KU).max()) / (lam * mu)
    c_leak = float(np.abs(CU).max()) / (math.sqrt(lam) * mu)
    return k_leak, c_leak


def check_rigid(system: PeriodicSystem, modes: MeanModes, tol: float = RIGID_TOL) -> float:
    """Raise :class:`SolverError` unless every rigid mode decouples (:func:`rigid_leak` below
    ``tol``); returns the stiffness leak."""
    k_leak, c_leak = rigid_leak(system, modes)
    if k_leak > tol:
        raise SolverError(f"the mean model has {modes.n_rigid} rigid-body motion(s) that K(tau) "
                          f"does not keep free (relative |K(tau) u0| = {k_leak:.2e} > "
                          f"{tol:.0e}); the time-varying model is singular on average only: "
                          "hold the system or check its stiffness")
    if c_leak > tol:
        raise SolverError(f"the damping acts on a rigid-body motion (relative |C u0| = "
                          f"{c_leak:.2e} > {tol:.0e}); damp the elastic modes only")
    return k_leak


def select_modes(omega: np.ndarray, n_modes: int | None = None,
                 max_frequency: float | None = None) -> np.ndarray:
    """Indices of the kept modes: those with ``omega / 2 pi <= max_frequency`` [Hz], at most
    the lowest ``n_modes`` (both optional).

    Raises
    ------
    ValueError
        ``n_modes`` below 1 or above the modes available, or no mode below ``max_frequency``.
    """
    keep = np.arange(omega.size)
    if max_frequency is not None:
        keep = keep[omega / (2 * math.pi) <= max_frequency]
        if keep.size == 0:
            low = omega[0] / (2 * math.pi) if omega.size else float("nan")
            raise ValueError(f"max_frequency = {max_frequency:.4g} Hz: no elastic mode below it "
                             f"(lowest {low:.4g} Hz)")
    if n_modes is not None:
        if not 1 <= n_modes <= omega.size:
            raise ValueError(f"n_modes = {n_modes}: allowed 1..{omega.size}")
        keep = keep[:n_modes]
    return keep


def _sym(A):
    return 0.5 * (A + np.swapaxes(A, -1, -2))


def project(system: PeriodicSystem, Phi: np.ndarray, *, mass_normalised: bool = False,
            names=None) -> PeriodicSystem:
    """Galerkin projection ``x = Phi q`` (module docstring).

    Parameters
    ----------
    system : PeriodicSystem
    Phi : (n, m) array
    mass_normalised : bool
        ``Phi^T M Phi = I`` (to round-off): the reduced mass is set to ``I`` exactly.
    names : list of str, optional
        Reduced coordinate names (default ``mode 1 .. mode m``).
    """
    m = Phi.shape[1]
    K = _sym(np.einsum("ia,kij,jb->kab", Phi, system.K_samples, Phi, optimize=True))
    M = np.eye(m) if mass_normalised else _sym(Phi.T @ system.M @ Phi)
    C = _sym(Phi.T @ system.C @ Phi)
    nl = system.nonlinear
    if isinstance(nl, DeadZoneSprings):
        nl_r = DeadZoneSprings(nl.B @ Phi, nl.k_samples, nl.e_samples, nl.backlash, nl.c_samples)
    elif nl is not None:
        nl_r = ProjectedForce(nl, Phi)
    else:
        nl_r = None
    outputs = {k: np.asarray(B) @ Phi for k, B in system.outputs.items()}
    red = PeriodicSystem(M, C, np.ascontiguousarray(K), system.F_samples @ Phi, system.omega,
                         nl_r, outputs, list(names) if names is not None
                         else [f"mode {i + 1}" for i in range(m)])
    return red


@dataclass
class ModalReduction:
    """A periodic system on (some of) the elastic modes of its mean.

    Attributes
    ----------
    system : PeriodicSystem
        Reduced system (``M = I``, coordinates ascending in frequency).
    modes : MeanModes
        All modes of the mean.
    keep : (m,) int array
        Indices of the kept elastic modes.
    rigid_leak : float
        Stiffness leak of the removed rigid modes (:func:`rigid_leak`).
    """

    system: PeriodicSystem
    modes: MeanModes
    keep: np.ndarray
    rigid_leak: float = 0.0

    @property
    def Phi(self) -> np.ndarray:
        """(n, m) kept mass-normalised shapes, ``x = Phi q``."""
        return self.modes.shapes[:, self.keep]

    @property
    def omega(self) -> np.ndarray:
        """(m,) natural angular frequencies of the kept modes [rad/s]."""
        return self.modes.omega[self.keep]

    @property
    def n_rigid(self) -> int:
        return self.modes.n_rigid


def reduce(system: PeriodicSystem, *, free=None, n_modes: int | None = None,
           max_frequency: float | None = None, modes: MeanModes | None = None,
           check: bool = True, names=None) -> ModalReduction:
    """Project ``system`` on the elastic modes of its mean (module docstring): rigid modes
    removed (and checked, :func:`check_rigid`, with ``check``), kept modes by
    :func:`select_modes`, :func:`project` with ``M = I``.

    ``modes``: reuse modes already computed by :func:`mean_modes` for this system.
    """
    modes = mean_modes(system, free) if modes is None else modes
    leak = check_rigid(system, modes) if check else rigid_leak(system, modes)[0]
    keep = select_modes(modes.omega, n_modes, max_frequency)
    red = project(system, modes.shapes[:, keep], mass_normalised=True, names=names)
    return ModalReduction(red, modes, keep, leak)


def truncation_error(system: PeriodicSystem, modes: MeanModes, keep, output) -> tuple[float, float]:
    """Quasi-static error of truncating to the modes ``keep`` on the output row ``output``
    ``(n,)``: ``(mean, fluctuation)`` -- the relative change of the mean of ``y = output x``
    and the largest change over the samples of its alternating part relative to its
    peak-to-peak, with ``x = K(tau_k)^-1 F(tau_k)`` on all elastic modes and on the kept ones
    (for a nonlinear system the mean only, with ``K = diag omega^2``; 0 when nothing is
    dropped)."""
    keep = np.asarray(keep)
    mask = np.zeros(modes.n_elastic, bool)
    mask[keep] = True
    if mask.all():
        return 0.0, 0.0
    Phi = modes.shapes
    b = np.asarray(output) @ Phi
    Fm = system.F_samples @ Phi
    if system.nonlinear is not None:
        xa = Fm.mean(axis=0) / modes.omega ** 2
        ya, yk = b @ xa, b[mask] @ xa[mask]
        return float(abs(yk - ya) / max(abs(ya), 1e-300)), 0.0
    Ka = _sym(np.einsum("ia,kij,jb->kab", Phi, system.K_samples, Phi, optimize=True))
    ya, yk = [], []
    for K, f in zip(Ka, Fm):
        ya.append(b @ np.linalg.solve(K, f))
        yk.append(b[mask] @ np.linalg.solve(K[np.ix_(mask, mask)], f[mask]))
    ya, yk = np.array(ya), np.array(yk)
    mean = abs(yk.mean() - ya.mean()) / max(abs(ya.mean()), 1e-300)
    ptp = np.ptp(ya)
    fl = np.abs((yk - yk.mean()) - (ya - ya.mean())).max() / ptp if ptp > 0 else 0.0
    return float(mean), float(fl)


def modal_damping_matrix(M: np.ndarray, modes: MeanModes, zeta) -> np.ndarray:
    """``C_zeta = M Phi diag(2 zeta omega_k) Phi^T M`` on the elastic modes of ``modes``
    (module docstring); ``zeta`` a ratio or one per elastic mode."""
    zeta = np.broadcast_to(np.asarray(zeta, float), modes.omega.shape)
    MP = M @ modes.shapes
    return (MP * (2.0 * zeta * modes.omega)) @ MP.T


@dataclass
class RigidSplit:
    """A periodic system whose rigid-body motions decouple exactly, split into them and the rest.

    With the complete mass-normalised modes ``W = [U, Phi]`` of the mean (``W^T M W = I``),
    ``x = U q_r + Phi q_e``. When every sample keeps the rigid modes free on both sides
    (``K(tau) U = 0``, ``U^T K(tau) = 0``, ``C U = 0``, ``U^T C = 0`` to :data:`RIGID_TOL`) the
    rigid coordinates obey ``q_r'' = U^T F(tau)`` on their own and the elastic ones the projected
    system :attr:`elastic`. A periodic solution exists only if ``<U^T F> = 0`` (no mean load on a
    free motion); its rigid part is then fixed up to a constant, and the **stated condition**
    is ``<q_r> = U^T M <x> = 0``: the mass-weighted mean rigid-body displacement is zero.

    Attributes
    ----------
    U : (n, r) array
        Mass-normalised rigid shapes.
    Phi : (n, n - r) array
        Mass-normalised elastic shapes (all of them: the split is exact, not a truncation).
    elastic : PeriodicSystem
        ``project(system, Phi)`` with ``M = I``.
    f_rigid : (n_tau, r) array
        Samples of the rigid forcing ``U^T F(tau)``.
    """

    U: np.ndarray
    Phi: np.ndarray
    elastic: PeriodicSystem
    f_rigid: np.ndarray

    @property
    def n_rigid(self) -> int:
        return int(self.U.shape[1])

    def physical(self, q_rigid: np.ndarray, q_elastic: np.ndarray) -> np.ndarray:
        """``x = U q_r + Phi q_e`` (last axis: coordinates)."""
        return q_rigid @ self.U.T + q_elastic @ self.Phi.T


def split_rigid(system: PeriodicSystem, tol: float = RIGID_TOL) -> "RigidSplit | None":
    """The exact rigid/elastic split of :class:`RigidSplit`, or ``None`` when the mean has no
    rigid-body mode, when some sample or the damping couples it (then the time-varying system is
    not singular and is solved as it is), or for a nonlinear system.

    Raises
    ------
    SolverError
        The mean forcing loads a free rigid-body motion (``|<U^T F>|`` above ``tol`` relative
        to ``|F|``): no periodic solution exists (the motion drifts); hold that motion.
    """
    if system.nonlinear is not None:
        return None
    K0, M = system.K_mean(), system.M
    scale = max(float(np.abs(K0).max()), float(np.abs(system.K_samples).max()))
    Ks, C = system.K_samples, system.C
    if scale == 0.0 or not (np.allclose(Ks, np.swapaxes(Ks, 1, 2), rtol=1e-12, atol=1e-14 * scale)
                            and np.allclose(M, M.T, rtol=1e-12, atol=0)
                            and np.allclose(C, C.T, rtol=1e-12, atol=1e-300)):
        return None   # project() symmetrises: only symmetric (non-gyroscopic) systems split
    md = modes_of(K0, M)
    if md.n_rigid == 0:
        return None
    U = md.rigid
    mu = max(float(np.abs(M @ U).max()), 1e-300)
    lam = max(md.lam_max, scale / max(float(np.abs(M).max()), 1e-300), 1e-300)
    leaks = (np.abs(np.matmul(system.K_samples, U)).max(),
             np.abs(np.matmul(U.T, system.K_samples)).max())
    if max(leaks) / (lam * mu) > tol:
        return None
    c_leak = max(float(np.abs(system.C @ U).max()), float(np.abs(U.T @ system.C).max()))
    if c_leak / (math.sqrt(lam) * mu) > tol:
        return None
    f_r = system.F_samples @ U
    f_scale = max(float(np.abs(system.F_samples).max()) * float(np.abs(U).max()), 1e-300)
    mean = np.abs(f_r.mean(axis=0))
    if mean.max() > tol * f_scale:
        j = int(np.argmax(mean))
        shape = U[:, j] / np.abs(U[:, j]).max()
        raise SolverError(
            f"the mean load {f_r.mean(axis=0)[j]:.6g} acts on a free rigid-body motion "
            f"(shape {np.array2string(shape, precision=3, max_line_width=200)}) that no stiffness "
            "holds: no periodic solution exists (the motion drifts); hold it or remove the load")
    Phi = md.shapes
    elastic = project(system, Phi, mass_normalised=True)
    return RigidSplit(U, Phi, elastic, f_r)
