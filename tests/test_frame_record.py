"""Stores record whether the carrier-frame terms of planetary sets were on (gearsim.jobs.
frame_record): the HB sweep's checkpoints, the sweep engine's (stability chart, DTE sweep,
run-up batch). Resuming with the other setting is refused with one line; a store written before
the record existed is refused for planetary models unless ``unrecorded_frame_terms`` says how
its points were computed; models without planetary sets keep their definitions (and hashes),
so their old stores resume as before.
"""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path

import numpy as np
import pytest

import gearsim
from gearsim.analyses.hb_sweep import run as hb_run
from gearsim.errors import CaseError
from gearsim.jobs import Axis, Grid, run_sweep
from gearsim.jobs.engine import SweepInterrupted, definition_hash
from gearsim.analyses.frame_record import KEY, frame_record, reconciler, without_record
from gearsim.jobs.store import PartStore

from conftest import interrupt_hb_sweep_after

ROOT = Path(__file__).resolve().parents[1]
THREE = ROOT / "cases" / "planetary" / "three_planet.toml"
RPM = math.pi / 30
KW = dict(modes=14, harmonics=6, torque="50 N*m", stability="none", harmonic_check=False,
          damping=0.02)
SPEEDS = np.array([2000.0, 2200.0, 2400.0]) * RPM


def _load(frame=True):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = gearsim.load(THREE)
    return m if frame else m.with_changes({"planetary[0].carrier_frame_terms": False})


def _interrupted(tmp_path, monkeypatch, model, n=1):
    out = str(tmp_path / "sweep.nc")
    interrupt_hb_sweep_after(monkeypatch, n)
    with pytest.raises(SweepInterrupted):
        model.hb_sweep(SPEEDS, out=out, **KW)
    monkeypatch.setattr(hb_run, "_after_point", lambda pt: None)
    return out


def _make_unrecorded(store: PartStore):
    """Rewrite a store as one written before the record: its definition without the key, its
    parts stamped with that definition's hash."""
    old = store.read_definition()
    legacy = without_record(old)
    records, _ = store.scan(definition_hash(old), 10 ** 6, warn=False)
    store.create(legacy)
    for rec in records.values():
        store.write(rec, definition_hash(legacy))
    return len(records)


def test_hb_sweep_store_records_the_frame_terms_and_refuses_a_mismatch(tmp_path, monkeypatch):
    """The checkpoint's definition says carrier_frame_terms = true; resuming it with the terms
    off is refused in one line naming both settings."""
    model = _load()
    out = _interrupted(tmp_path, monkeypatch, model)
    store = PartStore(out + ".parts")
    assert store.read_definition()[KEY] is True
    with pytest.raises(CaseError) as exc:
        _load(False).hb_sweep(SPEEDS, out=out, resume=True, **KW)
    msg = str(exc.value)
    assert "\n" not in msg and "computed with the carrier-frame terms on, this run has them off" \
        in msg


def test_an_unrecorded_hb_store_is_refused_unless_told(tmp_path, monkeypatch):
    """A store from before the record: refused (saying how to go on); told the wrong setting:
    refused; told unrecorded_frame_terms=True (as this sweep): continued, reusing its point,
    and the result equals the uninterrupted sweep bit for bit."""
    model = _load()
    out = _interrupted(tmp_path, monkeypatch, model)
    assert _make_unrecorded(PartStore(out + ".parts")) == 1
    with pytest.raises(CaseError) as exc:
        model.hb_sweep(SPEEDS, out=out, resume=True, **KW)
    msg = str(exc.value)
    assert "\n" not in msg and "written before sweeps recorded the carrier-frame terms" in msg
    assert "unrecorded_frame_terms=True" in msg and "overwrite=True" in msg
    with pytest.raises(CaseError, match=r"unrecorded_frame_terms=False says .* terms off, this "
                                        r"run has them on"):
        model.hb_sweep(SPEEDS, out=out, resume=True, unrecorded_frame_terms=False, **KW)
    with pytest.raises(CaseError, match=r"^unrecorded_frame_terms = 'yes'"):
        model.hb_sweep(SPEEDS, out=out, resume=True, unrecorded_frame_terms="yes", **KW)
    res = model.hb_sweep(SPEEDS, out=out, resume=True, unrecorded_frame_terms=True, **KW)
    assert res.reused == 1 and len(res.points) == 3
    ref = model.hb_sweep(SPEEDS, **KW)
    for a, b in zip(res.points, ref.points):
        np.testing.assert_array_equal(a.metrics["coefficients"], b.metrics["coefficients"])
    assert json.loads(res.dataset.attrs["sweep_definition"])[KEY] is True


