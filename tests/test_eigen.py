"""solvers.eigen: rigid-body modes, massless coordinates (static condensation), errors."""

from dataclasses import replace

import numpy as np
import pytest

from solvers.eigen import undamped_modes
from solvers.errors import SolverError


def test_massless_node_is_condensed():
    """Ground -k1- (massless node) -k2- mass m: omega^2 = k1 k2 / ((k1 + k2) m) exactly
    (series springs); 1e-12 relative."""
    k1, k2, m = 3.0e6, 1.0e6, 2.0
    K = np.array([[k1 + k2, -k2], [-k2, k2]])
    M = np.diag([0.0, m])
    modes = undamped_modes(K, M)
    assert modes.omega.shape == (1,)
    assert modes.omega[0] ** 2 == pytest.approx(k1 * k2 / ((k1 + k2) * m), rel=1e-12)
    # the expanded shape has the static node displacement k2/(k1+k2) of the mass's
    v = modes.shapes[:, 0]
    assert v[0] / v[1] == pytest.approx(k2 / (k1 + k2), rel=1e-12)


def test_rigid_modes_are_exact_zeros():
    K = np.array([[1.0, -1.0], [-1.0, 1.0]]) * 1e7
    modes = undamped_modes(K, np.eye(2))
    assert modes.n_rigid == 1 and modes.omega[0] == 0.0
    assert modes.omega[1] == pytest.approx(np.sqrt(2e7), rel=1e-12)


def test_unstable_stiffness_is_reported():
    with pytest.raises(SolverError, match="negative eigenvalue"):
        undamped_modes(np.diag([1.0, -5.0]), np.eye(2))


def test_massless_and_unsupported_is_reported():
    with pytest.raises(SolverError, match="neither mass nor stiffness"):
        undamped_modes(np.diag([1.0, 0.0]), np.diag([1.0, 0.0]))


def test_elastic_hub_plate_tends_to_clamped():
    """A plate gear tied to its massless hub by edge springs (elastic hub; the hub-plate
    coordinates without mass are condensed): softer springs lower the plate modes, and very stiff
    springs recover the clamped hub (within 0.3 % at 10 radial functions, the remaining gap being
    the Ritz basis's, which must represent the clamped edge through the springs)."""
    from gearsim.case.loader import load_case
    from gearsim.analyses.modal import lti_modes
    from gearsim.assembly.lti import build_lti_model

    from conftest import case_path
    case = load_case(case_path("paper", "assembly_I.toml"))

    def freqs(**body):
        gears = tuple(replace(g, body=replace(g.body, n_radial=10, n_circumferential=5, **body))
                      for g in case.gears)
        return lti_modes(build_lti_model(replace(case, gears=gears)), 14).frequencies_hz

    clamped = freqs()
    stiff = freqs(hub="elastic", hub_stiffness=(1e13, 1e9))
    soft = freqs(hub="elastic", hub_stiffness=(1e9, 1e5))
    assert np.allclose(stiff, clamped, rtol=3e-3)
    assert np.all(soft[1:] <= clamped[1:] * (1 + 1e-9)) and soft[8] < 0.99 * clamped[8]
