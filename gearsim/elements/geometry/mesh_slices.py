"""Contact lines cut into slices, each a spring of the paper's distributed mesh (eqs. 2, 11, 17, 23).

At mesh position ``theta*`` every contact line of a :class:`~gearsim.elements.geometry.GearPair` is cut
into slices; slice ``q`` has a position (plane of action, global, both body frames), a length
``l_q`` and a stiffness per unit length ``k_q`` acting along the tooth normal ``p``, so that the
mesh stiffness integral of eq. 17,

.. math:: K_m = \\int_\\Gamma k(s)\\, g(s)^T g(s)\\, ds \\approx \\sum_q k_q l_q\\, g_q^T g_q ,

can be assembled slice by slice.

Slice coordinate ``s``: signed distance along the contact-line direction from the line's
crossing of the mid-face plane, ``s = z / cos(beta_b)`` (``s = z`` for spur gears); every
contact line spans ``|s| <= b / (2 cos(beta_b))`` at most.

Stiffness per unit length ``k(theta*, s)`` [N/m^2]: :class:`ConstantStiffness` (the paper's
``K_ij``), :class:`IsoStiffness` (ISO 6336-1, see :mod:`gearsim.elements.geometry.iso6336_stiffness`) or
:class:`TabulatedStiffness` (a user table on a regular ``(theta*, s)`` grid).
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass
from numbers import Integral, Real

import numpy as np
from scipy.interpolate import RegularGridInterpolator

from gearsim.errors import CaseError
from gearsim.elements.geometry.gear_pair import cylindrical
from gearsim.elements.geometry.iso6336_stiffness import iso6336_tooth_stiffness


@dataclass(frozen=True)
class MeshSlices:
    """The slices of all contact lines at one mesh position (arrays have length n)."""

    theta: float
    line: np.ndarray             # (n,) index into pair.contact_lines(theta)
    tooth_pair: np.ndarray       # (n,) tooth-pair index k
    s: np.ndarray                # (n,) slice-centre coordinate along the contact line [m]
    plane: np.ndarray            # (n, 2) (g, z) of the slice centres [m]
    lengths: np.ndarray          # (n,) slice lengths (quadrature weights) [m]
    global_points: np.ndarray    # (n, 3)
    body_points: tuple           # 2 x (n, 3) cartesian body-frame points of gear 1, 2
    body_cylindrical: tuple      # 2 x (n, 3) (r, angle, z) in the body frames
    stiffness_per_length: np.ndarray  # (n,) k [N/m^2]
    tooth_normal: np.ndarray     # (3,) unit mesh normal p (gear 1 pushes gear 2 along +p)

    @property
    def stiffness(self) -> np.ndarray:
        """Spring stiffness of each slice ``k_q l_q`` [N/m]."""
        return self.stiffness_per_length * self.lengths

    @property
    def total_stiffness(self) -> float:
        """``sum_q k_q l_q`` [N/m]: the mesh stiffness along ``p`` of rigid gears."""
        return float(self.stiffness.sum())

    def __len__(self) -> int:
        return int(self.lengths.shape[0])


class ConstantStiffness:
    """Uniform stiffness per unit contact length ``k`` [N/m^2] (the paper's ``K_ij``)."""

    def __init__(self, per_length: float):
        if not (isinstance(per_length, Real) and math.isfinite(per_length) and per_length > 0):
            raise CaseError(f"stiffness_per_length = {per_length!r}: must be a finite number > 0 N/m^2")
        self.per_length = float(per_length)

    def __call__(self, pair, theta: float, s: np.ndarray) -> np.ndarray:
        return np.full(np.shape(s), self.per_length)


class IsoStiffness:
    """Uniform ``k`` from ISO 6336-1 method B.

    Parameters
    ----------
    distribution : {"single_pair", "mean_mesh"}
        ``"single_pair"``: ``k = c' (b_eff/b) cos(beta_b)`` reproduces the single stiffness
        ``c' b_eff`` of one tooth pair in full-face contact; ``"mean_mesh"``:
        ``k = c_gamma_alpha (b_eff/b) cos(beta_b) / eps_alpha`` reproduces the mean mesh
        stiffness ``c_gamma_alpha b_eff`` over a mesh cycle.
    **iso_options
        Passed to :func:`~gearsim.elements.geometry.iso6336_stiffness.iso6336_tooth_stiffness`.
    """

    def __init__(self, distribution: str = "single_pair", **iso_options):
        if distribution not in ("single_pair", "mean_mesh"):
            raise CaseError(f"distribution = {distribution!r}: must be 'single_pair' or 'mean_mesh'")
        self.distribution = distribution
        self.iso_options = iso_options
        self._cache: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()

    def per_length(self, pair) -> float:
        """``k`` [N/m^2] for ``pair`` (computed once per pair)."""
        if pair not in self._cache:
            iso = iso6336_tooth_stiffness(pair, **self.iso_options)
            self._cache[pair] = (iso.single_pair_per_length if self.distribution == "single_pair"
                                 else iso.mean_mesh_per_length)
        return self._cache[pair]

    def __call__(self, pair, theta: float, s: np.ndarray) -> np.ndarray:
        return np.full(np.shape(s), self.per_length(pair))


class TabulatedStiffness:
    """``k(theta*, s)`` [N/m^2] interpolated (bilinear) on a regular grid.

    Parameters
    ----------
    theta : (m,) increasing array
        Mesh positions [rad]. With ``periodic`` the grid must span at least one mesh period
        ``2 pi / z1`` and ``theta*`` is wrapped into ``[theta[0], theta[0] + 2 pi / z1)``.
    s : (n,) increasing array
        Slice coordinates [m] (module docstring); must cover ``|s| <= b / (2 cos(beta_b))``.
    values : (m, n) array
        ``k`` at the grid nodes, > 0.
    periodic : bool
    """

    def __init__(self, theta, s, values, periodic: bool = True):
        th, ss = np.asarray(theta, dtype=float), np.asarray(s, dtype=float)
        v = np.asarray(values, dtype=float)
        for name, a in (("theta", th), ("s", ss)):
            if a.ndim != 1 or a.size < 2 or not np.all(np.diff(a) > 0) or not np.all(np.isfinite(a)):
                raise CaseError(f"{name} = array of shape {a.shape}: must be >= 2 finite, strictly "
                                f"increasing values")
        if v.shape != (th.size, ss.size) or not np.all(np.isfinite(v)) or np.any(v <= 0):
            raise CaseError(f"values = array of shape {v.shape}: must be ({th.size}, {ss.size}) "
                            f"finite values > 0")
        self.theta, self.s, self.values, self.periodic = th, ss, v, bool(periodic)
        self._interp = RegularGridInterpolator((th, ss), v, method="linear", bounds_error=True)

    def __call__(self, pair, theta: float, s: np.ndarray) -> np.ndarray:
        th = float(theta)
        if self.periodic:
            period = pair.mesh_period
            if self.theta[-1] - self.theta[0] < period * (1.0 - 1e-9):
                raise CaseError(f"theta = [{self.theta[0]:.6g}, {self.theta[-1]:.6g}] rad: a "
                                f"periodic table must span the mesh period {period:.6g} rad")
            th = self.theta[0] + (th - self.theta[0]) % period
        elif not self.theta[0] <= th <= self.theta[-1]:
            raise CaseError(f"theta = {th!r}: outside the table [{self.theta[0]:.6g}, "
                            f"{self.theta[-1]:.6g}] rad")
        s = np.asarray(s, dtype=float)
        if s.size and (s.min() < self.s[0] or s.max() > self.s[-1]):
            raise CaseError(f"s = [{s.min():.6g}, {s.max():.6g}] m: outside the table "
                            f"[{self.s[0]:.6g}, {self.s[-1]:.6g}] m")
        pts = np.stack([np.full(s.shape, th), s], axis=-1)
        return self._interp(pts) if s.size else np.zeros(0)


def slice_contact_lines(pair, theta: float, *, slices_per_line: int | None = None,
                        slices_per_length: float | None = None, rule: str = "midpoint",
                        stiffness=None) -> MeshSlices:
    """Cut every contact line of ``pair`` at mesh position ``theta`` into slices.

    Parameters
    ----------
    pair : GearPair
    theta : float
        Mesh position ``theta*`` [rad].
    slices_per_line : int, optional
        Fixed number of slices per contact line.
    slices_per_length : float, optional
        Slice density [1/m]: a line of length L gets ``max(1, ceil(L * density))`` slices.
        Give exactly one of the two.
    rule : {"midpoint", "gauss"}
        ``"midpoint"``: equal slices, points at their centres; ``"gauss"``: Gauss-Legendre
        points per line, ``lengths`` the quadrature weights (exact for polynomial integrands of
        degree ``2 n - 1`` along a line).
    stiffness : callable, optional
        ``stiffness(pair, theta, s) -> k`` [N/m^2]; default ``ConstantStiffness(1e9)`` (the
        paper's 1 GN/m^2).
    """
    if (slices_per_line is None) == (slices_per_length is None):
        raise CaseError(f"slices_per_line = {slices_per_line!r}, slices_per_length = "
                        f"{slices_per_length!r}: give exactly one")
    if slices_per_line is not None and not (isinstance(slices_per_line, Integral) and slices_per_line >= 1):
        raise CaseError(f"slices_per_line = {slices_per_line!r}: must be an integer >= 1")
    if slices_per_length is not None and not (math.isfinite(slices_per_length) and slices_per_length > 0):
        raise CaseError(f"slices_per_length = {slices_per_length!r}: must be > 0 per m")
    if rule not in ("midpoint", "gauss"):
        raise CaseError(f"rule = {rule!r}: must be 'midpoint' or 'gauss'")
    stiffness = ConstantStiffness(1.0e9) if stiffness is None else stiffness
    lines = pair.contact_lines(theta)
    frac, wts, line_idx = [], [], []
    for i, length in enumerate(lines.lengths):
        n = int(slices_per_line) if slices_per_line is not None else max(
            1, int(math.ceil(length * slices_per_length - 1e-9)))
        if rule == "midpoint":
            f, w = (np.arange(n) + 0.5) / n, np.full(n, 1.0 / n)
        else:
            x, w = np.polynomial.legendre.leggauss(n)
            f, w = 0.5 * (x + 1.0), 0.5 * w
        frac.append(f)
        wts.append(w * length)
        line_idx.append(np.full(n, i, dtype=np.int64))
    if frac:
        f, lengths, li = np.concatenate(frac), np.concatenate(wts), np.concatenate(line_idx)
    else:
        f, lengths, li = np.zeros(0), np.zeros(0), np.zeros(0, dtype=np.int64)
    plane = lines.plane_start[li] + f[:, None] * (lines.plane_end[li] - lines.plane_start[li])
    poa = pair.plane_of_action()
    glob = poa.to_global(plane[:, 0], plane[:, 1]).reshape(-1, 3)
    body = tuple(pair.global_to_body(glob, i, theta) for i in (1, 2))
    s = plane[:, 1] / math.cos(pair.base_helix_angle)
    k = np.asarray(stiffness(pair, theta, s), dtype=float)
    return MeshSlices(theta=float(theta), line=li, tooth_pair=lines.tooth_pair[li], s=s,
                      plane=plane, lengths=lengths, global_points=glob, body_points=body,
                      body_cylindrical=tuple(cylindrical(b) for b in body),
                      stiffness_per_length=k, tooth_normal=poa.tooth_normal)
