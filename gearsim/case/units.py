"""Quantities with units at the boundary (pint); SI floats inside.

Case files and the command line accept strings such as ``"89.4 mm"``, ``"201 GPa"``,
``"1.0 GN/m^2"``, ``"20 deg"``, ``"3000 rpm"`` or ``"100Nm"``. :func:`to_si` turns one into a
float in the SI unit of the expected dimension, or raises :class:`ValueError` with a message
saying what was expected.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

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

#: Longest quantity text read (characters); longer texts are refused before pint sees them.
MAX_QUANTITY_CHARS = 200
#: Largest power written in a unit (``m^3``, ``s**-2``); pint evaluates powers exactly, so
#: ``9**9**9`` would never finish.
MAX_UNIT_POWER = 12
#: Deepest nesting of parentheses in a quantity text.
MAX_PAREN_DEPTH = 4
#: Most characters of a value repeated in a message.
SHOW_CHARS = 60

_POWER = re.compile(r"(\*\*|\^)\s*([-+]?)\s*(\(?)\s*([0-9.]*)")


def clip(value, limit: int = SHOW_CHARS) -> str:
    """``repr(value)`` cut to ``limit`` characters (with its length) for one-line messages."""
    try:
        text = repr(value)
    except Exception:   # e.g. a deeply nested list
        text = f"<{type(value).__name__}>"
    if len(text) <= limit:
        return text
    return f"{text[:limit]}... ({len(text)} characters)"


def _screen(text: str) -> str | None:
    """Why ``text`` is refused before pint evaluates it (None: it may be read)."""
    if len(text) > MAX_QUANTITY_CHARS:
        return f"longer than {MAX_QUANTITY_CHARS} characters"
    depth = deepest = 0
    for ch in text:
        if ch == "(":
            depth += 1
            deepest = max(deepest, depth)
        elif ch == ")":
            depth -= 1
    if deepest > MAX_PAREN_DEPTH:
        return f"parentheses nested deeper than {MAX_PAREN_DEPTH}"
    powers = list(_POWER.finditer(text))
    for i, m in enumerate(powers):
        digits = m.group(4)
        if m.group(3) or not digits:
            return "a power must be a plain number (e.g. m^2, s**-1)"
        try:
            exponent = float(digits)
        except ValueError:
            return f"cannot read the power {digits!r}"
        if abs(exponent) > MAX_UNIT_POWER:
            return f"a power above {MAX_UNIT_POWER} (here {digits})"
        rest = text[m.end():]
        if re.match(r"\s*(\*\*|\^)", rest):
            return "powers of powers are not read"
    return None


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
    why = _screen(text)
    if why is not None:
        raise ValueError(f"cannot read a quantity from {clip(value)} ({why}); write a number "
                         f"and a unit, e.g. \"89.4 mm\"")
    m = _NUM_UNIT.match(text)
    try:
        if m and m.group(2):
            q = ureg.Quantity(float(m.group(1)), m.group(2).strip())
        else:
            q = ureg.Quantity(text)
        if not isinstance(q, pint.Quantity):
            raise TypeError("not a quantity")
        float(q.magnitude)      # an int too large for a float, a complex, an array ...
        return q
    except Exception as exc:  # pint raises many kinds; report one line
        raise ValueError(f"cannot read a quantity from {clip(value)} ({_why(exc)}); write a "
                         f"number and a unit, e.g. \"89.4 mm\"") from None


def _why(exc: Exception) -> str:
    """A short reason for a failed parse."""
    if isinstance(exc, OverflowError):
        return "the number is too large"
    if isinstance(exc, pint.DimensionalityError):
        return "it adds or compares different units"
    if isinstance(exc, pint.UndefinedUnitError):
        return f"unknown unit {clip(str(getattr(exc, 'unit_names', '') or exc), 30)}"
    return f"not one number with a unit: {type(exc).__name__}"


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
        try:
            out = float(q.to("").magnitude)
        except (OverflowError, ArithmeticError, TypeError, ValueError):
            raise ValueError("cannot be converted to a plain number (too large?)") from None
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
            except (OverflowError, ArithmeticError, TypeError, ValueError):
                raise ValueError(f"cannot be converted to {unit} (too large, or not a "
                                 f"number)") from None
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
        raise CaseError(f"{name} = {clip(value)}: has the wrong unit for a "
                        f"{kind.replace('_', ' ')} (e.g. \"{KINDS[kind][1]}\")") from None
    except (ValueError, OverflowError, ArithmeticError, TypeError) as exc:
        raise CaseError(f"{name} = {clip(value)} {exc}") from None
    if not math.isfinite(out):
        raise CaseError(f"{name} = {clip(value)}: must be finite")
    if positive and not out > 0:
        raise CaseError(f"{name} = {clip(value)}: must be positive")
    if nonnegative and not out >= 0:
        raise CaseError(f"{name} = {clip(value)}: must be >= 0")
    return out


_RANGE_HINT = ("a range 'START:STOP:N unit' (N values, both ends included), 'START:STOP unit', "
               "a list 'V1,V2,... unit', or an array of values")
_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_RANGE_PART = re.compile(rf"^\s*({_NUMBER})\s*(.*?)\s*$")

#: Most points a range may have.
MAX_RANGE_POINTS = 1_000_000


@dataclass(frozen=True)
class RangeText:
    """A range text split into its parts, before any unit conversion.

    ``"2000:20000:19 rpm"`` gives ``numbers = (2000.0, 20000.0)``, ``count = 19``,
    ``unit = "rpm"``, ``spaced = True``; ``"50,100 Nm"`` gives ``numbers = (50.0, 100.0)``,
    ``count = None``, ``unit = "Nm"``, ``spaced = False``.

    Attributes
    ----------
    numbers : tuple of float
        ``(START, STOP)`` of an evenly spaced range, or the listed values, in ``unit``.
    count : int or None
        The number of points of a spaced range (``N``, or the caller's default); ``None`` for a
        list.
    unit : str
        The unit written after the numbers ("" for plain numbers).
    spaced : bool
        ``START:STOP[:N]`` (True) or ``V1,V2,...`` (False).
    """
    numbers: tuple
    count: int | None
    unit: str
    spaced: bool

    def values(self) -> np.ndarray:
        """The values in :attr:`unit`: ``linspace(START, STOP, N)`` or the list."""
        if self.spaced:
            return np.linspace(self.numbers[0], self.numbers[1], self.count)
        return np.asarray(self.numbers, dtype=float)


def split_range(text: str, label: str, *, n_default: int | None = None,
                max_points: int = MAX_RANGE_POINTS, hint: str = _RANGE_HINT) -> RangeText:
    """Split ``"START:STOP:N unit"``, ``"START:STOP unit"`` (``n_default`` points) or
    ``"V1,V2,... unit"`` into numbers, point count and unit: the one reader of range text in
    gearsim (:func:`as_si_range`, :func:`gearsim.jobs.grid.parse_axis` and the CLI's range
    options all come here).

    The unit may follow the last part (``"0.5:2.0:16GN/m^2"``, ``"2000:20000:19 rpm"``) or every
    number (``"1mm:2mm:3"``); where several parts carry one it must be the same.

    Parameters
    ----------
    text : str
    label : str
        How messages name the text (e.g. ``"speed = '1:2 rpm'"``).
    n_default : int, optional
        Point count of ``START:STOP``; without it the count must be written.
    max_points : int
        Largest allowed ``N``.
    hint : str
        What is allowed, appended to syntax errors.

    Raises
    ------
    gearsim.errors.CaseError
        ``"{label}: ..."``, saying what is wrong and what is allowed.
    """
    from gearsim.errors import CaseError
    spec = text.strip()
    spaced = ":" in spec
    parts = spec.split(":") if spaced else spec.split(",")
    if spaced and len(parts) not in (2, 3):
        raise CaseError(f"{label}: {spec!r} has {len(parts)} ':'-separated parts; {hint}")
    if spaced and len(parts) == 2 and n_default is None:
        raise CaseError(f"{label}: {spec!r} has 2 ':'-separated parts; give the number of "
                        f"points (START:STOP:N)")
    numbers, units = [], []
    for part in parts:
        m = _RANGE_PART.match(part)
        if m is None:
            raise CaseError(f"{label}: {part.strip()!r} is not a number (with an optional "
                            f"unit); {hint}")
        numbers.append(m.group(1))
        units.append(m.group(2))
    given = {u for u in units if u}
    if len(given) > 1:
        raise CaseError(f"{label}: the numbers carry different units "
                        f"({', '.join(sorted(given))}); use one unit")
    unit = given.pop() if given else ""
    if not spaced:
        return RangeText(tuple(float(x) for x in numbers), None, unit, False)
    if len(parts) == 2:
        n = int(n_default)
    else:
        if not re.fullmatch(r"\+?\d+", numbers[2]):
            raise CaseError(f"{label}: N = {numbers[2]} must be a whole number of points")
        n = int(numbers[2])
    if not 1 <= n <= max_points:
        raise CaseError(f"{label}: N = {n} must be between 1 and {max_points}")
    return RangeText((float(numbers[0]), float(numbers[1])), n, unit, True)


def as_si_range(value, kind: str, name: str, *, n_default: int | None = None,
                positive: bool = False, default_unit: str | None = None) -> np.ndarray:
    """A range argument in SI: ``"2000:20000:19 rpm"``, ``"2000:20000 rpm"`` (``n_default``
    points), ``"50,100,150 Nm"``, a pint array, or a sequence of values (each as
    :func:`as_si`). The one range parser of gearsim: the API, the CLI and the case-field
    studies all read ranges here (the text through :func:`split_range`).

    Parameters
    ----------
    value : str, pint.Quantity, array_like
    kind : str
        One of :data:`KINDS` or ``"dimensionless"``.
    name : str
        The argument's name, used in messages.
    n_default : int, optional
        Point count of ``"START:STOP unit"``.
    positive : bool
        Require every value ``> 0``.
    default_unit : str, optional
        Unit of a text without one (default: the numbers are SI floats; angles radians).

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
        parts = split_range(value, f"{name} = {value!r}", n_default=n_default)
        unit = parts.unit or default_unit
        si = [as_si(f"{_short(x)} {unit}" if unit else x, kind, name, positive=positive)
              for x in parts.numbers]
        if parts.spaced:
            return np.linspace(si[0], si[1], parts.count)
        return np.asarray(si, dtype=float)
    try:
        seq = list(np.atleast_1d(value)) if not isinstance(value, (list, tuple)) else list(value)
    except Exception:
        raise CaseError(f"{name} = {value!r}: {_RANGE_HINT}") from None
    if not seq:
        raise CaseError(f"{name}: an empty range; {_RANGE_HINT}")
    return np.asarray([as_si(v, kind, name, positive=positive) for v in seq], dtype=float)


def _short(x: float) -> str:
    """``x`` as the shortest text that reads back exactly (``0``, ``2000``, ``0.5``)."""
    return np.format_float_positional(float(x), trim="-")
