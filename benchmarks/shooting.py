"""Periodic steady state: shooting (one linear solve with the monodromy) against the transient
method (integrate period by period until the section repeats), measured in the same run.

Model: :func:`solvers.ode.examples.random_ltv` with ``--modes`` DOF (default 11), natural
frequencies 0.3..30 times the base frequency, Rayleigh damping ``--zeta`` (default 2 %): the
slowest mode decays by only ``exp(-2 pi 0.3 zeta)`` per period, so the transient needs hundreds
of periods. Both methods start from the static state; the transient uses CVODE (scipy BDF if
scikits.odes is missing) at ``--rtol`` with section tolerance ``--tol``. Reported: wall time of
each (best of ``--repeats`` after a warm-up, numba compilation excluded), their ratio, the
periods the transient integrated, the largest Floquet multiplier, and the difference of the two
sampled orbits relative to the peak-to-peak of the output ``coupling0`` and of the state.

Output: ``benchmarks/results/shooting.json``. Usage:
``python benchmarks/shooting.py [--modes 11] [--zeta 0.02] [--repeats 1]``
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

from solvers.ode import compile_system, cvode_available  # noqa: E402
from solvers.ode.examples import random_ltv  # noqa: E402
from solvers.shooting import periodic_orbit  # noqa: E402
from solvers.steady_state import steady_state  # noqa: E402


def best_of(fn, repeats):
    best, out = np.inf, None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--modes", type=int, default=11)
    ap.add_argument("--zeta", type=float, default=0.02)
    ap.add_argument("--rtol", type=float, default=1e-9)
    ap.add_argument("--tol", type=float, default=1e-7)
    ap.add_argument("--samples", type=int, default=64)
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--out", default=str(Path(__file__).resolve().parent / "results"
                                         / "shooting.json"))
    args = ap.parse_args(argv)

    s = random_ltv(n=args.modes, zeta=args.zeta, seed=0)
    m = compile_system(s)
    backend = "cvode" if cvode_available()[0] else "scipy"
    # warm-up (numba compilation of both paths)
    periodic_orbit(random_ltv(n=2, zeta=0.2, n_tau=8), samples=4)
    steady_state(random_ltv(n=2, zeta=0.2, n_tau=8), backend=backend, tol=1e-4)

    t_shoot, orb = best_of(lambda: periodic_orbit(m, samples=args.samples), args.repeats)
    t_tr, ss = best_of(lambda: steady_state(m, backend=backend, rtol=args.rtol, tol=args.tol,
                                            samples=args.samples, max_periods=5000),
                       args.repeats)
    y_o, y_s = orb.output("coupling0"), ss.output("coupling0")
    ptp = float(np.ptp(y_o))
    d_out = float(np.max(np.abs(y_o - y_s)) / ptp)
    d_state = float(np.max(np.abs(orb.x - ss.x)) / np.max(np.ptp(orb.x, axis=0)))
    res = {
        "model": f"random_ltv(n={args.modes}, zeta={args.zeta}, seed=0)",
        "omega_rad_s": s.omega, "period_s": s.period, "samples": args.samples,
        "shooting": {"method": orb.method, "backend": orb.backend, "wall_time_s": t_shoot,
                     "closure": orb.closure, "max_multiplier": orb.max_multiplier},
        "transient": {"backend": ss.backend, "rtol": args.rtol, "tol": args.tol,
                      "periods": ss.n_periods, "wall_time_s": t_tr},
        "ratio_transient_over_shooting": t_tr / t_shoot,
        "difference_rel_peak_to_peak": {"output_coupling0": d_out, "state": d_state},
        "machine": {"platform": platform.platform(), "processor": platform.processor(),
                    "cpu_count": os.cpu_count(), "python": platform.python_version()},
        "repeats": args.repeats,
    }
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(res, indent=2) + "\n")
    print(f"shooting  {t_shoot * 1e3:8.1f} ms  (max |mu| = {orb.max_multiplier:.4f})")
    print(f"transient {t_tr * 1e3:8.1f} ms  ({ss.n_periods} periods, {ss.backend}, "
          f"rtol {args.rtol:g}, tol {args.tol:g})")
    print(f"ratio {t_tr / t_shoot:.1f}x; orbits differ by {d_out:.2e} of the output's "
          f"peak-to-peak ({d_state:.2e} of the state's)")
    print(f"wrote {args.out}")
    return res


if __name__ == "__main__":
    main()
