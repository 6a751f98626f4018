"""Excitation models with an output map in the programs: a calcium state and a static map to activation.

Audu's Wiener form (:class:`~physinv.physiology.audu.AuduActivation`), Hatze's length-dependent
active state (:class:`~physinv.physiology.hatze.HatzeActivation`) and Hatze's two controls
(:class:`~physinv.physiology.hatze.HatzeTwoControlActivation`) drive a linear calcium-type state
(``g``: Audu's g, Hatze's gamma) whose static map gives the force-producing activation ``a``
(``ActivationModel.output_map``). In physinv's programs:

* **Phase II** (exact): the state ``g`` [K, J] is a decision quantity (``physinv.solver.layout``);
  the discretized dynamics and the initial condition are written on it, and
  ``a = response(g, ·, l~)`` is an equality at every sample, so the affine contraction model, the
  equilibrium rows and every cost term keep reading ``a``. Hatze's two controls add the recruitment
  ``r`` [K, J] in [0, 1]: ``a = q0 + r (q(g, l~) - q0)``, the excitation ``u`` being his stimulation
  rate, which drives ``g``.
* **Phase I** (convex): its excitation variable is the *steady activation* ``a_ss`` (the activation a
  held excitation gives at rest), the input of the identified linear model with unit DC gain
  (``physinv.solver.linearize._wiener_data``), bounded per sample by ``activation_range(l~_k)``
  (Hatze's upper bound moves with the fiber length; the range is data). Its excitation is then
  ``steady_excitation(a_ss, l~)`` (:class:`SteadyActivationPhase1`). An excitation cost in Phase I is
  therefore a cost on a_ss (convex); Phase II's is on the excitation itself.

l~ is the rigid-tendon fiber length over the optimal one, from the problem's musculotendon lengths
(``rigid_tendon_force_model``), also for compliant tendons (an approximation there: the fiber is
shorter by the tendon's stretch; floored where the tendon is slack, ``rel_fiber_length``). Phase II's start from Phase I's point: ``g`` the state whose map
gives Phase I's activation (recruitment 1), the excitation that drives it through the exact dynamics
(backward Euler's inverse; IPOPT makes it exact for the scheme).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from physinv.physiology._roots import bracketed_root
from physinv.physiology.contraction import MIN_FIBER_ALONG_TENDON, rigid_tendon_force_model
from physinv.problem import Problem
from physinv.solver.layout import Solution, VariableLayout

__all__ = ["ExcitationState", "SteadyActivationPhase1", "rel_fiber_length"]


def rel_fiber_length(problem: Problem) -> np.ndarray:
    """[K, J] rigid-tendon fiber length / optimal fiber length of ``problem``'s muscles; for compliant
    tendons the same (module docstring) with the musculotendon length floored at l_TS +
    ``MIN_FIBER_ALONG_TENDON`` l_opt: shorter, the compliant tendon is slack and carries no force (its
    force bounds are 0), so the active state there is moot, while the rigid length is undefined."""
    p = problem.muscles
    lmt = np.asarray(problem.lmt, float)
    compliant = ~np.asarray(p.ignore_tendon_compliance, bool)
    if compliant.any():
        floor = np.asarray(p.tendon_slack_length) + MIN_FIBER_ALONG_TENDON * np.asarray(p.optimal_fiber_length)
        lmt = np.where(compliant, np.maximum(lmt, floor), lmt)
    return np.asarray(rigid_tendon_force_model(p, lmt, problem.vmt).norm_fiber_length, float)


@dataclass(frozen=True, eq=False)
class ExcitationState:
    """The calcium state of an output-map activation model on one block (module docstring)."""

    model: Any
    rel_length: np.ndarray  # [K, J]

    @classmethod
    def of(cls, model: Any, problem: Problem) -> "ExcitationState | None":
        """The state of ``model`` on ``problem``; None for models whose state is the activation."""
        if not getattr(model, "output_map", False):
            return None
        return cls(model, rel_fiber_length(problem))

    @property
    def two_controls(self) -> bool:
        return int(getattr(self.model, "n_controls", 1)) == 2

    def layout(self, base: VariableLayout, K: int, J: int) -> VariableLayout:
        """``base`` with the state ``g`` (and the recruitment ``r``) appended."""
        parts = [(s.name, s.rows, s.columns) for s in base] + [("g", K, J)]
        if self.two_controls:
            parts.append(("r", K, J))
        return VariableLayout.of(parts)

    def activation(self, g: Any, u: Any, r: Any = None, lang: Any = None) -> Any:
        """a from the state ``g`` [K, J] (numpy or CasADi), the excitation ``u`` and the recruitment ``r``."""
        length = self.rel_length
        if lang is not None and lang.name == "casadi":
            import casadi as ca

            length = ca.DM(self.rel_length)
        second = r if self.two_controls else u
        return self.model.response(g, second, length)

    def output_residual(self, v: dict[str, Any], lang: Any, K: int, J: int) -> Any:
        """Flat ``a - response(g, ·, l~)`` [K*J] of the split decision vector ``v``."""
        g = lang.matrix(v["g"], K, J)
        u = lang.matrix(v["u"], K, J)
        r = lang.matrix(v["r"], K, J) if self.two_controls else None
        return v["a"] - lang.flat(self.activation(g, u, r, lang))

    def state_of_activation(self, a: np.ndarray) -> np.ndarray:
        """[K, J] state g in [0, 1] whose map (recruitment 1) is the activation ``a`` (clipped to
        the map's range over [0, 1])."""
        a = np.asarray(a, float).reshape(self.rel_length.shape)
        one = np.ones_like(a)

        def out(g: np.ndarray) -> np.ndarray:
            return np.asarray(self.model.response(g, one, self.rel_length), float)

        lo, hi = out(np.zeros_like(a)), out(one)
        target = np.clip(a, lo, hi)
        g, _, _ = bracketed_root(lambda x, active: (out(x) - target, None), np.zeros_like(a), one,
                                 ftol=1e-14, xtol=1e-15)
        return np.clip(g, 0.0, 1.0)

    def start(self, a0: np.ndarray, u0: np.ndarray, scheme: str, ts: float) -> dict[str, np.ndarray]:
        """Phase II start parts (flat): ``g`` from the activations, ``u`` driving it through the exact
        dynamics (its first sample from ``u0``), ``r`` = 1."""
        g = self.state_of_activation(a0)
        u = np.clip(np.asarray(u0, float).reshape(g.shape).copy(), 0.0, 1.0)
        # the backward-Euler inverse for every scheme: a start, which IPOPT makes exact
        u[1:] = self.model.invert(g[1:], (g[1:] - g[:-1]) / ts, return_feasible=True)[0]
        parts = {"g": g.ravel(), "u": u.ravel()}
        if self.two_controls:
            parts["r"] = np.ones(g.size)
        return parts

    def steady_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Flat [K*J] bounds of Phase I's steady activation: the activation range at each sample's l~."""
        lo, hi = self.model.activation_range(self.rel_length)
        shape = self.rel_length.shape
        return (np.broadcast_to(np.asarray(lo, float), shape).ravel().copy(),
                np.broadcast_to(np.asarray(hi, float), shape).ravel().copy())

    def excitation_of_steady(self, a_ss: np.ndarray) -> np.ndarray:
        """Flat excitations whose steady activation at each sample's l~ is ``a_ss`` (flat [K*J])."""
        a_ss = np.asarray(a_ss, float).reshape(self.rel_length.shape)
        return np.asarray(self.model.steady_excitation(a_ss, self.rel_length), float).ravel()


class SteadyActivationPhase1:
    """A Phase I program (``Phase1`` or ``WindowedPhase1``) whose excitation variable is the steady
    activation, with its solution's excitations mapped back (``steady_excitation``). Its multipliers
    are dropped: Phase II has more variables (the state) and starts from the primal point."""

    def __init__(self, program: Any, state: ExcitationState) -> None:
        self.program, self.state = program, state

    def solve(self, **kw: Any) -> Solution:
        sol = self.program.solve(**kw)
        if sol.report.success:
            seg = sol.layout["u"].slice
            a_ss = sol.x[seg].copy()
            sol.x[seg] = self.state.excitation_of_steady(a_ss)
            sol.report.details["steady_activation_range"] = [float(np.min(a_ss)), float(np.max(a_ss))]
        sol.multipliers = None
        return sol

    def __getattr__(self, name: str) -> Any:
        return getattr(self.program, name)
