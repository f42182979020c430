"""Numba kernels for the contact lines of a gear pair in its plane of action.

Plane-of-action coordinates ``(g, z)``: ``g`` along the path of contact from the pitch point
(positive in the direction the contact travels as the mesh position grows), ``z`` axial from
mid-face. At roll distance ``roll = r_b1 theta*`` contact line ``k`` is the straight line

    g = roll + k p_bt + slope z,      path_start <= g < path_end,  |z| <= half_face,

with ``p_bt`` the transverse base pitch and ``slope = +-tan(beta_b)`` (0 for spur gears). The
half-open path interval makes a spur line entering at ``path_start`` count and one leaving at
``path_end`` not, so no line is counted twice at a switching position.
"""

import numpy as np
from numba import njit


@njit(cache=True, fastmath=True)
def contact_segments_kernel(rolls, path_start, path_end, base_pitch, half_face, slope, max_lines):
    """Clip every contact line to the field of action, for many mesh positions.

    Parameters
    ----------
    rolls : (n,) float64
        Roll distances ``r_b1 theta*`` [m].
    path_start, path_end : float
        Ends A and E of the path of contact, ``g`` coordinates [m].
    base_pitch : float
        Transverse base pitch ``p_bt`` [m].
    half_face : float
        Half the common face width [m].
    slope : float
        ``dg/dz`` of the contact lines (``+-tan(beta_b)``).
    max_lines : int
        Capacity of the output per position.

    Returns
    -------
    segments : (n, max_lines, 4) float64
        ``[g0, z0, g1, z1]`` of each segment, ``z0 < z1``.
    tooth_pair : (n, max_lines) int64
        Index ``k`` of the tooth pair carrying each segment.
    counts : (n,) int64
        Number of segments found (may exceed ``max_lines``: the caller checks).
    """
    n = rolls.shape[0]
    segments = np.zeros((n, max_lines, 4))
    tooth_pair = np.zeros((n, max_lines), dtype=np.int64)
    counts = np.zeros(n, dtype=np.int64)
    spread = abs(slope) * half_face
    for i in range(n):
        r = rolls[i]
        k_lo = int(np.floor((path_start - spread - r) / base_pitch)) - 1
        k_hi = int(np.ceil((path_end + spread - r) / base_pitch)) + 1
        c = 0
        for k in range(k_lo, k_hi + 1):
            g_mid = r + k * base_pitch
            if slope == 0.0:
                if g_mid < path_start or g_mid >= path_end:
                    continue
                z0 = -half_face
                z1 = half_face
                g0 = g_mid
                g1 = g_mid
            else:
                za = (path_start - g_mid) / slope
                zb = (path_end - g_mid) / slope
                if za > zb:
                    za, zb = zb, za
                z0 = max(za, -half_face)
                z1 = min(zb, half_face)
                if z1 <= z0:
                    continue
                g0 = g_mid + slope * z0
                g1 = g_mid + slope * z1
            if c < max_lines:
                segments[i, c, 0] = g0
                segments[i, c, 1] = z0
                segments[i, c, 2] = g1
                segments[i, c, 3] = z1
                tooth_pair[i, c] = k
            c += 1
        counts[i] = c
    return segments, tooth_pair, counts


@njit(cache=True, fastmath=True)
def contact_moments_kernel(rolls, path_start, path_end, base_pitch, half_face, slope):
    """Total contact-line length and its first moments, for many mesh positions.

    Same parameters as :func:`contact_segments_kernel` (without ``max_lines``).

    Returns
    -------
    (n, 3) float64
        ``[Gamma, int g dl, int z dl]``: the total length ``Gamma`` [m] and the first moments
        [m^2] of all contact lines in the plane of action (centroid = moments / Gamma).
    """
    n = rolls.shape[0]
    out = np.zeros((n, 3))
    spread = abs(slope) * half_face
    sec = np.sqrt(1.0 + slope * slope)  # dl/dz = 1/cos(beta_b)
    for i in range(n):
        r = rolls[i]
        k_lo = int(np.floor((path_start - spread - r) / base_pitch)) - 1
        k_hi = int(np.ceil((path_end + spread - r) / base_pitch)) + 1
        total = 0.0
        mg = 0.0
        mz = 0.0
        for k in range(k_lo, k_hi + 1):
            g_mid = r + k * base_pitch
            if slope == 0.0:
                if g_mid < path_start or g_mid >= path_end:
                    continue
                z0 = -half_face
                z1 = half_face
            else:
                za = (path_start - g_mid) / slope
                zb = (path_end - g_mid) / slope
                if za > zb:
                    za, zb = zb, za
                z0 = max(za, -half_face)
                z1 = min(zb, half_face)
                if z1 <= z0:
                    continue
            length = (z1 - z0) * sec
            zc = 0.5 * (z0 + z1)
            total += length
            mg += length * (g_mid + slope * zc)
            mz += length * zc
        out[i, 0] = total
        out[i, 1] = mg
        out[i, 2] = mz
    return out
