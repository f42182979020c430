"""Annular-plate Ritz gear body (Vinayak & Singh 1998, section 4.1, eqs. 19-22, 27-29, 34).

The gear blank is a transverse (out-of-plane) plate on ``ri <= r <= ro`` of thickness ``t``;
its in-plane motion is rigid. Flexible coordinates are the amplitudes of the Ritz functions
``S_i(r, beta) = R_k(r) U_l(beta)`` (eq. 19b), with

* ``R_k``: polynomials in ``s = (r - ri)/(ro - ri)``, orthonormal for the weight ``r`` on
  ``[ri, ro]`` (eq. 20a). With the default clamped hub ``R_k = s^2 p_k(s)`` so that ``w`` and
  ``dw/dr`` vanish at ``ri`` (Kirchhoff; ``s p_k`` for Mindlin, where ``w, psi = 0``). With an
  elastic hub ``R_k = p_k``, and distributed springs tie the inner edge to the hub.
* ``U_l``: the orthonormal Fourier functions of eq. 20b in the paper's order
  ``1, sin b, cos b, sin 2b, cos 2b, ...`` (``l`` odd: ``sin((l+1)/2 b)``, ``l`` even:
  ``cos(l/2 b)``), so that ``n_circumferential = 8`` ends with ``sin 4b``.
* coordinate index ``i = l * n_radial + k`` (eq. 19f); the Mindlin body repeats this for the
  fields ``w``, ``psi_r``, ``psi_beta`` (three blocks).

For the undrilled annulus the functions are bi-orthonormal (eq. 22), ``M_ff = rho t I``.
Holes (the paper's material removal ``Gamma``) are integrated by subtracting, from a tensor
Gauss-Legendre x trapezoid rule over the full annulus, a polar Gauss rule centred on each hole;
point and ring masses add material. Matrices follow eqs. 27 (stiffness) and 34 (mass, with
rigid-flexible coupling); the rigid block is the exact 3-D inertia of the holed annulus.

Kirchhoff shape functions are ``w e_z`` only: the rotary terms ``-z grad w`` of the in-plane
displacement are *not* included, as in the classical plate theory of the paper (no rotary
inertia) and of the exact Bessel solution it is checked against. The mass matrix is assembled
from exactly this displacement field, so ``shape`` and ``mass_matrix`` are consistent. The
Mindlin option carries rotary inertia and shear (correction factor 5/6) with independent
rotations, ``u = z psi_r e_r + z psi_b e_b + w e_z``. See ``docs/plate.md``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from gearsim.elements.bodies.plate_kernels import (
    circumferential_functions_kernel,
    kirchhoff_curvatures_kernel,
    mindlin_strains_kernel,
    radial_functions_kernel,
    weighted_gram_kernel,
)

SHEAR_CORRECTION = 5.0 / 6.0
_FIELDS = ("w", "psi_r", "psi_theta")


class PointMass(NamedTuple):
    """Concentrated mass on the mid-plane at body polar position (radius [m], angle [rad])."""

    radius: float
    angle: float
    mass: float


class RingMass(NamedTuple):
    """Mass spread uniformly along the mid-plane circle of the given radius [m]."""

    radius: float
    mass: float


class PlateBasisFunction(NamedTuple):
    """One flexible coordinate: ``field`` (``w``, ``psi_r``, ``psi_theta``), radial index ``k``,
    circumferential order ``n`` and ``kind`` (``const``, ``cos`` or ``sin``)."""

    field: str
    radial_index: int
    order: int
    kind: str


class ModeLabel(NamedTuple):
    """Plate mode label: ``m`` nodal circles, ``n`` nodal diameters."""

    m: int
    n: int

    def __str__(self) -> str:
        return f"(m,n)=({self.m},{self.n})"


def circumferential_orders(n_circumferential: int) -> tuple[np.ndarray, np.ndarray]:
    """Order ``n`` and sine flag of the first ``n_circumferential`` functions of eq. 20b."""
    l = np.arange(n_circumferential)
    order = np.where(l % 2 == 1, (l + 1) // 2, l // 2).astype(np.int64)
    return order, (l % 2 == 1)


def gauss_legendre(n: int, a: float, b: float) -> tuple[np.ndarray, np.ndarray]:
    """``n``-point Gauss-Legendre nodes and weights on ``[a, b]``."""
    x, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * (b - a) * x + 0.5 * (a + b), 0.5 * (b - a) * w


def radial_recurrence(edge_power: int, inner_radius: float, outer_radius: float,
                      n: int) -> tuple[np.ndarray, np.ndarray]:
    """Recurrence coefficients of the polynomials ``p_k(x)``, ``x = 2s - 1``, orthonormal for
    ``int s^(2e) p_j p_k r dr`` (eq. 20a), by the discretised Stieltjes procedure on a Gauss
    rule that integrates the weight times any product ``p_j p_k x`` exactly."""
    width = outer_radius - inner_radius
    x, wx = np.polynomial.legendre.leggauss(n + edge_power + 8)
    s = 0.5 * (x + 1.0)
    W = wx * s ** (2 * edge_power) * (inner_radius + width * s) * 0.5 * width
    alpha, beta = np.zeros(n), np.zeros(n)
    beta[0] = math.sqrt(W.sum())
    p_prev, p = np.zeros_like(x), np.full_like(x, 1.0 / beta[0])
    for k in range(n):
        alpha[k] = np.sum(W * x * p * p)
        if k + 1 < n:
            q = (x - alpha[k]) * p - beta[k] * p_prev
            q -= p * np.sum(W * q * p)  # one re-orthogonalisation sweep against p_k
            beta[k + 1] = math.sqrt(np.sum(W * q * q))
            p_prev, p = p, q / beta[k + 1]
    return alpha, beta


def annulus_rule(inner_radius: float, outer_radius: float, n_r: int,
                 n_beta: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Gauss-Legendre (in r) x trapezoid (in beta) rule for ``int f dA`` over the annulus.

    The trapezoid rule is exact for trigonometric polynomials of degree ``< n_beta``.
    Returns ``(r, beta, weights)`` flattened.
    """
    r, wr = gauss_legendre(n_r, inner_radius, outer_radius)
    beta = 2.0 * np.pi * np.arange(n_beta) / n_beta
    R, Bt = np.meshgrid(r, beta, indexing="ij")
    W = np.outer(wr * r, np.full(n_beta, 2.0 * np.pi / n_beta))
    return R.ravel(), Bt.ravel(), W.ravel()


