"""Harmonic balance of linear periodic (LTV) systems against the exact periodic solution.

Reference: for ``y' = A(t) y + g(t)`` with period ``T``, the periodic solution starts at
``y_p(0) = (I - Phi)^{-1} y_f(T)`` where ``Phi`` is the monodromy matrix and ``y_f`` the forced
response from rest, both integrated here with scipy's DOP853 at rtol 1e-13 (independent of
the harmonic-balance code and of :mod:`solvers.floquet`).
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from solvers.errors import SolverError
from solvers.hb import (HarmonicBasis, LTVOperator, PencilInverse, check_harmonics,
                        modal_reduction, solve_hb, solve_ltv, sweep_ltv, top_energy_fraction)
from solvers.periodic import PeriodicSystem

N_TAU = 16
TAU = 2 * np.pi * np.arange(N_TAU) / N_TAU


def two_inertia(omega, eps=0.3, k0=1.0, kg=0.5, e0=0.1, e1=0.05):
    """Two inertias coupled by ``k0 (1 + eps cos tau)`` acting on ``x1 - x2 - e(tau)``
    (imposed relative displacement ``e = e0 + e1 cos tau``), inertia 2 grounded by ``kg``,
    viscous coupling and grounded damping."""
    k = k0 * (1 + eps * np.cos(TAU))
    e = e0 + e1 * np.cos(TAU)
    Kc = np.array([[1.0, -1.0], [-1.0, 1.0]])
    K = k[:, None, None] * Kc + np.diag([0.0, kg])[None]
    F = (k * e)[:, None] * np.array([1.0, -1.0])[None]
    C = 0.02 * Kc + np.diag([0.0, 0.01])
    return PeriodicSystem(np.diag([1.0, 2.0]), C, K, F, omega=omega)


def exact_periodic(system, t_eval):
    """Exact periodic response at ``t_eval`` from the monodromy construction (DOP853)."""
    n = system.n
    T = system.period
    Minv = np.linalg.inv(system.M)

    def rhs(t, y):
        tau = system.omega * t
        K = system.K(tau)
        A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ K, -Minv @ system.C]])
        Y = y.reshape(2 * n, 2 * n + 1)
        dY = A @ Y
        dY[n:, -1] += Minv @ system.F(tau)
        return dY.reshape(-1)

    y0 = np.hstack([np.eye(2 * n), np.zeros((2 * n, 1))]).reshape(-1)
    sol = solve_ivp(rhs, (0, T), y0, method="DOP853", rtol=1e-13, atol=1e-16)
    Y = sol.y[:, -1].reshape(2 * n, 2 * n + 1)
    yp0 = np.linalg.solve(np.eye(2 * n) - Y[:, :-1], Y[:, -1])

    def rhs1(t, y):
        tau = system.omega * t
        a = Minv @ (system.F(tau) - system.C @ y[n:] - system.K(tau) @ y[:n])
        return np.concatenate([y[n:], a])

    sol = solve_ivp(rhs1, (0, T), yp0, method="DOP853", rtol=1e-13, atol=1e-16,
                    t_eval=t_eval, dense_output=False)
    return sol.y[:n].T, yp0


@pytest.mark.parametrize("omega", [0.45, 1.1, 2.3])
@pytest.mark.parametrize("method", ["banded", "gmres", "dense"])
def test_ltv_hb_equals_exact_periodic_solution(omega, method):
    """HB with H = 30 equals the exact periodic solution to 1e-9 (relative to the peak response).

    The stiffness modulation (eps = 0.3) makes the harmonics decay geometrically; at H = 30
    the truncation error is far below 1e-12, and DOP853 at rtol 1e-13 is accurate to ~1e-12,
    so 1e-9 leaves margin for the conditioning of (I - Phi) near the light-damped modes.
    """
    system = two_inertia(omega)
    T = system.period
    t = np.linspace(0, T, 17)
    x_ref, yp0 = exact_periodic(system, t)
    sol = solve_ltv(system, 30, method=method)
    x = sol.response(t)
    scale = np.abs(x_ref).max()
    assert np.abs(x - x_ref).max() <= 1e-9 * scale
    x0, v0 = sol.state(0.0)
    assert np.abs(np.concatenate([x0, v0]) - yp0).max() <= 1e-9 * np.abs(yp0).max()
    assert sol.residual_norm < 1e-11


def test_matrix_free_apply_and_band_storage_equal_assembled_operator():
    """The matrix-free product and the LAPACK band storage reproduce the assembled operator
    (1e-13 relative: the same numbers summed in another order), for a subharmonic basis
    (nu = 3) and a stiffness with several harmonics."""
    rng = np.random.default_rng(0)
    n = 3
    K = np.array([np.eye(n) * 2 + 0.3 * np.cos(t) * np.ones((n, n)) + 0.1 * np.sin(2 * t) * np.eye(n)
                  for t in TAU])
    system = PeriodicSystem(np.eye(n), 0.1 * np.eye(n), K, rng.normal(size=(N_TAU, n)), omega=1.7)
    basis = HarmonicBasis(n, 10, nu=3)
    op = LTVOperator(system, basis)
    assert op.p == 2
    A = op.dense().reshape(basis.size, basis.size)
    X = rng.normal(size=(21, n)) + 1j * rng.normal(size=(21, n))
    assert np.abs(op.apply(X).reshape(-1) - A @ X.reshape(-1)).max() <= 1e-13 * np.abs(A).max() * 10
    for rows in op._classes():
        ab, u = op.banded_class(rows)
        m = len(rows) * n
        full = np.zeros((m, m), dtype=complex)
        for j in range(m):
            for i in range(max(0, j - u), min(m, j + u + 1)):
                full[i, j] = ab[u + i - j, j]
        idx = (rows[:, None] * n + np.arange(n)[None]).reshape(-1)
        assert np.abs(full - A[np.ix_(idx, idx)]).max() <= 1e-14 * np.abs(A).max()
        # nothing couples different residue classes
        other = np.setdiff1d(np.arange(basis.size), idx)
        assert np.abs(A[np.ix_(idx, other)]).max() == 0.0


def test_subharmonic_basis_gives_the_forced_solution():
    """With nu = 2 the forced linear response is unchanged (to 1e-12) and its odd harmonics of
    omega/2 vanish: the reference is the nu = 1 solution, the uniqueness of the forced response
    of a non-resonant linear system is the theory."""
    system = two_inertia(1.1)
    s1 = solve_ltv(system, 15)
    s2 = solve_ltv(system, 30, nu=2)
    t = np.linspace(0, 2 * system.period, 23)
    assert np.abs(s1.response(t) - s2.response(t)).max() <= 1e-12 * np.abs(s1.response(t)).max()
    amp = s2.basis.harmonic_amplitudes(s2.z)
    assert amp[1::2].max() <= 1e-14 * amp.max()


def chain(N=30, eps=0.2, omega=0.15):
    """Fixed-free spring chain, one modulated spring near the root, forced at the tip."""
    k = np.ones(N)
    K0 = np.zeros((N, N))
    for i in range(N):
        K0[i, i] += k[i]
        if i + 1 < N:
            K0[i, i] += k[i + 1]
            K0[i, i + 1] = K0[i + 1, i] = -k[i + 1]
    dK = np.zeros((N, N))
    dK[0, 0] = eps
    Ks = K0[None] + np.cos(TAU)[:, None, None] * dK[None]
    F = np.zeros((N_TAU, N))
    F[:, -1] = 1.0 + 0.5 * np.cos(TAU)
    return PeriodicSystem(np.eye(N), 0.01 * K0 + 0.002 * np.eye(N), Ks, F, omega=omega)


def test_modal_truncation_converges_to_the_full_solution():
    """Projection on all modes reproduces the full HB solution to 1e-10 (a change of basis);
    truncated to the lowest modes, the error falls as more modes are kept (measured: 4.4e-2,
    1.9e-2, 9.6e-3 of the peak response for 4, 8, 12 modes). The bound 2e-2 at 12 modes: the
    omitted modes respond quasi-statically to the tip force, so the error is their static
    participation, which shrinks only slowly (no static correction is applied)."""
    system = chain()
    full = solve_ltv(system, 8)
    t = np.linspace(0, system.period, 9)
    x_full = full.response(t)
    scale = np.abs(x_full).max()
    errs = {}
    for m in (4, 8, 12, 30):
        red = solve_ltv(system, 8, modes=m)
        errs[m] = np.abs(red.response(t) - x_full).max() / scale
    assert errs[30] <= 1e-10
    assert errs[4] > errs[8] > errs[12]
    assert errs[12] < 2e-2
    red_sys, Phi = modal_reduction(system, 5)
    assert np.allclose(Phi.T @ system.M @ Phi, np.eye(5), atol=1e-12)


def test_harmonic_count_check_agrees_with_the_true_error():
    """check_harmonics calls H = 3 unconverged and H = 24 converged, in agreement with the
    true error against the exact periodic solution (> 1e-6 at H = 3, < 1e-10 at H = 24)."""
    system = two_inertia(0.45, eps=0.6)
    t = np.linspace(0, system.period, 17)
    x_ref, _ = exact_periodic(system, t)
    scale = np.abs(x_ref).max()
    lo = solve_ltv(system, 3)
    hi = solve_ltv(system, 24)
    err_lo = np.abs(lo.response(t) - x_ref).max() / scale
    err_hi = np.abs(hi.response(t) - x_ref).max() / scale
    assert err_lo > 1e-6 and err_hi < 1e-10
    c_lo = check_harmonics(system, lo, energy_tol=1e-12, change_tol=1e-8)
    c_hi = check_harmonics(system, hi, energy_tol=1e-12, change_tol=1e-8)
    assert not c_lo.converged and c_hi.converged
    assert c_lo.change > 1e-6 and c_hi.change < 1e-10
    assert top_energy_fraction(hi.z, hi.basis) < top_energy_fraction(lo.z, lo.basis)


def test_singular_operator_raises_solver_error_with_frequency():
    """An undamped oscillator forced exactly at resonance has no periodic solution: the banded
    solve must raise SolverError naming the frequency."""
    system = PeriodicSystem(np.eye(1), np.zeros((1, 1)), np.ones((1, 1, 1)),
                            np.cos(TAU)[:, None], omega=1.0)
    with pytest.raises(SolverError, match="omega = 1"):
        solve_ltv(system, 4, method="banded")


def test_solve_hb_on_linear_system_takes_the_direct_path():
    """solve_hb without a nonlinear force gives the same solution as solve_ltv (1e-13), and
    a Newton start from zero converges in one step (the residual is affine)."""
    system = two_inertia(1.1)
    a = solve_ltv(system, 12)
    b = solve_hb(system, 12)
    c = solve_hb(system, 12, z0=np.zeros(a.basis.size))
    assert np.abs(a.z - b.z).max() <= 1e-13 * np.abs(a.z).max()
    assert np.abs(a.z - c.z).max() <= 1e-12 * np.abs(a.z).max()
    assert c.iterations == 1


def test_pencil_inverse_equals_direct_block_inverses():
    """The companion-eigenvector form of (K0 + s C + s^2 M)^{-1} equals the directly inverted
    diagonal blocks at every harmonic (1e-10 relative; the eigenvector matrix of a damped chain
    is well conditioned)."""
    system = chain(N=12)
    basis = HarmonicBasis(12, 6, nu=2)
    op = LTVOperator(system, basis)
    P = PencilInverse(system.M, system.C, system.K_mean())
    rng = np.random.default_rng(5)
    X = rng.normal(size=(13, 12)) + 1j * rng.normal(size=(13, 12))
    ref = np.matmul(op.block_diagonal_inverse(), X[:, :, None])[:, :, 0]
    assert np.abs(P.apply(op.s, X) - ref).max() <= 1e-10 * np.abs(ref).max()
    assert P.matches(system)


def test_pencil_inverse_rejects_a_defective_pencil():
    """An undamped free (rigid-body) coordinate makes the companion matrix defective (a Jordan
    block at 0): PencilInverse must refuse it with SolverError rather than return garbage."""
    M = np.eye(2)
    K0 = np.array([[1.0, -1.0], [-1.0, 1.0]])
    with pytest.raises(SolverError, match="defective"):
        PencilInverse(M, np.zeros((2, 2)), K0)


def test_sweep_equals_independent_banded_solves():
    """sweep_ltv (GMRES with one pencil preconditioner for all frequencies) equals independent
    banded-LU solves point by point to 1e-11 (GMRES stops at a 1e-12 relative residual),
    including frequencies at the lightly damped resonances of the chain."""
    import dataclasses
    system = chain(N=20)
    omegas = np.linspace(0.05, 0.6, 12)
    sols = list(sweep_ltv(system, omegas, 10))
    for w, s in zip(omegas, sols):
        ref = solve_ltv(dataclasses.replace(system, omega=float(w)), 10, method="banded")
        assert abs(s.omega - w) == 0.0
        assert np.abs(s.z - ref.z).max() <= 1e-11 * np.abs(ref.z).max()
        assert s.residual_norm <= 1e-11


def stepped_chain(N=12, springs=(0, 3, 6, 9), depth=0.8, omega=0.3):
    """Chain whose springs ``springs`` jump between 1 and ``1 + depth`` (square waves of
    different duty and phase: several meshes with one/two-pair steps, strongly modulated)."""
    n_tau = 64
    tau = 2 * np.pi * np.arange(n_tau) / n_tau
    Ks = np.zeros((n_tau, N, N))
    for j, t in enumerate(tau):
        for i in range(N):
            k = 1.0
            if i in springs:
                duty, phase = 0.4 + 0.05 * springs.index(i), 0.9 * springs.index(i)
                k += depth * (np.mod(t + phase, 2 * np.pi) < 2 * np.pi * duty)
            Ks[j, i, i] += k
            if i > 0:
                Ks[j, i - 1, i - 1] += k
                Ks[j, i - 1, i] = Ks[j, i, i - 1] = -k
    F = np.zeros((n_tau, N))
    F[:, -1] = 1.0 + 0.3 * np.cos(tau)
    K0 = Ks.mean(axis=0)
    return PeriodicSystem(np.eye(N), 0.01 * K0 + 0.002 * np.eye(N), Ks, F, omega=omega)


def test_sweep_of_a_strongly_modulated_system_equals_the_dense_solve(monkeypatch):
    """Several stepped springs: the mean-stiffness pencil preconditioner needs more than 40
    GMRES products (beyond the old restart length, so the restart length matters), and the
    sweep still equals the dense direct solve to 1e-10 (GMRES stops at a 1e-12 relative
    residual; 1e-10 leaves room for the operator's conditioning near the resonances)."""
    import dataclasses
    system = stepped_chain()
    H = 20
    omegas = np.linspace(0.2, 0.5, 5)
    count = {"n": 0}
    apply = LTVOperator.apply

    def counted(self, X):
        count["n"] += 1
        return apply(self, X)

    monkeypatch.setattr(LTVOperator, "apply", counted)
    sols = list(sweep_ltv(system, omegas, H))
    assert count["n"] > 40 * len(omegas)
    monkeypatch.setattr(LTVOperator, "apply", apply)
    for w, s in zip(omegas, sols):
        sy = dataclasses.replace(system, omega=float(w))
        op = LTVOperator(sy, HarmonicBasis(sy.n, H, 1))
        ref = op.solve(method="dense")
        X = s.basis.to_complex(s.z)
        assert np.linalg.norm(X - ref) <= 1e-10 * np.linalg.norm(ref)


@pytest.mark.parametrize("nu", [1, 2])
def test_time_domain_stiffness_product_equals_the_harmonic_convolution(nu):
    """The stepped chain (64 stiffness samples, so every harmonic up to 2H/nu couples) with
    H = 20: the product through K(tau_j) on the FFT grid equals the convolution of the
    harmonics and the assembled operator to 1e-13 (both are exact; what is left is the
    round-off of two FFTs), for the forced (nu = 1) and a subharmonic (nu = 2) basis."""
    system = stepped_chain()
    basis = HarmonicBasis(system.n, 20, nu)
    op = LTVOperator(system, basis)
    assert op._time_domain and op.p >= 10 and op._grid >= 2 * 20 + nu * op.p + 1
    rng = np.random.default_rng(1)
    X = rng.normal(size=op.F.shape) + 1j * rng.normal(size=op.F.shape)
    Y_time = op.apply(X)
    op._time_domain = False
    Y_conv = op.apply(X)
    N = basis.size
    Y_dense = (op.dense().reshape(N, N) @ X.reshape(-1)).reshape(X.shape)
    scale = np.abs(Y_dense).max()
    assert np.abs(Y_time - Y_conv).max() <= 1e-13 * scale
    assert np.abs(Y_time - Y_dense).max() <= 1e-13 * scale
    # operators of a sweep built on the same harmonics share the grid stiffness
    import dataclasses
    from solvers.hb.operator import stiffness_and_forcing_harmonics
    harm = stiffness_and_forcing_harmonics(system, basis)
    a = LTVOperator(system, basis, harm)
    b = LTVOperator(dataclasses.replace(system, omega=0.4), basis, harm)
    assert a.stiffness_on_grid() is b.stiffness_on_grid()
    assert np.array_equal(a.stiffness_on_grid(), op.stiffness_on_grid())


@pytest.mark.parametrize("dtype", [float, complex])
def test_shared_gmres_equals_the_direct_solve(dtype):
    """solvers.gmres.gmres (the Krylov solver of the periodic HB and, compiled with a CSR
    product, of the quasi-periodic one): a nonsymmetric system of 200 unknowns with a Jacobi
    preconditioner, restarted every 15 products, reaches the 1e-12 residual and equals
    numpy.linalg.solve to 1e-10; capped at 5 products it reports a residual above the target
    (so the caller falls back)."""
    from solvers.gmres import gmres
    rng = np.random.default_rng(4)
    N = 200
    A = np.diag(np.linspace(1.0, 8.0, N)) + rng.normal(size=(N, N)) / np.sqrt(N)
    if dtype is complex:
        A = A + 1j * rng.normal(size=(N, N)) / np.sqrt(N)
    b = rng.normal(size=N).astype(dtype)
    d = 1.0 / np.diag(A)
    x, res, its = gmres(lambda v: A @ v, b, lambda v: d * v, rtol=1e-12, restart=15)
    ref = np.linalg.solve(A, b)
    assert res <= 1e-12 and its > 15
    assert np.abs(x - ref).max() <= 1e-10 * np.abs(ref).max()
    x, res, its = gmres(lambda v: A @ v, b, lambda v: d * v, rtol=1e-12, max_products=5)
    assert its == 5 and 1e-12 < res < 1.0


def test_sweep_keeps_a_nearby_pencil_where_the_damping_changes(monkeypatch):
    """A sweep whose damping and mean stiffness change with the parameter (a gyroscopic-like
    skew term p G and a softening -p^2 M_c, as the carrier-frame terms of a planetary set):
    with ``pencil_for`` giving the pencil of one anchor parameter for the whole range, the
    preconditioner is built once instead of at every point, and the solutions still equal the
    dense direct solves to 1e-10 (GMRES corrects the stale pencil; it stops at a 1e-12
    residual)."""
    import dataclasses
    import solvers.hb.solve as hs
    base = stepped_chain()
    n = base.n
    rng = np.random.default_rng(2)
    G = rng.normal(size=(n, n)) * 1e-3
    G = G - G.T
    Mc = 1e-3 * np.eye(n)

    def system_at(w):
        return dataclasses.replace(base, omega=float(w), C=base.C + w * G,
                                   K_samples=base.K_samples - w * w * Mc[None])
    omegas = np.linspace(0.2, 0.3, 4)
    built = {"n": 0}
    init = hs.PencilInverse.__init__

    def counted(self, *a, **k):
        built["n"] += 1
        init(self, *a, **k)
    monkeypatch.setattr(hs.PencilInverse, "__init__", counted)
    exact = list(sweep_ltv(system_at, omegas, 12))
    assert built["n"] == len(omegas)
    built["n"] = 0
    anchor = system_at(0.25)
    shared = {}

    def pencil_for(w):
        if "p" not in shared:
            shared["p"] = hs.PencilInverse(anchor.M, anchor.C, anchor.K_mean())
        return shared["p"]
    kept = list(sweep_ltv(system_at, omegas, 12, pencil_for=pencil_for))
    assert built["n"] == 1
    for w, a, b in zip(omegas, exact, kept):
        sy = system_at(w)
        ref = LTVOperator(sy, HarmonicBasis(n, 12, 1)).solve(method="dense")
        for s in (a, b):
            X = s.basis.to_complex(s.z)
            assert np.linalg.norm(X - ref) <= 1e-10 * np.linalg.norm(ref)
