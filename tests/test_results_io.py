"""Result files and their plots: ``plot_dataset`` draws on the axes it is given (no file, no
backend switch), ``gearsim plot`` lays out panels and saves; and the CLI's translation of the
library's argument names into flags."""

import json
import os

import matplotlib
import numpy as np
import pytest
import xarray as xr

from gearsim.cli import main, translate
from gearsim.errors import CaseError
from gearsim.results.io import load_result, plot_dataset, plotted_dims, save_result


def _sweep(two_d: bool):
    k = xr.DataArray([1.0, 2.0, 3.0], dims="k", attrs={"units": "N/m"})
    mode = np.arange(1, 3)
    if two_d:
        c = xr.DataArray([0.1, 0.2, 0.3, 0.4], dims="c", attrs={"units": ""})
        f = np.arange(24.0).reshape(3, 4, 2)
        ds = xr.Dataset({"frequency": (("k", "c", "mode"), f, {"units": "Hz"}),
                         "status": (("k", "c"), np.full((3, 4), "ok"))},
                        coords={"k": k, "c": c, "mode": mode})
        ds.attrs["sweep_dims"] = json.dumps(["k", "c"])
    else:
        ds = xr.Dataset({"frequency": (("k", "mode"), np.arange(6.0).reshape(3, 2),
                                       {"units": "Hz"}),
                         "status": ("k", np.array(["ok", "failed", "ok"]))},
                        coords={"k": k, "mode": mode})
        ds.attrs["sweep_dims"] = json.dumps(["k"])
    ds.attrs["case_name"] = "pair"
    return ds


def test_plot_dataset_draws_on_the_given_axes(tmp_path, monkeypatch):
    """One line per mode on the caller's axes, returned; the backend and the folder stay as
    they were."""
    import matplotlib.pyplot as plt
    monkeypatch.chdir(tmp_path)
    backend = matplotlib.get_backend()
    fig, ax = plt.subplots()
    assert plot_dataset(_sweep(False), ax=ax) is ax
    assert len([ln for ln in ax.lines if ln.get_label().startswith("mode")]) == 2
    assert ax.get_xlabel() == "k [N/m]" and ax.get_ylabel() == "frequency [Hz]"
    ax2 = plot_dataset(_sweep(True), sel={"mode": 2})
    assert ax2.figure is not fig and ax2.collections
    assert matplotlib.get_backend() == backend and os.listdir(tmp_path) == []
    plt.close("all")


def test_plot_dataset_without_sweep_dims_and_errors():
    """A plain dataset (Result.to_dataset of a non-sweep result) plots over its own dimension;
    a 2-D sweep with a further dimension needs sel; messages name the arguments."""
    import matplotlib.pyplot as plt
    ds = xr.Dataset({"x": ("frequency", np.arange(4.0))}, coords={"frequency": np.arange(4.0)})
    assert plotted_dims(ds) == ("x", ("frequency",), ())
    plot_dataset(ds)
    with pytest.raises(CaseError, match=r"sel=\{'mode': VALUE\}"):
        plot_dataset(_sweep(True))
    with pytest.raises(CaseError, match="var = 'nope' is not a variable"):
        plot_dataset(_sweep(False), var="nope")
    with pytest.raises(CaseError, match="sel q=1: frequency has no dimension q"):
        plot_dataset(_sweep(False), sel={"q": 1})
    plt.close("all")


def test_result_saved_by_the_api_reopens_and_plots_from_the_cli(tmp_path, capsys):
    """A dataset with a gearsim_result attribute (Result.save) and no sweep_dims is a result
    file; 'gearsim plot' opens it with gearsim.open_result and writes one panel per mode of a
    2-D sweep."""
    import matplotlib.image as mpimg
    import gearsim
    plain = xr.Dataset({"x": ("frequency", np.arange(4.0))},
                       coords={"frequency": np.arange(4.0)}, attrs={"gearsim_result": "thing"})
    path = save_result(plain, str(tmp_path / "plain.nc"))
    assert load_result(path)["x"].values.tolist() == [0, 1, 2, 3]
    assert gearsim.open_result(path).to_dataset()["x"].values.tolist() == [0, 1, 2, 3]
    assert main(["plot", path]) == 0
    two = save_result(_sweep(True), str(tmp_path / "two.nc"))
    assert main(["plot", two]) == 0
    img = mpimg.imread(str(tmp_path / "two.png"))
    assert img.shape[1] > img.shape[0] and img[..., :3].std() > 0.05
    capsys.readouterr()
    assert main(["plot", two, "--sel", "q=1"]) == 2
    assert capsys.readouterr().err.strip() == ("gearsim plot: --sel q=1: frequency has no "
                                               "dimension q; its dimensions: k, c, mode")


def test_translate_library_arguments_into_flags():
    assert translate("a.nc exists: add overwrite=True to replace it, or resume=True to "
                     "complete it") == ("a.nc exists: add --overwrite to replace it, or "
                                        "--resume to complete it")
    assert translate("executor='dask' needs dask") == "--executor dask needs dask"
    assert translate("workers=0 must be a whole number >= 1") == \
        "--workers 0 must be a whole number >= 1"
    flags = {"vary": "--vary", "n_modes": "--modes"}
    assert translate("vary meshes[0].k=1:2: bad", flags) == "--vary meshes[0].k=1:2: bad"
    assert translate("n_modes = 0: must be positive", flags) == "--modes = 0: must be positive"
    # a field path's "key=" and an already translated flag are left alone
    assert translate("meshes[0].out=3 and --resume", {"out": "--out", "resume": "--resume"}) \
        == "meshes[0].out=3 and --resume"
