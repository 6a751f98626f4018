"""Look-up tables of muscle path lengths and moment arms, linearly interpolated (the ``path_tables``
import option): the muscle-modelling comparison's table variant (5° and 10° tables).

Each muscle's length and moment arms are tabulated on a lattice over the coordinates it spans, at
nodes k·step (step in rad for rotational coordinates, the same number in m for translational ones),
covering the trial's range; the trial's values are then the multilinear interpolation of the table
at its coordinates, and the lengthening speed is −Σ r_j q̇_j with the interpolated moment arms (the
comparison tabulated dL/dq; r = −dL/dq). The nodes lie on one lattice whatever the range, so a
trial split across workers interpolates every frame alike. The table's values come from the
model's own paths (``evaluate``: polynomials or OpenSim), so the tables differ from the exact
evaluation by the interpolation only: for a smooth path at most h²/8 Σ_i max|∂²L/∂q_i²| in length.

Runs in the OpenSim worker (numpy and the standard library only).
"""
from __future__ import annotations

import math
from dataclasses import replace
from itertools import product
from typing import Callable

import numpy as np

MAX_NODES = 2_000_000
"""Refuse tables with more poses than this when the paths are polynomials (numpy evaluates all poses
at once; memory grows with the poses)."""
OPENSIM_BUDGET = 100_000
"""Refuse tables whose evaluation with OpenSim's paths needs more pose-coordinates than this (each
pose realizes the model once per spanned coordinate for the moment arms). Measured on the GC5 model
(ss1 trial, 2-core machine at load 6–7), whose gastrocnemii span 8 coordinates: at 10° 585 042
pose-coordinates (a 41 472-pose table) took 314 s of import instead of ~12 s without tables; at 30°
78 629 took 40–53 s (0.5–0.7 ms each). 100 000 is about a minute; a finer step is refused at once with
the step that fits (``_too_large``)."""
SUGGESTED_STEPS_DEG = (5.0, 10.0, 15.0, 20.0, 30.0, 45.0)
"""Steps a refusal suggests (the first coarser one that fits the budget)."""


def lattice(values: np.ndarray, step: float) -> np.ndarray:
    """Nodes k·step covering [min, max] of ``values`` (at least two)."""
    lo = math.floor(float(np.min(values)) / step)
    hi = math.ceil(float(np.max(values)) / step)
    return np.arange(lo, max(hi, lo + 1) + 1) * step


def interpolate(axes: list[np.ndarray], table: np.ndarray, X: np.ndarray) -> np.ndarray:
    """Multilinear interpolation of ``table`` [n_1, …, n_d, …] on the grid ``axes`` at points X [T, d]
    (inside the grid); trailing axes of the table are carried along ([T, …])."""
    T, d = X.shape
    idx, wts = [], []
    for k, ax in enumerate(axes):
        i = np.clip(np.searchsorted(ax, X[:, k], side="right") - 1, 0, ax.size - 2)
        idx.append(i)
        wts.append((X[:, k] - ax[i]) / (ax[i + 1] - ax[i]))
    out = np.zeros((T,) + table.shape[d:])
    for corner in product((0, 1), repeat=d):
        w = np.ones(T)
        for k, c in enumerate(corner):
            w = w * (wts[k] if c else 1.0 - wts[k])
        out += w.reshape((T,) + (1,) * (table.ndim - d)) * table[tuple(i + c for i, c in zip(idx, corner))]
    return out


def table_plan(Q: np.ndarray, spans: list[list[int]], free: list[int], step: float
               ) -> list[tuple[tuple[int, ...], list[int], list[np.ndarray]]]:
    """One table per distinct set of spanned coordinates: [(span (indices into ``free``), its muscles,
    the lattice axes over the trial Q's range of those coordinates at ``step``)]."""
    groups: dict[tuple[int, ...], list[int]] = {}
    for i, s in enumerate(spans):
        groups.setdefault(tuple(sorted(s)), []).append(i)
    return [(span, muscles, [lattice(Q[:, free[jj]], step) for jj in span]) for span, muscles in groups.items()]


