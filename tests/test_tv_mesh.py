"""Time-varying mesh K_m(theta*) (eqs. 17, 23): kernels, symmetry, periodicity, averages, the
one/two-pair line mesh, the averaged LTI line of an involute mesh, slice convergence, the case
schema for it.

References: NumPy sums for the kernels; closed forms for the rectangular one/two-pair contact
(levels, duty cycle, first Fourier coefficient); for rigid spur gears the rows of a slice
depend only on its axial position, so K_m(theta*) is the number of pairs times one full-face
line (exact); the LTI model of build_lti_model (mesh.py) for the averaged line.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from gearsim.case.loader import load_case, loads_case
from gearsim.errors import CaseError
from gearsim.elements.mesh.tv_mesh_kernels import sampled_force_kernel, sampled_gram_kernel
from gearsim.elements.mesh.lti import mesh_stiffness_block
from gearsim.assembly.lti import build_lti_model
from gearsim.elements.mesh.time_varying import (TimeVaryingMesh, fourier_coefficients, mesh_stiffness,
                             mesh_stiffness_fourier, mesh_stiffness_samples)

from conftest import case_path

SPUR = """
[materials.steel]
youngs_modulus = "206 GPa"
density = "7850 kg/m^3"
poisson_ratio = 0.3

[[gears]]
name = "pinion"
teeth = {z1}
module = "3 mm"
helix_angle = "{beta}"
hand = "right"
blank = {{ outer_radius = "{ro1}", inner_radius = "12 mm", thickness = "20 mm" }}
body = {{ model = "{body1}", n_radial = 2, n_circumferential = 4 }}
{mods1}

[[gears]]
name = "wheel"
teeth = {z2}
module = "3 mm"
helix_angle = "{beta}"
hand = "left"
blank = {{ outer_radius = "{ro2}", inner_radius = "15 mm", thickness = "20 mm" }}
body = {{ model = "{body2}", n_radial = 2, n_circumferential = 4 }}
{mods2}

[[shafts]]
gears = ["pinion"]
lateral_stiffness = "2e8 N/m"
tilt_stiffness = "1e6 N*m/rad"
axial_stiffness = "1e9 N/m"

[[shafts]]
gears = ["wheel"]
lateral_stiffness = "3e8 N/m"
tilt_stiffness = "2e6 N*m/rad"
axial_stiffness = "1e9 N/m"

[[meshes]]
gears = ["pinion", "wheel"]
model = "involute"
stiffness_per_length = "{k}"
slices = {slices}
{mesh_extra}

