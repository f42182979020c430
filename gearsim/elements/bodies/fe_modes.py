"""Gear body from imported finite-element modes (paper section 4.3, eqs. 25-26).

The flexible coordinates are the amplitudes of fixed-interface (hub clamped) normal modes
computed by an external FE code: ``d(u) = R + theta x u + S(u) q_f`` with ``S`` the mode
shapes (eq. 25), so the mesh stiffness of eq. 26 follows from ``S`` at the contact points.

* ``K_ff = diag(omega_i^2 m_i)`` with the FE natural frequencies and modal masses;
* the mass matrix (eq. 34) is the lumped-mass sum ``sum_k m_k J_k^T J_k`` with
  ``J_k = [I, -skew(u_k), S(u_k)]`` over the FE nodes (plus optional nodal rotary inertias in
  the rigid rotation block). Its flexible block must reproduce ``diag(m_i)``; a deviation
  above ``mass_tolerance`` is reported with :class:`FEModalMassWarning`;
* ``shape(points)`` interpolates the nodal translations linearly on the FE triangulation of
  the mid-surface; with nodal rotations ``theta`` a point offset by ``dz`` from the
  mid-surface also moves by ``theta x (0, 0, dz)`` (plate/shell kinematics).

The file format is described in ``docs/fe_modes.md``; files are read with
``allow_pickle=False`` and validated field by field.
"""

from __future__ import annotations

import hashlib
import math
import os
import warnings
from typing import NamedTuple

import numpy as np
from scipy.spatial import cKDTree

from gearsim.elements.bodies.base import flexible_part, rigid_flexible_mass
from gearsim.errors import CaseError

FORMAT_VERSION = 1
REQUIRED_FIELDS = ("nodes", "triangles", "mode_shapes", "frequencies_hz", "modal_masses",
                   "node_masses", "units", "description")
OPTIONAL_FIELDS = ("mode_rotations", "node_rotary_inertias", "format_version")
META_PREFIX = "meta_"


class FEModalMassWarning(UserWarning):
    """The lumped-mass flexible block differs from ``diag(modal_masses)``."""


class FEModeLabel(NamedTuple):
    """Imported-mode label: dominant mode ``index``, its frequency and the nodal diameters
    ``n`` of the rim displacement (least-squares Fourier fit, ``-1`` if undetermined)."""

    index: int
    frequency_hz: float
    n: int

    def __str__(self) -> str:
        return f"FE mode {self.index} ({self.frequency_hz:.1f} Hz, n={self.n})"


# ---------------------------------------------------------------------- validation
def _fail(source: str, msg: str) -> CaseError:
    return CaseError(f"{source}: {msg}")


def _float_array(source, name, value, shape, *, positive=False, nonnegative=False):
    a = np.asarray(value)
    if a.dtype.kind not in "fiu" or a.dtype == np.bool_:
        raise _fail(source, f"{name} dtype = {a.dtype}: must be a real (float) array")
    a = a.astype(np.float64)
    expect = tuple(a.shape[i] if s is None else s for i, s in enumerate(shape)) \
        if a.ndim == len(shape) else None
    if expect is None or a.shape != expect:
        want = "(" + ", ".join("n" if s is None else str(s) for s in shape) + ")"
        raise _fail(source, f"{name} shape = {a.shape}: must be {want}")
    bad = ~np.isfinite(a)
    if bad.any():
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        raise _fail(source, f"{name}[{idx}] = {a[idx]}: must be finite")
    if positive and np.any(a <= 0):
        idx = tuple(int(i) for i in np.argwhere(a <= 0)[0])
        raise _fail(source, f"{name}[{idx}] = {a[idx]:.6g}: must be > 0")
    if nonnegative and np.any(a < 0):
        idx = tuple(int(i) for i in np.argwhere(a < 0)[0])
        raise _fail(source, f"{name}[{idx}] = {a[idx]:.6g}: must be >= 0")
    return a


