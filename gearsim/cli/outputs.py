"""The files a command will write, checked before it computes anything
(:func:`gearsim.safe_write.check_writable`): a long job never fails at its end because its
output cannot be written."""

from __future__ import annotations

import os

from gearsim.safe_write import check_writable

#: Commands whose ``--out`` is a folder they always write in.
DIR_OUT = ("dte", "frf", "runup", "demo")
#: Commands whose ``--out`` is a folder written in with ``--plot`` only.
PLOT_DIR_OUT = ("modal", "ste")
_PROBE = ".gearsim-write-check"


def output_paths(args) -> list:
    """The files (or, for a folder, a file in it) that ``args``' command will write."""
    cmd = getattr(args, "command", None)
    out = getattr(args, "out", None)
    paths = []
    if cmd in DIR_OUT or (cmd in PLOT_DIR_OUT and getattr(args, "plot", False)):
        if out:
            paths.append(os.path.join(out, _PROBE))
        return paths
    if cmd in PLOT_DIR_OUT:
        return paths
    if isinstance(out, str) and out:
        paths.append(out)
    csv = getattr(args, "csv", None)
    if isinstance(csv, str) and csv:
        paths.append(csv)
    plot = getattr(args, "plot", None)
    if isinstance(plot, str):
        paths.append(plot if plot else os.path.join(os.path.dirname(out) if out else ".",
                                                    _PROBE))
    return paths


def check_outputs(args) -> None:
    """Raise :class:`~gearsim.errors.OutputError` (one line naming the file and the reason)
    when a file the command will write cannot be written."""
    for path in output_paths(args):
        check_writable(path)