[operating]
speed = "3000 rpm"
torque = "150 N*m"
"""


def spur_case(z1=25, z2=40, beta="0 deg", body1="rigid", body2="rigid", k="12 GN/m^2",
              slices=10, mods1="", mods2="", mesh_extra="", ro1="34 mm", ro2="55 mm"):
    """A spur (or helical) involute pair with direct shafts."""
    return loads_case(SPUR.format(z1=z1, z2=z2, beta=beta, body1=body1, body2=body2, k=k,
                                  slices=slices, mods1=mods1, mods2=mods2,
                                  mesh_extra=mesh_extra, ro1=ro1, ro2=ro2))


def tv(case, slices=None, rule="midpoint"):
    model = build_lti_model(case)
    return model, TimeVaryingMesh(case, case.meshes[0], model.centres, slices, rule)


# ------------------------------------------------------------------------------ kernels
def test_sampled_kernels_match_numpy():
    """sampled_gram_kernel / sampled_force_kernel against plain NumPy sums over the slices of
    each sample (random rows, weights, separations, sample labels). Tolerance 1e-12 relative
    (summation order only). The wide case (n > 64) is included."""
    rng = np.random.default_rng(3)
    for n in (7, 80):
        nq, ns = 57, 6
        G = rng.normal(size=(nq, n))
        w = rng.uniform(0.5, 2.0, nq)
        e = rng.normal(size=nq)
        sample = rng.integers(0, ns, nq)
        K = sampled_gram_kernel(G, w, sample, ns)
        F = sampled_force_kernel(G, w, e, sample, ns)
        for t in range(ns):
            on = sample == t
            Kref = np.einsum("q,qa,qb->ab", w[on], G[on], G[on])
            Fref = np.einsum("q,q,qa->a", w[on], e[on], G[on])
            np.testing.assert_allclose(K[t], Kref, rtol=1e-12, atol=1e-12 * np.abs(Kref).max())
            np.testing.assert_allclose(F[t], Fref, rtol=1e-12, atol=1e-12 * np.abs(Fref).max())


# ------------------------------------------------------------------------------ K_m(theta*)
@pytest.mark.parametrize("beta", ["0 deg", "15 deg"], ids=["spur", "helical"])
def test_mesh_stiffness_symmetric_psd_and_periodic(beta):
    """K_m(theta*) of a pair of flexible plate gears is symmetric (1e-12, by construction of the
    Gram sum) and positive semi-definite (eigenvalues >= -1e-10 max) at every sampled theta*,
    and periodic with the mesh period 2 pi / z1 when the bodies do not turn (1e-9 relative:
    the contact lines at theta* and theta* + T are the same lines, k -> k - 1)."""
    case = spur_case(beta=beta, body1="plate", body2="plate", ro1="40 mm", ro2="64 mm")
    model, m = tv(case, slices=6)
    T = m.mesh_period
    th = np.linspace(0.0, T, 9, endpoint=False) + 0.123 * T
    K = mesh_stiffness_samples(m, th, model.centres, model.bodies)
    K2 = mesh_stiffness_samples(m, th + T, model.centres, model.bodies)
    for Kt, Kt2 in zip(K, K2):
        scale = np.abs(Kt).max()
        assert np.abs(Kt - Kt.T).max() <= 1e-12 * scale
        assert np.linalg.eigvalsh(Kt).min() >= -1e-10 * scale
        assert np.abs(Kt - Kt2).max() <= 1e-9 * scale
    single = mesh_stiffness(m, th[3], model.centres, model.bodies)
    np.testing.assert_allclose(single, K[3], rtol=0, atol=1e-12 * np.abs(K[3]).max())


def test_rigid_spur_mesh_stiffness_is_pairs_times_one_line():
    """Rigid spur gears: a slice row depends only on the slice's axial position (the normal p
    lies along the path of contact, so moving along the path changes no moment arm). Hence
    K_m(theta*) = n(theta*) K_line with n the number of tooth pairs (ISO: 1 between B and D,
    else 2) and K_line one full-face line: exact to 1e-12. Its cycle mean is eps_alpha K_line,
    which is the averaged LTI line of build_lti_model (k eps_alpha over the face, exact for
    x1 + x2 = 0), to the sampling bound 1/(N S) of the switching points (N samples, S
    sub-samples each). Gauss slices (2 per line) make the axial moments exact."""
    case = spur_case(slices=2)
    model, m = tv(case, rule="gauss")
    T, N, S = m.mesh_period, 40, 8
    th = T * np.arange(N) / N
    K = mesh_stiffness_samples(m, th, model.centres, model.bodies)
    lines = [m.pair.contact_lines(t) for t in th]
    one = K[[i for i, l in enumerate(lines) if len(l) == 1][0]]
    for Kt, l in zip(K, lines):
        assert len(l) in (1, 2)
        np.testing.assert_allclose(Kt, len(l) * one, rtol=0, atol=1e-12 * np.abs(one).max())
    eps = m.pair.transverse_contact_ratio
    Kavg = mesh_stiffness_samples(m, th, model.centres, model.bodies, window=T / N,
                                  subsamples=S).mean(axis=0)
    lti = mesh_stiffness_block(model.contacts[0], model.centres, model.bodies, model.orientations)
    assert np.abs(Kavg - eps * one).max() <= np.abs(one).max() / (N * S)
    assert np.abs(Kavg - lti).max() <= np.abs(one).max() / (N * S)
    ref = mesh_stiffness_block(m.averaged_contact(), model.centres, model.bodies, model.orientations)
    np.testing.assert_allclose(ref, eps * one, rtol=0, atol=1e-11 * np.abs(one).max())


def test_line_mesh_one_two_pair_gamma_and_exact_mean():
    """Assembly III as an LTV line mesh (50/44 teeth, contact ratio 1.6, Gamma_0 = 6.25 mm):
    Gamma(theta*) takes only Gamma_0/1.6 and 2 Gamma_0/1.6, with the two-pair fraction
    eps - 1 = 0.6 of the cycle (closed form, counted on 1000 points: 1e-3), cell-averaged
    samples have the exact mean Gamma_0 (1e-12), the mean of K_m over the samples is the LTI
    mesh block of assembly_III.toml (1e-12), and the first Fourier coefficient of Gamma is the
    rectangular wave's Gamma_1 sin(pi (eps - 1)) / pi times the cell-average factor
    sinc(1/N) (1e-4 relative: aliasing of harmonics N +- 1)."""
    case = load_case(case_path("paper", "assembly_III_ltv.toml"))
    model, m = tv(case)
    lti = build_lti_model(load_case(case_path("paper", "assembly_III.toml")))
    G0 = 6.25e-3
    T = m.mesh_period
    fine = T * np.arange(1000) / 1000
    g = np.array([m.contact_length(t) for t in fine])
    levels = np.unique(np.round(g / (G0 / 1.6), 12))
    np.testing.assert_array_equal(levels, [1.0, 2.0])
    assert np.mean(g > 1.5 * G0 / 1.6) == pytest.approx(0.6, abs=1e-3)
    N = 48
    th = T * np.arange(N) / N
    gc = m.contact_length(th, window=T / N)
    assert gc.mean() == pytest.approx(G0, rel=1e-12)
    Km = mesh_stiffness_samples(m, th, model.centres, model.bodies, window=T / N).mean(axis=0)
    ref = mesh_stiffness_block(lti.contacts[0], lti.centres, lti.bodies, lti.orientations)
    np.testing.assert_allclose(Km, ref, rtol=0, atol=1e-12 * np.abs(ref).max())
    N = 512
    th = T * np.arange(N) / N
    c1 = abs(fourier_coefficients(m.contact_length(th, window=T / N), 1)[2])
    expect = (G0 / 1.6) * math.sin(math.pi * 0.6) / math.pi * np.sinc(1.0 / N)
    assert c1 == pytest.approx(expect, rel=1e-4)
    F = mesh_stiffness_fourier(m, model.centres, model.bodies, 2, samples=48)
    np.testing.assert_allclose(F[2].real, ref, rtol=0, atol=1e-12 * np.abs(ref).max())


def test_mesh_stiffness_converges_with_slice_count():
    """Helical pair, flexible plate wheel: K_m(theta*) with 2, 4, 8, 16 slices per line against
    64 slices. The midpoint rule along a line is second order away from the line ends, so the
    error must fall at least by 2.5x per doubling and be below 1e-4 at 32 slices."""
    case = spur_case(beta="15 deg", body2="plate", ro2="66 mm")   # tip circle inside the blank
    model = build_lti_model(case)
    th = 0.37 * 2 * math.pi / 25
    ref = mesh_stiffness(TimeVaryingMesh(case, case.meshes[0], model.centres, 64), th,
                         model.centres, model.bodies)
    errs = []
    for n in (4, 8, 16, 32):
        K = mesh_stiffness(TimeVaryingMesh(case, case.meshes[0], model.centres, n), th,
                           model.centres, model.bodies)
        errs.append(np.abs(K - ref).max() / np.abs(ref).max())
    assert all(b < a / 2.5 for a, b in zip(errs, errs[1:])), errs
    assert errs[-1] < 1e-4


# ------------------------------------------------------------------------------ case schema
def test_involute_mesh_fills_the_averaged_lti_line():
    """Loader, involute spur mesh with constant k: the LTI line gets contact_length = b,
    offset 0 and stiffness_per_length = k eps_alpha (ISO 21771 eps_alpha of the pair; the mean
    contact density is uniform over the face), the centre distance is the working one
    (tight mesh: (z1 + z2) m / 2 for x1 + x2 = 0), and the ISO 6336 option gives the single-pair
    c' cos(beta_b) times eps_alpha. Tolerance 1e-12 (the same closed forms)."""
    case = spur_case(k="12 GN/m^2")
    m = case.meshes[0]
    model, tvm = tv(case)
    eps = tvm.pair.transverse_contact_ratio
    assert m.contact_length == pytest.approx(0.020, rel=1e-12)
    assert m.offset == 0.0
    assert m.stiffness_per_length == pytest.approx(12e9 * eps, rel=1e-12)
    assert m.contact_stiffness_per_length == pytest.approx(12e9, rel=1e-12)
    assert model.centres[1, 0] == pytest.approx(0.5 * 65 * 3e-3, rel=1e-12)
    text = SPUR.format(z1=25, z2=40, beta="0 deg", body1="rigid", body2="rigid", k="1 GN/m^2",
                       slices=10, mods1="", mods2="", mesh_extra="", ro1="34 mm", ro2="55 mm")
    text = text.replace('stiffness_per_length = "1 GN/m^2"', 'stiffness_model = "iso6336"')
    ci = loads_case(text)
    from gearsim.elements.geometry import iso6336_tooth_stiffness
    c1 = iso6336_tooth_stiffness(TimeVaryingMesh(ci, ci.meshes[0], model.centres).pair,
                                 youngs_moduli=(206e9, 206e9)).single_stiffness
    assert ci.meshes[0].stiffness_per_length == pytest.approx(c1 * eps, rel=1e-12)


