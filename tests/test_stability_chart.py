"""The parametric stability chart (gearsim.analyses.stability, gearsim stability).

Case: a rigid spur pair (12 coordinates) with a time-varying line mesh (40/60 teeth, contact
ratio 1.6: the one/two-pair rectangular stiffness) and proportional mesh damping (damping_ratio
0.02); stiff tilt and axial supports, so the lowest elastic modes are the lateral-torsional ones
2..6, with the mesh mode 6 at 6631 Hz. References: the LTI natural frequencies (the conditions
f_mesh = 2 f_i / k, (f_i + f_j) / k), the first-order perturbation estimate of each region
(gearsim.analyses.perturbation, itself checked against Floquet and Mathieu in
test_perturbation.py), the
type of the dominant Floquet multiplier (-1 for an odd-order primary region, +1 for an even
one, e^{i w_i T} for a sum combination), and the serial executor for the parallel one.
"""

from __future__ import annotations

import json
import math
import os

import numpy as np
import pytest

import gearsim
from gearsim.analyses.modal import run_modal
from gearsim.analyses.stability import VARIATION, StabilityChart
from gearsim.cli import main
from gearsim.errors import CaseError

RIGID_LTV = '''
[case]
name = "rigid spur pair, LTV line mesh"

[materials.steel]
youngs_modulus = "201 GPa"
density = "7800 kg/m^3"
poisson_ratio = 0.28

[[gears]]
name = "pinion"
pressure_angle = "20 deg"
blank = { outer_radius = "40 mm", inner_radius = "10 mm", thickness = "20 mm" }

[[gears]]
name = "wheel"
pressure_angle = "20 deg"
blank = { outer_radius = "60 mm", inner_radius = "10 mm", thickness = "20 mm" }

[[shafts]]
gears = ["pinion"]
lateral_stiffness = "5e8 N/m"
tilt_stiffness = "1e9 N*m/rad"
axial_stiffness = "1e12 N/m"

[[shafts]]
gears = ["wheel"]
lateral_stiffness = "5e8 N/m"
tilt_stiffness = "1e9 N*m/rad"
axial_stiffness = "1e12 N/m"

[[meshes]]
gears = ["pinion", "wheel"]
stiffness_per_length = "14 N/(mm*um)"
contact_length = "20 mm"
teeth = [40, 60]
contact_ratio = 1.6
damping_ratio = 0.02

[operating]
speed = "3000 rpm"
input_gear = "pinion"
'''
TEETH = 40
RPM = 2 * math.pi / 60.0             # rad/s per rpm
SPEED_PER_HZ = 2 * math.pi / TEETH   # input rad/s per Hz of mesh frequency


@pytest.fixture(scope="module")
def rigid_case_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("stab") / "rigid.toml"
    path.write_text(RIGID_LTV)
    return str(path)


@pytest.fixture(scope="module")
def lti(rigid_case_file):
    """LTI frequencies [Hz] by mode number (gearsim modal numbering)."""
    f = run_modal(gearsim.load(rigid_case_file).lti).frequencies_hz
    return {k + 1: float(x) for k, x in enumerate(f)}


def _chart(path, speed, vary, out=None, **kw):
    """The chart through the public API (``vary``: ``{name: range}`` or None)."""
    return gearsim.load(path).stability(speed, vary, modes=5,
                                        out=None if out is None else str(out), **kw)


@pytest.fixture(scope="module")
def variation_chart(rigid_case_file, tmp_path_factory):
    """14000..26000 rpm (41) x stiffness variation 0..0.6 (7): around 2 f6 / 1."""
    out = tmp_path_factory.mktemp("chart") / "var.nc"
    return _chart(rigid_case_file, "14000:26000:41rpm", {VARIATION: "0:0.6:7"}, out)


def _region(chart, condition):
    found = [r for r in chart.regions if r.condition == condition]
    assert found, f"no region {condition}; regions: {[r.condition for r in chart.regions]}"
    return found[0]


def test_primary_region_of_the_mesh_mode_sits_at_twice_its_frequency(variation_chart, lti):
    """The region labelled 2f6/1 is the primary one of mode 6 (the mesh mode), order 1: its
    predicted speed is 2 pi x 2 f6 / 40 rad/s from the LTI frequency (to 1e-9), the sampled region
    contains it, and its dominant multiplier is real negative (period doubling: argument pi to
    1e-6)."""
    r = _region(variation_chart, "2f6/1")
    assert (r.kind, r.modes, r.order) == ("primary", (6, 6), 1)
    assert "mesh" in variation_chart.mode_labels[6]
    speed = 2 * lti[6] * SPEED_PER_HZ
    assert r.predicted_speed == pytest.approx(speed, rel=1e-9)
    assert r.speed_range[0] <= speed <= r.speed_range[1]
    ds = variation_chart.dataset
    sel = ds.sel({VARIATION: 0.6, "speed": speed}, method="nearest")
    assert float(sel["max_multiplier"]) > 1.01
    assert abs(float(sel["multiplier_angle"]) - math.pi) <= 1e-6


