"""The gear model prepared for time integration and harmonic balance: the periodic system of
:func:`gearsim.assembly.periodic.build_periodic_system` on its elastic modal coordinates, with the
mesh forces of every mesh (Vinayak & Singh 1998, eqs. 12, 17, 23, 35).

Why a reduction. A drive line that is free to turn (``torsion = "free"``) has a rigid-body
rotation ``u0``: ``K(tau) u0 = 0`` for every ``tau`` (each slice row has ``g_q u0 = 0``), so the
mean stiffness is singular and there is no static state to start from. The equations are written
on the mass-normalised modes ``Phi`` of the mean (linearised) system, ``x = u0 q0 + Phi q``,
``Phi^T M u0 = 0``: because ``K u0 = C u0 = 0`` the rigid coordinate decouples exactly,
``u0^T M u0 q0'' = u0^T F``, and the elastic equations are

.. math:: \\ddot q + \\Phi^T C \\Phi\\, \\dot q + \\Phi^T K(\\tau) \\Phi\\, q = \\Phi^T F(\\tau)

(``M`` becomes the identity). Every output of interest (DTE, mesh and bearing forces) has
``B u0 = 0``. The load of a steady operating point must not turn the train: the output gear's
balancing torque of ``build_periodic_system`` follows the tooth ratio, the mesh geometry may
follow another moment-arm ratio (assembly III: 50/44 teeth on blanks of radius ratio 0.895), so
by default (``balance=True``) the output torque is set to the value that balances the input
torque through the mesh geometry (``u0^T F = 0``; the change is reported). Any remaining
imbalance acts as the d'Alembert load of the rigid acceleration (inertia relief: ``Phi^T F``).

Damping: the reduced damping is the projection of the periodic system's ``C`` -- the mesh
damping ``c_d K_m`` of eq. 35 plus the modal damping of ``[damping] modal_ratio`` ζ, which
:func:`build_periodic_system` defines on the modes of the mean periodic stiffness, the very
modes used here, so it is ``2 zeta omega_k`` on the diagonal of the reduced equations. The
reduction adds no damping of its own (give the ratio through the case: ``model.with_damping``; it is not added
to it). ``max_frequency`` keeps only the modes below it (Ritz truncation; the quasi-static
error of the dropped flexibility is reported as ``truncation_error``). The projection, the
rigid-body tolerance and the truncation estimate are :mod:`solvers.reduction`'s.

Mesh forces. The force of mesh ``m`` along its normal is ``W_m = sum_q w_q (g_q x - e_q)``
(eq. 12) plus the viscous part ``c_d <sum_q w_q g_q> v`` of eq. 35; per sample of the base
period it is ``a_k x - b_k`` with ``a_k = sum_q w_q g_q``, ``b_k = sum_q w_q e_q`` from the same
slices as ``K_m`` and ``F_e`` (evaluated between samples by the trigonometric interpolation the
integrators use for ``K``). With ``nonlinear=True`` it is the sum of the mesh's contact springs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from gearsim.case.spec import Case
from gearsim.assembly.supports import balance_output_torque, check_load_is_held
from gearsim.errors import CaseError
from gearsim.elements.mesh.excitation import MeshExcitation
from gearsim.assembly.periodic import LTV, _averaged_slices, build_periodic_system, train_kinematics
from gearsim.elements.mesh.time_varying import TimeVaryingMesh, slice_rows
from solvers.dead_zone import branch_deflection_array, contact_branch_array
from solvers.fourier import linear_interpolate, trig_interpolate
from solvers.periodic import PeriodicSystem
from solvers.reduction import check_rigid, mean_modes, reduce, truncation_error

@dataclass
class GearSystem:
    """The gear model on its elastic modes, ready for the solvers (see the module docstring).

    Attributes
    ----------
    system : PeriodicSystem
        Reduced equations (``M = I``) with the outputs ``dte:<mesh>``, ``mesh_force:<mesh>``
        (mean row) and ``bearing_force:<shaft>`` in modal coordinates.
    full : PeriodicSystem
        The physical system of :func:`build_periodic_system` (load rebalanced if asked).
    Phi : (n, n_r) array
        Elastic mode shapes (mass-normalised), ``x = Phi q``.
    frequencies_hz : (n_r,) array
        Their frequencies in the mean system.
    n_rigid : int
        Rigid-body modes removed.
    speed, torque : float
        Input speed [rad/s] and torque [N m].
    output_torque : float or None
        Balancing torque on the output gear [N m] after rebalancing (about +z).
    output_torque_nominal : float or None
        The tooth-ratio value of :func:`build_periodic_system`.
    unbalanced_load : float
        ``|u0^T F| / |F|`` left after balancing (inertia relief).
    truncation_error, truncation_error_fluctuation : float
        Quasi-static effect of dropping the modes above ``max_frequency`` on the DTE of the
        first mesh: relative change of its mean, and the largest change over the samples
        relative to its peak-to-peak (linear systems; 0 when nothing is dropped).
    meshes : list of str
    mesh_harmonics : dict
        Mesh cycles per base period.
    mesh_rows : dict
        ``name -> (a, b, c)``: force rows ``(n_tau, n_r)``, offsets ``(n_tau,)`` and the viscous
        row ``(n_r,)`` (linear meshes).
    mesh_springs : dict
        ``name -> spring indices`` of the reduced :class:`DeadZoneSprings` (nonlinear).
    """

    model: object
    system: PeriodicSystem
    full: PeriodicSystem
    Phi: np.ndarray
    frequencies_hz: np.ndarray
    n_rigid: int
    speed: float
    torque: float
    nonlinear: bool
    meshes: list
    mesh_harmonics: dict
    mesh_rows: dict = field(default_factory=dict)
    mesh_springs: dict = field(default_factory=dict)
    output_torque: float | None = None
    output_torque_nominal: float | None = None
    unbalanced_load: float = 0.0
    truncation_error: float = 0.0
    truncation_error_fluctuation: float = 0.0
    damping: float = 0.0
    info: dict = field(default_factory=dict)

    @property
    def base_period_revolutions(self) -> float:
        """Base period in input revolutions."""
        return float(self.full.info["base_period_revolutions"])

    def base_omega(self, speed: float) -> float:
        """Base angular frequency [rad/s] at input speed ``speed`` [rad/s]."""
        return speed / self.base_period_revolutions

    def at_speed(self, speed: float) -> PeriodicSystem:
        """The reduced system with the base frequency of input speed ``speed`` [rad/s] (the
        coefficients do not depend on the speed)."""
        s = self.system
        return PeriodicSystem(s.M, s.C, s.K_samples, s.F_samples, self.base_omega(speed),
                              s.nonlinear, dict(s.outputs), s.dof_names)

    def mesh_force(self, name: str, tau, q, v) -> np.ndarray:
        """Force of mesh ``name`` along its normal [N] at phases ``tau`` (m,) for modal states
        ``q``, ``v`` (m, n_r): eq. 12 with the viscous part of eq. 35 (see module docstring)."""
        tau = np.atleast_1d(tau)
        q, v = np.atleast_2d(q), np.atleast_2d(v)
        if self.nonlinear:
            s = self.system.nonlinear
            j = self.mesh_springs[name]
            B = s.B[j]
            d = q @ B.T - linear_interpolate(s.e_samples[:, j], tau)
            k = linear_interpolate(s.k_samples[:, j], tau)
            c = linear_interpolate(s.c_samples[:, j], tau)
            b = s.backlash[j][None, :]
            branch = contact_branch_array(d, b)
            h = branch_deflection_array(d, b, branch)
            return np.sum(k * h + np.where(branch != 0, c * (v @ B.T), 0.0), axis=1)
        a, b, c = self.mesh_rows[name]
        return np.einsum("ij,ij->i", trig_interpolate(a, tau), q) - trig_interpolate(b, tau) + v @ c

    def contact_state(self, name: str, tau, q) -> np.ndarray:
        """(m, n_springs) branch of each contact spring of mesh ``name`` (+1 front contact, 0
        open, -1 back contact); nonlinear systems only."""
        s = self.system.nonlinear
        j = self.mesh_springs[name]
        d = np.atleast_2d(q) @ s.B[j].T - linear_interpolate(s.e_samples[:, j], np.atleast_1d(tau))
        return contact_branch_array(d, s.backlash[j][None, :])

    def quasi_static(self, tau=None) -> np.ndarray:
        """(m, n_r) static solution ``K(tau)^-1 F(tau)`` at phases ``tau`` (default the sample
        phases ``2 pi k / n_tau``) with the interpolated ``K``, ``F`` the integrators use (equal
        to the samples for an odd ``n_tau``; an even grid drops its Nyquist term): the
        quasi-static limit of the steady state (linear systems)."""
        s = self.system
        n_tau = s.K_samples.shape[0]
        tau = 2 * np.pi * np.arange(n_tau) / n_tau if tau is None else tau
        K, F = trig_interpolate(s.K_samples, tau), trig_interpolate(s.F_samples, tau)
        return np.array([np.linalg.solve(k, f) for k, f in zip(K, F)])


def _mesh_rows(model, full, include, subsamples, slices, rule):
    """Per mesh ``(a, b)`` of the module docstring in physical coordinates, with the slices,
    phasing and switches of :func:`build_periodic_system` (same samples)."""
    case, info = model.case, full.info
    inc = set(include)
    meshes = [TimeVaryingMesh(case, m, model.centres, slices, rule) for m in case.meshes]
    kin = train_kinematics(case, meshes, info["input_gear"], info["output_gear"])
    psi = info["psi"]
    n_tau, n = psi.size, model.n_dof
    dpsi = 2.0 * math.pi * float(info["base_period_revolutions"]) / n_tau
    rot_abs = kin.gear_rotation(psi)
    rates = np.array([float(r) for r in kin.rates])
    body = model.orientations[None, :] + (psi[:, None] * rates[None, :] if "rotation" in inc
                                          else np.zeros((n_tau, 1)))
    out = {}
    for mi, tvm in enumerate(meshes):
        i, j = tvm.gears
        dofs = np.concatenate([model.gear_dofs(i), model.gear_dofs(j)])
        th = info["theta"][tvm.name]
        sv, te = "stiffness_variation" in inc, "transmission_error" in inc
        sl = tvm.slices(th, abs(kin.mesh_rates[mi]) * dpsi, subsamples) if (sv or te) else None
        stiff = sl if sv else _averaged_slices(tvm, th)
        G = slice_rows(tvm, stiff, model.centres, model.bodies,
                       (body[stiff.sample, i], body[stiff.sample, j]))
        a = np.zeros((n_tau, n))
        blk = np.zeros((n_tau, dofs.size))
        np.add.at(blk, stiff.sample, stiff.weights[:, None] * G)
        a[:, dofs] = blk
        b = np.zeros(n_tau)
        ex = MeshExcitation(tvm)
        if te and ex.active:
            e = ex.separation(sl, (rot_abs[sl.sample, i], rot_abs[sl.sample, j]))
            np.add.at(b, sl.sample, sl.weights * e)
        out[tvm.name] = (a, b, model.contacts[mi].damping_proportional)
    return out


def _mesh_spring_index(model, springs):
    """Spring rows of each mesh: the rows acting on exactly that mesh's two gears."""
    out = {}
    for mi, c in enumerate(model.case.meshes):
        i, j = model.contacts[mi].gears
        on = np.zeros(springs.B.shape[0], bool)
        others = np.ones(model.n_dof, bool)
        others[model.gear_dofs(i)] = others[model.gear_dofs(j)] = False
        for r in range(springs.B.shape[0]):
            row = springs.B[r]
            on[r] = (np.any(row[model.gear_dofs(i)] != 0) and np.any(row[model.gear_dofs(j)] != 0)
                     and not np.any(row[others] != 0))
        out[c.name] = np.flatnonzero(on)
    return out


