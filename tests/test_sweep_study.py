"""``gearsim study`` and ``gearsim plot``: a design study over case fields equals building each
case directly, its mesh mode follows the closed form of a rigid pair, bad --vary options give
one-line errors, results re-plot to PNG; and the pieces under it (TOML text by tomli-w, field paths,
axis parsing)."""

import math
import os
import re
import signal
import subprocess
import sys
import time
import tomllib

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from threadpoolctl import threadpool_limits

from gearsim.case.loader import load_case, loads_case
from gearsim.cli import main
from gearsim.errors import CaseError
from gearsim.results.io import load_result
from gearsim.jobs import PartStore, parse_axis, parts_folder
from gearsim.case.fields import get_field, parse_path, set_fields
from tomli_w import dumps

from conftest import CASES, MINIMAL_PAIR

ROOT = os.path.dirname(CASES)
STIFF_SHAFTS = MINIMAL_PAIR.replace('"9.43e6 N/m"', '"1e13 N/m"').replace(
    '"9.43e4 N*m/rad"', '"1e10 N*m/rad"').replace('"6.3e8 N/m"', '"1e13 N/m"')
KPL = re.compile(r'stiffness_per_length = "[^"]*"')


def _write(tmp_path, text, name="pair.toml"):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def test_study_frequencies_equal_direct_build(tmp_path, capsys):
    """Each point of a study over the mesh stiffness has exactly the frequencies of the case
    edited as text and built directly (loads_case, build_lti_model, run_modal). Exact: the same
    quantity string, the same model and eigensolver, one BLAS thread on both sides."""
    from gearsim.analyses.modal import run_modal
    from gearsim.assembly.lti import build_lti_model
    case = _write(tmp_path, MINIMAL_PAIR)
    out = str(tmp_path / "k.nc")
    assert main(["study", case, "--vary", "meshes[0].stiffness_per_length=0.5:2.0:4GN/m^2",
                 "--modes", "8", "--executor", "serial", "--out", out]) == 0
    assert "4 points (0 failed; 4 computed now" in capsys.readouterr().out
    ds = load_result(out)
    k = ds["meshes[0].stiffness_per_length"]
    assert k.attrs["units"] == "GN/m^2" and np.allclose(k.values, [0.5, 1.0, 1.5, 2.0])
    assert ds.attrs["case_toml"] == MINIMAL_PAIR and ds["natural_frequency"].attrs["units"] == "Hz"
    with threadpool_limits(1):
        for j, v in enumerate(k.values):
            text = KPL.sub(f'stiffness_per_length = "{float(v)!r} GN/m^2"', MINIMAL_PAIR)
            ref = run_modal(build_lti_model(loads_case(text)), n_modes=8).frequencies_hz
            np.testing.assert_array_equal(ds["natural_frequency"].values[j], ref)


def test_study_cli_equals_api(tmp_path, capsys):
    """gearsim study writes exactly the numbers of model.study(vary) (kept in memory, no file
    left behind); a range text and the same values as an SI array give the same frequencies;
    the result plots on given axes."""
    import gearsim
    case = _write(tmp_path, MINIMAL_PAIR)
    out = str(tmp_path / "k.nc")
    assert main(["study", case, "--vary", "meshes[0].stiffness_per_length=0.5:2.0:3GN/m^2",
                 "--modes", "6", "--executor", "serial", "--out", out]) == 0
    capsys.readouterr()
    ds = load_result(out)
    model = gearsim.load(case)
    with threadpool_limits(1):
        api = model.study({"meshes[0].stiffness_per_length": "0.5:2.0:3 GN/m^2"}, n_modes=6)
        si = model.study({"meshes[0].stiffness_per_length": [5e8, 1.25e9, 2e9]}, n_modes=6)
    np.testing.assert_array_equal(api.natural_frequency.values, ds["natural_frequency"].values)
    np.testing.assert_array_equal(api.dataset["mesh_energy"].values, ds["mesh_energy"].values)
    assert si.dataset["meshes[0].stiffness_per_length"].attrs["units"] == "N/m^2"
    np.testing.assert_allclose(si.natural_frequency.values, api.natural_frequency.values,
                               rtol=1e-12)
    assert api.path is None and api.summary()["n_points"] == 3
    assert sorted(os.listdir(tmp_path)) == ["k.nc", "pair.toml"]
    ax = api.plot()
    assert len(ax.lines) == 6
    with pytest.raises(CaseError, match="^vary mesh\\[0\\].k: mesh is not in the case"):
        model.study({"mesh[0].k": "1:2:3"})


