"""Imported FE modes (paper section 4.3, eqs. 25-26): file format, interpolation, the shipped
Table 10 disk-3 example and the FE code's validation against the exact annular plate."""

import importlib.util
import json
import math
import os
import warnings

import numpy as np
import pytest
import scipy.linalg as sl
from scipy.optimize import brentq
from scipy.special import iv, jv, kv, yv

from gearsim.elements.bodies.fe_modes import (FEModalMassWarning, FEModesBody, content_sha256,
                                     load_fe_modes_npz, write_fe_modes_npz)

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SHIPPED = os.path.join(ROOT, "cases", "fe", "disk3_modes.npz")
MANIFEST = os.path.join(ROOT, "cases", "fe", "disk3_modes.json")
SCRIPT = os.path.join(ROOT, "scripts", "make_fe_disk_modes.py")

RO, RI, T = 89.4e-3, 19.98e-3, 6.35e-3
E, NU, RHO = 201e9, 0.28, 7800.0
HOLE_R, HOLE_RC = 20.0e-3, 55.9e-3


# ---------------------------------------------------------------------- helpers
def polar_mesh(ri=0.02, ro=0.09, nr=4, nt=24):
    """Structured annulus mesh: nodes on (r_i, theta_j), each quad split in two triangles."""
    r = np.linspace(ri, ro, nr + 1)
    th = 2 * np.pi * np.arange(nt) / nt
    R, TH = np.meshgrid(r, th, indexing="ij")
    nodes = np.column_stack([(R * np.cos(TH)).ravel(), (R * np.sin(TH)).ravel(),
                             np.zeros(R.size)])
    idx = np.arange(R.size).reshape(nr + 1, nt)
    tri = []
    for i in range(nr):
        for j in range(nt):
            a, b = idx[i, j], idx[i, (j + 1) % nt]
            c, d = idx[i + 1, j], idx[i + 1, (j + 1) % nt]
            tri += [(a, b, d), (a, d, c)]
    return nodes, np.array(tri, dtype=np.int64)


def lumped(nodes, tri, rho_t=1.0):
    a = nodes[tri][:, :, :2]
    area = 0.5 * np.abs(np.cross(a[:, 1] - a[:, 0], a[:, 2] - a[:, 0]))
    m = np.zeros(nodes.shape[0])
    np.add.at(m, tri.ravel(), np.repeat(area / 3, 3))
    return rho_t * m, area


def synthetic_fields(n_modes=3, seed=0):
    nodes, tri = polar_mesh()
    rng = np.random.default_rng(seed)
    m, _ = lumped(nodes, tri, 10.0)
    # random shapes made orthogonal for the lumped masses, scaled to modal mass 2 kg
    sw = np.repeat(np.sqrt(m), 3)[:, None]
    Q, _ = np.linalg.qr(sw * rng.standard_normal((3 * nodes.shape[0], n_modes)))
    S = (math.sqrt(2.0) * Q / sw).reshape(nodes.shape[0], 3, n_modes)
    modal = np.einsum("k,kai,kai->i", m, S, S)
    return dict(nodes=nodes, triangles=tri, mode_shapes=S,
                mode_rotations=rng.standard_normal(S.shape),
                frequencies_hz=np.array([100.0, 250.0, 400.0])[:n_modes],
                modal_masses=modal, node_masses=m,
                node_rotary_inertias=np.abs(rng.standard_normal((nodes.shape[0], 3))),
                description="synthetic test set")


