"""Mesh slices, stiffness per unit length (constant, ISO 6336-1, table) and mesh phasing.

References are closed forms evaluated here: segment integrals, the ISO 6336-1 method-B
coefficients and factor definitions (hand-evaluated worked example), field-of-action breakpoint
integration of the contact length, and the tooth-thickness geometry of idler/compound gears.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from gearsim.elements.geometry import (ConstantStiffness, GearGeometry, GearPair, IsoStiffness, MeshSite,
                              TabulatedStiffness, compound_mesh_phase, iso6336_tooth_stiffness,
                              mesh_cycle_position, reference_rotation, relative_mesh_phase,
                              slice_contact_lines)

D = math.radians
MM = 1e-3
N_MM_UM = 1e9  # 1 N/(mm um) in N/m^2


def make(z1, z2, mn=2 * MM, an=D(20), beta=0.0, x1=0.0, x2=0.0, b=20 * MM, hand1="right", **kw):
    hand2 = "left" if hand1 == "right" else "right"
    p = GearGeometry(z1, mn, an, helix_angle=beta, hand=hand1, face_width=b, profile_shift=x1)
    g = GearGeometry(z2, mn, an, helix_angle=beta, hand=hand2, face_width=b, profile_shift=x2)
    return GearPair(p, g, **kw)


SPUR = make(20, 40)
HELICAL = make(23, 61, 1.5 * MM, D(22.5), D(12), 0.4, 0.25, 25 * MM, drive_sense=-1,
               line_of_centres_angle=0.8, pinion_centre=(0.01, 0.02, -0.003))


# ------------------------------------------------------------------------------- slicing
@pytest.mark.parametrize("pair", [SPUR, HELICAL], ids=["spur", "helical"])
def test_slices_partition_the_contact_lines(pair):
    """Fixed count: n equal slices per line, centred at (j + 1/2)/n of the line, lengths
    summing to Gamma(theta*); density: ceil(L rho) slices per line. Slice points carried to the
    body frames sit between base and tip radius and map back to the global points with the
    gears' rotations. Tolerance 1e-12 (rounding)."""
    for theta in np.linspace(0, pair.mesh_period, 5):
        lines = pair.contact_lines(theta)
        sl = slice_contact_lines(pair, theta, slices_per_line=6)
        assert len(sl) == 6 * len(lines)
        assert sl.lengths.sum() == pytest.approx(pair.contact_length(theta), rel=1e-12)
        for i, L in enumerate(lines.lengths):
            on = sl.line == i
            np.testing.assert_allclose(sl.lengths[on], L / 6, rtol=1e-12)
            f = (np.arange(6) + 0.5) / 6
            expect = lines.plane_start[i] + f[:, None] * (lines.plane_end[i] - lines.plane_start[i])
            np.testing.assert_allclose(sl.plane[on], expect, rtol=0, atol=1e-15)
        dens = slice_contact_lines(pair, theta, slices_per_length=700.0)
        counts = np.bincount(dens.line, minlength=len(lines))
        np.testing.assert_array_equal(counts, np.maximum(1, np.ceil(lines.lengths * 700.0 - 1e-9)))
        phi = pair.rotation_angles(theta)
        for i, gear in enumerate((pair.pinion, pair.gear)):
            r = sl.body_cylindrical[i][:, 0]
            assert np.all(r >= gear.base_radius - 1e-12) and np.all(r <= gear.tip_radius_value + 1e-12)
            c, s = math.cos(phi[i]), math.sin(phi[i])
            bp = sl.body_points[i]
            back = np.stack([c * bp[:, 0] - s * bp[:, 1], s * bp[:, 0] + c * bp[:, 1], bp[:, 2]], 1)
            np.testing.assert_allclose(back + pair.centres[i], sl.global_points, atol=1e-15)


def test_gauss_slices_integrate_polynomials_exactly_along_lines():
    """Gauss rule with n points per line integrates z^2 along every helical contact line
    exactly: sum_q l_q z_q^2 = sum_lines (z1^3 - z0^3) / (3 cos(beta_b)) (closed form), and the
    slice coordinate is s = z / cos(beta_b). Tolerance 1e-12 relative."""
    pair, theta = HELICAL, 0.21 * HELICAL.mesh_period
    sl = slice_contact_lines(pair, theta, slices_per_line=3, rule="gauss")
    lines = pair.contact_lines(theta)
    cb = math.cos(pair.base_helix_angle)
    exact = np.sum((lines.plane_end[:, 1] ** 3 - lines.plane_start[:, 1] ** 3) / (3 * cb))
    assert np.sum(sl.lengths * sl.plane[:, 1] ** 2) == pytest.approx(exact, rel=1e-12)
    np.testing.assert_allclose(sl.s, sl.plane[:, 1] / cb, rtol=1e-15)


