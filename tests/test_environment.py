"""Checks of the installed environment (scripts/setup.sh), not of gearsim's physics.

* scikits.odes / SUNDIALS CVODE: required when ``GEARSIM_REQUIRE_SUNDIALS=1`` (as in CI);
  otherwise the checks run if scikits.odes is importable and are skipped, with the reason,
  if it is not (gearsim then uses its SciPy ODE backend).
* numba: a trivial ``@njit(cache=True)`` function compiles, gives the right value and its
  on-disk cache is written and read back by a second process.
"""

import math
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from numba import njit

SUNDIALS_REQUIRED = os.environ.get("GEARSIM_REQUIRE_SUNDIALS", "0") == "1"


def _odes_or_skip():
    """Return ``scikits.odes.ode``; fail if SUNDIALS is required, else skip if missing."""
    try:
        from scikits.odes import ode
    except ImportError as exc:
        if SUNDIALS_REQUIRED:
            pytest.fail(f"GEARSIM_REQUIRE_SUNDIALS=1 but scikits.odes does not import: {exc}")
        pytest.skip(
            f"scikits.odes not installed ({exc}); GEARSIM_REQUIRE_SUNDIALS is not 1, "
            "gearsim uses the SciPy backend"
        )
    return ode


def test_cvode_exponential_decay_matches_closed_form():
    """CVODE (BDF, Newton, dense) solves x' = -x, x(0) = 1 on [0, 1]; x(1) = exp(-1).

    Tolerance 1e-6 absolute: the solve runs at rtol = 1e-10, atol = 1e-12, so the global
    error is ~1e-9 (measured 1.5e-9); 1e-6 leaves three orders of margin yet a wrong sign
    (e), a missed step (1) or an explicit-Euler-like failure (~0.35) all fail by far.
    """
    ode = _odes_or_skip()

    def rhs(t, x, xdot):
        xdot[0] = -x[0]

    solver = ode("cvode", rhs, lmm_type="BDF", nonlinsolver="newton", linsolver="dense",
                 rtol=1e-10, atol=1e-12, old_api=False)
    sol = solver.solve([0.0, 1.0], [1.0])
    assert sol.flag == 0, sol.message
    assert sol.values.t[-1] == 1.0
    assert abs(sol.values.y[-1, 0] - math.exp(-1.0)) < 1e-6


def test_cvode_user_jacobian_and_root_function():
    """CVODE with a user Jacobian and a root function on the oscillator x'' = -w^2 x.

    With x(0) = 1, x'(0) = 0 the solution is cos(w t), whose first zero is t = pi/(2w).
    The root function g = x must stop the solve there: tolerance 1e-7 on the root time
    (solver tolerances rtol = 1e-10, atol = 1e-12 give ~1e-9; CVODE's root location is
    to within ~100 * uround * |t|, far smaller). The Jacobian must actually be called
    (counted), so a silently ignored ``jacfn`` fails the test.
    """
    ode = _odes_or_skip()
    w = 2.0
    jac_calls = [0]

    def rhs(t, y, ydot):
        ydot[0] = y[1]
        ydot[1] = -w * w * y[0]

    def jac(t, y, fy, J):
        jac_calls[0] += 1
        J[0, 0], J[0, 1] = 0.0, 1.0
        J[1, 0], J[1, 1] = -w * w, 0.0
        return 0

    def root(t, y, g):
        g[0] = y[0]
        return 0

    solver = ode("cvode", rhs, jacfn=jac, rootfn=root, nr_rootfns=1, lmm_type="BDF",
                 nonlinsolver="newton", linsolver="dense", rtol=1e-10, atol=1e-12,
                 old_api=False, max_steps=100000)
    sol = solver.solve(np.linspace(0.0, 3.0, 31), [1.0, 0.0])
    assert sol.roots.t is not None and len(sol.roots.t) == 1, sol.message
    assert abs(sol.roots.t[0] - math.pi / (2.0 * w)) < 1e-7
    assert abs(sol.roots.y[0, 0]) < 1e-7
    assert jac_calls[0] > 0


