"""The gear model as a PeriodicSystem (gearsim.assembly.periodic).

References: the LTI model of build_lti_model (the time average, exactly for line meshes), the
loaded static TE solver (a different code path: active set, not the sampled kernels), hand
values of the transmission-error row (base radii, mesh normal), hand-computed common periods
and mesh harmonics from tooth counts, the reverse-idler phase closed form (0 for an odd, 1/2 for
an even idler; docs/involute.md §4), the linearised backlash 2 da sin(alpha_wt), and the runnable
example of docs/periodic_system.md.
"""

from __future__ import annotations

import math
import os
import re

import numpy as np
import pytest

from gearsim.case.loader import load_case, loads_case
from gearsim.errors import CaseError
from gearsim.assembly.lti import build_lti_model
from gearsim.assembly.periodic import (build_periodic_system, normal_backlash,
                                    point_displacement_map)
from gearsim.analyses.static_te import loaded_static_te
from gearsim.elements.mesh.time_varying import TimeVaryingMesh, mesh_stiffness

from conftest import ROOT, case_path
from test_tv_mesh import spur_case

MM = 1e-3


def test_doc_example_runs():
    """The Mathieu example of docs/periodic_system.md runs and its own assertions hold (Fourier
    coefficients delta, q; interpolation; mean; period)."""
    text = open(os.path.join(ROOT, "docs", "periodic_system.md")).read()
    block = re.findall(r"```python\n(.*?)```", text, re.S)[0]
    assert "PeriodicSystem(" in block
    exec(compile(block, "docs/periodic_system.md", "exec"), {})


def test_time_average_is_the_lti_model_for_line_meshes():
    """Assembly III as an LTV case: the mean of K(tau) over the samples is the LTI stiffness of
    assembly_III.toml (1e-12: cell-averaged samples of the one/two-pair contact) and the samples
    spread by one pair, K_m / 1.6 (1e-9); M is the LTI one; the base frequency is the mesh frequency 50 x 3000 rpm = 2500 Hz. With
    nonlinear=True on the averaged case the mesh leaves K_samples and the linearised springs
    restore it exactly: K_samples + B^T diag(<k>) B = LTI (1e-12)."""
    lti = build_lti_model(load_case(case_path("paper", "assembly_III.toml")))
    K0 = lti.stiffness()
    ltv = build_periodic_system(load_case(case_path("paper", "assembly_III_ltv.toml")), samples=20)
    assert ltv.omega / (2 * math.pi) == pytest.approx(2500.0, rel=1e-12)
    np.testing.assert_allclose(ltv.K_mean(), K0, rtol=0, atol=1e-12 * np.abs(K0).max())
    np.testing.assert_array_equal(ltv.M, lti.M)
    spread = np.ptp(ltv.K_samples, axis=0)           # one pair more or less: K_m / eps
    np.testing.assert_allclose(spread, np.abs(lti.K_m) / 1.6, rtol=0,
                               atol=1e-9 * np.abs(lti.K_m).max())
    nl = build_periodic_system(lti, samples=8, nonlinear=True)
    springs = nl.nonlinear
    lin = nl.K_mean() + springs.B.T @ (springs.k_samples.mean(axis=0)[:, None] * springs.B)
    np.testing.assert_allclose(lin, K0, rtol=0, atol=1e-12 * np.abs(K0).max())
    assert np.all(np.isinf(springs.backlash))


def test_involute_time_average_and_te_force_match_static_te():
    """Spur involute pair with tip relief (cases/spur_pair_involute.toml), Gauss slices: the mean
    of K(tau) is the LTI stiffness to the sampling bound of the single/double-pair switching
    (1/(N S) of one full-face line, N = 32 samples, S = 8 sub-samples). At 3000 N m every slice
    stays in contact, so holding the driven gear and solving K(tau) q = F(tau) sample by sample
    gives the loaded STE of gearsim.analyses.static_te (active-set solver) on the dte output, 1e-9."""
    case = load_case(case_path("spur_pair_involute.toml"))
    model = build_lti_model(case)
    ps = build_periodic_system(model, torque=3000.0, samples=32, subsamples=8, rule="gauss",
                               include=("stiffness_variation", "load"))
    K0 = model.stiffness()
    tvm = TimeVaryingMesh(case, case.meshes[0], model.centres, rule="gauss")
    single = next(t for t in np.linspace(0, tvm.mesh_period, 16) if len(tvm.pair.contact_lines(t)) == 1)
    one = mesh_stiffness(tvm, single, model.centres, model.bodies)    # one full-face line
    assert 0 < np.abs(ps.K_mean() - K0).max() <= np.abs(one).max() / (32 * 8)
    ps = build_periodic_system(model, torque=3000.0, samples=32)
    ste = loaded_static_te(model, torque=3000.0, samples=32)
    np.testing.assert_allclose(ste.loaded_contact_length, ste.contact_length, rtol=1e-12)
    held = model.offsets[1] + 5
    keep = np.array([k for k in range(model.n_dof) if k != held])
    dte = []
    for K, F in zip(ps.K_samples, ps.F_samples):
        q = np.zeros(model.n_dof)
        q[keep] = np.linalg.solve(K[np.ix_(keep, keep)], F[keep])
        dte.append((ps.outputs["dte:mesh1"] @ q)[0])
    np.testing.assert_allclose(dte, ste.ste, rtol=1e-9)


