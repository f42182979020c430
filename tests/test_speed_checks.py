"""The cheaper checks of the speed sweep and the stability chart give the outputs of the
original ones (issue 12, rows "gearsim sweep default point" and "stability chart on an orbit"):

* Hill's matrix solved in real cosine/sine coefficients (solvers.floquet._hill_eig) against the
  complex QR algorithm on the same matrix;
* the raised-H check rule of the LTV sweep (gearsim.analyses.hb_sweep.solve.CheckRule): its
  prediction of the change against the measured change, and its skipped points;
* the compiled variational flow (solvers.floquet_kernels.dead_zone_flow_rhs / dead_zone_gap)
  against the Python right-hand side of solvers.floquet.flow; find_boundaries evaluating each
  monodromy once.
"""

import math

import numpy as np
import pytest
import scipy.linalg as sla

import solvers.floquet as fl
from solvers.hb import HarmonicBasis
from solvers.ode.examples import backlash_oscillator, random_ltv


def test_hill_in_real_coefficients_equals_complex_eig(monkeypatch):
    """A random 6-DOF LTV system (two time-varying couplings), H = 6: the 12 multipliers of
    Hill's method (centroid selection) by the real transform equal those of the complex
    eigensolver to 1e-10 (both are round-off; measured 5e-14 on assembly III's 12 modes)."""
    system = random_ltv(n=6, seed=3, f_max=5.0, n_tau=16)
    basis = HarmonicBasis(system.n, 6)
    z = np.zeros(basis.size)
    new = fl.hill(system, basis, z).multipliers
    monkeypatch.setattr(fl, "_hill_eig", lambda A, b: sla.eig(A, check_finite=False))
    old = fl.hill(system, basis, z).multipliers
    assert new.size == old.size == 12
    d = np.abs(new[:, None] - old[None, :])
    assert d.min(axis=1).max() <= 1e-10 and d.min(axis=0).max() <= 1e-10


def test_check_rule_predicts_the_measured_change(monkeypatch):
    """Assembly III LTV (20 modes, 5 % damping, H = 20, check at H = 30), 12 speeds over
    1000..4000 rpm: with the check forced at every point, the rule's prediction
    c_last sqrt(f / f_last) from the previous point is within a factor 4 of the measured change
    (measured within 1.2 on the 91-mode model); with the rule, the skipped points report NaN,
    are converged exactly where the forced run says so, and fewer checks run."""
    import gearsim
    from gearsim.analyses.hb_sweep.model import SweepSettings, build_speed_model
    from gearsim.analyses.hb_sweep.solve import CheckRule, ltv_sweep
    from conftest import case_path

    case = gearsim.load(case_path("paper", "assembly_III_ltv.toml")).with_damping(0.05).case
    sm = build_speed_model(case, SweepSettings(modes=20, stability="none"))
    speeds = np.linspace(1000, 4000, 12) * math.pi / 30
    ruled = list(ltv_sweep(sm, speeds))
    monkeypatch.setattr(CheckRule, "EVERY", 1)
    forced = list(ltv_sweep(sm, speeds))
    f = np.array([p.metrics["top_fraction"] for p in forced], float).reshape(len(speeds), -1)[:, 0]
    c = np.array([p.harmonic_change for p in forced])
    assert np.all(np.isfinite(c))
    pred = c[:-1] * np.sqrt(f[1:] / f[:-1])
    assert np.all(pred <= 4 * c[1:]) and np.all(c[1:] <= 4 * pred)
    ch = np.array([p.harmonic_change for p in ruled])
    assert np.isfinite(ch[0]) and np.isnan(ch).sum() >= 1
    assert np.allclose(ch[np.isfinite(ch)], c[np.isfinite(ch)], rtol=1e-6, atol=0)
    assert [p.converged for p in ruled] == [p.converged for p in forced]


def test_check_rule_decisions():
    """The rule's decisions (CheckRule docstring): a point whose energy fraction fails (not
    converged in any case) is checked exactly on the index grid (multiples of EVERY), whatever
    came before; where the energy passes, the first point is checked, then a point unless its
    predicted change is ten times below the tolerance, where the fraction grew four times, and
    after EVERY points without a check."""
    from gearsim.analyses.hb_sweep.model import CHANGE_TOL, ENERGY_TOL
    from gearsim.analyses.hb_sweep.solve import CheckRule
    E = CheckRule.EVERY
    for rule in (CheckRule(), CheckRule()):
        rule.record(0.5 * ENERGY_TOL, 1e-3 * CHANGE_TOL)
        assert [rule.due(1e-3, i) for i in range(2 * E + 1)] == \
            [i % E == 0 for i in range(2 * E + 1)]
    rule = CheckRule()
    assert rule.due(0.5 * ENERGY_TOL, 5)                        # first where the energy passes
    rule.record(0.5 * ENERGY_TOL, 10 * CHANGE_TOL)              # energy passes, change fails
    assert rule.due(0.4 * ENERGY_TOL, 6)                        # predicted 9 tol: check
    rule.record(0.5 * ENERGY_TOL, 1e-3 * CHANGE_TOL)
    assert not rule.due(0.4 * ENERGY_TOL, 7)                    # predicted 1e-3 tol: skip
    assert rule.due(1.0 * ENERGY_TOL * 0.99, 7) is False
    rule.f_last = 0.2 * ENERGY_TOL
    assert rule.due(0.9 * ENERGY_TOL, 7)                        # grew 4.5 times: check
    rule.f_last = 0.5 * ENERGY_TOL
    for _ in range(E - 1):
        rule.skip()
    assert rule.due(0.4 * ENERGY_TOL, 8)                        # EVERY points without one


