"""Thin-ring body (paper section 4.2, eqs. 24, 31) against thin-ring theory and Table 9."""

import csv
import math
import os

import numpy as np
import pytest
import scipy.linalg as sl

from gearsim.elements.bodies.base import rigid_flexible_mass
from gearsim.elements.bodies.ring import RingBody

E, NU, RHO = 201e9, 0.28, 7800.0
E_PLATE = E / (1.0 - NU**2)
# the project's copy of the paper's Table 9 (cases/paper/reference/, from ../shared/paper/tables)
TABLE9 = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "cases",
                      "paper", "reference", "table9_assembly_VII_rings.csv")


def ring2(**kw):
    """Ring 2 of assembly VII (CASES.md 1.1): 80 / 73.75 mm, 6.25 mm wide."""
    return RingBody(80.0e-3, 73.75e-3, 6.25e-3, E, NU, RHO, **kw)


def free_frequencies(body):
    """All natural frequencies [Hz] of the free-floating body (rigid dofs unconstrained)."""
    lam = sl.eigh(body.stiffness_matrix(), body.mass_matrix(), eigvals_only=True)
    return np.sqrt(np.clip(lam, 0.0, None)) / (2.0 * math.pi)


def section(body):
    R, h, b = body.mean_radius, body.radial_thickness, body.thickness
    return R, h, b, b * h, b * h**3 / 12.0


def ring_2x2(body, n, rotary=False, Estar=E_PLATE):
    """Exact thin-ring eigenproblem for order n, derived here from Love's energies.

    ``w = a cos nb, v = b sin nb``: eps = (a + n b) cos/R, kappa = (n^2 a + n b) cos/R^2,
    ``U = pi R / 2 [E*A eps^2 + E*I kappa^2]`` (amplitudes), ``T = rho A pi R / 2 (a^2 + b^2)``,
    plus, with rotary inertia, the section term of ``(v + zeta psi)^2 (R + zeta)`` with
    ``psi = (b + n a) sin / R``.
    """
    R, h, b, A, I = section(body)
    K = math.pi * R * (Estar * A / R**2 * np.array([[1.0, n], [n, n * n]])
                       + Estar * I / R**4 * np.array([[n**4, n**3], [n**3, n * n]]))
    M = RHO * A * math.pi * R * np.eye(2)
    if rotary:
        c = np.array([n, 1.0])
        eb = np.array([0.0, 1.0])
        g = RHO * b * math.pi * h**3 / (12.0 * R)
        M = M + g * (np.outer(eb, c) + np.outer(c, eb)) + g * np.outer(c, c)
    lam = sl.eigh(K, M, eigvals_only=True)
    return np.sqrt(np.clip(lam, 0.0, None)) / (2.0 * math.pi)


def expected_extensible_spectrum(body, rotary=False, Estar=E_PLATE):
    """6 rigid zeros, breathing n=0, the n=1 extensional pair and both branches of n>=2 (x2)."""
    R = body.mean_radius
    f = [0.0] * 6 + [math.sqrt(Estar / RHO) / R / (2.0 * math.pi)]
    f1 = ring_2x2(body, 1, rotary, Estar)
    assert f1[0] < 1e-6 * f1[1]  # the rigid translation is in the n = 1 span
    f += [f1[1]] * 2
    for n in range(2, body.n_max + 1):
        f += list(ring_2x2(body, n, rotary, Estar)) * 2
    return np.sort(f)


def test_inextensional_option_matches_closed_form():
    """Inextensible ring, both moduli: f_n = 1/(2 pi) sqrt(E*I/(rho A R^4)) n(n^2-1)/sqrt(n^2+1).

    The Fourier basis contains the exact eigenfunctions of the free thin ring, so the Ritz
    result must equal the closed form to round-off: rtol 1e-9 (far inside the 0.1 % asked).
    Each n >= 2 appears as a degenerate (cos, sin) pair; 6 rigid modes are zero.
    """
    for modulus, Estar in (("plate", E_PLATE), ("beam", E)):
        body = ring2(n_max=8, extensible=False, modulus=modulus)
        R, h, b, A, I = section(body)
        f = free_frequencies(body)
        assert np.all(f[:6] < 1e-6 * f[6])
        n = np.arange(2, 9)
        closed = (math.sqrt(Estar * I / (RHO * A * R**4)) * n * (n * n - 1) / np.sqrt(n * n + 1)
                  / (2.0 * math.pi))
        np.testing.assert_allclose(f[6:], np.repeat(closed, 2), rtol=1e-9)


