"""Campbell diagram: natural frequencies of the gear model against input speed, with mesh-order
and shaft-order lines, their crossings, and modes tracked through crossings and veering by MAC.

::

    diagram = model.campbell("0:10000:101 rpm", orders=(1, 2, 3))
    diagram.crossings, diagram.to_dataset(), diagram.plot()

Speeds are input speeds in rad/s (the ``speed`` coordinate), frequencies in Hz; rpm appears
only on plot axes. The low-level functions here take the assembled
:class:`gearsim.assembly.lti.LTIModel` (``model.lti``).

Without rotation terms the frequencies are those of the LTI model (eq. 45), constant in speed,
and a mode at ``f_i`` crosses the order-``k`` mesh line ``f = k f_mesh = k z_1 |r_1| Omega / 2 pi``
at ``Omega = 2 pi f_i / (k z_1 |r_1|)`` (``r_1`` the pinion's speed ratio to the input gear,
``Omega`` the input speed in rad/s) and the shaft line ``f = k |r_g| Omega / 2 pi`` at
``Omega = 2 pi f_i / (k |r_g|)``.

**Rotation terms** (``rotation_terms=True``): a flexible gear body turns under the stationary
mesh (paper §3.3, eq. 16, :mod:`gearsim.assembly.rotation`); in the body coordinates the mesh
stiffness is periodic. For an axisymmetric plate body with complete ``cos n beta, sin n beta``
pairs the stationary-frame amplitudes ``p = R(n phi) q_f`` (``phi = Omega_g t`` the body rotation,
``R`` the rotation by ``n phi`` of each pair) see a constant mesh, because the shapes met at the
contact are those of the reference orientation (``T^T K_m^rot(t) T = K_m^fixed``, checked in the
tests against :func:`gearsim.assembly.rotation.rotating_mesh_stiffness`). The body-frame rate is
``q_f' = R^T (p' - W p)`` with ``W = blockdiag(n Omega_g J)``, ``J = [[0, -1], [1, 0]]``, so the
kinetic energy ``1/2 q'^T M q'`` becomes ``1/2 (x' - W x)^T M (x' - W x)`` and Lagrange's
equations give the LTI gyroscopic system (Tobias & Arnold 1957, Proc. IMechE 171: the
travelling waves of a rotating disk seen from a stationary load)

.. math:: M \\ddot x + (W^T M - M W) \\dot x + (K - W^T M W) x = 0 ,

whose frequencies depend on speed: an isolated pair ``(omega_b, n)`` splits into
``|omega_b +- n Omega_g|`` (forward and backward waves), and the mesh couples them with the other
modes (crossings and veering). ``M`` is the reference mass (the paper's constant ``M``; the
coupling of the ``n = 1`` functions with the hub tilt is taken at the reference orientation,
exact in the stationary frame); centrifugal stiffening and the gyroscopic moments of the
spinning rigid blanks are not in the paper's model and are left out. Rigid gears have ``W = 0``:
the switch changes nothing. Bodies with holes, incomplete pairs (even ``n_circumferential``),
ring or FE bodies are refused with the reason.

**Planetary sets** (``frame_terms``, default: as the case's ``carrier_frame_terms``): the
members of a set are modelled in the frame of its carrier (docs/planetary.md), so at input
speed ``w`` the Coriolis ``w G_frame`` (skew) and the centripetal ``-w^2 M_frame`` enter
(:func:`gearsim.assembly.lti.carrier_frame_matrices`; Lin & Parker 1999, eq. 1), as in the
DTE, run-up, HB sweep and stability chart:

.. math:: M \\ddot x + w G_{frame} \\dot x + (K - w^2 M_{frame}) x = 0 .

The rigid rotation of the set lies in the null space of both, so the elastic modes at rest
carry the problem exactly (:class:`GyroscopicModes`; all free coordinates in first-order form
where a rigid-body mode is reached by the terms). Together with a plate body's rotation terms
(``rotation_terms=True`` on flexible plate members of a set) it is refused: not validated. The degenerate translational pairs split into a forward and a backward
whirl, the rotational modes stay simple and the planet modes keep their multiplicity ``N - 3``
(Cooley & Parker 2012, "Vibration properties of high-speed planetary gears with gyroscopic
effects", J. Vib. Acoust. 134, 061014); at rest each degenerate pair is turned to the limits
of the whirling modes (first-order perturbation) so that tracking starts continuous.

Tracking: at each speed the modes are matched to the previous speed's by the largest total MAC
(Hungarian assignment on the mass-weighted ``MAC = |a^H M b|^2 / ((a^H M a)(b^H M b))`` of
the displacement parts); where
the smallest matched MAC is below ``mac_min`` the speed step is halved (up to ``max_refine``
times) so that a mode is followed continuously through veering, and through a true crossing (a
mode keeps its shape and its line).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field

import numpy as np

from gearsim.case.limits import as_count, check_size
from gearsim.errors import CaseError
from gearsim.results.base import Result, new_axes

DEFAULT_ORDERS = (1, 2, 3)
DEFAULT_SPEED_POINTS = 101
RPM = 2 * math.pi / 60.0          # rad/s per rpm (plot axes only)


# ----------------------------------------------------------------------------- kinematics
def gear_rates(model) -> tuple[np.ndarray, int]:
    """Rotation rate of every gear per unit input rotation (signed, about +z) and the input
    gear, from the tooth counts (:func:`gearsim.assembly.periodic.train_kinematics`)."""
    from gearsim.assembly.periodic import train_kinematics
    from gearsim.elements.mesh.time_varying import TimeVaryingMesh
    case = model.case
    meshes = [TimeVaryingMesh(case, m, model.centres, None, "midpoint") for m in case.meshes]
    if not meshes:
        return np.ones(len(case.gears)), 0
    kin = train_kinematics(case, meshes)
    return np.array([float(r) for r in kin.rates]), kin.input_gear


@dataclass
class OrderLine:
    """An excitation line ``f = k c Omega`` (``Omega`` the input speed [rad/s]; ``c`` Hz per rad/s
    of the first order)."""

    kind: str          # "mesh" or "shaft"
    name: str          # the mesh name, or the gears turning at this speed
    order: int
    hz_per_speed: float

    @property
    def slope(self) -> float:
        """``k c``: the line's frequency [Hz] per rad/s of input speed."""
        return self.order * self.hz_per_speed

    @property
    def hz_per_rpm(self) -> float:
        """``c`` per rpm (display)."""
        return self.hz_per_speed * RPM

    @property
    def label(self) -> str:
        """E.g. ``"2x mesh mesh1"``, ``"1x shaft gear2"``."""
        return f"{self.order}x {self.kind} {self.name}"

    def to_dict(self) -> dict:
        """JSON-able form."""
        return {"kind": self.kind, "name": self.name, "order": self.order,
                "hz_per_rad_s": self.slope, "label": self.label}


