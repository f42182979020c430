"""First-order perturbation estimate of the parametric instability regions (gearsim.analyses.perturbation).

References: Mathieu's characteristic values (scipy.special.mathieu_a / mathieu_b) for the
primary tongue of a Hill equation built as a PeriodicSystem; Floquet multipliers of the reduced
gear model (solvers.floquet: monodromy with all columns at once, a different method) for the
primary, sum and difference regions of a rigid spur pair with a time-varying line mesh, their
damped boundaries and the damping threshold. First-order theory is exact to O(s): boundaries
are checked with tolerances that follow from the size of the variation, and the O(s^2)
behaviour of the error itself (halving s divides it by ~4).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.optimize import brentq, minimize_scalar
from scipy.special import mathieu_a, mathieu_b

from gearsim.case.loader import load_case
from gearsim.assembly.lti import build_lti_model
from gearsim.assembly.periodic import build_periodic_system
from gearsim.analyses.perturbation import (first_order_regions, growth_rate, half_width,
                                  modal_projection)
from solvers.floquet import find_boundaries, floquet_ltv, monodromy
from solvers.periodic import PeriodicSystem

from test_stability_chart import RIGID_LTV

TWO_PI = 2 * math.pi


@pytest.fixture(scope="module")
def projection(tmp_path_factory):
    """The rigid spur pair's LTV system on its 5 lowest elastic modes (modes 2..6)."""
    path = tmp_path_factory.mktemp("pert") / "rigid.toml"
    path.write_text(RIGID_LTV)
    model = build_lti_model(load_case(str(path)))
    system = build_periodic_system(model, include=("stiffness_variation",))
    return modal_projection(system, 5, free_dofs=model.free_dofs)


def _estimates(proj):
    return {e.name: e for e in first_order_regions(proj)}


def _undamped(proj):
    return dataclasses.replace(proj, C=np.zeros_like(proj.C))


# ----------------------------------------------------------------------------- Mathieu
def _hill(omega0, mu, n_tau=16):
    tau = TWO_PI * np.arange(n_tau) / n_tau
    K = (omega0 ** 2 * (1 + 2 * mu * np.cos(tau)))[:, None, None]
    return PeriodicSystem(np.eye(1), np.zeros((1, 1)), K, np.zeros((n_tau, 1)), omega=1.0)


def _mathieu_edges(omega0, a):
    """Exact edges [Hz] of the primary tongue of x'' + w0^2 x + 2 a cos(nu t) x = 0: with
    t' = nu t / 2 it is Mathieu's equation with delta = 4 w0^2/nu^2, q = 4 a / nu^2, whose
    boundaries are a_1(q) and b_1(q)."""
    def g(nu, fn):
        return 4 * omega0 ** 2 / nu ** 2 - fn(1, 4 * a / nu ** 2)
    lo = brentq(g, 1.5 * omega0, 2 * omega0, args=(mathieu_a,), xtol=1e-13)
    hi = brentq(g, 2 * omega0, 2.5 * omega0, args=(mathieu_b,), xtol=1e-13)
    return sorted((lo / TWO_PI, hi / TWO_PI))


def test_primary_tongue_equals_mathieu_to_second_order():
    """x'' + w0^2 (1 + 2 mu cos tau) x = 0 projected by modal_projection: the first-order
    boundaries 2 f0 +- |G|/(2 pi w0) (G = w0^2 mu) against Mathieu's a_1, b_1 (scipy). The
    boundary error is O(mu^2): below 0.15 mu^2 f0 at mu = 0.02 and 0.01 (measured 0.126 mu^2 f0,
    the second-order centre shift), and it falls by 4 when mu halves (ratio in [3.8, 4.2])."""
    w0 = TWO_PI * 500.0
    errs = []
    for mu in (0.02, 0.01):
        proj = modal_projection(_hill(w0, mu))
        (e,) = [x for x in first_order_regions(proj, orders=(1,)) if x.kind == "primary"]
        assert e.name == "2f1/1" and e.centre_hz == pytest.approx(1000.0, rel=1e-12)
        assert e.coupling == pytest.approx(w0 ** 2 * mu, rel=1e-12)
        lo, hi = e.boundaries_hz(1.0)
        ex = _mathieu_edges(w0, w0 ** 2 * mu)
        err = max(abs(lo - ex[0]), abs(hi - ex[1]))
        assert err <= 0.15 * mu ** 2 * 500.0
        errs.append(err)
    assert 3.8 <= errs[0] / errs[1] <= 4.2