def test_cvode_loads_one_sundials_build():
    """Every SUNDIALS library CVODE loads comes from one folder, of one version.

    ``scripts/setup.sh`` links scikits.odes to an ``-O2`` build of SUNDIALS by RPATH when it can
    (Debian's is compiled without optimisation). An RPATH missing on the SUNDIALS libraries
    themselves would mix that build's ``libsundials_cvode`` with the system's vector or matrix
    libraries, which share their names and soname versions: it would run, slowly or wrongly.
    Checked by the memory map of a fresh process after a CVODE solve (Linux).
    """
    _odes_or_skip()
    if not os.path.exists("/proc/self/maps"):
        pytest.skip("no /proc/self/maps: cannot see which libraries are loaded")
    code = textwrap.dedent("""
        import json
        from scikits.odes import ode
        def rhs(t, y, ydot):
            ydot[0] = -y[0]
        ode("cvode", rhs, old_api=False, linsolver="spgmr").solve([0.0, 1.0], [1.0])
        from solvers.ode import cvode_libraries
        print(json.dumps(cvode_libraries()))
    """)
    import json
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    libs = json.loads(out.strip().splitlines()[-1])
    assert any("/libsundials_cvode." in p for p in libs), libs
    folders = {os.path.dirname(os.path.realpath(p)) for p in libs}
    assert len(folders) == 1, f"SUNDIALS libraries from several folders: {libs}"


@njit(cache=True)
def _affine(x):
    return 2.0 * x + 1.0



def test_numba_cached_njit_compiles_and_writes_cache():
    """A trivial ``@njit(cache=True)`` function compiles and uses the on-disk cache.

    Exact comparison: 2 * 3.5 + 1 = 8 is exactly representable. The dispatcher must have
    looked the signature up in the cache (a hit, or a miss followed by a write), and an
    index file (*.nbi) for this module must exist in the cache directory.
    """
    assert _affine(3.5) == 8.0
    stats = _affine.stats
    looked_up = sum(stats.cache_hits.values()) + sum(stats.cache_misses.values())
    assert looked_up >= 1, f"numba cache not consulted: {stats}"
    index_files = [f for f in os.listdir(stats.cache_path) if f.endswith(".nbi")]
    assert any("_affine" in f for f in index_files), (stats.cache_path, index_files)


def test_numba_cache_is_reused_by_a_second_process(tmp_path):
    """Compile a cached njit function in one process; a second process must load it.

    Checked by numba's own counters: the first run records a cache miss (a new
    directory, so nothing to hit), the second a hit and no miss.
    """
    module = tmp_path / "nbcache_probe.py"
    module.write_text(textwrap.dedent("""
        from numba import njit

        @njit(cache=True)
        def triple(x):
            return 3.0 * x

        assert triple(2.0) == 6.0
        s = triple.stats
        print(sum(s.cache_hits.values()), sum(s.cache_misses.values()))
    """))
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "numba_cache"))

    def run():
        out = subprocess.run([sys.executable, str(module)], capture_output=True, text=True,
                             env=env, cwd=tmp_path, timeout=300, check=True)
        hits, misses = (int(v) for v in out.stdout.split())
        return hits, misses

    assert run() == (0, 1)
    assert run() == (1, 0)


# ------------------------------------------------------------------ declared dependencies
def _pyproject():
    import tomllib
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    with open(os.path.join(root, "pyproject.toml"), "rb") as fh:
        return root, tomllib.load(fh)["project"]


def test_dependencies_are_ranges_and_cover_the_imports():
    """pyproject.toml pins nothing exactly (pins live in .ci/constraints.txt), and every
    third-party package that gearsim/ or solvers/ imports is a dependency or in an extra;
    pandas and h5py, never imported, are not direct dependencies."""
    import ast
    from packaging.requirements import Requirement
    root, project = _pyproject()
    reqs = [Requirement(r) for r in project["dependencies"]]
    extras = {k: [Requirement(r) for r in v] for k, v in project["optional-dependencies"].items()}
    for r in reqs + [r for v in extras.values() for r in v]:
        assert not any(s.operator in ("==", "===") for s in r.specifier), str(r)
    core = {r.name.lower() for r in reqs}
    optional = {r.name.lower() for v in extras.values() for r in v}
    assert not {"pandas", "h5py", "dask", "distributed"} & core
    assert {"dask", "distributed"} <= {r.name.lower() for r in extras["dask"]}
    assert {"dask", "distributed", "pytest", "hypothesis"} <= {r.name.lower()
                                                              for r in extras["test"]}
    dist = {"tomli_w": "tomli-w", "scikits": "scikits.odes", "skfem": "scikit-fem"}
    imported = set()
    for pkg in ("gearsim", "solvers"):
        for d, _, files in os.walk(os.path.join(root, pkg)):
            for f in files:
                if f.endswith(".py"):
                    with open(os.path.join(d, f), encoding="utf-8") as fh:
                        tree = ast.parse(fh.read())
                    for node in ast.walk(tree):
                        if isinstance(node, ast.Import):
                            imported |= {a.name.split(".")[0] for a in node.names}
                        elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
                            imported.add(node.module.split(".")[0])
    third = {m for m in imported - set(sys.stdlib_module_names) if m not in ("gearsim", "solvers")}
    missing = {m for m in third if dist.get(m, m).lower() not in core | optional}
    assert not missing, f"imported but not declared in pyproject.toml: {sorted(missing)}"
