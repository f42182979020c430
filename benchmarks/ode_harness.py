"""The comparison both ODE benchmarks run (benchmarks/ode.py, benchmarks/ode_gear.py): every
backend on one compiled system at equal accuracy, against a tight DOP853 reference, with
newmark's step tuned to the adaptive backends' error; times are best-of-repeats, ratios are to
scipy BDF measured in the same run."""

from __future__ import annotations

import platform
import time

import numpy as np

from solvers.ode import cvode_libraries, integrate

RTOL = 1e-8


def timed(fn, repeats, cap=5.0, cpu=None):
    """Best wall time of ``repeats`` calls (fewer once one call exceeds ``cap`` s) and the last
    result; with a list ``cpu``, the best process CPU time is appended to it (less sensitive
    than wall time to other jobs on a loaded machine)."""
    best, best_cpu, out = np.inf, np.inf, None
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        best = min(best, time.perf_counter() - t0)
        best_cpu = min(best_cpu, time.process_time() - c0)
        if best > cap:
            break
    if cpu is not None:
        cpu.append(best_cpu)
    return best, out


def versions(have_cvode) -> dict:
    import numba
    import scipy
    out = {"python": platform.python_version(), "numpy": np.__version__,
           "scipy": scipy.__version__, "numba": numba.__version__}
    if have_cvode:
        from importlib.metadata import version
        out["scikits.odes"] = version("scikits.odes")
        out["sundials_libraries"] = cvode_libraries()
    return out


#: Tolerances (times RTOL) at which :func:`equal_accuracy` runs every solver.
RTOL_GRID = (0.5, 0.7, 1.0, 1.4, 2.0)


def equal_accuracy(m, x0, T, periods, repeats, errors, ref, cvode_runs, label):
    """scipy BDF and the ``cvode_runs`` at equal accuracy.

    Every solver runs at the same tolerances ``RTOL * RTOL_GRID`` (atol follows rtol); the
    target is scipy BDF's error at ``RTOL``; each solver takes, among its own runs whose error
    is at most the target, the one with the fewest steps (the error is not monotone in the
    tolerance, so neither the loosest nor the nominal tolerance is the cheapest; scipy's run at
    ``RTOL`` qualifies by definition, and both get the same choice). The chosen runs are then
    timed alternately ``repeats`` times (best CPU and wall time of each), so that load changes
    hit both alike. Returns a dict per run, each with its ``work_precision`` points.
    """
    t_eval = np.linspace(0.0, periods * T, 32 * periods + 1)
    span = (0.0, t_eval[-1])

    def run(backend, rtol, options=None):
        return integrate(m, span, x0, backend=backend, t_eval=t_eval, rtol=rtol,
                         options=options)

    solvers = [("scipy-BDF", "scipy", None, {})] + [(name, "cvode", options, fields)
                                                   for name, options, fields in cvode_runs]
    curves = {}
    for name, backend, options, _ in solvers:
        pts = []
        for f in RTOL_GRID:
            tr = run(backend, RTOL * f, options)
            pts.append({"rtol": RTOL * f, "error": errors(tr, ref)["error"],
                        "n_steps": tr.n_steps})
        curves[name] = pts
    target = next(p["error"] for p in curves["scipy-BDF"] if p["rtol"] == RTOL)
    plan = []
    for name, backend, options, fields in solvers:
        ok = [p for p in curves[name] if p["error"] <= target]
        if not ok:
            raise RuntimeError(f"{name}: no tolerance of {RTOL_GRID} x {RTOL:g} reached the "
                               f"error {target:.3g}: {curves[name]}")
        pick = min(ok, key=lambda p: p["n_steps"])
        plan.append((name, backend, pick["rtol"], options,
                     {"work_precision": curves[name], "target_error": target, **fields}))
    best = {name: [np.inf, np.inf, None] for name, *_ in plan}
    for _ in range(repeats):
        for name, backend, rtol, options, _f in plan:
            t0, c0 = time.perf_counter(), time.process_time()
            tr = run(backend, rtol, options)
            b = best[name]
            b[0] = min(b[0], time.perf_counter() - t0)
            b[1] = min(b[1], time.process_time() - c0)
            b[2] = tr
    out = {}
    for name, backend, rtol, options, fields in plan:
        wall, cpu, tr = best[name]
        out[name] = {"rtol": rtol, "wall_time_s": wall, "cpu_time_s": cpu,
                     **errors(tr, ref), "n_steps": tr.n_steps,
                     "n_rhs": tr.stats.get("n_rhs"), **fields}
    base = out["scipy-BDF"]
    for name, v in out.items():
        v["speedup_vs_scipy_BDF"] = base["wall_time_s"] / v["wall_time_s"]
        v["speedup_cpu_vs_scipy_BDF"] = base["cpu_time_s"] / v["cpu_time_s"]
        print(f"  {label} equal error {name:12s} rtol {v['rtol']:.3g}  {v['wall_time_s']:7.3f} s"
              f" (cpu {v['cpu_time_s']:7.3f} s)  error {v['error']:.3e}  steps {v['n_steps']}"
              f"  x{v['speedup_cpu_vs_scipy_BDF']:.2f} cpu, x{v['speedup_vs_scipy_BDF']:.2f} "
              "wall", flush=True)
    return out


