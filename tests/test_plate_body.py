"""Annular-plate Ritz body: kernels vs NumPy references, mass matrix vs closed forms,
holes (quadrature, symmetry, the CASES.md disks), labels and input validation.
The frequency checks against the exact plate solution are in ``test_plate_exact.py``."""

import math

import numpy as np
import pytest
from numpy.polynomial import Polynomial, legendre

from gearsim.elements.bodies.base import rigid_flexible_mass
from gearsim.elements.bodies.plate import (AnnularPlateBody, ModeLabel, PointMass, RingMass,
                                  annulus_rule, circumferential_orders, disk_rule,
                                  radial_recurrence)
from gearsim.elements.bodies.plate_kernels import (circumferential_functions_kernel,
                                           kirchhoff_curvatures_kernel, mindlin_strains_kernel,
                                           orthonormal_polynomials_kernel,
                                           radial_functions_kernel, weighted_gram_kernel)

RO, RI, T = 0.0894, 0.01998, 0.00625
E, NU, RHO = 201e9, 0.28, 7800.0
HOLES3 = [(0.0559, 2 * math.pi * k / 3, 0.020) for k in range(3)]  # Table 10 disk 3
HOLES2 = [(0.0559, math.pi * k, 0.027) for k in range(2)]  # disk 2 (symmetric, assumed)


def plate(**kw):
    args = dict(outer_radius=RO, inner_radius=RI, thickness=T, youngs_modulus=E,
                poisson_ratio=NU, density=RHO)
    args.update(kw)
    return AnnularPlateBody(**args)


def rel(a, b):
    """Largest difference relative to the largest reference entry (0 if both vanish)."""
    a, b = np.asarray(a), np.asarray(b)
    scale = np.abs(b).max()
    diff = np.abs(a - b).max()
    return diff / scale if scale > 0 else diff


# --------------------------------------------------------------------------- NumPy references
def reference_radial_polynomials(edge_power, n):
    """Orthonormal ``R_k(s) = s^e p_k(s)`` by Cholesky of the Gram matrix of ``s^e P_j(2s-1)``
    (Legendre ``P_j``) with weight ``r`` on a 60-point Gauss rule, as numpy Polynomials in s.
    The leading coefficient is made positive (the recurrence convention)."""
    L = RO - RI
    xg, wg = legendre.leggauss(60)
    s = 0.5 * (xg + 1)
    w = wg * 0.5 * L * (RI + L * s)
    basis = [Polynomial([0, 1]) ** edge_power
             * Polynomial(legendre.leg2poly([0] * j + [1]))(Polynomial([-1, 2]))
             for j in range(n)]
    V = np.array([b(s) for b in basis])
    C = np.linalg.inv(np.linalg.cholesky((V * w) @ V.T))
    return [sum(C[k, j] * basis[j] for j in range(k + 1)) for k in range(n)]


def test_orthonormal_polynomials_kernel_matches_cholesky_reference():
    """Recurrence kernel (values and two derivatives, via radial_functions_kernel with e = 0
    and via the raw kernel) vs the Cholesky/Legendre NumPy construction, n = 8. Agreement to
    1e-10 relative: the reference loses ~cond(Gram)^(1/2) * eps."""
    for e in (0, 1, 2):
        alpha, beta = radial_recurrence(e, RI, RO, 8)
        r = np.linspace(RI, RO, 37)
        got = radial_functions_kernel(r, RI, RO - RI, e, alpha, beta)
        s = (r - RI) / (RO - RI)
        for k, P in enumerate(reference_radial_polynomials(e, 8)):
            for d in range(3):
                ref = P.deriv(d)(s) / (RO - RI) ** d if d else P(s)
                assert rel(got[d, k], ref) < 1e-10, (e, k, d)
    x = np.linspace(-1, 1, 11)
    raw = orthonormal_polynomials_kernel(x, alpha, beta)
    P0 = reference_radial_polynomials(2, 8)[3]  # s^2 p_3(x): recover p_3 = P0 / s^2
    s = 0.5 * (x[1:] + 1)
    assert rel(raw[0, 3, 1:], P0(s) / s ** 2) < 1e-10