def test_constant_stiffness_gives_k_times_contact_length():
    """With the paper's uniform K = 1 GN/m^2 the slice springs sum to K Gamma(theta*) and each
    slice spring is K l_q; the tooth normal is the plane of action's. Tolerance 1e-12."""
    k = ConstantStiffness(1.0e9)
    for theta in np.linspace(0, HELICAL.mesh_period, 7):
        sl = slice_contact_lines(HELICAL, theta, slices_per_length=500.0, stiffness=k)
        assert sl.total_stiffness == pytest.approx(1e9 * HELICAL.contact_length(theta), rel=1e-12)
        np.testing.assert_allclose(sl.stiffness, 1e9 * sl.lengths, rtol=1e-15)
        np.testing.assert_array_equal(sl.tooth_normal, HELICAL.plane_of_action().tooth_normal)


# ------------------------------------------------------------------------------- ISO 6336
def test_iso6336_single_stiffness_worked_example():
    """ISO 6336-1 method B for z = 20/40, x = 0, alpha_n = 20 deg, h_fP = 1.25 m_n, solid steel
    spur gears, by hand: q' = 0.04723 + 0.15551/20 + 0.25791/40 = 0.06145325 mm um/N,
    c'_th = 16.2725 N/(mm um); C_B = (1 + 0.5 (1.2 - 1.25)) (1 - 0) = 0.975, C_M = 0.8,
    C_R = 1: c' = 12.6926 N/(mm um); eps_alpha = 1.63519 gives c_gamma_alpha = c' (0.75
    eps_alpha + 0.25) = 18.7392 and c_gamma_beta = 0.85 c_gamma_alpha. Tolerance 1e-6 relative
    (hand values printed to 6 digits)."""
    iso = iso6336_tooth_stiffness(SPUR)
    assert iso.flexibility * N_MM_UM == pytest.approx(0.06145325, rel=1e-9)
    assert iso.theoretical_single_stiffness / N_MM_UM == pytest.approx(16.27253, rel=1e-6)
    assert iso.basic_rack_factor == pytest.approx(0.975, rel=1e-12)
    assert iso.single_stiffness / N_MM_UM == pytest.approx(12.69258, rel=1e-6)
    assert iso.mesh_stiffness_alpha / N_MM_UM == pytest.approx(18.73918, rel=1e-6)
    assert iso.mesh_stiffness_beta == pytest.approx(0.85 * iso.mesh_stiffness_alpha, rel=1e-15)


@pytest.mark.parametrize("z1,z2", [(17 + 1, 18), (20, 40), (25, 100), (40, 80), (60, 300), (200, 1000)])
def test_iso6336_theoretical_stiffness_within_its_documented_range(z1, z2):
    """For unshifted standard gears (z >= 18) the ISO 6336-1 theoretical single stiffness lies
    between the ~14 N/(mm um) of the smallest gears and its rack-rack limit 1/C1 = 21.17
    N/(mm um) (z_n -> inf), and grows with the tooth numbers; helical gears use the virtual
    numbers z_n = z / (cos^2(beta_b) cos(beta)) (computed here) and the cos(beta) factor:
    c' = 0.8 C_B cos(beta) c'_th. Tolerances: bounds exact; factors 1e-12."""
    spur = iso6336_tooth_stiffness(make(z1, z2))
    c_th = spur.theoretical_single_stiffness / N_MM_UM
    assert 14.0 <= c_th < 1 / 0.04723
    big = iso6336_tooth_stiffness(make(2 * z1, 2 * z2))
    assert big.theoretical_single_stiffness > spur.theoretical_single_stiffness
    beta = D(18)
    hel = iso6336_tooth_stiffness(make(z1, z2, beta=beta))
    betab = math.asin(math.sin(beta) * math.cos(D(20)))
    zn = z1 / (math.cos(betab) ** 2 * math.cos(beta))
    assert hel.virtual_teeth[0] == pytest.approx(zn, rel=1e-12)
    assert hel.single_stiffness == pytest.approx(
        0.8 * 0.975 * math.cos(beta) * hel.theoretical_single_stiffness, rel=1e-12)


