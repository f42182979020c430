"""Speed sweeps by harmonic balance (model.hb_sweep, gearsim.analyses.hb_sweep, gearsim sweep)
against independent references.

* LTV (the paper's assembly III with its time-varying line mesh, §3.3): harmonic balance against
  CVODE time integration to steady state; the DTE resonance peaks against the LTI natural
  frequencies (eq. 45, gearsim.analyses.modal) and the frozen-time frequencies of K(tau); Hill's Floquet
  multipliers against the monodromy matrix.
* NLTV (contact loss, backlash): a hand-made stiff-shaft version of the involute spur pair at
  light load, reduced to its three lowest elastic modes (the mesh mode first): the continuation's
  folds against the jumps of up/down time-integration sweeps (solvers.ode, newmark), the branch
  between the folds unstable.
* The command line (JSON, CSV, the result file, one-line errors; the same numbers as the API) and
  interrupt + resume (bit-identical to an uninterrupted sweep; one damaged part costs one point).
"""

import json
import math
import re

import numpy as np
import pytest
import scipy.linalg as sla

import gearsim
from gearsim.analyses.hb_sweep import HBSweepResult
from gearsim.analyses.hb_sweep import run as hb_run
from gearsim.analyses.hb_sweep.model import SweepSettings, build_speed_model, restrict
from gearsim.analyses.hb_sweep.output import local_maxima
from gearsim.analyses.hb_sweep.solve import LTVStability, ltv_sweep, nltv_branch
from gearsim.cli import main
from gearsim.errors import CaseError
from gearsim.jobs.engine import SweepInterrupted

from conftest import case_path, interrupt_hb_sweep_after, need_cvode

RPM = math.pi / 30          # rpm -> rad/s
III = case_path("paper", "assembly_III_ltv.toml")


def case_iii(damping=None):
    """Assembly III's case with the modal damping ratio ``damping`` (replacing the case's)."""
    return gearsim.load(III).with_damping(damping).case


def stiff_pair_text():
    """The involute spur pair of cases/spur_pair_involute.toml (25/40 teeth, tip relief, 100 um
    backlash) on stiff direct supports, so that the mesh mode (6.7 kHz) is the lowest elastic
    mode; modal damping 2 % instead of the contact-switched mesh damping."""
    with open(case_path("spur_pair_involute.toml")) as fh:
        src = fh.read()
    head = src.split("[[shafts]]")[0]
    tail = "[[meshes]]" + src.split("[[meshes]]")[1]
    tail = tail.replace("damping_ratio = 0.05\n", "")
    shaft = ('[[shafts]]\ngears = ["{g}"]\nlateral_stiffness = "5e9 N/m"\n'
             'tilt_stiffness = "1e8 N*m/rad"\naxial_stiffness = "5e9 N/m"\n\n')
    return (head + shaft.format(g="pinion") + shaft.format(g="wheel") + tail
            + "\n[damping]\nmodal_ratio = 0.02\n")


PAIR_SETTINGS = SweepSettings(nonlinear=True, modes=3, harmonics=15, torque=60.0, slices=1)
MESH_HZ_PER_RPM = 25 / 60                       # 25 pinion teeth
PAIR_FROM, PAIR_TO, PAIR_POINTS = 5500 / MESH_HZ_PER_RPM, 6100 / MESH_HZ_PER_RPM, 31
PAIR_STEP = (PAIR_TO - PAIR_FROM) / (PAIR_POINTS - 1)       # 48 rpm = 20 Hz of mesh frequency


@pytest.fixture(scope="module")
def pair_model():
    return build_speed_model(gearsim.load(stiff_pair_text()).case, PAIR_SETTINGS)


@pytest.fixture(scope="module")
def pair_branch(pair_model):
    return list(nltv_branch(pair_model, PAIR_FROM * RPM, PAIR_TO * RPM, PAIR_POINTS))