def test_circumferential_kernel_matches_numpy():
    """Eq. 20b functions and derivatives vs numpy cos/sin: round-off (1e-14)."""
    order, sine = circumferential_orders(9)
    np.testing.assert_array_equal(order, [0, 1, 1, 2, 2, 3, 3, 4, 4])
    np.testing.assert_array_equal(sine, [0, 1, 0, 1, 0, 1, 0, 1, 0])
    b = np.linspace(0, 2 * math.pi, 23)
    got = circumferential_functions_kernel(b, order, sine)
    for l, (n, sn) in enumerate(zip(order, sine)):
        if n == 0:
            ref = [np.full_like(b, 1 / math.sqrt(2 * math.pi)), 0 * b, 0 * b]
        elif sn:
            ref = [np.sin(n * b), n * np.cos(n * b), -n * n * np.sin(n * b)]
            ref = [v / math.sqrt(math.pi) for v in ref]
        else:
            ref = [np.cos(n * b), -n * np.sin(n * b), -n * n * np.cos(n * b)]
            ref = [v / math.sqrt(math.pi) for v in ref]
        for d in range(3):
            np.testing.assert_allclose(got[d, l], ref[d], atol=1e-14 * max(1, n * n))


@pytest.fixture(scope="module")
def tables():
    rng = np.random.default_rng(1)
    n_pts, nr, nt = 50, 4, 5
    radial = rng.standard_normal((3, nr, n_pts))
    circ = rng.standard_normal((3, nt, n_pts))
    r = rng.uniform(RI, RO, n_pts)
    k = np.tile(np.arange(nr), nt).astype(np.int64)
    l = np.repeat(np.arange(nt), nr).astype(np.int64)
    return radial, circ, r, k, l


def test_kirchhoff_curvature_kernel_matches_numpy(tables):
    """Curvatures of eq. 28 for ``w = R U`` vs a vectorised NumPy transcription: round-off."""
    radial, circ, r, k, l = tables
    R0, R1, R2 = radial[0][k], radial[1][k], radial[2][k]
    U0, U1, U2 = circ[0][l], circ[1][l], circ[2][l]
    ref = np.array([-R2 * U0, -(R1 * U0 / r + R0 * U2 / r ** 2),
                    -2 * (R1 * U1 / r - R0 * U1 / r ** 2)])
    got = kirchhoff_curvatures_kernel(radial, circ, r, k, l)
    assert rel(got, ref) < 1e-14


def test_mindlin_strain_kernel_matches_numpy(tables):
    """Mindlin bending/shear strains of the three fields vs NumPy: round-off."""
    radial, circ, r, k, l = tables
    k3, l3 = np.tile(k, 3), np.tile(l, 3)
    field = np.repeat(np.arange(3), k.size).astype(np.int64)
    Bb, Bs = mindlin_strains_kernel(radial, circ, r, field, k3, l3)
    R0, R1, U0, U1 = radial[0][k], radial[1][k], circ[0][l], circ[1][l]
    z = 0 * R0
    ref_b = np.concatenate([np.array([z, z, z]),
                            np.array([R1 * U0, R0 * U0 / r, R0 * U1 / r]),
                            np.array([z, R0 * U1 / r, R1 * U0 - R0 * U0 / r])], axis=1)
    ref_s = np.concatenate([np.array([R1 * U0, R0 * U1 / r]), np.array([R0 * U0, z]),
                            np.array([z, R0 * U0])], axis=1)
    assert rel(Bb, ref_b) < 1e-14 and rel(Bs, ref_s) < 1e-14


def test_weighted_gram_kernel_matches_einsum():
    """Signed-weight Gram (with some all-zero rows, which the kernel skips) vs einsum."""
    rng = np.random.default_rng(2)
    B = rng.standard_normal((3, 17, 200))
    B[1, 4] = 0.0
    B[2, :5] = 0.0
    w = rng.standard_normal(200)
    ref = np.einsum("cap,p,cbp->ab", B, w, B)
    assert rel(weighted_gram_kernel(B, w), ref) < 1e-13