def test_extensible_option_matches_exact_2x2_per_order():
    """Extensible ring: every frequency equals the exact per-n thin-ring problem (test's 2x2).

    Flexural and extensional branches of n = 2..8, the breathing mode sqrt(E*/rho)/R and the
    n = 1 extensional pair; rtol 1e-9 because the basis is the exact eigenbasis (round-off of
    eigh on a spectrum spanning 1e2..1e5 Hz). Also checks E (modulus="beam").
    """
    for modulus, Estar in (("plate", E_PLATE), ("beam", E)):
        body = ring2(n_max=8, modulus=modulus)
        f = free_frequencies(body)
        ref = expected_extensible_spectrum(body, Estar=Estar)
        assert np.all(f[:6] < 1e-6 * f[6])
        np.testing.assert_allclose(f[6:], ref[6:], rtol=1e-9)


def test_extensional_correction_is_small_and_lowers_flexural_modes():
    """Physics sanity: membrane flexibility lowers the flexural modes by O((h/R)^2) only.

    The inextensional value is an upper bound (constraint removed); for h/R = 0.081 the drop
    must be positive and below 0.5 % for n <= 6 (estimate (h/R)^2 n^2 / 12 ~ 0.2 % at n=6).
    """
    f_ext = free_frequencies(ring2(n_max=6))
    f_inext = free_frequencies(ring2(n_max=6, extensible=False))
    flex = np.sort(f_ext)[6:16]
    drop = 1.0 - flex / f_inext[6:]
    assert np.all(drop > 0) and np.all(drop < 5e-3)


def test_rotary_inertia_option_matches_2x2_with_section_inertia():
    """rotary_inertia=True: full free spectrum equals the 2x2 with section rotary inertia.

    The mass then integrates the shape() field (v + zeta psi) over the section with its
    curvature factor (R + zeta); the test's 2x2 mass is derived by hand from the same field.
    rtol 1e-9 (exact basis, exact quadrature of cubic integrands). Rotary inertia must lower
    the n = 6 flexural mode by about (h/R)^2 (n^2-1)^2 / (12 (n^2+1)) / 2 ~ 0.9 %.
    """
    body = ring2(n_max=7, rotary_inertia=True)
    f = free_frequencies(body)
    ref = expected_extensible_spectrum(body, rotary=True)
    assert np.all(f[:6] < 1e-6 * f[6])
    np.testing.assert_allclose(f[6:], ref[6:], rtol=1e-9)
    f6 = ring_2x2(body, 6, rotary=True)[0]
    f6_thin = ring_2x2(body, 6, rotary=False)[0]
    assert 0.006 < 1.0 - f6 / f6_thin < 0.012


