"""The sweep engine: run a point function over a sweep space, checkpointing every point.

:func:`run_sweep` is the one engine behind every grid study. Given a sweep space (a
:class:`~gearsim.jobs.grid.Grid` of axes, or a list of point dicts) and a picklable point
function ``func(point) -> {name: float or ndarray}``, it

* runs the points on the chosen executor (``serial``, ``local`` processes or ``dask``), BLAS at
  one thread everywhere, so that every executor gives the same numbers bit for bit;
* stores each finished point at once in ``<out>.parts/`` (atomic writes,
  :mod:`gearsim.jobs.store`): Ctrl-C or SIGKILL loses nothing already done, and
  ``resume=True`` continues without recomputing finished points, after checking that the
  stored sweep is the same (case hash, space, point function);
* records a point that raises as failed, with its exception, and goes on;
* assembles the points, ordered by index whatever the completion order, into an
  :class:`xarray.Dataset` (:mod:`gearsim.jobs.dataset`) written atomically to ``out``
  (netCDF4/HDF5, :mod:`gearsim.results.io`), then removes the parts folder.

The point function declares the dimensions of its array outputs by an attribute
``dims = {"frequency_hz": ("mode",)}`` (and their coordinates by ``coords``), or they are given
to :func:`run_sweep`; it may define ``sweep_id``, a text naming what it computes with which
settings, checked on resume (default: its qualified name and partial arguments).
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import json
import os
import shutil
from dataclasses import dataclass, field

from gearsim.errors import CaseError, OutputError
from gearsim.jobs.dataset import build_dataset, records_from_dataset, sweep_dims
from gearsim.jobs.executors import make_executor
from gearsim.jobs.grid import as_space, space_from_dict
from gearsim.jobs.progress import progress_bar
from gearsim.jobs.point import function_identity, short_hash
from gearsim.jobs.store import PartStore, PointRecord
from gearsim.results.io import save_result
from gearsim.safe_write import check_writable, write_failure

FORMAT = "gearsim-sweep-1"


class SweepInterrupted(KeyboardInterrupt):
    """Ctrl-C during a sweep; the message says how many points are stored and how to resume."""


@dataclass
class SweepRun:
    """What :func:`run_sweep` did.

    Attributes
    ----------
    dataset : xarray.Dataset
    path : str
        The result file.
    computed : list of int
        Indices of the points computed in this run (in completion order).
    reused : int
        Points taken from an earlier, interrupted run.
    """
    dataset: object
    path: str
    computed: list = field(default_factory=list)
    reused: int = 0

    @property
    def n_failed(self) -> int:
        """Points whose status is not ok."""
        return int((self.dataset["status"].values != "ok").sum())


def parts_folder(out: str) -> str:
    """The checkpoint folder of result ``out``: ``<out>.parts``."""
    return os.fspath(out) + ".parts"


def file_digests(case_files: dict | None) -> dict:
    """``{field: sha256}`` of :meth:`gearsim.case.spec.Case.referenced_file_hashes` (what a job
    definition holds: the contents, not where the files lie)."""
    return {k: v["sha256"] for k, v in sorted((case_files or {}).items())}


def changed_files(stored: dict | None, case_files: dict | None) -> str:
    """'' if the referenced files are those of ``stored`` (``{field: sha256}``), else one
    phrase naming each file that changed, appeared or is gone."""
    stored = stored or {}
    now = file_digests(case_files)
    parts = []
    for key in sorted(set(stored) | set(now)):
        if stored.get(key) == now.get(key):
            continue
        path = (case_files or {}).get(key, {}).get("path", "")
        where = f"{key} ({path})" if path else key
        if key not in stored:
            parts.append(f"{where} was not referenced when it was stored")
        elif key not in now:
            parts.append(f"{key} is no longer referenced")
        else:
            parts.append(f"the file {where} changed since it was stored")
    return "; ".join(parts)


def sweep_definition(func, space, case_text: str | None, dims: dict | None,
                     case_files: dict | None = None) -> dict:
    """The JSON-able definition checked on resume (its hash names the sweep): the case text's
    hash, the SHA-256 of every file the case references (``case_files``,
    :meth:`~gearsim.case.spec.Case.referenced_file_hashes`), the space, the point function and
    the output dimensions."""
    d = {"format": FORMAT,
         "case_hash": short_hash(case_text) if case_text is not None else "",
         "files": file_digests(case_files),
         "space": space.to_dict(),
         "function": function_identity(func),
         "dims": {k: list(v) for k, v in sorted((dims or {}).items())}}
    return json.loads(json.dumps(d, sort_keys=True))


def definition_hash(definition: dict) -> str:
    """SHA-256 of a sweep definition (canonical JSON); stored in every part file."""
    return short_hash(json.dumps(definition, sort_keys=True))


def _difference(stored: dict, current: dict, case_files: dict | None = None) -> str:
    """'' if the definitions agree, else what differs (one line)."""
    if stored.get("format") != current["format"]:
        return f"it was written in format {stored.get('format')!r}, not {current['format']!r}"
    if stored.get("case_hash") != current["case_hash"]:
        return (f"it was made from a different case (case hash "
                f"{str(stored.get('case_hash'))[:12]}..., this case {current['case_hash'][:12]}...)")
    if stored.get("files", {}) != current["files"]:
        return changed_files(stored.get("files"), case_files or {
            k: {"sha256": v} for k, v in current["files"].items()})
    if stored.get("space") != current["space"]:
        try:
            was = space_from_dict(stored["space"]).describe()
        except (KeyError, TypeError, ValueError):
            was = "unreadable"
        now = space_from_dict(current["space"]).describe()
        return f"its grid differs (stored: {was}; now: {now})"
    if stored.get("function") != current["function"]:
        return (f"the point function or its settings differ (stored: {stored.get('function')}; "
                f"now: {current['function']})")
    if stored.get("dims") != current["dims"]:
        return f"the output dimensions differ (stored: {stored.get('dims')}; now: {current['dims']})"
    for key in sorted(set(stored) | set(current)):      # the run's record (run_sweep(record=))
        if stored.get(key) != current.get(key):
            return (f"its recorded setting {key!r} differs (stored: {stored.get(key, 'none')}; "
                    f"now: {current.get(key, 'none')})")
    return ""


def _netcdf_attrs(attrs: dict) -> dict:
    out = {}
    for k, v in attrs.items():
        if v is None:
            continue
        out[k] = int(v) if isinstance(v, bool) else v
    return out


#: Bytes a point costs the engine besides its outputs (its record, part index, dataset row).
POINT_OVERHEAD_BYTES = 4096


def check_grid_memory(space, dims: dict, coords: dict | None) -> None:
    """Refuse a grid whose assembled result would not fit in memory
    (:func:`gearsim.case.limits.check_size`), before any point runs: ``n_points x (8 bytes x
    (16 scalars + the declared array outputs) + POINT_OVERHEAD_BYTES)``; the message names the
    grid's axes and their sizes."""
    from gearsim.case.limits import check_size
    n = len(space)
    coords = coords or {}
    per_array = 0
    for var_dims in dims.values():
        size = 1
        for d in var_dims:
            c = coords.get(d)
            size *= len(c) if c is not None else 1
        per_array += size
    need = n * (8.0 * (16 + per_array) + POINT_OVERHEAD_BYTES)
    names = list(getattr(space, "names", None) or ["points"])
    shape = getattr(space, "shape", None)
    if shape is not None:
        name, value = " x ".join(names), " x ".join(str(k) for k in shape) + " points"
    else:
        name, value = ", ".join(names), f"{n} points"
    check_size(name, value, need, f"a grid of {n} points", "the points of the grid")