def _text(source, name, value) -> str:
    a = np.asarray(value)
    if a.dtype.kind != "U" or a.ndim != 0:
        raise _fail(source, f"{name} = {value!r}: must be a text scalar")
    return str(a)


def validate_fe_modes(fields: dict, source: str = "<arrays>") -> dict:
    """Check the fields of an FE-modes set (see ``docs/fe_modes.md``) and return them as
    float64 / int64 arrays (texts as ``str``, ``meta_*`` entries under ``"metadata"``).

    Raises
    ------
    CaseError (a ValueError)
        One line naming the file, the field, the offending value and what is allowed.
    """
    names = set(fields)
    missing = [f for f in REQUIRED_FIELDS if f not in names]
    if missing:
        raise _fail(source, f"missing field {missing[0]!r} (required: "
                            f"{', '.join(REQUIRED_FIELDS)})")
    unknown = sorted(n for n in names if n not in REQUIRED_FIELDS + OPTIONAL_FIELDS
                     and not n.startswith(META_PREFIX))
    if unknown:
        raise _fail(source, f"unknown field {unknown[0]!r} (allowed: required fields, "
                            f"{', '.join(OPTIONAL_FIELDS)}, or '{META_PREFIX}*')")
    out: dict = {}
    if "format_version" in names:
        v = np.asarray(fields["format_version"])
        if v.ndim != 0 or v.dtype.kind not in "iu" or int(v) != FORMAT_VERSION:
            raise _fail(source, f"format_version = {v!r}: must be {FORMAT_VERSION}")
    units = _text(source, "units", fields["units"])
    if units != "SI":
        raise _fail(source, f"units = {units!r}: must be 'SI' (m, kg, Hz)")
    out["units"] = units
    out["description"] = _text(source, "description", fields["description"])

    nodes = _float_array(source, "nodes", fields["nodes"], (None, 3))
    n_nodes = nodes.shape[0]
    if n_nodes < 3:
        raise _fail(source, f"nodes shape = {nodes.shape}: need at least 3 nodes")
    tri = np.asarray(fields["triangles"])
    if tri.dtype.kind not in "iu" or tri.ndim != 2 or tri.shape[1] != 3 or tri.shape[0] < 1:
        raise _fail(source, f"triangles shape = {tri.shape}, dtype = {tri.dtype}: must be an "
                            "integer (n_triangles, 3) array")
    tri = tri.astype(np.int64)
    if tri.min() < 0 or tri.max() >= n_nodes:
        bad = int(tri.min()) if tri.min() < 0 else int(tri.max())
        raise _fail(source, f"triangles entry = {bad}: node indices must lie in "
                            f"[0, {n_nodes - 1}]")
    xy = nodes[:, :2]
    area = 0.5 * np.abs(np.cross(xy[tri[:, 1]] - xy[tri[:, 0]], xy[tri[:, 2]] - xy[tri[:, 0]]))
    scale = np.ptp(xy, axis=0).max() ** 2
    if np.any(area <= 1e-14 * scale):
        k = int(np.argmin(area))
        raise _fail(source, f"triangles[{k}] in-plane area = {area[k]:.3g} m^2: triangles "
                            "must be non-degenerate in the x-y plane")
    out["nodes"], out["triangles"] = nodes, tri

    S = _float_array(source, "mode_shapes", fields["mode_shapes"], (n_nodes, 3, None))
    n_modes = S.shape[2]
    if n_modes < 1:
        raise _fail(source, f"mode_shapes shape = {S.shape}: need at least one mode")
    out["mode_shapes"] = S
    freq = _float_array(source, "frequencies_hz", fields["frequencies_hz"], (n_modes,),
                        positive=True)
    if np.any(np.diff(freq) < 0):
        k = int(np.argmax(np.diff(freq) < 0))
        raise _fail(source, f"frequencies_hz[{k + 1}] = {freq[k + 1]:.6g}: must be "
                            f"ascending (previous {freq[k]:.6g})")
    out["frequencies_hz"] = freq
    out["modal_masses"] = _float_array(source, "modal_masses", fields["modal_masses"],
                                       (n_modes,), positive=True)
    m = _float_array(source, "node_masses", fields["node_masses"], (n_nodes,), nonnegative=True)
    if m.sum() <= 0:
        raise _fail(source, "node_masses sum = 0: the body must have mass")
    out["node_masses"] = m
    out["mode_rotations"] = (None if "mode_rotations" not in names else _float_array(
        source, "mode_rotations", fields["mode_rotations"], (n_nodes, 3, n_modes)))
    out["node_rotary_inertias"] = (None if "node_rotary_inertias" not in names else
                                   _float_array(source, "node_rotary_inertias",
                                                fields["node_rotary_inertias"], (n_nodes, 3),
                                                nonnegative=True))
    meta = {}
    for name in sorted(n for n in names if n.startswith(META_PREFIX)):
        a = np.asarray(fields[name])
        if a.dtype.kind == "O":
            raise _fail(source, f"{name} dtype = object: metadata must be numbers or text")
        meta[name[len(META_PREFIX):]] = a
    out["metadata"] = meta
    return out


