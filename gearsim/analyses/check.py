"""The summary of a validated case: its gears, shafts, meshes and degrees of freedom.

Loading a :class:`gearsim.Model` validates the case (every problem with its field path, as a
:class:`gearsim.errors.CaseError`); :func:`check` then assembles the LTI model (eq. 45) and
reports what it holds: each gear's body model and coordinates, blank and centre, each shaft's
support, each mesh's stiffness ``k = K_pl * Gamma`` and the operating point.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from gearsim.case.limits import warn_case
from gearsim.case.units import format_si
from gearsim.results.base import Result, new_axes


def summarise(case, lti=None) -> dict:
    """The case summary as a plain dict (lengths in mm, angles in degrees: the printed form).

    Parameters
    ----------
    case : gearsim.case.spec.Case
    lti : gearsim.assembly.lti.LTIModel, optional
        The assembled model of ``case`` (built here if not given).
    """
    if lti is None:
        from gearsim.assembly.lti import build_lti_model
        lti = build_lti_model(case)
    gears = []
    for g, b, c in zip(case.gears, lti.bodies, lti.centres):
        gears.append({"name": g.name, "body": g.body.model, "dof": b.n_dof,
                      "outer_radius_mm": g.blank.outer_radius * 1e3,
                      "inner_radius_mm": g.blank.inner_radius * 1e3,
                      "thickness_mm": g.blank.thickness * 1e3, "holes": len(g.blank.holes),
                      "helix_angle_deg": g.helix_angle * 57.29577951308232,
                      "centre_mm": [float(x) * 1e3 for x in c]})
    meshes = [{"name": m.name, "gears": list(m.gears), "stiffness_N_per_m":
               m.stiffness_per_length * m.contact_length} for m in case.meshes]
    shafts = [{"name": s.name, "gears": list(s.gears), "support": s.support} for s in case.shafts]
    return {"name": case.name, "gears": gears, "shafts": shafts, "meshes": meshes,
            "dof": lti.n_dof}


@dataclass(repr=False, eq=False)
class CheckResult(Result):
    """What a validated case holds (see :func:`check`).

    Attributes
    ----------
    info : dict
        :func:`summarise`'s dict (mm and degrees, as printed; ``to_dict()`` gives it).
    speed, torque : float or None
        The case's ``[operating]`` speed [rad/s] and torque [N m].
    """
    kind = "check"

    info: dict
    speed: float | None = None
    torque: float | None = None
    modal_damping_ratio: float = 0.0
    _lti: object = field(default=None, repr=False, compare=False)

    @property
    def n_dof(self) -> int:
        return int(self.info["dof"])

    def to_dict(self) -> dict:
        """The summary dict (mm, degrees) that the check command prints as JSON."""
        return self.info

    def summary(self) -> dict:
        return {"case": self.info["name"], "n_gears": len(self.info["gears"]),
                "n_shafts": len(self.info["shafts"]), "n_meshes": len(self.info["meshes"]),
                "n_dof": self.n_dof, "modal_damping_ratio": self.modal_damping_ratio,
                "speed_rad_per_s": self.speed, "torque_N_m": self.torque}

    def lines(self) -> list:
        """The printed summary, one line per gear, shaft, mesh and the operating point."""
        out = []
        for g in self.info["gears"]:
            out.append(f"gear {g['name']}: {g['body']} body, {g['dof']} dof, "
                       f"ro {g['outer_radius_mm']:.4g} mm, ri {g['inner_radius_mm']:.4g} mm, "
                       f"t {g['thickness_mm']:.4g} mm, {g['holes']} holes, "
                       f"helix {g['helix_angle_deg']:.4g} deg")
        for s in self.info["shafts"]:
            out.append(f"shaft {s['name']}: {s['support']}, carries {', '.join(s['gears'])}")
        for m in self.info["meshes"]:
            out.append(f"mesh {m['name']}: {m['gears'][0]} -> {m['gears'][1]}, "
                       f"k = {m['stiffness_N_per_m']:.4g} N/m")
        if self.speed is not None:
            out.append(f"operating point: {format_si(self.speed, 'speed')}"
                       + (f", {self.torque:.4g} N m" if self.torque is not None else ""))
        out.append(f"degrees of freedom: {self.n_dof}")
        return out

    def to_dataset(self):
        """Per gear (``gear`` dimension): ``outer_radius``, ``inner_radius``, ``thickness``,
        ``helix_angle`` [rad], ``centre`` [m] (gear, axis), ``n_dof``, ``n_holes``; per mesh
        (``mesh``): ``mesh_stiffness`` [N/m]; SI units."""
        import xarray as xr
        g = self.info["gears"]
        m = self.info["meshes"]
        ds = xr.Dataset(
            {"outer_radius": ("gear", [x["outer_radius_mm"] * 1e-3 for x in g], {"units": "m"}),
             "inner_radius": ("gear", [x["inner_radius_mm"] * 1e-3 for x in g], {"units": "m"}),
             "thickness": ("gear", [x["thickness_mm"] * 1e-3 for x in g], {"units": "m"}),
             "helix_angle": ("gear", [math.radians(x["helix_angle_deg"]) for x in g],
                             {"units": "rad"}),
             "centre": (("gear", "axis"), np.array([x["centre_mm"] for x in g]) * 1e-3,
                        {"units": "m"}),
             "body_model": ("gear", np.array([x["body"] for x in g], dtype=str)),
             "gear_dof": ("gear", [x["dof"] for x in g], {"units": "1"}),
             "n_holes": ("gear", [x["holes"] for x in g], {"units": "1"}),
             "mesh_stiffness": ("mesh", [x["stiffness_N_per_m"] for x in m],
                                {"units": "N/m", "long_name": "K_pl * contact length"})},
            coords={"gear": [x["name"] for x in g], "mesh": [x["name"] for x in m],
                    "axis": ["x", "y", "z"]},
            attrs={"case_name": self.info["name"], "n_dof": self.n_dof,
                   "modal_damping_ratio": self.modal_damping_ratio})
        if self.speed is not None:
            ds.attrs["speed_rad_per_s"] = self.speed
        if self.torque is not None:
            ds.attrs["torque_N_m"] = self.torque
        return ds

    def plot_layout(self, ax=None):
        """The gear blanks in the plane (outer and inner circles at their centres), named."""
        ax = new_axes(ax)
        beta = np.linspace(0.0, 2 * np.pi, 181)
        for g in self.info["gears"]:
            cx, cy = g["centre_mm"][0], g["centre_mm"][1]
            for r in (g["outer_radius_mm"], g["inner_radius_mm"]):
                ax.plot(cx + r * np.cos(beta), cy + r * np.sin(beta), "k-", lw=0.8)
            ax.annotate(g["name"], (cx, cy), ha="center", va="center", fontsize=8)
        ax.set_aspect("equal")
        ax.set_xlabel("x [mm]")
        ax.set_ylabel("y [mm]")
        ax.set_title(f"{self.info['name']}: {self.n_dof} degrees of freedom", fontsize=9)
        return ax


def check(model) -> CheckResult:
    """Summarise a validated case: gears (body model, coordinates, blank, centre), shafts,
    meshes (stiffness ``k = K_pl Gamma``, eq. 35), operating point and degrees of freedom of the
    assembled LTI model (eq. 45).

    Parameters
    ----------
    model : gearsim.Model
        Loading it has validated the case already (a :class:`gearsim.errors.CaseError` lists
        every problem).

    Returns
    -------
    CheckResult
        ``to_dict()`` (the printed form), ``lines()``, ``summary()``, ``to_dataset()``.
    """
    case = model.case
    op = case.operating
    warn_case(case)
    return CheckResult(summarise(case, model.lti), op.speed, op.torque,
                       float(case.modal_damping_ratio or 0.0), _lti=model.lti)
