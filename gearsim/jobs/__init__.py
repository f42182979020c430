"""One sweep engine behind every grid study (see ``docs/sweeps.md``).

Typical use::

    from gearsim.jobs import Axis, Grid, run_sweep
    grid = Grid((Axis("speed", np.linspace(100, 400, 31), "rad/s"),
                 Axis("torque", (50.0, 100.0), "N*m")))
    run = run_sweep(point_function, grid, "result.nc", executor="local")
    run.dataset["amplitude"].sel(torque=100.0)

Executors: ``serial``, ``local`` (processes), ``dask`` (:mod:`gearsim.jobs.executors`);
checkpoints and resume: :mod:`gearsim.jobs.store`; the dataset: :mod:`gearsim.jobs.dataset`;
result files: :mod:`gearsim.results.io`; the case-parameter modal study behind ``gearsim study``:
:mod:`gearsim.analyses.study`.
"""

from gearsim.jobs.engine import SweepInterrupted, SweepRun, parts_folder, run_sweep
from gearsim.jobs.executors import (EXECUTORS, DaskExecutor, LocalExecutor, SerialExecutor,
                                     make_executor)
from gearsim.jobs.grid import Axis, Grid, PointList, parse_axis
from gearsim.jobs.point import evaluate_point
from gearsim.jobs.store import PartStore, PointRecord

__all__ = ["Axis", "DaskExecutor", "EXECUTORS", "Grid", "LocalExecutor", "PartStore",
           "PointList", "PointRecord", "SerialExecutor", "SweepInterrupted", "SweepRun",
           "evaluate_point", "make_executor", "parse_axis", "parts_folder", "run_sweep"]