def exact_clamped_free(n, count=1, ri=RI, ro=RO, t=T):
    """Exact clamped (ri) - free (ro) Kirchhoff annular plate frequencies of order n [Hz].

    Written independently of the script: derivatives from the Bessel recurrences
    (Z' = (Z_{n-1} - Z_{n+1})/2, Z'' = (Z_{n-2} - 2 Z_n + Z_{n+2})/4 for J, Y; the modified
    forms for I, K), edge conditions w = w' = 0 and M_r = V_r = 0.
    """
    D = E * t**3 / (12 * (1 - NU**2))

    def funcs(lam, r):
        x = lam * r
        out = []
        for Z, kind in ((jv, "J"), (yv, "J"), (iv, "I"), (kv, "K")):
            z0 = Z(n, x)
            if kind == "J":
                z1 = 0.5 * (Z(n - 1, x) - Z(n + 1, x))
                z2 = 0.25 * (Z(n - 2, x) - 2 * z0 + Z(n + 2, x))
                lap = -lam**2 * z0
                dlap = -lam**3 * z1
            elif kind == "I":
                z1 = 0.5 * (Z(n - 1, x) + Z(n + 1, x))
                z2 = 0.25 * (Z(n - 2, x) + 2 * z0 + Z(n + 2, x))
                lap, dlap = lam**2 * z0, lam**3 * z1
            else:
                z1 = -0.5 * (Z(n - 1, x) + Z(n + 1, x))
                z2 = 0.25 * (Z(n - 2, x) + 2 * z0 + Z(n + 2, x))
                lap, dlap = lam**2 * z0, lam**3 * z1
            w, w1, w2 = z0, lam * z1, lam**2 * z2
            out.append((w, w1, w2, dlap))
        return out

    def det(lam):
        rows = []
        ci = funcs(lam, ri)
        co = funcs(lam, ro)
        rows.append([c[0] for c in ci])
        rows.append([c[1] for c in ci])
        rows.append([w2 + NU * (w1 / ro - n * n * w / ro**2) for w, w1, w2, _ in co])
        rows.append([dl - (1 - NU) * n * n * (ro * w1 - w) / ro**3 for w, w1, _, dl in co])
        A = np.array(rows)
        return np.linalg.det(A / np.abs(A).max(axis=0))

    grid = np.linspace(5.0, 400.0, 1600)
    d = np.array([det(g) for g in grid])
    roots = [brentq(det, grid[i], grid[i + 1], xtol=1e-12)
             for i in np.nonzero(np.sign(d[:-1]) != np.sign(d[1:]))[0][:count]]
    return np.array(roots) ** 2 * math.sqrt(D / (RHO * t)) / (2 * math.pi)


def exact_sorted_spectrum(count):
    """Lowest ``count`` clamped-free frequencies, n >= 1 counted twice (cos/sin)."""
    f = []
    for n in range(7):
        for v in exact_clamped_free(n, count=2):
            f += [v] * (1 if n == 0 else 2)
    return np.sort(f)[:count]


def shipped_body(**kw):
    if not os.path.exists(SHIPPED):
        pytest.fail(f"{SHIPPED} missing: run scripts/make_fe_disk_modes.py")
    return FEModesBody.from_npz(SHIPPED, **kw)


# ---------------------------------------------------------------------- format
def test_npz_round_trip(tmp_path):
    """write -> from_npz returns exactly the arrays written (bit for bit), the metadata and
    the same content hash; n_modes keeps the lowest modes."""
    f = synthetic_fields()
    path = tmp_path / "modes.npz"
    written = write_fe_modes_npz(path, metadata=dict(mesh_size=3e-3, element="P1"), **f)
    back = load_fe_modes_npz(path)
    for k in ("nodes", "triangles", "mode_shapes", "mode_rotations", "frequencies_hz",
              "modal_masses", "node_masses", "node_rotary_inertias"):
        np.testing.assert_array_equal(back[k], f[k])
    assert back["description"] == f["description"] and back["units"] == "SI"
    assert float(back["metadata"]["mesh_size"]) == 3e-3
    assert str(back["metadata"]["element"]) == "P1"
    assert content_sha256(back) == content_sha256(written)
    body = FEModesBody.from_npz(path, n_modes=2)
    assert body.n_flex == 2 and body.n_dof == 8
    np.testing.assert_array_equal(body.frequencies_hz, f["frequencies_hz"][:2])
    np.testing.assert_array_equal(body.mode_shapes, f["mode_shapes"][:, :, :2])
    K = body.stiffness_matrix()
    np.testing.assert_allclose(np.diag(K)[6:],
                               (2 * np.pi * f["frequencies_hz"][:2])**2 * f["modal_masses"][:2],
                               rtol=1e-15)
    assert np.all(K[:6] == 0)


