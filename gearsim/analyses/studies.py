"""Parameter studies on the LTI model: mesh orientation (§9, Figs 21–22) and Ritz convergence."""

from __future__ import annotations

import warnings
from dataclasses import dataclass, replace

import numpy as np

from gearsim.elements.layout import speed_ratios
from gearsim.assembly.lti import build_lti_model
from gearsim.analyses.modal import lti_modes


@dataclass
class OrientationStudy:
    """Natural frequencies (n_angles, n_modes) [Hz] against the mesh position theta* [rad]
    (the rotation of gear 0; the others turn with their speed ratios)."""
    theta: np.ndarray
    frequencies_hz: np.ndarray
    gear_names: list

    def spread_hz(self) -> np.ndarray:
        """Max minus min of each mode's frequency over theta*."""
        return self.frequencies_hz.max(axis=0) - self.frequencies_hz.min(axis=0)

    def to_dict(self) -> dict:
        return {"orientation_deg": np.degrees(self.theta).tolist(),
                "frequencies_hz": self.frequencies_hz.tolist(),
                "spread_hz": self.spread_hz().tolist()}

    def plot(self, path: str) -> None:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(figsize=(7, 4.5))
        for k in range(self.frequencies_hz.shape[1]):
            ax.plot(np.degrees(self.theta), self.frequencies_hz[:, k], ".-", lw=1)
        ax.set_xlabel("mesh position θ* [deg] (rotation of %s)" % self.gear_names[0])
        ax.set_ylabel("natural frequency [Hz]")
        ax.set_title("LTI frequencies against mesh orientation")
        ax.grid(alpha=0.3)
        fig.tight_layout()
        fig.savefig(path, dpi=120)
        plt.close(fig)


def orientation_study(model, theta, n_modes: int | None = None) -> OrientationStudy:
    """Modes of ``model`` with the bodies turned to mesh position ``theta`` (array, rad).

    Body-fixed shapes (holes, FE modes) meet the stationary meshes at other points as the
    gears turn (§9); for axisymmetric bodies nothing changes.
    """
    for g, body in zip(model.case.gears, model.bodies):
        n_c = getattr(body, "n_circumferential", None)
        if n_c is not None and n_c % 2 == 0:
            warnings.warn(f"gears {g.name}: n_circumferential = {n_c} leaves the top harmonic "
                          f"without its partner (eq. 20b order), so the basis is not "
                          f"rotation-invariant and theta* moves even an axisymmetric gear's "
                          f"modes; use an odd n_circumferential ({n_c + 1}) for orientation "
                          f"studies", stacklevel=2)
    ratios = speed_ratios(model.case)
    theta = np.asarray(theta, float)
    rows = []
    for th in theta:
        m = model.with_orientation(ratios * th)
        modes = lti_modes(m, n_modes)
        rows.append(modes.frequencies_hz)
    return OrientationStudy(theta, np.array(rows), model.gear_names)


@dataclass
class ConvergenceStudy:
    """Frequencies [Hz] for each Ritz basis size (n_radial, n_circumferential)."""
    bases: list
    n_dof: list
    frequencies_hz: np.ndarray

    def table(self) -> str:
        n = self.frequencies_hz.shape[1]
        head = f"{'Nr':>3} {'Nθ':>3} {'dof':>5} " + " ".join(f"{'f' + str(k + 1):>8}" for k in range(n))
        lines = [head, "-" * len(head)]
        ref = self.frequencies_hz[-1]
        for (nr, nt), nd, f in zip(self.bases, self.n_dof, self.frequencies_hz):
            lines.append(f"{nr:>3} {nt:>3} {nd:>5} " + " ".join(f"{x:8.1f}" for x in f))
        lines.append("change from the largest basis, % : ")
        for (nr, nt), f in zip(self.bases, self.frequencies_hz):
            with np.errstate(invalid="ignore", divide="ignore"):
                err = np.where(ref > 0, 100 * (f - ref) / ref, 0.0)
            lines.append(f"{nr:>3} {nt:>3}       " + " ".join(f"{x:8.2f}" for x in err))
        return "\n".join(lines)

    def to_dict(self) -> dict:
        return {"bases": [list(b) for b in self.bases], "dof": self.n_dof,
                "frequencies_hz": self.frequencies_hz.tolist()}


def convergence_study(case, bases, n_modes: int = 12) -> ConvergenceStudy:
    """Rebuild ``case`` with every plate body at each (n_radial, n_circumferential)."""
    rows, dofs = [], []
    for nr, nt in bases:
        gears = tuple(replace(g, body=replace(g.body, n_radial=nr, n_circumferential=nt))
                      if g.body.model == "plate" else g for g in case.gears)
        model = build_lti_model(replace(case, gears=gears))
        modes = lti_modes(model, n_modes)
        rows.append(modes.frequencies_hz)
        dofs.append(model.n_dof)
    return ConvergenceStudy(list(bases), dofs, np.array(rows))
