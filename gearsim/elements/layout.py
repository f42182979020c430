"""Where the gears sit: centres from the meshes' centre distances and the compound shafts.

Gear 0 sits at the origin. A mesh puts its second gear at ``c1 + a (cos phi, sin phi, 0)``
with ``a`` the centre distance and ``phi`` the mesh's ``line_of_centres_angle``; meshing gears
share their mid-plane ``z``. A compound shaft keeps its gears on one axis, ``z`` apart by the
difference of their positions along the shaft (shaft axis = +z).
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from gearsim.errors import CaseError
from gearsim.elements.geometry.case_gears import involute_pair, mesh_radius


def centre_distance(case, mesh) -> float:
    """Centre distance of a mesh: the sum of the mesh radii for a line mesh, the working centre
    distance of the :class:`~gearsim.elements.geometry.GearPair` for an involute one (``model =
    "involute"``: the tight-mesh distance from the profile shifts, or ``center_distance``)."""
    g1, g2 = case.gear(mesh.gears[0]), case.gear(mesh.gears[1])
    if getattr(mesh, "model", "line") == "involute":
        return involute_pair(g1, g2, mesh).center_distance
    return mesh_radius(g1, mesh.location) + mesh_radius(g2, mesh.location)


def gear_centres(case) -> np.ndarray:
    """Centres (n_gears, 3) [m] in the global frame.

    Raises
    ------
    CaseError
        If a closed loop of meshes and shafts does not close.
    """
    names = [g.name for g in case.gears]
    index = {n: i for i, n in enumerate(names)}
    edges: dict[int, list] = {i: [] for i in range(len(names))}
    for m in case.meshes:
        a = centre_distance(case, m)
        d = np.array([a * math.cos(m.line_of_centres_angle), a * math.sin(m.line_of_centres_angle), 0.0])
        i, j = index[m.gears[0]], index[m.gears[1]]
        edges[i].append((j, d, f"meshes {m.name}"))
        edges[j].append((i, -d, f"meshes {m.name}"))
    for s in case.shafts:
        if len(s.gears) == 2:
            i, j = index[s.gears[0]], index[s.gears[1]]
            d = np.array([0.0, 0.0, s.positions[1] - s.positions[0]])
            edges[i].append((j, d, f"shafts {s.name}"))
            edges[j].append((i, -d, f"shafts {s.name}"))
    centres = np.full((len(names), 3), np.nan)
    for start in range(len(names)):
        if not np.isnan(centres[start, 0]):
            continue
        centres[start] = 0.0
        queue = deque([start])
        while queue:
            i = queue.popleft()
            for j, d, via in edges[i]:
                c = centres[i] + d
                if np.isnan(centres[j, 0]):
                    centres[j] = c
                    queue.append(j)
                elif np.linalg.norm(centres[j] - c) > 1e-9 * max(1.0, np.abs(c).max()):
                    gap = np.linalg.norm(centres[j] - c) * 1e3
                    raise CaseError(f"{via}: the loop through {names[i]} and {names[j]} does not "
                                    f"close (off by {gap:.4g} mm); check centre distances and "
                                    f"line_of_centres_angle")
    return centres


def speed_ratios(case) -> np.ndarray:
    """Angular speed of each gear relative to gear 0 (signed: an external mesh reverses it).

    A mesh gives ``w_j = -w_i r_i / r_j`` with the radii at which it acts; a compound shaft keeps
    its gears at one speed. Gears not connected to gear 0 get 0.
    """
    names = [g.name for g in case.gears]
    index = {n: i for i, n in enumerate(names)}
    edges: dict[int, list] = {i: [] for i in range(len(names))}
    for m in case.meshes:
        i, j = index[m.gears[0]], index[m.gears[1]]
        ri = mesh_radius(case.gears[i], m.location)
        rj = mesh_radius(case.gears[j], m.location)
        edges[i].append((j, -ri / rj))
        edges[j].append((i, -rj / ri))
    for s in case.shafts:
        if len(s.gears) == 2:
            i, j = index[s.gears[0]], index[s.gears[1]]
            edges[i].append((j, 1.0))
            edges[j].append((i, 1.0))
    ratio = np.zeros(len(names))
    seen = {0}
    ratio[0] = 1.0
    queue = deque([0])
    while queue:
        i = queue.popleft()
        for j, r in edges[i]:
            if j not in seen:
                seen.add(j)
                ratio[j] = ratio[i] * r
                queue.append(j)
    return ratio