def test_output_rows_against_hand_values():
    """Rigid spur pair (x = 0, 25/40, m = 3 mm, 20 deg): the dte row has +-p on the hub
    translations and s_d r_b1, s_d r_b2 on the rotations (r_b = r cos 20 deg, 1e-12); the mean
    mesh-force row is the mean mesh stiffness times it (rigid spur: rows differ only in the
    symmetric tilt terms, 1e-9); the bearing rows are the direct shaft stiffnesses (exact); a body
    point's displacement map gives r (-sin b, cos b, 0) for a unit rotation (1e-12)."""
    case = spur_case()
    model = build_lti_model(case)
    ps = build_periodic_system(model, samples=16, include=("stiffness_variation",))
    row = ps.outputs["dte:mesh1"][0]
    p = np.array([math.sin(math.radians(20)), math.cos(math.radians(20)), 0.0])
    np.testing.assert_allclose(row[0:3], p, atol=1e-12)
    np.testing.assert_allclose(row[6:9], -p, atol=1e-12)
    assert row[5] == pytest.approx(37.5 * MM * math.cos(math.radians(20)), rel=1e-12)
    assert row[11] == pytest.approx(60 * MM * math.cos(math.radians(20)), rel=1e-12)
    kmean = np.trace(ps.K_mean()[:3, :3] - model.K_sb[:3, :3])
    np.testing.assert_allclose(ps.outputs["mesh_force:mesh1"][0], kmean * row, rtol=0,
                               atol=1e-9 * kmean)
    x = np.zeros(model.n_dof)
    x[0] = 1e-6
    y = ps.outputs["bearing_force:shaft1"] @ x
    np.testing.assert_allclose(y, [2e8 * 1e-6, 0, 0, 0, 0, 0], atol=1e-12)
    J = point_displacement_map(model, "wheel", 50 * MM, 0.7)
    x = np.zeros(model.n_dof)
    x[11] = 1.0
    np.testing.assert_allclose(J @ x, [-0.05 * math.sin(0.7), 0.05 * math.cos(0.7), 0.0],
                               atol=1e-12)


IDLER = """
[materials.steel]
youngs_modulus = "206 GPa"
density = "7850 kg/m^3"
poisson_ratio = 0.3
{gears}
{shafts}
{meshes}
[operating]
speed = "1200 rpm"
torque = "50 N*m"
input_gear = "g1"
"""


def _gear(name, z, ro):
    return (f'[[gears]]\nname = "{name}"\nteeth = {z}\nmodule = "2 mm"\n'
            f'blank = {{ outer_radius = "{ro}", inner_radius = "8 mm", thickness = "15 mm" }}\n')


def _direct(name):
    return (f'[[shafts]]\ngears = ["{name}"]\nlateral_stiffness = "2e8 N/m"\n'
            f'tilt_stiffness = "1e6 N*m/rad"\naxial_stiffness = "1e9 N/m"\n')


def _mesh(a, b, angle="0 deg", drive="positive"):
    return (f'[[meshes]]\ngears = ["{a}", "{b}"]\nmodel = "involute"\n'
            f'stiffness_per_length = "10 GN/m^2"\nslices = 4\nline_of_centres_angle = "{angle}"\n'
            f'drive = "{drive}"\n')


@pytest.mark.parametrize("z_idler,expect", [(21, 0.0), (22, 0.5)])
def test_reverse_idler_phase(z_idler, expect):
    """Reverse idler, collinear centres, x = 0, standard centre distances: the idler drives the
    third gear on its opposite flanks (drive = negative), both meshes share the mesh frequency
    (base period one mesh cycle) and their mesh-cycle positions z_p theta*/(2 pi) differ by 0
    for an odd and 1/2 for an even idler (closed form, 1e-9, at every sample)."""
    text = IDLER.format(gears=_gear("g1", 20, "18 mm") + _gear("idler", z_idler, "19 mm")
                        + _gear("g3", 30, "28 mm"),
                        shafts=_direct("g1") + _direct("idler") + _direct("g3"),
                        meshes=_mesh("g1", "idler") + _mesh("idler", "g3", drive="negative"))
    ps = build_periodic_system(loads_case(text), samples=8)
    assert ps.info["mesh_harmonics"] == {"mesh1": 1, "mesh2": 1}
    assert ps.info["output_gear"] == 2
    th1, th2 = ps.info["theta"]["mesh1"], ps.info["theta"]["mesh2"]
    d = np.mod(z_idler * th2 / (2 * math.pi) - 20 * th1 / (2 * math.pi), 1.0)
    d = np.minimum(np.abs(d - expect), 1.0 - np.abs(d - expect))
    assert d.max() < 1e-9


