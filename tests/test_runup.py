"""Run-up / run-down with order tracks (gearsim.analyses.runup, gearsim runup).

References: the closed-form inverse of the linear-sweep phase against solvers.ode's
Phase.linear_sweep; the steady-state DTE amplitude from an independent harmonic-balance solve
(solvers.hb.solve_ltv) at the block speeds, with the quasi-stationary error of a linear sweep
(omega_dot |Y''(omega)| / 2, from the same HB curve) as the tolerance; an uninterrupted run
for the interrupted-and-resumed one.
"""

from __future__ import annotations

import json
import math
import os

import numpy as np
import pytest

import gearsim
import gearsim.analyses.runup as runup_mod
from gearsim.cli import main
from gearsim.assembly.reduction import gear_system
from gearsim.errors import CaseError
from gearsim.results.io import load_result
from gearsim.analyses.runup import LinearSweepPhase, RunupInterrupted, RunupResult, runup_system
from solvers.hb import solve_ltv
from solvers.ode import Phase

from conftest import case_path

RPM = 60.0 / (2 * math.pi)
SPUR = case_path("spur_pair_involute.toml")


@pytest.fixture(scope="module")
def spur():
    """The involute spur pair (rigid gears, 25 teeth) at 150 N m with 5 % modal damping."""
    return gear_system(gearsim.load(SPUR).with_damping(0.05).lti, 8000 / RPM, 150.0)


def order1(gs, speed):
    """Steady-state mesh-order-1 DTE coefficient at ``speed`` by harmonic balance (H = 30)."""
    X = solve_ltv(gs.at_speed(speed), 30).coefficients() @ gs.system.outputs["dte:mesh1"][0]
    return X[1]


def sweep_bound(gs, speed, rate):
    """Quasi-stationary error of a linear chirp, relative: for y = H(w) e^{i phi}, phi' = w,
    the response is e^{i phi} [H(w) - i w' H''(w) / 2 + ...]: |w' H''| / (2 |H|), with the
    excitation frequency w = 25 Omega and H'' by central differences of the HB curve."""
    d = 5e-3 * speed
    y = [order1(gs, speed + k * d) for k in (-1, 0, 1)]
    h2 = (y[2] - 2 * y[1] + y[0]) / (25 * d) ** 2
    return 25 * abs(rate) * abs(h2) / (2 * abs(y[1]))


