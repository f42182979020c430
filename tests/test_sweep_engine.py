"""The sweep engine (gearsim.jobs): executors agree bit for bit, results are ordered by point
index, failed and crashed points are recorded with their reason, and a stored sweep is only
resumed by the same sweep.

The point functions here are module-level so that worker processes can import them (pytest puts
``tests/`` on ``sys.path``, which forkserver/spawn workers inherit).
"""

import os

import numpy as np
import pytest

from gearsim.errors import CaseError
from gearsim.results.io import load_result
from gearsim.jobs import Axis, Grid, LocalExecutor, parts_folder, run_sweep
from gearsim.jobs.point import evaluate_point


def synthetic_point(point, fail_at=None, crash_at=None):
    """A deterministic point with LAPACK work: eigenvalues of a seeded symmetric matrix."""
    x, y = float(point["x"]), float(point.get("y", 0.0))
    if fail_at is not None and x == fail_at:
        raise ValueError(f"x = {x} is outside the model\n(second line)")
    if crash_at is not None and x == crash_at:
        os._exit(3)  # a worker dying in compiled code, as a segfault would
    rng = np.random.default_rng([int(round(1000 * x)), int(round(1000 * y)) + 7])
    a = rng.standard_normal((40, 40))
    s = a + a.T
    w = np.linalg.eigvalsh(s @ s + np.eye(40))
    from threadpoolctl import threadpool_info
    blas = max((d["num_threads"] for d in threadpool_info()), default=1)
    return {"eig": w[:5] * x + y, "trace": float(np.trace(s @ s)), "blas_threads": blas}


def _grid():
    return Grid((Axis("x", tuple(np.linspace(0.5, 3.0, 6))), Axis("y", (0.0, 1.5), "mm")))


def _bits(ds):
    return {v: ds[v].values.tobytes() for v in ds.data_vars}


def test_serial_values_are_the_point_function_in_index_order(tmp_path):
    """Each grid point's stored values are exactly what the point function returns there
    (C order, the last axis fastest), coordinates carry the axis values and units, and the
    attributes say which sweep it was. Exact: the same float64 written and read back."""
    grid = _grid()
    run = run_sweep(synthetic_point, grid, str(tmp_path / "s.nc"), dims={"eig": ("k",)},
                    coords={"k": np.arange(1, 6)}, case_text="a = 1\n")
    ds = load_result(str(tmp_path / "s.nc"))
    assert ds["eig"].dims == ("x", "y", "k") and ds["y"].attrs["units"] == "mm"
    assert list(ds["k"].values) == [1, 2, 3, 4, 5]
    for i in range(len(grid)):
        p = grid.point(i)
        ref = synthetic_point(p)
        got = ds.sel(x=p["x"], y=p["y"])
        np.testing.assert_array_equal(got["eig"].values, ref["eig"])
        assert float(got["trace"]) == ref["trace"] and str(got["status"].values) == "ok"
    assert ds.attrs["case_toml"] == "a = 1\n" and len(ds.attrs["case_hash"]) == 64
    assert ds.attrs["gearsim_version"] and sorted(run.computed) == list(range(12))
    assert not os.path.exists(parts_folder(str(tmp_path / "s.nc")))


def test_local_processes_identical_to_serial_and_failure_recorded(tmp_path):
    """Two worker processes give the same bytes as the serial run for every variable; the
    point that raises is 'failed' with its exception on one line, NaN in its values, and every
    other point is complete. Bitwise, since both run the same code at one BLAS thread (which
    the points report)."""
    import functools
    fn = functools.partial(synthetic_point, fail_at=1.5)
    serial = run_sweep(fn, _grid(), str(tmp_path / "a.nc"), executor="serial").dataset
    local = run_sweep(fn, _grid(), str(tmp_path / "b.nc"),
                      executor=LocalExecutor(workers=2)).dataset
    assert _bits(serial) == _bits(local)
    st = serial["status"].values
    assert (st == "failed").sum() == 2 and (st == "ok").sum() == 10
    bad = serial.sel(x=1.5)
    assert list(bad["reason"].values) == ["ValueError: x = 1.5 is outside the model | "
                                          "(second line)"] * 2
    assert np.isnan(bad["eig"].values).all()
    good = serial.where(serial["status"] == "ok")["eig"].values
    assert np.isfinite(good[serial["status"].values == "ok"]).all()
    assert load_result(str(tmp_path / "b.nc")).attrs["n_failed"] == 2
    assert np.nanmax(local["blas_threads"].values) == 1  # BLAS limited in the workers


def test_crashing_worker_is_isolated(tmp_path):
    """A point that kills its worker process (os._exit) breaks the process pool; the engine
    restarts it, reruns the points that were in flight one at a time, records only the culprit
    as failed ('worker process died') and computes all the others exactly as serial does."""
    import functools
    grid = Grid((Axis("x", (0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0)),))
    crash = functools.partial(synthetic_point, crash_at=2.0)
    ds = run_sweep(crash, grid, str(tmp_path / "c.nc"), executor=LocalExecutor(2)).dataset
    st = ds["status"].values
    assert list(np.flatnonzero(st != "ok")) == [3]
    assert "worker process died" in str(ds["reason"].values[3])
    ref = run_sweep(synthetic_point, grid, str(tmp_path / "r.nc")).dataset
    ok = st == "ok"
    assert ds["eig"].values[ok].tobytes() == ref["eig"].values[ok].tobytes()


