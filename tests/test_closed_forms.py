"""LTI modes of small rigid-gear systems against closed forms derived by hand.

Coordinates "held" to isolate a sub-system are removed from the assembled M and K (an exact
constraint). Tolerance 1e-9 relative: eigensolver round-off on matrices of condition ~1e6.
"""

import math

import numpy as np
import pytest

from gearsim.case.loader import loads_case
from gearsim.analyses.modal import run_modal
from gearsim.assembly.lti import build_lti_model
from solvers.eigen import undamped_modes

RO, RI, T, RHO = 0.0894, 0.01998, 0.00625, 7800.0
MASS = RHO * math.pi * (RO**2 - RI**2) * T
IZZ = 0.5 * MASS * (RO**2 + RI**2)
IXX = MASS * (3 * (RO**2 + RI**2) + T**2) / 12
KPL, GAMMA = 1.0e9, 6.25e-3
KM = KPL * GAMMA


def pair_case(lateral, tilt, axial, torsional="free", helix=0.0, gears=2, mesh=True):
    g = ""
    hands = ["right", "left"]
    for i in range(gears):
        g += f'''
[[gears]]
name = "g{i}"
pressure_angle = "0 deg"
helix_angle = "{helix} deg"
hand = "{hands[i]}"
blank = {{ outer_radius = "{RO * 1e3} mm", inner_radius = "{RI * 1e3} mm", thickness = "{T * 1e3} mm" }}

[[shafts]]
gears = ["g{i}"]
lateral_stiffness = "{lateral} N/m"
tilt_stiffness = "{tilt} N*m/rad"
axial_stiffness = "{axial} N/m"
torsional_stiffness = "{torsional if torsional == 'free' else str(torsional) + ' N*m/rad'}"
'''
    m = f'''
[[meshes]]
gears = ["g0", "g1"]
stiffness_per_length = "{KPL} N/m^2"
contact_length = "{GAMMA * 1e3} mm"
location = "outer_radius"
''' if mesh else ""
    head = '''
[materials.steel]
youngs_modulus = "201 GPa"
density = "7800 kg/m^3"
poisson_ratio = 0.28
'''
    return build_lti_model(loads_case(head + g + m))


def freqs(model, keep=None):
    """Angular natural frequencies; ``keep`` = rigid coordinate indices (0..5) kept free on
    every gear, the others held (rows and columns removed)."""
    if keep is None:
        return run_modal(model).frequencies_hz * 2 * math.pi
    idx = np.concatenate([model.gear_dofs(i)[list(keep)] for i in range(len(model.bodies))])
    K = model.stiffness()[np.ix_(idx, idx)]
    M = model.M[np.ix_(idx, idx)]
    return undamped_modes(K, M).omega


def test_gear_on_its_shaft():
    """One rigid gear on springs: sqrt(k_lat/m) (twice), sqrt(k_ax/m), sqrt(k_tilt/I_xx)
    (twice), sqrt(k_tor/I_zz), with m and I of the annulus in closed form."""
    kl, kt, ka, kr = 9.43e6, 9.43e4, 6.3e8, 2.0e5
    w = np.sort(freqs(pair_case(kl, kt, ka, kr, gears=1, mesh=False)))
    expected = np.sort(np.sqrt([kl / MASS, kl / MASS, ka / MASS, kt / IXX, kt / IXX, kr / IZZ]))
    assert np.allclose(w, expected, rtol=1e-9)


def test_torsional_pair():
    """Torsion free, all else held: a 0 Hz rotation and the mesh mode
    omega^2 = k (r1^2/J1 + r2^2/J2)."""
    w = freqs(pair_case(0, 0, 0), keep=[5])
    assert w[0] == 0.0
    assert w[1] == pytest.approx(math.sqrt(KM * 2 * RO**2 / IZZ), rel=1e-9)


def test_in_plane_four_dof_pair():
    """Spur, zero pressure angle, identical gears; out-of-plane held. Coordinates y, theta_z
    of each gear with delta = y1 - y2 + r (th1 + th2). Symmetric motion: 0 and sqrt(kl/m).
    Antisymmetric (y1 = -y2 = y, th1 = th2 = th): M = diag(m, J), K = [[kl + 2k, 2kr],
    [2kr, 2kr^2]] (the x motions give sqrt(kl/m) twice more)."""
    kl = 9.43e6
    w = freqs(pair_case(kl, 0, 0), keep=[0, 1, 5])
    k, r, m, J = KM, RO, MASS, IZZ
    a, b, c = m * J, -(m * 2 * k * r**2 + J * (kl + 2 * k)), 2 * kl * k * r**2
    disc = math.sqrt(b * b - 4 * a * c)
    anti = sorted([math.sqrt((-b - disc) / (2 * a)), math.sqrt((-b + disc) / (2 * a))])
    lateral = math.sqrt(kl / m)
    expected = sorted([0.0, lateral, lateral, lateral] + anti)
    assert np.allclose(w, expected, rtol=1e-9)
    # the paper's assembly I values (347 and 928 Hz) come from exactly this sub-system
    assert anti[0] / (2 * math.pi) == pytest.approx(347, rel=0.01)
    assert anti[1] / (2 * math.pi) == pytest.approx(928, rel=0.01)


def test_helical_pair_axial_coupling():
    """Helix 20 deg, zero pressure angle: the mesh normal has an axial part sin(beta), so
    delta = cos(beta) r (th1 + th2) + sin(beta) (z1 - z2) (lateral and tilt held). Symmetric
    motion (z1 = z2, th1 = -th2): 0 and sqrt(ka/m). Antisymmetric: M = diag(m, J),
    K = [[ka + 2k s^2, 2k s c r], [2k s c r, 2k c^2 r^2]]."""
    ka = 6.3e8
    beta = math.radians(20)
    w = freqs(pair_case(0, 0, ka, helix=20), keep=[2, 5])
    s, c, k, r, m, J = math.sin(beta), math.cos(beta), KM, RO, MASS, IZZ
    K = np.array([[ka + 2 * k * s * s, 2 * k * s * c * r], [2 * k * s * c * r, 2 * k * c * c * r * r]])
    anti = np.sqrt(np.linalg.eigvals(np.linalg.solve(np.diag([m, J]), K)).real)
    expected = np.sort(np.concatenate([[0.0, math.sqrt(ka / m)], anti]))
    assert np.allclose(w, expected, rtol=1e-9)
    # the coupling matters: the axial mode moves away from sqrt(ka/m)
    assert abs(anti.max() / math.sqrt(ka / m) - 1) > 1e-3
    # and disappears for a spur pair
    w0 = freqs(pair_case(0, 0, ka, helix=0), keep=[2, 5])
    assert np.sum(np.isclose(w0, math.sqrt(ka / m), rtol=1e-9)) == 2
