"""The certificate of one block: a lower bound on its global optimum beside Phase II's objective.

``certify(block, phase2=...)`` with ``mode``:

* ``"bound"`` (the default of ``physinv run``): the Lagrangian of the relaxation at multipliers fitted
  at Phase II's point (``lagrangian``: milliseconds, no solve), and only where it gives no bound at all
  the tightening below;
* ``"global"``: where the Lagrangian leaves more than ``tol`` of gap, the relaxation solved by Clarabel
  (``relaxation``, its cuts started at Phase II's point) and, where the program is covered by
  ``chain_dual``, the chain dual at the multipliers of the relaxation localized around Phase II's
  point (each relation's x within a grid cell of Phase II's), the best bound kept; then the chain dual
  maximized on its default grid and on finer ones (``REFINE_WIDTHS``; up to ``DUAL_SHARE`` of the time
  limit), Phase II from its trajectories after each grid as upper bounds, and branch-and-bound on the
  relaxation for the rest of the time, until (best objective − bound)/|best objective| ≤ ``tol``.

The relative ``certified_gap`` is always Phase II's: (Phase II objective − bound)/|Phase II objective|:
no solution, local or global, can be better than Phase II's by more than that. ``global`` may find a
better exact point than Phase II's (``upper_bound`` < ``phase2_objective``); its gap is ``gap``.
The status is a ``physinv.status.Certification``.
"""
from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from physinv.certify.program import NotCovered, exact_program
from physinv.status import Certification

__all__ = ["Certificate", "certify", "MODES", "TOL"]

MODES = ("bound", "global")

TOL = 1e-3
"""The certificate's default target relative gap (``--certify-gap``): ``global`` stops there and
tightens past the Lagrangian bound only where it leaves more. Measured
(benchmarks/results/certified_gap.json): the demo and gait10dof legs ≤ 3e-6 and the imported
moco3dwalking legs ≤ 6e-4 by the Lagrangian alone; GC5 ss1 (saturating muscles) 4.5e-3 by it, 1.9e-4
with the chain dual; He 60 Hz 0.66 by it, 9.5e-4 by global's chain dual on refined grids in 34 s."""

BETTER = 1e-8
"""``global``'s exact points count as better than Phase II's only when lower by more than this, relative:
IPOPT stops at tol 1e-8, so a Phase II from another start that reaches the same optimum ends within
about that of it (imported gait10dof18musc right leg: 428.67101 both, reported as 'a better point')."""

DUAL_SHARE = 0.9
"""In ``global`` mode the share of the time limit given to the chain dual (its grids in turn); the
rest, and what it leaves, goes to branch-and-bound on the relaxation."""

STALL = 0.02
"""On every chain-dual grid but the finest, the bundle moves on to the next grid once the increase its
columns still predict is ≤ this share of what the bound lacks (``ChainDual.maximize``'s ``stall``)."""

REFINE_WIDTHS = (1e-4, 2.5e-5, 6.25e-6)
"""The cell widths (activation) of ``global``'s finer chain-dual grids, each tried once the one before
has converged short of the gap (``chain_dual``: the grid's slack shrinks about as √width)."""


@dataclass
class Certificate:
    """A block's certificate (module docstring); objectives in the program's units."""

    block: str
    mode: str
    status: Certification  # physinv.status.Certification: certified (gap ≤ tol), bounded, not_covered, error
    phase2_objective: float
    lower_bound: float
    upper_bound: float  # the best exact objective known (Phase II's, or better from ``global``)
    bound_s: float  # wall time of the certificate (s)
    method: str = ""  # what gave the bound: "lagrangian", "relaxation", "chain_dual", "branch_and_bound"
    message: str = ""
    details: dict[str, Any] = field(default_factory=dict)
    a: np.ndarray | None = field(default=None, repr=False)  # the best exact point, when better than Phase II's
    c: np.ndarray | None = field(default=None, repr=False)
    written: str = ""  # the pipeline's: "better point" when that point is the solution written, else why not
    hot_start_objective: float = float("nan")  # the hot start's Phase II objective once the better point is written

    def write_better_point(self, objective: float) -> None:
        """The better point, re-converged to ``objective``, is the solution written: the certificate now
        describes it (``phase2_objective``, ``certified_gap``), the hot start's objective kept beside it."""
        self.hot_start_objective, self.phase2_objective, self.written = self.phase2_objective, objective, "better point"

    @property
    def certified_gap(self) -> float:
        """(Phase II objective − bound)/|Phase II objective|."""
        return _gap(self.phase2_objective, self.lower_bound)

    @property
    def gap(self) -> float:
        """(best objective − bound)/|best objective|."""
        return _gap(self.upper_bound, self.lower_bound)

    def to_dict(self) -> dict[str, Any]:
        d = {k: v for k, v in asdict(self).items() if k not in ("a", "c", "written", "hot_start_objective")}
        d.update(status=Certification(self.status).value, certified_gap=self.certified_gap, gap=self.gap)
        if self.written:
            d["written"] = self.written
        if np.isfinite(self.hot_start_objective):
            d.update(hot_start_objective=self.hot_start_objective,
                     hot_start_certified_gap=_gap(self.hot_start_objective, self.lower_bound))
        return d


