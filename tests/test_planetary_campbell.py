"""Campbell diagram of planetary sets with the carrier-frame (gyroscopic) terms (issue 14).

Reference model: Lin & Parker (1999), "Analytical characterization of the unique properties of
planetary gear free vibration", J. Vib. Acoust. 121, eq. 1 (``M q'' + Omega G q' + (K - Omega^2
K_Omega) q = 0`` in the carrier frame, per member ``x, y, u`` / planet ``zeta, eta, u``), built
by hand in their coordinates (tests/test_planetary.py, ``lin_parker_matrices``) with the
Coriolis ``2 m J`` and centripetal ``m I`` blocks on each member's in-plane translation; the
planet's terms act on its motion relative to its pin, ``(zeta, eta - u_c)`` (the planet
bearing's centrifugal preload turns with the carrier: docs/planetary.md). The structure at
speed: Cooley & Parker (2012), "Vibration properties of high-speed planetary gears with
gyroscopic effects", J. Vib. Acoust. 134, 061014: the degenerate translational pairs split
into two (forward and backward whirl) while the rotational modes stay simple and the planet
modes keep their multiplicity N - 3.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import gearsim
from gearsim.analyses.campbell import CampbellDiagram
from gearsim.cli import main
from gearsim.errors import CaseError

from test_planetary import THREE, in_plane_share, lin_parker_matrices, raw, rigid_model

RPM = 2 * math.pi / 60


def lin_parker_gyroscopic_frequencies(lti, ps, omega_c, relative_to_pin=True):
    """In-plane frequencies [Hz] of Lin & Parker's model at carrier speed ``omega_c`` [rad/s]
    with the Coriolis and centripetal terms (module docstring), elastic ones only."""
    case = lti.case
    k_mesh = case.meshes[0].stiffness_per_length * case.meshes[0].contact_length
    sup = {}
    for s in case.shafts:
        tor = s.direct["torsional_stiffness"]
        sup[s.gears[0]] = (s.direct["lateral_stiffness"], 0.0 if tor == "rigid" else tor)
    alpha = case.gear(ps.sun).pressure_angle
    M, K = lin_parker_matrices(lti, ps, alpha, k_mesh, case.couplings[0].radial, sup)
    members = [ps.sun, ps.ring, ps.carrier, *ps.planets]
    n = 3 * len(members)
    names = lti.gear_names
    G = np.zeros((n, n))
    KO = np.zeros((n, n))
    J = np.array([[0.0, -1.0], [1.0, 0.0]])
    c = 3 * members.index(ps.carrier)
    for k, g in enumerate(members):
        m = lti.bodies[names.index(g)].mass
        D = np.zeros((2, n))
        D[0, 3 * k] = D[1, 3 * k + 1] = 1.0       # x, y (zeta, eta for a planet)
        if g in ps.planets and relative_to_pin:
            D[1, c + 2] = -1.0                     # eta - u_c: relative to the pin
        G += 2.0 * m * D.T @ J @ D
        KO += m * D.T @ D
    keep = [i for i in range(n) if i != 3 * members.index(ps.ring) + 2]   # ring u held
    G, KO = G[np.ix_(keep, keep)], KO[np.ix_(keep, keep)]
    m_ = M.size
    Minv = np.diag(1.0 / M)
    A = np.block([[np.zeros((m_, m_)), np.eye(m_)],
                  [-Minv @ (K - omega_c ** 2 * KO), -Minv @ (omega_c * G)]])
    lam = np.linalg.eigvals(A)
    f = lam.imag[lam.imag > 1e-6 * np.abs(lam).max()] / (2 * math.pi)
    return np.sort(f[f > 1.0])


def _out_of_plane_at_rest(model):
    r = model.modal()
    lti = model.lti
    return np.array([f for k, f in enumerate(r.frequencies_hz)
                     if f > 1.0 and in_plane_share(lti, r.shapes[:, k]) < 0.5])


@pytest.mark.parametrize("planets", [3, 4])
def test_frequencies_at_speed_match_a_gyroscopic_lin_parker_model(planets):
    """All tracked frequencies of the diagram at sun speeds up to 30000 rpm (carrier 6250 rpm)
    equal, as a set, those of the hand-built gyroscopic Lin & Parker model plus the
    out-of-plane modes at rest (spur meshes: the in-plane translations that carry the frame
    terms do not couple with them) to 1e-10: both are exact eigenvalues of the same linear
    system in different coordinates, so only the round-off of two dense eigen-solutions
    separates them (measured 4e-14 with 3 planets, 7e-14 with 4). The terms move the
    frequencies by up to 13 % at the top speed, and the planet's terms taken on its absolute
    motion instead of its motion relative to the pin move them by 2e-3: both far above the
    tolerance."""
    model = rigid_model(THREE, planets=planets)
    lti, ps = model.lti, model.case.planetary[0]
    n_el = int(np.sum(model.modal().frequencies_hz > 0))
    d = model.campbell("0:30000:4 rpm", n_modes=n_el, orders=(1,))
    assert d.frame_terms
    oop = _out_of_plane_at_rest(model)
    wc = 25 / (25 + 95)                       # Willis, ring fixed: carrier per sun speed
    moved = 0.0
    for i, w in enumerate(d.speed):
        ref = np.sort(np.concatenate([lin_parker_gyroscopic_frequencies(lti, ps, wc * w), oop]))
        got = np.sort(d.frequencies_hz[i])
        assert got.size == ref.size == n_el
        np.testing.assert_allclose(got, ref, rtol=1e-10)
        moved = max(moved, float(np.max(np.abs(got / np.sort(d.frequencies_hz[0]) - 1))))
    assert moved > 0.02
    # the planet's terms on its absolute motion (eta instead of eta - u_c) give other
    # frequencies: the comparison can tell the two models apart
    alt = lin_parker_gyroscopic_frequencies(lti, ps, wc * d.speed[-1], relative_to_pin=False)
    ref = lin_parker_gyroscopic_frequencies(lti, ps, wc * d.speed[-1])
    assert alt.size != ref.size or np.max(np.abs(alt / ref - 1)) > 1e-4


@pytest.mark.parametrize("planets", [4, 5])
def test_translational_pairs_split_rotational_and_planet_modes_do_not(planets):
    """Cooley & Parker (2012): with the gyroscopic terms each translational pair splits in two
    frequencies (forward and backward whirl; the split grows linearly at low speed: first-order
    perturbation), the rotational modes stay simple and the planet modes keep their
    multiplicity N - 3; the rigid rotation stays at 0 (no mode goes to 0 Hz), and MAC tracking
    follows every mode through the splitting (smallest MAC between steps > 0.99)."""
    model = rigid_model(THREE, planets=planets)
    r = model.modal()
    fam_of = {k + 1: e.get("planetary_family", "") for k, e in enumerate(r.energy)}
    n_el = int(np.sum(r.frequencies_hz > 0))
    d = model.campbell([0.0, 50.0, 100.0, 3000 * RPM], n_modes=n_el, orders=(1,))
    assert d.mac_min.min() > 0.99
    fam = [fam_of[int(m)] for m in d.mode_numbers]
    f0, f1, f2, ftop = d.frequencies_hz
    assert ftop.min() > 1.0

    def mult(f, j, rtol=1e-8):
        return int(np.sum(np.abs(f - f[j]) <= rtol * f[j]))

    seen = set()
    for j, x in enumerate(fam):
        if x == "translational":
            assert mult(f0, j) == 2 and mult(ftop, j) == 1
            partner = [k for k in range(len(fam)) if k != j and fam[k] == x
                       and abs(f0[k] - f0[j]) <= 1e-8 * f0[j]]
            assert len(partner) == 1
            k = partner[0]
            s1, s2 = abs(f1[j] - f1[k]), abs(f2[j] - f2[k])
            assert s1 > 1e-3 and s2 / s1 == pytest.approx(2.0, rel=1e-2)
        elif x == "rotational":
            assert mult(f0, j) == 1 and mult(ftop, j, 1e-6) == 1
        elif x == "planet":
            assert mult(f0, j) == planets - 3
            assert mult(ftop, j) == planets - 3
        seen.add(x)
    assert {"translational", "rotational", "planet"} <= seen


def test_switch_follows_the_case_and_the_result_round_trips(tmp_path):
    """frame_terms=None follows the case; False (or carrier_frame_terms = false) gives the
    diagram at rest (constant frequencies = modal); True takes them where the case has them
    off; a model without a turning carrier refuses True naming the argument. The dataset, its
    reading back and the plot carry the switch."""
    model = gearsim.load(str(THREE))
    on = model.campbell("0:20000:5 rpm", n_modes=12, orders=(1,))
    off = model.campbell("0:20000:5 rpm", n_modes=12, orders=(1,), frame_terms=False)
    assert on.frame_terms and not off.frame_terms
    assert np.ptp(off.frequencies_hz, axis=0).max() == 0.0
    assert np.ptp(on.frequencies_hz, axis=0).max() > 10.0
    np.testing.assert_allclose(on.frequencies_hz[0], off.frequencies_hz[0], rtol=1e-12)
    data = raw(THREE)
    data["planetary"][0]["carrier_frame_terms"] = False
    case_off = gearsim.load(data)
    assert not case_off.campbell("0:20000:5 rpm", n_modes=12, orders=(1,)).frame_terms
    forced = case_off.campbell("0:20000:5 rpm", n_modes=12, orders=(1,), frame_terms=True)
    np.testing.assert_allclose(forced.frequencies_hz, on.frequencies_hz, rtol=1e-12)
    ds = on.to_dataset()
    assert ds.attrs["carrier_frame_terms"] == 1
    back = CampbellDiagram.from_dataset(ds)
    assert back.frame_terms and back.summary() == on.summary()
    from matplotlib.figure import Figure
    ax = Figure().add_subplot()
    assert on.plot(ax=ax) is ax and "carrier-frame terms" in ax.get_title()
    with pytest.raises(CaseError, match=r"^frame_terms = True: the model has no planetary set"):
        _no_carrier_model().campbell("0:1000:3 rpm", frame_terms=True)
    with pytest.raises(CaseError, match=r"frame_terms = 'yes'"):
        model.campbell("0:1000:3 rpm", frame_terms="yes")


def _no_carrier_model():
    """The 3-planet set with the carrier held (fixed = carrier): no carrier turns."""
    data = raw(THREE)
    ps = data["planetary"][0]
    ps["fixed"] = "carrier"
    ps["ring"]["support"]["torsional_stiffness"] = "free"
    ps["carrier"]["support"].pop("torsional_stiffness", None)
    data["operating"]["output_gear"] = "p.ring"
    return gearsim.load(data)


def test_cli_frame_terms_flag(tmp_path, capsys):
    """`gearsim campbell CASE --speed ... --json` is the API's diagram (terms on, as the case);
    --no-frame-terms is frame_terms=False."""
    args = ["campbell", str(THREE), "--speed", "0:20000:3rpm", "--orders", "1", "--modes", "8",
            "--json"]
    assert main(args) == 0
    d = json.loads(capsys.readouterr().out)
    api = gearsim.load(str(THREE)).campbell("0:20000:3 rpm", orders=[1], n_modes=8)
    assert d["carrier_frame_terms"] is True and d == json.loads(json.dumps(api.summary()))
    assert main(args + ["--no-frame-terms"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["carrier_frame_terms"] is False


def test_full_coordinate_path_equals_the_projection(monkeypatch):
    """Where a rigid-body mode is reached by the terms the diagram solves on all free
    coordinates (gyroscopic_modes returns None then: K2 = M reaches every mode); forced here on
    the 3-planet set, that path gives the projected path's frequencies to 1e-9 (both exact; the
    full first-order eigenproblem of 70 states carries more round-off)."""
    from gearsim.analyses import campbell as cb
    model = gearsim.load(str(THREE))
    lti = model.lti
    assert cb.gyroscopic_modes(lti, lti.free_dofs, lti.G_frame, lti.M) is None
    ref = model.campbell("0:20000:3 rpm", n_modes=12, orders=(1,))
    monkeypatch.setattr(cb, "gyroscopic_modes", lambda *a, **k: None)
    full = model.campbell("0:20000:3 rpm", n_modes=12, orders=(1,))
    np.testing.assert_allclose(full.frequencies_hz, ref.frequencies_hz, rtol=1e-9)


def test_rotation_terms_with_frame_terms_are_refused():
    """A flexible plate sun turning in the carrier frame with both sets of terms: refused (not
    validated), naming both switches; either one alone runs."""
    data = raw(THREE)
    data["planetary"][0]["sun"]["body"] = {"model": "plate", "n_radial": 2,
                                           "n_circumferential": 5}
    model = gearsim.load(data)
    with pytest.raises(CaseError, match=r"^rotation_terms = True with the carrier-frame terms"):
        model.campbell("0:1000:3 rpm", n_modes=4, rotation_terms=True)
    assert model.campbell("0:1000:3 rpm", n_modes=4, rotation_terms=True,
                          frame_terms=False).rotation_terms
