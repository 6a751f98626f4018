"""Solve settings, declared once with their allowed values (one error type for bad ones)."""
from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields, replace
from typing import Any

import numpy as np

from physinv.errors import PhysinvInputError
from physinv.objective import Objective
from physinv.physiology.activation import DeGrooteFreglyActivation, HeActivation, LinearActivation
from physinv.physiology.discretization import DEFAULT_SCHEME, SCHEMES

ACTIVATION_KINDS = ("degroote_fregly", "he", "linear")
PHASES = ("phase1", "phase2", "classical")


@dataclass(frozen=True)
class Settings:
    """How to solve a problem.

    Attributes:
        objective: cost terms and weights (default Σ (F/Fmax)² + Σ actuator control²).
        activation: activation dynamics of Phase II: "degroote_fregly" (OpenSim 4.6, default, the
            same physiology as MocoInverse), "he" (He et al. 1991, [P08]) or "linear".
        smoothing: tanh smoothing b of the DeGrooteFregly model (OpenSim 4.6 default 0.1).
        time_constants: (τ_act, τ_deact) in s for every muscle, overriding the problem's.
        scheme: discretization shared by identification and Phase II.
        initial: "steady" (a(t0) = u(t0), as MocoInverse), "free" or "periodic".
        identification_order: order of the identified linear activation model used in Phase I
            (1, as chosen in [P08]; 2 is available).
        phases: which programs to run, any of "phase1", "phase2", "classical".
        reserves: add a reserve (optimal force in N·m) to every muscle-driven dof lacking one;
            None keeps the problem's actuators as they are.
        time_limit_s: wall-time limit per phase and block (s), None for none.
        parallel: solve blocks in parallel processes: True, False or "auto" (when it pays).
        ipopt_options: extra IPOPT options for Phase II (validated by IPOPT itself).
        seed: seed of the identification experiment's signals.
        contraction: Phase II's contraction model: "affine" (the line F = v + w·a, exact for
            rigid tendons, as [P08]) or "exact" (compliant tendons get the implicit
            normalized-tendon-force dynamics of De Groote et al. 2016).
    """

    objective: Objective = field(default_factory=Objective)
    activation: str = "degroote_fregly"
    smoothing: float = 0.1
    time_constants: tuple[float, float] | None = None
    scheme: str = DEFAULT_SCHEME
    initial: str = "steady"
    identification_order: int = 1
    phases: tuple[str, ...] = ("phase1", "phase2")
    reserves: float | None = None
    time_limit_s: float | None = None
    parallel: bool | str = "auto"
    ipopt_options: dict[str, Any] = field(default_factory=dict)
    seed: int = 0
    contraction: str = "affine"

    def __post_init__(self) -> None:
        if self.activation not in ACTIVATION_KINDS:
            raise PhysinvInputError(f"activation must be one of {ACTIVATION_KINDS}, got {self.activation!r}")
        if self.scheme not in SCHEMES:
            raise PhysinvInputError(f"scheme must be one of {SCHEMES}, got {self.scheme!r}")
        if self.scheme == "exact_zoh" and self.activation == "degroote_fregly":
            raise PhysinvInputError("scheme 'exact_zoh' has no closed form for the DeGrooteFregly model; use 'backward_euler' or 'midpoint'")
        if self.initial not in ("steady", "free", "periodic"):
            raise PhysinvInputError(f"initial must be 'steady', 'free' or 'periodic', got {self.initial!r}")
        if self.identification_order not in (1, 2):
            raise PhysinvInputError(f"identification_order must be 1 or 2, got {self.identification_order}")
        bad = [p for p in self.phases if p not in PHASES]
        if bad or not self.phases:
            raise PhysinvInputError(f"phases must be a non-empty subset of {PHASES}, got {self.phases}")
        if "phase2" in self.phases and "phase1" not in self.phases:
            raise PhysinvInputError("phase2 is hot-started by phase1: include 'phase1' in phases")
        if self.time_constants is not None:
            ta, td = self.time_constants
            if not (ta > 0 and td > 0):
                raise PhysinvInputError(f"time_constants must be positive seconds, got {self.time_constants}")
        if not (np.isfinite(self.smoothing) and self.smoothing > 0):
            raise PhysinvInputError(f"smoothing must be positive, got {self.smoothing}")
        if self.time_limit_s is not None and not self.time_limit_s > 0:
            raise PhysinvInputError(f"time_limit_s must be positive, got {self.time_limit_s}")
        if self.reserves is not None and not self.reserves > 0:
            raise PhysinvInputError(f"reserves must be a positive optimal force (N·m), got {self.reserves}")
        if self.contraction not in ("affine", "exact"):
            raise PhysinvInputError(f"contraction must be 'affine' or 'exact', got {self.contraction!r}")
        if self.parallel not in (True, False, "auto"):
            raise PhysinvInputError(f"parallel must be True, False or 'auto', got {self.parallel!r}")

    def replace(self, **changes: Any) -> "Settings":
        unknown = set(changes) - {f.name for f in fields(self)}
        if unknown:
            raise PhysinvInputError(f"unknown settings {sorted(unknown)}; known: {[f.name for f in fields(self)]}")
        return replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["objective"] = self.objective.to_dict()
        d["phases"] = list(self.phases)
        return d


def activation_model(kind: str, tau_act: Any, tau_deact: Any, smoothing: float = 0.1) -> Any:
    """The activation dynamics ``kind`` with per-muscle time constants (s).

    The linear model has a single time constant: the activation one.
    """
    if kind == "he":
        return HeActivation(tau_act=tau_act, tau_deact=tau_deact)
    if kind == "degroote_fregly":
        return DeGrooteFreglyActivation(tau_act=tau_act, tau_deact=tau_deact, smoothing=smoothing)
    if kind == "linear":
        return LinearActivation(tau=tau_act)
    raise PhysinvInputError(f"activation must be one of {ACTIVATION_KINDS}, got {kind!r}")
