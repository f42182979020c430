"""Every analysis runs on a planetary case and gives its per-mesh output (issue 14, item 6).

Small settings (few speeds, short run-up, explicit sample counts): these tests check the
plumbing and one physical number each, the physics of the set is in tests/test_planetary.py.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest

import gearsim

ROOT = Path(__file__).resolve().parents[1]
THREE = ROOT / "cases" / "planetary" / "three_planet.toml"
MESHES = [f"p.{c}-planet{n}" for n in (1, 2, 3) for c in ("sun", "ring")]
TORQUE = 50.0
# tangential mesh force per planet: T / (N r_b), r_b = 25 mm cos 20 deg (sun) -- the ring
# mesh carries the same force (torque balance of each planet about its pin)
MESH_FORCE = TORQUE / (3 * 0.025 * math.cos(math.radians(20.0)))


@pytest.fixture(scope="module")
def model():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = gearsim.load(THREE)
        m.lti
    return m


def _meshes(ds):
    return sorted(str(v) for v in ds.coords["mesh"].values)


def test_dte_one_per_mesh(model):
    """DTE by shooting at 1500 rpm with the carrier-frame terms: one DTE per mesh. The mean
    mesh forces of the periodic response: the sun's torque balance makes the sun meshes carry
    T / r_b together (to 1e-8: mean acceleration and damping force vanish over a period); each
    mesh carries about T / (N r_b) (1e-4: the parametric response shifts the means slightly,
    the planets' phases differ)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")        # 64 samples under-resolve the stiffness jumps
        r = model.dte("1500 rpm", f"{TORQUE} N*m", damping=0.02, samples=64)
    ds = r.to_dataset()
    assert _meshes(ds) == sorted(MESHES)
    force = dict(zip([str(m) for m in ds.coords["mesh"].values], ds["static_mesh_force"].values))
    total = sum(force[f"p.sun-planet{n}"] for n in (1, 2, 3))
    assert total == pytest.approx(3 * MESH_FORCE, rel=1e-8)
    np.testing.assert_allclose(list(force.values()), MESH_FORCE, rtol=1e-4)
    assert np.all(ds["dte_peak_to_peak"].values > 0)


def test_hb_sweep_one_per_mesh(model):
    r = model.hb_sweep("1400:1600:3 rpm", damping=0.02, torque=f"{TORQUE} N*m", modes=12,
                       progress=False)
    ds = r.to_dataset()
    assert _meshes(ds) == sorted(MESHES)
    assert ds["dte_rms"].shape == (3, 6) or ds["dte_rms"].shape == (6, 3)
    # the mesh frequency is z_s |w_s - w_c| = 25 x (1 - 25/120) x the sun speed
    f_mesh = r.summary()["meshes"]["p.sun-planet1"]["max_rms_mesh_frequency_hz"]
    speed = r.summary()["meshes"]["p.sun-planet1"]["max_rms_speed_rad_s"]
    assert f_mesh == pytest.approx(25 * (1 - 25 / 120) * speed / (2 * math.pi), rel=1e-12)


def test_runup_order_tracks_per_mesh(model):
    r = model.runup("1400 rpm", "1450 rpm", "10 ms", f"{TORQUE} N*m", damping=0.02,
                    block_periods=1, progress=False)
    ds = r.to_dataset()
    assert _meshes(ds) == sorted(MESHES)
    assert np.all(np.isfinite(ds["order_track"].values))


def test_campbell_mesh_lines_per_mesh(model):
    r = model.campbell("0:3000:4 rpm")
    ds = r.to_dataset()
    names = {str(v) for v, k in zip(ds["line_name"].values, ds["line_kind"].values)
             if str(k) == "mesh"}
    assert names == set(MESHES)


def test_frf_runs(model):
    r = model.frf("p.sun:25mm,90deg", "p.sun:25mm,90deg", "500:3000:20 Hz", damping=0.02)
    ds = r.to_dataset()
    assert np.all(np.isfinite(ds["accelerance_magnitude"].values))


def test_modal_labels_carry_the_family(model):
    r = model.modal()
    fams = {e["planetary_family"] for e in r.energy}
    assert {"rotational", "translational", "out-of-plane"} <= fams
    assert any("[translational x2]" in lab for lab in r.labels)


def test_stability_chart_has_a_labelled_region():
    """With light mesh damping (0.5 %) the set has a combination instability of two
    translational modes (carrier and ring lateral, f4 + f8 at mesh order 1); the chart labels
    the region with its modes and their family. Without the carrier-frame terms it lies near
    6500 rpm of the sun (the first-order prediction on the modes at rest: 6499 rpm); the
    Coriolis and centripetal terms, added per speed, move it to about 6610-6620 rpm (measured:
    692.2-693.2 rad/s, max |multiplier| 1.0034), where the old range is stable."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = gearsim.load(THREE).with_changes({"planetary[0].mesh_damping_ratio": 0.005})
        off = m.with_changes({"planetary[0].carrier_frame_terms": False})
        charts = {"off": off.stability("6440:6560:7 rpm", modes=12, progress=False),
                  "on": m.stability("6590:6640:6 rpm", modes=12, progress=False),
                  "on, old range": m.stability("6440:6560:7 rpm", modes=12, progress=False)}
    assert not charts["on, old range"].summary()["regions"]
    for key in ("off", "on"):
        regions = charts[key].summary()["regions"]
        assert regions, key
        assert any("translational" in reg["label"] and reg["kind"] == "sum"
                   for reg in regions), key


def test_stability_chart_point_has_the_carrier_frame_terms():
    """A chart point's reduced system at input speed w carries w G_frame and -w^2 M_frame:
    its Floquet multipliers equal those of the model built independently at that speed with
    the terms (build_periodic_system(frame_terms=True), mesh damping only, so the damping does
    not depend on the speed) projected on the same modes without symmetrising (G is skew), to
    1e-9 (round-off of two monodromy integrations of the same system)."""
    import dataclasses
    from gearsim.analyses.stability import reduced_model
    from gearsim.assembly.periodic import build_periodic_system
    from solvers.floquet import floquet_ltv
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = gearsim.load(THREE).with_changes({"planetary[0].mesh_damping_ratio": 0.005})
    proj, per = reduced_model(m, 12)
    assert proj.G_frame is not None and np.abs(proj.G_frame).max() > 0
    w = 6615.0 * math.pi / 30
    chart = floquet_ltv(proj.system(w * per, 1.0, speed=w))
    full = build_periodic_system(m.lti, speed=w, torque=0.0, samples=32, frame_terms=True,
                                 include=("stiffness_variation",))
    Phi = proj.Phi
    ref_sys = dataclasses.replace(
        full, M=Phi.T @ full.M @ Phi, C=Phi.T @ full.C @ Phi,
        K_samples=np.einsum("ia,tij,jb->tab", Phi, full.K_samples, Phi),
        F_samples=full.F_samples @ Phi, outputs={}, nonlinear=None, dof_names=None)
    ref = floquet_ltv(ref_sys)
    assert ref.max_abs > 1.0                 # unstable here with the terms (measured 1.00339)
    np.testing.assert_allclose(chart.max_abs, ref.max_abs, rtol=1e-9)
    without = floquet_ltv(proj.system(w * per, 1.0))
    assert without.max_abs < ref.max_abs - 1e-3      # the terms make it so (without: 1.0)


def test_multi_frequency_route_never_drops_the_carrier_frame_terms(model):
    """The torus (multi-frequency) model does not carry the carrier-frame terms, so with them on
    "auto" takes the single-frequency route and says why, and "multi" (sweep or sideband
    check) is refused naming the route and the way out; with the terms off "multi" runs as
    asked. A sweep that silently left the terms out would differ from every other analysis
    by up to 0.26 of the fundamental here (tests/test_planetary_hb_ode.py)."""
    from gearsim.analyses.hb_sweep.quasi import choose_route
    from gearsim.errors import CaseError
    route, why = choose_route(model.case, "auto", lti=model.lti)
    assert route == "single" and "carrier-frame terms are on" in why
    with pytest.raises(CaseError, match=r"route = 'multi'.*carrier-frame"):
        model.hb_sweep("2000:2500:2 rpm", route="multi")
    with pytest.raises(CaseError, match="carrier_frame_terms = false"):
        model.sideband_check("2500 rpm", revolutions=2)
    off = model.with_changes({"planetary[0].carrier_frame_terms": False})
    assert choose_route(off.case, "multi", lti=off.lti)[0] == "multi"
