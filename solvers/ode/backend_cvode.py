"""cvode backend: SUNDIALS CVODE (variable-order BDF, Newton; dense direct or preconditioned
GMRES linear solver) through scikits.odes.

* Right-hand side: the numba kernel :func:`~solvers.ode.rhs_kernels.rhs_first_order`, called
  with the phase computed inline for a uniform phase. For a stiffness that is a mean plus a
  low-rank periodic part (``compile_system``'s factorisation) the summed core of the last
  phase is kept (:func:`~solvers.ode.rhs_kernels.rhs_first_order_cached`: the Newton
  iterations and Jacobian-vector products of a step share one time). In modal coordinates
  (:func:`modal_structure` to ``MODAL_RHS_TOL``) the mean stiffness and damping are applied as
  diagonals, and every callback (right-hand side, root functions, the ``"modal"``
  preconditioner's setup and solve) is one numba call on the model packed in two flat buffers
  (:mod:`solvers.ode.packed_kernels`: numba's type check of each of 14-19 arguments cost more
  than the work), with a diagonal low-rank core where the factorisation gives one.
* Linear solver ``options["linear_solver"]``:

  - ``"auto"`` (default): ``"modal"`` where :func:`modal_structure` allows it, else
    ``"schur"`` from ``SCHUR_FROM`` (40) coordinates, else ``"dense"``.
  - ``"modal"``: GMRES (SPGMR) preconditioned by the Newton matrix of the modal structure
    (diagonal mean stiffness and damping, low-rank mesh stiffness and springs), solved by the
    Woodbury identity with a (q + n_c)-square factorisation
    (:func:`~solvers.ode.schur_kernels.modal_setup`): O(n p^2) per setup, O(n p) per solve.
    The preconditioner is the Newton matrix to round-off, so GMRES takes one iteration.
  - ``"dense"``: SUNDIALS' dense direct solver on the 2n x 2n Newton matrix, with
    the analytic Jacobian (:func:`~solvers.ode.rhs_kernels.jac_first_order`) below
    ``options["dq_threshold"]`` degrees of freedom (default 100) and CVODE's own difference
    quotients above: scikits.odes copies a user Jacobian into the SUNDIALS matrix element by
    element in Python, which at n >= 100 costs more than CVODE's 2n extra right-hand sides.
    SUNDIALS' dense factorisation is unblocked C (no LAPACK in this build) and dominates the
    cost from n ~ 50.
  - ``"schur"``: GMRES (SPGMR) preconditioned by the exact Newton matrix, solved through its
    n x n Schur complement (:mod:`solvers.ode.schur_kernels`, analytic Jacobian refreshed
    when CVODE asks): one or two Krylov iterations per Newton iteration, and a factorisation
    8 times cheaper. Measured 3 times faster than ``"dense"`` at n = 100
    (``benchmarks/ode.py``).
* Root functions: the springs' exit functions (positive on the current branch) and
  ``max_norm - max |x|``. CVODE locates their sign changes (to about ``100 eps t``); at a
  branch exit the mode is switched and CVODE is re-initialised at the root (order 1, new
  history), so each segment is integrated as the smooth linear system it is. A root where a
  function crosses back to positive (a function that started a hair negative after a
  restart) is not an exit and the run continues without re-initialisation.
* Exceptions in callbacks (including KeyboardInterrupt) are caught there, CVODE is stopped
  through an error return and the exception is handled here, never across the C boundary.
"""

from __future__ import annotations

import numpy as np

from solvers.ode import rhs_kernels as rk
from solvers.ode import packed_kernels as pk
from solvers.ode import schur_kernels as sk
from solvers.ode.events import ModeSwitcher
from solvers.ode.model import NonFiniteForce
from solvers.ode.trajectory import (IntegrationFailed, IntegrationInterrupted,
                                    TrajectoryBuilder)

#: Backend options and their defaults.
OPTIONS = {"linear_solver": "auto", "jacobian": "auto", "dq_threshold": 100, "max_order": 5,
           "max_steps": 5000, "first_step": 0.0, "krylov_dim": 5}

