"""The one dead-zone law (solvers.dead_zone), the one Fourier module (solvers.fourier) and the
one modal reduction (solvers.reduction), each against references written here."""

import numpy as np
import pytest

from solvers import dead_zone as dz
from solvers import fourier
from solvers import reduction
from solvers.errors import SolverError
from solvers.hb.aft import dead_zone_samples
from solvers.nonlinear import DeadZoneSprings
from solvers.ode import compile_system
from solvers.ode import rhs_kernels as rk
from solvers.periodic import PeriodicSystem


def law(d, b):
    """Hand-written dead zone: d (front), 0 (open), d + b (back, if b is finite)."""
    if d > 0:
        return d, 1
    if np.isfinite(b) and b >= 0 and d < -b:
        return d + b, -1
    return 0.0, 0


DELTAS = [-3.0, -2.0, -1.9999, -0.5, 0.0, 1e-300, 0.7]


@pytest.mark.parametrize("b", [2.0, 0.0, np.inf])
def test_dead_zone_law_equals_the_hand_written_law(b):
    """Scalar (njit), ufunc and the DeadZoneSprings / AFT / kernel callers give the hand-written
    law exactly (front, open, back; ``inf`` and, in kernels, ``-1`` for no back side)."""
    kb = b if np.isfinite(b) else -1.0
    for d in DELTAS:
        h, br = law(d, b)
        assert dz.contact_branch(d, kb) == br and dz.branch_deflection(d, kb, br) == h
        assert dz.contact_branch_array(d, b) == br and dz.dead_zone(d, b) == h
    d = np.array(DELTAS)
    ref = np.array([law(x, b)[0] for x in d])
    np.testing.assert_array_equal(dz.dead_zone(d[None, :], np.full((1, d.size), b)), ref[None])
    # the callers: one spring per delta, unit stiffness, rows = identity
    n = d.size
    springs = DeadZoneSprings(np.eye(n), np.ones((1, n)), backlash=b)
    np.testing.assert_array_equal(springs.spring_forces(d, np.zeros(n), 0.0), ref)
    np.testing.assert_array_equal(springs.state(d), [law(x, b)[1] for x in d])
    f, gx, _ = dead_zone_samples(springs, d[None, :], np.zeros((1, n)), np.zeros(1))
    np.testing.assert_array_equal(f[0], ref)
    np.testing.assert_array_equal(gx[0], [abs(law(x, b)[1]) for x in d])
    sysm = PeriodicSystem(np.eye(n), np.zeros((n, n)), np.eye(n)[None], np.zeros((1, n)), 1.0,
                          nonlinear=springs)
    m = compile_system(sysm)
    fk, ka, ca = np.empty(n), np.empty(n), np.empty(n)
    rk.spring_forces(0.0, d, np.zeros(n), m.B, m.S, m.clearance, np.zeros(n, np.int64), False,
                     fk, ka, ca)
    np.testing.assert_array_equal(fk, ref)


def test_fourier_interpolation_and_coefficients():
    """A trigonometric polynomial of degree 3 sampled 9 times: coefficients exact, interpolation
    exact anywhere, samples reproduced; the Nyquist term of an even grid is left out; linear
    interpolation is exact at the samples and at midpoints the mean of its neighbours."""
    x = lambda t: 1.5 + 2 * np.cos(t) - 0.5 * np.sin(3 * t)          # noqa: E731
    tau = 2 * np.pi * np.arange(9) / 9
    s = x(tau)
    c = fourier.fourier_coefficients(s, 4)
    np.testing.assert_allclose(c[4 + np.array([0, 1, -1, 3, -3, 4])],
                               [1.5, 1, 1, 0.25j, -0.25j, 0], atol=1e-14)
    t = np.linspace(0, 7, 11)
    np.testing.assert_allclose(fourier.trig_interpolate(s, t), x(t), atol=1e-13)
    np.testing.assert_allclose(fourier.trig_interpolate(s, 0.3), x(0.3), atol=1e-13)
    a, b = fourier.real_coefficients(s)
    np.testing.assert_allclose(a[:2], [1.5, 2], atol=1e-14)
    np.testing.assert_allclose(b[3], -0.5, atol=1e-14)
    even = np.cos(4 * 2 * np.pi * np.arange(8) / 8)                   # pure Nyquist
    np.testing.assert_allclose(fourier.trig_interpolate(even, 0.1), 0.0, atol=1e-15)
    np.testing.assert_allclose(fourier.harmonic(s, 3), 0.25j, atol=1e-14)
    np.testing.assert_allclose(fourier.linear_interpolate(s, tau[2]), s[2], atol=1e-14)
    np.testing.assert_allclose(fourier.linear_interpolate(s, tau[8] + np.pi / 9),
                               0.5 * (s[8] + s[0]), atol=1e-14)
    np.testing.assert_allclose(fourier.resample_linear(s, 18)[1::2],
                               0.5 * (s + np.roll(s, -1)), atol=1e-14)


