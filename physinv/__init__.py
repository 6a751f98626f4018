"""physinv: the physiological inverse of measured human motion.

Measured kinematics + net joint moments + a musculoskeletal model -> muscle excitations,
activations and forces, by a convex Phase I (globally linearized physiology, cvxpy/Clarabel)
that hot-starts the exact nonconvex Phase II (CasADi/IPOPT) [Pipeleers et al. 2008].

The public names below are imported lazily, so ``import physinv`` (and ``physinv --help``) stays
fast; ``from physinv import solve`` loads the solvers.
"""
from __future__ import annotations

from physinv.lazy import lazy_exports

__version__ = "0.1.0"

_EXPORTS = {
    "Problem": "physinv.problem",
    "Actuators": "physinv.problem",
    "EMG": "physinv.problem",
    "Settings": "physinv.settings",
    "Objective": "physinv.objective",
    "solve": "physinv.solver.pipeline",
    "Result": "physinv.result",
    "PhysinvError": "physinv.errors",
    "PhysinvInputError": "physinv.errors",
    "identify_activation": "physinv.solver.linearize",
    "linearize_contraction": "physinv.solver.linearize",
    "run_random_starts": "physinv.experiments.random_starts",
    "make_problem": "physinv.experiments.synthetic",
}
__all__ = sorted(_EXPORTS) + ["__version__"]
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())