# ----------------------------------------------------------------------------- LTV
def test_hb_equals_cvode_steady_state_on_assembly_III():
    """Assembly III LTV (20 elastic modes, 5 % modal damping) at 1500 rpm and at 3000 rpm (mesh
    frequency 2500 Hz, beside the mesh modes at 2440/2465 Hz): the DTE harmonics of the sweep
    (H = 20) equal those of CVODE integrated to steady state from the static state
    (solvers.steady_state, backend cvode, rtol 1e-10, section tolerance 1e-7) to 1e-5: the mean
    relative to itself, harmonics 1..8 relative to the fundamental (the issue's target). Measured
    4e-8 / 1.1e-7 (1500 rpm) and 1.5e-7 / 2.5e-7 (3000 rpm): the section tolerance 1e-7 of a state
    dominated by the static deflection (8 to 14 times the fundamental) bounds the ODE side; HB at
    H = 20 is converged to 2e-12 (against H = 40)."""
    need_cvode()
    from solvers.steady_state import steady_state

    sm = build_speed_model(case_iii(0.05), SweepSettings(modes=20, stability="none",
                                                         check_raise=0))
    speeds = np.array([1500.0, 3000.0]) * RPM
    hb = {p.index: p.metrics["coefficients"][0] for p in ltv_sweep(sm, speeds)}
    for i, speed in enumerate(speeds):
        ss = steady_state(sm.at(speed), backend="cvode", rtol=1e-10, tol=1e-7, max_periods=2000)
        Y = ss.harmonics("dte:mesh1", 8)[8:, 0]
        X = hb[i][:9]
        assert abs(X[0] - Y[0]) <= 1e-5 * abs(Y[0])
        assert np.max(np.abs(X[1:] - Y[1:])) <= 1e-5 * abs(Y[1])
        assert abs(Y[1]) > 0.05 * abs(Y[0])        # a real dynamic response, not a static one


def test_ltv_resonance_peaks_sit_at_lti_natural_frequencies():
    """Assembly III LTV (2 % modal damping, 20 modes), 301 speeds over 600..3600 rpm (mesh
    frequency 500..3000 Hz, step df = 8.3 Hz). References: the LTI modes of the averaged model
    (eq. 45, gearsim.analyses.modal.lti_modes, independent of the HB) with their DTE participation, and the
    frozen-time natural frequencies of (K(tau_j), M) over the mesh cycle (the parametric shift of
    a resonance of the time-varying mesh is bounded by them; the contact length varies +-33 %).

    * each of the 6 largest peaks of the DTE RMS sits where a mesh order j = 1..3 excites a
      DTE-active mode: j f_mesh within that mode's frozen-time range widened by j df;
    * each of the 6 most DTE-active modes in 500..3000 Hz has a peak of the mesh-order-1
      amplitude within its frozen range +- df, and the peak is within 2.5 % of the LTI frequency
      (measured 0.3..2.0 %).
    """
    from gearsim.analyses.modal import lti_modes
    from gearsim.assembly.lti import build_lti_model
    from gearsim.assembly.periodic import build_periodic_system

    case = case_iii(0.02)
    sm = build_speed_model(case, SweepSettings(modes=20, stability="none", check_raise=0))
    rpm = np.linspace(600.0, 3600.0, 301)
    pts = list(ltv_sweep(sm, rpm * RPM))
    fm = np.array([sm.mesh_frequency_hz(p.speed)[0] for p in pts])
    df = fm[1] - fm[0]
    rms = np.array([p.metrics["rms"][0] for p in pts])
    order1 = np.array([p.metrics["orders"][0, 0] for p in pts])

    model = build_lti_model(case)
    modes = lti_modes(model)
    ps = build_periodic_system(model, samples=32)
    part = np.abs(ps.outputs["dte:mesh1"][0] @ modes.shapes)
    part /= part[modes.n_rigid:].max()
    f = modes.frequencies_hz
    frozen = np.array([np.sqrt(np.abs(sla.eigh(K, ps.M, eigvals_only=True))) / (2 * np.pi)
                       for K in ps.K_samples])
    lo, hi = frozen.min(axis=0), frozen.max(axis=0)
    active = [j for j in np.flatnonzero(part > 0.05) if f[j] > 0]

    for i in local_maxima(rms, 6):
        assert any(lo[j] - k * df <= k * fm[i] <= hi[j] + k * df
                   for k in (1, 2, 3) for j in active), f"RMS peak at {fm[i]:.1f} Hz"
    in_range = [j for j in active if fm[0] <= f[j] <= fm[-1]]
    peaks = local_maxima(order1, 100)
    for j in sorted(in_range, key=lambda j: -part[j])[:6]:
        near = [fm[i] for i in peaks if lo[j] - df <= fm[i] <= hi[j] + df]
        assert near, f"no order-1 peak near the mode at {f[j]:.1f} Hz"
        assert min(abs(x - f[j]) for x in near) <= 0.025 * f[j]


