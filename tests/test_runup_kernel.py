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


def test_diagonal_low_rank_step_equals_the_dense_step(model):
    """The structured kernel (sweep_advance_dlr: diagonal D_0 and C = diag + U Cc V^T, the
    Woodbury solve about a diagonal) is the same generalized-alpha step as the general one
    (dense C, inverse of the mean step matrix): over 6000 steps of a ramp through 8000 ->
    10000 rpm the states and the sampled outputs agree to 1e-10 relative (round-off grows
    with the steps; a step of 1 % more moves them by ~1e-5); the structure is found on the
    spur pair (mesh damping plus modal damping) and refused for a dense C."""
    import solvers.ode.sweep_kernel as sk
    from gearsim.assembly.reduction import gear_system
    from solvers.ode import compile_system
    w0 = 8000 / 60 * 2 * math.pi
    gs = gear_system(model.lti, w0, None)
    cs = compile_system(gs.at_speed(w0))
    dlr = sk.diagonal_low_rank(cs)
    assert dlr is not None
    k0, cd, Cc = dlr
    np.testing.assert_allclose(np.diag(cd) + cs.U @ Cc @ cs.V.T, cs.C, rtol=0,
                               atol=1e-12 * np.abs(cs.C).max())
    om0 = gs.base_omega(w0)
    alpha = (gs.base_omega(1.25 * w0) - om0) / 0.02
    h = 2 * math.pi / om0 / 128
    B = np.atleast_2d(cs.system.outputs["dte:mesh1"])
    t_out = np.linspace(0.0, 6000 * h, 777)
    x0 = cs.static_state()
    got = {}
    for flag, step in ((True, h), (False, h), (True, 1.01 * h)):
        sk.DIAGONAL_LOW_RANK = flag
        try:
            got[flag, step] = sk.sweep_integrate(cs, om0, alpha, 0.0, 6000 * h, x0,
                                                 np.zeros(cs.n), step, t_out, B)
        finally:
            sk.DIAGONAL_LOW_RANK = True
    (xa, va, Ya, na), (xb, vb, Yb, nb) = got[True, h], got[False, h]
    assert na == nb == 6000
    np.testing.assert_allclose(xa, xb, rtol=0, atol=1e-10 * np.abs(xb).max())
    np.testing.assert_allclose(va, vb, rtol=0, atol=1e-10 * np.abs(vb).max())
    np.testing.assert_allclose(Ya, Yb, rtol=0, atol=1e-10 * np.abs(Yb).max())
    assert np.abs(got[True, 1.01 * h][2] - Yb).max() > 1e-6 * np.abs(Yb).max()

    class Dense:                         # the same system with a C outside the structure
        M, D, U, V, Kc = cs.M, cs.D, cs.U, cs.V, cs.Kc
        C = cs.C + 1e-3 * np.abs(cs.C).max() * np.ones((cs.n, cs.n))
    assert sk.diagonal_low_rank(Dense) is None


@pytest.mark.parametrize("r, q, kf", [(2, 2, 2), (2, 3, 4)])
def test_fourier_table_pass_equals_the_weighted_sums(r, q, kf):
    """The one-pass coefficient evaluation of the structured kernel (fourier_table +
    _coefficients: padded to 8 series and summed in registers for (2, 2, 2), the general loop
    for 10 series) gives the core W = sum_m w_{1+m} Kc_m and the forcing F = Gf Qf w of the
    general kernel (trig_weights, _core, _forcing) to 1e-13, with gaps in the orders."""
    import solvers.ode.sweep_kernel as sk
    rng = np.random.default_rng(3)
    k_orders = np.array([1, 2, 4, 7])
    f_orders = np.array([1, 3, 4])
    Kc = rng.standard_normal((2 * k_orders.size, r, q))
    Qf = rng.standard_normal((kf, 1 + 2 * f_orders.size))
    Gf = rng.standard_normal((5, kf))
    tab = sk.fourier_table(k_orders, Kc, f_orders, Qf)
    acc = np.empty(tab.shape[1] // 2)
    assert (acc.size == 8) == (r * q + kf <= 8)
    KcT = np.ascontiguousarray(Kc.reshape(Kc.shape[0], -1).T)
    for tau in (0.0, 0.7, 12.3, -4.1):
        W, F = np.empty((r, q)), np.empty(5)
        sk._coefficients(tau, tab, acc, W, Gf, kf, F)
        cs = np.empty((2, 8))
        wk, wf = np.empty(1 + 2 * k_orders.size), np.empty(1 + 2 * f_orders.size)
        sk.trig_weights(tau, k_orders, 7, cs, wk)
        sk.trig_weights(tau, f_orders, 7, cs, wf)
        W0, F0 = np.empty((r, q)), np.empty(5)
        sk._core(wk, KcT, W0)
        sk._forcing(wf, Gf, Qf, np.empty(kf), F0)
        np.testing.assert_allclose(W, W0, rtol=0, atol=1e-13 * np.abs(W0).max())
        np.testing.assert_allclose(F, F0, rtol=0, atol=1e-13 * np.abs(F0).max())


def test_structured_kernel_reports_a_growing_response(model):
    """Negative damping (the spur pair's C negated: every mode grows as exp(zeta omega t)):
    the structured kernel stops at max_norm with IntegrationFailed naming the time, like the
    general one, and both stop in the same step."""
    import copy

    import solvers.ode.sweep_kernel as sk
    from gearsim.assembly.reduction import gear_system
    from solvers.ode import compile_system
    from solvers.ode.trajectory import IntegrationFailed
    w0 = 8000 / 60 * 2 * math.pi
    gs = gear_system(model.lti, w0, None)
    cs = copy.copy(compile_system(gs.at_speed(w0)))
    cs.C = -np.asarray(cs.C)
    assert sk.diagonal_low_rank(cs) is not None
    om0 = gs.base_omega(w0)
    h = 2 * math.pi / om0 / 64
    x0 = cs.static_state()
    v0 = np.full(cs.n, 1e-3 * np.abs(x0).max() * om0)
    at = {}
    for flag in (True, False):
        sk.DIAGONAL_LOW_RANK = flag
        try:
            with pytest.raises(IntegrationFailed, match="run-up kernel failed") as exc:
                sk.sweep_integrate(cs, om0, 0.0, 0.0, 0.5, x0, v0, h, np.zeros(0),
                                   np.zeros((0, cs.n)), max_norm=10 * np.abs(x0).max())
        finally:
            sk.DIAGONAL_LOW_RANK = True
        at[flag] = exc.value.t
        assert 0.0 < exc.value.t < 0.5
    assert at[True] == at[False]