def test_region_width_matches_the_first_order_estimate(variation_chart):
    """At s = 0.6 the unstable speeds of 2f6/1 sampled every 300 rpm lie between the damped
    first-order edges: each sampled edge is within one grid step (300 rpm) plus 3 % of the
    width of the first-order edge (first order is exact to O(s); at s = 0.6 its width error is
    1.1 % against Floquet edges, test_perturbation.py)."""
    ch = variation_chart
    row = int(np.argmin(np.abs(ch.parameters - 0.6)))
    (e, _), = [(e, w) for e, w in ch.estimates[row] if e.name == "2f6/1"]
    lo, hi = (b * ch.speed_per_hz for b in e.boundaries_hz(0.6))
    cols = np.flatnonzero(ch.unstable[row])
    cols = cols[np.abs(ch.speeds[cols] - 0.5 * (lo + hi)) < hi - lo]
    a, b = ch.speeds[cols.min()], ch.speeds[cols.max()]
    step, tol = 300.0 * RPM, 0.03 * (hi - lo)
    assert a - step - tol <= lo <= a + tol
    assert b - tol <= hi <= b + step + tol


def test_no_region_opens_below_the_damping_threshold(variation_chart):
    """Every point with s below the smallest first-order threshold of the conditions in range
    (0.21, (f4+f6)/1) is stable, and every region starts at or above its own condition's
    threshold (less 2 %: the exact threshold of 2f6/1 is 0.35 % above the estimate)."""
    ch = variation_chart
    rows = [e for row in ch.estimates for e, _ in row]
    s_min = min(e.threshold for e in rows)
    assert 0.15 < s_min < 0.3
    assert not ch.unstable[ch.parameters < s_min].any()
    thr = {e.name: e.threshold for e in rows}
    assert ch.regions
    for r in ch.regions:
        assert r.parameter_range[0] >= 0.98 * thr[r.condition]


def test_combination_region_is_labelled_with_both_modes(variation_chart, lti):
    """(f4 + f6)/1: a sum combination of modes 4 and 6, predicted at 2 pi (f4 + f6)/40 rad/s, and
    its dominant multiplier has the argument w4 T of mode 4's response over one mesh period
    (folded to [0, pi]) within 0.15 rad (the detuning and the O(s) frequency shift move it)."""
    r = _region(variation_chart, "(f4+f6)/1")
    assert (r.kind, r.modes, r.order) == ("sum", (4, 6), 1)
    assert r.predicted_speed == pytest.approx((lti[4] + lti[6]) * SPEED_PER_HZ, rel=1e-9)
    assert r.speed_range[0] - 300 * RPM <= r.predicted_speed <= r.speed_range[1] + 300 * RPM
    ds = variation_chart.dataset.sel({VARIATION: 0.6, "speed": r.predicted_speed},
                                     method="nearest")
    f_base = float(ds["base_frequency"])
    a = (2 * math.pi * lti[4] / f_base) % (2 * math.pi)
    assert abs(float(ds["multiplier_angle"]) - min(a, 2 * math.pi - a)) <= 0.15


def test_damping_axis_shrinks_the_second_order_region(rigid_case_file, tmp_path, lti):
    """Case field as parameter (meshes[0].damping_ratio = 0, 0.01, 0.03 at s = 1) around
    2 f6 / 2: undamped, the region labelled 2f6/2 (primary, order 2, mode 6) contains 60 f6/40
    rpm and its multiplier there is real positive (argument 0 to 1e-6: an even-order primary
    region); damping shrinks it (within 400 rpm of 60 f6/40: no more unstable speeds on a
    heavier-damped row, fewer on the heaviest, and a smaller peak max|mu| on every one). The
    neighbouring region is 2f4/1 (primary of mode 4, order 1). (First order alone would close
    2f6/2 at zeta = 0.0212; it stays open at 0.03 through the second-order feed of harmonic 1,
    docs/stability.md.)"""
    ch = _chart(rigid_case_file, "9500:10400:19rpm", {"meshes[0].damping_ratio": "0,0.01,0.03"},
                tmp_path / "zeta.nc")
    r = _region(ch, "2f6/2")
    assert (r.kind, r.modes, r.order) == ("primary", (6, 6), 2)
    speed = lti[6] * SPEED_PER_HZ
    assert r.parameter_range[0] == 0.0 and r.speed_range[0] <= speed <= r.speed_range[1]
    sel = ch.dataset.sel({"meshes[0].damping_ratio": 0.0, "speed": speed}, method="nearest")
    assert abs(float(sel["multiplier_angle"])) <= 1e-6
    near = np.abs(ch.speeds - speed) <= 400 * RPM
    counts = ch.unstable[:, near].sum(axis=1)
    peaks = ch.margin[:, near].max(axis=1)
    assert np.all(np.diff(counts) <= 0) and counts[-1] < counts[0]
    assert np.all(np.diff(peaks) < 0)
    other = _region(ch, "2f4/1")
    assert (other.kind, other.modes, other.order) == ("primary", (4, 4), 1)
    thr = [[e for e, _ in row if e.name == "2f6/2"][0].threshold for row in ch.estimates]
    assert thr[0] == 0.0 < thr[1] < thr[2]         # first order: thresholds grow with damping


