"""The speed sweep of a model: :func:`hb_sweep` (``model.hb_sweep``).

It builds the reduced periodic model once
(:func:`gearsim.analyses.hb_sweep.model.build_speed_model`), runs the LTV sweep or the NLTV
continuation (:mod:`gearsim.analyses.hb_sweep.solve`), stores every point as it comes in the
sweep engine's per-point store ``<out>.parts/`` (:mod:`gearsim.analyses.hb_sweep.store`,
:class:`gearsim.jobs.store.PartStore`) when ``out`` is given, and returns an
:class:`~gearsim.analyses.hb_sweep.output.HBSweepResult`. On Ctrl-C the points so far stay
stored (:class:`gearsim.jobs.engine.SweepInterrupted`); ``resume=True`` continues without
recomputing them and gives the same numbers bit for bit as an uninterrupted run (LTV points are
independent; the NLTV branch continues from the stored
:class:`~solvers.continuation.ContinuationState`). A finished sweep writes ``out`` (netCDF) and
removes the parts folder.

Dependencies run one way: ``model -> solve -> store, output -> run``.
"""

from __future__ import annotations

import json
import math
import os
import shutil

import numpy as np

from gearsim.analyses.hb_sweep.model import SweepSettings, build_speed_model
from gearsim.analyses.hb_sweep.output import HBSweepResult, build_dataset
from gearsim.analyses.hb_sweep.solve import bifurcation_flags, ltv_sweep, nltv_branch
from gearsim.analyses.hb_sweep.store import point_record, stored_points
from gearsim.case.units import as_si_range
from gearsim.case.limits import as_count, as_torque, check_memory, check_size, check_speed
from gearsim.errors import CaseError, OutputError
from gearsim.jobs.engine import (SweepInterrupted, changed_files, definition_hash, file_digests,
                                 parts_folder)
from gearsim.analyses.frame_record import (check_frame_record, check_unrecorded_argument,
                                       frame_record, without_record)
from gearsim.jobs.point import short_hash
from gearsim.jobs.progress import progress_bar
from gearsim.jobs.store import PartStore
from gearsim.results.io import load_result
from gearsim.safe_write import check_writable, write_failure
from solvers.hb.threads import single_blas_thread

FORMAT = "gearsim-hb-sweep-2"
DIRECTIONS = ("up", "down", None)
N_DEFAULT = 200          # points of a "START:STOP unit" range