def test_models_without_planetary_sets_keep_their_definitions(tmp_path):
    """No planetary set: nothing recorded (the definition and its hash are those of before), so
    an old store resumes as it did; with a set the record is the model's setting."""
    from test_stability_chart import RIGID_LTV
    plain = gearsim.load(RIGID_LTV)
    assert frame_record(plain) == frame_record(plain.lti) == {}
    assert frame_record(_load()) == {KEY: True}
    assert frame_record(_load(False).lti) == {KEY: False}
    settings = hb_run._settings(torque=None, harmonics=4, nonlinear=False, modes=None,
                                stability="none", stability_modes=4, stability_harmonics=2,
                                harmonic_check=False, orders=2, samples=16, slices=None,
                                contact_damping="linear")
    d = hb_run.sweep_definition(plain.text, settings, SPEEDS, {}, frame_record(plain.lti))
    assert KEY not in d and d == hb_run.sweep_definition(plain.text, settings, SPEEDS, {})


def _square(point):
    return {"y": point["x"] ** 2}


def test_engine_records_and_checks_the_frame_terms(tmp_path):
    """run_sweep(record=frame_record, reconcile=reconciler(...)): recorded in the definition;
    resume with the other setting refused; a result or a checkpoint from before the record
    refused unless unrecorded_frame_terms matches (then finished / continued with its parts).
    The engine itself is generic: a record without a reconcile hook is checked as any other
    part of the definition."""
    grid = Grid((Axis("x", (1.0, 2.0, 3.0), ""),))
    on, off = {KEY: True}, {KEY: False}
    out = str(tmp_path / "a.nc")
    run = run_sweep(_square, grid, out, record=on, reconcile=reconciler(), progress=False)
    assert json.loads(run.dataset.attrs["sweep_definition"])[KEY] is True
    with pytest.raises(CaseError, match="terms on, this run has them off"):
        run_sweep(_square, grid, out, record=off, reconcile=reconciler(), resume=True,
                  progress=False)
    with pytest.raises(CaseError, match=f"resume=True for .*{KEY}"):     # no hook: generic
        run_sweep(_square, grid, out, record=off, resume=True, progress=False)
    assert run_sweep(_square, grid, out, record=on, reconcile=reconciler(), resume=True,
                     progress=False).reused == 3
    old = str(tmp_path / "old.nc")                       # a result written before the record
    run_sweep(_square, grid, old, progress=False)
    with pytest.raises(CaseError, match="written before sweeps recorded"):
        run_sweep(_square, grid, old, record=on, reconcile=reconciler(), resume=True,
                  progress=False)
    got = run_sweep(_square, grid, old, record=on, reconcile=reconciler(True), resume=True,
                    progress=False)
    assert got.reused == 3
    old = str(tmp_path / "parts.nc")                     # its checkpoint only
    run_sweep(_square, grid, old, progress=False, keep_parts=True)
    Path(old).unlink()
    with pytest.raises(CaseError, match="written before sweeps recorded"):
        run_sweep(_square, grid, old, record=on, reconcile=reconciler(), resume=True,
                  progress=False)
    with pytest.raises(CaseError, match="unrecorded_frame_terms=False says"):
        run_sweep(_square, grid, old, record=on, reconcile=reconciler(False), resume=True,
                  progress=False)
    got = run_sweep(_square, grid, old, record=on, reconcile=reconciler(True), resume=True,
                    progress=False)
    assert got.reused == 3 and list(got.dataset["y"].values) == [1.0, 4.0, 9.0]
    with pytest.raises(CaseError, match="^unrecorded_frame_terms = 'yes'"):
        reconciler("yes")
    # no planetary sets (no record): a store without the record resumes as before
    plain = str(tmp_path / "plain.nc")
    run_sweep(_square, grid, plain, progress=False, keep_parts=True)
    Path(plain).unlink()
    from test_stability_chart import RIGID_LTV
    record = frame_record(gearsim.load(RIGID_LTV))
    assert record == {}
    assert run_sweep(_square, grid, plain, record=record, reconcile=reconciler(), resume=True,
                     progress=False).reused == 3


