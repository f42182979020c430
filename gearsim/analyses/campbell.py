"""Campbell diagram: natural frequencies of the gear model against input speed, with mesh-order
and shaft-order lines, their crossings, and modes tracked through crossings and veering by MAC.

Without rotation terms the frequencies are those of the LTI model (eq. 45), constant in speed,
and a mode at ``f_i`` crosses the order-``k`` mesh line ``f = k f_mesh = k z_1 |r_1| n / 60`` at
``n = 60 f_i / (k z_1 |r_1|)`` rpm (``r_1`` the pinion's speed ratio to the input gear) and the
shaft line ``f = k |r_g| n / 60`` at ``n = 60 f_i / (k |r_g|)``.

**Rotation terms** (``rotation_terms=True``): a flexible gear body turns under the stationary
mesh (paper §3.3, eq. 16, :mod:`gearsim.assembly.rotation`); in the body coordinates the mesh
stiffness is periodic. For an axisymmetric plate body with complete ``cos n beta, sin n beta``
pairs the stationary-frame amplitudes ``p = R(n phi) q_f`` (``phi = Omega_g t`` the body rotation,
``R`` the rotation by ``n phi`` of each pair) see a constant mesh, because the shapes met at the
contact are those of the reference orientation (``T^T K_m^rot(t) T = K_m^fixed``, checked in the
tests against :func:`gearsim.assembly.rotation.rotating_mesh_stiffness`). The body-frame rate is
``q_f' = R^T (p' - W p)`` with ``W = blockdiag(n Omega_g J)``, ``J = [[0, -1], [1, 0]]``, so the
kinetic energy ``1/2 q'^T M q'`` becomes ``1/2 (x' - W x)^T M (x' - W x)`` and Lagrange's
equations give the LTI gyroscopic system (Tobias & Arnold 1957, Proc. IMechE 171: the
travelling waves of a rotating disk seen from a stationary load)

.. math:: M \\ddot x + (W^T M - M W) \\dot x + (K - W^T M W) x = 0 ,

whose frequencies depend on speed: an isolated pair ``(omega_b, n)`` splits into
``|omega_b +- n Omega_g|`` (forward and backward waves), and the mesh couples them with the other
modes (crossings and veering). ``M`` is the reference mass (the paper's constant ``M``; the
coupling of the ``n = 1`` functions with the hub tilt is taken at the reference orientation,
exact in the stationary frame); centrifugal stiffening and the gyroscopic moments of the
spinning rigid blanks are not in the paper's model and are left out. Rigid gears have ``W = 0``:
the switch changes nothing. Bodies with holes, incomplete pairs (even ``n_circumferential``),
ring or FE bodies are refused with the reason.

Tracking: at each speed the modes are matched to the previous speed's by the largest total MAC
(Hungarian assignment on the mass-weighted ``MAC = |a^H M b|^2 / ((a^H M a)(b^H M b))`` of
the displacement parts); where
the smallest matched MAC is below ``mac_min`` the speed step is halved (up to ``max_refine``
times) so that a mode is followed continuously through veering, and through a true crossing (a
mode keeps its shape and its line).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from gearsim.errors import CaseError

DEFAULT_ORDERS = (1, 2, 3)


# ----------------------------------------------------------------------------- kinematics
def gear_rates(model) -> tuple[np.ndarray, int]:
    """Rotation rate of every gear per unit input rotation (signed, about +z) and the input
    gear, from the tooth counts (:func:`gearsim.assembly.periodic.train_kinematics`)."""
    from gearsim.assembly.periodic import train_kinematics
    from gearsim.elements.mesh.time_varying import TimeVaryingMesh
    case = model.case
    meshes = [TimeVaryingMesh(case, m, model.centres, None, "midpoint") for m in case.meshes]
    if not meshes:
        return np.ones(len(case.gears)), 0
    kin = train_kinematics(case, meshes)
    return np.array([float(r) for r in kin.rates]), kin.input_gear


@dataclass
class OrderLine:
    """An excitation line ``f = k c n`` (``n`` in rpm; ``c`` Hz per rpm of the first order)."""

    kind: str          # "mesh" or "shaft"
    name: str          # the mesh name, or the gears turning at this speed
    order: int
    hz_per_rpm: float

    @property
    def label(self) -> str:
        """E.g. ``"2x mesh mesh1"``, ``"1x shaft gear2"``."""
        return f"{self.order}x {self.kind} {self.name}"

    def to_dict(self) -> dict:
        """JSON-able form."""
        return {"kind": self.kind, "name": self.name, "order": self.order,
                "hz_per_rpm": self.order * self.hz_per_rpm, "label": self.label}


def order_lines(model, orders=DEFAULT_ORDERS) -> list[OrderLine]:
    """Mesh-order lines (meshes with tooth counts) and shaft-order lines (one per distinct gear
    speed) of a model."""
    rates, _ = gear_rates(model)
    case = model.case
    out = []
    for m in case.meshes:
        teeth = m.teeth or (case.gear(m.gears[0]).teeth, case.gear(m.gears[1]).teeth)
        if teeth[0] is None:
            continue
        r = abs(rates[case.gear_index(m.gears[0])])
        out += [OrderLine("mesh", m.name, int(k), teeth[0] * r / 60.0) for k in orders]
    speeds = {}
    for g, r in zip(case.gears, rates):
        if r != 0:
            speeds.setdefault(round(abs(r), 12), []).append(g.name)
    for r, names in sorted(speeds.items()):
        out += [OrderLine("shaft", "+".join(names), int(k), r / 60.0) for k in orders]
    return out


# ----------------------------------------------------------------------------- rotation terms
def _pairs(body):
    """``[(i_cos, i_sin, n)]`` flexible-coordinate pairs of a plate body; raises ``ValueError``
    naming a function without its partner."""
    info = body.basis_info()
    index = {(b.field, b.radial_index, b.order, b.kind): i for i, b in enumerate(info)}
    pairs = []
    for (f, k, n, kind), i in index.items():
        if kind == "const":
            continue
        other = index.get((f, k, n, "sin" if kind == "cos" else "cos"))
        if other is None:
            raise ValueError(f"the {kind} {n} beta function has no {'sin' if kind == 'cos' else 'cos'}"
                             f" partner (use an odd n_circumferential)")
        if kind == "cos":
            pairs.append((i, other, n))
    return pairs


def rotation_generator(model) -> np.ndarray:
    """``W0`` (n, n) with ``W = Omega_in W0``: ``n r_g J`` on each ``(cos, sin)`` pair of every
    flexible gear (``r_g`` its rotation rate per input rotation), zero elsewhere.

    Raises
    ------
    CaseError
        For a flexible body that is not an axisymmetric plate with complete pairs.
    """
    rates, _ = gear_rates(model)
    n = model.n_dof
    W0 = np.zeros((n, n))
    for g, (gear, body) in enumerate(zip(model.case.gears, model.bodies)):
        if not body.n_flex:
            continue
        where = f"gears[{gear.name}]"
        if not hasattr(body, "basis_info") or gear.body.model != "plate":
            raise CaseError(f"{where}.body.model = {gear.body.model}: rotation terms need plate "
                            f"bodies (axisymmetric cos/sin Ritz basis); drop --rotation-terms")
        if gear.blank.holes:
            raise CaseError(f"{where}.blank.holes: a holed blank is not axisymmetric, so its "
                            f"stationary-frame model is not time-invariant; drop --rotation-terms")
        try:
            pairs = _pairs(body)
        except ValueError as exc:
            raise CaseError(f"{where}.body.n_circumferential = {body.n_circumferential}: {exc}; "
                            f"rotation terms need complete pairs") from None
        off = model.offsets[g] + 6
        for ic, is_, order in pairs:
            a, b = off + ic, off + is_
            W0[b, a] += order * rates[g]
            W0[a, b] -= order * rates[g]
    return W0


def pair_rotation(model, angles) -> np.ndarray:
    """``T`` (n, n) with ``q = T p``: body coordinates from stationary-frame ones when the gears
    are turned by ``angles`` (one per gear, rad, about +z) from their reference orientation
    (identity on rigid coordinates and constants; ``R(n phi)^T`` on each pair)."""
    n = model.n_dof
    T = np.eye(n)
    for g, body in enumerate(model.bodies):
        if not body.n_flex or not hasattr(body, "basis_info"):
            continue
        off = model.offsets[g] + 6
        for ic, is_, order in _pairs(body):
            c, s = math.cos(order * angles[g]), math.sin(order * angles[g])
            a, b = off + ic, off + is_
            # p = R q with R = [[c, -s], [s, c]] on (cos, sin); q = R^T p
            T[a, a], T[a, b], T[b, a], T[b, b] = c, s, -s, c
    return T


# ----------------------------------------------------------------------------- modes
def speed_modes(model, speed_rpm: float, W0=None, free=None):
    """Undamped frequencies [Hz] (ascending, rigid-body modes left out) and displacement shapes
    (free coordinates, columns) at an input speed; LTI when ``W0`` is ``None``."""
    from solvers.eigen import undamped_modes
    free = model.free_dofs if free is None else free
    K = model.stiffness()[np.ix_(free, free)]
    M = model.M[np.ix_(free, free)]
    if W0 is None:
        modes = undamped_modes(K, M)
        keep = modes.omega > 0
        return modes.frequencies_hz[keep], modes.shapes[:, keep].astype(complex)
    W = (speed_rpm * 2 * math.pi / 60.0) * W0[np.ix_(free, free)]
    G = W.T @ M - M @ W
    Keff = K - W.T @ M @ W
    n = M.shape[0]
    Minv = np.linalg.inv(M)
    A = np.zeros((2 * n, 2 * n))
    A[:n, n:] = np.eye(n)
    A[n:, :n] = -Minv @ Keff
    A[n:, n:] = -Minv @ G
    lam, V = np.linalg.eig(A)
    scale = max(float(np.abs(lam).max()), 1e-300)
    sel = lam.imag > 1e-9 * scale     # one of each conjugate pair; rigid-body modes (0) out
    lam, V = lam[sel], V[:n, sel]
    order = np.argsort(np.abs(lam.imag))
    return np.abs(lam.imag[order]) / (2 * math.pi), V[:, order]


def mac(a: np.ndarray, b: np.ndarray, metric: np.ndarray | None = None) -> np.ndarray:
    """Modal assurance criterion matrix ``|a_i^H W b_j|^2 / ((a_i^H W a_i)(b_j^H W b_j))`` of two
    shape sets (columns); ``W`` = ``metric`` (default the identity). The gear model uses the
    mass matrix: coordinates of mixed units (m, rad, Ritz amplitudes) make the plain MAC of two
    different modes large, while distinct modes are mass-orthogonal."""
    Wb = b if metric is None else metric @ b
    Wa = a if metric is None else metric @ a
    num = np.abs(a.conj().T @ Wb) ** 2
    den = np.outer(np.sum(a.conj() * Wa, axis=0).real, np.sum(b.conj() * Wb, axis=0).real)
    return num / np.maximum(den, 1e-300)


def track_modes(solve, params, n_track: int, mac_min: float = 0.8, max_refine: int = 6,
                extra: int = 4, metric: np.ndarray | None = None, on_step=None):
    """Follow ``n_track`` modes over increasing ``params`` by MAC.

    Parameters
    ----------
    solve : callable
        ``p -> (frequencies (m,), shapes (n, m))`` sorted by frequency.
    params : array
        The grid (increasing).
    n_track : int
        Modes followed: the lowest ``n_track`` at ``params[0]``.
    mac_min : float
        Smallest acceptable matched MAC between consecutive evaluations; below it the step is
        halved (at most ``max_refine`` times).
    extra : int
        Candidates beyond ``n_track`` considered at each step (modes entering from above).
    metric : (n, n) array, optional
        Weight of the MAC (:func:`mac`), e.g. the mass matrix.
    on_step : callable, optional
        Called after each grid step (progress).

    Returns
    -------
    freq : (n_params, n_track) array
        Tracked frequencies (column ``j`` = the mode that was ``j``-th at ``params[0]``).
    mac_min_step : (n_params - 1, n_track) array
        Smallest MAC met by each mode between consecutive grid points.
    shapes : list of (n, n_track) arrays
        Tracked shapes at each grid point.
    """
    from scipy.optimize import linear_sum_assignment
    params = np.asarray(params, dtype=float)
    f0, V0 = solve(params[0])
    if f0.size < n_track:
        raise CaseError(f"--modes {n_track}: the model has only {f0.size} elastic modes")
    f_prev, V_prev = f0[:n_track], V0[:, :n_track]
    freq = [f_prev.copy()]
    shapes = [V_prev.copy()]
    worst = []

    def step(p_a, V_a, p_b, depth):
        f, V = solve(p_b)
        m = min(f.size, n_track + extra)
        C = mac(V_a, V[:, :m], metric)
        r, c = linear_sum_assignment(-C)
        got = C[r, c]
        if got.min() < mac_min and depth < max_refine:
            p_mid = 0.5 * (p_a + p_b)
            _f, V_mid, w1 = step(p_a, V_a, p_mid, depth + 1)
            f2, V2, w2 = step(p_mid, V_mid, p_b, depth + 1)
            return f2, V2, np.minimum(w1, w2)
        perm = np.empty(n_track, dtype=int)
        perm[r] = c
        return f[perm], V[:, perm], got[np.argsort(r)]

    for p_a, p_b in zip(params[:-1], params[1:]):
        f_prev, V_prev, w = step(p_a, V_prev, p_b, 0)
        freq.append(f_prev.copy())
        shapes.append(V_prev.copy())
        worst.append(w)
        if on_step is not None:
            on_step()
    return np.array(freq), np.array(worst).reshape(-1, n_track), shapes


# ----------------------------------------------------------------------------- the diagram
@dataclass
class Crossing:
    """A mode line meeting an order line."""

    mode: int              # mode number (gearsim modal numbering at the first speed)
    line: OrderLine
    speed_rpm: float
    frequency_hz: float

    def to_dict(self) -> dict:
        """JSON-able form."""
        return {"mode": self.mode, "line": self.line.label, "kind": self.line.kind,
                "order": self.line.order, "speed_rpm": self.speed_rpm,
                "frequency_hz": self.frequency_hz}


@dataclass
class CampbellDiagram:
    """Tracked frequencies against speed, order lines and crossings.

    Attributes
    ----------
    speed_rpm : (n_speed,) array
    frequencies_hz : (n_speed, n_modes) array
        Column ``j``: mode ``mode_numbers[j]`` followed by MAC.
    mode_numbers : (n_modes,) int array
        ``gearsim modal`` numbers at the first speed.
    labels : list of str
    mac_min : (n_speed - 1, n_modes) array
        Smallest MAC of each mode between consecutive speeds (after refinement).
    lines : list of OrderLine
    crossings : list of Crossing
    rotation_terms : bool
    """

    case_name: str
    speed_rpm: np.ndarray
    frequencies_hz: np.ndarray
    mode_numbers: np.ndarray
    labels: list
    mac_min: np.ndarray
    lines: list
    crossings: list = field(default_factory=list)
    rotation_terms: bool = False

    def to_dict(self) -> dict:
        """JSON-able form."""
        return {"case": self.case_name, "rotation_terms": self.rotation_terms,
                "speed_rpm": [float(v) for v in self.speed_rpm],
                "modes": [{"mode": int(m), "label": lab,
                           "frequency_hz": [float(f) for f in self.frequencies_hz[:, j]],
                           "min_mac": float(self.mac_min[:, j].min()) if self.mac_min.size
                           else 1.0}
                          for j, (m, lab) in enumerate(zip(self.mode_numbers, self.labels))],
                "order_lines": [ln.to_dict() for ln in self.lines],
                "crossings": [c.to_dict() for c in self.crossings]}

    def plot(self, path: str, f_max: float | None = None, title: str | None = None) -> str:
        """PNG: mode lines (solid), order lines (dashed: mesh, labelled; dotted: shaft),
        crossings (o); frequencies up to ``f_max`` (default 1.1 x the highest mode)."""
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(figsize=(8.0, 5.2))
        s = self.speed_rpm
        top = f_max or 1.1 * float(np.nanmax(self.frequencies_hz))
        for j in range(self.frequencies_hz.shape[1]):
            ax.plot(s, self.frequencies_hz[:, j], "-", lw=1.0)
        for ln in self.lines:
            ax.plot(s, ln.order * ln.hz_per_rpm * s, "--" if ln.kind == "mesh" else ":",
                    color="0.4", lw=0.7)
            if ln.kind == "mesh":       # shaft lines crowd the bottom: named in the title
                x_end = min(s.max(), top / (ln.order * ln.hz_per_rpm))
                ax.annotate(ln.label, (x_end, ln.order * ln.hz_per_rpm * x_end), fontsize=6,
                            color="0.3", ha="right", va="bottom")
        if self.crossings:
            ax.plot([c.speed_rpm for c in self.crossings],
                    [c.frequency_hz for c in self.crossings], "o", ms=3.5, mfc="none",
                    color="k")
        ax.set_xlim(s.min(), s.max())
        ax.set_ylim(0, top)
        ax.set_xlabel("input speed [rpm]")
        ax.set_ylabel("frequency [Hz]")
        ax.grid(alpha=0.25)
        what = "rotation terms (stationary frame)" if self.rotation_terms else "LTI modes"
        ax.set_title(title or f"{self.case_name}: Campbell diagram ({what}; o: crossings)",
                     fontsize=9)
        fig.tight_layout()
        fig.savefig(path, dpi=100)
        plt.close(fig)
        return path


def find_crossings(speed, freq, numbers, lines, refine=None) -> list:
    """Crossings of tracked mode lines with order lines: sign changes of ``f_j(n) - k c n`` on
    the grid, located by linear interpolation (exact for constant frequencies), then by
    ``refine(j, n_a, n_b, line) -> speed`` if given."""
    out = []
    for ln in lines:
        g = freq - (ln.order * ln.hz_per_rpm) * speed[:, None]
        for j in range(freq.shape[1]):
            for a in range(speed.size - 1):
                ga, gb = g[a, j], g[a + 1, j]
                if ga == 0.0 and a > 0:
                    continue
                if ga == 0.0 or ga * gb < 0:
                    n = speed[a] + (speed[a + 1] - speed[a]) * ga / (ga - gb)
                    if refine is not None and ga != 0.0:
                        n = refine(j, a, ln, n)
                    out.append(Crossing(int(numbers[j]), ln, float(n),
                                        float(ln.order * ln.hz_per_rpm * n)))
    out.sort(key=lambda c: (c.speed_rpm, c.frequency_hz))
    return out


def _lti_index(model, V, Mf, free) -> np.ndarray:
    """Index among the LTI elastic modes of each tracked mode at the first speed (largest total
    mass-weighted MAC; the identity at speed 0 or without rotation terms)."""
    from scipy.optimize import linear_sum_assignment
    _, V0 = speed_modes(model, 0.0, None, free)
    m = min(V0.shape[1], V.shape[1] + 8)
    r, c = linear_sum_assignment(-mac(V, V0[:, :m], Mf))
    out = np.empty(V.shape[1], dtype=int)
    out[r] = c
    return out


def _refiner(solve, shapes, speed, n_modes, Mf):
    """``refine(j, a, line, guess)``: the crossing of tracked mode ``j`` with ``line`` between
    grid speeds ``a`` and ``a + 1`` by Brent's method on the mode of largest MAC with its shape
    at ``a`` (speed-dependent frequencies)."""
    from scipy.optimize import brentq

    def refine(j, a, ln, guess):
        ref = shapes[a][:, j:j + 1]

        def g(n):
            f, V = solve(n)
            k = int(np.argmax(mac(ref, V[:, :n_modes + 4], Mf)[0]))
            return f[k] - ln.order * ln.hz_per_rpm * n
        try:
            return brentq(g, speed[a], speed[a + 1], xtol=1e-9 * max(speed[a + 1], 1.0))
        except ValueError:
            return guess
    return refine


def campbell(model_or_case, speed_rpm, n_modes: int | None = None, orders=DEFAULT_ORDERS,
             rotation_terms: bool = False, mac_min: float = 0.8,
             max_refine: int = 6) -> CampbellDiagram:
    """Campbell diagram of a case over input speeds ``speed_rpm`` (increasing, rpm).

    Parameters
    ----------
    model_or_case : LTIModel or Case
    n_modes : int, optional
        Modes followed (default: the elastic modes below 1.1 x the highest order-line frequency
        at the top speed, at most 30).
    orders : iterable of int
        Mesh and shaft orders ``k``.
    rotation_terms : bool
        Stationary-frame model of the turning flexible bodies (module docstring).
    mac_min, max_refine
        Tracking (:func:`track_modes`).

    Raises
    ------
    CaseError
        Bad speeds or orders, or rotation terms on a body that cannot have them.
    """
    from gearsim.case.spec import Case
    from gearsim.analyses.modal import run_modal
    from gearsim.assembly.lti import build_lti_model
    model = build_lti_model(model_or_case) if isinstance(model_or_case, Case) else model_or_case
    speed = np.asarray(speed_rpm, dtype=float)
    if speed.ndim != 1 or speed.size < 2 or np.any(np.diff(speed) <= 0) or speed[0] < 0:
        raise CaseError("--speed: give at least two increasing speeds >= 0 rpm")
    orders = [int(k) for k in orders]
    if not orders or min(orders) < 1:
        raise CaseError(f"--orders {','.join(map(str, orders))}: orders must be whole numbers >= 1")
    lines = order_lines(model, orders)
    W0 = rotation_generator(model) if rotation_terms else None
    if W0 is not None and not np.any(W0):
        W0 = None  # rigid bodies: nothing turns (identical to the LTI diagram)
    free = model.free_dofs
    f_lti, _ = speed_modes(model, 0.0, None, free)
    if n_modes is None:
        top = max([ln.order * ln.hz_per_rpm * speed[-1] for ln in lines] + [f_lti.min()])
        n_modes = int(np.clip(np.sum(f_lti <= 1.1 * top), 1, 30))
    if not 1 <= n_modes <= f_lti.size:
        raise CaseError(f"--modes {n_modes}: must be in 1..{f_lti.size} (elastic modes)")
    modal = run_modal(model)
    n_rigid = int(np.sum(modal.frequencies_hz == 0))

    def solve(n):
        return speed_modes(model, n, W0, free)

    Mf = model.M[np.ix_(free, free)]
    import sys
    from tqdm.auto import tqdm
    with tqdm(total=speed.size - 1, desc="campbell", unit="speed", file=sys.stderr,
              disable=not sys.stderr.isatty()) as bar:
        freq, worst, shapes = track_modes(solve, speed, n_modes, mac_min, max_refine,
                                          metric=Mf, on_step=lambda: bar.update(1))
    numbers = n_rigid + 1 + _lti_index(model, shapes[0], Mf, free)
    labels = [modal.labels[k - 1] for k in numbers]
    refine = _refiner(solve, shapes, speed, n_modes, Mf) if W0 is not None else None
    crossings = find_crossings(speed, freq, numbers, lines, refine)
    return CampbellDiagram(model.case.name, speed, freq, numbers, labels, worst, lines,
                           crossings, bool(rotation_terms))
