"""Rotating flexible gear bodies under a stationary mesh (Vinayak & Singh 1998, §3.3, §9, eq. 16).

A gear body turns under its meshes, so the body-fixed shape functions ``S`` (eqs. 5, 19, 24) are
met at the body-frame angle ``beta_c - phi_i(theta*)`` of each contact point (``phi_i`` the body
rotation): the mesh rows ``g = p^T [I, -u~, S(u)]`` and therefore ``K_m`` depend on each gear's
rotation as well as on the contact itself. The paper splits the rotated-shape displacement
``d(S q_f) = S dq_f + dS q_f`` and calls the second part's force the pseudo-force

.. math:: Q^*_{mg}(\\Omega^*, t) = \\int [I;\\ \\tilde u;\\ S^T]\\, p\\, K\\, p^T\\, dS\\, q_f\\, ds
          \\qquad \\text{(eq. 16)}.

Here ``K_m`` is always assembled with the shapes where the contact really is (``rotation_terms
= True``); the pseudo-force is its difference from the mesh seen by non-turning bodies (the
bodies held at their reference orientation, ``rotation_terms = False``):

.. math:: Q^*(\\theta^*)\\, q = [K_m^{rot}(\\theta^*) - K_m^{fixed}(\\theta^*)]\\, q .

It vanishes for rigid bodies and whenever the shapes seen along the contact do not change as the
body turns. Dropping it (``rotation_terms = False``) is the paper's NLTV -> LTV step; averaging
``Gamma`` and ``h`` then gives the LTI model (Fig. 4). The mass matrix stays the reference one
(the paper's LTV keeps ``M`` constant); the frozen (quasi-static) system of a turned body, mass
included, is :func:`frozen_frequencies` (the §9 orientation study).

Symmetry: for an axisymmetric body a turn only rotates its modal coordinates, so the frozen
frequencies do not depend on the angle; a body with ``N`` equal, equally spaced holes repeats
every ``2 pi / N`` (:func:`rotation_period`).
"""

from __future__ import annotations

import math

import numpy as np

from gearsim.elements.mesh.time_varying import TimeVaryingMesh, mesh_stiffness_samples
from solvers.eigen import undamped_modes


def body_angles(model, mesh: TimeVaryingMesh, theta, rotation_terms: bool = True) -> np.ndarray:
    """(n, 2) body rotations of the mesh's two gears at mesh positions ``theta``: the model's
    orientations plus ``(s_d theta, -s_d theta z1/z2)`` when ``rotation_terms``, else the
    orientations alone."""
    th = np.atleast_1d(np.asarray(theta, dtype=float)).ravel()
    i, j = mesh.gears
    out = np.empty((th.size, 2))
    out[:, 0], out[:, 1] = model.orientations[i], model.orientations[j]
    if rotation_terms:
        d1, d2 = mesh.rotation_increments(th)
        out[:, 0] += d1
        out[:, 1] += d2
    return out


def rotating_mesh_stiffness(model, mesh: TimeVaryingMesh, theta, rotation_terms: bool = True):
    """``K_m(theta*)`` (n, n1 + n2, n1 + n2) with the bodies turning with the mesh
    (``rotation_terms``) or held at their orientations."""
    th = np.atleast_1d(np.asarray(theta, dtype=float)).ravel()
    return mesh_stiffness_samples(mesh, th, model.centres, model.bodies,
                                  body_angles(model, mesh, th, rotation_terms))


def pseudo_force_matrix(model, mesh: TimeVaryingMesh, theta) -> np.ndarray:
    """``Q*(theta*)`` (n, n1 + n2, n1 + n2): ``K_m`` with turning bodies minus ``K_m`` with the
    bodies held, so that the pseudo-force of eq. 16 is ``Q*(theta*) [q_i; q_j]``."""
    return (rotating_mesh_stiffness(model, mesh, theta, True)
            - rotating_mesh_stiffness(model, mesh, theta, False))


def pseudo_force(model, mesh: TimeVaryingMesh, theta, q) -> np.ndarray:
    """Pseudo-force (eq. 16) on the mesh's two gears ``[Q_i; Q_j]`` for global coordinates
    ``q`` (n_dof,) at mesh position(s) ``theta``: (n, n1 + n2)."""
    i, j = mesh.gears
    dofs = np.concatenate([model.gear_dofs(i), model.gear_dofs(j)])
    return pseudo_force_matrix(model, mesh, theta) @ np.asarray(q, dtype=float)[dofs]


def rotation_period(gear) -> float:
    """Rotation after which a gear body (``GearSpec``) looks the same [rad]: 0 for an
    axisymmetric blank, ``2 pi / N`` for ``N`` equal holes equally spaced on one circle, else
    ``2 pi``."""
    holes = gear.blank.holes
    if not holes:
        return 0.0
    n = len(holes)
    same = all(abs(h.radial_position - holes[0].radial_position) < 1e-12 and
               abs(h.radius - holes[0].radius) < 1e-12 for h in holes)
    ang = np.sort(np.mod([h.angle for h in holes], 2 * math.pi))
    gaps = np.diff(np.concatenate([ang, [ang[0] + 2 * math.pi]]))
    if same and np.allclose(gaps, 2 * math.pi / n, atol=1e-9):
        return 2 * math.pi / n
    return 2 * math.pi


def frozen_frequencies(model, angles, n_modes: int | None = None) -> np.ndarray:
    """Natural frequencies [Hz] of the LTI model with the gear bodies turned by ``angles``
    (one per gear, added to the model's orientations): mass and averaged meshes re-evaluated
    (the quasi-static view of the rotating bodies, §9)."""
    turned = model.with_orientation(model.orientations + np.asarray(angles, dtype=float))
    return undamped_modes(turned.stiffness(), turned.M, n_modes).frequencies_hz
