"""Wall time of cvode, scipy BDF and newmark on the gear model at equal accuracy.

Model: the paper's assembly III with the time-varying line mesh
(``cases/paper/assembly_III_ltv.toml``) at 3000 rpm and 100 N m, 5 % modal damping, as the
DTE command integrates it (:mod:`gearsim.assembly.reduction`: elastic modal coordinates, rigid
drive-line rotation removed), in two sizes: all 91 elastic modes (up to 280 kHz) and the 43
modes below 20 kHz (``--max-frequency 20kHz``). Five mesh periods from the static state, 32
samples per period.

Every run's error is measured against a tight independent reference (scipy DOP853 at rtol
1e-12): ``max |x - x_ref| / max |x_ref - x0|`` over the modal state, and the same for the DTE.
The adaptive backends run at rtol 1e-8; newmark's fixed step is tuned (second-order rule, then
checked) until its state error is at most the larger of the adaptive errors. The headline
ratio is at equal accuracy (``equal_error`` in the JSON): both solvers run at rtol 1e-8 times
0.5, 0.7, 1, 1.4 and 2 (atol follows rtol); the target is scipy BDF's state error at rtol 1e-8;
each solver takes its run with the fewest steps among those whose error against the same
reference is at most the target (the error is not monotone in the tolerance; scipy's 1e-8
run qualifies by definition); then the two are timed alternately so that a change of load
hits both. Times are the best
of a few repeats after a warm-up (numba compilation excluded); the integrators limit BLAS to one
thread. Ratios are to scipy BDF measured in the same run. Output:
``benchmarks/results/ode_gear.json``.

Runs: ``cvode`` with the default linear solver (``"auto"``: ``"modal"`` on these modal models),
``cvode-dense`` and ``cvode-schur``. Wall and process CPU times are both recorded (the CPU-time
ratio is the fairer one on a shared machine).

Usage: ``python benchmarks/ode_gear.py [--periods 5] [--repeats 3] [--configs full 20kHz]
[--no-newmark]``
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

# One BLAS thread for the whole process, set before numpy loads OpenBLAS: the integrators
# limit BLAS to one thread anyway, but the error measurements between runs (``tr.x @ row``)
# woke OpenBLAS's worker threads, whose spin-wait then ran beside the next timed run (process
# CPU time above its wall time, and a sibling hyperthread taken).
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import gearsim  # noqa: E402
from gearsim.assembly.reduction import gear_system  # noqa: E402
from solvers.ode import compile_system, cvode_available  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from ode_harness import RTOL, compare_backends, versions  # noqa: E402

CASE = Path(__file__).resolve().parents[1] / "cases" / "paper" / "assembly_III_ltv.toml"
CONFIGS = {"full": None, "20kHz": 2.0e4}


def errors(tr, ref, x0, row):
    ex = float(np.max(np.abs(tr.x - ref.x)) / np.max(np.abs(ref.x - x0)))
    y, yr = tr.x @ row, ref.x @ row
    ey = float(np.max(np.abs(y - yr)) / np.max(np.abs(yr - yr[0])))
    return ex, ey


def bench(config, periods, repeats, have_cvode, newmark=True):
    model = gearsim.load(CASE).with_damping(0.05).lti
    gs = gear_system(model, 3000 * 2 * math.pi / 60, 100.0,
                     max_frequency=CONFIGS[config])
    m = compile_system(gs.system)
    row = gs.system.outputs["dte:mesh1"][0]
    x0 = m.static_state()
    T = gs.system.period

    def errs(tr, ref):
        ex, ey = errors(tr, ref, x0, row)
        return {"error": ex, "dte_error": ey}

    cvode_runs = [("cvode", None, {"linear_solver": "auto (modal)"}),
                  ("cvode-dense", {"linear_solver": "dense"}, {"linear_solver": "dense"}),
                  ("cvode-schur", {"linear_solver": "schur"}, {"linear_solver": "schur"})]
    runs, ratios, t_ref = compare_backends(
        m, x0, T, periods, repeats, have_cvode, errs, f"{config:6s}", cvode_runs,
        newmark_start=512, newmark_tries=8, cap=20.0,
        extra=lambda: {"load_avg_after": os.getloadavg()[0]}, newmark=newmark,
        matched=("cvode",) if have_cvode else ())
    eq = runs.pop("equal_error", None)
    out = {"config": config, "n_modes": int(gs.system.n), "max_frequency_hz": CONFIGS[config],
           "highest_mode_hz": float(gs.frequencies_hz[-1]), "low_rank_of_K_variation":
           m.low_rank, "period_s": T, "periods": periods,
           "reference": {"method": "scipy DOP853", "rtol": 1e-12, "wall_time_s": t_ref},
           "runs": runs, "speedup_vs_scipy_BDF": ratios,
           "speedup_cpu_vs_scipy_BDF": {k: v["speedup_cpu_vs_scipy_BDF"] for k, v in
                                        runs.items() if k != "scipy-BDF"}}
    if have_cvode:
        c = eq["cvode"]
        out["equal_error"] = {
            "method": "both solvers at rtol 1e-8 x (0.5, 0.7, 1, 1.4, 2); target: scipy BDF's "
                      f"error at rtol {RTOL:g}; each takes its run with the fewest steps among "
                      "those at most at the target; the two timed alternately, best of "
                      f"{repeats}",
            "load_avg_after": os.getloadavg()[0], "runs": eq,
            "speedup_vs_scipy_BDF": c["speedup_vs_scipy_BDF"],
            "speedup_cpu_vs_scipy_BDF": c["speedup_cpu_vs_scipy_BDF"]}
        out["target_cvode_5x_scipy_BDF_met"] = bool(c["speedup_vs_scipy_BDF"] >= 5.0)
        out["target_cvode_5x_scipy_BDF_met_cpu_time"] = bool(
            c["speedup_cpu_vs_scipy_BDF"] >= 5.0)
    return out


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--periods", type=int, default=5)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--configs", nargs="+", default=list(CONFIGS), choices=list(CONFIGS))
    p.add_argument("--no-newmark", action="store_true",
                   help="leave out newmark (its step tuning takes minutes on the full model)")
    p.add_argument("--out", default=str(Path(__file__).parent / "results" / "ode_gear.json"))
    a = p.parse_args(argv)
    have_cvode, why = cvode_available()
    if not have_cvode:
        print(f"cvode not available ({why}): timing scipy and newmark only")
    load0 = os.getloadavg()
    result = {"benchmark": "ode_gear", "case": str(CASE.relative_to(CASE.parents[2])),
              "date": time.strftime("%Y-%m-%dT%H:%M:%S"),
              "machine": {"platform": platform.platform(), "cpus": os.cpu_count(),
                          "processor": platform.processor(), "load_avg_before": load0},
              "versions": versions(have_cvode), "rtol": RTOL, "blas_threads": 1,
              "cases": [bench(c, a.periods, a.repeats, have_cvode, not a.no_newmark)
                        for c in a.configs]}
    path = Path(a.out)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(result, indent=2))
    for c in result["cases"]:
        if "equal_error" in c:
            e = c["equal_error"]
            print(f"{c['config']} ({c['n_modes']} modes): cvode vs scipy BDF at equal error "
                  f"{e['speedup_cpu_vs_scipy_BDF']:.2f}x CPU, {e['speedup_vs_scipy_BDF']:.2f}x "
                  f"wall (load {e['load_avg_after']:.1f})")
        print(f"{c['config']} ({c['n_modes']} modes): speed-up vs scipy BDF at rtol {RTOL:g} " +
              ", ".join(f"{k} {v:.2f}x" for k, v in c["speedup_vs_scipy_BDF"].items()) +
              "; by CPU time " + ", ".join(f"{k} {v:.2f}x" for k, v in
                                           c["speedup_cpu_vs_scipy_BDF"].items()))
    print(f"written {path}")
    return result


if __name__ == "__main__":
    main()
