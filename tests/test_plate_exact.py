"""Exact and independent 1-D references for the annular-plate Ritz body, and the checks
against them (paper section 4.1; CASES.md section 2).

References written here, independent of ``gearsim``:

* ``exact_frequencies``: the Kirchhoff plate equation solved exactly per nodal diameter ``n``,
  ``W = A J_n + B Y_n + C I_n + D K_n (lambda r)``, with clamped / free / elastic / line-mass
  edge conditions, 4x4 determinant, bracketed roots.
* ``kirchhoff_fe_frequencies``: radial Hermite-cubic finite elements of the same energy.
* ``mindlin_fe_frequencies``: radial quadratic finite elements of the Mindlin plate per ``n``.
"""

import math

import numpy as np
import pytest
from scipy import linalg, optimize, special

from gearsim.elements.bodies.plate import AnnularPlateBody, RingMass

# the paper's gear blank (Table 1, CASES.md section 1.2) and the Table 10 disks (t = 6.35 mm)
RO, RI, T_GEAR, T_DISK = 0.0894, 0.01998, 0.00625, 0.00635
E, NU, RHO = 201e9, 0.28, 7800.0


def rigidity(t, e=E, nu=NU):
    return e * t ** 3 / (12.0 * (1.0 - nu * nu))


# --------------------------------------------------------------------------- exact solution
def _derivatives(n, lam, r, with_second_kind=True):
    """``F[j, k] = d^k f_j(lambda r)/dr^k`` for f = J_n, Y_n, I_n, K_n (or J_n, I_n);
    ``lam`` may be an array (trailing axis)."""
    funcs = (special.jvp, special.yvp, special.ivp, special.kvp)
    if not with_second_kind:
        funcs = (special.jvp, special.ivp)
    x = lam * r
    return np.array([[f(n, x, k) * lam ** k for k in range(4)] for f in funcs])


def _edge_rows(F, n, nu, r, edge, omega2=0.0, D=1.0):
    """Two boundary-condition rows at radius r for the solution columns F.

    ``M = W2 + nu (W1/r - n^2 W/r^2)`` and ``V = W3 + W2/r - (1 + (2-nu) n^2) W1/r^2 +
    (3 - nu) n^2 W/r^3`` (``Wk`` the k-th r-derivative) are the radial moment and the
    Kirchhoff effective shear divided by ``-D``.
    edge: ``"clamped"``, ``"free"``, ``("inner_springs", k_w, k_slope)`` (``M_r = -k_slope W1``,
    ``V_r = k_w W`` at an inner edge), ``("outer_line_mass", mu)`` (``V_r = mu omega^2 W``).
    """
    W, W1, W2, W3 = F[:, 0], F[:, 1], F[:, 2], F[:, 3]
    M = W2 + nu * (W1 / r - n * n * W / r ** 2)
    V = W3 + W2 / r - (1 + (2 - nu) * n * n) * W1 / r ** 2 + (3 - nu) * n * n * W / r ** 3
    if edge == "clamped":
        return [W, W1]
    if edge == "free":
        return [M, V]
    if edge[0] == "inner_springs":
        return [M - edge[2] / D * W1, V + edge[1] / D * W]
    if edge[0] == "outer_line_mass":
        return [M, V + edge[1] * omega2 / D * W]
    raise ValueError(edge)


def _scaled_det(rows):
    """Determinant after positive row and column scalings (which keep its sign);
    rows: list of (n_cols, ...) arrays, trailing axes broadcast."""
    A = np.array(rows, dtype=float)
    A = np.moveaxis(A, (0, 1), (-2, -1)) if A.ndim > 2 else A
    A = A / np.abs(A).max(axis=-1, keepdims=True)
    A = A / np.abs(A).max(axis=-2, keepdims=True)
    return np.linalg.det(A)


def exact_frequencies(n, ro, ri, t, inner="clamped", outer="free", n_roots=3,
                      e=E, nu=NU, rho=RHO):
    """Lowest natural frequencies [Hz] with ``n`` nodal diameters of the annular (``ri > 0``)
    or solid (``ri = 0``) Kirchhoff plate, from sign changes of the frequency determinant in
    ``lambda ro`` (step 0.01), refined by Brent's method."""
    D = rigidity(t, e, nu)
    c = math.sqrt(D / (rho * t))

    def det(x):
        lam = np.asarray(x, dtype=float) / ro
        w2 = (lam * lam * c) ** 2
        if ri == 0.0:
            return _scaled_det(_edge_rows(_derivatives(n, lam, ro, False), n, nu, ro, outer,
                                          w2, D))
        rows = _edge_rows(_derivatives(n, lam, ri), n, nu, ri, inner, w2, D)
        rows += _edge_rows(_derivatives(n, lam, ro), n, nu, ro, outer, w2, D)
        return _scaled_det(rows)

    roots, x0 = [], 0.3
    while len(roots) < n_roots and x0 < 200.0:
        xs = x0 + 0.01 * np.arange(501)
        d = det(xs)
        roots += [optimize.brentq(lambda x: float(det(x)), xs[i], xs[i + 1], xtol=1e-14,
                                  rtol=1e-15)
                  for i in np.flatnonzero(np.sign(d[:-1]) != np.sign(d[1:]))]
        x0 = xs[-1]
    return np.array([(x / ro) ** 2 * c / (2 * math.pi) for x in roots[:n_roots]])


