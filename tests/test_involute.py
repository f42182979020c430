"""Involute gear and gear-pair geometry against ISO 21771 formulas and closed forms.

Every reference value is computed here from the gear data by the textbook/ISO 21771 route
(radii -> path of contact -> contact ratios; tooth thickness on a circle; classical undercut
limit; field-of-action corner analysis), not through ``gearsim.elements.geometry``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq

from gearsim.errors import CaseError
from gearsim.elements.geometry import GearGeometry, GearPair
from gearsim.elements.geometry.contact_kernels import contact_moments_kernel, contact_segments_kernel

D = math.radians
MM = 1e-3


# ---------------------------------------------------------------- independent ISO 21771 route
def inv(a):
    return math.tan(a) - a


def iso_gear(z, mn, an, beta, x, ha=1.0, hf=1.25):
    """Radii and pitches of one gear by ISO 21771 (reference, base, tip, root; m_t, alpha_t)."""
    mt = mn / math.cos(beta)
    at = math.atan(math.tan(an) / math.cos(beta))
    r = z * mt / 2
    return dict(z=z, mt=mt, at=at, r=r, rb=r * math.cos(at), ra=r + mn * (ha + x),
                rf=r - mn * (hf - x), x=x, st=mt * (math.pi / 2 + 2 * x * math.tan(an)),
                betab=math.atan(math.tan(beta) * math.cos(at)), pbt=math.pi * mt * math.cos(at))


def iso_pair(g1, g2, mn, an, beta, b, a=None):
    """Working pressure angle, centre distance, path ends and contact ratios (ISO 21771)."""
    if a is None:
        target = inv(g1["at"]) + 2 * math.tan(an) * (g1["x"] + g2["x"]) / (g1["z"] + g2["z"])
        aw = brentq(lambda t: inv(t) - target, 1e-6, 1.5, xtol=1e-15, rtol=1e-15)
        a = (g1["rb"] + g2["rb"]) / math.cos(aw)
    else:
        aw = math.acos((g1["rb"] + g2["rb"]) / a)
    l1 = math.sqrt(g1["ra"] ** 2 - g1["rb"] ** 2)
    l2 = math.sqrt(g2["ra"] ** 2 - g2["rb"] ** 2)
    g_alpha = l1 + l2 - a * math.sin(aw)
    eps_a = g_alpha / (math.pi * g1["mt"] * math.cos(g1["at"]))
    eps_b = b * math.sin(beta) / (math.pi * mn)
    gA = g2["rb"] * math.tan(aw) - l2
    gE = l1 - g1["rb"] * math.tan(aw)
    return dict(aw=aw, a=a, eps_a=eps_a, eps_b=eps_b, gA=gA, gE=gE, pbt=g1["pbt"])


def make(z1, z2, mn=2 * MM, an=D(20), beta=0.0, x1=0.0, x2=0.0, b=20 * MM, hand1="right",
         a=None, **kw):
    hand2 = "left" if hand1 == "right" else "right"
    p = GearGeometry(z1, mn, an, helix_angle=beta, hand=hand1, face_width=b, profile_shift=x1)
    g = GearGeometry(z2, mn, an, helix_angle=beta, hand=hand2, face_width=b, profile_shift=x2)
    return GearPair(p, g, a, **kw)


CASES = [  # z1, z2, mn, alpha_n, beta, x1, x2, b
    (20, 40, 2 * MM, D(20), 0.0, 0.0, 0.0, 20 * MM),
    (18, 73, 3 * MM, D(20), 0.0, 0.3, -0.1, 30 * MM),
    (25, 25, 1 * MM, D(25), 0.0, 0.2, 0.2, 10 * MM),
    (31, 97, 2.5 * MM, D(17.5), 0.0, 0.5, 0.1, 15 * MM),
    (20, 40, 2 * MM, D(20), D(20), 0.0, 0.0, 20 * MM),
    (17, 103, 8 * MM, D(20), D(15.8), 0.145, 0.0, 100 * MM),
    (23, 61, 1.5 * MM, D(22.5), D(12), 0.4, 0.25, 25 * MM),
    (40, 41, 2 * MM, D(20), D(30), -0.2, 0.1, 12 * MM),
    (19, 57, 4 * MM, D(20), D(8), 0.1, 0.6, 60 * MM),
]


@pytest.mark.parametrize("case", CASES)
def test_radii_and_contact_ratios_match_iso21771_grid(case):
    """Radii, working pressure angle and eps_alpha, eps_beta of a grid of spur and helical
    pairs equal ISO 21771 evaluated here from the radii (eps_alpha = (sqrt(ra1^2 - rb1^2) +
    sqrt(ra2^2 - rb2^2) - a sin(alpha_wt)) / p_bt, eps_beta = b sin(beta)/(pi m_n)), with
    alpha_wt from inv(alpha_wt) = inv(alpha_t) + 2 tan(alpha_n)(x1+x2)/(z1+z2) solved by
    brentq. Tolerance 1e-9 relative: both sides are double-precision closed forms (differences
    are ~1e-15); the brief's bound."""
    z1, z2, mn, an, beta, x1, x2, b = case
    pair = make(z1, z2, mn, an, beta, x1, x2, b)
    g1, g2 = iso_gear(z1, mn, an, beta, x1), iso_gear(z2, mn, an, beta, x2)
    ref = iso_pair(g1, g2, mn, an, beta, b)
    for gear, g in ((pair.pinion, g1), (pair.gear, g2)):
        for name, key in (("pitch_radius", "r"), ("base_radius", "rb"), ("tip_radius_value", "ra"),
                          ("root_radius", "rf"), ("transverse_base_pitch", "pbt"),
                          ("base_helix_angle", "betab")):
            assert getattr(gear, name) == pytest.approx(g[key], rel=1e-12, abs=1e-15)
    assert pair.working_pressure_angle == pytest.approx(ref["aw"], rel=1e-9)
    assert pair.center_distance == pytest.approx(ref["a"], rel=1e-9)
    assert pair.transverse_contact_ratio == pytest.approx(ref["eps_a"], rel=1e-9)
    assert pair.overlap_ratio == pytest.approx(ref["eps_b"], rel=1e-9, abs=1e-15)
    assert pair.total_contact_ratio == pytest.approx(ref["eps_a"] + ref["eps_b"], rel=1e-9)
    assert pair.length_of_path == pytest.approx(ref["eps_a"] * ref["pbt"], rel=1e-9)


