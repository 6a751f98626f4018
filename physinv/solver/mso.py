"""Modified static optimization (MSO), Ackermann & Schiehlen (seed 002, §5): a baseline.

Frame by frame, the classical inverse's instantaneous program (the objective's force, activation
and actuator terms, see :func:`criterion`; Crowninshield–Brand's Σ(F/Fmax)³ is ``--objective
stress3``, and the criterion for a metabolic-only objective) with one addition: the excitation that the inverted activation dynamics need to go from the previous
frame's activation to this frame's must lie in [u_min, u_max]. Because every activation rate
increases with the excitation, that is a box on this frame's activation,

    step(a_{k−1}, u_min) ≤ a_k ≤ step(a_{k−1}, u_max)

(``physinv.physiology.discretization.step``, the block's scheme, extremes over a grid of
excitations since He's rate is not monotone in u at small u; rigid tendons make the force
affine in a_k, so the box bounds the forces through the inverted dynamics, the seed's Fig. 4).
Frame 0 is plain static optimization (the seed's start). A frame whose box makes the program
infeasible is reported (time) and solved without the box so the sweep can go on; its excitation
is then clipped to [0, 1] and the dynamics residual of the result shows the violation.

One compiled cvxpy program per block (frame data are Parameters), re-solved K times with Clarabel.
"""
from __future__ import annotations

import dataclasses
import time
from typing import Any

import cvxpy as cp
import numpy as np

from physinv.errors import PhysinvInputError
from physinv.objective import Objective, ObjectiveData, objective_data, objective_terms
from physinv.physiology import discretization
from physinv.solver.phase1 import Phase1Solution, _cvx_wsum
from physinv.solver.transcription import Transcription
from physinv.status import PhaseReport, from_cvxpy

_OK = ("optimal", "optimal_inaccurate")


def criterion(objective: Objective) -> tuple[Objective, str]:
    """MSO's instantaneous criterion from the objective: its force, activation, excitation (as
    activation) and actuator terms; the time-integral metabolic term and EMG tracking dropped, and
    Crowninshield–Brand's Σ(F/Fmax)³ (the seed's) when no muscle term is left."""
    if objective.force + objective.activation + objective.excitation == 0:
        obj = dataclasses.replace(objective, force=1.0, force_power=3, force_scale="max_isometric_force",
                                  metabolic=0.0, emg_tracking=0.0)
        return obj, "Crowninshield-Brand sum (F/Fmax)^3 + actuator term (the objective has no instantaneous muscle term)"
    obj = dataclasses.replace(objective, metabolic=0.0, emg_tracking=0.0)
    dropped = [n for n, v in (("metabolic", objective.metabolic), ("EMG tracking", objective.emg_tracking)) if v]
    return obj, "the objective's instantaneous terms" + (f" ({' and '.join(dropped)} left out)" if dropped else "")


def _frame_weights(w: ObjectiveData, k: int, J: int, A: int) -> ObjectiveData:
    """The objective weights of frame k (the cost of one instant)."""
    cut = lambda x, n: None if x is None else x[k * n:(k + 1) * n]  # noqa: E731
    return dataclasses.replace(w, force_weight=cut(w.force_weight, J), excitation_weight=cut(w.excitation_weight, J),
                               activation_weight=cut(w.activation_weight, J), actuator_weight=cut(w.actuator_weight, A),
                               emg_weight=None, metabolic_weight=None, metabolic=None)


def implied_excitation(model: Any, scheme: str, a0: np.ndarray, a1: np.ndarray, u0: np.ndarray,
                       ts: float) -> tuple[np.ndarray, np.ndarray]:
    """(u1, feasible): the excitation that takes a0 (excitation u0) to a1 in one step, from the
    activation model's inversion (clipped to [0, 1]; ``feasible`` False where none in range does it)."""
    if scheme == "backward_euler":
        rate = (a1 - a0) / ts
    else:  # trapezoidal
        rate = 2.0 * (a1 - a0) / ts - np.asarray(model.rate(a0, u0))
    return model.invert(a1, rate, return_feasible=True)


def reachable(model: Any, scheme: str, a0: np.ndarray, u0: np.ndarray, ts: float, umin: np.ndarray,
              umax: np.ndarray, n_grid: int = 41) -> tuple[np.ndarray, np.ndarray]:
    """[lo, hi] of the activations one step can reach from a0 with an excitation in [umin, umax].

    The extremes over a grid of excitations: He's rate is not monotone in u below its vertex, so
    the lowest activation need not come from u = umin; between grid points the box is conservative.
    """
    g = np.linspace(0.0, 1.0, n_grid)[:, None]
    U = umin + (umax - umin) * g
    reach = discretization.step(model, scheme, np.broadcast_to(a0, U.shape), np.broadcast_to(u0, U.shape), U, ts)
    return reach.min(axis=0), reach.max(axis=0)