_SUCCESS, _ROOT, _WARNING, _TOO_MUCH_WORK = 0, 2, 99, -1

#: ``linear_solver="auto"`` without modal structure: the Schur-complement Krylov solver from
#: this many coordinates, the dense direct solver below (benchmarks/ode_gear.py: the Schur
#: solver 1.5-3 times faster than the dense one at 43 and 91 modes).
SCHUR_FROM = 40


def run(spec):
    """Run one integration (see :func:`solvers.ode.integrate`)."""
    from scikits.odes import ode

    model, phase, n = spec.model, spec.phase, spec.n
    o = spec.options
    mode = spec.modes0.copy()
    frozen = spec.events
    nc = model.n_springs if frozen else 0
    jac_opt = o["jacobian"]
    if jac_opt not in ("auto", "analytic", "dq"):
        raise ValueError(f"options['jacobian'] = {jac_opt!r}: 'auto', 'analytic' or 'dq'")
    lin = o["linear_solver"]
    if lin not in ("auto", "dense", "schur", "modal"):
        raise ValueError(f"options['linear_solver'] = {lin!r}: 'auto', 'dense', 'schur' or "
                         "'modal'")
    modal_ok, modal_why = modal_structure(model)
    if lin == "modal" and not modal_ok:
        raise ValueError(f"options['linear_solver'] = 'modal' needs a modal system: {modal_why}")
    if lin == "auto":
        lin = "modal" if modal_ok else "schur" if n >= SCHUR_FROM else "dense"
    use_jac = jac_opt == "analytic" or (jac_opt == "auto" and n < o["dq_threshold"])
    caught = []
    count = np.zeros(3, dtype=np.int64)           # rhs, jac, root calls
    fast = phase.is_uniform and model.generic is None
    w, tau0 = phase.uniform_omega, phase.tau0
    ko, fo, MiF, MiC = model.k_orders, model.f_orders, model.MiF, model.MiC
    MiD, MiU, Kc, V = model.MiD, model.MiU, model.Kc, model.V
    B, MiBt, S, cl = model.B, model.MiBt, model.S, model.clearance
    max_norm = spec.max_norm
    cached = fast and MiD.shape[0] == 1     # mean + low-rank stiffness: keep the last core
    diagonal = cached and modal_structure(model, MODAL_RHS_TOL)[0]
    cache_tau = np.full(1, -1e300)
    core = np.zeros((Kc.shape[1], Kc.shape[2]))
    kd, cd = np.ascontiguousarray(np.diag(MiD[0])), np.ascontiguousarray(np.diag(MiC))

    pack = None
    if diagonal:                          # one compiled call per callback (packed_kernels)
        pack = pk.ModalPack(ko, kd, cd, MiU, Kc, V, fo, MiF, B, MiBt, S, cl, w, tau0, mode,
                            frozen, 2 * nc, max_norm)
        mode = pack.mode                  # the kernels' modes: switched in place at events
        PF, PI = pack.F, pack.I
        modal_rhs, modal_root = pk.modal_rhs, pk.modal_root

    def packed_rhs(t, y, ydot):
        try:
            modal_rhs(t, y, ydot, PF, PI)
        except BaseException as exc:          # never let it cross into C
            caught.append(exc)
            return -1
        return 0

    def packed_root(t, y, g):
        try:
            modal_root(t, y, g, PF, PI)
        except BaseException as exc:
            caught.append(exc)
            return -1
        return 0

    def rhs(t, y, ydot):
        try:
            count[0] += 1                     # (the modal path runs packed_rhs instead)
            if cached:
                rk.rhs_first_order_cached(w * t + tau0, y, ko, MiD, MiU, Kc, V, fo, MiF, MiC, B,
                                          MiBt, S, cl, mode, frozen, cache_tau, core, ydot)
            elif fast:
                rk.rhs_first_order(w * t + tau0, y, ko, MiD, MiU, Kc, V, fo, MiF, MiC, B, MiBt,
                                   S, cl, mode, frozen, ydot)
            else:
                model.rhs(phase.tau(t), y, mode, frozen, out=ydot)
        except NonFiniteForce as exc:
            caught.append(_failure(t, _last_step(solver),
                                   f"the right-hand side is non-finite: {exc}", None))
            return -1
        except BaseException as exc:          # never let it cross into C
            caught.append(exc)
            return -1
        return 0

    def jac(t, y, fy, J):
        try:
            count[1] += 1
            model.jac(phase.tau(t), y, mode, frozen, out=J)
        except BaseException as exc:
            caught.append(exc)
            return -1
        return 0

    def root(t, y, g):
        try:
            count[2] += 1
            rk.root_functions(w * t + tau0 if fast else phase.tau(t), y, B, S, cl, mode,
                              2 * nc, max_norm, g)
        except BaseException as exc:
            caught.append(exc)
            return -1
        return 0

    if lin == "schur":
        A, Bc, Sm = np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, n))
        piv, Jbuf = np.zeros(n, dtype=np.int64), np.zeros((2 * n, 2 * n))

        def psetup(t, y, jok, jcur, gamma):
            try:
                if not jok:
                    count[1] += 1
                    model.jac(phase.tau(t), y, mode, frozen, out=Jbuf)
                    A[:] = -Jbuf[n:, :n]
                    Bc[:] = -Jbuf[n:, n:]
                    jcur.value = True
                else:
                    jcur.value = False
                if not sk.schur_setup(A, Bc, gamma, Sm, piv):
                    return 1                  # recoverable: CVODE retries a smaller step
            except BaseException as exc:
                caught.append(exc)
                return -1
            return 0

        def psolve(t, y, r, z, gamma, delta, lr):
            try:
                sk.schur_solve(A, Sm, piv, gamma, r, z)
            except BaseException as exc:
                caught.append(exc)
                return -1
            return 0

        lin_opts = dict(linsolver="spgmr", precond_type="left", prec_setupfn=psetup,
                        prec_solvefn=psolve, maxl=int(o["krylov_dim"]))
    elif lin == "modal" and pack is not None:
        modal_psetup, modal_psolve = pk.modal_psetup, pk.modal_psolve

        def psetup(t, y, jok, jcur, gamma):
            try:
                jcur.value = not jok
                return modal_psetup(t, y, jok, gamma, PF, PI)
            except BaseException as exc:
                caught.append(exc)
                return -1

        def psolve(t, y, r, z, gamma, delta, lr):
            try:
                modal_psolve(r, z, gamma, PF, PI)
            except BaseException as exc:
                caught.append(exc)
                return -1
            return 0

        lin_opts = dict(linsolver="spgmr", precond_type="left", prec_setupfn=psetup,
                        prec_solvefn=psolve, maxl=int(o["krylov_dim"]))
    elif lin == "modal":
        q, nc_all = Kc.shape[2], model.n_springs
        R = np.ascontiguousarray(np.concatenate([V, model.Bt], axis=1))
        p = R.shape[1]
        mcore, Uc = np.zeros((Kc.shape[1], q)), np.zeros((n, q))
        kact, cact = np.zeros(nc_all), np.zeros(nc_all)
        dg, L = np.zeros(n), np.zeros((n, p))
        small, piv = np.zeros((p, p)), np.zeros(p, dtype=np.int64)

        def psetup(t, y, jok, jcur, gamma):
            try:
                if not jok:
                    count[1] += 1
                    sk.modal_jacobian(phase.tau(t), y, ko, MiU, Kc, B, S, cl, mode, frozen,
                                      mcore, Uc, kact, cact)
                    jcur.value = True
                else:
                    jcur.value = False
                if not sk.modal_setup(kd, cd, Uc, MiBt, R, kact, cact, gamma, dg, L, small,
                                      piv):
                    return 1                  # recoverable: CVODE retries a smaller step
            except BaseException as exc:
                caught.append(exc)
                return -1
            return 0

        def psolve(t, y, r, z, gamma, delta, lr):
            try:
                sk.modal_solve(kd, Uc, V, MiBt, B, kact, L, R, dg, small, piv, gamma, r, z)
            except BaseException as exc:
                caught.append(exc)
                return -1
            return 0

        lin_opts = dict(linsolver="spgmr", precond_type="left", prec_setupfn=psetup,
                        prec_solvefn=psolve, maxl=int(o["krylov_dim"]))
    else:
        lin_opts = dict(linsolver="dense", jacfn=jac if use_jac else None)

    messages = []

    def err_handler(code, module, function, msg, user_data=None):
        messages.append(f"{function.decode(errors='replace')}: {msg.decode(errors='replace')}"
                        if isinstance(msg, bytes) else str(msg))

    solver = ode("cvode", rhs if pack is None else packed_rhs, old_api=False, lmm_type="BDF",
                 nonlinsolver="newton",
                 rtol=spec.rtol, atol=spec.atol,
                 max_step_size=spec.max_step if np.isfinite(spec.max_step) else 0.0,
                 max_steps=int(o["max_steps"]), order=int(o["max_order"]),
                 first_step_size=float(o["first_step"]),
                 rootfn=root if pack is None else packed_root, nr_rootfns=2 * nc + 1,
                 err_handler=err_handler, **lin_opts)
    builder = TrajectoryBuilder(n, model.system.outputs)
    switcher = ModeSwitcher(builder, 1e-14 * max(1.0, abs(spec.t1)))
    stats = {"n_rhs": 0, "n_jac": 0, "n_lu": 0, "n_restarts": 0, "n_events": 0,
             "n_err_test_fails": 0, "linear_solver": lin,
             "jacobian": "analytic" if (use_jac or lin != "dense") else "dq"}
    acc = {"n_steps": 0}
    out = spec.t_out
    t, y = spec.t0, spec.y0.copy()
    k = int(np.searchsorted(out, t, side="right"))
    if k:
        builder.add_samples(out[:k], np.tile(y[:n], (k, 1)), np.tile(y[n:], (k, 1)))
    targets = list(out[k:])
    if not targets or targets[-1] < spec.t1:
        targets.append(spec.t1)
    n_samples_targets = out.size - k

    def harvest():
        info = solver.get_info()
        acc["n_steps"] += int(info.get("NumSteps", 0))
        stats["n_lu"] += int(info.get("NumLinSolvSetups", 0))
        stats["n_err_test_fails"] += int(info.get("NumErrTestFails", 0))

    def finish(status, message=""):
        harvest()
        if pack is not None:
            c = pack.counts()
            count[0], count[2] = c[0], c[2]
            if lin == "modal":
                count[1] = c[1]
        stats["n_rhs"], stats["n_jac"] = int(count[0]), int(count[1])
        stats["n_events"] = switcher.n_events
        builder.set_final(t, y[:n], y[n:], mode)
        return builder.build("cvode", acc["n_steps"], stats, status, message)

    def reraise_caught():
        exc = caught.pop(0)
        caught.clear()
        if isinstance(exc, KeyboardInterrupt):
            raise exc
        raise exc

    try:
        solver.init_step(t, y)
        if caught:
            reraise_caught()
        for i_target, target in enumerate(targets):
            t_work = t
            while True:
                if target - t <= 1e-15 * max(1.0, abs(target)):
                    r_flag, t_r, y_r = _SUCCESS, target, y
                else:
                    r = solver.step(target)
                    if caught:
                        reraise_caught()
                    r_flag = int(r.flag)
                    if r_flag == _TOO_MUCH_WORK and r.errors.t is not None and \
                            r.errors.t - t_work > 1e-9 * max(abs(t_work), spec.max_step
                                                             if np.isfinite(spec.max_step)
                                                             else 1.0):
                        t_work = r.errors.t          # max_steps per call, but progressing
                        continue
                    if r_flag < 0:
                        h = solver.get_info().get("LastStep", np.nan)
                        why = f"CVODE flag {r_flag}: {r.message}"
                        if messages:
                            why += f" ({messages[-1]})"
                        if r.errors.y is not None and not np.all(np.isfinite(r.errors.y)):
                            why += "; the state became non-finite"
                        t_err = r.errors.t if r.errors.t is not None else t
                        raise _failure(t_err, h, why, finish("failed", why))
                    t_r, y_r = float(r.values.t), np.array(r.values.y)
                if r_flag in (_SUCCESS, _WARNING):
                    t, y = target, np.array(y_r)
                    if i_target < n_samples_targets:
                        builder.add_samples([target], y[None, :n], y[None, n:])
                    break
                # a root: blow-up guard or branch exit
                if np.max(np.abs(y_r[:n])) >= max_norm * (1 - 1e-12):
                    t, y = t_r, y_r
                    h = solver.get_info().get("LastStep", np.nan)
                    why = (f"max |x| reached max_norm = {max_norm:.3g}: the response grows "
                           "without bound (unstable system: negative stiffness, parametric "
                           "instability); raise max_norm if such growth is expected")
                    raise _failure(t_r, h, why, finish("failed", why))
                if nc:
                    g = model.exit_functions(phase.tau(t_r), y_r[:n], mode)
                    idx = [int(i) for i in np.flatnonzero(g[: 2 * nc] <= 0.0)]
                else:
                    idx = []
                t, y = t_r, y_r
                if idx:
                    switcher.apply(t_r, y_r[:n], y_r[n:], mode, idx)
                    harvest()
                    stats["n_restarts"] += 1
                    solver.init_step(t_r, y_r)
                    if caught:
                        reraise_caught()
                if spec.progress is not None:
                    spec.progress(t)
            if spec.progress is not None:
                spec.progress(t)
    except KeyboardInterrupt:
        raise IntegrationInterrupted(finish("interrupted", "KeyboardInterrupt")) from None
    except IntegrationFailed as exc:
        if exc.trajectory is None:
            exc.trajectory = finish("failed", str(exc))
        raise
    return finish("complete")