@settings(max_examples=60, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.filter_too_much])
@given(z1=st.integers(20, 60), z2=st.integers(20, 150), mn=st.floats(0.5, 6.0),
       an=st.floats(17.0, 25.0), beta=st.one_of(st.just(0.0), st.floats(5.0, 35.0)),
       dx1=st.floats(0.0, 0.45), dx2=st.floats(0.0, 0.45), b=st.floats(5.0, 80.0),
       da=st.floats(0.0, 0.2), hand=st.sampled_from(["right", "left"]))
def test_contact_ratios_match_iso21771_hypothesis(z1, z2, mn, an, beta, dx1, dx2, b, da, hand):
    """Hypothesis-generated spur/helical pairs (profile shifts above the classical undercut
    limit and -0.3, centre distances up to 0.2 m_n above tight mesh): eps_alpha and eps_beta equal the
    ISO 21771 closed forms evaluated here from the radii, 1e-9 relative (double-precision
    closed forms on both sides). Designs the module rejects (pointed tips, interference,
    contact ratio < 1) are skipped."""
    mn, an, beta, b = mn * MM, D(an), D(beta), b * MM
    at = math.atan(math.tan(an) / math.cos(beta))
    xmin = lambda z: 1.0 - z * math.sin(at) ** 2 / (2 * math.cos(beta))  # noqa: E731
    x1, x2 = max(xmin(z1), -0.3) + dx1 + 1e-9, max(xmin(z2), -0.3) + dx2 + 1e-9
    g1, g2 = iso_gear(z1, mn, an, beta, x1), iso_gear(z2, mn, an, beta, x2)
    a = iso_pair(g1, g2, mn, an, beta, b)["a"] + da * mn
    try:
        pair = make(z1, z2, mn, an, beta, x1, x2, b, hand1=hand, a=a)
    except CaseError:
        assume(False)
    ref = iso_pair(g1, g2, mn, an, beta, b, a=a)
    assert pair.working_pressure_angle == pytest.approx(ref["aw"], rel=1e-9)
    assert pair.transverse_contact_ratio == pytest.approx(ref["eps_a"], rel=1e-9)
    assert pair.overlap_ratio == pytest.approx(ref["eps_b"], rel=1e-9, abs=1e-15)


@pytest.mark.parametrize("case", CASES)
def test_tight_mesh_has_zero_backlash_on_working_circles(case):
    """At the default (tight-mesh) centre distance the transverse tooth thicknesses on the
    working pitch circles fill the working pitch: s_w1 + s_w2 = 2 pi r_w1 / z1, with
    s_w = 2 r_w (s_t / (2 r) + inv alpha_t - inv alpha_wt) (ISO 21771 tooth thickness on an
    arbitrary circle, evaluated here). This checks the module's inv(alpha_wt) solution by a
    different geometric condition. Tolerance 1e-10 of the pitch (Newton solution to ~1e-15
    rad). With the centre distance 0.1 m_n larger the backlash is positive."""
    z1, z2, mn, an, beta, x1, x2, b = case
    pair = make(z1, z2, mn, an, beta, x1, x2, b)
    g1, g2 = iso_gear(z1, mn, an, beta, x1), iso_gear(z2, mn, an, beta, x2)
    aw = pair.working_pressure_angle
    sw = [2 * g["rb"] / math.cos(aw) * (g["st"] / (2 * g["r"]) + inv(g["at"]) - inv(aw))
          for g in (g1, g2)]
    pw = 2 * math.pi * g1["rb"] / math.cos(aw) / z1
    assert abs(pw - sw[0] - sw[1]) < 1e-10 * pw
    loose = make(z1, z2, mn, an, beta, x1, x2, b, a=pair.center_distance + 0.1 * mn)
    assert loose.circumferential_backlash > 1e-3 * mn