def order_lines(model, orders=DEFAULT_ORDERS) -> list[OrderLine]:
    """Mesh-order lines (meshes with tooth counts) and shaft-order lines (one per distinct gear
    speed) of a model."""
    rates, _ = gear_rates(model)
    case = model.case
    out = []
    for m in case.meshes:
        teeth = m.teeth or (case.gear(m.gears[0]).teeth, case.gear(m.gears[1]).teeth)
        if teeth[0] is None:
            continue
        r = abs(rates[case.gear_index(m.gears[0])])
        out += [OrderLine("mesh", m.name, int(k), teeth[0] * r / (2 * math.pi)) for k in orders]
    speeds = {}
    for g, r in zip(case.gears, rates):
        if r != 0:
            speeds.setdefault(round(abs(r), 12), []).append(g.name)
    for r, names in sorted(speeds.items()):
        out += [OrderLine("shaft", "+".join(names), int(k), r / (2 * math.pi)) for k in orders]
    return out


# ----------------------------------------------------------------------------- rotation terms
def _pairs(body):
    """``[(i_cos, i_sin, n)]`` flexible-coordinate pairs of a plate body; raises ``ValueError``
    naming a function without its partner."""
    info = body.basis_info()
    index = {(b.field, b.radial_index, b.order, b.kind): i for i, b in enumerate(info)}
    pairs = []
    for (f, k, n, kind), i in index.items():
        if kind == "const":
            continue
        other = index.get((f, k, n, "sin" if kind == "cos" else "cos"))
        if other is None:
            raise ValueError(f"the {kind} {n} beta function has no {'sin' if kind == 'cos' else 'cos'}"
                             f" partner (use an odd n_circumferential)")
        if kind == "cos":
            pairs.append((i, other, n))
    return pairs


def rotation_generator(model) -> np.ndarray:
    """``W0`` (n, n) with ``W = Omega_in W0``: ``n r_g J`` on each ``(cos, sin)`` pair of every
    flexible gear (``r_g`` its rotation rate per input rotation), zero elsewhere.

    Raises
    ------
    CaseError
        For a flexible body that is not an axisymmetric plate with complete pairs.
    """
    rates, _ = gear_rates(model)
    n = model.n_dof
    W0 = np.zeros((n, n))
    for g, (gear, body) in enumerate(zip(model.case.gears, model.bodies)):
        if not body.n_flex:
            continue
        where = f"gears[{gear.name}]"
        if not hasattr(body, "basis_info") or gear.body.model != "plate":
            raise CaseError(f"{where}.body.model = {gear.body.model}: rotation terms need plate "
                            f"bodies (axisymmetric cos/sin Ritz basis); use rotation_terms=False")
        if gear.blank.holes:
            raise CaseError(f"{where}.blank.holes: a holed blank is not axisymmetric, so its "
                            f"stationary-frame model is not time-invariant; use rotation_terms=False")
        try:
            pairs = _pairs(body)
        except ValueError as exc:
            raise CaseError(f"{where}.body.n_circumferential = {body.n_circumferential}: {exc}; "
                            f"rotation terms need complete pairs") from None
        off = model.offsets[g] + 6
        for ic, is_, order in pairs:
            a, b = off + ic, off + is_
            W0[b, a] += order * rates[g]
            W0[a, b] -= order * rates[g]
    return W0