def test_mass_matrix_against_closed_form():
    """Rigid block = annulus of width b: m = rho b pi (ro^2 - ri^2), Jz = m (ro^2 + ri^2)/2,
    Jx = Jy = m ((ro^2 + ri^2)/4 + b^2/12); coupling and products of inertia zero (uniform
    ring, no rotary inertia); M_ff = rho A pi R = m/2 per unit Fourier function (the
    inextensional functions carry (1 + 1/n^2) m/2). Quadrature is exact: rtol 1e-12.
    """
    ro, ri, b = 80.0e-3, 73.75e-3, 6.25e-3
    m = RHO * b * math.pi * (ro**2 - ri**2)
    Jz = m * (ro**2 + ri**2) / 2.0
    Jx = m * ((ro**2 + ri**2) / 4.0 + b**2 / 12.0)
    rigid = np.diag([m, m, m, Jx, Jx, Jz])
    for ext in (True, False):
        body = ring2(n_max=5, extensible=ext)
        M = body.mass_matrix()
        np.testing.assert_allclose(M[:6, :6], rigid, rtol=1e-12, atol=1e-12 * m * ro**2)
        assert np.abs(M[:6, 6:]).max() < 1e-12 * m
        orders = body.basis_info()["orders"]
        diag = 0.5 * m * (np.ones(body.n_flex) if ext else 1.0 + 1.0 / orders**2)
        if ext:
            diag[orders == 0] = m  # w = 1: oint cos^2(0) = 2 pi
            diag[orders == 1] = m  # (cos, sin): w^2 + v^2 = 1
        np.testing.assert_allclose(M[6:, 6:], np.diag(diag), rtol=1e-12, atol=1e-12 * m)
    assert ring2().mass == pytest.approx(m, rel=1e-14)


def read_table9():
    with open(TABLE9, newline="") as fh:
        rows = [r for r in csv.DictReader(fh) if r["ring1_subassembly_MBD_Hz"]]
    f1 = np.array([float(r["ring1_subassembly_MBD_Hz"]) for r in rows])
    f2 = np.array([float(r["ring2_subassembly_MBD_Hz"]) for r in rows])
    return f1[1::2], f2[1::2]  # drop the rigid 0, one of each (n = 2..6) pair


def test_table9_ring_subassemblies():
    """Table 9 ring sub-assembly (free ring) frequencies, n = 2..6, within 0.5 %.

    Parameters of CASES.md 1.1: t = 6.25 mm, E 201 GPa, rho 7800, nu 0.28, E/(1 - nu^2)
    (eq. 31, the default), extensible ring. Ring 2 (80 / 73.75 mm) is fully specified:
    measured +0.26..+0.28 %. Ring 1's inner radius is not printed; CASES.md infers
    ri ~ 83.2 mm from these very values, and 83.25 mm (radial thickness 6.15 mm) fits n = 2,
    so for ring 1 only the ratios f_n / f_2 are an independent check (within 0.5 %, measured
    0.03 %); its absolute values are shown at 83.25 mm (measured -0.09..-0.06 %).
    The tolerance 0.5 % covers the paper's 4-digit rounding and its unknown thin-ring
    details; a wrong modulus (E instead of E/(1-nu^2)) would be 4 % low and fail.
    """
    t1, t2 = read_table9()
    ring1 = RingBody(89.4e-3, 83.25e-3, 6.25e-3, E, NU, RHO, n_max=6)
    for body, table in ((ring2(n_max=6), t2), (ring1, t1)):
        f = free_frequencies(body)[6:16:2]  # lowest (flexural) branch, one of each pair
        labels = [body.mode_label(v).n for v in
                  sl.eigh(body.stiffness_matrix(), body.mass_matrix())[1][:, 6:16:2].T]
        assert labels == [2, 3, 4, 5, 6]
        np.testing.assert_allclose(f, table, rtol=5e-3)
        np.testing.assert_allclose(f / f[0], table / table[0], rtol=5e-3)
    beam = free_frequencies(ring2(n_max=2, modulus="beam"))[6]
    assert beam < 0.97 * t2[0]


