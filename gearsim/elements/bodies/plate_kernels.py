"""Numba kernels of the annular-plate Ritz body (paper section 4.1, eqs. 19-22, 27-29).

Everything here works on plain float64 / int64 arrays; the geometry, the quadrature rules and
the choice of basis live in :mod:`gearsim.elements.bodies.plate`.

Layout conventions
------------------
* Function tables are ``(3, n_fun, n_pts)``: value, first and second derivative.
* Strain-displacement tables ("B matrices") are ``(n_comp, n_coord, n_pts)``: the points,
  summed over by the quadrature, are the contiguous axis.
* A flexible coordinate ``i`` is the product ``R_{k_i}(r) U_{l_i}(beta)`` (eq. 19b); the
  index arrays ``radial_index``/``circ_index`` give ``k_i`` and ``l_i``.
"""

import numpy as np
from numba import njit


@njit(cache=True, fastmath=True)
def orthonormal_polynomials_kernel(x, alpha, beta):
    """Orthonormal polynomials and two derivatives from their three-term recurrence.

    ``beta[k+1] p_{k+1} = (x - alpha[k]) p_k - beta[k] p_{k-1}``, ``p_0 = 1 / beta[0]``
    (``beta[0] = sqrt(mu_0)``, the square root of the total weight), differentiated term by
    term. Stable on the support of the weight, unlike a monomial expansion.

    Parameters
    ----------
    x : (n_pts,) float64
        Abscissae.
    alpha, beta : (n,) float64
        Recurrence coefficients; ``n`` polynomials ``p_0 .. p_{n-1}`` are returned.

    Returns
    -------
    (3, n, n_pts) float64
        ``p``, ``dp/dx``, ``d2p/dx2``.
    """
    n_pts = x.shape[0]
    n = alpha.shape[0]
    out = np.zeros((3, n, n_pts))
    for j in range(n_pts):
        xj = x[j]
        p_prev, d_prev, dd_prev = 0.0, 0.0, 0.0  # p_{-1} = 0
        p, d, dd = 1.0 / beta[0], 0.0, 0.0
        for k in range(n):
            out[0, k, j] = p
            out[1, k, j] = d
            out[2, k, j] = dd
            if k + 1 < n:
                b_next = beta[k + 1]
                p_next = ((xj - alpha[k]) * p - beta[k] * p_prev) / b_next
                d_next = ((xj - alpha[k]) * d + p - beta[k] * d_prev) / b_next
                dd_next = ((xj - alpha[k]) * dd + 2.0 * d - beta[k] * dd_prev) / b_next
                p_prev, d_prev, dd_prev = p, d, dd
                p, d, dd = p_next, d_next, dd_next
    return out


@njit(cache=True, fastmath=True)
def radial_functions_kernel(r, r_inner, width, edge_power, alpha, beta):
    """Radial Ritz functions ``R_k(r) = s^e p_k(2s - 1)``, ``s = (r - ri)/(ro - ri)`` (eq. 20a).

    ``e = edge_power`` makes every function vanish at the inner edge with its first ``e - 1``
    derivatives (``e = 2``: clamped Kirchhoff plate; ``e = 1``: clamped Mindlin plate; ``e = 0``:
    elastic hub). The ``p_k`` are orthonormal for the weight ``s^(2e) r``, so the ``R_k`` are
    orthonormal for the weight ``r`` on ``[r_i, r_o]``.

    Returns
    -------
    (3, n, n_pts) float64
        ``R``, ``dR/dr``, ``d2R/dr2``.
    """
    n_pts = r.shape[0]
    n = alpha.shape[0]
    s = (r - r_inner) / width
    p = orthonormal_polynomials_kernel(2.0 * s - 1.0, alpha, beta)
    out = np.zeros((3, n, n_pts))
    e = edge_power
    for j in range(n_pts):
        sj = s[j]
        g0 = sj ** e
        g1 = e * sj ** (e - 1) if e >= 1 else 0.0
        g2 = e * (e - 1) * sj ** (e - 2) if e >= 2 else 0.0
        for k in range(n):
            q0 = p[0, k, j]
            q1 = 2.0 * p[1, k, j]  # d/ds of p(2s - 1)
            q2 = 4.0 * p[2, k, j]
            out[0, k, j] = g0 * q0
            out[1, k, j] = (g1 * q0 + g0 * q1) / width
            out[2, k, j] = (g2 * q0 + 2.0 * g1 * q1 + g0 * q2) / (width * width)
    return out


@njit(cache=True, fastmath=True)
def circumferential_functions_kernel(angle, order, is_sine):
    """Orthonormal Fourier functions of eq. 20b and two derivatives in ``beta``.

    Order 0 is ``1/sqrt(2 pi)``; order ``n >= 1`` is ``cos(n beta)/sqrt(pi)`` or
    ``sin(n beta)/sqrt(pi)`` (``is_sine``), so ``int_0^{2pi} U_f U_g dbeta = delta_fg``.

    Returns
    -------
    (3, n_fun, n_pts) float64
    """
    n_pts = angle.shape[0]
    n_fun = order.shape[0]
    out = np.zeros((3, n_fun, n_pts))
    c0 = 1.0 / np.sqrt(2.0 * np.pi)
    c1 = 1.0 / np.sqrt(np.pi)
    for j in range(n_pts):
        for l in range(n_fun):
            n = order[l]
            if n == 0:
                out[0, l, j] = c0
                continue
            a = n * angle[j]
            c = np.cos(a)
            s = np.sin(a)
            if is_sine[l]:
                out[0, l, j] = c1 * s
                out[1, l, j] = c1 * n * c
                out[2, l, j] = -c1 * n * n * s
            else:
                out[0, l, j] = c1 * c
                out[1, l, j] = -c1 * n * s
                out[2, l, j] = -c1 * n * n * c
    return out


