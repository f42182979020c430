"""solvers.shooting: periodic orbits by one linear solve (LTV) and by Newton on the period map
(NLTV), against independent solutions.

References: the transient steady state (:func:`solvers.steady_state.steady_state`, CVODE,
period-by-period integration until the section repeats), harmonic balance
(:func:`solvers.hb.solve_ltv` / :func:`solvers.hb.solve_hb`), the monodromy matrix of
:func:`solvers.floquet.monodromy` and closed forms. The issue's target is agreement to 1e-6
relative (of the response's peak) with the transient method and with harmonic balance. It is
reachable because every reference is far more accurate than that: the shooting propagators
(sixth-order Magnus by default, one step per output sample at least; Gauss-Legendre order 8 at
h w_fast = 0.5 with ``propagator="gauss"``) are good to ~1e-11 and ~1e-13, CVODE runs at rtol 1e-10
(global error ~1e-9 over the sampled period; the section accepted at 1e-9), linear HB at H = 30
is exact to round-off for these smooth stiffness curves, and for the clearance oscillator HB
at H = 320 (AFT 5120 samples) is within 6e-9 (displacement) and 1.2e-7 (velocity) of the orbit
(its truncation error of a piecewise-linear response; displacement measured 3.5e-6 at H = 20,
4e-7 at 40, 1.1e-7 at 80).
"""

import numpy as np
import pytest

from solvers.errors import SolverError
from solvers.floquet import hill_solution, monodromy
from solvers.hb import HarmonicBasis, solve_hb, solve_ltv
from solvers.ode.examples import backlash_oscillator, random_ltv, two_inertia_ltv
from solvers.periodic import PeriodicSystem
from solvers.shooting import PeriodicOrbit, augmented, periodic_orbit
from solvers.steady_state import SteadyState, steady_state

from conftest import need_cvode

N_TAU = 16
TAU = 2 * np.pi * np.arange(N_TAU) / N_TAU
TARGET = 1e-6


def mathieu(omega, zeta=0.02, eps=0.3, f0=0.1, f1=0.05):
    """x'' + 2 zeta x' + (1 + eps cos tau) x = f0 + f1 cos tau + f1/2 sin 2 tau, tau = omega t."""
    return PeriodicSystem(np.eye(1), 2 * zeta * np.eye(1),
                          (1 + eps * np.cos(TAU))[:, None, None],
                          (f0 + f1 * np.cos(TAU) + 0.5 * f1 * np.sin(2 * TAU))[:, None],
                          omega, outputs={"x": np.eye(1)})


def _rel(a, b):
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


def _same_multipliers(a, b):
    d = np.abs(np.asarray(a)[:, None] - np.asarray(b)[None, :])
    return max(d.min(axis=1).max(), d.min(axis=0).max())


LTV_CASES = [("mathieu-1dof", lambda: mathieu(0.7)),
             ("two-inertia-2dof", lambda: two_inertia_ltv(omega=0.5, n_tau=N_TAU))]


@pytest.mark.parametrize("name, make", LTV_CASES, ids=[c[0] for c in LTV_CASES])
def test_ltv_orbit_equals_transient_hb_and_floquet(name, make):
    """1-DOF and 2-DOF oscillators with sinusoidal stiffness: the shooting orbit (one linear solve)
    equals the transient steady state (CVODE, rtol 1e-10, section tol 1e-9) and harmonic balance
    (H = 30) at the 64 samples to the target 1e-6 of the peak response (displacements and
    velocities; measured ~1e-11 and ~1e-15); its multipliers equal the eigenvalues of
    solvers.floquet.monodromy to 1e-10 (both Gauss-Legendre, same K(tau) meaning); the sampled
    period closes to 1e-12. Returned type: a SteadyState with the multipliers added."""
    need_cvode()
    s = make()
    orb = periodic_orbit(s, samples=64)
    assert isinstance(orb, PeriodicOrbit) and isinstance(orb, SteadyState)
    assert orb.method == "linear" and orb.multiple == 1 and orb.x.shape == (64, s.n)
    assert np.allclose(orb.t, np.arange(64) * s.period / 64, rtol=0, atol=1e-14)
    assert orb.closure <= 1e-12
    ss = steady_state(s, backend="cvode", tol=1e-9, rtol=1e-10)
    assert _rel(orb.x, ss.x) <= TARGET and _rel(orb.v, ss.v) <= TARGET
    hb = solve_ltv(s, 30)
    assert _rel(orb.x, hb.response(orb.t)) <= TARGET
    assert _rel(orb.v, hb.response(orb.t, 1)) <= TARGET
    mu = np.linalg.eigvals(monodromy(s))
    assert _same_multipliers(orb.multipliers, mu) <= 1e-10
    assert np.all(np.diff(np.abs(orb.multipliers)) <= 1e-15)     # sorted by modulus
    assert orb.is_stable() and orb.max_multiplier < 1


