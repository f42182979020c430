"""Where sweep points run: in this process, in local worker processes, or on Dask workers.

Every executor has ``run(func, items)``, an iterator over ``(index, outcome)`` as points
finish (in any order), where ``items`` is a list of ``(index, point)`` and ``outcome`` is what
:func:`gearsim.jobs.point.evaluate_point` returns. BLAS is limited to one thread wherever
points run (threadpoolctl), so every executor gives the same numbers bit for bit.

* :class:`SerialExecutor` — one point after another, here.
* :class:`LocalExecutor` — a :class:`concurrent.futures.ProcessPoolExecutor` (``spawn``
  context: the workers are children of this process), default one worker per core. A worker
  that dies (a crash in compiled code, the OOM killer) breaks the pool: it is restarted and the
  points that were running are rerun one at a time, so the one that kills its worker is recorded
  as failed and the others are computed. Workers die with their parent, even when it is killed
  with SIGKILL (:func:`die_with_parent`: ``PR_SET_PDEATHSIG`` on Linux, and a watchdog thread
  everywhere); the multiprocessing resource tracker then exits as its pipe closes, so nothing
  is left running.
* :class:`DaskExecutor` — a ``dask.distributed`` client: ``scheduler="tcp://host:8786"`` for a
  running cluster (its workers need gearsim installed), or a :class:`distributed.LocalCluster`
  started here.
"""

from __future__ import annotations

import collections
import multiprocessing
import os
import signal
import sys
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool

from gearsim.errors import CaseError
from gearsim.jobs.point import evaluate_point, exception_reason

EXECUTORS = ("serial", "local", "dask")
_BLAS_ENV = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS")
_WORKER_LIMITS = None


def limit_blas_here():
    """Limit BLAS/OpenMP pools of this process to one thread (for the rest of its life)."""
    global _WORKER_LIMITS
    for var in _BLAS_ENV:
        os.environ[var] = "1"
    import numpy  # noqa: F401  (load BLAS so that threadpoolctl sees it)
    import scipy.linalg  # noqa: F401
    from threadpoolctl import threadpool_limits
    _WORKER_LIMITS = threadpool_limits(1)
    return _WORKER_LIMITS


def die_with_parent(parent_pid: int, poll_s: float = 0.25) -> None:
    """Make this (worker) process end when its parent ``parent_pid`` ends, however it ends.

    On Linux the kernel sends SIGKILL at the parent's death (``prctl(PR_SET_PDEATHSIG)``); a
    daemon thread checks ``os.getppid()`` every ``poll_s`` seconds besides (other POSIX
    systems, and a parent that died before the ``prctl`` call) and exits the process at once
    when the parent is gone.
    """
    if sys.platform.startswith("linux"):
        try:
            import ctypes
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, int(signal.SIGKILL), 0, 0, 0)  # PR_SET_PDEATHSIG = 1
        except (OSError, AttributeError):  # pragma: no cover - no libc prctl
            pass
    if os.getppid() != parent_pid:  # the parent died before the prctl call
        os._exit(1)

    def watch():
        """Exit the process once the parent is gone (it is re-parented)."""
        import time
        while True:
            time.sleep(poll_s)
            if os.getppid() != parent_pid:
                os._exit(1)

    import threading
    threading.Thread(target=watch, name="gearsim-parent-watchdog", daemon=True).start()


def _init_local_worker(parent_pid: int | None = None):
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is handled by the parent
    if parent_pid is not None:
        die_with_parent(parent_pid)
    limit_blas_here()


class SerialExecutor:
    """Run points one after another in this process (BLAS limited to one thread meanwhile)."""
    name = "serial"
    workers = 1

    def run(self, func, items):
        """Yield ``(index, outcome)`` for each ``(index, point)`` of ``items``, in order."""
        import numpy  # noqa: F401  (load the BLAS libraries first: threadpoolctl limits only
        import scipy.linalg  # noqa: F401  those already loaded)
        from threadpoolctl import threadpool_limits
        with threadpool_limits(1):
            for index, point in items:
                yield index, evaluate_point(func, point)

    def close(self):
        """Nothing to release."""


