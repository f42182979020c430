"""The time-varying mesh of a gear pair (Vinayak & Singh 1998, §3.2–3.3, eqs. 11, 17, 23; Fig. 4).

At mesh position ``theta*`` (the pinion rotation in the drive sense, ``docs/involute.md``) a
mesh is a set of slices ``q``: springs of stiffness ``w_q = k_q l_q`` [N/m] acting along the
mesh normal ``p`` at points ``x_q``. The mesh stiffness of eqs. 17 / 23 is their sum

.. math:: K_m(\\theta^*) = \\sum_q w_q\\, g_q^T g_q, \\qquad
          g_q = p^T [J_1(x_q), -J_2(x_q)], \\qquad J = [I, -\\tilde u, S(u)],

which varies with ``theta*`` through the number, length and position of the contact lines
(the paper's ``Gamma(theta*)`` and ``h(theta*)``) and, for rotating flexible bodies, through the
body-frame point where the shapes ``S`` are evaluated (:mod:`gearsim.assembly.rotation`).

Two kinds of mesh (``[[meshes]] model``):

* ``"involute"``: the contact lines of a :class:`~gearsim.elements.geometry.GearPair` sliced by
  :func:`~gearsim.elements.geometry.slice_contact_lines` (``slices`` per line), with a constant, ISO 6336
  or tabulated stiffness per unit length.
* ``"line"``: the paper's LTI line (at the pitch point or at ``r = ro``) with ``Gamma_0 =
  contact_length``, ``h_0 = offset``. With ``contact_ratio = eps`` and tooth counts, tooth pair
  ``k`` is in contact while its roll position ``u = z1 theta*/(2 pi) + phase + k`` lies in
  ``[-eps/2, eps/2)``; each pair carries the line with weight ``1/eps``, so
  ``Gamma(theta*) = Gamma_0 n(theta*) / eps`` (``n`` = 1 or 2 pairs: the standard rectangular
  one/two-pair variation) and its mean is exactly the LTI ``Gamma_0``.

Internal meshes (the second gear internal, ``GearSpec.internal``; ``docs/internal_gears.md``): the
second gear turns in the first gear's sense (``rotation_increments``, ``speed_sign = +1``); an
involute internal mesh is the internal :class:`~gearsim.elements.geometry.GearPair`; a line mesh
acts at ``c1 - r1 e`` (``e`` the unit line of centres, the pitch point beyond gear 1 from the
ring centre) with the normal of :func:`~gearsim.elements.mesh.lti.mesh_normal` for the direction
``-e``. Contact points on internal teeth (inside the blank's inner radius) are evaluated on the
ring's rigid section extension where the body has one (``RingBody``: within one radial
thickness), else at the rim point at the inner radius.

The averaged (LTI) mesh of an involute pair is the line at the pitch point whose zeroth, first
and second axial moments of ``k`` equal the cycle means of the slices (``averaged_line``); for
rigid spur gears the rows are linear in ``z`` so the mean of ``K_m(theta*)`` equals it exactly.
Sampling over a cycle can average each sample over its cell (``window``): line meshes exactly
(overlap of the cell with each pair's contact interval), involute meshes by ``subsamples``
midpoint sub-samples.
"""

from __future__ import annotations

import csv
import math
import os
from dataclasses import dataclass

import numpy as np

from solvers.fourier import fourier_coefficients  # noqa: F401  (re-exported)
from gearsim.errors import CaseError
from gearsim.elements.geometry import (ConstantStiffness, GearPair, IsoStiffness,
                                       TabulatedStiffness, slice_contact_lines)
from gearsim.elements.geometry.case_gears import involute_pair, mesh_radius
from gearsim.elements.mesh.mesh_kernels import mesh_rows_kernel, weighted_gram_kernel
from gearsim.elements.mesh.tv_mesh_kernels import sampled_gram_kernel
from gearsim.elements.mesh.lti import MeshContact, line_mesh_geometry, mesh_normal  # noqa: F401  (re-exported)

