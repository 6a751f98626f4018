"""Cost terms of the muscle-redundancy programs, written once for every back end.

An :class:`Objective` is the user's choice (weights, powers, normalization, quadrature). For a
block it becomes :class:`ObjectiveData` (weight arrays over samples and muscles), and
:func:`objective_terms` builds the terms from the decision quantities in any language: numpy
arrays (reports, checks), cvxpy expressions (Phase I, classical inverse) or CasADi expressions
(Phase II). Only the elementwise weighted power sum differs between languages, so each back end
passes its own ``wsum(weights, x, power)``.

Terms (each summed over samples with quadrature weights q_k and over muscles/actuators):
* ``force``: Σ w_F q_k (F_kj / C_j)^p, p = 2 (default, [P08 eq. 15]) or 3 (Crowninshield–Brand);
  C = Fmax (default), Fmax·l_opt ("volume", ∝ muscle volume) or 1 ("one", forces in N).
* ``excitation``: Σ w_u q_k u_kj²;  ``activation``: Σ w_a q_k a_kj².
* ``actuator``: Σ w_c q_k c_ki² over actuator controls (reserves, residuals, coordinate actuators);
  reserves can get their own weight.
* ``emg``: Σ w_e q_k (u_kj − s_c·EMG_kc)² over the tracked EMG-mapped muscles, scale factors s_c
  decision variables (bounded, or fixed); modes, bands, delays and the weight's meaning in
  :mod:`physinv.emg_tracking`. The "hybrid" mode drops the effort terms of the tracked muscles.

The MocoInverse-compatible cost (:meth:`Objective.mocoinverse`) is ∫ Σ u² over all controls
(muscle excitations and actuator controls, each actuator's control = its force / optimal force),
integrated with the trapezoidal rule on the problem's grid. (Simpson weights — MocoInverse's
Hermite–Simpson quadrature — paired with the trapezoidal or backward-Euler dynamics would reward
excitations that alternate between odd and even samples; on MocoInverse's solution the two
quadratures differ by 0.19 %.)
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any, Callable, Literal

import numpy as np

from physinv.emg_tracking import EmgTerm, EmgTracking, check_emg, emg_term
from physinv.errors import PhysinvInputError
from physinv.problem import Problem

Quadrature = Literal["sum", "trapezoidal", "simpson"]
ForceScale = Literal["max_isometric_force", "volume", "one"]


@dataclass(frozen=True)
class Objective:
    """Weights of the cost terms (0 switches a term off)."""

    force: float = 1.0
    force_power: int = 2
    force_scale: ForceScale = "max_isometric_force"
    excitation: float = 0.0
    activation: float = 0.0
    actuator: float = 1.0
    reserve: float | None = None
    emg_tracking: float = 0.0
    quadrature: Quadrature = "sum"
    emg: EmgTracking = field(default_factory=EmgTracking)

    def __post_init__(self) -> None:
        for name in ("force", "excitation", "activation", "actuator", "emg_tracking"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise PhysinvInputError(f"objective weight {name} must be >= 0, got {v}")
        if self.reserve is not None and not (np.isfinite(self.reserve) and self.reserve >= 0):
            raise PhysinvInputError(f"objective weight reserve must be >= 0, got {self.reserve}")
        if self.force_power not in (2, 3):
            raise PhysinvInputError(f"force_power must be 2 or 3, got {self.force_power}")
        if self.force_scale not in ("max_isometric_force", "volume", "one"):
            raise PhysinvInputError(
                f"force_scale must be 'max_isometric_force', 'volume' or 'one', got {self.force_scale!r}"
            )
        if self.quadrature not in ("sum", "trapezoidal", "simpson"):
            raise PhysinvInputError(f"quadrature must be 'sum', 'trapezoidal' or 'simpson', got {self.quadrature!r}")
        if not isinstance(self.emg, EmgTracking):
            raise PhysinvInputError(f"objective emg must be an EmgTracking, got {type(self.emg).__name__}")
        if self.force + self.excitation + self.activation == 0:
            raise PhysinvInputError("the objective has no muscle term: give force, excitation or activation a weight > 0")

    @staticmethod
    def mocoinverse() -> "Objective":
        """MocoInverse's cost: ∫ Σ u² over muscle excitations and actuator controls, weight 1."""
        return Objective(force=0.0, excitation=1.0, actuator=1.0, reserve=1.0, quadrature="trapezoidal")

    @staticmethod
    def preset(name: str) -> "Objective":
        """Named objectives for the CLI: stress2, stress3, excitation, activation, mocoinverse."""
        presets = {
            "stress2": Objective(),
            "stress3": Objective(force_power=3),
            "excitation": Objective(force=0.0, excitation=1.0),
            "activation": Objective(force=0.0, activation=1.0),
            "mocoinverse": Objective.mocoinverse(),
        }
        if name not in presets:
            raise PhysinvInputError(f"unknown objective {name!r}; choose one of {sorted(presets)}")
        return presets[name]

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def quadrature_weights(kind: Quadrature, K: int, ts: float) -> np.ndarray:
    """[K] weights q_k: 1 ("sum"), trapezoidal or Simpson (odd K; falls back to trapezoidal)."""
    if kind == "sum":
        return np.ones(K)
    q = np.full(K, ts)
    if kind == "simpson" and K % 2 == 1 and K >= 3:
        q = np.full(K, 2.0 * ts / 3.0)
        q[1::2] = 4.0 * ts / 3.0
        q[0] = q[-1] = ts / 3.0
        return q
    q[0] = q[-1] = ts / 2.0
    return q