def test_hill_multipliers_equal_monodromy_on_assembly_III():
    """The LTV stability model (assembly III, lowest 12 elastic modes, 2 % damping) at 1500 rpm
    (stable) and 2600 rpm (inside the principal parametric resonance of the 1079 Hz mode,
    f_mesh = 2167 Hz ~ 2 x 1079 Hz: a multiplier beyond -1): Hill's method with 16 harmonics
    equals the monodromy matrix (Gauss-Legendre, 8th order, 4000 steps per period; 6e-13 from
    8000 steps) to 1e-6 in every multiplier (the issue's target; measured 4.5e-11 and 2.5e-13),
    and both agree on stability."""
    from solvers.floquet import floquet_ltv

    sm = build_speed_model(case_iii(0.02), SweepSettings(modes=12, stability_harmonics=16))
    stab = LTVStability(sm)
    assert stab.m == 12 and stab.H == 16
    verdict = []
    for rpm in (1500.0, 2600.0):
        w = float(sm.omega(rpm * RPM))
        mu_h = stab.multipliers(w)
        ref = floquet_ltv(restrict(sm.at(rpm * RPM), 12), steps=4000).multipliers
        d = np.abs(mu_h[:, None] - ref[None, :])
        assert d.min(axis=1).max() <= 1e-6 and d.min(axis=0).max() <= 1e-6
        verdict.append((np.abs(mu_h).max() < 1, np.abs(ref).max() < 1))
    assert verdict == [(True, True), (False, False)]
    unstable = ref[np.argmax(np.abs(ref))]
    assert unstable.real < -1 and abs(unstable.imag) < 1e-9      # period doubling


def test_ltv_bifurcation_flags_and_stability_in_the_sweep():
    """Across 2575..2625 rpm (5 rpm steps) the sweep's default stability (12 modes: the Magnus
    monodromy; Hill's method with 6 harmonics before, which gives the same labels,
    tests/test_floquet_magnus.py) enters and leaves the principal parametric resonance of the 1079 Hz mode
    (2580..2610 rpm, max |mu| up to 1.0036): the points inside are unstable, a period-doubling is
    flagged on entering and on leaving, the ends are stable. Reference: the monodromy matrix
    (Gauss-Legendre, 1500 steps) at every point of the same grid gives the same pattern; the
    smallest margin on the grid, 4.5e-4 at 2610 rpm, is far above the 6-harmonic Hill error
    (measured <= 1.3e-6 in every multiplier against the monodromy) and the Magnus error (1e-9)."""
    from solvers.floquet import floquet_ltv

    sm = build_speed_model(case_iii(0.02), SweepSettings(modes=12, check_raise=0))
    rpm = np.linspace(2575.0, 2625.0, 11)
    pts = list(ltv_sweep(sm, rpm * RPM))
    stable = np.array([p.stable for p in pts])
    ref = np.array([float(floquet_ltv(sm.at(s * RPM), steps=1500).max_abs < 1 + 1e-6)
                    for s in rpm])
    assert np.array_equal(stable, ref)
    assert stable[0] == 1 and stable[-1] == 1 and (stable == 0).sum() >= 4
    flagged = [i for i, p in enumerate(pts) if "period-doubling" in p.flags]
    first_bad, last_bad = np.flatnonzero(stable == 0)[[0, -1]]
    assert flagged == [first_bad, last_bad + 1]


