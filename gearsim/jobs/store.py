"""The checkpoint store of a sweep: one small ``.npz`` per finished point, written atomically.

Layout of ``<result>.parts/``::

    sweep.json          the sweep definition (case hash, space, point function), written first
    point-0000042.npz   point 42: its outputs, status ("ok" or "failed"), reason, index,
                        the definition hash and a SHA-256 checksum over all of it

Every file is written to a temporary name in the same folder, flushed, ``fsync``-ed and moved
into place with :func:`os.replace`, and the folder is ``fsync``-ed after, so a point file under
its final name is complete: a crash (Ctrl-C, SIGKILL, power loss) leaves at worst a temporary
file, which is never read and is removed on resume. A part that fails to load, whose checksum,
index or definition hash does not match, is treated as not done (and recomputed). Files are read
with ``np.load(..., allow_pickle=False)``; nothing is pickled.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import uuid
from dataclasses import dataclass, field

import numpy as np

MANIFEST = "sweep.json"
_PART = re.compile(r"^point-(\d{7,})\.npz$")
_META = ("__status__", "__reason__", "__index__", "__definition__", "__checksum__")
STATUSES = ("ok", "failed")


@dataclass
class PointRecord:
    """A finished point: ``outputs`` (name -> ndarray), ``status`` ("ok"/"failed"), ``reason``."""
    index: int
    status: str
    outputs: dict = field(default_factory=dict)
    reason: str = ""


def checksum(arrays: dict) -> str:
    """SHA-256 over names, dtypes, shapes and bytes of ``arrays`` (sorted by name)."""
    h = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(name.encode())
        h.update(a.dtype.str.encode())
        h.update(repr(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _fsync(fd: int) -> None:
    os.fsync(fd)


def _fsync_dir(folder: str) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:  # e.g. Windows: folders cannot be opened
        return
    try:
        _fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def atomic_write_bytes(path: str, write) -> None:
    """Write a file through ``write(fh)`` atomically: temp file, flush, fsync, os.replace."""
    folder = os.path.dirname(os.path.abspath(path))
    tmp = os.path.join(folder, f".{os.path.basename(path)}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp")
    try:
        with open(tmp, "wb") as fh:
            write(fh)
            fh.flush()
            _fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.remove(tmp)
        except OSError:
            pass
        raise
    _fsync_dir(folder)


class PartStore:
    """The ``<result>.parts/`` folder of one sweep.

    Parameters
    ----------
    folder : str
        The parts folder (created by :meth:`create`).
    """

    def __init__(self, folder: str):
        self.folder = os.fspath(folder)

    # ------------------------------------------------------------------ definition
    @property
    def manifest_path(self) -> str:
        """Path of ``sweep.json``."""
        return os.path.join(self.folder, MANIFEST)

    def exists(self) -> bool:
        """Whether the folder exists."""
        return os.path.isdir(self.folder)

    def create(self, definition: dict) -> None:
        """Make the folder and write ``sweep.json`` (atomically)."""
        os.makedirs(self.folder, exist_ok=True)
        text = json.dumps(definition, indent=1, sort_keys=True).encode()
        atomic_write_bytes(self.manifest_path, lambda fh: fh.write(text))

    def read_definition(self) -> dict | None:
        """The stored definition, or None if there is none or it cannot be read."""
        try:
            with open(self.manifest_path, "rb") as fh:
                data = json.loads(fh.read().decode())
        except (OSError, ValueError, UnicodeDecodeError):
            return None
        return data if isinstance(data, dict) else None

    # ------------------------------------------------------------------ parts
    def part_path(self, index: int) -> str:
        """Path of point ``index``'s part file."""
        return os.path.join(self.folder, f"point-{index:07d}.npz")

    def write(self, record: PointRecord, definition_hash: str) -> None:
        """Store one finished point (atomically)."""
        if record.status not in STATUSES:
            raise ValueError(f"status {record.status!r} must be one of {STATUSES}")
        arrays = {}
        for name, value in record.outputs.items():
            if name.startswith("__"):
                raise ValueError(f"output name {name!r} must not start with '__'")
            arrays[name] = np.asarray(value)
        arrays["__status__"] = np.array(record.status)
        arrays["__reason__"] = np.array(str(record.reason))
        arrays["__index__"] = np.array(int(record.index), dtype=np.int64)
        arrays["__definition__"] = np.array(definition_hash)
        arrays["__checksum__"] = np.array(checksum(arrays))
        atomic_write_bytes(self.part_path(record.index), lambda fh: np.savez(fh, **arrays))

    def read(self, index: int, definition_hash: str) -> PointRecord | None:
        """Point ``index`` if a valid part for this definition is stored, else None."""
        path = self.part_path(index)
        try:
            with np.load(path, allow_pickle=False) as z:
                arrays = {k: z[k] for k in z.files}
        except FileNotFoundError:
            return None
        except Exception:  # truncated / corrupt zip, bad header, CRC error, object arrays
            return None
        try:
            stored = str(arrays.pop("__checksum__"))
            if checksum(arrays) != stored:
                return None
            if int(arrays["__index__"]) != index or str(arrays["__definition__"]) != definition_hash:
                return None
            status = str(arrays["__status__"])
            reason = str(arrays["__reason__"])
        except (KeyError, ValueError, TypeError):
            return None
        if status not in STATUSES:
            return None
        outputs = {k: v for k, v in arrays.items() if k not in _META}
        return PointRecord(index, status, outputs, reason)

    def stored_indices(self) -> list:
        """Indices that have a part file under its final name (valid or not)."""
        if not self.exists():
            return []
        out = []
        for name in os.listdir(self.folder):
            m = _PART.match(name)
            if m:
                out.append(int(m.group(1)))
        return sorted(out)

    def scan(self, definition_hash: str, n_points: int) -> tuple:
        """Valid records ``{index: PointRecord}`` and the indices of invalid part files."""
        good, bad = {}, []
        for i in self.stored_indices():
            rec = self.read(i, definition_hash) if i < n_points else None
            if rec is None:
                bad.append(i)
            else:
                good[i] = rec
        return good, bad

    def lock(self):
        """Hold an exclusive lock on the folder while a sweep runs in it.

        Returns an open file whose :func:`fcntl.flock` lock the OS drops when the process ends
        (even on SIGKILL); close it to release. Raises :class:`BlockingIOError` if another
        process holds it. Where ``fcntl`` does not exist, returns None (no lock).
        """
        try:
            import fcntl
        except ImportError:  # pragma: no cover - not POSIX
            return None
        fh = open(os.path.join(self.folder, "sweep.lock"), "a+b")
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            fh.close()
            raise
        return fh

    def remove_temporary(self) -> int:
        """Delete temporary files left by an interrupted write; returns how many."""
        if not self.exists():
            return 0
        n = 0
        for name in os.listdir(self.folder):
            if name.startswith(".") and name.endswith(".tmp"):
                try:
                    os.remove(os.path.join(self.folder, name))
                    n += 1
                except OSError:
                    pass
        return n