def pair_rotation(model, angles) -> np.ndarray:
    """``T`` (n, n) with ``q = T p``: body coordinates from stationary-frame ones when the gears
    are turned by ``angles`` (one per gear, rad, about +z) from their reference orientation
    (identity on rigid coordinates and constants; ``R(n phi)^T`` on each pair)."""
    n = model.n_dof
    T = np.eye(n)
    for g, body in enumerate(model.bodies):
        if not body.n_flex or not hasattr(body, "basis_info"):
            continue
        off = model.offsets[g] + 6
        for ic, is_, order in _pairs(body):
            c, s = math.cos(order * angles[g]), math.sin(order * angles[g])
            a, b = off + ic, off + is_
            # p = R q with R = [[c, -s], [s, c]] on (cos, sin); q = R^T p
            T[a, a], T[a, b], T[b, a], T[b, b] = c, s, -s, c
    return T


# ----------------------------------------------------------------------------- modes
def speed_modes(model, speed: float, W0=None, free=None):
    """Undamped frequencies [Hz] (ascending, rigid-body modes left out) and displacement shapes
    (free coordinates, columns) at an input speed [rad/s]; LTI when ``W0`` is ``None``."""
    from solvers.eigen import undamped_modes
    free = model.free_dofs if free is None else free
    K = model.stiffness()[np.ix_(free, free)]
    M = model.M[np.ix_(free, free)]
    if W0 is None:
        modes = undamped_modes(K, M)
        keep = modes.omega > 0
        return modes.frequencies_hz[keep], modes.shapes[:, keep].astype(complex)
    W = float(speed) * W0[np.ix_(free, free)]
    G = W.T @ M - M @ W
    Keff = K - W.T @ M @ W
    return _state_space_modes(M, G, Keff)


def _state_space_modes(M, G, Keff):
    """Frequencies [Hz] and shapes of ``M x'' + G x' + Keff x = 0`` (first-order form), one of
    each conjugate pair, the zero (rigid-body) eigenvalues left out."""
    n = M.shape[0]
    Minv = np.linalg.inv(M)
    A = np.zeros((2 * n, 2 * n))
    A[:n, n:] = np.eye(n)
    A[n:, :n] = -Minv @ Keff
    A[n:, n:] = -Minv @ G
    lam, V = np.linalg.eig(A)
    scale = max(float(np.abs(lam).max()), 1e-300)
    sel = lam.imag > 1e-9 * scale     # one of each conjugate pair; rigid-body modes (0) out
    lam, V = lam[sel], V[:n, sel]
    order = np.argsort(np.abs(lam.imag))
    return np.abs(lam.imag[order]) / (2 * math.pi), V[:, order]


def frame_matrices(lti, frame_terms=None):
    """The carrier-frame terms of the planetary sets per unit input speed, ``(G_frame,
    M_frame)`` (:func:`gearsim.assembly.lti.carrier_frame_matrices`: Coriolis ``w G_frame``,
    centripetal ``-w^2 M_frame`` at input speed ``w``), or ``(None, None)``.

    ``frame_terms``: ``None`` follows the case (``planetary[].carrier_frame_terms``), ``False``
    leaves them out, ``True`` takes them for every set (refused without a turning carrier).
    """
    if frame_terms is None:
        return lti.G_frame, lti.M_frame
    if not isinstance(frame_terms, (bool, np.bool_)):
        raise CaseError(f"frame_terms = {frame_terms!r}: True, False or None (follow the case's "
                        f"planetary[].carrier_frame_terms)")
    if not frame_terms:
        return None, None
    import dataclasses
    from gearsim.assembly.lti import carrier_frame_matrices
    case = lti.case
    on = dataclasses.replace(case, planetary=type(case.planetary)(
        dataclasses.replace(ps, carrier_frame_terms=True) for ps in case.planetary))
    G, Mf = carrier_frame_matrices(on, lti.bodies, lti.offsets, lti.n_dof)
    if G is None:
        raise CaseError("frame_terms = True: the model has no planetary set whose carrier "
                        "turns, so there are no carrier-frame terms; leave frame_terms out")
    return G, Mf


