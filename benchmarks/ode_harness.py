"""The comparison both ODE benchmarks run (benchmarks/ode.py, benchmarks/ode_gear.py): every
backend on one compiled system at equal accuracy, against a tight DOP853 reference, with
newmark's step tuned to the adaptive backends' error; times are best-of-repeats, ratios are to
scipy BDF measured in the same run."""

from __future__ import annotations

import platform
import time

import numpy as np

from solvers.ode import integrate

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
    return out


def match_error(run_rtol, error_of, target, rtol0, err0, tries=6):
    """The loosest rtol (atol follows it) found whose error is at most ``target``.

    ``run_rtol(rtol) -> trajectory``, ``error_of(trajectory) -> float``; starts from the
    measured ``err0`` at ``rtol0`` and assumes the error proportional to the tolerance,
    aiming 5 % below the target (then 10 % below the last miss). Returns
    ``(rtol, error, tuning)`` with every try.
    """
    tuning = [{"rtol": rtol0, "error": err0}]
    best = (rtol0, err0) if err0 <= target else None
    rtol, err = rtol0, err0
    for _ in range(tries):
        rtol = rtol * 0.95 * target / err if err <= target else rtol * 0.9 * target / err
        err = error_of(run_rtol(rtol))
        tuning.append({"rtol": rtol, "error": err})
        if err <= target and (best is None or rtol > best[0]):
            best = (rtol, err)
        if best is not None and 0.85 * target <= best[1] <= target:
            break
    if best is None:
        raise RuntimeError(f"no rtol reached the error {target:.3g}: {tuning}")
    return best[0], best[1], tuning


def equal_accuracy(m, x0, T, periods, repeats, errors, ref, base_error, cvode_runs, label):
    """CVODE at the loosest rtol whose error is at most scipy BDF's (``base_error``, at
    ``RTOL``), then scipy BDF and those runs timed alternately ``repeats`` times (best CPU and
    wall time of each), so that load changes hit both alike. Returns a dict per run."""
    t_eval = np.linspace(0.0, periods * T, 32 * periods + 1)
    span = (0.0, t_eval[-1])

    def run(backend, rtol, options=None):
        return integrate(m, span, x0, backend=backend, t_eval=t_eval, rtol=rtol,
                         options=options)

    plan = [("scipy-BDF", "scipy", RTOL, None, {})]
    for name, options, fields in cvode_runs:
        e0 = errors(run("cvode", RTOL, options), ref)["error"]
        rtol, err, tuning = match_error(lambda r, o=options: run("cvode", r, o),
                                        lambda tr: errors(tr, ref)["error"], base_error,
                                        RTOL, e0)
        plan.append((name, "cvode", rtol, options, {"tuning": tuning, **fields}))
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
        print(f"  {label} equal error {name:16s} rtol {v['rtol']:.3g}  {v['wall_time_s']:7.3f} s"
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
                            runs["scipy-BDF"]["error"],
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