# ----------------------------------------------------------------------------- NLTV
def _jump(speeds, Y1):
    """The step of a sweep where the complex DTE fundamental changes most, and that change
    over the median change of the other steps."""
    d = np.abs(np.diff(Y1))
    i = int(np.argmax(d))
    return sorted((speeds[i], speeds[i + 1])), d[i] / np.median(np.delete(d, i))


def test_nltv_branch_has_two_folds_with_an_unstable_middle_branch(pair_branch):
    """Light load (60 N m: static mesh deflection ~4 um against 12 um of tip relief) near the
    mesh resonance: the continuation passes exactly two folds (softening: the right one first),
    a real multiplier crosses +1 at each (saddle-node) and no other bifurcation is flagged; the
    points between the folds are unstable (max |mu| > 1), all others stable. Tolerance: a point
    within one continuation step of a fold may sit on either side, since Hill linearises the
    contact switching to second order and the residual Jacobian (which places the folds) to first
    order (docs/solvers_hb.md)."""
    folds = [(p.index, p.fold_speed) for p in pair_branch if "fold" in p.flags]
    assert len(folds) == 2
    (i1, s1), (i2, s2) = folds
    assert s1 > s2                                      # softening: it turns back first
    plus1 = [p.index for p in pair_branch if "multiplier+1" in p.flags]
    assert len(plus1) == 2 and all(abs(a - b) <= 1 for a, b in zip(plus1, (i1, i2)))
    kinds = {k for p in pair_branch for k in p.flags}
    assert kinds == {"fold", "multiplier+1"}
    idx = np.array([p.index for p in pair_branch])
    stable = np.array([p.stable for p in pair_branch])
    inner = (idx > max(i1, plus1[0])) & (idx < min(i2, plus1[1]))
    outer = (idx < min(i1, plus1[0]) - 1) | (idx > max(i2, plus1[1]) + 1)
    assert inner.sum() >= 3 and np.all(stable[inner] == 0) and np.all(stable[outer] == 1)
    assert pair_branch[-1].speed >= PAIR_TO * RPM            # reached the end of the range
    steps = np.abs(np.diff([p.speed for p in pair_branch])) / RPM
    assert steps.max() <= PAIR_STEP * (1 + 1e-9)             # the sweep's speed step bounds it