def disk_rule(centre_radius: float, centre_angle: float, radius: float, n_rho: int,
              n_phi: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Polar rule (Gauss in the local radius, trapezoid in the local angle) for ``int f dA``
    over the disk of the given radius centred at polar position (centre_radius, centre_angle).

    Returns body polar ``(r, beta, weights)`` of the nodes.
    """
    rho, wrho = gauss_legendre(n_rho, 0.0, radius)
    phi = 2.0 * np.pi * (np.arange(n_phi) + 0.5) / n_phi
    P, F = np.meshgrid(rho, phi, indexing="ij")
    x = centre_radius * math.cos(centre_angle) + P * np.cos(F)
    y = centre_radius * math.sin(centre_angle) + P * np.sin(F)
    W = np.outer(wrho * rho, np.full(n_phi, 2.0 * np.pi / n_phi))
    return np.hypot(x, y).ravel(), np.arctan2(y, x).ravel(), W.ravel()


def _positive(name: str, value, allow_zero: bool = False) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} = {value!r}: must be a real number") from None
    if not math.isfinite(v) or v < 0.0 or (v == 0.0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name} = {value!r}: must be a finite number {bound}")
    return v


def _count(name: str, value, lo: int, hi: int) -> int:
    if (isinstance(value, bool) or not isinstance(value, (int, np.integer))
            or not lo <= value <= hi):
        raise ValueError(f"{name} = {value!r}: must be an integer in [{lo}, {hi}]")
    return int(value)


class AnnularPlateBody:
    """Flexible annular gear blank as a Ritz plate (paper section 4.1).

    Parameters
    ----------
    outer_radius, inner_radius : float
        ``ro > ri > 0`` [m]; the inner edge is tied to the (massless, rigid) hub.
    thickness : float
        Plate thickness ``t`` [m].
    youngs_modulus, poisson_ratio, density : float
        ``E`` [Pa], ``-1 < nu < 0.5``, ``rho`` [kg/m^3].
    n_radial, n_circumferential : int
        ``Nr`` radial functions (1..40) and ``N_theta`` circumferential functions (1..101) in
        the order of eq. 20b; ``n_flex = Nr * N_theta`` (x3 for Mindlin).
    holes : sequence of (centre radius [m], centre angle [rad], hole radius [m])
        Circular through-holes, inside the annulus and not overlapping.
    theory : {"kirchhoff", "mindlin"}
        Thin-plate (eq. 28) or first-order shear plate (shear factor 5/6, rotary inertia).
    hub : {"clamped", "elastic"}
        Clamped inner edge (basis vanishing with slope at ``ri``), or springs per unit length
        of the inner edge between hub and plate.
    hub_stiffness : (k_w [N/m^2], k_slope [N/rad]), required for ``hub="elastic"``
        Energy ``1/2 oint (k_w w^2 + k_slope (dw/dr)^2) ri dbeta`` (Mindlin: ``psi_r^2 +
        psi_theta^2`` for the slope term).
    added_masses : sequence of PointMass / RingMass (or (r, angle, m) / (r, m) tuples)
        Material added on the mid-plane.
    quadrature_refinement : float, optional
        Multiplies every quadrature size (``>= 1``); for convergence checks.

    Notes
    -----
    With ``hub="elastic"`` the hub (the rigid coordinates) is massless and the basis contains
    the constant ``w``, identical to ``Rz``: the mass matrix then has one null direction (and
    two near-null ones, tilt versus ``w = r cos b, r sin b``, of the size of the plate's
    rotary inertia). An assembly must give the hub inertia or condense those coordinates.
    Raises ``ValueError`` naming the parameter for any invalid input.
    """

    def __init__(self, outer_radius, inner_radius, thickness, youngs_modulus, poisson_ratio,
                 density, n_radial=5, n_circumferential=8, holes=(), theory="kirchhoff",
                 hub="clamped", hub_stiffness=None, added_masses=(),
                 quadrature_refinement=1.0):
        self.inner_radius = _positive("inner_radius", inner_radius)
        self.outer_radius = _positive("outer_radius", outer_radius)
        if not self.outer_radius > self.inner_radius:
            raise ValueError(f"outer_radius = {outer_radius!r}: must exceed inner_radius = "
                             f"{inner_radius!r}")
        self.thickness = _positive("thickness", thickness)
        self.youngs_modulus = _positive("youngs_modulus", youngs_modulus)
        self.density = _positive("density", density)
        try:
            nu = float(poisson_ratio)
        except (TypeError, ValueError):
            nu = float("nan")
        if not -1.0 < nu < 0.5:
            raise ValueError(f"poisson_ratio = {poisson_ratio!r}: must lie in (-1, 0.5)")
        self.poisson_ratio = nu
        self.n_radial = _count("n_radial", n_radial, 1, 40)
        self.n_circumferential = _count("n_circumferential", n_circumferential, 1, 101)
        if theory not in ("kirchhoff", "mindlin"):
            raise ValueError(f"theory = {theory!r}: must be 'kirchhoff' or 'mindlin'")
        self.theory = theory
        if hub not in ("clamped", "elastic"):
            raise ValueError(f"hub = {hub!r}: must be 'clamped' or 'elastic'")
        self.hub = hub
        self.hub_stiffness = self._check_hub_stiffness(hub_stiffness)
        self.holes = self._check_holes(holes)
        self.added_masses = self._check_added_masses(added_masses)
        self.quadrature_refinement = _positive("quadrature_refinement", quadrature_refinement)
        if self.quadrature_refinement < 1.0:
            raise ValueError(f"quadrature_refinement = {quadrature_refinement!r}: must be >= 1")

        self._order, self._is_sine = circumferential_orders(self.n_circumferential)
        if theory == "kirchhoff":
            self._edge_power = 2 if hub == "clamped" else 0
            n_fields = 1
        else:
            self._edge_power = 1 if hub == "clamped" else 0
            n_fields = 3
        self._alpha, self._beta = radial_recurrence(self._edge_power, self.inner_radius,
                                                    self.outer_radius, self.n_radial)
        per_field = self.n_radial * self.n_circumferential
        i = np.arange(per_field)
        self._radial_index = np.tile(i % self.n_radial, n_fields).astype(np.int64)
        self._circ_index = np.tile(i // self.n_radial, n_fields).astype(np.int64)
        self._field = np.repeat(np.arange(n_fields), per_field).astype(np.int64)
        self.n_flex = n_fields * per_field
        self._M = None
        self._K = None

    # ----------------------------------------------------------------- validation
    def _check_hub_stiffness(self, hub_stiffness):
        if self.hub == "clamped":
            if hub_stiffness is not None:
                raise ValueError(f"hub_stiffness = {hub_stiffness!r}: only allowed with "
                                 "hub='elastic'")
            return None
        try:
            k_w, k_slope = hub_stiffness
        except (TypeError, ValueError):
            raise ValueError(f"hub_stiffness = {hub_stiffness!r}: hub='elastic' needs "
                             "(k_w [N/m^2], k_slope [N/rad]) per unit edge length") from None
        return (_positive("hub_stiffness[0]", k_w, allow_zero=True),
                _positive("hub_stiffness[1]", k_slope, allow_zero=True))

    def _check_holes(self, holes):
        out = []
        for j, h in enumerate(holes):
            try:
                rc, ac, a = (float(v) for v in h)
            except (TypeError, ValueError):
                raise ValueError(f"holes[{j}] = {h!r}: must be (centre radius, centre angle, "
                                 "hole radius)") from None
            if not (math.isfinite(rc) and math.isfinite(ac) and math.isfinite(a) and a > 0
                    and rc - a >= self.inner_radius * (1 - 1e-12)
                    and rc + a <= self.outer_radius * (1 + 1e-12)):
                raise ValueError(f"holes[{j}] = {h!r}: need hole radius > 0 and "
                                 f"{self.inner_radius} <= centre radius -/+ hole radius <= "
                                 f"{self.outer_radius}")
            for i, (ri_, ai_, bi_) in enumerate(out):
                d = math.hypot(rc * math.cos(ac) - ri_ * math.cos(ai_),
                               rc * math.sin(ac) - ri_ * math.sin(ai_))
                if d < a + bi_:
                    raise ValueError(f"holes[{j}] = {h!r}: overlaps holes[{i}]")
            out.append((rc, ac, a))
        return tuple(out)

    def _check_added_masses(self, added):
        out = []
        for j, item in enumerate(added):
            try:
                vals = tuple(float(v) for v in item)
                m = {3: PointMass, 2: RingMass}[len(vals)](*vals)
            except (TypeError, ValueError, KeyError):
                raise ValueError(f"added_masses[{j}] = {item!r}: must be PointMass(r, angle, "
                                 "mass) or RingMass(r, mass)") from None
            if not (self.inner_radius <= m.radius <= self.outer_radius
                    and all(math.isfinite(v) for v in m) and m.mass >= 0):
                raise ValueError(f"added_masses[{j}] = {item!r}: need {self.inner_radius} <= "
                                 f"r <= {self.outer_radius} and mass >= 0")
            out.append(m)
        return tuple(out)

    # ----------------------------------------------------------------- basis
    @property
    def n_dof(self) -> int:
        """``6 + n_flex``: hub ``[R, theta]`` then the flexible coordinates."""
        return 6 + self.n_flex

    @property
    def bending_rigidity(self) -> float:
        """``D = E t^3 / (12 (1 - nu^2))`` [N m]."""
        return self.youngs_modulus * self.thickness ** 3 / (12.0 * (1.0 - self.poisson_ratio ** 2))

    def basis_info(self) -> list[PlateBasisFunction]:
        """Description of every flexible coordinate, in coordinate order."""
        kinds = np.where(self._order == 0, "const", np.where(self._is_sine, "sin", "cos"))
        return [PlateBasisFunction(_FIELDS[f], int(k), int(self._order[l]), str(kinds[l]))
                for f, k, l in zip(self._field, self._radial_index, self._circ_index)]

    def _check_radii(self, r: np.ndarray) -> None:
        tol = 1e-9 * self.outer_radius
        if r.size and (r.min() < self.inner_radius - tol or r.max() > self.outer_radius + tol):
            raise ValueError(f"points radius in [{r.min()}, {r.max()}]: shape functions are "
                             f"defined on [{self.inner_radius}, {self.outer_radius}]")

    def _tables(self, r: np.ndarray, beta: np.ndarray):
        r = np.ascontiguousarray(r, dtype=np.float64)
        beta = np.ascontiguousarray(beta, dtype=np.float64)
        radial = radial_functions_kernel(r, self.inner_radius,
                                         self.outer_radius - self.inner_radius,
                                         self._edge_power, self._alpha, self._beta)
        circ = circumferential_functions_kernel(beta, self._order, self._is_sine)
        return radial, circ

    def _field_values(self, r, beta):
        """Values (n_flex, n_pts) of each coordinate's own field (w, psi_r or psi_theta)."""
        radial, circ = self._tables(r, beta)
        return radial[0][self._radial_index] * circ[0][self._circ_index]

    def deflection(self, q_f, r, beta) -> np.ndarray:
        """Transverse deflection ``w(r, beta)`` of ``q_f``, with ``r`` and ``beta`` broadcast."""
        q_f = np.asarray(q_f, dtype=np.float64)
        if q_f.shape != (self.n_flex,):
            raise ValueError(f"q_f.shape = {q_f.shape}: must be ({self.n_flex},)")
        r, beta = np.broadcast_arrays(np.asarray(r, float), np.asarray(beta, float))
        self._check_radii(r.ravel())
        vals = self._field_values(r.ravel(), beta.ravel())
        w_cols = self._field == 0
        return (q_f[w_cols] @ vals[w_cols]).reshape(r.shape)

    def shape(self, points) -> np.ndarray:
        """Displacement vectors (n_pts, 3, n_flex), body cartesian axes, at body points (n_pts, 3).

        Kirchhoff: ``(0, 0, w)`` (no ``-z grad w`` rotary terms, see module docstring).
        Mindlin: ``(z psi_x, z psi_y, w)`` with ``psi_x = psi_r cos b - psi_b sin b`` etc.
        """
        pts = np.asarray(points, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 3 or not np.all(np.isfinite(pts)):
            raise ValueError(f"points.shape = {pts.shape}: must be finite (n_pts, 3)")
        r = np.hypot(pts[:, 0], pts[:, 1])
        self._check_radii(r)
        beta = np.arctan2(pts[:, 1], pts[:, 0])
        vals = self._field_values(r, beta).T
        S = np.zeros((pts.shape[0], 3, self.n_flex))
        f = self._field
        S[:, 2, f == 0] = vals[:, f == 0]
        if self.theory == "mindlin":
            z, c, s = pts[:, 2:3], np.cos(beta)[:, None], np.sin(beta)[:, None]
            S[:, 0, f == 1] = z * c * vals[:, f == 1]
            S[:, 1, f == 1] = z * s * vals[:, f == 1]
            S[:, 0, f == 2] = -z * s * vals[:, f == 2]
            S[:, 1, f == 2] = z * c * vals[:, f == 2]
        return S

    # ----------------------------------------------------------------- quadrature
    def rule_sizes(self) -> dict:
        """Quadrature sizes: annulus (Gauss in r, trapezoid in beta), holes (rho, phi)."""
        q = self.quadrature_refinement
        n_max = int(self._order.max())
        # 1/r factors of the stiffness integrand are analytic on [ri, ro] except at r = 0: Gauss
        # error ~ rho_B^(-2 n), rho_B the Bernstein-ellipse parameter of r = 0
        t = (self.outer_radius + self.inner_radius) / (self.outer_radius - self.inner_radius)
        n_extra = 20.0 / math.log(t + math.sqrt(t * t - 1.0))
        sizes = {"n_r": int(math.ceil(q * min(self.n_radial + 4 + n_extra, 400))),
                 "n_beta": int(math.ceil(q * (2 * n_max + 8))), "holes": []}
        for rc, _, a in self.holes:
            # the integrands are analytic in the hole up to |rho| = rc (where r = 0): trapezoid
            # error ~ (a / rc)^n_phi, Gauss error ~ Bernstein(2 rc / a - 1)^(-2 n_rho)
            decay = math.log(rc / a)
            n_phi = int(math.ceil(q * (40.0 / decay + 2 * (self.n_radial + n_max) + 8)))
            n_rho = int(math.ceil(q * (10 + 0.5 * (self.n_radial + n_max) + 6.0 / decay)))
            sizes["holes"].append((n_rho, min(n_phi, 4000)))
        return sizes

    def area_rule(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(r, beta, weights)`` of ``int f dA`` over the annulus minus the holes; the hole
        nodes carry negative weights."""
        sz = self.rule_sizes()
        parts = [annulus_rule(self.inner_radius, self.outer_radius, sz["n_r"], sz["n_beta"])]
        for (rc, ac, a), (n_rho, n_phi) in zip(self.holes, sz["holes"]):
            r, b, w = disk_rule(rc, ac, a, n_rho, n_phi)
            parts.append((r, b, -w))
        return tuple(np.concatenate(p) for p in zip(*parts))

    # ----------------------------------------------------------------- matrices
    def _gram_into(self, M, cols, B, weights):
        M[np.ix_(cols, cols)] += weighted_gram_kernel(np.ascontiguousarray(B), weights)

    def mass_matrix(self) -> np.ndarray:
        """Mass matrix (6 + n_flex square) of eq. 34 with rigid-flexible coupling.

        With ``u = (x, y, z)`` and ``J = [I, -skew(u), S]`` linear in ``z``, ``J = J0 + z J1``,
        the thickness integral is exact: ``M = int_A rho (t J0^T J0 + t^3/12 J1^T J1) dA``.
        """
        if self._M is None:
            self._M = self._assemble_mass()
        return self._M.copy()

    def stiffness_matrix(self) -> np.ndarray:
        """Structural stiffness (6 + n_flex square) of eq. 27a: zero rigid block, ``K_ff``."""
        if self._K is None:
            self._K = self._assemble_stiffness()
        return self._K.copy()

    def _assemble_mass(self) -> np.ndarray:
        nf, t, rho = self.n_flex, self.thickness, self.density
        r, beta, wA = self.area_rule()
        x, y = r * np.cos(beta), r * np.sin(beta)
        vals = self._field_values(r, beta)  # (nf, n_pts)
        f = self._field
        M = np.zeros((self.n_dof, self.n_dof))
        # z-independent part: translations, in-plane part of -skew(u), and w
        wcols = np.flatnonzero(f == 0)
        cols0 = np.concatenate([np.arange(6), 6 + wcols])
        J0 = np.zeros((3, cols0.size, r.size))
        J0[0, 0], J0[1, 1], J0[2, 2] = 1.0, 1.0, 1.0
        J0[0, 5], J0[1, 5] = -y, x
        J0[2, 3], J0[2, 4] = y, -x
        J0[2, 6:] = vals[wcols]
        self._gram_into(M, cols0, J0, rho * t * wA)
        # coefficient of z: the tilt columns (rotary inertia of the rigid body) and psi
        pcols = np.flatnonzero(f != 0)
        cols1 = np.concatenate([[3, 4], 6 + pcols])
        J1 = np.zeros((2, cols1.size, r.size))
        J1[1, 0], J1[0, 1] = -1.0, 1.0
        if pcols.size:
            c, s = np.cos(beta), np.sin(beta)
            pr, pt = f[pcols] == 1, f[pcols] == 2
            J1[0, 2:][pr], J1[1, 2:][pr] = c * vals[pcols[pr]], s * vals[pcols[pr]]
            J1[0, 2:][pt], J1[1, 2:][pt] = -s * vals[pcols[pt]], c * vals[pcols[pt]]
        self._gram_into(M, cols1, J1, rho * t ** 3 / 12.0 * wA)
        # added material (mid-plane, no rotary inertia)
        pts, wts = [], []
        n_ring = self.rule_sizes()["n_beta"]
        for m in self.added_masses:
            if isinstance(m, PointMass):
                pts.append([[m.radius, m.angle]])
                wts.append([m.mass])
            else:
                ang = 2.0 * np.pi * np.arange(n_ring) / n_ring
                pts.append(np.column_stack([np.full(n_ring, m.radius), ang]))
                wts.append(np.full(n_ring, m.mass / n_ring))
        if pts:
            P, w = np.concatenate(pts), np.concatenate(wts)
            xm, ym = P[:, 0] * np.cos(P[:, 1]), P[:, 0] * np.sin(P[:, 1])
            Jm = np.zeros((3, cols0.size, w.size))
            Jm[0, 0], Jm[1, 1], Jm[2, 2] = 1.0, 1.0, 1.0
            Jm[0, 5], Jm[1, 5], Jm[2, 3], Jm[2, 4] = -ym, xm, ym, -xm
            Jm[2, 6:] = self._field_values(P[:, 0], P[:, 1])[wcols]
            self._gram_into(M, cols0, Jm, w)
        return 0.5 * (M + M.T) if nf else M

    def _assemble_stiffness(self) -> np.ndarray:
        r, beta, wA = self.area_rule()
        radial, circ = self._tables(r, beta)
        D0, nu = self.bending_rigidity, self.poisson_ratio
        Dmat = D0 * np.array([[1.0, nu, 0.0], [nu, 1.0, 0.0], [0.0, 0.0, 0.5 * (1.0 - nu)]])
        L = np.linalg.cholesky(Dmat)  # D = L L^T, so B^T D B = (L^T B)^T (L^T B)
        if self.theory == "kirchhoff":
            B = kirchhoff_curvatures_kernel(radial, circ, r, self._radial_index, self._circ_index)
            Kff = weighted_gram_kernel(np.tensordot(L.T, B, axes=1), wA)
        else:
            Bb, Bs = mindlin_strains_kernel(radial, circ, r, self._field, self._radial_index,
                                            self._circ_index)
            G = self.youngs_modulus / (2.0 * (1.0 + nu))
            Kff = weighted_gram_kernel(np.tensordot(L.T, Bb, axes=1), wA)
            Kff += weighted_gram_kernel(Bs, SHEAR_CORRECTION * G * self.thickness * wA)
        if self.hub == "elastic":
            Kff += self._hub_spring_stiffness()
        K = np.zeros((self.n_dof, self.n_dof))
        K[6:, 6:] = 0.5 * (Kff + Kff.T)
        return K

    def _hub_spring_stiffness(self) -> np.ndarray:
        """Distributed hub springs along ``r = ri`` (trapezoid, exact for the Fourier set)."""
        k_w, k_slope = self.hub_stiffness
        n_b = self.rule_sizes()["n_beta"]
        beta = 2.0 * np.pi * np.arange(n_b) / n_b
        r = np.full(n_b, self.inner_radius)
        radial, circ = self._tables(r, beta)
        U = circ[0][self._circ_index]
        val = radial[0][self._radial_index] * U
        slope = radial[1][self._radial_index] * U
        w_edge = np.full(n_b, self.inner_radius * 2.0 * np.pi / n_b)
        f = self._field
        B = np.zeros((3, self.n_flex, n_b))  # components: w, normal slope, twist rotation
        B[0, f == 0] = math.sqrt(k_w) * val[f == 0]
        if self.theory == "kirchhoff":
            B[1] = math.sqrt(k_slope) * slope
        else:
            B[1, f == 1] = math.sqrt(k_slope) * val[f == 1]
            B[2, f == 2] = math.sqrt(k_slope) * val[f == 2]
        return weighted_gram_kernel(B, w_edge)

    # ----------------------------------------------------------------- modes
    def fixed_hub_modes(self) -> tuple[np.ndarray, np.ndarray]:
        """Natural frequencies [Hz] and mass-normalised flexible mode vectors (n_flex, n) of
        the plate with the hub held fixed (``K_ff phi = w^2 M_ff phi``), ascending."""
        from scipy.linalg import eigh

        M, K = self.mass_matrix()[6:, 6:], self.stiffness_matrix()[6:, 6:]
        lam, phi = eigh(K, M)
        return np.sqrt(np.clip(lam, 0.0, None)) / (2.0 * np.pi), phi

    def mode_label(self, q_f) -> ModeLabel:
        """``(m, n)``: nodal circles and nodal diameters of the flexible state ``q_f``.

        ``n`` is the circumferential order carrying most of ``sum q^2`` of the ``w`` field (the
        functions are orthonormal, eq. 22, so this is the Fourier power of ``w`` integrated with
        weight ``r``; for holed disks the dominant order is taken). ``m`` counts the sign
        changes along ``(ri, ro]`` of the principal radial profile of that order (leading
        singular vector of its cos and sin profiles); values below 1e-3 of the peak are
        ignored, so the clamped edge does not count as a nodal circle. A Mindlin state with
        no ``w`` (thickness-twist) is labelled from its dominant rotation field.
        """
        q = np.asarray(q_f, dtype=np.float64)
        if q.shape != (self.n_flex,) or not np.all(np.isfinite(q)) or not np.any(q):
            raise ValueError(f"q_f with shape {q.shape}: must be finite, nonzero, "
                             f"({self.n_flex},)")
        field = 0
        q_rot = q[self._field != 0]
        if q_rot.size and np.linalg.norm(q[self._field == 0]) <= (
                1e-9 * self.outer_radius * np.linalg.norm(q_rot)):
            # pure rotation field (Mindlin thickness-twist): label that field instead of w
            field = 1 + int(np.argmax([np.sum(q[self._field == f] ** 2) for f in (1, 2)]))
        wmask = self._field == field
        qw, k_idx, l_idx = q[wmask], self._radial_index[wmask], self._circ_index[wmask]
        order = self._order[l_idx]
        power = np.bincount(order, weights=qw * qw)
        n = int(np.argmax(power))
        r = np.linspace(self.inner_radius, self.outer_radius, 801)[1:]
        radial = radial_functions_kernel(r, self.inner_radius,
                                         self.outer_radius - self.inner_radius,
                                         self._edge_power, self._alpha, self._beta)[0]
        profiles = []
        for sine in (False, True):
            sel = (order == n) & (self._is_sine[l_idx] == sine)
            if np.any(sel):
                profiles.append(qw[sel] @ radial[k_idx[sel]])
        A = np.column_stack(profiles)
        u, _, _ = np.linalg.svd(A, full_matrices=False)
        prof = u[:, 0]
        prof = prof[np.abs(prof) > 1e-3 * np.abs(prof).max()]
        m = int(np.count_nonzero(np.diff(np.sign(prof)) != 0))
        return ModeLabel(m, n)