def hb_sweep(model, speed, *, torque=None, harmonics=20, damping=None, nonlinear=False,
             modes=None, direction=None, stability=None, stability_modes=12,
             stability_harmonics=6, harmonic_check=True, orders=5, samples=32, slices=None,
             contact_damping="linear", progress=None, out=None, resume=False,
             overwrite=False, route="auto", qp_orders=None, qp_truncation="box",
             qp_stability_orders=2, unrecorded_frame_terms=None):
    """Steady-state dynamic transmission error against input speed by harmonic balance.

    The periodic gear model of Vinayak & Singh (1998) (§3.3, Fig. 4; the time-varying mesh of
    eqs. 12, 17, 23; mesh damping of eq. 35), built once and projected on its elastic modes
    (eq. 45; the rigid drive-line rotation removed, the mean speed imposed). LTV: one harmonic
    balance solve per speed, a harmonic-count check and the Floquet multipliers of the
    homogeneous system at every point. NLTV (``nonlinear=True``: contact loss and back-side
    contact): pseudo-arclength continuation in speed through the folds, Hill stability and the
    bifurcations between points. See ``docs/speed_sweep.md``.

    Parameters
    ----------
    model : gearsim.Model
    speed : str, array or (from, to)
        Input speeds: ``"2000:40000:200 rpm"``, an array (pint or SI [rad/s]) or a pair
        (:func:`gearsim.case.units.as_si_range`; ``"START:STOP rpm"`` has 200 points). LTV: the
        speeds computed, in the order given. NLTV: the branch goes from the first to the last
        speed, at most ``|last - first| / (n - 1)`` apart (``n`` values).
    torque : str, quantity or float, optional
        Input torque (default the case's ``[operating] torque``).
    harmonics : int
        Harmonics ``H`` of the base frequency.
    damping : float, optional
        Modal damping ratio on every elastic mode, replacing the case's ``[damping]
        modal_ratio`` (``model.with_damping``); the mesh damping (eq. 35) is unchanged.
    nonlinear : bool
        NLTV: mesh contact cells with contact loss and backlash.
    modes : int, optional
        Elastic modes kept (default all; NLTV at most 12).
    direction : {"up", "down"}, optional
        Traverse the speeds upward or downward whatever their order (default: as given).
    stability : {"monodromy", "hill", "none"}, optional
        Floquet multipliers at every point: the monodromy matrix of the LTV stability model
        (sixth-order Magnus), or Hill's method. Default: monodromy (LTV), hill (NLTV; the
        nonlinear sweep takes hill or none).
    stability_modes, stability_harmonics : int
        LTV stability model: lowest elastic modes, and Hill's harmonics (``stability="hill"``).
    harmonic_check : bool
        LTV: second solve at ``H + max(2, H // 2)`` harmonics at every point.
    orders : int
        Mesh orders whose DTE amplitudes are reported.
    samples : int
        Samples per cycle of the fastest mesh of the periodic model.
    slices : int, optional
        Slices per contact line (default each mesh's).
    contact_damping : {"linear", "contact"}
        NLTV: mesh damping always acting (linear, as Kahraman & Singh 1990) or only in contact.
    progress : bool, optional
        A progress bar on stderr (default: when stderr is a terminal).
    out : str, optional
        Result file (netCDF); points are stored as they come in ``<out>.parts/``. None keeps
        everything in memory.
    resume : bool
        Continue the sweep stored at ``out`` (a finished result is read back, not recomputed).
    overwrite : bool
        Replace what is stored at ``out``.
    unrecorded_frame_terms : bool, optional
        Planetary sets: a sweep's definition records whether its points have the carrier-frame
        terms, and resuming one with the other setting is refused; a store written before the
        record existed is refused too unless this says how its points were computed (True: with
        the terms, False: without; accepted when equal to this sweep's setting,
        :mod:`gearsim.analyses.frame_record`).
    route : {"auto", "single", "multi"}
        Single-frequency harmonic balance on the common period, or the multi-frequency one on
        the torus of mesh and revolution phases (:mod:`gearsim.analyses.hb_sweep.quasi`,
        ``docs/sidebands.md``); ``"auto"`` goes multi-frequency when the common period needs
        more than :data:`~gearsim.analyses.hb_sweep.quasi.MULTI_THRESHOLD` samples. The route
        taken and why: the result's ``route`` / ``route_reason`` attributes.
    qp_orders : int, sequence or dict, optional
        Multi-frequency route: harmonic orders per base phase
        (:func:`~gearsim.analyses.hb_sweep.quasi.phase_orders`; default mesh 8, revolution 3).
    qp_truncation : {"box", "total"}
        Multi-frequency route: box or total-degree harmonic set.
    qp_stability_orders : int
        Multi-frequency route with ``stability="hill"`` (its default is ``"none"``; there is no
        monodromy without a period): harmonic order per base phase of the quasi-periodic Hill
        estimate on the lowest ``stability_modes`` modes
        (:func:`~gearsim.analyses.hb_sweep.quasi.qp_stability`, a dense eigenproblem per speed).

    Returns
    -------
    HBSweepResult or OrderSpectrumResult
        Single-frequency: :class:`HBSweepResult` (its ``order_spectrum()`` gives the spectrum);
        multi-frequency: :class:`~gearsim.results.spectrum.OrderSpectrumResult` (DTE lines per
        mesh and speed; ``max_real_exponent`` / ``stable`` per speed with ``stability="hill"``;
        no ``out`` checkpoints).

    Raises
    ------
    gearsim.errors.CaseError
        Bad arguments (naming them); something stored at ``out`` without ``resume`` or
        ``overwrite``; ``resume`` of another sweep (naming what differs).
    gearsim.jobs.engine.SweepInterrupted
        On Ctrl-C (the points so far are stored; its ``result`` holds them).
    solvers.errors.SolverError
        A point that fails (the points before it are stored), saying the speed and why.
    """
    from gearsim.analyses.hb_sweep.quasi import build_qp_speed_model, choose_route, qp_spectrum

    model = model.with_damping(damping)
    taken, reason = choose_route(model.case, route, samples=samples, nonlinear=nonlinear,
                                 lti=model.lti)
    if taken == "multi":
        qp_stability_orders = as_count(qp_stability_orders, "qp_stability_orders", maximum=8)
        if stability not in (None, "none", "hill"):
            raise CaseError(f"stability = {stability!r}: the multi-frequency response has no "
                            f"period (no monodromy); allowed hill (the quasi-periodic Hill "
                            f"estimate) or none")
        if resume:
            raise CaseError("resume: the multi-frequency sweep keeps no checkpoints (it is "
                            "fast); run it again, or use route = 'single'")
        if out is not None:
            out = os.fspath(out)
            check_writable(out)
            if os.path.exists(out) and not overwrite:
                raise CaseError(f"out = {out}: a result is stored there; give overwrite=True "
                                f"to replace it")
        settings = _settings(torque=torque, harmonics=harmonics, nonlinear=False, modes=modes,
                             stability=stability or "none", stability_modes=stability_modes,
                             stability_harmonics=stability_harmonics, harmonic_check=False,
                             orders=orders, samples=samples, slices=slices,
                             contact_damping=contact_damping)
        speeds = _speeds(speed, direction)
        with single_blas_thread():
            qsm = build_qp_speed_model(model.case, settings, qp_orders=qp_orders,
                                       truncation=qp_truncation)
        res = qp_spectrum(qsm, speeds, {"route_reason": reason, "case_name": model.case.name},
                          progress=progress,
                          stability=((stability_modes, qp_stability_orders)
                                     if stability == "hill" else None))
        if out is not None:
            res.save(out)
        return res
    settings = _settings(torque=torque, harmonics=harmonics, nonlinear=nonlinear, modes=modes,
                         stability=stability, stability_modes=stability_modes,
                         stability_harmonics=stability_harmonics, harmonic_check=harmonic_check,
                         orders=orders, samples=samples, slices=slices,
                         contact_damping=contact_damping)
    speeds = _speeds(speed, direction)
    if nonlinear and speeds[0] == speeds[-1]:
        raise CaseError(f"speed = {speed!r}: the nonlinear sweep needs a range (its first and "
                        f"last speeds differ)")
    if resume and overwrite:
        raise CaseError("resume and overwrite exclude each other: pick one")
    case_text = model.text
    case_files = model.case.referenced_file_hashes()
    check_unrecorded_argument(unrecorded_frame_terms)
    definition = sweep_definition(case_text, settings, speeds, case_files,
                                  frame_record(model))
    dhash = definition_hash(definition)
    store_definition, store_hash = definition, dhash   # an unrecorded store: its own

    store, stored, lock = None, [], None
    if out is not None:
        out = os.fspath(out)
        check_writable(out)
        store = PartStore(parts_folder(out))
        if overwrite:  # under the lock: a sweep still running at out is never wiped
            lock = _lock(store)
        try:
            finished, accepted = _previous(out, store, definition, dhash, resume, overwrite,
                                           case_files, unrecorded_frame_terms)
            if accepted:
                store_definition = without_record(definition)
                store_hash = definition_hash(store_definition)
            if finished is not None:
                if lock is not None:
                    lock.close()
                return finished
            if lock is None:
                lock = _lock(store)
        except BaseException:
            if lock is not None:
                lock.close()
            raise
        n_max = _max_branch_points(len(speeds)) if nonlinear else len(speeds)
        stored = stored_points(store, store_hash, n_max, branch=nonlinear) if resume else []
    elif resume:
        raise CaseError("resume: give out, the result file the sweep was stored under")

    try:
        with single_blas_thread():  # the modes do not depend on earlier BLAS thread settings
            sm = build_speed_model(model.case, settings)
        check_hb_memory(sm, settings, _max_branch_points(len(speeds)) if nonlinear
                        else len(speeds))
    except BaseException:
        if lock is not None:
            lock.close()
        raise
    points = list(stored)
    if nonlinear:
        gen = nltv_branch(sm, speeds[0], speeds[-1], len(speeds),
                          resume=stored[-1].state if stored else None,
                          max_points=_max_branch_points(len(speeds)))
        total = None
    else:
        gen = ltv_sweep(sm, speeds, skip=[p.index for p in stored])
        total = len(speeds)

    def result(complete):
        pts = _with_ltv_flags(points) if not nonlinear else sorted(points,
                                                                   key=lambda p: p.index)
        ds = build_dataset(sm, pts, definition, dhash, complete, case_text)
        ds.attrs["route"], ds.attrs["route_reason"] = "single", reason
        return HBSweepResult(ds, pts, sm, len(stored), out)

    bar = progress_bar(total, "hb sweep", "point", enabled=progress, initial=len(stored))
    try:
        if store is not None:
            store.create(store_definition)
            store.remove_temporary()
        for pt in gen:
            points.append(pt)
            if store is not None:
                store.write(point_record(pt), store_hash)
            _after_point(pt)
            bar.update(1)
            bar.set_postfix_str(f"{pt.speed * 30 / math.pi:.1f} rpm", refresh=False)
    except KeyboardInterrupt:
        exc = SweepInterrupted(
            f"interrupted after {len(points)} points"
            + (f" (stored in {store.folder}; call again with resume=True to continue)"
               if store is not None else ""))
        exc.result = result(False)
        raise exc from None
    finally:
        bar.close()
        if lock is not None:
            lock.close()
    res = result(True)
    if out is not None:
        res.save(out)
        shutil.rmtree(store.folder, ignore_errors=True)
    return res


