"""Numba kernels of solvers.ode against plain NumPy references written here.

The references use the public evaluation of the system (``PeriodicSystem.K/F``: trigonometric
interpolation; ``DeadZoneSprings``: its force law) or textbook formulas, never the kernels'
Fourier stacks. Tolerances are round-off level (fastmath reorders sums), stated per test.
"""

import numpy as np
import pytest

from solvers.nonlinear import DeadZoneSprings
from solvers.ode import compile_system
from solvers.ode import newmark_kernels as nk
from solvers.ode import rhs_kernels as rk
from solvers.ode.backend_newmark import coefficients
from solvers.periodic import PeriodicSystem


def _lin(samples, tau):
    """Periodic linear interpolation of samples (n_tau, m) at phase tau (reference)."""
    n_tau = samples.shape[0]
    s = (tau % (2 * np.pi)) / (2 * np.pi) * n_tau
    i0 = int(np.floor(s)) % n_tau
    w = s - np.floor(s)
    return (1 - w) * samples[i0] + w * samples[(i0 + 1) % n_tau]


def _system(n_tau, n=4, seed=0, springs=True):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, n))
    M = A @ A.T / n + np.eye(n)
    K = rng.normal(size=(n_tau, n, n))
    K = 0.5 * (K + K.transpose(0, 2, 1)) + 5 * np.eye(n)[None]
    nl = None
    if springs:
        nl = DeadZoneSprings(rng.normal(size=(2, n)), 1 + np.abs(rng.normal(size=(6, 2))),
                             0.1 * rng.normal(size=(3, 2)), backlash=[0.4, np.inf],
                             c_samples=0.1 + np.abs(rng.normal(size=(6, 2))))
    return PeriodicSystem(M, 0.1 * M, K, rng.normal(size=(n_tau, n)), 2.0, nonlinear=nl)


def _branch_force(nl, x, v, tau, mode):
    """Spring forces on a given branch (reference of the frozen-mode law)."""
    d = nl.B @ x - _lin(nl.e_samples, tau)
    k = _lin(nl.k_samples, tau)
    c = _lin(nl.c_samples, tau)
    shift = np.where(mode == -1, np.where(np.isfinite(nl.backlash), nl.backlash, 0.0), 0.0)
    act = mode != 0
    return np.where(act, k * (d + shift) + c * (nl.B @ v), 0.0), k * act, c * act


@pytest.mark.parametrize("n_tau", [1, 15, 16])
@pytest.mark.parametrize("low_rank", [False, True])
def test_stiffness_and_forcing_match_periodic_system(n_tau, low_rank):
    """K(tau), F(tau) from the Fourier stacks (dense, or mean + low-rank factors of the
    harmonics) equal PeriodicSystem.K/F (trigonometric interpolation, Nyquist term of even
    grids dropped) to 1e-13 relative: same harmonics, only summation order differs."""
    s = _system(n_tau)
    m = compile_system(s, low_rank=low_rank)
    for tau in (0.0, 0.37, 2.9, -1.3, 11.0):
        K_ref, F_ref = s.K(tau), s.F(tau)
        assert np.max(np.abs(m.K_at(tau) - K_ref)) <= 1e-13 * np.max(np.abs(K_ref))
        assert np.max(np.abs(m.F_at(tau) - F_ref)) <= 1e-13 * np.max(np.abs(F_ref))


def test_low_rank_split_of_coupling_stiffness():
    """A 12-DOF model whose stiffness varies on two coupling springs: the automatic split
    finds rank 2 and reproduces PeriodicSystem.K to 1e-13 relative (SVD truncation at
    1e-13 of the largest singular value)."""
    from solvers.ode.examples import random_ltv
    s = random_ltv(n=12, seed=3, n_couplings=2)
    m = compile_system(s)
    assert m.low_rank == 2 and m.D.shape[0] == 1
    for tau in (0.0, 1.7, 4.4):
        assert np.max(np.abs(m.K_at(tau) - s.K(tau))) <= 1e-13 * np.max(np.abs(s.K(tau)))


