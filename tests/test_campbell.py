"""Campbell diagram (gearsim.analyses.campbell, gearsim campbell).

References: analytic crossing speeds n = 60 f_i / (k c) of constant mode lines with order lines
(mesh: c = z1 |r1|, shaft: c = |r_g|); the travelling-wave splitting f_b +- n f_g of an isolated
rotating disk pair (Tobias & Arnold 1957) for plate modes that neither the spur mesh nor the
hub couples; the rotating mesh stiffness of gearsim.assembly.rotation (shapes evaluated at the
turned body angle: a different code path) for the stationary-frame transform; a constructed
two-mode system with an exact crossing (uncoupled) and a veering (coupled).
"""

from __future__ import annotations

import json
import math
import os

import numpy as np
import pytest

import gearsim
from gearsim.analyses.campbell import (CampbellDiagram, mac, pair_rotation, rotation_generator,
                                       speed_modes, track_modes)
from gearsim.case.loader import loads_case
from gearsim.cli import main
from gearsim.errors import CaseError
from gearsim.analyses.modal import run_modal
from gearsim.assembly.lti import build_lti_model
from gearsim.assembly.rotation import body_angles, rotating_mesh_stiffness
from gearsim.elements.mesh.time_varying import TimeVaryingMesh

from conftest import case_path
from test_stability_chart import RIGID_LTV

SPUR_PLATES = RIGID_LTV.replace(
    'blank = { outer_radius = "40 mm", inner_radius = "10 mm", thickness = "20 mm" }',
    'blank = { outer_radius = "40 mm", inner_radius = "10 mm", thickness = "3 mm" }\n'
    'body = { model = "plate", n_radial = 2, n_circumferential = 7 }').replace(
    'blank = { outer_radius = "60 mm", inner_radius = "10 mm", thickness = "20 mm" }',
    'blank = { outer_radius = "60 mm", inner_radius = "10 mm", thickness = "3 mm" }\n'
    'body = { model = "plate", n_radial = 2, n_circumferential = 7 }').replace(
    'contact_length = "20 mm"', 'contact_length = "3 mm"')


RPM = 2 * math.pi / 60.0        # rad/s per rpm


@pytest.fixture(scope="module")
def rigid():
    return gearsim.load(RIGID_LTV)


@pytest.fixture(scope="module")
def plate():
    return gearsim.load(SPUR_PLATES)


@pytest.fixture(scope="module")
def rigid_model(rigid):
    return rigid.lti


@pytest.fixture(scope="module")
def plate_model(plate):
    return plate.lti


def _helical_small(n_circ=5):
    text = open(case_path("paper", "assembly_III_ltv.toml")).read().split("[reference]")[0]
    return loads_case(text.replace("n_radial = 5, n_circumferential = 8",
                                   f"n_radial = 2, n_circumferential = {n_circ}"))


def test_crossing_speeds_are_analytic_for_constant_frequencies(rigid, rigid_model):
    """Rigid pair (40/60 teeth), 0..30000 rpm: every crossing of the constant mode lines with
    the mesh lines f = k 40 Omega / 2 pi and the shaft lines f = k Omega / 2 pi (pinion) and
    k (2/3) Omega / 2 pi (wheel) is at Omega = 2 pi f_i / (k c) to 1e-9 relative, and no other
    crossing is reported."""
    d = rigid.campbell("0:30000:61 rpm", orders=(1, 2, 3))
    f = run_modal(rigid_model).frequencies_hz
    expected = set()
    for mode in d.mode_numbers:
        for c, kind in ((40.0, "mesh"), (1.0, "shaft"), (40.0 / 60.0, "shaft")):
            for k in (1, 2, 3):
                n = 2 * math.pi * f[mode - 1] / (k * c)
                if n <= d.speed[-1]:
                    expected.add((int(mode), kind, k, n))
    got = {(c.mode, c.line.kind, c.line.order, c.speed) for c in d.crossings}
    assert len(got) == len(expected) == len(d.crossings) > 0
    for m, kind, k, n in expected:
        match = [g for g in got if g[:3] == (m, kind, k) and abs(g[3] / n - 1) <= 1e-9]
        assert len(match) == 1, (m, kind, k, n)
    for c in d.crossings:
        assert c.frequency_hz == pytest.approx(f[c.mode - 1], rel=1e-9)


def test_rotation_terms_leave_rigid_gears_unchanged(rigid, rigid_model):
    """Rigid bodies have no flexible pairs (W = 0): the diagram with rotation terms equals the
    LTI one exactly (frequencies, crossings)."""
    sp = np.linspace(0, 30000, 31) * RPM
    a = rigid.campbell(sp)
    b = rigid.campbell(sp, rotation_terms=True)
    assert not np.any(rotation_generator(rigid_model))
    assert np.array_equal(a.frequencies_hz, b.frequencies_hz)
    assert [c.to_dict() for c in a.crossings] == [c.to_dict() for c in b.crossings]
    assert np.ptp(a.frequencies_hz, axis=0).max() == 0.0