def check_hb_memory(sm, settings: SweepSettings, n_points: int = 1) -> None:
    """Refuse a sweep whose dense harmonic-balance matrices would not fit in memory
    (:func:`gearsim.case.limits.check_memory`): ``(2 H_b + 1) m`` unknowns, ``H_b`` the
    harmonics of the base frequency (mesh harmonics times mesh cycles per base period, raised
    for the convergence check), ``m`` modes; 8 bytes per entry of the dense Jacobian, twice
    (Jacobian and its factors); and the ``n_points`` solutions kept (coefficients, metrics)."""
    cycles = max([1] + [int(round(v)) for v in sm.mesh_harmonics.values()])
    H = max(settings.harmonics, settings.raised_harmonics) * cycles
    m = int(sm.system.n)
    n = (2 * H + 1) * m
    hs = (2 * settings.stability_harmonics * cycles + 1) * min(m, settings.stability_modes)
    need = 16.0 * max(n, 2 * hs) ** 2
    check_memory(need, f"the harmonic balance with harmonics = {settings.harmonics} on {m} "
                       f"modes ({n} unknowns)", "harmonics or modes")
    kept = n_points * (8.0 * 3 * n + 4096.0)      # coefficients, metrics, record per point
    check_size("speed", f"{n_points} points", kept,
               f"keeping {n_points} solutions of {n} harmonic coefficients")