def test_magnus_monodromy_agrees_with_gauss_legendre(rigid_case_file):
    """The default monodromy (sixth-order Magnus) against 8th-order Gauss-Legendre with
    ``h w <= 0.15`` (``method="gauss"``, the method before; itself checked against Hill and
    DOP853 in test_floquet.py) across the primary region of the mesh mode and its edges:
    ``max |mu|`` within 1e-7 relative (a tenth of the chart's ``tol = 1e-6``, so no point
    changes side of the boundary by the method) and the same unstable points and regions."""
    spec = ("18500:21500:9rpm", {VARIATION: "0.15,0.3,0.6"})
    g = _chart(rigid_case_file, *spec, method="gauss")
    m = _chart(rigid_case_file, *spec)
    assert m.dataset.attrs["monodromy_method"] == "magnus"
    assert g.unstable.any() and not g.unstable.all()
    np.testing.assert_allclose(m.margin, g.margin, rtol=1e-7, atol=0)
    assert np.array_equal(m.unstable, g.unstable)
    assert [(r.condition, r.speed_range, r.parameter_range) for r in m.regions] == \
        [(r.condition, r.speed_range, r.parameter_range) for r in g.regions]


def test_parallel_equals_serial_and_resume(rigid_case_file, tmp_path):
    """Two local worker processes give the same max|mu| as the serial executor bit for bit (same
    code, one BLAS thread everywhere); a finished result resumed is returned unchanged (no point
    recomputed)."""
    spec = ("19000:21000:5rpm", {VARIATION: "0.3,0.6"})
    a = _chart(rigid_case_file, *spec, tmp_path / "s.nc", executor="serial")
    b = _chart(rigid_case_file, *spec, tmp_path / "p.nc", executor="local", workers=2)
    assert np.array_equal(a.margin, b.margin)
    assert np.array_equal(a.dataset["multiplier_angle"].values,
                          b.dataset["multiplier_angle"].values)
    assert [r.to_dict() for r in a.regions] == [r.to_dict() for r in b.regions]
    c = _chart(rigid_case_file, *spec, tmp_path / "s.nc", executor="serial", resume=True)
    assert c.computed == 0 and np.array_equal(a.margin, c.margin)


def test_cli_json_lists_the_regions_as_the_api_does(rigid_case_file, tmp_path, capsys):
    """`gearsim stability CASE --speed ... --vary ... --json` is model.stability(...): the same
    summary (grid, modal basis, regions: speed range, parameter range, label) exactly, the
    plot written (< 300 kB), and the result file opens as the same chart."""
    out = tmp_path / "cli.nc"
    png = tmp_path / "cli.png"
    rc = main(["stability", rigid_case_file, "--speed", "18500:21500:11rpm", "--vary",
               f"{VARIATION}=0.4:0.6:3", "--modes", "5", "--executor", "serial", "--out",
               str(out), "--plot", str(png), "--json"])
    assert rc == 0
    d = json.loads(capsys.readouterr().out)
    assert d["parameter"] == VARIATION
    assert d["modal_basis"]["modes"] == [2, 3, 4, 5, 6]
    regions = d["regions"]
    assert [r["condition"] for r in regions] == ["2f6/1"]
    r = regions[0]
    assert set(r) >= {"speed_range", "parameter_range", "label", "kind", "modes", "order"}
    assert r["parameter_range"] == [0.4, 0.6] and r["speed_range"][0] < r["speed_range"][1]
    assert os.path.getsize(png) < 300_000
    lib = _chart(rigid_case_file, "18500:21500:11rpm", {VARIATION: "0.4:0.6:3"})
    api = lib.summary()
    d.pop("plot")
    assert d.pop("result") == str(out) and api.pop("result") is None
    assert d == json.loads(json.dumps(api))
    back = gearsim.open_result(str(out))
    assert isinstance(back, StabilityChart)
    assert np.array_equal(back.margin, lib.margin)
    assert [g.to_dict() for g in back.regions] == [g.to_dict() for g in lib.regions]