@dataclass
class GyroscopicModes:
    """The speed-dependent eigenproblem ``M x'' + w G1 x' + (K - w^2 K2) x = 0`` projected on
    the elastic modes at rest (mass-normalised ``Phi``, ``Phi^T K Phi = diag(omega0^2)``), ``w``
    the input speed [rad/s].

    With the carrier-frame terms ``G1 = G_frame`` (skew) and ``K2 = M_frame``, plus for turning
    plate bodies ``W0^T M - M W0`` and ``W0^T M W0`` (module docstring). The projection is exact
    when the rigid-body modes at rest lie in the null space of ``K``, ``G1`` and ``K2`` (checked
    by :func:`gyroscopic_modes`): a rigid rotation of a planetary set stores no energy in the
    carrier frame (:func:`gearsim.assembly.lti.carrier_frame_matrices`), so it decouples and the
    elastic coordinates carry the whole problem.

    At ``w = 0`` the degenerate eigenspaces (the translational pairs of a planetary set) are
    split by first-order perturbation theory: in each cluster of equal ``omega0`` the basis is
    the eigenvectors of the Hermitian ``i Phi_c^T G1 Phi_c``, the limits ``w -> 0`` of the
    forward and backward whirling modes, so that tracking by MAC is continuous from rest.
    """

    Phi: np.ndarray          # (n_free, n_e)
    omega0: np.ndarray       # (n_e,) rad/s
    G1: np.ndarray           # (n_e, n_e) skew, per unit speed
    K2: np.ndarray           # (n_e, n_e) symmetric, per unit speed squared

    def __call__(self, speed: float):
        """Frequencies [Hz] (ascending) and shapes (free coordinates) at input speed [rad/s].

        A divergence (a real pair of eigenvalues, far beyond the speeds of gears) shows as a
        frequency 0; a flutter pair as two modes of one frequency."""
        w = float(speed)
        n = self.omega0.size
        if w == 0.0:
            return self.omega0 / (2 * math.pi), (self.Phi @ self.rest_basis()).astype(complex)
        A = np.zeros((2 * n, 2 * n))
        A[:n, n:] = np.eye(n)
        A[n:, :n] = -(np.diag(self.omega0 ** 2) - w * w * self.K2)
        A[n:, n:] = -w * self.G1
        lam, V = np.linalg.eig(A)
        pick = np.argsort(-lam.imag, kind="stable")[:n]     # one of each pair / quadruple
        lam, V = lam[pick], V[:n, pick]
        order = np.argsort(np.abs(lam.imag), kind="stable")
        f, V = np.abs(lam.imag[order]), V[:, order]
        for k, j in _clusters(f):
            V[:, k:j] = _canonical_basis(V[:, k:j])
        return f / (2 * math.pi), self.Phi @ V

    def rest_basis(self) -> np.ndarray:
        """(n_e, n_e) complex basis of the modal coordinates at rest: the identity, turned in
        each cluster of equal frequencies to the eigenvectors of ``i G1`` restricted to it
        (left as it is where ``G1`` does not act on the cluster: modes that stay degenerate)."""
        n = self.omega0.size
        B = np.eye(n, dtype=complex)
        scale = max(float(np.abs(self.G1).max()), 1e-300)
        for k, j in _clusters(self.omega0):
            H = 1j * self.G1[k:j, k:j]
            if np.abs(H).max() > 1e-9 * scale:
                _mu, U = np.linalg.eigh(0.5 * (H + H.conj().T))
                B[k:j, k:j] = U
        return B


def _clusters(values, rtol: float = 1e-7):
    """``[(k, j)]``: runs ``values[k:j]`` (ascending) of two or more equal values."""
    out, k, n = [], 0, len(values)
    while k < n:
        j = k + 1
        while j < n and values[j] - values[k] <= rtol * max(values[k], 1e-300):
            j += 1
        if j - k > 1:
            out.append((k, j))
        k = j
    return out


def _canonical_basis(V: np.ndarray) -> np.ndarray:
    """An orthonormal basis of the span of ``V`` (modal coordinates) that does not depend on
    how the eigen-solver picked it: the projections of the unit vectors that the span holds
    best (pivoted QR), orthonormalised, so that a degenerate eigenspace that does not change
    with the speed keeps its basis and MAC tracking follows it."""
    import scipy.linalg
    Q, _ = np.linalg.qr(V)
    _, _, piv = scipy.linalg.qr(Q.conj().T, pivoting=True)
    B = Q @ Q.conj().T[:, np.sort(piv[:V.shape[1]])]
    B, _ = np.linalg.qr(B)
    return B


def gyroscopic_modes(lti, free, G1_full, K2_full, tol: float = 1e-9):
    """:class:`GyroscopicModes` of the full-coordinate ``G1``, ``K2`` (per unit input speed), or
    ``None`` where the rigid-body modes at rest do not lie in their null space (the projection
    would not be exact: :func:`_state_space_modes` on all coordinates is used then)."""
    from solvers.eigen import undamped_modes
    K = lti.stiffness()[np.ix_(free, free)]
    M = lti.M[np.ix_(free, free)]
    G1 = G1_full[np.ix_(free, free)]
    K2 = K2_full[np.ix_(free, free)]
    modes = undamped_modes(K, M)
    keep = modes.omega > 0
    U = modes.shapes[:, ~keep]
    if U.size:
        for X in (G1, K2):
            scale = max(float(np.abs(X).max()), 1e-300) * float(np.abs(U).max())
            if np.abs(X @ U).max() > tol * scale:
                return None
    Phi = modes.shapes[:, keep]
    Phi = Phi / np.sqrt(np.einsum("ij,ij->j", Phi, M @ Phi))
    Gp = Phi.T @ G1 @ Phi
    Kp = Phi.T @ K2 @ Phi
    return GyroscopicModes(Phi, modes.omega[keep], 0.5 * (Gp - Gp.T), 0.5 * (Kp + Kp.T))


def mac(a: np.ndarray, b: np.ndarray, metric: np.ndarray | None = None) -> np.ndarray:
    """Modal assurance criterion matrix ``|a_i^H W b_j|^2 / ((a_i^H W a_i)(b_j^H W b_j))`` of two
    shape sets (columns); ``W`` = ``metric`` (default the identity). The gear model uses the
    mass matrix: coordinates of mixed units (m, rad, Ritz amplitudes) make the plain MAC of two
    different modes large, while distinct modes are mass-orthogonal."""
    Wb = b if metric is None else metric @ b
    Wa = a if metric is None else metric @ a
    num = np.abs(a.conj().T @ Wb) ** 2
    den = np.outer(np.sum(a.conj() * Wa, axis=0).real, np.sum(b.conj() * Wb, axis=0).real)
    return num / np.maximum(den, 1e-300)


