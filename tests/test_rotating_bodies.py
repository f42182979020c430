"""Rotating flexible bodies under a stationary mesh (gearsim.assembly.rotation, §3.3, §9, eq. 16).

References: symmetry (an axisymmetric body's frozen frequencies cannot depend on its rotation;
three equal holes at 120 deg repeat every 120 deg), the closed-form pseudo-force of a toy body
with two shape functions cos(n b) e_r, sin(n b) e_r under a spur line mesh, and the vanishing of
the rotation terms for rigid bodies.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from gearsim.case.loader import loads_case
from gearsim.assembly.lti import build_lti_model
from gearsim.assembly.periodic import build_periodic_system
from gearsim.assembly.rotation import (frozen_frequencies, pseudo_force, pseudo_force_matrix,
                                   rotating_mesh_stiffness, rotation_period)
from gearsim.elements.mesh.time_varying import TimeVaryingMesh

from test_tv_mesh import spur_case

PAIR = """
[materials.steel]
youngs_modulus = "201 GPa"
density = "7800 kg/m^3"
poisson_ratio = 0.28

[[gears]]
name = "gear1"
helix_angle = "20 deg"
hand = "right"
pressure_angle = "0 deg"
blank = {{ outer_radius = "89.4 mm", inner_radius = "19.98 mm", thickness = "6.25 mm"{holes} }}
body = {{ model = "plate", n_radial = 3, n_circumferential = 9 }}

[[gears]]
name = "gear2"
helix_angle = "20 deg"
hand = "left"
pressure_angle = "0 deg"
blank = {{ outer_radius = "80 mm", inner_radius = "19.98 mm", thickness = "6.25 mm" }}

[[shafts]]
gears = ["gear1"]
lateral_stiffness = "9.43e6 N/m"
tilt_stiffness = "9.43e4 N*m/rad"
axial_stiffness = "6.3e8 N/m"

[[shafts]]
gears = ["gear2"]
lateral_stiffness = "9.43e6 N/m"
tilt_stiffness = "9.43e4 N*m/rad"
axial_stiffness = "6.3e8 N/m"