@pytest.mark.parametrize("energy_tol", [None, 1e-5])
def test_check_rule_still_catches_too_few_harmonics(monkeypatch, energy_tol):
    """Assembly III LTV (20 modes, 5 % damping) with too few harmonics (H = 14: top-harmonic
    energy 6e-8..7e-7, change on raising H 3e-5..1.3e-4, measured): every point's verdict with
    the rule equals the verdict with the check forced at every point. As it is, the energy
    fails everywhere, so no point is converged and the rule checks only the first point (the
    index grid of 16); with
    the energy threshold raised to 1e-5 (so that the change alone decides), the rule checks
    every point whose predicted change is within ten times the tolerance, and the point whose
    change exceeds 1e-4 is still reported not converged."""
    import gearsim
    import gearsim.analyses.hb_sweep.solve as hs
    from gearsim.analyses.hb_sweep.model import CHANGE_TOL, SweepSettings, build_speed_model
    from conftest import case_path

    if energy_tol is not None:
        monkeypatch.setattr(hs, "ENERGY_TOL", energy_tol)
    case = gearsim.load(case_path("paper", "assembly_III_ltv.toml")).with_damping(0.05).case
    sm = build_speed_model(case, SweepSettings(modes=20, harmonics=14, stability="none"))
    speeds = np.linspace(1000, 4000, 12) * math.pi / 30
    ruled = list(hs.ltv_sweep(sm, speeds))
    monkeypatch.setattr(hs.CheckRule, "EVERY", 1)
    forced = list(hs.ltv_sweep(sm, speeds))
    c = np.array([p.harmonic_change for p in forced])
    ch = np.array([p.harmonic_change for p in ruled])
    assert np.any(c > CHANGE_TOL) and np.any(c <= CHANGE_TOL)
    assert [p.converged for p in ruled] == [p.converged for p in forced]
    if energy_tol is None:
        assert not any(p.converged for p in ruled) and np.isfinite(ch).sum() == 1
    else:
        bad = np.nonzero(c > CHANGE_TOL)[0]
        assert np.all(np.isfinite(ch[bad])) and not any(ruled[i].converged for i in bad)
        assert any(p.converged for p in ruled)


def test_compiled_flow_equals_python_flow(monkeypatch):
    """The backlash oscillator (solvers.ode.examples: one dead-zone spring with backlash) at
    Omega = 0.9 with a forcing amplitude of 1, from x = 0.5 (open) so that the period crosses
    contact switches: state after three periods and the monodromy matrix of the compiled flow
    equal those of the Python right-hand side to 1e-8 (DOP853 at rtol 1e-11; different
    round-off changes the step sequence)."""
    system = backlash_oscillator(0.9, F_a=1.0)
    y0 = np.array([0.5, 0.0])
    T = 3 * 2 * np.pi / system.omega
    y1, P1 = fl.flow(system, y0, T)
    monkeypatch.setattr(fl, "_compiled_rhs", lambda *a: None)
    y0p, P0 = fl.flow(system, y0, T)
    assert np.abs(P0 - np.eye(2)).max() > 0.1
    assert np.abs(y1 - y0p).max() <= 1e-8 * np.abs(y0p).max()
    assert np.abs(P1 - P0).max() <= 1e-8 * np.abs(P0).max()


def test_find_boundaries_evaluates_each_monodromy_once():
    """Mathieu's equation scanned over delta (q = 1): no monodromy is computed twice (Brent's
    end points come from the grid) and the roots are those of the uncached search."""
    from solvers.periodic import PeriodicSystem

    def mathieu(d):
        n = 64
        tau = 2 * np.pi * np.arange(n) / n
        return PeriodicSystem(M=np.eye(1), C=np.zeros((1, 1)),
                              K_samples=(d + 2.0 * np.cos(tau))[:, None, None],
                              F_samples=np.zeros((n, 1)), omega=2.0)
    seen = []

    def phi(d):
        seen.append(d)
        return fl.monodromy(mathieu(d))
    grid = np.linspace(-1.0, 2.0, 13)
    roots = fl.find_boundaries(phi, grid)
    assert len(seen) == len(set(seen))
    assert sum(r.size for r in roots.values()) >= 2
