"""DTE samples per mesh cycle: the default chosen from the retained modes and the stiffness
steps against the former fixed default of 32, measured in the same run (issue 12, the DTE
sampling row).

Cases:

* ``tests/stepwise_pair_6k7.toml`` at 600 rpm (the issue's own kind of pair: a stepwise line
  mesh, the mesh mode at 6676 Hz, modes to 10 kHz retained);
* ``cases/spur_pair_involute.toml`` at 3000 rpm, 150 N m, 2 % modal damping (the shipped pair).

For each: the DTE peak-to-peak at 32 samples, at the default (and the reason it gives), and at
twice the default (the converged reference), the relative errors against the reference, and
the time of each call (best of ``--repeats`` after a warm-up). The accuracy goal is the issue's:
the default within 1 % of converged. The 32-sample runs warn (``ResolutionWarning``); the
warning text is recorded.

Output: ``benchmarks/results/dte_sampling.json``. Usage:
``python benchmarks/dte_sampling.py [--repeats 2]``
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import gearsim  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
CASES = {
    "stepwise_pair_6k7": (ROOT / "tests" / "stepwise_pair_6k7.toml", "600 rpm", None, None,
                          {"max_frequency": "10 kHz"}),
    "spur_pair_involute": (ROOT / "cases" / "spur_pair_involute.toml", "3000 rpm", "150 N*m",
                           0.02, {}),
}


def timed(model, speed, torque, samples, kw, repeats):
    """``(best wall time [s], best CPU time [s], result, warning texts)`` of ``model.dte``."""
    best_w = best_c = float("inf")
    res, texts = None, []
    for _ in range(repeats):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            c0, w0 = time.process_time(), time.perf_counter()
            res = model.dte(speed, torque, samples=samples, progress=False, **kw)
            best_w = min(best_w, time.perf_counter() - w0)
            best_c = min(best_c, time.process_time() - c0)
        texts = sorted({str(w.message) for w in caught})
    return best_w, best_c, res, texts


def one(name, repeats):
    path, speed, torque, damping, kw = CASES[name]
    model = gearsim.load(path)
    if damping is not None:
        model = model.with_damping(damping)
    model.dte(speed, torque, samples=32, progress=False, **kw)          # warm-up
    out = {"case": name, "speed": speed, "torque": torque, "damping": damping}
    w, c, default, _ = timed(model, speed, torque, None, kw, repeats)
    n_default = int(default.settings["samples"])
    mesh = default.meshes[0]
    rows = {}
    for label, samples in (("fixed_32", 32), ("default", None), ("reference", 2 * n_default)):
        w, c, r, texts = timed(model, speed, torque, samples, kw, repeats)
        rows[label] = {"samples": int(r.settings["samples"]),
                       "dte_peak_to_peak_m": float(r.mesh_summary(mesh)["dte_peak_to_peak"]),
                       "wall_s": w, "cpu_s": c, "warnings": texts}
    ref = rows["reference"]["dte_peak_to_peak_m"]
    for row in rows.values():
        row["error_rel_reference"] = abs(row["dte_peak_to_peak_m"] - ref) / ref
    out.update(rows)
    out["default_reason"] = default.settings.get("samples_reason", "")
    out["default_within_1_percent"] = rows["default"]["error_rel_reference"] <= 0.01
    out["time_ratio_default_over_32"] = rows["default"]["wall_s"] / rows["fixed_32"]["wall_s"]
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=2)
    args = ap.parse_args(argv)
    results = {"machine": platform.platform(), "cpus": os.cpu_count(),
               "load_average_before": list(os.getloadavg()),
               "cases": [one(name, args.repeats) for name in CASES]}
    results["load_average_after"] = list(os.getloadavg())
    os.makedirs(ROOT / "benchmarks" / "results", exist_ok=True)
    path = ROOT / "benchmarks" / "results" / "dte_sampling.json"
    path.write_text(json.dumps(results, indent=2) + "\n")
    print(json.dumps(results, indent=2))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
