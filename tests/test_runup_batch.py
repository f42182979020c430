"""A batch of run-ups through the sweep engine (`gearsim runup --torque A,B`)."""

import json

import numpy as np

import gearsim
from gearsim.cli import main
from gearsim.results.io import load_result

from conftest import case_path

CASE = case_path("spur_pair_involute.toml")
RPM = 2 * np.pi / 60


def test_batch_equals_single_runups(tmp_path, capsys):
    """Each run-up of the batch equals the same run-up done alone, its order-1 track resampled
    on the common speed grid by linear interpolation (same code path: 1e-12); local processes
    give the serial numbers bit for bit, and the CLI's numbers are exactly those of
    Model.runup_batch with the same arguments."""
    args = ["runup", CASE, "--from", "2000rpm", "--to", "20000rpm", "--duration", "0.1s",
            "--damping", "0.02", "--torque", "60,140Nm", "--json"]
    res = {}
    for ex in ("serial", "local"):
        assert main(args + ["--executor", ex, "--out", str(tmp_path / ex)]) == 0
        info = json.loads(capsys.readouterr().out)
        assert info["runups"] == 2 and info["failed"] == 0
        res[ex] = load_result(info["result"])
    a = res["serial"]["track_amplitude"].values
    assert np.array_equal(a, res["local"]["track_amplitude"].values, equal_nan=True)
    model = gearsim.load(CASE)
    api = model.runup_batch("2000rpm", "20000rpm", "0.1s", "60,140Nm", damping=0.02)
    assert np.array_equal(api.dataset["track_amplitude"].values, a, equal_nan=True)
    assert np.array_equal(api.dataset["torque"].values, [60.0, 140.0])
    one = model.runup(2000 * RPM, 20000 * RPM, 0.1, 140.0, damping=0.02, progress=False)
    grid = res["serial"]["track_speed"].values
    expect = np.interp(grid, one.speed, one.amplitude("mesh1", 1), left=np.nan, right=np.nan)
    assert np.allclose(a[1, 0, :, 0], expect, rtol=1e-12, equal_nan=True)
    assert np.isfinite(a[:, 0, 10:-10, 0]).all()
