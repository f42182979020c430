"""Dynamic transmission error at one speed and torque: the periodic steady state of the LTV or
NLTV gear model (Vinayak & Singh 1998, §3.3, Fig. 4) by time integration.

From the static state of the mean system the equations of :mod:`gearsim.assembly.reduction`
(``build_periodic_system`` on its elastic modes) are integrated period by period of the base
phase until the Poincare section repeats (:func:`solvers.steady_state.steady_state`); one
period is then sampled uniformly. Per mesh:

* the DTE (relative displacement along the mesh normal at the pitch point), its mean, the RMS
  and peak-to-peak of the fluctuating part, and its spectrum in mesh orders (``2 |Y_k|`` of the
  base harmonics ``k``, order ``k / N_m`` for a mesh with ``N_m`` cycles per base period);
* the dynamic mesh force ``W(t) = sum_q w_q (g_q x - e_q) + c_d <sum w g> v`` (eqs. 12, 35) and
  the dynamic factor ``max W / W_s``, ``W_s`` the static mesh force: the cycle mean of the
  quasi-static force at ``K(tau_k) x_k = F(tau_k)`` (LTV) or the force in the static state of
  the mean system (NLTV); for rigid gears ``W_s = T / r_b``;
* with ``nonlinear=True`` the fraction of the period with the mesh out of contact (every
  contact spring of the mesh open or on the back flank) and in back contact;
* the bearing forces (``K_sb`` rows of each shaft's hubs: force and moment per gear).

The linear model's validity is flagged: an LTV mesh force that turns negative would in reality
lose contact (``negative_force_fraction``; use ``nonlinear=True``).
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field

import numpy as np

from gearsim.assembly.reduction import GearSystem, gear_system, has_damping
from gearsim.errors import CaseError
from solvers.errors import SolverError

RPM = 60.0 / (2.0 * math.pi)


class DTEFailed(SolverError):
    """The steady-state computation failed; the message says at which speed, time and step,
    why, and what to try. ``trajectory`` (if any) holds the partial run."""

    def __init__(self, message, trajectory=None):
        super().__init__(message)
        self.trajectory = trajectory


@dataclass
class DTEResult:
    """Steady periodic response at one operating point (see the module docstring).

    Attributes
    ----------
    speed, torque : float
        Input speed [rad/s] and torque [N m].
    tau : (S,) array
        Base phase of the samples over one period [rad].
    t : (S,) array
        Their times from the first sample [s].
    dte, mesh_force : dict of (S,) arrays
        Per mesh [m], [N].
    bearing_force : dict of (S, 6 k) arrays
        Per shaft: ``Fx, Fy, Fz, Mx, My, Mz`` per gear on it [N], [N m].
    spectrum : dict of (K + 1,) complex arrays
        Per mesh: base-harmonic coefficients ``Y_k``, k = 0..K (one-sided amplitude
        ``2 |Y_k|``; ``Y_0`` the mean).
    mesh_harmonics : dict
        Mesh cycles per base period ``N_m``.
    static_mesh_force : dict
        ``W_s`` per mesh [N].
    contact_loss_fraction, back_contact_fraction : dict
        Per mesh (NLTV; None for the linear model).
    n_periods : int
        Base periods integrated until the steady state was accepted.
    x, v : (S, n_r) arrays
        The state at the samples (elastic modal coordinates of the reduced system).
    """

    case_name: str
    speed: float
    torque: float
    backend: str
    nonlinear: bool
    rotation_terms: bool
    tau: np.ndarray
    t: np.ndarray
    period: float
    dte: dict
    mesh_force: dict
    bearing_force: dict
    bearing_labels: dict
    spectrum: dict
    mesh_harmonics: dict
    static_mesh_force: dict
    contact_loss_fraction: dict
    back_contact_fraction: dict
    n_periods: int
    error: float
    closure: float
    history: np.ndarray
    wall_time: float
    settings: dict = field(default_factory=dict)
    case_toml: str = ""
    x: np.ndarray | None = None
    v: np.ndarray | None = None

    # ------------------------------------------------------------------ figures
    @property
    def meshes(self) -> list:
        return list(self.dte)

    def order_amplitudes(self, mesh: str, orders: int = 10) -> np.ndarray:
        """One-sided amplitudes [m] of mesh orders 1..orders (``2 |Y_{o N_m}|``)."""
        c = self.spectrum[mesh]
        N = self.mesh_harmonics.get(mesh, 1)
        k = N * np.arange(1, orders + 1)
        out = np.full(orders, np.nan)
        ok = k < c.size
        out[ok] = 2.0 * np.abs(c[k[ok]])
        return out

    def summary(self, mesh: str) -> dict:
        """Mean, RMS and peak-to-peak of the DTE (fluctuating part) [m], mesh-force figures [N]
        and the dynamic factor."""
        y, w = self.dte[mesh], self.mesh_force[mesh]
        f = y - y.mean()
        ws = self.static_mesh_force[mesh]
        return {"dte_mean": float(y.mean()), "dte_rms": float(np.sqrt(np.mean(f * f))),
                "dte_peak_to_peak": float(np.ptp(y)),
                "mesh_force_mean": float(w.mean()), "mesh_force_max": float(w.max()),
                "mesh_force_min": float(w.min()), "static_mesh_force": float(ws),
                "dynamic_factor": float(w.max() / ws) if ws else float("nan"),
                "negative_force_fraction": float(np.mean(w < 0)),
                "contact_loss_fraction": self.contact_loss_fraction.get(mesh),
                "back_contact_fraction": self.back_contact_fraction.get(mesh)}

    def to_dict(self, orders: int = 10, curves: bool = False) -> dict:
        """The figures as plain JSON types (SI units, DTE also in um)."""
        out = {"case": self.case_name, "speed_rpm": self.speed * RPM,
               "speed_rad_s": self.speed, "torque_N_m": self.torque, "backend": self.backend,
               "nonlinear": self.nonlinear, "rotation_terms": self.rotation_terms,
               "n_periods": self.n_periods, "period_s": self.period,
               "section_error": self.error, "closure": self.closure,
               "wall_time_s": self.wall_time, "settings": self.settings, "meshes": {}}
        for m in self.meshes:
            s = self.summary(m)
            d = {k: v for k, v in s.items()}
            d.update({"dte_mean_um": s["dte_mean"] * 1e6, "dte_rms_um": s["dte_rms"] * 1e6,
                      "dte_peak_to_peak_um": s["dte_peak_to_peak"] * 1e6,
                      "mesh_frequency_hz": self.mesh_harmonics.get(m, 1) / self.period,
                      "order_amplitudes_um": [float(a) * 1e6
                                              for a in self.order_amplitudes(m, orders)]})
            if curves:
                d["dte_um"] = (self.dte[m] * 1e6).tolist()
                d["mesh_force_N"] = self.mesh_force[m].tolist()
            out["meshes"][m] = d
        out["bearings"] = {
            s: {lab: {"mean": float(F[:, k].mean()), "amplitude": float(0.5 * np.ptp(F[:, k]))}
                for k, lab in enumerate(self.bearing_labels[s])}
            for s, F in self.bearing_force.items()}
        return out

    # ------------------------------------------------------------------ dataset and plots
    def to_dataset(self):
        """An :class:`xarray.Dataset` (``gearsim.results.io.save_result`` writes it): variables on
        ``(mesh, sample)``, ``(mesh, harmonic)``, ``(bearing_row, sample)`` and per mesh; the
        samples over one period are its "sweep" dimension (``gearsim plot dte.nc --var dte``
        draws the traces)."""
        import hashlib
        import json

        import xarray as xr

        import gearsim
        meshes = self.meshes
        H = max(c.size for c in self.spectrum.values())
        spec = np.full((len(meshes), H), np.nan + 0j)
        order = np.full((len(meshes), H), np.nan)
        for i, m in enumerate(meshes):
            spec[i, : self.spectrum[m].size] = self.spectrum[m]
            order[i] = np.arange(H) / self.mesh_harmonics.get(m, 1)
        rows = [f"{s}:{lab}" for s in self.bearing_force for lab in self.bearing_labels[s]]
        bf = (np.concatenate([self.bearing_force[s] for s in self.bearing_force], axis=1).T
              if rows else np.zeros((0, self.tau.size)))
        summ = [self.summary(m) for m in meshes]

        def per_mesh(key):
            return ("mesh", np.array([np.nan if s[key] is None else s[key] for s in summ]))

        ds = xr.Dataset(
            {"status": ("sample", np.full(self.tau.size, "ok")),
             "dte": (("mesh", "sample"), np.array([self.dte[m] for m in meshes]),
                     {"units": "m", "long_name": "dynamic transmission error"}),
             "mesh_force": (("mesh", "sample"), np.array([self.mesh_force[m] for m in meshes]),
                            {"units": "N", "long_name": "dynamic mesh force"}),
             "dte_spectrum": (("mesh", "harmonic"), spec,
                              {"units": "m", "long_name": "DTE base-harmonic coefficient Y_k"}),
             "order": (("mesh", "harmonic"), order, {"units": "1", "long_name": "mesh order"}),
             "bearing_force": (("bearing_row", "sample"), bf,
                               {"units": "N or N m", "long_name": "bearing force"}),
             "dte_mean": per_mesh("dte_mean") + ({"units": "m"},),
             "dte_rms": per_mesh("dte_rms") + ({"units": "m"},),
             "dte_peak_to_peak": per_mesh("dte_peak_to_peak") + ({"units": "m"},),
             "static_mesh_force": per_mesh("static_mesh_force") + ({"units": "N"},),
             "dynamic_factor": per_mesh("dynamic_factor") + ({"units": "1"},),
             "contact_loss_fraction": per_mesh("contact_loss_fraction") + ({"units": "1"},),
             "back_contact_fraction": per_mesh("back_contact_fraction") + ({"units": "1"},)},
            coords={"mesh": meshes, "sample": np.arange(self.tau.size),
                    "tau": ("sample", self.tau, {"units": "rad", "long_name": "base phase"}),
                    "time": ("sample", self.t, {"units": "s"}),
                    "harmonic": np.arange(H), "bearing_row": rows})
        ds.attrs.update({
            "kind": "dte", "case_name": self.case_name, "case_toml": self.case_toml,
            "case_hash": hashlib.sha256(self.case_toml.encode()).hexdigest(),
            "gearsim_version": gearsim.__version__, "sweep_dims": json.dumps(["sample"]),
            "speed_rpm": self.speed * RPM, "torque_N_m": self.torque, "backend": self.backend,
            "nonlinear": int(self.nonlinear), "rotation_terms": int(self.rotation_terms),
            "n_periods": self.n_periods, "period_s": self.period,
            "section_error": self.error, "settings": json.dumps(self.settings),
            "mesh_harmonics": json.dumps(self.mesh_harmonics),
            "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())})
        return ds

    def plot_trace(self, path: str) -> str:
        """DTE [um] and mesh force [N] over one period, one column per mesh."""
        plt = _pyplot()
        n = len(self.meshes)
        fig, ax = plt.subplots(2, n, figsize=(6.5 * n, 5.5), squeeze=False, sharex="col")
        for i, m in enumerate(self.meshes):
            cyc = np.append(self.tau, 2 * np.pi) / (2 * np.pi) * self.mesh_harmonics.get(m, 1)
            s = self.summary(m)
            ax[0, i].plot(cyc, np.append(self.dte[m], self.dte[m][0]) * 1e6)
            ax[0, i].set_ylabel("DTE [µm]")
            ax[0, i].set_title(f"{m}: {self.speed * RPM:.5g} rpm, {self.torque:.4g} N m; "
                               f"p-p {s['dte_peak_to_peak'] * 1e6:.3g} µm")
            ax[1, i].plot(cyc, np.append(self.mesh_force[m], self.mesh_force[m][0]))
            ax[1, i].axhline(s["static_mesh_force"], color="0.5", ls="--", lw=0.8)
            ax[1, i].set_ylabel("mesh force [N]")
            ax[1, i].set_xlabel("mesh cycles")
            ax[1, i].set_title(f"dynamic factor {s['dynamic_factor']:.4g}")
        for a in ax.ravel():
            a.grid(alpha=0.3)
        return _save(fig, plt, path)

    def plot_spectrum(self, path: str, orders: int = 10) -> str:
        """DTE amplitude [um] against mesh order, one panel per mesh."""
        plt = _pyplot()
        n = len(self.meshes)
        fig, ax = plt.subplots(1, n, figsize=(6.5 * n, 3.8), squeeze=False)
        for i, m in enumerate(self.meshes):
            c = self.spectrum[m]
            N = self.mesh_harmonics.get(m, 1)
            k = np.arange(1, min(c.size, orders * N + 1))
            ax[0, i].bar(k / N, 2e6 * np.abs(c[k]), width=0.6 / N)
            ax[0, i].set_yscale("log")
            ax[0, i].set_xlabel("mesh order")
            ax[0, i].set_ylabel("DTE amplitude [µm]")
            ax[0, i].set_title(f"{m}: DTE order spectrum")
            ax[0, i].grid(alpha=0.3)
        return _save(fig, plt, path)


def _pyplot():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _save(fig, plt, path):
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


# ----------------------------------------------------------------------------- solving
def integration_failure(exc, where: str, backend: str) -> DTEFailed:
    """A :class:`DTEFailed` from an ``IntegrationFailed`` with the operating point and the
    command-line remedies."""
    traj = getattr(exc, "trajectory", None)
    why = (traj.message if traj is not None and traj.message else str(exc)).rstrip(". ")
    t = getattr(exc, "t", None)
    h = getattr(exc, "step", None)
    at = f" at t = {t:.6g} s" if t is not None else ""
    step = f", step {h:.3g} s" if h is not None and np.isfinite(h) else ""
    if backend == "newmark":
        tip = ("a smaller step (--steps-per-period), more damping (--damping), or "
               "--backend cvode")
    else:
        tip = ("--backend newmark (fixed step, damps unresolved high modes), a smaller "
               "--max-step, --max-frequency to drop modes far above the excitation, or more "
               "damping (--damping)")
    return DTEFailed(f"{where}: {backend}{at}{step} failed: {why}. Try {tip}", traj)


def _progress_bar(total, desc, unit):
    from tqdm import tqdm
    return tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, disable=None, leave=False,
                dynamic_ncols=True)


#: From this many modal coordinates cvode uses its Schur-complement Krylov solver by default
#: (benchmarks/ode_gear.py: 1.5-3 times faster than its dense solver at 43 and 91 modes).
SCHUR_FROM = 40


def _backend_options(backend, options, steps_per_period, n=0):
    opts = dict(options or {})
    if backend == "cvode" and n >= SCHUR_FROM:
        opts.setdefault("linear_solver", "schur")
    if backend == "newmark" and steps_per_period is not None:
        if not (isinstance(steps_per_period, (int, np.integer)) and steps_per_period >= 8):
            raise CaseError(f"steps_per_period = {steps_per_period!r}: an integer >= 8")
        opts.setdefault("steps_per_period", int(steps_per_period))
    return opts


def run_dte(case_or_model, speed: float | None = None, torque: float | None = None, *,
            backend: str = "auto", nonlinear: bool = False, rotation_terms: bool = False,
            harmonics: int = 10, tol: float | None = None, max_periods: int = 2000,
            rtol: float = 1e-8, max_step: float | None = None,
            steps_per_period: int | None = 512, samples: int = 32,
            output_samples: int | None = None, damping: float | None = None,
            max_frequency: float | None = None, options: dict | None = None,
            progress: bool = True, system: GearSystem | None = None) -> DTEResult:
    """Steady-state DTE, mesh and bearing forces at one speed and torque.

    Parameters
    ----------
    case_or_model : Case or LTIModel
    speed : float, optional
        Input speed [rad/s] (default ``[operating] speed``).
    torque : float, optional
        Input torque [N m] (default ``[operating] torque``).
    backend : {"auto", "cvode", "scipy", "newmark"}
        :func:`solvers.ode.integrate` backend.
    nonlinear : bool
        NLTV: contact springs with backlash (contact loss, back contact).
    rotation_terms : bool
        Rotating flexible bodies (``include "rotation"``, eq. 16); refused with nonlinear
        springs on flexible bodies (:func:`build_periodic_system`).
    harmonics : int
        Mesh orders kept in the spectrum.
    tol : float, optional
        Relative change of the Poincare section accepted as periodic (about 10 ``rtol`` or
        more; default 1e-7, 1e-6 for the nonlinear model, whose event restarts add noise).
    max_periods : int
        Base periods to try before giving up.
    rtol : float
        Tolerance of the adaptive backends.
    max_step : float, optional
        Largest step of the integrator [s].
    steps_per_period : int, optional
        newmark: steps per base period (its error falls as ``(omega h)^2``).
    samples : int
        Samples of ``K``, ``F`` per cycle of the fastest mesh.
    output_samples : int, optional
        Samples of the response per base period (default ``max(2 n_tau, 8 harmonics N_max)``).
    damping : float, optional
        Modal damping ratio on every elastic mode, added to the case's damping.
    max_frequency : float, optional
        Keep only the modes below this frequency [Hz] (faster; see
        :mod:`gearsim.assembly.reduction`).
    options : dict, optional
        Backend options (:func:`solvers.ode.integrate`).
    progress : bool
        Progress bar on stderr (only when it is a terminal).
    system : GearSystem, optional
        A prepared system (then the model options above are not used).

    Raises
    ------
    CaseError
        Bad input (speed, torque, options), no damping.
    DTEFailed
        Integration failed or no steady state (speed, time, step, why, what to try).
    """
    from solvers.ode import compile_system, resolve_backend
    from solvers.ode.trajectory import IntegrationFailed
    from solvers.steady_state import SteadyStateNotReached, steady_state

    if speed is not None and not (math.isfinite(speed) and speed > 0):
        raise CaseError(f"speed = {speed!r} rad/s: must be a positive input speed")
    if not (isinstance(harmonics, (int, np.integer)) and harmonics >= 1):
        raise CaseError(f"harmonics = {harmonics!r}: an integer >= 1")
    if tol is None:
        tol = 1e-6 if (nonlinear or (system is not None and system.nonlinear)) else 1e-7
    if not (math.isfinite(tol) and 0 < tol < 1):
        raise CaseError(f"tol = {tol!r}: must be in (0, 1)")
    if not (isinstance(max_periods, (int, np.integer)) and max_periods >= 2):
        raise CaseError(f"max_periods = {max_periods!r}: an integer >= 2")
    gs = system if system is not None else gear_system(
        case_or_model, speed, torque, nonlinear=nonlinear, rotation_terms=rotation_terms,
        samples=samples, damping=damping, max_frequency=max_frequency)
    if not has_damping(gs):
        raise CaseError("the model has no damping, so no steady state: give --damping ZETA "
                        "(modal ratio, e.g. 0.05), [damping] modal_ratio or meshes[].damping_ratio")
    try:
        name = resolve_backend(backend)
    except ValueError as exc:
        raise CaseError(f"--backend = {backend}: one of auto, cvode, scipy, newmark") from exc
    sysr = gs.system
    n_tau = sysr.K_samples.shape[0]
    N = max(gs.mesh_harmonics.values()) if gs.mesh_harmonics else 1
    S = output_samples or max(2 * n_tau, 8 * harmonics * N)
    if S < 2 * harmonics * N + 1:
        raise CaseError(f"output_samples = {S}: need at least {2 * harmonics * N + 1} for "
                        f"{harmonics} mesh orders")
    opts = _backend_options(name, options, steps_per_period, gs.system.n)
    rpm = gs.speed * RPM
    where = f"dte at {rpm:.6g} rpm, {gs.torque:.4g} N m"
    cs = compile_system(sysr)
    T = sysr.period
    bar = _progress_bar(max_periods, f"{rpm:.5g} rpm steady state", "period") if progress \
        else None
    kw = {"rtol": rtol, "options": opts}
    if max_step is not None:
        if not (math.isfinite(max_step) and max_step > 0):
            raise CaseError(f"max_step = {max_step!r}: a positive time [s]")
        kw["max_step"] = max_step
    if bar is not None:
        def tick(t):
            bar.n = min(int(t / T), max_periods)
            bar.refresh()
        kw["progress"] = tick
    start = time.perf_counter()
    try:
        ss = steady_state(cs, backend=name, tol=tol, max_periods=max_periods, samples=S, **kw)
    except IntegrationFailed as exc:
        raise integration_failure(exc, where, name) from None
    except SteadyStateNotReached as exc:
        raise DTEFailed(f"{where}: {exc}".rstrip(".") + "; try more damping (--damping), "
                        "--max-periods, or --nonlinear off/on") from None
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - start
    return _result(gs, ss, name, S, harmonics, wall, rotation_terms,
                   {"tol": tol, "rtol": rtol, "max_step": max_step, "options": opts,
                    "samples": gs.info["samples"], "output_samples": S,
                    "damping": gs.damping, "max_frequency": gs.info["max_frequency"],
                    "n_modes": gs.info["n_modes"], "n_modes_all": gs.info["n_modes_all"],
                    "truncation_error": gs.truncation_error,
                    "truncation_error_fluctuation": gs.truncation_error_fluctuation,
                    "output_torque_N_m": gs.output_torque,
                    "output_torque_nominal_N_m": gs.output_torque_nominal,
                    "unbalanced_load": gs.unbalanced_load})


def static_mesh_force(gs: GearSystem) -> dict:
    """``W_s`` per mesh: the cycle mean of the quasi-static mesh force (LTV) or the force in
    the static state of the mean system (NLTV) [N]."""
    s = gs.system
    n_tau = s.K_samples.shape[0]
    tau = 2 * np.pi * np.arange(n_tau) / n_tau
    if gs.nonlinear:
        from solvers.ode import compile_system
        x = compile_system(s).static_state()
        kb = s.nonlinear.k_samples.mean(axis=0)
        eb = (s.nonlinear.k_samples * s.nonlinear.e_samples).mean(axis=0) / np.where(kb > 0, kb, 1)
        d = s.nonlinear.B @ x - eb
        f = kb * np.where(d > 0, d, 0.0)
        return {m: float(f[gs.mesh_springs[m]].sum()) for m in gs.meshes}
    q = gs.quasi_static()
    return {m: float(gs.mesh_force(m, tau, q, np.zeros_like(q)).mean()) for m in gs.meshes}


def _result(gs, ss, backend, S, harmonics, wall, rotation_terms, settings) -> DTEResult:
    case = gs.model.case
    t = ss.t - ss.t[0]
    tau = 2 * np.pi * np.arange(t.size) / S
    sysr = gs.system
    N = max(gs.mesh_harmonics.values()) if gs.mesh_harmonics else 1
    K = min(harmonics * N, (S - 1) // 2)
    dte, force, spec, loss, back = {}, {}, {}, {}, {}
    for m in gs.meshes:
        dte[m] = ss.output(f"dte:{m}")[:, 0]
        force[m] = gs.mesh_force(m, tau, ss.x, ss.v)
        spec[m] = ss.harmonics(f"dte:{m}", K)[K:, 0].copy()
        if gs.nonlinear:
            st = gs.contact_state(m, tau, ss.x)
            loss[m] = float(np.mean(np.all(st == 0, axis=1)))
            back[m] = float(np.mean(np.any(st == -1, axis=1)))
        else:
            loss[m] = back[m] = None
    bearing, labels = {}, {}
    for s in case.shafts:
        bearing[s.name] = ss.output(f"bearing_force:{s.name}")
        labels[s.name] = [f"{g}:{c}" for g in s.gears
                          for c in ("Fx", "Fy", "Fz", "Mx", "My", "Mz")]
    ws = static_mesh_force(gs)
    for arr in (*dte.values(), *force.values(), *spec.values(), *bearing.values()):
        if not np.all(np.isfinite(arr)):
            raise DTEFailed(f"dte at {gs.speed * RPM:.6g} rpm: the steady state contains "
                            "non-finite values (an unstable or unresolved response); try "
                            "another backend or a smaller step")
    text = case_text(case)
    return DTEResult(case_name=case.name or "", speed=gs.speed, torque=gs.torque,
                     backend=ss.backend, nonlinear=gs.nonlinear,
                     rotation_terms=bool(rotation_terms), tau=tau, t=t, period=sysr.period,
                     dte=dte, mesh_force=force, bearing_force=bearing, bearing_labels=labels,
                     spectrum=spec, mesh_harmonics=dict(gs.mesh_harmonics),
                     static_mesh_force=ws, contact_loss_fraction=loss,
                     back_contact_fraction=back, n_periods=int(ss.n_periods),
                     error=float(ss.error), closure=float(ss.closure),
                     history=np.asarray(ss.history), wall_time=wall, settings=settings,
                     case_toml=text, x=ss.x, v=ss.v)


def case_text(case) -> str:
    """The case's TOML text (its file, else the parsed tables written back)."""
    import os
    src = getattr(case, "source", None)
    if src and os.path.isfile(src):
        with open(src) as fh:
            return fh.read()
    from gearsim.case.tomlwrite import dumps
    try:
        return dumps(case.raw)
    except Exception:     # a case built in code without its tables: nothing to record
        return ""
