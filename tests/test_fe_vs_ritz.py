"""Ritz holed annular plate (AnnularPlateBody, sec. 4.1) vs the shipped FE modes of the
Table 10 disk 3 (FEModesBody, sec. 4.3): two independent methods on the same plate."""

import math
import os

import numpy as np
import pytest
import scipy.linalg as sl

plate = pytest.importorskip("gearsim.elements.bodies.plate")
from gearsim.elements.bodies.fe_modes import FEModesBody  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SHIPPED = os.path.join(ROOT, "cases", "fe", "disk3_modes.npz")
HOLES = [(55.9e-3, math.radians(a), 20.0e-3) for a in (0.0, 120.0, 240.0)]


def ritz_clamped_hz(n_radial, n_circumferential):
    """Fixed-interface (hub clamped, rigid dofs held) Ritz frequencies of disk 3 [Hz]."""
    body = plate.AnnularPlateBody(89.4e-3, 19.98e-3, 6.35e-3, 201e9, 0.28, 7800.0,
                                  n_radial=n_radial, n_circumferential=n_circumferential,
                                  holes=HOLES)
    K, M = body.stiffness_matrix()[6:, 6:], body.mass_matrix()[6:, 6:]
    return np.sqrt(sl.eigh(K, M, eigvals_only=True)) / (2 * math.pi), body.n_flex


def test_ritz_holed_disk3_matches_fe_first_10_modes():
    """First 10 flexible modes of disk 3, Ritz vs FE (Argyris, converged to ~0.05 %).

    Convergence of the Ritz with (n_radial x n_circumferential) functions, max |error| over
    the 10 modes (measured): 5x8 (paper basis, 40) 70 %, 6x13 (78) 2.8 %, 8x17 (136) 1.9 %,
    10x21 (210) 1.6 %, 12x25 (300) 0.96 %. The 3-fold hole pattern couples n with n +- 3, so
    the circumferential basis must reach well past the modes' own n. Asserted: 12x25 within
    2 % for all 10 modes (the brief's tolerance, covering the Ritz's remaining truncation
    error near the free hole edges); the error falls from 8x17 to 12x25, and the Ritz
    (an upper-bound method) is not below the FE by more than the FE's own 0.1 %.
    """
    if not os.path.exists(SHIPPED):
        pytest.fail(f"{SHIPPED} missing: run scripts/make_fe_disk_modes.py")
    fe = FEModesBody.from_npz(SHIPPED).frequencies_hz[:10]
    f_mid, _ = ritz_clamped_hz(8, 17)
    f, n_fun = ritz_clamped_hz(12, 25)
    assert n_fun == 300
    err = f[:10] / fe - 1.0
    np.testing.assert_allclose(f[:10], fe, rtol=0.02)
    assert np.all(err > -1e-3)
    assert np.abs(err).max() < np.abs(f_mid[:10] / fe - 1.0).max()


def test_fe_body_case_matches_ritz_body_case():
    """The shipped cases cases/fe/disk3_on_shaft.toml (12 imported FE modes, scikit-fem) and
    disk3_plate.toml (Ritz 12 x 25) on the same shaft: the first 12 system modes agree within
    1 % (the FE model's own accuracy ~0.1 % plus the Ritz basis's ~1 %, measured above). Above
    them the FE basis has run out of modes, so they are not compared."""
    import os
    from gearsim.case.loader import load_case
    from gearsim.analyses.modal import run_modal
    from gearsim.assembly.lti import build_lti_model
    root = os.path.join(os.path.dirname(__file__), "..", "cases", "fe")
    fe = run_modal(build_lti_model(load_case(os.path.join(root, "disk3_on_shaft.toml"))), 12)
    ritz = run_modal(build_lti_model(load_case(os.path.join(root, "disk3_plate.toml"))), 12)
    assert np.allclose(fe.frequencies_hz, ritz.frequencies_hz, rtol=0.01)
    assert all("FE mode" in lab for lab in fe.labels[3:12])
