"""Issue 13, numerics items: free rigid-body motions, start and folds of harmonic balance, period
doublings, the interpolation of contact-spring samples, flags of unstable periodic solutions."""

import os
import re

import numpy as np
import pytest

from solvers.errors import SolverError
from solvers.hb import solve_ltv
from solvers.periodic import PeriodicSystem
from solvers.shooting import periodic_orbit

ROOT_CASES = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "cases")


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
    mean rigid displacement is zero. Shooting of the whole pair (its rigid split, with the
    default Magnus propagators, good to ~1e-12 of the peak-to-peak) equals HB to 1e-11 of the
    peak-to-peak (measured <= 7e-13)."""
    s, rel = _free_pair(w)
    zb = solve_ltv(s, 20, method="banded")
    zd = solve_ltv(s, 20, method="dense")
    assert np.abs(zb.z - zd.z).max() < 1e-12
    assert zb.residual_norm < 1e-12
    ref = periodic_orbit(rel, propagator="gauss")
    x = zb.response(ref.t)
    assert np.abs((x[:, 0] - x[:, 1]) - ref.x[:, 0]).max() < 1e-11
    assert abs(zb.z[0] + zb.z[1]) < 1e-14            # <x1 + x2> = 0: the stated condition
    orb = periodic_orbit(s)                          # shooting: also singular before
    assert orb.backend == "magnus6"
    assert np.abs(orb.x - x).max() < 1e-11 * np.ptp(x)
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


# ----------------------------------------------------------------------------- items 19, 20
def test_folds_are_not_duplicated_and_the_aft_grid_follows_the_kinks():
    """Backlash oscillator (solvers.ode.examples, F_a = 0.05) over W = 0.5..1.5, H = 30. With
    256 AFT samples the sampled Jacobian flips dp/ds three times within 1.2e-4 of the lower
    fold: four folds before; merged (FOLD_TOL = 1e-3 relative), two, equal to the run on
    512 samples to 5e-5 (AFT converges at first order at the kink: the 256-sample error).
    Without a given n_time a dead-zone law gets 16 H samples (512 here)."""
    from solvers.continuation import Branch, HBProblem, continuation, merge_folds
    from solvers.hb import HarmonicBasis, solve_hb
    from solvers.ode.examples import backlash_oscillator
    assert merge_folds([(1, 0.8), (5, 0.70799), (6, 0.70809), (7, 0.70810)]) == \
        [(1, 0.8), (6, 0.70809)]
    assert merge_folds([(1, 0.8), (5, 0.70799), (6, 0.70809)]) == [(1, 0.8)]
    folds = {}
    for nt in (256, 512):
        basis = HarmonicBasis(1, 30, n_time=nt)
        s0 = solve_hb(backlash_oscillator(0.5), basis)
        prob = HBProblem(backlash_oscillator, basis)
        folds[nt] = Branch.from_points(continuation(prob, s0.z, 0.5, 1.5, ds=0.02,
                                                    ds_max=0.1)).folds
    assert len(folds[256]) == 2 and len(folds[512]) == 2
    assert np.abs(np.array(folds[256]) - folds[512]).max() < 5e-5
    assert solve_hb(backlash_oscillator(0.5), 30).basis.n_time == 512
    assert solve_hb(backlash_oscillator(0.5), 30, n_time=256).basis.n_time == 256
    assert HarmonicBasis(1, 30).for_force(None).n_time == 256


def test_period_doublings_are_located_like_folds():
    """Forced damped Mathieu oscillator x'' + 0.02 x' + (1 + 0.4 cos wt) x = 0.1 cos wt, HB
    continuation over w = 1.6..2.4 (linear, H = 12): the periodic solution loses stability
    through -1 entering the primary tongue and regains it leaving. Both period doublings are
    located (Hill's multipliers) and equal the zeros of det(Phi + I) of the monodromy matrix
    (solvers.floquet, time integration: independent of HB) to 1e-9; the multiplier there is -1
    to 1e-9."""
    from scipy.optimize import brentq
    from solvers.continuation import Branch, HBProblem, continuation, omega_sweep
    from solvers.floquet import boundary_function, monodromy
    from solvers.hb import HarmonicBasis, solve_hb
    tau = 2 * np.pi * np.arange(16) / 16

    def mathieu(w):
        return PeriodicSystem(np.eye(1), 0.02 * np.eye(1), (1 + 0.4 * np.cos(tau))[:, None, None],
                              (0.1 * np.cos(tau))[:, None], omega=w)
    basis = HarmonicBasis(1, 12)
    s0 = solve_hb(mathieu(1.6), basis, z0=np.zeros(basis.size))
    prob = HBProblem(omega_sweep(mathieu(1.6)), basis)
    br = Branch.from_points(continuation(prob, s0.z, 1.6, 2.4, ds=0.02, ds_max=0.05,
                                         stability=prob.stability))
    assert [f for _, f in br.flags] == ["period-doubling"] * 2

    def f(w):
        return boundary_function(monodromy(mathieu(w)), "-1")
    ws = np.linspace(1.6, 2.4, 41)
    v = [f(w) for w in ws]
    ref = [brentq(f, ws[i], ws[i + 1], xtol=1e-13) for i in range(40) if v[i] * v[i + 1] < 0]
    assert len(ref) == 2 and len(br.period_doublings) == 2
    for (p, mu), r in zip(br.period_doublings, ref):
        assert abs(p - r) < 1e-9 and abs(mu + 1) < 1e-9


# ----------------------------------------------------------------------------- item 18
@pytest.mark.parametrize("H", [10, 20, 40])
def test_hb_past_the_softened_resonance_converges_from_a_lagging_start(H):
    """backlash_oscillator(0.9, F_a = 0.05): the orbit lags the forcing by ~150 deg (past the
    resonance the contact loss softens) while the full-contact linear start is in phase: before,
    no convergence at any H. Now the softer linear starts are tried; the orbit equals the one by
    shooting (Newton on the period map of the time integration, started from a transient --
    independent of HB) to 2e-3 of its amplitude at H = 10 and 2e-4 from H = 20 (HB truncation)."""
    from solvers.hb import HarmonicBasis, solve_hb
    from solvers.ode.examples import backlash_oscillator
    sy = backlash_oscillator(0.9, F_a=0.05)
    hb = solve_hb(sy, HarmonicBasis(1, H))
    assert hb.residual_norm < 1e-10
    ref = periodic_orbit(sy, transient_periods=60)
    x = hb.response(ref.t)[:, 0]
    err = np.abs(x - ref.x[:, 0]).max() / np.ptp(ref.x[:, 0])
    assert err < (2e-3 if H == 10 else 2e-4), err


def test_hb_past_the_softened_resonance_is_the_point_of_the_continuation_branch():
    """Item 18 against continuation: the branch traced from Omega = 0.5 (where the full-contact
    start converges) through both folds (0.708, 0.828) crosses Omega = 0.9 once; the point
    there, corrected from the branch, is the one solve_hb finds from its own start (to
    round-off: the same equations), so the default start lands on the right branch."""
    from solvers.continuation import Branch, HBProblem, continuation
    from solvers.hb import HarmonicBasis, solve_hb
    from solvers.ode.examples import backlash_oscillator

    def at(p):
        return backlash_oscillator(p, F_a=0.05)
    s0 = solve_hb(at(0.5), HarmonicBasis(1, 10))
    br = Branch.from_points(continuation(HBProblem(at, s0.basis), s0.z, 0.5, 1.2, ds=0.05,
                                         ds_max=0.1))
    assert len(br.folds) == 2 and all(0.7 < f < 0.85 for f in br.folds)
    i = np.nonzero((br.p[:-1] - 0.9) * (br.p[1:] - 0.9) <= 0)[0]
    assert i.size == 1
    i = int(i[0])
    w = (0.9 - br.p[i]) / (br.p[i + 1] - br.p[i])
    on_branch = solve_hb(at(0.9), s0.basis, z0=(1 - w) * br.z[i] + w * br.z[i + 1])
    own = solve_hb(at(0.9), s0.basis)
    assert np.abs(own.z - on_branch.z).max() < 1e-10 * np.abs(on_branch.z).max()


def test_hb_failure_says_the_point_may_lie_past_a_fold():
    from solvers.hb import solve_hb
    from solvers.ode.examples import backlash_oscillator
    with pytest.raises(SolverError, match="past a fold.*continuation"):
        solve_hb(backlash_oscillator(0.9, F_a=0.05), 20, maxiter=1)


# ----------------------------------------------------------------- item 9: unheld loads
def _wheel_support(lateral):
    import gearsim
    raw = gearsim.load(os.path.join(ROOT_CASES, "spur_pair_involute.toml")).raw
    raw["shafts"][1] = {"gears": ["wheel"], "lateral_stiffness": lateral,
                        "tilt_stiffness": "1e6 N*m/rad", "axial_stiffness": "1e9 N/m"}
    return gearsim.load(raw).with_damping(0.02)


@pytest.mark.parametrize("lateral, needle", [
    ("0 N/m", "the load acts on a motion that nothing holds (wheel.Ry"),
    ("1e-3 N/m", "the load acts on a motion that nothing holds (wheel.Ry"),
    ("1 N/m", "held by next to nothing (wheel.Ry: natural frequency 0.127 Hz")])
def test_a_load_that_nothing_holds_is_refused_in_every_loaded_analysis(lateral, needle):
    """Issue 13 item 9: a wheel without lateral bearing stiffness (or with 1e-3 or 1 N/m) under
    torque used to give a mesh force of 3795 N against a bearing force of 0 N, or a negative
    static mesh force and a dynamic factor of -8.2, with exit 0. The load on a motion nothing
    holds is refused by the DTE (shooting and transient), the run-up and the HB sweep, naming
    the gear and direction; a real bearing (1e8 N/m) still runs."""
    import gearsim
    m = _wheel_support(lateral)
    calls = [lambda: m.dte("3000 rpm", "150 N*m", progress=False),
             lambda: m.dte("3000 rpm", "150 N*m", method="transient", progress=False),
             lambda: m.runup("3000 rpm", "3500 rpm", "0.01 s", "150 N*m", progress=False),
             lambda: m.hb_sweep("3000:4000:2 rpm", harmonics=5, stability="none",
                                progress=False)]
    for call in calls:
        with pytest.raises(gearsim.CaseError, match=re.escape(needle)):
            call()
    ok = _wheel_support("1e8 N/m").dte("3000 rpm", "150 N*m", progress=False)
    s = ok.summary()
    assert s["mesh1.static_mesh_force_N"] > 0 and s["mesh1.dynamic_factor"] > 1


# ------------------------------------------------ item 21: one reading of spring samples
def _spring_and_matrix_twins(n_tau=64):
    """The same smooth coupling stiffness ``1 + 0.3 cos tau`` on ``x1 - x2 - 0.1 cos tau`` (a
    preload keeps it in contact all the time) given once as ``K``/``F`` samples (trigonometric
    reading) and once as the samples of a contact spring."""
    import dataclasses
    from solvers.ode.examples import two_inertia_ltv
    lin = two_inertia_ltv(n_tau=n_tau, omega=0.5)
    tau = 2 * np.pi * np.arange(n_tau) / n_tau
    b = np.array([1.0, -1.0])
    k, e = 1.0 + 0.3 * np.cos(tau), 0.1 * np.cos(tau)
    load = np.array([0.0, -1.0])
    linear = dataclasses.replace(lin, F_samples=lin.F_samples + load)

    def with_springs(springs):
        return dataclasses.replace(lin, K_samples=np.diag([0.5, 0.0])[None],
                                   F_samples=load[None], nonlinear=springs)
    return linear, with_springs, (b[None], k[:, None], e[:, None])


def test_spring_samples_built_from_trigonometric_samples_agree_with_the_matrix_reading():
    """Issue 13 item 21: a contact spring's samples are read linearly (they may jump: a
    trigonometric reading would ring to negative stiffness), ``K`` trigonometrically, so the same
    smooth stiffness given both ways differed by ~1e-4 of the response with 64 samples (the
    issue's 1.6e-3 on its case; 16384 samples for 2e-8). ``DeadZoneSprings.from_trigonometric``
    resamples on the grid that the linear-reading bound asks for: harmonic balance (AFT) and
    shooting (compiled ODE kernels) of the spring model now equal the linear periodic orbit of
    the matrix model (Gauss-Legendre shooting on ``K(tau)``, an independent method) to 1e-8 of
    its amplitude (the bound's rtol 1e-10 times the response's sensitivity, ~10)."""
    from solvers.fourier import linear_interpolate, trig_interpolate
    from solvers.hb import solve_hb
    from solvers.nonlinear import DeadZoneSprings
    linear, with_springs, (B, k, e) = _spring_and_matrix_twins()
    ref = periodic_orbit(linear, samples=64)
    amp = np.abs(ref.x).max()
    raw = solve_hb(with_springs(DeadZoneSprings(B, k, e)), 20).response(ref.t)
    assert np.abs(raw - ref.x).max() / amp > 3e-5          # the mismatch the issue saw
    springs = DeadZoneSprings.from_trigonometric(B, k, e)
    tau = np.linspace(0, 2 * np.pi, 1001)
    assert np.abs(linear_interpolate(springs.k_samples, tau)
                  - trig_interpolate(k, tau)).max() < 1e-10 * 1.3
    sys = with_springs(springs)
    hb = solve_hb(sys, 20).response(ref.t)
    assert np.abs(hb - ref.x).max() / amp < 1e-8
    orbit = periodic_orbit(sys, samples=64, x0=ref.x[0], v0=ref.v[0])
    assert np.abs(orbit.x - ref.x).max() / amp < 1e-8


def test_from_trigonometric_refuses_samples_that_jump():
    """A stepwise contact stiffness (0 -> 1 over a period) is not smooth in the trigonometric
    sense: its polynomial rings negative between samples, so it is refused with the reason."""
    from solvers.nonlinear import DeadZoneSprings
    k = np.zeros((32, 1))
    k[8:20] = 1.0
    with pytest.raises(ValueError, match="negative between samples|not smooth"):
        DeadZoneSprings.from_trigonometric([[1.0]], k)
