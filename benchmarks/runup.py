"""Run-up: the fused kernel (``engine="kernel"``, :mod:`solvers.ode.sweep_kernel`) as it is
now against the same call before this round (the general kernel ``sweep_advance`` with the
dense damping and mean-step inverse, the damped model read again and its mesh slicing redone
at every call: the "before" path, ``DIAGONAL_LOW_RANK = False``, no slicing memo, no damped
model memo), alternated in one run, and
against a bare numba loop of the same generalized-alpha step on the same matrices.

Case: ``cases/spur_pair_involute.toml`` (11 modes), 2 % modal damping, ``--from`` 2000 ->
``--to`` 30000 rpm in ``--duration`` 0.5 s, newmark at 128 steps per shortest mesh period (the
defaults of ``gearsim runup``). Reported per path: CPU (``time.process_time``) and wall time of
the whole ``Model.runup`` (each of ``--repeats`` alternated rounds after a warm-up; compilation
excluded), the integration alone (one kernel call over the whole ramp, alternated likewise) per
step; for the bare loops the time per step of

* ``bare_woodbury``: predictor, ``K(tau) x`` (mean + low-rank part), the factorised forcing,
  the step solved by the Woodbury update of the mean-stiffness LU, ``M = I`` and the
  out-of-balance force from the step equation -- the arithmetic of the general kernel without
  the outputs, the final short step, the divergence check and the trigonometric recurrence
  (``np.cos``/``np.sin`` per harmonic instead), and with the dense mean stiffness ``D_0``;
* ``bare_dense_lu``: the textbook step: the full forcing stack, ``J(tau)`` formed and
  factorised every step, the out-of-balance force recomputed from the new state;

the ratios (now / before, kernel / bare); the largest difference of the order 1..3 tracks of
the two paths relative to each track's peak; and with ``--reference`` (default on) each
path's order 1..3 track error against a run at 512 steps per mesh period (the accuracy the
run-up has). Also the machine's load average before and after.

Output: ``benchmarks/results/runup.json``. Usage:
``python benchmarks/runup.py [--duration 0.5] [--repeats 3] [--python] [--no-reference]``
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
from numba import njit

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import gearsim  # noqa: E402
from solvers.ode import compile_system  # noqa: E402
from solvers.ode.backend_newmark import coefficients  # noqa: E402
from solvers.ode.newmark_kernels import lu_factor, lu_solve  # noqa: E402

RPM = 60.0 / (2.0 * np.pi)


@njit(cache=True, fastmath=True)
def bare_loop(n_steps, h, omega0, alpha, x, v, a, M, C, k_orders, D, U, Kc, V, F_stack,
              Gf, Qf, params, dense):
    """``n_steps`` generalized-alpha steps of the linear system under the ramp phase."""
    n = x.shape[0]
    am, af, beta, gamma = params[0], params[1], params[2], params[3]
    cm = 1.0 - am
    ck = (1.0 - af) * beta * h * h
    cc = (1.0 - af) * gamma * h
    H = k_orders.shape[0]
    r = U.shape[1]
    q = V.shape[1]
    w = np.empty(1 + 2 * H)
    J0 = np.empty((n, n))
    piv = np.zeros(n, dtype=np.int64)
    for i in range(n):
        for j in range(n):
            J0[i, j] = cm * M[i, j] + ck * D[0, i, j] + cc * C[i, j]
    lu_factor(J0, piv)
    Z = np.empty((n, r))
    col = np.empty(n)
    for k in range(r):
        col[:] = U[:, k]
        lu_solve(J0, piv, col)
        Z[:, k] = col
    P = V.T @ Z
    R = np.zeros(n)
    F = np.empty(n)
    Kx = np.empty(n)
    xp = np.empty(n)
    vp = np.empty(n)
    b = np.empty(n)
    W = np.empty((r, q))
    s = np.empty(q)
    t = np.empty(r)
    G = np.empty((r, r))
    gp = np.zeros(r, dtype=np.int64)
    J = np.empty((n, n))
    Kt = np.empty((n, n))
    zq = np.empty(q)
    cr = np.empty(max(r, 1))
    gq = np.empty(Qf.shape[0])
    for k in range(n_steps):
        tn1 = (k + 1) * h
        tau = omega0 * tn1 + 0.5 * alpha * tn1 * tn1
        w[0] = 1.0
        for m in range(H):
            w[1 + 2 * m] = np.cos(k_orders[m] * tau)
            w[2 + 2 * m] = np.sin(k_orders[m] * tau)
        if dense:
            for i in range(n):
                F[i] = 0.0
                for m in range(F_stack.shape[0]):
                    F[i] += w[m] * F_stack[m, i]
        else:
            for j in range(Qf.shape[0]):
                cr[0] = 0.0
                for m in range(Qf.shape[1]):
                    cr[0] += Qf[j, m] * w[m]
                gq[j] = cr[0]
            for i in range(n):
                F[i] = 0.0
                for j in range(Gf.shape[1]):
                    F[i] += Gf[i, j] * gq[j]
        for i in range(n):
            xp[i] = x[i] + h * v[i] + h * h * (0.5 - beta) * a[i]
            vp[i] = v[i] + h * (1.0 - gamma) * a[i]
        # K xp: mean + low rank
        for kk in range(q):
            zq[kk] = 0.0
            for j in range(n):
                zq[kk] += V[j, kk] * xp[j]
        for i in range(r):
            cr[i] = 0.0
        for m in range(Kc.shape[0]):
            for i in range(r):
                acc = 0.0
                for kk in range(q):
                    acc += Kc[m, i, kk] * zq[kk]
                cr[i] += w[1 + m] * acc
        for i in range(n):
            acc = 0.0
            for j in range(n):
                acc += D[0, i, j] * xp[j] + C[i, j] * vp[j]
            for kk in range(r):
                acc += U[i, kk] * cr[kk]
            Kx[i] = acc - F[i]
        for i in range(n):
            acc = (1.0 - af) * Kx[i] + af * R[i]
            if dense:
                for j in range(n):
                    acc += am * M[i, j] * a[j]
            else:
                acc += am * a[i]
            b[i] = -acc
        if dense:
            for i in range(n):
                for j in range(n):
                    Kt[i, j] = D[0, i, j]
            for i in range(r):
                for kk in range(q):
                    W[i, kk] = 0.0
                    for m in range(Kc.shape[0]):
                        W[i, kk] += w[1 + m] * Kc[m, i, kk]
            for i in range(n):
                for j in range(n):
                    acc = 0.0
                    for kk in range(r):
                        for l in range(q):
                            acc += U[i, kk] * W[kk, l] * V[j, l]
                    J[i, j] = cm * M[i, j] + ck * (Kt[i, j] + acc) + cc * C[i, j]
            lu_factor(J, piv)
            lu_solve(J, piv, b)
        else:
            lu_solve(J0, piv, b)
            for i in range(r):
                for kk in range(q):
                    W[i, kk] = 0.0
                    for m in range(Kc.shape[0]):
                        W[i, kk] += w[1 + m] * Kc[m, i, kk]
            for kk in range(q):
                s[kk] = 0.0
                for i in range(n):
                    s[kk] += V[i, kk] * b[i]
            for i in range(r):
                t[i] = 0.0
                for kk in range(q):
                    t[i] += ck * W[i, kk] * s[kk]
                for j in range(r):
                    G[i, j] = 1.0 if i == j else 0.0
                    for kk in range(q):
                        G[i, j] += ck * W[i, kk] * P[kk, j]
            lu_factor(G, gp)
            lu_solve(G, gp, t)
            for i in range(n):
                for j in range(r):
                    b[i] -= Z[i, j] * t[j]
        if not dense:      # M = I: the out-of-balance force from the step equation
            for i in range(n):
                x[i] = xp[i] + beta * h * h * b[i]
                v[i] = vp[i] + gamma * h * b[i]
                R[i] = -(cm * b[i] + am * a[i] + af * R[i]) / (1.0 - af)
                a[i] = b[i]
            continue
        for i in range(n):
            x[i] = xp[i] + beta * h * h * b[i]
            v[i] = vp[i] + gamma * h * b[i]
            a[i] = b[i]
        # R at the new state
        for kk in range(q):
            zq[kk] = 0.0
            for j in range(n):
                zq[kk] += V[j, kk] * x[j]
        for i in range(r):
            cr[i] = 0.0
        for m in range(Kc.shape[0]):
            for i in range(r):
                acc = 0.0
                for kk in range(q):
                    acc += Kc[m, i, kk] * zq[kk]
                cr[i] += w[1 + m] * acc
        for i in range(n):
            acc = -F[i]
            for j in range(n):
                acc += D[0, i, j] * x[j] + C[i, j] * v[j]
            for kk in range(r):
                acc += U[i, kk] * cr[kk]
            R[i] = acc
    return x


CPU = {}


def timed(fn):
    """``(cpu, wall, result)`` of one call."""
    t0, c0 = time.perf_counter(), time.process_time()
    out = fn()
    return time.process_time() - c0, time.perf_counter() - t0, out


class before_this_round:
    """Context: the run-up of ``model`` as it was before this round (general kernel, no
    slicing memo, the damped model read again)."""

    def __init__(self, model):
        self.model = model

    def __enter__(self):
        import gearsim.elements.mesh.time_varying as tv
        import solvers.ode.sweep_kernel as sk
        self.model.__dict__.pop("_damped", None)
        self.sk, self.tv = sk, tv
        self.key = tv.TimeVaryingMesh._slicing_key
        sk.DIAGONAL_LOW_RANK = False
        tv.TimeVaryingMesh._slicing_key = lambda *a: None
        return self

    def __exit__(self, *exc):
        self.model.__dict__.pop("_damped", None)
        self.sk.DIAGONAL_LOW_RANK = True
        self.tv.TimeVaryingMesh._slicing_key = self.key


def _range(xs):
    return {"min": float(min(xs)), "max": float(max(xs)), "all": [float(x) for x in xs]}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    root = Path(__file__).resolve().parents[1]
    ap.add_argument("--case", default=str(root / "cases" / "spur_pair_involute.toml"))
    ap.add_argument("--from", dest="speed_from", type=float, default=2000.0, help="rpm")
    ap.add_argument("--to", dest="speed_to", type=float, default=30000.0, help="rpm")
    ap.add_argument("--duration", type=float, default=0.5, help="s")
    ap.add_argument("--damping", type=float, default=0.02)
    ap.add_argument("--repeats", type=int, default=3, help="alternated rounds")
    ap.add_argument("--python", action="store_true",
                    help="also time the (slow) python engine once")
    ap.add_argument("--no-reference", dest="reference", action="store_false",
                    help="leave out the 512-steps-per-period reference run")
    ap.add_argument("--out", default=str(root / "benchmarks" / "results" / "runup.json"))
    args = ap.parse_args(argv)
    load0 = os.getloadavg()
    model = gearsim.load(args.case)
    args_r = (f"{args.speed_from} rpm", f"{args.speed_to} rpm", f"{args.duration} s")
    kw = {"damping": args.damping, "progress": False}
    short = (args_r[0], f"{args.speed_from * 1.05} rpm", "0.005 s")
    model.runup(*short, **kw)                      # warm-up (compilation, caches)
    with before_this_round(model):
        model.runup(*short, **kw)
    res = {"case": Path(args.case).name, "speed_from_rpm": args.speed_from,
           "speed_to_rpm": args.speed_to, "duration_s": args.duration,
           "damping": args.damping, "repeats": args.repeats, "whole_call": {}, "bare": {}}
    runs = {"now": [], "before": []}
    results = {}
    for _ in range(args.repeats):                  # alternated: now, before, now, ...
        for name in ("now", "before"):
            if name == "now":
                c, w, r = timed(lambda: model.runup(*args_r, **kw))
            else:
                with before_this_round(model):
                    c, w, r = timed(lambda: model.runup(*args_r, **kw))
            runs[name].append((c, w))
            results[name] = r
    for name, v in runs.items():
        res["whole_call"][name] = {"cpu_s": _range([c for c, _ in v]),
                                   "wall_s": _range([w for _, w in v]),
                                   "blocks": int(results[name].speed.size)}
    res["whole_call"]["ratio_now_over_before_cpu"] = _range(
        [a[0] / b[0] for a, b in zip(runs["now"], runs["before"])])
    res["whole_call"]["ratio_now_over_before_wall"] = _range(
        [a[1] / b[1] for a, b in zip(runs["now"], runs["before"])])
    if args.python:
        c, w, r = timed(lambda: model.runup(*args_r, engine="python", **kw))
        results["python"] = r
        res["whole_call"]["python"] = {"cpu_s": c, "wall_s": w}
    # the same system and step as the run-up
    from gearsim.assembly.reduction import gear_system
    import solvers.ode.sweep_kernel as sk
    m2 = model.with_damping(args.damping)
    w0 = args.speed_from / RPM
    gs = gear_system(m2.lti, w0, None)
    cs = compile_system(gs.at_speed(w0))
    om0, om1 = gs.base_omega(w0), gs.base_omega(args.speed_to / RPM)
    h = 2 * np.pi / max(om0, om1) / 128
    n_steps = int(np.floor(args.duration / h * (1 + 1e-12)))
    alpha = (om1 - om0) / args.duration
    params = np.array(coefficients(0.9))
    # the integration alone: one kernel call over the whole ramp, both kernels alternated
    x0 = cs.static_state()
    t_out = np.linspace(0, args.duration, 4001)
    B = np.atleast_2d(cs.system.outputs[f"dte:{gs.meshes[0]}"])
    integ = {"now": [], "before": []}
    for _ in range(args.repeats):
        for name in ("now", "before"):
            sk.DIAGONAL_LOW_RANK = name == "now"
            try:
                c, w, _ = timed(lambda: sk.sweep_integrate(cs, om0, alpha, 0.0, args.duration,
                                                           x0, np.zeros(cs.n), h, t_out, B))
            finally:
                sk.DIAGONAL_LOW_RANK = True
            integ[name].append((c, w))
    res["integration"] = {"steps": n_steps, "structured_kernel": sk.diagonal_low_rank(cs)
                          is not None}
    for name, v in integ.items():
        res["integration"][name] = {
            "us_per_step_cpu": _range([1e6 * c / n_steps for c, _ in v]),
            "us_per_step_wall": _range([1e6 * w / n_steps for _, w in v])}
    from solvers.ode.sweep_kernel import forcing_factors
    Gf, Qf = forcing_factors(cs.F_stack)
    assert np.array_equal(cs.M, np.eye(cs.n))
    for name, dense in (("bare_woodbury", False), ("bare_dense_lu", True)):
        def go():
            return bare_loop(n_steps, h, om0, alpha, x0.copy(), np.zeros(cs.n),
                             np.zeros(cs.n), cs.M, cs.C, cs.k_orders, cs.D, cs.U, cs.Kc, cs.V,
                             cs.F_stack, Gf, Qf, params, dense)
        bare_loop(10, h, om0, alpha, x0.copy(), np.zeros(cs.n), np.zeros(cs.n), cs.M, cs.C,
                  cs.k_orders, cs.D, cs.U, cs.Kc, cs.V, cs.F_stack, Gf, Qf, params, dense)
        v = [timed(go)[:2] for _ in range(args.repeats)]
        res["bare"][name] = {"us_per_step_cpu": _range([1e6 * c / n_steps for c, _ in v]),
                             "us_per_step_wall": _range([1e6 * w / n_steps for _, w in v])}
    now_c = res["integration"]["now"]["us_per_step_cpu"]["min"]
    res["ratios"] = {
        "integration_now_over_before_cpu": now_c
        / res["integration"]["before"]["us_per_step_cpu"]["min"],
        "integration_now_over_bare_woodbury_cpu": now_c
        / res["bare"]["bare_woodbury"]["us_per_step_cpu"]["min"],
        "integration_now_over_bare_dense_lu_cpu": now_c
        / res["bare"]["bare_dense_lu"]["us_per_step_cpu"]["min"],
        "whole_call_now_over_before_cpu_best": res["whole_call"]["now"]["cpu_s"]["min"]
        / res["whole_call"]["before"]["cpu_s"]["min"]}
    orders = (1, 2, 3)
    mesh = gs.meshes[0]

    def tracks(r):
        return np.array([r.amplitude(mesh, k) for k in orders])

    a, b = tracks(results["now"]), tracks(results["before"])
    res["track_difference_now_vs_before"] = {
        f"order{k}": float(np.max(np.abs(a[i] - b[i])) / np.max(b[i]))
        for i, k in enumerate(orders)}
    if "python" in results:
        p = tracks(results["python"])
        res["track_difference_python_vs_now"] = {
            f"order{k}": float(np.max(np.abs(a[i] - p[i])) / np.max(p[i]))
            for i, k in enumerate(orders)}
    if args.reference:
        ref = model.runup(*args_r, steps_per_period=512, **kw)
        rf = tracks(ref)
        res["track_error_vs_512_steps_per_period"] = {
            name: {f"order{k}": float(np.max(np.abs(t[i] - rf[i])) / np.max(rf[i]))
                   for i, k in enumerate(orders)}
            for name, t in (("now", a), ("before", b))}
    res["machine"] = {"note": "CPU (process) and wall time; on a shared, loaded machine read "
                              "the CPU figures and the ratios of alternated runs",
                      "platform": platform.platform(), "processor": platform.processor(),
                      "cpu_count": os.cpu_count(), "python": platform.python_version(),
                      "load_average_before": list(load0),
                      "load_average_after": list(os.getloadavg())}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(res, indent=2) + "\n")
    print(json.dumps(res, indent=2))


if __name__ == "__main__":
    main()
