"""Steady-state DTE against speed by harmonic balance: ``model.hb_sweep(speed, ...)``.

Modules, each importing only those before it:

* :mod:`~gearsim.analyses.hb_sweep.model` -- the periodic model built once and reduced to its
  elastic modes (:class:`SpeedModel`, :class:`SweepSettings`), DTE metrics;
* :mod:`~gearsim.analyses.hb_sweep.solve` -- the LTV sweep and the NLTV continuation
  (generators of :class:`SweepPoint`);
* :mod:`~gearsim.analyses.hb_sweep.store` -- points on the sweep engine's per-point store;
* :mod:`~gearsim.analyses.hb_sweep.output` -- :class:`HBSweepResult` (dataset, summary, plot);
* :mod:`~gearsim.analyses.hb_sweep.run` -- :func:`hb_sweep`, the public driver.
"""

from gearsim.analyses.hb_sweep.output import HBSweepResult
from gearsim.analyses.hb_sweep.run import hb_sweep

__all__ = ["HBSweepResult", "hb_sweep"]
