"""One status vocabulary for every solver and every run, each solver's own codes mapped once (as
cvxpy's per-solver ``STATUS_MAP``): Clarabel (through cvxpy, :func:`from_cvxpy`, and called
directly by MSO, :func:`from_clarabel`) and IPOPT (through CasADi, :func:`from_ipopt`).

Everything else (batches, random starts, validation studies, reports) reads and writes `Status`;
its text is what files hold (``summary.json``, ``summary.csv``).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field
from enum import Enum
from typing import Any, Iterable


class Status(str, Enum):
    """How a solve ended. A ``str`` Enum: it compares equal to its text and is written as it in JSON.

    ``success`` says whether the solution may be used; ``severity`` orders outcomes from best (0)
    to worst, so the status of several blocks is the most severe one (:func:`worst`). Three states
    say that a batch trial has no outcome (:data:`NOT_SOLVED`): ``PENDING`` (not finished yet, in a
    summary written during the run), ``INTERRUPTED`` (stopped by Ctrl-C while it ran) and
    ``NOT_RUN`` (not started before Ctrl-C).
    """

    OPTIMAL = "optimal"
    ACCEPTABLE = "acceptable"
    SKIPPED = "skipped"
    ITERATION_LIMIT = "iteration_limit"
    TIME_LIMIT = "time_limit"
    INFEASIBLE = "infeasible"
    ERROR = "error"
    PENDING = "pending"
    INTERRUPTED = "interrupted"
    NOT_RUN = "not_run"

    def __str__(self) -> str:
        return self.value

    @property
    def success(self) -> bool:
        return self in (Status.OPTIMAL, Status.ACCEPTABLE)

    @property
    def severity(self) -> int:
        return _SEVERITY[self]

    @classmethod
    def of(cls, value: "Status | str") -> "Status":
        """The Status of a text (as read back from summary.json); unknown text is an error."""
        try:
            return cls(value)
        except ValueError:
            return cls.ERROR


class Certification(str, Enum):
    """How a block's certificate (``physinv.certify``) ended: the status vocabulary's extension for a
    lower bound, which is not a solve. A ``str`` Enum like :class:`Status` (its text is what
    summary.json holds); ``NOT_RUN`` and ``ERROR`` are :class:`Status`'s own texts.

    ``CERTIFIED``: a valid lower bound within the certificate's gap (``--certify-gap``) of Phase II's
    objective; ``BOUNDED``: a valid lower bound, farther than that; ``NOT_COVERED``: the program has
    no relaxation (the message says which part); ``NOT_RUN``: no converged Phase II solution to
    certify; ``ERROR``: the bound could not be computed (the message says why). ``has_bound``: a
    lower bound was found (``lower_bound`` is a number).
    """

    CERTIFIED = "certified"
    BOUNDED = "bounded"
    NOT_COVERED = "not_covered"
    NOT_RUN = Status.NOT_RUN.value
    ERROR = Status.ERROR.value

    def __str__(self) -> str:
        return self.value

    @property
    def has_bound(self) -> bool:
        return self in (Certification.CERTIFIED, Certification.BOUNDED)


class Phase(str, Enum):
    """The programs a block can run (``Settings.phases``) and the elastic Phase I fallback.

    A ``str`` Enum like :class:`Status`: it equals its text, so reports keyed by it read back from
    summary.json as plain strings. ``SOLVES`` are the phases a user asks for; ``ELASTIC`` runs only
    when the strict Phase I is infeasible (the hot start, and the written solution if Phase II fails).
    """

    PHASE1 = "phase1"
    PHASE2 = "phase2"
    CLASSICAL = "classical"
    MSO = "mso"
    ELASTIC = "elastic"

    def __str__(self) -> str:
        return self.value


SOLVE_PHASES: tuple[Phase, ...] = (Phase.PHASE1, Phase.PHASE2, Phase.CLASSICAL, Phase.MSO)
"""The phases ``Settings.phases`` may name, in the order they run."""

FINAL_ORDER: tuple[Phase, ...] = (Phase.PHASE2, Phase.PHASE1, Phase.CLASSICAL, Phase.MSO)
"""Which phase's solution is a block's answer: the first of these that ran."""


_SEVERITY = {Status.OPTIMAL: 0, Status.SKIPPED: 0, Status.ACCEPTABLE: 1, Status.ITERATION_LIMIT: 2,
             Status.TIME_LIMIT: 3, Status.INFEASIBLE: 4, Status.ERROR: 5, Status.PENDING: 6,
             Status.INTERRUPTED: 6, Status.NOT_RUN: 6}

NOT_SOLVED = frozenset({Status.PENDING, Status.INTERRUPTED, Status.NOT_RUN})
"""The states of a batch trial that did not end in a solve (no solver returns them)."""
SOLVER_OUTCOMES = tuple(s for s in Status if s not in NOT_SOLVED)
"""Every way a solve can end, best first as declared (the exit classes of random starts)."""


def worst(statuses: Iterable["Status | str"]) -> Status:
    """The most severe of ``statuses`` (OPTIMAL over SKIPPED when equal; SKIPPED when empty)."""
    found = [Status.of(s) for s in statuses]
    if not found:
        return Status.SKIPPED
    return max(found, key=lambda s: (s.severity, s is Status.OPTIMAL))


_IPOPT = {
    "Solve_Succeeded": Status.OPTIMAL,
    "Solved_To_Acceptable_Level": Status.ACCEPTABLE,
    "Feasible_Point_Found": Status.ACCEPTABLE,
    "Maximum_Iterations_Exceeded": Status.ITERATION_LIMIT,
    "Maximum_CpuTime_Exceeded": Status.TIME_LIMIT,
    "Maximum_WallTime_Exceeded": Status.TIME_LIMIT,
    "Infeasible_Problem_Detected": Status.INFEASIBLE,
    "Search_Direction_Becomes_Too_Small": Status.ERROR,
    "Diverging_Iterates": Status.ERROR,
    "User_Requested_Stop": Status.ERROR,
    "Restoration_Failed": Status.ERROR,
    "Error_In_Step_Computation": Status.ERROR,
    "Not_Enough_Degrees_Of_Freedom": Status.INFEASIBLE,
    "Invalid_Problem_Definition": Status.ERROR,
    "Invalid_Option": Status.ERROR,
    "Invalid_Number_Detected": Status.ERROR,
    "Unrecoverable_Exception": Status.ERROR,
    "NonIpopt_Exception_Thrown": Status.ERROR,
    "Insufficient_Memory": Status.ERROR,
    "Internal_Error": Status.ERROR,
}
"""IPOPT's ``return_status`` (CasADi's ``stats()``) -> Status."""

_CVXPY = {
    "optimal": Status.OPTIMAL,
    "optimal_inaccurate": Status.ACCEPTABLE,
    "infeasible": Status.INFEASIBLE,
    "infeasible_inaccurate": Status.INFEASIBLE,
    "unbounded": Status.ERROR,
    "unbounded_inaccurate": Status.ERROR,
    "user_limit": Status.ITERATION_LIMIT,
    "solver_error": Status.ERROR,
}
"""cvxpy's ``problem.status`` -> Status."""

