"""The multi-body model of a case: bodies, coordinates and the global matrices (paper §5–6).

Global coordinates stack the gears' ``[R(3), theta(3), q_f]`` blocks in case order.
``M``, ``K_ff`` and ``K_sb`` are block-assembled (eqs. 41–43); the mesh matrices ``K_m`` and
``C_m`` couple the gears of each mesh (eqs. 36–40). The LTI system of eq. 45 is
``M q'' + C q' + (K_m + K_ff + K_sb) q = Q``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np

from gearsim.elements.bodies.rigid import RigidBody
from gearsim.case.spec import Case
from gearsim.errors import CaseError
from gearsim.elements.mesh.mesh_kernels import scatter_add_kernel
from gearsim.elements.layout import gear_centres, member_speeds
from gearsim.elements.mesh.lti import MeshContact, lti_mesh_contact, mesh_stiffness_block, rotation_z
from gearsim.elements.couplings import coupling_stiffness
from gearsim.elements.shafts import shaft_constraints, shaft_stiffness
from gearsim.elements.rim_supports import gear_rim_stiffness
from gearsim.elements.mesh.time_varying import TimeVaryingMesh

RIGID_NAMES = ("Rx", "Ry", "Rz", "thx", "thy", "thz")


def make_body(gear, case_dir: str | None = None):
    """Build the body object of a gear from its ``[gears.body]`` spec."""
    b, blank, mat = gear.body, gear.blank, gear.material
    holes = tuple((h.radial_position, h.angle, h.radius) for h in blank.holes)
    if b.model == "lumped":
        from gearsim.elements.bodies.rigid import LumpedBody
        return LumpedBody(b.mass, b.polar_inertia, b.tilt_inertia, blank.outer_radius,
                          blank.inner_radius, blank.thickness)
    if b.model == "rigid":
        return RigidBody(blank.outer_radius, blank.inner_radius, blank.thickness, mat.density, holes)
    if b.model == "plate":
        from gearsim.elements.bodies.plate import AnnularPlateBody
        return AnnularPlateBody(blank.outer_radius, blank.inner_radius, blank.thickness,
                                mat.youngs_modulus, mat.poisson_ratio, mat.density,
                                n_radial=b.n_radial, n_circumferential=b.n_circumferential,
                                holes=holes, theory=b.theory, hub=b.hub,
                                hub_stiffness=b.hub_stiffness)
    if b.model == "ring":
        from gearsim.elements.bodies.ring import RingBody
        return RingBody(blank.outer_radius, blank.inner_radius, blank.thickness,
                        mat.youngs_modulus, mat.poisson_ratio, mat.density, n_max=b.n_max,
                        extensible=b.extensible)
    if b.model == "fe":
        from gearsim.elements.bodies.fe_modes import FEModesBody
        path = b.fe_file
        if case_dir and not os.path.isabs(path):
            path = os.path.join(case_dir, path)
        return FEModesBody.from_npz(path, n_modes=b.n_modes)
    raise CaseError(f"gears.{gear.name}.body.model = {b.model} is not known")


@dataclass
class LTIModel:
    """Assembled LTI model of a case.

    Attributes
    ----------
    case : Case
    bodies : list
        One body per gear (``RigidBody``, ``AnnularPlateBody``, ...).
    centres : (n_gears, 3) array
        Gear centres [m].
    orientations : (n_gears,) array
        Body rotation angles theta* [rad] at which body-fixed shapes meet the meshes (§9).
    offsets : (n_gears + 1,) int array
        Gear ``i`` owns global coordinates ``offsets[i]:offsets[i+1]``.
    contacts : list of MeshContact
    M, K_ff, K_sb, K_m, C_m : (n, n) arrays
    """

    case: Case
    bodies: list
    centres: np.ndarray
    orientations: np.ndarray
    offsets: np.ndarray
    contacts: list
    M: np.ndarray
    K_ff: np.ndarray
    K_sb: np.ndarray
    K_m: np.ndarray
    C_m: np.ndarray
    dof_names: list = field(default_factory=list)
    fixed_dofs: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    K_c: np.ndarray | None = None        # body-to-body couplings (planet bearings)
    G_frame: np.ndarray | None = None    # carrier frame: gyroscopic matrix per unit speed
    M_frame: np.ndarray | None = None    # carrier frame: centripetal mass (K -= w^2 M_frame)

    def __post_init__(self):
        if self.K_c is None:
            self.K_c = np.zeros_like(self.K_sb)

    @property
    def free_dofs(self) -> np.ndarray:
        """Coordinates not held by a rigid support (all of them unless a shaft says "rigid")."""
        return np.setdiff1d(np.arange(self.n_dof), self.fixed_dofs)

    @property
    def n_dof(self) -> int:
        return int(self.offsets[-1])

    @property
    def gear_names(self) -> list[str]:
        return [g.name for g in self.case.gears]

    def gear_dofs(self, i: int) -> np.ndarray:
        """Global indices of gear ``i``'s coordinates."""
        return np.arange(self.offsets[i], self.offsets[i + 1])

    def stiffness(self) -> np.ndarray:
        """Total LTI stiffness ``K_m + K_ff + K_sb`` (eq. 45), with the body-to-body couplings
        ``K_c`` (planet bearings)."""
        return self.K_m + self.K_ff + self.K_sb + self.K_c

    def mesh_dofs(self, contact: MeshContact) -> np.ndarray:
        i, j = contact.gears
        return np.concatenate([self.gear_dofs(i), self.gear_dofs(j)])

    def with_orientation(self, orientations) -> "LTIModel":
        """The same model with the bodies turned to ``orientations`` [rad] (mesh re-assembled)."""
        orient = np.broadcast_to(np.asarray(orientations, dtype=float), (len(self.bodies),)).copy()
        K_m, C_m = _assemble_meshes(self.contacts, self.centres, self.bodies, orient,
                                    self.offsets, self.n_dof)
        M = _assemble_mass(self.bodies, orient, self.offsets, self.n_dof)
        return LTIModel(self.case, self.bodies, self.centres, orient, self.offsets, self.contacts,
                     M, self.K_ff, self.K_sb, K_m, C_m, self.dof_names, self.fixed_dofs,
                     self.K_c, self.G_frame, self.M_frame)