def _spur_reference_length(pair_ref, b, roll):
    """Spur: b times the pairs in contact, from ISO's single-contact points B = E - p_bt and
    D = A + p_bt: the line at u in [A, A + p_bt) is always in contact, the one at u + p_bt too
    iff u < B (and u + 2 p_bt too iff u < E - 2 p_bt, for eps_alpha > 2)."""
    gA, gE, p = pair_ref["gA"], pair_ref["gE"], pair_ref["pbt"]
    u = gA + np.mod(roll - gA, p)
    n = 1 + (u < gE - p).astype(int) + (u < gE - 2 * p).astype(int)
    return b * n, u


@pytest.mark.parametrize("case", [c for c in CASES if c[4] == 0.0] + [
    (60, 60, 2 * MM, D(15), 0.0, 0.0, 0.0, 10 * MM)])
def test_spur_contact_length_is_face_width_times_pairs_in_contact(case):
    """Spur pairs: Gamma(theta*) = b x (number of pairs in contact), 1 or 2 (2 or 3 for the
    alpha_n = 15 deg, eps_alpha > 2 pair), switching exactly at ISO's inner points B and D of
    single contact (computed here from the radii). 2000 positions per mesh cycle, excluding
    1e-9 m around a switch; exact up to rounding (1e-12 relative)."""
    z1, z2, mn, an, beta, x1, x2, b = case
    pair = make(z1, z2, mn, an, beta, x1, x2, b)
    g1, g2 = iso_gear(z1, mn, an, beta, x1), iso_gear(z2, mn, an, beta, x2)
    ref = iso_pair(g1, g2, mn, an, beta, b)
    theta = np.linspace(-0.3, 1.7, 2000) * pair.mesh_period
    roll = g1["rb"] * theta
    expected, u = _spur_reference_length(ref, b, roll)
    gB, gD = ref["gE"] - ref["pbt"], ref["gA"] + ref["pbt"]
    far = np.minimum.reduce([abs(u - gB), abs(u - gD), abs(u - ref["gA"]),
                             abs(u - ref["gE"] + 2 * ref["pbt"])]) > 1e-9
    got = pair.contact_length(theta)
    np.testing.assert_allclose(got[far], expected[far], rtol=1e-12)
    assert set(np.unique(np.round(got / b))) == ({2.0, 3.0} if ref["eps_a"] > 2 else {1.0, 2.0})
    lines = pair.contact_lines(0.37 * pair.mesh_period)
    assert np.allclose(lines.plane_start[:, 1], -b / 2) and np.allclose(lines.plane_end[:, 1], b / 2)
    assert np.allclose(lines.plane_start[:, 0], lines.plane_end[:, 0])  # parallel to the axis
    assert np.allclose(lines.lengths, b, rtol=1e-14)


def _field_breakpoints(ref, half, slope):
    """Roll positions (mod p_bt) where a contact-line end passes a corner of the field of
    action: roll = g_corner - slope z_corner + k p_bt."""
    p = ref["pbt"]
    pts = [np.mod(gc - slope * zc, p) for gc in (ref["gA"], ref["gE"]) for zc in (-half, half)]
    return np.unique(np.concatenate([[0.0, p], pts]))


HELICAL = [c for c in CASES if c[4] > 0.0] + [
    (20, 40, 2 * MM, D(20), D(20), 0.0, 0.0, 5 * MM),    # eps_beta < 1
    (20, 40, 2 * MM, D(20), D(25), 0.0, 0.0, 37 * MM),   # eps_beta ~ 2.5
    (33, 47, 1 * MM, D(20), D(11), 0.3, 0.3, 9 * MM),
]


@pytest.mark.parametrize("case", HELICAL)
@pytest.mark.parametrize("drive", [1, -1])
def test_helical_contact_length_mean_min_max_closed_forms(case, drive):
    """Helical pairs: over a mesh cycle the total contact length Gamma is piecewise linear with
    breaks where a line end passes a corner of the field of action (computed here), so its
    extremes are at those breaks and the midpoint rule between them is exact. Checks
    mean = b eps_alpha / cos(beta_b) and, with f_a, f_b the fractional parts of eps_alpha and
    eps_beta, max = b/cos(beta_b) [eps_alpha + min(f_a (1 - f_b), f_b (1 - f_a)) / eps_beta],
    min = b/cos(beta_b) [eps_alpha - min(f_a f_b, (1 - f_a)(1 - f_b)) / eps_beta]
    (derivation in docs/involute.md). Tolerance 1e-9 relative (exact integration, rounding
    only)."""
    z1, z2, mn, an, beta, x1, x2, b = case
    pair = make(z1, z2, mn, an, beta, x1, x2, b, drive_sense=drive)
    g1, g2 = iso_gear(z1, mn, an, beta, x1), iso_gear(z2, mn, an, beta, x2)
    ref = iso_pair(g1, g2, mn, an, beta, b)
    slope = pair.contact_line_slope
    assert abs(slope) == pytest.approx(math.tan(g1["betab"]), rel=1e-12)
    br = _field_breakpoints(ref, b / 2, slope)
    ea, eb = ref["eps_a"], ref["eps_b"]
    fa, fb = ea - math.floor(ea), eb - math.floor(eb)
    B = b / math.cos(g1["betab"])
    at_breaks = pair.contact_length(br / g1["rb"])
    mid = 0.5 * (br[1:] + br[:-1])
    mean = np.sum(pair.contact_length(mid / g1["rb"]) * np.diff(br)) / ref["pbt"]
    assert mean == pytest.approx(B * ea, rel=1e-9)
    assert at_breaks.max() == pytest.approx(B * (ea + min(fa * (1 - fb), fb * (1 - fa)) / eb), rel=1e-9)
    assert at_breaks.min() == pytest.approx(B * (ea - min(fa * fb, (1 - fa) * (1 - fb)) / eb), rel=1e-9)
    dense = pair.contact_length(np.linspace(0, pair.mesh_period, 501))
    assert dense.max() <= at_breaks.max() * (1 + 1e-12) and dense.min() >= at_breaks.min() * (1 - 1e-12)