def test_stack_kernels_match_einsum():
    """stack_matrix/matvec/vector equal their einsum definitions to 1e-13 (round-off)."""
    rng = np.random.default_rng(1)
    A, F, x = rng.normal(size=(5, 6, 6)), rng.normal(size=(5, 6)), rng.normal(size=6)
    w = np.empty(5)
    rk.phase_weights(0.7, np.array([1, 3]), w)
    assert np.allclose(w, [1, np.cos(0.7), np.sin(0.7), np.cos(2.1), np.sin(2.1)], atol=1e-15)
    out = np.empty((6, 6))
    rk.stack_matrix(w, A, out)
    assert np.allclose(out, np.einsum("m,mij->ij", w, A), rtol=0, atol=1e-13)
    y = np.empty(6)
    rk.stack_matvec(w, A, x, y)
    assert np.allclose(y, np.einsum("m,mij,j->i", w, A, x), rtol=0, atol=1e-13)
    rk.stack_vector(w, F, y)
    assert np.allclose(y, w @ F, rtol=0, atol=1e-13)


def test_spring_samples_and_forces_match_dead_zone_springs():
    """Interpolated k, e, c and the spring forces (sign-based branch) equal
    DeadZoneSprings.stiffness/separation/spring_forces to 1e-13: same formulas; includes
    phases < 0 and > 2 pi and a spring without back side."""
    s = _system(8)
    nl, m = s.nonlinear, compile_system(s)
    rng = np.random.default_rng(2)
    for tau in (-0.4, 0.0, 1.1, 6.5, 20.0):
        k, e, c = np.empty(2), np.empty(2), np.empty(2)
        rk.spring_samples(tau, m.S, k, e, c)
        assert np.allclose(k, nl.stiffness(tau), atol=1e-13)
        assert np.allclose(e, nl.separation(tau), atol=1e-13)
        assert np.allclose(c, _lin(nl.c_samples, tau), atol=1e-13)
        for _ in range(5):
            x, v = rng.normal(size=4), rng.normal(size=4)
            f, ka, ca = np.empty(2), np.empty(2), np.empty(2)
            rk.spring_forces(tau, x, v, m.B, m.S, m.clearance, np.zeros(2, np.int64), False,
                             f, ka, ca)
            assert np.allclose(f, nl.spring_forces(x, v, tau), atol=1e-12)
            mode = rng.integers(-1, 2, size=2)
            mode[1] = max(mode[1], 0)                  # spring 1 has no back side
            rk.spring_forces(tau, x, v, m.B, m.S, m.clearance, mode, True, f, ka, ca)
            f_ref, k_ref, c_ref = _branch_force(nl, x, v, tau, mode)
            assert np.allclose(f, f_ref, atol=1e-12)
            assert np.allclose(ka, k_ref, atol=1e-13) and np.allclose(ca, c_ref, atol=1e-13)


def test_exit_functions_follow_the_gaps():
    """Exit functions are DeadZoneSprings.gaps signed per branch (delta on the front branch,
    -delta and delta + b when open, -(delta + b) on the back branch; 1 when inactive), exact
    to 1e-13; spring_modes equals DeadZoneSprings.state."""
    s = _system(8)
    nl, m = s.nonlinear, compile_system(s)
    rng = np.random.default_rng(3)
    for _ in range(10):
        x, tau = rng.normal(size=4), rng.uniform(0, 7)
        gaps = nl.gaps(x, tau)                    # [d0, d1, d0 + b0, 1]
        d = gaps[:2]
        st = np.empty(2, dtype=np.int64)
        rk.spring_modes(d, m.clearance, st)
        assert np.array_equal(st, nl.state(d))
        g = m.exit_functions(tau, x, np.array([1, 0]))
        assert np.allclose(g, [d[0], 1.0, -d[1], 1.0], atol=1e-13)
        g = m.exit_functions(tau, x, np.array([0, 1]))
        assert np.allclose(g, [-d[0], gaps[2], d[1], 1.0], atol=1e-13)
        g = m.exit_functions(tau, x, np.array([-1, 1]))
        assert np.allclose(g, [1.0, -gaps[2], d[1], 1.0], atol=1e-13)