def force_scale(objective: Objective, problem: Problem) -> np.ndarray:
    """[J] normalizer C of the force term (N, or N·m for 'volume', or 1)."""
    m = problem.muscles
    if objective.force_scale == "max_isometric_force":
        return np.asarray(m.max_isometric_force, float)
    if objective.force_scale == "volume":
        return np.asarray(m.max_isometric_force, float) * np.asarray(m.optimal_fiber_length, float)
    return np.ones(problem.n_muscles)


@dataclass(frozen=True)
class ObjectiveData:
    """Weight arrays for one block (flat, sample-major: index k*J + j or k*A + i)."""

    force_weight: np.ndarray | None  # [K*J] for X = F/C
    force_power: int
    excitation_weight: np.ndarray | None  # [K*J]
    activation_weight: np.ndarray | None  # [K*J]
    actuator_weight: np.ndarray | None  # [K*A]
    emg: EmgTerm | None  # tracked EMG entries and their scale factors (None: no EMG term)
    force_scale: np.ndarray  # [J] C, so that the force term uses F/C


def objective_data(objective: Objective, problem: Problem) -> ObjectiveData:
    """The weights of ``objective`` on ``problem``'s grid, muscles and actuators."""
    K, J, A = problem.n_samples, problem.n_muscles, len(problem.actuators)
    q = quadrature_weights(objective.quadrature, K, problem.sample_period)
    # A block without tracked EMG (e.g. the left leg when only right-leg EMG was recorded) simply
    # has no EMG term; `check_emg_tracking` rejects a whole problem without EMG.
    emg = emg_term(objective, problem, q)
    effort = np.ones(J)
    if emg is not None and objective.emg.mode == "hybrid":
        effort[emg.tracked_muscles] = 0.0  # tracked muscles follow their EMG instead
    kj = lambda w: None if w == 0 else np.outer(q, effort).ravel() * w  # noqa: E731
    act_w = np.full(A, objective.actuator, float)
    if objective.reserve is not None:
        act_w[problem.actuators.is_reserve] = objective.reserve
    actuator_weight = (np.repeat(q, A) * np.tile(act_w, K)) if A and act_w.any() else None
    return ObjectiveData(
        force_weight=kj(objective.force),
        force_power=objective.force_power,
        excitation_weight=kj(objective.excitation),
        activation_weight=kj(objective.activation),
        actuator_weight=actuator_weight,
        emg=emg,
        force_scale=force_scale(objective, problem),
    )


def check_emg_tracking(objective: Objective, problem: Problem) -> None:
    """Raise when ``objective`` uses EMG that ``problem`` (the whole problem, before it is split
    into blocks) cannot give: none mapped to a muscle, raw EMG, inconsistent EMG options."""
    check_emg(objective, problem)


WeightedSum = Callable[[np.ndarray, Any, int], Any]


def objective_terms(data: ObjectiveData, *, force_normalized: Any, activation: Any, excitation: Any,
                    actuator: Any, emg_residual: Any, wsum: WeightedSum) -> dict[str, Any]:
    """The cost terms (name -> expression) from flat decision quantities in any language.

    ``force_normalized`` = F/C, ``emg_residual`` = u[emg.index] − s·e (or None).
    ``wsum(weights, x, power)`` = Σ weights · x**power in the caller's language.
    """
    terms: dict[str, Any] = {}
    if data.force_weight is not None:
        terms["force"] = wsum(data.force_weight, force_normalized, data.force_power)
    if data.excitation_weight is not None:
        terms["excitation"] = wsum(data.excitation_weight, excitation, 2)
    if data.activation_weight is not None:
        terms["activation"] = wsum(data.activation_weight, activation, 2)
    if data.actuator_weight is not None and actuator is not None:
        terms["actuator"] = wsum(data.actuator_weight, actuator, 2)
    if data.emg is not None and data.emg.weight is not None and emg_residual is not None:
        terms["emg"] = wsum(data.emg.weight, emg_residual, 2)
    return terms


def numpy_wsum(w: np.ndarray, x: np.ndarray, p: int) -> float:
    """Σ w·|x|^p with numpy."""
    return float(np.sum(w * np.abs(x) ** p))