def _mutations():
    def drop(name):
        return lambda f: f.pop(name)

    def setf(name, value):
        def m(f):
            f[name] = value(f) if callable(value) else value
        return m

    def nan_node(f):
        f["nodes"] = f["nodes"].copy()
        f["nodes"][3, 1] = np.nan
    return [
        (drop("node_masses"), "node_masses"),
        (setf("mode_shapes", lambda f: f["mode_shapes"][:-1]), "mode_shapes shape"),
        (nan_node, r"nodes\[\(3, 1\)\]"),
        (setf("frequencies_hz", np.array([100.0, -250.0, 400.0])), "frequencies_hz"),
        (setf("frequencies_hz", np.array([100.0, 50.0, 400.0])), "ascending"),
        (setf("modal_masses", np.array([1.0, 0.0, 1.0])), "modal_masses"),
        (setf("node_masses", lambda f: -f["node_masses"]), "node_masses"),
        (setf("triangles", lambda f: f["triangles"] + 1000), "triangles"),
        (setf("triangles", lambda f: f["triangles"].astype(float)), "triangles"),
        (setf("triangles", lambda f: np.vstack([f["triangles"], [[0, 0, 1]]])), "area"),
        (setf("units", np.array("mm")), "units"),
        (setf("description", np.array(3.0)), "description"),
        (setf("mode_rotations", lambda f: f["mode_rotations"][:, :2]), "mode_rotations"),
        (setf("stiffness", np.eye(3)), "unknown field 'stiffness'"),
        (setf("format_version", np.array(7)), "format_version"),
    ]


@pytest.mark.parametrize("mutate, message", _mutations())
def test_bad_files_are_rejected_with_clear_messages(tmp_path, mutate, message):
    """Each corrupted field raises ValueError on one line naming the file and the field."""
    f = synthetic_fields()
    f = dict(f, units=np.array("SI"), description=np.array(f["description"]))
    mutate(f)
    path = tmp_path / "bad.npz"
    np.savez(path, **f)
    with pytest.raises(ValueError, match=message) as exc:
        FEModesBody.from_npz(path)
    assert "\n" not in str(exc.value) and "bad.npz" in str(exc.value)


def test_unreadable_and_pickled_files_are_rejected(tmp_path):
    """Not-a-zip, missing file and object (pickle) arrays: ValueError, nothing unpickled."""
    txt = tmp_path / "x.npz"
    txt.write_text("not a zip")
    with pytest.raises(ValueError, match="not a readable .npz"):
        load_fe_modes_npz(txt)
    with pytest.raises(ValueError, match="no such file"):
        load_fe_modes_npz(tmp_path / "missing.npz")
    f = synthetic_fields()
    f["description"] = np.array([{"evil": 1}], dtype=object)
    obj = tmp_path / "obj.npz"
    np.savez(obj, **f)
    with pytest.raises(ValueError, match="pickled object array"):
        load_fe_modes_npz(obj)
    with pytest.raises(ValueError, match="n_modes"):
        FEModesBody.from_npz(SHIPPED if os.path.exists(SHIPPED) else obj, n_modes=0)


# ---------------------------------------------------------------------- interpolation
def test_interpolation_is_exact_for_linear_fields():
    """Piecewise-linear interpolation reproduces any linear field exactly (round-off 1e-12),
    at random points inside the mesh, including the z-offset rotation term
    d = u + theta x (0, 0, dz) (linear theta)."""
    nodes, tri = polar_mesh(nr=3, nt=40)
    m, _ = lumped(nodes, tri)
    rng = np.random.default_rng(1)
    A = rng.standard_normal((3, 3, 2))  # field a_i + b_i x + c_i y per component, 2 modes
    B = rng.standard_normal((3, 3, 2))
    X, Y = nodes[:, 0], nodes[:, 1]

    def lin(C, x, y):
        return C[None, :, 0, :] + C[None, :, 1, :] * x[:, None, None] \
            + C[None, :, 2, :] * y[:, None, None]

    S, Rot = lin(A, X, Y), lin(B, X, Y)
    Mff = np.einsum("k,kai,kaj->ij", m, S, S)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FEModalMassWarning)
        body = FEModesBody(nodes, tri, S, [10.0, 20.0], np.diag(Mff), m, mode_rotations=Rot)
    # random points strictly inside the polygonal annulus
    r = rng.uniform(0.021, 0.089 * math.cos(math.pi / 40), 200)
    b = rng.uniform(0, 2 * math.pi, 200)
    z = rng.uniform(-3e-3, 3e-3, 200)
    p = np.column_stack([r * np.cos(b), r * np.sin(b), z])
    got = body.shape(p)
    rot = lin(B, p[:, 0], p[:, 1])
    want = lin(A, p[:, 0], p[:, 1])
    want[:, 0] += rot[:, 1] * z[:, None]
    want[:, 1] -= rot[:, 0] * z[:, None]
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
    # nodal points return the nodal values
    np.testing.assert_allclose(body.shape(nodes[::7]), S[::7], rtol=1e-12, atol=1e-13)


