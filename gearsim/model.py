"""The public model: a validated case and every analysis on it.

::

    import gearsim
    model = gearsim.load("cases/spur_pair_involute.toml")
    modes = model.modal()
    dte = model.dte("3000 rpm", "150 N*m", damping=0.02)
    dte.plot_spectrum()

:func:`load` takes a case file's path, its TOML text or the dict TOML parsing gives.
:class:`Model` is immutable: :meth:`Model.with_changes` returns a new model with case fields
changed through their paths (``"meshes[0].stiffness_per_length"``, as the loader names fields in
its messages). Every analysis is a method whose implementation lives in
:mod:`gearsim.analyses` and takes the model as its first argument; they share one argument
convention:

* quantities are pint strings (``"3000 rpm"``), pint quantities or SI floats;
* ranges are arrays or strings ``"2000:20000:19 rpm"`` (:func:`gearsim.case.units.as_si_range`);
* ``damping`` is always the modal damping ratio on every elastic mode and *replaces* the case's
  ``[damping] modal_ratio``; the mesh damping of eq. 35 stays as the case gives it
  (``docs/case_format.md``);
* long analyses take ``progress=`` (a tqdm bar on stderr), ``out=`` (a result file written as
  the work goes; optional), ``resume=`` (continue from ``out``), ``overwrite=`` and
  ``executor=``/``workers=`` (``"serial"``, ``"local"`` processes, ``"dask"``) with the same
  meaning everywhere.

Every analysis returns a :class:`gearsim.results.base.Result` (``to_dataset()``, ``save()``,
``summary()``, ``plot_*(ax=None)``).
"""

from __future__ import annotations

import functools
import importlib
import os

from gearsim.case.fields import set_fields
from gearsim.case.loader import load_case_dict, parse_toml, read_case_text
from gearsim.errors import CaseError


def load(source) -> "Model":
    """The model of a case.

    Parameters
    ----------
    source : str, os.PathLike or dict
        A case file's path, the TOML text of a case, or the dict TOML parsing gives (relative
        file references are then taken from the working folder).

    Raises
    ------
    gearsim.errors.CaseError
        One line per problem found (field path, value, what is allowed).
    """
    if isinstance(source, Model):
        return source
    if isinstance(source, dict):
        return Model(source, path=None, text=None)
    if isinstance(source, (str, os.PathLike)):
        text = os.fspath(source)
        if isinstance(source, str) and ("\n" in text or "=" in text or "[" in text) \
                and not os.path.isfile(text):
            return Model(parse_toml(text, None), path=None, text=text)
        raw = read_case_text(text)
        return Model(parse_toml(raw, text), path=text, text=raw)
    raise CaseError(f"gearsim.load: expected a path, TOML text or a dict, got "
                    f"{type(source).__name__}")


class _Analysis:
    """A :class:`Model` method implemented by ``gearsim.analyses.<module>.<name>(model, ...)``
    (imported on first use; signature and docstring are the implementation's)."""

    def __init__(self, module: str, name: str):
        self.module, self.name = module, name

    def __set_name__(self, owner, attr):
        self.attr = attr

    def function(self):
        return getattr(importlib.import_module(f"gearsim.analyses.{self.module}"), self.name)

    def __get__(self, obj, owner=None):
        func = self.function()
        if obj is None:
            return func
        bound = functools.partial(func, obj)
        functools.update_wrapper(bound, func)
        return bound