BAD = [
    ("involute without teeth", lambda t: t.replace("teeth = 40\n", "").replace(
        'module = "3 mm"\nhelix_angle = "0 deg"\nhand = "left"', 'helix_angle = "0 deg"\nhand = "left"'),
     "model = involute needs teeth and module on gear wheel"),
    ("contact_length on involute", lambda t: t.replace('model = "involute"',
                                                        'model = "involute"\ncontact_length = "5 mm"'),
     "meshes[0].contact_length: set by the tooth geometry"),
    ("unknown mesh field", lambda t: t.replace('model = "involute"', 'model = "involute"\nslicez = 4'),
     "meshes[0].slicez: unknown field"),
    ("bad mesh model", lambda t: t.replace('model = "involute"', 'model = "gearbox"'),
     "meshes[0].model = gearbox must be one of line, involute"),
    ("table without file", lambda t: t.replace('stiffness_per_length = "12 GN/m^2"',
                                               'stiffness_model = "table"'),
     "meshes[0].stiffness_table is missing"),
]


@pytest.mark.parametrize("name,edit,fragment", BAD, ids=[b[0] for b in BAD])
def test_bad_time_varying_mesh_input_is_one_line(name, edit, fragment):
    """Bad schema input gives a CaseError whose message names the field path (one line)."""
    text = SPUR.format(z1=25, z2=40, beta="0 deg", body1="rigid", body2="rigid",
                       k="12 GN/m^2", slices=10, mods1="", mods2="", mesh_extra="",
                       ro1="34 mm", ro2="55 mm")
    with pytest.raises(CaseError) as info:
        loads_case(edit(text))
    assert fragment in str(info.value)