PLACED = [  # (case index, hand of pinion, drive sense, line-of-centres angle)
    (0, "right", 1, 0.0), (0, "right", -1, 2.1), (4, "right", 1, 0.7), (4, "right", -1, -1.3),
    (4, "left", 1, 3.0), (6, "left", -1, 0.4), (7, "right", 1, -2.5), (1, "right", -1, 1.0),
]


def _flank_residual(angle, r, z, g, s, tooth_phase, hand, zt):
    """Angular distance of body points (angle, r, z) from flank s of the nearest tooth:
    tooth n's flank s sits at tooth_phase + 2 pi n/z + s (s_t/(2r_ref) + inv alpha_t -
    inv alpha_y) + hand tan(beta_b) z / r_b (ISO 21771 thickness on a circle, helix twist)."""
    ay = np.arccos(g["rb"] / r)
    half = g["st"] / (2 * g["r"]) + inv(g["at"]) - (np.tan(ay) - ay)
    flank = tooth_phase + s * half + hand * math.tan(g["betab"]) * z / g["rb"]
    pitch = 2 * math.pi / zt
    d = np.mod(angle - flank + pitch / 2, pitch) - pitch / 2
    return np.abs(d)


@pytest.mark.parametrize("placed", PLACED)
def test_contact_points_lie_on_both_loaded_flanks(placed):
    """Points along every contact line (5 per line, 7 mesh positions), taken to each body frame
    with the module's rotations, lie between base and tip radius (and above the root form
    radius) and on the loaded flank of a tooth of each gear, located by the ISO 21771
    tooth-thickness formula and the helix twist (evaluated here) with the flank picked by the
    drive sense; they are far (> 1e-4 rad) from the unloaded flanks. Tolerances: 1e-12 m on
    radii, 1e-9 rad on the flank angle (rounding of rotations of ~1 rad)."""
    idx, hand, drive, gamma = placed
    z1, z2, mn, an, beta, x1, x2, b = CASES[idx]
    centre = (0.013, -0.021, 0.004)
    pair = make(z1, z2, mn, an, beta, x1, x2, b, hand1=hand, drive_sense=drive,
                line_of_centres_angle=gamma, pinion_centre=centre)
    geo = [iso_gear(z1, mn, an, beta, x1), iso_gear(z2, mn, an, beta, x2)]
    hands = [1 if hand == "right" else -1, -1 if hand == "right" else 1]
    frac = np.linspace(0, 1, 5)[:, None, None]
    for theta in np.linspace(-1.0, 2.0, 7) * pair.mesh_period:
        lines = pair.contact_lines(theta)
        span = (lines.global_end - lines.global_start)[None]
        pts = (lines.global_start[None] + frac * span).reshape(-1, 3)
        for i, (gear, g) in enumerate(zip((pair.pinion, pair.gear), geo)):
            cyl = pair.global_to_body(pts, i + 1, theta)
            r = np.hypot(cyl[:, 0], cyl[:, 1])
            ang = np.arctan2(cyl[:, 1], cyl[:, 0])
            assert np.all(r >= max(g["rb"], gear.root_form_radius) - 1e-12)
            assert np.all(r <= g["ra"] + 1e-12)
            res = _flank_residual(ang, r, cyl[:, 2], g, drive, gear.tooth_phase, hands[i], g["z"])
            assert res.max() < 1e-9
            other = _flank_residual(ang, r, cyl[:, 2], g, -drive, gear.tooth_phase, hands[i], g["z"])
            assert other.min() > 1e-4
        body = lines.body1_start
        xy = pair.global_to_body(lines.global_start, 1, theta)[:, :2]
        assert np.allclose(body[:, 0], np.hypot(xy[:, 0], xy[:, 1]))


