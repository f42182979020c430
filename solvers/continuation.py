"""Pseudo-arclength continuation of ``R(z, p) = 0`` in a scalar parameter ``p``.

The driver (:func:`continuation`) is generic: it needs ``fun(z, p, jac) -> (R, dR/dz, dR/dp)``.
:class:`HBProblem` supplies that for harmonic balance of a family ``system_at(p) ->
PeriodicSystem`` (the frequency ``omega``, or any scalar the factory takes), and Hill's
multipliers for stability.

Algorithm (variables scaled: ``u = (z / s_z, p / s_p)``):

* tangent ``t`` from ``[R_u; t_prev^T] t = [0; 1]``, normalised -- its orientation is kept, so
  folds are passed without special treatment;
* predictor ``u + ds t``; corrector: Newton on ``R(u) = 0, t^T (u - u_pred) = 0``;
* step control: ``ds`` grows by ``growth`` after an easy correction (``<= target_iter``
  iterations), shrinks after a hard one, is halved on failure or when the corrector turns the
  tangent by more than ``max_turn``; below ``ds_min`` a :class:`SolverError` says where;
* a **fold** (``"fold"``) is flagged where ``dp/ds`` changes sign, and located by regula
  falsi on ``dp/ds`` (``Branch.folds``; folds within :data:`FOLD_TOL` of each other along the
  branch are one, :func:`merge_folds`); a **period doubling** is located the same way, on
  ``|mu| - 1`` of the multiplier nearest -1 (``Branch.period_doublings``: ``(p, mu)``); with a stability callback, multiplier crossings are
  classified by :func:`solvers.floquet.classify_crossing`: ``"multiplier+1"`` (at a fold, or
  a branch point where ``p`` does not turn), ``"period-doubling"``, ``"neimark-sacker"``.
  At a fold the two flags normally come on the same step; they may be one step apart when the
  stability callback linearises more accurately than the residual's Jacobian does (Hill's
  method with dead-zone springs resolves the switching times to second order, the sampled
  AFT Jacobian to first order), i.e. for points within that accuracy of the fold.

:func:`continuation` is a generator yielding each converged :class:`BranchPoint`; every point
carries a :class:`ContinuationState` of plain arrays (``to_arrays`` / ``from_arrays``, fit for
``np.savez``) from which a new call resumes exactly where the sweep stopped.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Iterator, Optional

import numpy as np

from .errors import SolverError
from .floquet import classify_crossing, hill
from .hb.basis import HarmonicBasis
from .hb.residual import hb_residual
from .hb.solve import newton
from .hb.threads import single_blas_thread


# ---------------------------------------------------------------------------- state / results
@dataclass
class ContinuationState:
    """Everything needed to resume a continuation (plain arrays and floats).

    Attributes
    ----------
    z, p : last converged point
    tangent : (nz+1,) unit tangent in scaled variables
    ds : next step length (scaled)
    index : index of the last point
    scale_z, scale_p : variable scales
    direction : +1 or -1, sign of ``p_end - p0`` (where the sweep stops)
    multipliers : (m,) complex, or empty when no stability was computed
    """

    z: np.ndarray
    p: float
    tangent: np.ndarray
    ds: float
    index: int
    scale_z: float
    scale_p: float
    direction: float = 1.0
    multipliers: np.ndarray = field(default_factory=lambda: np.zeros(0, complex))

    def to_arrays(self) -> dict:
        """Dict of numpy arrays (``np.savez(path, **state.to_arrays())``)."""
        return {"z": np.asarray(self.z, float), "p": np.array(self.p), "tangent": self.tangent,
                "ds": np.array(self.ds), "index": np.array(self.index),
                "scale_z": np.array(self.scale_z), "scale_p": np.array(self.scale_p),
                "direction": np.array(self.direction),
                "multipliers": np.asarray(self.multipliers, complex)}

    @classmethod
    def from_arrays(cls, d) -> "ContinuationState":
        """Inverse of :meth:`to_arrays` (accepts an ``np.load`` result)."""
        return cls(np.array(d["z"], float), float(d["p"]), np.array(d["tangent"], float),
                   float(d["ds"]), int(d["index"]), float(d["scale_z"]), float(d["scale_p"]),
                   float(d["direction"]), np.array(d["multipliers"], complex))


@dataclass
class BranchPoint:
    """One converged point of a branch.

    Attributes
    ----------
    index : int
    p : float
    z : array
    iterations : int
        Corrector iterations.
    residual : float
        ``|R|`` at the point.
    multipliers : array or None
        Floquet multipliers (if a stability callback was given).
    stable : bool or None
    flags : list of str
        Bifurcations detected between the previous point and this one.
    fold_p : float or None
        Located parameter of a fold detected on this step.
    state : ContinuationState
    period_doubling : (float, complex) or None
        Located parameter of a period doubling detected on this step and the multiplier there
        (within the location tolerance of -1).
    """

    index: int
    p: float
    z: np.ndarray
    iterations: int
    residual: float
    multipliers: Optional[np.ndarray]
    stable: Optional[bool]
    flags: list
    fold_p: Optional[float]
    state: ContinuationState
    period_doubling: Optional[tuple] = None


#: Folds closer than this (relative to ``|p|``) along a branch are one fold seen several times
#: (issue 13 item 19: sampled AFT Jacobians of a force with kinks flip ``dp/ds`` near a fold).
FOLD_TOL = 1e-3


@dataclass
class Branch:
    """A branch collected from :func:`continuation`.

    Attributes
    ----------
    p : (m,) parameters
    z : (m, nz) coefficients
    stable : (m,) bool array (all True if no stability was computed)
    max_multiplier : (m,) ``max |mu|`` (NaN without stability)
    flags : list of (index, kind)
    folds : list of located fold parameters (duplicates merged, :func:`merge_folds`)
    period_doublings : list of (p, multiplier)
        Located period doublings (a real multiplier through -1).
    """

    p: np.ndarray
    z: np.ndarray
    stable: np.ndarray
    max_multiplier: np.ndarray
    flags: list
    folds: list

    period_doublings: list = field(default_factory=list)

    @classmethod
    def from_points(cls, points, fold_tol: float = FOLD_TOL) -> "Branch":
        """Collect a list of :class:`BranchPoint`; folds closer than ``fold_tol`` (relative
        to ``|p|``) along the branch are merged (:func:`merge_folds`)."""
        points = list(points)
        p = np.array([q.p for q in points])
        z = np.array([q.z for q in points])
        stable = np.array([True if q.stable is None else q.stable for q in points])
        mm = np.array([np.nan if q.multipliers is None else np.max(np.abs(q.multipliers))
                       for q in points])
        found = [(q.index, q.fold_p) for q in points if q.fold_p is not None]
        kept = merge_folds(found, fold_tol)
        drop = {i for i, _ in found} - {i for i, _ in kept}
        flags = [(q.index, f) for q in points for f in q.flags
                 if not (f == "fold" and q.index in drop)]
        folds = [f for _, f in kept]
        pds = [q.period_doubling for q in points if q.period_doubling is not None]
        return cls(p, z, stable, mm, flags, folds, pds)


def merge_folds(folds, tol: float = FOLD_TOL) -> list:
    """Merge runs of consecutive folds ``(index, p)`` whose parameters lie within ``tol |p|`` of
    the previous one: each sign change of ``dp/ds`` reverses the branch, so an odd run is one
    fold (kept: its middle member) and an even run none (the branch goes on in the same
    direction). Returns the kept ``(index, p)``."""
    out, run = [], []
    for item in folds:
        if run and abs(item[1] - run[-1][1]) <= tol * max(abs(item[1]), abs(run[-1][1]), 1e-300):
            run.append(item)
            continue
        if len(run) % 2:
            out.append(run[len(run) // 2])
        run = [item]
    if len(run) % 2:
        out.append(run[len(run) // 2])
    return out


# ---------------------------------------------------------------------------- HB adaptor
def omega_sweep(system) -> Callable:
    """``system_at(omega)``: ``system`` with its frequency replaced (analytic ``dR/d omega``)."""
    import dataclasses

    def system_at(p):
        return dataclasses.replace(system, omega=float(p))

    system_at.parameter_is_omega = True
    return system_at


class HBProblem:
    """Harmonic balance of ``system_at(p)`` as a continuation problem.

    Parameters
    ----------
    system_at : callable
        ``p -> PeriodicSystem``. If it has ``parameter_is_omega = True`` (see
        :func:`omega_sweep`), ``dR/dp`` is analytic; else central differences.
    basis : HarmonicBasis
    fd_step : float
        Relative step of the central difference in ``p``.
    residual_scale : float, optional
        Residuals are divided by this (default: the norm of the projected forcing at the first
        call), so tolerances are relative.
    select : {"centroid", "strip"}
        Hill eigenvalue selection for :meth:`stability` (see :func:`solvers.floquet.hill`).
    """

    def __init__(self, system_at: Callable, basis: HarmonicBasis, fd_step: float = 1e-6,
                 residual_scale: Optional[float] = None, select: str = "centroid"):
        self.system_at = system_at
        self.basis = basis
        self.fd_step = float(fd_step)
        self.analytic = bool(getattr(system_at, "parameter_is_omega", False))
        self.residual_scale = residual_scale
        self.select = select

    def _scale(self, sys):
        if self.residual_scale is None:
            from .hb.operator import LTVOperator
            s = float(np.linalg.norm(self.basis.project(LTVOperator(sys, self.basis).F)))
            self.residual_scale = s if s > 0 else 1.0
        return self.residual_scale

    def __call__(self, z: np.ndarray, p: float, jac: bool = True):
        """``(R, dR/dz, dR/dp)`` (the latter two None when ``jac`` is False)."""
        sys = self.system_at(p)
        self.basis = self.basis.for_force(sys.nonlinear)     # AFT grid fit for kinks
        s = self._scale(sys)
        if self.analytic:
            r, J, rp = hb_residual(sys, self.basis, z, jacobian=jac, d_omega=jac)
        else:
            r, J, _ = hb_residual(sys, self.basis, z, jacobian=jac)
            rp = None
            if jac:
                h = self.fd_step * max(abs(p), 1.0)
                r1 = hb_residual(self.system_at(p + h), self.basis, z, jacobian=False)[0]
                r0 = hb_residual(self.system_at(p - h), self.basis, z, jacobian=False)[0]
                rp = (r1 - r0) / (2 * h)
        return r / s, (None if J is None else J / s), (None if rp is None else rp / s)

    def stability(self, z: np.ndarray, p: float) -> np.ndarray:
        """Floquet multipliers by Hill's method."""
        return hill(self.system_at(p), self.basis, z, select=self.select).multipliers


