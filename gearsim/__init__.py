"""gearsim: dynamics of gear transmissions with compliant gear bodies.

Implements and extends H. Vinayak & R. Singh (1998), "Multi-body dynamics and modal analysis
of compliant gear bodies", J. Sound Vib. 210(2) 171-214.

Typical use::

    import gearsim
    model = gearsim.load("cases/paper/assembly_I.toml")
    modes = model.modal()
    print(modes.table())
    modes.plot_frequencies()

See :mod:`gearsim.model` for the argument conventions and ``docs/architecture.md`` for the
pipeline (case -> elements -> assembly -> analyses -> results).
"""

from gearsim.version import __version__

_LAZY = {
    "load": ("gearsim.model", "load"),
    "Model": ("gearsim.model", "Model"),
    "open_result": ("gearsim.results.base", "open_result"),
    "Result": ("gearsim.results.base", "Result"),
    "CaseError": ("gearsim.errors", "CaseError"),
    "ureg": ("gearsim.case.units", "ureg"),
}

__all__ = list(_LAZY) + ["__version__"]


def __getattr__(name):
    """Import the public objects on first use (keeps ``import gearsim.x`` light)."""
    if name in _LAZY:
        import importlib
        mod, attr = _LAZY[name]
        return getattr(importlib.import_module(mod), attr)
    raise AttributeError(f"module 'gearsim' has no attribute {name!r}")
