"""The public API as one piece: one way to load, one way to edit, one meaning of damping, and the
same result protocol from every analysis (to_dataset in SI, save/open_result, summary,
plot_*(ax) drawing on the given axes)."""

import inspect
import os

import matplotlib
import numpy as np
import pytest

import gearsim
from gearsim.model import ANALYSES, Model
from gearsim.results.base import Result

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SPUR = os.path.join(ROOT, "cases", "spur_pair_involute.toml")
ASSEMBLY_I = os.path.join(ROOT, "cases", "paper", "assembly_I.toml")


def test_load_from_path_text_and_dict_is_the_same_case():
    a = gearsim.load(SPUR)
    with open(SPUR) as fh:
        text = fh.read()
    b = gearsim.load(text)
    c = gearsim.load(a.raw)
    import dataclasses
    assert dataclasses.replace(a.case, source=None) == b.case == c.case
    assert a.text == text and a.path == SPUR and b.path is None
    np.testing.assert_array_equal(a.lti.stiffness(), c.lti.stiffness())
    with pytest.raises(gearsim.CaseError, match="does not exist"):
        gearsim.load("no/such/case.toml")


def test_with_changes_edits_through_field_paths_and_leaves_the_original():
    m = gearsim.load(ASSEMBLY_I)
    k0 = m.case.meshes[0].stiffness_per_length
    stiffer = m.with_changes({"meshes[0].stiffness_per_length": f"{2 * k0} N/m^2"})
    assert stiffer.case.meshes[0].stiffness_per_length == pytest.approx(2 * k0, rel=1e-15)
    assert m.case.meshes[0].stiffness_per_length == k0
    f0, f1 = m.modal().frequencies_hz, stiffer.modal().frequencies_hz
    assert np.all(f1 >= f0 * (1 - 1e-9)) and np.max(f1 / np.maximum(f0, 1) - 1) > 0.02
    with pytest.raises(gearsim.CaseError, match="meshes"):
        m.with_changes({"meshes[7].stiffness_per_length": "1 N/m^2"})


def test_damping_is_the_modal_ratio_everywhere():
    """``damping=`` is ``[damping] modal_ratio``: the same model whichever route gives it."""
    m = gearsim.load(SPUR)
    a = m.with_damping(0.03)
    b = m.with_changes({"damping.modal_ratio": 0.03})
    assert a.case == b.case and a.case.modal_damping_ratio == 0.03
    assert m.with_damping(None) is m
    assert m.with_damping(0.03) is a and m.with_damping("0.03") is a   # read once per ratio
    assert m.with_damping(0.04).case.modal_damping_ratio == 0.04
    import pickle
    assert "_damped" not in pickle.loads(pickle.dumps(m)).__dict__     # a cache, not sent
    kw = dict(max_frequency="20 kHz", progress=False)
    d1 = m.dte("3000 rpm", "150 N*m", damping=0.03, **kw)
    d2 = b.dte("3000 rpm", "150 N*m", **kw)
    np.testing.assert_array_equal(d1.dte["mesh1"], d2.dte["mesh1"])
    with pytest.raises(gearsim.CaseError, match=r"damping = 1\.5"):
        m.with_damping(1.5)


def test_every_analysis_is_a_documented_model_method():
    for name, where in ANALYSES.items():
        func = getattr(Model, name)
        assert callable(func) and func.__doc__, name
        params = list(inspect.signature(func).parameters)
        assert params[0] == "model", (name, params)
    m = gearsim.load(ASSEMBLY_I)
    assert "n_modes" in inspect.signature(m.modal).parameters     # bound: the model is given


def _spur():
    return gearsim.load(SPUR).with_damping(0.02)


CHEAP = {
    "check": lambda: gearsim.load(ASSEMBLY_I).check(),
    "modal": lambda: gearsim.load(ASSEMBLY_I).modal(n_modes=6),
    "frf": lambda: gearsim.load(ASSEMBLY_I).frf("gear1:80mm,0deg", "gear2:80mm,180deg",
                                                "100:2000:50 Hz", damping=0.02),
    "static_te": lambda: gearsim.load(SPUR).static_te("150 N*m", samples=16),
    "dte": lambda: _spur().dte("3000 rpm", "150 N*m", max_frequency="20 kHz", progress=False),
    "hb_sweep": lambda: _spur().hb_sweep("3000:6000:4 rpm", harmonics=5, stability="none",
                                         harmonic_check=False, progress=False),
    "campbell": lambda: gearsim.load(SPUR).campbell("0:20000:4 rpm", n_modes=4,
                                                    progress=False),
    "stability": lambda: _spur().stability("20000:40000:3 rpm", samples=8, modes=4,
                                           progress=False),
    "study": lambda: gearsim.load(ASSEMBLY_I).study(
        {"meshes[0].stiffness_per_length": "0.5:1:2 GN/m^2"}, n_modes=4, progress=False),
}


@pytest.mark.parametrize("name", sorted(CHEAP))
def test_result_protocol(name, tmp_path):
    """Each analysis returns a Result whose dataset carries units, which saves and opens back
    as the same class, whose summary is plain data, and whose plots draw on the axes given."""
    matplotlib.use("Agg")          # tests may choose the backend; the library never does
    import matplotlib.pyplot as plt
    res = CHEAP[name]()
    assert isinstance(res, Result) and res.kind
    ds = res.to_dataset()
    for var in ds.data_vars:
        # floats carry units; counts, flags and labels need none
        assert "units" in ds[var].attrs or ds[var].dtype.kind in "OUSbiu", (name, var)
    summary = res.summary()
    assert isinstance(summary, dict) and summary
    assert res._repr_html_().startswith("<b>")
    back = gearsim.open_result(res.save(tmp_path / f"{name}.nc"))
    if hasattr(type(res), "from_dataset"):
        assert type(back) is type(res)
    plots = [n for n, f in inspect.getmembers(type(res), inspect.isfunction)
             if n.startswith("plot_")]
    for p in plots:
        sig = inspect.signature(getattr(res, p))
        if any(v.default is inspect.Parameter.empty and v.kind is v.POSITIONAL_OR_KEYWORD
               for k, v in sig.parameters.items() if k != "ax"):
            continue               # needs a choice (a mode number, ...): tested with its class
        if p == "plot_mode_shapes":
            continue               # several axes: tested in test_cli
        fig, ax = plt.subplots()
        assert getattr(res, p)(ax=ax) is ax, (name, p)
        plt.close(fig)