@pytest.mark.parametrize("placed", PLACED)
def test_plane_of_action_is_the_common_tangent_plane_and_motion_is_conjugate(placed):
    """The plane of action is at distance r_b1, r_b2 from the two centres (on opposite sides),
    passes through the pitch point on the line of centres at r_w1 = r_b1/cos(alpha_wt) from the
    pinion, and contains the contact lines; the tooth normal lies in it, is perpendicular to the
    contact lines and makes beta_b with the path direction. At every contact point both gears'
    surfaces move with the same normal speed r_b1 cos(beta_b) per unit pinion rate (conjugate
    action: omega_2 = -s_d z1/z2), and a pinion advance d theta moves each line by r_b1 d theta
    along the path. Tolerance 1e-12 (relative to the radii): exact vector identities."""
    idx, hand, drive, gamma = placed
    z1, z2, mn, an, beta, x1, x2, b = CASES[idx]
    pair = make(z1, z2, mn, an, beta, x1, x2, b, hand1=hand, drive_sense=drive,
                line_of_centres_angle=gamma, pinion_centre=(0.013, -0.021, 0.004))
    g1, g2 = iso_gear(z1, mn, an, beta, x1), iso_gear(z2, mn, an, beta, x2)
    poa = pair.plane_of_action()
    c1, c2 = pair.centres
    tol = 1e-12 * pair.center_distance
    d1, d2 = poa.normal @ (c1 - poa.origin), poa.normal @ (c2 - poa.origin)
    assert abs(abs(d1) - g1["rb"]) < tol and abs(abs(d2) - g2["rb"]) < tol and d1 * d2 < 0
    aw = pair.working_pressure_angle
    e = (c2 - c1) / np.linalg.norm(c2 - c1)
    assert np.allclose(poa.origin, c1 + g1["rb"] / math.cos(aw) * e, atol=tol)
    n = poa.tooth_normal
    assert abs(n @ poa.normal) < 1e-12 and abs(n @ poa.contact_line_direction) < 1e-12
    assert n @ poa.path_direction == pytest.approx(math.cos(g1["betab"]), rel=1e-12)
    theta, dth = 0.31 * pair.mesh_period, 1e-3 * pair.mesh_period
    lines, moved = pair.contact_lines(theta), pair.contact_lines(theta + dth)
    ez = np.array([0.0, 0.0, 1.0])
    for x in np.vstack([lines.global_start, lines.global_end]):
        assert abs(poa.normal @ (x - poa.origin)) < tol
        v1 = drive * np.cross(ez, x - c1)
        v2 = -drive * z1 / z2 * np.cross(ez, x - c2)
        assert v1 @ n == pytest.approx(g1["rb"] * math.cos(g1["betab"]), rel=1e-12)
        assert v2 @ n == pytest.approx(g1["rb"] * math.cos(g1["betab"]), rel=1e-12)
    common = np.intersect1d(lines.tooth_pair, moved.tooth_pair)
    for k in common:
        a0 = lines.plane_start[lines.tooth_pair == k][0]
        a1 = moved.plane_start[moved.tooth_pair == k][0]
        # same tooth pair: the line shifted by r_b1 dtheta along g (compare at equal z)
        g_at = a1[0] + pair.contact_line_slope * (a0[1] - a1[1])
        assert g_at - a0[0] == pytest.approx(g1["rb"] * dth, rel=1e-9)


@pytest.mark.parametrize("placed", PLACED)
def test_tooth_normal_is_the_flank_surface_normal(placed):
    """The mesh normal p equals the unit outward normal of the pinion's loaded flank surface at
    the contact points, computed here by central differences of the helicoid-involute flank
    angle(r, z) = tooth_phase + s_d (s_t/(2r) + inv alpha_t - inv alpha_r) + h tan(beta_b) z/r_b
    in the pinion body frame (outward: towards the s_d rotation sense). Step 1e-6 m gives an
    O(1e-12) truncation error; tolerance 1e-7 on the unit vectors."""
    idx, hand, drive, gamma = placed
    z1, z2, mn, an, beta, x1, x2, b = CASES[idx]
    pair = make(z1, z2, mn, an, beta, x1, x2, b, hand1=hand, drive_sense=drive,
                line_of_centres_angle=gamma)
    g = iso_gear(z1, mn, an, beta, x1)
    h1 = 1 if hand == "right" else -1
    theta = 0.43 * pair.mesh_period
    phi1 = pair.rotation_angles(theta)[0]
    lines = pair.contact_lines(theta)
    n_mesh = pair.plane_of_action().tooth_normal
    c, sn = math.cos(phi1), math.sin(phi1)
    to_global = np.array([[c, -sn, 0.0], [sn, c, 0.0], [0.0, 0.0, 1.0]])

    def surface(r, z, n0):
        ay = math.acos(g["rb"] / r)
        half = g["st"] / (2 * g["r"]) + inv(g["at"]) - inv(ay)
        ang = n0 + drive * half + h1 * math.tan(g["betab"]) * z / g["rb"]
        return np.array([r * math.cos(ang), r * math.sin(ang), z])

    for x in 0.5 * (lines.global_start + lines.global_end):
        bx = pair.global_to_body(x, 1, theta)
        r, ang, z = math.hypot(bx[0], bx[1]), math.atan2(bx[1], bx[0]), bx[2]
        s0 = surface(r, z, 0.0)
        n0 = ang - math.atan2(s0[1], s0[0])  # tooth offset: the point is on this flank
        assert np.allclose(surface(r, z, n0), bx, atol=1e-12)
        e = 1e-6
        tr = (surface(r + e, z, n0) - surface(r - e, z, n0)) / (2 * e)
        tz = (surface(r, z + e, n0) - surface(r, z - e, n0)) / (2 * e)
        n = np.cross(tr, tz)
        n /= np.linalg.norm(n)
        e_phi = np.array([-math.sin(ang), math.cos(ang), 0.0])
        n *= np.sign(n @ e_phi) * drive
        np.testing.assert_allclose(to_global @ n, n_mesh, atol=1e-7)