def plan_cost(plan: list[tuple[tuple[int, ...], list[int], list[np.ndarray]]], per_coordinate: bool) -> int:
    """Poses of the plan's tables (``per_coordinate``: pose-coordinates, OpenSim's evaluation cost)."""
    return int(sum(int(np.prod([a.size for a in axes])) * (max(len(span), 1) if per_coordinate else 1)
                   for span, _, axes in plan))


def _too_large(plan: list, Q: np.ndarray, spans: list[list[int]], free: list[int], step: float, budget: int,
               per_coordinate: bool, coordinate_names: list[str] | None, muscle_names: list[str] | None) -> str:
    """The refusal's message: the cost, the largest table (its muscles, coordinates and nodes) and the
    first coarser step of ``SUGGESTED_STEPS_DEG`` that fits the budget (or that none does)."""
    cname = (lambda c: coordinate_names[c]) if coordinate_names else str  # noqa: E731
    mname = (lambda i: muscle_names[i]) if muscle_names else (lambda i: f"muscle {i}")  # noqa: E731
    span, muscles, axes = max(plan, key=lambda g: int(np.prod([a.size for a in g[2]])))
    unit = "pose-coordinates (OpenSim realizes each pose once per spanned coordinate)" if per_coordinate else "poses"
    shown = ", ".join(mname(i) for i in muscles[:4]) + (f" and {len(muscles) - 4} more" if len(muscles) > 4 else "")
    nodes = ", ".join(f"{cname(free[jj])} {a.size}" for jj, a in zip(span, axes))
    coarser = [d for d in SUGGESTED_STEPS_DEG if d > math.degrees(step) + 1e-9]
    fits = next((d for d in coarser if plan_cost(table_plan(Q, spans, free, math.radians(d)), per_coordinate) <= budget),
                None)
    advice = (f"use a coarser step (--path-tables {fits:g} fits)" if fits is not None else
              "no step up to 45 degrees fits: evaluate the paths at every frame (no --path-tables)")
    return (f"path tables at step {math.degrees(step):g} degrees need {plan_cost(plan, per_coordinate):,} {unit}, more than "
            f"{budget:,}: the largest table, {int(np.prod([a.size for a in axes])):,} poses for {shown}, spans "
            f"{len(span)} coordinates (nodes: {nodes}); {advice}")