def build_lti_model(case: Case, orientations=None) -> LTIModel:
    """Assemble the LTI model of ``case`` (rigid or flexible bodies as each gear says)."""
    case_dir = os.path.dirname(os.path.abspath(case.source)) if case.source else None
    bodies = [make_body(g, case_dir) for g in case.gears]
    sizes = [b.n_dof for b in bodies]
    offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    n = int(offsets[-1])
    names: list[str] = []
    for g, b in zip(case.gears, bodies):
        names += [f"{g.name}.{r}" for r in RIGID_NAMES]
        names += [f"{g.name}.q{k}" for k in range(b.n_flex)]
    centres = gear_centres(case)
    index = {g.name: i for i, g in enumerate(case.gears)}
    orient = (np.zeros(len(bodies)) if orientations is None
              else np.broadcast_to(np.asarray(orientations, float), (len(bodies),)).copy())

    M = _assemble_mass(bodies, orient, offsets, n)
    K_ff = np.zeros((n, n))
    for i, b in enumerate(bodies):
        dofs = np.arange(offsets[i], offsets[i + 1])
        scatter_add_kernel(K_ff, np.ascontiguousarray(b.stiffness_matrix(), dtype=float), dofs)

    K_sb = np.zeros((n, n))
    fixed = []
    for s in case.shafts:
        Ks = shaft_stiffness(s)
        dofs = np.concatenate([np.arange(offsets[index[g]], offsets[index[g]] + 6) for g in s.gears])
        scatter_add_kernel(K_sb, Ks, dofs)
        fixed += [int(dofs[k]) for k in shaft_constraints(s)]

    for i, (g, b) in enumerate(zip(case.gears, bodies)):     # ring-rim bolts / splines
        K_rim = gear_rim_stiffness(g, b)
        if K_rim is not None:
            scatter_add_kernel(K_sb, np.ascontiguousarray(K_rim), np.arange(offsets[i], offsets[i + 1]))

    K_c = np.zeros((n, n))
    for c in case.couplings:
        dofs = np.concatenate([np.arange(offsets[index[g]], offsets[index[g]] + 6)
                               for g in c.gears])
        scatter_add_kernel(K_c, coupling_stiffness(c), dofs)

    contacts = [_lti_contact(case, m, centres, index) for m in case.meshes]
    for c, m in zip(contacts, case.meshes):
        if m.damping_ratio:
            c.damping_proportional = _proportional_from_ratio(m.damping_ratio, c, bodies, centres)
    K_m, C_m = _assemble_meshes(contacts, centres, bodies, orient, offsets, n)
    G_frame, M_frame = carrier_frame_matrices(case, bodies, offsets, n)
    return LTIModel(case, bodies, centres, orient, offsets, contacts, M, K_ff, K_sb, K_m, C_m, names,
                 np.array(sorted(set(fixed)), dtype=np.int64), K_c, G_frame, M_frame)