def test_shape_midline_and_outer_fibre_kinematics():
    """shape(): eq. 24 on the mid-line; on other fibres w e_r + (v + zeta psi) e_beta.

    Checked against the analytic w, v of each basis function (from its Fourier coefficients)
    at r = R, ro and ri; rtol 1e-12 (same formulas, round-off only). Independently, finite
    differences of the returned field give zero transverse shear (normals stay normal) and
    the fibre strain (R eps + zeta R kappa)/r with eps, kappa of eq. 31 (tol 1e-6 relative:
    central differences with step 1e-6 rad / 1e-8 m).
    """
    body = ring2(n_max=4)
    R = body.mean_radius
    beta = np.linspace(-3.0, 3.0, 13)
    for r in (R, body.outer_radius, body.inner_radius):
        pts = np.column_stack([r * np.cos(beta), r * np.sin(beta), np.full_like(beta, 1e-3)])
        S = body.shape(pts)
        er = np.column_stack([np.cos(beta), np.sin(beta), 0 * beta])
        eb = np.column_stack([-np.sin(beta), np.cos(beta), 0 * beta])
        for k, f in enumerate(body.basis):
            n = f.order
            c, s = np.cos(n * beta), np.sin(n * beta)
            w = f.w_cos * c + f.w_sin * s
            v = f.v_cos * c + f.v_sin * s
            dw = n * (-f.w_cos * s + f.w_sin * c)
            u_t = v + (r - R) * (v - dw) / R
            np.testing.assert_allclose(S[:, :, k], w[:, None] * er + u_t[:, None] * eb,
                                       rtol=1e-12, atol=1e-14)

    def polar_field(r, b):
        p = np.array([[r * math.cos(b), r * math.sin(b), 0.0]])
        d = body.shape(p)[0]
        return (math.cos(b) * d[0] + math.sin(b) * d[1],
                -math.sin(b) * d[0] + math.cos(b) * d[1])

    hb, hr = 1e-6, 1e-8
    for r in (body.outer_radius, R, body.inner_radius):
        for b in (0.3, 1.7):
            ur, ut = polar_field(r, b)
            dut_db = (polar_field(r, b + hb)[1] - polar_field(r, b - hb)[1]) / (2 * hb)
            dur_db = (polar_field(r, b + hb)[0] - polar_field(r, b - hb)[0]) / (2 * hb)
            dut_dr = (polar_field(r + hr, b)[1] - polar_field(r - hr, b)[1]) / (2 * hr)
            shear = dut_dr - ut / r + dur_db / r
            strain = (dut_db + ur) / r
            eps, kappa = body.strain_tables(np.array([b]))
            expect = (R * eps[:, 0] + (r - R) * R * kappa[:, 0]) / r
            scale = np.abs(expect).max()
            np.testing.assert_allclose(strain, expect, atol=1e-6 * scale)
            assert np.abs(shear).max() < 1e-6 * scale


def test_rotary_mass_equals_quadrature_of_shape_field():
    """With rotary_inertia, mass_matrix() is the kinetic energy of the shape() field: an
    independent, finer rule (5-point Gauss in r, 4 in z, 97 angles, rigid_flexible_mass)
    over the same field must give the same matrix to rtol 1e-10 (both rules exact)."""
    body = ring2(n_max=5, rotary_inertia=True)
    ro, ri, b = body.outer_radius, body.inner_radius, body.thickness
    xr, wr = np.polynomial.legendre.leggauss(5)
    r = 0.5 * (ro - ri) * xr + 0.5 * (ro + ri)
    wr = 0.5 * (ro - ri) * wr * r
    xz, wz = np.polynomial.legendre.leggauss(4)
    z, wz = 0.5 * b * xz, 0.5 * b * wz
    nb = 97
    beta = 2 * math.pi * (np.arange(nb) + 0.25) / nb
    B, Rr, Z = np.meshgrid(beta, r, z, indexing="ij")
    pts = np.column_stack([(Rr * np.cos(B)).ravel(), (Rr * np.sin(B)).ravel(), Z.ravel()])
    w = RHO * np.einsum("i,j,k->ijk", np.full(nb, 2 * math.pi / nb), wr, wz).ravel()
    M_ref = rigid_flexible_mass(pts, w, body.shape(pts))
    M = body.mass_matrix()
    np.testing.assert_allclose(M, M_ref, rtol=1e-10, atol=1e-12 * M[0, 0])
    assert np.abs(M[:6, 6:]).max() > 1e-6 * M[0, 0]  # n = 1 functions couple with R here