def load_fe_modes_npz(path) -> dict:
    """Read and validate an FE-modes ``.npz`` (``allow_pickle=False``); see
    :func:`validate_fe_modes` for the returned dict."""
    source = os.fspath(path)
    if not os.path.isfile(source):
        raise CaseError(f"{source}: no such file (an FE-modes .npz is expected)")
    try:
        with np.load(source, allow_pickle=False) as data:
            fields = {}
            for name in data.files:
                try:
                    fields[name] = data[name]
                except ValueError as exc:  # object arrays need pickle
                    raise CaseError(f"{source}: field {name!r} is a pickled object array "
                                    f"({exc}); only numeric and text arrays are allowed") \
                        from None
    except CaseError:
        raise
    except Exception as exc:  # not a zip / not an npz
        raise CaseError(f"{source}: not a readable .npz file ({type(exc).__name__}: {exc})") \
            from None
    return validate_fe_modes(fields, source)


def write_fe_modes_npz(path, *, nodes, triangles, mode_shapes, frequencies_hz, modal_masses,
                       node_masses, description, mode_rotations=None,
                       node_rotary_inertias=None, metadata=None) -> dict:
    """Validate and write an FE-modes set as a compressed ``.npz`` (format of
    ``docs/fe_modes.md``). ``metadata`` entries are stored as ``meta_<key>`` (numbers or text).

    Returns the validated fields (as :func:`load_fe_modes_npz` would read them back).
    """
    fields = dict(nodes=np.asarray(nodes, dtype=np.float64),
                  triangles=np.asarray(triangles, dtype=np.int64),
                  mode_shapes=np.asarray(mode_shapes, dtype=np.float64),
                  frequencies_hz=np.asarray(frequencies_hz, dtype=np.float64),
                  modal_masses=np.asarray(modal_masses, dtype=np.float64),
                  node_masses=np.asarray(node_masses, dtype=np.float64),
                  units=np.array("SI"), description=np.array(str(description)),
                  format_version=np.array(FORMAT_VERSION, dtype=np.int64))
    if mode_rotations is not None:
        fields["mode_rotations"] = np.asarray(mode_rotations, dtype=np.float64)
    if node_rotary_inertias is not None:
        fields["node_rotary_inertias"] = np.asarray(node_rotary_inertias, dtype=np.float64)
    for key, value in (metadata or {}).items():
        fields[META_PREFIX + key] = np.array(value) if isinstance(value, str) \
            else np.asarray(value)
    checked = validate_fe_modes(fields, os.fspath(path))
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    np.savez_compressed(path, **fields)
    return checked