def _chain(n_tau=16, free=True):
    """A spring chain of 4 unit masses (free-free: one rigid mode) with a periodic spring."""
    k = np.array([3.0, 1.0, 2.0])
    tau = 2 * np.pi * np.arange(n_tau) / n_tau
    K = np.zeros((n_tau, 4, 4))
    for t in range(n_tau):
        for j, kj in enumerate(k * (1 + 0.3 * np.cos(tau[t]) * (np.arange(3) == 1))):
            K[t, j:j + 2, j:j + 2] += kj * np.array([[1, -1], [-1, 1]])
    if not free:
        K[:, 0, 0] += 5.0
    M = np.diag([1.0, 2.0, 1.0, 0.5])
    return PeriodicSystem(M, np.zeros((4, 4)), K, np.ones((n_tau, 4)) * [1, 0, 0, -2], 1.0,
                          outputs={"y": np.array([[0, 1.0, -1.0, 0]])})


def test_reduction_rigid_mode_damping_and_truncation():
    """Free-free chain: one rigid mode (removed, leak at round-off), mass-normalised elastic
    modes; the modal damping matrix is exactly 2 zeta omega_k on the reduced diagonal and does
    not touch the rigid mode; truncation by count and frequency; the truncation error is zero
    with every mode and positive without the top one."""
    s = _chain()
    modes = reduction.mean_modes(s)
    assert modes.n_rigid == 1 and modes.n_elastic == 3
    np.testing.assert_allclose(modes.shapes.T @ s.M @ modes.shapes, np.eye(3), atol=1e-13)
    assert reduction.check_rigid(s, modes) < 1e-14
    s.C = reduction.modal_damping_matrix(s.M, modes, 0.05)
    red = reduction.reduce(s)
    np.testing.assert_allclose(red.system.C, np.diag(2 * 0.05 * modes.omega), atol=1e-14)
    np.testing.assert_allclose(np.abs(s.C @ modes.rigid).max(), 0, atol=1e-14)
    np.testing.assert_allclose(red.system.K_samples.mean(axis=0), np.diag(modes.omega ** 2),
                               atol=1e-12)
    assert red.system.M.tolist() == np.eye(3).tolist()
    assert reduction.reduce(s, n_modes=2).keep.tolist() == [0, 1]
    f1 = modes.frequencies_hz[1]
    assert reduction.reduce(s, max_frequency=f1 * 1.001).keep.tolist() == [0, 1]
    with pytest.raises(ValueError, match="max_frequency"):
        reduction.select_modes(modes.omega, max_frequency=0.5 * modes.frequencies_hz[0])
    assert reduction.truncation_error(s, modes, [0, 1, 2], s.outputs["y"][0]) == (0.0, 0.0)
    assert reduction.truncation_error(s, modes, [0, 1], s.outputs["y"][0])[0] > 0
    held = reduction.mean_modes(_chain(free=False))
    assert held.n_rigid == 0


def test_reduction_refuses_a_rigid_mode_that_a_sample_couples():
    """A rigid mode of the mean that one sample does not keep free (a spring to ground that
    averages out) is refused; so is damping acting on the rigid mode."""
    s = _chain()
    s.K_samples[:, 0, 0] += 1e-3 * np.cos(2 * np.pi * np.arange(16) / 16)
    with pytest.raises(SolverError, match="rigid-body motion"):
        reduction.reduce(s)
    s = _chain()
    s.C = 0.1 * s.M
    with pytest.raises(SolverError, match="damping acts on a rigid-body motion"):
        reduction.reduce(s)
