"""Shared test helpers."""

import os
import textwrap

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CASES = os.path.join(ROOT, "cases")


def case_path(*parts):
    return os.path.join(CASES, *parts)


MINIMAL_PAIR = textwrap.dedent('''
    [materials.steel]
    youngs_modulus = "201 GPa"
    density = "7800 kg/m^3"
    poisson_ratio = 0.28

    [[gears]]
    name = "pinion"
    pressure_angle = "0 deg"
    blank = { outer_radius = "89.4 mm", inner_radius = "19.98 mm", thickness = "6.25 mm" }

    [[gears]]
    name = "wheel"
    pressure_angle = "0 deg"
    blank = { outer_radius = "80 mm", inner_radius = "19.98 mm", thickness = "6.25 mm" }

    [[shafts]]
    gears = ["pinion"]
    lateral_stiffness = "9.43e6 N/m"
    tilt_stiffness = "9.43e4 N*m/rad"
    axial_stiffness = "6.3e8 N/m"

    [[shafts]]
    gears = ["wheel"]
    lateral_stiffness = "9.43e6 N/m"
    tilt_stiffness = "9.43e4 N*m/rad"
    axial_stiffness = "6.3e8 N/m"

    [[meshes]]
    gears = ["pinion", "wheel"]
    stiffness_per_length = "1.0 GN/m^2"
    contact_length = "6.25 mm"
    location = "outer_radius"
''')


@pytest.fixture
def minimal_pair_text():
    return MINIMAL_PAIR


def need_cvode():
    """Skip (or, with GEARSIM_REQUIRE_SUNDIALS=1, fail) when scikits.odes is not importable."""
    from solvers.ode import cvode_available
    ok, why = cvode_available()
    if not ok:
        msg = f"scikits.odes (SUNDIALS CVODE) is not importable: {why}"
        if os.environ.get("GEARSIM_REQUIRE_SUNDIALS") == "1":
            pytest.fail(msg + " and GEARSIM_REQUIRE_SUNDIALS=1")
        pytest.skip(msg)


def interrupt_hb_sweep_after(monkeypatch, n):
    """Ctrl-C (``KeyboardInterrupt``) after the ``n``-th stored point of ``model.hb_sweep``
    (through the sweep's per-point hook); undo with ``monkeypatch.undo()`` or by setting
    ``_after_point`` back."""
    from gearsim.analyses.hb_sweep import run as hb_run
    count = {"n": 0}

    def stop(pt):
        count["n"] += 1
        if count["n"] == n:
            raise KeyboardInterrupt

    monkeypatch.setattr(hb_run, "_after_point", stop)
