"""Case files: every shipped case loads; every kind of bad input gets a one-line error naming
its field; random cases never produce a traceback."""

import glob
import os
import tomllib

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import tomli_w

from gearsim.case.fields import set_fields
from gearsim.case.loader import load_case, load_case_dict, loads_case
from gearsim.errors import CaseError

from conftest import CASES, MINIMAL_PAIR


@pytest.mark.parametrize("path", sorted(glob.glob(os.path.join(CASES, "**", "*.toml"),
                                               recursive=True)))
def test_shipped_cases_load(path):
    case = load_case(path)
    assert case.gears and case.name


@pytest.mark.parametrize("path", sorted(glob.glob(os.path.join(CASES, "**", "*.toml"),
                                               recursive=True)))
def test_dict_tomli_w_text_gives_the_same_case(path):
    """The dict route and the stored text agree: a shipped case read as a dict
    (``load_case_dict``), and the dict written by ``tomli_w.dumps`` and read again, give the
    same Case as the file (the text stored with a result is exactly this dump)."""
    with open(path, "rb") as fh:
        raw = tomllib.load(fh)
    case = load_case(path)
    text = tomli_w.dumps(raw)
    assert tomllib.loads(text) == raw
    assert load_case_dict(raw, source=path) == case
    assert loads_case(text, source=path) == case


def test_edited_dict_equals_edited_text():
    """An edit through a field path (``set_fields``) gives the case of the same edit made in the
    TOML text, also after a ``tomli_w`` round trip."""
    raw = tomllib.loads(MINIMAL_PAIR)
    edited = set_fields(raw, {"meshes[0].stiffness_per_length": "2.5 GN/m^2",
                              "gears[wheel].blank.outer_radius": "81 mm"})
    text = MINIMAL_PAIR.replace('stiffness_per_length = "1.0 GN/m^2"',
                                'stiffness_per_length = "2.5 GN/m^2"')
    text = text.replace('outer_radius = "80 mm"', 'outer_radius = "81 mm"')
    assert text != MINIMAL_PAIR
    case = loads_case(text)
    assert load_case_dict(edited) == case
    assert loads_case(tomli_w.dumps(edited)) == case
    assert case.meshes[0].stiffness_per_length == pytest.approx(2.5e9)


def test_minimal_pair_values_in_si():
    case = loads_case(MINIMAL_PAIR)
    g = case.gear("pinion")
    assert g.blank.outer_radius == pytest.approx(0.0894)
    assert g.material.youngs_modulus == pytest.approx(201e9)
    assert case.meshes[0].stiffness_per_length == pytest.approx(1e9)
    assert case.shafts[0].direct["tilt_stiffness"] == pytest.approx(9.43e4)


def _edit(old, new, text=MINIMAL_PAIR):
    assert old in text, old
    return text.replace(old, new, 1)


