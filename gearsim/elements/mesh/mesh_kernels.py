"""Numba kernels for the distributed mesh stiffness (paper eqs. 17, 23)."""

import numpy as np
from numba import njit


@njit(cache=True, fastmath=True)
def mesh_rows_kernel(u1, u2, normals, S1, S2):
    """Rows ``g_q = p_q^T [J1(s_q), -J2(s_q)]`` of the mesh deflection at each contact point.

    Parameters
    ----------
    u1, u2 : (nq, 3) positions of the contact points from each gear centre (global axes).
    normals : (nq, 3) unit mesh normals p (gear 1 pushes gear 2 along +p).
    S1, S2 : (nq, 3, nf1), (nq, 3, nf2) flexible shape vectors at the points (global axes).

    Returns
    -------
    (nq, 12 + nf1 + nf2) array; the deflection (compression) at point q is ``g_q @ [q1, q2]``.
    """
    nq = u1.shape[0]
    nf1 = S1.shape[2]
    nf2 = S2.shape[2]
    n1 = 6 + nf1
    G = np.zeros((nq, n1 + 6 + nf2))
    for q in range(nq):
        px, py, pz = normals[q, 0], normals[q, 1], normals[q, 2]
        for side in range(2):
            if side == 0:
                ux, uy, uz = u1[q, 0], u1[q, 1], u1[q, 2]
                off = 0
                sgn = 1.0
            else:
                ux, uy, uz = u2[q, 0], u2[q, 1], u2[q, 2]
                off = n1
                sgn = -1.0
            G[q, off + 0] = sgn * px
            G[q, off + 1] = sgn * py
            G[q, off + 2] = sgn * pz
            # p . (theta x u) = theta . (u x p)
            G[q, off + 3] = sgn * (uy * pz - uz * py)
            G[q, off + 4] = sgn * (uz * px - ux * pz)
            G[q, off + 5] = sgn * (ux * py - uy * px)
        for k in range(nf1):
            G[q, 6 + k] = px * S1[q, 0, k] + py * S1[q, 1, k] + pz * S1[q, 2, k]
        for k in range(nf2):
            G[q, n1 + 6 + k] = -(px * S2[q, 0, k] + py * S2[q, 1, k] + pz * S2[q, 2, k])
    return G


@njit(cache=True, fastmath=True)
def weighted_gram_kernel(G, w):
    """``sum_q w_q g_q g_q^T`` (symmetric), the quadrature of eq. 17 / 23.

    Small systems use a plain loop; wide ones (many flexible coordinates) a BLAS product.
    """
    nq, n = G.shape
    if n > 64:
        Gw = np.empty((nq, n))
        for q in range(nq):
            for a in range(n):
                Gw[q, a] = w[q] * G[q, a]
        K = np.dot(np.ascontiguousarray(G.T), Gw)
        for a in range(n):
            for b in range(a):
                s = 0.5 * (K[a, b] + K[b, a])
                K[a, b] = s
                K[b, a] = s
        return K
    K = np.zeros((n, n))
    for q in range(nq):
        wq = w[q]
        for a in range(n):
            ga = wq * G[q, a]
            if ga != 0.0:
                for b in range(a, n):
                    K[a, b] += ga * G[q, b]
    for a in range(n):
        for b in range(a):
            K[a, b] = K[b, a]
    return K


@njit(cache=True)
def scatter_add_kernel(K, block, dofs):
    """``K[dofs, dofs] += block`` for a global matrix K."""
    n = dofs.shape[0]
    for a in range(n):
        ia = dofs[a]
        for b in range(n):
            K[ia, dofs[b]] += block[a, b]
