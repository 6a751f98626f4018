"""Spatial branch-and-bound on the relaxation: closes the gap between Phase II and the global optimum.

A node restricts some relations' x to a sub-range of their grid (``Relaxation.solve(ranges=...)``);
on a smaller range the convex envelope of the rate bounds hugs them closer, so a child's bound is
never below its parent's. Each node:

1. solves its relaxation (with its parent's cuts, all still valid on the smaller range, plus the
   hull edges of the new range at the parent's point) — a lower bound on every exact point in it;
2. runs the ``upper`` heuristic from the relaxed point (``phase2_upper_bound``: Phase II started
   there), whose local optimum is a feasible objective value: the incumbent is the best one;
3. unless its bound is within ``tol`` of the incumbent, branches on the relation whose relaxed point
   lies farthest outside the exact rate interval (``Relaxation.exact_violation``), splitting its
   range at the grid point nearest the relaxed x.

Nodes are explored best-bound first; the global lower bound is the smallest bound of the open nodes
(or of a node that cannot be split further: its range is down to one grid cell or its relaxed point
is exact to ``branch_tol``). Stops when (incumbent − global bound)/|incumbent| ≤ ``tol``, at
``time_limit_s`` or at ``max_nodes``; the bound and incumbent returned are valid whenever it stops.
"""
from __future__ import annotations

import heapq
import itertools
import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from physinv.certify.relaxation import CutPool, Relaxation
from physinv.status import Status

__all__ = ["BranchAndBoundResult", "branch_and_bound", "phase2_from", "phase2_upper_bound"]

Upper = Callable[[np.ndarray, np.ndarray], "tuple[float, np.ndarray, np.ndarray] | None"]
"""(a, c) of a relaxed point -> (objective, a, c) of an exact feasible point (a local optimum), or None."""


@dataclass
class BranchAndBoundResult:
    """``status`` (``physinv.status.Status``) and ``reason``: optimal / "gap" (gap ≤ tol), time_limit /
    "time_limit", iteration_limit / "node_limit" (``max_nodes``) or "resolution_limit" (no node left
    that branching can tighten: ranges down to one grid cell or relaxed points exact to ``branch_tol``;
    the rate bounds' grid margins are then what remains of the gap), error / "root_failed" (the root
    relaxation failed). The bounds are valid whatever the status."""

    status: Status
    reason: str
    lower_bound: float
    upper_bound: float
    a: np.ndarray  # the incumbent (NaN without one)
    c: np.ndarray
    nodes: int
    wall_s: float
    root_bound: float
    history: list[tuple[float, float, float]] = field(default_factory=list)  # (s, lower, upper) per node

    @property
    def gap(self) -> float:
        """(upper − lower)/|upper|."""
        return (self.upper_bound - self.lower_bound) / abs(self.upper_bound) if np.isfinite(self.upper_bound) \
            else float("inf")


@dataclass(order=True)
class _Node:
    bound: float
    order: int
    lo: np.ndarray = field(compare=False)
    hi: np.ndarray = field(compare=False)
    cuts: CutPool = field(compare=False)
    z: np.ndarray = field(compare=False)
    c: np.ndarray = field(compare=False)


def _split(rx: Relaxation, z: np.ndarray, lo: np.ndarray, hi: np.ndarray, branch_tol: float
           ) -> tuple[int, int] | None:
    """(relation, grid index) to split at, or None when no relation is both violated and splittable."""
    viol = rx.exact_violation(z)
    x = rx.rel.Mx @ z
    for r in np.argsort(-viol):
        if viol[r] <= branch_tol:
            return None
        if hi[r] - lo[r] < 2:
            continue
        grid = rx.rel.bounds[rx.rel.group[r]].x
        i = int(np.clip(np.searchsorted(grid, x[r]), lo[r] + 1, hi[r] - 1))
        return int(r), i
    return None