def test_stability_chart_and_dte_sweep_record_the_setting(tmp_path):
    """The stability chart and the DTE sweep of the planetary set store the record."""
    model = _load()
    out = tmp_path / "chart.nc"
    model.stability("3000:3100:2 rpm", modes=4, samples=16, out=str(out), progress=False,
                    first_order=False)
    from gearsim.results.io import load_result
    d = json.loads(load_result(str(out)).attrs["sweep_definition"])
    assert d[KEY] is True
    with pytest.raises(CaseError, match="this run has them off"):
        _load(False).stability("3000:3100:2 rpm", modes=4, samples=16, out=str(out),
                               progress=False, first_order=False, resume=True)


def test_cli_sweep_resume_of_an_unrecorded_store(tmp_path, monkeypatch, capsys):
    """`gearsim sweep --resume` of a store from before the record exits 2 with one line naming
    the flag (--unrecorded-frame-terms on); with it the sweep completes."""
    from gearsim.cli import main
    out = str(tmp_path / "cli.nc")
    args = ["sweep", str(THREE), "--from", "2000rpm", "--to", "2400rpm", "--points", "3",
            "--harmonics", "6", "--modes", "14", "--torque", "50 N*m", "--damping", "0.02",
            "--stability", "none", "--no-harmonic-check", "--out", out]
    count = {"n": 0}

    def stop(pt):
        count["n"] += 1
        if count["n"] == 1:
            raise KeyboardInterrupt
    monkeypatch.setattr(hb_run, "_after_point", stop)
    assert main(args) == 130
    monkeypatch.setattr(hb_run, "_after_point", lambda pt: None)
    assert _make_unrecorded(PartStore(out + ".parts")) == 1
    capsys.readouterr()
    assert main(args + ["--resume"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--unrecorded-frame-terms on" in err[0], err
    assert main(args + ["--resume", "--unrecorded-frame-terms"]) == 0


@pytest.mark.parametrize("command, module, name", [
    (["dte", str(THREE), "--speed", "2000:2400:3rpm"], "dte_grid", "dte_sweep"),
    (["runup", str(THREE), "--from", "2000rpm", "--to", "2400rpm", "--duration", "0.01s",
      "--torque", "10,20 N*m"], "runup_grid", "runup_batch")])
def test_cli_dte_and_runup_sweeps_pass_the_unrecorded_statement(command, module, name,
                                                                tmp_path, monkeypatch):
    """`gearsim dte --speed A:B:N` and `gearsim runup --torque LIST` (the engine sweeps) take
    `--unrecorded-frame-terms [on|off]` as `gearsim sweep` does and hand it to the API call
    (the API's handling is tested above): on, off, and None without the flag; a bad word exits
    2 naming the flag."""
    import importlib
    from gearsim.cli import main
    seen = []

    class Stop(Exception):
        pass

    def fake(model, *a, **kw):
        seen.append(kw.get("unrecorded_frame_terms", "missing"))
        raise Stop
    monkeypatch.setattr(importlib.import_module(f"gearsim.analyses.{module}"), name, fake)
    args = command + ["--out", str(tmp_path / "o")]
    for extra in ([], ["--unrecorded-frame-terms"], ["--unrecorded-frame-terms", "off"]):
        with pytest.raises(Stop):
            main(args + extra)
    assert seen == [None, True, False]
    with pytest.raises(SystemExit) as info:
        main(args + ["--unrecorded-frame-terms", "maybe"])
    assert info.value.code == 2
