"""Render the dicts that TOML parsing produces back into TOML text.

A case edited as a dict (:attr:`gearsim.case.spec.Case.raw` with one field changed) is turned
back into text so that it goes through the one validating reader,
:func:`gearsim.case.loader.loads_case`, and so that each sweep point has a readable case.
``tomllib.loads(dumps(d)) == d`` for every dict made of what :mod:`tomllib` returns: tables,
arrays, strings, integers, floats (inf and nan included), booleans and dates/times.
"""

from __future__ import annotations

import datetime as _dt
import math
import re

_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")
_ESCAPES = {'"': '\\"', "\\": "\\\\", "\b": "\\b", "\t": "\\t", "\n": "\\n", "\f": "\\f",
            "\r": "\\r"}


def dumps(data: dict) -> str:
    """TOML text for ``data``.

    Parameters
    ----------
    data : dict
        Keys are strings; values are dicts, lists, str, int, float, bool or
        :mod:`datetime` date/time objects (what :func:`tomllib.loads` gives).

    Returns
    -------
    str
        Top-level tables as ``[name]`` sections, arrays of tables as ``[[name]]`` and the rest
        as ``key = value`` lines.

    Raises
    ------
    TypeError
        For a value TOML cannot hold (``None``, objects), naming its key path.
    """
    if not isinstance(data, dict):
        raise TypeError(f"a TOML document is a table (dict), not {type(data).__name__}")
    lines: list[str] = []
    _table(data, [], lines)
    return "\n".join(lines).lstrip("\n") + "\n"


def _key(k) -> str:
    if not isinstance(k, str):
        raise TypeError(f"TOML keys are strings, got {k!r}")
    return k if _BARE_KEY.fullmatch(k) else _string(k)


def _path(keys: list[str]) -> str:
    return ".".join(_key(k) for k in keys)


def _string(s: str) -> str:
    out = []
    for ch in s:
        if ch in _ESCAPES:
            out.append(_ESCAPES[ch])
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04X}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _is_table_array(v) -> bool:
    return isinstance(v, list) and len(v) > 0 and all(isinstance(x, dict) for x in v)


def _value(v, where: str) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        text = repr(v)
        return text if any(c in text for c in ".eE") else text + ".0"
    if isinstance(v, str):
        return _string(v)
    if isinstance(v, (_dt.datetime, _dt.date, _dt.time)):
        return v.isoformat()
    if isinstance(v, list):
        return "[" + ", ".join(_value(x, f"{where}[{i}]") for i, x in enumerate(v)) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_key(k)} = {_value(x, f'{where}.{k}')}"
                                for k, x in v.items()) + " }" if v else "{}"
    raise TypeError(f"{where} = {v!r}: TOML cannot hold a {type(v).__name__}")


def _table(data: dict, keys: list[str], lines: list[str]) -> None:
    """Write the plain keys of ``data``, then its sub-tables and arrays of tables."""
    where = _path(keys) if keys else "<root>"
    for k, v in data.items():
        if not (isinstance(v, dict) or _is_table_array(v)):
            lines.append(f"{_key(k)} = {_value(v, f'{where}.{k}')}")
    for k, v in data.items():
        if isinstance(v, dict):
            plain = [x for x in v.values() if not (isinstance(x, dict) or _is_table_array(x))]
            if plain or not v:  # a table holding only tables needs no header of its own
                lines.append("")
                lines.append(f"[{_path(keys + [k])}]")
            _table(v, keys + [k], lines)
        elif _is_table_array(v):
            for item in v:
                lines.append("")
                lines.append(f"[[{_path(keys + [k])}]]")
                _table(item, keys + [k], lines)