def carrier_frame_matrices(case, bodies, offsets, n):
    """Coriolis and centripetal terms of the members of planetary sets modelled in their
    carrier's frame (Lin & Parker 1999, eq. 1: ``M q'' + Omega_c G q' + (K - Omega_c^2 K_Omega)
    q``), scaled by the carrier speed per unit input speed, so that at input speed ``w`` they are
    ``w G_frame`` (with the damping) and ``-w^2 M_frame`` (with the stiffness).

    Per body of mass ``m`` with in-plane translation ``d`` (x, y): ``G = 2 m w_c d^T J d``,
    ``J = [[0, -1], [1, 0]]`` and ``K_Omega = m d^T d``. For the sun, ring and carrier ``d`` is the
    translation of their centre; for a planet it is its translation less the part carried by the
    carrier's rotation at the pin (``d = R_p + skew(r_pin) theta_c``): the planet bearing's
    centrifugal preload turns with the carrier, so a rigid rotation of the whole set stores no
    energy and stays a rigid-body mode (the change of the centrifugal load with the speed
    fluctuation, a second-order effect at constant mean speed, is left out).

    ``(None, None)`` when no set asks for them (``carrier_frame_terms = false``) or no carrier
    turns."""
    sets = [ps for ps in case.planetary if ps.carrier_frame_terms]
    if not sets:
        return None, None
    try:
        w = member_speeds(case, case.operating.input_gear)
    except CaseError:
        return None, None
    names = [g.name for g in case.gears]
    pins = {c.gears[1]: (c.gears[0], np.asarray(c.offset, float)) for c in case.couplings}
    G = np.zeros((n, n))
    Mf = np.zeros((n, n))
    J = np.array([[0.0, -1.0], [1.0, 0.0]])
    for ps in sets:
        wc = w[names.index(ps.carrier)]
        if abs(wc) <= 1e-12 * float(np.abs(w).max()):
            continue        # a held carrier (its solved speed is 0 to round-off)
        for g in (ps.sun, ps.ring, ps.carrier, *ps.planets):
            i = names.index(g)
            m = bodies[i].mass_matrix()[0, 0]
            D = np.zeros((2, n))
            D[0, offsets[i]] = D[1, offsets[i] + 1] = 1.0
            if g in pins:
                c, r = pins[g]
                ic = offsets[names.index(c)]
                D[:, ic + 3: ic + 6] += skew_xy(r)
            G += 2.0 * m * wc * D.T @ J @ D
            Mf += m * wc * wc * D.T @ D
    if not G.any():
        return None, None
    return 0.5 * (G - G.T), 0.5 * (Mf + Mf.T)     # exactly skew / symmetric


def skew_xy(r) -> np.ndarray:
    """The (x, y) rows of ``skew(r)``: ``theta x r`` is ``-skew(r) theta``."""
    return np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]]])


def _lti_contact(case, mesh, centres, index) -> MeshContact:
    """The LTI contact line of a mesh: :func:`~gearsim.elements.mesh.lti.lti_mesh_contact`, or
    for an involute internal mesh (ring gear second) the averaged line of its internal
    :class:`~gearsim.elements.geometry.GearPair` at the working pitch point beyond the pinion,
    along its tooth normal (``TimeVaryingMesh.averaged_contact``: for an external involute mesh
    the two are the same line, ``docs/internal_gears.md``)."""
    if getattr(mesh, "model", "line") == "involute" and getattr(case.gear(mesh.gears[1]),
                                                                 "internal", False):
        return TimeVaryingMesh(case, mesh, centres).averaged_contact(mesh.damping_proportional)
    return lti_mesh_contact(case, mesh, centres, index)


def body_rotation(body, angle: float) -> np.ndarray:
    """``T`` taking body-axis coordinates ``[R, theta, q_f]`` to global axes for a body turned by
    ``angle`` about z: ``diag(Rz, Rz, I)``."""
    T = np.eye(body.n_dof)
    Rz = rotation_z(angle)
    T[:3, :3] = Rz
    T[3:6, 3:6] = Rz
    return T


def _assemble_mass(bodies, orient, offsets, n):
    """Block-diagonal mass (eq. 43), each body's matrix turned to its orientation."""
    M = np.zeros((n, n))
    for i, b in enumerate(bodies):
        dofs = np.arange(offsets[i], offsets[i + 1])
        Mb = np.asarray(b.mass_matrix(), dtype=float)
        if orient[i] != 0.0:
            T = body_rotation(b, orient[i])
            Mb = T @ Mb @ T.T
        scatter_add_kernel(M, np.ascontiguousarray(Mb), dofs)
    return M


def _assemble_meshes(contacts, centres, bodies, orient, offsets, n):
    K_m = np.zeros((n, n))
    C_m = np.zeros((n, n))
    for c in contacts:
        i, j = c.gears
        dofs = np.concatenate([np.arange(offsets[i], offsets[i + 1]),
                               np.arange(offsets[j], offsets[j + 1])])
        block = mesh_stiffness_block(c, centres, bodies, orient)
        scatter_add_kernel(K_m, block, dofs)
        if c.damping_proportional:
            scatter_add_kernel(C_m, c.damping_proportional * block, dofs)
    return K_m, C_m


def _proportional_from_ratio(zeta, contact, bodies, centres):
    """c_d of eq. 35 giving viscous ratio ``zeta`` to the rigid torsional mesh mode.

    ``c_d = 2 zeta / omega_e`` with ``omega_e^2 = k / m_e``, ``1/m_e = r1^2/J1 + r2^2/J2`` and
    ``r`` the moment arm of the mesh normal about each axis.
    """
    i, j = contact.gears
    p = contact.normals[0]
    inv_me = 0.0
    for g in (i, j):
        u = contact.points.mean(axis=0) - centres[g]
        arm = abs(u[0] * p[1] - u[1] * p[0])
        J = bodies[g].mass_matrix()[5, 5]
        inv_me += arm**2 / J
    omega_e = np.sqrt(contact.total_stiffness * inv_me)
    return 2.0 * zeta / omega_e
