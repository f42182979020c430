"""What every gear body provides, and the generic rigid-flexible mass matrix (paper eq. 34).

A body's generalized coordinates are ``[R(3), theta(3), q_f(n_flex)]`` in global axes
(see ``docs/conventions.md``). A material point at body position ``u`` moves by
``[I, -skew(u), S(u)] q`` (eqs. 2, 11); the kinetic energy then gives

.. math:: M = \\int_V \\rho \\, [I, -\\tilde u, S]^T [I, -\\tilde u, S] \\, dV,

evaluated here by quadrature.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from gearsim.elements.bodies.body_kernels import rigid_flexible_mass_kernel


class Body(Protocol):
    """Interface of a gear body (rigid, annular plate, ring, imported FE modes)."""

    n_flex: int

    @property
    def n_dof(self) -> int: ...

    def mass_matrix(self) -> np.ndarray: ...

    def stiffness_matrix(self) -> np.ndarray: ...

    def shape(self, points: np.ndarray) -> np.ndarray: ...


def skew(u: np.ndarray) -> np.ndarray:
    """Cross-product matrix: ``skew(u) @ v == np.cross(u, v)``."""
    return np.array([[0.0, -u[2], u[1]], [u[2], 0.0, -u[0]], [-u[1], u[0], 0.0]])


def point_jacobian(u: np.ndarray, S: np.ndarray | None = None) -> np.ndarray:
    """Contact-point Jacobian ``[I, -skew(u), S(u)]`` (3, 6 + n_flex) of eqs. 2 and 11."""
    nf = 0 if S is None else S.shape[1]
    J = np.zeros((3, 6 + nf))
    J[:, :3] = np.eye(3)
    J[:, 3:6] = -skew(u)
    if nf:
        J[:, 6:] = S
    return J


def rigid_flexible_mass(points: np.ndarray, weights: np.ndarray,
                        shape_values: np.ndarray | None = None) -> np.ndarray:
    """Mass matrix of eq. 34 from a volume quadrature.

    Parameters
    ----------
    points : (n, 3) array
        Quadrature points, body frame [m].
    weights : (n,) array
        ``rho * dV`` at each point [kg].
    shape_values : (n, 3, n_flex) array, optional
        Shape-function displacement vectors at the points; omit for a rigid body.

    Returns
    -------
    (6 + n_flex, 6 + n_flex) symmetric array.
    """
    points = np.ascontiguousarray(points, dtype=np.float64)
    weights = np.ascontiguousarray(weights, dtype=np.float64)
    if shape_values is None:
        shape_values = np.zeros((points.shape[0], 3, 0))
    shape_values = np.ascontiguousarray(shape_values, dtype=np.float64)
    return rigid_flexible_mass_kernel(points, weights, shape_values)


def flexible_part(body, q) -> np.ndarray:
    """The flexible coordinates of ``q`` (either ``q_f`` or the body's full ``[R, theta, q_f]``),
    checked to be finite and of the right length."""
    from gearsim.errors import CaseError
    q = np.asarray(q, dtype=np.float64).ravel()
    if q.size == body.n_dof:
        q = q[6:]
    if q.size != body.n_flex or not np.all(np.isfinite(q)):
        raise CaseError(f"q_f length = {q.size}: must be a finite vector of length "
                        f"n_flex = {body.n_flex} or n_dof = {body.n_dof}")
    return q
