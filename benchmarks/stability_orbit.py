"""Stability chart on an orbit: find_boundaries over the monodromy matrix along harmonic-balance
orbits of the NLTV stiff-shaft spur pair (tests/test_speed_sweep.py: 25/40 teeth, 100 um
backlash, 3 modes, H = 15, 60 N m), the variational flow compiled (solvers.floquet.flow with
solvers.floquet_kernels.dead_zone_flow_rhs / dead_zone_gap) against the Python right-hand side
(the baseline, same run).

Run:  python benchmarks/stability_orbit.py [--points N] [--baseline K]

The scan: ``N`` speeds over 5500..5800 Hz of mesh frequency (the lower branch below the fold,
HB warm-started from the previous speed), find_boundaries for +1 and -1 (Brent's end points are
the cached grid monodromies). The baseline is timed on ``K`` monodromies of the same grid (a
full Python scan takes minutes per point under load) and extrapolated to the scan's evaluation
count; the monodromies of both agree to the integrator's tolerance (reported).

Results: benchmarks/results/stability_orbit.json (git-ignored); load average recorded.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

import gearsim  # noqa: E402
import solvers.floquet as fl  # noqa: E402
from gearsim.analyses.hb_sweep.model import build_speed_model  # noqa: E402
from solvers.hb import solve_hb  # noqa: E402
from test_speed_sweep import PAIR_SETTINGS, MESH_HZ_PER_RPM, stiff_pair_text  # noqa: E402

RPM = math.pi / 30


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=9)
    ap.add_argument("--baseline", type=int, default=2)
    args = ap.parse_args()
    sm = build_speed_model(gearsim.load(stiff_pair_text()).case, PAIR_SETTINGS)
    rpm = np.linspace(5500, 5800, args.points) / MESH_HZ_PER_RPM
    grid = rpm * RPM
    sols, z = {}, None

    def orbit(p):
        nonlocal z
        system = sm.at(p)
        sol = solve_hb(system, PAIR_SETTINGS.harmonics, z0=z)
        z = sol.z
        return system, sol

    count = {"n": 0}

    def phi_at(p):
        count["n"] += 1
        system, sol = orbit(p)
        sols[float(p)] = (system, sol)
        return fl.monodromy_orbit(system, sol)

    phi_at(grid[0])                                   # compile / warm-up
    count["n"] = 0
    load0 = os.getloadavg()
    t = time.perf_counter()
    roots = fl.find_boundaries(phi_at, grid)
    t_new = time.perf_counter() - t
    n_eval = count["n"]
    load1 = os.getloadavg()
    # baseline: the Python right-hand side on the first K grid points
    compiled = fl._compiled_rhs
    times, diffs = [], []
    try:
        fl._compiled_rhs = lambda *a: None
        for p in grid[: args.baseline]:
            system, sol = sols[float(p)]
            t = time.perf_counter()
            P0 = fl.monodromy_orbit(system, sol)
            times.append(time.perf_counter() - t)
            fl._compiled_rhs = compiled
            t = time.perf_counter()
            P1 = fl.monodromy_orbit(system, sol)
            times[-1] = (times[-1], time.perf_counter() - t)
            fl._compiled_rhs = lambda *a: None
            diffs.append(float(np.abs(P1 - P0).max() / np.abs(P0).max()))
    finally:
        fl._compiled_rhs = compiled
    t_py = float(np.mean([a for a, _ in times]))
    t_c = float(np.mean([b for _, b in times]))
    res = {"benchmark": "stability_orbit", "created": time.strftime("%Y-%m-%dT%H:%M:%S"),
           "machine": {"platform": platform.platform(), "cpus": os.cpu_count()},
           "grid_points": args.points, "mesh_hz": [5500, 5800],
           "roots": {k: (v / RPM).tolist() for k, v in roots.items()},
           "monodromy_evaluations": n_eval, "scan_seconds": t_new,
           "seconds_per_monodromy_compiled": t_c, "seconds_per_monodromy_python": t_py,
           "ratio_per_monodromy": t_py / t_c,
           "baseline_scan_seconds_extrapolated": t_py * n_eval,
           "ratio_scan": t_py * n_eval / t_new,
           "monodromy_relative_difference": max(diffs), "loadavg_before": load0,
           "loadavg_after_scan": load1, "loadavg_end": os.getloadavg()}
    out = ROOT / "benchmarks" / "results" / "stability_orbit.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(res, indent=2))
    print(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()
