"""Issue 13, numerics items: free rigid-body motions, start and folds of harmonic balance, period
doublings, the interpolation of contact-spring samples, flags of unstable periodic solutions."""

import numpy as np
import pytest

from solvers.errors import SolverError
from solvers.hb import solve_ltv
from solvers.periodic import PeriodicSystem
from solvers.shooting import periodic_orbit


# ----------------------------------------------------------------------------- item 17
def _free_pair(w, mean_rigid_load=0.0):
    """The textbook torsional pair without shafts (2 DOF, semi-definite), issue 13 item 17."""
    t = 2 * np.pi * np.arange(16) / 16
    g = np.array([1.0, -1.0])
    k = 1 + 0.2 * np.cos(t)
    f = 1.1 + k * np.cos(t) - 0.1 * w * np.sin(t)
    F = f[:, None] * g + mean_rigid_load * np.array([1.0, 1.0])
    s = PeriodicSystem(2 * np.eye(2), 0.1 * np.outer(g, g), k[:, None, None] * np.outer(g, g), F,
                       omega=w)
    # the relative coordinate y = x1 - x2 obeys y'' + 0.1 y' + k(tau) y = f(tau) (1 DOF, definite)
    rel = PeriodicSystem(np.eye(1), 0.1 * np.eye(1), k[:, None, None], f[:, None], omega=w)
    return s, rel


@pytest.mark.parametrize("w", [0.5, 0.8, 1.1, 1.0])
def test_free_pair_hb_banded_dense_and_shooting_agree(w):
    """Before: "banded operator singular" at 0.5, 0.8, 1.1 and an arbitrary, solver-dependent
    rigid mean at 1.0. Now the rigid motion is split off with zero mean: banded == dense to
    round-off; the relative coordinate equals the 1-DOF reduced model integrated by shooting
    (an independent method: Gauss-Legendre time integration) to 1e-11 (both at ~1e-14); the
    mean rigid displacement is zero."""
    s, rel = _free_pair(w)
    zb = solve_ltv(s, 20, method="banded")
    zd = solve_ltv(s, 20, method="dense")
    assert np.abs(zb.z - zd.z).max() < 1e-12
    assert zb.residual_norm < 1e-12
    ref = periodic_orbit(rel)
    x = zb.response(ref.t)
    assert np.abs((x[:, 0] - x[:, 1]) - ref.x[:, 0]).max() < 1e-11
    assert abs(zb.z[0] + zb.z[1]) < 1e-14            # <x1 + x2> = 0: the stated condition
    orb = periodic_orbit(s)                          # shooting: also singular before
    assert np.abs(orb.x - x).max() < 1e-11
    assert abs(orb.max_multiplier - 1.0) < 1e-12     # the free motion's multiplier 1
    el = np.sort(np.abs(orb.multipliers))[:2]
    assert np.allclose(el, np.sort(np.abs(ref.multipliers)), rtol=1e-10)


def test_free_pair_reduced_and_mean_load():
    s, rel = _free_pair(0.8)
    full = solve_ltv(s, 20)
    red = solve_ltv(s, 20, modes=2)
    assert np.abs(red.physical() - full.z).max() < 1e-12
    loaded, _ = _free_pair(0.8, mean_rigid_load=0.3)
    with pytest.raises(SolverError, match="free rigid-body motion"):
        solve_ltv(loaded, 20)


# ----------------------------------------------------------------------------- item 12
def test_stability_on_a_constant_mesh_says_nothing_varies():
    """Contact ratio 2.0 makes the rectangular line-mesh stiffness constant (two pairs always),
    and a variation scale of 0 removes it: before, the chart said "no unstable point"; now the
    call is refused saying that nothing varies. The case itself (1.6) still charts."""
    import gearsim
    from gearsim.errors import CaseError
    from test_stability_chart import RIGID_LTV
    const = gearsim.load(RIGID_LTV.replace("contact_ratio = 1.6", "contact_ratio = 2.0"))
    with pytest.raises(CaseError, match="constant over the mesh cycle.*no parametric"):
        const.stability("1000:2000:3rpm", None, modes=5)
    with pytest.raises(CaseError, match="at every meshes\\[0\\].damping_ratio value"):
        const.stability("1000:2000:3rpm", {"meshes[0].damping_ratio": [0.0, 0.02]}, modes=5)
    case = gearsim.load(RIGID_LTV)
    with pytest.raises(CaseError, match="stiffness_variation = 0 everywhere"):
        case.stability("1000:2000:3rpm", {"mesh.stiffness_variation": [0.0]}, modes=5)
    assert case.stability("1000:2000:3rpm", {"mesh.stiffness_variation": [0.0, 1.0]},
                          modes=5).summary()["n_regions"] == 0


# ----------------------------------------------------------------------------- item 13
def test_dte_at_a_parametric_resonance_says_the_periodic_solution_is_unstable(tmp_path):
    """The rigid spur pair of the stability chart at 19893 rpm (mesh frequency 2 f6, inside the
    primary region of the mesh mode; 1 % modal damping): shooting finds the periodic orbit and
    its multipliers, max |mu| = 1.14 > 1. The result carries the flag and the warning (also
    through save/load), and the transient, which cannot settle there, says
    the orbit is unstable instead of only "lightly damped / subharmonic / chaotic". Reference for
    the multiplier: the stability chart's Floquet (monodromy on the reduced model) at the same
    point and variation, to 1e-3 (different reductions: 5 modes against modes below 20 kHz)."""
    import gearsim
    from gearsim.analyses.dte import DTEFailed, DTEResult, UnstableSolutionWarning
    from gearsim.cli import main
    from test_stability_chart import RIGID_LTV
    m = gearsim.load(RIGID_LTV)
    kw = dict(damping=0.01, max_frequency="20 kHz")
    with pytest.warns(UnstableSolutionWarning, match="unstable: max |Floquet"):
        r = m.dte("19893 rpm", "100 N*m", **kw)
    assert r.max_multiplier > 1.1 and r.stable is False
    assert "unstable" in r.summary()["warnings"][0] and r.summary()["stable"] is False
    chart = m.stability("19893 rpm", None, modes=5, damping=0.01)
    assert abs(chart.summary()["max_multiplier"] - r.max_multiplier) < 1e-3 * r.max_multiplier
    r.save(tmp_path / "d.nc")
    from gearsim.results.base import open_result
    back = open_result(str(tmp_path / "d.nc"))
    assert isinstance(back, DTEResult) and back.warnings == r.warnings
    ok = m.dte("3000 rpm", "100 N*m", **kw)
    assert ok.stable is True and ok.warnings == []
    with pytest.raises(DTEFailed, match=r"no periodic steady state.*periodic solution at "
                                        r"19893 rpm is unstable: max \|Floquet multiplier\| = 1\.14"):
        m.dte("19893 rpm", "100 N*m", method="transient", max_periods=30, **kw)
