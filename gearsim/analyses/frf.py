"""Forced response between points on the gears (paper §8, eqs. 46–47; Figs 13–20).

A point is given on a gear at body cylindrical coordinates ``(r, theta, z)`` with a direction
(``z``: transverse, as the paper's accelerances; ``r`` radial; ``t`` tangential; ``x``/``y``
global). A unit force there along the direction is the load vector ``f = J_Q^T n_Q``; the
response is ``b = J_P^T n_P`` with the point Jacobian ``J = [I, -u~, S(u)]`` (eqs. 2, 11).
Compliance (receptance) ``H = b^T (K - w^2 M + i w C)^{-1} f``; accelerance ``A = -w^2 H``.
"""

from __future__ import annotations

import csv
import math
import re
from dataclasses import dataclass

import numpy as np

from gearsim.elements.bodies.base import point_jacobian
from gearsim.errors import CaseError
from gearsim.elements.mesh.lti import global_shape, rotation_z
from gearsim.case.units import to_si
from solvers.frf import direct_receptance, modal_damping_matrix, modal_receptance

DIRECTIONS = ("z", "r", "t", "x", "y")


@dataclass(frozen=True)
class GearPoint:
    """A point on a gear body: radius, body angle, axial position [m, rad, m] and direction."""
    gear: str
    radius: float
    angle: float
    z: float = 0.0
    direction: str = "z"

    def describe(self) -> str:
        return (f"{self.gear}:{self.radius * 1e3:.4g}mm,{math.degrees(self.angle):.4g}deg,"
                f"{self.z * 1e3:.4g}mm:{self.direction}")


def parse_point(text: str, case, option: str = "--from") -> GearPoint:
    """Read ``GEAR:R,THETA[,Z][:DIR]`` (e.g. ``gear1:80mm,30deg`` or ``gear2:85,0,0:z``).

    Bare numbers are millimetres and degrees; units may be given (``"0.08 m"``).
    """
    parts = text.split(":")
    names = [g.name for g in case.gears]
    if len(parts) not in (2, 3) or not parts[0]:
        raise CaseError(f"{option} = {text} must look like GEAR:R,THETA[,Z][:DIR], "
                        f"e.g. {names[0]}:80mm,30deg")
    gear = parts[0]
    if gear not in names:
        raise CaseError(f"{option} = {text}: {gear} is not a gear; gears: {', '.join(names)}")
    direction = parts[2] if len(parts) == 3 else "z"
    if direction not in DIRECTIONS:
        raise CaseError(f"{option} = {text}: direction {direction} must be one of "
                        f"{', '.join(DIRECTIONS)}")
    coords = parts[1].split(",")
    if len(coords) not in (2, 3):
        raise CaseError(f"{option} = {text}: give R,THETA or R,THETA,Z")
    values = []
    for c, kind, unit in zip(coords, ("length", "angle", "length"), ("mm", "deg", "mm")):
        c = c.strip()
        if re.fullmatch(r"[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?", c):
            c = f"{c} {unit}"
        try:
            values.append(to_si(c, kind))
        except ValueError as exc:
            raise CaseError(f"{option} = {text}: {c} {exc}") from None
    r, th = values[0], values[1]
    z = values[2] if len(values) == 3 else 0.0
    blank = case.gear(gear).blank
    if not blank.inner_radius <= r <= blank.outer_radius * (1 + 1e-12):
        raise CaseError(f"{option} = {text}: radius {r * 1e3:.4g} mm must lie on the blank "
                        f"({blank.inner_radius * 1e3:.4g} .. {blank.outer_radius * 1e3:.4g} mm)")
    return GearPoint(gear, r, th, z, direction)


def point_vector(model, point: GearPoint) -> np.ndarray:
    """Global vector ``J_P^T n_P`` of a unit force (or the displacement) at ``point``."""
    i = model.gear_names.index(point.gear)
    body = model.bodies[i]
    phi = model.orientations[i]
    u_body = np.array([point.radius * math.cos(point.angle), point.radius * math.sin(point.angle),
                       point.z])
    u = rotation_z(phi) @ u_body
    S = global_shape(body, u[None, :], phi)[0]
    J = point_jacobian(u, S)
    beta = point.angle + phi
    n = {"z": np.array([0.0, 0.0, 1.0]), "x": np.array([1.0, 0.0, 0.0]),
         "y": np.array([0.0, 1.0, 0.0]),
         "r": np.array([math.cos(beta), math.sin(beta), 0.0]),
         "t": np.array([-math.sin(beta), math.cos(beta), 0.0])}[point.direction]
    vec = np.zeros(model.n_dof)
    vec[model.gear_dofs(i)] = n @ J
    return vec


