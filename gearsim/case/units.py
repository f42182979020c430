"""Quantities with units at the boundary (pint); SI floats inside.

Case files and the command line accept strings such as ``"89.4 mm"``, ``"201 GPa"``,
``"1.0 GN/m^2"``, ``"20 deg"``, ``"3000 rpm"`` or ``"100Nm"``. :func:`to_si` turns one into a
float in the SI unit of the expected dimension, or raises :class:`ValueError` with a message
saying what was expected.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pint

ureg = pint.UnitRegistry(autoconvert_offset_to_baseunit=True)
ureg.define("Nm = newton * meter")
ureg.define("Nmm = newton * millimeter")

#: SI unit used inside gearsim for each kind of quantity, with an example for messages.
KINDS = {
    "length": ("m", "89.4 mm"),
    "angle": ("rad", "20 deg"),
    "mass": ("kg", "1.2 kg"),
    "density": ("kg/m^3", "7800 kg/m^3"),
    "pressure": ("Pa", "201 GPa"),
    "stiffness": ("N/m", "9.43e6 N/m"),
    "stiffness_per_length": ("N/m^2", "1.0 GN/m^2"),
    "rotational_stiffness": ("N*m/rad", "9.43e4 N*m/rad"),
    "rotational_stiffness_per_length": ("N/rad", "1e6 N*m/rad/m"),
    "torque": ("N*m", "100 N*m"),
    "speed": ("rad/s", "3000 rpm"),
    "frequency": ("Hz", "500 Hz"),
    "time": ("s", "2 s"),
    "damping_time": ("s", "1e-5 s"),
    "inertia": ("kg*m^2", "0.01 kg*m^2"),
}

_NUM_UNIT = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*([A-Za-z].*)?$")


def parse_quantity(value) -> pint.Quantity:
    """Parse a string like ``"89.4 mm"`` (or a bare number) into a pint quantity."""
    if isinstance(value, bool):
        raise ValueError("a boolean is not a quantity")
    if isinstance(value, (int, float)):
        return ureg.Quantity(float(value), "")
    if not isinstance(value, str):
        raise ValueError(f"expected a string with units, got {type(value).__name__}")
    text = value.strip()
    if not text:
        raise ValueError("empty string")
    m = _NUM_UNIT.match(text)
    try:
        if m and m.group(2):
            return ureg.Quantity(float(m.group(1)), m.group(2).strip())
        return ureg.Quantity(text)
    except Exception as exc:  # pint raises many kinds; report one line
        raise ValueError(f"cannot read a quantity from {value!r} ({type(exc).__name__})") from None


def to_si(value, kind: str) -> float:
    """Convert ``value`` (string with units, or number for dimensionless kinds) to SI.

    Parameters
    ----------
    value : str or float
        E.g. ``"89.4 mm"``. A bare number is accepted only for ``kind="dimensionless"``
        and, for angles, is read as radians.
    kind : str
        One of :data:`KINDS` or ``"dimensionless"``.

    Returns
    -------
    float in the SI unit of ``kind``.
    """
    if kind == "dimensionless":
        if isinstance(value, bool) or not isinstance(value, (int, float, str)):
            raise ValueError("expected a number")
        q = parse_quantity(value)
        if not q.dimensionless:
            raise ValueError("expected a plain number")
        out = float(q.to("").magnitude)
    else:
        unit, example = KINDS[kind]
        if isinstance(value, (int, float)) and not isinstance(value, bool) and kind != "angle":
            raise ValueError(f"needs a unit, e.g. \"{example}\"")
        q = parse_quantity(value)
        if kind == "angle" and q.dimensionless and q.units == ureg.dimensionless:
            out = float(q.magnitude)
        else:
            try:
                out = float(q.to(unit).magnitude)
            except pint.DimensionalityError:
                raise ValueError(f"has the wrong unit for a {kind.replace('_', ' ')} "
                                 f"(e.g. \"{example}\")") from None
    if not math.isfinite(out):
        raise ValueError("must be finite")
    return out


def format_si(value: float, kind: str, unit: str | None = None, digits: int = 4) -> str:
    """Format an SI value for messages, in ``unit`` (default: a readable unit for ``kind``)."""
    readable = {"length": "mm", "angle": "deg", "speed": "rpm", "pressure": "GPa"}
    if kind == "dimensionless":
        return f"{value:.{digits}g}"
    si_unit = KINDS[kind][0]
    unit = unit or readable.get(kind, si_unit)
    q = ureg.Quantity(value, si_unit).to(unit)
    return f"{q.magnitude:.{digits}g} {unit}"


# ----------------------------------------------------------------- API argument convention
def as_si(value, kind: str, name: str, *, positive: bool = False, nonnegative: bool = False):
    """One argument of the Python API or the CLI in SI: a pint string (``"3000 rpm"``), a pint
    quantity, or an SI float. ``None`` stays ``None``.

    Parameters
    ----------
    value : str, pint.Quantity, float or None
    kind : str
        One of :data:`KINDS` or ``"dimensionless"``.
    name : str
        The argument's name, used in the message.
    positive, nonnegative : bool
        Also require ``> 0`` / ``>= 0``.

    Raises
    ------
    gearsim.errors.CaseError
        One line naming the argument, the value and what is allowed.
    """
    from gearsim.errors import CaseError
    if value is None:
        return None
    try:
        if isinstance(value, pint.Quantity):
            if kind == "dimensionless":
                out = float(value.to("").magnitude)
            else:
                out = float(value.to(KINDS[kind][0]).magnitude)
        elif isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool):
            out = float(value)   # an SI float
        else:
            out = to_si(value, kind)
    except pint.DimensionalityError:
        raise CaseError(f"{name} = {value}: has the wrong unit for a {kind.replace('_', ' ')} "
                        f"(e.g. \"{KINDS[kind][1]}\")") from None
    except ValueError as exc:
        raise CaseError(f"{name} = {value!r} {exc}") from None
    if not math.isfinite(out):
        raise CaseError(f"{name} = {value!r}: must be finite")
    if positive and not out > 0:
        raise CaseError(f"{name} = {value!r}: must be positive")
    if nonnegative and not out >= 0:
        raise CaseError(f"{name} = {value!r}: must be >= 0")
    return out


_RANGE_HINT = ("a range 'START:STOP:N unit' (N values, both ends included), 'START:STOP unit', "
               "a list 'V1,V2,... unit', or an array of values")


def as_si_range(value, kind: str, name: str, *, n_default: int | None = None,
                positive: bool = False) -> np.ndarray:
    """A range argument in SI: ``"2000:20000:19 rpm"``, ``"2000:20000 rpm"`` (``n_default``
    points), ``"50,100,150 Nm"``, a pint array, or a sequence of values (each as
    :func:`as_si`). The one range parser of gearsim: the API, the CLI and the case-field
    studies all read ranges here.

    Raises
    ------
    gearsim.errors.CaseError
        Naming the argument, the text and what is allowed.
    """
    from gearsim.errors import CaseError
    if value is None:
        raise CaseError(f"{name}: not given; {_RANGE_HINT}")
    if isinstance(value, pint.Quantity):
        mags = np.atleast_1d(value.magnitude)
        vals = [as_si(ureg.Quantity(float(v), value.units), kind, name, positive=positive)
                for v in mags]
        return np.asarray(vals, dtype=float)
    if isinstance(value, str):
        text = value.strip()
        m = re.match(r"^\s*(.*?)\s*([A-Za-z][A-Za-z0-9_*/^ .()]*)?\s*$", text)
        body, unit = (m.group(1), m.group(2)) if m else (text, None)
        if unit and unit.strip().lower() in ("e",):
            body, unit = text, None
        if ":" in body:
            parts = [p.strip() for p in body.split(":")]
            if len(parts) not in (2, 3) or not all(parts):
                raise CaseError(f"{name} = {value!r}: {_RANGE_HINT}")
            if len(parts) == 2:
                if n_default is None:
                    raise CaseError(f"{name} = {value!r}: give the number of points "
                                    "('START:STOP:N unit')")
                n = n_default
            else:
                try:
                    n = int(parts[2])
                except ValueError:
                    raise CaseError(f"{name} = {value!r}: the point count {parts[2]!r} is not a "
                                    "whole number") from None
                if not 1 <= n <= 1_000_000:
                    raise CaseError(f"{name} = {value!r}: the point count must be in 1..1000000")
            ends = [as_si(f"{p} {unit}" if unit else _number(p, name, value), kind, name,
                          positive=positive) for p in parts[:2]]
            return np.linspace(ends[0], ends[1], n)
        items = [p.strip() for p in body.split(",")]
        if not all(items):
            raise CaseError(f"{name} = {value!r}: {_RANGE_HINT}")
        return np.asarray([as_si(f"{p} {unit}" if unit else _number(p, name, value), kind, name,
                                 positive=positive) for p in items], dtype=float)
    try:
        seq = list(np.atleast_1d(value)) if not isinstance(value, (list, tuple)) else list(value)
    except Exception:
        raise CaseError(f"{name} = {value!r}: {_RANGE_HINT}") from None
    if not seq:
        raise CaseError(f"{name}: an empty range; {_RANGE_HINT}")
    return np.asarray([as_si(v, kind, name, positive=positive) for v in seq], dtype=float)


def _number(text: str, name: str, whole) -> float | str:
    """A unitless number of a range: an SI float (angles: radians)."""
    from gearsim.errors import CaseError
    try:
        return float(text)
    except ValueError:
        raise CaseError(f"{name} = {whole!r}: {text!r} is not a number; {_RANGE_HINT}") from None
