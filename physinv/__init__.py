"""physinv: the physiological inverse of measured human motion.

Measured kinematics + net joint moments + a musculoskeletal model -> muscle excitations,
activations and forces, by a convex Phase I (globally linearized physiology, cvxpy/Clarabel)
that hot-starts the exact nonconvex Phase II (CasADi/IPOPT) [Pipeleers et al. 2008].
"""
from __future__ import annotations

__version__ = "0.1.0"