def test_iso6336_factors_and_validity():
    """Blank factor C_R = 1 + ln(b_s/b) / (5 exp(s_R / (5 m_n))) with b_s/b clipped to
    [0.2, 1.2] and s_R/m_n >= 1 (C_R(0.1, 0.5 m_n) = C_R(0.2, m_n) = 1 + ln 0.2 / (5 e^0.2)
    = 0.73646); light-load factor (w / 100 N/mm)^0.25 (0.5^0.25 at 50 N/mm, 1 at 150 N/mm);
    material factor E/E_st with E = 2 E1 E2/(E1 + E2) (steel/cast iron 206/118 GPa ->
    0.72840); profile-shift sums outside [-0.5, 2] are refused. Tolerance 1e-5 on the
    5-digit hand values, 1e-12 on exact ratios."""
    base = iso6336_tooth_stiffness(SPUR)
    web = iso6336_tooth_stiffness(SPUR, web_thickness_ratio=0.1, rim_thickness=1 * MM)
    assert web.blank_factor == pytest.approx(0.73646, abs=1e-5)
    assert web.blank_factor == pytest.approx(1 + math.log(0.2) / (5 * math.exp(0.2)), rel=1e-12)
    light = iso6336_tooth_stiffness(SPUR, line_load=50e3)
    assert light.single_stiffness / base.single_stiffness == pytest.approx(0.5 ** 0.25, rel=1e-12)
    assert iso6336_tooth_stiffness(SPUR, line_load=150e3).load_factor == 1.0
    cast = iso6336_tooth_stiffness(SPUR, youngs_moduli=(206e9, 118e9))
    assert cast.material_factor == pytest.approx(0.72840, abs=1e-5)
    with pytest.raises(ValueError, match="profile_shift sum"):
        short = dict(face_width=0.02, addendum_coefficient=0.8)  # stub teeth: no interference
        iso6336_tooth_stiffness(GearPair(GearGeometry(40, 2 * MM, D(20), profile_shift=-0.3, **short),
                                         GearGeometry(60, 2 * MM, D(20), profile_shift=-0.31, **short)))
    with pytest.raises(ValueError, match="web_thickness_ratio"):
        iso6336_tooth_stiffness(SPUR, web_thickness_ratio=0.5)


def _exact_cycle_mean(pair, values):
    """Mean over a mesh cycle of a function of theta that is linear between the field-of-action
    breakpoints (line ends passing corners): midpoint rule between breakpoints is exact."""
    rb, p, h, sl = pair.pinion.base_radius, pair.base_pitch, pair.face_width / 2, pair.contact_line_slope
    br = [np.mod(gc - sl * zc, p) for gc in (pair.path_start, pair.path_end) for zc in (-h, h)]
    br = np.unique(np.concatenate([[0.0, p], br])) / rb
    mid = 0.5 * (br[1:] + br[:-1])
    return np.sum(np.array([values(t) for t in mid]) * np.diff(br)) / (p / rb)


@pytest.mark.parametrize("pair", [SPUR, HELICAL], ids=["spur", "helical"])
def test_iso_distribution_reproduces_single_pair_and_mean_mesh_stiffness(pair):
    """"single_pair": one tooth pair over the full face (a spur position inside ISO's single
    contact zone B..D, or any full-face helical line) carries c' b_eff; "mean_mesh": the
    cycle-mean of sum k l over slices (exact breakpoint integration) is c_gamma_alpha b_eff,
    here with b_eff/b = 0.9. Tolerance 1e-9 relative (exact integration)."""
    opts = dict(effective_face_ratio=0.9)
    iso = iso6336_tooth_stiffness(pair, **opts)
    b = pair.face_width
    single = IsoStiffness("single_pair", **opts)
    if pair is SPUR:
        u = 0.5 * ((pair.path_end - pair.base_pitch) + (pair.path_start + pair.base_pitch))
        sl = slice_contact_lines(pair, u / pair.pinion.base_radius, slices_per_line=4, stiffness=single)
        assert len(np.unique(sl.line)) == 1
        assert sl.total_stiffness == pytest.approx(iso.single_stiffness * 0.9 * b, rel=1e-12)
    else:
        k = single.per_length(pair)
        full_line = b / math.cos(pair.base_helix_angle)
        assert k * full_line == pytest.approx(iso.single_stiffness * 0.9 * b, rel=1e-12)
    mean = IsoStiffness("mean_mesh", **opts)
    avg = _exact_cycle_mean(pair, lambda t: slice_contact_lines(pair, t, slices_per_line=2,
                                                                stiffness=mean).total_stiffness)
    assert avg == pytest.approx(iso.mesh_stiffness_alpha * 0.9 * b, rel=1e-9)