def test_root_functions_are_exit_functions_and_guard():
    """CVODE's root functions: the exit functions, then max_norm - max |x| (exact)."""
    s = _system(8)
    m = compile_system(s)
    x, v, mode = np.array([0.3, -2.0, 0.1, 0.5]), np.ones(4), np.array([1, 0], np.int64)
    g = np.empty(5)
    rk.root_functions(0.7, np.concatenate([x, v]), m.B, m.S, m.clearance, mode, 4, 10.0, g)
    assert np.allclose(g[:4], m.exit_functions(0.7, x, mode), atol=1e-14) and g[4] == 8.0


def test_any_bad_sees_nan_inf_and_size():
    """any_bad detects NaN and inf through fastmath (bit test) and |x| > max_abs."""
    assert not rk.any_bad(np.array([0.0, -3.0, 1e10]), 1e11)
    assert rk.any_bad(np.array([0.0, np.nan]), 1e300)
    assert rk.any_bad(np.array([-np.inf, 1.0]), 1e300)
    assert rk.any_bad(np.array([2.0, 1.0]), 1.5)


@pytest.mark.parametrize("low_rank", [False, True])
def test_rhs_and_jacobian_match_numpy(low_rank):
    """Acceleration equals solve(M, F - C v - K x - B^T f) with PeriodicSystem.K/F and
    DeadZoneSprings.force (1e-12 relative); the Jacobian equals the block matrix
    [[0, I], [-M^-1 (K + dF/dx), -M^-1 (C + dF/dv)]] with DeadZoneSprings.jacobian (1e-12):
    round-off of n = 4 sums. Both stiffness representations (dense, low-rank factors)."""
    s = _system(9)
    nl, m = s.nonlinear, compile_system(s, low_rank=low_rank)
    rng = np.random.default_rng(4)
    for _ in range(5):
        x, v, tau = rng.normal(size=4), rng.normal(size=4), rng.uniform(-3, 9)
        mode = np.zeros(2, dtype=np.int64)
        a_ref = np.linalg.solve(s.M, s.F(tau) - s.C @ v - s.K(tau) @ x - nl.force(x, v, tau))
        a = m.accel(tau, x, v, mode, frozen=False)
        assert np.max(np.abs(a - a_ref)) <= 1e-12 * max(1, np.max(np.abs(a_ref)))
        y = np.concatenate([x, v])
        J = m.jac(tau, y, mode, frozen=False)
        dfx, dfv = nl.jacobian(x, v, tau)
        Mi = np.linalg.inv(s.M)
        J_ref = np.block([[np.zeros((4, 4)), np.eye(4)],
                          [-Mi @ (s.K(tau) + dfx), -Mi @ (s.C + dfv)]])
        assert np.max(np.abs(J - J_ref)) <= 1e-12 * np.max(np.abs(J_ref))
        yd = m.rhs(tau, y, mode, frozen=False)
        assert np.allclose(yd, np.concatenate([v, a_ref]), rtol=0,
                           atol=1e-12 * np.max(np.abs(a_ref)))


@pytest.mark.parametrize("n", [1, 7, 30])
def test_lu_matches_numpy_solve(n):
    """lu_factor/lu_solve solve a random well-conditioned system like numpy.linalg.solve to
    1e-12 relative (pivoted LU; cond < 1e3 here)."""
    rng = np.random.default_rng(n)
    A = rng.normal(size=(n, n)) + n * np.eye(n)
    b = rng.normal(size=n)
    LU, piv = A.copy(), np.zeros(n, dtype=np.int64)
    assert nk.lu_factor(LU, piv)
    z = b.copy()
    nk.lu_solve(LU, piv, z)
    ref = np.linalg.solve(A, b)
    assert np.max(np.abs(z - ref)) <= 1e-12 * np.max(np.abs(ref))


def test_hermite_reproduces_cubics():
    """The cubic Hermite interpolant is exact for a cubic and its derivative (1e-13)."""
    p = np.poly1d([0.3, -1.2, 0.5, 2.0])
    t0, h = 0.4, 0.25
    x0, v0 = np.array([p(t0)]), np.array([p.deriv()(t0)])
    x1, v1 = np.array([p(t0 + h)]), np.array([p.deriv()(t0 + h)])
    xo, vo = np.empty(1), np.empty(1)
    for s in (0.0, 0.3, 0.77, 1.0):
        nk.hermite(s, h, x0, v0, x1, v1, xo, vo)
        assert abs(xo[0] - p(t0 + s * h)) < 1e-13
        assert abs(vo[0] - p.deriv()(t0 + s * h)) < 1e-13