def track_modes(solve, params, n_track: int, mac_min: float = 0.8, max_refine: int = 6,
                extra: int = 4, metric: np.ndarray | None = None, on_step=None):
    """Follow ``n_track`` modes over increasing ``params`` by MAC.

    Parameters
    ----------
    solve : callable
        ``p -> (frequencies (m,), shapes (n, m))`` sorted by frequency.
    params : array
        The grid (increasing).
    n_track : int
        Modes followed: the lowest ``n_track`` at ``params[0]``.
    mac_min : float
        Smallest acceptable matched MAC between consecutive evaluations; below it the step is
        halved (at most ``max_refine`` times).
    extra : int
        Candidates beyond ``n_track`` considered at each step (modes entering from above).
    metric : (n, n) array, optional
        Weight of the MAC (:func:`mac`), e.g. the mass matrix.
    on_step : callable, optional
        Called after each grid step (progress).

    Returns
    -------
    freq : (n_params, n_track) array
        Tracked frequencies (column ``j`` = the mode that was ``j``-th at ``params[0]``).
    mac_min_step : (n_params - 1, n_track) array
        Smallest MAC met by each mode between consecutive grid points.
    shapes : list of (n, n_track) arrays
        Tracked shapes at each grid point.
    """
    from scipy.optimize import linear_sum_assignment
    params = np.asarray(params, dtype=float)
    f0, V0 = solve(params[0])
    if f0.size < n_track:
        raise CaseError(f"n_modes = {n_track}: the model has only {f0.size} elastic modes")
    f_prev, V_prev = f0[:n_track], V0[:, :n_track]
    freq = [f_prev.copy()]
    shapes = [V_prev.copy()]
    worst = []

    def step(p_a, V_a, p_b, depth):
        f, V = solve(p_b)
        m = min(f.size, n_track + extra)
        C = mac(V_a, V[:, :m], metric)
        r, c = linear_sum_assignment(-C)
        got = C[r, c]
        if got.min() < mac_min and depth < max_refine:
            p_mid = 0.5 * (p_a + p_b)
            _f, V_mid, w1 = step(p_a, V_a, p_mid, depth + 1)
            f2, V2, w2 = step(p_mid, V_mid, p_b, depth + 1)
            return f2, V2, np.minimum(w1, w2)
        perm = np.empty(n_track, dtype=int)
        perm[r] = c
        return f[perm], V[:, perm], got[np.argsort(r)]

    for p_a, p_b in zip(params[:-1], params[1:]):
        f_prev, V_prev, w = step(p_a, V_prev, p_b, 0)
        freq.append(f_prev.copy())
        shapes.append(V_prev.copy())
        worst.append(w)
        if on_step is not None:
            on_step()
    return np.array(freq), np.array(worst).reshape(-1, n_track), shapes


# ----------------------------------------------------------------------------- the diagram
@dataclass
class Crossing:
    """A mode line meeting an order line."""

    mode: int              # mode number (gearsim modal numbering at the first speed)
    line: OrderLine
    speed: float           # input speed [rad/s]
    frequency_hz: float

    def to_dict(self) -> dict:
        """JSON-able form (SI)."""
        return {"mode": self.mode, "line": self.line.label, "kind": self.line.kind,
                "order": self.line.order, "speed_rad_s": self.speed,
                "frequency_hz": self.frequency_hz}