@njit(cache=True, fastmath=True)
def kirchhoff_curvatures_kernel(radial, circ, r, radial_index, circ_index):
    """Kirchhoff curvature-displacement matrix of eq. 28 (per unit ``-z``).

    For ``w = R_k(r) U_l(beta)`` the curvatures are
    ``kappa_r = -w_rr``, ``kappa_b = -(w_r / r + w_bb / r^2)``,
    ``kappa_rb = -2 (w_rb / r - w_b / r^2)`` (engineering twist), so that the bending energy is
    ``1/2 int kappa^T D kappa dA`` with ``D = D0 [[1, nu, 0], [nu, 1, 0], [0, 0, (1 - nu)/2]]``.

    Parameters
    ----------
    radial : (3, n_r, n_pts)
        ``R, R', R''`` at the points.
    circ : (3, n_theta, n_pts)
        ``U, U', U''`` at the points.
    r : (n_pts,)
        Radii of the points.
    radial_index, circ_index : (n_coord,) int64
        ``k_i`` and ``l_i`` of each flexible coordinate.

    Returns
    -------
    (3, n_coord, n_pts) float64
    """
    n_pts = r.shape[0]
    nc = radial_index.shape[0]
    B = np.zeros((3, nc, n_pts))
    for i in range(nc):
        k = radial_index[i]
        l = circ_index[i]
        for j in range(n_pts):
            inv_r = 1.0 / r[j]
            R0 = radial[0, k, j]
            R1 = radial[1, k, j]
            R2 = radial[2, k, j]
            U0 = circ[0, l, j]
            U1 = circ[1, l, j]
            U2 = circ[2, l, j]
            B[0, i, j] = -R2 * U0
            B[1, i, j] = -(R1 * U0 * inv_r + R0 * U2 * inv_r * inv_r)
            B[2, i, j] = -2.0 * (R1 * U1 * inv_r - R0 * U1 * inv_r * inv_r)
    return B


@njit(cache=True, fastmath=True)
def mindlin_strains_kernel(radial, circ, r, field, radial_index, circ_index):
    """Mindlin bending and transverse-shear strain matrices.

    Displacements ``u = z psi_r e_r + z psi_b e_b + w e_z`` (rotations ``psi``, Kirchhoff limit
    ``psi = -grad w``). Each coordinate drives one field (``field`` 0: ``w``, 1: ``psi_r``,
    2: ``psi_b``) with the shape ``R_k(r) U_l(beta)``. Strains:
    ``kappa = (psi_r,r, (psi_r + psi_b,b)/r, psi_b,r - psi_b/r + psi_r,b/r)`` and
    ``gamma = (psi_r + w_r, psi_b + w_b/r)``.

    Returns
    -------
    bending : (3, n_coord, n_pts) float64
    shear : (2, n_coord, n_pts) float64
    """
    n_pts = r.shape[0]
    nc = field.shape[0]
    Bb = np.zeros((3, nc, n_pts))
    Bs = np.zeros((2, nc, n_pts))
    for i in range(nc):
        k = radial_index[i]
        l = circ_index[i]
        f = field[i]
        for j in range(n_pts):
            inv_r = 1.0 / r[j]
            R0 = radial[0, k, j]
            R1 = radial[1, k, j]
            U0 = circ[0, l, j]
            U1 = circ[1, l, j]
            if f == 0:
                Bs[0, i, j] = R1 * U0
                Bs[1, i, j] = R0 * U1 * inv_r
            elif f == 1:
                Bb[0, i, j] = R1 * U0
                Bb[1, i, j] = R0 * U0 * inv_r
                Bb[2, i, j] = R0 * U1 * inv_r
                Bs[0, i, j] = R0 * U0
            else:
                Bb[1, i, j] = R0 * U1 * inv_r
                Bb[2, i, j] = R1 * U0 - R0 * U0 * inv_r
                Bs[1, i, j] = R0 * U0
    return Bb, Bs


@njit(cache=True, fastmath=True)
def weighted_gram_kernel(B, weights):
    """Quadrature of a symmetric bilinear form, ``G_ab = sum_p w_p sum_c B[c,a,p] B[c,b,p]``.

    This is the discrete ``int B^T B dV`` of eqs. 27b and 34 once the constitutive matrix has
    been factored into ``B``. Weights may be negative (material removed: the holes). For each
    component only the rows that are not identically zero enter a (BLAS) matrix product.

    Parameters
    ----------
    B : (n_comp, n, n_pts) float64
    weights : (n_pts,) float64

    Returns
    -------
    (n, n) float64, symmetric.
    """
    n_comp, n, n_pts = B.shape
    G = np.zeros((n, n))
    for c in range(n_comp):
        rows = np.zeros(n, dtype=np.int64)
        m = 0
        for a in range(n):
            for p in range(n_pts):
                if B[c, a, p] != 0.0:
                    rows[m] = a
                    m += 1
                    break
        if m == 0:
            continue
        A = np.empty((m, n_pts))
        WA = np.empty((m, n_pts))
        for i in range(m):
            for p in range(n_pts):
                A[i, p] = B[c, rows[i], p]
                WA[i, p] = weights[p] * A[i, p]
        Gc = np.dot(WA, A.T)
        for i in range(m):
            for j in range(m):
                G[rows[i], rows[j]] += 0.5 * (Gc[i, j] + Gc[j, i])
    return G