def _ga_reference(s, x, v, a, R, h, tau1, mode, params):
    """One generalized-alpha step in NumPy (exact solve of the linear step equation)."""
    am, af, beta, gamma = params
    nl = s.nonlinear
    xp = x + h * v + h * h * (0.5 - beta) * a
    vp = v + h * (1 - gamma) * a

    def resid(a1):
        x1, v1 = xp + beta * h * h * a1, vp + gamma * h * a1
        f = nl.B.T @ _branch_force(nl, x1, v1, tau1, mode)[0]
        R1 = s.C @ v1 + s.K(tau1) @ x1 + f - s.F(tau1)
        return s.M @ ((1 - am) * a1 + am * a) + (1 - af) * R1 + af * R, R1, x1, v1

    r0 = resid(np.zeros_like(a))[0]
    J = np.column_stack([resid(e)[0] - r0 for e in np.eye(len(a))])
    a1 = np.linalg.solve(J, -r0)
    _, R1, x1, v1 = resid(a1)
    return x1, v1, a1, R1


@pytest.mark.parametrize("chord, low_rank", [(False, False), (True, False), (True, True)])
def test_newmark_steps_match_numpy_reference(chord, low_rank):
    """Ten generalized-alpha steps of the kernel (exact Jacobian, or chord iteration on the
    mean-stiffness matrix to newton_tol = 1e-14) equal a NumPy implementation of the scheme
    on an LTV system with springs on fixed branches, to 1e-10 relative (the chord iteration
    stops at 1e-14 increments; the rest is round-off)."""
    s = _system(12, seed=5)
    m = compile_system(s, low_rank=low_rank)
    am, af, beta, gamma = coefficients(0.8)
    params = np.array([am, af, beta, gamma, 1e-14, 50.0])
    mode = np.array([1, 0], dtype=np.int64)
    h, t0, tau_of = 0.05, 0.3, (lambda t: 2.0 * t)
    x = np.array([0.1, -0.2, 0.05, 0.3])
    v = np.array([0.0, 0.4, -0.1, 0.2])
    a = m.accel(tau_of(t0), x, v, mode, True)
    R = -(s.M @ a)
    xr, vr, ar, Rr = x.copy(), v.copy(), a.copy(), R.copy()
    for k in range(10):
        xr, vr, ar, Rr = _ga_reference(s, xr, vr, ar, Rr, h, tau_of(t0 + (k + 1) * h), mode,
                                       (am, af, beta, gamma))
    J_lu, piv = np.empty((4, 4)), np.zeros(4, dtype=np.int64)
    kbar = m.S[0].mean(axis=0) * (mode != 0)
    cbar = m.S[2].mean(axis=0) * (mode != 0)
    nk.step_matrix(m.M, m.C, m.K_stack[0], m.B, m.Bt, kbar, cbar, 1 - am,
                   (1 - af) * beta * h * h, (1 - af) * gamma * h, J_lu)
    J_ref = ((1 - am) * s.M + (1 - af) * beta * h * h * (m.K_stack[0] + m.Bt @ np.diag(kbar)
             @ m.B) + (1 - af) * gamma * h * (s.C + m.Bt @ np.diag(cbar) @ m.B))
    assert np.allclose(J_lu, J_ref, rtol=0, atol=1e-13 * np.max(np.abs(J_ref)))
    nk.lu_factor(J_lu, piv)
    g = m.exit_functions(tau_of(t0), x, mode)
    info = np.zeros(5)
    status = nk.newmark_advance(10, t0, h, tau_of(t0 + h * np.arange(11)), x, v, a, R, g, m.M,
                                m.C, m.k_orders, m.D, m.U, m.Kc, m.V, m.f_orders, m.F_stack,
                                m.B, m.Bt, m.S, m.clearance, mode, True, params, J_lu, piv, chord,
                                np.zeros(0), np.zeros((0, 4)), np.zeros((0, 4)),
                                np.zeros(1, np.int64), False, 1e300, info)
    assert status == nk.DONE and info[0] == 10
    for got, ref in ((x, xr), (v, vr), (a, ar), (R, Rr)):
        assert np.max(np.abs(got - ref)) <= 1e-10 * np.max(np.abs(ref))