def branch_and_bound(rx: Relaxation, upper: Upper | None = None, *,
                     incumbent: tuple[float, np.ndarray, np.ndarray] | None = None, references: tuple = (),
                     tol: float = 1e-3, branch_tol: float = 1e-7, time_limit_s: float | None = 600.0,
                     max_nodes: int | None = None, relaxation_options: dict[str, Any] | None = None,
                     known_bound: float = -np.inf) -> BranchAndBoundResult:
    """Branch-and-bound on ``rx`` (module docstring).

    ``upper``: the upper-bound heuristic (None: only ``incumbent``); ``incumbent``: a known exact
    feasible (objective, a, c), e.g. Phase II's; ``references``: activations whose hull edges start the
    root's cuts; ``tol``: relative gap to stop at; ``branch_tol``: exact violation (activation units)
    below which a relation is not split; ``relaxation_options``: passed to ``Relaxation.solve``;
    ``known_bound``: a valid lower bound from elsewhere (``chain_dual``): the global bound is never
    below it, so the search stops as soon as the incumbent is within ``tol`` of it."""
    t0 = time.perf_counter()
    opts = dict(relaxation_options or {})
    nan = np.full(rx.prog.K * rx.prog.J, np.nan)
    best_f, best_a, best_c = incumbent if incumbent is not None else (np.inf, nan, np.full(rx.prog.K * rx.prog.A,
                                                                                            np.nan))
    lo0, hi0 = rx.full_ranges()
    def left() -> dict[str, Any]:
        """The relaxation's cut rounds stop at the search's time limit too (its bound stays valid)."""
        if time_limit_s is None or "time_limit_s" in opts:
            return opts
        return {**opts, "time_limit_s": max(0.0, time_limit_s - (time.perf_counter() - t0))}

    root = rx.solve(references=references, ranges=(lo0, hi0), **left())
    history: list[tuple[float, float, float]] = []
    if not root.success:
        return BranchAndBoundResult(Status.ERROR, "root_failed", float("nan"), best_f, best_a, best_c, 1,
                                    time.perf_counter() - t0, float("nan"), history)
    counter = itertools.count()
    heap: list[_Node] = []
    final_bounds: list[float] = []  # nodes that cannot be split further
    nodes = 1

    def elapsed() -> float:
        return time.perf_counter() - t0

    def visit(bound: float, z: np.ndarray, c: np.ndarray, lo: np.ndarray, hi: np.ndarray, cuts: CutPool) -> None:
        nonlocal best_f, best_a, best_c
        if upper is not None:
            found = upper(z[: rx.prog.K * rx.prog.J], c)
            if found is not None and found[0] < best_f:
                best_f, best_a, best_c = found
        if bound >= best_f - tol * abs(best_f):
            return  # pruned: nothing better than the incumbent (to tol) in this node
        if _split(rx, z, lo, hi, branch_tol) is None:
            final_bounds.append(bound)
            return
        heapq.heappush(heap, _Node(bound, next(counter), lo, hi, cuts, z, c))

    visit(root.lower_bound, root.z, root.c, lo0, hi0, root.pool)

    def global_bound() -> float:
        return max(known_bound, min([n.bound for n in heap] + final_bounds + [best_f]))

    history.append((elapsed(), global_bound(), best_f))
    status, reason = Status.OPTIMAL, "gap"
    while heap:
        if (best_f - global_bound()) <= tol * abs(best_f):
            break
        if time_limit_s is not None and elapsed() > time_limit_s:
            status, reason = Status.TIME_LIMIT, "time_limit"
            break
        if max_nodes is not None and nodes >= max_nodes:
            status, reason = Status.ITERATION_LIMIT, "node_limit"
            break
        node = heapq.heappop(heap)
        if node.bound >= best_f - tol * abs(best_f):
            continue
        r, i = _split(rx, node.z, node.lo, node.hi, branch_tol)  # type: ignore[misc]
        for lo_r, hi_r in ((node.lo[r], i), (i, node.hi[r])):
            lo, hi = node.lo.copy(), node.hi.copy()
            lo[r], hi[r] = lo_r, hi_r
            sol = rx.solve(references=(node.z,), cuts=node.cuts.copy(), ranges=(lo, hi), **left())
            nodes += 1
            if sol.status is Status.INFEASIBLE:
                continue  # no exact point in this branch
            if not sol.success:  # a failed solve proves nothing: keep the parent's bound for this branch
                heapq.heappush(heap, _Node(node.bound, next(counter), lo, hi, node.cuts.copy(), node.z, node.c))
                continue
            visit(max(sol.lower_bound, node.bound), sol.z, sol.c, lo, hi, sol.pool)
        history.append((elapsed(), global_bound(), best_f))
    lb = global_bound()
    if status is Status.OPTIMAL and (best_f - lb) > tol * abs(best_f):
        # every open node is down to grid cells or exact to branch_tol
        status, reason = Status.ITERATION_LIMIT, "resolution_limit"
    return BranchAndBoundResult(status, reason, lb, best_f, best_a, best_c, nodes, elapsed(), root.lower_bound, history)


def phase2_from(block: Any) -> Callable[[np.ndarray, np.ndarray], Any]:
    """Phase II of ``block`` (``PreparedBlock.phase2()``) started from activations a and controls c:
    the excitations come from the activations through the exact dynamics (backward Euler and the
    trapezoidal rule, ``discretization.implied_excitation``; the held schemes start u = a). Returns
    the ``Solution``."""
    from physinv.physiology import discretization

    ph2 = block.phase2()
    prog_K, prog_J = block.transcription.K, block.transcription.J
    s = block.settings
    ts = float(block.problem.sample_period)
    model = block.activation

    def solve(a: np.ndarray, c: np.ndarray) -> Any:
        A = np.clip(np.asarray(a, float).reshape(prog_K, prog_J), 0.0, 1.0)
        U = A.copy()
        if s.scheme in ("backward_euler", "trapezoidal"):
            for k in range(prog_K - 1):  # trapezoidal needs u(k) for u(k+1): one step at a time
                U[k + 1], _ = discretization.implied_excitation(model, s.scheme, A[k], A[k + 1], U[k], ts)
        return ph2.solve(A.ravel(), U.ravel(), c, hot=True)

    return solve


def phase2_upper_bound(block: Any) -> Upper:
    """``phase2_from(block)`` as ``upper``: (objective, a, c) of its local optimum, None if it fails."""
    solve = phase2_from(block)

    def upper(a: np.ndarray, c: np.ndarray) -> tuple[float, np.ndarray, np.ndarray] | None:
        sol = solve(a, c)
        if not sol.report.success:
            return None
        return float(sol.report.objective), sol.a, sol.c

    return upper