# --------------------------------------------------------------------------- 1-D Kirchhoff FE
def _hermite(xi, h):
    """Cubic Hermite shape functions (4,) and their 1st, 2nd r-derivatives on [0, h]."""
    N = np.array([1 - 3 * xi ** 2 + 2 * xi ** 3, h * (xi - 2 * xi ** 2 + xi ** 3),
                  3 * xi ** 2 - 2 * xi ** 3, h * (-xi ** 2 + xi ** 3)])
    dN = np.array([-6 * xi + 6 * xi ** 2, h * (1 - 4 * xi + 3 * xi ** 2),
                   6 * xi - 6 * xi ** 2, h * (-2 * xi + 3 * xi ** 2)]) / h
    d2N = np.array([-6 + 12 * xi, h * (-4 + 6 * xi), 6 - 12 * xi, h * (-2 + 6 * xi)]) / h ** 2
    return N, dN, d2N


def kirchhoff_fe_frequencies(n, ro, ri, t, n_el=48, n_modes=3, springs=None):
    """Radial Hermite-cubic FE of ``int [b0^2 + b1^2 + 2 nu b0 b1 + 2 (1-nu) b2^2] r dr`` with
    ``b = (W'', W'/r - n^2 W/r^2, n (W'/r - W/r^2))`` (the plate energy for ``W cos nb``);
    clamped at ``ri`` (or hub springs ``(k_w, k_slope)``), free at ``ro``. Solved in
    ``r / ro`` with ``D = rho t = 1`` for conditioning: ``omega^2 = D/(rho t ro^4) hat``."""
    D = rigidity(t)
    nodes = np.linspace(ri / ro, 1.0, n_el + 1)
    nd = 2 * (n_el + 1)
    K, M = np.zeros((nd, nd)), np.zeros((nd, nd))
    xg, wg = np.polynomial.legendre.leggauss(8)
    C = np.array([[1, NU, 0], [NU, 1, 0], [0, 0, 2 * (1 - NU)]])
    for e_ in range(n_el):
        a, b = nodes[e_], nodes[e_ + 1]
        h = b - a
        dofs = np.arange(2 * e_, 2 * e_ + 4)
        for x, w in zip(xg, wg):
            xi = 0.5 * (x + 1)
            r = a + h * xi
            N, dN, d2N = _hermite(xi, h)
            B = np.array([d2N, dN / r - n * n * N / r ** 2, n * (dN / r - N / r ** 2)])
            K[np.ix_(dofs, dofs)] += B.T @ C @ B * r * w * h / 2
            M[np.ix_(dofs, dofs)] += np.outer(N, N) * r * w * h / 2
    if springs is None:
        K, M = K[2:, 2:], M[2:, 2:]
    else:
        K[0, 0] += springs[0] * ro ** 3 / D * nodes[0]
        K[1, 1] += springs[1] * ro / D * nodes[0]
    lam = linalg.eigh(K, M, eigvals_only=True, subset_by_index=[0, n_modes - 1])
    return np.sqrt(lam * D / (RHO * t * ro ** 4)) / (2 * math.pi)


