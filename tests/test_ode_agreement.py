"""The three backends agree on a 20-DOF synthetic LTV model (random SPD mass, natural
frequencies 0.3..30 omega, two periodically varying coupling springs with imposed relative
displacements, Rayleigh damping), each also against an independent explicit reference
(DOP853 at rtol 1e-12)."""


import numpy as np
import pytest

from solvers.ode import compile_system, cvode_available, integrate
from solvers.ode.examples import random_ltv

from conftest import need_cvode as _need_cvode


N_PERIODS = 5


@pytest.fixture(scope="module")
def case():
    s = random_ltv(n=20, seed=1)
    m = compile_system(s)
    x0 = m.static_state()
    t_eval = np.linspace(0.0, N_PERIODS * s.period, 81)
    ref = integrate(m, (0.0, t_eval[-1]), x0, backend="scipy", rtol=1e-12, t_eval=t_eval,
                    options={"method": "DOP853"})
    scale = np.max(np.abs(ref.x - x0))
    return m, x0, t_eval, ref, scale


RUNS = {
    "cvode": dict(backend="cvode", rtol=1e-9),
    "cvode-schur": dict(backend="cvode", rtol=1e-9, options={"linear_solver": "schur"}),
    "scipy-BDF": dict(backend="scipy", rtol=1e-9),
    "scipy-Radau": dict(backend="scipy", rtol=1e-9, options={"method": "Radau"}),
    "newmark": dict(backend="newmark", options={"step_fraction": 1 / 4000}),
}
#: Allowed error against the reference, relative to the largest displacement change (the
#: velocities get 10 times more, relative to the largest velocity): adaptive backends at
#: rtol 1e-9, whose global error over five periods is ~10 rtol (measured: cvode 1.1e-8 with
#: the dense and with the Schur-Krylov linear solver, BDF 7.1e-9, Radau 2e-11); newmark at
#: h = T/4000, second order (measured 1.4e-5 on x,
#: 1.2e-4 on v, where the upper modes, 30 omega, have omega h = 0.05).
TOL = {"cvode": 1e-7, "cvode-schur": 1e-7, "scipy-BDF": 1e-7, "scipy-Radau": 1e-7, "newmark": 5e-5}


def _run(case, name):
    m, x0, t_eval, _, _ = case
    kw = dict(RUNS[name])
    if kw["backend"] == "cvode":
        _need_cvode()
    opts = kw.pop("options", None)
    if opts and "step_fraction" in opts:
        opts = {"step": m.period * opts["step_fraction"]}
    return integrate(m, (0.0, t_eval[-1]), x0, t_eval=t_eval, options=opts, **kw)


@pytest.mark.parametrize("name", list(RUNS))
def test_backend_matches_reference(case, name):
    """Each backend against the DOP853 reference over five periods from the static state
    (tolerance TOL[name] of the largest displacement change, reasons in TOL)."""
    _, _, t_eval, ref, scale = case
    tr = _run(case, name)
    assert tr.complete and np.allclose(tr.t, t_eval, rtol=0, atol=1e-12 * t_eval[-1])
    err = np.max(np.abs(tr.x - ref.x)) / scale
    assert err <= TOL[name], err
    verr = np.max(np.abs(tr.v - ref.v)) / np.max(np.abs(ref.v))
    assert verr <= 10 * TOL[name], verr


def test_backends_agree_with_each_other(case):
    """cvode, scipy BDF and newmark pairwise: max |x_a - x_b| within the sum of their
    tolerances against the reference (the stated agreement: 2e-7 between the adaptive
    ones, 5e-5 with newmark)."""
    names = ["scipy-BDF", "newmark"] + (["cvode"] if cvode_available()[0] else [])
    runs = {n: _run(case, n) for n in names}
    scale = case[4]
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            d = np.max(np.abs(runs[a].x - runs[b].x)) / scale
            assert d <= TOL[a] + TOL[b], (a, b, d)


def _modal_form(s):
    """The same model in mass-normalised modal coordinates of (mean K, M): M = I, diagonal
    mean stiffness and (Rayleigh) damping, the couplings' periodic part of rank 2."""
    from scipy.linalg import eigh
    from solvers.periodic import PeriodicSystem
    K0 = s.K_samples.mean(axis=0)
    _, Phi = eigh(K0, s.M)
    K = np.einsum("ia,tij,jb->tab", Phi, s.K_samples, Phi)
    K -= (K.mean(axis=0) - np.diag(np.diag(K.mean(axis=0))))[None]   # round-off only
    C = Phi.T @ s.C @ Phi
    return PeriodicSystem(M=np.eye(s.n), C=np.diag(np.diag(C)), K_samples=K,
                          F_samples=s.F_samples @ Phi, omega=s.omega), Phi, C


def test_modal_linear_solver_on_the_modal_form(case):
    """cvode with the 'modal' linear solver (picked by 'auto') on the modal form of the same
    model: the physical response Phi q matches the DOP853 reference of the physical model
    within TOL['cvode'] (the model is the same to round-off: the off-diagonal modal damping
    left out is 1e-13 of its diagonal). The physical form has a full mass matrix: 'auto'
    takes the dense solver there and 'modal' says why it does not apply."""
    _need_cvode()
    m, x0, t_eval, ref, scale = case
    sm, Phi, C = _modal_form(m.system)
    assert np.max(np.abs(C - np.diag(np.diag(C)))) <= 1e-12 * np.max(np.abs(C))
    mm = compile_system(sm)
    q0 = np.linalg.solve(Phi, x0)
    tr = integrate(mm, (0.0, t_eval[-1]), q0, t_eval=t_eval, backend="cvode", rtol=1e-9)
    assert tr.stats["linear_solver"] == "modal"
    err = np.max(np.abs(tr.x @ Phi.T - ref.x)) / scale
    assert err <= TOL["cvode"], err
    dense = integrate(m, (0.0, 0.1 * t_eval[-1]), x0, backend="cvode", rtol=1e-9)
    assert dense.stats["linear_solver"] == "dense"
    with pytest.raises(ValueError, match="modal.*M\\^-1 K_0 is not diagonal"):
        integrate(m, (0.0, 0.1 * t_eval[-1]), x0, backend="cvode",
                  options={"linear_solver": "modal"})
