"""Harmonic balance for :class:`solvers.periodic.PeriodicSystem`.

* :mod:`~solvers.hb.basis` -- coefficient layouts, AFT grid;
* :mod:`~solvers.hb.operator` -- the LTV operator (block-banded convolution) and its solves;
* :mod:`~solvers.hb.aft` -- nonlinear force harmonics and Jacobian by AFT;
* :mod:`~solvers.hb.residual` -- the residual, its derivatives, Hill matrices;
* :mod:`~solvers.hb.solve` -- :func:`solve_ltv`, :func:`sweep_ltv`, :func:`solve_hb`;
* :mod:`~solvers.hb.convergence` -- harmonic-count checks;
* :mod:`~solvers.hb.reduction` -- modal truncation.
"""

from .basis import HarmonicBasis
from .convergence import HarmonicConvergence, check_harmonics, top_energy_fraction
from .operator import LTVOperator, PencilInverse
from .reduction import modal_reduction
from .residual import hb_residual, hill_blocks
from .solve import HBSolution, LTVFrequencySolver, solve_hb, solve_ltv, sweep_ltv

__all__ = ["HarmonicBasis", "LTVOperator", "PencilInverse", "HBSolution", "LTVFrequencySolver", "solve_ltv", "sweep_ltv",
           "solve_hb", "hb_residual",
           "hill_blocks", "check_harmonics", "top_energy_fraction", "HarmonicConvergence",
           "modal_reduction"]