class Model:
    """A validated case with its analyses (see the module docstring for the conventions).

    Attributes
    ----------
    case : gearsim.case.spec.Case
        The validated case (SI floats).
    path : str or None
        The case file, if loaded from one (relative references are taken from its folder).
    """

    def __init__(self, raw: dict, path: str | None = None, text: str | None = None):
        self._raw = raw
        self.path = path
        self._text = text
        self.case = load_case_dict(raw, path)
        self._lti = None

    def __getstate__(self):
        """Pickled without the damped-model memo of :meth:`with_damping` (a cache, rebuilt
        where needed: a sweep's workers get the model alone)."""
        state = dict(self.__dict__)
        state.pop("_damped", None)
        return state

    # ------------------------------------------------------------------ the case
    @property
    def name(self) -> str:
        return self.case.name

    @property
    def raw(self) -> dict:
        """The case as the dict TOML parsing gives (a copy)."""
        import copy
        return copy.deepcopy(self._raw)

    @property
    def text(self) -> str:
        """The case's TOML text: the file's own text when unchanged, else the tables written
        back (stored in results; resumed jobs compare its hash)."""
        if self._text is None:
            import tomli_w
            self._text = tomli_w.dumps(self._raw)
        return self._text

    @property
    def folder(self) -> str:
        """The folder relative references of the case are taken from."""
        return os.path.dirname(os.path.abspath(self.path)) if self.path else os.getcwd()

    def with_changes(self, changes: dict) -> "Model":
        """A new model with case fields changed.

        Parameters
        ----------
        changes : dict
            ``{field path: value}``, e.g. ``{"meshes[0].stiffness_per_length": "2 GN/m^2",
            "gears[pinion].blank.thickness": "25 mm", "damping.modal_ratio": 0.02}``. Values
            are what the case file would hold (pint strings for quantities). A missing optional
            table (``damping``, ``operating``) is created.
        """
        if not changes:
            return self
        raw = self.raw
        for path in changes:
            head = path.split(".", 1)[0] if isinstance(path, str) else None
            if head in ("damping", "operating") and head not in raw:
                raw[head] = {}
        raw = set_fields(raw, dict(changes), option="with_changes")
        return Model(raw, path=self.path, text=None)

    def with_damping(self, damping) -> "Model":
        """The model with ``[damping] modal_ratio = damping`` (itself when ``damping`` is None).

        This is the one meaning of ``damping`` in every analysis: the modal damping ratio on
        every elastic mode, replacing the case's; the mesh damping of eq. 35 is unchanged.
        The damped model is built once per ratio (the last four are kept), so repeated
        analyses with the same ``damping`` share its case and its assembled LTI model.
        """
        if damping is None:
            return self
        from gearsim.case.units import as_si
        zeta = as_si(damping, "dimensionless", "damping", nonnegative=True)
        if not zeta < 1:
            raise CaseError(f"damping = {damping!r}: a modal damping ratio in [0, 1)")
        if zeta == self.case.modal_damping_ratio:
            return self
        # the damped model (its case read once, its LTI model built once) is kept for the
        # next analysis asking for the same ratio (a sweep or run-up per call otherwise
        # re-reads the case and rebuilds the assembly); the last few ratios
        memo = self.__dict__.setdefault("_damped", {})
        got = memo.get(float(zeta))
        if got is None:
            got = self.with_changes({"damping.modal_ratio": zeta})
            if len(memo) >= 4:
                memo.pop(next(iter(memo)))
            memo[float(zeta)] = got
        return got

    def rigid(self) -> "Model":
        """The same model with every gear body rigid (6 coordinates each; paper Table 5)."""
        return self.with_changes({f"gears[{i}].body": {"model": "rigid"}
                                  for i in range(len(self.case.gears))})

    # ------------------------------------------------------------- assembly
    @property
    def lti(self):
        """The assembled LTI model (:class:`gearsim.assembly.lti.LTIModel`, eq. 45; built once)."""
        if self._lti is None:
            from gearsim.assembly.lti import build_lti_model
            self._lti = build_lti_model(self.case)
        return self._lti

    def __repr__(self) -> str:
        gears = ", ".join(g.name for g in self.case.gears)
        return (f"<gearsim.Model {self.case.name!r}: {len(self.case.gears)} gears ({gears}), "
                f"{len(self.case.meshes)} meshes, {len(self.case.shafts)} shafts>")

    # -------------------------------------------------------------- analyses
    check = _Analysis("check", "check")
    modal = _Analysis("modal", "modal")
    orientation_study = _Analysis("studies", "orientation_study")
    convergence_study = _Analysis("studies", "convergence_study")
    frf = _Analysis("frf", "frf")
    static_te = _Analysis("static_te", "static_te")
    dte = _Analysis("dte", "dte")
    dte_sweep = _Analysis("dte_grid", "dte_sweep")
    runup = _Analysis("runup", "runup")
    runup_batch = _Analysis("runup_grid", "runup_batch")
    hb_sweep = _Analysis("hb_sweep", "hb_sweep")
    sideband_check = _Analysis("sidebands", "sideband_check")
    stability = _Analysis("stability", "stability")
    campbell = _Analysis("campbell", "campbell")
    study = _Analysis("study", "study")

    def report(self, path, *, quick: bool = False, sections=None, verbose: bool = False) -> str:
        """Write one self-contained HTML page about the case (modes, FRF, static TE, DTE, HB
        speed sweep, Campbell diagram, stability chart) to ``path``; returns the path. See
        :func:`gearsim.results.report.build_report`."""
        from gearsim.results.report import build_report
        return build_report(self, path, quick=quick, sections=sections, verbose=verbose)


#: The analyses of :class:`Model`: method name -> "module.function" in :mod:`gearsim.analyses`.
ANALYSES = {k: f"{v.module}.{v.name}" for k, v in vars(Model).items() if isinstance(v, _Analysis)}