class LocalExecutor:
    """Run points in local worker processes.

    Parameters
    ----------
    workers : int, optional
        Number of processes (default: the cores this process may use).
    context : str, optional
        ``"spawn"`` (default) or ``"forkserver"``; ``fork`` is not offered (unsafe with
        threads and BLAS). With ``forkserver`` the workers are children of the fork server,
        which outlives a parent killed by SIGKILL: only ``spawn`` cleans up fully.
    """
    name = "local"

    def __init__(self, workers: int | None = None, context: str | None = None):
        self.workers = int(workers) if workers else available_cores()
        if self.workers < 1:
            raise ValueError(f"workers = {workers} must be at least 1")
        if context is None:
            context = "spawn"
        if context not in ("forkserver", "spawn"):
            raise ValueError(f"context = {context} must be forkserver or spawn")
        self.context = multiprocessing.get_context(context)
        self._pool = None

    def _new_pool(self):
        parent = os.getpid() if self.context.get_start_method() == "spawn" else None
        self._pool = ProcessPoolExecutor(self.workers, mp_context=self.context,
                                         initializer=_init_local_worker, initargs=(parent,))
        return self._pool

    def _kill_pool(self):
        pool, self._pool = self._pool, None
        if pool is None:
            return
        procs = list((getattr(pool, "_processes", None) or {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for p in procs:
            try:
                p.terminate()
            except Exception:
                pass
        for p in procs:
            p.join(5)

    def run(self, func, items):
        """Yield ``(index, outcome)`` as points finish in the worker processes (any order);
        at most two points per worker are queued at a time."""
        _check_picklable(func)
        queue = collections.deque(items)
        suspects = collections.deque()  # points in flight when a worker died: rerun one by one
        inflight = {}
        limit = 2 * self.workers
        pool = self._new_pool()
        barren = 0  # pool restarts since the last finished point
        finished = False
        try:
            while queue or suspects or inflight:
                broken_pool = False
                try:
                    if suspects:
                        if not inflight:
                            inflight[pool.submit(evaluate_point, func, suspects[0][1])] = suspects[0]
                            suspects.popleft()
                    else:
                        while queue and len(inflight) < limit:
                            inflight[pool.submit(evaluate_point, func, queue[0][1])] = queue[0]
                            queue.popleft()
                except BrokenProcessPool:  # a worker died since the last wait
                    broken_pool = True
                broken = []
                if inflight:
                    done, _ = wait(list(inflight), return_when=FIRST_COMPLETED)
                    for item in self._collect(done, inflight, broken):
                        barren = 0
                        yield item
                if not (broken or broken_pool):
                    continue
                # the pool is unusable: whatever is still in flight fails or has finished
                rest, _ = wait(list(inflight))
                for item in self._collect(rest, inflight, broken):
                    barren = 0
                    yield item
                self._kill_pool()
                pool = self._new_pool()
                barren += 1
                if barren > 3:
                    raise RuntimeError("local worker processes keep dying without finishing a "
                                       "point; run with executor='serial' to see why")
                if len(broken) == 1:
                    barren = 0
                    yield broken[0][0], ("failed", {}, "the worker process died while computing "
                                                       "this point (crash or out of memory)")
                else:
                    suspects.extend(sorted(broken, key=lambda t: t[0]))
            finished = True
        finally:
            if finished:
                pool.shutdown(wait=True)
                self._pool = None
            else:  # interrupted (Ctrl-C, an error while storing): stop the workers now
                self._kill_pool()

    @staticmethod
    def _collect(done, inflight, broken):
        """Yield ``(index, outcome)`` of finished futures; those lost to a dead pool go to
        ``broken``."""
        for fut in sorted(done, key=lambda f: inflight[f][0]):
            i, p = inflight.pop(fut)
            try:
                outcome = fut.result()
            except BrokenProcessPool:
                broken.append((i, p))
                continue
            except Exception as exc:  # e.g. a result that cannot be sent back
                outcome = ("failed", {}, exception_reason(exc))
            yield i, outcome

    def close(self):
        """Stop any worker processes still running."""
        self._kill_pool()


class DaskExecutor:
    """Run points on a ``dask.distributed`` cluster.

    Parameters
    ----------
    scheduler : str, optional
        Address of a running scheduler (``tcp://host:8786``). Without it (and without
        ``client``) a :class:`distributed.LocalCluster` of ``workers`` processes, one thread
        each, is started and closed with the executor.
    workers : int, optional
        Workers of the local cluster (default: the cores available).
    client : distributed.Client, optional
        Use this client (not closed by the executor).
    """
    name = "dask"

    def __init__(self, scheduler: str | None = None, workers: int | None = None, client=None):
        try:
            import distributed
        except ImportError:
            raise CaseError("executor='dask' needs dask and distributed: install "
                            "gearsim[dask] (pip install 'gearsim[dask]')") from None
        from gearsim.jobs.dask_plugin import register_blas_limit
        self._own = []
        if client is None and scheduler:
            try:
                client = distributed.Client(scheduler, timeout="20s")
            except (OSError, TimeoutError) as exc:
                raise CaseError(f"scheduler={scheduler!r}: cannot connect "
                                f"({exception_reason(exc)})") from None
            self._own = [client]
        elif client is None:
            cluster = distributed.LocalCluster(n_workers=workers or available_cores(),
                                               threads_per_worker=1, processes=True,
                                               dashboard_address=None)
            client = distributed.Client(cluster)
            self._own = [client, cluster]
        self.client = client
        self.workers = max(1, sum(self.client.nthreads().values()) or 1)
        register_blas_limit(self.client)

    def run(self, func, items):
        """Yield ``(index, outcome)`` as points finish on the Dask workers (any order); at
        most two points per worker thread are submitted at a time."""
        import distributed
        items = list(items)
        limit = 2 * self.workers
        pending = collections.deque(items)
        futures = {}
        ac = distributed.as_completed()

        def submit():
            """Send the next pending point."""
            i, p = pending.popleft()
            fut = self.client.submit(evaluate_point, func, p, pure=False,
                                     key=f"gearsim-point-{i}-{os.getpid()}-{id(ac):x}")
            futures[fut.key] = i
            ac.add(fut)

        for _ in range(min(limit, len(pending))):
            submit()
        try:
            for fut in ac:
                i = futures.pop(fut.key)
                try:
                    outcome = fut.result()
                except Exception as exc:  # KilledWorker, lost connection ...
                    outcome = ("failed", {}, exception_reason(exc))
                fut.release()
                if pending:
                    submit()
                yield i, outcome
        finally:
            for fut in list(ac.futures):
                fut.cancel()

    def close(self):
        """Close the client and local cluster this executor started (not a given client)."""
        for obj in self._own:
            try:
                obj.close()
            except Exception:
                pass
        self._own = []


def _check_picklable(func) -> None:
    """Fail at once, not at every point, when ``func`` cannot be sent to worker processes."""
    from multiprocessing.reduction import ForkingPickler
    try:
        ForkingPickler.dumps(func)
    except Exception as exc:
        raise TypeError(f"the point function {func!r} cannot be sent to worker processes "
                        f"({exception_reason(exc)}); use a module-level function, a "
                        f"functools.partial of one or an instance of a module-level class") from None


def available_cores() -> int:
    """Cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def make_executor(executor="serial", workers: int | None = None, scheduler: str | None = None):
    """An executor from its name (``serial``, ``local``, ``dask``) or an executor object.

    Raises
    ------
    CaseError
        For an unknown name or options that do not apply to it.
    """
    if not isinstance(executor, str):
        if not hasattr(executor, "run"):
            raise TypeError(f"executor {executor!r} has no run(func, items) method")
        return executor
    if executor not in EXECUTORS:
        raise CaseError(f"executor={executor!r} is not known; use one of "
                        f"{', '.join(EXECUTORS)}")
    if workers is not None and (isinstance(workers, bool) or int(workers) < 1):
        raise CaseError(f"workers={workers!r} must be a whole number >= 1")
    if scheduler and executor != "dask":
        raise CaseError(f"scheduler={scheduler!r} applies to executor='dask' only "
                        f"(here executor={executor!r})")
    if executor == "serial":
        if workers not in (None, 1):
            raise CaseError(f"workers={workers!r} does not apply to executor='serial'")
        return SerialExecutor()
    if executor == "local":
        return LocalExecutor(workers)
    return DaskExecutor(scheduler=scheduler, workers=workers)
