#!/usr/bin/env python
"""Fixed-interface FE modes of the paper's Table 10 disk 3, for ``FEModesBody`` (sec. 4.3).

An FE code independent of gearsim's Ritz bodies: scikit-fem Kirchhoff plate with Argyris
(quintic, C1) triangles on a ``triangle`` mesh of the annulus with holes. The inner edge
``r = ri`` is clamped (``w = 0``, ``grad w = 0``, edge normal slopes 0, and at each inner
vertex ``w_tt = w_nt = 0`` so that only ``w_nn`` stays free); the outer edge and the hole
edges are free. Consistent mass ``rho t w v``, no rotary inertia (as the Ritz plate and the
exact Bessel solution).

Steps (all printed, and summarised in the manifest ``cases/fe/disk3_modes.json``):

1. validation on the holeless disk (Table 10 disk 1 geometry) against the exact clamped-free
   annular-plate frequencies (Bessel determinant, computed here), at several mesh sizes;
2. disk 3 (three holes of radius 20 mm at r = 55.9 mm, 0/120/240 deg) at several mesh sizes
   (convergence), the finest written as ``cases/fe/disk3_modes.npz`` (format:
   ``docs/fe_modes.md``): nodes = mesh vertices (z = 0, mid-plane), translations ``w e_z``,
   rotations ``(w_y, -w_x, 0)``, shapes scaled to ``max |w| = 1``, consistent modal masses,
   vertex-lumped (P1 row-sum) nodal masses ``rho t A/3`` and rotary inertias
   ``rho t^3/12 A/3`` about x and y.

Usage::

    .venv/bin/python scripts/make_fe_disk_modes.py            # full run (a few minutes)
    .venv/bin/python scripts/make_fe_disk_modes.py --quick    # coarse meshes, no files

Needs ``scikit-fem==12.0.2`` and ``triangle==20250106`` (pip).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time

import numpy as np
import scipy.sparse as sp
from scipy.optimize import brentq
from scipy.sparse.linalg import eigsh
from scipy.special import iv, ivp, jv, jvp, kv, kvp, yv, yvp

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

#: Table 10 disk 3 (CASES.md section 2), SI units.
DISK3 = dict(outer_radius=89.4e-3, inner_radius=19.98e-3, thickness=6.35e-3,
             youngs_modulus=201e9, poisson_ratio=0.28, density=7800.0,
             holes=tuple((55.9e-3, math.radians(a), 20.0e-3) for a in (0.0, 120.0, 240.0)))

#: CASES.md section 2: rough Ritz estimate for disk 3 (crude hole masking, 1-2 %).
CASES_RITZ_DISK3_HZ = (915.0, 915.0, 932.0, 1255.0, 1255.0, 2260.0, 2377.0)


# ---------------------------------------------------------------------- mesh
def annulus_mesh(outer_radius, inner_radius, holes, size):
    """Triangle mesh of the annulus minus circular holes.

    Boundary circles are split into chords of length <= ``size`` with vertices exactly on the
    circles (``Y``: no Steiner points on the boundary); interior triangles have area
    <= sqrt(3)/4 size^2 and angles >= 30 deg.

    Returns ``(points (n, 2), triangles (m, 3))``.
    """
    import triangle

    circles = [((0.0, 0.0), outer_radius), ((0.0, 0.0), inner_radius)]
    circles += [((rc * math.cos(a), rc * math.sin(a)), rad) for rc, a, rad in holes]
    verts, segs, start = [], [], 0
    for (cx, cy), rad in circles:
        n = max(16, int(math.ceil(2.0 * math.pi * rad / size)))
        th = 2.0 * math.pi * np.arange(n) / n
        verts.append(np.column_stack([cx + rad * np.cos(th), cy + rad * np.sin(th)]))
        segs.append(start + np.column_stack([np.arange(n), (np.arange(n) + 1) % n]))
        start += n
    hole_pts = np.array([c for c, _ in circles[1:]])
    data = dict(vertices=np.vstack(verts), segments=np.vstack(segs), holes=hole_pts)
    area = math.sqrt(3.0) / 4.0 * size**2
    out = triangle.triangulate(data, f"pq30a{area:.12f}Y")
    return np.asarray(out["vertices"], dtype=np.float64), np.asarray(out["triangles"],
                                                                     dtype=np.int64)


# ---------------------------------------------------------------------- FE solve
def clamped_plate_modes(points, triangles, inner_radius, thickness, youngs_modulus,
                        poisson_ratio, density, n_modes):
    """Kirchhoff plate modes (Argyris), inner circle clamped, everything else free.

    Returns a dict: ``frequencies_hz`` (n_modes,), ``w``, ``w_x``, ``w_y`` at the vertices
    (n_vertices, n_modes), scaled so that ``max |w| = 1`` (largest entry positive), and the
    consistent ``modal_masses`` of these shapes.
    """
    from skfem import Basis, BilinearForm, ElementTriArgyris, MeshTri, asm
    from skfem.helpers import dd, ddot, eye, trace

    t, nu = thickness, poisson_ratio
    D = youngs_modulus * t**3 / (12.0 * (1.0 - nu**2))

    @BilinearForm
    def bending(u, v, w):
        def moment(T):
            return D * ((1.0 - nu) * T + nu * eye(trace(T), 2))
        return ddot(moment(dd(u)), dd(v))

    @BilinearForm
    def inertia(u, v, w):
        return density * t * u * v

    mesh = MeshTri(points.T.copy(), triangles.T.copy())
    basis = Basis(mesh, ElementTriArgyris(), intorder=10)  # rho t u v is degree 10
    K = asm(bending, basis).tocsr()
    M = asm(inertia, basis).tocsr()
    n_dofs = K.shape[0]

    r = np.hypot(mesh.p[0], mesh.p[1])
    on_inner = np.abs(r - inner_radius) < 1e-9 * inner_radius
    bfac = mesh.boundary_facets()
    fac = bfac[np.all(on_inner[mesh.facets[:, bfac]], axis=0)]
    inner_nodes = np.unique(mesh.facets[:, fac])
    dofs = basis.get_dofs(fac)
    fixed = dofs.all(["u", "u_x", "u_y", "u_n"])
    nd = basis.nodal_dofs
    xx, xy, yy = nd[3, inner_nodes], nd[4, inner_nodes], nd[5, inner_nodes]
    nx, ny = mesh.p[:, inner_nodes] / r[inner_nodes]
    # full dofs = T @ reduced: second derivatives at clamped vertices = w_nn n n^T
    keep = np.setdiff1d(np.arange(n_dofs), np.concatenate([fixed, xx, xy, yy]))
    n_keep = keep.size
    cols = np.arange(n_keep + inner_nodes.size)
    rows = np.concatenate([keep, xx, xy, yy])
    vals = np.concatenate([np.ones(n_keep), nx**2, nx * ny, ny**2])
    cc = np.concatenate([cols[:n_keep], np.tile(cols[n_keep:], 3)])
    T = sp.csr_matrix((vals, (rows, cc)), shape=(n_dofs, n_keep + inner_nodes.size))
    Kr = (T.T @ K @ T).tocsc()
    Mr = (T.T @ M @ T).tocsc()
    # fixed start vector: ARPACK is otherwise seeded randomly, and the basis chosen inside
    # each degenerate pair (n >= 1) would change from run to run
    lam, Y = eigsh(Kr, k=n_modes, M=Mr, sigma=0.0, which="LM", v0=np.ones(Kr.shape[0]))
    order = np.argsort(lam)
    lam, Y = lam[order], Y[:, order]
    X = T @ Y  # M-orthonormal full dof vectors
    w, wx, wy = X[nd[0]], X[nd[1]], X[nd[2]]
    k = np.argmax(np.abs(w), axis=0)
    scale = 1.0 / w[k, np.arange(n_modes)]
    return dict(frequencies_hz=np.sqrt(lam) / (2.0 * math.pi), w=w * scale, w_x=wx * scale,
                w_y=wy * scale, modal_masses=scale**2, n_dofs=int(n_dofs))


def lumped_vertex_masses(points, triangles, density, thickness):
    """P1 row-sum lumping: each triangle gives ``rho t A / 3`` to each vertex; returns the
    masses and the rotary inertias ``(rho t^3/12 A/3) * (1, 1, 0)`` (n, 3)."""
    a = points[triangles]
    area = 0.5 * np.abs(np.cross(a[:, 1] - a[:, 0], a[:, 2] - a[:, 0]))
    patch = np.zeros(points.shape[0])
    np.add.at(patch, triangles.ravel(), np.repeat(area / 3.0, 3))
    m = density * thickness * patch
    rot = np.zeros((points.shape[0], 3))
    rot[:, :2] = (density * thickness**3 / 12.0 * patch)[:, None]
    return m, rot


def solve_disk(size, holes, n_modes, params=DISK3):
    """Mesh + FE modes + lumped masses of the disk with the given holes at mesh ``size``."""
    t0 = time.perf_counter()
    pts, tri = annulus_mesh(params["outer_radius"], params["inner_radius"], holes, size)
    modes = clamped_plate_modes(pts, tri, params["inner_radius"], params["thickness"],
                                params["youngs_modulus"], params["poisson_ratio"],
                                params["density"], n_modes)
    modes.update(points=pts, triangles=tri, seconds=time.perf_counter() - t0)
    return modes


# ---------------------------------------------------------------------- exact reference
def _bessel_columns(n, lam, r, nu, edge):
    """Clamped (w, w') or free (M_r, V_r) conditions of J, Y, I, K at radius r."""
    x = lam * r
    cols = []
    for f, fp, s in ((jv, jvp, -1.0), (yv, yvp, -1.0), (iv, ivp, 1.0), (kv, kvp, 1.0)):
        w, d1 = f(n, x), fp(n, x, 1)
        d2 = -d1 / x + (s + n * n / x**2) * w  # Bessel / modified Bessel equation
        w1, w2 = lam * d1, lam**2 * d2
        if edge == "clamped":
            cols.append((w, w1))
        else:
            moment = w2 + nu * (w1 / r - n * n * w / r**2)
            shear = s * lam**2 * w1 - (1.0 - nu) * n * n * (r * w1 - w) / r**3
            cols.append((moment, shear))
    return np.array(cols).T


def exact_clamped_free_hz(outer_radius, inner_radius, thickness, youngs_modulus,
                          poisson_ratio, density, n_max=6, f_max=12e3):
    """Exact Kirchhoff frequencies of the annular plate clamped at ri, free at ro.

    Roots in ``lambda`` of the 4x4 determinant of ``w = [A J_n + B Y_n + C I_n + D K_n]
    (lambda r) cos n beta``; ``omega = lambda^2 sqrt(D / rho t)``. Returns sorted (f, n).
    """
    D = youngs_modulus * thickness**3 / (12.0 * (1.0 - poisson_ratio**2))
    c = math.sqrt(D / (density * thickness))
    lam_max = math.sqrt(2.0 * math.pi * f_max / c)

    def det(n, lam):
        A = np.vstack([_bessel_columns(n, lam, inner_radius, poisson_ratio, "clamped"),
                       _bessel_columns(n, lam, outer_radius, poisson_ratio, "free")])
        return np.linalg.det(A / np.abs(A).max(axis=0))

    out = []
    grid = np.linspace(1.0, lam_max, 3000)
    for n in range(n_max + 1):
        d = np.array([det(n, g) for g in grid])
        for i in np.nonzero(np.sign(d[:-1]) != np.sign(d[1:]))[0]:
            lam = brentq(lambda x: det(n, x), grid[i], grid[i + 1], xtol=1e-13)
            f = lam**2 * c / (2.0 * math.pi)
            out += [(f, n)] * (1 if n == 0 else 2)  # n >= 1: cos and sin modes
    return sorted(out)


# ---------------------------------------------------------------------- main
def npz_fields(sol, params=DISK3, size=None):
    """The FE-modes fields (docs/fe_modes.md) of a solved disk."""
    pts, tri = sol["points"], sol["triangles"]
    nv, nm = sol["w"].shape
    nodes = np.column_stack([pts, np.zeros(nv)])
    shapes = np.zeros((nv, 3, nm))
    shapes[:, 2, :] = sol["w"]
    rot = np.zeros((nv, 3, nm))
    rot[:, 0, :] = sol["w_y"]   # theta x (0, 0, z) = (-z w_x, -z w_y, 0)
    rot[:, 1, :] = -sol["w_x"]
    m, J = lumped_vertex_masses(pts, tri, params["density"], params["thickness"])
    holes = np.array(params["holes"], dtype=np.float64).reshape(-1, 3)
    desc = (f"Table 10 disk 3 (Vinayak & Singh 1998): Kirchhoff annular plate ro = "
            f"{params['outer_radius'] * 1e3:g} mm, ri = {params['inner_radius'] * 1e3:g} mm "
            f"(clamped), t = {params['thickness'] * 1e3:g} mm, {holes.shape[0]} holes; "
            "fixed-interface modes, scikit-fem Argyris triangles, "
            "scripts/make_fe_disk_modes.py")
    meta = dict(outer_radius=params["outer_radius"], inner_radius=params["inner_radius"],
                thickness=params["thickness"], youngs_modulus=params["youngs_modulus"],
                poisson_ratio=params["poisson_ratio"], density=params["density"],
                holes=holes, mesh_size=float(size if size is not None else np.nan),
                element="Argyris (scikit-fem), Kirchhoff plate, consistent mass",
                boundary="clamped at inner_radius, free elsewhere")
    return dict(nodes=nodes, triangles=tri, mode_shapes=shapes, mode_rotations=rot,
                frequencies_hz=sol["frequencies_hz"], modal_masses=sol["modal_masses"],
                node_masses=m, node_rotary_inertias=J, description=desc, metadata=meta)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--mesh-size", type=float, default=3.0, help="shipped mesh size [mm]")
    ap.add_argument("--n-modes", type=int, default=12)
    ap.add_argument("--out", default=os.path.join(ROOT, "cases", "fe", "disk3_modes.npz"))
    ap.add_argument("--quick", action="store_true", help="coarse meshes only, write nothing")
    args = ap.parse_args(argv)

    sys.path.insert(0, ROOT)
    from gearsim.elements.bodies.fe_modes import content_sha256, write_fe_modes_npz

    p = DISK3
    geo = {k: p[k] for k in ("outer_radius", "inner_radius", "thickness", "youngs_modulus",
                             "poisson_ratio", "density")}
    sizes = [8.0, 6.0] if args.quick else [8.0, 4.0, args.mesh_size]
    exact = exact_clamped_free_hz(**geo)
    ex_f = np.array([f for f, _ in exact[:args.n_modes]])
    ex_n = [n for _, n in exact[:args.n_modes]]
    print("1. holeless disk (disk-3 geometry without holes) vs exact clamped-free Bessel")
    print("   exact  n: " + " ".join(f"{f:8.2f}({n})" for f, n in exact[:args.n_modes]))
    validation = []
    for h in sizes:
        sol = solve_disk(h * 1e-3, (), args.n_modes)
        err = 100.0 * (sol["frequencies_hz"] / ex_f - 1.0)
        print(f"   h={h:4.1f} mm  {sol['points'].shape[0]:5d} vertices {sol['n_dofs']:6d} dofs "
              f"{sol['seconds']:6.1f} s  max |err| {np.abs(err).max():.3f} %")
        print("      FE   " + " ".join(f"{f:8.2f}" for f in sol["frequencies_hz"]))
        validation.append(dict(mesh_size_mm=h, n_vertices=int(sol["points"].shape[0]),
                               fe_hz=sol["frequencies_hz"].tolist(), error_pct=err.tolist()))

    print("2. disk 3 (3 holes r = 20 mm at 55.9 mm, 0/120/240 deg)")
    study = []
    for h in sizes:
        sol = solve_disk(h * 1e-3, p["holes"], args.n_modes)
        print(f"   h={h:4.1f} mm  {sol['points'].shape[0]:5d} vertices {sol['n_dofs']:6d} dofs "
              f"{sol['seconds']:6.1f} s")
        print("      FE   " + " ".join(f"{f:8.2f}" for f in sol["frequencies_hz"]))
        study.append(dict(mesh_size_mm=h, n_vertices=int(sol["points"].shape[0]),
                          fe_hz=sol["frequencies_hz"].tolist()))
    fine, prev = np.array(study[-1]["fe_hz"]), np.array(study[-2]["fe_hz"])
    change = 100.0 * np.abs(fine / prev - 1.0)
    print(f"   change between the two finest meshes: max {change.max():.3f} %")
    ritz = np.array(CASES_RITZ_DISK3_HZ)
    print("   CASES.md Ritz estimate: " + " ".join(f"{f:.0f}" for f in ritz))
    print("   FE / estimate - 1 [%]:  " + " ".join(
        f"{100 * (a / b - 1):+.1f}" for a, b in zip(fine, ritz)))
    if args.quick:
        return 0

    fields = npz_fields(sol, p, args.mesh_size * 1e-3)
    meta = fields.pop("metadata")
    checked = write_fe_modes_npz(args.out, metadata=meta, **fields)
    manifest = dict(
        file=os.path.relpath(args.out, ROOT),
        content_sha256=content_sha256({k: v for k, v in checked.items()}),
        script="scripts/make_fe_disk_modes.py",
        fe_code=f"scikit-fem {__import__('skfem').__version__}, Argyris triangles; mesher "
                f"triangle {__import__('triangle').__version__}",
        parameters=dict(geo, holes=[list(h) for h in p["holes"]],
                        mesh_size_mm=args.mesh_size),
        n_nodes=int(fields["nodes"].shape[0]), n_triangles=int(fields["triangles"].shape[0]),
        frequencies_hz=checked["frequencies_hz"].tolist(),
        holeless_validation=dict(exact_hz=ex_f.tolist(), exact_n=ex_n, runs=validation),
        disk3_convergence=dict(runs=study, max_change_two_finest_pct=float(change.max())),
        cases_md_ritz_estimate_hz=list(CASES_RITZ_DISK3_HZ),
    )
    with open(os.path.splitext(args.out)[0] + ".json", "w") as fh:
        json.dump(manifest, fh, indent=1)
    print(f"wrote {args.out} ({os.path.getsize(args.out) / 1e6:.2f} MB) and its .json manifest")
    return 0


if __name__ == "__main__":
    sys.exit(main())