@dataclass(repr=False)
class CampbellDiagram(Result):
    """Tracked frequencies against speed, order lines and crossings.

    Attributes
    ----------
    case_name : str
    speed : (n_speed,) array
        Input speeds [rad/s].
    frequencies_hz : (n_speed, n_modes) array
        Column ``j``: mode ``mode_numbers[j]`` followed by MAC (``natural_frequency`` in the
        dataset).
    mode_numbers : (n_modes,) int array
        :func:`gearsim.analyses.modal` numbers at the first speed.
    labels : list of str
    mac_min : (n_speed - 1, n_modes) array
        Smallest MAC of each mode between consecutive speeds (after refinement).
    lines : list of OrderLine
    crossings : list of Crossing
    rotation_terms : bool
    frame_terms : bool
        The carrier-frame (Coriolis, centripetal) terms of planetary sets were in
        (``carrier_frame_terms`` in the dataset's attributes).
    """

    kind = "campbell"

    case_name: str
    speed: np.ndarray
    frequencies_hz: np.ndarray
    mode_numbers: np.ndarray
    labels: list
    mac_min: np.ndarray
    lines: list
    crossings: list = field(default_factory=list)
    rotation_terms: bool = False
    frame_terms: bool = False

    # ------------------------------------------------------------ Result protocol
    def to_dataset(self):
        """``natural_frequency`` [Hz] over ``(speed [rad/s], mode)``, ``mode_label``,
        ``min_mac`` over ``(step, mode)``; the order lines (dimension ``line``) and the crossings
        (dimension ``crossing``)."""
        import xarray as xr
        lines = self.lines
        index = {id(ln): i for i, ln in enumerate(lines)}
        cr = self.crossings
        ds = xr.Dataset(
            {"natural_frequency": (("speed", "mode"), np.asarray(self.frequencies_hz, float),
                                   {"units": "Hz", "long_name": "natural frequency, tracked "
                                                               "by MAC"}),
             "mode_label": (("mode",), np.asarray(self.labels, dtype=str)),
             "min_mac": (("step", "mode"), np.asarray(self.mac_min, float).reshape(
                 -1, len(self.mode_numbers)),
                 {"units": "1", "long_name": "smallest MAC between consecutive speeds"}),
             "line_kind": (("line",), np.asarray([ln.kind for ln in lines], dtype=str)),
             "line_name": (("line",), np.asarray([ln.name for ln in lines], dtype=str)),
             "line_order": (("line",), np.asarray([ln.order for ln in lines], dtype=int)),
             "line_slope": (("line",), np.asarray([ln.slope for ln in lines], dtype=float),
                            {"units": "Hz s/rad", "long_name": "order line frequency per input "
                                                              "speed"}),
             "crossing_mode": (("crossing",), np.asarray([c.mode for c in cr], dtype=int)),
             "crossing_line": (("crossing",), np.asarray([index[id(c.line)] for c in cr],
                                                         dtype=int)),
             "crossing_speed": (("crossing",), np.asarray([c.speed for c in cr], dtype=float),
                                {"units": "rad/s"}),
             "crossing_frequency": (("crossing",), np.asarray([c.frequency_hz for c in cr],
                                                              dtype=float), {"units": "Hz"})},
            coords={"speed": ("speed", np.asarray(self.speed, float), {"units": "rad/s",
                                                                       "long_name": "input speed"}),
                    "mode": ("mode", np.asarray(self.mode_numbers, dtype=int))},
            attrs={"gearsim_result": self.kind, "case_name": self.case_name,
                   "rotation_terms": int(bool(self.rotation_terms)),
                   "carrier_frame_terms": int(bool(self.frame_terms)),
                   "sweep_dims": json.dumps(["speed"])})
        return ds

    @classmethod
    def from_dataset(cls, ds) -> "CampbellDiagram":
        """Inverse of :meth:`to_dataset`."""
        lines = [OrderLine(str(k), str(n), int(o), float(s) / int(o)) for k, n, o, s in
                 zip(ds["line_kind"].values, ds["line_name"].values, ds["line_order"].values,
                     ds["line_slope"].values)]
        crossings = [Crossing(int(m), lines[int(i)], float(s), float(f)) for m, i, s, f in
                     zip(ds["crossing_mode"].values, ds["crossing_line"].values,
                         ds["crossing_speed"].values, ds["crossing_frequency"].values)]
        return cls(str(ds.attrs.get("case_name", "")), np.asarray(ds["speed"].values, float),
                   np.asarray(ds["natural_frequency"].values, float),
                   np.asarray(ds["mode"].values, int), [str(x) for x in ds["mode_label"].values],
                   np.asarray(ds["min_mac"].values, float), lines, crossings,
                   bool(int(ds.attrs.get("rotation_terms", 0))),
                   bool(int(ds.attrs.get("carrier_frame_terms", 0))))

    def summary(self) -> dict:
        """Speed range [rad/s], tracked modes, order lines and crossings (SI)."""
        return {"case": self.case_name, "rotation_terms": self.rotation_terms,
                "carrier_frame_terms": self.frame_terms,
                "n_speeds": int(self.speed.size),
                "speed_min_rad_s": float(self.speed[0]), "speed_max_rad_s": float(self.speed[-1]),
                "n_modes": int(len(self.mode_numbers)), "n_crossings": len(self.crossings),
                "min_mac": float(self.mac_min.min()) if self.mac_min.size else 1.0,
                "speed_rad_s": [float(v) for v in self.speed],
                "modes": [{"mode": int(m), "label": lab,
                           "natural_frequency_hz": [float(f) for f in self.frequencies_hz[:, j]],
                           "min_mac": float(self.mac_min[:, j].min()) if self.mac_min.size
                           else 1.0}
                          for j, (m, lab) in enumerate(zip(self.mode_numbers, self.labels))],
                "order_lines": [ln.to_dict() for ln in self.lines],
                "crossings": [c.to_dict() for c in self.crossings]}

    # ------------------------------------------------------------------- plot
    def plot(self, ax=None, f_max: float | None = None, title: str | None = None):
        """Draw the diagram on ``ax`` (or a new figure) and return the axes: mode lines (solid),
        order lines (dashed: mesh, labelled; dotted: shaft), crossings (o); frequencies up to
        ``f_max`` [Hz] (default 1.1 x the highest mode); speeds in rpm."""
        ax = new_axes(ax, figsize=(8.0, 5.2))
        s = self.speed / RPM
        top = f_max or 1.1 * float(np.nanmax(self.frequencies_hz))
        for j in range(self.frequencies_hz.shape[1]):
            ax.plot(s, self.frequencies_hz[:, j], "-", lw=1.0)
        for ln in self.lines:
            per_rpm = ln.order * ln.hz_per_rpm
            ax.plot(s, per_rpm * s, "--" if ln.kind == "mesh" else ":", color="0.4", lw=0.7)
            if ln.kind == "mesh":       # shaft lines crowd the bottom: named in the title
                x_end = min(s.max(), top / per_rpm)
                ax.annotate(ln.label, (x_end, per_rpm * x_end), fontsize=6,
                            color="0.3", ha="right", va="bottom")
        if self.crossings:
            ax.plot([c.speed / RPM for c in self.crossings],
                    [c.frequency_hz for c in self.crossings], "o", ms=3.5, mfc="none",
                    color="k")
        ax.set_xlim(s.min(), s.max())
        ax.set_ylim(0, top)
        ax.set_xlabel("input speed [rpm]")
        ax.set_ylabel("frequency [Hz]")
        ax.grid(alpha=0.25)
        what = ", ".join(w for w, on in (("rotation terms (stationary frame)",
                                          self.rotation_terms),
                                         ("carrier-frame terms", self.frame_terms)) if on) \
            or "LTI modes"
        ax.set_title(title or f"{self.case_name}: Campbell diagram ({what}; o: crossings)",
                     fontsize=9)
        return ax


