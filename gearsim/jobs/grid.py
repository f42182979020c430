"""Sweep spaces: named axes with values (and units) and their Cartesian product.

A :class:`Grid` of axes ``a`` (n_a values) and ``b`` (n_b values) has ``n_a * n_b`` points,
numbered in C order (the last axis varies fastest); point ``i`` is the dict
``{"a": a[i // n_b], "b": b[i % n_b]}``. Its dataset has the axes as dimensions, in order.
A plain list of dicts is also a sweep space (:func:`as_space`); its dataset has one dimension,
``point``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gearsim.case.units import split_range
from gearsim.errors import CaseError

#: Most points a sweep axis may have.
MAX_AXIS_POINTS = 100_000


@dataclass(frozen=True)
class Axis:
    """One sweep parameter.

    Attributes
    ----------
    name : str
        Dimension name in the dataset (for a case study, the field path).
    values : tuple of float
        The values, in ``unit``.
    unit : str
        Unit of ``values`` as written by the user ("" for plain numbers).
    """
    name: str
    values: tuple
    unit: str = ""

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name or self.name == "point":
            raise ValueError(f"axis name {self.name!r} must be a non-empty text other than 'point'")
        vals = tuple(float(v) for v in self.values)
        if not vals:
            raise ValueError(f"axis {self.name} has no values")
        if not all(math.isfinite(v) for v in vals):
            raise ValueError(f"axis {self.name} has values that are not finite")
        if len(set(vals)) != len(vals):
            raise ValueError(f"axis {self.name} repeats a value")
        object.__setattr__(self, "values", vals)

    def to_dict(self) -> dict:
        """JSON-able form (for the stored sweep definition)."""
        return {"name": self.name, "values": list(self.values), "unit": self.unit}

    def describe(self) -> str:
        """``name = first:last:n unit`` for messages."""
        v = self.values
        return f"{self.name} = {v[0]!r}:{v[-1]!r}:{len(v)}{(' ' + self.unit) if self.unit else ''}"


@dataclass(frozen=True)
class Grid:
    """The Cartesian product of :class:`Axis` objects (C order: the last varies fastest)."""
    axes: tuple

    def __post_init__(self):
        axes = tuple(self.axes)
        if not axes:
            raise ValueError("a grid needs at least one axis")
        names = [a.name for a in axes]
        if len(set(names)) != len(names):
            raise ValueError(f"grid axes repeat a name: {names}")
        object.__setattr__(self, "axes", axes)

    @property
    def names(self) -> tuple:
        """Axis names, in order (the dataset's sweep dimensions)."""
        return tuple(a.name for a in self.axes)

    @property
    def shape(self) -> tuple:
        """Number of values of each axis."""
        return tuple(len(a.values) for a in self.axes)

    def __len__(self) -> int:
        return int(np.prod(self.shape))

    def point(self, index: int) -> dict:
        """Point ``index`` as ``{axis name: value}``."""
        idx = np.unravel_index(index, self.shape)
        return {a.name: a.values[int(i)] for a, i in zip(self.axes, idx)}

    def points(self) -> list:
        """Every point, in index order."""
        return [self.point(i) for i in range(len(self))]

    def to_dict(self) -> dict:
        """JSON-able form (for the stored sweep definition)."""
        return {"kind": "grid", "axes": [a.to_dict() for a in self.axes]}

    def describe(self) -> str:
        """One line for messages."""
        return "; ".join(a.describe() for a in self.axes)


@dataclass(frozen=True)
class PointList:
    """An explicit list of points (dicts of numbers or text with the same keys)."""
    items: tuple

    def __post_init__(self):
        items = tuple(dict(p) for p in self.items)
        if not items:
            raise ValueError("a sweep needs at least one point")
        keys = list(items[0])
        for i, p in enumerate(items):
            if list(p) != keys:
                raise ValueError(f"point {i} has parameters {list(p)}; point 0 has {keys}")
            for k, v in p.items():
                if isinstance(v, bool) or not isinstance(v, (int, float, str)):
                    raise ValueError(f"point {i}: {k} = {v!r} must be a number or text")
        object.__setattr__(self, "items", items)

    @property
    def names(self) -> tuple:
        """Parameter names (coordinates along the ``point`` dimension)."""
        return tuple(self.items[0])

    @property
    def shape(self) -> tuple:
        """``(number of points,)``."""
        return (len(self.items),)

    def __len__(self) -> int:
        return len(self.items)

    def point(self, index: int) -> dict:
        """Point ``index`` (a copy)."""
        return dict(self.items[index])

    def points(self) -> list:
        """Every point, in index order."""
        return [dict(p) for p in self.items]

    def to_dict(self) -> dict:
        """JSON-able form (for the stored sweep definition)."""
        return {"kind": "points", "points": [dict(p) for p in self.items]}

    def describe(self) -> str:
        """One line for messages."""
        return f"{len(self.items)} listed points of {', '.join(self.names)}"


def as_space(space):
    """A :class:`Grid` or :class:`PointList` from a grid, a list of axes or a list of dicts."""
    if isinstance(space, (Grid, PointList)):
        return space
    if isinstance(space, Axis):
        return Grid((space,))
    space = list(space)
    if space and all(isinstance(a, Axis) for a in space):
        return Grid(tuple(space))
    return PointList(tuple(space))


def space_from_dict(data: dict):
    """Inverse of ``to_dict`` (for a stored sweep definition)."""
    if data.get("kind") == "grid":
        return Grid(tuple(Axis(a["name"], tuple(a["values"]), a.get("unit", ""))
                          for a in data["axes"]))
    return PointList(tuple(data["points"]))


def parse_axis(text: str, option: str = "vary", *, n_default: int | None = None) -> tuple:
    """Read ``NAME=START:STOP:N[unit]`` or ``NAME=V1,V2,...[unit]`` (a case-field axis).

    ``START:STOP:N`` gives ``N`` evenly spaced values from START to STOP, both included
    (``START:STOP`` gives ``n_default`` when that is set). A unit may follow the last number
    (``0.5:2.0:16GN/m^2``) or every number; it must be the same on all of them. The text after
    ``=`` is read by :func:`gearsim.case.units.split_range`, the one range reader.

    Parameters
    ----------
    text : str
    option : str
        The argument's name, used in messages (``"vary"``).
    n_default : int, optional

    Returns
    -------
    name : str
    values : ndarray
        In ``unit``.
    unit : str
        "" when none is given.

    Raises
    ------
    CaseError
        Naming the argument, the text and what is allowed.
    """
    hint = "write NAME=START:STOP:N[unit] (e.g. meshes[0].stiffness_per_length=0.5:2.0:16GN/m^2) " \
           "or NAME=V1,V2,...[unit]"
    label = f"{option} {text}"
    if "=" not in text:
        raise CaseError(f"{label}: no '='; {hint}")
    name, spec = (s.strip() for s in text.split("=", 1))
    if not name:
        raise CaseError(f"{label}: no field name before '='; {hint}")
    parts = split_range(spec, label, n_default=n_default, max_points=MAX_AXIS_POINTS, hint=hint)
    if parts.spaced and parts.count > 1 and parts.numbers[0] == parts.numbers[1]:
        raise CaseError(f"{label}: START and STOP are equal; N must then be 1")
    values = parts.values()
    if not parts.spaced and len(set(values.tolist())) != len(values):
        raise CaseError(f"{label}: a value is listed twice")
    if not np.all(np.isfinite(values)):
        raise CaseError(f"{label}: values must be finite")
    return name, values, parts.unit
