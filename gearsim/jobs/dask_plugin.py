"""A Dask worker plugin limiting BLAS to one thread on every worker (imports ``distributed``).

Workers in one process (``LocalCluster(processes=False)``) share the limit: the first to start
sets it, the last to stop restores what was there before.
"""

from __future__ import annotations

import threading

from distributed.diagnostics.plugin import WorkerPlugin

_LOCK = threading.Lock()
_STATE = {"count": 0, "limits": None}
NAME = "gearsim-blas-limit"


class BlasLimitPlugin(WorkerPlugin):
    """Hold ``threadpoolctl.threadpool_limits(1)`` while the worker runs."""

    name = NAME

    def setup(self, worker):
        """Limit BLAS as the worker starts (the first worker of a process does)."""
        import numpy  # noqa: F401  (load BLAS first, so that the limit reaches it)
        import scipy.linalg  # noqa: F401
        from threadpoolctl import threadpool_limits
        with _LOCK:
            if _STATE["count"] == 0:
                _STATE["limits"] = threadpool_limits(1)
            _STATE["count"] += 1

    def teardown(self, worker):
        """Restore the BLAS threads when the last worker of the process stops."""
        with _LOCK:
            _STATE["count"] -= 1
            if _STATE["count"] == 0 and _STATE["limits"] is not None:
                _STATE["limits"].restore_original_limits()
                _STATE["limits"] = None


def register_blas_limit(client) -> None:
    """Install :class:`BlasLimitPlugin` on the client's current and future workers."""
    plugin = BlasLimitPlugin()
    if hasattr(client, "register_plugin"):
        client.register_plugin(plugin, name=NAME)
    else:  # distributed < 2023.9
        client.register_worker_plugin(plugin, name=NAME)
