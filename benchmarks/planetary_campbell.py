"""Campbell diagram and NLTV branch of a planetary set with the carrier-frame terms, each against
the same job without them in the same run.

Run:  python benchmarks/planetary_campbell.py [--repeats N]

NLTV: ``nltv_branch`` 2300..2700 rpm of the sun (5-point step limit), 14 modes, H = 10, 2 %
modal damping, 50 N m, no stability, with the case's terms and with
``carrier_frame_terms = false``; CPU per branch point (the branches have their own step
control, so their lengths differ a little).

``model.campbell("0:20000:41 rpm", n_modes=20)`` on cases/planetary/three_planet.toml (34
elastic modes; 20 tracked, crossings with mesh and shaft orders 1..3 refined by Brent's method
where the frequencies move), one BLAS thread, old/new alternated, best of ``repeats``; CPU
(``time.process_time``) and wall times and the load average before and after are recorded.
Ratio = with terms / at rest.

Results: benchmarks/results/planetary_campbell.json.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
import warnings
from pathlib import Path

import scipy.linalg  # noqa: F401  -- loaded before BLAS thread limits
from threadpoolctl import threadpool_limits

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    import gearsim
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = gearsim.load(ROOT / "cases" / "planetary" / "three_planet.toml")
    model.lti
    load_before = os.getloadavg()
    runs = {"at_rest": [], "frame_terms": []}
    with threadpool_limits(1):
        model.campbell("0:20000:5 rpm", n_modes=20)          # warm-up
        for _ in range(args.repeats):
            for key, frame in (("at_rest", False), ("frame_terms", None)):
                c0, w0 = time.process_time(), time.perf_counter()
                d = model.campbell("0:20000:41 rpm", n_modes=20, frame_terms=frame)
                runs[key].append({"cpu_s": time.process_time() - c0,
                                  "wall_s": time.perf_counter() - w0,
                                  "crossings": len(d.crossings),
                                  "min_mac": float(d.mac_min.min())})
    best = {k: min(v, key=lambda r: r["cpu_s"]) for k, v in runs.items()}
    nltv = _nltv(model, args.repeats)
    out = {"job": "campbell 3-planet set, 41 speeds, 20 modes", "runs": runs, "best": best,
           "ratio_cpu": best["frame_terms"]["cpu_s"] / best["at_rest"]["cpu_s"],
           "nltv": nltv,
           "load_average_before": load_before, "load_average_after": os.getloadavg()}
    path = ROOT / "benchmarks" / "results" / "planetary_campbell.json"
    path.parent.mkdir(exist_ok=True)
    path.write_text(json.dumps(out, indent=1))
    for k, r in best.items():
        print(f"{k:12s} cpu {r['cpu_s']:.3f} s  wall {r['wall_s']:.3f} s  "
              f"crossings {r['crossings']}  min MAC {r['min_mac']:.4f}")
    print(f"ratio (CPU) {out['ratio_cpu']:.2f}")
    for k in ("without", "with"):
        r = nltv[k]
        print(f"NLTV {k:8s} frame terms: {r['points']} points, {r['cpu_per_point_s'] * 1e3:.1f} "
              f"ms CPU per point")
    print(f"NLTV ratio (CPU per point) {nltv['ratio_cpu_per_point']:.2f}; load {load_before} -> "
          f"{out['load_average_after']}; written {path}")
    return 0


def _nltv(model, repeats):
    import math
    from gearsim.analyses.hb_sweep.model import SweepSettings, build_speed_model
    from gearsim.analyses.hb_sweep.solve import nltv_branch
    rpm = math.pi / 30
    kw = dict(modes=14, harmonics=10, torque=50.0, check_raise=0, stability="none",
              nonlinear=True)
    m = model.with_damping(0.02)
    sms = {"with": build_speed_model(m.case, SweepSettings(**kw)),
           "without": build_speed_model(m.with_changes(
               {"planetary[0].carrier_frame_terms": False}).case, SweepSettings(**kw))}
    res = {k: [] for k in sms}
    with threadpool_limits(1):
        for _ in range(repeats):
            for k, sm in sms.items():
                c0 = time.process_time()
                n = len(list(nltv_branch(sm, 2300 * rpm, 2700 * rpm, 5)))
                res[k].append({"points": n, "cpu_s": time.process_time() - c0})
    best = {k: min(v, key=lambda r: r["cpu_s"] / r["points"]) for k, v in res.items()}
    for r in best.values():
        r["cpu_per_point_s"] = r["cpu_s"] / r["points"]
    best["ratio_cpu_per_point"] = (best["with"]["cpu_per_point_s"]
                                   / best["without"]["cpu_per_point_s"])
    best["runs"] = res
    return best


if __name__ == "__main__":
    sys.exit(main())