# --------------------------------------------------------------------------- basis
@pytest.mark.parametrize("edge_power,n", [(2, 15), (0, 15), (1, 15), (2, 30)])
def test_radial_functions_orthonormal_with_weight_r(edge_power, n):
    """``int R_p R_q r dr = delta_pq`` (eq. 20a) on an independent 200-point Gauss rule, to
    1e-11 up to Nr = 30 (stability of the recurrence); clamped functions vanish with slope
    at ri."""
    alpha, beta = radial_recurrence(edge_power, RI, RO, n)
    x, w = legendre.leggauss(200)
    r = RI + 0.5 * (x + 1) * (RO - RI)
    R = radial_functions_kernel(r, RI, RO - RI, edge_power, alpha, beta)[0]
    G = (R * w * 0.5 * (RO - RI) * r) @ R.T
    assert np.abs(G - np.eye(n)).max() < 1e-11
    edge = radial_functions_kernel(np.array([RI]), RI, RO - RI, edge_power, alpha, beta)
    if edge_power == 2:
        assert np.all(edge[0] == 0.0) and np.all(edge[1] == 0.0)


def test_flexible_mass_is_bi_orthonormal_for_the_annulus():
    """Eq. 22: the undrilled Kirchhoff annulus has ``M_ff = rho t I`` (to 1e-12) and
    basis_info follows eq. 19f (i = l Nr + k) and eq. 20b (1, sin b, cos b, sin 2b, ...)."""
    body = plate(n_radial=6, n_circumferential=8)
    M = body.mass_matrix()
    assert np.abs(M[6:, 6:] / (RHO * T) - np.eye(body.n_flex)).max() < 1e-12
    info = body.basis_info()
    assert len(info) == body.n_flex == 48 and body.n_dof == 54
    assert info[0] == ("w", 0, 0, "const") and info[5] == ("w", 5, 0, "const")
    assert info[6] == ("w", 0, 1, "sin") and info[12] == ("w", 0, 1, "cos")
    assert info[-1] == ("w", 5, 4, "sin")


# --------------------------------------------------------------------------- mass matrix
def annulus_minus_holes_rigid(holes, t=T):
    """Closed-form mass, first moment and inertia tensor about the centre of the holed
    annulus: full annulus minus each hole (its own inertia + parallel-axis term)."""
    m = RHO * t * math.pi * (RO ** 2 - RI ** 2)
    Izz = m * (RO ** 2 + RI ** 2) / 2
    I = np.diag([Izz / 2 + m * t * t / 12, Izz / 2 + m * t * t / 12, Izz])
    first = np.zeros(3)
    for rc, ac, a in holes:
        mh = RHO * t * math.pi * a * a
        d = np.array([rc * math.cos(ac), rc * math.sin(ac), 0.0])
        Ih = np.diag([mh * a * a / 4 + mh * t * t / 12, mh * a * a / 4 + mh * t * t / 12,
                      mh * a * a / 2])
        I -= Ih + mh * (d @ d * np.eye(3) - np.outer(d, d))
        m -= mh
        first -= mh * d
    return m, first, I


@pytest.mark.parametrize("holes", [(), HOLES3, [(0.05, 0.3, 0.02), (0.06, 2.0, 0.015)]],
                         ids=["annulus", "disk3", "asymmetric"])
def test_rigid_block_equals_closed_form(holes):
    """Rigid 6x6 block of eq. 34 vs the closed-form mass, first moment (``-skew(m c)``
    coupling) and 3-D inertia (including t^2/12) of the holed annulus: 1e-10 relative."""
    body = plate(n_radial=5, n_circumferential=8, holes=holes)
    M = body.mass_matrix()
    m, first, I = annulus_minus_holes_rigid(holes)
    assert abs(M[0, 0] / m - 1) < 1e-10 and np.allclose(M[:3, :3], m * np.eye(3), rtol=1e-10)
    sk = np.array([[0, -first[2], first[1]], [first[2], 0, -first[0]],
                   [-first[1], first[0], 0]])
    assert np.abs(M[:3, 3:6] + sk).max() <= 1e-10 * m * RO
    assert rel(M[3:6, 3:6], I) < 1e-10


