"""Forced response: modal superposition against the direct solve, a closed form, reciprocity;
the one meaning of damping; the CLI gives the API's numbers."""

import json
import math

import numpy as np
import pytest

import gearsim
from gearsim.analyses.frf import FRFResult, GearPoint, as_point, parse_point
from gearsim.errors import CaseError

from conftest import MINIMAL_PAIR, case_path

FREQS = np.linspace(20.0, 3000.0, 301)


@pytest.fixture(scope="module")
def model_I():
    return gearsim.load(case_path("paper", "assembly_I.toml"))


def test_modal_superposition_equals_direct_solve(model_I):
    """With all modes kept and the damping matrix that has exactly those modal ratios, the two
    methods are the same linear algebra: agreement to 1e-8 relative (round-off)."""
    a = GearPoint("gear1", 0.08, 0.3, 0.0, "t")
    b = GearPoint("gear2", 0.05, 2.0, 0.002, "t")
    for resp, load in ((a, a), (b, a)):
        hm = model_I.frf(resp, load, FREQS, damping=0.03, method="modal").receptance
        hd = model_I.frf(resp, load, FREQS, damping=0.03, method="direct").receptance
        assert np.allclose(hm, hd, rtol=1e-8, atol=1e-8 * np.abs(hd).max())


def test_accelerance_is_minus_omega_squared_compliance(model_I):
    p = GearPoint("gear1", 0.08, 0.0, 0.0, "r")
    r = model_I.frf(p, p, FREQS, damping=0.02)
    assert np.allclose(r.accelerance, -(2 * np.pi * FREQS) ** 2 * r.receptance, rtol=1e-14)
    assert np.allclose(r.mobility, 1j * 2 * np.pi * FREQS * r.receptance, rtol=1e-14)


def test_reciprocity(model_I):
    """Maxwell–Betti: H_PQ = H_QP for a symmetric system."""
    p = GearPoint("gear1", 0.07, 0.5, 0.0, "t")
    q = GearPoint("gear2", 0.06, 1.5, 0.0, "r")
    assert np.allclose(model_I.frf(p, q, FREQS, damping=0.02).receptance,
                       model_I.frf(q, p, FREQS, damping=0.02).receptance, rtol=1e-12)


def test_single_gear_lateral_closed_form():
    """A rigid gear on a lateral spring, force at its centre along x: H = 1 / (k - w^2 m +
    2 i zeta w_n w m) with w_n = sqrt(k/m). Tolerance 1e-10 (round-off)."""
    text = MINIMAL_PAIR.split("[[meshes]]")[0]
    model = gearsim.load(text)
    m = model.lti.bodies[0].mass
    k = 9.43e6
    wn = math.sqrt(k / m)
    # a point on the hub centre line (r = ri, theta = 0, along x) moves with Rx only... but
    # theta_z adds r*thz in y, not x: the x response at theta = 0 is Rx - z*thy; z = 0.
    p = GearPoint("pinion", 0.01998, 0.0, 0.0, "x")
    H = model.frf(p, p, FREQS, damping=0.05).receptance
    w = 2 * np.pi * FREQS
    expected = 1.0 / (k - w**2 * m + 2j * 0.05 * wn * w * m)
    assert np.allclose(H, expected, rtol=1e-10)


def test_damping_is_the_case_modal_ratio(model_I):
    """damping= replaces [damping] modal_ratio: the same FRF as the case with that ratio; with
    no damping at all the call says to give damping=."""
    p = "gear1:80mm,0deg:r"
    a = model_I.frf(p, p, FREQS, damping=0.04)
    b = model_I.with_changes({"damping.modal_ratio": 0.04}).frf(p, p, FREQS)
    np.testing.assert_array_equal(a.receptance, b.receptance)
    assert a.damping_ratio == 0.04 and a.method == "modal" and not a.mesh_damping
    with pytest.raises(CaseError, match="no damping acts.*give damping="):
        model_I.frf(p, p, FREQS)


