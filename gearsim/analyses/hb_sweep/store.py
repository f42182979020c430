"""Checkpoints of a speed sweep on the sweep engine's per-point store.

Every point of a sweep (:class:`~gearsim.analyses.hb_sweep.solve.SweepPoint`) is written as it
comes to ``<out>.parts/point-NNNNNNN.npz`` by :class:`gearsim.jobs.store.PartStore` (atomic:
temporary file, fsync, ``os.replace``; a SHA-256 checksum and the sweep's definition hash in
every part; ``sweep.json`` holds the definition), so that one damaged file loses one point, not
the sweep:

* LTV: point ``i`` of the speed grid is part ``i`` (points are independent; a damaged or
  missing part is recomputed);
* NLTV: branch point ``i`` is part ``i`` and carries the
  :class:`~solvers.continuation.ContinuationState` arrays after it (``state_*``), from which the
  continuation resumes; only the unbroken run of valid parts from point 0 is kept (the branch
  after a damaged part is recomputed from the state before it).

Nothing is pickled (``allow_pickle=False``).
"""

from __future__ import annotations

import json
import math

import numpy as np

from gearsim.analyses.hb_sweep.solve import SweepPoint
from gearsim.jobs.store import PointRecord

_SCALARS = ("speed", "stable", "harmonic_change", "converged", "residual", "fold_speed")
_METRICS = ("mean", "rms", "ptp", "orders", "coefficients")


def point_record(point: SweepPoint) -> PointRecord:
    """The :class:`~gearsim.jobs.store.PointRecord` of one sweep point (bit-exact arrays)."""
    out = {f: np.array(float(getattr(point, f))) for f in _SCALARS}
    for key in _METRICS:
        out["m_" + key] = np.asarray(point.metrics[key])
    out["m_top_fraction"] = np.array(float(point.metrics["top_fraction"]))
    out["multipliers"] = np.asarray(point.multipliers, dtype=complex)
    out["flags"] = np.array(json.dumps(list(point.flags)))
    for k, v in (point.state or {}).items():
        out["state_" + k] = np.asarray(v)
    return PointRecord(int(point.index), "ok", out, "")


def point_from_record(rec: PointRecord) -> SweepPoint:
    """The sweep point stored in ``rec`` (inverse of :func:`point_record`)."""
    d = rec.outputs
    met = {key: np.array(d["m_" + key]) for key in _METRICS}
    met["top_fraction"] = float(d["m_top_fraction"])
    state = {k[6:]: np.array(v) for k, v in d.items() if k.startswith("state_")} or None
    return SweepPoint(int(rec.index), float(d["speed"]), met, np.array(d["multipliers"]),
                      float(d["stable"]), float(d["harmonic_change"]), bool(d["converged"]),
                      float(d["residual"]), json.loads(str(d["flags"])),
                      float(d["fold_speed"]) if "fold_speed" in d else math.nan, state)


def stored_points(store, definition_hash: str, n_max: int, branch: bool) -> list:
    """The valid stored points of this sweep, in index order.

    Parameters
    ----------
    store : gearsim.jobs.store.PartStore
    definition_hash : str
    n_max : int
        Indices at or beyond it are ignored.
    branch : bool
        NLTV: keep only the unbroken run ``0, 1, ..., k`` (each with its continuation state).
    """
    then = ("the branch is continued from the last valid point before it (the points after it "
            "are computed again)" if branch else "it is computed again")
    records, _bad = store.scan(definition_hash, n_max, then=then)
    pts = []
    for i in sorted(records):
        if branch and (i != len(pts) or not any(k.startswith("state_")
                                                 for k in records[i].outputs)):
            break
        pts.append(point_from_record(records[i]))
    return pts
