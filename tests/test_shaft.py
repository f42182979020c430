"""Shaft–bearing stiffness against Euler–Bernoulli closed forms (Roark's formulas).

Hermite beam elements are exact for nodal point loads, so the condensed stiffness must equal
the closed forms to round-off: tolerance 1e-9 relative.
"""

import math

import numpy as np
import pytest

from gearsim.case.spec import Bearing, Material, ShaftSpec
from gearsim.elements.shafts import section_properties, shaft_stiffness

STEEL = Material("steel", 201e9, 7800.0, 0.28)
D = 0.01998
L = 0.2
EI = STEEL.youngs_modulus * section_properties(D)["second_moment"]
EA = STEEL.youngs_modulus * section_properties(D)["area"]
GJ = STEEL.shear_modulus * section_properties(D)["polar_moment"]
RIG = "rigid"


def shaft(positions, bearings, length=L, support="custom"):
    return ShaftSpec("s", tuple(f"g{i}" for i in range(len(positions))), tuple(positions), None,
                     length, D, 0.0, STEEL, tuple(bearings), support)


def pinned(z, axial=0.0, torsional=0.0, radial=RIG):
    return Bearing(z, radial, 0.0, axial, torsional)


def effective_lateral(K, dof=0, slope=4):
    """Lateral stiffness with the slope free (condense the tilt DOF)."""
    return K[dof, dof] - K[dof, slope] ** 2 / K[slope, slope]


def test_simply_supported_midspan_is_48EI_L3_and_12EI_L():
    """Paper's shaft (CASES.md §4.1): 48EI/L^3 = 9.43e6 N/m, 12EI/L = 9.43e4 N m/rad,
    uncoupled at mid-span; axial 2EA/L with thrust on one bearing of a mid-span gear."""
    K = shaft_stiffness(shaft([L / 2], [pinned(0.0, axial=RIG), pinned(L)]))
    assert K[0, 0] == pytest.approx(48 * EI / L**3, rel=1e-9)
    assert K[1, 1] == pytest.approx(48 * EI / L**3, rel=1e-9)
    assert K[3, 3] == pytest.approx(12 * EI / L, rel=1e-9)
    assert K[4, 4] == pytest.approx(12 * EI / L, rel=1e-9)
    assert K[2, 2] == pytest.approx(2 * EA / L, rel=1e-9)
    assert K[0, 0] == pytest.approx(9.434e6, rel=1e-3)
    assert abs(K[0, 4]) < 1e-6 * K[0, 0] and K[5, 5] == 0.0


@pytest.mark.parametrize("a", [0.03, 0.07, 0.12])
def test_simply_supported_off_centre(a):
    """Deflection under P at a: P a^2 b^2 / (3 E I L), so the free-slope stiffness is
    3 E I L / (a^2 b^2)."""
    b = L - a
    K = shaft_stiffness(shaft([a], [pinned(0.0), pinned(L)]))
    assert effective_lateral(K) == pytest.approx(3 * EI * L / (a**2 * b**2), rel=1e-9)
    # y-z plane: same value, with thx = -duy/dz
    assert effective_lateral(K, 1, 3) == pytest.approx(3 * EI * L / (a**2 * b**2), rel=1e-9)


def test_cantilever_tip():
    """Tip stiffness matrix [[12EI/L^3, 6EI/L^2], [6EI/L^2, 4EI/L]] (sign per convention);
    slope free gives 3EI/L^3."""
    K = shaft_stiffness(shaft([L], [Bearing(0.0, RIG, RIG, RIG, 0.0)], support="cantilever"))
    assert K[0, 0] == pytest.approx(12 * EI / L**3, rel=1e-9)
    assert K[4, 4] == pytest.approx(4 * EI / L, rel=1e-9)
    assert abs(K[0, 4]) == pytest.approx(6 * EI / L**2, rel=1e-9)
    assert effective_lateral(K) == pytest.approx(3 * EI / L**3, rel=1e-9)
    assert K[2, 2] == pytest.approx(EA / L, rel=1e-9)


def test_clamped_clamped_midspan():
    """Fixed–fixed beam, central load: P L^3 / (192 E I); central moment: M L / (16 E I)."""
    K = shaft_stiffness(shaft([L / 2], [Bearing(0.0, RIG, RIG, RIG, 0.0),
                                        Bearing(L, RIG, RIG, RIG, 0.0)]))
    assert K[0, 0] == pytest.approx(192 * EI / L**3, rel=1e-9)
    assert K[4, 4] == pytest.approx(16 * EI / L, rel=1e-9)
    assert K[2, 2] == pytest.approx(4 * EA / L, rel=1e-9)


def test_elastic_bearings_in_series():
    """Radial bearing springs kb at both ends of a simply supported shaft, gear at mid-span:
    1/k = L^3/(48 EI) + 1/(2 kb) (rigid-body translation of the shaft on its bearings)."""
    kb = 2.0e7
    K = shaft_stiffness(shaft([L / 2], [pinned(0.0, radial=kb), pinned(L, radial=kb)]))
    assert K[0, 0] == pytest.approx(1.0 / (L**3 / (48 * EI) + 1.0 / (2 * kb)), rel=1e-9)


def test_torsion_fixed_and_compound_coupling():
    """Torsion held at z = 0: GJ/a; two gears on a compound shaft with free torsion are
    coupled by GJ/l23 [[1, -1], [-1, 1]]."""
    a = 0.08
    K = shaft_stiffness(shaft([a], [pinned(0.0, torsional=RIG), pinned(L)]))
    assert K[5, 5] == pytest.approx(GJ / a, rel=1e-9)
    K2 = shaft_stiffness(shaft([0.1, 0.3], [pinned(0.0, axial=RIG), pinned(0.4)], length=0.4))
    kt = GJ / 0.2
    assert K2[5, 5] == pytest.approx(kt, rel=1e-9)
    assert K2[5, 11] == pytest.approx(-kt, rel=1e-9)
    assert np.allclose(K2, K2.T)
    ev = np.linalg.eigvalsh(K2)
    assert ev.min() > -1e-6 * ev.max()
    # the free torsion of the whole shaft is the only zero: rank 12 - 1
    assert np.sum(ev < 1e-9 * ev.max()) == 1


def test_hollow_section():
    p = section_properties(0.04, 0.02)
    assert p["second_moment"] == pytest.approx(math.pi * (0.04**4 - 0.02**4) / 64, rel=1e-14)
    assert p["polar_moment"] == pytest.approx(2 * p["second_moment"], rel=1e-14)