N_PER_MM_UM = 1.0e9


def read_stiffness_table(path: str) -> TabulatedStiffness:
    """A ``k(theta*, s)`` table (CSV, columns ``theta_deg, s_mm, k_N_per_mm_um``) on a complete
    regular grid, periodic over one mesh cycle of the pinion.

    Raises
    ------
    CaseError
        If the file is missing, has other columns, or is not a complete grid.
    """
    try:
        with open(path, newline="") as fh:
            rows = list(csv.DictReader(fh))
    except OSError as exc:
        raise CaseError(f"stiffness_table = {path}: cannot be read ({exc.strerror})") from None
    need = ("theta_deg", "s_mm", "k_N_per_mm_um")
    if not rows or any(c not in rows[0] for c in need):
        raise CaseError(f"stiffness_table = {path}: needs the columns {', '.join(need)}")
    try:
        data = np.array([[float(r[c]) for c in need] for r in rows])
    except ValueError:
        raise CaseError(f"stiffness_table = {path}: every cell must be a number") from None
    th, s = np.unique(data[:, 0]), np.unique(data[:, 1])
    if len(data) != th.size * s.size:
        raise CaseError(f"stiffness_table = {path}: {len(data)} rows are not a complete grid of "
                        f"{th.size} theta x {s.size} s values")
    grid = np.full((th.size, s.size), np.nan)
    grid[np.searchsorted(th, data[:, 0]), np.searchsorted(s, data[:, 1])] = data[:, 2]
    if np.isnan(grid).any():
        raise CaseError(f"stiffness_table = {path}: repeated (theta, s) rows")
    return TabulatedStiffness(np.radians(th), s * 1e-3, grid * N_PER_MM_UM, periodic=True)


def slice_stiffness(mesh, pair, gear1=None, gear2=None):
    """Stiffness per unit length ``k(pair, theta*, s)`` of an involute mesh's slices."""
    if mesh.stiffness_model == "table":
        return read_stiffness_table(mesh.stiffness_table)
    if mesh.stiffness_model == "iso6336":
        moduli = (206.0e9, 206.0e9)
        if gear1 is not None and gear2 is not None:
            moduli = (gear1.material.youngs_modulus, gear2.material.youngs_modulus)
        return IsoStiffness(mesh.iso_distribution, youngs_moduli=moduli)
    k = mesh.contact_stiffness_per_length or mesh.stiffness_per_length
    return ConstantStiffness(float(k))


def averaged_involute_line(pair: GearPair, stiffness, slices_per_line: int = 10,
                           n_samples: int = 64, subsamples: int = 8) -> tuple[float, float, float]:
    """``(k, Gamma_0, h_0)`` of the line at the pitch point (along z) whose moments ``sum k l``,
    ``sum k l z`` and ``sum k l z^2`` are the cycle means of the slices of ``pair``.

    A uniform ``k`` gives exactly ``(k eps_alpha / cos(beta_b), b, 0)``: over a cycle the mean
    contact-line length per unit of face is ``eps_alpha / cos(beta_b)`` at every z
    (``docs/involute.md``). A table is sampled at ``n_samples`` cells of ``subsamples``
    midpoints each.
    """
    b = pair.face_width
    if not isinstance(stiffness, TabulatedStiffness):
        k = float(np.asarray(stiffness(pair, 0.0, np.zeros(1)), dtype=float).ravel()[0])
        return k * pair.transverse_contact_ratio / math.cos(pair.base_helix_angle), b, 0.0
    period = pair.mesh_period
    m = np.zeros(3)
    for t in range(n_samples * subsamples):
        sl = slice_contact_lines(pair, period * (t + 0.5) / (n_samples * subsamples),
                                 slices_per_line=slices_per_line, stiffness=stiffness)
        w = sl.stiffness
        z = sl.plane[:, 1]
        m += (w.sum(), (w * z).sum(), (w * z * z).sum())
    m /= n_samples * subsamples
    h = m[1] / m[0]
    length = min(math.sqrt(max(12.0 * (m[2] / m[0] - h * h), 0.0)), b - 2.0 * abs(h))
    return float(m[0] / length), float(length), float(h)


