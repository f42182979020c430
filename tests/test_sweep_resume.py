"""Checkpoints of the sweep engine: a sweep killed with SIGKILL and resumed gives the numbers
of an uninterrupted one, bit for bit, without recomputing stored points; part files are
written atomically, so a half-written or corrupted part is never read as valid.
"""

import functools
import os
import signal
import subprocess
import sys
import time
import uuid

import numpy as np
import pytest

from gearsim.jobs import Axis, Grid, PartStore, PointRecord, parts_folder, run_sweep
from gearsim import safe_write

TESTS = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(TESTS)
GRID = Grid((Axis("x", tuple(np.linspace(1.0, 4.0, 40))),))


def counted_point(point, log_dir):
    """~0.1 s of LAPACK work per point; leaves a marker file per call so that the test counts
    the calls independently of the engine."""
    x = float(point["x"])
    with open(os.path.join(log_dir, f"{x!r}-{uuid.uuid4().hex}"), "x"):
        pass
    rng = np.random.default_rng(int(round(x * 1e6)))
    a = rng.standard_normal((300, 300))
    s = a + a.T
    acc = np.zeros(300)
    for _ in range(8):
        w, v = np.linalg.eigh(s)
        acc += w * x
        s = s + np.outer(v[:, 0], v[:, 0])
    return {"w": acc[:6], "sum": float(acc.sum())}


def _calls(log_dir):
    return sorted(float(name.split("-")[0]) for name in os.listdir(log_dir))


def _wait_for_parts(proc, folder, n, timeout=120.0):
    """Bounded wait until the subprocess has stored ``n`` points (fails if it ends first)."""
    deadline = time.monotonic() + timeout
    while True:
        found = PartStore(folder).stored_indices() if os.path.isdir(folder) else []
        if len(found) >= n:
            return
        if proc.poll() is not None:
            raise AssertionError(f"the sweep ended (rc {proc.returncode}) before {n} points: "
                                 f"{proc.stderr.read().decode()[-2000:]}")
        if time.monotonic() > deadline:
            proc.kill()
            raise AssertionError(f"no {n} parts within {timeout} s")
        time.sleep(0.02)


