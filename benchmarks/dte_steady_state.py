"""`model.dte` steady state on the shipped spur pair: shooting (the default for the LTV model)
against the transient method (the previous default: integrate period by period until the
Poincare section repeats), measured in the same run.

Shooting is timed twice: with its default propagators (sixth-order Magnus,
:meth:`solvers.floquet.MagnusMonodromy.propagators`) and with the 8th-order Gauss-Legendre
propagators it used before (``solvers.shooting.DEFAULT_PROPAGATOR = "gauss"``), whose cost grows
with the default samples per mesh period (256 on this pair since the resolution rule).

Case: ``cases/spur_pair_involute.toml`` (11 elastic modes) at 3000 rpm, 150 N m, 2 % modal
damping (issue 12, first row: goal <= 0.2 s of solving, the same DTE to 1e-6 of its
peak-to-peak). Both runs use the same reduced system; the times are those of the steady-state
solve (``DTEResult.wall_time``, best of ``--repeats`` after a warm-up that compiles the numba
kernels) and of the whole call. Also reported: the periods the transient integrated, the
orbit's largest Floquet multiplier, and the largest difference of the two DTE traces relative
to the peak-to-peak.

Output: ``benchmarks/results/dte_steady_state.json``. Usage:
``python benchmarks/dte_steady_state.py [--repeats 3] [--speed "3000 rpm"]``
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import gearsim  # noqa: E402
import solvers.shooting  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def run(method, model, speed, repeats):
    best, best_call, res = np.inf, np.inf, None
    for _ in range(repeats):
        t0 = time.perf_counter()
        r = model.dte(speed, "150 N*m", method=method, progress=False)
        call = time.perf_counter() - t0
        if r.wall_time < best:
            best, res = r.wall_time, r
        best_call = min(best_call, call)
    return best, best_call, res


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--speed", default="3000 rpm")
    args = ap.parse_args(argv)
    model = gearsim.load(ROOT / "cases" / "spur_pair_involute.toml").with_damping(0.02)
    model.dte(args.speed, "150 N*m", progress=False)           # warm-up: numba compiles
    model.dte(args.speed, "150 N*m", method="transient", progress=False)
    t_s, call_s, shoot = run("shooting", model, args.speed, args.repeats)
    solvers.shooting.DEFAULT_PROPAGATOR = "gauss"
    try:
        model.dte(args.speed, "150 N*m", progress=False)       # warm-up of the Gauss kernel
        t_g, call_g, gauss = run("shooting", model, args.speed, args.repeats)
    finally:
        solvers.shooting.DEFAULT_PROPAGATOR = "magnus"
    t_t, call_t, trans = run("transient", model, args.speed, args.repeats)
    mesh = shoot.meshes[0]
    ptp = float(np.ptp(trans.dte[mesh]))
    diff = float(np.abs(shoot.dte[mesh] - trans.dte[mesh]).max()) / ptp
    diff_g = float(np.abs(shoot.dte[mesh] - gauss.dte[mesh]).max()) / ptp
    out = {"case": "spur_pair_involute", "speed": args.speed, "torque": "150 N*m",
           "damping": 0.02, "machine": platform.platform(), "cpus": os.cpu_count(),
           "samples": int(shoot.dte[mesh].size), "propagators": shoot.backend,
           "shooting_solve_s": t_s, "shooting_call_s": call_s,
           "shooting_gauss_solve_s": t_g, "shooting_gauss_call_s": call_g,
           "gauss_over_magnus_solve": t_g / t_s,
           "dte_difference_magnus_gauss_rel_ptp": diff_g,
           "transient_solve_s": t_t, "transient_call_s": call_t,
           "solve_ratio": t_t / t_s, "call_ratio": call_t / call_s,
           "transient_periods": int(trans.n_periods), "transient_backend": trans.backend,
           "max_multiplier": shoot.max_multiplier, "dte_difference_rel_ptp": diff,
           "dte_peak_to_peak_m": ptp}
    os.makedirs(ROOT / "benchmarks" / "results", exist_ok=True)
    path = ROOT / "benchmarks" / "results" / "dte_steady_state.json"
    path.write_text(json.dumps(out, indent=2) + "\n")
    print(json.dumps(out, indent=2))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