# ---------------------------------------------------------------------------- driver
def _tangent(Ju, t_prev):
    m = Ju.shape[1]
    A = np.vstack([Ju, t_prev[None, :]])
    rhs = np.zeros(m)
    rhs[-1] = 1.0
    t = np.linalg.solve(A, rhs)
    return t / np.linalg.norm(t)


def continuation(fun: Callable, z0: Optional[np.ndarray] = None, p0: Optional[float] = None,
                 p_end: Optional[float] = None, ds: float = 0.05, ds_min: float = 1e-6,
                 ds_max: float = 0.5, max_points: int = 1000, tol: float = 1e-9,
                 maxiter: int = 12, target_iter: int = 4, growth: float = 1.5,
                 max_turn: float = 0.5, stability: Optional[Callable] = None,
                 scale_z: Optional[float] = None, scale_p: Optional[float] = None,
                 state: Optional[ContinuationState] = None,
                 refine_folds: bool = True) -> Iterator[BranchPoint]:
    """Trace the solution branch of ``fun(z, p, jac) = 0`` from ``p0`` towards ``p_end``.

    Parameters
    ----------
    fun : callable
        ``(z, p, jac) -> (R, dR/dz, dR/dp)``; e.g. an :class:`HBProblem`.
    z0, p0 : starting guess and parameter (ignored when resuming from ``state``).
    p_end : float
        Stop after the first point beyond it.
    ds, ds_min, ds_max : float
        Initial, smallest and largest step (scaled arclength).
    max_points : int
        Stop after this many points (counting from the very first, resumed runs included).
    tol : float
        Corrector tolerance on ``|R|``.
    maxiter, target_iter, growth, max_turn :
        Corrector iterations; step control (see module docstring; ``max_turn`` is the largest
        accepted ``1 - cos`` of the angle between successive tangents).
    stability : callable, optional
        ``(z, p) -> multipliers``; e.g. ``HBProblem.stability``.
    scale_z, scale_p : float, optional
        Variable scales (default: RMS of the first solution, or 1 if it is zero, and ``|p0|``,
        or 1 if ``p0 = 0``). They fix the metric of the arclength; pass them when the branch
        grows far beyond its starting size.
    state : ContinuationState, optional
        Resume after this point (it is not yielded again).
    refine_folds : bool
        Locate folds by regula falsi on ``dp/ds``.

    Yields
    ------
    BranchPoint

    Raises
    ------
    SolverError
        When the step falls under ``ds_min`` (message: parameter, residual, iteration).
    """
    if state is None:
        if z0 is None or p0 is None or p_end is None:
            raise ValueError("continuation needs z0, p0 and p_end (or a state to resume)")
        with single_blas_thread():
            first = _first_point(fun, np.array(z0, float), float(p0), float(p_end), ds, tol,
                                 maxiter, stability, scale_z, scale_p)
        st = first.state
        yield first
    else:
        if p_end is None:
            raise ValueError("continuation needs p_end")
        st = state
        if (st.p - p_end) * st.direction > 0:
            return
    while st.index + 1 < max_points:
        with single_blas_thread():
            point = _step(fun, st, ds_min, ds_max, tol, maxiter, target_iter, growth, max_turn,
                          stability, refine_folds)
        st = point.state
        yield point
        if (point.p - p_end) * st.direction > 0:
            return


