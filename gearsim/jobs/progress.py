"""The one progress helper of gearsim: a tqdm bar on stderr for every long job.

``progress`` arguments everywhere mean the same: ``True`` shows a bar, ``False`` none, ``None``
a bar only when stderr is a terminal.
"""

from __future__ import annotations

import sys


def progress_bar(total: int | None, desc: str, unit: str = "point", *, enabled=None,
                 initial: int = 0, leave: bool = True):
    """A tqdm bar (a disabled one when ``enabled`` is False, or None and stderr is not a
    terminal); use it as a context manager or call ``update``/``close``."""
    from tqdm.auto import tqdm
    if enabled is None:
        enabled = bool(getattr(sys.stderr, "isatty", lambda: False)())
    return tqdm(total=total, initial=initial, desc=desc, unit=unit, file=sys.stderr,
                disable=not enabled, leave=leave, dynamic_ncols=True)