def find_crossings(speed, freq, numbers, lines, refine=None) -> list:
    """Crossings of tracked mode lines with order lines: sign changes of ``f_j(Omega) - k c
    Omega`` on the grid, located by linear interpolation (exact for constant frequencies), then
    by ``refine(j, a, line, guess) -> speed`` if given."""
    out = []
    for ln in lines:
        g = freq - ln.slope * speed[:, None]
        for j in range(freq.shape[1]):
            for a in range(speed.size - 1):
                ga, gb = g[a, j], g[a + 1, j]
                if ga == 0.0 and a > 0:
                    continue
                if ga == 0.0 or ga * gb < 0:
                    n = speed[a] + (speed[a + 1] - speed[a]) * ga / (ga - gb)
                    if refine is not None and ga != 0.0:
                        n = refine(j, a, ln, n)
                    out.append(Crossing(int(numbers[j]), ln, float(n), float(ln.slope * n)))
    out.sort(key=lambda c: (c.speed, c.frequency_hz))
    return out


def _lti_index(model, V, Mf, free) -> np.ndarray:
    """Index among the LTI elastic modes of each tracked mode at the first speed (largest total
    mass-weighted MAC; the identity at speed 0 or without rotation terms)."""
    from scipy.optimize import linear_sum_assignment
    _, V0 = speed_modes(model, 0.0, None, free)
    m = min(V0.shape[1], V.shape[1] + 8)
    r, c = linear_sum_assignment(-mac(V, V0[:, :m], Mf))
    out = np.empty(V.shape[1], dtype=int)
    out[r] = c
    return out


def _refiner(solve, shapes, speed, n_modes, Mf, freq=None):
    """``refine(j, a, line, guess)``: the crossing of tracked mode ``j`` with ``line`` between
    grid speeds ``a`` and ``a + 1`` by Brent's method on the mode of largest MAC with its shape
    at ``a`` (speed-dependent frequencies). Lines of equal slope (the meshes of one planetary
    set) are refined once; with ``freq`` (the tracked frequencies) a mode whose frequency is
    the same at both ends (one the speed terms do not reach) keeps the interpolated crossing,
    exact for it."""
    from scipy.optimize import brentq
    done = {}

    def refine(j, a, ln, guess):
        key = (j, a, ln.slope)
        if key not in done:
            if freq is not None and abs(freq[a, j] - freq[a + 1, j]) <= 1e-12 * freq[a, j]:
                done[key] = guess
            else:
                done[key] = _refine(j, a, ln, guess)
        return done[key]

    def _refine(j, a, ln, guess):
        ref = shapes[a][:, j:j + 1]

        def g(n):
            f, V = solve(n)
            k = int(np.argmax(mac(ref, V[:, :n_modes + 4], Mf)[0]))
            return f[k] - ln.slope * n
        try:
            return brentq(g, speed[a], speed[a + 1], xtol=1e-9 * max(speed[a + 1], 1.0))
        except ValueError:
            return guess
    return refine


def campbell_speeds(speed, n_default: int = DEFAULT_SPEED_POINTS) -> np.ndarray:
    """Input speeds [rad/s] of a diagram from a range argument
    (:func:`gearsim.case.units.as_si_range`): at least two, >= 0, increasing."""
    from gearsim.case.limits import check_speed
    from gearsim.case.units import as_si_range
    values = np.sort(as_si_range(speed, "speed", "speed", n_default=n_default))
    if values.size < 2 or values[0] < 0 or np.any(np.diff(values) <= 0):
        raise CaseError(f"speed = {speed!r}: give at least two distinct speeds >= 0, e.g. "
                        f"'0:10000 rpm'")
    check_speed(float(values[-1]), "speed", speed)
    return values


