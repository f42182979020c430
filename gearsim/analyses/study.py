"""The case-parameter modal study (``gearsim study``): LTI natural frequencies over one or two
fields of a case.

Each point edits a copy of the case's parsed TOML at the swept field paths
(:mod:`gearsim.case.fields`), renders it back to TOML (:mod:`gearsim.case.tomlwrite`),
validates it with :func:`gearsim.case.loader.loads_case`, builds the model and returns the
lowest ``n_modes`` natural frequencies (eq. 45) with each mode's share of strain energy in the
meshes. Quantities stay strings with units (``"0.6 GN/m^2"``): the unit of the ``--vary``
values, or the one the case file uses for that field.
"""

from __future__ import annotations

import re
import tomllib
from dataclasses import dataclass

import numpy as np

from gearsim.errors import CaseError
from gearsim.case.fields import MISSING, get_field, set_fields
from gearsim.jobs.grid import Axis, Grid, parse_axis
from gearsim.case.tomlwrite import dumps

_QUANTITY = re.compile(r"^\s*[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?\s*(.*?)\s*$")


@dataclass(frozen=True)
class StudyField:
    """A swept case field: its path, the unit its values carry, and how it is written.

    ``kind`` is ``"quantity"`` (a string ``"<value> <unit>"``), ``"integer"`` or ``"number"``.
    """
    path: str
    unit: str
    kind: str

    def toml_value(self, value: float):
        """The TOML value for ``value`` (in :attr:`unit`)."""
        if self.kind == "quantity":
            return f"{float(value)!r} {self.unit}".strip()
        if self.kind == "integer":
            return int(round(value))
        return float(value)


def study_grid(raw: dict, specs: list, option: str = "--vary") -> tuple:
    """The grid and fields of ``--vary PATH=START:STOP:N[unit]`` options on a parsed case.

    Returns
    -------
    grid : Grid
        One axis per option, named by the field path, values in the field's unit.
    fields : tuple of StudyField

    Raises
    ------
    CaseError
        For a path that does not lead to a number or quantity of the case, or values that do
        not fit it (a unit on a plain number, fractions for a whole number).
    """
    axes, fields = [], []
    for spec in specs:
        path, values, unit = parse_axis(spec, option)
        if path in [f.path for f in fields]:
            raise CaseError(f"{option} {spec}: {path} is varied twice")
        current = get_field(raw, path, option)
        shown = f"{option} {spec}: {path} = {current!r}"
        if isinstance(current, (dict, list)):
            raise CaseError(f"{option} {spec}: {path} is a {'table' if isinstance(current, dict) else 'list'}"
                            f"; address one number or quantity inside it")
        if isinstance(current, bool):
            raise CaseError(f"{shown} is true/false; only numbers and quantities can be varied")
        integral = bool(np.all(values == np.round(values)))
        if isinstance(current, str):
            m = _QUANTITY.match(current)
            if m is None:
                raise CaseError(f"{shown} is text, not a quantity; only numbers and quantities "
                                f"can be varied")
            unit = unit or m.group(1)
            kind = "quantity"
        elif isinstance(current, (int, float)):
            if unit:
                raise CaseError(f"{shown} is a plain number in the case; give the values without "
                                f"a unit")
            if isinstance(current, int) and not integral:
                raise CaseError(f"{shown} is a whole number; the values {_short(values)} are not")
            kind = "integer" if isinstance(current, int) else "number"
        elif current is MISSING:
            kind = "quantity" if unit else ("integer" if integral else "number")
        else:
            raise CaseError(f"{shown} cannot be varied (a {type(current).__name__})")
        axes.append(Axis(path, tuple(values), unit))
        fields.append(StudyField(path, unit, kind))
    if not axes:
        raise CaseError(f"give at least one {option} PATH=START:STOP:N[unit]")
    return Grid(tuple(axes)), tuple(fields)


def _short(values) -> str:
    v = [f"{x:g}" for x in values]
    return ", ".join(v if len(v) <= 4 else v[:3] + ["..."])


@dataclass(frozen=True)
class ModalStudyPoint:
    """Point function of the modal study (picklable: plain fields only).

    Parameters
    ----------
    case_text : str
        The case TOML as read from its file.
    source : str or None
        The case file path (relative paths in the case are taken from its folder).
    fields : tuple of StudyField
        The swept fields; a point is ``{field.path: value}``.
    n_modes : int
        Frequencies kept per point (NaN beyond the model's degrees of freedom).
    rigid : bool
        Treat every gear body as rigid.
    """
    case_text: str
    source: str | None
    fields: tuple
    n_modes: int = 10
    rigid: bool = False

    dims = {"frequency_hz": ("mode",), "mesh_energy": ("mode",)}
    var_attrs = {"frequency_hz": {"units": "Hz", "long_name": "natural frequency (LTI, eq. 45)"},
                 "mesh_energy": {"units": "1", "long_name": "share of strain energy in meshes"},
                 "n_dof": {"units": "1", "long_name": "degrees of freedom of the model"}}

    @property
    def coords(self) -> dict:
        """Coordinates of the output dimension: ``mode`` = 1..n_modes."""
        return {"mode": np.arange(1, self.n_modes + 1)}

    @property
    def sweep_id(self) -> str:
        """What this point function computes, checked on resume (the case is hashed apart)."""
        fields = ", ".join(f"{f.path}[{f.kind} {f.unit}]".replace(" ]", "]") for f in self.fields)
        return (f"gearsim.analyses.study.ModalStudyPoint(n_modes={self.n_modes}, "
                f"rigid={self.rigid}, fields=({fields}))")

    def case_text_for(self, point: dict) -> str:
        """The TOML text of the case at ``point``."""
        raw = tomllib.loads(self.case_text)
        edits = {}
        for f in self.fields:
            if f.path not in point:
                raise KeyError(f"point {point} has no value for {f.path}")
            edits[f.path] = f.toml_value(point[f.path])
        return dumps(set_fields(raw, edits))

    def case_for(self, point: dict):
        """The validated case at ``point`` (raises :class:`CaseError`)."""
        from gearsim.case.loader import loads_case
        case = loads_case(self.case_text_for(point), source=self.source)
        if self.rigid:
            from gearsim.case.spec import with_rigid_bodies
            case = with_rigid_bodies(case)
        return case

    def __call__(self, point: dict) -> dict:
        from gearsim.assembly.lti import build_lti_model
        from solvers.eigen import undamped_modes
        model = build_lti_model(self.case_for(point))
        modes = undamped_modes(model.stiffness(), model.M, self.n_modes)
        k = len(modes.omega)
        freq = np.full(self.n_modes, np.nan)
        freq[:k] = modes.frequencies_hz
        # mass-normalized shapes: phi' K phi = omega^2, so the mesh share is phi' K_m phi / w^2
        km = np.einsum("ik,ij,jk->k", modes.shapes, model.K_m, modes.shapes)
        share = np.full(self.n_modes, np.nan)
        with np.errstate(divide="ignore", invalid="ignore"):
            share[:k] = np.where(modes.omega > 0, km / modes.omega**2, 0.0)
        return {"frequency_hz": freq, "mesh_energy": share, "n_dof": model.n_dof}
