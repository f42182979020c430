"""Orientation study (paper §9, Figs 21–22): LTI modes at mesh positions theta*.

Body-fixed shapes meet the fixed mesh at other points as the gears turn. An axisymmetric plate
gear looks the same from every angle; a gear with three holes repeats every 120 deg; and, as the
paper found for assembly IV, only the holed gear's modes move.
"""

import numpy as np
import pytest

import gearsim

from conftest import case_path


def complete_basis(name, n_circumferential=9):
    """The paper case with an odd number of circumferential functions, so every harmonic has
    its cos/sin partner (with the paper's 8 the lone sin 4 beta breaks rotation invariance)."""
    model = gearsim.load(case_path("paper", f"{name}.toml"))
    return model.with_changes({f"gears[{i}].body.n_circumferential": n_circumferential
                               for i in range(len(model.case.gears))})


@pytest.fixture(scope="module")
def holed():
    return complete_basis("assembly_IV")


def test_axisymmetric_gears_do_not_move():
    """Assembly II (no holes): frequencies independent of theta* to 1e-9 relative (round-off)."""
    model = complete_basis("assembly_II")
    study = model.orientation_study(np.radians([0.0, 17.0, 55.0, 101.0]), n_modes=20)
    f = study.frequencies_hz
    assert np.allclose(f, f[0], rtol=1e-9, atol=1e-6)


def test_holed_gear_period_is_the_hole_pattern(holed):
    """Three holes at 120 deg: f(theta*) = f(theta* + 120 deg), and the modes do move in between
    (by more than 0.5 Hz somewhere). Tolerance 1e-7: the plate's angular quadrature grid is not
    itself 120-degree symmetric; its matrices are converged to ~1e-11 (docs/plate.md), which the
    eigenvalues amplify to ~1e-9."""
    th = np.radians([10.0, 130.0, 250.0, 40.0])
    f = holed.orientation_study(th, n_modes=20).frequencies_hz
    assert np.allclose(f[0], f[1], rtol=1e-7) and np.allclose(f[0], f[2], rtol=1e-7)
    assert np.abs(f[3] - f[0]).max() > 0.5


def test_only_the_holed_gears_modes_move(holed):
    """Modes whose kinetic energy sits mostly (> 90 %) in the holed gear 1 move with theta*,
    those mostly in the undrilled gear 2 stay put to within 0.1 %."""
    from gearsim.analyses.modal import energy_shares, lti_modes
    th = np.radians(np.arange(0.0, 61.0, 10.0))
    study = holed.orientation_study(th, n_modes=20)
    modes = lti_modes(holed.lti, 20)
    share1 = np.array([energy_shares(holed.lti, modes.shapes[:, k], modes.omega[k])["gears"][0]
                       for k in range(20)])
    spread = study.spread_hz() / np.maximum(study.frequencies_hz.mean(axis=0), 1.0)
    gear2_modes = (share1 < 0.1) & (modes.omega > 0)
    gear1_plate = (share1 > 0.9) & (modes.frequencies_hz > 1100)
    assert gear2_modes.sum() >= 3 and gear1_plate.sum() >= 2
    assert spread[gear2_modes].max() < 1e-3
    assert spread[gear1_plate].max() > 1e-3


def test_even_basis_warns():
    model = gearsim.load(case_path("paper", "assembly_II.toml"))
    with pytest.warns(UserWarning, match="not rotation-invariant"):
        model.orientation_study([0.0, 0.1], n_modes=4)


def test_cli_equals_api(capsys):
    """gearsim modal --orientation --json gives model.orientation_study's numbers exactly."""
    import json
    from gearsim.cli import main
    path = case_path("paper", "assembly_IV.toml")
    with pytest.warns(UserWarning):
        assert main(["modal", path, "--orientation", "0:60:30deg", "--modes", "8",
                     "--json"]) == 0
        api = gearsim.load(path).orientation_study("0:60:3 deg", n_modes=8)
    out = json.loads(capsys.readouterr().out)
    np.testing.assert_array_equal(np.array(out["frequencies_hz"]), api.frequencies_hz)
    ds = api.to_dataset()
    assert ds["natural_frequency"].dims == ("orientation", "mode")
    assert ds["orientation"].attrs["units"] == "rad"
