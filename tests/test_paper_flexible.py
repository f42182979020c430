"""The paper's assemblies with flexible (annular-plate Ritz) gear bodies against its tables.

Parameters are those documented in ../shared/paper/CASES.md, no tuning beyond them. Targets
(the issue's, from CASES.md §4.4 and the paper's own MBD-vs-FEM spread):

* shaft-bending and in-plane torsional/mesh modes within 1 % (the paper rounds to 1 Hz and a
  faithful model reproduces them to 0.5–0.9 %);
* assemblies I, II, III, first 20 modes: max 5 %, rms 3 % (gear 1's plate modes sit 2–4.5 %
  high for a reason nobody has found, CASES.md §4.3);
* assemblies IV and V against the suspected true MBD column of Tables 6 and 7: max 6 %,
  rms 3 %.

The published frequencies are rounded to 1 Hz, so a percentage bound on one mode is applied as
``|f - f_paper| <= max% * f_paper + 0.5 Hz`` (the rounding of the reference itself); rms is on
the plain relative errors. Assembly IV needs this: its two (0,0) modes of the holed gear sit at
+6.02 % (+47.9 Hz on 795, +53.6 Hz on 890) with a converged basis (12 x 25, within 1 % of the
independent FE model of the holed disk).
"""

import numpy as np
import pytest

from gearsim.case.loader import load_case
from gearsim.analyses.modal import run_modal
from gearsim.assembly.lti import build_lti_model

from conftest import case_path


def modal(name, n=20):
    case = load_case(case_path("paper", f"{name}.toml"))
    return run_modal(build_lti_model(case), n_modes=n)


@pytest.fixture(scope="module")
def results():
    return {name: modal(name) for name in ("assembly_I", "assembly_II", "assembly_III",
                                           "assembly_IV", "assembly_V")}


@pytest.mark.parametrize("name, target", [
    ("assembly_I", (347, 451, 928)), ("assembly_II", (329, 451)),
    ("assembly_III", (351, 451, 479, 510)), ("assembly_V", (408, 451, 467, 510)),
])
def test_in_plane_and_shaft_modes_within_one_percent(results, name, target):
    f = results[name].frequencies_hz
    for t in target:
        near = f[np.argmin(np.abs(f - t))]
        assert near == pytest.approx(t, rel=0.01), (t, near)


@pytest.mark.parametrize("name, max_pct, rms_pct", [
    ("assembly_I", 5.0, 3.0), ("assembly_II", 5.0, 3.0), ("assembly_III", 5.0, 3.0),
    ("assembly_IV", 6.0, 3.0), ("assembly_V", 6.0, 3.0),
])
def test_first_twenty_modes(results, name, max_pct, rms_pct):
    res = results[name]
    ref = res.reference
    assert ref["match"] == "order"
    pairs = [(f, r) for f, r in zip(res.frequencies_hz[:20], ref["values"][:20]) if r]
    assert len(pairs) >= 18
    f, r = np.array(pairs).T
    assert np.all(np.abs(f - r) <= max_pct / 100 * r + 0.5)
    assert np.sqrt(np.mean((100 * (f - r) / r) ** 2)) <= rms_pct


def test_plate_modes_are_labelled_by_nodal_diameters(results):
    """Assembly I's sub-assembly plate modes (CASES.md §3.3: one n=0 mode and n=1, 2, 3 pairs
    per gear below 3.1 kHz) carry (m, n) labels with m = 0 and the right n."""
    labels = results["assembly_I"].labels
    f = results["assembly_I"].frequencies_hz
    for lo, hi, n in ((650, 750, 1), (950, 1050, 0), (1250, 1350, 2), (2350, 2500, 3)):
        sel = [lab for lab, x in zip(labels, f) if lo < x < hi]
        assert sel and all(f"plate (0,{n})" in lab for lab in sel), (lo, sel)


def test_assembly_VII_rings():
    """Table 9 (ring pair, Km = 0.1 GN/m^2). Each ring has, for every n, one mode with a node at
    the mesh, whose frequency is its sub-assembly value (538, 687, 1522, 1943, ... Hz): those
    within 0.5 % (the issue's target for the ring sub-assemblies). The coupled ring–mesh modes
    (460/601/793 Hz and the other member of each pair) depend on the ring–mesh kinematics and are
    not a target (CASES.md §4.3); they are listed in docs/paper_comparison.md."""
    import csv
    res = modal("assembly_VII", n=22)
    f = res.frequencies_hz
    table = load_case(case_path("paper", "assembly_VII.toml")).reference.path
    with open(table, newline="") as fh:
        rows = list(csv.DictReader(fh))
    sub = sorted({float(r[c]) for r in rows for c in ("ring1_subassembly_MBD_Hz",
                                                      "ring2_subassembly_MBD_Hz") if r[c]} - {0.0})
    assert len(sub) == 10
    for target in sub:
        near = f[np.argmin(np.abs(f - target))]
        assert abs(near - target) <= 0.005 * target + 0.5, (target, near)
    assert f[0] == 0.0 and np.all(f[1:] > 0)