def test_mesh_damping_selects_the_direct_solve():
    """A case with mesh damping (eq. 35): method auto solves directly with C_m; without it
    (include_mesh_damping=False) the modal superposition of the same modal ratio."""
    model = gearsim.load(case_path("spur_pair_involute.toml"))
    g0 = model.case.gears[0]
    p = {"gear": g0.name, "radius": 0.9 * g0.blank.outer_radius, "angle": 0.0,
         "direction": "t"}
    f = np.linspace(100.0, 8000.0, 200)
    damped = model.frf(p, p, f, damping=0.01)
    assert damped.method == "direct" and damped.mesh_damping
    plain = model.frf(p, p, f, damping=0.01, include_mesh_damping=False)
    assert plain.method == "modal" and not plain.mesh_damping
    band = f > 1000.0   # above the rigid-body rotation's 1/w^2: the elastic resonances
    assert np.abs(damped.receptance[band]).max() < np.abs(plain.receptance[band]).max()
    with pytest.raises(CaseError, match="not proportional to the modes"):
        model.frf(p, p, f, damping=0.01, method="modal")


def test_point_parsing_errors():
    case = gearsim.load(case_path("paper", "assembly_I.toml")).case
    assert parse_point("gear1:80,30", case).angle == pytest.approx(math.radians(30))
    assert parse_point("gear2:0.08 m,0.5 rad,1mm:r", case).z == pytest.approx(1e-3)
    assert as_point({"gear": "gear1", "radius": "80 mm", "angle": "30 deg"}, case, "load") \
        == parse_point("gear1:80,30", case)
    for bad, frag in (("gearX:80,0", "not a gear"), ("gear1:80", "R,THETA"),
                      ("gear1:200,0", "must lie on the blank"), ("gear1:80,0:w", "direction"),
                      ("gear1", "must look like"), ("gear1:80kg,0", "wrong unit")):
        with pytest.raises(CaseError, match=frag):
            parse_point(bad, case)


def test_dataset_round_trip_and_plot(model_I):
    r = model_I.frf("gear1:80,0:t", "gear2:80,180:t", "20:3000:50 Hz", damping=0.02,
                    orientation="0:60:3 deg")
    assert r.receptance.shape == (3, 50)
    back = FRFResult.from_dataset(r.to_dataset())
    np.testing.assert_array_equal(back.receptance, r.receptance)
    assert back.response == r.response and back.load == r.load
    ax = r.plot_magnitude()
    assert len(ax.lines) == 3


def test_cli_writes_csv_and_plot(tmp_path, capsys):
    from gearsim.cli import main
    meas = tmp_path / "meas.csv"
    meas.write_text("frequency_hz,accelerance\n100,1e-3\n200,2e-3\n300,1e-3\n")
    out = tmp_path / "o"
    assert main(["frf", case_path("paper", "assembly_I.toml"), "--from", "gear1:80,0:t",
                 "--to", "gear2:80,180:t", "--points", "200", "--out", str(out),
                 "--measured", str(meas), "--damping", "0.02"]) == 0
    assert (out / "frf.csv").stat().st_size > 1000 and (out / "frf.png").stat().st_size > 1000
    rows = (out / "frf.csv").read_text().splitlines()
    assert len(rows) == 201 and rows[0].startswith("frequency_hz")


def test_cli_equals_api(tmp_path, capsys, model_I):
    """gearsim frf writes the numbers of model.frf(...) (CSV to its 9 digits; peaks exact)."""
    from gearsim.cli import main
    out = tmp_path / "o"
    assert main(["frf", case_path("paper", "assembly_I.toml"), "--from", "gear1:80,0:t",
                 "--to", "gear2:80,180:t", "--range", "20:3000", "--points", "300",
                 "--damping", "0.03", "--out", str(out), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    api = model_I.frf("gear2:80,180:t", "gear1:80,0:t", "20:3000:300 Hz", damping=0.03)
    assert info["peaks_hz"] == api.peaks_hz() and info["damping_ratio"] == 0.03
    rows = np.loadtxt(out / "frf.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(rows[:, 1], api.receptance.real, rtol=1e-8, atol=1e-20)
    np.testing.assert_allclose(rows[:, 4], np.abs(api.accelerance), rtol=1e-8)


def test_cli_says_to_give_damping(tmp_path, capsys):
    from gearsim.cli import main
    assert main(["frf", case_path("paper", "assembly_I.toml"), "--from", "gear1:80,0",
                 "--to", "gear1:80,0", "--points", "20", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "give --damping" in err and "damping=" not in err
