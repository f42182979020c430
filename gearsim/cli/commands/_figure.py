"""Figure files for the commands: the Agg backend (set here, in the CLI only, before any
figure exists) and ``savefig``."""

from __future__ import annotations


def use_agg() -> None:
    """Select the non-interactive Agg backend (the CLI only writes files)."""
    import matplotlib
    matplotlib.use("Agg")


def write_figure(fig, path: str, dpi: int = 120) -> str:
    """Render ``fig`` in memory and write it to ``path`` atomically
    (:func:`gearsim.safe_write.write_file_bytes`: one line naming the file when it cannot be
    written, nothing half-written left); returns the path."""
    import io
    import os
    from gearsim.safe_write import write_file_bytes
    fmt = os.path.splitext(path)[1].lstrip(".").lower() or "png"
    buf = io.BytesIO()
    fig.savefig(buf, format=fmt, dpi=dpi)
    return write_file_bytes(path, buf.getvalue())


def save(fig, path: str, dpi: int = 120) -> str:
    """Write ``fig`` to ``path`` (:func:`write_figure`) and close it; returns the path."""
    import matplotlib.pyplot as plt
    try:
        write_figure(fig, path, dpi)
    finally:
        plt.close(fig)
    return path