def test_sigkill_then_resume_is_bitwise_identical_and_skips_stored_points(tmp_path):
    """Kill -9 a sweep in a subprocess after a few points are stored; resuming computes exactly
    the points that had no part (counted by marker files the point function leaves), and the
    result equals an uninterrupted run byte for byte."""
    out = str(tmp_path / "killed.nc")
    log1, log3 = tmp_path / "log1", tmp_path / "log3"
    for d in (log1, log3):
        d.mkdir()
    code = (f"import sys, functools; sys.path.insert(0, {TESTS!r})\n"
            f"from test_sweep_resume import counted_point, GRID\n"
            f"from gearsim.jobs import run_sweep\n"
            f"run_sweep(functools.partial(counted_point, log_dir={str(log1)!r}), GRID, {out!r})\n")
    proc = subprocess.Popen([sys.executable, "-c", code], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    try:
        _wait_for_parts(proc, parts_folder(out), 4)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL and not os.path.exists(out)
    stored = PartStore(parts_folder(out)).stored_indices()
    assert 4 <= len(stored) < len(GRID)

    before = _calls(log1)
    run = run_sweep(functools.partial(counted_point, log_dir=str(log1)), GRID, out, resume=True)
    resumed = run.dataset
    new = _new_calls(before, _calls(log1))
    expected_new = sorted(GRID.point(i)["x"] for i in range(len(GRID)) if i not in stored)
    assert new == expected_new  # each missing point once, no stored point again
    assert run.reused == len(stored) and sorted(run.computed) == [
        i for i in range(len(GRID)) if i not in stored]

    clean = run_sweep(functools.partial(counted_point, log_dir=str(log3)), GRID,
                      str(tmp_path / "clean.nc")).dataset
    for v in ("w", "sum", "status"):
        assert resumed[v].values.tobytes() == clean[v].values.tobytes()
    assert len(_calls(log3)) == len(GRID)


def _new_calls(before, after):
    """The calls in ``after`` beyond those in ``before`` (multisets of x values)."""
    from collections import Counter
    return sorted((Counter(after) - Counter(before)).elements())


def _one_part(tmp_path):
    st = PartStore(str(tmp_path / "r.nc.parts"))
    st.create({"format": "test"})
    rec = PointRecord(3, "ok", {"w": np.linspace(0, 1, 50), "s": np.array(2.5)})
    st.write(rec, "H")
    return st, rec


def test_truncated_or_corrupted_parts_are_never_valid(tmp_path):
    """A part cut at any length reads as 'not done' (None); with any one byte changed it reads
    as None or, where the byte is zip metadata that holds no data (a timestamp), as exactly
    the stored values: never as different numbers. The zip structure, its CRC and the part's
    own SHA-256 checksum guard it."""
    st, rec = _one_part(tmp_path)
    path = st.part_path(3)
    good = open(path, "rb").read()
    back = st.read(3, "H")
    np.testing.assert_array_equal(back.outputs["w"], rec.outputs["w"])
    assert st.read(3, "other definition") is None
    for cut in range(0, len(good), 7):
        with open(path, "wb") as fh:
            fh.write(good[:cut])
        assert st.read(3, "H") is None, cut
    start = good.index(rec.outputs["w"].tobytes())  # the stored numbers themselves
    data = range(start, start + rec.outputs["w"].nbytes)
    detected = set()
    for pos in range(len(good)):
        bad = bytearray(good)
        bad[pos] ^= 0x5A
        with open(path, "wb") as fh:
            fh.write(bytes(bad))
        got = st.read(3, "H")
        if got is None:
            detected.add(pos)
        else:
            assert got.outputs["w"].tobytes() == rec.outputs["w"].tobytes(), pos
            assert got.outputs["s"].tobytes() == rec.outputs["s"].tobytes(), pos
    assert detected.issuperset(data)


def test_interrupted_write_leaves_no_part(tmp_path, monkeypatch):
    """A write that fails before its rename (here fsync raising, as a crash there would) leaves
    no file under the part's name and removes its temporary file; a temporary file left by a
    killed writer is ignored by the scan and deleted on resume."""
    st, _ = _one_part(tmp_path)

    def boom(fd):
        raise OSError("disk gone")
    monkeypatch.setattr(safe_write, "_fsync", boom)
    with pytest.raises(OSError):
        st.write(PointRecord(5, "ok", {"w": np.zeros(3)}), "H")
    monkeypatch.undo()
    assert not os.path.exists(st.part_path(5))
    assert [n for n in os.listdir(st.folder) if n.endswith(".tmp")] == []
    leftover = os.path.join(st.folder, ".point-0000005.npz.999.abcd.tmp")
    with open(leftover, "wb") as fh:
        fh.write(open(st.part_path(3), "rb").read()[:100])
    good, bad = st.scan("H", 10)
    assert list(good) == [3] and bad == []
    assert st.remove_temporary() == 1 and not os.path.exists(leftover)


def test_resume_recomputes_a_corrupt_part_only(tmp_path):
    """Resuming a sweep whose parts include one truncated file recomputes that point and no
    other (counted by marker files), and the final numbers equal a clean run's."""
    out = str(tmp_path / "s.nc")
    grid = Grid((Axis("x", (1.0, 2.0, 3.0, 4.0, 5.0)),))
    log = tmp_path / "log"
    log.mkdir()
    fn = functools.partial(counted_point, log_dir=str(log))
    first = run_sweep(fn, grid, out, keep_parts=True).dataset
    st = PartStore(parts_folder(out))
    data = open(st.part_path(2), "rb").read()
    with open(st.part_path(2), "wb") as fh:
        fh.write(data[: len(data) // 2])
    os.remove(out)
    before = len(_calls(log))
    again = run_sweep(fn, grid, out, resume=True).dataset
    calls = _calls(log)
    assert len(calls) == before + 1 and calls.count(3.0) == 2  # point 2 (x = 3) only
    assert again["w"].values.tobytes() == first["w"].values.tobytes()