def test_mass_matrix_matches_generic_3d_quadrature():
    """The thickness-split assembly (J0, J1) vs ``base.rigid_flexible_mass`` fed with a 3-D
    rule (2-point Gauss in z, exact for the quadratic z-dependence) and ``shape(points)``,
    for Kirchhoff and Mindlin holed bodies with added masses: round-off (1e-12)."""
    for theory in ("kirchhoff", "mindlin"):
        body = plate(n_radial=4, n_circumferential=5, holes=HOLES3, theory=theory,
                     added_masses=[PointMass(0.07, 0.4, 0.05), RingMass(RO, 0.1)])
        r, b, w = body.area_rule()
        zs = np.array([-1, 1]) * T / (2 * math.sqrt(3))
        pts = np.concatenate([np.column_stack([r * np.cos(b), r * np.sin(b),
                                               np.full_like(r, z)]) for z in zs])
        wts = np.concatenate([RHO * w * T / 2] * 2)
        n_ring = 64
        ang = 2 * math.pi * np.arange(n_ring) / n_ring
        extra = np.column_stack([np.r_[0.07 * math.cos(0.4), RO * np.cos(ang)],
                                 np.r_[0.07 * math.sin(0.4), RO * np.sin(ang)],
                                 np.zeros(n_ring + 1)])
        pts = np.concatenate([pts, extra])
        wts = np.concatenate([wts, [0.05], np.full(n_ring, 0.1 / n_ring)])
        ref = rigid_flexible_mass(pts, wts, body.shape(pts))
        assert rel(body.mass_matrix(), ref) < 1e-12, theory


def test_mass_matrix_spd_and_coupling_structure():
    """M is symmetric positive definite (clamped hub), and for the axisymmetric disk the
    rigid-flexible block of eq. 34 couples Rz only with n = 0 functions (value
    ``rho t sqrt(2 pi) int R_k r dr``, 1e-12), the tilts only with n = 1 (thx with sin b,
    thy with cos b), and Rx, Ry, thz with nothing (1e-14 of the largest entry)."""
    body = plate(n_radial=5, n_circumferential=9)
    M = body.mass_matrix()
    assert np.array_equal(M, M.T)
    assert np.linalg.eigvalsh(M).min() > 1e-9 * np.linalg.eigvalsh(M).max()
    C = M[:6, 6:]
    tiny = 1e-14 * np.abs(C).max()
    info = body.basis_info()
    order = np.array([f.order for f in info])
    kind = np.array([f.kind for f in info])
    assert np.all(np.abs(C[[0, 1, 5]]) <= tiny)
    assert np.all(np.abs(C[2, order != 0]) <= tiny)
    assert np.all(np.abs(C[3, ~((order == 1) & (kind == "sin"))]) <= tiny)
    assert np.all(np.abs(C[4, ~((order == 1) & (kind == "cos"))]) <= tiny)
    assert np.all(np.abs(C[3, (order == 1) & (kind == "sin")]) > 1e-6 * np.abs(C).max())
    alpha, beta = radial_recurrence(2, RI, RO, 5)
    x, w = legendre.leggauss(80)
    r = RI + 0.5 * (x + 1) * (RO - RI)
    R = radial_functions_kernel(r, RI, RO - RI, 2, alpha, beta)[0]
    ref = RHO * T * math.sqrt(2 * math.pi) * (R @ (w * 0.5 * (RO - RI) * r))
    assert rel(C[2, order == 0], ref) < 1e-12


def test_elastic_hub_mass_matrix_is_semidefinite():
    """With ``hub="elastic"`` (massless hub) the basis contains the constant w, identical to
    the rigid Rz: M has exactly one null direction. The w = r sin b, r cos b functions
    duplicate the tilts up to the in-plane ``z theta`` motion, so two eigenvalues are of the
    order of the plate's rotary inertia per unit tilt, rho t^3 A / 12 (within a factor 2,
    since the eigenvector is normalised over both coordinates). K is zero on the rigid
    block. (Documented in docs/plate.md; an assembly must supply hub inertia or condense.)"""
    body = plate(n_radial=4, n_circumferential=5, hub="elastic", hub_stiffness=(1e9, 1e5))
    ev = np.linalg.eigvalsh(body.mass_matrix())
    assert abs(ev[0]) < 1e-12 * ev.max() and ev[1] > 1e-9 * ev.max()
    rotary = RHO * T ** 3 / 12 * math.pi * (RO ** 2 - RI ** 2)
    assert np.all((ev[1:3] > rotary / 2) & (ev[1:3] < rotary))
    assert not np.any(body.stiffness_matrix()[:6])


