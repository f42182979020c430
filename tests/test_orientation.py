"""Orientation study (paper §9, Figs 21–22): LTI modes at mesh positions theta*.

Body-fixed shapes meet the fixed mesh at other points as the gears turn. An axisymmetric plate
gear looks the same from every angle; a gear with three holes repeats every 120 deg; and, as the
paper found for assembly IV, only the holed gear's modes move.
"""

from dataclasses import replace

import numpy as np
import pytest

from gearsim.case.loader import load_case
from gearsim.assembly.lti import build_lti_model
from gearsim.analyses.studies import orientation_study

from conftest import case_path


def complete_basis(name, n_circumferential=9):
    """The paper case with an odd number of circumferential functions, so every harmonic has
    its cos/sin partner (with the paper's 8 the lone sin 4 beta breaks rotation invariance)."""
    case = load_case(case_path("paper", f"{name}.toml"))
    gears = tuple(replace(g, body=replace(g.body, n_circumferential=n_circumferential))
                  for g in case.gears)
    return build_lti_model(replace(case, gears=gears))


@pytest.fixture(scope="module")
def holed():
    return complete_basis("assembly_IV")


def test_axisymmetric_gears_do_not_move():
    """Assembly II (no holes): frequencies independent of theta* to 1e-9 relative (round-off)."""
    model = complete_basis("assembly_II")
    study = orientation_study(model, np.radians([0.0, 17.0, 55.0, 101.0]), n_modes=20)
    f = study.frequencies_hz
    assert np.allclose(f, f[0], rtol=1e-9, atol=1e-6)


def test_holed_gear_period_is_the_hole_pattern(holed):
    """Three holes at 120 deg: f(theta*) = f(theta* + 120 deg), and the modes do move in between
    (by more than 0.5 Hz somewhere). Tolerance 1e-7: the plate's angular quadrature grid is not
    itself 120-degree symmetric; its matrices are converged to ~1e-11 (docs/plate.md), which the
    eigenvalues amplify to ~1e-9."""
    th = np.radians([10.0, 130.0, 250.0, 40.0])
    f = orientation_study(holed, th, n_modes=20).frequencies_hz
    assert np.allclose(f[0], f[1], rtol=1e-7) and np.allclose(f[0], f[2], rtol=1e-7)
    assert np.abs(f[3] - f[0]).max() > 0.5


def test_only_the_holed_gears_modes_move(holed):
    """Modes whose kinetic energy sits mostly (> 90 %) in the holed gear 1 move with theta*,
    those mostly in the undrilled gear 2 stay put to within 0.1 %."""
    from gearsim.analyses.modal import energy_shares, lti_modes
    th = np.radians(np.arange(0.0, 61.0, 10.0))
    study = orientation_study(holed, th, n_modes=20)
    modes = lti_modes(holed, 20)
    share1 = np.array([energy_shares(holed, modes.shapes[:, k], modes.omega[k])["gears"][0]
                       for k in range(20)])
    spread = study.spread_hz() / np.maximum(study.frequencies_hz.mean(axis=0), 1.0)
    gear2_modes = (share1 < 0.1) & (modes.omega > 0)
    gear1_plate = (share1 > 0.9) & (modes.frequencies_hz > 1100)
    assert gear2_modes.sum() >= 3 and gear1_plate.sum() >= 2
    assert spread[gear2_modes].max() < 1e-3
    assert spread[gear1_plate].max() > 1e-3


def test_even_basis_warns():
    model = build_lti_model(load_case(case_path("paper", "assembly_II.toml")))
    with pytest.warns(UserWarning, match="not rotation-invariant"):
        orientation_study(model, [0.0, 0.1], n_modes=4)