def test_nltv_folds_match_jumps_of_time_integration_sweeps(pair_model, pair_branch):
    """Up and down sweeps by time integration (solvers.steady_state, newmark with T/512 steps,
    each speed continued from the previous steady state) at the sweep's speed step of 48 rpm
    (20 Hz of mesh frequency): the up sweep jumps onto the resonant branch across the step that
    contains the upper fold, the down sweep falls off it across the step that contains the lower
    fold (a jump is located to one step). A jump is the step where the complex DTE fundamental
    changes most, over 3 times the median change of the other steps (measured 14 and 18). At the
    first three speeds of each sweep (where only the low, resp. the resonant branch exists) the
    time-integration DTE peak-to-peak equals the HB branch's, interpolated linearly in speed
    between its points, to 0.5 % (measured 0.04..0.13 %: HB and newmark at equal speed agree to
    0.05 %, the rest is the linear interpolation over up to 48 rpm of a curved branch)."""
    from solvers.steady_state import steady_state

    folds = sorted(p.fold_speed / RPM for p in pair_branch if "fold" in p.flags)
    lo_fold, hi_fold = folds

    def sweep(rpms, x=None, v=None):
        out = []
        for r in rpms:
            sysr = pair_model.at(r * RPM)
            ss = steady_state(sysr, x0=x, v0=v, backend="newmark", tol=1e-6, max_periods=3000,
                              options={"step": sysr.period / 512})
            x, v = ss.x[0], ss.v[0]
            out.append((ss.harmonics("dte:mesh1", 1)[2, 0], float(np.ptp(ss.output("dte:mesh1")))))
        return np.array([o[0] for o in out]), np.array([o[1] for o in out]), x, v

    up = PAIR_FROM + PAIR_STEP * np.arange(8, 24)          # 13584 .. 14304 rpm
    down = up[::-1]                                         # 14304 .. 13584 rpm
    y_up, ptp_up, x, v = sweep(up)
    y_dn, ptp_dn, _, _ = sweep(down, x, v)
    (a, b), r_up = _jump(up, y_up)
    assert r_up > 3 and a <= hi_fold <= b
    (a, b), r_dn = _jump(down, y_dn)
    assert r_dn > 3 and a <= lo_fold <= b
    i1, i2 = [p.index for p in pair_branch if "fold" in p.flags]
    for piece, speeds, ptps in (([p for p in pair_branch if p.index < i1 - 1], up, ptp_up),
                                ([p for p in pair_branch if p.index > i2 + 1], down, ptp_dn)):
        s_hb = np.array([p.speed / RPM for p in piece])
        ptp_hb = np.array([p.metrics["ptp"][0] for p in piece])
        assert np.all(np.diff(s_hb) > 0) and all(p.stable == 1 for p in piece)
        for s, ptp in zip(speeds[:3], ptps[:3]):
            assert abs(np.interp(s, s_hb, ptp_hb) - ptp) <= 5e-3 * ptp


# ----------------------------------------------------------------------------- CLI
CLI_SETTINGS = dict(damping=0.02, modes=8, harmonics=12, stability_modes=4, stability_harmonics=3)


def _cli_args(out, *extra):
    return ["sweep", III, "--from", "1500rpm", "--to", "3000rpm", "--points", "5", "--damping",
            "0.02", "--modes", "8", "--harmonics", "12", "--stability-modes", "4",
            "--stability-harmonics", "3", "--out", str(out), *extra]


def _same(a, b):
    """Two sweep datasets hold the same numbers bit for bit (every variable and coordinate)."""
    assert set(a.variables) == set(b.variables)
    for name in a.variables:
        x, y = a[name].values, b[name].values
        if x.dtype.kind in "fc":
            np.testing.assert_array_equal(x, y, err_msg=name)
        else:
            assert np.array_equal(x, y), name


@pytest.fixture(scope="module")
def api_iii():
    """The API call the CLI test wraps."""
    return gearsim.load(III).hb_sweep("1500:3000:5 rpm", **CLI_SETTINGS)