BAD = [
    # (description, edited text, fragment that must appear in the one-line message)
    ("missing field", _edit('stiffness_per_length = "1.0 GN/m^2"\n', ""),
     "meshes[0].stiffness_per_length is missing"),
    ("wrong unit", _edit('outer_radius = "89.4 mm"', 'outer_radius = "89.4 kg"'),
     "gears[0].blank.outer_radius = 89.4 kg has the wrong unit"),
    ("no unit", _edit('outer_radius = "89.4 mm"', "outer_radius = 89.4"),
     "gears[0].blank.outer_radius = 89.4 needs a unit"),
    ("negative stiffness", _edit('lateral_stiffness = "9.43e6 N/m"', 'lateral_stiffness = "-9.43e6 N/m"'),
     "shafts[0].lateral_stiffness = -9.43e6 N/m must not be negative"),
    ("inner >= outer", _edit('inner_radius = "19.98 mm", thickness = "6.25 mm" }\n\n[[shafts]]',
                             'inner_radius = "95 mm", thickness = "6.25 mm" }\n\n[[shafts]]'),
     "gears[1].blank.inner_radius = 95 mm must be smaller than outer_radius = 80 mm"),
    ("unknown gear in mesh", _edit('gears = ["pinion", "wheel"]', 'gears = ["pinion", "whele"]'),
     "meshes[0].gears names whele, which is not a gear"),
    ("non-integer teeth", _edit('name = "pinion"', 'name = "pinion"\n    teeth = 20.5\n    module = "3 mm"'),
     "gears[0].teeth = 20.5 must be a whole number"),
    ("hole outside annulus", _edit('thickness = "6.25 mm" }\n\n[[gears]]',
                                   'thickness = "6.25 mm", holes = [{radial_position = "80 mm", '
                                   'radius = "20 mm"}] }\n\n[[gears]]'),
     "gears[0].blank.holes[0]"),
    ("overlapping holes", _edit('thickness = "6.25 mm" }\n\n[[gears]]',
                                'thickness = "6.25 mm", holes = [{radial_position = "55 mm", '
                                'radius = "15 mm"}, {radial_position = "55 mm", angle = "20 deg", '
                                'radius = "15 mm"}] }\n\n[[gears]]'),
     "gears[0].blank.holes[0] and gears[0].blank.holes[1] overlap"),
    ("typo in a field name", _edit("poisson_ratio = 0.28", "poisson_ration = 0.28"),
     "materials.steel.poisson_ration: unknown field"),
    ("poisson out of range", _edit("poisson_ratio = 0.28", "poisson_ratio = 0.7"),
     "materials.steel.poisson_ratio = 0.7 must be <= 0.5"),
    ("unknown material", _edit('name = "pinion"', 'name = "pinion"\n    material = "brass"'),
     "gears[0].material = brass is not a defined material"),
    ("same hand helical", _edit('name = "pinion"', 'name = "pinion"\n    helix_angle = "20 deg"',
                                _edit('name = "wheel"', 'name = "wheel"\n    helix_angle = "20 deg"')),
     "both right-handed"),
    ("duplicate gear name", _edit('name = "wheel"', 'name = "pinion"'),
     "the name 'pinion' is used more than once"),
    ("gear meshing itself", _edit('gears = ["pinion", "wheel"]', 'gears = ["pinion", "pinion"]'),
     "cannot mesh with itself"),
    ("helix too large", _edit('name = "pinion"', 'name = "pinion"\n    helix_angle = "50 deg"'),
     "gears[0].helix_angle = 50 deg must be below 45 deg"),
    ("bad body model", _edit('name = "pinion"', 'name = "pinion"\n    body = { model = "jelly" }'),
     "gears[0].body.model = jelly must be one of rigid, plate, ring, fe"),
    ("bad toml", "[[gears]\nname=", "not valid TOML"),
    ("no gears", "[materials.steel]\nyoungs_modulus = \"201 GPa\"\ndensity = \"7800 kg/m^3\"\n"
                 "poisson_ratio = 0.3\n", "gears is missing"),
    ("string for number", _edit("poisson_ratio = 0.28", 'poisson_ratio = "0.28"'),
     "materials.steel.poisson_ratio = 0.28 must be a number"),
    ("shaft names unknown gear", _edit('gears = ["wheel"]', 'gears = ["idler"]'),
     "shafts[1].gears names idler, which is not a gear"),
    ("contact line off the face", _edit('contact_length = "6.25 mm"', 'contact_length = "6.25 mm"\n'
                                        'offset = "2 mm"'),
     "meshes[0].offset = 2 mm"),
]


@pytest.mark.parametrize("what, text, fragment", BAD, ids=[b[0] for b in BAD])
def test_bad_input_names_the_field(what, text, fragment):
    with pytest.raises(CaseError) as info:
        loads_case(text)
    problems = info.value.problems
    assert any(fragment in p for p in problems), problems
    for p in problems:
        assert "\n" not in p and "Traceback" not in p