def gear_system(case_or_model, speed: float | None = None, torque: float | None = None, *,
                nonlinear: bool = False, rotation_terms: bool = False, samples: int = 32,
                subsamples: int = 1, slices: int | None = None,
                max_frequency: float | None = None, balance: bool = True,
                rule: str = "midpoint") -> GearSystem:
    """Build the reduced periodic gear system (module docstring).

    Parameters
    ----------
    case_or_model : Case or LTIModel
    speed, torque : float, optional
        Input speed [rad/s] and torque [N m] (defaults ``[operating]``).
    nonlinear : bool
        Contact springs with backlash (NLTV, ``build_periodic_system(nonlinear=True)``).
    rotation_terms : bool
        Include ``"rotation"`` (rotating flexible bodies, pseudo-forces of eq. 16).
    samples, subsamples, slices, rule
        As :func:`build_periodic_system`.
    max_frequency : float, optional
        Keep only elastic modes below this frequency [Hz].
    balance : bool
        Rebalance the output torque against the mesh geometry.

    Raises
    ------
    CaseError
        Bad options (and whatever :func:`build_periodic_system` refuses).
    SolverError
        A rigid-body motion that the time-varying model does not keep free.
    """
    from gearsim.assembly.lti import build_lti_model
    model = build_lti_model(case_or_model) if isinstance(case_or_model, Case) else case_or_model
    if max_frequency is not None and not (math.isfinite(max_frequency) and max_frequency > 0):
        raise CaseError(f"max_frequency = {max_frequency!r}: a positive frequency [Hz]")
    include = tuple(LTV) + (("rotation",) if rotation_terms else ())
    full = build_periodic_system(model, speed, torque, samples=samples, subsamples=subsamples,
                                 include=include, nonlinear=nonlinear, slices=slices, rule=rule)
    zeta = float(model.case.modal_damping_ratio or 0.0)
    springs = full.nonlinear
    modes = mean_modes(full, model.free_dofs)
    check_rigid(full, modes)
    nr = modes.n_rigid
    U = modes.rigid
    info = full.info
    kin_in, kin_out = info["input_gear"], info["output_gear"]
    F = full.F_samples.copy()
    out_dof = model.offsets[kin_out] + 5
    out_nom = float(F[:, out_dof].mean()) if kin_out != kin_in else None
    out_new = out_nom
    if balance and nr and kin_out != kin_in:
        F = balance_output_torque(F, U, out_dof)
        out_new = float(F[:, out_dof].mean())
        full = PeriodicSystem(full.M, full.C, full.K_samples, F, full.omega, springs,
                              dict(full.outputs), full.dof_names)
        full.info = info
    fscale = max(np.abs(F).max(), 1e-300)
    unbalanced = float(np.abs(F @ U).max() / (fscale * max(np.abs(U).max(), 1e-300))) if nr else 0.0
    if balance:
        check_load_is_held(full.M, F, U, modes.shapes, modes.omega, full.dof_names,
                           "the reduced gear system")
    try:
        reduction = reduce(full, modes=modes, max_frequency=max_frequency, check=False)
    except ValueError as exc:
        raise CaseError(str(exc)) from None
    keep = reduction.keep
    trunc = truncation_error(full, modes, keep,
                             full.outputs[f"dte:{model.case.meshes[0].name}"][0])
    red = reduction.system
    red.dof_names = [f"mode{k + 1}" for k in range(keep.size)]
    red.info = info
    Phi = reduction.Phi
    omega = modes.omega
    gs = GearSystem(model=model, system=red, full=full, Phi=Phi,
                    frequencies_hz=omega[keep] / (2 * np.pi), n_rigid=nr,
                    speed=float(full.omega * float(info["base_period_revolutions"])),
                    torque=float((model.case.operating.torque or 0.0) if torque is None
                                 else torque),
                    nonlinear=bool(nonlinear), meshes=[m.name for m in model.case.meshes],
                    mesh_harmonics=dict(info["mesh_harmonics"]), output_torque=out_new,
                    output_torque_nominal=out_nom, unbalanced_load=unbalanced,
                    truncation_error=trunc[0], truncation_error_fluctuation=trunc[1],
                    damping=zeta,
                    info={"include": include, "samples": samples, "n_tau": full.K_samples.shape[0],
                          "max_frequency": max_frequency, "n_modes": int(Phi.shape[1]),
                          "n_modes_all": int(omega.size)})
    if springs is None:
        for name, (a, b, cd) in _mesh_rows(model, full, include, subsamples, slices,
                                           rule).items():
            gs.mesh_rows[name] = (a @ Phi, b, cd * (full.outputs[f"mesh_force:{name}"][0] @ Phi))
    else:
        gs.mesh_springs = _mesh_spring_index(model, springs)
    return gs


def has_damping(gs: GearSystem) -> bool:
    """Whether any damping acts on the elastic modes (viscous matrix or contact springs)."""
    s = gs.system
    if np.abs(s.C).max() > 0:
        return True
    return s.nonlinear is not None and np.abs(s.nonlinear.c_samples).max() > 0
