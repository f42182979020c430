"""Assembly kernels against plain NumPy references; global matrices' symmetry, definiteness and
null space."""

import numpy as np
import pytest

from gearsim.elements.bodies.base import point_jacobian, rigid_flexible_mass, skew
from gearsim.elements.bodies.rigid import RigidBody
from gearsim.case.loader import load_case, loads_case
from gearsim.elements.mesh.mesh_kernels import mesh_rows_kernel, scatter_add_kernel, weighted_gram_kernel
from gearsim.assembly.lti import build_lti_model

from conftest import MINIMAL_PAIR, case_path

RNG = np.random.default_rng(7)


# ------------------------------------------------------------------ NumPy references
def mass_reference(points, weights, S):
    n = 6 + S.shape[2]
    M = np.zeros((n, n))
    for u, w, s in zip(points, weights, S):
        J = point_jacobian(u, s)
        M += w * J.T @ J
    return M


def mesh_rows_reference(u1, u2, p, S1, S2):
    rows = []
    for q in range(u1.shape[0]):
        J1 = point_jacobian(u1[q], S1[q])
        J2 = point_jacobian(u2[q], S2[q])
        rows.append(np.concatenate([p[q] @ J1, -(p[q] @ J2)]))
    return np.array(rows)


def test_skew_is_the_cross_product():
    u, v = RNG.normal(size=3), RNG.normal(size=3)
    assert np.allclose(skew(u) @ v, np.cross(u, v), rtol=0, atol=1e-15)
    # displacement of a body point: R + theta x u == [I, -skew(u)] q
    q = RNG.normal(size=6)
    assert np.allclose(point_jacobian(u) @ q, q[:3] + np.cross(q[3:], u), atol=1e-15)


def test_mass_kernel_matches_reference():
    """Round-off agreement (1e-12 relative) of the numba kernel and the NumPy sum."""
    pts = RNG.normal(size=(50, 3))
    w = RNG.uniform(0.1, 1.0, 50)
    S = RNG.normal(size=(50, 3, 4))
    M = rigid_flexible_mass(pts, w, S)
    assert np.allclose(M, mass_reference(pts, w, S), rtol=1e-12, atol=1e-12)
    assert np.allclose(M, M.T)


@pytest.mark.parametrize("nf2", [5, 80])
def test_mesh_kernels_match_reference(nf2):
    """Both code paths of the Gram kernel (loop below 64 columns, BLAS above) to round-off."""
    nq = 7
    u1, u2 = RNG.normal(size=(nq, 3)), RNG.normal(size=(nq, 3))
    p = RNG.normal(size=(nq, 3))
    p /= np.linalg.norm(p, axis=1)[:, None]
    S1, S2 = RNG.normal(size=(nq, 3, 3)), RNG.normal(size=(nq, 3, nf2))
    G = mesh_rows_kernel(u1, u2, p, S1, S2)
    Gref = mesh_rows_reference(u1, u2, p, S1, S2)
    assert np.allclose(G, Gref, rtol=1e-13, atol=1e-13)
    w = RNG.uniform(0.5, 2.0, nq)
    K = weighted_gram_kernel(G, w)
    assert np.allclose(K, (Gref.T * w) @ Gref, rtol=1e-12, atol=1e-12)
    A = np.zeros((10, 10))
    block = RNG.normal(size=(3, 3))
    dofs = np.array([7, 2, 4])
    scatter_add_kernel(A, block, dofs)
    ref = np.zeros((10, 10))
    ref[np.ix_(dofs, dofs)] += block
    assert np.array_equal(A, ref)


