"""The fused run-up kernel (engine="kernel", solvers.ode.sweep_kernel) against today's path
(engine="python": chunks through solvers.ode.integrate with the newmark backend).

Both integrate the same generalized-alpha scheme on the same step grid; the python path solves
each step by chord-Newton to ``newton_tol = 1e-10`` (relative increment), the kernel solves the
linear step exactly (Woodbury update of the mean-stiffness factors). The scheme's own error is
second order, about ``(omega_m h)^2 = (2 pi / steps_per_period)^2`` relative for the mesh
harmonic; the two engines must agree to 1 % of that (a hundredth of the step's error), and a
run at half the steps (a real change of accuracy) must not.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import gearsim
from gearsim.errors import CaseError

from conftest import case_path

SPUR = case_path("spur_pair_involute.toml")
ARGS = ("8000 rpm", "10000 rpm", "0.02 s", "150 N*m")


@pytest.fixture(scope="module")
def model():
    return gearsim.load(SPUR).with_damping(0.05)


def _tracks(r):
    return np.array([r.amplitude("mesh1", k) for k in (1, 2, 3)])


def test_kernel_equals_the_integrate_path_to_a_hundredth_of_the_step_error(model):
    """Order tracks 1..3, waterfall and block means of both engines from the same static start
    (start="static": the same initial state) agree to ``1e-2 (2 pi / 64)^2`` of the order-1
    peak; halving the steps (32 per period) in the kernel moves the tracks by more than that
    (the tolerance resolves the step's error)."""
    kw = dict(backend="newmark", steps_per_period=64, chunks=4, progress=False, start="static")
    ker = model.runup(*ARGS, engine="kernel", **kw)
    py = model.runup(*ARGS, engine="python", **kw)
    assert ker.settings["engine"] == "kernel" and py.settings["engine"] == "python"
    np.testing.assert_array_equal(ker.speed, py.speed)
    peak = _tracks(py)[0].max()
    tol = 1e-2 * (2 * math.pi / 64) ** 2 * peak
    assert np.max(np.abs(_tracks(ker) - _tracks(py))) < tol
    assert np.max(np.abs(ker.spectrum["mesh1"] - py.spectrum["mesh1"])) < tol
    assert np.max(np.abs(ker.mean["mesh1"] - py.mean["mesh1"])) < tol
    coarse = model.runup(*ARGS, engine="kernel", **{**kw, "steps_per_period": 32})
    assert np.max(np.abs(_tracks(coarse) - _tracks(py))) > 10 * tol


def test_kernel_periodic_start_agrees_with_the_transient_start(model):
    """start="steady": the kernel starts on the periodic orbit of the discrete step (one
    linear solve with the period map, sweep_periodic_orbit), the python path after integrating
    until the section repeats (tol 1e-7, so its start is off by up to ~1e-7 / (1 - |mu|)
    relative); the first block agrees to the step's error ``(2 pi / 64)^2`` of the peak, and
    from the third block of 4 mesh periods on, once that start-up difference has decayed, to a
    hundredth of it, as from the same start."""
    kw = dict(backend="newmark", steps_per_period=64, chunks=2, progress=False)
    ker = model.runup(*ARGS, engine="kernel", **kw)
    py = model.runup(*ARGS, engine="python", **kw)
    peak = _tracks(py)[0].max()
    err = (2 * math.pi / 64) ** 2 * peak
    d = np.abs(_tracks(ker) - _tracks(py))
    assert np.max(d) < err
    assert np.max(d[:, 2:]) < 1e-2 * err


def test_kernel_resume_is_bit_identical(model, tmp_path):
    """Interrupted after the first of 3 chunks and resumed: the kernel's result equals the
    uninterrupted run bit for bit (each chunk restarts from the stored (x, v, t))."""
    kw = dict(backend="newmark", steps_per_period=64, chunks=3, progress=False,
              engine="kernel")
    full = model.runup(*ARGS, **kw)
    out = str(tmp_path / "k.nc")

    def stop(done, total):
        raise KeyboardInterrupt

    with pytest.raises(gearsim.analyses.runup.RunupInterrupted):
        model.runup(*ARGS, out=out, callback=stop, **kw)
    done = model.runup(*ARGS, out=out, resume=True, **kw)
    for m in ("tracks", "spectrum", "mean"):
        np.testing.assert_array_equal(getattr(done, m)["mesh1"], getattr(full, m)["mesh1"])


def test_engine_choice_and_errors(model):
    """auto takes the kernel for the linear model with newmark and the python path otherwise;
    engine="kernel" where it does not apply, or an unknown engine, is a CaseError naming it."""
    kw = dict(steps_per_period=32, chunks=1, progress=False, start="static")
    r = model.runup("8000 rpm", "8500 rpm", "0.005 s", backend="newmark", **kw)
    assert r.settings["engine"] == "kernel"
    with pytest.raises(CaseError, match="engine = 'kernel'.*nonlinear"):
        model.runup("8000 rpm", "8500 rpm", "0.005 s", backend="newmark", nonlinear=True,
                    engine="kernel", **kw)
    with pytest.raises(CaseError, match="engine = 'fast'"):
        model.runup("8000 rpm", "8500 rpm", "0.005 s", engine="fast", **kw)