def averaged_involute_spec(mesh, gear1, gear2):
    """The ``MeshSpec`` of an involute mesh with its averaged (LTI) line filled in: the
    ``averaged_involute_line`` values as ``stiffness_per_length``, ``contact_length``,
    ``offset``, at the pitch radius, with the normal at the working transverse pressure angle
    (``pressure_angle`` in the normal section) unless one is given.

    Raises
    ------
    CaseError
        If the gears do not make a valid involute pair.
    """
    from dataclasses import replace
    pair = involute_pair(gear1, gear2, mesh)
    k, length, h = averaged_involute_line(pair, slice_stiffness(mesh, pair, gear1, gear2),
                                          mesh.slices)
    alpha = mesh.pressure_angle
    if alpha is None:
        alpha = math.atan(math.tan(pair.working_pressure_angle) * math.cos(gear1.helix_angle))
    return replace(mesh, stiffness_per_length=k, contact_length=length, offset=h,
                   pressure_angle=alpha, location="pitch_radius")


# ----------------------------------------------------------------------------- slices
@dataclass
class SliceSet:
    """Slices of one mesh at one or many mesh positions (a ``MeshContact`` with more facts).

    Arrays have one entry per slice; ``sample`` says to which requested position it belongs.
    """

    theta: np.ndarray            # (n_samples,) requested mesh positions [rad]
    sample: np.ndarray           # (nq,) int
    points: np.ndarray           # (nq, 3) global [m]
    lengths: np.ndarray          # (nq,) effective length (quadrature weight) [m]
    stiffness_per_length: np.ndarray  # (nq,) k [N/m^2]
    normal: np.ndarray           # (3,) mesh normal p
    tooth_pair: np.ndarray       # (nq,) tooth-pair index k (0: the pair at the pitch point at theta* = 0)
    path: np.ndarray             # (nq,) g along the path of contact [m] (line meshes: notional)
    z: np.ndarray                # (nq,) axial position from mid-face [m]
    slice_theta: np.ndarray      # (nq,) mesh position at which the slice was taken [rad]

    @property
    def weights(self) -> np.ndarray:
        """Spring stiffness ``k l`` of each slice [N/m]."""
        return self.stiffness_per_length * self.lengths

    @property
    def n_samples(self) -> int:
        return int(self.theta.shape[0])

    def total_stiffness(self) -> np.ndarray:
        """``sum k l`` per sample (n_samples,) [N/m]: the mesh stiffness of rigid spur gears."""
        return np.bincount(self.sample, self.weights, minlength=self.n_samples)

    def contact_length(self) -> np.ndarray:
        """``Gamma`` per sample (n_samples,) [m]."""
        return np.bincount(self.sample, self.lengths, minlength=self.n_samples)

    def as_contact(self, name: str, gears: tuple, damping_proportional: float = 0.0) -> MeshContact:
        """All slices as one :class:`~gearsim.elements.mesh.lti.MeshContact` (meaningful for one sample)."""
        n = len(self.lengths)
        return MeshContact(name, gears, self.points.copy(), self.weights.copy(),
                           np.repeat(self.normal[None, :], n, axis=0), damping_proportional)


#: Involute slicings by :meth:`TimeVaryingMesh._slicing_key` (oldest dropped first).
_SLICE_MEMO: dict = {}
_SLICE_MEMO_SIZE = 32