def test_cli_json_csv_and_result_file(tmp_path, capsys, api_iii):
    """``gearsim sweep`` writes the netCDF result (dims speed/mesh/order, SI units), the CSV (one
    row per speed, display units named in the header) and prints the JSON summary (SI); its
    numbers are those of ``model.hb_sweep`` bit for bit (the same call), and those of the
    low-level ``ltv_sweep`` to round-off."""
    out, csvf = tmp_path / "iii.nc", tmp_path / "iii.csv"
    assert main(_cli_args(out, "--csv", str(csvf), "--json", "--plot")) == 0
    info = json.loads(capsys.readouterr().out)
    res = gearsim.open_result(str(out))
    assert isinstance(res, HBSweepResult)
    ds = res.to_dataset()
    assert ds.attrs["complete"] == "yes" and ds["speed"].attrs["units"] == "rad/s"
    assert ds["dte_peak_to_peak"].attrs["units"] == "m"
    assert ds["order_amplitude"].dims == ("speed", "mesh", "order")
    assert np.allclose(ds["speed"].values, np.linspace(1500, 3000, 5) * RPM, rtol=1e-15)
    assert np.iscomplexobj(ds["dte_coefficients"].values)
    _same(ds, api_iii.to_dataset())
    api = json.loads(json.dumps(api_iii.summary()))
    assert {k: v for k, v in info.items() if k not in ("result", "csv", "plot")} == api
    assert info["n_points"] == 5 and info["complete"] and "mesh1" in info["meshes"]
    assert info["meshes"]["mesh1"]["max_rms_m"] == ds["dte_rms"].values.max()
    assert (tmp_path / "iii.png").stat().st_size > 0 and info["plot"].endswith("iii.png")
    rows = csvf.read_text().strip().splitlines()
    assert len(rows) == 6 and rows[0].startswith("point,speed_rpm,mesh_frequency_hz:mesh1")
    assert float(rows[1].split(",")[1]) == 1500.0
    s = SweepSettings(harmonics=12, modes=8, stability_modes=4, stability_harmonics=3)
    lib = list(ltv_sweep(build_speed_model(case_iii(0.02), s), np.linspace(1500, 3000, 5) * RPM))
    assert np.allclose([p.metrics["rms"][0] for p in lib], ds["dte_rms"].values[:, 0],
                       rtol=1e-10, atol=0)
    assert np.allclose([p.max_multiplier for p in lib], ds["max_multiplier"].values, rtol=1e-10)
    # resume on the finished result returns it unchanged
    assert main(_cli_args(out, "--resume")) == 0
    assert "5 points" in capsys.readouterr().out


def test_result_dataset_summary_and_plot(api_iii, tmp_path):
    """The result: SI dataset, summary in SI, save/open_result round trip, plot on given axes."""
    import matplotlib.pyplot as plt

    ds = api_iii.to_dataset()
    s = api_iii.summary()
    assert s["speed_min_rad_s"] == pytest.approx(1500 * RPM) and s["modal_damping_ratio"] == 0.02
    assert s["meshes"]["mesh1"]["max_peak_to_peak_m"] == ds["dte_peak_to_peak"].values.max()
    back = gearsim.open_result(api_iii.save(tmp_path / "r.nc"))
    _same(back.to_dataset(), ds)
    assert back.summary() == s
    fig, ax = plt.subplots()
    assert api_iii.plot_dte(ax=ax, orders=2) is ax
    assert len(ax.lines) >= 3
    plt.close(fig)


@pytest.mark.parametrize("extra, message", [
    (["--harmonics", "0"], "--harmonics = 0: a whole number from 1 to 200"),
    (["--modes", "500"], "modes = 500: the model has 91 elastic modes"),
    (["--stability", "monodromy", "--nonlinear"], "--stability = 'monodromy': the nonlinear"),
    (["--torque", "12kg"], "--torque = '12kg' has the wrong unit"),
    (["--damping", "1.5"], "--damping = 1.5: a modal damping ratio in [0, 1)"),
])
def test_cli_bad_input_is_one_line(tmp_path, capsys, extra, message):
    """Bad options exit with status 2 and one line naming the option, the value and what is
    allowed (the model is not built for the option errors)."""
    args = _cli_args(tmp_path / "x.nc", *extra)
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err


