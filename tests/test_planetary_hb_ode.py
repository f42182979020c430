"""DTE by harmonic balance and by time integration agree on a planetary set (issue 14).

cases/planetary/three_planet.toml without the carrier-frame terms (first test; the second has
them, added per speed by the sweep), lowest 14 elastic modes (with equally spaced planets the
balanced torque loads only the rotational modes, the 9th and 12th: fewer modes carry no load), 2 % modal damping, 2500 rpm of
the sun: the per-mesh DTE harmonics of the HB sweep (H = 20, converged to 1e-14 against H = 40) equal those of CVODE
integrated to steady state (solvers.steady_state, rtol 1e-10, section tolerance 1e-7) to 1e-6
(the issue's target): the mean relative to itself, harmonics 1..8 relative to the fundamental.
Measured: means 1.7e-9, harmonics 3.2e-7 (the section tolerance bounds the ODE side); with the
frame terms means 1.9e-9, harmonics 3.9e-7, and the terms change the harmonics by 0.26 of the
fundamental. Mean DTE 0.29 um (sun-planet) and 1.11 um (ring-planet) at 50 N m.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np

import gearsim
from conftest import need_cvode
from gearsim.analyses.hb_sweep.model import SweepSettings, build_speed_model
from gearsim.analyses.hb_sweep.solve import ltv_sweep

ROOT = Path(__file__).resolve().parents[1]
RPM = math.pi / 30


def test_hb_equals_cvode_per_mesh_on_a_planetary_set():
    need_cvode()
    from solvers.steady_state import steady_state
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = gearsim.load(ROOT / "cases" / "planetary" / "three_planet.toml").with_changes(
            {"planetary[0].carrier_frame_terms": False}).with_damping(0.02)
    sm = build_speed_model(model.case, SweepSettings(modes=14, harmonics=20, stability="none",
                                                     check_raise=0, torque=50.0))
    speed = 2500.0 * RPM
    coeffs = next(iter(ltv_sweep(sm, np.array([speed])))).metrics["coefficients"]
    ss = steady_state(sm.at(speed), backend="cvode", rtol=1e-10, tol=1e-7, max_periods=2000)
    dynamic = []
    for k, mesh in enumerate(m.name for m in model.case.meshes):
        Y = ss.harmonics(f"dte:{mesh}", 8)[8:, 0]
        X = np.asarray(coeffs[k])[:9]
        assert abs(X[0] - Y[0]) <= 1e-6 * abs(Y[0]), mesh
        assert np.max(np.abs(X[1:] - Y[1:])) <= 1e-6 * abs(Y[1]), mesh
        assert abs(Y[0]) > 1e-7, mesh       # a loaded mesh (micrometres), not round-off
        dynamic.append(abs(Y[1]) / abs(Y[0]))
    assert max(dynamic) > 0.05              # a real dynamic response at some mesh


def test_hb_equals_cvode_with_the_carrier_frame_terms():
    """The same comparison with ``carrier_frame_terms`` on: the sweep adds ``w G_frame`` to the
    damping and ``-w^2 M_frame`` to the stiffness at each speed, projected on its modes. The
    time-domain side is built independently at that speed: the full periodic model plus the
    frame terms in physical coordinates, projected on the same modes without symmetrising
    (``G_frame`` is skew), integrated by CVODE to steady state; HB and ODE agree to 1e-6 as
    above. The terms change the DTE by far more than that (a test that can fail), and the
    sweep's Floquet multipliers with them are those of the independently built system."""
    need_cvode()
    import dataclasses
    from gearsim.assembly.periodic import build_periodic_system
    from gearsim.analyses.hb_sweep.model import project
    from solvers.floquet import MagnusMonodromy, multipliers
    from solvers.steady_state import steady_state
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = gearsim.load(ROOT / "cases" / "planetary" / "three_planet.toml").with_damping(0.02)
    settings = SweepSettings(modes=14, harmonics=20, stability="monodromy", stability_modes=14,
                             check_raise=0, torque=50.0)
    sm = build_speed_model(model.case, settings)
    assert sm.frame_terms and sm.info["carrier_frame_terms"] == "per speed"
    speed = 2500.0 * RPM
    point = next(iter(ltv_sweep(sm, np.array([speed]))))
    coeffs = np.asarray(point.metrics["coefficients"])
    sm0 = build_speed_model(model.with_changes({"planetary[0].carrier_frame_terms": False}).case,
                            settings)
    c0 = np.asarray(next(iter(ltv_sweep(sm0, np.array([speed])))).metrics["coefficients"])
    lti = model.lti
    full = build_periodic_system(lti, speed=speed, torque=50.0, frame_terms=False,
                                 samples=settings.samples)
    full = dataclasses.replace(full, C=full.C + speed * lti.G_frame,
                               K_samples=full.K_samples - speed ** 2 * lti.M_frame[None])
    Phi = sm.Phi
    red = dataclasses.replace(project(full, Phi), C=Phi.T @ full.C @ Phi)
    ss = steady_state(red, backend="cvode", rtol=1e-10, tol=1e-7, max_periods=2000)
    effect = 0.0
    for k, mesh in enumerate(m.name for m in model.case.meshes):
        Y = ss.harmonics(f"dte:{mesh}", 8)[8:, 0]
        X = coeffs[k][:9]
        assert abs(X[0] - Y[0]) <= 1e-6 * abs(Y[0]), mesh
        assert np.max(np.abs(X[1:] - Y[1:])) <= 1e-6 * abs(Y[1]), mesh
        assert abs(Y[0]) > 1e-7, mesh       # a loaded mesh (micrometres), not round-off
        effect = max(effect, np.max(np.abs(c0[k][:9] - X)) / abs(Y[1]))
    assert effect > 1e-3                    # the frame terms matter here (measured 0.26)
    hom = dataclasses.replace(red, F_samples=np.zeros_like(red.F_samples))
    ref = multipliers(MagnusMonodromy(hom)(red.omega), 2 * np.pi / red.omega).multipliers
    np.testing.assert_allclose(np.sort(np.abs(point.multipliers)), np.sort(np.abs(ref)),
                               rtol=1e-8)
