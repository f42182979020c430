"""The LTI mesh line of an involute pair sits at the working pitch point."""

import math

import numpy as np
import pytest

from gearsim.case.loader import loads_case
from gearsim.elements.mesh.lti import mesh_rows
from gearsim.assembly.lti import build_lti_model

from conftest import case_path


def test_shifted_pair_moment_arms_are_the_base_radii():
    """With profile shifts x1 + x2 != 0 the pair runs at its working pressure angle; the mesh
    force along the line of action then has the moment arm r_b about each centre (the line of
    action is tangent to both base circles). So the theta_z entries of every mesh row are
    +r_b1 and +r_b2 (the drive sense of the convention), to 1e-12 relative."""
    text = open(case_path("spur_pair_involute.toml")).read()
    text = text.replace("profile_shift = -0.25", "profile_shift = 0.1")
    case = loads_case(text, source=case_path("spur_pair_involute.toml"))
    model = build_lti_model(case)
    G = mesh_rows(model.contacts[0], model.centres, model.bodies, model.orientations)
    g1, g2 = case.gears
    rb1 = 0.5 * g1.teeth * g1.module * math.cos(g1.pressure_angle)
    rb2 = 0.5 * g2.teeth * g2.module * math.cos(g2.pressure_angle)
    n1 = model.bodies[0].n_dof
    assert np.allclose(G[:, 5], rb1, rtol=1e-12)
    assert np.allclose(G[:, n1 + 5], rb2, rtol=1e-12)