def campbell(model, speed, *, orders=DEFAULT_ORDERS, n_modes: int | None = None,
             rotation_terms: bool = False, frame_terms: bool | None = None,
             rigid: bool = False, mac_min: float = 0.8, progress=None) -> CampbellDiagram:
    """Campbell diagram: natural frequencies against input speed, order lines, crossings.

    Parameters
    ----------
    model : gearsim.Model
    speed : str, array or pint quantity
        Input speeds: ``"0:10000 rpm"`` (101 points), ``"0:10000:51 rpm"``, or SI values
        [rad/s]; at least two, >= 0.
    orders : iterable of int
        Mesh and shaft orders ``k`` (whole numbers >= 1).
    n_modes : int, optional
        Modes followed (default: the elastic modes below 1.1 x the highest order-line frequency
        at the top speed, at most 30).
    rotation_terms : bool
        Stationary-frame model of the turning flexible plate bodies (module docstring).
    frame_terms : bool, optional
        Carrier-frame terms of planetary sets, Coriolis ``w G_frame`` and centripetal
        ``-w^2 M_frame`` at each input speed ``w`` (module docstring, "Planetary sets"):
        ``None`` (default) follows the case's ``planetary[].carrier_frame_terms`` as the DTE,
        run-up, HB sweep and stability chart do; ``False`` draws the diagram at rest (constant
        frequencies); ``True`` takes them for every set.
    rigid : bool
        Every gear body rigid (``model.rigid()``).
    mac_min : float
        Smallest MAC in (0, 1) accepted between steps before a step is refined
        (:func:`track_modes`).
    progress : bool, optional
        A progress bar (:func:`gearsim.jobs.progress.progress_bar`; default when stderr is a
        terminal).

    Raises
    ------
    CaseError
        Bad speeds, orders or settings, or rotation terms on a body that cannot have them.
    """
    from gearsim.analyses.modal import run_modal
    from gearsim.jobs.progress import progress_bar
    if rigid:
        model = model.rigid()
    speed_text = speed
    speed = campbell_speeds(speed)
    try:
        orders = [int(k) for k in orders]
    except (TypeError, ValueError):
        raise CaseError(f"orders = {orders!r}: give whole numbers >= 1, e.g. (1, 2, 3)") from None
    if not orders or min(orders) < 1 or len(set(orders)) != len(orders):
        raise CaseError(f"orders = {orders!r}: give distinct whole numbers >= 1, e.g. (1, 2, 3)")
    if isinstance(mac_min, bool) or not isinstance(mac_min, (int, float)) or \
            not 0 < mac_min < 1:
        raise CaseError(f"mac_min = {mac_min!r}: must be in (0, 1)")
    lti = model.lti
    lines = order_lines(lti, orders)
    W0 = rotation_generator(lti) if rotation_terms else None
    if W0 is not None and not np.any(W0):
        W0 = None  # rigid bodies: nothing turns (identical to the LTI diagram)
    G_frame, M_frame = frame_matrices(lti, frame_terms)
    free = lti.free_dofs
    f_lti, _ = speed_modes(lti, 0.0, None, free)
    if n_modes is None:
        top = max([ln.slope * speed[-1] for ln in lines] + [f_lti.min()])
        n_modes = int(np.clip(np.sum(f_lti <= 1.1 * top), 1, 30))
    n_modes = as_count(n_modes, "n_modes", 1, f_lti.size)
    n_free = int(free.size)
    check_size("speed", speed_text, 16.0 * speed.size * n_free * (n_modes + 1)
               + 48.0 * n_free * n_free,
               f"tracking {n_modes} modes of {n_free} coordinates at {speed.size} speeds")
    modal = run_modal(lti)
    n_rigid = int(np.sum(modal.frequencies_hz == 0))

    if G_frame is not None and W0 is not None:
        raise CaseError("rotation_terms = True with the carrier-frame terms of planetary sets "
                        "(flexible plate bodies turning in a turning carrier frame) is not "
                        "validated yet: pass frame_terms=False or rotation_terms=False")
    gyro = None
    if G_frame is not None:
        # Coriolis and centripetal terms: the elastic modes at rest carry the problem exactly
        # (GyroscopicModes); else (a rigid-body mode the terms reach) all free coordinates
        G1, K2 = G_frame, M_frame
        gyro = gyroscopic_modes(lti, free, G1, K2)
        if gyro is None:
            Mf_, Kf_ = lti.M[np.ix_(free, free)], lti.stiffness()[np.ix_(free, free)]
            G1f, K2f = G1[np.ix_(free, free)], K2[np.ix_(free, free)]

            def gyro(n):
                return _state_space_modes(Mf_, n * G1f, Kf_ - n * n * K2f)

    def solve(n):
        if gyro is not None:
            return gyro(n)
        return speed_modes(lti, n, W0, free)

    Mf = lti.M[np.ix_(free, free)]
    with progress_bar(speed.size - 1, "campbell", "speed", enabled=progress) as bar:
        freq, worst, shapes = track_modes(solve, speed, int(n_modes), mac_min, 6,
                                          metric=Mf, on_step=lambda: bar.update(1))
    numbers = n_rigid + 1 + _lti_index(lti, shapes[0], Mf, free)
    labels = [modal.labels[k - 1] for k in numbers]
    varies = W0 is not None or gyro is not None
    refine = (_refiner(solve, shapes, speed, int(n_modes), Mf,
                       freq if gyro is not None else None) if varies else None)
    crossings = find_crossings(speed, freq, numbers, lines, refine)
    return CampbellDiagram(lti.case.name, speed, freq, numbers, labels, worst, lines,
                           crossings, bool(rotation_terms), G_frame is not None)