@pytest.mark.parametrize("case", [CASES[4], CASES[6], HELICAL[-2]])
@pytest.mark.parametrize("hand,drive", [("right", 1), ("right", -1), ("left", 1)])
def test_helical_lines_are_inclined_by_the_base_helix_angle(case, hand, drive):
    """Helical contact lines make the base helix angle beta_b (ISO 21771: sin(beta_b) =
    sin(beta) cos(alpha_n), evaluated here) with the axis, and they lean towards +g with z for
    s_d h_1 = +1 (derived from the helix twist d(angle)/dz = h tan(beta_b)/r_b of the pinion
    flank, see docs/involute.md). A full-face line is b / cos(beta_b) long. Tolerance 1e-12."""
    z1, z2, mn, an, beta, x1, x2, b = case
    pair = make(z1, z2, mn, an, beta, x1, x2, b, hand1=hand, drive_sense=drive)
    betab = math.asin(math.sin(beta) * math.cos(an))
    sign = drive * (1 if hand == "right" else -1)
    for theta in np.linspace(0, pair.mesh_period, 4):
        lines = pair.contact_lines(theta)
        d = lines.global_end - lines.global_start
        u = d / np.linalg.norm(d, axis=1)[:, None]
        np.testing.assert_allclose(u[:, 2], math.cos(betab), rtol=1e-12)
        direction = pair.plane_of_action().contact_line_direction
        np.testing.assert_allclose(u, np.repeat(direction[None], len(u), 0), atol=1e-12)
        dg = lines.plane_end[:, 0] - lines.plane_start[:, 0]
        assert np.all(np.sign(dg) == sign)
        np.testing.assert_allclose(lines.lengths, np.linalg.norm(d, axis=1), rtol=1e-12)
        assert np.all(lines.lengths <= b / math.cos(betab) * (1 + 1e-12))


def _brute_force_field(pair, ref, b, betab, slope, roll, n=20000):
    """Contact length and first moments by sampling z (midpoint rule): at each z the lines
    cross g = roll + slope z + k p_bt, counted for A <= g < E."""
    z = (np.arange(n) + 0.5) / n * b - b / 2
    dl = b / n / math.cos(betab)
    p = ref["pbt"]
    c = roll + slope * z
    k0 = np.ceil((ref["gA"] - c) / p)
    k1 = np.ceil((ref["gE"] - c) / p)
    L = mg = mz = 0.0
    for k in range(int(k0.min()), int(k1.max()) + 1):
        on = (k >= k0) & (k < k1)
        L += on.sum() * dl
        mg += np.sum((c + k * p)[on]) * dl
        mz += np.sum(z[on]) * dl
    return L, mg / L, mz / L


@pytest.mark.parametrize("case", [CASES[0], CASES[4], CASES[5], HELICAL[-3], HELICAL[-1]])
def test_contact_length_centroid_and_offset_against_brute_force(case):
    """Gamma(theta*), the contact centroid (g_c, z_c) and the offset h = (g_c, z_c) . e_s,
    e_s = (s_d h_1 sin(beta_b), cos(beta_b)) (the paper's contact-line axis, §3.2), agree with a
    20000-point midpoint sampling of the field of action across the face (independent of the
    clipping kernel). The sampled count is piecewise constant in z, so the sampling error is a
    few 1e-5 of b: tolerance 1e-3 b on lengths and positions. Spur lines span the face
    symmetrically, so their offset is 0 to rounding (1e-15 m)."""
    z1, z2, mn, an, beta, x1, x2, b = case
    pair = make(z1, z2, mn, an, beta, x1, x2, b)
    g1, g2 = iso_gear(z1, mn, an, beta, x1), iso_gear(z2, mn, an, beta, x2)
    ref = iso_pair(g1, g2, mn, an, beta, b)
    betab, slope = g1["betab"], pair.contact_line_slope
    for theta in np.linspace(0.05, 0.95, 5) * pair.mesh_period:
        L, gc, zc = _brute_force_field(pair, ref, b, betab, slope, g1["rb"] * theta)
        assert pair.contact_length(theta) == pytest.approx(L, abs=1e-3 * b)
        cg, cz = pair.contact_centroid(theta)
        assert abs(cg - gc) < 1e-3 * b and abs(cz - zc) < 1e-3 * b
        h = gc * np.sign(slope) * math.sin(betab) + zc * math.cos(betab)
        assert abs(pair.contact_offset(theta) - h) < 1e-3 * b
        if beta == 0.0:
            assert abs(pair.contact_offset(theta)) < 1e-15