def test_stationary_frame_transform_makes_the_rotating_mesh_constant():
    """Helical assembly III bodies (plates, n_radial 2, n_circumferential 5): with q = T p the
    rotating mesh stiffness of gearsim.assembly.rotation (shapes at the turned body angle) becomes
    the fixed one, T^T K_m^rot(theta) T = K_m^fixed(theta), to 1e-12 of its size, while K_m^rot
    itself differs from K_m^fixed by O(1); K_ff is invariant under T (1e-12)."""
    case = _helical_small()
    model = build_lti_model(case)
    tvm = TimeVaryingMesh(case, case.meshes[0], model.centres, None, "midpoint")
    th = np.array([0.013, 0.4, 1.7])
    Kr = rotating_mesh_stiffness(model, tvm, th, True)
    Kf = rotating_mesh_stiffness(model, tvm, th, False)
    turn = body_angles(model, tvm, th, True) - body_angles(model, tvm, th, False)
    dofs = np.concatenate([model.gear_dofs(0), model.gear_dofs(1)])
    for t in range(th.size):
        T = pair_rotation(model, turn[t])[np.ix_(dofs, dofs)]
        scale = np.abs(Kf[t]).max()
        assert np.abs(T.T @ Kr[t] @ T - Kf[t]).max() <= 1e-12 * scale
        if t > 0:
            assert np.abs(Kr[t] - Kf[t]).max() >= 0.1 * scale
    T = pair_rotation(model, [0.3, -0.7])
    assert np.abs(T.T @ model.K_ff @ T - model.K_ff).max() <= 1e-12 * np.abs(model.K_ff).max()


def _plate_modes(model, label):
    res = run_modal(model)
    return [float(f) for f, lab in zip(res.frequencies_hz, res.labels) if lab == label]


@pytest.mark.parametrize("label, n, gear", [("plate (0,2) pinion", 2, 0),
                                            ("plate (0,3) wheel", 3, 1)])
def test_isolated_disk_waves_split_by_n_times_shaft_speed(plate_model, label, n, gear):
    """Spur mesh and Kirchhoff plates: the n >= 2 plate modes couple with nothing (the mesh
    normal has no axial part; Fourier orthogonality to the hub), so with rotation terms each
    degenerate pair f_b splits into the forward and backward waves |f_b +- n f_g| (f_g = |r_g|
    n_rpm / 60, r = 1 for the pinion, 40/60 for the wheel) to 1e-9 relative."""
    f_b = _plate_modes(plate_model, label)
    assert len(f_b) == 2 and f_b[0] == pytest.approx(f_b[1], rel=1e-9)
    rate = (1.0, 40.0 / 60.0)[gear]
    W0 = rotation_generator(plate_model)
    for rpm in (3000.0, 12000.0):
        f, _ = speed_modes(plate_model, rpm * RPM, W0)
        for target in (f_b[0] + n * rate * rpm / 60, abs(f_b[0] - n * rate * rpm / 60)):
            assert np.min(np.abs(f / target - 1)) <= 1e-9


def test_mac_tracking_keeps_identity_through_a_true_crossing(plate, plate_model):
    """The forward wave of (0,2) pinion (f02 + 2 n/60) rises into the backward wave of (0,3)
    pinion (f03 - 3 n/60): uncoupled, a true crossing at n = 60 (f03 - f02)/5. The tracked lines
    stay on their analytic lines through it (1e-9 relative at every speed), where sorting by
    frequency would swap them."""
    f02 = _plate_modes(plate_model, "plate (0,2) pinion")[0]
    f03 = _plate_modes(plate_model, "plate (0,3) pinion")[0]
    n_x = 60 * (f03 - f02) / 5
    sp = np.linspace(0.1 * n_x, 1.6 * n_x, 31)
    n_track = int(np.sum(run_modal(plate_model).frequencies_hz <= 1.05 * f03)) - 1
    d = plate.campbell(sp * RPM, n_modes=n_track, rotation_terms=True, orders=(1,))
    fwd = f02 + 2 * sp / 60
    bwd = f03 - 3 * sp / 60
    cols = []
    for line in (fwd, bwd):
        err = np.abs(d.frequencies_hz / line[:, None] - 1).max(axis=0)
        assert err.min() <= 1e-9
        cols.append(int(np.argmin(err)))
    a, b = d.frequencies_hz[:, cols[0]], d.frequencies_hz[:, cols[1]]
    assert (a[0] < b[0]) and (a[-1] > b[-1])          # they cross; identity kept
    assert d.mac_min[:, cols].min() >= 0.8


def _two_mode(eps):
    def solve(p):
        K = np.array([[1.0 + p, eps], [eps, 2.0 - p]])
        lam, V = np.linalg.eigh(K)
        return np.sqrt(lam) / (2 * math.pi), V.astype(complex)
    return solve