class TimeVaryingMesh:
    """One mesh of a case as a function of its mesh position ``theta*``.

    Parameters
    ----------
    case : Case
    mesh : MeshSpec
    centres : (n_gears, 3) array
        Gear centres [m] (``gearsim.elements.layout.gear_centres``).
    slices : int, optional
        Slices per contact line (involute meshes); default ``mesh.slices``.
    rule : {"midpoint", "gauss"}
        Slices along each line: equal slices at their centres, or Gauss-Legendre points (exact
        for the quadratic moments of rigid gears with 2 or more points).
    """

    def __init__(self, case, mesh, centres, slices: int | None = None, rule: str = "midpoint"):
        self.spec = mesh
        self.name = mesh.name
        names = [g.name for g in case.gears]
        self.gears = (names.index(mesh.gears[0]), names.index(mesh.gears[1]))
        g1, g2 = case.gear(mesh.gears[0]), case.gear(mesh.gears[1])
        self.gear_specs = (g1, g2)
        self.drive_sense = 1 if mesh.drive == "positive" else -1
        self.internal = bool(getattr(g1, "internal", False) or getattr(g2, "internal", False))
        self.speed_sign = 1 if self.internal else -1
        self.slices_per_line = int(slices if slices is not None else mesh.slices)
        self.rule = rule
        if self.slices_per_line < 1:
            raise CaseError(f"slices = {slices!r}: must be an integer >= 1")
        c1 = np.asarray(centres[self.gears[0]], dtype=float)
        self._pinion_centre = c1.copy()
        self.kind = mesh.model
        if self.kind == "involute":
            self.pair = involute_pair(g1, g2, mesh, c1)
            self.stiffness = slice_stiffness(mesh, self.pair, g1, g2)
            poa = self.pair.plane_of_action()
            self.normal = np.asarray(poa.tooth_normal, dtype=float)
            self.pitch_point = np.asarray(poa.origin, dtype=float)
            self.path_direction = np.asarray(poa.path_direction, dtype=float)
            self.teeth = (self.pair.pinion.teeth, self.pair.gear.teeth)
            self.contact_ratio = self.pair.transverse_contact_ratio
            self.base_pitch = self.pair.base_pitch
            self.path_limits = (self.pair.path_start, self.pair.path_end)
            self.face_width = self.pair.face_width
        else:
            self.pair = None
            self.stiffness = None
            self.pitch_point, self.normal, self.path_direction = line_mesh_geometry(g1, g2, mesh, c1)
            r1 = mesh_radius(g1, mesh.location)
            teeth = mesh.teeth
            if teeth is None and g1.teeth is not None and g2.teeth is not None:
                teeth = (g1.teeth, g2.teeth)
            self.teeth = None if teeth is None else (int(teeth[0]), int(teeth[1]))
            self.contact_ratio = float(mesh.contact_ratio or 1.0)
            self.base_pitch = 2.0 * math.pi * r1 / (self.teeth[0] if self.teeth else 1)
            half = 0.5 * self.contact_ratio * self.base_pitch
            self.path_limits = (-half, half)
            self.face_width = min(g1.face_width, g2.face_width)
            x, w = np.polynomial.legendre.leggauss(mesh.quadrature_points)
            self._line_z = mesh.offset + 0.5 * mesh.contact_length * x
            self._line_w = 0.5 * mesh.contact_length * w

    # ---------------------------------------------------------------- basic facts
    @property
    def time_varying(self) -> bool:
        """Whether the contact itself changes with ``theta*`` (lines moving or pairs changing)."""
        return self.kind == "involute" or self.contact_ratio != 1.0

    @property
    def mesh_period(self) -> float | None:
        """Pinion rotation per mesh cycle ``2 pi / z1`` [rad]; ``None`` for a line mesh without
        tooth counts."""
        return None if self.teeth is None else 2.0 * math.pi / self.teeth[0]

    @property
    def gear_ratio(self) -> float:
        """Speed ratio ``|w2 / w1|``: ``z1 / z2`` (or the mesh radii of a toothless line mesh)."""
        if self.teeth is not None:
            return self.teeth[0] / self.teeth[1]
        g1, g2 = self.gear_specs
        return mesh_radius(g1, self.spec.location) / mesh_radius(g2, self.spec.location)

    def rotation_increments(self, theta):
        """Body rotations ``(d phi_1, d phi_2)`` [rad] of the two gears from ``theta* = 0`` to
        ``theta``: ``s_d theta`` and ``-s_d theta z1/z2`` (internal mesh: ``+s_d theta z1/z2``,
        the same sense)."""
        th = np.asarray(theta, dtype=float)
        return self.drive_sense * th, self.speed_sign * self.drive_sense * th * self.gear_ratio

    # ---------------------------------------------------------------- slices
    def slices(self, theta, window: float = 0.0, subsamples: int = 1) -> SliceSet:
        """The slices at mesh position(s) ``theta`` [rad].

        Parameters
        ----------
        theta : float or (n,) array
        window : float
            Cell width [rad]: each sample is the average over ``[theta - window/2, theta +
            window/2)`` (exact for line meshes; ``subsamples`` midpoints for involute ones).
        subsamples : int
            Midpoint sub-samples per cell (involute meshes; 1: the value at ``theta``).
        """
        th = np.atleast_1d(np.asarray(theta, dtype=float)).ravel()
        if self.kind == "involute":
            return self._involute_slices(th, window, max(1, int(subsamples)))
        return self._line_slices(th, window)

    def _slicing_key(self, th, window, sub):
        """What the involute slicing at ``th`` depends on: the mesh and gear specifications
        (frozen dataclasses, every field in their repr), the pinion centre, the slicing
        settings, the positions, and the stamp of a stiffness table file."""
        files = []
        for name in ("stiffness_table", "unloaded_ste"):
            path = getattr(self.spec, name, None)
            if path:
                try:
                    st = os.stat(path)
                    files.append((path, st.st_mtime_ns, st.st_size))
                except OSError:
                    return None
        return (repr(self.spec), repr(self.gear_specs), self._pinion_centre.tobytes(),
                self.slices_per_line, self.rule, th.tobytes(), float(window), int(sub),
                tuple(files))

    def _involute_slices(self, th, window, sub):
        """The slices of :meth:`slices` for an involute mesh, computed once per geometry and
        positions (:data:`_SLICE_MEMO`: a model derived by ``with_damping`` or another
        assembly of the same case slices the same teeth again otherwise); fresh copies."""
        key = self._slicing_key(th, window, sub)
        got = _SLICE_MEMO.get(key) if key is not None else None
        if got is None:
            got = self._involute_slices_now(th, window, sub)
            if key is not None:
                if len(_SLICE_MEMO) >= _SLICE_MEMO_SIZE:
                    _SLICE_MEMO.pop(next(iter(_SLICE_MEMO)))
                _SLICE_MEMO[key] = got
        return SliceSet(th.copy(), *(a.copy() for a in got))

    def _involute_slices_now(self, th, window, sub):
        parts = []
        for t, theta in enumerate(th):
            for j in range(sub):
                tj = theta if sub == 1 else theta + window * ((j + 0.5) / sub - 0.5)
                sl = slice_contact_lines(self.pair, tj, slices_per_line=self.slices_per_line,
                                         rule=self.rule, stiffness=self.stiffness)
                parts.append((t, tj, sl))
        n = sum(len(p[2]) for p in parts)
        out = dict(sample=np.empty(n, np.int64), points=np.empty((n, 3)), lengths=np.empty(n),
                   k=np.empty(n), pair=np.empty(n, np.int64), path=np.empty(n), z=np.empty(n),
                   st=np.empty(n))
        i = 0
        for t, tj, sl in parts:
            m = len(sl)
            sli = slice(i, i + m)
            out["sample"][sli] = t
            out["points"][sli] = sl.global_points
            out["lengths"][sli] = sl.lengths / sub
            out["k"][sli] = sl.stiffness_per_length
            out["pair"][sli] = sl.tooth_pair
            out["path"][sli] = sl.plane[:, 0]
            out["z"][sli] = sl.plane[:, 1]
            out["st"][sli] = tj
            i += m
        return (out["sample"], out["points"], out["lengths"], out["k"], self.normal.copy(),
                out["pair"], out["path"], out["z"], out["st"])

    def pair_fractions(self, theta, window: float = 0.0):
        """Line meshes: ``(sample, k, f)`` of every tooth pair in contact, ``f`` the fraction of
        the cell (or 1 at a point) during which pair ``k`` is in contact."""
        th = np.atleast_1d(np.asarray(theta, dtype=float)).ravel()
        eps = self.contact_ratio
        if self.teeth is None:
            return np.arange(th.size), np.zeros(th.size, np.int64), np.ones(th.size), np.zeros(th.size)
        z1 = self.teeth[0]
        u0 = z1 * th / (2.0 * math.pi) + self.spec.phase
        du = z1 * window / (2.0 * math.pi)
        samples, pairs, fracs, rolls = [], [], [], []
        for t, u in enumerate(u0):
            k_lo = int(math.floor(-0.5 * eps - u - du)) - 1
            k_hi = int(math.ceil(0.5 * eps - u + du)) + 1
            for k in range(k_lo, k_hi + 1):
                uk = u + k
                if du > 0.0:
                    f = max(0.0, min(uk + 0.5 * du, 0.5 * eps) - max(uk - 0.5 * du, -0.5 * eps)) / du
                else:
                    f = 1.0 if -0.5 * eps <= uk < 0.5 * eps else 0.0
                if f > 0.0:
                    samples.append(t), pairs.append(k), fracs.append(f), rolls.append(uk)
        return (np.array(samples, np.int64), np.array(pairs, np.int64), np.array(fracs),
                np.array(rolls))

    def _line_slices(self, th, window):
        samples, pairs, fracs, rolls = self.pair_fractions(th, window)
        nq = self._line_z.size
        n = samples.size * nq
        rep = np.repeat(np.arange(samples.size), nq)
        zq = np.tile(self._line_z, samples.size)
        points = np.repeat(self.pitch_point[None, :], n, axis=0)
        points[:, 2] += zq
        lengths = np.tile(self._line_w, samples.size) * fracs[rep] / self.contact_ratio
        k = np.full(n, float(self.spec.stiffness_per_length))
        path = rolls[rep] * self.base_pitch if self.teeth else np.zeros(n)
        return SliceSet(th, samples[rep], points, lengths, k, self.normal, pairs[rep], path, zq,
                        th[samples[rep]])

    # ---------------------------------------------------------------- Gamma, h
    def contact_length(self, theta, window: float = 0.0):
        """Total contact length ``Gamma(theta*)`` [m] (array like ``theta``; for line meshes the
        effective length ``Gamma_0 n / eps``)."""
        th = np.asarray(theta, dtype=float)
        if self.kind == "involute" and window == 0.0:
            return self.pair.contact_length(th)
        out = self.slices(th, window).contact_length()
        return out.reshape(th.shape) if th.ndim else float(out[0])

    def contact_offset(self, theta):
        """Offset ``h(theta*)`` [m] of the contact zone (``GearPair.contact_offset``; line meshes:
        the constant ``offset``)."""
        th = np.asarray(theta, dtype=float)
        if self.kind == "involute":
            return self.pair.contact_offset(th)
        return np.full(th.shape, float(self.spec.offset)) if th.ndim else float(self.spec.offset)

    def averaged_line(self, n_samples: int = 64, subsamples: int = 8) -> tuple[float, float, float]:
        """``(k, Gamma_0, h_0)`` of the averaged (LTI) line at the pitch point.

        For line meshes the spec values. For involute meshes the line whose moments
        ``sum k l``, ``sum k l z``, ``sum k l z^2`` equal the cycle means of the slices: for a
        uniform ``k`` exactly ``(k eps_alpha b / (cos(beta_b) b), b, 0)`` (the mean contact density
        is uniform over the face), for a table by cell-averaged sampling.
        """
        if self.kind != "involute":
            return (float(self.spec.stiffness_per_length), float(self.spec.contact_length),
                    float(self.spec.offset))
        key = (n_samples, subsamples)
        cache = self.__dict__.setdefault("_averaged", {})
        if key not in cache:
            cache[key] = averaged_involute_line(self.pair, self.stiffness, self.slices_per_line,
                                                n_samples, subsamples)
        return cache[key]

    def averaged_contact(self, damping_proportional: float = 0.0) -> MeshContact:
        """The averaged (LTI) mesh: Gauss points on the line at the pitch point along z with the
        ``averaged_line`` values (equals ``gearsim.elements.mesh.lti.lti_mesh_contact`` for line meshes)."""
        k, length, h = self.averaged_line()
        x, w = np.polynomial.legendre.leggauss(self.spec.quadrature_points)
        pts = np.repeat(self.pitch_point[None, :], x.size, axis=0)
        pts[:, 2] += h + 0.5 * length * x
        return MeshContact(self.name, self.gears, pts, k * 0.5 * length * w,
                           np.repeat(self.normal[None, :], x.size, axis=0), damping_proportional)

    def pitch_row_point(self) -> np.ndarray:
        """The point where the dynamic transmission error is read: the pitch point at the
        averaged contact's centre ``z = h_0``."""
        pt = self.pitch_point.copy()
        pt[2] += self.averaged_line()[2]
        return pt


