"""Every row of issue 12's table in one run: each row's benchmark, new method against its
baseline in the same process, one after the other on the same machine.

The rows and their scripts (each writes its own JSON under ``benchmarks/results/``; this
driver runs them in turn, then gathers their JSON, the summary lines they printed, their wall
time and the load average into ``benchmarks/results/issue12.json``):

===================================  ======================================================
row                                  script (baseline measured beside the new method)
===================================  ======================================================
steady-state DTE, 3000 rpm           ``dte_steady_state.py`` (transient until steady)
run-up 2000 -> 30000 rpm in 0.5 s    ``runup.py`` (the path before; a bare numba loop)
first command after setup            ``cold_start.py`` (a cold numba cache)
CVODE against SciPy BDF              ``ode_gear.py --no-newmark`` (SciPy BDF, equal error)
DTE default sampling                 ``dte_sampling.py`` (32 samples; a converged run)
``gearsim sweep`` default point      ``hb_gear.py --default-point 48`` (the HB solve alone;
                                     the Hill point)
stability chart on an orbit          ``stability_orbit.py`` (the DOP853 scan)
===================================  ======================================================

Usage: ``python benchmarks/issue12.py [--rows steady,runup,...] [--quick]``. ``--quick``
passes each script its short options (fewer repeats, no cold cache, no DOP853 scan) for a
smoke run; the figures of ``docs/performance.md`` come from the full run. The whole run
takes about 10-15 minutes on the 2-core machine (the cold-cache start-up alone several).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"

#: row -> (script, full arguments, quick arguments, the JSON the script writes, the goal)
ROWS = {
    "steady": ("dte_steady_state.py", [], ["--repeats", "1"], "dte_steady_state.json",
               "<= 0.2 s of integration, DTE within 1e-6 of its peak-to-peak"),
    "runup": ("runup.py", ["--repeats", "3"], ["--repeats", "1", "--no-reference"], "runup.json",
              "<= 1 s; per step within 3x of a bare numba loop"),
    "cold_start": ("cold_start.py", [], ["--skip-cold", "--commands", "build_model,dte"],
                   "cold_start.json",
                   "first demo after setup <= 25 s; <= 3 s of compilation after setup"),
    "cvode": ("ode_gear.py", ["--no-newmark"], ["--no-newmark", "--repeats", "1"],
              "ode_gear.json", ">= 5x SciPy BDF at equal accuracy, 43 and 91 modes"),
    "sampling": ("dte_sampling.py", [], ["--repeats", "1"], "dte_sampling.json",
                 "default peak-to-peak within 1 % of converged"),
    "sweep_point": ("hb_gear.py", ["--default-point", "48"], ["--default-point", "8"],
                    "hb_gear_default_point.json", "<= 60 ms per speed with the same checks"),
    "stability_orbit": ("stability_orbit.py", [], ["--no-dop853-scan"], "stability_orbit.json",
                        "the 476 s boundary scan <= 30 s"),
}

#: Printed lines kept as the row's summary: those with a ratio, a goal or a verdict in them.
SUMMARY_WORDS = ("x ", "x,", "x)", "×", "ratio", "goal", "met", "speed-up", "per speed",
                 "per step", "within", "written")


def run_row(name: str, quick: bool) -> dict:
    """Run one row's script in a fresh process; return what it printed and wrote."""
    script, full, short, json_name, goal = ROWS[name]
    cmd = [sys.executable, str(ROOT / "benchmarks" / script), *(short if quick else full)]
    print(f"[issue12] {name}: {' '.join(cmd[1:])}", flush=True)
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True,
                          env={**os.environ, "MPLBACKEND": "Agg"})
    wall = time.perf_counter() - t0
    lines = proc.stdout.splitlines()
    summary = [ln for ln in lines if any(w in ln for w in SUMMARY_WORDS)][-12:]
    for ln in summary:
        print(f"    {ln}")
    row = {"row": name, "script": script, "arguments": cmd[2:], "goal": goal,
           "returncode": proc.returncode, "wall_s": wall, "load_avg_before": load0,
           "load_avg_after": os.getloadavg()[0], "summary": summary}
    if proc.returncode != 0:
        row["stderr_tail"] = proc.stderr.splitlines()[-20:]
        print(f"    FAILED (exit {proc.returncode}): " + " | ".join(row["stderr_tail"][-3:]))
        return row
    path = RESULTS / json_name
    if path.exists() and path.stat().st_mtime >= time.time() - wall - 1.0:
        row["result"] = json.loads(path.read_text())
    else:
        row["result"] = None
        print(f"    (no fresh {path.name} written)")
    return row


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rows", default=",".join(ROWS),
                    help="comma-separated subset of: " + ", ".join(ROWS))
    ap.add_argument("--quick", action="store_true", help="short options for each script")
    ap.add_argument("--out", default=str(RESULTS / "issue12.json"))
    a = ap.parse_args(argv)
    names = [r.strip() for r in a.rows.split(",") if r.strip()]
    unknown = [r for r in names if r not in ROWS]
    if unknown:
        ap.error(f"--rows: unknown {', '.join(unknown)}; allowed: {', '.join(ROWS)}")
    t0 = time.perf_counter()
    rows = [run_row(n, a.quick) for n in names]
    out = {"benchmark": "issue12", "date": time.strftime("%Y-%m-%dT%H:%M:%S"),
           "quick": a.quick, "wall_s": time.perf_counter() - t0,
           "machine": {"platform": platform.platform(), "cpus": os.cpu_count(),
                       "processor": platform.processor()},
           "rows": rows}
    path = Path(a.out)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out, indent=2))
    failed = [r["row"] for r in rows if r["returncode"] != 0]
    print(f"[issue12] {len(rows)} rows in {out['wall_s']:.0f} s"
          + (f"; failed: {', '.join(failed)}" if failed else "") + f"; written {path}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