def test_rigid_body_mass_matches_quadrature():
    """Closed-form holed-annulus inertia equals a fine polar/Gauss quadrature (1e-9)."""
    ro, ri, t, rho = 0.0894, 0.01998, 0.00625, 7800.0
    holes = [(0.0559, 0.3, 0.02), (0.0559, 2.0, 0.015)]
    body = RigidBody(ro, ri, t, rho, holes)
    # quadrature: Gauss in r and z, uniform in angle, mask holes exactly via sub-cells is hard;
    # use the generic kernel on the annulus and subtract hole quadratures
    def disk_quad(centre, r0, r1, nr=16, nt=96, nz=3):
        xr, wr = np.polynomial.legendre.leggauss(nr)
        xz, wz = np.polynomial.legendre.leggauss(nz)
        r = 0.5 * (r1 - r0) * xr + 0.5 * (r1 + r0)
        wr = 0.5 * (r1 - r0) * wr
        th = np.linspace(0, 2 * np.pi, nt, endpoint=False)
        z = 0.5 * t * xz
        R, T, Z = np.meshgrid(r, th, z, indexing="ij")
        W = (wr[:, None, None] * r[:, None, None]) * (2 * np.pi / nt) * (0.5 * t * wz[None, None, :])
        pts = np.stack([centre[0] + R * np.cos(T), centre[1] + R * np.sin(T), Z], -1).reshape(-1, 3)
        return pts, rho * np.broadcast_to(W, R.shape).reshape(-1)
    p, w = disk_quad((0.0, 0.0), ri, ro)
    M = rigid_flexible_mass(p, w)
    for rh, a, rad in holes:
        ph, wh = disk_quad((rh * np.cos(a), rh * np.sin(a)), 0.0, rad)
        M -= rigid_flexible_mass(ph, wh)
    assert np.allclose(body.mass_matrix(), M, rtol=1e-9, atol=1e-12 * np.abs(M).max())


@pytest.mark.parametrize("name", ["assembly_I", "assembly_III", "assembly_V", "assembly_VI"])
def test_global_matrices_symmetric_psd(name):
    model = build_lti_model(load_case(case_path("paper", f"{name}.toml")))
    for A in (model.M, model.K_m, model.K_sb, model.K_ff, model.stiffness()):
        assert np.allclose(A, A.T, rtol=0, atol=1e-12 * max(1.0, np.abs(A).max()))
    assert np.linalg.eigvalsh(model.M).min() > 0
    ev = np.linalg.eigvalsh(model.stiffness())
    assert ev.min() > -1e-9 * ev.max()


def test_null_space_of_the_paper_pair_is_the_free_rotation():
    """Torsion free on both shafts: exactly one rigid mode, the gears turning together
    (theta_z1 = -theta_z2 r2/r1... with equal radii theta_z1 = -theta_z2)."""
    from gearsim.case.spec import with_rigid_bodies
    from solvers.eigen import undamped_modes
    case = load_case(case_path("paper", "assembly_I.toml"))
    flexible = build_lti_model(case)
    assert undamped_modes(flexible.stiffness(), flexible.M).n_rigid == 1
    model = build_lti_model(with_rigid_bodies(case))
    K = model.stiffness()
    ev, vec = np.linalg.eigh(K)
    null = ev < 1e-9 * ev.max()
    assert null.sum() == 1
    v = vec[:, null][:, 0]
    v /= v[5]
    expected = np.zeros(12)
    expected[5], expected[11] = 1.0, -1.0
    assert np.allclose(v, expected, atol=1e-9)


def test_null_space_of_free_gears():
    """Two free gears (no shafts), one spur mesh with zero pressure angle along y.

    A point contact has rank 1 (11 zero eigenvalues). A contact line across the face (along z)
    also resists the opposite tilts about the line of centres: rank 2, with the second
    eigenvalue k Gamma^3 / 12 * |dg/ds|^2 = 2 k Gamma^3 / 12 (dg/ds = -p_y on thx of each gear),
    and the first k Gamma |g|^2 with |g|^2 = 2 + r1^2 + r2^2 (Ry and Rz-rotation arms)."""
    text = MINIMAL_PAIR.split("[[shafts]]")[0] + "[[meshes]]" + MINIMAL_PAIR.split("[[meshes]]")[1]
    point = build_lti_model(loads_case(text + "quadrature_points = 1\n"))
    ev = np.linalg.eigvalsh(point.K_m)
    assert np.sum(np.abs(ev) < 1e-9 * ev.max()) == 11
    line = build_lti_model(loads_case(text))
    ev = np.linalg.eigvalsh(line.K_m)
    assert np.sum(np.abs(ev) < 1e-9 * ev.max()) == 10
    k, gamma, r1, r2 = 1e9, 6.25e-3, 0.0894, 0.080
    assert ev[-2] == pytest.approx(2 * k * gamma**3 / 12, rel=1e-9)
    assert ev[-1] == pytest.approx(k * gamma * (2 + r1**2 + r2**2), rel=1e-9)