def test_existing_results_are_not_overwritten_or_mixed(tmp_path):
    """An existing result or checkpoint is never silently replaced or resumed by another
    sweep: without --resume/--overwrite it is refused; a resume with another grid, case or
    point setting is refused naming what differs; --overwrite starts again."""
    import functools
    out = str(tmp_path / "s.nc")
    grid = Grid((Axis("x", (1.0, 2.0, 3.0)),))
    run_sweep(synthetic_point, grid, out, case_text="a = 1\n", keep_parts=True)
    with pytest.raises(CaseError, match="holds an unfinished sweep: add resume=True"):
        run_sweep(synthetic_point, grid, out, case_text="a = 1\n")
    other = Grid((Axis("x", (1.0, 2.0, 4.0)),))
    with pytest.raises(CaseError, match=r"its grid differs \(stored: x = 1.0:3.0:3; now: x = "
                                        r"1.0:4.0:3\)"):
        run_sweep(synthetic_point, other, out, case_text="a = 1\n", resume=True)
    with pytest.raises(CaseError, match="made from a different case"):
        run_sweep(synthetic_point, grid, out, case_text="a = 2\n", resume=True)
    with pytest.raises(CaseError, match="point function or its settings differ"):
        run_sweep(functools.partial(synthetic_point, fail_at=2.0), grid, out,
                  case_text="a = 1\n", resume=True)
    again = run_sweep(synthetic_point, grid, out, case_text="a = 1\n", resume=True)
    assert again.computed == [] and again.reused == 3
    assert not os.path.exists(parts_folder(out))  # consolidated: the parts are gone
    with pytest.raises(CaseError, match="exists: add overwrite=True"):
        run_sweep(synthetic_point, grid, out, case_text="a = 1\n")
    done = run_sweep(synthetic_point, grid, out, case_text="a = 1\n", resume=True)
    assert done.computed == []  # a finished result resumed: nothing to do
    fresh = run_sweep(synthetic_point, grid, out, case_text="a = 1\n", overwrite=True)
    assert sorted(fresh.computed) == [0, 1, 2]


def test_retry_failed_recomputes_only_failed_points(tmp_path):
    """--retry-failed on a finished result recomputes exactly the failed points (here a
    transient failure that a flag file clears) and keeps the others bit for bit."""
    out = str(tmp_path / "s.nc")
    grid = Grid((Axis("x", (1.0, 2.0, 3.0, 4.0)),))
    flaky = _Flaky(tmp_path / "flag")
    first = run_sweep(flaky, grid, out).dataset
    assert list(first["status"].values) == ["ok", "failed", "ok", "ok"]
    (tmp_path / "flag").write_text("fixed")
    again = run_sweep(flaky, grid, out, resume=True, retry_failed=True)
    assert again.computed == [1] and list(again.dataset["status"].values) == ["ok"] * 4
    keep = [0, 2, 3]
    assert again.dataset["eig"].values[keep].tobytes() == first["eig"].values[keep].tobytes()


class _Flaky:
    """Fails at x = 2 until the flag file exists (a transient failure such as a lost worker)."""
    sweep_id = "tests.flaky"

    def __init__(self, flag):
        self.flag = str(flag)

    def __call__(self, point):
        if point["x"] == 2.0 and not os.path.exists(self.flag):
            raise RuntimeError("transient")
        return synthetic_point(point)


def test_bad_outputs_fail_the_point_not_the_sweep():
    """A point function returning something that is not a dict of numbers is recorded as a
    failed point with a reason naming the problem (the sweep goes on)."""
    assert evaluate_point(lambda p: [1, 2], {"x": 1.0})[0] == "failed"
    status, _, reason = evaluate_point(lambda p: {"status": 1.0}, {"x": 1.0})
    assert status == "failed" and "reserved" in reason
    status, _, reason = evaluate_point(lambda p: {"a": "text"}, {"x": 1.0})
    assert status == "failed" and "dtype" in reason
    status, out, _ = evaluate_point(lambda p: {"a": 3, "b": np.arange(3)}, {"x": 1.0})
    assert status == "ok" and out["a"].shape == () and out["b"].dtype == np.float64


def complex_point(point, scale=1.0):
    """A complex output with a declared dimension (as an FRF would give)."""
    x = point["x"] * scale
    return {"h": np.array([1 + 1j * x, x - 2j]), "ok": True}


complex_point.dims = {"h": ("freq",)}
complex_point.coords = {"freq": [10.0, 20.0]}


def test_complex_outputs_and_point_lists(tmp_path):
    """Complex outputs survive the netCDF file (stored as real/imag parts, joined on reading),
    a plain list of points gives a 'point' dimension with the parameters as coordinates, and
    dimensions declared on a function are found through functools.partial. Exact: float64
    parts written and read."""
    import functools
    out = str(tmp_path / "p.nc")
    pts = [{"x": 2.0, "label": "a"}, {"x": -1.0, "label": "b"}, {"x": 0.5, "label": "c"}]
    run_sweep(functools.partial(complex_point, scale=1.0), pts, out)
    ds = load_result(out)
    assert ds["h"].dims == ("point", "freq") and ds["h"].dtype == np.complex128
    assert list(ds["freq"].values) == [10.0, 20.0]
    np.testing.assert_array_equal(ds["h"].values[1], [1 - 1j, -1 - 2j])
    assert list(ds["label"].values) == ["a", "b", "c"] and list(ds["x"].values) == [2, -1, 0.5]


def test_dask_executor_without_dask_says_what_to_install(monkeypatch):
    """Without distributed installed, executor='dask' is a CaseError naming gearsim[dask]."""
    import sys

    from gearsim.jobs import make_executor
    monkeypatch.setitem(sys.modules, "distributed", None)   # import distributed -> ImportError
    with pytest.raises(CaseError, match=r"install gearsim\[dask\]"):
        make_executor("dask")