def test_modification_and_line_mesh_errors():
    """Tip relief without its length, pitch errors of the wrong count, contact_ratio on a line
    mesh without tooth counts: one line each naming the field."""
    with pytest.raises(CaseError, match=r"gears\[0\]\.modifications\.tip_relief_length is missing"):
        spur_case(mods1='modifications = { tip_relief = "10 um" }')
    with pytest.raises(CaseError, match=r"pitch_errors has 2 entries: give one per tooth \(25\)"):
        spur_case(mods1='modifications = { pitch_errors = ["1 um", "2 um"] }')
    text = open(case_path("paper", "assembly_III.toml")).read().replace(
        'location = "outer_radius"', 'location = "outer_radius"\ncontact_ratio = 1.6')
    with pytest.raises(CaseError, match=r"meshes\[0\]\.contact_ratio = 1\.6 needs tooth counts"):
        loads_case(text)


def test_involute_slicing_is_memoised_per_geometry(monkeypatch):
    """A second mesh object of the same case (a model derived by with_damping, another
    assembly) gets the memoised slicing -- equal arrays, fresh copies, no second slicing --
    while another slice count or another damping-independent geometry input slices again."""
    import dataclasses

    import gearsim.elements.mesh.time_varying as tv
    case = load_case(case_path("spur_pair_involute.toml"))
    model = build_lti_model(case)
    th = np.linspace(0.0, 0.3, 7)
    calls = []
    real = tv.TimeVaryingMesh._involute_slices_now
    monkeypatch.setattr(tv.TimeVaryingMesh, "_involute_slices_now",
                        lambda self, *a: calls.append(1) or real(self, *a))
    monkeypatch.setattr(tv, "_SLICE_MEMO", {})
    a = TimeVaryingMesh(case, case.meshes[0], model.centres).slices(th)
    b = TimeVaryingMesh(case, case.meshes[0], model.centres).slices(th)
    assert len(calls) == 1
    for f in dataclasses.fields(a):
        np.testing.assert_array_equal(getattr(a, f.name), getattr(b, f.name))
    b.points[:] = 0.0                                   # a copy: the memo is untouched
    c = TimeVaryingMesh(case, case.meshes[0], model.centres).slices(th)
    np.testing.assert_array_equal(c.points, a.points)
    TimeVaryingMesh(case, case.meshes[0], model.centres, slices=3).slices(th)
    moved = dataclasses.replace(case.meshes[0], offset=case.meshes[0].offset + 1e-3)
    TimeVaryingMesh(case, moved, model.centres).slices(th)
    assert len(calls) == 3
