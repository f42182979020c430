"""The dead-zone (clearance) force law: the one definition used by every solver.

A unilateral spring with clearance ``c`` to its back side, relative displacement ``delta``:

.. math::

    h(\\delta) = \\begin{cases} \\delta & \\delta > 0 \\quad\\text{(front contact, branch +1)} \\\\
    0 & -c \\le \\delta \\le 0 \\quad\\text{(open, branch 0)} \\\\
    \\delta + c & \\delta < -c \\quad\\text{(back contact, branch -1)} \\end{cases}

and the spring force is ``k h(delta) + c_v B v`` on a contact branch, 0 when open. A clearance
``c = inf`` or ``c < 0`` means *no back side* (kernels compiled with ``fastmath`` use ``-1``
for that, since they may not see ``inf``).

Each law is written once, as a scalar :func:`numba.njit` function for the compiled kernels
(:mod:`solvers.ode.rhs_kernels`); the ``*_array`` names are the same functions compiled as
NumPy ufuncs (broadcasting, any shape) for the vectorised callers
(:class:`solvers.nonlinear.DeadZoneSprings`, :mod:`solvers.hb.aft`).
"""

from __future__ import annotations

from numba import njit, vectorize


def _contact_branch(delta, clearance):
    if delta > 0.0:
        return 1
    if clearance >= 0.0 and delta < -clearance:
        return -1
    return 0


def _branch_deflection(delta, clearance, branch):
    if branch == 1:
        return delta
    if branch == -1:
        return delta + clearance
    return 0.0


#: Branch of the law at ``delta``: +1 front contact, 0 open, -1 back contact (scalar, njit).
contact_branch = njit(cache=True)(_contact_branch)
#: Spring deflection ``h`` on a given branch (scalar, njit): ``delta``, ``0`` or ``delta + c``.
branch_deflection = njit(cache=True)(_branch_deflection)

#: :func:`contact_branch` as a ufunc (int64 result).
contact_branch_array = vectorize(["int64(float64, float64)"], cache=True)(_contact_branch)
#: :func:`branch_deflection` as a ufunc.
branch_deflection_array = vectorize(["float64(float64, float64, int64)"],
                                    cache=True)(_branch_deflection)


def dead_zone(delta, clearance):
    """``h(delta)`` of the module docstring (arrays broadcast)."""
    return branch_deflection_array(delta, clearance, contact_branch_array(delta, clearance))
