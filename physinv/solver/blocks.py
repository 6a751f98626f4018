"""Split a problem into independent blocks [P08 eq. 26] and solve actuator-only dofs in closed form.

Muscles couple only through the dofs they cross. The connected components of the bipartite
muscle–dof graph (an edge where a muscle's moment arm about a dof is ever non-negligible) are
independent programs: for a walking model, the right leg and the left leg. Dofs that no muscle
crosses (pelvis residuals, lumbar and arm coordinate actuators) need no optimization over time:
each sample's actuator controls follow from the joint moment in closed form.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from physinv.problem import Problem

MOMENT_ARM_TOLERANCE_M = 1e-6
"""A muscle crosses a dof when its |moment arm| exceeds this (m) at some sample."""


@dataclass(frozen=True)
class Block:
    """One independent sub-problem and where its muscles, dofs and actuators sit in the parent."""

    label: str
    problem: Problem
    muscle_index: np.ndarray
    dof_index: np.ndarray
    actuator_index: np.ndarray


@dataclass(frozen=True)
class ActuatorOnlyDofs:
    """Dofs no muscle crosses, solved in closed form.

    Per sample, min Σ_i w_i c_i² subject to Σ_i f_i c_i = τ (f = optimal force) gives
    c_i = τ (f_i / w_i) / Σ_i (f_i² / w_i); controls outside their bounds, or a dof with a
    nonzero moment and no actuator, are reported as infeasible (dof and times).
    """

    dof_index: np.ndarray
    actuator_index: np.ndarray
    controls: np.ndarray  # [K, A_only] actuator controls
    infeasible: dict[str, list[float]]  # dof name -> times (s) where the moment cannot be met


def crossing_matrix(problem: Problem, tol: float = MOMENT_ARM_TOLERANCE_M) -> np.ndarray:
    """[N, J] bool: muscle j crosses dof n."""
    return np.abs(problem.moment_arms).max(axis=0) > tol


def decompose(problem: Problem, tol: float = MOMENT_ARM_TOLERANCE_M, *,
              together: Sequence[Sequence[int]] = ()) -> tuple[list[Block], ActuatorOnlyDofs]:
    """The independent muscle blocks and the closed-form actuator-only dofs of ``problem``.

    ``together``: groups of muscle indices that must share a block although no dof couples them
    (e.g. muscles multiplied by one fitted EMG scale factor)."""
    N, J = problem.n_dofs, problem.n_muscles
    cross = crossing_matrix(problem, tol)
    n_idx, j_idx = np.nonzero(cross)
    # Bipartite graph: nodes 0..N-1 dofs, N..N+J-1 muscles; extra muscle–muscle edges for `together`.
    rows, cols = list(n_idx), list(N + j_idx)
    for group in together:
        g = [N + int(j) for j in group]
        rows += g[:-1]
        cols += g[1:]
    graph = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(N + J, N + J))
    _, labels = connected_components(graph, directed=False)
    muscle_dofs = cross.any(axis=1)
    blocks: list[Block] = []
    act_dof = np.array([problem.dof_index(d) for d in problem.actuators.dof], dtype=int)
    seen = []
    for j in range(J):
        lab = labels[N + j]
        if lab in seen:
            continue
        seen.append(lab)
        muscles = np.flatnonzero(labels[N:] == lab)
        dofs = np.flatnonzero((labels[:N] == lab) & muscle_dofs)
        acts = np.flatnonzero(np.isin(act_dof, dofs))
        label = _label(problem, muscles, dofs, len(blocks))
        if label in {b.label for b in blocks}:
            label = f"{label}{len(blocks)}"
        sub = problem.subset(muscles=muscles, dofs=dofs, actuators=acts, name=f"{problem.name}:{label}")
        blocks.append(Block(label, sub, muscles, dofs, acts))
    only = np.flatnonzero(~muscle_dofs)
    return blocks, solve_actuator_only(problem, only)


# dof-name keywords -> the body region a person calls the block by (checked in this order)
_REGIONS = (("trunk", ("lumbar", "back", "spine", "trunk", "torso", "thorax", "abdomen")),
            ("neck", ("neck", "head", "cervical")),
            ("arm", ("arm", "shoulder", "elbow", "wrist", "pro_sup", "hand", "finger")))


def _label(problem: Problem, muscles: np.ndarray, dofs: np.ndarray, i: int) -> str:
    """right / left (legs: all muscles _r / _l), trunk, neck, arm (by the dofs' names, with the side when
    every muscle has one), else ``block<i>``. Labels are unique within a problem (``--block`` keys)."""
    names = [problem.muscle_names[j] for j in muscles]
    side = "right" if all(n.endswith("_r") for n in names) else "left" if all(n.endswith("_l") for n in names) else ""
    dof_names = [problem.dof_names[n].lower() for n in dofs]
    for region, keys in _REGIONS:
        if dof_names and all(any(k in d for k in keys) for d in dof_names):
            return f"{side} {region}".strip() if region == "arm" else region
    return side or f"block{i}"


def solve_actuator_only(problem: Problem, dofs: np.ndarray, weights: np.ndarray | None = None) -> ActuatorOnlyDofs:
    """Closed-form controls of the actuators on dofs that no muscle crosses.

    ``weights`` [A] are the cost weights of the actuators' squared controls (default 1).
    """
    K = problem.n_samples
    A = len(problem.actuators)
    w = np.ones(A) if weights is None else np.asarray(weights, float)
    act_dof = np.array([problem.dof_index(d) for d in problem.actuators.dof], dtype=int)
    acts = np.flatnonzero(np.isin(act_dof, dofs)) if A else np.zeros(0, int)
    controls = np.zeros((K, acts.size))
    infeasible: dict[str, list[float]] = {}
    for n in dofs:
        tau = problem.joint_moments[:, n]
        mine = np.flatnonzero(act_dof[acts] == n)
        name = problem.dof_names[n]
        if mine.size == 0:
            bad = np.flatnonzero(np.abs(tau) > 1e-9 * max(1.0, np.abs(tau).max()))
            if bad.size:
                infeasible[name] = problem.time[bad].tolist()
            continue
        ia = acts[mine]
        f = problem.actuators.optimal_force[ia]
        share = (f / w[ia]) / np.sum(f**2 / w[ia])
        c = tau[:, None] * share[None, :]
        lo, hi = problem.actuators.min_control[ia], problem.actuators.max_control[ia]
        out = np.any((c < lo - 1e-12) | (c > hi + 1e-12), axis=1)
        if out.any():
            infeasible[name] = problem.time[out].tolist()
        controls[:, mine] = np.clip(c, lo, hi)
    return ActuatorOnlyDofs(np.asarray(dofs, int), acts, controls, infeasible)