def test_two_stage_reducer_common_period():
    """Two-stage reducer 20/40 and 25/50 on a compound shaft: mesh periods 1/20 and 2/25 input
    revolutions, so the common period is lcm = 2/5 revolution with the meshes at harmonics 8
    and 5 (hand arithmetic, exact); at 1200 rpm the base frequency is 50 Hz, the mesh
    frequencies 400 and 250 Hz. Each mesh's own block of K(tau) repeats after its mesh cycle
    (samples = 5: 5 and 8 samples per cycle; 1e-9). A cap below the needed 40 samples is
    refused with a one-line reason."""
    gears = (_gear("g1", 20, "18 mm") + _gear("g2", 40, "38 mm") + _gear("g3", 25, "23 mm")
             + _gear("g4", 50, "48 mm"))
    shafts = (_direct("g1") + _direct("g4") + '[[shafts]]\ngears = ["g2", "g3"]\n'
              'support = "simply_supported"\nlength = "200 mm"\ndiameter = "30 mm"\n'
              'positions = ["50 mm", "150 mm"]\n')
    meshes = _mesh("g1", "g2") + _mesh("g3", "g4", angle="90 deg", drive="negative")
    case = loads_case(IDLER.format(gears=gears, shafts=shafts, meshes=meshes))
    ps = build_periodic_system(case, samples=5)
    from fractions import Fraction
    assert ps.info["base_period_revolutions"] == Fraction(2, 5)
    assert ps.info["mesh_harmonics"] == {"mesh1": 8, "mesh2": 5}
    assert ps.omega / (2 * math.pi) == pytest.approx(50.0, rel=1e-12)
    assert ps.info["mesh_frequencies_hz"]["mesh1"] == pytest.approx(400.0, rel=1e-12)
    assert ps.info["mesh_frequencies_hz"]["mesh2"] == pytest.approx(250.0, rel=1e-12)
    model = build_lti_model(case)
    d1, d4 = model.gear_dofs(0), model.gear_dofs(3)
    K = ps.K_samples
    for dofs, shift in ((d1, 5), (d4, 8)):
        blk = K[:, dofs][:, :, dofs]
        np.testing.assert_allclose(np.roll(blk, shift, axis=0), blk, rtol=0,
                                   atol=1e-9 * np.abs(blk).max())
    with pytest.raises(CaseError, match="40 samples exceed max_samples = 30"):
        build_periodic_system(case, samples=5, max_samples=30)


def test_nonlinear_springs_reproduce_the_linear_mesh():
    """nonlinear=True on a rigid spur pair with relief: per sample the cell stiffnesses sum to
    the slices' (1e-12), the linearised springs B^T diag(k(tau)) B equal the linear K_m(tau)
    (rigid spur rows do not depend on the position along the path; 1e-9) and B e(tau) carries
    the same eq. 12 force (1e-9); the backlash is the case's 100 um. The geometric backlash of a
    centre distance opened by 0.1 mm is 2 da sin(alpha_wt) to first order (1 %)."""
    case = load_case(case_path("spur_pair_involute.toml"))
    model = build_lti_model(case)
    lin = build_periodic_system(model, samples=16, torque=0.0)
    nl = build_periodic_system(model, samples=16, torque=0.0, nonlinear=True)
    s = nl.nonlinear
    tvm = TimeVaryingMesh(case, case.meshes[0], model.centres)
    th = nl.info["theta"]["mesh1"]
    np.testing.assert_allclose(s.k_samples.sum(axis=1), tvm.slices(th).total_stiffness(),
                               rtol=1e-12)
    for t in range(16):
        Km = s.B.T @ (s.k_samples[t][:, None] * s.B)
        ref = lin.K_samples[t] - nl.K_samples[t]
        np.testing.assert_allclose(Km, ref, rtol=0, atol=1e-9 * np.abs(ref).max())
        Fe = s.B.T @ (s.k_samples[t] * s.e_samples[t])
        np.testing.assert_allclose(Fe, lin.F_samples[t], rtol=0,
                                   atol=1e-9 * np.abs(lin.F_samples[t]).max())
    assert np.all(s.backlash == pytest.approx(100e-6))
    text = open(case_path("spur_pair_involute.toml")).read().replace(
        'backlash = "100 um"', 'center_distance = "97.6 mm"')
    open_case = loads_case(text)
    m2 = build_lti_model(open_case)
    t2 = TimeVaryingMesh(open_case, open_case.meshes[0], m2.centres)
    assert normal_backlash(t2) == pytest.approx(
        2 * 0.1 * MM * math.sin(t2.pair.working_pressure_angle), rel=1e-2)


def test_bad_requests_are_one_line_errors():
    """No speed, an unknown include entry, 'rotation' with nonlinear springs on flexible bodies:
    CaseError naming the problem."""
    path = case_path("paper", "assembly_III_ltv.toml")
    text = open(path).read().replace('speed = "3000 rpm"\n', "")
    with pytest.raises(CaseError, match="speed"):
        build_periodic_system(loads_case(text, source=path))
    case = load_case(case_path("paper", "assembly_III_ltv.toml"))
    with pytest.raises(CaseError, match="include"):
        build_periodic_system(case, include=("stiffness",))
    with pytest.raises(CaseError, match="rotating flexible bodies are not supported"):
        build_periodic_system(case, include=("rotation",), nonlinear=True)
