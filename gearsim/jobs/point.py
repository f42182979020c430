"""Running one sweep point: the call, its outputs checked, any exception caught as a reason.

:func:`evaluate_point` is what every executor runs (in this process, a worker process or a Dask
worker): ``func(point)`` must return a dict of names to floats or numpy arrays; anything else,
or an exception, makes the point ``failed`` with a one-line reason, and the sweep goes on.
"""

from __future__ import annotations

import functools
import hashlib
import re

import numpy as np

_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_.\-]*")


def normalise_outputs(result) -> dict:
    """``{name: ndarray}`` from what a point function returned.

    Numbers become 0-d arrays; integer and boolean arrays become float64 (so that failed
    points can hold NaN); complex stays complex128.

    Raises
    ------
    TypeError, ValueError
        If ``result`` is not a dict of valid names to numeric arrays.
    """
    if not isinstance(result, dict):
        raise TypeError(f"the point function returned a {type(result).__name__}, "
                        f"not a dict of arrays")
    out = {}
    for name, value in result.items():
        if not isinstance(name, str) or not _NAME.fullmatch(name) or name.startswith("__"):
            raise ValueError(f"output name {name!r} must be an identifier-like text not starting "
                             f"with '__'")
        if name in ("status", "reason"):
            raise ValueError(f"output name {name!r} is reserved for the sweep's own record")
        arr = np.asarray(value)
        if arr.dtype.kind in "biuf":
            arr = arr.astype(np.float64)
        elif arr.dtype.kind == "c":
            arr = arr.astype(np.complex128)
        else:
            raise TypeError(f"output {name} has dtype {arr.dtype}; give numbers (float, int, "
                            f"bool or complex)")
        out[name] = np.array(arr, order="C", copy=True)
    return out


def evaluate_point(func, point: dict) -> tuple:
    """Run ``func(point)``.

    Returns
    -------
    ("ok", outputs, "") or ("failed", {}, reason)
        ``reason`` is ``"ExceptionType: message"`` on one line.
    """
    try:
        return "ok", normalise_outputs(func(dict(point))), ""
    except Exception as exc:  # a failed point is recorded and the sweep goes on
        return "failed", {}, exception_reason(exc)


def exception_reason(exc: BaseException) -> str:
    """``"Type: message"`` with the message on one line."""
    msg = " | ".join(line.strip() for line in str(exc).splitlines() if line.strip())
    return f"{type(exc).__name__}: {msg}" if msg else type(exc).__name__


def function_identity(func) -> str:
    """A text that identifies what ``func`` computes, for checking a resumed sweep.

    A point function may define ``sweep_id`` (a property or attribute giving a text);
    otherwise it is the qualified name, with the arguments of a :func:`functools.partial`
    (their ``repr``).
    """
    ident = getattr(func, "sweep_id", None)
    if isinstance(ident, str):
        return ident
    if isinstance(func, functools.partial):
        inner = function_identity(func.func)
        args = ", ".join([repr(a) for a in func.args]
                         + [f"{k}={v!r}" for k, v in sorted(func.keywords.items())])
        return f"{inner}({args})"
    mod = getattr(func, "__module__", None) or type(func).__module__
    name = getattr(func, "__qualname__", None) or type(func).__qualname__
    return f"{mod}.{name}"


def short_hash(text: str) -> str:
    """SHA-256 of ``text`` (hex)."""
    return hashlib.sha256(text.encode()).hexdigest()