def test_formulas_reduce_to_the_classical_special_cases():
    """Closed forms: primary half-width |G|/w (Mathieu), sum |G|/sqrt(w_i w_j), damped primary
    sqrt(|G|^2/w^2 - c^2), threshold |G| = c w (eps = 4 zeta for x'' + 2 zeta x' + (1 + eps
    cos) x); the growth rate is zero on the damped boundary and negative outside (round-off)."""
    assert half_width(3.0, 2.0, 2.0) == pytest.approx(1.5, rel=1e-15)
    assert half_width(3.0, 1.0, 4.0) == pytest.approx(1.5, rel=1e-15)
    G, w, c = 0.05, 1.0, 0.02
    assert half_width(G, w, w, c, c) == pytest.approx(math.sqrt(G ** 2 / w ** 2 - c ** 2), rel=1e-12)
    assert half_width(0.99 * c * w, w, w, c, c) == 0.0
    eps, zeta = 0.06, 0.01       # 1 + eps cos: G = eps/2; c = 2 zeta: threshold eps = 4 zeta
    assert half_width(eps / 2, 1, 1, 2 * zeta, 2 * zeta) > 0
    assert half_width(0.99 * 2 * zeta, 1, 1, 2 * zeta, 2 * zeta) == 0.0
    s = half_width(0.3, 1.0, 1.5, 0.05, 0.08)
    assert abs(growth_rate(0.3, 1.0, 1.5, s, 0.05, 0.08)) <= 1e-12
    assert growth_rate(0.3, 1.0, 1.5, 1.2 * s, 0.05, 0.08) < 0
    assert growth_rate(0.3, 1.0, 1.5, 0.0, kind="difference") <= 1e-15


# ----------------------------------------------------------------------------- gear model
def _primary_edges(proj, e, s, kind):
    """Floquet edges [Hz]: roots of det(Phi -+ I) around the first-order region."""
    lo, hi = e.boundaries_hz(s, damped=False)
    w = hi - lo
    roots = find_boundaries(lambda f: monodromy(proj.system(TWO_PI * f, s)),
                            np.array([lo - w, e.centre_hz, hi + w]), kinds=(kind,),
                            xtol=1e-7)[kind]
    assert roots.size == 2
    return roots


@pytest.mark.parametrize("name, kind, c_rel", [("2f6/1", "-1", 0.05), ("2f6/2", "+1", 1.0)])
def test_primary_regions_of_the_mesh_mode_match_floquet(projection, name, kind, c_rel):
    """Rigid spur pair, undamped, mesh mode 6 (6631 Hz): the primary regions at f_mesh = 2 f6
    (multiplier -1) and 2 f6 / 2 (+1) from first order against Floquet (det(Phi -+ I) = 0) at
    s = 0.1 and 0.2. First order is exact to O(s) in relative width: |width error| / width
    <= c_rel s, with c_rel = 0.05 for order 1 (measured 0.0125 s) and 1.0 for order 2 (measured
    0.69 s: the second-order feed of harmonic 1 into order 2, (s G1)^2 / w^3, is as large as
    s G2 / w here: the rectangular one/two-pair stiffness has |G1| / w6^2 = 0.075); the edge
    error grows like s^2: ratio 3.5..4.5 for s doubled (measured 4.06, 4.0)."""
    proj = _undamped(projection)
    e = _estimates(proj)[name]
    errs = []
    for s in (0.1, 0.2):
        lo, hi = e.boundaries_hz(s, damped=False)
        flo, fhi = _primary_edges(proj, e, s, kind)
        assert abs((fhi - flo) - (hi - lo)) <= c_rel * s * (hi - lo)
        errs.append(max(abs(flo - lo), abs(fhi - hi)))
    assert 3.5 <= errs[1] / errs[0] <= 4.5


def test_damped_primary_region_and_threshold(projection):
    """Mesh damping (damping_ratio 0.02): the damped first-order edges of 2f6/1 at s = 0.6
    (about twice the threshold) against Floquet's det(Phi + I) roots: width within 3 % (measured
    1.1 %: O(s) relative, s |G|/w^2 ~ 0.09). Threshold: the first-order s_th = c6 w6 / |G| against
    the exact one (Brent on the peak max|mu| - 1 over speed, modes 2, 4, 6: the coupled ones,
    all damped) within 2 % (measured 0.35 %)."""
    proj = projection.subset([0, 2, 4])
    e = _estimates(proj)["2f6/1"]
    lo, hi = e.boundaries_hz(0.6)
    roots = find_boundaries(lambda f: monodromy(proj.system(TWO_PI * f, 0.6)),
                            np.array([lo - (hi - lo), e.centre_hz, hi + (hi - lo)]),
                            kinds=("-1",), xtol=1e-6)["-1"]
    assert abs((roots[1] - roots[0]) / (hi - lo) - 1) <= 0.03

    def peak(s):
        fs = np.linspace(0.97, 1.03, 31) * e.centre_hz
        m = [floquet_ltv(proj.system(TWO_PI * f, s)).max_abs for f in fs]
        i = int(np.clip(np.argmax(m), 1, 29))
        r = minimize_scalar(lambda f: -floquet_ltv(proj.system(TWO_PI * f, s)).max_abs,
                            bounds=(fs[i - 1], fs[i + 1]), method="bounded",
                            options={"xatol": 1e-4})
        return -r.fun - 1.0
    s_th = e.threshold
    assert peak(0.9 * s_th) < 0 < peak(1.1 * s_th)
    exact = brentq(peak, 0.9 * s_th, 1.1 * s_th, xtol=1e-5)
    assert abs(exact / s_th - 1) <= 0.02