def test_linear_sweep_phase_and_its_inverse():
    """tau(t) equals solvers.ode.Phase.linear_sweep (1e-12), time_of inverts it on the whole
    ramp for run-ups and run-downs (1e-12 relative), omega is its derivative."""
    for w0, w1 in ((300.0, 5000.0), (5000.0, 300.0)):
        p = LinearSweepPhase(w0, w1, 2.0)
        ref = Phase.linear_sweep(w0, w1, 2.0)
        t = np.linspace(0, 2.0, 101)
        np.testing.assert_allclose(p.tau(t), [ref.tau(float(s)) for s in t], rtol=1e-12)
        np.testing.assert_allclose(p.time_of(p.tau(t)), t, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(p.omega(t), [ref.omega(float(s)) for s in t], rtol=1e-12)


def test_slow_runup_and_rundown_tracks_equal_the_steady_state(spur):
    """Spur pair 8000 <-> 12000 rpm in 0.2 s (mesh 3.3-5 kHz, through the second-order
    resonance of the 9.4 kHz mesh mode near 11300 rpm), newmark at 256 steps per shortest mesh
    period, blocks of 4 mesh cycles. At six block speeds (the first 5 % skipped: the start
    transient) the order-1 amplitude of the up and the down sweep is the HB steady-state one
    within 4 times the chirp error |w' H''| / (2 |H|) plus 2e-4 (newmark's period error
    (omega h)^2 / 12 = 5e-5 times the FRF slope; measured errors 3e-5 .. 1.4e-3 against bounds
    1e-4 .. 3.6e-3). A 4 times faster run-up is off by clearly more (mean error > 2 times the
    slow one's): the tolerance is set by the sweep rate."""
    errs = {}
    for (f, t), dur in (((8000, 12000), 0.2), ((12000, 8000), 0.2), ((8000, 12000), 0.05)):
        r = runup_system(spur, f / RPM, t / RPM, dur, backend="newmark",
                         steps_per_period=256, progress=False)
        assert r.status == "complete" and r.speed.size == r.n_blocks_total
        rate = (t - f) / RPM / dur
        a = r.amplitude("mesh1", 1)
        idx = np.linspace(int(0.05 * a.size), a.size - 2, 6).astype(int)
        e = []
        for i in idx:
            ref = 2 * abs(order1(spur, r.speed[i]))
            err = abs(a[i] / ref - 1)
            if dur == 0.2:
                assert err <= 4 * sweep_bound(spur, r.speed[i], rate) + 2e-4
            e.append(err)
        errs[(f, dur)] = np.mean(e)
        assert np.all(np.diff(r.speed) * np.sign(t - f) > 0)
    assert errs[(8000, 0.05)] > 2 * errs[(8000, 0.2)]


def test_interrupt_keeps_the_partial_result_and_resume_finishes_it(tmp_path):
    """Ctrl-C after the second of 8 chunks (a callback raising KeyboardInterrupt, as the
    integrators' progress hooks do): RunupInterrupted carries the blocks done and the
    checkpoint (the sweep engine's part store, one part per chunk) holds them; resuming from it
    gives the result of an uninterrupted run (without out) bit for bit: the same chunks are
    integrated from the same states. A resume with other settings is refused, naming what
    differs; the finished result is written to out, the parts removed, and a resume then reads
    it back."""
    model = gearsim.load(SPUR).with_damping(0.05)
    kw = dict(backend="newmark", steps_per_period=64, chunks=8, progress=False)
    args = ("8000 rpm", "10000 rpm", "0.02 s", "150 N*m")
    full = model.runup(*args, **kw)
    out = str(tmp_path / "ru.nc")
    calls = []

    def stop(done, total):
        calls.append(done)
        if len(calls) == 2:
            raise KeyboardInterrupt

    with pytest.raises(RunupInterrupted) as info:
        model.runup(*args, out=out, callback=stop, **kw)
    part = info.value.result
    assert part.status == "interrupted" and 0 < part.speed.size < full.speed.size
    np.testing.assert_array_equal(part.amplitude("mesh1", 1),
                                  full.amplitude("mesh1", 1)[: part.speed.size])
    parts = sorted(os.listdir(out + ".parts"))
    assert parts.count("point-0000000.npz") == 1 and "point-0000001.npz" in parts
    assert not os.path.exists(out)
    with pytest.raises(CaseError, match="resume=True continues"):
        model.runup(*args, out=out, **kw)
    with pytest.raises(CaseError, match="another run-up.*speed_to"):
        model.runup(args[0], "11000 rpm", *args[2:], out=out, resume=True, **kw)
    done = model.runup(*args, out=out, resume=True, **kw)
    assert done.status == "complete"
    for m in ("tracks", "spectrum", "mean"):
        np.testing.assert_array_equal(getattr(done, m)["mesh1"], getattr(full, m)["mesh1"])
    np.testing.assert_array_equal(done.speed, full.speed)
    assert os.path.isfile(out) and not os.path.exists(out + ".parts")
    back = model.runup(*args, out=out, resume=True, **kw)
    np.testing.assert_array_equal(back.tracks["mesh1"], full.tracks["mesh1"])
    assert isinstance(gearsim.open_result(out), RunupResult)
    with pytest.raises(CaseError, match="another run-up"):
        model.runup(args[0], "11000 rpm", *args[2:], out=out, resume=True, **kw)
    with pytest.raises(CaseError, match="exists"):
        model.runup(*args, out=out, **kw)


def test_cli_runup_json_interrupt_resume_and_errors(tmp_path, capsys, monkeypatch):
    """gearsim runup --json: tracks of orders 1..3 on every block, exactly those of Model.runup
    with the same arguments; the results file reads back with the block speeds [rad/s]; an interrupted run (KeyboardInterrupt after the first chunk) exits
    130 with the partial result written and the checkpoint (runup.nc.parts) kept, refuses to
    start again without --resume (exit 2, one line), and --resume completes it with the numbers
    of the uninterrupted run, bit for bit (checkpoint removed). Bad --from /
    --duration: one line, exit 2."""
    out = tmp_path / "ru"
    base = ["runup", SPUR, "--from", "8000rpm", "--to", "9000rpm", "--duration", "0.02s",
            "--damping", "0.05", "--steps-per-period", "64", "--out", str(out)]
    assert main(base + ["--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    m = d["meshes"]["mesh1"]
    assert d["status"] == "complete" and len(m["order1_um"]) == d["blocks"] > 10
    assert len(m["order3_um"]) == d["blocks"]
    ds = load_result(d["files"]["result"])
    assert ds.attrs["kind"] == "runup" and ds.sizes["speed"] == d["blocks"]
    assert ds["speed"].attrs["units"] == "rad/s"
    np.testing.assert_array_equal(ds["speed"].values, d["speed_rad_s"])
    assert os.path.isfile(d["files"]["waterfall_plot"])
    api = gearsim.load(SPUR).runup("8000rpm", "9000rpm", "0.02s", damping=0.05,
                                   steps_per_period=64)
    assert api.to_dict()["meshes"]["mesh1"] == m and api.to_dict()["speed_rad_s"] == d["speed_rad_s"]
    real = runup_mod.runup_system

    def interrupted(*a, **k):
        def stop(done, total):
            raise KeyboardInterrupt
        return real(*a, **{**k, "callback": stop})

    monkeypatch.setattr(runup_mod, "runup_system", interrupted)
    assert main(base + ["--overwrite"]) == 130
    err = capsys.readouterr().err
    assert "interrupted" in err and "--resume" in err
    ds = load_result(str(out / "runup.nc"))
    assert ds.attrs["status"] == "interrupted" and 0 < ds.sizes["speed"] < d["blocks"]
    assert os.path.isdir(out / "runup.nc.parts")
    monkeypatch.setattr(runup_mod, "runup_system", real)
    assert main(base) == 2
    assert "--resume" in capsys.readouterr().err
    assert main(base + ["--resume", "--json"]) == 0
    d2 = json.loads(capsys.readouterr().out)
    assert d2["status"] == "complete" and d2["blocks"] == d["blocks"]
    assert d2["meshes"]["mesh1"] == m
    assert not os.path.exists(out / "runup.nc.parts")
    for args, text in ((["--from", "fast"], "--from = 'fast' cannot read"),
                       (["--duration", "2m"], "--duration = '2m' has the wrong unit")):
        bad = list(base)
        i = bad.index(args[0])
        bad[i + 1] = args[1]
        assert main(bad + ["--overwrite"]) == 2
        e = capsys.readouterr().err.strip().splitlines()
        assert len(e) == 1 and text in e[0]