def _first_point(fun, z0, p, p_end, ds, tol, maxiter, stability, scale_z, scale_p):
    z, nr, it = newton(lambda zz, jac: fun(zz, p, jac)[:2], z0, tol, 4 * maxiter,
                       where=f"start p = {p:.9g}")
    rms = float(np.sqrt(np.mean(z ** 2)))
    sz = scale_z if scale_z is not None else (rms if rms > 0 else 1.0)
    sp = scale_p if scale_p is not None else (abs(p) if p != 0 else 1.0)
    _, J, rp = fun(z, p, True)
    Ju = np.hstack([J * sz, rp[:, None] * sp])
    direction = float(np.sign(p_end - p) or 1.0)
    guess = np.zeros(len(z) + 1)
    guess[-1] = direction
    t = _tangent(Ju, guess)
    mult = None if stability is None else np.asarray(stability(z, p))
    st = ContinuationState(z, p, t, float(ds), 0, float(sz), float(sp), direction,
                           np.zeros(0, complex) if mult is None else mult)
    stable = None if mult is None else bool(np.max(np.abs(mult)) < 1.0 + 1e-9)
    return BranchPoint(0, p, z, it, nr, mult, stable, [], None, st)


def _correct(fun, st, u_pred, t, tol, maxiter):
    """Newton on the bordered system ``R(u) = 0, t^T (u - u_pred) = 0``.

    Returns ``(z, p, iterations, |R|, R_u)``, or a string saying why it failed (parameter,
    residual, iteration).
    """
    sz, sp = st.scale_z, st.scale_p
    u = u_pred.copy()
    nr = np.inf
    for it in range(maxiter + 1):
        z, p = u[:-1] * sz, u[-1] * sp
        r, J, rp = fun(z, p, True)
        if not np.all(np.isfinite(r)):
            return f"residual not finite at p = {p:.9g} (corrector iteration {it})"
        nr = float(np.linalg.norm(r))
        Ju = np.hstack([J * sz, rp[:, None] * sp])
        g = float(t @ (u - u_pred))
        if it > 0 and nr <= tol and abs(g) <= 1e-10 * max(1.0, np.linalg.norm(u)):
            return z, p, it, nr, Ju
        if it == maxiter:
            break
        A = np.vstack([Ju, t[None, :]])
        try:
            du = np.linalg.solve(A, -np.concatenate([r, [g]]))
        except np.linalg.LinAlgError:
            return f"singular bordered Jacobian at p = {p:.9g} (corrector iteration {it}, |R| = {nr:.3e})"
        u = u + du
    return f"no convergence in {maxiter} corrector iterations (p = {u[-1] * sp:.9g}, |R| = {nr:.3e})"


