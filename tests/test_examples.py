"""The examples in examples/ are the documentation: each runs (in a scratch folder that sees the
shipped cases) and writes its figure."""

import os
import runpy

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
EXAMPLES = {"modes.py": "modes.png", "dte.py": "dte.png", "hb_sweep.py": "hb_sweep.png",
            "stability.py": "stability.png"}


@pytest.mark.parametrize("script", sorted(EXAMPLES))
def test_example_runs_and_writes_its_figure(script, tmp_path, monkeypatch):
    path = os.path.join(ROOT, "examples", script)
    with open(path) as fh:
        assert len(fh.read().splitlines()) <= 15, "examples stay short (<= 15 lines)"
    os.symlink(os.path.join(ROOT, "cases"), tmp_path / "cases")
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    runpy.run_path(path, run_name="__main__")
    figure = tmp_path / EXAMPLES[script]
    assert figure.is_file() and figure.stat().st_size > 5000
