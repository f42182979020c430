"""Running a speed sweep: points stored as they come, interrupt and resume, the result file.

:func:`run_speed_sweep` builds the model once (:func:`gearsim.analyses.hb_sweep.model.build_speed_model`),
runs the LTV sweep or the NLTV continuation (:mod:`gearsim.analyses.hb_sweep.solve`) and

* after every point (LTV: at most every ``flush_s`` seconds) rewrites the checkpoint
  ``<result>.state.npz`` atomically (temporary file, fsync, ``os.replace``;
  :func:`gearsim.jobs.store.atomic_write_bytes`): the points so far, the sweep's definition and
  its hash, a SHA-256 over everything, and for the NLTV branch the
  :class:`~solvers.continuation.ContinuationState` arrays of the last point;
* on Ctrl-C writes the checkpoint and the partial result (attribute ``complete = "no"``) and
  raises :class:`SpeedSweepInterrupted` (a ``KeyboardInterrupt``) carrying the run; a solver
  failure does the same and re-raises the :class:`~solvers.errors.SolverError`;
* with ``resume=True`` reads the checkpoint, refuses it (naming what differs) if the case or
  the settings changed, and continues: LTV points not yet computed; the NLTV branch from the
  saved state, so the points are those the uninterrupted run yields;
* at the end writes the result (netCDF4/HDF5, :func:`gearsim.results.io.save_result`) and removes
  the checkpoint. Nothing is pickled; checkpoints are read with ``allow_pickle=False``.
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import os
import sys
import time
from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np

from gearsim.errors import CaseError
from gearsim.analyses.hb_sweep.model import SpeedModel, SweepSettings, build_speed_model
from gearsim.analyses.hb_sweep.solve import SweepPoint, ltv_sweep, nltv_branch
from solvers.errors import SolverError

DIRECTIONS = ("up", "down", None)


class SpeedSweepInterrupted(KeyboardInterrupt):
    """Ctrl-C during a speed sweep: ``run`` holds the points so far (stored, resumable)."""

    def __init__(self, message: str, run: "SpeedSweepRun"):
        super().__init__(message)
        self.run = run


@dataclass
class SpeedSweepRun:
    """What :func:`run_speed_sweep` did.

    Attributes
    ----------
    model : SpeedModel
    points : list of SweepPoint
        In the order computed (resumed runs: the stored ones first).
    speeds : (N,) array or None
        The LTV speed grid [rad/s] (None for the NLTV branch).
    definition : dict
        Case hash, settings, range, points, direction.
    complete : bool
    path : str or None
        The result file.
    reused : int
        Points read from the checkpoint.
    case_text : str
        The case TOML.
    """

    model: SpeedModel
    points: list
    speeds: Optional[np.ndarray]
    definition: dict
    complete: bool
    path: Optional[str]
    reused: int = 0
    case_text: str = ""

    @property
    def dataset(self):
        """The result as an :class:`xarray.Dataset` (:func:`gearsim.analyses.hb_sweep.output.build_dataset`)."""
        from gearsim.analyses.hb_sweep.output import build_dataset
        return build_dataset(self)


def sweep_definition(case_text: str, settings: SweepSettings, speed_start: float,
                     speed_end: float, points: int) -> dict:
    """The definition checked on resume (JSON-able)."""
    return {"method": "nltv" if settings.nonlinear else "ltv",
            "case_hash": hashlib.sha256(case_text.encode("utf-8")).hexdigest(),
            "settings": json.loads(settings.to_json()),
            "speed_start_rad_s": float(speed_start), "speed_end_rad_s": float(speed_end),
            "points": int(points)}


def definition_hash(definition: dict) -> str:
    """SHA-256 of the canonical JSON of a definition."""
    return hashlib.sha256(json.dumps(definition, sort_keys=True).encode()).hexdigest()


def checkpoint_path(out: str) -> str:
    """``<out>.state.npz``."""
    return os.fspath(out) + ".state.npz"


def _ends(speed_from, speed_to, direction):
    if direction not in DIRECTIONS:
        raise CaseError(f"direction = {direction!r}: allowed up, down")
    for name, v in (("--from", speed_from), ("--to", speed_to)):
        if not (math.isfinite(v) and v > 0):
            raise CaseError(f"{name} = {v!r} rad/s: give a positive speed, e.g. 1000rpm")
    if speed_from == speed_to:
        raise CaseError(f"--from = --to = {speed_from * 30 / math.pi:.6g} rpm: give a range")
    lo, hi = sorted((float(speed_from), float(speed_to)))
    if direction == "up":
        return lo, hi
    if direction == "down":
        return hi, lo
    return float(speed_from), float(speed_to)


def run_speed_sweep(case, settings: SweepSettings, speed_from: float, speed_to: float,
                    points: int = 200, direction: Optional[str] = None,
                    out: Optional[str] = None, resume: bool = False, overwrite: bool = False,
                    case_text: Optional[str] = None, progress: Optional[bool] = None,
                    on_point: Optional[Callable[[SweepPoint], None]] = None,
                    flush_s: float = 2.0) -> SpeedSweepRun:
    """Run (or continue) a speed sweep of ``case``.

    Parameters
    ----------
    case : Case
    settings : SweepSettings
    speed_from, speed_to : float
        Input speeds [rad/s].
    points : int
        LTV: speeds of the uniform grid, ends included. NLTV: the largest speed step of the
        continuation is ``|to - from| / (points - 1)``.
    direction : {"up", "down"}, optional
        Traverse the range upward or downward whatever the order of ``from`` and ``to``
        (default: from ``speed_from`` towards ``speed_to``).
    out : str, optional
        Result file (and checkpoint ``<out>.state.npz``); None keeps everything in memory.
    resume, overwrite : bool
        Continue a stored sweep / replace an existing result.
    case_text : str, optional
        The case TOML (stored in the result; its hash is checked on resume).
    progress : bool, optional
        tqdm bar on stderr (default: when stderr is a terminal).
    on_point : callable, optional
        Called with every new point after it is stored (a ``KeyboardInterrupt`` raised there
        stops the sweep like Ctrl-C).
    flush_s : float
        LTV: checkpoint at most this often (the NLTV branch is stored at every point).

    Raises
    ------
    CaseError
        Bad settings or range; an existing result without ``resume``/``overwrite``; a checkpoint
        of another sweep.
    SpeedSweepInterrupted
        On Ctrl-C (the points so far are stored).
    SolverError
        A point that fails (the points before it are stored).
    """
    settings.validate()
    if not (isinstance(points, (int, np.integer)) and points >= 2):
        raise CaseError(f"--points = {points!r}: need a whole number >= 2")
    start, end = _ends(speed_from, speed_to, direction)
    if case_text is None:
        case_text = _case_text(case)
    definition = sweep_definition(case_text, settings, start, end, points)
    dhash = definition_hash(definition)
    stored = _prepare_files(out, dhash, definition, resume, overwrite)
    if isinstance(stored, FinishedRun):
        return stored
    sm = build_speed_model(case, settings)
    pts = stored["points"] if stored else []
    speeds = None if settings.nonlinear else np.linspace(start, end, points)
    run = SpeedSweepRun(sm, list(pts), speeds, definition, False, out, len(pts), case_text)
    if settings.nonlinear:
        gen = nltv_branch(sm, start, end, points, resume=stored["state"] if stored else None)
        total = None
    else:
        prev = pts[-1].multipliers if pts else None
        gen = ltv_sweep(sm, speeds, skip=[p.index for p in pts], previous_multipliers=prev)
        total = points
    bar = _bar(progress, total, len(pts), "sweep")
    last_flush = time.monotonic()
    try:
        for pt in gen:
            run.points.append(pt)
            now = time.monotonic()
            if out and (settings.nonlinear or now - last_flush >= flush_s):
                write_checkpoint(out, run, dhash)
                last_flush = now
            if bar is not None:
                bar.update(1)
                bar.set_postfix_str(f"{pt.speed * 30 / math.pi:.1f} rpm")
            if on_point is not None:
                on_point(pt)
    except KeyboardInterrupt:
        _save_partial(run, dhash)
        raise SpeedSweepInterrupted(
            f"interrupted after {len(run.points)} points"
            + (f" (stored in {checkpoint_path(out)}; continue with --resume)" if out else ""),
            run) from None
    except SolverError:
        _save_partial(run, dhash)
        raise
    finally:
        if bar is not None:
            bar.close()
    run.complete = True
    if out:
        from gearsim.results.io import save_result
        save_result(run.dataset, out)
        ck = checkpoint_path(out)
        if os.path.exists(ck):
            os.remove(ck)
    return run


def _bar(progress, total, initial, desc):
    if progress is None:
        progress = sys.stderr.isatty()
    if not progress:
        return None
    from tqdm import tqdm
    return tqdm(total=total, initial=initial, desc=desc, unit="pt", file=sys.stderr,
                dynamic_ncols=True)


def _case_text(case) -> str:
    if case.source and os.path.isfile(case.source):
        with open(case.source, "rb") as fh:
            return fh.read().decode("utf-8")
    return json.dumps(case.raw, sort_keys=True, default=str)


def _save_partial(run: SpeedSweepRun, dhash: str) -> None:
    """Checkpoint and partial result of a stopped sweep (nothing when no point was done)."""
    if not run.path or not run.points:
        return
    from gearsim.results.io import save_result
    write_checkpoint(run.path, run, dhash)
    save_result(run.dataset, run.path)


def _prepare_files(out, dhash, definition, resume, overwrite):
    """Check the result and checkpoint paths; return the stored points to resume from (or None),
    or a :class:`FinishedRun` for a finished result on ``resume``."""
    if out is None:
        if resume:
            raise CaseError("--resume needs --out RESULT.nc (where the sweep was stored)")
        return None
    ck = checkpoint_path(out)
    if overwrite and not resume:
        if os.path.exists(ck):
            os.remove(ck)
        return None
    if resume and os.path.exists(ck):
        return read_checkpoint(ck, dhash, definition)
    if os.path.exists(out):
        if not resume:
            raise CaseError(f"--out {out} exists: continue or keep it with --resume, replace it "
                            f"with --overwrite")
        from gearsim.results.io import load_result
        ds = load_result(out)
        if ds.attrs.get("definition_hash") != dhash:
            raise CaseError(f"--resume: {out} holds another sweep ({_differs(ds.attrs, definition)})")
        if ds.attrs.get("complete") == "yes":
            return FinishedRun(out, ds)
        raise CaseError(f"--resume: {out} is an interrupted sweep but its checkpoint {ck} is "
                        f"missing; run it again with --overwrite")
    if os.path.exists(ck) and not resume:
        raise CaseError(f"a checkpoint {ck} of an interrupted sweep exists: continue it with "
                        f"--resume or start again with --overwrite")
    return None


class FinishedRun:
    """A finished result read back on ``resume`` (nothing recomputed): ``path``, ``dataset``,
    ``complete`` (True), ``points`` (empty), ``reused`` (0)."""

    def __init__(self, path, ds):
        self.path, self._ds, self.complete, self.points, self.reused = path, ds, True, [], 0

    @property
    def dataset(self):
        """The stored result."""
        return self._ds


def _differs(attrs, definition) -> str:
    try:
        old = json.loads(attrs.get("sweep_definition", "{}"))
    except ValueError:
        return "unreadable definition"
    diff = []
    for k in sorted(set(old) | set(definition)):
        if k == "settings":
            a, b = old.get(k, {}), definition.get(k, {})
            diff += [f"{kk}: stored {a.get(kk)!r}, now {b.get(kk)!r}" for kk in sorted(set(a) | set(b))
                     if a.get(kk) != b.get(kk)]
        elif old.get(k) != definition.get(k):
            diff.append("the case file changed" if k == "case_hash" else
                        f"{k}: stored {old.get(k)!r}, now {definition.get(k)!r}")
    return "; ".join(diff) or "definition hash differs"


# ----------------------------------------------------------------------------- checkpoint
_FIELDS = ("index", "speed", "stable", "harmonic_change", "converged", "residual", "fold_speed")


def _point_arrays(points) -> dict:
    P = len(points)
    d = {f: np.array([float(getattr(p, f)) for p in points]) for f in _FIELDS}
    for key in ("mean", "rms", "ptp", "orders", "coefficients"):
        d["m_" + key] = np.array([p.metrics[key] for p in points])
    d["m_top_fraction"] = np.array([p.metrics["top_fraction"] for p in points])
    nm = max((p.multipliers.size for p in points), default=0)
    mult = np.full((P, nm), np.nan + 0j)
    for i, p in enumerate(points):
        mult[i, :p.multipliers.size] = p.multipliers
    d["multipliers"] = mult
    d["flags"] = np.array([json.dumps(list(p.flags)) for p in points], dtype=str)
    return d


def _points_from_arrays(d) -> list:
    out = []
    for i in range(d["index"].size):
        met = {key: np.array(d["m_" + key][i]) for key in ("mean", "rms", "ptp", "orders",
                                                            "coefficients")}
        met["top_fraction"] = float(d["m_top_fraction"][i])
        mult = np.array(d["multipliers"][i])
        mult = mult[np.isfinite(mult)]
        out.append(SweepPoint(int(d["index"][i]), float(d["speed"][i]), met, mult,
                              float(d["stable"][i]), float(d["harmonic_change"][i]),
                              bool(d["converged"][i]), float(d["residual"][i]),
                              json.loads(str(d["flags"][i])), float(d["fold_speed"][i])))
    return out


def write_checkpoint(out: str, run: SpeedSweepRun, dhash: str) -> str:
    """Atomically write ``<out>.state.npz`` with the points so far (and the last NLTV state)."""
    from gearsim.jobs.store import atomic_write_bytes, checksum
    arrays = _point_arrays(run.points)
    arrays["definition"] = np.array(json.dumps(run.definition, sort_keys=True))
    arrays["definition_hash"] = np.array(dhash)
    if run.points and run.points[-1].state is not None:
        for k, v in run.points[-1].state.items():
            arrays["state_" + k] = np.asarray(v)
    arrays["checksum"] = np.array(checksum(arrays))
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    path = checkpoint_path(out)
    atomic_write_bytes(path, lambda fh: fh.write(buf.getvalue()))
    return path


def read_checkpoint(path: str, dhash: str, definition: dict) -> dict:
    """Points (and NLTV state) of a checkpoint of this sweep.

    Raises
    ------
    CaseError
        If it belongs to another sweep, or is damaged.
    """
    from gearsim.jobs.store import checksum
    try:
        with np.load(path, allow_pickle=False) as z:
            d = {k: z[k] for k in z.files}
    except Exception as exc:
        raise CaseError(f"checkpoint {path} cannot be read ({type(exc).__name__}); start again "
                        f"with --overwrite") from None
    ok = "checksum" in d and str(d["checksum"]) == checksum({k: v for k, v in d.items()
                                                            if k != "checksum"})
    if not ok:
        raise CaseError(f"checkpoint {path} is damaged (checksum); start again with --overwrite")
    if str(d["definition_hash"]) != dhash:
        raise CaseError(f"--resume: {path} is another sweep "
                        f"({_differs({'sweep_definition': str(d['definition'])}, definition)})")
    state = {k[6:]: d[k] for k in d if k.startswith("state_")} or None
    if definition["method"] == "nltv" and d["index"].size and state is None:
        raise CaseError(f"checkpoint {path} has no continuation state; start again with --overwrite")
    return {"points": _points_from_arrays(d), "state": state}