def test_mesh_cycle_periodicity_and_rotation_kinematics():
    """One mesh period 2 pi/z1 later the contact lines repeat in the plane of action with the
    tooth-pair index shifted by one, and the gears have turned by s_d 2 pi/z1 and
    -s_d 2 pi/z2 (one tooth each). mesh_position_from_rotation inverts rotation_angles.
    Tolerance 1e-12 (rounding)."""
    pair = make(23, 61, 1.5 * MM, D(22.5), D(12), 0.4, 0.25, 25 * MM, drive_sense=-1,
                line_of_centres_angle=0.9)
    th = 0.123
    a, b = pair.contact_lines(th), pair.contact_lines(th + pair.mesh_period)
    ia, ib = np.argsort(a.tooth_pair), np.argsort(b.tooth_pair)
    np.testing.assert_allclose(a.plane_start[ia], b.plane_start[ib], atol=1e-15)
    np.testing.assert_array_equal(a.tooth_pair[ia], b.tooth_pair[ib] + 1)
    p0, p1 = pair.rotation_angles(th), pair.rotation_angles(th + pair.mesh_period)
    assert p1[0] - p0[0] == pytest.approx(-2 * math.pi / 23, rel=1e-12)
    assert p1[1] - p0[1] == pytest.approx(2 * math.pi / 61, rel=1e-12)
    for i in (1, 2):
        assert pair.mesh_position_from_rotation(p0[i - 1], i) == pytest.approx(th, rel=1e-12)
    assert pair.theta_from_roll(pair.roll_position(th)) == pytest.approx(th, rel=1e-15)


# ------------------------------------------------------------------------------ bad input
def test_undercut_limit_is_the_classical_one():
    """Undercut-free limit x_min = h_FfP* - z sin^2(alpha_t)/(2 cos(beta)), the classical
    condition that the end of the straight rack flank, h_FfP* = h_fP* - rho_fP* (1 - sin
    alpha_n) = 1.25 - 0.38 (1 - sin 20 deg) ~ 1.0 below the datum for the ISO 53 rack A, not
    pass the interference point: z = 17 spur at 20 deg undercuts at x = 0 (the textbook
    z_min = 17.1), z = 18 does not; at z = 12 and a 15 deg helix, x_min +- 1e-6 is
    accepted/refused."""
    with pytest.raises(ValueError, match=r"profile_shift = 0.*undercut"):
        GearGeometry(17, 2 * MM, D(20), face_width=10 * MM)
    GearGeometry(18, 2 * MM, D(20), face_width=10 * MM)
    at = math.atan(math.tan(D(20)) / math.cos(D(15)))
    h_ffp = 1.25 - 0.38 * (1 - math.sin(D(20)))
    x_min = h_ffp - 12 * math.sin(at) ** 2 / (2 * math.cos(D(15)))
    hel = dict(helix_angle=D(15), face_width=10 * MM)
    GearGeometry(12, 2 * MM, D(20), profile_shift=x_min + 1e-6, **hel)
    with pytest.raises(CaseError, match="undercut"):
        GearGeometry(12, 2 * MM, D(20), profile_shift=x_min - 1e-6, **hel)


def test_pointed_tip_is_refused_at_the_iso_tip_thickness():
    """Tip thickness s_a = 2 r_a (s_t/(2r) + inv alpha_t - inv alpha_a) (ISO 21771, computed
    here): z = 12, x = 1.0 at 20 deg is pointed (s_a < 0, refused), x = 0.8 is not (accepted,
    with the same tip thickness to 1e-12)."""
    for x, pointed in ((1.0, True), (0.8, False)):
        g = iso_gear(12, 2 * MM, D(20), 0.0, x)
        aa = math.acos(g["rb"] / g["ra"])
        s_a = 2 * g["ra"] * (g["st"] / (2 * g["r"]) + inv(g["at"]) - inv(aa))
        assert (s_a <= 0) == pointed
        if pointed:
            with pytest.raises(ValueError, match="tip too pointed"):
                GearGeometry(12, 2 * MM, D(20), face_width=10 * MM, profile_shift=x)
        else:
            assert GearGeometry(12, 2 * MM, D(20), face_width=10 * MM,
                                profile_shift=x).normal_tip_thickness == pytest.approx(s_a, rel=1e-12)


