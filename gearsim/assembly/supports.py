"""Is the load held? A loaded direction that nothing (or next to nothing) supports.

A gear system under load has one legitimate free motion, the rotation of the drive line, and its
load is balanced by the output torque (:func:`gearsim.assembly.reduction.gear_system`,
``balance=True``). Any other free motion that the load acts on means that nothing holds the
loaded gear in that direction: a wheel without lateral bearing stiffness slides along the line of
action while it turns, and the "steady state" of such a model is inertia relief, not a gear
transmission (a mesh force of 3795 N against a bearing force of 0 N). A motion held by a
vanishing stiffness (``1e-3 N/m``) is not rigid to round-off, but it is as meaningless: its
natural frequency is far below any in a gearbox and the load deflects it without bound (a
negative static mesh force, a dynamic factor of -8). Both are refused with the gear and the
direction named, before anything is solved.

The load's share on a motion ``phi`` (mass-normalised) is ``(phi^T F)^2 / sum_k (phi_k^T F)^2``
over all modes of the mean system (the load's decomposition in the ``M^-1`` norm).
"""

from __future__ import annotations

import numpy as np

from gearsim.errors import CaseError

#: Load share a free motion may carry after balancing (round-off of the balance is ~1e-16).
FREE_LOAD_SHARE = 1e-8
#: Elastic modes below this frequency [Hz] are supports that hold nothing (the lowest modes of
#: a gearbox are tens of Hz; a soft coupling's torsion mode a few Hz).
SOFT_SUPPORT_HZ = 1.0
#: Load share a soft mode may carry before the model is refused.
SOFT_LOAD_SHARE = 1e-6


def balance_output_torque(F_samples: np.ndarray, rigid: np.ndarray, out_dof: int) -> np.ndarray:
    """The load with the output torque (coordinate ``out_dof``) set so that the rigid motions
    carry as little of it as one torque can make them carry: ``u0^T F = 0`` for the drive-line
    rotation ``u0`` (it turns at constant speed), least squares over several rigid motions (what
    is left acts on motions that nothing holds). Returns a copy."""
    F = np.array(F_samples, dtype=float)
    a = rigid[out_dof]                              # what the output torque does to each
    turns = np.abs(a) > 1e-6 * np.abs(rigid).max(axis=0)
    if not np.any(turns):
        return F
    b = (F @ rigid).mean(axis=0)
    if rigid.shape[1] == 1:
        F[:, out_dof] -= b[0] / a[0]
    else:
        F[:, out_dof] -= float(a[turns] @ b[turns]) / float(a[turns] @ a[turns])
    return F


def _direction(shape: np.ndarray, M: np.ndarray, dof_names) -> str:
    """The coordinate that holds most of a mode's kinetic energy (``"wheel.Ry"``)."""
    energy = np.abs(shape * (M @ shape))
    names = list(dof_names) if dof_names is not None else []
    k = int(np.argmax(energy))
    return names[k] if k < len(names) else f"coordinate {k}"


def check_load_is_held(M: np.ndarray, F_samples: np.ndarray, rigid: np.ndarray,
                       shapes: np.ndarray, omega: np.ndarray, dof_names=None,
                       where: str = "") -> None:
    """Refuse a load that acts on a free motion or on a motion held by next to nothing.

    Parameters
    ----------
    M : (n, n) array
        Mass matrix.
    F_samples : (n_tau, n) array
        Load over the period, after the output torque has balanced the drive line.
    rigid : (n, r) array
        Mass-normalised rigid-body motions of the mean system (the drive-line rotation among
        them).
    shapes, omega : (n, m), (m,) arrays
        Mass-normalised elastic modes and their angular frequencies [rad/s].
    dof_names : sequence of str, optional
        Names of the coordinates (for the message).
    where : str
        What is being computed (for the message).

    Raises
    ------
    CaseError
        Naming the gear and the direction, the load share and what to do.
    """
    F = np.atleast_2d(F_samples)
    head = f"{where}: " if where else ""
    on_rigid = F @ rigid if rigid.size else np.zeros((F.shape[0], 0))
    on_elastic = F @ shapes
    total = np.sum(on_rigid ** 2, axis=1) + np.sum(on_elastic ** 2, axis=1)
    total = np.maximum(total, 1e-300)
    if on_rigid.shape[1]:
        share = float(np.max(np.sum(on_rigid ** 2, axis=1) / total))
        if share > FREE_LOAD_SHARE:
            k = int(np.argmax(np.sum(on_rigid ** 2, axis=1)))
            d = _direction(rigid @ on_rigid[k], M, dof_names)  # the free motion it drives
            raise CaseError(f"{head}the load acts on a motion that nothing holds ({d}: "
                            f"{100 * share:.3g} % of the load); give that gear a support in "
                            f"that direction (its shaft's bearing stiffness)")
    soft = np.flatnonzero(omega < 2 * np.pi * SOFT_SUPPORT_HZ)
    for k in soft:
        share = float(np.max(on_elastic[:, k] ** 2 / total))
        if share > SOFT_LOAD_SHARE:
            d = _direction(shapes[:, k], M, dof_names)
            raise CaseError(f"{head}the load acts on a motion held by next to nothing ({d}: "
                            f"natural frequency {omega[k] / (2 * np.pi):.3g} Hz, "
                            f"{100 * share:.3g} % of the load); its static deflection has no "
                            f"meaning: check that gear's support stiffness")
