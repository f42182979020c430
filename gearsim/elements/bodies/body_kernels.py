"""Numba kernels for body matrices."""

import numpy as np
from numba import njit


@njit(cache=True, fastmath=True)
def rigid_flexible_mass_kernel(points, weights, shape_values):
    """Sum of ``w J^T J`` with ``J = [I, -skew(u), S]`` over the quadrature points."""
    n = points.shape[0]
    nf = shape_values.shape[2]
    nd = 6 + nf
    M = np.zeros((nd, nd))
    J = np.zeros((3, nd))
    for p in range(n):
        ux, uy, uz = points[p, 0], points[p, 1], points[p, 2]
        J[:, :] = 0.0
        J[0, 0] = 1.0
        J[1, 1] = 1.0
        J[2, 2] = 1.0
        # -skew(u)
        J[0, 4] = uz
        J[0, 5] = -uy
        J[1, 3] = -uz
        J[1, 5] = ux
        J[2, 3] = uy
        J[2, 4] = -ux
        for k in range(nf):
            J[0, 6 + k] = shape_values[p, 0, k]
            J[1, 6 + k] = shape_values[p, 1, k]
            J[2, 6 + k] = shape_values[p, 2, k]
        w = weights[p]
        for a in range(nd):
            for b in range(a, nd):
                s = J[0, a] * J[0, b] + J[1, a] * J[1, b] + J[2, a] * J[2, b]
                M[a, b] += w * s
    for a in range(nd):
        for b in range(a):
            M[a, b] = M[b, a]
    return M
