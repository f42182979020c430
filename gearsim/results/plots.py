"""Mode-shape pictures: the gear blanks seen along the axes, coloured by the transverse (axial)
displacement of each mode, with the deformed outer edge for in-plane motion (as the paper's
Figs 7–11)."""

from __future__ import annotations

import math

import numpy as np

from gearsim.elements.mesh.lti import global_shape, rotation_z


def blank_displacements(model, q: np.ndarray, gear: int, n_r: int = 24, n_beta: int = 145):
    """Displacement vectors (n_r, n_beta, 3) of a polar grid on gear ``gear`` for global
    coordinates ``q``, with the grid's global x, y and a mask of points inside holes."""
    g = model.case.gears[gear]
    body = model.bodies[gear]
    phi = model.orientations[gear]
    r = np.linspace(g.blank.inner_radius, g.blank.outer_radius, n_r)
    beta = np.linspace(0.0, 2 * np.pi, n_beta)
    R, B = np.meshgrid(r, beta, indexing="ij")
    u_body = np.stack([R * np.cos(B), R * np.sin(B), np.zeros_like(R)], -1).reshape(-1, 3)
    u = u_body @ rotation_z(phi).T
    qg = q[model.gear_dofs(gear)]
    disp = qg[:3][None, :] + np.cross(qg[3:6][None, :], u)
    if body.n_flex:
        S = global_shape(body, np.ascontiguousarray(u), phi)
        disp = disp + np.einsum("nak,k->na", S, qg[6:])
    inside = np.zeros(len(u_body), bool)
    for h in g.blank.holes:
        c = np.array([h.radial_position * math.cos(h.angle), h.radial_position * math.sin(h.angle)])
        inside |= np.hypot(u_body[:, 0] - c[0], u_body[:, 1] - c[1]) < h.radius
    x = model.centres[gear, 0] + u[:, 0]
    y = model.centres[gear, 1] + u[:, 1]
    shape = (n_r, n_beta)
    return disp.reshape(shape + (3,)), x.reshape(shape), y.reshape(shape), inside.reshape(shape)


def plot_mode_shape(model, result, k: int, ax):
    """Draw mode ``k`` (0-based index into ``result``) of the LTI ``model`` on ``ax``: each
    blank coloured by its axial displacement (normalised to the largest), its outer edge
    displaced by the in-plane motion; returns ``ax``."""
    f = result.frequencies_hz
    span = np.ptp(model.centres[:, :2], axis=0).max() + 2 * max(g.blank.outer_radius
                                                                for g in model.case.gears)
    q = result.shapes[:, k]
    grids = [blank_displacements(model, q, i) for i in range(len(model.bodies))]
    peak = max(np.abs(d).max() for d, *_ in grids) or 1.0
    scale = 0.08 * span / peak
    for d, x, y, hole in grids:
        w = np.where(hole, np.nan, d[..., 2] / peak)
        ax.pcolormesh(x, y, w, cmap="RdBu_r", vmin=-1, vmax=1, shading="gouraud")
        ax.plot(x[-1] + scale * d[-1, :, 0], y[-1] + scale * d[-1, :, 1], "k-", lw=0.8)
        ax.plot(x[0], y[0], "k-", lw=0.5)
    ax.set_aspect("equal")
    ax.set_axis_off()
    ax.set_title(f"{k + 1}: {f[k]:.0f} Hz\n{result.labels[k]}", fontsize=8)
    return ax


def plot_mode_shapes(model, result, modes=None, ax=None, columns: int = 4):
    """The mode shapes ``modes`` (0-based indices; default the first 8 elastic modes), one per
    axes of ``ax`` (a sequence of axes, at least one per mode) or on a new figure of
    ``columns`` columns; returns the axes used (a 1-D array; ``axes[0].figure`` is the figure).
    Nothing is saved."""
    import numpy as np
    f = result.frequencies_hz
    if modes is None:
        modes = [k for k in range(len(f)) if f[k] > 0][:8]
    modes = list(modes)
    if ax is None:
        from matplotlib.figure import Figure
        columns = max(1, min(columns, len(modes) or 1))
        rows = max(1, math.ceil(len(modes) / columns))
        fig = Figure(figsize=(3.2 * columns, 3.0 * rows))
        axes = fig.subplots(rows, columns, squeeze=False).ravel()
        fig.suptitle(f"{model.case.name}: mode shapes (colour: axial displacement; line: "
                     f"in-plane edge motion)", fontsize=9)
    else:
        axes = np.asarray(ax, dtype=object).ravel()
        if axes.size < len(modes):
            raise ValueError(f"ax: {axes.size} axes for {len(modes)} mode shapes")
    for a in axes:
        a.set_axis_off()
    for a, k in zip(axes, modes):
        plot_mode_shape(model, result, k, a)
    if ax is None:
        axes[0].figure.tight_layout()
    return axes