def _after_point(point) -> None:
    """Called after every point is stored (a hook for tests: raising ``KeyboardInterrupt``
    here stops the sweep like Ctrl-C)."""


def _settings(*, torque, harmonic_check, **kw) -> SweepSettings:
    """The validated :class:`SweepSettings` of the arguments (one line per bad argument)."""
    t = as_torque(torque)
    if not isinstance(harmonic_check, (bool, np.bool_)):
        raise CaseError(f"harmonic_check = {harmonic_check!r}: True or False")
    s = SweepSettings(torque=t, check_raise=None if harmonic_check else 0, **kw)
    s.validate()
    return s


def _speeds(speed, direction) -> np.ndarray:
    """The input speeds [rad/s] in the order of the sweep."""
    if direction not in DIRECTIONS:
        raise CaseError(f"direction = {direction!r}: allowed 'up', 'down' or None")
    v = as_si_range(speed, "speed", "speed", n_default=N_DEFAULT, positive=True)
    check_speed(float(np.max(v)), "speed", speed)
    if direction == "up":
        v = np.sort(v)
    elif direction == "down":
        v = np.sort(v)[::-1]
    return np.ascontiguousarray(v, dtype=float)


def _max_branch_points(n: int) -> int:
    """The NLTV branch's safety limit (as :func:`~gearsim.analyses.hb_sweep.solve.nltv_branch`)."""
    return max(1000, 20 * n)