def test_bad_pairs_raise_clear_errors():
    """Contact ratio < 1 (centre distance 1.2 m_n above tight mesh for 20/20 teeth: ISO
    eps_alpha computed here < 1), interference (a gear addendum of 1.3 m_n reaching below the
    pinion's root form circle), overlapping teeth, mismatched modules, equal helix hands, bad
    scalar inputs and a shift sum so negative that inv(alpha_wt) <= 0 each raise a ValueError
    naming the parameter and its value."""
    g1 = iso_gear(20, 2 * MM, D(20), 0.0, 0.0)
    tight = iso_pair(g1, g1, 2 * MM, D(20), 0.0, 0.01)
    a = tight["a"] + 1.2 * 2 * MM
    assert iso_pair(g1, g1, 2 * MM, D(20), 0.0, 0.01, a=a)["eps_a"] < 1
    with pytest.raises(ValueError, match=r"center_distance = .*contact ratio"):
        make(20, 20, a=a)
    # pinion cut with the straight rack flank ending 1.0 m_n deep (deeper fillet), so its
    # involute starts at r_Ff = sqrt(rb^2 + (r sin a - 1.0 m / sin a)^2); the gear tip path
    # start A is closer to T1 than that (computed here), while tip/root clearance is positive
    rho = (1.6 - 1.0) / (1 - math.sin(D(20)))
    p = GearGeometry(18, 2 * MM, D(20), face_width=10 * MM, dedendum_coefficient=1.6,
                     root_fillet_coefficient=rho)
    big = GearGeometry(100, 2 * MM, D(20), face_width=10 * MM, addendum_coefficient=1.3)
    ip, ig = iso_gear(18, 2 * MM, D(20), 0.0, 0.0), iso_gear(100, 2 * MM, D(20), 0.0, 0.0, ha=1.3)
    ref = iso_pair(ip, ig, 2 * MM, D(20), 0.0, 0.01)
    rho_ff = ip["r"] * math.sin(D(20)) - 1.0 * 2 * MM / math.sin(D(20))
    assert ref["gA"] + ip["rb"] * math.tan(ref["aw"]) < rho_ff
    with pytest.raises(ValueError, match="interference"):
        GearPair(p, big)
    with pytest.raises(ValueError, match="center_distance .* overlap"):
        make(20, 40, a=0.0599)
    with pytest.raises(ValueError, match="gear.normal_module"):
        GearPair(GearGeometry(20, 2 * MM, D(20), face_width=0.01),
                 GearGeometry(40, 2.5 * MM, D(20), face_width=0.01))
    h = GearGeometry(20, 2 * MM, D(20), helix_angle=D(10), face_width=0.01)
    with pytest.raises(ValueError, match="gear.hand = 'right'"):
        GearPair(h, GearGeometry(40, 2 * MM, D(20), helix_angle=D(10), face_width=0.01))
    for kwargs, msg in (({"teeth": 2}, "teeth = 2"), ({"hand": "up"}, "hand = 'up'"),
                        ({"face_width": -1.0}, "face_width = -1.0"),
                        ({"normal_module": 0.0}, "normal_module = 0.0")):
        args = {"teeth": 20, "normal_module": 2 * MM, "normal_pressure_angle": D(20), "face_width": 0.01}
        args.update(kwargs)
        with pytest.raises(ValueError, match=msg):
            GearGeometry(**args)
    with pytest.raises(ValueError, match="drive_sense = 0"):
        make(20, 40, drive_sense=0)
    with pytest.raises(ValueError, match="profile_shift sum = -2.4"):
        make(40, 60, x1=-1.2, x2=-1.2)


# --------------------------------------------------------------------------- numba kernels
def _segments_numpy(rolls, gA, gE, p, h, slope):
    """NumPy reference: for each position, candidate lines k, z-interval where A <= g <= E by
    np.clip of the two crossings (spur: whole face if A <= g < E)."""
    out = []
    for r in rolls:
        spread = abs(slope) * h
        ks = np.arange(math.floor((gA - spread - r) / p) - 2, math.ceil((gE + spread - r) / p) + 3)
        c = r + ks * p
        if slope == 0.0:
            keep = (c >= gA) & (c < gE)
            seg = np.stack([c, -h + 0 * c, c, h + 0 * c], axis=1)[keep]
        else:
            za, zb = (gA - c) / slope, (gE - c) / slope
            lo, hi = np.clip(np.minimum(za, zb), -h, h), np.clip(np.maximum(za, zb), -h, h)
            keep = hi > lo
            seg = np.stack([c + slope * lo, lo, c + slope * hi, hi], axis=1)[keep]
        out.append((ks[keep], seg))
    return out


@pytest.mark.parametrize("slope", [0.0, 0.36, -0.2])
def test_contact_kernels_equal_numpy_reference(slope):
    """contact_segments_kernel and contact_moments_kernel equal a vectorised NumPy reference
    (np.clip formulation) on 300 random mesh positions. Tolerance 1e-15 m absolute on
    segment ends (same arithmetic up to fastmath reassociation) and 1e-12 relative on
    moments."""
    rng = np.random.default_rng(7)
    gA, gE, p, h = -0.0061, 0.0043, 0.0059, 0.011
    rolls = rng.uniform(-0.03, 0.03, 300)
    seg, pairs, cnt = contact_segments_kernel(rolls, gA, gE, p, h, slope, 8)
    mom = contact_moments_kernel(rolls, gA, gE, p, h, slope)
    for i, (ks, ref) in enumerate(_segments_numpy(rolls, gA, gE, p, h, slope)):
        assert cnt[i] == len(ks)
        np.testing.assert_array_equal(pairs[i, :cnt[i]], ks)
        np.testing.assert_allclose(seg[i, :cnt[i]], ref, atol=1e-15, rtol=0)
        length = (ref[:, 3] - ref[:, 1]) * math.sqrt(1 + slope ** 2)
        mids = 0.5 * (ref[:, [0, 1]] + ref[:, [2, 3]])
        np.testing.assert_allclose(mom[i], [length.sum(), length @ mids[:, 0], length @ mids[:, 1]],
                                   rtol=1e-12, atol=1e-18)
