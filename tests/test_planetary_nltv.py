"""The nonlinear (contact-loss) HB sweep of a planetary set with the carrier-frame terms.

cases/planetary/three_planet.toml, 2 % modal damping, 50 N m, 14 elastic modes (the balanced
torque of equally spaced planets loads only the rotational modes, the 9th and 12th elastic
ones: fewer modes would carry no load), H = 10. Where every contact stays engaged the dead-zone
springs are linear, so the NLTV continuation must give the LTV sweep's steady state with the
same terms; with ``n_time = samples`` the AFT sees the sampled mesh stiffness exactly as the LTV
operator does, so the two harmonic balances solve one linear system and differ only by the
continuation's corrector tolerance (here 1e-11 of the forcing in the residual): the comparison
is to 1e-8 of the fundamental, measured 6e-10 (with tol = 1e-8, the default, 2e-8).
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest

import gearsim
from gearsim.analyses.hb_sweep.model import (FrameTermsHBProblem, SweepSettings,
                                             build_speed_model)
from gearsim.analyses.hb_sweep.solve import (ltv_sweep, nltv_branch, residual_scale_of,
                                             start_solution)

ROOT = Path(__file__).resolve().parents[1]
RPM = math.pi / 30
KW = dict(modes=14, harmonics=10, torque=50.0, check_raise=0, samples=64, stability="none")


def _model(frame=True):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = gearsim.load(ROOT / "cases" / "planetary" / "three_planet.toml").with_damping(0.02)
    return m if frame else m.with_changes({"planetary[0].carrier_frame_terms": False})


def _coefficients(points):
    return [np.asarray(p.metrics["coefficients"]) for p in points]


def test_nltv_sweep_with_frame_terms_equals_the_ltv_sweep_where_contact_is_kept():
    """NLTV branch 2300..2700 rpm with the frame terms = LTV sweep with them at the branch's
    speeds, every mesh, to 1e-8 of the fundamental (module docstring); every contact engaged
    (min DTE >= mean - peak-to-peak > 0); the terms change the response by far more (> 1e-3 of
    the fundamental; measured 0.52 near the 2380 rpm resonance, which they shift)."""
    case = _model().case
    smn = build_speed_model(case, SweepSettings(nonlinear=True, n_time=64, tol=1e-11, **KW))
    assert smn.frame_terms and smn.info["carrier_frame_terms"] == "per speed"
    pts = list(nltv_branch(smn, 2300 * RPM, 2700 * RPM, 5))
    assert len(pts) >= 5 and pts[-1].speed >= 2700 * RPM
    speeds = np.array([p.speed for p in pts])
    lin = list(ltv_sweep(build_speed_model(case, SweepSettings(**KW)), speeds))
    off = list(ltv_sweep(build_speed_model(_model(False).case, SweepSettings(**KW)), speeds))
    effect = 0.0
    for p, A, B, C in zip(pts, _coefficients(pts), _coefficients(lin), _coefficients(off)):
        fund = np.abs(B[:, 1]).max()
        assert np.abs(A - B).max() <= 1e-8 * fund, p.speed / RPM
        assert np.all(p.metrics["ptp"] < p.metrics["mean"])          # contact kept
        effect = max(effect, np.abs(B - C).max() / fund)
    assert effect > 1e-3


def test_frame_terms_problem_derivative_in_omega_is_exact():
    """FrameTermsHBProblem's dR/d omega (analytic operator part + the frame part by the exact
    central difference of a quadratic) equals a central difference of the whole residual with
    a small step (truncation ~ (h / omega)^2 = 1e-8) to 1e-6; without the frame part it would
    not (the check can fail)."""
    from solvers.hb import HarmonicBasis
    smn = build_speed_model(_model().case, SweepSettings(nonlinear=True, n_time=64, **KW))
    basis = HarmonicBasis(smn.system.n, 10, 1, smn.aft_samples())
    w = float(smn.omega(2400 * RPM))
    z = start_solution(smn, basis, w)
    prob = FrameTermsHBProblem(smn, basis, residual_scale_of(smn))
    _r, _J, rp = prob(z, w)
    h = 1e-4 * w
    fd = (prob(z, w + h, jac=False)[0] - prob(z, w - h, jac=False)[0]) / (2 * h)
    err = np.linalg.norm(rp - fd) / np.linalg.norm(fd)
    assert err < 1e-6
    from solvers.continuation import HBProblem
    plain = HBProblem(smn.at_omega, basis, residual_scale=residual_scale_of(smn))
    plain.analytic = True
    rp0 = plain(z, w)[2]
    assert np.linalg.norm(rp0 - fd) / np.linalg.norm(fd) > 1e-4