def sweep_definition(case_text: str, settings: SweepSettings, speeds,
                     case_files: dict | None = None, record: dict | None = None) -> dict:
    """What names a sweep (checked on resume; JSON-able): the case hash, the SHA-256 of every
    file the case reads (``case_files``: :meth:`~gearsim.case.spec.Case.referenced_file_hashes`),
    the settings and the speeds [rad/s] (NLTV: the ends and the number of values); for a model
    with planetary sets ``record`` (:func:`gearsim.analyses.frame_record.frame_record`): whether the
    carrier-frame terms are in."""
    speeds = [float(s) for s in speeds]
    nltv = settings.nonlinear
    d = {"format": FORMAT, "method": "nltv" if nltv else "ltv",
         "case_hash": short_hash(case_text), "files": file_digests(case_files),
         "settings": json.loads(settings.to_json()),
         "speed_rad_s": [speeds[0], speeds[-1]] if nltv else speeds, "points": len(speeds)}
    d.update(record or {})
    return json.loads(json.dumps(d, sort_keys=True))


def _with_ltv_flags(points) -> list:
    """LTV points in grid order with the bifurcation flags between consecutive points (computed
    from the stored multipliers, so that a resumed sweep flags as an uninterrupted one)."""
    pts = sorted(points, key=lambda p: p.index)
    prev = None
    for p in pts:
        p.flags = bifurcation_flags(prev, p.multipliers)
        prev = p.multipliers
    return pts


def _previous(out, store, definition, dhash, resume, overwrite, case_files=None,
              unrecorded=None):
    """Check what is stored at ``out``: ``(finished, accepted)``, a finished result to return
    on ``resume`` (or None to go on: the parts folder is then this sweep's or absent), and
    whether the store was written before the carrier-frame record and is continued on the
    caller's word (:func:`gearsim.analyses.frame_record.check_frame_record`). With ``overwrite``
    (the store's lock held) the parts and the result are removed."""
    if overwrite:
        store.clear()
        if os.path.exists(out):
            os.remove(out)
        return None, False
    if store.exists() and store.stored_indices():
        if not resume:
            raise CaseError(f"{store.folder} holds an unfinished sweep: continue it with "
                            f"resume=True, or start again with overwrite=True")
        old = store.read_definition()
        accepted = old is not None and check_frame_record(old, definition, store.folder,
                                                          unrecorded)
        want = definition_hash(without_record(definition)) if accepted else dhash
        if old is None or definition_hash(old) != want:
            raise CaseError(f"resume: {store.folder} holds another sweep "
                            f"({_differs(old or {}, definition, case_files)}); start again with "
                            f"overwrite=True, or give another out")
        return None, accepted
    if os.path.exists(out):
        if not resume:
            raise CaseError(f"{out} exists: keep it with resume=True, replace it with "
                            f"overwrite=True")
        ds = load_result(out)
        try:
            old = json.loads(ds.attrs.get("sweep_definition", "{}"))
        except ValueError:
            old = {}
        accepted = check_frame_record(old, definition, out, unrecorded)
        want = definition_hash(without_record(definition)) if accepted else dhash
        if ds.attrs.get("definition_hash") != want:
            raise CaseError(f"resume: {out} holds another sweep "
                            f"({_differs(old, definition, case_files)})")
        if ds.attrs.get("complete") != "yes":
            raise CaseError(f"resume: {out} is an interrupted sweep without its checkpoint "
                            f"{store.folder}; start again with overwrite=True")
        return HBSweepResult(ds, path=out), accepted
    return None, False


def _differs(old: dict, new: dict, case_files: dict | None = None) -> str:
    """What differs between two definitions (one line)."""
    diff = []
    for k in sorted(set(old) | set(new)):
        if k == "files":
            if old.get(k, {}) != new.get(k, {}):
                diff.append(changed_files(old.get(k), case_files or {
                    kk: {"sha256": v} for kk, v in new.get(k, {}).items()}))
        elif k == "settings":
            a, b = old.get(k, {}), new.get(k, {})
            diff += [f"{kk}: stored {a.get(kk)!r}, now {b.get(kk)!r}"
                     for kk in sorted(set(a) | set(b)) if a.get(kk) != b.get(kk)]
        elif old.get(k) != new.get(k):
            diff.append("the case changed" if k == "case_hash" else
                        "the speeds differ" if k == "speed_rad_s" else
                        f"{k}: stored {old.get(k)!r}, now {new.get(k)!r}")
    return "; ".join(diff) or "definition hash differs"


def _lock(store: PartStore):
    try:
        return store.lock()
    except OutputError:
        raise
    except BlockingIOError:
        raise CaseError(f"{store.folder} is in use by another running sweep; wait for it or "
                        f"stop it first") from None
    except OSError as exc:
        raise OutputError(write_failure(store.folder, exc)) from None