# --------------------------------------------------------------------------- 1-D Mindlin FE
def mindlin_fe_frequencies(n, ro, ri, t, n_el=120, n_modes=2):
    """Radial quadratic-Lagrange FE of the Mindlin plate, ``w = W cos nb``,
    ``psi_r = P cos nb``, ``psi_b = Q sin nb`` (``Q`` absent for ``n = 0``), shear factor 5/6,
    rotary inertia, clamped (``W = P = Q = 0``) at ``ri``, free at ``ro``."""
    D, G = rigidity(t), E / (2 * (1 + NU))
    fields = 2 if n == 0 else 3
    nodes = np.linspace(ri, ro, 2 * n_el + 1)
    nn = nodes.size
    nd = fields * nn
    K, M = np.zeros((nd, nd)), np.zeros((nd, nd))
    Cb = D * np.array([[1, NU, 0], [NU, 1, 0], [0, 0, (1 - NU) / 2]])
    ks = 5.0 / 6.0 * G * t
    xg, wg = np.polynomial.legendre.leggauss(4)
    for e_ in range(n_el):
        a, b = nodes[2 * e_], nodes[2 * e_ + 2]
        h = b - a
        loc = np.arange(2 * e_, 2 * e_ + 3)
        dofs = np.concatenate([f * nn + loc for f in range(fields)])
        for x, w in zip(xg, wg):
            xi = 0.5 * (x + 1)
            r = a + h * xi
            N = np.array([2 * (xi - 0.5) * (xi - 1), -4 * xi * (xi - 1), 2 * xi * (xi - 0.5)])
            dN = np.array([4 * xi - 3, -8 * xi + 4, 4 * xi - 1]) / h
            Z = np.zeros(3)
            Wv, Wd = np.concatenate([N, Z, Z][:fields]), np.concatenate([dN, Z, Z][:fields])
            Pv, Pd = np.concatenate([Z, N, Z][:fields]), np.concatenate([Z, dN, Z][:fields])
            Qv, Qd = np.concatenate([Z, Z, N][:fields]), np.concatenate([Z, Z, dN][:fields])
            kap = np.array([Pd, (Pv + n * Qv) / r, Qd - Qv / r - n * Pv / r])
            gam = np.array([Pv + Wd, Qv - n * Wv / r])
            dv = w * h / 2 * r
            K[np.ix_(dofs, dofs)] += (kap.T @ Cb @ kap + ks * gam.T @ gam) * dv
            M[np.ix_(dofs, dofs)] += (RHO * t * np.outer(Wv, Wv)
                                      + RHO * t ** 3 / 12 * (np.outer(Pv, Pv)
                                                             + np.outer(Qv, Qv))) * dv
    keep = np.setdiff1d(np.arange(nd), [f * nn for f in range(fields)])
    K, M = K[np.ix_(keep, keep)], M[np.ix_(keep, keep)]
    lam = linalg.eigh(K, M, eigvals_only=True, subset_by_index=[0, n_modes - 1])
    return np.sqrt(lam) / (2 * math.pi)


# --------------------------------------------------------------------------- helpers
def ritz_by_label(body):
    """Fixed-hub Ritz frequencies grouped by the body's own (m, n) mode labels."""
    f, phi = body.fixed_hub_modes()
    out = {}
    for i in range(f.size):
        out.setdefault(tuple(body.mode_label(phi[:, i])), []).append(f[i])
    return out


@pytest.fixture(scope="module")
def converged_disk():
    """The paper's gear blank (t = 6.25 mm), Nr = 12, circumferential orders up to 6."""
    return AnnularPlateBody(RO, RI, T_GEAR, E, NU, RHO, n_radial=12, n_circumferential=13)


# --------------------------------------------------------------------------- tests
def test_exact_solver_solid_plates_against_published_values():
    """Solid-disk limit (``J_n``, ``I_n`` only) against the classical tables (Leissa,
    *Vibration of Plates*, NASA SP-160 (1969) Table 2.1; Blevins, *Formulas for Natural
    Frequency and Mode Shape* (1979) Table 11-1), lambda^2 a^2 for nu = 0.3:
    clamped 10.2158 (0,0), 21.260 (0,1), 34.877 (0,2), 39.771 (1,0);
    free 5.358 (0,2), 9.003 (1,0), 12.439 (0,3), 20.475 (1,1).
    Tolerance: half a unit in the last printed digit. This validates the Bessel columns and
    the free-edge moment and Kirchhoff-shear rows used for the annulus. (The values are quoted
    from these standard tables; the older, often-quoted nu = 0.33 free values 5.253 / 9.084
    differ from this solver by 0.2 %, while the radial FE check below agrees to 3e-6.)"""
    a, t, nu = 1.0, 0.01, 0.3
    c = math.sqrt(rigidity(t, nu=nu) / (RHO * t))

    def param(n, edge, k):
        f = exact_frequencies(n, a, 0.0, t, outer=edge, n_roots=k + 1, nu=nu)
        return f[k] * 2 * math.pi / c * a ** 2

    for n, k, ref, tol in [(0, 0, 10.2158, 5e-5), (1, 0, 21.260, 5e-4), (2, 0, 34.877, 5e-4),
                           (0, 1, 39.771, 5e-4)]:
        assert abs(param(n, "clamped", k) - ref) <= tol, (n, k)
    for n, k, ref, tol in [(2, 0, 5.358, 5e-4), (0, 0, 9.003, 5e-4), (3, 0, 12.439, 5e-4),
                           (1, 0, 20.475, 5e-4)]:
        assert abs(param(n, "free", k) - ref) <= tol, (n, k)