def _step(fun, st, ds_min, ds_max, tol, maxiter, target_iter, growth, max_turn, stability,
          refine_folds):
    sz, sp = st.scale_z, st.scale_p
    u0 = np.concatenate([st.z / sz, [st.p / sp]])
    ds = st.ds
    last = "no step tried"
    while ds >= ds_min:
        u_pred = u0 + ds * st.tangent
        out = _correct(fun, st, u_pred, st.tangent, tol, maxiter)
        if isinstance(out, str):
            last = out
            ds *= 0.5
            continue
        z, p, it, nr, Ju = out
        t_new = _tangent(Ju, st.tangent)
        if 1.0 - float(t_new @ st.tangent) > max_turn:
            last = f"tangent turned by {np.degrees(np.arccos(np.clip(t_new @ st.tangent, -1, 1))):.1f} deg"
            ds *= 0.5
            continue
        break
    else:
        raise SolverError(f"continuation at p = {st.p:.9g} (point {st.index}): step fell below "
                          f"ds_min = {ds_min:g} ({last})")
    flags = []
    fold_p = None
    if np.sign(t_new[-1]) != np.sign(st.tangent[-1]) and st.tangent[-1] != 0:
        flags.append("fold")
        fold_p = _locate_fold(fun, st, u0, ds, t_new, tol, maxiter, p) if refine_folds else \
            0.5 * (st.p + p)
    mult = None
    stable = None
    if stability is not None:
        mult = np.asarray(stability(z, p))
        stable = bool(np.max(np.abs(mult)) < 1.0 + 1e-9)
        if st.multipliers.size:
            for kind in classify_crossing(st.multipliers, mult):
                kind = "multiplier+1" if kind == "fold" else kind
                if kind not in flags:
                    flags.append(kind)
    pd = None
    if "period-doubling" in flags and refine_folds:
        pd = _locate_period_doubling(fun, st, u0, ds, tol, maxiter, stability, mult, p)
    ds_next = ds * growth if it <= target_iter else ds * 0.7
    ds_next = float(min(max(ds_next, ds_min), ds_max))
    new = ContinuationState(z, float(p), t_new, ds_next, st.index + 1, sz, sp, st.direction,
                            np.zeros(0, complex) if mult is None else mult)
    return BranchPoint(st.index + 1, float(p), z, it, nr, mult, stable, flags, fold_p, new, pd)