def test_mac_tracking_through_crossing_and_veering_of_a_constructed_pair():
    """K(p) = [[1 + p, e], [e, 2 - p]], M = I, p = 0..1 (40 steps). e = 0: the branches cross
    at p = 1/2 and each tracked mode keeps its shape and its line sqrt(1 + p), sqrt(2 - p) /
    (2 pi) exactly. e = 0.02 (veering): the tracked lines do not cross, the step is refined so
    that consecutive MACs stay >= 0.8, and the shapes exchange (mode 1 ends as coordinate 2:
    MAC with e2 >= 0.99)."""
    p = np.linspace(0.0, 1.0, 40)
    f, worst, shapes = track_modes(_two_mode(0.0), p, 2)
    assert np.allclose(f[:, 0], np.sqrt(1 + p) / (2 * math.pi), rtol=1e-14)
    assert np.allclose(f[:, 1], np.sqrt(2 - p) / (2 * math.pi), rtol=1e-14)
    assert worst.min() >= 1 - 1e-12
    f, worst, shapes = track_modes(_two_mode(0.02), p, 2)
    assert np.all(f[:, 0] < f[:, 1])
    assert worst.min() >= 0.8
    e2 = np.array([[0.0], [1.0]], dtype=complex)
    assert mac(e2, shapes[0][:, :1])[0, 0] <= 0.01 and mac(e2, shapes[-1][:, :1])[0, 0] >= 0.99


def test_rotation_terms_are_refused_where_the_frame_change_is_not_exact():
    """Even n_circumferential (sin 4b without cos 4b) and holed blanks: a one-line CaseError
    naming the field."""
    with pytest.raises(CaseError, match=r"n_circumferential = 8: .*odd n_circumferential"):
        rotation_generator(build_lti_model(_helical_small(8)))
    holed = SPUR_PLATES.replace(
        'thickness = "3 mm" }\nbody = { model = "plate", n_radial = 2, n_circumferential = 7 }',
        'thickness = "3 mm", holes = [{ radial_position = "25 mm", radius = "5 mm" }] }\n'
        'body = { model = "plate", n_radial = 2, n_circumferential = 7 }', 1)
    with pytest.raises(CaseError, match=r"gears\[pinion\]\.blank\.holes"):
        rotation_generator(build_lti_model(loads_case(holed)))


def test_cli_json_and_plot_are_the_api_diagram(tmp_path, capsys):
    """`gearsim campbell CASE --speed 0:30000:31rpm --orders 1,2 --json --plot --out` is
    model.campbell("0:30000:31 rpm", orders=[1, 2]): the same summary exactly (speeds in rad/s,
    tracked modes, order lines, crossings: the analytic mesh crossing 2 pi f6 / 40 of the mesh
    mode), a PNG under 300 kB, and the saved diagram reads back equal; bad orders exit 2 with
    one line."""
    path = tmp_path / "rigid.toml"
    path.write_text(RIGID_LTV)
    png, out = tmp_path / "c.png", tmp_path / "c.nc"
    assert main(["campbell", str(path), "--speed", "0:30000:31rpm", "--orders", "1,2",
                 "--json", "--plot", str(png), "--out", str(out)]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["rotation_terms"] is False and len(d["speed_rad_s"]) == 31
    f6 = [m for m in d["modes"] if m["mode"] == 6][0]["natural_frequency_hz"][0]
    hit = [c for c in d["crossings"] if c["mode"] == 6 and c["line"] == "1x mesh mesh1"]
    assert len(hit) == 1 and hit[0]["speed_rad_s"] == pytest.approx(2 * math.pi * f6 / 40,
                                                                     rel=1e-9)
    assert {ln["label"] for ln in d["order_lines"]} >= {"1x mesh mesh1", "2x shaft pinion"}
    assert os.path.getsize(png) < 300_000
    api = gearsim.load(str(path)).campbell("0:30000:31 rpm", orders=[1, 2])
    d.pop("plot")
    assert d == json.loads(json.dumps(api.summary()))
    back = gearsim.open_result(str(out))
    assert isinstance(back, CampbellDiagram) and back.summary() == api.summary()
    assert main(["campbell", str(path), "--speed", "0:100rpm", "--orders", "0,1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--orders 0,1" in err[0]


def test_plot_draws_on_given_axes_and_messages_name_arguments(rigid):
    """plot(ax=) draws on the given axes and returns them; bad arguments raise one CaseError
    naming the argument (speed, orders, n_modes, mac_min), never a command-line flag."""
    from matplotlib.figure import Figure
    ax = Figure().add_subplot()
    assert rigid.campbell("0:3000:3 rpm", n_modes=2).plot(ax=ax) is ax
    for kw, needle in [(dict(speed="100 rpm"), "speed = "),
                       (dict(speed="0:100 rpm", orders=(0, 1)), "orders = "),
                       (dict(speed="0:100 rpm", n_modes=0), "n_modes = 0"),
                       (dict(speed="0:100 rpm", mac_min=1.5), "mac_min = 1.5")]:
        with pytest.raises(CaseError) as exc:
            rigid.campbell(**kw)
        assert needle in str(exc.value) and "--" not in str(exc.value)
