"""The one base class of every analysis result.

Every analysis of :class:`gearsim.Model` returns a :class:`Result`: ``to_dataset()`` gives an
:class:`xarray.Dataset` in SI units (units in each variable's ``units`` attribute, the same
variable name for the same quantity everywhere, see ``docs/results.md``), ``save(path)`` writes
it as netCDF, :func:`gearsim.open_result` reads it back, ``summary()`` gives the headline
figures as a dict, and the ``plot_*(ax=None)`` methods draw on a given matplotlib axes (or a new
figure) and return the axes. Nothing here selects a matplotlib backend: µm and rpm appear only
on plot axes and in printed summaries.
"""

from __future__ import annotations

import html

#: Registry ``kind -> class`` for :func:`gearsim.open_result`.
RESULT_KINDS: dict = {}


def new_axes(ax=None, **subplot_kw):
    """``ax`` itself, or the axes of a new figure (pyplot's current backend is left alone)."""
    if ax is not None:
        return ax
    import matplotlib.pyplot as plt
    _, ax = plt.subplots(**subplot_kw)
    return ax


class Result:
    """Base class of analysis results.

    Subclasses set ``kind`` (a short name stored in the dataset's ``gearsim_result`` attribute),
    implement :meth:`to_dataset` and :meth:`summary`, and may implement the class method
    ``from_dataset(ds)`` so that :func:`gearsim.open_result` gives back the same class (otherwise
    a :class:`DatasetResult` wraps the dataset).
    """

    kind: str = "result"

    def __init_subclass__(cls, **kw):
        super().__init_subclass__(**kw)
        if "kind" in cls.__dict__:
            RESULT_KINDS[cls.kind] = cls

    # --- the protocol
    def to_dataset(self):
        """The result as an :class:`xarray.Dataset` (SI units in attributes)."""
        raise NotImplementedError

    def summary(self) -> dict:
        """Headline figures (plain Python numbers and strings, SI units in the keys' names)."""
        raise NotImplementedError

    # --- shared behaviour
    def save(self, path) -> str:
        """Write :meth:`to_dataset` to ``path`` (netCDF, atomic); returns the path."""
        from gearsim.results.io import save_result
        ds = self.to_dataset()
        ds.attrs["gearsim_result"] = self.kind
        return save_result(ds, path)

    def _summary_rows(self):
        s = self.summary()
        return [(k, v) for k, v in s.items() if not isinstance(v, (list, dict, tuple))]

    def __repr__(self) -> str:
        rows = self._summary_rows()
        body = ", ".join(f"{k}={_fmt(v)}" for k, v in rows[:8])
        return f"<{type(self).__name__} {body}>"

    def _repr_html_(self) -> str:
        rows = "".join(f"<tr><th style='text-align:left'>{html.escape(str(k))}</th>"
                       f"<td>{html.escape(_fmt(v))}</td></tr>" for k, v in self._summary_rows())
        return (f"<b>{html.escape(type(self).__name__)}</b>"
                f"<table>{rows}</table>")


class DatasetResult(Result):
    """A result read back from a file whose class has no ``from_dataset``."""

    kind = "dataset"

    def __init__(self, ds):
        self.dataset = ds

    def to_dataset(self):
        return self.dataset

    def summary(self) -> dict:
        out = {"result": self.dataset.attrs.get("gearsim_result", "dataset"),
               "variables": ", ".join(map(str, self.dataset.data_vars))}
        for k, n in self.dataset.sizes.items():
            out[f"n_{k}"] = int(n)
        return out

    def plot(self, var: str | None = None, ax=None, sel: dict | None = None):
        """Plot one variable against the result's sweep dimension(s)."""
        from gearsim.results.io import plot_dataset
        return plot_dataset(self.dataset, var=var, sel=sel, ax=ax)


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


def open_result(path):
    """Read a result file written by :meth:`Result.save` (or by a long analysis' ``out=``)."""
    from gearsim.results.io import load_result
    ds = load_result(path)
    cls = RESULT_KINDS.get(ds.attrs.get("gearsim_result", ""))
    if cls is not None and hasattr(cls, "from_dataset"):
        return cls.from_dataset(ds)
    return DatasetResult(ds)