@pytest.mark.parametrize("n", [0, 1, 2, 3, 6])
def test_exact_annulus_against_radial_finite_elements(n):
    """Clamped-free annulus: determinant roots vs the radial Hermite-cubic FE (48 elements;
    discretisation error ~ h^4, measured <= 1e-6 for m = 0..2, and round-off ~1e-7 from the
    conditioning of K). Tolerance 3e-6 relative: far below the 0.1 % Ritz target, above both
    methods' error."""
    ex = exact_frequencies(n, RO, RI, T_GEAR)
    fe = kirchhoff_fe_frequencies(n, RO, RI, T_GEAR)
    np.testing.assert_allclose(ex, fe, rtol=3e-6)


def test_exact_reproduces_cases_md_disk1():
    """CASES.md section 2 quotes the exact clamped-free values of Table 10 disk 1 (t = 6.35):
    n=1 998, n=0 1052, n=2 1311, n=3 2478, n=4 4261 Hz; they are printed to 1 Hz, so the
    tolerance is 0.5 Hz."""
    for n, ref in [(1, 998), (0, 1052), (2, 1311), (3, 2478), (4, 4261)]:
        assert abs(exact_frequencies(n, RO, RI, T_DISK, n_roots=1)[0] - ref) <= 0.5, n


def test_ritz_converged_equals_exact(converged_disk):
    """Ritz (Nr = 12, orders 0..6, fixed hub) vs exact for n = 0..6, m = 0..2, with the
    Ritz modes identified by ``mode_label`` (so the labels are checked too). Tolerance
    0.1 % (the issue's target; measured <= 1e-5 relative). Each (m, n >= 1) label must
    occur exactly twice (cos/sin pair), (m, 0) once."""
    by_label = ritz_by_label(converged_disk)
    worst = 0.0
    for n in range(7):
        ex = exact_frequencies(n, RO, RI, T_GEAR)
        for m in range(3):
            got = by_label[(m, n)]
            assert len(got) == (1 if n == 0 else 2), (m, n, got)
            err = max(abs(g / ex[m] - 1) for g in got)
            worst = max(worst, err)
            assert err < 1e-3, (m, n, got, ex[m])
    assert worst < 1e-5


def test_ritz_paper_disk_t635_matches_cases_md():
    """Converged Ritz for the Table 10 disk 1 (t = 6.35 mm) reproduces the CASES.md values
    998 / 1052 / 1311 / 2478 / 4261 Hz (1 Hz printing -> 0.5 Hz tolerance)."""
    body = AnnularPlateBody(RO, RI, T_DISK, E, NU, RHO, n_radial=10, n_circumferential=9)
    by_label = ritz_by_label(body)
    for n, ref in [(1, 998), (0, 1052), (2, 1311), (3, 2478), (4, 4261)]:
        assert abs(by_label[(0, n)][0] - ref) <= 0.5, n


def test_elastic_hub_against_exact_spring_edge():
    """Elastic hub (springs k_w = 5e8 N/m^2, k_slope = 2e5 N/rad per unit edge length, about
    D/ri^3 and D/ri) against the exact determinant with ``M_r = -k_slope W'``,
    ``V_r = k_w W`` at ``ri`` and against the radial FE with the same springs.
    Tolerance 0.1 % (the Ritz target); the two references must agree to 3e-6 (FE error)."""
    springs = (5e8, 2e5)
    body = AnnularPlateBody(RO, RI, T_GEAR, E, NU, RHO, n_radial=14, n_circumferential=7,
                            hub="elastic", hub_stiffness=springs)
    by_label = ritz_by_label(body)
    clamped = [exact_frequencies(n, RO, RI, T_GEAR, n_roots=1)[0] for n in range(4)]
    for n in range(4):
        ex = exact_frequencies(n, RO, RI, T_GEAR, inner=("inner_springs",) + springs,
                               n_roots=2)
        fe = kirchhoff_fe_frequencies(n, RO, RI, T_GEAR, n_modes=2, springs=springs)
        np.testing.assert_allclose(ex, fe, rtol=3e-6)
        assert ex[0] < 0.99 * clamped[n]  # the springs matter
        for m in range(2):
            assert max(abs(g / ex[m] - 1) for g in by_label[(m, n)]) < 1e-3, (m, n)


