"""Quantities at the boundary: pint strings to SI floats."""

import math

import numpy as np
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


# ----------------------------------------------------------------------- the range reader
def test_split_range_reads_every_form():
    """One reader for 'A:B:N unit', 'A:B unit' (with a default count), 'V1,V2 unit', the unit
    after the last part or on every number, exponents included."""
    from gearsim.case.units import split_range
    r = split_range("2000:20000:19 rpm", "speed")
    assert (r.numbers, r.count, r.unit, r.spaced) == ((2000.0, 20000.0), 19, "rpm", True)
    assert split_range("1:1e7 N/m", "k", n_default=4).numbers == (1.0, 1e7)
    assert split_range("1:1e7 N/m", "k", n_default=4).count == 4
    assert split_range("1mm:2mm:3", "x").unit == "mm"
    r = split_range("1e6,2.5e6 N/m", "k")
    assert (r.numbers, r.unit, r.spaced) == ((1e6, 2.5e6), "N/m", False)
    assert split_range("0.5:2.0:16GN/m^2", "k").values().tolist() == \
        np.linspace(0.5, 2.0, 16).tolist()


@pytest.mark.parametrize("text, fragment", [
    ("1:2", "give the number of points"),
    ("1:2:3:4", "has 4 ':'-separated parts"),
    ("1:2:2.5", "N = 2.5 must be a whole number"),
    ("1:2:0", "N = 0 must be between 1 and"),
    ("1mm:2m:3", "different units"),
    ("a,b", "'a' is not a number"),
])
def test_split_range_errors_name_the_argument(text, fragment):
    from gearsim.case.units import split_range
    from gearsim.errors import CaseError
    with pytest.raises(CaseError) as info:
        split_range(text, f"speed = {text!r}")
    assert str(info.value).startswith(f"speed = {text!r}: ") and fragment in str(info.value)


def test_as_si_range_and_parse_axis_share_the_reader():
    """as_si_range converts the ends to SI, then spaces them (its numbers as before);
    parse_axis gives the values in the written unit; both read the same texts."""
    from gearsim.case.units import as_si_range
    from gearsim.jobs.grid import parse_axis
    rpm = 2 * math.pi / 60
    got = as_si_range("2000:20000:19 rpm", "speed", "speed")
    np.testing.assert_array_equal(got, np.linspace(2000 * rpm, 20000 * rpm, 19))
    np.testing.assert_array_equal(as_si_range("2000:3000 rpm", "speed", "speed", n_default=3),
                                  np.linspace(2000 * rpm, 3000 * rpm, 3))
    np.testing.assert_array_equal(as_si_range("50,100 Nm", "torque", "torque"), [50.0, 100.0])
    np.testing.assert_array_equal(as_si_range("1e6,2e6 N/m", "stiffness", "k"), [1e6, 2e6])
    np.testing.assert_array_equal(as_si_range("100:300:3", "speed", "speed"), [100, 200, 300])
    np.testing.assert_allclose(as_si_range("1:2:2", "speed", "speed", default_unit="rpm"),
                               [rpm, 2 * rpm], rtol=1e-15)
    name, values, unit = parse_axis("speed=2000:20000:19 rpm")
    assert name == "speed" and unit == "rpm"
    np.testing.assert_array_equal(values, np.linspace(2000, 20000, 19))
    name, values, unit = parse_axis("speed=2000:3000rpm", n_default=3)
    assert values.tolist() == [2000.0, 2500.0, 3000.0] and unit == "rpm"