def test_augmented_system_carries_the_forced_response():
    """The augmented system's monodromy holds Phi in its [x, v] block and, in the column of the
    constant coordinate, the forced response from rest: equal to solvers.floquet.monodromy of the
    unforced system and to a CVODE run from rest (rtol 1e-11) to 1e-8 of the response."""
    from solvers.ode import integrate
    need_cvode()
    s = two_inertia_ltv(omega=0.5, n_tau=N_TAU)
    n = s.n
    Y = monodromy(augmented(s))
    idx = np.r_[0:n, n + 1:2 * n + 1]
    assert np.max(np.abs(Y[np.ix_(idx, idx)] - monodromy(s))) <= 1e-11
    tr = integrate(s, (0.0, s.period), np.zeros(n), np.zeros(n), backend="cvode", rtol=1e-11)
    yf = np.concatenate([tr.x_final, tr.v_final])
    assert _rel(Y[idx, n], yf) <= 1e-8


def test_orbit_inside_a_mathieu_tongue_is_found_and_reported_unstable():
    """Undamped Mathieu oscillator at omega = 2 (principal parametric resonance of the unit
    natural frequency; eps = 0.3 puts it inside the tongue): the transient never settles, but the
    periodic orbit exists (the multipliers are real, near -1, not +1) and equals harmonic balance
    (H = 30) to 1e-6; max |mu| > 1 (measured 1.7) and the multipliers equal floquet's."""
    s = mathieu(2.0, zeta=0.0)
    orb = periodic_orbit(s)
    hb = solve_ltv(s, 30)
    assert _rel(orb.x, hb.response(orb.t)) <= TARGET
    assert orb.max_multiplier > 1.1 and not orb.is_stable()
    assert _same_multipliers(orb.multipliers, np.linalg.eigvals(monodromy(s))) <= 1e-9
    assert orb.closure <= 1e-10


def test_rigid_body_mode_is_split_off_and_a_mean_load_on_it_raises():
    """Two free inertias coupled by a modulated spring (no grounding: the mean stiffness is
    singular, a rigid-body mode has the double multiplier 1). Issue 13 item 17: the free motion
    decouples exactly, so it is split off (zero mean displacement) and the orbit equals harmonic
    balance; the multipliers hold the double 1. A mean load on the free motion has no periodic
    solution: a SolverError naming it."""
    Kc = np.array([[1.0, -1.0], [-1.0, 1.0]])
    K = (1 + 0.3 * np.cos(TAU))[:, None, None] * Kc
    F = (0.1 * np.cos(TAU))[:, None] * np.array([1.0, -1.0])[None]
    s = PeriodicSystem(np.diag([1.0, 2.0]), 0.02 * Kc, K, F, omega=0.8)
    orb = periodic_orbit(s)
    assert _rel(orb.x, solve_ltv(s, 30).response(orb.t)) <= TARGET
    assert np.sum(np.abs(orb.multipliers - 1.0) < 1e-9) == 2
    assert _same_multipliers(orb.multipliers, np.linalg.eigvals(monodromy(s))) <= 1e-6
    loaded = PeriodicSystem(s.M, s.C, K, F + 0.05, omega=0.8)
    with pytest.raises(SolverError, match=r"mean load .* free rigid-body motion"):
        periodic_orbit(loaded)