def test_schur_preconditioner_solves_the_newton_system():
    """schur_setup/schur_solve solve (I - gamma J) z = r for J = [[0, I], [-A, -Bc]] like
    numpy.linalg.solve on the 2n x 2n matrix, to 1e-12 relative (cond < 1e3 here)."""
    from solvers.ode import schur_kernels as sk
    rng = np.random.default_rng(7)
    n, gamma = 6, 0.05
    A = rng.normal(size=(n, n)) * 10
    Bc = rng.normal(size=(n, n))
    J = np.block([[np.zeros((n, n)), np.eye(n)], [-A, -Bc]])
    r = rng.normal(size=2 * n)
    S, piv, z = np.empty((n, n)), np.zeros(n, dtype=np.int64), np.empty(2 * n)
    assert sk.schur_setup(A, Bc, gamma, S, piv)
    sk.schur_solve(A, S, piv, gamma, r, z)
    ref = np.linalg.solve(np.eye(2 * n) - gamma * J, r)
    assert np.max(np.abs(z - ref)) <= 1e-12 * np.max(np.abs(ref))


def _modal_system(n=6, n_tau=9, seed=3, springs=True):
    """Modal coordinates: M = I, diagonal mean stiffness and damping, a periodic rank-2
    coupling and two dead-zone springs."""
    rng = np.random.default_rng(seed)
    tau = 2 * np.pi * np.arange(n_tau) / n_tau
    w2 = np.geomspace(1.0, 400.0, n)
    b = rng.normal(size=(2, n))
    k = 1 + 0.3 * np.cos(tau[:, None] + np.array([0.0, 1.0])[None])
    K = np.diag(w2)[None] + np.einsum("tj,ja,jb->tab", k, b, b)
    K = K - (K.mean(axis=0) - np.diag(np.diag(K.mean(axis=0))))[None]    # exact diagonal mean
    nl = None
    if springs:
        nl = DeadZoneSprings(rng.normal(size=(2, n)), 1 + np.abs(rng.normal(size=(6, 2))),
                             0.1 * rng.normal(size=(3, 2)), backlash=[0.4, np.inf],
                             c_samples=0.1 + np.abs(rng.normal(size=(6, 2))))
    return PeriodicSystem(np.eye(n), np.diag(0.04 * np.sqrt(w2)), K,
                          rng.normal(size=(n_tau, n)), 2.0, nonlinear=nl)


def test_cached_rhs_matches_rhs_first_order():
    """rhs_first_order_cached (mean + low-rank stiffness, core kept for the last phase) equals
    rhs_first_order to 1e-13 relative (round-off of n = 6 sums), on a cache miss, a hit at
    the same phase with another state, and a miss again (its modal form, diagonal mean
    stiffness and damping, is the packed modal_rhs: next tests)."""
    m = compile_system(_modal_system(), low_rank=True)
    assert m.MiD.shape[0] == 1 and m.low_rank > 0
    rng = np.random.default_rng(5)
    cache_tau = np.full(1, -1e300)
    core = np.zeros(m.Kc.shape[1:])
    for tau in (0.3, 0.3, 2.1, 2.1, -4.0):
        y = rng.normal(size=2 * m.n)
        for mode in (np.array([1, 0]), np.array([-1, 1])):
            ref = m.rhs(tau, y, mode, frozen=True)
            got = np.empty_like(ref)
            rk.rhs_first_order_cached(tau, y, m.k_orders, m.MiD, m.MiU, m.Kc, m.V, m.f_orders,
                                      m.MiF, m.MiC, m.B, m.MiBt, m.S, m.clearance, mode, True,
                                      cache_tau, core, got)
            assert cache_tau[0] == tau
            assert np.max(np.abs(got - ref)) <= 1e-13 * np.max(np.abs(ref))


