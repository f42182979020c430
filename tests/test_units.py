"""Quantities at the boundary: pint strings to SI floats."""

import math

import pytest

from gearsim.case.units import to_si


@pytest.mark.parametrize("text, kind, expected", [
    ("89.4 mm", "length", 0.0894),
    ("201 GPa", "pressure", 201e9),
    ("1.0 GN/m^2", "stiffness_per_length", 1e9),
    ("20 deg", "angle", math.radians(20)),
    ("3000 rpm", "speed", 3000 * 2 * math.pi / 60),
    ("100Nm", "torque", 100.0),
    ("100 N*m", "torque", 100.0),
    ("9.43e4 N*m/rad", "rotational_stiffness", 9.43e4),
    ("7800 kg/m^3", "density", 7800.0),
    ("1e-5 s", "damping_time", 1e-5),
])
def test_to_si_converts_to_si(text, kind, expected):
    """Conversions are exact up to float round-off (1e-12 relative)."""
    assert to_si(text, kind) == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize("value, kind, fragment", [
    ("3 kg", "length", "wrong unit"),
    (5, "length", "needs a unit"),
    ("abc", "length", "cannot read"),
    ("nan mm", "length", "finite"),
    ("inf GPa", "pressure", "finite"),
    ("", "length", "empty"),
    (True, "length", "boolean"),
])
def test_to_si_rejects_with_a_reason(value, kind, fragment):
    with pytest.raises(ValueError, match=fragment):
        to_si(value, kind)
