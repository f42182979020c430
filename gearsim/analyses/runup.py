"""Transient run-up (or run-down) of the LTV / NLTV gear model with DTE order tracks.

The input speed changes linearly from ``Omega_0`` to ``Omega_1`` over ``duration``; the
coefficients of the periodic system (:mod:`gearsim.assembly.reduction`) are taken at the mesh phase
``tau(t) = int omega(t) dt = omega_0 t + alpha t^2 / 2`` (``omega = Omega / T_b``, ``T_b`` the
base period in input revolutions, ``alpha = (omega_1 - omega_0) / duration``), which is
:meth:`solvers.ode.Phase.linear_sweep` with its closed-form inverse ``t(tau)``.

Order tracking by synchronous resampling in the mesh angle: the response is sampled at uniform
steps of ``tau`` (``samples`` per base period, i.e. per mesh cycle for one mesh), cut into
blocks of ``block_periods`` base periods, and each block is Fourier analysed in ``tau``; the
base harmonic ``j / P`` (block of ``P`` periods) is mesh order ``j / (P N_m)``. Mesh orders
``1..orders`` form the tracks (one-sided amplitude ``2 |Y|`` and phase against the block's
speed, taken at its middle phase); the whole order spectrum of every block is the waterfall.
For a slow sweep a track follows the steady-state amplitude with a lag of about the group delay
of the response (``|dA/dOmega| dOmega/dt tau_g``).

The run starts from the steady state at ``Omega_0`` (or the static state), integrates chunk by
chunk and, with ``checkpoint``, writes the state and the tracks after every chunk (atomically);
``resume=True`` continues from the last chunk and gives the same result as an uninterrupted
run. Ctrl-C raises :class:`RunupInterrupted` carrying the result up to the last complete block.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import time
from dataclasses import dataclass, field

import numpy as np

from gearsim.analyses.dte import (RPM, DTEFailed, _backend_options, _progress_bar, _pyplot, _save,
                         case_text, integration_failure)
from gearsim.assembly.reduction import GearSystem, gear_system, has_damping
from gearsim.errors import CaseError


class RunupInterrupted(KeyboardInterrupt):
    """Ctrl-C during a run-up; ``result`` holds the blocks finished so far."""

    def __init__(self, result):
        at = result.speed[-1] * RPM if result.speed.size else float("nan")
        super().__init__(f"run-up interrupted at {at:.6g} rpm")
        self.result = result


@dataclass
class LinearSweepPhase:
    """``tau(t) = omega_0 t + alpha t^2 / 2`` with its inverse (base phase of a linear speed
    ramp, ``omega`` in base rad/s)."""

    omega0: float
    omega1: float
    duration: float

    @property
    def alpha(self) -> float:
        return (self.omega1 - self.omega0) / self.duration

    def tau(self, t):
        t = np.asarray(t, dtype=float)
        return self.omega0 * t + 0.5 * self.alpha * t * t

    def omega(self, t):
        return self.omega0 + self.alpha * np.asarray(t, dtype=float)

    def time_of(self, tau):
        """Inverse of :meth:`tau` on ``[0, duration]`` (stable form of the quadratic root)."""
        tau = np.asarray(tau, dtype=float)
        return 2.0 * tau / (self.omega0 + np.sqrt(np.maximum(self.omega0 ** 2
                                                             + 2.0 * self.alpha * tau, 0.0)))

    def phase(self):
        from solvers.ode import Phase
        return Phase(lambda t: self.tau(t), lambda t: float(self.omega(t)))


@dataclass
class RunupResult:
    """Order tracks and waterfall of a run-up (see the module docstring).

    Attributes
    ----------
    time, speed : (n_b,) arrays
        Middle of each block [s] and the input speed there [rad/s].
    orders : (n_o,) int array
        Mesh orders of the tracks.
    tracks : dict of (n_b, n_o) complex arrays
        Per mesh: ``Y`` of each order (amplitude ``2 |Y|`` [m]).
    spectrum : dict of (n_b, n_bins) arrays
        Per mesh: one-sided DTE amplitude [m] on the order axis ``order_axis[mesh]``.
    mean : dict of (n_b,) arrays
        Per mesh: DTE mean over each block [m].
    status : str
        ``"complete"`` or ``"interrupted"``.
    """

    case_name: str
    speed_from: float
    speed_to: float
    duration: float
    torque: float
    backend: str
    nonlinear: bool
    time: np.ndarray
    speed: np.ndarray
    orders: np.ndarray
    tracks: dict
    spectrum: dict
    order_axis: dict
    mean: dict
    block_periods: int
    status: str = "complete"
    n_blocks_total: int = 0
    wall_time: float = 0.0
    settings: dict = field(default_factory=dict)
    case_toml: str = ""

    @property
    def meshes(self) -> list:
        return list(self.tracks)

    def amplitude(self, mesh: str, order: int = 1) -> np.ndarray:
        """Track of one mesh order: one-sided amplitude [m] per block."""
        k = list(self.orders).index(order)
        return 2.0 * np.abs(self.tracks[mesh][:, k])

    def to_dict(self) -> dict:
        out = {"case": self.case_name, "speed_from_rpm": self.speed_from * RPM,
               "speed_to_rpm": self.speed_to * RPM, "duration_s": self.duration,
               "torque_N_m": self.torque, "backend": self.backend,
               "nonlinear": self.nonlinear, "status": self.status,
               "blocks": int(self.speed.size), "blocks_total": self.n_blocks_total,
               "block_periods": self.block_periods, "wall_time_s": self.wall_time,
               "settings": self.settings, "speed_rpm": (self.speed * RPM).tolist(),
               "time_s": self.time.tolist(), "meshes": {}}
        for m in self.meshes:
            d = {"mean_dte_um": (self.mean[m] * 1e6).tolist()}
            for o in self.orders:
                a = self.amplitude(m, int(o))
                d[f"order{int(o)}_um"] = (a * 1e6).tolist()
                if a.size:
                    i = int(np.argmax(a))
                    d[f"order{int(o)}_peak"] = {"amplitude_um": float(a[i] * 1e6),
                                                "speed_rpm": float(self.speed[i] * RPM)}
            out["meshes"][m] = d
        return out

    def to_dataset(self):
        """:class:`xarray.Dataset` on ``(mesh, speed, order)`` and ``(mesh, speed, order_bin)``
        (the speed [rpm] of each block is the sweep dimension, with its time and index; ``gearsim
        plot runup.nc --var order_amplitude --sel mesh=NAME`` draws the tracks)."""
        import xarray as xr

        import gearsim
        meshes = self.meshes
        nb = self.speed.size
        tracks = np.array([self.tracks[m] for m in meshes]).reshape(len(meshes), nb,
                                                                    self.orders.size)
        nbin = max(a.size for a in self.order_axis.values())
        spec = np.full((len(meshes), nb, nbin), np.nan)
        axis = np.full((len(meshes), nbin), np.nan)
        for i, m in enumerate(meshes):
            k = self.order_axis[m].size
            spec[i, :, :k] = self.spectrum[m].reshape(nb, k)
            axis[i, :k] = self.order_axis[m]
        ds = xr.Dataset(
            {"status": ("speed", np.full(nb, "ok")),
             "order_track": (("mesh", "speed", "order"), tracks,
                             {"units": "m",
                              "long_name": "DTE order coefficient Y (amplitude 2|Y|)"}),
             "order_amplitude": (("mesh", "speed", "order"), 2 * np.abs(tracks),
                                 {"units": "m", "long_name": "DTE order amplitude"}),
             "waterfall": (("mesh", "speed", "order_bin"), spec,
                           {"units": "m", "long_name": "DTE order spectrum"}),
             "order_axis": (("mesh", "order_bin"), axis, {"units": "1",
                                                         "long_name": "mesh order"}),
             "dte_mean": (("mesh", "speed"),
                          np.array([self.mean[m] for m in meshes]).reshape(len(meshes), nb),
                          {"units": "m"})},
            coords={"mesh": meshes, "order": self.orders, "order_bin": np.arange(nbin),
                    "speed": ("speed", self.speed * RPM, {"units": "rpm"}),
                    "time": ("speed", self.time, {"units": "s"}),
                    "block": ("speed", np.arange(nb))})
        ds.attrs.update({
            "kind": "runup", "case_name": self.case_name, "case_toml": self.case_toml,
            "case_hash": hashlib.sha256(self.case_toml.encode()).hexdigest(),
            "gearsim_version": gearsim.__version__, "sweep_dims": json.dumps(["speed"]),
            "speed_from_rpm": self.speed_from * RPM, "speed_to_rpm": self.speed_to * RPM,
            "duration_s": self.duration, "torque_N_m": self.torque, "backend": self.backend,
            "nonlinear": int(self.nonlinear), "status": self.status,
            "blocks_total": self.n_blocks_total, "block_periods": self.block_periods,
            "settings": json.dumps(self.settings),
            "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())})
        return ds

    def plot_waterfall(self, path: str, max_order: float | None = None) -> str:
        """Spectrogram: speed against mesh order, colour the DTE amplitude (dB re 1 um)."""
        plt = _pyplot()
        n = len(self.meshes)
        fig, ax = plt.subplots(1, n, figsize=(6.5 * n, 5), squeeze=False)
        for i, m in enumerate(self.meshes):
            o = self.order_axis[m]
            keep = (o > 0) & (o <= (max_order or o.max()))     # the mean would swamp the scale
            a = self.spectrum[m][:, keep] * 1e6
            db = 20 * np.log10(np.maximum(a, 1e-6 * max(a.max(), 1e-300)))
            if self.speed.size:
                im = ax[0, i].pcolormesh(o[keep], self.speed * RPM, db, shading="nearest",
                                         cmap="viridis")
                fig.colorbar(im, ax=ax[0, i], label="DTE [dB re 1 µm]")
            ax[0, i].set_xlabel("mesh order")
            ax[0, i].set_ylabel("input speed [rpm]")
            ax[0, i].set_title(f"{m}: {'run-up' if self.speed_to > self.speed_from else 'run-down'}"
                               f" ({self.status})")
        return _save(fig, plt, path)

    def plot_tracks(self, path: str) -> str:
        """Amplitude of each tracked mesh order [um] against the input speed."""
        plt = _pyplot()
        n = len(self.meshes)
        fig, ax = plt.subplots(1, n, figsize=(6.5 * n, 4), squeeze=False)
        for i, m in enumerate(self.meshes):
            for o in self.orders:
                ax[0, i].plot(self.speed * RPM, self.amplitude(m, int(o)) * 1e6,
                              label=f"order {int(o)}")
            ax[0, i].set_xlabel("input speed [rpm]")
            ax[0, i].set_ylabel("DTE amplitude [µm]")
            ax[0, i].set_title(f"{m}: order tracks")
            ax[0, i].legend()
            ax[0, i].grid(alpha=0.3)
        return _save(fig, plt, path)


# ----------------------------------------------------------------------------- checkpoint
def _atomic_savez(path, **arrays):
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    tmp = os.path.join(folder, f".{os.path.basename(path)}.{os.getpid()}.tmp.npz")
    try:
        with open(tmp, "wb") as fh:
            np.savez(fh, **arrays)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise


def _load_checkpoint(path, key):
    with np.load(path, allow_pickle=False) as z:
        data = {k: z[k] for k in z.files}
    stored = str(data["key"])
    if stored != key:
        a, b = json.loads(stored), json.loads(key)
        diff = sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k))
        raise CaseError(f"--resume: the checkpoint {path} is from another run-up (differs in "
                        f"{', '.join(diff)}); remove it or drop --resume")
    return data


# ----------------------------------------------------------------------------- running
def _blocks(y, S, P, N, orders, max_bin):
    """Per block of ``P`` periods (``S`` samples each): order coefficients, order spectrum up
    to bin ``max_bin`` and the mean."""
    L = S * P
    nb = y.shape[0] // L
    c = np.fft.rfft(y[: nb * L].reshape(nb, L), axis=1) / L
    idx = np.asarray(orders) * N * P
    tr = c[:, idx]
    spec = 2.0 * np.abs(c[:, : max_bin + 1])
    spec[:, 0] *= 0.5
    return tr, spec, c[:, 0].real


def run_runup(case_or_model, speed_from: float, speed_to: float, duration: float,
              torque: float | None = None, *, backend: str = "newmark",
              nonlinear: bool = False, rotation_terms: bool = False, orders: int = 3,
              block_periods: int = 4, samples_per_period: int | None = None,
              steps_per_period: int = 128, rtol: float = 1e-7, max_step: float | None = None,
              start: str = "steady", samples: int = 32, damping: float | None = None,
              max_frequency: float | None = None, max_order: float = 6.0,
              checkpoint: str | None = None, resume: bool = False,
              chunks: int = 50, progress: bool = True, callback=None,
              system: GearSystem | None = None) -> RunupResult:
    """Run-up (``speed_to > speed_from``) or run-down with DTE order tracks.

    Parameters
    ----------
    case_or_model : Case or LTIModel
    speed_from, speed_to : float
        Input speeds at the start and the end [rad/s], both > 0.
    duration : float
        Length of the ramp [s].
    torque : float, optional
        Input torque [N m] (default ``[operating] torque``).
    backend : {"newmark", "cvode", "scipy"}
    nonlinear, rotation_terms, samples, damping, max_frequency
        As :func:`gearsim.analyses.dte.run_dte`.
    orders : int
        Track mesh orders ``1..orders``.
    block_periods : int
        Base periods per analysis block (order resolution ``1 / (P N_m)``).
    samples_per_period : int, optional
        Response samples per base period (default ``max(32, 4 max_order N)``, even).
    steps_per_period : int
        newmark: fixed step = the shortest base period / this.
    rtol, max_step
        Adaptive backends.
    start : {"steady", "static"}
        Initial state: the steady state at ``speed_from`` or the static state.
    max_order : float
        Highest mesh order kept in the waterfall.
    checkpoint : str, optional
        ``.npz`` file written after every chunk (atomic); with ``resume=True`` the run goes on
        from it.
    chunks : int
        Number of integration chunks (checkpoints, progress updates).
    callback : callable ``(blocks_done, n_blocks) -> None``, optional
        Called after every chunk (may raise KeyboardInterrupt).

    Raises
    ------
    CaseError
        Bad input; a checkpoint from another run.
    DTEFailed
        Integration failure (speed, time, step, why, what to try).
    RunupInterrupted
        Ctrl-C, with the partial result (the checkpoint keeps the last chunk).
    """
    from solvers.ode import compile_system, integrate
    from solvers.ode.trajectory import IntegrationFailed, IntegrationInterrupted
    from solvers.steady_state import SteadyStateNotReached, steady_state

    for name, v in (("--from", speed_from), ("--to", speed_to)):
        if not (v is not None and math.isfinite(v) and v > 0):
            raise CaseError(f"{name} = {v!r} rad/s: must be a positive speed")
    if speed_from == speed_to:
        raise CaseError(f"--from = --to = {speed_from * RPM:.6g} rpm: a run-up needs two "
                        "different speeds (use gearsim dte for one speed)")
    if not (math.isfinite(duration) and duration > 0):
        raise CaseError(f"--duration = {duration!r} s: must be positive")
    if backend not in ("newmark", "cvode", "scipy"):
        raise CaseError(f"--backend = {backend}: one of newmark, cvode, scipy")
    if start not in ("steady", "static"):
        raise CaseError(f"start = {start!r}: 'steady' or 'static'")
    for name, v, lo in (("orders", orders, 1), ("block_periods", block_periods, 1),
                        ("steps_per_period", steps_per_period, 8), ("chunks", chunks, 1)):
        if not (isinstance(v, (int, np.integer)) and v >= lo):
            raise CaseError(f"{name} = {v!r}: an integer >= {lo}")
    gs = system if system is not None else gear_system(
        case_or_model, speed_from, torque, nonlinear=nonlinear, rotation_terms=rotation_terms,
        samples=samples, damping=damping, max_frequency=max_frequency)
    if not has_damping(gs):
        raise CaseError("the model has no damping: give --damping ZETA (e.g. 0.05), [damping] "
                        "modal_ratio or meshes[].damping_ratio")
    N = max(gs.mesh_harmonics.values()) if gs.mesh_harmonics else 1
    S = samples_per_period or max(32, int(math.ceil(4 * max_order * N)))
    S += S % 2
    if S < 2 * orders * N + 1:
        raise CaseError(f"samples_per_period = {S}: need more than {2 * orders * N} for "
                        f"{orders} mesh orders")
    P = int(block_periods)
    max_bin = min(int(math.floor(max_order * N * P)), S * P // 2)
    ph = LinearSweepPhase(gs.base_omega(speed_from), gs.base_omega(speed_to), float(duration))
    n_blocks = int(math.floor(float(ph.tau(duration)) / (2 * np.pi * P) + 1e-9))
    if n_blocks < 1:
        raise CaseError(f"--duration = {duration:.4g} s holds less than one block of "
                        f"{P} base periods; lengthen it or lower block_periods")
    per_chunk = max(1, int(math.ceil(n_blocks / chunks)))
    opts = _backend_options(backend, None, None, gs.system.n)
    if backend == "newmark":
        opts["step"] = 2 * np.pi / max(ph.omega0, ph.omega1) / steps_per_period
    sys0 = gs.at_speed(speed_from)
    cs = compile_system(sys0)
    meshes = gs.meshes
    settings = {"speed_from": speed_from, "speed_to": speed_to, "duration": float(duration),
                "torque": gs.torque, "backend": backend, "nonlinear": gs.nonlinear,
                "rotation_terms": bool(rotation_terms), "orders": int(orders),
                "block_periods": P, "samples_per_period": S, "steps_per_period":
                int(steps_per_period), "rtol": rtol, "max_step": max_step, "start": start,
                "samples": gs.info["samples"], "damping": gs.damping,
                "max_frequency": gs.info["max_frequency"], "max_order": max_order,
                "chunks": int(chunks), "n_modes": gs.info["n_modes"]}
    case = gs.model.case
    text = case_text(case)
    key = json.dumps({**settings, "case_hash": hashlib.sha256(text.encode()).hexdigest()},
                     sort_keys=True)
    acc = {m: {"tr": [], "sp": [], "mean": []} for m in meshes}
    times, speeds = [], []
    done = 0
    x = v = modes = None
    t_now = 0.0
    if resume and checkpoint and os.path.exists(checkpoint):
        data = _load_checkpoint(checkpoint, key)
        done = int(data["done"])
        x, v, modes, t_now = data["x"], data["v"], data["modes"], float(data["t"])
        times, speeds = list(data["time"]), list(data["speed"])
        for i, m in enumerate(meshes):
            acc[m]["tr"] = list(data["tracks"][i])
            acc[m]["sp"] = list(data["spectrum"][i])
            acc[m]["mean"] = list(data["mean"][i])
    where = (f"run-up {speed_from * RPM:.6g} -> {speed_to * RPM:.6g} rpm, {gs.torque:.4g} N m")
    start_wall = time.perf_counter()

    def result(status):
        return RunupResult(
            case_name=case.name or "", speed_from=speed_from, speed_to=speed_to,
            duration=float(duration), torque=gs.torque, backend=backend,
            nonlinear=gs.nonlinear, time=np.array(times, float), speed=np.array(speeds, float),
            orders=np.arange(1, orders + 1),
            tracks={m: np.array(acc[m]["tr"], complex).reshape(-1, orders) for m in meshes},
            spectrum={m: np.array(acc[m]["sp"], float).reshape(-1, max_bin + 1) for m in meshes},
            order_axis={m: np.arange(max_bin + 1) / (P * gs.mesh_harmonics.get(m, 1))
                        for m in meshes},
            mean={m: np.array(acc[m]["mean"], float) for m in meshes}, block_periods=P,
            status=status, n_blocks_total=n_blocks, wall_time=time.perf_counter() - start_wall,
            settings=settings, case_toml=text)

    def absorb(tr_, first_block):
        """Analyse the complete blocks of a chunk trajectory starting at ``first_block``."""
        if tr_ is None or tr_.t.size < S * P + 1:
            return 0
        L = S * P
        nb = (tr_.t.size - 1) // L
        for m in meshes:
            y = tr_.output(f"dte:{m}")[: nb * L, 0]
            c, sp, mean = _blocks(y, S, P, gs.mesh_harmonics.get(m, 1), np.arange(1, orders + 1),
                                  max_bin)
            acc[m]["tr"] += list(c)
            acc[m]["sp"] += list(sp)
            acc[m]["mean"] += list(mean)
        for b in range(nb):
            tm = float(ph.time_of(2 * np.pi * P * (first_block + b + 0.5)))
            times.append(tm)
            speeds.append(float(ph.omega(tm)) * gs.base_period_revolutions)
        return nb

    bar = _progress_bar(n_blocks, where, "block") if progress else None
    if bar is not None:
        bar.n = done
        bar.refresh()
    kw = {"rtol": rtol, "options": opts}
    if max_step is not None:
        kw["max_step"] = max_step
    try:
        if x is None:
            if start == "steady":
                try:
                    ss = steady_state(cs, backend=backend, tol=1e-7, max_periods=2000,
                                      samples=S, **kw)
                except SteadyStateNotReached as exc:
                    raise DTEFailed(f"{where}: no steady state at the start speed: {exc}") \
                        from None
                x, v, modes = ss.x[0], ss.v[0], ss.modes
            else:
                x, v, modes = cs.static_state(), np.zeros(cs.n), None
        phase = ph.phase()
        while done < n_blocks:
            b1 = min(n_blocks, done + per_chunk)
            k = np.arange(done * P * S, b1 * P * S + 1)
            t_eval = ph.time_of(2 * np.pi * k / S)
            t_eval[0] = t_now if done else 0.0
            span = (t_eval[0], t_eval[-1])
            if bar is not None:
                def tick(t):
                    bar.n = min(n_blocks, int(float(ph.tau(t)) / (2 * np.pi * P)))
                    bar.refresh()
                kw["progress"] = tick
            try:
                tr = integrate(cs, span, x, v, backend=backend, t_eval=t_eval, phase=phase,
                               modes0=modes, **kw)
            except IntegrationInterrupted as exc:
                absorb(exc.trajectory, done)
                raise KeyboardInterrupt from None
            except IntegrationFailed as exc:
                sp = float(ph.omega(exc.t if exc.t is not None else span[0])) * \
                    gs.base_period_revolutions
                raise integration_failure(exc, f"{where}, at {sp * RPM:.6g} rpm", backend) \
                    from None
            got = absorb(tr, done)
            if got != b1 - done:
                raise DTEFailed(f"{where}: chunk of blocks {done}..{b1} returned {got} blocks")
            y = [tr.output(f"dte:{m}") for m in meshes]
            if not all(np.all(np.isfinite(a)) for a in y):
                raise DTEFailed(f"{where}: non-finite DTE at {speeds[-1] * RPM:.6g} rpm")
            done, t_now = b1, float(tr.t_final)
            x, v, modes = tr.x_final, tr.v_final, tr.modes_final
            if checkpoint:
                _atomic_savez(checkpoint, key=np.array(key), done=np.array(done),
                              x=x, v=v, modes=np.asarray(modes, np.int64), t=np.array(t_now),
                              time=np.array(times), speed=np.array(speeds),
                              tracks=np.array([acc[m]["tr"] for m in meshes], complex),
                              spectrum=np.array([acc[m]["sp"] for m in meshes], float),
                              mean=np.array([acc[m]["mean"] for m in meshes], float))
            if bar is not None:
                bar.n = done
                bar.refresh()
            if callback is not None:
                callback(done, n_blocks)
    except KeyboardInterrupt:
        raise RunupInterrupted(result("interrupted")) from None
    finally:
        if bar is not None:
            bar.close()
    return result("complete")

