"""Shaft–bearing stiffness K_sb on the gear hubs (paper eqs. 30, 41).

A shaft is a massless Euler–Bernoulli beam along +z on bearings. Its finite-element stiffness
(cubic Hermite bending in the x–z and y–z planes, linear axial and torsion) is assembled with a
node at every bearing and every gear, bearings add springs to ground (or rigid constraints),
and static condensation onto the gear nodes gives the stiffness seen by each hub's six rigid
coordinates ``[Rx, Ry, Rz, thx, thy, thz]``. For point loads at the nodes Hermite elements are
exact, so the condensed matrix is the exact beam stiffness (e.g. 48EI/L^3 lateral and 12EI/L
tilt for a gear at mid-span of a simply supported shaft, 3EI/L^3 for a cantilever tip with its
slope free). Elastic bearings act in series with the shaft through the same model.
"""

from __future__ import annotations

import math

import numpy as np

from gearsim.case.spec import ShaftSpec


def section_properties(diameter: float, inner_diameter: float = 0.0) -> dict:
    """Area, second moment and polar moment of a (hollow) circular section."""
    d4 = diameter**4 - inner_diameter**4
    return {"area": math.pi * (diameter**2 - inner_diameter**2) / 4.0,
            "second_moment": math.pi * d4 / 64.0, "polar_moment": math.pi * d4 / 32.0}


def beam_element_stiffness(length: float, EA: float, EI: float, GJ: float) -> np.ndarray:
    """12x12 stiffness of a 3D beam along z, nodal DOFs [ux, uy, uz, thx, thy, thz] x 2.

    Bending in x–z uses (ux, thy) with thy = dux/dz; bending in y–z uses (uy, -thx) since
    thx = -duy/dz.
    """
    L = length
    kb = EI / L**3 * np.array([[12, 6 * L, -12, 6 * L], [6 * L, 4 * L * L, -6 * L, 2 * L * L],
                               [-12, -6 * L, 12, -6 * L], [6 * L, 2 * L * L, -6 * L, 4 * L * L]])
    K = np.zeros((12, 12))
    xz = [0, 4, 6, 10]
    K[np.ix_(xz, xz)] += kb
    yz = [1, 3, 7, 9]
    sign = np.array([1.0, -1.0, 1.0, -1.0])
    K[np.ix_(yz, yz)] += sign[:, None] * kb * sign[None, :]
    ax = [2, 8]
    K[np.ix_(ax, ax)] += EA / L * np.array([[1, -1], [-1, 1]])
    tor = [5, 11]
    K[np.ix_(tor, tor)] += GJ / L * np.array([[1, -1], [-1, 1]])
    return K


DIRECT_KEYS = ("lateral_stiffness", "lateral_stiffness", "axial_stiffness", "tilt_stiffness",
               "tilt_stiffness", "torsional_stiffness")


def _direct_stiffness(direct: dict) -> np.ndarray:
    values = [direct[k] for k in DIRECT_KEYS]
    return np.diag([0.0 if v == "rigid" else v for v in values])


def shaft_constraints(shaft: ShaftSpec) -> list[int]:
    """Hub coordinates (0..5 of the shaft's gear) held fixed: direct stiffnesses given as
    ``"rigid"`` (e.g. the fixed centres of free-floating rings, assembly VII)."""
    if shaft.support != "direct":
        return []
    return [k for k, key in enumerate(DIRECT_KEYS) if shaft.direct[key] == "rigid"]


def shaft_stiffness(shaft: ShaftSpec) -> np.ndarray:
    """Condensed shaft–bearing stiffness on the hub DOFs of the shaft's gears.

    Returns
    -------
    (6 k, 6 k) symmetric array for the k gears of ``shaft``, in the order of ``shaft.gears``.
    """
    if shaft.support == "direct":
        return _direct_stiffness(shaft.direct)
    mat = shaft.material
    sec = section_properties(shaft.diameter, shaft.inner_diameter)
    EA = mat.youngs_modulus * sec["area"]
    EI = mat.youngs_modulus * sec["second_moment"]
    GJ = mat.shear_modulus * sec["polar_moment"]
    stations = sorted({0.0, shaft.length, *shaft.positions, *(b.position for b in shaft.bearings)})
    # merge stations closer than a micrometre
    nodes: list[float] = []
    for z in stations:
        if not nodes or z - nodes[-1] > 1e-9:
            nodes.append(z)
    node_of = lambda z: int(np.argmin([abs(z - n) for n in nodes]))  # noqa: E731
    n_dof = 6 * len(nodes)
    K = np.zeros((n_dof, n_dof))
    for e in range(len(nodes) - 1):
        ke = beam_element_stiffness(nodes[e + 1] - nodes[e], EA, EI, GJ)
        idx = np.arange(6 * e, 6 * e + 12)
        K[np.ix_(idx, idx)] += ke
    fixed: set[int] = set()
    for b in shaft.bearings:
        base = 6 * node_of(b.position)
        for value, dofs in ((b.radial, (0, 1)), (b.axial, (2,)), (b.tilt, (3, 4)),
                            (b.torsional, (5,))):
            for d in dofs:
                if value == "rigid":
                    fixed.add(base + d)
                elif value:
                    K[base + d, base + d] += value
    retained = [6 * node_of(p) + d for p in shaft.positions for d in range(6)]
    internal = [i for i in range(n_dof) if i not in fixed and i not in retained]
    Krr = K[np.ix_(retained, retained)]
    if internal:
        Kri = K[np.ix_(retained, internal)]
        Kii = K[np.ix_(internal, internal)]
        Krr = Krr - Kri @ np.linalg.solve(Kii, Kri.T)
    return 0.5 * (Krr + Krr.T)
