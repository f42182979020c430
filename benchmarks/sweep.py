"""Benchmark: the sweep engine on 1 against 2 local worker processes, in one run.

A 200-point modal study (``gearsim.analyses.study``) of the paper's assembly I with both
gear bodies as annular plates on a refined Ritz basis (default 13 x 19, ~480 dof; the paper's
5 x 8 basis takes only ~25 ms a point, too little to amortise process start-up): each point
validates the edited case, builds the plate bodies and the model and solves the eigenproblem
(~0.2 s), so start-up is amortised. Both runs include starting their pool; their results are checked to be
identical bit for bit. Writes ``benchmarks/results/sweep.json`` with the wall times, the
speed-up and ``os.getloadavg()`` before and after each run (the machine is shared: a load
above the core count means the speed-up is understated).

Run: ``.venv/bin/python benchmarks/sweep.py [--points 200]``
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
import tomllib

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from gearsim.jobs import LocalExecutor, run_sweep  # noqa: E402
from gearsim.case.fields import set_fields  # noqa: E402
from gearsim.jobs.executors import available_cores  # noqa: E402
from gearsim.analyses.study import ModalStudyPoint, study_grid  # noqa: E402
from tomli_w import dumps  # noqa: E402

CASE = os.path.join(ROOT, "cases", "paper", "assembly_I.toml")


def plate_case_text(n_radial: int, n_circumferential: int) -> str:
    """Assembly I with both bodies as annular plates of this basis (whatever the file says)."""
    with open(CASE, "rb") as fh:
        raw = tomllib.load(fh)
    body = {"model": "plate", "n_radial": n_radial, "n_circumferential": n_circumferential}
    return dumps(set_fields(raw, {"gears[0].body": dict(body), "gears[1].body": dict(body)}))


def timed_run(point_fn, grid, text, workers, folder):
    out = os.path.join(folder, f"w{workers}.nc")
    load0 = os.getloadavg()
    t0 = time.perf_counter()
    run = run_sweep(point_fn, grid, out, executor=LocalExecutor(workers), case_text=text,
                    progress=False)
    wall = time.perf_counter() - t0
    return run.dataset, {"workers": workers, "wall_s": wall, "per_point_s": wall / len(grid),
                         "loadavg_before": load0, "loadavg_after": os.getloadavg(),
                         "failed": run.n_failed}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=200)
    ap.add_argument("--basis", default="13,19", metavar="NR,NC",
                    help="plate Ritz basis n_radial,n_circumferential (default 13,19)")
    ap.add_argument("--out", default=os.path.join(ROOT, "benchmarks", "results", "sweep.json"))
    args = ap.parse_args()
    nr, nc = (int(x) for x in args.basis.split(","))
    text = plate_case_text(nr, nc)
    grid, fields = study_grid(tomllib.loads(text),
                              [f"meshes[0].stiffness_per_length=0.5:2.0:{args.points}GN/m^2"])
    point_fn = ModalStudyPoint(text, CASE, fields, n_modes=20)
    from threadpoolctl import threadpool_limits
    import scipy.linalg  # noqa: F401  (loaded before the limit, so that it applies)
    with threadpool_limits(1):  # as in the workers
        t0 = time.perf_counter()
        probe = point_fn(grid.point(0))  # compiles / loads the numba cache before any timing
        t_first = time.perf_counter() - t0
        t0 = time.perf_counter()
        point_fn(grid.point(1))
        t_point = time.perf_counter() - t0
    print(f"{len(grid)} points, {int(probe['n_dof'])} dof each, {t_point:.3f} s per point here "
          f"(first {t_first:.2f} s); cores {available_cores()}, load {os.getloadavg()}")
    runs = []
    with tempfile.TemporaryDirectory() as folder:
        ds1, r1 = timed_run(point_fn, grid, text, 1, folder)
        print(f"1 worker : {r1['wall_s']:.1f} s")
        ds2, r2 = timed_run(point_fn, grid, text, 2, folder)
        print(f"2 workers: {r2['wall_s']:.1f} s")
        runs = [r1, r2]
        identical = all(ds1[v].values.tobytes() == ds2[v].values.tobytes()
                        for v in ds1.data_vars)
    speedup = r1["wall_s"] / r2["wall_s"]
    out = {"benchmark": "sweep engine, local processes, 1 vs 2 workers",
           "case": f"assembly I, plate bodies {nr}x{nc} ({int(probe['n_dof'])} dof)",
           "points": len(grid),
           "point_function": point_fn.sweep_id, "single_point_s_in_process": t_point,
           "runs": runs, "speedup_2_vs_1": speedup, "target_speedup": 1.8,
           "identical_results": identical, "cores": available_cores(),
           "cpu_count": os.cpu_count(), "machine": platform.machine(),
           "python": platform.python_version(), "numpy": np.__version__,
           "loadavg_end": os.getloadavg()}
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    with open(args.out, "w") as fh:
        json.dump(out, fh, indent=1)
    print(f"speed-up 2 vs 1 workers: {speedup:.2f} (target 1.8); identical results: "
          f"{identical}; wrote {args.out}")
    return 0 if identical else 1


if __name__ == "__main__":
    sys.exit(main())