def content_sha256(fields: dict) -> str:
    """SHA-256 over the array contents of an FE-modes set (names sorted; dtype, shape and
    bytes of each), independent of the zip container's time stamps."""
    h = hashlib.sha256()
    for name in sorted(fields):
        value = fields[name]
        if value is None:
            continue
        if isinstance(value, dict):
            for k in sorted(value):
                a = np.ascontiguousarray(value[k])
                h.update(f"{name}.{k}|{a.dtype.str}|{a.shape}".encode())
                h.update(a.tobytes())
            continue
        a = np.ascontiguousarray(np.asarray(value))
        h.update(f"{name}|{a.dtype.str}|{a.shape}".encode())
        h.update(a.tobytes())
    return h.hexdigest()


# ---------------------------------------------------------------------- interpolation
class TriangleInterpolator:
    """Piecewise-linear interpolation on a triangulation of the x-y plane.

    Points inside a triangle get its barycentric weights; points outside the mesh by at most
    ``tolerance`` [m] get the linear extension of the nearest triangle; farther points raise.
    """

    def __init__(self, xy: np.ndarray, triangles: np.ndarray, tolerance: float):
        self.xy = np.ascontiguousarray(xy, dtype=np.float64)
        self.triangles = np.ascontiguousarray(triangles, dtype=np.int64)
        self.tolerance = float(tolerance)
        a = self.xy[self.triangles[:, 0]]
        e1 = self.xy[self.triangles[:, 1]] - a
        e2 = self.xy[self.triangles[:, 2]] - a
        T = np.stack([e1, e2], axis=2)  # (n_tri, 2, 2): columns e1, e2
        self._origin = a
        self._inv = np.linalg.inv(T)
        self._tree = cKDTree((a + self.xy[self.triangles[:, 1]]
                              + self.xy[self.triangles[:, 2]]) / 3.0)

    def _bary(self, p: np.ndarray, tri: np.ndarray) -> np.ndarray:
        """Barycentric coordinates (..., 3) of points p (..., 2) in triangles tri (...)."""
        d = p - self._origin[tri]
        l12 = np.einsum("...ij,...j->...i", self._inv[tri], d)
        return np.concatenate([1.0 - l12.sum(axis=-1, keepdims=True), l12], axis=-1)

    def _distance(self, p: np.ndarray, tri: np.ndarray) -> np.ndarray:
        """Euclidean distance from points p (..., 2) to triangles tri (...) (0 inside)."""
        lam = self._bary(p, tri)
        inside = lam.min(axis=-1) >= 0.0
        dist = np.full(lam.shape[:-1], np.inf)
        verts = self.xy[self.triangles[tri]]  # (..., 3, 2)
        for i in range(3):
            a, b = verts[..., i, :], verts[..., (i + 1) % 3, :]
            ab = b - a
            t = np.clip(np.einsum("...i,...i->...", p - a, ab)
                        / np.einsum("...i,...i->...", ab, ab), 0.0, 1.0)
            q = a + t[..., None] * ab
            dist = np.minimum(dist, np.linalg.norm(p - q, axis=-1))
        return np.where(inside, 0.0, dist)

    def locate(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Triangle index, barycentric weights (n, 3) and distance outside the mesh [m]."""
        p = np.ascontiguousarray(p, dtype=np.float64)
        n_tri = self.triangles.shape[0]
        k = min(16, n_tri)
        _, cand = self._tree.query(p, k=k)
        cand = np.asarray(cand).reshape(p.shape[0], k)
        lam = self._bary(p[:, None, :], cand)
        score = lam.min(axis=-1)
        best = np.argmax(score, axis=1)
        rows = np.arange(p.shape[0])
        tri = cand[rows, best]
        dist = np.zeros(p.shape[0])
        eps = 1e-12
        lost = np.nonzero(score[rows, best] < -eps)[0]
        for i in lost:  # exhaustive search: exact even for meshes with poor candidate lists
            all_tri = np.arange(n_tri)
            d = self._distance(np.broadcast_to(p[i], (n_tri, 2)), all_tri)
            j = int(np.argmin(d))
            tri[i], dist[i] = j, d[j]
        return tri, self._bary(p, tri), dist


# ---------------------------------------------------------------------- the body
class FEModesBody:
    """Gear body whose flexible coordinates are imported fixed-interface FE modes (sec. 4.3).

    Parameters
    ----------
    nodes : (n_nodes, 3) array
        Node positions on the body's mid-surface, body frame [m].
    triangles : (n_tri, 3) int array
        Triangulation of the nodes in the x-y plane (used by :meth:`shape`).
    mode_shapes : (n_nodes, 3, n_modes) array
        Nodal translations per unit modal coordinate (body axes) [m/m].
    frequencies_hz : (n_modes,) array
        Fixed-interface natural frequencies [Hz], ascending.
    modal_masses : (n_modes,) array
        ``phi_i^T M_FE phi_i`` [kg] for the stored shapes.
    node_masses : (n_nodes,) array
        Lumped nodal masses [kg] (they form eq. 34).
    mode_rotations : (n_nodes, 3, n_modes) array, optional
        Nodal rotations [rad per unit modal coordinate] (plate/shell models).
    node_rotary_inertias : (n_nodes, 3) array, optional
        Diagonal rotary inertias of the nodes' mass patches [kg m^2]; they enter the rigid
        rotation block only (the flexible block is that of the FE mass, which for a Kirchhoff
        plate has no rotary inertia).
    description : str
    outside_tolerance : float, optional
        How far [m] a point may lie outside the mesh (default 10 % of the median edge).
    mass_tolerance : float
        Allowed ``max |M_ff - diag(m)|_ij / sqrt(m_i m_j)`` before a warning (default 0.02).
    use_rotations : bool
        Apply ``mode_rotations`` to points off the mid-surface (default True).
    """

    def __init__(self, nodes, triangles, mode_shapes, frequencies_hz, modal_masses,
                 node_masses, mode_rotations=None, node_rotary_inertias=None, description="",
                 outside_tolerance=None, mass_tolerance=0.02, use_rotations=True,
                 source="<arrays>", metadata=None):
        fields = dict(nodes=nodes, triangles=triangles, mode_shapes=mode_shapes,
                      frequencies_hz=frequencies_hz, modal_masses=modal_masses,
                      node_masses=node_masses, units=np.array("SI"),
                      description=np.array(str(description)))
        if mode_rotations is not None:
            fields["mode_rotations"] = mode_rotations
        if node_rotary_inertias is not None:
            fields["node_rotary_inertias"] = node_rotary_inertias
        f = validate_fe_modes(fields, source)
        self._init_from_fields(f, outside_tolerance, mass_tolerance, use_rotations, source)
        if metadata:
            self.metadata = dict(metadata)

    @classmethod
    def from_npz(cls, path, n_modes=None, outside_tolerance=None, mass_tolerance=0.02,
                 use_rotations=True) -> "FEModesBody":
        """Load an FE-modes file (``docs/fe_modes.md``), keeping the lowest ``n_modes``."""
        f = load_fe_modes_npz(path)
        available = f["frequencies_hz"].size
        if n_modes is not None:
            if isinstance(n_modes, bool) or not isinstance(n_modes, (int, np.integer)) \
                    or not 1 <= n_modes <= available:
                raise CaseError(f"n_modes = {n_modes!r}: must be an integer in "
                                f"[1, {available}] (modes in {os.fspath(path)})")
            for key in ("mode_shapes", "mode_rotations"):
                if f[key] is not None:
                    f[key] = f[key][:, :, :n_modes]
            f["frequencies_hz"] = f["frequencies_hz"][:n_modes]
            f["modal_masses"] = f["modal_masses"][:n_modes]
        body = cls.__new__(cls)
        body._init_from_fields(f, outside_tolerance, mass_tolerance, use_rotations,
                               os.fspath(path))
        return body

    def _init_from_fields(self, f, outside_tolerance, mass_tolerance, use_rotations, source):
        self.source = source
        self.description = f["description"]
        self.metadata = f.get("metadata", {})
        self.nodes = f["nodes"]
        self.triangles = f["triangles"]
        self.mode_shapes = f["mode_shapes"]
        self.mode_rotations = f["mode_rotations"] if use_rotations else None
        self.frequencies_hz = f["frequencies_hz"]
        self.modal_masses = f["modal_masses"]
        self.node_masses = f["node_masses"]
        self.node_rotary_inertias = f["node_rotary_inertias"]
        self.n_flex = int(self.frequencies_hz.size)
        tri = self.triangles
        xy = self.nodes[:, :2]
        edges = np.concatenate([xy[tri[:, 1]] - xy[tri[:, 0]], xy[tri[:, 2]] - xy[tri[:, 1]],
                                xy[tri[:, 0]] - xy[tri[:, 2]]])
        self.median_edge = float(np.median(np.linalg.norm(edges, axis=1)))
        if outside_tolerance is None:
            outside_tolerance = 0.1 * self.median_edge
        try:
            tol = float(outside_tolerance)
        except (TypeError, ValueError):
            tol = float("nan")
        if not math.isfinite(tol) or tol < 0:
            raise CaseError(f"outside_tolerance = {outside_tolerance!r}: must be a finite "
                            "distance >= 0 [m]")
        self.outside_tolerance = tol
        try:
            mtol = float(mass_tolerance)
        except (TypeError, ValueError):
            mtol = float("nan")
        if not math.isfinite(mtol) or mtol <= 0:
            raise CaseError(f"mass_tolerance = {mass_tolerance!r}: must be a number > 0")
        self._interp = TriangleInterpolator(xy, tri, tol)
        self._mass = None
        m = self.modal_masses
        Mff = np.einsum("k,kai,kaj->ij", self.node_masses, self.mode_shapes, self.mode_shapes)
        self.modal_mass_deviation = float(np.max(np.abs(Mff - np.diag(m))
                                                 / np.sqrt(np.outer(m, m))))
        if self.modal_mass_deviation > mtol:
            warnings.warn(f"{source}: lumped-mass flexible block differs from "
                          f"diag(modal_masses) by {self.modal_mass_deviation:.3g} (relative, "
                          f"tolerance {mtol:.3g}); mesh too coarse for lumping or modal masses "
                          "inconsistent with node_masses", FEModalMassWarning, stacklevel=3)

    # ------------------------------------------------------------------ interface
    @property
    def n_dof(self) -> int:
        return 6 + self.n_flex

    def stiffness_matrix(self) -> np.ndarray:
        """``K_ff = diag(omega_i^2 m_i)`` (fixed-interface modes) in the (6 + n_flex) layout."""
        K = np.zeros((self.n_dof, self.n_dof))
        omega = 2.0 * math.pi * self.frequencies_hz
        K[6:, 6:] = np.diag(omega**2 * self.modal_masses)
        return K

    def mass_matrix(self) -> np.ndarray:
        """Eq. 34 from the lumped nodal masses, ``sum_k m_k J_k^T J_k``, plus the nodal rotary
        inertias in the rigid rotation block."""
        if self._mass is None:
            M = rigid_flexible_mass(self.nodes, self.node_masses, self.mode_shapes)
            if self.node_rotary_inertias is not None:
                M[3:6, 3:6] += np.diag(self.node_rotary_inertias.sum(axis=0))
            self._mass = 0.5 * (M + M.T)
        return self._mass.copy()

    def shape(self, points: np.ndarray) -> np.ndarray:
        """Mode-shape displacement vectors (body axes) at body-frame points (eq. 25).

        Linear interpolation of the nodal translations on the triangle containing the
        point's ``(x, y)``; with rotations, plus ``theta x (0, 0, z - z_mid)``.

        Parameters
        ----------
        points : (n_pts, 3) array [m]

        Returns
        -------
        (n_pts, 3, n_flex) array.

        Raises
        ------
        CaseError
            A point lies farther than ``outside_tolerance`` outside the mesh.
        """
        p = np.asarray(points, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 3 or not np.all(np.isfinite(p)):
            raise CaseError(f"points shape = {np.shape(points)}: must be a finite (n, 3) array")
        if p.shape[0] == 0:
            return np.zeros((0, 3, self.n_flex))
        tri, lam, dist = self._interp.locate(p[:, :2])
        far = np.nonzero(dist > self.outside_tolerance)[0]
        if far.size:
            i = int(far[0])
            raise CaseError(f"points[{i}] = ({p[i, 0]:.6g}, {p[i, 1]:.6g}, {p[i, 2]:.6g}) m: "
                            f"lies {dist[i]:.3g} m outside the FE mesh (tolerance "
                            f"{self.outside_tolerance:.3g} m)")
        nodes = self.triangles[tri]  # (n, 3)
        out = np.einsum("pk,pkai->pai", lam, self.mode_shapes[nodes])
        if self.mode_rotations is not None:
            rot = np.einsum("pk,pkai->pai", lam, self.mode_rotations[nodes])
            dz = p[:, 2] - np.einsum("pk,pk->p", lam, self.nodes[nodes, 2])
            out[:, 0, :] += rot[:, 1, :] * dz[:, None]
            out[:, 1, :] -= rot[:, 0, :] * dz[:, None]
        return out

    # ------------------------------------------------------------------ helpers
    def basis_info(self) -> dict:
        """Description of the imported modes (for reports and labels)."""
        return {
            "model": "imported fixed-interface FE modes, paper section 4.3",
            "source": self.source,
            "description": self.description,
            "frequencies_hz": self.frequencies_hz.copy(),
            "modal_masses": self.modal_masses.copy(),
            "n_nodes": int(self.nodes.shape[0]),
            "n_triangles": int(self.triangles.shape[0]),
            "has_rotations": self.mode_rotations is not None,
            "modal_mass_deviation": self.modal_mass_deviation,
            "nodal_diameters": [self._nodal_diameters(np.eye(self.n_flex)[i])
                                for i in range(self.n_flex)],
            "metadata": dict(self.metadata),
        }

    def mode_label(self, q_f: np.ndarray) -> FEModeLabel:
        """Dominant imported mode (largest ``m_i q_i^2``) and the nodal diameters of the rim
        motion. Accepts ``q_f`` of length ``n_flex`` or ``n_dof``."""
        q = flexible_part(self, q_f)
        i = int(np.argmax(self.modal_masses * q * q))
        return FEModeLabel(i, float(self.frequencies_hz[i]), self._nodal_diameters(q))

    def _nodal_diameters(self, q: np.ndarray, n_max: int = 12) -> int:
        """Dominant Fourier order of the displacement of the outer nodes (r >= 0.9 r_max)."""
        r = np.hypot(self.nodes[:, 0], self.nodes[:, 1])
        sel = r >= 0.9 * r.max()
        if sel.sum() < 2 * n_max + 1:
            return -1
        d = np.einsum("kai,i->ka", self.mode_shapes[sel], q)
        comp = int(np.argmax(np.sum(d * d, axis=0)))
        beta = np.arctan2(self.nodes[sel, 1], self.nodes[sel, 0])
        n = np.arange(n_max + 1)
        A = np.concatenate([np.cos(np.outer(beta, n)), np.sin(np.outer(beta, n[1:]))], axis=1)
        c, *_ = np.linalg.lstsq(A, d[:, comp], rcond=None)
        power = c[: n_max + 1] ** 2
        power[1:] += c[n_max + 1:] ** 2
        return int(np.argmax(power))