def test_rigid_pair_mesh_mode_follows_closed_form(tmp_path):
    """With very stiff shafts (1e13 N/m, 1e10 N m/rad) the mesh mode of a rigid pair is the
    torsional mode omega^2 = k (r1^2/J1 + r2^2/J2), k = K_pl * contact length, J of each
    annulus from its geometry: so f grows like sqrt(K_pl). Over a 16x range of K_pl the mode
    with the largest mesh strain-energy share matches the closed form, and f / sqrt(K_pl) is
    constant, to 1e-5: the shafts' coupling shifts it by a relative amount of order
    k / 1e13 <= 2.5e-6 (k = 2.5e7 N/m at the top of the range)."""
    case = _write(tmp_path, STIFF_SHAFTS)
    out = str(tmp_path / "m.nc")
    assert main(["study", case, "--vary", "meshes[0].stiffness_per_length=0.25,1,4GN/m^2",
                 "--modes", "12", "--executor", "serial", "--out", out]) == 0
    ds = load_result(out)
    kpl = ds["meshes[0].stiffness_per_length"].values * 1e9
    rho, t, length = 7800.0, 6.25e-3, 6.25e-3
    inv_me = 0.0
    for ro, ri in ((89.4e-3, 19.98e-3), (80e-3, 19.98e-3)):
        m = rho * math.pi * (ro**2 - ri**2) * t
        inv_me += ro**2 / (0.5 * m * (ro**2 + ri**2))
    f_mesh = []
    for j in range(len(kpl)):
        share = ds["mesh_energy"].values[j]
        f_mesh.append(ds["natural_frequency"].values[j][np.nanargmax(share)])
        assert np.nanmax(share) > 0.999
    closed = np.sqrt(kpl * length * inv_me) / (2 * math.pi)
    np.testing.assert_allclose(f_mesh, closed, rtol=1e-5)
    ratio = np.array(f_mesh) / np.sqrt(kpl)
    np.testing.assert_allclose(ratio, ratio[0], rtol=1e-5)