@pytest.mark.parametrize("springs", [True, False])
def test_modal_preconditioner_solves_the_newton_system(springs):
    """modal_jacobian/modal_setup/modal_solve (Woodbury on diagonal + low rank) solve
    (I - gamma J) z = r with J = CompiledSystem.jac (the dense Jacobian, springs on their
    frozen branches) like numpy.linalg.solve on the 2n x 2n matrix, to 1e-11 relative
    (round-off; cond < 1e4 here)."""
    from solvers.ode import schur_kernels as sk
    from solvers.ode.backend_cvode import modal_structure
    m = compile_system(_modal_system(springs=springs), low_rank=True)
    assert modal_structure(m) == (True, "")
    n, nc, q = m.n, m.n_springs, m.Kc.shape[2]
    rng = np.random.default_rng(11)
    kd, cd = np.diag(m.MiD[0]).copy(), np.diag(m.MiC).copy()
    R = np.ascontiguousarray(np.concatenate([m.V, m.Bt], axis=1))
    p = R.shape[1]
    core, Uc = np.zeros(m.Kc.shape[1:]), np.zeros((n, q))
    kact, cact = np.zeros(nc), np.zeros(nc)
    dg, L, small, piv = np.zeros(n), np.zeros((n, p)), np.zeros((p, p)), np.zeros(p, np.int64)
    for tau, gamma in ((0.4, 0.05), (3.3, 0.3)):
        y, r, z = rng.normal(size=2 * n), rng.normal(size=2 * n), np.empty(2 * n)
        mode = np.array([1, -1])[:nc]
        sk.modal_jacobian(tau, y, m.k_orders, m.MiU, m.Kc, m.B, m.S, m.clearance, mode, True,
                          core, Uc, kact, cact)
        assert sk.modal_setup(kd, cd, Uc, m.MiBt, R, kact, cact, gamma, dg, L, small, piv)
        sk.modal_solve(kd, Uc, m.V, m.MiBt, m.B, kact, L, R, dg, small, piv, gamma, r, z)
        J = m.jac(tau, y, mode, frozen=True)
        ref = np.linalg.solve(np.eye(2 * n) - gamma * J, r)
        assert np.max(np.abs(z - ref)) <= 1e-11 * np.max(np.abs(ref))


def _pack(m, mode, Kc=None, max_norm=1e3):
    from solvers.ode import packed_kernels as pk
    return pk.ModalPack(m.k_orders, np.diag(m.MiD[0]).copy(), np.diag(m.MiC).copy(), m.MiU,
                        m.Kc if Kc is None else Kc, m.V, m.f_orders, m.MiF, m.B, m.MiBt, m.S,
                        m.clearance, 2.0, 0.7, mode, True, 2 * m.n_springs, max_norm)


@pytest.mark.parametrize("diagonal", [False, True])
def test_packed_modal_callbacks_match_the_unpacked_kernels(diagonal):
    """The packed callbacks (one buffer, phase tau = 2 t + 0.7) equal the unpacked kernels:
    the right-hand side the general rhs_first_order (dense mean stiffness and damping, no
    cache) to 1e-13 relative (round-off of n = 6 sums; with the core replaced by its
    diagonal, the diagonal-core kernel against rhs_first_order on that same core), the root
    functions exactly; a mode switched in the pack's ``mode`` view
    is what the kernels use; the counters count the calls."""
    from solvers.ode import packed_kernels as pk
    m = compile_system(_modal_system(), low_rank=True)
    Kc = m.Kc
    if diagonal:
        Kc = np.ascontiguousarray(Kc * np.eye(Kc.shape[1])[None])
    assert pk.diagonal_core(m.Kc) is False and pk.diagonal_core(Kc) is diagonal
    pack = _pack(m, [1, 0], Kc)
    assert pack.diagonal_core is diagonal
    rng = np.random.default_rng(9)
    for t, mode in ((0.1, [1, 0]), (0.1, [-1, 1]), (1.3, [-1, 1]), (-2.0, [0, 0])):
        pack.mode[:] = mode
        y = rng.normal(size=2 * m.n)
        ref, got = np.empty(2 * m.n), np.empty(2 * m.n)
        rk.rhs_first_order(2 * t + 0.7, y, m.k_orders, m.MiD, m.MiU, Kc, m.V, m.f_orders,
                           m.MiF, m.MiC, m.B, m.MiBt, m.S, m.clearance, np.array(mode), True,
                           ref)
        pk.modal_rhs(t, y, got, pack.F, pack.I)
        assert np.max(np.abs(got - ref)) <= 1e-13 * np.max(np.abs(ref))
        g_ref, g = np.empty(2 * m.n_springs + 1), np.empty(2 * m.n_springs + 1)
        rk.root_functions(2 * t + 0.7, y, m.B, m.S, m.clearance, np.array(mode),
                          2 * m.n_springs, 1e3, g_ref)
        pk.modal_root(t, y, g, pack.F, pack.I)
        assert np.array_equal(g, g_ref)
    assert pack.counts() == (4, 0, 4, 0)


