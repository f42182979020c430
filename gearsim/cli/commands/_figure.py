"""Figure files for the commands: the Agg backend (set here, in the CLI only, before any
figure exists) and ``savefig``."""

from __future__ import annotations


def use_agg() -> None:
    """Select the non-interactive Agg backend (the CLI only writes files)."""
    import matplotlib
    matplotlib.use("Agg")


def save(fig, path: str, dpi: int = 120) -> str:
    """Write ``fig`` to ``path`` and close it; returns the path."""
    import matplotlib.pyplot as plt
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path
