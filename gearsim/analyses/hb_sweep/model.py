"""Steady-state dynamic transmission error (DTE) against speed by harmonic balance.

The gear model of Vinayak & Singh (1998) as a periodic system (§3.3, Fig. 4; eqs. 12, 17, 23
through :func:`gearsim.assembly.periodic.build_periodic_system`),

.. math:: M \\ddot q + C \\dot q + K(\\tau)\\, q + f_{nl}(q, \\dot q, \\tau) = F(\\tau),
          \\qquad \\tau = \\omega t = \\Omega_{in} t / T_b,

is built **once**: its samples over one base period ``T_b`` (input revolutions) do not depend on
the speed, only ``omega`` does (``omega = speed / T_b``), so a speed sweep is a frequency sweep of
one :class:`~solvers.periodic.PeriodicSystem`.

* **Coordinates.** The rigid-body modes of the (engaged) mean stiffness -- the free drive-line
  rotation -- are removed: the mean speed is imposed, so the component of the load on them is
  taken by the drive (it is zero for a balanced load; a line mesh whose tooth ratio differs from
  its radius ratio leaves a small remainder, reported as ``unbalanced_load``). The periodic system
  is projected on the mass-normalised elastic modes of ``(<K> + B^T <k> B, M)`` on the free
  coordinates (the LTI modes of eq. 45; for the nonlinear model with the contact springs engaged),
  optionally truncated to the lowest ``modes`` (:mod:`solvers.hb.reduction`'s Galerkin
  projection; the contact springs keep their form with rows ``B Phi``).
* **LTV** (linear periodic): :func:`ltv_sweep` -- one structured harmonic-balance solve per speed
  (:func:`solvers.hb.sweep_ltv`, GMRES preconditioned by one pencil decomposition), a harmonic
  count check at every point (top-harmonic energy of the DTE and the change when ``H`` is raised,
  from a second sweep in lockstep) and the Floquet multipliers of the homogeneous system at every
  speed (Hill's method, :func:`solvers.floquet.hill`, on the lowest ``stability_modes`` elastic
  modes with ``stability_harmonics`` harmonics, or their monodromy matrix).
* **NLTV** (contact loss and back-side contact, :class:`~solvers.nonlinear.DeadZoneSprings`):
  :func:`nltv_branch` -- pseudo-arclength continuation in speed (:mod:`solvers.continuation`,
  :class:`~solvers.continuation.HBProblem`), adaptive step, folds passed and located, Hill
  stability and bifurcations (:func:`solvers.floquet.classify_crossing`); a generator that
  resumes from a saved :class:`~solvers.continuation.ContinuationState`.

Outputs per mesh (:func:`dte_metrics`): mean, RMS of the alternating part, peak-to-peak and
the amplitudes of the mesh orders (base harmonic ``order x N_m`` for a mesh with ``N_m`` cycles
per base period) of the DTE output ``"dte:<mesh>"`` (the relative displacement along the mesh
normal at the pitch point). The sweeps: :mod:`gearsim.analyses.hb_sweep.solve`; the result:
:mod:`gearsim.analyses.hb_sweep.output`; checkpoints: :mod:`gearsim.analyses.hb_sweep.store`; the
public driver: :func:`gearsim.analyses.hb_sweep.hb_sweep` (:mod:`gearsim.analyses.hb_sweep.run`).
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from gearsim.case.limits import as_count
from gearsim.case.units import clip
from gearsim.errors import CaseError
from solvers.continuation import HBProblem, omega_sweep
from solvers.errors import SolverError
from solvers.hb import hb_residual
from solvers.nonlinear import DeadZoneSprings
from solvers.periodic import PeriodicSystem
from gearsim.assembly.supports import balance_output_torque, check_load_is_held
from solvers.reduction import RIGID_TOL, MeanModes, check_rigid, mean_modes
from solvers.reduction import project as _project

STABILITY = ("hill", "monodromy", "none")
CONTACT_DAMPING = ("linear", "contact")
ENERGY_TOL, CHANGE_TOL = 1e-8, 1e-4      # as solvers.hb.check_harmonics
NLTV_MAX_MODES = 12                      # dense HB Jacobian and Hill: default truncation (NLTV)
DS_MAX = 0.1                             # largest continuation step (scaled arclength)
STAB_TOL = 1e-6                          # |mu| < 1 + STAB_TOL: stable (undamped modes sit on 1)


# ----------------------------------------------------------------------------- settings
@dataclass(frozen=True)
class SweepSettings:
    """What a speed sweep computes (every field is part of the sweep's definition).

    Parameters
    ----------
    harmonics : int
        Harmonics ``H`` of the base frequency in the harmonic balance.
    modes : int, optional
        Elastic modes kept (default all; NLTV: at most 12).
    nonlinear : bool
        NLTV: mesh contact springs with contact loss and backlash.
    torque : float, optional
        Input torque [N m] (default the case's ``[operating] torque``). The modal damping is the
        case's ``[damping] modal_ratio`` (:func:`gearsim.analyses.hb_sweep.hb_sweep` sets it
        through ``model.with_damping``).
    samples : int
        Samples per cycle of the fastest mesh (``build_periodic_system``).
    slices, cells_per_pitch : int, optional
        Mesh slices per contact line and contact cells per base pitch (NLTV).
    stability : {"monodromy", "hill", "none"}, optional
        Floquet multipliers at every point: the monodromy matrix of the stability model
        (sixth-order Magnus; LTV only) or Hill's method. Default (None): ``"monodromy"`` for
        the LTV sweep, ``"hill"`` for the NLTV branch (Hill's method on the HB Jacobian of the
        orbit).
    stability_modes, stability_harmonics : int
        LTV stability model: lowest elastic modes, and the harmonics of Hill's method
        (``stability="hill"``).
    check_raise : int, optional
        Harmonics added for the convergence check (default ``max(2, H // 2)``; 0: off; LTV).
    orders : int
        Mesh orders whose DTE amplitudes are reported.
    contact_damping : {"linear", "contact"}
        NLTV: mesh damping ``c_d k`` as a linear viscous term on the mean mesh (always acting, as
        in Kahraman & Singh 1990), or only while a cell is in contact (a force that jumps at
        contact changes; Newton then stalls at ``|R| ~ 2 zeta / n_time``).
    n_time : int, optional
        AFT samples per period (NLTV). Default :meth:`SpeedModel.aft_samples`: a power of two
        of at least ``8 H`` and 16 per sample of the contact springs (their stiffness and
        separation are piecewise linear between the ``n_tau`` samples; on the spur pair of the
        tests 128 AFT samples for 32 spring samples put the DTE 1.3 % off, 512 within 0.05 %).
    tol : float
        Continuation corrector tolerance (relative residual, NLTV).
    """

    harmonics: int = 20
    modes: Optional[int] = None
    nonlinear: bool = False
    torque: Optional[float] = None
    samples: int = 32
    slices: Optional[int] = None
    cells_per_pitch: int = 4
    stability: Optional[str] = None
    stability_modes: int = 12
    stability_harmonics: int = 6
    check_raise: Optional[int] = None
    orders: int = 5
    contact_damping: str = "linear"
    n_time: Optional[int] = None
    tol: float = 1e-8

    def __post_init__(self):
        if self.stability is None:       # the default of the model kind (frozen: set once)
            object.__setattr__(self, "stability", "hill" if self.nonlinear else "monodromy")

    def validate(self) -> None:
        """Raise :class:`CaseError` with one line per bad field (value and what is allowed)."""
        bad = []

        def need(name, value, ok, allowed):
            if not ok:
                bad.append(f"{name} = {clip(value)}: {allowed}")
        for name, lo, optional in (("harmonics", 1, False), ("modes", 1, True),
                                   ("samples", 4, False), ("stability_modes", 1, False),
                                   ("stability_harmonics", 1, False), ("orders", 1, False),
                                   ("slices", 1, True), ("n_time", 4, True),
                                   ("check_raise", 0, True)):
            try:
                as_count(getattr(self, name), name, lo, optional=optional)
            except CaseError as exc:
                bad.extend(exc.problems)
        need("stability", self.stability, self.stability in STABILITY,
             f"allowed {', '.join(STABILITY)}")
        need("stability", self.stability, not (self.nonlinear and self.stability == "monodromy"),
             "the nonlinear sweep uses hill or none")
        need("contact_damping", self.contact_damping, self.contact_damping in CONTACT_DAMPING,
             f"allowed {', '.join(CONTACT_DAMPING)}")
        need("tol", self.tol, 0 < self.tol < 1e-2, "a relative residual in (0, 0.01)")
        if self.torque is not None and not math.isfinite(self.torque):
            bad.append(f"torque = {self.torque!r}: must be finite")
        if bad:
            raise CaseError(bad)

    @property
    def raised_harmonics(self) -> int:
        """``H`` of the convergence comparison (0 when the check is off)."""
        r = max(2, self.harmonics // 2) if self.check_raise is None else int(self.check_raise)
        return self.harmonics + r if r > 0 else 0

    def to_json(self) -> str:
        """Canonical JSON of the settings."""
        return json.dumps(dataclasses.asdict(self), sort_keys=True)


def _is_int(v) -> bool:
    return isinstance(v, (int, np.integer)) and not isinstance(v, bool)


# ----------------------------------------------------------------------------- the model
@dataclass
class SpeedModel:
    """The periodic gear model in elastic modal coordinates, built once for a speed sweep.

    Attributes
    ----------
    system : PeriodicSystem
        Reduced system (``q``: elastic modal coordinates, ascending frequency); its ``omega`` is
        a placeholder, set per speed.
    Phi : (n_dof, m) array
        ``x = Phi q`` (zero on rigidly held coordinates).
    base_period : float
        Base period in input revolutions (``omega = speed / base_period``).
    meshes : list of str
    mesh_harmonics : dict
        Mesh cycles per base period.
    natural_frequencies_hz : (m,) array
        Of the kept modes.
    n_rigid : int
        Rigid-body modes removed.
    n_elastic : int
        Elastic modes of the full model.
    unbalanced_load : float
        Net work of the load on each rigid mode over its gross work, ``|R^T F| / (|F|^T |R|)``,
        largest over the samples (0 for a balanced load).
    case : Case
    settings : SweepSettings
    """

    system: PeriodicSystem
    Phi: np.ndarray
    base_period: float
    meshes: list
    mesh_harmonics: dict
    natural_frequencies_hz: np.ndarray
    n_rigid: int
    n_elastic: int
    unbalanced_load: float
    case: object
    settings: SweepSettings
    info: dict = field(default_factory=dict)
    G_frame: Optional[np.ndarray] = None
    M_frame: Optional[np.ndarray] = None

    @property
    def frame_terms(self) -> bool:
        """Whether the carrier-frame (Coriolis, centripetal) terms enter per speed."""
        return self.G_frame is not None

    def omega(self, speed) -> np.ndarray:
        """Base angular frequency [rad/s] at input speed(s) [rad/s]."""
        return np.asarray(speed, dtype=float) / self.base_period

    def speed(self, omega) -> np.ndarray:
        """Input speed [rad/s] at base frequency(ies) [rad/s]."""
        return np.asarray(omega, dtype=float) * self.base_period

    def mesh_frequency_hz(self, speed) -> np.ndarray:
        """(..., n_mesh) mesh frequencies [Hz] at input speed(s) [rad/s]."""
        w = self.omega(speed)[..., None] / (2 * math.pi)
        return w * np.array([self.mesh_harmonics.get(m, 0) for m in self.meshes], float)

    def aft_samples(self) -> int:
        """AFT samples per period of the NLTV harmonic balance (see :class:`SweepSettings`)."""
        s = self.settings
        if s.n_time is not None:
            return int(s.n_time)
        nl = self.system.nonlinear
        n_tau = nl.k_samples.shape[0] if nl is not None else 1
        return int(2 ** math.ceil(math.log2(max(8 * s.harmonics, 16 * n_tau, 32))))

    def at(self, speed: float) -> PeriodicSystem:
        """The reduced system at an input speed ``w`` [rad/s]: with the carrier-frame terms
        (planetary sets, :func:`gearsim.assembly.lti.carrier_frame_matrices`) ``C + w G_frame``
        and ``K(tau) - w^2 M_frame``, both projected on the same modes as ``C`` and ``K``."""
        return self.at_omega(float(self.omega(speed)))

    def at_omega(self, omega: float) -> PeriodicSystem:
        """:meth:`at` by base angular frequency [rad/s] (the ``system_at`` of
        :func:`solvers.hb.sweep_ltv`)."""
        if self.G_frame is None:
            return dataclasses.replace(self.system, omega=float(omega))
        w = float(self.speed(omega))
        return dataclasses.replace(self.system, omega=float(omega),
                                   C=self.system.C + w * self.G_frame,
                                   K_samples=self.system.K_samples - w * w * self.M_frame[None])

    @property
    def dte_rows(self) -> np.ndarray:
        """(n_mesh, m) DTE output rows in the reduced coordinates."""
        return np.concatenate([self.system.outputs[f"dte:{m}"] for m in self.meshes], axis=0)

    def order_index(self) -> np.ndarray:
        """(n_mesh, orders) base-harmonic index of each mesh order (-1 beyond ``H``)."""
        H, K = self.settings.harmonics, self.settings.orders
        out = -np.ones((len(self.meshes), K), dtype=np.int64)
        for i, m in enumerate(self.meshes):
            N = self.mesh_harmonics.get(m, 0)
            for k in range(K):
                if 0 < (k + 1) * N <= H:
                    out[i, k] = (k + 1) * N
        return out


def continuation_problem(sm: SpeedModel, basis, residual_scale: float) -> HBProblem:
    """The NLTV continuation's problem in the base frequency ``omega``
    (:class:`solvers.continuation.HBProblem`): the reduced system with its frequency replaced,
    or, with the carrier-frame terms, :class:`FrameTermsHBProblem`."""
    if not sm.frame_terms:
        return HBProblem(omega_sweep(sm.system), basis, residual_scale=residual_scale)
    return FrameTermsHBProblem(sm, basis, residual_scale)


class FrameTermsHBProblem(HBProblem):
    """Harmonic balance of :meth:`SpeedModel.at_omega` (the carrier-frame terms at the speed
    of ``omega``) as a continuation problem, with ``dR/d omega`` exact.

    ``R(z, omega)`` depends on ``omega`` through the harmonic operator (analytic in
    :func:`solvers.hb.hb_residual`, ``d_omega``) and through ``C + w G_frame`` and
    ``K - w^2 M_frame`` (``w`` = :meth:`SpeedModel.speed` of ``omega``, proportional to it). At
    fixed ``z`` and operator frequency that second part is a quadratic polynomial in ``omega``,
    so the central difference with step ``omega``, ``(R(2 omega) - R(0)) / (2 omega)`` at the
    operator frequency ``omega``, is its derivative exactly; the nonlinear forces and the load,
    the same in both, cancel, so the difference is the residual of the linear system ``M = 0``,
    ``C = 2 w G_frame``, ``K = -4 w^2 M_frame``, no load (one cheap linear evaluation, no AFT).
    Hill's stability (:meth:`stability`) is that of the system at the speed, the frame terms
    in."""

    def __init__(self, sm: SpeedModel, basis, residual_scale: float):
        super().__init__(sm.at_omega, basis, residual_scale=residual_scale)
        self.analytic = True      # d/d omega of the operator at the fixed system, + below
        self.sm = sm

    def __call__(self, z: np.ndarray, p: float, jac: bool = True):
        r, J, rp = super().__call__(z, p, jac)
        if jac and p != 0.0:
            p = float(p)
            w = float(self.sm.speed(p))
            n = self.sm.system.n
            diff = PeriodicSystem(np.zeros((n, n)), 2.0 * w * self.sm.G_frame,
                                  (-4.0 * w * w * self.sm.M_frame)[None], np.zeros((1, n)), p)
            r_d = hb_residual(diff, self.basis, z, jacobian=False)[0]
            rp = rp + r_d / (2.0 * p) / self.residual_scale
        return r, J, rp


def build_speed_model(case, settings: SweepSettings = SweepSettings()) -> SpeedModel:
    """Build the periodic model of ``case`` once and project it on its elastic modes.

    Raises
    ------
    CaseError
        For bad settings, a case without a periodic mesh, a model without damping, or more
        ``modes`` than elastic modes.
    """
    from gearsim.assembly.lti import build_lti_model
    from gearsim.assembly.periodic import build_periodic_system

    settings.validate()
    model = build_lti_model(case)
    system = build_periodic_system(model, speed=1.0, torque=settings.torque, frame_terms=False,
                                   samples=settings.samples, nonlinear=settings.nonlinear,
                                   slices=settings.slices, cells_per_pitch=settings.cells_per_pitch)
    info = system.info
    base_period = float(info["base_period_revolutions"])
    harm = dict(info["mesh_harmonics"])
    meshes = [m.name for m in case.meshes]
    if not harm:
        raise CaseError("the case's meshes have no tooth counts, so nothing varies with the mesh "
                        "cycle: give meshes[].teeth (line meshes) or gears[].teeth for a speed sweep")
    nl = system.nonlinear
    if settings.nonlinear and settings.contact_damping == "linear" and np.any(nl.c_samples):
        Cm = nl.B.T @ (nl.c_samples.mean(axis=0)[:, None] * nl.B)
        system = dataclasses.replace(system, C=system.C + Cm, nonlinear=DeadZoneSprings(
            nl.B, nl.k_samples, nl.e_samples, nl.backlash, None))
        nl = system.nonlinear
    if not np.any(system.C) and not (nl is not None and np.any(nl.c_samples)):
        raise CaseError("the model has no damping ([damping] modal_ratio, meshes[].damping_ratio "
                        "and damping_proportional are all 0): its steady response is unbounded at "
                        "every resonance; give a modal damping ratio (damping=0.02, or "
                        "[damping] modal_ratio in the case)")
    reduced, Phi, modes, n_rigid, n_elastic, unbalanced, m = elastic_reduction(
        system, model, settings, info)
    w_n = modes.omega[:m]
    Cd = np.diag(reduced.C).copy()
    if reduced.nonlinear is not None:
        Br = reduced.nonlinear.B
        Cd += np.einsum("ci,c,ci->i", Br, reduced.nonlinear.c_samples.mean(axis=0), Br)
    undamped = int(np.sum(Cd <= 1e-9 * 2 * w_n))
    info = {k: v for k, v in info.items() if k not in ("psi", "theta")}
    info["base_period_revolutions"] = str(info["base_period_revolutions"])
    info["undamped_modes"] = undamped
    Gf = Mf = None
    if model.G_frame is not None:
        # carrier-frame terms per speed (w G_frame, -w^2 M_frame), Galerkin-projected on the
        # modes of the mean model at rest (the rigid rotation is in their null space); the
        # NLTV continuation takes their d/d omega exactly (FrameTermsHBProblem)
        Gf, Mf = Phi.T @ model.G_frame @ Phi, Phi.T @ model.M_frame @ Phi
        Gf, Mf = 0.5 * (Gf - Gf.T), 0.5 * (Mf + Mf.T)
        info["carrier_frame_terms"] = "per speed"
    return SpeedModel(reduced, Phi, base_period, meshes, harm,
                      modes.frequencies_hz[:m], n_rigid, n_elastic, unbalanced,
                      case, settings, info, Gf, Mf)


def elastic_reduction(system: PeriodicSystem, model, settings: SweepSettings, info: dict):
    """Remove the rigid-body modes of the (engaged) mean stiffness and project ``system`` on its
    lowest ``settings.modes`` elastic modes (module docstring, "Coordinates"): returns
    ``(reduced, Phi, modes, n_rigid, n_elastic, unbalanced_load, m)``. Shared by the periodic
    speed model and the quasi-periodic one (whose torus samples come flattened,
    :func:`gearsim.assembly.quasi_periodic.flat_view`)."""
    modes = mean_modes(system, model.free_dofs)
    n_rigid = modes.n_rigid
    n_elastic = modes.n_elastic
    m = settings.modes
    if m is None:
        m = n_elastic if not settings.nonlinear else min(n_elastic, NLTV_MAX_MODES)
    if m > n_elastic:
        raise CaseError(f"modes = {m}: the model has {n_elastic} elastic modes "
                        f"({n_rigid} rigid-body mode(s) removed); allowed 1..{n_elastic}")
    R = modes.rigid
    unbalanced = 0.0
    if n_rigid:
        _check_decoupled(system, R, modes=modes)
        work = np.abs(system.F_samples @ R)                    # (n_tau, n_rigid) net
        gross = np.abs(system.F_samples) @ np.abs(R)            # sum of |F_i R_i|
        unbalanced = float(np.max(np.divide(work, gross, out=np.zeros_like(work),
                                            where=gross > 0)))
        kin_in, kin_out = info.get("input_gear"), info.get("output_gear")
        if kin_out is not None and kin_out != kin_in:
            Fb = balance_output_torque(system.F_samples, R, int(model.offsets[kin_out]) + 5)
            check_load_is_held(system.M, Fb, R, modes.shapes, modes.omega, system.dof_names,
                               "the speed sweep's model")
    Phi = modes.shapes[:, :m]
    reduced = project(system, Phi)
    return reduced, Phi, modes, n_rigid, n_elastic, unbalanced, m


def _check_decoupled(system: PeriodicSystem, R: np.ndarray, tol: float = RIGID_TOL, *,
                     modes: MeanModes | None = None) -> None:
    """The rigid modes ``R`` must be a null space of every stiffness sample, of ``C`` and of the
    contact rows (true for positive semi-definite samples with a singular mean): the one test of
    :func:`solvers.reduction.check_rigid` (``modes``: the mean modes ``R`` came from)."""
    if modes is None:
        modes = mean_modes(system)
    modes = MeanModes(modes.omega, modes.shapes, R, modes.lam_max)
    try:
        check_rigid(system, modes, tol)
    except SolverError as exc:
        raise SolverError(f"speed sweep: {exc}") from None


def project(system: PeriodicSystem, Phi: np.ndarray) -> PeriodicSystem:
    """Galerkin projection ``x = Phi q`` of a periodic system on mass-normalised modes
    (:func:`solvers.reduction.project`): ``M = I``, ``Phi^T C Phi``, ``Phi^T K(tau) Phi``,
    ``Phi^T F``, output rows ``B Phi``, contact rows ``B Phi``."""
    nl = system.nonlinear
    if nl is not None and not isinstance(nl, DeadZoneSprings):
        raise TypeError("project: only DeadZoneSprings nonlinear forces are supported")
    return _project(system, Phi, mass_normalised=True)


def restrict(system: PeriodicSystem, m: int) -> PeriodicSystem:
    """The first ``m`` (modal) coordinates of a linear reduced system (the stability model):
    the projection on the first ``m`` unit vectors."""
    red = _project(dataclasses.replace(system, nonlinear=None), np.eye(system.n)[:, :m],
                   mass_normalised=False)
    red.dof_names = None
    return red


# ----------------------------------------------------------------------------- DTE metrics
def dte_coefficients(sm: SpeedModel, basis, z: np.ndarray) -> np.ndarray:
    """(n_mesh, H+1) complex DTE harmonics ``Y_k`` [m], ``y = sum_k Y_k e^{i k theta}`` (two
    sided, ``k = -H..H``; only ``k >= 0`` returned)."""
    X = basis.to_complex(z)[basis.H:]              # (H+1, m)
    return (X @ sm.dte_rows.T).T


def dte_metrics(sm: SpeedModel, basis, z: np.ndarray, n_eval: Optional[int] = None) -> dict:
    """Mean, alternating RMS, peak-to-peak and mesh-order amplitudes of every mesh's DTE [m].

    The RMS is ``sqrt(sum_{k>=1} 2 |Y_k|^2)`` (mean removed); the peak-to-peak is taken on
    ``n_eval`` phases (default ``max(256, 8 H)``); the amplitude of mesh order ``j`` of a mesh
    with ``N`` cycles per base period is ``2 |Y_{j N}|`` (NaN beyond ``H``). ``top_fraction`` is
    the energy share of the top ``max(1, H // 5)`` harmonics (:func:`top_energy_fraction`).
    """
    from solvers.hb import HarmonicBasis, top_energy_fraction

    Y = dte_coefficients(sm, basis, z)
    H = basis.H
    n_eval = n_eval or max(256, 8 * H)
    theta = 2 * np.pi * np.arange(n_eval) / n_eval
    k = np.arange(H + 1)
    w = np.where(k == 0, 1.0, 2.0)
    y = (np.exp(1j * np.outer(theta, k)) * w[None, :]) @ Y.T        # (n_eval, n_mesh)
    y = y.real
    idx = sm.order_index()
    amp = np.where(idx >= 0, 2 * np.abs(np.take_along_axis(Y, np.maximum(idx, 0), axis=1)),
                   np.nan)
    zb = _dte_real(Y)
    frac = top_energy_fraction(zb, HarmonicBasis(Y.shape[0], H))
    return {"mean": Y[:, 0].real.copy(), "rms": np.sqrt(2 * np.sum(np.abs(Y[:, 1:]) ** 2, axis=1)),
            "ptp": np.ptp(y, axis=0), "orders": amp, "coefficients": Y, "top_fraction": frac}


def _dte_real(Y: np.ndarray) -> np.ndarray:
    """(n_mesh, H+1) complex harmonics -> the real HB layout ``[a0, a1, b1, ...]`` (n = n_mesh)."""
    H = Y.shape[1] - 1
    out = np.empty((2 * H + 1, Y.shape[0]))
    out[0] = Y[:, 0].real
    out[1::2] = 2 * Y[:, 1:].T.real
    out[2::2] = -2 * Y[:, 1:].T.imag
    return out.reshape(-1)


def dte_change(Y1: np.ndarray, Y2: np.ndarray) -> float:
    """Max over one period of ``|y_1 - y_2|`` over the peak-to-peak of ``y_2``, worst mesh
    (:func:`solvers.hb.convergence.response_change` on the DTE harmonics)."""
    from solvers.hb import HarmonicBasis
    from solvers.hb.convergence import response_change

    b1, b2 = HarmonicBasis(Y1.shape[0], Y1.shape[1] - 1), HarmonicBasis(Y2.shape[0], Y2.shape[1] - 1)
    return float(response_change(_dte_real(Y1), b1, _dte_real(Y2), b2))


def where(sm: SpeedModel, omega: float) -> str:
    """``"<rpm> rpm (mesh frequency <Hz>)"`` at base frequency ``omega``, for messages."""
    rpm = float(sm.speed(omega)) * 60 / (2 * math.pi)
    fm = ", ".join(f"{f:.6g} Hz" for f in np.atleast_1d(sm.mesh_frequency_hz(sm.speed(omega)))
                   if f > 0)
    return f"{rpm:.6g} rpm (mesh frequency {fm})"