def _minus_one_distance(mult, angle_tol=0.2):
    """``|mu| - 1`` of the largest multiplier near the negative real axis (``|arg mu| > pi -
    angle_tol``); -1 if there is none. Changes sign where a real multiplier crosses -1."""
    mult = np.asarray(mult)
    near = mult[np.abs(np.angle(mult)) > np.pi - angle_tol]
    return float(np.abs(near).max() - 1.0) if near.size else -1.0


def _regula_falsi_on_branch(fun, st, u0, ds, fa, fb, test, tol, maxiter, iters, eps):
    """Illinois regula falsi for a zero of ``test`` along the previous tangent from ``u0``:
    each trial point ``u0 + s t`` (``0 < s < ds``, ``test`` = ``fa`` at 0 and ``fb`` at ``ds``)
    is corrected back onto the branch; ``test(out) -> (value, record)`` reads the corrected
    point. Returns the record of the last corrected point (None if none corrected)."""
    a, b = 0.0, ds
    best, side = None, 0
    for _ in range(iters):
        s = (a * fb - b * fa) / (fb - fa)
        if not (a < s < b):
            s = 0.5 * (a + b)
        out = _correct(fun, st, u0 + s * st.tangent, st.tangent, tol, maxiter)
        if isinstance(out, str):
            break
        g, best = test(out)
        if abs(g) < eps or (b - a) < 1e-12 * ds:
            break
        if np.sign(g) == np.sign(fa):
            a, fa = s, g
            if side == -1:
                fb *= 0.5
            side = -1
        else:
            b, fb = s, g
            if side == 1:
                fa *= 0.5
            side = 1
    return best


def _locate_period_doubling(fun, st, u0, ds, tol, maxiter, stability, mult_end, p_end_step,
                            iters=40):
    """A real multiplier crossing -1 (:func:`_minus_one_distance`), located like a fold.
    Returns ``(p, mu)`` with ``mu`` the multiplier nearest -1 at the located point."""
    fa = _minus_one_distance(st.multipliers)
    fb = _minus_one_distance(mult_end)
    if not (fa * fb < 0):
        return 0.5 * (st.p + p_end_step), complex(-1.0)

    def test(out):
        z, p, _, _, _ = out
        m = np.asarray(stability(z, p))
        return _minus_one_distance(m), (float(p), complex(m[np.argmin(np.abs(m + 1.0))]))

    best = _regula_falsi_on_branch(fun, st, u0, ds, fa, fb, test, tol, maxiter, iters, 1e-12)
    return best if best is not None else (0.5 * (st.p + p_end_step), complex(-1.0))


def _locate_fold(fun, st, u0, ds, t_end, tol, maxiter, p_end_step, iters=30):
    """A fold: the zero of the p-component of the tangent (:func:`_regula_falsi_on_branch`)."""

    def test(out):
        _, p, _, _, Ju = out
        return _tangent(Ju, st.tangent)[-1], float(p)

    best = _regula_falsi_on_branch(fun, st, u0, ds, st.tangent[-1], t_end[-1], test, tol,
                                   maxiter, iters, 1e-13)
    return 0.5 * (st.p + p_end_step) if best is None else best


def trace(fun: Callable, z0: np.ndarray, p0: float, p_end: float, **kwargs) -> Branch:
    """Run :func:`continuation` to the end and collect a :class:`Branch`."""
    return Branch.from_points(continuation(fun, z0, p0, p_end, **kwargs))