def test_cli_refusals_are_one_line(tmp_path, capsys):
    """A bad speed, a model without damping, and an existing result without --resume or
    --overwrite are refused with one line each; the library's own messages name the arguments,
    never the options."""
    out = tmp_path / "x.nc"
    assert main(["sweep", III, "--from", "fast", "--to", "3000rpm", "--out", str(out)]) == 2
    assert "--from = 'fast'" in capsys.readouterr().err
    assert main(["sweep", III, "--from", "1000rpm", "--to", "3000rpm", "--points", "3",
                 "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no damping" in err[0] and "--damping" in err[0]
    out.write_bytes(b"")
    assert main(_cli_args(out)) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "exists" in err[0] and "--overwrite" in err[0]
    model = gearsim.load(III)
    for kw in ({"speed": "1000:3000:3 rpm"}, {"speed": "1000:3000:3 rpm", "out": str(out)},
               {"speed": "fast", "damping": 0.02}, {"speed": "1000:3000:3 rpm", "harmonics": 0}):
        with pytest.raises(CaseError) as info:
            model.hb_sweep(**kw)
        assert "--" not in str(info.value), str(info.value)


# ----------------------------------------------------------------------------- resume
_stop_after = interrupt_hb_sweep_after          # Ctrl-C after the n-th stored point


PAIR_KW = dict(nonlinear=True, modes=3, harmonics=15, torque="60 N*m", slices=1)


def test_nltv_interrupt_and_resume_give_the_same_branch(tmp_path, monkeypatch, pair_branch):
    """A Ctrl-C after 12 branch points leaves 12 parts in ``<out>.parts`` (each with its
    continuation state); without ``resume`` the stored sweep is not overwritten; ``resume=True``
    continues from the ContinuationState of the last part and the whole branch equals the
    uninterrupted one (the low-level ``nltv_branch`` over the same range) bit for bit: speeds,
    DTE harmonics, multipliers, stability and folds."""
    out = str(tmp_path / "pair.nc")
    model = gearsim.load(stiff_pair_text())
    speed = np.linspace(PAIR_FROM, PAIR_TO, PAIR_POINTS) * RPM
    _stop_after(monkeypatch, 12)
    with pytest.raises(SweepInterrupted) as info:
        model.hb_sweep(speed, out=out, **PAIR_KW)
    assert len(info.value.result.points) == 12 and not info.value.result.complete
    parts = tmp_path / "pair.nc.parts"
    assert len(list(parts.glob("point-*.npz"))) == 12 and not (tmp_path / "pair.nc").exists()
    monkeypatch.setattr(hb_run, "_after_point", lambda pt: None)
    with pytest.raises(CaseError, match="resume=True"):
        model.hb_sweep(speed, out=out, **PAIR_KW)
    res = model.hb_sweep(speed, out=out, resume=True, **PAIR_KW)
    assert res.complete and res.reused == 12 and not parts.exists()
    assert len(res.points) == len(pair_branch)
    for a, b in zip(res.points, pair_branch):
        assert a.index == b.index and a.flags == b.flags and a.stable == b.stable
        assert a.speed == b.speed and (a.fold_speed == b.fold_speed
                                       or (math.isnan(a.fold_speed) and math.isnan(b.fold_speed)))
        np.testing.assert_array_equal(a.metrics["coefficients"], b.metrics["coefficients"])
        np.testing.assert_array_equal(a.multipliers, b.multipliers)
    ds = gearsim.open_result(out).to_dataset()
    assert ds.attrs["complete"] == "yes" and len(json.loads(ds.attrs["fold_speeds_rad_s"])) == 2
    assert ds["speed"].dims == ("point",)


def test_ltv_interrupt_damaged_part_and_resume(tmp_path, monkeypatch):
    """LTV: interrupted after 3 of 6 speeds, one stored part damaged, resumed: the damaged point
    is recomputed (only it) and the result equals an uninterrupted in-memory run bit for bit;
    resuming with other settings is refused, naming the setting that differs."""
    out = str(tmp_path / "iii.nc")
    model = gearsim.load(III)
    kw = dict(harmonics=10, modes=6, damping=0.02, stability_modes=4, stability_harmonics=3)
    full = model.hb_sweep("1500:3000:6 rpm", **kw)
    _stop_after(monkeypatch, 3)
    with pytest.raises(SweepInterrupted):
        model.hb_sweep("1500:3000:6 rpm", out=out, **kw)
    parts = tmp_path / "iii.nc.parts"
    assert sorted(p.name for p in parts.glob("point-*.npz")) == [
        f"point-{i:07d}.npz" for i in range(3)]
    damaged = parts / "point-0000001.npz"
    damaged.write_bytes(damaged.read_bytes()[:100])
    monkeypatch.setattr(hb_run, "_after_point", lambda pt: None)
    with pytest.raises(CaseError, match=re.escape("harmonics: stored 10, now 11")):
        model.hb_sweep("1500:3000:6 rpm", out=out, resume=True, **{**kw, "harmonics": 11})
    res = model.hb_sweep("1500:3000:6 rpm", out=out, resume=True, **kw)
    assert res.reused == 2 and [p.index for p in res.points] == list(range(6))
    _same(res.to_dataset(), full.to_dataset())
    _same(gearsim.open_result(out).to_dataset(), full.to_dataset())


def test_planetary_sweep_resumes_bit_for_bit(tmp_path, monkeypatch):
    """The 3-planet set (carrier-frame terms per speed, 3 octaves of speed, so three pencil
    preconditioners of FramePencils), interrupted after 3 of 7 speeds and resumed: equal to
    the uninterrupted run bit for bit (the pencil and the check rule's decision at a point
    depend on that point alone where the energy fraction fails, as it does here)."""
    out = str(tmp_path / "p3.nc")
    model = gearsim.load(case_path("planetary", "three_planet.toml"))
    kw = dict(harmonics=8, stability_modes=4, progress=False)
    full = model.hb_sweep("1000:8000:7 rpm", **kw)
    assert np.isfinite(full.to_dataset()["harmonic_change"].values).sum() == 1
    _stop_after(monkeypatch, 3)
    with pytest.raises(SweepInterrupted):
        model.hb_sweep("1000:8000:7 rpm", out=out, **kw)
    monkeypatch.setattr(hb_run, "_after_point", lambda pt: None)
    res = model.hb_sweep("1000:8000:7 rpm", out=out, resume=True, **kw)
    assert res.reused == 3
    _same(res.to_dataset(), full.to_dataset())


def test_damping_replaces_the_case_ratio():
    """``damping`` replaces ``[damping] modal_ratio`` (model.with_damping): the sweep at
    damping=0.02 is the sweep of the case with modal_ratio = 0.02."""
    kw = dict(harmonics=6, modes=4, stability="none", harmonic_check=False)
    a = gearsim.load(III).hb_sweep("2000:2400:2 rpm", damping=0.02, **kw)
    b = gearsim.load(III).with_changes({"damping.modal_ratio": 0.02}).hb_sweep(
        "2000:2400:2 rpm", **kw)
    _same(a.to_dataset(), b.to_dataset())
    assert a.summary()["modal_damping_ratio"] == 0.02


def test_settings_and_model_checks():
    """Bad settings name the field, value and what is allowed; the rigid drive-line rotation is
    removed and the load's net work on it (teeth 50/44 against radii 89.4/80 mm: the output
    torque T/0.88 over the arm ratio 0.895) is reported: |1 - 1.136 / 1.1175| / 2 ~ 0.8 %."""
    with pytest.raises(CaseError) as info:
        SweepSettings(harmonics=0, stability="fast", orders=0).validate()
    assert info.value.problems == [
        "harmonics = 0: a whole number from 1 to 200",
        "orders = 0: a whole number from 1 to 200",
        "stability = 'fast': allowed hill, monodromy, none"]
    sm = build_speed_model(case_iii(0.02), SweepSettings(modes=4))
    assert sm.n_rigid == 1 and sm.n_elastic == 91 and sm.system.n == 4
    r = (50 / 44) / (89.4 / 80)
    assert sm.unbalanced_load == pytest.approx(abs(1 - r) / (1 + r), rel=1e-3)
    assert np.allclose(sm.system.M, np.eye(4), atol=1e-12)