# --------------------------------------------------------------------------- holes
def test_hole_rule_against_closed_forms():
    """Polar hole rule: area, centroid, second moments and ``int dA / r^2 =
    pi ln(d^2 / (d^2 - a^2))`` (a 1/r-type integrand like the stiffness) to 1e-13."""
    d, ang, a = 0.0559, 0.7, 0.027
    r, b, w = disk_rule(d, ang, a, 30, 90)
    x, y = r * np.cos(b), r * np.sin(b)
    A = math.pi * a * a
    assert abs(w.sum() / A - 1) < 1e-13
    assert abs(np.sum(w * x) / (A * d * math.cos(ang)) - 1) < 1e-13
    assert abs(np.sum(w * r ** 2) / (A * a * a / 2 + A * d * d) - 1) < 1e-13
    assert abs(np.sum(w * x * y) / (A * d * d * math.cos(ang) * math.sin(ang)) - 1) < 1e-13
    assert abs(np.sum(w / r ** 2) / (math.pi * math.log(d * d / (d * d - a * a))) - 1) < 1e-13
    ra, ba, wa = annulus_rule(RI, RO, 40, 16)
    assert abs(wa.sum() / (math.pi * (RO ** 2 - RI ** 2)) - 1) < 1e-13
    assert abs(np.sum(wa / ra ** 2) / (2 * math.pi * math.log(RO / RI)) - 1) < 1e-13


def test_holed_matrices_converged_in_quadrature():
    """Doubling every quadrature size changes M and K of holed Kirchhoff and Mindlin bodies
    by < 1e-11 of their largest entry (the default rules are converged)."""
    for theory, holes in (("kirchhoff", HOLES2), ("mindlin", HOLES3)):
        a = plate(n_radial=6, n_circumferential=9, holes=holes, theory=theory)
        b = plate(n_radial=6, n_circumferential=9, holes=holes, theory=theory,
                  quadrature_refinement=2)
        assert rel(a.mass_matrix(), b.mass_matrix()) < 1e-11
        assert rel(a.stiffness_matrix(), b.stiffness_matrix()) < 1e-11


def labelled(body):
    f, phi = body.fixed_hub_modes()
    return f, [body.mode_label(phi[:, i]) for i in range(f.size)]


@pytest.fixture(scope="module")
def disk3():
    """Table 10 disk 3 (t = 6.35 mm, 3 holes of 20 mm at 55.9 mm), 12 x 25 basis."""
    return plate(thickness=0.00635, holes=HOLES3, n_radial=12, n_circumferential=25)


def test_three_holes_keep_n1_pairs_and_split_n3(disk3):
    """Group theory for C3v: orders n = 1, 2 (mod 3 != 0) stay degenerate pairs (split <
    1e-9, round-off of the rotated hole rules), the n = 3 pair splits (> 3 %)."""
    f, lab = labelled(disk3)
    by = {}
    for fi, L in zip(f[:12], lab[:12]):
        by.setdefault(tuple(L), []).append(fi)
    for key in ((0, 1), (0, 2)):
        pair = by[key]
        assert len(pair) == 2 and abs(pair[1] / pair[0] - 1) < 1e-9, key
    n3 = by[(0, 3)]
    assert len(n3) == 2 and n3[1] / n3[0] - 1 > 0.03


def test_holed_disks_against_cases_md_estimates(disk3):
    """CASES.md section 2 (feasibility Ritz, crude hole masking, converged to 1-2 %): disk 3
    915 x2 / 932 / 1255 x2 / 2260 / 2377 Hz, disk 2 888 / 918 / 929 / 1149 / 1308 / 2219 /
    2391 Hz. Tolerance 2 %: their stated convergence (our 12 x 25 basis is within 0.3 % of
    the converged 16 x 51 values, docs/plate.md). Ritz is an upper bound for nested bases:
    the 12 x 25 values must not exceed the 8 x 13 ones."""
    ref3 = [915, 915, 932, 1255, 1255, 2260, 2377]
    f3 = disk3.fixed_hub_modes()[0][:7]
    np.testing.assert_allclose(f3, ref3, rtol=0.02)
    coarse = plate(thickness=0.00635, holes=HOLES3, n_radial=8, n_circumferential=13)
    assert np.all(f3 <= coarse.fixed_hub_modes()[0][:7] * (1 + 1e-12))
    d2 = plate(thickness=0.00635, holes=HOLES2, n_radial=12, n_circumferential=25)
    np.testing.assert_allclose(d2.fixed_hub_modes()[0][:7],
                               [888, 918, 929, 1149, 1308, 2219, 2391], rtol=0.02)


