"""Benchmark: numba mesh-stiffness assembly (eqs. 17, 23) against its plain NumPy reference.

Writes ``benchmarks/results/assembly.json`` with the wall time per assembly of each and their
ratio, measured in the same run (these machines are noisy: compare ratios, not seconds).

Run: ``.venv/bin/python benchmarks/assembly.py``
"""

from __future__ import annotations

import json
import os
import platform
import time

import numpy as np
from threadpoolctl import threadpool_limits

from gearsim.elements.bodies.base import point_jacobian
from gearsim.elements.mesh.mesh_kernels import mesh_rows_kernel, weighted_gram_kernel


def numpy_reference(u1, u2, p, S1, S2, w):
    rows = []
    for q in range(u1.shape[0]):
        J1 = point_jacobian(u1[q], S1[q])
        J2 = point_jacobian(u2[q], S2[q])
        rows.append(np.concatenate([p[q] @ J1, -(p[q] @ J2)]))
    G = np.array(rows)
    return (G.T * w) @ G


def best_time(fn, repeat=7, number=20):
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        best = min(best, (time.perf_counter() - t0) / number)
    return best


def main():
    rng = np.random.default_rng(0)
    out = {"machine": platform.machine(), "python": platform.python_version(), "cases": []}
    for nq, nf in ((4, 40), (16, 40), (32, 120)):
        u1, u2 = rng.normal(size=(nq, 3)), rng.normal(size=(nq, 3))
        p = rng.normal(size=(nq, 3))
        S1, S2 = rng.normal(size=(nq, 3, nf)), rng.normal(size=(nq, 3, nf))
        w = rng.uniform(size=nq)
        nb = lambda: weighted_gram_kernel(mesh_rows_kernel(u1, u2, p, S1, S2), w)  # noqa: E731
        ref = lambda: numpy_reference(u1, u2, p, S1, S2, w)  # noqa: E731
        nb()  # compile / load cache
        assert np.allclose(nb(), ref(), rtol=1e-10, atol=1e-10)
        with threadpool_limits(1):
            t_nb, t_np = best_time(nb), best_time(ref)
        row = {"quadrature_points": nq, "flexible_per_gear": nf, "numba_s": t_nb, "numpy_s": t_np,
               "speedup": t_np / t_nb}
        out["cases"].append(row)
        print(f"nq={nq:3d} nf={nf:4d}: numba {t_nb * 1e6:8.1f} us, numpy {t_np * 1e6:8.1f} us, "
              f"ratio {t_np / t_nb:6.1f}")
    os.makedirs(os.path.join(os.path.dirname(__file__), "results"), exist_ok=True)
    path = os.path.join(os.path.dirname(__file__), "results", "assembly.json")
    with open(path, "w") as fh:
        json.dump(out, fh, indent=1)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