def test_points_outside_the_mesh():
    """A point in the central hole or beyond the rim by more than the tolerance raises; a
    point on the true circle just outside a chord (sagitta < tolerance) is extrapolated
    linearly from the nearest triangle."""
    nodes, tri = polar_mesh(nr=3, nt=40)
    m, _ = lumped(nodes, tri)
    S = np.zeros((nodes.shape[0], 3, 1))
    S[:, 2, 0] = nodes[:, 0] + 2 * nodes[:, 1]
    body = FEModesBody(nodes, tri, S, [5.0], [np.einsum("k,k", m, S[:, 2, 0]**2)], m)
    for p in ([0.0, 0.0, 0.0], [0.0, 0.095, 0.0]):
        with pytest.raises(ValueError, match="outside the FE mesh"):
            body.shape(np.array([p]))
    b = math.pi / 40  # mid-chord angle: the circle is outside by the sagitta
    sag = 0.09 * (1 - math.cos(b))
    assert sag < body.outside_tolerance
    p = np.array([[0.09 * math.cos(b), 0.09 * math.sin(b), 0.0]])
    assert body.shape(p)[0, 2, 0] == pytest.approx(p[0, 0] + 2 * p[0, 1], rel=1e-12)


def test_inconsistent_modal_masses_warn():
    """modal_masses that disagree with the lumped nodal masses by 10 % give a warning."""
    f = synthetic_fields()
    with pytest.warns(FEModalMassWarning, match="diag"):
        FEModesBody(f["nodes"], f["triangles"], f["mode_shapes"], f["frequencies_hz"],
                    1.1 * f["modal_masses"], f["node_masses"])


# ---------------------------------------------------------------------- shipped example
def test_exact_reference_matches_cases_md():
    """The test's Bessel solution reproduces the values CASES.md section 2 quotes for the
    holeless disk (n=1 998, n=0 1052, n=2 1311, n=3 2478, n=4 4261 Hz) to their 1 Hz
    rounding (+-0.5 Hz, plus 0.1 Hz for the reference's own root finding)."""
    quoted = {1: 998.0, 0: 1052.0, 2: 1311.0, 3: 2478.0, 4: 4261.0}
    for n, f in quoted.items():
        assert abs(exact_clamped_free(n)[0] - f) <= 0.6


def test_shipped_file_matches_manifest_and_validation():
    """The shipped npz is the one the script wrote (content SHA-256 in the manifest), and
    the script's own validation in the manifest holds: at the shipped mesh size the holeless
    disk's first 12 FE frequencies are within 0.5 % of the exact Bessel values computed here
    (measured max 0.03 %), and disk 3 changed by < 0.5 % between the two finest meshes."""
    body = shipped_body()
    with open(MANIFEST) as fh:
        man = json.load(fh)
    assert content_sha256(load_fe_modes_npz(SHIPPED)) == man["content_sha256"]
    np.testing.assert_array_equal(body.frequencies_hz, man["frequencies_hz"])
    exact = exact_sorted_spectrum(12)
    runs = man["holeless_validation"]["runs"]
    finest = [r for r in runs if r["mesh_size_mm"] == man["parameters"]["mesh_size_mm"]][0]
    fe = np.array(finest["fe_hz"])
    np.testing.assert_allclose(fe, exact, rtol=5e-3)
    assert man["disk3_convergence"]["max_change_two_finest_pct"] < 0.5
    assert os.path.getsize(SHIPPED) < 2.5e6