def _gap(f: float, lb: float) -> float:
    return (f - lb) / abs(f) if np.isfinite(f) and np.isfinite(lb) and f != 0 else float("nan")


def _local_ranges(rx: Any, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each relation's grid range narrowed to the cells around the point z (one cell either side)."""
    x = rx.rel.Mx @ z
    lo, hi = rx.full_ranges()
    for g, b in enumerate(rx.rel.bounds):
        r = np.flatnonzero(rx.rel.group == g)
        lo[r] = np.maximum(b.index(x[r]) - 1, 0)
        hi[r] = np.minimum(b.index(x[r], "above") + 1, b.x.size - 1)
    return lo, hi


def certify(block: Any, *, phase2: tuple[float, np.ndarray, np.ndarray], mode: str = "bound", tol: float = TOL,
            time_limit_s: float = 600.0, upper: Any = None) -> Certificate:
    """The certificate of ``block`` (a ``PreparedBlock``) whose Phase II ended at ``phase2`` =
    (objective, a, c) (flat arrays); ``tol``: the relative gap that certifies (``--certify-gap``);
    ``time_limit_s``: ``global``'s wall-time limit (s). ``upper``: the upper-bound heuristic of
    ``global`` (default ``branch_and_bound.phase2_upper_bound(block)``). Programs the relaxation does
    not cover come back with status ``not_covered`` and the reason, never as an exception."""
    from physinv.certify.lagrangian import lagrangian_bound
    from physinv.certify.relaxation import Relaxation

    if mode not in MODES:
        raise ValueError(f"certificate mode must be one of {MODES}, got {mode!r}")
    if not (np.isfinite(tol) and tol > 0):
        raise ValueError(f"the certificate's gap tolerance must be a positive number, got {tol!r}")
    t0 = time.perf_counter()
    deadline = t0 + time_limit_s
    f2, a2, c2 = float(phase2[0]), np.asarray(phase2[1], float), np.asarray(phase2[2], float)
    cert = Certificate(block.label, mode, Certification.ERROR, f2, float("nan"), f2, 0.0)
    try:
        rx = Relaxation(exact_program(block))
    except NotCovered as exc:
        cert.status, cert.message, cert.bound_s = Certification.NOT_COVERED, str(exc), time.perf_counter() - t0
        return cert
    best: tuple[float, str] = (-np.inf, "")
    incumbent = (f2, a2, c2)

    def offer(value: float, method: str) -> None:
        nonlocal best
        if np.isfinite(value) and value > best[0]:
            best = (float(value), method)

    def done() -> bool:
        return _gap(incumbent[0], best[0]) <= tol

    # 1. the relaxation's Lagrangian at multipliers fitted at Phase II's point (milliseconds)
    quick = lagrangian_bound(rx, a2, c2, stop=f2 - tol * abs(f2))
    if quick is not None:
        cert.details["lagrangian"] = {"lower_bound": quick.lower_bound, "cuts": quick.cuts, "passes": quick.passes,
                                      "ascent_iterations": quick.ascent_iterations, "wall_s": quick.wall_s}
        offer(quick.lower_bound, "lagrangian")
    # ``bound`` stops at the Lagrangian, which costs 9-19 % of Phase I + II on the default-model legs:
    # the relaxation and the chain dual that tighten it cost 1.7x (He 60 Hz) to 3.4x (GC5 ss1) the
    # solve, too much for every run's default; ``global`` (or a program the Lagrangian cannot bound) runs them
    tighten = mode == "global" or quick is None
    dual = None
    if tighten and not done():
        try:
            from physinv.certify.chain_dual import ChainDual

            dual = ChainDual(rx)
        except NotCovered as exc:
            cert.details["chain_dual"] = {"status": Certification.NOT_COVERED, "message": str(exc)}
    root = None
    if tighten and not done():
        # 2. the relaxation solved (Clarabel). Where the chain dual can take over it gets one round
        # first: if that leaves more than tol, the dual's bound is computed before more rounds are
        # spent (GC5 ss1: 4 rounds 2.5 s CPU, one 0.6 s).
        root = rx.solve(references=(a2,), max_rounds=1 if dual is not None else 30)
        _record(cert, root)
        if root.success:
            offer(root.lower_bound, "relaxation")
        else:
            cert.message = f"the relaxation ended {root.status}"
    if mode == "global" and upper is None and root is not None and root.success and not done():
        from physinv.certify.branch_and_bound import phase2_upper_bound

        upper = phase2_upper_bound(block)  # the upper bounds of steps 3 and 4
    if dual is not None and root is not None and root.success and not done():
        # 3. the chain dual at the multipliers of the relaxation localized around Phase II's point
        loc = rx.solve(references=(a2,), ranges=_local_ranges(rx, rx.z_of(a2)))
        lam0, mu0 = dual.start(loc if loc.success else root)
        if mode == "bound":
            value = dual.value(lam0, mu0)[0]
            info: dict[str, Any] = {"lower_bound": value, "evaluations": 1}
        else:
            value, info, incumbent = _climb(dual, rx, lam0, mu0, incumbent, tol, upper, c2,
                                            t_end=time.perf_counter() + DUAL_SHARE * max(0.0, deadline - time.perf_counter()))
        cert.details["chain_dual"] = info
        if value > best[0]:
            offer(value, "chain_dual")
        else:  # the dual did not beat one round of the relaxation: its further rounds may
            more = rx.solve(cuts=root.pool)
            if more.success:
                _record(cert, more)
                offer(more.lower_bound, "relaxation")
    if mode == "global" and root is not None and root.success and not done():
        # 4. branch-and-bound on the relaxation for the time left
        from physinv.certify.branch_and_bound import branch_and_bound

        bb = branch_and_bound(rx, upper, incumbent=incumbent, references=(a2,), tol=tol,
                              time_limit_s=max(0.0, deadline - time.perf_counter()), known_bound=best[0])
        cert.details["branch_and_bound"] = {"status": bb.status, "reason": bb.reason, "lower_bound": bb.lower_bound,
                                            "nodes": bb.nodes, "wall_s": bb.wall_s, "root_bound": bb.root_bound}
        if bb.upper_bound < incumbent[0]:
            incumbent = (bb.upper_bound, bb.a, bb.c)
        offer(bb.lower_bound, "branch_and_bound")
    if incumbent[0] >= f2 - BETTER * abs(f2):  # the same optimum reached again, not a better point
        incumbent = (f2, a2, c2)
    cert.upper_bound = float(incumbent[0])
    if incumbent[0] < f2:
        cert.a, cert.c = incumbent[1], incumbent[2]
    cert.bound_s = time.perf_counter() - t0
    if not np.isfinite(best[0]):
        cert.message = f"block {block.label!r}: no bound: {cert.message or 'the Lagrangian bound is unbounded'}"
        return cert
    cert.lower_bound, cert.method = best
    cert.status = Certification.CERTIFIED if done() else Certification.BOUNDED
    return cert


def _climb(dual: Any, rx: Any, lam0: np.ndarray, mu0: np.ndarray, incumbent: tuple, tol: float, upper: Any,
           c_start: np.ndarray, *, t_end: float) -> tuple[float, dict[str, Any], tuple]:
    """``global``'s chain dual: maximized on the default grid, then on finer ones (``REFINE_WIDTHS``)
    while the one before has converged (or stalled: ``STALL``) and the bound is short of the incumbent
    by more than ``tol``, each started at the last multipliers; after each grid, Phase II from its DP
    trajectories and ``c_start`` (``upper``) may lower the incumbent. (best bound, details per grid,
    incumbent)."""
    from physinv.certify.chain_dual import ChainDual

    value, levels = -np.inf, []
    lam, mu = lam0, mu0
    for width in (None,) + REFINE_WIDTHS:
        if time.perf_counter() >= t_end:
            break
        d = dual if width is None else ChainDual(rx, width=width)
        stop = incumbent[0] - tol * abs(incumbent[0])
        last = width == REFINE_WIDTHS[-1]
        res = d.maximize(lam, mu0=mu, stop=stop, time_limit_s=max(0.0, t_end - time.perf_counter()),
                         max_evaluations=100_000, stall=0.0 if last else STALL)
        levels.append({"cell_width": width, "cells": int(d.groups[0][1].size - 1), "lower_bound": res.lower_bound,
                       "evaluations": res.evaluations, "converged": res.converged, "wall_s": res.wall_s})
        lam, mu = res.lam, res.mu
        value = max(value, res.lower_bound)
        found = upper(res.traj.ravel(), c_start) if res.traj is not None else None
        if found is not None and found[0] < incumbent[0]:
            incumbent = found
        if _gap(incumbent[0], value) <= tol or not res.converged:
            break
    info = {"lower_bound": value, "evaluations": sum(v["evaluations"] for v in levels),
            "wall_s": sum(v["wall_s"] for v in levels), "grids": levels}
    return value, info, incumbent


def _record(cert: Certificate, sol: Any) -> None:
    cert.details["relaxation"] = {"status": sol.status, "lower_bound": sol.lower_bound, "rounds": sol.rounds,
                                  "cuts": sol.n_cuts, "wall_s": sol.wall_s}
