"""Numba kernels of the time-varying mesh: the distributed mesh stiffness (eqs. 17, 23) and the
transmission-error force (eq. 12) of many slices at many mesh positions at once.

Slice ``q`` belongs to sample ``sample[q]`` (a mesh position ``theta*_t``), has the deflection
row ``g_q = p^T [J1(s_q), -J2(s_q)]`` (:func:`gearsim.elements.mesh.mesh_kernels.mesh_rows_kernel`), the
spring stiffness ``w_q = k_q l_q`` [N/m] and the initial separation ``e_q`` [m]. Then

.. math:: K_m(\\theta^*_t) = \\sum_{q \\in t} w_q\\, g_q^T g_q, \\qquad
          F(\\theta^*_t) = \\sum_{q \\in t} w_q\\, e_q\\, g_q^T .
"""

import numpy as np
from numba import njit


@njit(cache=True, fastmath=True)
def sampled_gram_kernel(G, w, sample, n_samples):
    """Mesh stiffness ``K[t] = sum_{q: sample[q] = t} w_q g_q^T g_q`` (symmetric).

    Parameters
    ----------
    G : (nq, n) float64
        Deflection rows of all slices.
    w : (nq,) float64
        Spring stiffness ``k l`` of each slice [N/m].
    sample : (nq,) int64
        Sample index of each slice, ``0 <= sample < n_samples``.
    n_samples : int

    Returns
    -------
    (n_samples, n, n) float64
    """
    nq, n = G.shape
    K = np.zeros((n_samples, n, n))
    for q in range(nq):
        t = sample[q]
        wq = w[q]
        for a in range(n):
            ga = wq * G[q, a]
            if ga != 0.0:
                for b in range(a, n):
                    K[t, a, b] += ga * G[q, b]
    for t in range(n_samples):
        for a in range(n):
            for b in range(a):
                K[t, a, b] = K[t, b, a]
    return K


@njit(cache=True, fastmath=True)
def sampled_force_kernel(G, w, e, sample, n_samples):
    """Transmission-error force ``F[t] = sum_{q: sample[q] = t} w_q e_q g_q`` (eq. 12).

    Parameters
    ----------
    G : (nq, n) float64
    w : (nq,) float64
        Spring stiffness of each slice [N/m].
    e : (nq,) float64
        Initial separation of each slice [m] (positive: a gap).
    sample : (nq,) int64
    n_samples : int

    Returns
    -------
    (n_samples, n) float64
    """
    nq, n = G.shape
    F = np.zeros((n_samples, n))
    for q in range(nq):
        t = sample[q]
        c = w[q] * e[q]
        if c != 0.0:
            for a in range(n):
                F[t, a] += c * G[q, a]
    return F