def test_elastic_hub_tends_to_clamped():
    """Stiff hub springs (k_w = 1e15, k_slope = 1e11: ~1e6 x D/ri^3, D/ri) recover the clamped
    exact values; the residual compliance shifts them by O(1e-6), so 1e-4 relative."""
    body = AnnularPlateBody(RO, RI, T_GEAR, E, NU, RHO, n_radial=12, n_circumferential=5,
                            hub="elastic", hub_stiffness=(1e15, 1e11))
    by_label = ritz_by_label(body)
    for n in range(3):
        ex = exact_frequencies(n, RO, RI, T_GEAR, n_roots=1)[0]
        assert abs(by_label[(0, n)][0] / ex - 1) < 1e-4, n


def test_ring_mass_at_rim_against_exact_line_mass_edge():
    """A RingMass of 0.3 kg at ro (about 25 % of the plate mass) against the exact solution
    with ``V_r = mu omega^2 W`` at the free edge, ``mu = m / (2 pi ro)``. The Ritz basis is
    complete, so 0.1 %; the mass must lower every frequency by > 5 %."""
    m = 0.3
    body = AnnularPlateBody(RO, RI, T_GEAR, E, NU, RHO, n_radial=12, n_circumferential=7,
                            added_masses=[RingMass(RO, m)])
    by_label = ritz_by_label(body)
    mu = m / (2 * math.pi * RO)
    for n in range(4):
        ex = exact_frequencies(n, RO, RI, T_GEAR, outer=("outer_line_mass", mu), n_roots=2)
        bare = exact_frequencies(n, RO, RI, T_GEAR, n_roots=1)[0]
        assert ex[0] < 0.95 * bare
        for k in range(2):
            assert max(abs(g / ex[k] - 1) for g in by_label[(k, n)]) < 1e-3, (k, n)


def test_mindlin_thin_limit_is_kirchhoff():
    """Mindlin Ritz at t/ro = 0.005 vs exact Kirchhoff, (m, n) = (0, 0..4) and (1, 0..1):
    the shear and rotary-inertia corrections scale as (lambda t)^2 ~ 1e-4 here, so the ratio
    must be 1 within 0.1 %."""
    t = 0.005 * RO
    body = AnnularPlateBody(RO, RI, t, E, NU, RHO, n_radial=12, n_circumferential=9,
                            theory="mindlin")
    by_label = ritz_by_label(body)
    for m, n in [(0, 0), (0, 1), (0, 2), (0, 3), (0, 4), (1, 0), (1, 1)]:
        ex = exact_frequencies(n, RO, RI, t, n_roots=m + 1)[m]
        assert abs(by_label[(m, n)][0] / ex - 1) < 1e-3, (m, n)


def test_mindlin_thick_against_radial_fe():
    """The paper's blank (t/ro = 0.07): Mindlin Ritz (Nr = 10, orders 0..4) vs the radial
    quadratic Mindlin FE (120 elements; FE error < 1e-6), m = 0..1, n = 0..4. Tolerance 0.1 %.
    Mindlin must lie below Kirchhoff (shear flexibility and rotary inertia only soften)."""
    body = AnnularPlateBody(RO, RI, T_GEAR, E, NU, RHO, n_radial=10, n_circumferential=9,
                            theory="mindlin")
    by_label = ritz_by_label(body)
    for n in range(5):
        fe = mindlin_fe_frequencies(n, RO, RI, T_GEAR)
        kir = exact_frequencies(n, RO, RI, T_GEAR, n_roots=2)
        assert np.all(fe < kir)
        for m in range(2):
            got = by_label[(m, n)][: 1 if n == 0 else 2]
            assert max(abs(g / fe[m] - 1) for g in got) < 1e-3, (m, n, got, fe[m])


def test_mindlin_elastic_hub_tends_to_clamped():
    """Mindlin with an elastic hub (full polynomial basis, springs on w and on both
    rotations, k_w = 1e15, k_slope = 1e11: ~1e6 x the plate's edge stiffness) vs the
    clamped radial Mindlin FE, (m, n) = (0, 0..2): residual compliance O(1e-6), Ritz error
    (Nr = 12) measured <= 1.5e-5, so 1e-4 relative. (Much stiffer springs degrade the
    conditioning: at 1e17 / 1e13 the error grows to ~1e-3.)"""
    body = AnnularPlateBody(RO, RI, T_GEAR, E, NU, RHO, n_radial=12, n_circumferential=5,
                            theory="mindlin", hub="elastic", hub_stiffness=(1e15, 1e11))
    by_label = ritz_by_label(body)
    for n in range(3):
        fe = mindlin_fe_frequencies(n, RO, RI, T_GEAR, n_modes=1)[0]
        assert abs(by_label[(0, n)][0] / fe - 1) < 1e-4, n
