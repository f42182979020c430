"""First-call cost of the main commands: a cold numba cache against the cache after setup
(``scripts/warm_cache.py``, the last step of ``scripts/setup.sh``), each in fresh processes.

For each command a fresh Python process imports gearsim, runs the command once (``first``) and
again in the same process (``second``: no compilation, no first-call caches); ``first -
second`` is what the first call pays on top of the work (numba compilation or cache loading,
lazy imports, work cached in the process); ``numba_compile_or_load`` is the time inside numba's
dispatcher during the first call (compiling, or loading from the cache and numba's one-off
code-generator start-up); wall and CPU time of the process (CPU time is the figure to read on a shared,
loaded machine). Two cache states, each a private ``NUMBA_CACHE_DIR``:

* ``cold``: an empty cache (a fresh clone without the warm-up);
* ``after_setup``: the cache that ``scripts/warm_cache.py --force`` wrote (its time reported).

Commands (shipped spur pair, 11 modes): ``build_model`` (load + the LTI model), ``dte`` (3000
rpm, 2 % damping, the default method), ``dte_transient_newmark``, ``runup`` (8000 -> 9000 rpm
in 0.02 s), ``demo`` (``gearsim demo``: the quick report). Goal (issue 12): first demo after
setup <= 25 s and no command paying more than 3 s of compilation after setup.

Output: ``benchmarks/results/cold_start.json``. Usage:
``python benchmarks/cold_start.py [--commands build_model,dte,...] [--skip-cold]``
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CASE = str(ROOT / "cases" / "spur_pair_involute.toml")

SETUP = f"""
import time, json, os, tempfile, contextlib, io
from numba.core import dispatcher as _d
NUMBA = [0.0, 0.0, 0]
_orig = _d.Dispatcher.compile
def _timed(self, sig):
    NUMBA[2] += 1
    t, c = time.perf_counter(), time.process_time()
    try:
        return _orig(self, sig)
    finally:
        NUMBA[2] -= 1
        if NUMBA[2] == 0:
            NUMBA[0] += time.perf_counter() - t
            NUMBA[1] += time.process_time() - c
_d.Dispatcher.compile = _timed
t_imp = time.perf_counter()
import gearsim
t_imp = time.perf_counter() - t_imp
CASE = {CASE!r}
"""

COMMANDS = {
    "build_model": "m = gearsim.load(CASE); m.lti",
    "dte": "gearsim.load(CASE).dte('3000 rpm', damping=0.02)",
    "dte_transient_newmark": "gearsim.load(CASE).dte('3000 rpm', damping=0.02, "
                             "backend='newmark', method='transient')",
    "runup": "gearsim.load(CASE).runup('8000 rpm', '9000 rpm', '0.02 s', damping=0.05, "
             "progress=False)",
    "demo": "from gearsim.cli import main\n"
            "with contextlib.redirect_stdout(io.StringIO()):\n"
            "    main(['demo', '--out', tempfile.mkdtemp()])",
}

RUN = """
def call():
{body}
t, c = time.perf_counter(), time.process_time(); call()
first, first_cpu = time.perf_counter() - t, time.process_time() - c
numba_s, numba_cpu = NUMBA[0], NUMBA[1]
t, c = time.perf_counter(), time.process_time(); call()
second, second_cpu = time.perf_counter() - t, time.process_time() - c
print("RESULT " + json.dumps({{"import_s": t_imp, "first_s": first, "second_s": second,
                               "first_cpu_s": first_cpu, "second_cpu_s": second_cpu,
                               "numba_compile_or_load_s": numba_s,
                               "numba_compile_or_load_cpu_s": numba_cpu}}))
"""


def run_command(name, cache_dir):
    body = "\n".join("    " + line for line in COMMANDS[name].splitlines())
    code = SETUP + RUN.format(body=body)
    env = {**os.environ, "NUMBA_CACHE_DIR": cache_dir, "MPLBACKEND": "Agg",
           "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    t = time.perf_counter()
    p = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                       cwd=str(ROOT))
    wall = time.perf_counter() - t
    line = [s for s in p.stdout.splitlines() if s.startswith("RESULT ")]
    if p.returncode or not line:
        return {"error": (p.stderr or p.stdout)[-500:], "process_wall_s": wall}
    d = json.loads(line[-1][7:])
    d["process_wall_s"] = wall
    d["first_call_overhead_s"] = d["first_s"] - d["second_s"]
    d["first_call_overhead_cpu_s"] = d["first_cpu_s"] - d["second_cpu_s"]
    return d


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--commands", default=",".join(COMMANDS))
    ap.add_argument("--skip-cold", action="store_true", help="only the cache after setup")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "cold_start.json"))
    args = ap.parse_args(argv)
    names = [c for c in args.commands.split(",") if c]
    for c in names:
        if c not in COMMANDS:
            ap.error(f"--commands: {c!r} is not one of {', '.join(COMMANDS)}")
    res = {"commands": {}, "machine": {"platform": platform.platform(),
                                       "cpu_count": os.cpu_count(),
                                       "python": platform.python_version(),
                                       "load_average_1min_start": os.getloadavg()[0]}}
    with tempfile.TemporaryDirectory() as warm_dir:
        env = {**os.environ, "NUMBA_CACHE_DIR": warm_dir, "MPLBACKEND": "Agg"}
        t = time.perf_counter()
        subprocess.run([sys.executable, str(ROOT / "scripts" / "warm_cache.py"), "--force",
                        "--quiet"], env=env, check=True, capture_output=True, cwd=str(ROOT))
        res["warm_cache_s"] = time.perf_counter() - t
        for c in names:
            d = {"after_setup": run_command(c, warm_dir)}
            if not args.skip_cold:
                with tempfile.TemporaryDirectory() as cold_dir:
                    d["cold"] = run_command(c, cold_dir)
            res["commands"][c] = d
            print(c, json.dumps(d), flush=True)
    res["machine"]["load_average_1min_end"] = os.getloadavg()[0]
    after = [d["after_setup"] for d in res["commands"].values() if "first_s" in d["after_setup"]]
    res["max_first_call_overhead_after_setup_s"] = max(
        (d["first_call_overhead_s"] for d in after), default=None)
    res["max_first_call_overhead_after_setup_cpu_s"] = max(
        (d["first_call_overhead_cpu_s"] for d in after), default=None)
    res["max_numba_compile_or_load_after_setup_s"] = max(
        (d["numba_compile_or_load_s"] for d in after), default=None)
    res["max_numba_compile_or_load_after_setup_cpu_s"] = max(
        (d["numba_compile_or_load_cpu_s"] for d in after), default=None)
    if "demo" in res["commands"] and "first_s" in res["commands"]["demo"]["after_setup"]:
        res["demo_first_after_setup_s"] = res["commands"]["demo"]["after_setup"]["first_s"]
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(res, indent=2) + "\n")
    print(json.dumps(res, indent=2))


if __name__ == "__main__":
    main()