def compare_backends(m, x0, T, periods, repeats, have_cvode, errors, label, cvode_runs,
                     newmark_start=4000, newmark_tries=6, cap=5.0, extra=lambda: {},
                     newmark=True, matched=()):
    """Time scipy BDF, the ``cvode_runs`` ``(name, options, fields)`` and tuned newmark.

    ``errors(trajectory, reference) -> dict`` (its ``"error"`` entry is the accuracy every backend
    is held to). Returns ``(runs, speedups vs scipy BDF, reference wall time)``; each run also
    has ``cpu_time_s`` and ``speedup_cpu_vs_scipy_BDF`` (process CPU time). ``newmark=False``
    leaves out the (slow, tuned) newmark run. ``matched``: names of ``cvode_runs`` also run at
    scipy BDF's error (:func:`equal_accuracy`), under ``runs["equal_error"]``.
    """
    t_eval = np.linspace(0.0, periods * T, 32 * periods + 1)
    span = (0.0, t_eval[-1])

    def run(backend, **kw):
        return integrate(m, span, x0, backend=backend, t_eval=t_eval, **kw)

    # warm-up: numba compilation and imports outside the timings
    for b in (["cvode"] if have_cvode else []) + ["scipy", "newmark"]:
        integrate(m, (0.0, 0.05 * T), x0, backend=b)
    t_ref, ref = timed(lambda: run("scipy", rtol=1e-12, options={"method": "DOP853"}), 1, cap)
    runs = {}

    def record(name, fn, **fields):
        cpu = []
        wall, tr = timed(fn, repeats, cap, cpu)
        err = errors(tr, ref)
        runs[name] = {"wall_time_s": wall, "cpu_time_s": cpu[0], **err, "n_steps": tr.n_steps,
                      "n_rhs": tr.stats.get("n_rhs"), "n_lu": tr.stats.get("n_lu"),
                      **extra(), **fields}
        print(f"  {label} {name:24s} {wall:8.3f} s (cpu {cpu[0]:7.3f} s)  "
              + "  ".join(f"{k} {v:.2e}" for k, v in err.items()) + f"  steps {tr.n_steps}",
              flush=True)

    record("scipy-BDF", lambda: run("scipy", rtol=RTOL), rtol=RTOL)
    if have_cvode:
        for name, options, fields in cvode_runs:
            record(name, lambda o=options: run("cvode", rtol=RTOL, options=o), rtol=RTOL,
                   **fields)
    base_cpu = runs["scipy-BDF"]["cpu_time_s"]
    for k, v in runs.items():
        v["speedup_cpu_vs_scipy_BDF"] = base_cpu / v["cpu_time_s"]
    eq = None
    if have_cvode and matched:
        eq = equal_accuracy(m, x0, T, periods, repeats, errors, ref,
                            [c for c in cvode_runs if c[0] in matched], label)
    if not newmark:
        base = runs["scipy-BDF"]["wall_time_s"]
        ratios = {k: base / v["wall_time_s"] for k, v in runs.items() if k != "scipy-BDF"}
        if eq is not None:
            runs["equal_error"] = eq
        return runs, ratios, t_ref
    target = max(r["error"] for r in runs.values())
    h = T / newmark_start
    tuning = []
    for _ in range(newmark_tries):
        e = errors(run("newmark", options={"step": h}), ref)["error"]
        tuning.append({"step": h, "steps_per_period": T / h, "error": e})
        if e <= target:
            break
        h = T / np.ceil(T / (0.85 * h * np.sqrt(target / e)))
    record("newmark", lambda: run("newmark", options={"step": h}), step=h,
           steps_per_period=T / h, target_error=target, tuning=tuning)
    runs["newmark"]["speedup_cpu_vs_scipy_BDF"] = base_cpu / runs["newmark"]["cpu_time_s"]
    base = runs["scipy-BDF"]["wall_time_s"]
    ratios = {k: base / v["wall_time_s"] for k, v in runs.items() if k != "scipy-BDF"}
    if eq is not None:
        runs["equal_error"] = eq
    return runs, ratios, t_ref
