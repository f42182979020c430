"""The Dask executor: a LocalCluster of two worker processes, reached through its TCP
scheduler address as ``--scheduler tcp://host:port`` would be, gives results identical to the
serial executor."""

import numpy as np
import pytest

from gearsim.jobs import Axis, DaskExecutor, Grid, run_sweep

from test_sweep_engine import synthetic_point

distributed = pytest.importorskip("distributed")


def blas_threads():
    """Largest thread count of the BLAS/OpenMP pools loaded in this process."""
    from threadpoolctl import threadpool_info
    return max((d["num_threads"] for d in threadpool_info()), default=1)


def test_dask_two_workers_identical_to_serial(tmp_path):
    """Two Dask worker processes (one thread each, BLAS limited to one thread by the worker
    plugin) give the same bytes as the serial run, for values, status and reasons; the failed
    point is recorded the same way. Bitwise: the same code on the same machine."""
    import functools
    fn = functools.partial(synthetic_point, fail_at=2.0)
    grid = Grid((Axis("x", tuple(np.linspace(1.0, 3.0, 9))), Axis("y", (0.0, 0.5))))
    serial = run_sweep(fn, grid, str(tmp_path / "s.nc")).dataset
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  protocol="tcp", dashboard_address=None) as cluster:
        assert cluster.scheduler_address.startswith("tcp://")
        ex = DaskExecutor(scheduler=cluster.scheduler_address)
        try:
            assert ex.workers == 2
            dask = run_sweep(fn, grid, str(tmp_path / "d.nc"), executor=ex).dataset
            pids = ex.client.run(lambda: __import__("os").getpid())
            threads = ex.client.run(blas_threads)
        finally:
            ex.close()
    assert len(set(pids.values())) == 2  # really two worker processes
    assert set(threads.values()) == {1}
    for v in serial.data_vars:
        assert serial[v].values.tobytes() == dask[v].values.tobytes(), v
    assert (dask["status"].values == "failed").sum() == 2
