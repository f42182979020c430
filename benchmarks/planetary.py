"""Planetary sets (issue 14): modes of the 4-planet set with an elastic ring, and a 200-point HB
speed sweep, each against a baseline measured in the same run.

Run:  python benchmarks/planetary.py [--quick]

* modes: ``model.modal()`` of cases/planetary/four_planet_elastic_ring.toml (73 coordinates:
  rigid sun, 4 planets, lumped carrier, thin-ring body n <= 8) on a loaded model, best of 5,
  with the BLAS thread pool as it is and limited to one thread (on a shared 2-core machine the
  2-thread pool is much slower for a 73 x 73 eigenproblem). Baseline in the same run: the same
  analysis of the paper's assembly I (cases/paper/assembly_I.toml, two plate gears); ratio =
  planetary / baseline.
* HB sweep: ``model.hb_sweep`` over 200 speeds (1000..3000 rpm of the sun) of
  cases/planetary/three_planet.toml (3 planets, 6 LTV line meshes, 34 elastic modes, 20
  harmonics), serial, one BLAS thread, in two variants: the DTE alone (``stability="none"``,
  ``harmonic_check=False``) and the default point (harmonic check at 30 harmonics + Hill
  stability on 12 modes). Baseline in the same run: the same sweeps of the paper's assembly III
  LTV model (cases/paper/assembly_III_ltv.toml, 5 % damping; 200 speeds for the DTE alone, 40
  for the default point); ratio = planetary / baseline CPU time per point (wall and CPU time are
  both recorded: the machine is shared).

Results: benchmarks/results/planetary.json (the load average before and after is recorded).

``--default-sweep [POINTS]`` (issue 14's "HB speed sweep of 200 points in under a minute"): the
default ``model.hb_sweep("1000:8000:200 rpm")`` of cases/planetary/three_planet.toml (harmonic
check where the check rule asks, monodromy stability, carrier-frame terms) and its DTE alone,
each by the previous code path ("old": :func:`scipy.sparse.linalg.gmres`, the stiffness
product as a convolution of the harmonics, the check rule that checks every point whose
predicted change is not ten times below the tolerance) and by the current one ("new": the
compiled GMRES of :mod:`solvers.gmres`, the time-domain stiffness product, the check rule that
skips the points already decided by their energy), alternated in one run, one BLAS thread;
with the same old/new pair for the default point of assembly III LTV (91 modes, 40 speeds
1000..10000 rpm, 5 % damping: issue 12's row). CPU (``time.process_time``) and wall time, load
average before and after each run, the largest DTE difference new - old over the old DTE's
largest amplitude, checks run and the converged verdicts. Results:
benchmarks/results/planetary_sweep.json.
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

import scipy.linalg  # noqa: F401  -- loaded before BLAS thread limits
from threadpoolctl import threadpool_limits

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import gearsim  # noqa: E402

FOUR = ROOT / "cases" / "planetary" / "four_planet_elastic_ring.toml"
THREE = ROOT / "cases" / "planetary" / "three_planet.toml"
PAPER_I = ROOT / "cases" / "paper" / "assembly_I.toml"
PAPER_III = ROOT / "cases" / "paper" / "assembly_III_ltv.toml"


def best(fn, repeat):
    out = float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        out = min(out, time.perf_counter() - t)
    return out


def modes_part(repeat):
    res = {}
    for label, path in (("planetary_4_elastic_ring", FOUR), ("baseline_assembly_I", PAPER_I)):
        model = gearsim.load(path)
        model.modal()                                   # build the model, numba caches
        n = model.lti.n_dof
        t_pool = best(model.modal, repeat)
        with threadpool_limits(1):
            t_one = best(model.modal, repeat)
        res[label] = {"n_dof": n, "modal_s": t_pool, "modal_one_blas_thread_s": t_one}
        print(f"modes {label}: {n} dof, {t_pool:.3f} s (BLAS pool), {t_one:.3f} s (1 thread)")
    p, b = res["planetary_4_elastic_ring"], res["baseline_assembly_I"]
    res["ratio_one_thread"] = p["modal_one_blas_thread_s"] / b["modal_one_blas_thread_s"]
    res["ratio_pool"] = p["modal_s"] / b["modal_s"]
    return res


#: The sweep variants: the DTE alone (no Hill stability, no second solve for the harmonic
#: check) and the default point of ``model.hb_sweep`` (check + Hill on 12 modes).
VARIANTS = {"dte_only": {"stability": "none", "harmonic_check": False}, "default_point": {}}


def sweep_part(points, baseline_points):
    res = {}
    runs = [("planetary_3", THREE, 0.02, "dte_only", points),
            ("baseline_assembly_III_ltv", PAPER_III, 0.05, "dte_only", points),
            ("planetary_3", THREE, 0.02, "default_point", points),
            ("baseline_assembly_III_ltv", PAPER_III, 0.05, "default_point", baseline_points)]
    for label, path, damping, variant, n in runs:
        model = gearsim.load(path)
        kw = VARIANTS[variant]
        with threadpool_limits(1):
            model.hb_sweep("1000:1100:3 rpm", damping=damping, progress=False, **kw)  # warm up
            t, c = time.perf_counter(), time.process_time()
            r = model.hb_sweep(f"1000:3000:{n} rpm", damping=damping, progress=False, **kw)
            dt, dc = time.perf_counter() - t, time.process_time() - c
        s = r.summary()
        row = {"points": n, "wall_s": dt, "cpu_s": dc, "per_point_ms": 1e3 * dt / n,
               "cpu_per_point_ms": 1e3 * dc / n, "modes": s.get("modes"),
               "harmonics": s.get("harmonics"), "complete": s.get("complete"),
               "meshes": len(s.get("meshes", {}))}
        res.setdefault(variant, {})[label] = row
        print(f"HB sweep {variant} {label}: {n} points in {dt:.2f} s wall, {dc:.2f} s cpu "
              f"({s.get('modes')} modes, {s.get('harmonics')} harmonics, "
              f"{len(s.get('meshes', {}))} meshes)", flush=True)
    for variant, rows in res.items():
        p, b = rows["planetary_3"], rows["baseline_assembly_III_ltv"]
        rows["ratio_per_point_cpu"] = p["cpu_per_point_ms"] / b["cpu_per_point_ms"]
    return res


def restart_part(points, labels=("planetary_3", "baseline_assembly_III_ltv"),
                 variants=("dte_only",), repeats=2):
    """The GMRES restart length of ``solvers.hb.operator`` (``_RESTART``): the old 40 against
    the current 200, on the same sweeps, alternated in one run (CPU time per point)."""
    import solvers.hb.operator as hb_operator
    cases = {"planetary_3": (THREE, 0.02), "baseline_assembly_III_ltv": (PAPER_III, 0.05)}
    current = hb_operator._RESTART
    res = {}
    for label in labels:
        path, damping = cases[label]
        model = gearsim.load(path)
        for variant in variants:
            kw = VARIANTS[variant]
            row = {}
            with threadpool_limits(1):
                model.hb_sweep("1000:1100:3 rpm", damping=damping, progress=False, **kw)
                for restart in (40, current) * repeats:
                    hb_operator._RESTART = restart
                    c = time.process_time()
                    model.hb_sweep(f"1000:3000:{points} rpm", damping=damping, progress=False, **kw)
                    dc = 1e3 * (time.process_time() - c) / points
                    key = f"restart_{restart}_cpu_per_point_ms"
                    row[key] = min(row.get(key, float("inf")), dc)
            hb_operator._RESTART = current
            row["ratio_new_over_old"] = (row[f"restart_{current}_cpu_per_point_ms"]
                                         / row["restart_40_cpu_per_point_ms"])
            res.setdefault(variant, {})[label] = row
            print(f"restart {variant} {label} ({points} points): {row}", flush=True)
    return res


def _scipy_gmres_solve(self, rhs, rtol, pencil=None, x0=None):
    """The GMRES of ``LTVOperator._solve_gmres`` before the compiled one (scipy's)."""
    import numpy as np
    import scipy.sparse.linalg as spla
    import solvers.hb.operator as hb_operator
    shape = rhs.shape
    N = rhs.size
    if pencil is not None:
        s_k = self.s

        def precond(v):
            return pencil.apply(s_k, v.reshape(shape)).reshape(-1)
    else:
        try:
            Pinv = self.block_diagonal_inverse()
        except Exception:
            return None, False

        def precond(v):
            return np.matmul(Pinv, v.reshape(shape)[:, :, None]).reshape(-1)

    def matvec(v):
        return self.apply(v.reshape(shape)).reshape(-1)

    A = spla.LinearOperator((N, N), matvec=matvec, dtype=complex)
    P = spla.LinearOperator((N, N), matvec=precond, dtype=complex)
    b = rhs.reshape(-1)
    start = precond(b) if x0 is None else np.asarray(x0, dtype=complex).reshape(-1)
    restart = min(N, hb_operator._RESTART)
    x, info = spla.gmres(A, b, x0=start, rtol=rtol, atol=0.0, restart=restart,
                         maxiter=max(1, hb_operator._MAX_PRODUCTS // restart), M=P)
    if info != 0 or not np.all(np.isfinite(x)):
        return None, False
    res = np.linalg.norm(matvec(x) - b)
    if not np.isfinite(res) or res > 10 * rtol * np.linalg.norm(b):
        return None, False
    return x.reshape(shape), True


class old_path:
    """Context: the LTV sweep as before issue 14's sweep work (scipy GMRES, the harmonic
    convolution, the check rule without the skip of decided points)."""

    def __enter__(self):
        import solvers.hb.operator as hb_operator
        from gearsim.analyses.hb_sweep.solve import CheckRule
        self.saved = (hb_operator.LTVOperator._solve_gmres, hb_operator._TIME_DOMAIN_MIN_P,
                      CheckRule.SKIP_DECIDED)
        hb_operator.LTVOperator._solve_gmres = _scipy_gmres_solve
        hb_operator._TIME_DOMAIN_MIN_P = 10 ** 9
        CheckRule.SKIP_DECIDED = False
        return self

    def __exit__(self, *exc):
        import solvers.hb.operator as hb_operator
        from gearsim.analyses.hb_sweep.solve import CheckRule
        (hb_operator.LTVOperator._solve_gmres, hb_operator._TIME_DOMAIN_MIN_P,
         CheckRule.SKIP_DECIDED) = self.saved


def default_sweep_part(points, rounds=1, baseline_points=None):
    """Old against new (:class:`old_path`), alternated, for the planetary default sweep, its
    DTE alone and assembly III's default point (module docstring, ``--default-sweep``)."""
    import contextlib
    import numpy as np
    baseline_points = baseline_points or min(points, 40)
    jobs = [("planetary_3_default", THREE, None, f"1000:8000:{points} rpm", {}),
            ("planetary_3_dte_only", THREE, None, f"1000:8000:{points} rpm",
             VARIANTS["dte_only"]),
            ("assembly_III_ltv_default", PAPER_III, 0.05, f"1000:10000:{baseline_points} rpm", {})]
    res = {}
    for label, path, damping, grid, kw in jobs:
        model = gearsim.load(path)
        kw = dict(kw, progress=False)
        if damping is not None:
            kw["damping"] = damping
        n = int(grid.split(":")[2].split()[0])
        row, dte = {"grid": grid, "points": n}, {}
        with threadpool_limits(1):
            for path_name in ("old", "new"):                    # warm-up (numba caches)
                with (old_path() if path_name == "old" else contextlib.nullcontext()):
                    model.hb_sweep("1000:1100:3 rpm", **kw)
            for _ in range(rounds):
                for path_name in ("old", "new"):
                    with (old_path() if path_name == "old" else contextlib.nullcontext()):
                        load0 = os.getloadavg()
                        t, c = time.perf_counter(), time.process_time()
                        r = model.hb_sweep(grid, **kw)
                        dt, dc = time.perf_counter() - t, time.process_time() - c
                    ds = r.to_dataset()
                    dte[path_name] = ds["dte_coefficients"].values
                    ch = ds["harmonic_change"].values
                    prev = row.get(path_name, {"cpu_s": float("inf")})
                    if dc < prev["cpu_s"]:
                        row[path_name] = {
                            "wall_s": dt, "cpu_s": dc, "cpu_per_point_ms": 1e3 * dc / n,
                            "wall_per_point_ms": 1e3 * dt / n, "load_before": load0,
                            "load_after": os.getloadavg(), "checks_run": int(np.isfinite(ch).sum()),
                            "converged_points": int(ds["harmonics_converged"].values.sum())}
                    print(f"{label} {path_name}: {n} points {dt:.2f} s wall, {dc:.2f} s cpu, "
                          f"load {load0[0]:.2f}, checks {int(np.isfinite(ch).sum())}", flush=True)
        old, new = dte["old"], dte["new"]
        row["dte_max_difference_over_max_amplitude"] = float(np.abs(new - old).max()
                                                             / np.abs(old).max())
        row["ratio_new_over_old_cpu"] = row["new"]["cpu_s"] / row["old"]["cpu_s"]
        row["ratio_new_over_old_wall"] = row["new"]["wall_s"] / row["old"]["wall_s"]
        res[label] = row
        print(f"{label}: new/old CPU {row['ratio_new_over_old_cpu']:.3f}, DTE difference "
              f"{row['dte_max_difference_over_max_amplitude']:.2e}", flush=True)
    return res


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="20 sweep points, 2 repeats")
    ap.add_argument("--restart-only", type=int, metavar="POINTS", default=0,
                    help="only the GMRES restart comparison (old 40 against the current length)")
    ap.add_argument("--default-sweep", type=int, nargs="?", const=200, default=0,
                    metavar="POINTS", help="only the default sweep (and its DTE alone), old code "
                    "path against new, same run (default 200 points)")
    ap.add_argument("--rounds", type=int, default=1, help="with --default-sweep: old/new pairs "
                    "(best CPU time of each)")
    args = ap.parse_args()
    if args.default_sweep:
        warnings.simplefilter("ignore")
        out = {"machine": platform.machine(), "python": platform.python_version(),
               "cpus": os.cpu_count(), "load_before": os.getloadavg(),
               "default_sweep": default_sweep_part(args.default_sweep, args.rounds),
               "load_after": os.getloadavg()}
        path = ROOT / "benchmarks" / "results" / "planetary_sweep.json"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(out, indent=1))
        print(f"wrote {path}")
        return
    if args.restart_only:
        warnings.simplefilter("ignore")
        out = {"load_before": os.getloadavg(),
               "restart": restart_part(args.restart_only,
                                       variants=("dte_only", "default_point")),
               "load_after": os.getloadavg()}
        path = ROOT / "benchmarks" / "results" / "planetary_restart.json"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(out, indent=1))
        print(f"wrote {path}")
        return
    warnings.simplefilter("ignore")
    out = {"machine": platform.machine(), "python": platform.python_version(),
           "cpus": os.cpu_count(), "load_before": os.getloadavg()}
    out["modes"] = modes_part(2 if args.quick else 5)
    out["hb_sweep"] = sweep_part(20 if args.quick else 200, 10 if args.quick else 40)
    out["load_after"] = os.getloadavg()
    folder = ROOT / "benchmarks" / "results"
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "planetary.json"
    path.write_text(json.dumps(out, indent=1))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
