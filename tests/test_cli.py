"""The command line: help on every subcommand, check and modal, one-line errors."""

import json
import subprocess
import sys

import pytest

from gearsim.cli import COMMANDS, main

from conftest import MINIMAL_PAIR, case_path


@pytest.mark.parametrize("command", COMMANDS)
def test_help(command, capsys):
    with pytest.raises(SystemExit) as info:
        main([command, "--help"])
    assert info.value.code == 0
    assert "usage: gearsim " + command in capsys.readouterr().out


def test_check_summarises(capsys):
    assert main(["check", case_path("paper", "assembly_VI.toml")]) == 0
    out = capsys.readouterr().out
    assert "OK" in out and "degrees of freedom: 184" in out and "compound" in out  # 4 x (6 + 40)


def test_check_json(capsys):
    assert main(["check", case_path("paper", "assembly_V.toml"), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["dof"] == 138 and len(info["meshes"]) == 2  # 3 x (6 + 5 x 8)
    # collinear reverse idler: all centres on the x axis
    assert all(abs(g["centre_mm"][1]) < 1e-9 for g in info["gears"])


def test_modal_table_shows_reference(capsys):
    assert main(["modal", case_path("paper", "assembly_I.toml")]) == 0
    out = capsys.readouterr().out
    assert "ref [Hz]" in out and "Table 2" in out


def test_bad_case_exits_2_with_one_line_per_problem(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(MINIMAL_PAIR.replace('inner_radius = "19.98 mm", thickness = "6.25 mm" }\n\n[[shafts]]',
                                        'inner_radius = "95 mm", thickness = "6.25 mm" }\n\n[[shafts]]'))
    assert main(["check", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert "gears[1].blank.inner_radius = 95 mm must be smaller than outer_radius = 80 mm" in err[0]


def test_console_script_runs():
    """The installed entry point works in a subprocess (what a user types)."""
    out = subprocess.run([sys.executable, "-m", "gearsim.cli", "modal",
                          case_path("paper", "assembly_I.toml"), "--json", "--modes", "3"],
                         capture_output=True, text=True, check=True)
    assert len(json.loads(out.stdout)["frequencies_hz"]) == 3


def test_modal_orientation_json(capsys):
    """The orientation table as JSON: one row of frequencies per theta*."""
    import numpy as np
    with pytest.warns(UserWarning, match="not rotation-invariant"):   # the paper's N_theta = 8
        assert main(["modal", case_path("paper", "assembly_II.toml"), "--orientation",
                     "0:120:60deg", "--modes", "6", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["orientation_deg"] == pytest.approx([0.0, 60.0, 120.0])
    f = np.array(out["frequencies_hz"])
    assert f.shape == (3, 6)


def test_modal_convergence_table(capsys):
    assert main(["modal", case_path("paper", "assembly_I.toml"), "--convergence", "--modes", "8",
                 "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    f = out["frequencies_hz"]
    # Ritz frequencies come down (or stay) as the basis grows: upper bounds (Rayleigh–Ritz),
    # for nested bases
    import numpy as np
    f = np.array(f)
    assert np.all(np.diff(f[:, 5:], axis=0) <= 1e-6 * f[1:, 5:])


def test_modal_plot_and_frf_orientation(tmp_path, capsys):
    assert main(["modal", case_path("paper", "assembly_I.toml"), "--plot", "--out",
                 str(tmp_path)]) == 0
    assert (tmp_path / "modes.png").stat().st_size > 10000
    assert main(["frf", case_path("paper", "assembly_IV.toml"), "--from", "gear1:85,0",
                 "--to", "gear1:85,0", "--points", "50", "--orientation", "0:60:30",
                 "--damping", "0.02", "--out", str(tmp_path)]) == 0
    rows = (tmp_path / "frf_orientation.csv").read_text().splitlines()
    assert len(rows) == 51 and rows[0].count("theta") == 3


def test_check_cli_equals_api(capsys):
    """gearsim check --json prints model.check().to_dict(); the result is SI in its dataset."""
    import gearsim
    path = case_path("paper", "assembly_V.toml")
    assert main(["check", path, "--json"]) == 0
    result = gearsim.load(path).check()
    assert json.loads(capsys.readouterr().out) == json.loads(json.dumps(result.to_dict()))
    ds = result.to_dataset()
    assert ds["outer_radius"].attrs["units"] == "m" and result.summary()["n_dof"] == 138


def test_modal_cli_equals_api(capsys):
    """gearsim modal --json gives model.modal()'s frequencies and labels exactly (and with
    --rigid, model.modal(rigid=True)'s); --convergence gives model.convergence_study's."""
    import numpy as np

    import gearsim
    path = case_path("paper", "assembly_I.toml")
    model = gearsim.load(path)
    for flags, kw in (([], {}), (["--rigid"], {"rigid": True})):
        assert main(["modal", path, "--modes", "12", "--json"] + flags) == 0
        out = json.loads(capsys.readouterr().out)
        api = model.modal(12, **kw)
        np.testing.assert_array_equal(out["frequencies_hz"], api.frequencies_hz)
        assert out["labels"] == api.labels
    assert main(["modal", path, "--convergence", "--modes", "6", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    np.testing.assert_array_equal(out["frequencies_hz"],
                                  model.convergence_study(n_modes=6).frequencies_hz)


def test_modal_result_dataset_and_plots():
    """ModalResult.to_dataset: natural_frequency [Hz] over mode, with labels and shapes; it
    reads back (from_dataset) and draws mode shapes on given axes without a file."""
    import matplotlib.pyplot as plt
    import numpy as np

    import gearsim
    from gearsim.analyses.modal import ModalResult
    res = gearsim.load(case_path("paper", "assembly_I.toml")).modal(8)
    ds = res.to_dataset()
    assert ds["natural_frequency"].attrs["units"] == "Hz" and ds["mode"].values[0] == 1
    back = ModalResult.from_dataset(ds)
    np.testing.assert_array_equal(back.frequencies_hz, res.frequencies_hz)
    assert back.labels == res.labels and back.reference["values"] == res.reference["values"]
    fig, ax = plt.subplots()
    assert back.plot_mode_shape(2, ax) is ax and res.plot_frequencies(ax) is ax
    axes = res.plot_mode_shapes([2, 3])
    assert len([a for a in axes[0].figure.axes if a.collections]) == 2
    own = plt.subplots(1, 2)[1]
    assert list(res.plot_mode_shapes([2, 3], ax=own)) == list(own)
    plt.close("all")