_CLARABEL = {
    "Solved": Status.OPTIMAL,
    "AlmostSolved": Status.ACCEPTABLE,
    "PrimalInfeasible": Status.INFEASIBLE,
    "AlmostPrimalInfeasible": Status.INFEASIBLE,
    "DualInfeasible": Status.ERROR,  # unbounded: a modelling error, never a usable point
    "AlmostDualInfeasible": Status.ERROR,
    "MaxIterations": Status.ITERATION_LIMIT,
    "MaxTime": Status.TIME_LIMIT,
    "NumericalError": Status.ERROR,
    "InsufficientProgress": Status.ERROR,
    "CallbackTerminated": Status.ERROR,
    "Unsolved": Status.ERROR,
}
"""Clarabel's ``SolverStatus`` (by name) -> Status; the same classes as cvxpy's map for Clarabel
(``AlmostSolved`` is cvxpy's ``optimal_inaccurate``), with the two limits kept apart."""


def from_ipopt(return_status: str) -> Status:
    """The Status of an IPOPT return status string (unknown ones are errors)."""
    return _IPOPT.get(return_status, Status.ERROR)


def from_cvxpy(status: str | None, solver_status: str = "") -> Status:
    """The Status of a cvxpy problem status; ``solver_status`` is the solver's own (Clarabel's
    ``MaxTime`` and ``MaxIterations`` both reach cvxpy as user_limit)."""
    if status is None:
        return Status.ERROR
    status = status.lower()
    if status == "user_limit":
        return Status.TIME_LIMIT if "time" in solver_status.lower() else Status.ITERATION_LIMIT
    return _CVXPY.get(status, Status.ERROR)


def from_clarabel(status: Any) -> Status:
    """The Status of a Clarabel ``SolverStatus`` (or its name; unknown ones are errors)."""
    return _CLARABEL.get(str(status), Status.ERROR)


@dataclass
class PhaseReport:
    """How one solver phase went: exit class, raw status, iterations, times, sizes, objective."""

    phase: str
    status: Status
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

    def __post_init__(self) -> None:
        self.status = Status.of(self.status)

    def __setattr__(self, name: str, value: Any) -> None:
        super().__setattr__(name, Status.of(value) if name == "status" else value)

    @property
    def success(self) -> bool:
        return self.status.success

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["status"] = self.status.value
        return d