def test_method_transient_delegates_to_steady_state():
    """method="transient" is the integrate-until-steady path: same orbit as steady_state, and
    as the linear solve to 1e-6."""
    need_cvode()
    s = mathieu(0.7)
    tr = periodic_orbit(s, method="transient", backend="cvode", tol=1e-9, rtol=1e-10)
    assert tr.method == "transient" and tr.n_periods > 10 and tr.multipliers.size == 0
    assert _rel(tr.x, periodic_orbit(s).x) <= TARGET
    with pytest.raises(ValueError, match="nonlinear"):
        periodic_orbit(backlash_oscillator(1.0), method="linear")
    with pytest.raises(ValueError, match="method"):
        periodic_orbit(s, method="bogus")


# ---------------------------------------------------------------------------- NLTV
W_LOSS = 1.0          # clearance oscillator (F_a = 0.05): resonant branch with contact loss


@pytest.fixture(scope="module")
def loss_orbit():
    """Newton shooting from a 10-period transient (no start given), CVODE sampling."""
    need_cvode()
    return periodic_orbit(backlash_oscillator(W_LOSS), backend="cvode")


def test_newton_orbit_with_contact_loss_equals_hb_and_transient(loss_orbit):
    """Kahraman-Singh clearance oscillator at Omega = 1 on a branch with contact loss
    (separation and re-contact events every period): Newton on the period map converges
    quadratically (defects below 1e-10 within 6 iterations) and the orbit equals HB at H = 320
    (5120 AFT samples) to the target 1e-6 of the peak response, displacement and velocity
    (measured 6e-9 and 1.2e-7, HB truncation: the velocity harmonics of a piecewise-linear
    response decay one order slower, 8e-6 at H = 80), HB at H = 80 in displacement (1.1e-7),
    and the transient steady state (CVODE rtol 1e-11, section tol 1e-10) to 1e-6. It is stable:
    max |mu| < 1 (measured 0.73), and the multipliers agree with Hill's method on the HB
    solution to 1e-3 (Hill's first-order error in the switching times)."""
    orb = loss_orbit
    s = backlash_oscillator(W_LOSS)
    assert orb.method == "newton" and orb.error <= 1e-10 and orb.iterations <= 6
    assert {"separation", "recontact"} <= set(orb.events.kind.tolist())
    assert orb.closure <= 1e-7            # CVODE rtol 1e-10 over the sampled period
    hb = solve_hb(s, HarmonicBasis(1, 320, n_time=5120))
    assert _rel(orb.x, hb.response(orb.t)) <= TARGET
    assert _rel(orb.v, hb.response(orb.t, 1)) <= TARGET
    hb80 = solve_hb(s, HarmonicBasis(1, 80, n_time=1280))
    assert _rel(orb.x, hb80.response(orb.t)) <= TARGET
    ss = steady_state(s, backend="cvode", tol=1e-10, rtol=1e-11)
    assert _rel(orb.x, ss.x) <= TARGET and _rel(orb.v, ss.v) <= TARGET
    assert orb.is_stable() and orb.max_multiplier < 0.9
    assert _same_multipliers(orb.multipliers, hill_solution(s, hb80).multipliers) <= 1e-3