def test_rigid_motions_are_strain_free_and_excluded_from_basis():
    """The eq. 31 operators give zero strain to the rigid motions, and no flexible function is
    one: the rigid fields (translations (w, v) = (cos, -sin), (sin, cos); rotation v = 1) put
    in place of the basis have eps = kappa = 0 (round-off 1e-12 / R); K has a zero rigid
    block and a positive-definite flexible block; the flexible basis is mass-orthogonal to the
    rigid motions (coupling < 1e-12 m)."""
    from gearsim.elements.bodies.ring import RingBasisFunction
    body = ring2(n_max=6)
    rigid = [RingBasisFunction(1, "rigid", "cos", 1.0, 0.0, 0.0, -1.0),
             RingBasisFunction(1, "rigid", "sin", 0.0, 1.0, 1.0, 0.0),
             RingBasisFunction(0, "rigid", "cos", 0.0, 0.0, 1.0, 0.0)]
    probe = ring2(n_max=6)
    probe.basis = rigid
    eps, kappa = probe.strain_tables(np.linspace(0, 2 * math.pi, 50))
    assert np.abs(eps).max() < 1e-12 / body.mean_radius
    assert np.abs(kappa).max() < 1e-12 / body.mean_radius**2
    K = body.stiffness_matrix()
    assert np.all(K[:6] == 0) and np.all(K[:, :6] == 0)
    assert np.all(np.linalg.eigvalsh(K[6:, 6:]) > 0)
    assert np.abs(body.mass_matrix()[:6, 6:]).max() < 1e-12 * body.mass


def test_mode_label_and_basis_info():
    """mode_label: each basis function's own order; an extensional eigenvector is labelled
    extensional; a string form; basis_info lists one entry per coordinate."""
    body = ring2(n_max=4)
    info = body.basis_info()
    assert len(info["orders"]) == body.n_flex == 3 + 4 * 3
    for k, n in enumerate(info["orders"]):
        q = np.zeros(body.n_flex)
        q[k] = 1.0
        assert body.mode_label(q).n == n
    lam, V = sl.eigh(body.stiffness_matrix(), body.mass_matrix())
    lab = body.mode_label(V[:, 6])
    assert lab == (2, "bending") and str(lab) == "ring n=2 (bending)"
    assert body.mode_label(V[:, -1]).kind == "extensional"
    inext = ring2(n_max=4, extensible=False)
    assert inext.n_flex == 6
    np.testing.assert_array_equal(inext.in_plane_dof_indices(), [0, 1, 5, 6, 7, 8, 9, 10, 11])


@pytest.mark.parametrize("kwargs, field", [
    (dict(inner_radius=0.09), "inner_radius"),
    (dict(outer_radius=-1.0), "outer_radius"),
    (dict(thickness=float("nan")), "thickness"),
    (dict(poisson_ratio=0.5), "poisson_ratio"),
    (dict(density=0.0), "density"),
    (dict(n_max=1), "n_max"),
    (dict(n_max=3.0), "n_max"),
    (dict(hub="clamped"), "hub"),
    (dict(modulus="steel"), "modulus"),
    (dict(extensible="yes"), "extensible"),
])
def test_bad_input_raises_value_error_naming_the_field(kwargs, field):
    """Bad parameters raise ValueError (CaseError) on one line naming the field and value."""
    args = dict(outer_radius=0.08, inner_radius=0.07375, thickness=6.25e-3,
                youngs_modulus=E, poisson_ratio=NU, density=RHO)
    args.update(kwargs)
    with pytest.raises(ValueError, match=field) as exc:
        RingBody(**args)
    assert "\n" not in str(exc.value)


def test_shape_rejects_points_off_the_ring():
    """shape() raises for points far from the rim (the thin-ring field does not apply)."""
    body = ring2()
    with pytest.raises(ValueError, match="points"):
        body.shape(np.array([[0.01, 0.0, 0.0]]))
    with pytest.raises(ValueError, match="points"):
        body.shape(np.zeros((2, 2)))
    with pytest.raises(ValueError, match="q_f"):
        body.mode_label(np.ones(3))
