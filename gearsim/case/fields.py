"""Field paths into a parsed case (``meshes[0].stiffness_per_length``) and edits through them.

A path is written as the case loader names fields in its messages: table keys joined by dots,
``[i]`` for the i-th entry of an array of tables, or ``[name]`` for the entry whose ``name`` is
``name`` (``gears[pinion].blank.outer_radius``). Edits work on a deep copy of the dict that
TOML parsing produced (:attr:`gearsim.case.spec.Case.raw`); the edited dict is validated again
by rendering it to TOML (:mod:`gearsim.case.tomlwrite`) and reading it with
:func:`gearsim.case.loader.loads_case`.
"""

from __future__ import annotations

import copy
import re

from gearsim.errors import CaseError

_TOKEN = re.compile(r"([A-Za-z_][A-Za-z0-9_-]*)((?:\[[^\[\]]+\])*)")
_INDEX = re.compile(r"\[([^\[\]]+)\]")


def parse_path(text: str, option: str = "vary") -> tuple:
    """Split ``"meshes[0].stiffness_per_length"`` into ``("meshes", 0, "stiffness_per_length")``.

    Raises
    ------
    CaseError
        If the path is not ``key[.key|[index]]...``.
    """
    if not isinstance(text, str) or not text.strip():
        raise CaseError(f"{option}: empty field path; write e.g. meshes[0].stiffness_per_length")
    steps: list = []
    for part in text.strip().split("."):
        m = _TOKEN.fullmatch(part)
        if m is None:
            raise CaseError(f"{option} {text}: {part!r} is not a field name; write e.g. "
                            f"meshes[0].stiffness_per_length or gears[pinion].blank.thickness")
        steps.append(m.group(1))
        for idx in _INDEX.findall(m.group(2)):
            idx = idx.strip()
            steps.append(int(idx) if re.fullmatch(r"-?\d+", idx) else idx)
    return tuple(steps)


def _locate(raw: dict, steps: tuple, text: str, option: str):
    """The container holding the last step, and the key/index into it."""
    node = raw
    where = ""
    for step in steps[:-1]:
        node, where = _child(node, step, where, text, option)
    last = steps[-1]
    if isinstance(last, str) or isinstance(node, dict):
        if not isinstance(node, dict):
            raise CaseError(f"{option} {text}: {where or 'the case'} is a list; index it with "
                            f"[i] before .{last}")
        if not isinstance(last, str):
            raise CaseError(f"{option} {text}: {where or 'the case'} is a table; name a field "
                            f"with .key, not [{last}]")
        return node, last, where
    key = _list_index(node, last, where, text, option)
    return node, key, where


def _child(node, step, where: str, text: str, option: str):
    if isinstance(step, str) and isinstance(node, dict):
        if step not in node:
            known = ", ".join(sorted(map(str, node))) or "none"
            raise CaseError(f"{option} {text}: {_join(where, step)} is not in the case; "
                            f"fields there: {known}")
        return node[step], _join(where, step)
    if isinstance(node, list):
        i = _list_index(node, step, where, text, option)
        return node[i], f"{where}[{step}]"
    raise CaseError(f"{option} {text}: {where or 'the case'} holds a value, not a table or list; "
                    f"the path cannot go further")


def _list_index(node: list, step, where: str, text: str, option: str) -> int:
    if isinstance(step, int):
        if not -len(node) <= step < len(node):
            raise CaseError(f"{option} {text}: {where} has {len(node)} entries; index {step} "
                            f"is out of range (0..{len(node) - 1})")
        return step
    names = [x.get("name") for x in node if isinstance(x, dict)]
    if step not in names:
        known = ", ".join(str(n) for n in names if n is not None) or "none named"
        raise CaseError(f"{option} {text}: {where} has no entry named {step!r}; names: {known}")
    return names.index(step)


def _join(where: str, key: str) -> str:
    return f"{where}.{key}" if where else key


def get_field(raw: dict, path, option: str = "vary"):
    """The value at ``path`` in ``raw``, or :data:`MISSING` when its table exists but the key
    does not (an optional field left at its default).

    Raises
    ------
    CaseError
        If the path does not lead into the case, naming the step that fails.
    """
    steps = parse_path(path, option) if isinstance(path, str) else tuple(path)
    text = path if isinstance(path, str) else ".".join(map(str, steps))
    node, key, _ = _locate(raw, steps, text, option)
    if isinstance(node, dict) and key not in node:
        return MISSING
    return node[key]


def set_fields(raw: dict, values: dict, option: str = "vary") -> dict:
    """A deep copy of ``raw`` with each ``{path: value}`` of ``values`` set.

    A key missing from an existing table is added (an optional field); anything else that does
    not exist raises :class:`CaseError`.
    """
    out = copy.deepcopy(raw)
    for path, value in values.items():
        steps = parse_path(path, option) if isinstance(path, str) else tuple(path)
        node, key, _ = _locate(out, steps, path if isinstance(path, str) else str(steps), option)
        node[key] = value
    return out


class _Missing:
    """Marker for an optional field absent from the case."""

    def __repr__(self) -> str:
        return "MISSING"


MISSING = _Missing()