#: Largest off-diagonal entry ``|A_ij|`` of ``M^-1 K_0`` and ``M^-1 C`` relative to
#: ``sqrt(|A_ii A_jj|)`` for the ``"modal"`` preconditioner to apply.
MODAL_OFFDIAG_TOL = 1e-8

#: The same bound for the right-hand side itself to drop the off-diagonal entries: they are
#: then round-off of the modal transformation (assembly III: 1.6e-11), and leaving them out
#: changes the modes by that relative amount and the frequencies by its square, two orders
#: below the error of an integration at rtol 1e-8.
MODAL_RHS_TOL = 1e-10


def modal_structure(model, tol=MODAL_OFFDIAG_TOL):
    """Whether the ``"modal"`` linear solver applies to ``model``, and why not: a force law of
    the springs' kind only (no generic ``nonlinear``), a stiffness that is a mean plus a
    low-rank periodic part (or constant), and diagonal ``M^-1 K_0`` and ``M^-1 C`` (modal
    coordinates) to ``tol`` (``|A_ij| <= tol sqrt(|A_ii A_jj|)``)."""
    if model.generic is not None:
        return False, "a generic nonlinear force (its Jacobian has no known structure)"
    if model.MiD.shape[0] != 1:
        return False, ("the periodic part of K is not low-rank (compile_system's low_rank "
                       "factorisation was not used)")
    for name, A in (("M^-1 K_0", model.MiD[0]), ("M^-1 C", model.MiC)):
        d = np.sqrt(np.abs(np.diag(A)))
        off = np.abs(A - np.diag(np.diag(A)))
        with np.errstate(divide="ignore", invalid="ignore"):
            rel = np.where(off > 0, off / (d[:, None] * d[None, :]), 0.0)
        worst = float(np.max(rel)) if rel.size else 0.0
        if not worst <= tol:
            return False, (f"{name} is not diagonal (an off-diagonal entry is {worst:.3g} of "
                           f"the geometric mean of its two diagonal entries, allowed {tol:g})")
    return True, ""


def _last_step(solver):
    try:
        return float(solver.get_info().get("LastStep", np.nan))
    except Exception:
        return np.nan


def _failure(t, h, why, traj):
    return IntegrationFailed(
        f"cvode failed at t = {float(t):.9g} s (last step h = {float(h):.3g} s): {why}. Try: "
        "check the system is stable (Floquet multipliers, stiffness definiteness), a smaller "
        "max_step, looser rtol/atol, or backend='scipy' for a second opinion.",
        trajectory=traj, t=float(t), step=float(h))
