"""Point-wise DTE speed sweep through the sweep engine (`gearsim dte --speed A:B:N`)."""

import json

import numpy as np

import gearsim
from gearsim.analyses.dte_grid import DTESweepResult
from gearsim.cli import main
from gearsim.results.io import load_result

from conftest import case_path

CASE = case_path("spur_pair_involute.toml")
ARGS = ["--speed", "2000:6000:3rpm", "--damping", "0.02", "--no-plot", "--json"]


def test_grid_local_equals_serial_and_single_runs(tmp_path, capsys):
    """Two local worker processes give the same numbers as serial, bit for bit (the engine
    orders results by point; each point is deterministic), and each grid point equals a direct
    Model.dte at that speed (same code path: 1e-12). The CLI's numbers are exactly those of
    Model.dte_sweep with the same arguments (no out: nothing kept), and gearsim.open_result
    gives the sweep result back."""
    out = {}
    for ex in ("serial", "local"):
        extra = ["--workers", "2"] if ex == "local" else []
        assert main(["dte", CASE, *ARGS, "--executor", ex, *extra,
                     "--out", str(tmp_path / ex)]) == 0
        info = json.loads(capsys.readouterr().out)
        assert info["points"] == 3 and info["failed"] == 0
        out[ex] = load_result(info["result"])
    for var in ("dte_rms", "order_amplitude", "dynamic_factor"):
        assert np.array_equal(out["serial"][var].values, out["local"][var].values)
    model = gearsim.load(CASE)
    api = model.dte_sweep("2000:6000:3 rpm", damping=0.02)
    assert api.path is None and api.n_failed == 0 and len(api.computed) == 3
    for var in ("dte_rms", "dte_peak_to_peak", "order_amplitude", "dynamic_factor"):
        assert np.array_equal(api.dataset[var].values, out["serial"][var].values)
    assert out["serial"]["speed"].attrs["units"] == "rad/s"
    back = gearsim.open_result(str(tmp_path / "serial" / "dte_grid.nc"))
    assert isinstance(back, DTESweepResult)
    assert np.array_equal(back.dataset["dte_rms"].values, api.dataset["dte_rms"].values)
    one = model.dte("4000 rpm", damping=0.02, progress=False, harmonics=10)
    s = one.summary("mesh1")
    assert np.isclose(out["serial"]["dte_rms"].values[1, 0], s["dte_rms"], rtol=1e-12)
    assert np.allclose(out["serial"]["order_amplitude"].values[1, 0],
                       one.order_amplitudes("mesh1", 10), rtol=1e-12, equal_nan=True)


def test_grid_resume_reuses_points(tmp_path, capsys):
    assert main(["dte", CASE, *ARGS, "--executor", "serial", "--out", str(tmp_path)]) == 0
    capsys.readouterr()
    assert main(["dte", CASE, *ARGS, "--executor", "serial", "--out", str(tmp_path),
                 "--resume"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["computed"] == 0 and info["reused"] == 3


def test_grid_bad_speed_is_one_line(tmp_path, capsys):
    assert main(["dte", CASE, "--speed", "2000:6000:3kg", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--speed" in err[0]