def _edge(unstable, a, b):
    """Bisection on the predicate ``unstable`` between a (one side) and b (the other)."""
    ua = unstable(a)
    for _ in range(36):
        m = 0.5 * (a + b)
        if unstable(m) == ua:
            a = m
        else:
            b = m
    return 0.5 * (a + b)


def test_sum_combination_width_is_the_geometric_mean_of_the_cross_terms(projection):
    """(f4 + f6)/1 of the rigid pair, undamped: half-width |G46|/sqrt(w4 w6) in nu = k Omega
    against Floquet edges (bisection on max|mu| > 1 + 1e-9; outside, the multipliers stay on
    the unit circle) at s = 0.1, 0.2: width within 1.5 % (measured 0.26 %, 0.58 %) and edge errors
    O(s^2) (ratio 3..5; measured 3.9, 4.0)."""
    proj = _undamped(projection)
    e = _estimates(proj)["(f4+f6)/1"]
    i, j = e.modes
    G = abs(proj.harmonic(1)[i, j])
    assert e.coupling == pytest.approx(G, rel=1e-12)
    assert e.half_width_hz(1.0) == pytest.approx(G / math.sqrt(proj.omega[i] * proj.omega[j])
                                                 / TWO_PI, rel=1e-12)
    errs = []
    for s in (0.1, 0.2):
        lo, hi = e.boundaries_hz(s)
        w = hi - lo

        def unstable(f):
            return floquet_ltv(proj.system(TWO_PI * f, s)).max_abs > 1 + 1e-9
        flo = _edge(unstable, lo - 0.5 * w, e.centre_hz)
        fhi = _edge(unstable, e.centre_hz, hi + 0.5 * w)
        assert abs((fhi - flo) / w - 1) <= 0.015
        errs.append(max(abs(flo - lo), abs(fhi - hi)))
    assert 3.0 <= errs[1] / errs[0] <= 5.0


def test_difference_conditions_are_stable_and_listed_with_zero_width(projection):
    """Symmetric modal coupling (no gyroscopic terms): the difference condition (f6 - f2)/1
    (both modes coupled to the mesh, |G26| > 0) has zero first-order width, and Floquet finds
    max|mu| = 1 to 1e-9 over +-0.3 of the gap to the nearest other condition (orders 1..6) at
    s = 0.2 (undamped; symplectic Gauss-Legendre keeps stable multipliers on the circle)."""
    proj = _undamped(projection)
    every = first_order_regions(proj, orders=range(1, 7), include_zero=True)
    d = [e for e in every if e.name == "(f6-f2)/1"][0]
    assert d.kind == "difference" and d.coupling > 0
    assert d.half_width_hz(1.0) == 0.0 and d.boundaries_hz() is None
    assert "(f6-f2)/1" not in _estimates(proj)
    gap = min(abs(e.centre_hz - d.centre_hz) for e in every
              if e.kind != "difference" and e.coupling > 0)
    m = [floquet_ltv(proj.system(TWO_PI * f, 0.2)).max_abs
         for f in np.linspace(d.centre_hz - 0.3 * gap, d.centre_hz + 0.3 * gap, 9)]
    assert max(m) - 1 <= 1e-9


def test_modal_projection_drops_the_exactly_decoupled_rigid_body_mode(projection):
    """The free torsion mode (0 Hz) is left out: K(tau) phi0 = 0 at every sample to 1e-12 of
    the largest stiffness (each sample is positive semi-definite); the kept modes are numbered
    as gearsim modal numbers them (2..6) with M = I, <K> = diag(w^2) to 1e-10."""
    assert projection.n_rigid == 1 and projection.rigid_leak <= 1e-12
    assert list(projection.mode_numbers) == [2, 3, 4, 5, 6]
    K0 = projection.mean()
    assert np.abs(K0 - np.diag(projection.omega ** 2)).max() <= 1e-10 * projection.omega.max() ** 2
