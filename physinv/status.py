"""One status vocabulary for every solver, mapped once (Clarabel via cvxpy, IPOPT via CasADi)."""
from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any, Literal

ExitClass = Literal["optimal", "acceptable", "iteration_limit", "time_limit", "infeasible", "error", "skipped"]
EXIT_CLASSES: tuple[str, ...] = ("optimal", "acceptable", "iteration_limit", "time_limit", "infeasible", "error", "skipped")
SUCCESS: frozenset[str] = frozenset({"optimal", "acceptable"})

_IPOPT = {
    "Solve_Succeeded": "optimal",
    "Solved_To_Acceptable_Level": "acceptable",
    "Feasible_Point_Found": "acceptable",
    "Maximum_Iterations_Exceeded": "iteration_limit",
    "Maximum_CpuTime_Exceeded": "time_limit",
    "Maximum_WallTime_Exceeded": "time_limit",
    "Infeasible_Problem_Detected": "infeasible",
    "Search_Direction_Becomes_Too_Small": "error",
    "Diverging_Iterates": "error",
    "User_Requested_Stop": "error",
    "Restoration_Failed": "error",
    "Error_In_Step_Computation": "error",
    "Not_Enough_Degrees_Of_Freedom": "infeasible",
    "Invalid_Problem_Definition": "error",
    "Invalid_Option": "error",
    "Invalid_Number_Detected": "error",
    "Unrecoverable_Exception": "error",
    "NonIpopt_Exception_Thrown": "error",
    "Insufficient_Memory": "error",
    "Internal_Error": "error",
}

_CVXPY = {
    "optimal": "optimal",
    "optimal_inaccurate": "acceptable",
    "infeasible": "infeasible",
    "infeasible_inaccurate": "infeasible",
    "unbounded": "error",
    "unbounded_inaccurate": "error",
    "user_limit": "iteration_limit",
    "solver_error": "error",
}


def from_ipopt(return_status: str) -> str:
    """Exit class of an IPOPT return status string."""
    return _IPOPT.get(return_status, "error")


def from_cvxpy(status: str | None, message: str = "") -> str:
    """Exit class of a cvxpy problem status (Clarabel's time limit shows as user_limit)."""
    if status is None:
        return "error"
    if status == "user_limit" and "time" in message.lower():
        return "time_limit"
    return _CVXPY.get(status, "error")


@dataclass
class PhaseReport:
    """How one solver phase went: exit class, raw status, iterations, times, sizes, objective."""

    phase: str
    status: str
    solver_status: str = ""
    message: str = ""
    iterations: int = 0
    wall_s: float = 0.0
    cpu_s: float = 0.0
    build_s: float = 0.0
    n_variables: int = 0
    n_constraints: int = 0
    objective: float = float("nan")
    details: dict[str, Any] = field(default_factory=dict)

    @property
    def success(self) -> bool:
        return self.status in SUCCESS

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)