# ----------------------------------------------------------------------------- K_m(theta*)
def rotated_shapes(body, u_global: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """Shape vectors (n, 3, nf) in global axes at global offsets ``u`` from a body's centre, the
    body turned by ``angles[q]`` about z at point q (§9: body-fixed shapes seen by a fixed mesh).

    Contact points beyond the blank's outer radius (on the teeth of an involute mesh) take the
    shape of the rim point beneath them (same body angle and z, radius ``outer_radius``): the
    teeth are rigid and move with the rim, as the paper's mesh at ``r = ro``. Contact points on
    internal teeth (inside ``inner_radius``) are rigid extensions of the rim section where the
    body has one (``tooth_reach``, a ``RingBody``: one radial thickness), evaluated at the
    point itself; deeper points, or bodies without it, take the rim point at ``inner_radius``.
    """
    n = u_global.shape[0]
    if body.n_flex == 0:
        return np.zeros((n, 3, 0))
    c, s = np.cos(angles), np.sin(angles)
    ub = np.empty_like(u_global)
    ub[:, 0] = c * u_global[:, 0] + s * u_global[:, 1]
    ub[:, 1] = -s * u_global[:, 0] + c * u_global[:, 1]
    ub[:, 2] = u_global[:, 2]
    ro = getattr(body, "outer_radius", None)
    if ro is not None:
        r = np.hypot(ub[:, 0], ub[:, 1])
        f = np.where(r > ro, ro / np.maximum(r, 1e-300), 1.0)
        ri = getattr(body, "inner_radius", None)
        if ri is not None:
            r_in = ri - float(getattr(body, "tooth_reach", 0.0))
            f = np.where(r < r_in, r_in / np.maximum(r, 1e-300), f)
        ub[:, 0] *= f
        ub[:, 1] *= f
    Sb = np.asarray(body.shape(np.ascontiguousarray(ub)), dtype=float)
    S = np.empty_like(Sb)
    S[:, 0] = c[:, None] * Sb[:, 0] - s[:, None] * Sb[:, 1]
    S[:, 1] = s[:, None] * Sb[:, 0] + c[:, None] * Sb[:, 1]
    S[:, 2] = Sb[:, 2]
    return np.ascontiguousarray(S)


def pitch_point_row(mesh: TimeVaryingMesh, centres, bodies, angles=(0.0, 0.0)) -> np.ndarray:
    """Row (n1 + n2,) of the relative displacement along ``p`` at the pitch point (mid contact):
    the transmission error as a displacement along the line of action."""
    i, j = mesh.gears
    pt = mesh.pitch_row_point()[None, :]
    u1, u2 = np.ascontiguousarray(pt - centres[i]), np.ascontiguousarray(pt - centres[j])
    S1 = rotated_shapes(bodies[i], u1, np.array([angles[0]], dtype=float))
    S2 = rotated_shapes(bodies[j], u2, np.array([angles[1]], dtype=float))
    return mesh_rows_kernel(u1, u2, np.ascontiguousarray(mesh.normal[None, :]), S1, S2)[0]


def slice_rows(mesh: TimeVaryingMesh, sl: SliceSet, centres, bodies, angles) -> np.ndarray:
    """Deflection rows ``g_q`` (nq, n1 + n2) of the slices (eqs. 14, 18).

    ``angles`` is ``(a1, a2)``: each gear's body rotation, a scalar or one value per slice.
    """
    i, j = mesh.gears
    nq = sl.points.shape[0]
    a1 = np.broadcast_to(np.asarray(angles[0], dtype=float), (nq,))
    a2 = np.broadcast_to(np.asarray(angles[1], dtype=float), (nq,))
    u1 = np.ascontiguousarray(sl.points - centres[i])
    u2 = np.ascontiguousarray(sl.points - centres[j])
    S1 = rotated_shapes(bodies[i], u1, a1)
    S2 = rotated_shapes(bodies[j], u2, a2)
    normals = np.ascontiguousarray(np.repeat(sl.normal[None, :], nq, axis=0))
    return mesh_rows_kernel(u1, u2, normals, S1, S2)


def mesh_stiffness(mesh: TimeVaryingMesh, theta: float, centres, bodies, angles=(0.0, 0.0)):
    """``K_m(theta*)`` of eqs. 17 / 23 on the coordinates ``[q_i, q_j]`` of the mesh's gears.

    Parameters
    ----------
    mesh : TimeVaryingMesh
    theta : float
        Mesh position [rad].
    centres : (n_gears, 3) array
    bodies : list of bodies
    angles : (float, float)
        Body rotations of the two gears at which their shapes meet the mesh (§9).
    """
    sl = mesh.slices(float(theta))
    G = slice_rows(mesh, sl, centres, bodies, angles)
    return weighted_gram_kernel(G, np.ascontiguousarray(sl.weights))


def mesh_stiffness_samples(mesh: TimeVaryingMesh, theta, centres, bodies, angles=None,
                           window: float = 0.0, subsamples: int = 1):
    """``K_m`` at many mesh positions, (n, n1 + n2, n1 + n2).

    ``angles``: ``None`` (bodies at zero rotation) or an (n, 2) array of the two gears' body
    rotations at each sample (one value per sample, applied to all its slices).
    """
    th = np.atleast_1d(np.asarray(theta, dtype=float)).ravel()
    sl = mesh.slices(th, window, subsamples)
    if angles is None:
        a = (0.0, 0.0)
    else:
        ang = np.asarray(angles, dtype=float).reshape(th.size, 2)
        a = (ang[sl.sample, 0], ang[sl.sample, 1])
    G = slice_rows(mesh, sl, centres, bodies, a)
    return sampled_gram_kernel(np.ascontiguousarray(G), np.ascontiguousarray(sl.weights),
                               np.ascontiguousarray(sl.sample), th.size)


def mesh_stiffness_fourier(mesh: TimeVaryingMesh, centres, bodies, harmonics: int,
                           samples: int = 64, subsamples: int = 1) -> np.ndarray:
    """Fourier series of ``K_m(theta*)`` over one mesh cycle (bodies not turning), for harmonic
    balance: (2H+1, n, n), index ``H + h`` the coefficient of ``exp(i h 2 pi theta*/period)``."""
    if mesh.mesh_period is None:
        raise CaseError(f"meshes {mesh.name}: a line mesh needs tooth counts for a mesh cycle")
    th = mesh.mesh_period * np.arange(samples) / samples
    K = mesh_stiffness_samples(mesh, th, centres, bodies, window=mesh.mesh_period / samples,
                               subsamples=subsamples)
    return fourier_coefficients(K, harmonics)


def time_varying_meshes(case, centres, slices: int | None = None) -> list[TimeVaryingMesh]:
    """One :class:`TimeVaryingMesh` per ``[[meshes]]`` entry, in case order."""
    return [TimeVaryingMesh(case, m, centres, slices) for m in case.meshes]