# --------------------------------------------------------------------------- labels, shapes
def test_mode_label_rotated_and_string():
    """A pure (m, n) = (1, 3) Ritz mode rotated by an arbitrary angle (cos/sin mixture) keeps
    its label; the label prints as in docs/conventions.md."""
    body = plate(n_radial=8, n_circumferential=7)
    f, phi = body.fixed_hub_modes()
    labs = [body.mode_label(phi[:, i]) for i in range(f.size)]
    i, j = [k for k, L in enumerate(labs) if L == (1, 3)]
    mix = math.cos(0.7) * phi[:, i] + math.sin(0.7) * phi[:, j]
    assert body.mode_label(mix) == ModeLabel(1, 3) and str(labs[i]) == "(m,n)=(1,3)"


def test_shape_and_deflection_agree():
    """shape() z-component equals deflection() for Kirchhoff and is zero in-plane; Mindlin
    in-plane components are z times the rotation fields (z = t/2 against z = 0)."""
    body = plate(n_radial=4, n_circumferential=5)
    q = np.random.default_rng(3).standard_normal(body.n_flex)
    r, b = np.array([RI, 0.05, RO]), np.array([0.0, 1.0, 2.5])
    pts = np.column_stack([r * np.cos(b), r * np.sin(b), np.full(3, T / 2)])
    S = body.shape(pts)
    np.testing.assert_allclose(S[:, 2] @ q, body.deflection(q, r, b), rtol=1e-13)
    assert not np.any(S[:, :2])
    assert body.deflection(q, np.full((2, 3), 0.06), 0.3).shape == (2, 3)
    mind = plate(n_radial=3, n_circumferential=3, theory="mindlin")
    S1 = mind.shape(pts)
    S0 = mind.shape(pts * [1, 1, 0])
    assert not np.any(S0[:, :2]) and np.allclose(S1[:, 2], S0[:, 2])
    psi_r = [i for i, fn in enumerate(mind.basis_info()) if fn.field == "psi_r"][0]
    u_r = S1[:, 0, psi_r] * np.cos(b) + S1[:, 1, psi_r] * np.sin(b)
    np.testing.assert_allclose(u_r, T / 2 * mind._field_values(r, b)[psi_r], rtol=1e-13)


@pytest.mark.parametrize("kwargs,word", [
    (dict(thickness=-1.0), "thickness"), (dict(thickness=float("nan")), "thickness"),
    (dict(poisson_ratio=0.5), "poisson_ratio"), (dict(inner_radius=0.1), "outer_radius"),
    (dict(n_radial=0), "n_radial"), (dict(n_circumferential=2.5), "n_circumferential"),
    (dict(theory="reissner"), "theory"), (dict(hub="pinned"), "hub"),
    (dict(hub="elastic"), "hub_stiffness"), (dict(hub_stiffness=(1, 1)), "hub_stiffness"),
    (dict(hub="elastic", hub_stiffness=(-1, 1)), "hub_stiffness[0]"),
    (dict(holes=[(0.03, 0.0, 0.02)]), "holes[0]"),
    (dict(holes=[(0.05, 0.0, 0.02), (0.06, 0.1, 0.02)]), "overlaps"),
    (dict(added_masses=[(0.2, 0.0, 1.0)]), "added_masses[0]"),
    (dict(added_masses=[(0.05, 0.0, -1.0)]), "added_masses[0]"),
    (dict(added_masses=[(0.05, 0.0, 1.0, 2.0)]), "added_masses[0]"),
    (dict(density=0), "density"), (dict(quadrature_refinement=0.5), "quadrature_refinement"),
])
def test_bad_input_raises_value_error(kwargs, word):
    """Every bad parameter raises ValueError naming it (never a silent NaN)."""
    with pytest.raises(ValueError, match=word.replace("[", r"\[").replace("]", r"\]")):
        plate(**kwargs)


def test_bad_points_and_states_raise():
    """Points off the annulus and malformed flexible states raise ValueError."""
    body = plate(n_radial=3, n_circumferential=3)
    with pytest.raises(ValueError, match="radius"):
        body.shape(np.array([[RI / 2, 0.0, 0.0]]))
    with pytest.raises(ValueError, match="points"):
        body.shape(np.zeros((2, 2)))
    with pytest.raises(ValueError, match="q_f"):
        body.mode_label(np.zeros(body.n_flex))
    with pytest.raises(ValueError, match="q_f"):
        body.deflection(np.ones(2), 0.05, 0.0)
