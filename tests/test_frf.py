"""Forced response: modal superposition against the direct solve, a closed form, reciprocity."""

import math

import numpy as np
import pytest

from gearsim.case.loader import load_case, loads_case
from gearsim.errors import CaseError
from gearsim.analyses.frf import GearPoint, parse_point, run_frf
from gearsim.assembly.lti import build_lti_model

from conftest import MINIMAL_PAIR, case_path

FREQS = np.linspace(20.0, 3000.0, 301)


@pytest.fixture(scope="module")
def model_I():
    return build_lti_model(load_case(case_path("paper", "assembly_I.toml")))


def test_modal_superposition_equals_direct_solve(model_I):
    """With all modes kept and the damping matrix that has exactly those modal ratios, the two
    methods are the same linear algebra: agreement to 1e-8 relative (round-off)."""
    a = GearPoint("gear1", 0.08, 0.3, 0.0, "t")
    b = GearPoint("gear2", 0.05, 2.0, 0.002, "t")
    for resp, load in ((a, a), (b, a)):
        hm = run_frf(model_I, resp, load, FREQS, 0.03, "modal").receptance
        hd = run_frf(model_I, resp, load, FREQS, 0.03, "direct").receptance
        assert np.allclose(hm, hd, rtol=1e-8, atol=1e-8 * np.abs(hd).max())


def test_accelerance_is_minus_omega_squared_compliance(model_I):
    p = GearPoint("gear1", 0.08, 0.0, 0.0, "r")
    r = run_frf(model_I, p, p, FREQS, 0.02)
    assert np.allclose(r.accelerance, -(2 * np.pi * FREQS) ** 2 * r.receptance, rtol=1e-14)
    assert np.allclose(r.mobility, 1j * 2 * np.pi * FREQS * r.receptance, rtol=1e-14)


def test_reciprocity(model_I):
    """Maxwell–Betti: H_PQ = H_QP for a symmetric system."""
    p = GearPoint("gear1", 0.07, 0.5, 0.0, "t")
    q = GearPoint("gear2", 0.06, 1.5, 0.0, "r")
    assert np.allclose(run_frf(model_I, p, q, FREQS).receptance,
                       run_frf(model_I, q, p, FREQS).receptance, rtol=1e-12)


def test_single_gear_lateral_closed_form():
    """A rigid gear on a lateral spring, force at its centre along x: H = 1 / (k - w^2 m +
    2 i zeta w_n w m) with w_n = sqrt(k/m). Tolerance 1e-10 (round-off)."""
    text = MINIMAL_PAIR.split("[[meshes]]")[0]
    model = build_lti_model(loads_case(text))
    m = model.bodies[0].mass
    k = 9.43e6
    wn = math.sqrt(k / m)
    # a point on the hub centre line (r = ri, theta = 0, along x) moves with Rx only... but
    # theta_z adds r*thz in y, not x: the x response at theta = 0 is Rx - z*thy; z = 0.
    p = GearPoint("pinion", 0.01998, 0.0, 0.0, "x")
    H = run_frf(model, p, p, FREQS, 0.05).receptance
    w = 2 * np.pi * FREQS
    expected = 1.0 / (k - w**2 * m + 2j * 0.05 * wn * w * m)
    assert np.allclose(H, expected, rtol=1e-10)


def test_point_parsing_errors():
    case = load_case(case_path("paper", "assembly_I.toml"))
    assert parse_point("gear1:80,30", case).angle == pytest.approx(math.radians(30))
    assert parse_point("gear2:0.08 m,0.5 rad,1mm:r", case).z == pytest.approx(1e-3)
    for bad, frag in (("gearX:80,0", "not a gear"), ("gear1:80", "R,THETA"),
                      ("gear1:200,0", "must lie on the blank"), ("gear1:80,0:w", "direction"),
                      ("gear1", "must look like"), ("gear1:80kg,0", "wrong unit")):
        with pytest.raises(CaseError, match=frag):
            parse_point(bad, case)


def test_cli_writes_csv_and_plot(tmp_path, capsys):
    from gearsim.cli import main
    meas = tmp_path / "meas.csv"
    meas.write_text("frequency_hz,accelerance\n100,1e-3\n200,2e-3\n300,1e-3\n")
    out = tmp_path / "o"
    assert main(["frf", case_path("paper", "assembly_I.toml"), "--from", "gear1:80,0:t",
                 "--to", "gear2:80,180:t", "--points", "200", "--out", str(out),
                 "--measured", str(meas)]) == 0
    assert (out / "frf.csv").stat().st_size > 1000 and (out / "frf.png").stat().st_size > 1000
    rows = (out / "frf.csv").read_text().splitlines()
    assert len(rows) == 201 and rows[0].startswith("frequency_hz")