@pytest.mark.parametrize("springs", [True, False])
@pytest.mark.parametrize("diagonal", [False, True])
def test_packed_modal_preconditioner_solves_the_newton_system(springs, diagonal):
    """modal_psetup / modal_psolve on the packed model (without springs the two-pass
    mesh_only_solve, with them schur_kernels.modal_solve) solve (I - gamma J) z = r with the
    dense Jacobian of the same model like numpy.linalg.solve, to 1e-11 relative (round-off;
    cond < 1e4 here); a setup with jok reuses the Jacobian at a new gamma."""
    from solvers.ode import packed_kernels as pk
    m = compile_system(_modal_system(springs=springs), low_rank=True)
    Kc = m.Kc
    if diagonal:
        Kc = np.ascontiguousarray(Kc * np.eye(Kc.shape[1])[None])
    nc = m.n_springs
    pack = _pack(m, [1, -1][:nc], Kc)
    rng = np.random.default_rng(12)
    n = m.n
    y = rng.normal(size=2 * n)
    K0 = np.diag(np.diag(m.MiD[0]))
    for t, gamma, jok in ((0.2, 0.05, False), (0.2, 0.3, True), (1.9, 0.3, False)):
        assert pk.modal_psetup(t, y, jok, gamma, pack.F, pack.I) == 0
        r, z = rng.normal(size=2 * n), np.empty(2 * n)
        pk.modal_psolve(r, z, gamma, pack.F, pack.I)
        tau = 2 * t + 0.7
        w = np.empty(1 + 2 * len(m.k_orders))
        rk.phase_weights(tau, m.k_orders, w)
        A = K0 + m.MiU @ np.einsum("m,mij->ij", w[1:], Kc) @ m.V.T
        Bc = np.diag(np.diag(m.MiC))
        if nc:
            f, ka, ca = np.empty(nc), np.empty(nc), np.empty(nc)
            rk.spring_forces(tau, y[:n], y[n:], m.B, m.S, m.clearance, np.array([1, -1]), True,
                             f, ka, ca)
            A = A + m.MiBt @ np.diag(ka) @ m.B
            Bc = Bc + m.MiBt @ np.diag(ca) @ m.B
        J = np.block([[np.zeros((n, n)), np.eye(n)], [-A, -Bc]])
        ref = np.linalg.solve(np.eye(2 * n) - gamma * J, r)
        assert np.max(np.abs(z - ref)) <= 1e-11 * np.max(np.abs(ref))
    assert pack.counts()[1] == 2 and pack.counts()[3] == 3


def test_packed_modal_path_integrates_springs_with_events_like_scipy():
    """CVODE on the packed modal path (default "modal" solver, diagonal modal matrices; two
    dead-zone springs, one with a back side, events located) against scipy BDF over 3
    periods from rest, both at rtol 1e-9: the same contact switches (16) and the states within
    1e-7 of their range (measured 6.4e-10, each backend erring by about its tolerance; with
    the spring modes not switched in the pack the check fails)."""
    from conftest import need_cvode
    from solvers.ode import integrate
    need_cvode()
    m = compile_system(_modal_system(), low_rank=True)
    t_eval = np.linspace(0.0, 3 * m.period, 301)
    x0 = np.zeros(m.n)
    cv = integrate(m, (0.0, t_eval[-1]), x0, backend="cvode", t_eval=t_eval, rtol=1e-9)
    sc = integrate(m, (0.0, t_eval[-1]), x0, backend="scipy", t_eval=t_eval, rtol=1e-9)
    assert cv.stats["linear_solver"] == "modal"
    assert cv.stats["n_events"] == sc.stats["n_events"] > 0
    span = np.max(np.abs(sc.x - sc.x[0]))
    assert np.max(np.abs(cv.x - sc.x)) <= 1e-7 * span