class MSO:
    """The compiled per-frame program of one block; :meth:`solve` sweeps the frames."""

    def __init__(self, tr: Transcription, activation_model: Any, *, scheme: str = discretization.DEFAULT_SCHEME) -> None:
        if scheme in discretization.HELD_SCHEMES:
            raise PhysinvInputError(f"MSO needs a scheme in which a frame's own excitation acts on it (backward_euler or "
                                    f"trapezoidal), got {scheme!r}")
        t0 = time.perf_counter()
        self.tr, self.model, self.scheme = tr, activation_model, scheme
        K, J, N, A = tr.K, tr.J, tr.N, tr.A
        self.a = cp.Variable(J, name="a")
        self.c = cp.Variable(A, name="c") if A else None
        self.Rk = cp.Parameter((N, J), name="R_slope")
        self.rhs = cp.Parameter(N, name="tau")
        self.lo, self.hi = cp.Parameter(J, name="a_lo"), cp.Parameter(J, name="a_hi")
        self.off, self.slope = cp.Parameter(J, name="offset"), cp.Parameter(J, name="slope")
        lhs = self.Rk @ self.a
        cons = [self.a >= self.lo, self.a <= self.hi]
        if A:
            B = tr.eq_c[:N, :A].toarray()  # the same actuation rows at every frame
            lhs = lhs + B @ self.c
            lo, hi = tr.bounds()["c"]
            for i in range(A):
                if np.isfinite(lo[i]):
                    cons.append(self.c[i] >= lo[i])
                if np.isfinite(hi[i]):
                    cons.append(self.c[i] <= hi[i])
        cons.append(lhs == self.rhs)
        obj, self.criterion = criterion(tr.objective)
        w = objective_data(obj, tr.problem)
        C = np.tile(w.force_scale, K)
        self.off_n, self.slope_n = tr.contraction.offset.ravel() / C, tr.contraction.slope.ravel() / C
        self.terms = objective_terms(
            _frame_weights(w, min(1, K - 1), J, A), force_normalized=self.off + cp.multiply(self.slope, self.a),
            activation=self.a, excitation=self.a, actuator=self.c, emg_residual=None, wsum=_cvx_wsum)
        self.problem = cp.Problem(cp.Minimize(sum(self.terms.values())), cons)
        self.build_s = time.perf_counter() - t0

    def _frame(self, k: int, lo: np.ndarray, hi: np.ndarray) -> tuple[str, np.ndarray | None, np.ndarray]:
        tr = self.tr
        J, N, A = tr.J, tr.N, tr.A
        rows, cols = slice(k * N, (k + 1) * N), slice(k * J, (k + 1) * J)
        self.Rk.value = tr.eq_a[rows, cols].toarray()
        self.rhs.value = tr.eq_rhs[rows]
        self.off.value, self.slope.value = self.off_n[cols], self.slope_n[cols]
        self.lo.value, self.hi.value = lo, hi
        try:
            self.problem.solve(solver=cp.CLARABEL)
            status = self.problem.status
        except cp.error.SolverError:
            status = "solver_error"
        if status not in _OK or self.a.value is None:
            return status, None, np.zeros(A)
        return status, np.clip(np.asarray(self.a.value), 0.0, 1.0), (np.asarray(self.c.value) if A else np.zeros(0))

    def solve(self) -> Phase1Solution:
        """Sweep the frames; never raises for solver trouble (frames that fail are reported)."""
        tr, model = self.tr, self.model
        K, J, A = tr.K, tr.J, tr.A
        p = tr.problem
        ts = p.sample_period
        umin, umax = np.asarray(p.min_excitation, float), np.asarray(p.max_excitation, float)
        w0, c0 = time.perf_counter(), time.process_time()
        a = np.full((K, J), np.nan)
        u = np.full((K, J), np.nan)
        c = np.zeros((K, A))
        infeasible, failed = [], []
        zeros, ones = np.zeros(J), np.ones(J)
        for k in range(K):
            if k == 0:  # steady start u = a: the excitation bounds bound the activation
                lo, hi = np.clip(umin, 0.0, 1.0), np.clip(umax, 0.0, 1.0)
            else:
                lo, hi = reachable(model, self.scheme, a[k - 1], u[k - 1], ts, umin, umax)
                lo, hi = np.clip(lo, 0.0, 1.0), np.clip(hi, 0.0, 1.0)
            status, ak, ck = self._frame(k, lo, hi)
            if ak is None and k:
                infeasible.append(float(p.time[k]))
                status, ak, ck = self._frame(k, zeros, ones)
            if ak is None:
                failed.append(float(p.time[k]))
                break
            a[k], c[k] = ak, ck
            # Frame 0 is static optimization started at steady state (u = a); later excitations from the
            # inverted dynamics.
            u[k] = ak if k == 0 else implied_excitation(model, self.scheme, a[k - 1], ak, u[k - 1], ts)[0]
        wall, cpu = time.perf_counter() - w0, time.process_time() - c0
        ok = not failed
        status = "optimal" if ok else from_cvxpy("infeasible", "")
        nan = float("nan")
        terms: dict[str, float] = {}
        report = PhaseReport(
            phase="mso", status=status, solver_status="all frames solved" if ok else f"frame at t={failed[0]} s failed",
            message="" if not infeasible else f"{len(infeasible)} frame(s) infeasible with the previous-frame bounds",
            iterations=K, wall_s=wall, cpu_s=cpu, build_s=self.build_s, n_variables=J + A,
            n_constraints=int(sum(int(np.prod(cn.shape)) for cn in self.problem.constraints)),
            objective=nan, details={"infeasible_frames_s": infeasible, "n_infeasible_frames": len(infeasible),
                                    "scheme": self.scheme, "criterion": self.criterion})
        if not ok:
            return Phase1Solution(np.full(K * J, nan), np.full(K * J, nan), np.full(K * A, nan), report, terms)
        return Phase1Solution(a.ravel(), u.ravel(), c.ravel(), report, terms)


def solve_mso(tr: Transcription, activation_model: Any, *, scheme: str = discretization.DEFAULT_SCHEME) -> Phase1Solution:
    """Modified static optimization of a block (see the module docstring)."""
    return MSO(tr, activation_model, scheme=scheme).solve()