[[meshes]]
gears = ["gear1", "gear2"]
stiffness_per_length = "1.0 GN/m^2"
contact_length = "6.25 mm"
location = "outer_radius"
"""

HOLES = (', holes = [{ radial_position = "55.9 mm", angle = "10 deg", radius = "20 mm" }, '
         '{ radial_position = "55.9 mm", angle = "130 deg", radius = "20 mm" }, '
         '{ radial_position = "55.9 mm", angle = "250 deg", radius = "20 mm" }]')


def turned(model, phi):
    """Frozen frequencies with gear 1 turned by phi (gear 2 held)."""
    return frozen_frequencies(model, [phi, 0.0])


def test_axisymmetric_plate_frequencies_do_not_depend_on_rotation():
    """Plate gear without holes: turning it under the mesh only rotates its modal coordinates,
    so every frozen frequency is the same at any angle: 1e-9 relative (rounding of the eigen
    solve). This needs a basis of complete cos/sin pairs: n_circumferential = 9 (orders 0..4);
    an even count such as the paper's 8 ends on a lone sin(4 b) and is not rotation-invariant
    (about 1e-3 here). rotation_period says 0 (axisymmetric)."""
    model = build_lti_model(loads_case(PAIR.format(holes="")))
    assert rotation_period(model.case.gears[0]) == 0.0
    f0 = turned(model, 0.0)
    el = f0 > 1.0
    for phi in np.radians([7.0, 33.0, 90.0, 161.0, 300.0]):
        np.testing.assert_allclose(turned(model, phi)[el], f0[el], rtol=1e-9)


def test_holed_plate_frequencies_repeat_with_the_hole_pattern():
    """Three equal holes at 120 deg: the frozen frequencies against the rotation angle repeat
    every 120 deg (1e-9 relative: the plate's hole quadrature is the same rule turned with each
    hole) and do vary within the period (some elastic mode moves by more than 1e-4 of its
    value over 0..120 deg; measured a few per cent). rotation_period says 2 pi / 3."""
    model = build_lti_model(loads_case(PAIR.format(holes=HOLES)))
    assert rotation_period(model.case.gears[0]) == pytest.approx(2 * math.pi / 3, rel=1e-12)
    phis = np.radians(np.arange(0.0, 120.0, 15.0))
    f = np.array([turned(model, p) for p in phis])
    g = np.array([turned(model, p + 2 * math.pi / 3) for p in phis])
    el = f[0] > 1.0
    np.testing.assert_allclose(g[:, el], f[:, el], rtol=1e-9)
    spread = np.ptp(f[:, el], axis=0) / f[0, el]
    assert spread.max() > 1e-4


class TwoWaveBody:
    """A toy flexible body: two shape functions cos(n b) e_r and sin(n b) e_r (radial, in-plane)
    in body polar coordinates; nothing else (mass and stiffness unused here)."""

    def __init__(self, n):
        self.n = n
        self.n_flex = 2

    @property
    def n_dof(self):
        return 8

    def shape(self, points):
        b = np.arctan2(points[:, 1], points[:, 0])
        er = np.stack([np.cos(b), np.sin(b), np.zeros_like(b)], axis=-1)
        return np.stack([np.cos(self.n * b)[:, None] * er, np.sin(self.n * b)[:, None] * er],
                        axis=-1)


def test_pseudo_force_closed_form_for_a_two_wave_body():
    """Spur line mesh (20 deg, k Gamma = 1e9 x 6.25e-3 N/m) on a toy body with shapes
    cos(n b) e_r, sin(n b) e_r (n = 3): the contact at global angle 0 meets body angle -phi with
    phi = s_d theta*, and p . e_r = sin(20 deg), so the flexible block of K_m is
    k Gamma sin^2(20) [c^2, c s; c s, s^2] with c = cos(3 phi), s = -sin(3 phi), and Q* is its
    difference from phi = 0 (1e-12). The rigid block of Q* vanishes (rigid rows do not turn),
    Q* is periodic with 2 pi / 3 of the body rotation, and pseudo_force is Q* q (1e-12)."""
    text = PAIR.format(holes="").replace('pressure_angle = "0 deg"', 'pressure_angle = "20 deg"')
    text = text.replace('helix_angle = "20 deg"', 'helix_angle = "0 deg"')
    case = loads_case(text.replace('body = { model = "plate", n_radial = 3, n_circumferential = 9 }', ""))
    base = build_lti_model(case)
    bodies = [TwoWaveBody(3), base.bodies[1]]
    offsets = np.array([0, 8, 14])
    model = SimpleNamespace(centres=base.centres, bodies=bodies, orientations=np.zeros(2),
                            gear_dofs=lambda i: np.arange(offsets[i], offsets[i + 1]))
    tvm = TimeVaryingMesh(case, case.meshes[0], base.centres)
    th = np.array([0.0, 0.1, 0.37, 1.3])
    Q = pseudo_force_matrix(model, tvm, th)
    kG = 1e9 * 6.25e-3 * math.sin(math.radians(20)) ** 2
    for t, Qt in zip(th, Q):
        c, s = math.cos(3 * t), -math.sin(3 * t)
        expect = kG * (np.array([[c * c, c * s], [c * s, s * s]]) - np.array([[1, 0], [0, 0]]))
        np.testing.assert_allclose(Qt[6:8, 6:8], expect, rtol=0, atol=1e-12 * kG)
        assert np.abs(Qt[:6, :6]).max() <= 1e-12 * kG and np.abs(Qt[8:, 8:]).max() <= 1e-12 * kG
    Q2 = pseudo_force_matrix(model, tvm, th + 2 * math.pi / 3)
    np.testing.assert_allclose(Q2, Q, rtol=0, atol=1e-9 * kG)
    q = np.random.default_rng(1).normal(size=14)
    np.testing.assert_allclose(pseudo_force(model, tvm, th, q), Q @ q, rtol=0, atol=1e-12 * kG)


def test_rotation_terms_in_the_periodic_system():
    """Rigid bodies: switching 'rotation' on changes nothing (1e-12; Q* = 0). A flexible plate
    wheel (40 teeth) in an involute spur pair: the base period becomes one wheel revolution
    (40 mesh cycles) and each K(tau) mesh block equals rotating_mesh_stiffness at that
    theta* (1e-9: the same rows, assembled by the periodic sampler); without 'rotation' the
    same case keeps the mesh period."""
    rigid = build_lti_model(spur_case())
    a = build_periodic_system(rigid, samples=8, include=("stiffness_variation",))
    b = build_periodic_system(rigid, samples=8, include=("stiffness_variation", "rotation"))
    np.testing.assert_allclose(b.K_samples, a.K_samples, rtol=0, atol=1e-12 * np.abs(a.K_samples).max())
    assert b.info["mesh_harmonics"] == {"mesh1": 1}
    case = spur_case(beta="15 deg", body2="plate", ro2="66 mm")   # helical: p_z couples w
    model = build_lti_model(case)
    ps = build_periodic_system(model, samples=4, include=("stiffness_variation", "rotation"))
    assert ps.info["mesh_harmonics"] == {"mesh1": 40}
    assert build_periodic_system(model, samples=4).info["mesh_harmonics"] == {"mesh1": 1}
    tvm = TimeVaryingMesh(case, case.meshes[0], model.centres)
    th = ps.info["theta"]["mesh1"]
    pick = [0, 7, 61, 159]
    Kr = rotating_mesh_stiffness(model, tvm, th[pick], rotation_terms=True)
    base = model.K_ff + model.K_sb
    for k, Kt in zip(pick, Kr):
        np.testing.assert_allclose(ps.K_samples[k] - base, Kt, rtol=0, atol=1e-9 * np.abs(Kt).max())
    fixed = rotating_mesh_stiffness(model, tvm, th[pick], rotation_terms=False)
    assert np.abs(Kr[2] - fixed[2]).max() > 1e-6 * np.abs(fixed[2]).max()