@dataclass
class FRFResult:
    """Receptance between two points over frequency, with derived accelerance and mobility."""
    frequency_hz: np.ndarray
    receptance: np.ndarray        # complex, m/N
    response: GearPoint
    load: GearPoint
    method: str
    damping_ratio: float

    @property
    def omega(self) -> np.ndarray:
        return 2.0 * np.pi * self.frequency_hz

    @property
    def accelerance(self) -> np.ndarray:
        """``-w^2 H`` [(m/s^2)/N]."""
        return -(self.omega**2) * self.receptance

    @property
    def mobility(self) -> np.ndarray:
        """``i w H`` [(m/s)/N]."""
        return 1j * self.omega * self.receptance

    def to_csv(self, path: str) -> None:
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["frequency_hz", "receptance_re_m_per_N", "receptance_im_m_per_N",
                        "receptance_abs_m_per_N", "accelerance_abs_m_per_s2_per_N", "phase_deg"])
            for f, h, a in zip(self.frequency_hz, self.receptance, self.accelerance):
                w.writerow([f"{f:.6g}", f"{h.real:.9e}", f"{h.imag:.9e}", f"{abs(h):.9e}",
                            f"{abs(a):.9e}", f"{math.degrees(np.angle(h)):.4f}"])

    def plot(self, path: str, measured: tuple | None = None, quantity: str = "accelerance"):
        """Log-scale magnitude against frequency (as the paper's Figs 13–20)."""
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        values = {"accelerance": (self.accelerance, "accelerance |A| [(m/s²)/N]"),
                  "compliance": (self.receptance, "compliance |H| [m/N]")}[quantity]
        fig, ax = plt.subplots(figsize=(7, 4))
        ax.semilogy(self.frequency_hz, np.abs(values[0]), label=f"gearsim ({self.method})")
        if measured is not None:
            ax.semilogy(measured[0], measured[1], "--", label="measured")
        ax.set_xlabel("frequency [Hz]")
        ax.set_ylabel(values[1])
        kind = "driving point" if self.response == self.load else "cross point"
        ax.set_title(f"{kind}: {self.response.describe()} / {self.load.describe()}", fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
        fig.tight_layout()
        fig.savefig(path, dpi=120)
        plt.close(fig)


def run_frf(model, response: GearPoint, load: GearPoint, frequency_hz, damping_ratio: float = 0.02,
            method: str = "modal", include_mesh_damping: bool = False) -> FRFResult:
    """Receptance between ``load`` and ``response`` points of an LTI model.

    Parameters
    ----------
    method : "modal" or "direct"
        Modal superposition with ratio ``damping_ratio`` on every elastic mode (eqs. 46–47), or a
        direct solve with the equivalent modal damping matrix (plus the mesh damping ``C_m`` of
        eq. 35 if ``include_mesh_damping``).
    """
    f = np.asarray(frequency_hz, float)
    if np.any(f <= 0) or not np.all(np.isfinite(f)):
        raise CaseError("FRF frequencies must be positive and finite")
    b = point_vector(model, response)
    q = point_vector(model, load)
    from gearsim.analyses.modal import lti_modes
    modes = lti_modes(model)
    free = model.free_dofs
    w = 2 * np.pi * f
    if method == "modal":
        if include_mesh_damping:
            raise CaseError("mesh damping is not proportional to the modes: use method = direct")
        H = modal_receptance(w, modes.omega, modes.shapes, damping_ratio, b, q)
    elif method == "direct":
        ix = np.ix_(free, free)
        C = modal_damping_matrix(model.M[ix], modes.omega, modes.shapes[free], damping_ratio)
        if include_mesh_damping:
            C = C + model.C_m[ix]
        H = direct_receptance(w, model.stiffness()[ix], model.M[ix], C, b[free], q[free])
    else:
        raise CaseError(f"method = {method} must be modal or direct")
    return FRFResult(f, H, response, load, method, damping_ratio)


def read_measured(path: str) -> tuple[np.ndarray, np.ndarray]:
    """A measured FRF from CSV: a ``frequency_hz`` column and a magnitude column (the second
    column, or one named ``accelerance``/``magnitude``)."""
    try:
        with open(path, newline="") as fh:
            rows = list(csv.reader(fh))
    except OSError as exc:
        raise CaseError(f"--measured {path} cannot be read: {exc.strerror}") from None
    if len(rows) < 3:
        raise CaseError(f"--measured {path}: needs a header and at least two rows")
    header = [h.strip().lower() for h in rows[0]]
    if "frequency_hz" not in header:
        raise CaseError(f"--measured {path}: no frequency_hz column (columns: {', '.join(header)})")
    fi = header.index("frequency_hz")
    mi = next((header.index(n) for n in ("accelerance", "magnitude") if n in header),
              1 if fi == 0 else 0)
    try:
        data = np.array([[float(r[fi]), float(r[mi])] for r in rows[1:] if r])
    except (ValueError, IndexError):
        raise CaseError(f"--measured {path}: every row needs numbers in columns "
                        f"{header[fi]} and {header[mi]}") from None
    return data[:, 0], data[:, 1]