def run_sweep(func, space, out: str, *, executor="serial", workers: int | None = None,
              scheduler: str | None = None, resume: bool = False, overwrite: bool = False,
              retry_failed: bool = False, dims: dict | None = None, coords: dict | None = None,
              case_text: str | None = None, case_files: dict | None = None,
              attrs: dict | None = None, progress=None,
              keep_parts: bool = False, desc: str = "sweep", durable: bool = True,
              record: dict | None = None, reconcile=None) -> SweepRun:
    """Run ``func`` over every point of ``space`` and save the labelled result to ``out``.

    Parameters
    ----------
    func : callable
        ``func(point_dict) -> {name: float or ndarray}``; picklable (a module-level function,
        a :func:`functools.partial` of one, or an instance of a module-level class) for the
        ``local`` and ``dask`` executors. Deterministic, for resumed and parallel runs to match.
    space : Grid, list of Axis, or list of dict
        The points.
    out : str
        Result file (``.nc``); checkpoints go to ``out + ".parts"``.
    executor : {"serial", "local", "dask"} or executor object
        Where points run (:mod:`gearsim.jobs.executors`).
    workers : int, optional
        Processes (local) or local-cluster workers (dask); default all cores.
    scheduler : str, optional
        Dask scheduler address, ``tcp://host:8786``.
    resume : bool
        Continue an interrupted sweep stored at ``out`` (refused if it is another sweep).
    overwrite : bool
        Discard an existing result / checkpoint at ``out`` and start again.
    retry_failed : bool
        On resume, compute the points recorded as failed again.
    dims, coords : dict, optional
        Output dimensions and their coordinates (default: ``func.dims``, ``func.coords``).
    case_text : str, optional
        The case TOML; stored in the result with its hash, and checked on resume.
    case_files : dict, optional
        The files the case reads (:meth:`gearsim.case.spec.Case.referenced_file_hashes`):
        their SHA-256 is part of the definition, so that resume refuses (naming the file) once
        one has changed.
    attrs : dict, optional
        Extra dataset attributes.
    progress : bool, optional
        Show a tqdm bar (default: when stderr is a terminal).
    keep_parts : bool
        Keep the parts folder after the result is written.
    durable : bool
        ``fsync`` every checkpoint (default). False where ``out`` lies in a scratch folder
        removed after the run (an in-memory result): nothing there outlives the process.
    record : dict, optional
        Settings of the computation that the case text does not show, added to the definition
        (JSON values; e.g. :func:`gearsim.analyses.frame_record.frame_record`): a resume with
        other values is refused as any other difference of the definition.
    reconcile : callable, optional
        ``reconcile(stored, definition, where) -> bool``, called on resume with the stored
        definition before it is compared: it may raise :class:`CaseError` with its own reason,
        and returns True to continue a store written before ``record`` existed under its own
        definition (the ``record`` keys left out; e.g.
        :func:`gearsim.analyses.frame_record.reconciler`).

    Returns
    -------
    SweepRun

    Raises
    ------
    CaseError
        When ``out`` already holds a result or checkpoint and neither ``resume`` nor
        ``overwrite`` is given, or when resuming a different sweep.
    SweepInterrupted
        On Ctrl-C (every finished point is stored).
    """
    space = as_space(space)
    n = len(space)
    dims = dict(dims if dims is not None else (_declared(func, "dims") or {}))
    coords = coords if coords is not None else _declared(func, "coords")
    check_grid_memory(space, dims, coords)
    definition = sweep_definition(func, space, case_text, dims, case_files)
    record = dict(record or {})
    definition.update(record)
    dhash = definition_hash(definition)
    out = os.fspath(out)
    store = PartStore(parts_folder(out), durable=durable)
    if resume and overwrite:
        raise CaseError("resume=True and overwrite=True exclude each other: pick one")
    check_writable(out)
    lock = None
    if overwrite:  # under the lock: a sweep still running at out is never wiped
        lock = _lock(store)
        try:
            _remove_previous(out, store)
        except BaseException:
            lock.close()
            raise
    try:
        records, finished, accepted = _previous(out, store, definition, space, resume,
                                                retry_failed, case_files, reconcile, record)
        if finished is not None:
            return SweepRun(finished, out, [], n)
        if lock is None:
            lock = _lock(store)
        # a store from before the record, continued on the caller's word, keeps its definition
        store_definition = _without(definition, record) if accepted else definition
        store_hash = definition_hash(store_definition)
        store.create(store_definition)
        for rec in records.values():  # a consolidated result re-opened to retry its failures
            if rec.status == "ok":
                store.write(rec, store_hash)
        store.remove_temporary()
        records, _bad = store.scan(store_hash, n)
        todo = [i for i in range(n)
                if i not in records or (retry_failed and records[i].status != "ok")]
        reused = n - len(todo)
        computed = _compute(func, space, todo, store, store_hash, records, executor, workers,
                            scheduler, progress, desc, reused)
        attrs_all = {"title": f"gearsim sweep over {', '.join(space.names)}",
                     "gearsim_version": _version(), "case_hash": definition["case_hash"],
                     "case_toml": case_text if case_text is not None else "",
                     "sweep_definition": json.dumps(definition, sort_keys=True),
                     "definition_hash": dhash, "sweep_dims": json.dumps(list(sweep_dims(space))),
                     "point_function": definition["function"], "n_points": n,
                     "created_utc": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")}
        attrs_all.update(attrs or {})
        ds = build_dataset(records, space, dims, coords, _netcdf_attrs(attrs_all),
                           _declared(func, "var_attrs"))
        ds.attrs["n_failed"] = int((ds["status"].values != "ok").sum())
        save_result(ds, out)
    finally:
        if lock is not None:
            lock.close()
    if not keep_parts:
        shutil.rmtree(store.folder, ignore_errors=True)
    return SweepRun(ds, out, computed, reused)


def _previous(out: str, store: PartStore, definition: dict, space, resume: bool,
              retry_failed: bool, case_files: dict | None = None, reconcile=None,
              record=()) -> tuple:
    """What an earlier run left at ``out``: ``(records to re-store, finished dataset,
    accepted)``, ``accepted`` when ``reconcile`` lets a store written before the run's
    ``record`` continue under its own definition (see :func:`run_sweep`).

    A checkpoint folder is continued (its parts are read later); a consolidated result is
    returned as finished, or re-opened as records when its failed points are to be retried.
    Anything there without ``resume`` (or from another sweep) raises :class:`CaseError`.
    """
    if store.exists() and store.stored_indices():  # (an empty folder holds nothing to keep)
        stored = store.read_definition()
        if not resume:
            raise CaseError(f"{store.folder} holds an unfinished sweep: add resume=True to "
                            f"continue it, or overwrite=True to start again")
        accepted = _reconciled(reconcile, stored, definition, store.folder)
        want = _without(definition, record) if accepted else definition
        why = _difference(stored, want, case_files) if stored is not None else ""
        if why:
            raise CaseError(f"resume=True for {out}: {why}; use overwrite=True to start "
                            f"again, or another out path")
        return {}, None, accepted
    if not os.path.exists(out):
        return {}, None, False
    if not resume:
        raise CaseError(f"{out} exists: add overwrite=True to replace it, or resume=True to "
                        f"complete it")
    from gearsim.results.io import load_result
    old = load_result(out)
    accepted = False
    try:
        stored = json.loads(old.attrs.get("sweep_definition", "{}"))
    except ValueError:
        why = "its sweep definition cannot be read"
    else:
        accepted = _reconciled(reconcile, stored, definition, out)
        why = _difference(stored, _without(definition, record) if accepted else definition,
                          case_files)
    if why:
        raise CaseError(f"resume=True for {out}: {why}; use overwrite=True to start "
                        f"again, or another out path")
    records = records_from_dataset(old, space)
    if retry_failed and any(r.status != "ok" for r in records.values()):
        return records, None, accepted
    return {}, old, accepted


def _reconciled(reconcile, stored, definition, where) -> bool:
    return bool(reconcile(stored, definition, where)) if (reconcile is not None
                                                          and stored is not None) else False


def _without(definition: dict, keys) -> dict:
    """The definition less the ``record`` keys (as a store from before the record has it)."""
    return {k: v for k, v in definition.items() if k not in keys}


def _compute(func, space, todo, store, dhash, records, executor, workers, scheduler, progress,
             desc, reused) -> list:
    """Run the points ``todo``, storing each as it finishes; returns their completion order."""
    computed: list = []
    if not todo:
        return computed
    own = isinstance(executor, str)
    ex = make_executor(executor, workers=workers, scheduler=scheduler)
    bar = progress_bar(len(space), desc, "point", enabled=progress, initial=reused)
    failed = sum(1 for r in records.values() if r.status != "ok")
    try:
        with contextlib.closing(ex.run(func, [(i, space.point(i)) for i in todo])) as results:
            for i, (status, outputs, reason) in results:
                rec = PointRecord(i, status, outputs, reason)
                store.write(rec, dhash)
                records[i] = rec
                computed.append(i)
                failed += status != "ok"
                bar.update(1)
                if failed:
                    bar.set_postfix(failed=failed, refresh=False)
    except KeyboardInterrupt:
        done = len(records)
        raise SweepInterrupted(f"interrupted: {done} of {len(space)} points are stored in "
                               f"{store.folder}; run again with resume=True to continue") from None
    finally:
        bar.close()
        if own:
            ex.close()
    return computed


def _declared(func, name: str):
    """An attribute the point function declares (``dims``, ``coords``, ``var_attrs``), looked
    up through :func:`functools.partial` wrappers."""
    while func is not None:
        value = getattr(func, name, None)
        if value is not None:
            return value
        func = getattr(func, "func", None)
    return None


def _lock(store: PartStore):
    try:
        return store.lock()
    except BlockingIOError:
        raise CaseError(f"{store.folder} is in use by another running sweep; wait for it or "
                        f"stop it first") from None
    except OSError as exc:
        raise OutputError(write_failure(store.folder, exc)) from None


def _remove_previous(out: str, store: PartStore) -> None:
    """overwrite=True: empty the checkpoint (its lock held) and remove the result."""
    store.clear()
    if os.path.exists(out):
        os.remove(out)


def _version() -> str:
    from gearsim.version import __version__
    return __version__