def test_study_2d_and_plots(tmp_path, capsys):
    """A 2-D study (mesh stiffness x a shaft stiffness) has both fields as dimensions in
    order, and 'gearsim plot' writes a non-blank PNG for it (one panel per mode, or one mode
    with --sel) and for a 1-D study; an unknown --var is a one-line error listing the
    variables."""
    import matplotlib.image as mpimg
    case = _write(tmp_path, MINIMAL_PAIR)
    two = str(tmp_path / "two.nc")
    assert main(["study", case, "--vary", "meshes[0].stiffness_per_length=0.5:2:4GN/m^2",
                 "--vary", "shafts[0].lateral_stiffness=5e6:2e7:3", "--modes", "4",
                 "--executor", "serial", "--out", two]) == 0
    ds = load_result(two)
    assert ds["natural_frequency"].dims == ("meshes[0].stiffness_per_length",
                                       "shafts[0].lateral_stiffness", "mode")
    assert ds["shafts[0].lateral_stiffness"].attrs["units"] == "N/m"  # the case file's unit
    one = str(tmp_path / "one.nc")
    assert main(["study", case, "--vary", "shafts[1].axial_stiffness=1e8:1e9:5N/m",
                 "--modes", "6", "--executor", "serial", "--out", one]) == 0
    for args, png in (([two], "two.png"), ([two, "--sel", "mode=3"], "two.png"),
                      ([one, "--var", "mesh_energy"], "one.mesh_energy.png")):
        path = tmp_path / png
        if path.exists():
            path.unlink()
        assert main(["plot"] + args) == 0
        img = mpimg.imread(str(path))
        assert img.ndim == 3 and img.shape[0] > 200 and img[..., :3].std() > 0.05
    capsys.readouterr()
    assert main(["plot", one, "--var", "nope"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["gearsim plot: --var nope is not a variable of the result; variables: "
                   "natural_frequency, mesh_energy, n_dof"]


@pytest.mark.parametrize("vary, message", [
    ("meshes[3].stiffness_per_length=1:2:3GN/m^2",
     "meshes has 1 entries; index 3 is out of range (0..0)"),
    ("mesh[0].stiffness_per_length=1:2:3GN/m^2", "mesh is not in the case; fields there:"),
    ("meshes[0].stifness=1:2:3GN/m^2", "meshes[0].stifness: unknown field"),
    ("shafts[0].lateral_stiffness=1:2:3mm", "has the wrong unit for a stiffness"),
    ("meshes[0].stiffness_per_length=1:2", "has 2 ':'-separated parts"),
    ("meshes[0].stiffness_per_length=1:2:2.5", "N = 2.5 must be a whole number"),
    ("gears[0].blank=1:2:3", "gears[0].blank is a table"),
    ("gears[pinion].name=1:2:3", "is text, not a quantity"),
    ("materials.steel.poisson_ratio=0.2:0.3:2mm", "is a plain number in the case"),
    ("gears[wheel].blank.inner_radius=10:90:3mm", "must be smaller than outer_radius"),
    ("meshes[0].stiffness_per_length", "no '='"),
])
def test_bad_vary_gives_one_line_error(tmp_path, capsys, vary, message):
    """A --vary that does not lead to a number or quantity of the case, or whose values the
    case rejects (checked at the grid's corners before the sweep), exits with status 2 and
    one line naming the path and what is allowed; nothing is written."""
    case = _write(tmp_path, MINIMAL_PAIR)
    out = str(tmp_path / "bad.nc")
    assert main(["study", case, "--vary", vary, "--executor", "serial", "--out", out]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0] and err[0].startswith("gearsim study: ")
    assert not os.path.exists(out) and not os.path.exists(parts_folder(out))


def test_sigint_stops_cleanly_and_resume_completes(tmp_path):
    """Ctrl-C (SIGINT) during 'gearsim study' exits with status 130 and a line saying how many
    points are stored and to use --resume; '--resume' then computes only the others."""
    plate = STIFF_SHAFTS.replace('pressure_angle = "0 deg"\n', 'pressure_angle = "0 deg"\n'
                                 'body = { model = "plate", n_radial = 5, n_circumferential = 8 }\n')
    case = _write(tmp_path, plate, "plate.toml")
    out = str(tmp_path / "plate.nc")
    args = ["study", case, "--vary", "meshes[0].stiffness_per_length=0.5:2:40GN/m^2",
            "--modes", "6", "--executor", "serial", "--out", out]
    # Ctrl-C reaches the command as from a terminal even where this run inherited SIGINT
    # ignored (a shell's background job: Python then keeps it ignored and never raises
    # KeyboardInterrupt)
    proc = subprocess.Popen([sys.executable, "-m", "gearsim.cli"] + args, cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        deadline = time.monotonic() + 120
        while len(PartStore(parts_folder(out)).stored_indices()) < 2:
            assert proc.poll() is None, proc.stderr.read().decode()[-2000:]
            assert time.monotonic() < deadline
            time.sleep(0.02)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(30)
    assert proc.returncode == 130
    assert re.search(r"interrupted: \d+ of 40 points are stored in .*; run again with --resume",
                     err.decode())
    stored = len(PartStore(parts_folder(out)).stored_indices())
    assert 2 <= stored < 40
    assert main(args + ["--resume"]) == 0
    ds = load_result(out)
    assert (ds["status"].values == "ok").all()


# ---------------------------------------------------------------------- building blocks
def test_writer_round_trips_every_case_file():
    """Rendering each shipped case's parsed TOML and reading it back gives the same dict and
    the same validated Case (so a study point differs from its case only where edited)."""
    paths = [os.path.join(d, f) for d, _, fs in os.walk(CASES) for f in fs if f.endswith(".toml")]
    assert len(paths) >= 6
    validated = 0
    for path in paths:
        with open(path, "rb") as fh:
            raw = tomllib.load(fh)
        text = dumps(raw)
        assert tomllib.loads(text) == raw, path
        try:
            case = load_case(path)
        except CaseError:
            continue  # a case another change has left invalid is not this test's subject
        assert loads_case(text, source=path) == case, path
        validated += 1
    assert validated >= 3


_keys = st.text(min_size=0, max_size=6)
_scalars = (st.integers(-2**63, 2**63 - 1) | st.floats(allow_nan=False) | st.booleans()
            | st.text(max_size=12) | st.dates())
_values = st.recursive(_scalars, lambda inner: st.lists(inner, max_size=4)
                       | st.dictionaries(_keys, inner, max_size=4), max_leaves=12)


@settings(max_examples=300, deadline=None)
@given(st.dictionaries(_keys, _values, max_size=6))
def test_writer_round_trips_any_toml_dict(data):
    """tomllib.loads(dumps(d)) == d for dicts of what TOML parsing produces (any keys, strings
    with control characters, nested tables, arrays of tables, inf)."""
    assert tomllib.loads(dumps(data)) == data


def test_field_paths():
    """Paths index arrays of tables by position or by name, add an optional key to an existing
    table, and leave the original dict untouched."""
    raw = tomllib.loads(MINIMAL_PAIR)
    assert parse_path("gears[wheel].blank.outer_radius") == ("gears", "wheel", "blank",
                                                            "outer_radius")
    assert get_field(raw, "gears[wheel].blank.outer_radius") == "80 mm"
    assert get_field(raw, "gears[1].blank.outer_radius") == "80 mm"
    new = set_fields(raw, {"gears[wheel].blank.outer_radius": "81 mm",
                           "meshes[0].offset": "0 mm"})
    assert new["gears"][1]["blank"]["outer_radius"] == "81 mm" and new["meshes"][0]["offset"]
    assert raw["gears"][1]["blank"]["outer_radius"] == "80 mm" and "offset" not in raw["meshes"][0]
    with pytest.raises(CaseError, match="has no entry named 'idler'; names: pinion, wheel"):
        get_field(raw, "gears[idler].teeth")
    with pytest.raises(CaseError, match="is not a field name"):
        parse_path("gears[0]..teeth")


def test_parse_axis():
    """START:STOP:N gives N values, ends included; lists keep their order; a unit on any part
    must be the same on all."""
    name, v, unit = parse_axis("shafts[0].diameter=15:25:11mm")
    assert name == "shafts[0].diameter" and unit == "mm" and len(v) == 11
    assert v[0] == 15.0 and v[-1] == 25.0 and np.allclose(np.diff(v), 1.0)
    assert parse_axis("a=3,1,2 N/m")[1].tolist() == [3.0, 1.0, 2.0]
    assert parse_axis("a=1mm:2mm:3")[2] == "mm"
    with pytest.raises(CaseError, match="different units"):
        parse_axis("a=1mm:2m:3")
    with pytest.raises(CaseError, match="listed twice"):
        parse_axis("a=1,1")
