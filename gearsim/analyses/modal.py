"""LTI modal analysis (paper eq. 45): natural frequencies, mode shapes and what each mode is.

Each mode gets a label from where its kinetic energy sits (per coordinate,
``e_i = phi_i (M phi)_i``, which sums to 1 for a mass-normalized mode) grouped as lateral
(Rx, Ry), axial (Rz), rocking (thx, thy), torsion (thz) and flexible (q_f), and from the share of
its strain energy stored in the meshes. Rigid-body modes are reported as 0 Hz.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field

import numpy as np

from solvers.eigen import undamped_modes

GROUPS = {0: "lateral", 1: "lateral", 2: "axial", 3: "rocking", 4: "rocking", 5: "torsion"}
#: A mode whose meshes hold more than this share of the strain energy is called a mesh mode.
MESH_ENERGY_SHARE = 0.25
#: Motion types holding at least this kinetic-energy share are all named (coupled modes).
COUPLED_SHARE = 0.3


@dataclass
class ModalResult:
    """Natural frequencies [Hz], mass-normalized shapes and labels of a model.

    ``reference`` (if the case names one) holds the matched published values per mode.
    """
    frequencies_hz: np.ndarray
    shapes: np.ndarray
    labels: list
    energy: list = field(default_factory=list)
    reference: dict | None = None
    dof_names: list = field(default_factory=list)

    def to_dict(self) -> dict:
        out = {"frequencies_hz": [float(f) for f in self.frequencies_hz],
               "labels": list(self.labels),
               "energy_shares": self.energy}
        if self.reference:
            out["reference"] = self.reference
        return out

    def table(self) -> str:
        """Plain-text table: mode, frequency, label (and reference, error %)."""
        ref = self.reference
        head = f"{'mode':>4} {'f [Hz]':>10}  {'label':<34}"
        if ref:
            head += f" {'ref [Hz]':>9} {'err %':>7}"
            for c in ref["columns"]:
                head += f"  {c}"
        lines = [head, "-" * len(head)]
        for k, (f, lab) in enumerate(zip(self.frequencies_hz, self.labels)):
            row = f"{k + 1:>4} {f:>10.1f}  {lab:<34}"
            if ref:
                r = ref["values"][k]
                err = ref["error_pct"][k]
                row += f" {r:>9.0f}" if r is not None else f" {'':>9}"
                row += f" {err:>7.2f}" if err is not None else f" {'':>7}"
                for c in ref["columns"]:
                    v = ref["extra"][c][k]
                    row += f"  {v if v is not None else ''}"
            lines.append(row)
        if ref:
            lines.append(f"reference: {ref['label']} ({ref['match']} match); "
                         f"rms error {ref['rms_error_pct']:.2f} %, max {ref['max_error_pct']:.2f} %")
        return "\n".join(lines)


def energy_shares(model, phi: np.ndarray, omega: float, K: np.ndarray | None = None) -> dict:
    """Kinetic-energy shares by motion type and per gear, and the mesh strain-energy share
    (``K``: the total stiffness, if already at hand)."""
    Mphi = model.M @ phi
    e = phi * Mphi
    shares = {"lateral": 0.0, "axial": 0.0, "rocking": 0.0, "torsion": 0.0, "flexible": 0.0}
    per_gear = []
    for i in range(len(model.bodies)):
        dofs = model.gear_dofs(i)
        eg = e[dofs]
        for k in range(6):
            shares[GROUPS[k]] += eg[k]
        shares["flexible"] += eg[6:].sum()
        per_gear.append(float(eg.sum()))
    total = sum(shares.values())
    if abs(total) > 0:
        shares = {k: float(v / total) for k, v in shares.items()}
    strain = float(phi @ (model.stiffness() if K is None else K) @ phi)
    mesh = float(phi @ model.K_m @ phi) / strain if omega > 0 and strain > 0 else 0.0
    return {"motion": shares, "gears": per_gear, "mesh_strain": mesh}


def label_mode(model, phi: np.ndarray, omega: float, info: dict) -> str:
    """Dominant-motion label of a mode, e.g. ``"torsion/mesh"`` or ``"plate (0,2) gear1"``."""
    shares = info["motion"]
    names = model.gear_names
    gear_share = np.array(info["gears"])
    main_gears = [names[i] for i in np.argsort(-gear_share) if gear_share[i] > 0.2 * gear_share.max()]
    where = " " + "+".join(main_gears[:2]) if len(main_gears) <= 2 else ""
    if omega == 0.0:
        kind = max(shares, key=shares.get)
        return "rigid-body rotation" if kind in ("torsion", "rocking") else f"rigid-body {kind}"
    kind = max(shares, key=shares.get)
    if kind == "flexible":
        i = int(np.argmax(gear_share))
        body = model.bodies[i]
        qf = phi[model.gear_dofs(i)][6:]
        text = ""
        if hasattr(body, "mode_label"):
            lab = body.mode_label(qf)
            if hasattr(lab, "m") and hasattr(lab, "n"):      # plate: (nodal circles, diameters)
                text = f"plate ({lab.m},{lab.n})"
            else:                                             # ring, FE mode: their own text
                text = str(lab)
        return f"{text or type(body).__name__} {names[i]}"
    strong = [k for k in sorted(shares, key=shares.get, reverse=True)
              if k != "flexible" and shares[k] >= COUPLED_SHARE][:2] or [kind]
    if len(strong) == 1:
        base = {"lateral": "lateral bending", "rocking": "rocking", "axial": "axial",
                "torsion": "torsion"}[strong[0]]
    else:
        base = "+".join(strong)
    if info["mesh_strain"] > MESH_ENERGY_SHARE:
        base = f"{base}/mesh"
    return base + where


def lti_modes(model, n_modes: int | None = None):
    """Undamped modes of eq. 45 on the free coordinates (rigidly held ones removed), with the
    shapes expanded back to all coordinates (zeros on the held ones)."""
    free = model.free_dofs
    K, M = model.stiffness(), model.M
    if len(free) == model.n_dof:
        return undamped_modes(K, M, n_modes)
    modes = undamped_modes(K[np.ix_(free, free)], M[np.ix_(free, free)], n_modes)
    shapes = np.zeros((model.n_dof, modes.shapes.shape[1]))
    shapes[free] = modes.shapes
    modes.shapes = shapes
    return modes


def run_modal(model, n_modes: int | None = None) -> ModalResult:
    """Natural frequencies and labelled modes of the LTI model (eq. 45).

    Parameters
    ----------
    model : gearsim.assembly.lti.LTIModel
    n_modes : int, optional
        Number of lowest modes to keep (all by default).
    """
    modes = lti_modes(model, n_modes)
    labels, energy = [], []
    K = model.stiffness()
    for k in range(modes.shapes.shape[1]):
        info = energy_shares(model, modes.shapes[:, k], modes.omega[k], K)
        labels.append(label_mode(model, modes.shapes[:, k], modes.omega[k], info))
        energy.append(info)
    result = ModalResult(modes.frequencies_hz, modes.shapes, labels, energy,
                         dof_names=list(model.dof_names))
    if model.case.reference is not None:
        result.reference = compare_reference(result.frequencies_hz, model.case.reference)
    return result


def read_reference(ref) -> dict:
    """Columns of a reference CSV as lists (numbers where they parse)."""
    with open(ref.path, newline="") as fh:
        rows = list(csv.DictReader(fh))

    def num(v):
        try:
            return float(v)
        except (TypeError, ValueError):
            return None
    values = [num(r[ref.column]) for r in rows]
    extra = {c: [r.get(c) or None for r in rows] for c in ref.columns}
    return {"values": values, "extra": extra}


def compare_reference(freqs: np.ndarray, ref) -> dict:
    """Match computed frequencies to a published column.

    ``order`` pairs mode k with row k. ``nearest`` pairs them one to one minimising the total
    relative distance (Hungarian assignment), for models that hold only some of the
    published modes (rigid gears, say).
    """
    data = read_reference(ref)
    rvals = data["values"]
    n = len(freqs)
    matched: list = [None] * n
    rows: list = [None] * n
    if ref.match == "order":
        for k in range(min(n, len(rvals))):
            matched[k], rows[k] = rvals[k], k
    else:
        from scipy.optimize import linear_sum_assignment
        idx = [i for i, v in enumerate(rvals) if v is not None]
        cost = np.array([[abs(np.log((f + 1.0) / (rvals[i] + 1.0))) for i in idx] for f in freqs])
        if cost.size:
            a, b = linear_sum_assignment(cost)
            for k, j in zip(a, b):
                if cost[k, j] < np.log(1.15):
                    matched[k], rows[k] = rvals[idx[j]], idx[j]
    errors = [None if (r is None or r == 0) else 100.0 * (f - r) / r for f, r in zip(freqs, matched)]
    errs = np.array([e for e in errors if e is not None])
    extra = {c: [data["extra"][c][r] if r is not None else None for r in rows] for c in ref.columns}
    return {"label": ref.label, "column": ref.column, "match": ref.match, "values": matched,
            "rows": rows, "error_pct": errors, "columns": list(ref.columns), "extra": extra,
            "rms_error_pct": float(np.sqrt(np.mean(errs**2))) if errs.size else 0.0,
            "max_error_pct": float(np.max(np.abs(errs))) if errs.size else 0.0}