def tabulated(evaluate: Callable[[np.ndarray, list[int]], tuple[np.ndarray, np.ndarray]], Q: np.ndarray, QD: np.ndarray,
              spans: list[list[int]], free: list[int], step: float, *, budget: int = MAX_NODES,
              per_coordinate: bool = False, coordinate_names: list[str] | None = None,
              muscle_names: list[str] | None = None, report: Callable[[int, int], None] | None = None
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
    """(lmt [T, M], vmt [T, M], moment_arm [T, M, J]) of the trial Q, QD [T, all coordinates]
    from tables at ``step`` over each muscle's spanned coordinates ``spans`` (indices into ``free``,
    the free coordinates' columns). ``evaluate(P, muscles)`` gives (lengths [P, M], moment arms
    [P, M, J]) at poses P [P, all coordinates] (the other coordinates at the trial's first frame),
    valid for the listed muscles (the others may be left 0). The record: the
    step, the tables (coordinates, nodes) and their size in bytes (8-byte lengths and moment arms).

    Raises ValueError, before evaluating anything, when the tables' cost (``plan_cost``: poses, or
    pose-coordinates with ``per_coordinate``) exceeds ``budget``; the message names the largest table's
    muscles and coordinates (``muscle_names``, ``coordinate_names``: the columns of Q) and a step that
    fits. ``report(poses done, poses in all)`` after each table."""
    T, M, J = Q.shape[0], len(spans), len(free)
    LMT, VMT, R = np.zeros((T, M)), np.zeros((T, M)), np.zeros((T, M, J))
    plan = table_plan(Q, spans, free, step)
    if plan_cost(plan, per_coordinate) > budget:
        raise ValueError(_too_large(plan, Q, spans, free, step, budget, per_coordinate, coordinate_names, muscle_names))
    total, done = plan_cost(plan, False), 0
    tables, size = [], 0
    for span, muscles, axes in plan:
        cols = [free[jj] for jj in span]
        n = int(np.prod([a.size for a in axes]))
        P = np.repeat(Q[:1], n, axis=0)
        mesh = np.meshgrid(*axes, indexing="ij")
        for c, m in zip(cols, mesh):
            P[:, c] = m.ravel()
        L, Rp = evaluate(P, muscles)
        shape = tuple(a.size for a in axes)
        mus = np.asarray(muscles)
        Lt = L[:, mus].reshape(shape + (mus.size,))
        Rt = Rp[:, mus][:, :, list(span)].reshape(shape + (mus.size, len(span)))
        X = Q[:, cols]
        LMT[:, mus] = interpolate(axes, Lt, X)
        Ri = interpolate(axes, Rt, X)  # [T, muscles, span]
        for k, jj in enumerate(span):
            R[:, mus, jj] = Ri[:, :, k]
        VMT[:, mus] = -np.einsum("tmk,tk->tm", Ri, QD[:, cols])
        size += 8 * n * mus.size * (1 + len(span))
        tables.append(dict(coordinates=[int(c) for c in cols], nodes=[int(a.size) for a in axes], muscles=int(mus.size)))
        done += n
        if report is not None:
            report(done, total)
    return LMT, VMT, R, dict(step=float(step), tables=tables, poses=int(sum(np.prod(t["nodes"]) for t in tables)),
                             bytes=int(size))


def in_worker(osim, model, state, coords_all, free: list[int], spanning, evaluator, polynomials, Q: np.ndarray,
              QD: np.ndarray, step_deg: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
    """:func:`tabulated` in the OpenSim worker at ``step_deg`` degrees: the table poses' dependent
    (coupled) coordinates from the coupler functions, their lengths and moment arms from the
    ``polynomials`` (``polynomial_paths.Polynomial`` list, numpy) or else from OpenSim's paths
    (``paths.PathEvaluator`` ``evaluator`` with ``spanning``). Raises WorkerInputError for a model whose
    constraints are not coordinate couplers (its table poses would need the assembler) or a table
    too large."""
    from physinv.io.opensim import polynomial_paths, progress
    from physinv.io.opensim.constraints import coupler_rules
    from physinv.io.opensim.worker_io import WorkerInputError

    rules = [] if model.getConstraintSet().getSize() == 0 else coupler_rules(osim, model, state, coords_all)
    if rules is None:
        raise WorkerInputError("path_tables: path tables need a model whose only constraints are coordinate couplers with one "
                         "independent coordinate (the table's poses are set without OpenSim's assembler)")

    def evaluate(P: np.ndarray, muscles: list[int]) -> tuple[np.ndarray, np.ndarray]:
        for d, i, fn in rules:
            P[:, d] = [fn.calcValue(osim.Vector(1, float(x))) for x in P[:, i]]
        if polynomials is not None:
            L, _, Rp = polynomial_paths.evaluate(polynomials, free, P, np.zeros_like(P))
        else:  # OpenSim's lengths and moment arms of these muscles only (one velocity realization per spanned coordinate)
            only = set(muscles)
            sub = replace(spanning, coords=[c if i in only else [] for i, c in enumerate(spanning.coords)])
            L, _, Rp = evaluator.evaluate(P, np.zeros_like(P), np.zeros(P.shape[0]), sub, muscles=muscles, speeds=False)
        return L, Rp

    names = [c.getName() for c in coords_all]
    muscles = model.getMuscles()
    try:
        return tabulated(evaluate, Q, QD, spanning.coords, free, math.radians(step_deg),
                         budget=MAX_NODES if polynomials is not None else OPENSIM_BUDGET,
                         per_coordinate=polynomials is None, coordinate_names=names,
                         muscle_names=[muscles.get(i).getName() for i in range(muscles.getSize())],
                         report=lambda done, total: progress.emit("path tables", done, total))
    except ValueError as e:
        raise WorkerInputError(f"path_tables: {e}") from None