def test_newton_from_hb_state_and_linear_regime_multipliers():
    """On the low branch (Omega = 0.6, permanent contact) the orbit is that of the linear
    oscillator x'' + 2 zeta x' + x - 1 = F(t): Newton started from a coarse HB state (H = 10)
    converges, the multipliers are the closed form exp((-zeta +- i sqrt(1 - zeta^2)) T) to 1e-8
    and the state equals the closed-form frequency response to 1e-6."""
    need_cvode()
    W, zeta, Fm, Fa = 0.6, 0.05, 0.1, 0.05
    s = backlash_oscillator(W)
    hb = solve_hb(s, 10)
    x0, v0 = hb.state(0.0)
    orb = periodic_orbit(s, x0=x0, v0=v0, backend="cvode")
    assert orb.iterations <= 3 and not len(orb.events)
    T = 2 * np.pi / W
    lam = -zeta + 1j * np.sqrt(1 - zeta ** 2)
    assert _same_multipliers(orb.multipliers, np.exp(np.array([lam, np.conj(lam)]) * T)) <= 1e-8
    X = Fa * W ** 2 / (1 - W ** 2 + 2j * zeta * W)
    x_ref = 1 + Fm + (X * np.exp(1j * W * orb.t)).real
    assert _rel(orb.x[:, 0], x_ref) <= TARGET


def test_newton_failure_names_omega_iteration_and_defect():
    """No convergence within max_iter: SolverError with omega, iteration and defect."""
    s = backlash_oscillator(W_LOSS)
    with pytest.raises(SolverError, match=r"omega = 1\b.*iteration 0.*defect"):
        periodic_orbit(s, x0=np.array([3.0]), v0=np.array([0.0]), max_iter=0, backend="scipy")


def test_default_step_is_converged_on_a_stiff_multimode_model():
    """random_ltv with 11 modes over 0.3..30 omega and 2 % damping (the benchmark's model): the
    default Gauss-Legendre step (h w_fast = 0.5) gives orbit and multipliers within 1e-11 of a
    run at 0.1 (measured ~1e-14), and the slowest mode's multiplier is the damped one
    (|mu| ~ exp(-zeta 0.3 omega T) = 0.96)."""
    s = random_ltv(n=11, zeta=0.02)
    a = periodic_orbit(s, propagator="gauss")
    b = periodic_orbit(s, propagator="gauss", h_omega=0.1)
    assert a.backend == "gauss8"
    assert np.max(np.abs(a.x - b.x)) <= 1e-11 * np.ptp(b.x)
    assert np.max(np.abs(a.multipliers - b.multipliers)) <= 1e-11
    assert 0.95 < a.max_multiplier < 0.97


@pytest.mark.parametrize("name, make", [
    ("random_ltv, 11 modes", lambda: random_ltv(n=11, zeta=0.02)),
    ("two-inertia LTV", two_inertia_ltv),
    ("forced Mathieu", lambda: mathieu(1.3)),
])
def test_magnus_propagators_equal_gauss_legendre(name, make):
    """The default propagator (sixth-order Magnus at solvers.shooting.MAGNUS_STEP_FACTOR times
    its stability step rule; the exponential carries the oscillation) against 8th-order
    Gauss-Legendre at h w_fast = 0.1 (converged to ~1e-14, test above): two independent
    integrators of the same augmented system. Orbit (x and v) within 1e-11 of its
    peak-to-peak and multipliers within 1e-11; measured 7e-15..7e-13 and 5e-15..5e-14 on these
    three models (the stability rule alone, factor 1, gives 1.6e-10 and 4e-10 on the last two:
    the test fails there, as it does for a wrong forcing column, step boundary or state
    scaling)."""
    s = make()
    got = periodic_orbit(s, samples=48)
    ref = periodic_orbit(s, propagator="gauss", h_omega=0.1, samples=48)
    assert got.backend == "magnus6" and ref.backend == "gauss8"
    assert np.max(np.abs(got.x - ref.x)) <= 1e-11 * np.ptp(ref.x), name
    assert np.max(np.abs(got.v - ref.v)) <= 1e-11 * np.ptp(ref.v), name
    assert np.max(np.abs(got.multipliers - ref.multipliers)) <= 1e-11, name


def test_unknown_propagator_is_refused():
    with pytest.raises(ValueError, match=r"propagator = 'rk4': one of 'magnus', 'gauss'"):
        periodic_orbit(mathieu(1.3), propagator="rk4")