# ---------------------------------------------------------------------- tabulated stiffness
def test_tabulated_stiffness_is_exact_for_bilinear_tables_and_periodic():
    """A table sampled from k = k0 (1 + a theta + c s + d theta s) is reproduced exactly by
    bilinear interpolation at every slice (1e-12 relative), is periodic in the mesh period,
    and refuses s outside the table or a periodic table shorter than a period."""
    pair = HELICAL
    period = pair.mesh_period
    smax = pair.face_width / (2 * math.cos(pair.base_helix_angle))
    th_grid = np.linspace(0.0, period, 9)
    s_grid = np.linspace(-smax, smax, 7)
    f = lambda t, s: 1e9 * (1 + 3.0 * t + 20.0 * s + 50.0 * t * s)  # noqa: E731
    tab = TabulatedStiffness(th_grid, s_grid, f(th_grid[:, None], s_grid[None, :]))
    theta = 0.37 * period
    sl = slice_contact_lines(pair, theta, slices_per_line=5, stiffness=tab)
    np.testing.assert_allclose(sl.stiffness_per_length, f(theta, sl.s), rtol=1e-12)
    sl2 = slice_contact_lines(pair, theta + 3 * period, slices_per_line=5, stiffness=tab)
    np.testing.assert_allclose(sl2.stiffness_per_length, sl.stiffness_per_length, rtol=1e-12)
    narrow = TabulatedStiffness(th_grid, 0.5 * s_grid, np.ones((9, 7)))
    with pytest.raises(ValueError, match="s = .*outside the table"):
        slice_contact_lines(pair, theta, slices_per_line=5, stiffness=narrow)
    short = TabulatedStiffness(th_grid[:5], s_grid, np.ones((5, 7)))
    with pytest.raises(ValueError, match="must span the mesh period"):
        slice_contact_lines(pair, theta, slices_per_line=5, stiffness=short)
    with pytest.raises(ValueError, match="values = array of shape"):
        TabulatedStiffness(th_grid, s_grid, np.ones((9, 6)))
    with pytest.raises(ValueError, match="slices_per_line"):
        slice_contact_lines(pair, theta)


# ----------------------------------------------------------------------------- phasing
def _flank_rotation(gear, site):
    """Rotation at which a loaded flank crosses the pitch point at mid-face, from the ISO 21771
    tooth thickness on the working pitch circle r_w = r_b / cos(alpha_wt): the flank s of
    tooth 0 sits at tooth_phase + s (s_t/(2r) + inv alpha_t - inv alpha_wt)."""
    inv = lambda a: math.tan(a) - a  # noqa: E731
    mt = gear.normal_module / math.cos(gear.helix_angle)
    at = math.atan(math.tan(gear.normal_pressure_angle) / math.cos(gear.helix_angle))
    st = mt * (math.pi / 2 + 2 * gear.profile_shift * math.tan(gear.normal_pressure_angle))
    half = st / (gear.teeth * mt) + inv(at) - inv(site.working_pressure_angle)
    return site.pitch_point_angle - (gear.tooth_phase + site.loaded_flank * half)


def test_same_flank_phase_is_the_classical_sun_planet_formula():
    """Same loaded flank and pressure angle at both sites (a sun driving planets): the relative
    phase is frac(z (lambda_a - lambda_b) / (2 pi)) (Parker-Lin type closed form), e.g. 1/3 for
    z = 20 at 0 and 120 deg. Tolerance 1e-12."""
    for z, la, lb in ((20, 0.0, D(120)), (17, 0.3, 2.9), (31, -1.0, 1.7)):
        g = GearGeometry(z, 2 * MM, D(20), face_width=0.01, profile_shift=0.2)
        a, b = MeshSite(la, 1, D(21)), MeshSite(lb, 1, D(21))
        expect = (z * (la - lb) / (2 * math.pi)) % 1.0
        assert relative_mesh_phase(g, a, b) == pytest.approx(expect, abs=1e-12)
    g = GearGeometry(20, 2 * MM, D(20), face_width=0.01)
    ph = relative_mesh_phase(g, MeshSite(0.0, 1, D(20)), MeshSite(D(120), 1, D(20)))
    assert ph == pytest.approx(1 / 3, abs=1e-12)