def test_all_problems_reported_at_once():
    text = _edit('outer_radius = "89.4 mm"', 'outer_radius = "89.4 kg"',
                 _edit('gears = ["pinion", "wheel"]', 'gears = ["pinion", "whele"]'))
    with pytest.raises(CaseError) as info:
        loads_case(text)
    assert len(info.value.problems) >= 2
    assert "2 problems" in str(info.value) or "problems:" in str(info.value)


def test_loop_that_does_not_close_is_rejected():
    text = MINIMAL_PAIR + '''
[[gears]]
name = "idler"
pressure_angle = "0 deg"
blank = { outer_radius = "50 mm", inner_radius = "10 mm", thickness = "6.25 mm" }

[[meshes]]
gears = ["wheel", "idler"]
line_of_centres_angle = "90 deg"
stiffness_per_length = "1 GN/m^2"
location = "outer_radius"

[[meshes]]
gears = ["idler", "pinion"]
line_of_centres_angle = "180 deg"
stiffness_per_length = "1 GN/m^2"
location = "outer_radius"
'''
    with pytest.raises(CaseError, match="does not close"):
        loads_case(text)


def test_missing_file_is_one_line():
    with pytest.raises(CaseError, match="does not exist"):
        load_case("/nonexistent/case.toml")


# ------------------------------------------------------------------ property-based
BASE = tomllib.loads(MINIMAL_PAIR)

scalar = st.one_of(st.none(), st.booleans(), st.integers(-10**6, 10**6),
                   st.floats(allow_nan=True, allow_infinity=True),
                   st.text(max_size=12),
                   st.sampled_from(["89.4 mm", "-3 mm", "0 mm", "1 GPa", "20 deg", "1e400 m",
                                    "3 kg", "nan", "rigid", "free", "10 N/m", "pinion", "wheel"]))
value = st.recursive(scalar, lambda c: st.one_of(st.lists(c, max_size=3),
                                                 st.dictionaries(st.text(max_size=8), c, max_size=3)),
                     max_leaves=6)


def _paths(obj, prefix=()):
    yield prefix
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _paths(v, prefix + (i,))


ALL_PATHS = [p for p in _paths(BASE) if p]


def _set(obj, path, new):
    import copy
    obj = copy.deepcopy(obj)
    cur = obj
    for k in path[:-1]:
        cur = cur[k]
    cur[path[-1]] = new
    return obj


def _to_toml(obj) -> str:
    """Tiny TOML writer for the mutated dicts (inline tables everywhere)."""
    import json

    def val(v):
        if v is None:
            return '""'
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, float):
            if v != v:
                return "nan"
            if v in (float("inf"), float("-inf")):
                return "inf" if v > 0 else "-inf"
            return repr(v)
        if isinstance(v, int):
            return str(v)
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, list):
            return "[" + ", ".join(val(x) for x in v) + "]"
        if isinstance(v, dict):
            return "{" + ", ".join(f"{json.dumps(k)} = {val(x)}" for k, x in v.items()) + "}"
        raise TypeError(v)
    return "\n".join(f"{json.dumps(k)} = {val(v)}" for k, v in obj.items())


@settings(max_examples=int(os.environ.get("GEARSIM_HYPOTHESIS_EXAMPLES", "300")), deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(st.sampled_from(ALL_PATHS), value), min_size=1, max_size=3))
def test_random_cases_never_traceback(edits):
    """The loader either returns a case or raises CaseError; nothing else escapes. A case that
    loads also builds its model and solves its modes."""
    data = BASE
    for path, new in edits:
        try:
            data = _set(data, path, new)
        except (KeyError, IndexError, TypeError):
            continue
    text = _to_toml(data)
    try:
        case = loads_case(text)
    except CaseError as exc:
        assert exc.problems and all(isinstance(p, str) and p for p in exc.problems)
        return
    import numpy as np
    from gearsim.assembly.lti import build_lti_model
    from gearsim.analyses.modal import run_modal
    result = run_modal(build_lti_model(case))
    assert np.all(np.isfinite(result.frequencies_hz))