def test_coarse_holeless_fe_solve_matches_exact_plate():
    """The one FE solve of this suite: the script's FE code (Argyris, clamped at ri) on the
    holeless disk with a coarse 8 mm mesh reproduces the first 9 exact clamped-free
    frequencies within 0.5 % (measured max 0.15 %); the pairs (n >= 1) are degenerate to
    0.05 %."""
    pytest.importorskip("skfem")
    pytest.importorskip("triangle")
    spec = importlib.util.spec_from_file_location("make_fe_disk_modes", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    sol = mod.solve_disk(8e-3, (), 9)
    exact = exact_sorted_spectrum(9)
    np.testing.assert_allclose(sol["frequencies_hz"], exact, rtol=5e-3)
    f = sol["frequencies_hz"]
    for i in (0, 3, 5, 7):
        assert abs(f[i + 1] / f[i] - 1) < 5e-4


def holed_disk_closed_form():
    """Mass, polar moment Jz and Jx = Jy of the 3-hole disk (parallel-axis theorem; the
    3-fold pattern has sum cos^2 = 3/2, so Jx = Jy = Jz/2 + m t^2/12)."""
    rt = RHO * T
    m = rt * math.pi * (RO**2 - RI**2 - 3 * HOLE_R**2)
    Jz = rt * (0.5 * math.pi * (RO**4 - RI**4)
               - 3 * (0.5 * math.pi * HOLE_R**4 + math.pi * HOLE_R**2 * HOLE_RC**2))
    return m, Jz, 0.5 * Jz + m * T**2 / 12


def polygon_area_deficit(body):
    """Relative area difference between the meshed region (chords) and the true disk, from
    the number of boundary vertices on each circle: A_N = N a^2 sin(2 pi / N) / 2."""
    p = body.nodes[:, :2]
    r = np.hypot(p[:, 0], p[:, 1])
    n_out = np.sum(np.abs(r - RO) < 1e-9)
    n_in = np.sum(np.abs(r - RI) < 1e-9)
    exact = math.pi * (RO**2 - RI**2 - 3 * HOLE_R**2)
    poly = lambda N, a: 0.5 * N * a * a * math.sin(2 * math.pi / N)  # noqa: E731
    n_hole = []
    for a in (0.0, 120.0, 240.0):
        c = HOLE_RC * np.array([math.cos(math.radians(a)), math.sin(math.radians(a))])
        n_hole.append(np.sum(np.abs(np.hypot(*(p - c).T) - HOLE_R) < 1e-9))
    area = poly(n_out, RO) - poly(n_in, RI) - sum(poly(n, HOLE_R) for n in n_hole)
    return area, exact


def test_shipped_rigid_block_is_the_holed_disk_inertia():
    """Rigid block of eq. 34 from the lumped nodes vs the closed-form holed disk.

    The mesh replaces each circle by chords (polygon area deficit, computed from the
    boundary vertex counts) and the vertex lumping adds a known error (per triangle
    A/12 sum |e|^2 on int r^2, >= 0). So:

    * mass: rho t (meshed area) to round-off, and the closed form within the polygon
      deficit (x1.01; measured 0.070 %);
    * Jz and Jx = Jy = Jz/2 + m t^2/12 (the t^2/12 part from the nodal rotary inertias): the
      closed form within |geometric error of the polygon| + lumping bound, both computed
      exactly from the mesh triangles (tolerance about 0.06 %, measured 0.054 %; leaving out
      the rotary inertias, 0.15 % of Jx, fails);
    * first moment and products of inertia: zero by symmetry, to 1e-6 of m ro and Jz (the
      vertex rule is exact on the 3-fold symmetric polygon; measured 1e-16 and 7e-7).
    """
    body = shipped_body()
    M = body.mass_matrix()
    m_cf, Jz_cf, Jx_cf = holed_disk_closed_form()
    area_poly, area_exact = polygon_area_deficit(body)
    a = body.nodes[body.triangles][:, :, :2]
    A = 0.5 * np.abs(np.cross(a[:, 1] - a[:, 0], a[:, 2] - a[:, 0]))
    assert M[0, 0] == pytest.approx(RHO * T * A.sum(), rel=1e-12)
    assert A.sum() == pytest.approx(area_poly, rel=1e-10)
    assert abs(M[0, 0] / m_cf - 1) <= 1.01 * abs(area_poly / area_exact - 1)
    np.testing.assert_allclose(np.diag(M)[:3], M[0, 0], rtol=1e-14)
    # exact second moments of the polygonal domain, and the vertex-lumping bound
    s = a.sum(axis=1)
    ixx = RHO * T * np.sum(A / 12 * (np.sum(a[..., 0]**2, axis=1) + s[:, 0]**2))
    iyy = RHO * T * np.sum(A / 12 * (np.sum(a[..., 1]**2, axis=1) + s[:, 1]**2))
    edges = a - np.roll(a, 1, axis=1)
    lump = RHO * T * np.sum(A / 12 * np.sum(edges**2, axis=(1, 2)))
    jz_poly = ixx + iyy
    tol_z = abs(jz_poly - Jz_cf) + lump
    assert abs(M[5, 5] - Jz_cf) <= 1.01 * tol_z
    rot = M[0, 0] * T**2 / 12
    assert abs(M[3, 3] - Jx_cf) <= 1.01 * (abs(iyy + rot - Jx_cf) + lump)
    assert abs(M[4, 4] - Jx_cf) <= 1.01 * (abs(ixx + rot - Jx_cf) + lump)
    assert tol_z < 1e-3 * Jz_cf
    assert np.abs(M[:3, 3:6]).max() <= 1e-6 * m_cf * RO
    assert abs(M[3, 4]) <= 1e-6 * Jz_cf


def test_shipped_flexible_block_and_frequencies():
    """M_ff from the lumped masses equals diag(modal_masses) within 1 % (P1 lumping,
    O(h^2 k^2)); the body's own eigenvalues (K_ff, M_ff) then return the file frequencies
    within half that; modes are fixed-interface (w = 0 and rotations 0 on the clamped
    circle, exactly); the mode labels give the expected nodal diameters
    n = 1, 1, 0, 2, 2, 3, 3 of the first seven modes."""
    body = shipped_body()
    assert body.n_flex >= 10
    assert body.modal_mass_deviation < 0.01
    M, K = body.mass_matrix(), body.stiffness_matrix()
    lam = sl.eigh(K[6:, 6:], M[6:, 6:], eigvals_only=True)
    np.testing.assert_allclose(np.sqrt(lam) / (2 * np.pi), body.frequencies_hz,
                               rtol=0.5 * 0.01)
    r = np.hypot(body.nodes[:, 0], body.nodes[:, 1])
    hub = np.abs(r - RI) < 1e-9
    assert hub.sum() > 20
    assert np.abs(body.mode_shapes[hub]).max() < 1e-12
    assert np.abs(body.mode_rotations[hub]).max() < 1e-12
    labels = [body.mode_label(np.eye(body.n_flex)[i]).n for i in range(7)]
    assert labels == [1, 1, 0, 2, 2, 3, 3]


def test_shipped_shape_at_rim_contact_points():
    """shape() on the true outer circle (the mesh uses chords): close to the nodal values
    at boundary nodes (linear interpolation error of a cos(n b) field, < 1 % of max for the
    first 7 modes at the mesh's ~3 mm edges), and an offset z = t/2 adds -z grad w in-plane
    (from the nodal rotations), compared with a finite difference of w along the radius."""
    body = shipped_body()
    b = np.linspace(0, 2 * np.pi, 181)
    rim = np.column_stack([RO * np.cos(b), RO * np.sin(b), np.zeros_like(b)])
    S = body.shape(rim)
    assert np.all(S[:, :2, :] == 0)
    nodes_rim = np.abs(np.hypot(body.nodes[:, 0], body.nodes[:, 1]) - RO) < 1e-9
    ang = np.arctan2(body.nodes[nodes_rim, 1], body.nodes[nodes_rim, 0])
    order = np.argsort(ang)
    for i in range(7):
        w_nodes = body.mode_shapes[nodes_rim, 2, i][order]
        w_interp = np.interp(b, ang[order], w_nodes, period=2 * np.pi)
        assert np.abs(S[:, 2, i] - w_interp).max() < 0.01 * np.abs(w_nodes).max()
    # rotations: in-plane displacement at z = t/2 on a radial line at 60 deg (between holes)
    beta = math.radians(60.0)
    er = np.array([math.cos(beta), math.sin(beta), 0.0])
    r0, h = 0.080, 2e-3
    top = body.shape((r0 * er + [0, 0, T / 2])[None])[0]
    dw_dr = (body.shape(((r0 + h) * er)[None])[0, 2] - body.shape(((r0 - h) * er)[None])[0, 2]) \
        / (2 * h)
    ur = top[:2].T @ er[:2]
    np.testing.assert_allclose(ur[:7], -T / 2 * dw_dr[:7], rtol=0.05,
                               atol=0.01 * np.abs(T / 2 * dw_dr[:7]).max())
