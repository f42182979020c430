"""The speed sweeps: linear periodic steady states at a list of speeds and the nonlinear branch
by continuation, each point with its harmonic-count check and Floquet stability.

* :func:`ltv_sweep` -- LTV: one structured harmonic-balance solve per speed
  (:func:`solvers.hb.sweep_ltv`: the stiffness harmonics and the GMRES preconditioner are built
  once, only ``omega`` changes), a second sweep in lockstep at ``H + max(2, H // 2)`` harmonics
  for the change of the DTE, and the Floquet multipliers of the homogeneous system at that speed
  (:class:`LTVStability`: Hill's method on a modal truncation, or its monodromy matrix);
* :func:`nltv_branch` -- NLTV: pseudo-arclength continuation in speed
  (:func:`solvers.continuation.continuation` with :class:`~solvers.continuation.HBProblem`,
  analytic ``dR/d omega``), folds passed and located, Hill stability at every point and the
  bifurcations between points (:func:`solvers.floquet.classify_crossing`); resumable from the
  :class:`~solvers.continuation.ContinuationState` arrays of any yielded point.

Both are generators of :class:`SweepPoint` (SI units), so a sweep can be watched, stopped and
continued (:mod:`gearsim.analyses.hb_sweep.run` stores them as they come).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Iterator, Optional

import numpy as np
import scipy.linalg  # noqa: F401  -- loaded before BLAS thread limits (solvers.hb.threads)

from gearsim.errors import CaseError
from gearsim.analyses.hb_sweep.model import (CHANGE_TOL, DS_MAX, ENERGY_TOL, STAB_TOL, SpeedModel,
                                 continuation_problem, dte_change, dte_coefficients,
                                 dte_metrics, restrict, where)
from solvers.errors import SolverError


# ----------------------------------------------------------------------------- points
@dataclass
class SweepPoint:
    """One steady state of a speed sweep (SI units).

    Attributes
    ----------
    index : int
        Position in the sweep (speed grid index, or branch point index for NLTV).
    speed : float
        Input speed [rad/s].
    metrics : dict
        :func:`dte_metrics` (per mesh).
    multipliers : (2 m_s,) complex array
        Floquet multipliers (empty without stability).
    stable : float
        1.0 / 0.0, NaN without stability.
    harmonic_change : float
        Response change when ``H`` is raised (NaN when not computed).
    converged : bool
        Top-harmonic energy <= 1e-8 and change <= 1e-4 (where computed).
    residual : float
        Relative HB residual.
    flags : list of str
        Bifurcations between the previous point and this one.
    fold_speed : float
        Located fold speed [rad/s] (NaN unless a fold was passed on this step).
    state : dict, optional
        NLTV: ContinuationState arrays after this point.
    """

    index: int
    speed: float
    metrics: dict
    multipliers: np.ndarray
    stable: float
    harmonic_change: float
    converged: bool
    residual: float
    flags: list
    fold_speed: float = math.nan
    state: Optional[dict] = None

    @property
    def max_multiplier(self) -> float:
        """``max |mu|`` (NaN without stability)."""
        return float(np.max(np.abs(self.multipliers))) if self.multipliers.size else math.nan


def _stability_label(mult) -> float:
    """1.0 if every multiplier is inside the unit circle to ``STAB_TOL``, 0.0 if not, NaN if none."""
    if mult is None or not np.size(mult):
        return math.nan
    return 1.0 if float(np.max(np.abs(mult))) < 1.0 + STAB_TOL else 0.0


def bifurcation_flags(prev, mult) -> list:
    """Bifurcations between two sets of multipliers (:func:`solvers.floquet.classify_crossing`),
    multipliers within ``STAB_TOL`` of the unit circle counted as inside (undamped modes sit on
    it, and Hill's multipliers carry errors of that order), each kind once."""
    from solvers.floquet import classify_crossing
    if prev is None or not np.size(prev) or not np.size(mult):
        return []
    out = []
    shrink = 1.0 / (1.0 + STAB_TOL)
    for k in classify_crossing(np.asarray(prev) * shrink, np.asarray(mult) * shrink):
        k = "multiplier+1" if k == "fold" else k
        if k not in out:
            out.append(k)
    return out


class LTVStability:
    """Floquet multipliers of the homogeneous LTV system at each speed.

    ``"monodromy"`` (the LTV default): eigenvalues of the monodromy matrix of the lowest
    ``stability_modes`` elastic modes, propagated by the sixth-order Magnus integrator
    (:class:`solvers.floquet.MagnusMonodromy`: the stiffness at its nodes is evaluated once for
    the whole sweep, only the step length changes with the speed; ~30 exponentials of a
    ``2 m x 2 m`` matrix per speed, against the ``2 m (2 H_s + 1)`` dense eigenproblem of
    Hill's method, and without Hill's truncation error); ``"hill"``:
    :func:`solvers.floquet.hill` (eigenvalues of the linear HB Jacobian's quadratic pencil,
    centroid selection) on the same modes with ``stability_harmonics`` harmonics. The other
    modes are left out (a truncation: they are damped LTI modes where they do not couple to the
    mesh).
    """

    def __init__(self, sm: SpeedModel):
        from solvers.hb import HarmonicBasis
        s = sm.settings
        self.kind = s.stability
        self.m = min(s.stability_modes, sm.system.n)
        self.H = s.stability_harmonics
        self.system = restrict(sm.system, self.m)
        self.basis = HarmonicBasis(self.m, self.H)
        self._magnus = None
        self._sm = sm if sm.frame_terms else None

    def describe(self) -> str:
        """One line for reports and result attributes."""
        if self.kind == "none":
            return "not computed"
        how = (f"Hill's method ({self.H} harmonics)" if self.kind == "hill"
               else "monodromy matrix (sixth-order Magnus)")
        return f"Floquet multipliers by {how} on the lowest {self.m} elastic modes"

    def multipliers(self, omega: float) -> np.ndarray:
        """Floquet multipliers at base frequency ``omega`` (empty for ``"none"``)."""
        from solvers.floquet import MagnusMonodromy, hill, multipliers
        if self.kind == "none":
            return np.zeros(0, complex)
        if self._sm is not None:
            # carrier-frame terms: C and K change with the speed, so the system is per point
            # (added to the restricted system: restrict symmetrises C, G_frame is skew)
            m, w = self.m, float(self._sm.speed(omega))
            sysw = dataclasses.replace(
                self.system, omega=float(omega),
                C=self.system.C + w * self._sm.G_frame[:m, :m],
                K_samples=self.system.K_samples - w * w * self._sm.M_frame[None, :m, :m])
            if self.kind == "hill":
                return hill(sysw, self.basis, np.zeros(self.basis.size)).multipliers
            return multipliers(MagnusMonodromy(sysw)(omega), 2 * np.pi / float(omega)).multipliers
        if self.kind == "hill":
            sysw = dataclasses.replace(self.system, omega=float(omega))
            return hill(sysw, self.basis, np.zeros(self.basis.size)).multipliers
        if self._magnus is None:
            self._magnus = MagnusMonodromy(self.system)
        return multipliers(self._magnus(omega), 2 * np.pi / float(omega)).multipliers


def ltv_sweep(sm: SpeedModel, speeds, skip=(), previous_multipliers=None) -> Iterator[SweepPoint]:
    """Steady states of the linear periodic model at each input speed [rad/s] (a generator).

    Parameters
    ----------
    sm : SpeedModel
        With ``settings.nonlinear`` False.
    speeds : sequence of float
        Input speeds [rad/s]; points are yielded in this order with their index.
    skip : collection of int
        Indices already computed (resume): not yielded.
    previous_multipliers : array, optional
        Multipliers of the point before the first computed one (bifurcation flags on resume).

    Yields
    ------
    SweepPoint
    """
    from solvers.hb import sweep_ltv
    from solvers.hb.operator import PencilInverse
    from solvers.hb.solve import LTVFrequencySolver
    from solvers.hb.threads import single_blas_thread

    if sm.system.nonlinear is not None:
        raise ValueError("ltv_sweep: the model is nonlinear; use nltv_branch")
    s = sm.settings
    speeds = np.asarray(speeds, dtype=float)
    done = set(int(i) for i in skip)
    todo = [i for i in range(len(speeds)) if i not in done]
    if not todo:
        return
    omegas = sm.omega(speeds[todo])
    H2 = s.raised_harmonics
    if sm.frame_terms:
        # carrier-frame terms: C + w G_frame, K - w^2 M_frame change with the speed, so the
        # system (and its preconditioner) is formed per point
        pencils = FramePencils(sm)
        main = sweep_ltv(sm.at_omega, omegas, s.harmonics, pencil_for=pencils)
        check = _PerSpeedCheck(sm, H2, pencils) if H2 else None
    else:
        try:                  # one preconditioner of (M, C, <K>) for the solve and the check
            with single_blas_thread():
                pencil = PencilInverse(sm.system.M, sm.system.C, sm.system.K_mean())
        except SolverError:
            pencil = None     # defective pencil: each solver falls back on its own
        main = sweep_ltv(sm.system, omegas, s.harmonics, pencil=pencil)
        check = LTVFrequencySolver(sm.system, H2, pencil=pencil) if H2 else None
    rule = CheckRule()
    stab = LTVStability(sm)
    prev = previous_multipliers
    with single_blas_thread():
        for i, w in zip(todo, omegas):
            try:
                sol = next(main)
                met = dte_metrics(sm, sol.basis, sol.z)
                change, predicted = math.nan, math.nan
                if check is not None:
                    predicted = rule.predict(met["top_fraction"])
                    if rule.due(met["top_fraction"], i):
                        sol2 = check.solve(sol.omega, sol.basis.to_complex(sol.z))
                        change = dte_change(met["coefficients"],
                                            dte_coefficients(sm, sol2.basis, sol2.z))
                        rule.record(met["top_fraction"], change)
                        predicted = change
                    else:
                        rule.skip()
                mult = stab.multipliers(sol.omega)
            except SolverError as exc:
                raise SolverError(f"LTV steady state at {where(sm, w)} (point {i}): {exc}") from None
            ok = met["top_fraction"] <= ENERGY_TOL and (math.isnan(predicted)
                                                       or predicted <= CHANGE_TOL)
            yield SweepPoint(i, float(speeds[i]), met, mult, _stability_label(mult), change,
                             bool(ok), sol.residual_norm, bifurcation_flags(prev, mult))
            prev = mult


class FramePencils:
    """The GMRES preconditioners (:class:`solvers.hb.operator.PencilInverse`) of a model whose
    ``C + w G_frame`` and ``<K> - w^2 M_frame`` change with the speed: one per octave of the base
    frequency, built at the octave's anchor ``2^round(log2 omega)`` and shared by the solve and
    the raised-``H`` check (the pencil does not depend on ``H``). The pencil at a speed depends
    on that speed alone, so a resumed sweep solves every point as an uninterrupted one. On the
    3-planet set one pencil for the whole 1000..8000 rpm sweep needed 0.4 % more GMRES products
    than one per speed (the frame terms are small beside ``C`` and ``K``), and each saves a
    ``2n x 2n`` eigendecomposition per point."""

    def __init__(self, sm: SpeedModel):
        self.sm, self.cache = sm, {}

    def __call__(self, omega: float):
        from solvers.hb.operator import PencilInverse
        anchor = 2.0 ** round(math.log2(float(omega)))
        if anchor not in self.cache:
            system = self.sm.at_omega(anchor)
            try:
                self.cache[anchor] = PencilInverse(system.M, system.C, system.K_mean())
            except SolverError:
                self.cache[anchor] = None   # defective pencil: the block inverses
        return self.cache[anchor]


class _PerSpeedCheck:
    """The raised-``H`` check solver of a model whose system changes with the speed (the
    carrier-frame terms): an :class:`solvers.hb.solve.LTVFrequencySolver` per point, with the
    preconditioner of :class:`FramePencils`."""

    def __init__(self, sm: SpeedModel, harmonics: int, pencils: FramePencils):
        self.sm, self.harmonics, self.pencils = sm, harmonics, pencils

    def solve(self, omega: float, x0=None):
        from solvers.hb.solve import LTVFrequencySolver
        system = self.sm.at_omega(omega)
        return LTVFrequencySolver(system, self.harmonics, pencil=self.pencils(omega)).solve(omega, x0)


class CheckRule:
    """Where an LTV sweep runs its raised-``H`` check (the second solve).

    A point is converged when its top-harmonic energy fraction ``f <= ENERGY_TOL`` *and* its
    change on raising ``H`` is ``<= CHANGE_TOL``.

    * A point whose ``f`` fails (``H`` too small by the energy alone) is not converged whatever
      its change, so the check only measures the change there: at the points of the speed grid
      whose index is a multiple of ``EVERY`` (the first point included). This depends on the
      point alone, so a resumed sweep checks the same points as an uninterrupted one.
    * Where ``f`` passes, the verdict depends on the change. It comes from the harmonics beyond
      ``H``, whose amplitude follows that of the top harmonics: between checks it is predicted
      as ``c_last sqrt(f / f_last)`` from ``f`` (an energy, hence the square root) of the point
      and of the last checked point, and the check runs at the first point, where the
      prediction is not ten times below the tolerance, where ``f`` has grown more than
      ``GROWTH`` times since the last check (outside the range where the prediction was
      measured), and after ``EVERY`` points without a check.

    A skipped point reports ``harmonic_change`` NaN (not computed) and is ``converged`` when its
    energy fraction and the predicted change pass.
    """

    GROWTH, EVERY = 4.0, 16
    #: Whether a point whose energy fraction already fails is checked only on the index grid
    #: (False: by the prediction rule as where the energy passes, the rule before).
    SKIP_DECIDED = True

    def __init__(self):
        self.f_last, self.c_last, self.since = None, None, 0

    def predict(self, f: float) -> float:
        if self.f_last is None:
            return math.nan
        if self.f_last <= 0:
            return self.c_last if f <= 0 else math.inf
        return self.c_last * math.sqrt(max(f, 0.0) / self.f_last)

    def due(self, f: float, index: Optional[int] = None) -> bool:
        """Whether the point (``index`` in the speed grid) is checked."""
        if self.SKIP_DECIDED and f > ENERGY_TOL and index is not None:
            return index % self.EVERY == 0
        if self.f_last is None or self.since + 1 >= self.EVERY:
            return True
        if f > self.GROWTH * self.f_last:
            return True
        return not (self.predict(f) <= 0.1 * CHANGE_TOL)

    def record(self, f: float, change: float) -> None:
        self.f_last, self.c_last, self.since = float(f), float(change), 0

    def skip(self) -> None:
        self.since += 1


# ----------------------------------------------------------------------------- NLTV branch
def nltv_branch(sm: SpeedModel, speed_start: float, speed_end: float, points: int = 200,
                resume: Optional[dict] = None, max_points: Optional[int] = None,
                ds: Optional[float] = None) -> Iterator[SweepPoint]:
    """Continuation of the nonlinear steady state in speed from ``speed_start`` to ``speed_end``
    [rad/s] (a generator; folds are passed, Hill stability at every point).

    Parameters
    ----------
    sm : SpeedModel
        With ``settings.nonlinear`` True.
    speed_start, speed_end : float
        Input speeds [rad/s]; the branch stops after the first point beyond ``speed_end``.
    points : int
        Sets the largest step: consecutive points are at most ``|end - start| / (points - 1)``
        apart in speed (the sweep's speed step).
    resume : dict, optional
        ``ContinuationState.to_arrays()`` of a saved point: continue after it (it is not yielded
        again; the run reproduces the uninterrupted one).
    max_points : int, optional
        Safety limit on the branch length (default ``max(1000, 20 points)``).
    ds : float, optional
        First step (scaled arclength; default a fifth of the largest).

    Yields
    ------
    SweepPoint
        With ``state`` (the ContinuationState arrays) and ``fold_speed``.

    Raises
    ------
    SolverError
        Saying the speed (rpm), mesh frequency and why, when the start does not converge or the
        step falls below its minimum.
    """
    from solvers.continuation import ContinuationState, continuation
    from solvers.hb import HarmonicBasis

    s = sm.settings
    if sm.system.nonlinear is None:
        raise ValueError("nltv_branch: the model is linear; use ltv_sweep")
    if points < 2:
        raise CaseError(f"points = {points}: need at least 2")
    w0, w1 = float(sm.omega(speed_start)), float(sm.omega(speed_end))
    basis = HarmonicBasis(sm.system.n, s.harmonics, 1, sm.aft_samples())
    # scaled variables: u_p = p / s_p with s_p = (largest speed step) / DS_MAX, so that a step of
    # DS_MAX moves the speed by at most the sweep's speed step; u_z = z / |z_0|, so that a step
    # changes the response by at most DS_MAX of its size at the start
    scale_p = abs(w1 - w0) / (points - 1) / DS_MAX
    ds = DS_MAX / 5 if ds is None else ds
    max_points = max_points or max(1000, 20 * points)
    prob = continuation_problem(sm, basis, residual_scale_of(sm))   # frame terms per speed
    stability = prob.stability if s.stability == "hill" else None
    kw = dict(ds=ds, ds_min=1e-7 * DS_MAX, ds_max=DS_MAX, max_points=max_points, tol=s.tol,
              stability=stability)
    if resume is None:
        z0 = start_solution(sm, basis, w0)
        gen = continuation(prob, z0, w0, w1, scale_z=float(np.linalg.norm(z0)) or 1.0,
                           scale_p=scale_p, **kw)
    else:
        st = ContinuationState.from_arrays(resume)
        gen = continuation(prob, p_end=w1, state=st, **kw)
    lo, hi = min(w0, w1), max(w0, w1)
    margin = 0.25 * (hi - lo)
    last = w0 if resume is None else float(resume["p"])
    prev = None if resume is None else np.asarray(resume["multipliers"], complex)
    while True:
        try:
            pt = next(gen)
        except StopIteration:
            return
        except SolverError as exc:
            raise SolverError(f"continuation near {where(sm, last)}: {exc}") from None
        last = pt.p
        met = dte_metrics(sm, basis, pt.z)
        mult = np.zeros(0, complex) if pt.multipliers is None else np.asarray(pt.multipliers)
        fold = math.nan if pt.fold_p is None else float(sm.speed(pt.fold_p))
        # folds from the continuation (dp/ds changes sign); multiplier crossings recomputed
        # with the tolerance of bifurcation_flags (the driver counts |mu| > 1 exactly)
        flags = (["fold"] if "fold" in pt.flags else []) + bifurcation_flags(prev, mult)
        prev = mult
        yield SweepPoint(pt.index, float(sm.speed(pt.p)), met, mult, _stability_label(mult),
                         math.nan, bool(met["top_fraction"] <= ENERGY_TOL), float(pt.residual),
                         flags, fold, pt.state.to_arrays())
        if not (lo - margin <= pt.p <= hi + margin):
            return            # the branch left the range on the start side (turned back)


START_SCALES = (1.0, 0.5, 0.25, 0.75, 0.1)


def start_solution(sm: SpeedModel, basis, omega: float) -> np.ndarray:
    """The first point of the branch: Newton (:func:`solvers.hb.solve_hb`) from the linear
    response with every contact engaged, scaled by 1, 1/2, 1/4, 3/4, 1/10 until one converges
    (near a resonance the engaged linear response overshoots the contact-loss solution far).

    Raises
    ------
    SolverError
        Saying the speed and the last Newton failure.
    """
    from solvers.hb import solve_hb
    from solvers.hb.solve import contact_guess

    system = sm.at_omega(float(omega))        # with the carrier-frame terms at that speed
    z_lin = contact_guess(system, basis)
    last = None
    for a in START_SCALES:
        try:
            return solve_hb(system, basis, z0=a * z_lin, tol=sm.settings.tol).z
        except SolverError as exc:
            last = exc
    raise SolverError(f"nonlinear steady state at {where(sm, omega)}: no start converged from the "
                      f"engaged linear response scaled by {', '.join(map(str, START_SCALES))} "
                      f"({last}); start the sweep at another speed") from None


def residual_scale_of(sm: SpeedModel) -> float:
    """The continuation's residual scale: the norm of the projected forcing harmonics (as
    :class:`~solvers.continuation.HBProblem` takes at its first call), which does not depend on
    the speed; fixed here so that a resumed run uses the same tolerance."""
    from solvers.hb import HarmonicBasis, LTVOperator
    basis = HarmonicBasis(sm.system.n, sm.settings.harmonics, 1, sm.aft_samples())
    s = float(np.linalg.norm(basis.project(LTVOperator(sm.system, basis).F)))
    return s if s > 0 else 1.0