def test_case_field_axis_in_si_and_plot_on_given_axes(rigid_case_file):
    """A quantity field as the axis (meshes[0].stiffness_per_length in N/(mm*um)) is stored in
    SI (N/m^2) and gives, at the case's own value, the chart of the case itself bit for bit; so
    does damping.modal_ratio = 0 (the [damping] table the case leaves out is created), and 1 %
    modal damping lowers max|mu|; plot_chart draws on the axes it is given and returns them."""
    from matplotlib.figure import Figure
    ch = _chart(rigid_case_file, "19000:21000:3rpm",
                {"meshes[0].stiffness_per_length": "13,14 N/(mm*um)"})
    assert ch.parameter_unit == "N/m^2"
    assert np.allclose(ch.parameters, [13e9, 14e9], rtol=1e-15)
    own = _chart(rigid_case_file, "19000:21000:3rpm", None)
    assert np.array_equal(ch.margin[1], own.margin[0])
    # a field of an optional table the case leaves out ([damping]): created, 0 = the case
    zeta = _chart(rigid_case_file, "19000:21000:3rpm", {"damping.modal_ratio": [0.0, 0.01]})
    assert np.array_equal(zeta.margin[0], own.margin[0]) and zeta.margin[1].max() < own.margin.max()
    ax = Figure().add_subplot()
    assert ch.plot_chart(ax=ax) is ax


@pytest.mark.parametrize("args, needle", [
    (["--speed", "0:1000rpm"], "--speed = '0 rpm': must be positive"),
    (["--speed", "100:1000m"], "wrong unit for a speed"),
    (["--speed", "100:1000rpm", "--vary", f"{VARIATION}=-1:1"], "must be >= 0"),
    (["--speed", "100:1000rpm", "--vary", f"{VARIATION}=0:1mm"], "without a unit"),
    (["--speed", "100:1000rpm", "--vary", "meshes[0].contact_ratio=0.5:1.5:3"],
     "meshes[0].contact_ratio = 0.5"),
    (["--speed", "100:1000rpm", "--modes", "0"], "--modes = 0: a whole number from 1"),
])
def test_bad_input_is_one_line_exit_2(rigid_case_file, args, needle, capsys, tmp_path):
    """Bad speeds, units, variation factors, case values and options: exit 2, one line naming
    the option or field and the value."""
    rc = main(["stability", rigid_case_file, "--executor", "serial",
               "--out", str(tmp_path / "x.nc")] + args)
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and needle in err[0], err


def test_library_messages_name_arguments_not_flags(rigid_case_file):
    """The API names its arguments (speed, vary, modes), never a command-line flag."""
    model = gearsim.load(rigid_case_file)
    for kw, needle in [(dict(speed="0:1000 rpm"), "speed = "),
                       (dict(speed="100:1000 rpm", vary={VARIATION: "-1:1"}), "vary["),
                       (dict(speed="100:1000 rpm", modes=0), "modes = 0"),
                       (dict(speed="100:1000 rpm", method="hill"), "method = 'hill'")]:
        with pytest.raises(CaseError) as exc:
            model.stability(**kw)
        assert needle in str(exc.value) and "--" not in str(exc.value)


def test_case_without_a_mesh_cycle_is_refused(tmp_path):
    """A line mesh without tooth counts has no mesh cycle: refused naming the fields to give."""
    path = tmp_path / "lti.toml"
    path.write_text(RIGID_LTV.replace("teeth = [40, 60]\ncontact_ratio = 1.6\n", ""))
    with pytest.raises(CaseError, match="teeth"):
        _chart(str(path), "1000:2000:3rpm", None)


def test_cli_method_flag_is_the_api_method(rigid_case_file, tmp_path, capsys):
    """`gearsim stability ... --method gauss` is model.stability(..., method="gauss"): the same
    multipliers bit for bit and the method recorded in the result file; the default (Magnus)
    agrees with Gauss-Legendre to the 1e-8 the two integrators are validated to (tests of
    solvers.floquet), so a flag that did not reach the API could not pass both checks."""
    out = tmp_path / "g.nc"
    rc = main(["stability", rigid_case_file, "--speed", "19000:21000:3rpm", "--modes", "5",
               "--executor", "serial", "--method", "gauss", "--out", str(out), "--json"])
    assert rc == 0
    capsys.readouterr()
    back = gearsim.open_result(str(out))
    assert back.dataset.attrs["monodromy_method"] == "gauss"
    lib = _chart(rigid_case_file, "19000:21000:3rpm", None, method="gauss")
    assert np.array_equal(back.margin, lib.margin)
    magnus = _chart(rigid_case_file, "19000:21000:3rpm", None)
    assert np.allclose(magnus.margin, lib.margin, atol=1e-8, rtol=0)
    with pytest.raises(SystemExit) as info:      # argparse: usage line and one error line
        main(["stability", rigid_case_file, "--speed", "19000:21000:3rpm", "--method", "euler"])
    assert info.value.code == 2 and "--method" in capsys.readouterr().err