@pytest.mark.parametrize("z", [19, 18, 25, 40])
def test_idler_with_collinear_meshes_is_in_phase_for_odd_teeth(z):
    """Reverse idler, meshes on one diameter, x = 0 at standard centre distances (alpha_wt =
    alpha_t), loaded on opposite flanks: the meshes are in phase for odd z and half a cycle
    apart for even z (point symmetry of the tooth ring plus s = p/2 on the pitch circle).
    Tolerance 1e-12."""
    g = GearGeometry(z, 2 * MM, D(20), face_width=0.01)
    a, b = MeshSite(0.4, -1, D(20)), MeshSite(0.4 + math.pi, 1, D(20))
    ph = relative_mesh_phase(g, a, b)
    assert min(abs(ph - (0.0 if z % 2 else 0.5)), abs(ph - 1.0)) < 1e-12


def test_phase_bookkeeping_matches_tooth_geometry_for_idlers_and_compound_gears():
    """General idler (shifted teeth, clocked tooth ring, two working pressure angles, arbitrary
    angles) and a compound shaft (two tooth rings clocked differently on one body): at a
    rotation where a loaded flank crosses site a's pitch point, the mesh-cycle position at
    site b equals z (phi - phi_b) / (2 pi) with phi_b the flank-crossing rotation from the
    tooth-thickness formula (evaluated here). Tolerance 1e-12 cycles."""
    idler = GearGeometry(27, 2 * MM, D(20), helix_angle=D(10), face_width=0.01, profile_shift=0.3,
                         tooth_phase=0.05)
    a, b = MeshSite(0.2, -1, D(22)), MeshSite(2.6, 1, D(24))
    phi_a = _flank_rotation(idler, a)
    assert reference_rotation(idler, a) == pytest.approx(phi_a, abs=1e-13)
    zb = mesh_cycle_position(idler, b, phi_a)
    expect = 27 * (phi_a - _flank_rotation(idler, b)) / (2 * math.pi)
    assert zb == pytest.approx(expect, abs=1e-12)
    assert relative_mesh_phase(idler, a, b) == pytest.approx(expect % 1.0, abs=1e-12)
    big = GearGeometry(45, 2 * MM, D(20), face_width=0.01, tooth_phase=0.011)
    small = GearGeometry(19, 3 * MM, D(20), face_width=0.02, profile_shift=0.25, tooth_phase=-0.07)
    sa, sb = MeshSite(0.0, 1, D(20)), MeshSite(1.9, -1, D(21.5))
    rot = 0.377
    fa, fb = compound_mesh_phase(big, sa, small, sb, rot)
    for f, gear, site in ((fa, big, sa), (fb, small, sb)):
        expect = (gear.teeth * (rot - _flank_rotation(gear, site)) / (2 * math.pi)) % 1.0
        assert f == pytest.approx(expect, abs=1e-12)


def test_pair_rotations_follow_the_phasing_convention():
    """For a pair, zeta_1 = s_d z1 theta*/(2 pi) and zeta_2 = -s_d z1 theta*/(2 pi) at the
    pair's own rotations (both drive senses), i.e. theta* = 0 is a flank crossing of both
    gears at the pitch point. Tolerance 1e-12 cycles."""
    for drive in (1, -1):
        pair = HELICAL.with_placement(drive_sense=drive)
        for theta in (0.0, 0.7 * pair.mesh_period, -2.2 * pair.mesh_period):
            phi1, phi2 = pair.rotation_angles(theta)
            xi = pair.roll_position(theta)
            zeta1 = mesh_cycle_position(pair.pinion, pair.mesh_site(1), phi1)
            zeta2 = mesh_cycle_position(pair.gear, pair.mesh_site(2), phi2)
            assert zeta1 == pytest.approx(drive * xi, abs=1e-12)
            assert zeta2 == pytest.approx(-drive * xi, abs=1e-12)
    with pytest.raises(ValueError, match="loaded_flank = 0"):
        MeshSite(0.0, 0, D(20))
