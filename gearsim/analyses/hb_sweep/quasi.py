"""The multi-frequency (quasi-periodic) route of the speed sweep, and the choice of route.

When the common period of all mesh cycles and the relevant revolutions is long (a two-stage
train with ordinary tooth counts, runout or pitch errors on a gear with many teeth), the
single-frequency harmonic balance needs ``samples x`` (fastest-mesh cycles per common period)
samples and as many harmonics; instead the model is built on a torus of base phases (each mesh
cycle, each relevant gear revolution:
:func:`gearsim.assembly.quasi_periodic.build_quasi_periodic_system`), reduced on the same elastic
modes as the periodic speed model (:func:`gearsim.analyses.hb_sweep.model.elastic_reduction`
on the flattened torus samples) and solved at every speed by the multi-frequency harmonic
balance of :mod:`solvers.qphb` (:func:`solvers.qphb.solve_qp_ltv`, the sparse operator built
once). Every line ``k . omegas`` is an order of the input shaft, ``sum_j k_j r_j`` with ``r_j``
the phase's rate (mesh: ``z_p |r_p|``; revolution: ``|r_g|``), labelled ``"2×mesh1 - 1×shaft(pinion)"``
(:class:`gearsim.results.spectrum.OrderSpectrumResult`).

:func:`choose_route`: ``"single"`` or ``"multi"`` as asked; ``"auto"`` takes the multi-frequency
route when the common period needs more than :data:`MULTI_THRESHOLD` samples (or is refused by
``max_samples``), the single-frequency one otherwise. The nonlinear (contact loss) model is
single-frequency only, and so is a planetary model with its carrier-frame (Coriolis,
centripetal) terms on: the torus model does not carry them, so ``"auto"`` takes the
single-frequency route there and ``"multi"`` is refused with the reason, never run without them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from gearsim.analyses.hb_sweep.model import SweepSettings, elastic_reduction
from gearsim.errors import CaseError

ROUTES = ("auto", "single", "multi")
TRUNCATIONS = ("box", "total")
MULTI_THRESHOLD = 1024        # common-period samples above which "auto" goes multi-frequency
#                               (32 samples x 32 mesh cycles: e.g. runout on a 33-tooth pinion)
MESH_ORDER, REVOLUTION_ORDER = 8, 3


def common_period_samples(case, samples: int, include=None, lti=None):
    """``(T, top, n_tau)``: the common period in input revolutions, the fastest mesh's cycles in
    it and the samples the periodic model would need (``samples x top``), from the kinematics
    alone (:func:`gearsim.assembly.periodic.base_period`; ``lti``: the case's assembled
    :class:`~gearsim.assembly.lti.LTIModel` if already built)."""
    from gearsim.assembly.lti import build_lti_model
    from gearsim.assembly.periodic import LTV, base_period, train_kinematics
    from gearsim.elements.mesh.excitation import MeshExcitation
    from gearsim.elements.mesh.time_varying import TimeVaryingMesh

    inc = set(LTV if include is None else include)
    model = build_lti_model(case) if lti is None else lti
    meshes = [TimeVaryingMesh(case, m, model.centres) for m in case.meshes]
    kin = train_kinematics(case, meshes)
    gears = set()
    if "transmission_error" in inc:
        for t in meshes:
            for g, mod in zip(t.gears, MeshExcitation(t).mods):
                if mod.runout or any(mod.pitch_errors):
                    gears.add(g)
    if "rotation" in inc:
        gears |= {i for i, b in enumerate(model.bodies) if b.n_flex}
    T, harm = base_period(kin, meshes, gears)
    top = max(harm.values()) if harm else 1
    return T, top, int(samples) * top


def choose_route(case, route: str = "auto", *, samples: int = 32, nonlinear: bool = False,
                 threshold: int = MULTI_THRESHOLD, lti=None) -> tuple[str, str]:
    """``(route, reason)`` of a speed sweep (module docstring).

    Raises
    ------
    CaseError
        For an unknown ``route`` or the multi-frequency route with ``nonlinear=True``.
    """
    from gearsim.assembly.lti import build_lti_model

    if route not in ROUTES:
        raise CaseError(f"route = {route!r}: allowed {', '.join(ROUTES)}")
    lti = build_lti_model(case) if lti is None else lti
    if route == "multi":
        refuse_frame_terms(lti, "route = 'multi'")
    if nonlinear and route == "multi":
        raise CaseError("route = 'multi' with nonlinear = True: the multi-frequency sweep is "
                        "linear (LTV) only; use route = 'single' or 'auto'")
    T, top, n_tau = common_period_samples(case, samples, lti=lti)
    period = (f"the common period is {T} input revolution(s), {top} cycles of the fastest "
              f"mesh: {n_tau} samples at {samples} per mesh cycle")
    if route == "single":
        return "single", f"single-frequency as asked ({period})"
    if route == "multi":
        return "multi", f"multi-frequency as asked ({period})"
    if nonlinear:
        return "single", f"single-frequency: the nonlinear sweep has no multi-frequency route ({period})"
    if lti.G_frame is not None:
        return "single", (f"single-frequency: the carrier-frame terms are on, and the "
                          f"multi-frequency route does not carry them ({period})")
    if n_tau > threshold:
        return "multi", f"multi-frequency: {period}, more than {threshold}"
    return "single", f"single-frequency: {period}, within {threshold}"


def refuse_frame_terms(lti, what: str) -> None:
    """A :class:`~gearsim.errors.CaseError` for the multi-frequency route on a model whose
    carrier-frame terms are on (``lti.G_frame``): the torus model leaves them out, so its
    response would silently differ from every other analysis of the same case."""
    if lti.G_frame is not None:
        raise CaseError(f"{what}: this planetary model has its carrier-frame (Coriolis, "
                        f"centripetal) terms on, and the multi-frequency route does not carry "
                        f"them; use route = 'single' (or 'auto'), or set "
                        f"planetary[].carrier_frame_terms = false")


@dataclass
class QPSpeedModel:
    """The torus gear model in elastic modal coordinates, built once for a speed sweep.

    Attributes
    ----------
    system : QuasiPeriodicSystem
        Reduced; its ``omegas`` are the phase rates (unit input speed), set per speed.
    Phi : (n_dof, m) array
    phases : list of :class:`gearsim.assembly.quasi_periodic.BasePhase`
    rates : (d,) array
        Base frequencies over the input speed.
    meshes : list of str
    natural_frequencies_hz : (m,) array
    n_rigid, n_elastic : int
    unbalanced_load : float
    orders : (d,) int
        Harmonic orders per phase.
    truncation : str
    info : dict
    """

    system: object
    Phi: np.ndarray
    phases: list
    rates: np.ndarray
    meshes: list
    natural_frequencies_hz: np.ndarray
    n_rigid: int
    n_elastic: int
    unbalanced_load: float
    orders: np.ndarray
    truncation: str
    case: object
    info: dict = field(default_factory=dict)

    def at(self, speed: float):
        """The reduced torus system at an input speed [rad/s]."""
        return self.system.with_omegas(self.rates * float(speed))

    @property
    def dte_rows(self) -> np.ndarray:
        """(n_mesh, m) DTE rows in the reduced coordinates."""
        return np.concatenate([self.system.outputs[f"dte:{m}"] for m in self.meshes], axis=0)

    def harmonic_set(self):
        from solvers.qphb import HarmonicSet
        return HarmonicSet(len(self.phases), self.orders, self.truncation)


def phase_orders(phases, qp_orders=None) -> np.ndarray:
    """Harmonic orders per phase: ``qp_orders`` an int (all phases), a sequence (one per phase)
    or a dict ``{"mesh": P, "revolution": P}``; default mesh phases
    :data:`MESH_ORDER`, revolutions :data:`REVOLUTION_ORDER`."""
    if qp_orders is None:
        qp_orders = {}
    if isinstance(qp_orders, dict):
        P = [int(qp_orders.get(p.kind, MESH_ORDER if p.kind == "mesh" else REVOLUTION_ORDER))
             for p in phases]
    elif np.ndim(qp_orders) == 0:
        P = [int(qp_orders)] * len(phases)
    else:
        P = [int(v) for v in qp_orders]
    if len(P) != len(phases) or min(P) < 0:
        raise CaseError(f"qp_orders = {qp_orders!r}: one order >= 0 per base phase "
                        f"({', '.join(p.label for p in phases)})")
    return np.array(P, dtype=int)


def build_qp_speed_model(case, settings: SweepSettings = SweepSettings(), *, qp_orders=None,
                         truncation: str = "box", revolution_samples=None) -> QPSpeedModel:
    """Build the torus model of ``case`` once and project it on its elastic modes.

    ``settings.samples`` is the samples per mesh cycle (made odd, module docstring of
    :mod:`gearsim.assembly.quasi_periodic`).

    Raises
    ------
    CaseError
        Bad settings, a nonlinear request, an undamped model, bad ``qp_orders``/``truncation``.
    """
    from gearsim.assembly.lti import build_lti_model
    from gearsim.assembly.quasi_periodic import (build_quasi_periodic_system, flat_view,
                                                 from_flat_view)

    settings.validate()
    if settings.nonlinear:
        raise CaseError("nonlinear = True: the multi-frequency sweep is linear (LTV) only")
    if truncation not in TRUNCATIONS:
        raise CaseError(f"qp_truncation = {truncation!r}: allowed {', '.join(TRUNCATIONS)}")
    model = build_lti_model(case)
    refuse_frame_terms(model, "the multi-frequency model")
    samples = int(settings.samples) | 1
    qs = build_quasi_periodic_system(model, speed=1.0, torque=settings.torque, samples=samples,
                                     revolution_samples=revolution_samples, slices=settings.slices)
    info = dict(qs.info)
    if not np.any(qs.C):
        raise CaseError("the model has no damping ([damping] modal_ratio, meshes[].damping_ratio "
                        "and damping_proportional are all 0): its steady response is unbounded at "
                        "every resonance; give a modal damping ratio (damping=0.02, or "
                        "[damping] modal_ratio in the case)")
    flat = flat_view(qs)
    reduced, Phi, modes, n_rigid, n_elastic, unbalanced, m = elastic_reduction(
        flat, model, settings, info)
    red = from_flat_view(reduced, info["grid"], qs.omegas)
    phases = info["phases"]
    P = phase_orders(phases, qp_orders)
    return QPSpeedModel(red, Phi, phases, np.asarray(info["rates"], float),
                        [mm.name for mm in case.meshes], modes.frequencies_hz[:m], n_rigid,
                        n_elastic, unbalanced, P, truncation, case,
                        {k: v for k, v in info.items() if k != "phases"})


def qp_ltv_sweep(qsm: QPSpeedModel, speeds):
    """Yield ``(index, speed, solution)`` of the multi-frequency LTV harmonic balance at every
    speed (the sparse operator built once; :func:`solvers.qphb.solve_qp_ltv`)."""
    from solvers.qphb import QPBasis, QPOperator, solve_qp_ltv

    hs = qsm.harmonic_set()
    op = QPOperator(qsm.system, QPBasis(qsm.system.n, hs))
    for i, s in enumerate(np.asarray(speeds, dtype=float)):
        yield i, float(s), solve_qp_ltv(qsm.at(s), hs, operator=op)


def where_qp(qsm: QPSpeedModel, speed: float) -> str:
    """``"<rpm> rpm"`` for messages."""
    return f"{speed * 60 / (2 * math.pi):.6g} rpm"


def stability_system(qsm: QPSpeedModel, modes: int):
    """The homogeneous torus system on the lowest ``modes`` elastic modes of the sweep's
    reduction (the stability model; its forcing is irrelevant to the LTV stability)."""
    from solvers.quasi_periodic import QuasiPeriodicSystem
    sys_ = qsm.system
    k = max(1, min(int(modes), sys_.n))
    return QuasiPeriodicSystem(sys_.M[:k, :k], sys_.C[:k, :k], sys_.K_samples[..., :k, :k],
                               np.zeros(sys_.F_samples.shape[:-1] + (k,)), sys_.omegas)


def qp_stability(qsm: QPSpeedModel, speeds, modes: int = 12, orders: int = 2):
    """Largest real part [1/s] of the quasi-periodic Hill exponents at every speed
    (:func:`solvers.qphb.stability.qp_hill` on :func:`stability_system`, harmonic orders
    ``min(orders, sweep order)`` per base phase, the sweep's truncation).

    The LTV response's stability is that of the homogeneous torus equation, whatever the
    forcing. Limits (``docs/quasi_periodic.md``): the estimate is the spectrum of the truncated
    torus operator, a stability proof only where the flow is reducible; few orders resolve the
    principal parametric regions (``2 f_i = k . omegas``) and their first combinations, not
    narrow high-order ones.
    """
    from solvers.qphb import HarmonicSet
    from solvers.qphb.stability import qp_hill

    base = stability_system(qsm, modes)
    P = np.minimum(qsm.orders, int(orders))
    hs = HarmonicSet(len(qsm.phases), P, qsm.truncation)
    out = np.zeros(len(speeds))
    for i, s in enumerate(np.asarray(speeds, dtype=float)):
        out[i] = qp_hill(base.with_omegas(qsm.rates * s), harmonics=hs).max_real
    return out


def qp_spectrum(qsm: QPSpeedModel, speeds, attrs=None, progress=None, stability=None):
    """The multi-frequency LTV sweep as an :class:`~gearsim.results.spectrum.OrderSpectrumResult`
    of the DTE of every mesh (``attrs`` added to its dataset attributes); with ``stability =
    (modes, orders)`` also the quasi-periodic Hill estimate at every speed
    (:func:`qp_stability`)."""
    from gearsim.jobs.progress import progress_bar
    from gearsim.results.spectrum import OrderSpectrumResult

    speeds = np.atleast_1d(np.asarray(speeds, dtype=float))
    hs = qsm.harmonic_set()
    rows = qsm.dte_rows
    Y = np.zeros((speeds.size, len(qsm.meshes), len(hs)), complex)
    res = np.zeros(speeds.size)
    bar = progress_bar(speeds.size, "qp hb sweep", "point", enabled=progress)
    try:
        for i, s, sol in qp_ltv_sweep(qsm, speeds):
            Y[i] = (sol.coefficients @ rows.T).T
            res[i] = sol.residual_norm
            bar.update(1)
    finally:
        bar.close()
    a = {"route": "multi", "truncation": qsm.truncation,
         "harmonic_orders": ", ".join(f"{p.label}: {P}" for p, P in zip(qsm.phases, qsm.orders)),
         "grid": " x ".join(str(g) for g in qsm.info["grid"]),
         "max_residual": float(res.max()) if res.size else 0.0,
         "natural_frequencies_hz": ", ".join(f"{f:.6g}" for f in qsm.natural_frequencies_hz)}
    mre = None
    if stability is not None:
        modes, orders = stability
        mre = qp_stability(qsm, speeds, modes, orders)
        a["stability"] = (f"quasi-periodic Hill estimate on {min(int(modes), qsm.system.n)} modes,"
                          f" orders {', '.join(str(int(v)) for v in np.minimum(qsm.orders, orders))}")
    else:
        a["stability"] = "none (stability='hill' gives the quasi-periodic Hill estimate)"
    a.update(attrs or {})
    return OrderSpectrumResult(speeds, Y, hs.indices, qsm.rates, [p.label for p in qsm.phases],
                               qsm.meshes, a, mre)
