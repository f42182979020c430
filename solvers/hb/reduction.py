"""Modal truncation of a periodic system on the first modes of its mean (LTI) system.

``x = Phi q`` with ``Phi`` the ``m`` lowest mass-normalised modes of ``(<K>, M)`` (rigid-body
modes included, lowest first); the reduced system is the Galerkin projection of
:func:`solvers.reduction.project`: ``M_r = Phi^T M Phi``, ``C_r = Phi^T C Phi``,
``K_r(tau) = Phi^T K(tau) Phi``, ``F_r = Phi^T F`` and the nonlinear force
``Phi^T f(Phi q, Phi q')`` (for :class:`~solvers.nonlinear.DeadZoneSprings` simply the rows
``B Phi``). The modes are :func:`solvers.reduction.modes_of` ``(<K>, M)``.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from ..periodic import PeriodicSystem
from ..reduction import ProjectedForce, modes_of, project  # noqa: F401  (re-exported)


def mean_modes(system: PeriodicSystem, n_modes: int) -> tuple[np.ndarray, np.ndarray]:
    """The ``n_modes`` lowest modes of ``(<K>, M)``: (eigenvalues omega_i^2, Phi (n, n_modes)).

    Symmetric ``<K>``, ``M``: :func:`solvers.reduction.modes_of` (rigid-body modes first, as
    zero eigenvalues). Otherwise a general solver (modes sorted by ``|omega_i^2|``, real parts
    kept).
    """
    n = system.n
    if not 1 <= n_modes <= n:
        raise ValueError(f"n_modes = {n_modes}: must be in 1..{n}")
    K0 = system.K_mean()
    M = system.M
    if np.allclose(K0, K0.T, rtol=1e-12, atol=0) and np.allclose(M, M.T, rtol=1e-12, atol=0):
        md = modes_of(K0, M)
        Phi = np.concatenate([md.rigid, md.shapes], axis=1)[:, :n_modes]
        lam = np.concatenate([np.zeros(md.n_rigid), md.omega ** 2])[:n_modes]
        return lam, Phi
    lam, V = sla.eig(K0, M)
    order = np.argsort(np.abs(lam))[:n_modes]
    Phi = V[:, order].real
    Phi /= np.sqrt(np.einsum("im,ij,jm->m", Phi, M, Phi))[None, :]
    return lam[order].real, Phi


def modal_reduction(system: PeriodicSystem, n_modes: int) -> tuple[PeriodicSystem, np.ndarray]:
    """Project ``system`` on its first ``n_modes`` mean-system modes.

    Returns
    -------
    reduced : PeriodicSystem
        Same ``omega``; outputs become ``B Phi``.
    Phi : (n, n_modes) array
        ``x = Phi q``.
    """
    _, Phi = mean_modes(system, n_modes)
    return project(system, Phi), Phi
