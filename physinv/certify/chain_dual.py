"""A Lagrangian dual bound with each muscle's activation chain solved exactly (dynamic programming).

Moment equilibrium is the only constraint that couples muscles. Relaxing it with multipliers λ
(one per equilibrium row) splits the program into one problem per muscle — its activation history
under the exact dynamics, cost Σ_k φ_kj(a_kj) + (E_aᵀλ)_kj a_kj — and one per actuator control, and

    g(λ) = Σ_j min_{a_j exact} [φ_j(a_j) + (E_aᵀλ)_jᵀ a_j] + min_{c in bounds} [φ_c(c) + (E_cᵀλ)ᵀ c] − λᵀτ

is below the global optimum for every λ (weak duality: at an exact feasible point with equilibrium
met, the Lagrangian equals the cost). Each muscle's problem is a chain over samples, solved
globally by dynamic programming over the cells of its rate bounds' grid (``envelopes.RateBounds``):

* a transition from cell p at sample k−1 to cell q at k is kept unless no pair of points in them
  can satisfy the rigorous rate interval [PL[L], PL[U]] (backward Euler: a(k−1) ∈
  [a − ts·PL[U](a), a − ts·PL[L](a)] for a = a(k); exact_zoh: a(k) ∈ [a + ts·PL[L](a), a + ts·PL[U](a)]
  for a = a(k−1); PL is linear on every cell, so the extremes are at cell ends);
* a cell's cost is the minimum of the (convex quadratic) sample cost over the cell.

Every exact trajectory passes through a chain of kept transitions at no less cost than the chain's,
so the DP's minimum is below the muscle problem's minimum, and g computed with it stays a valid
bound. The initial condition enters the first sample's cells (steady: a(0) ∈ [u_lo, u_hi]) or, for
the periodic one, is relaxed with a multiplier μ_j of its own (a(0) − a(K−1)).

The bound is the convexification of each muscle's whole trajectory set: tighter than the per-step
convex envelopes of ``relaxation`` where the dynamics are nonconvex (He's fastest deactivation at an
intermediate excitation), though with its own duality gap. The grid costs bound too: a kept
transition lets a trajectory gain up to a cell per step over the exact rate, so the DP's minimum
falls below the exact one by an amount that shrinks with the cells. ``ChainDual(rx, width=w)`` runs the
DP on the rate bounds' grid with every cell split to at most w (``RateBounds.refined``: the same
valid bounds). Measured on the He 60 Hz study (40 muscles × 68 samples, 38.2873 the best point known),
max over λ of g: 37.984 on the default grid (4499 cells), 38.137 at w = 1e-4 (13 300), 38.220 at
2.5e-5 (43 096), ≥ 38.253 at 6.25e-6 (162 920 cells, ~2 s per evaluation): the gap to 38.2873 falls
about as the square root of w (benchmarks/results/certified_gap.md). The DP is compiled (numba): a sliding-window minimum over each
cell's predecessor range, 45 ms per evaluation on the default grid where numpy's sparse tables took
0.49 s. ``ChainDual.maximize`` climbs g by a proximal bundle method; every value it reports is a
valid bound, the best one is kept.

Covered: backward Euler and exact_zoh (each step ties a(k−1) and a(k) only), costs whose terms are
squares of a and c (Σ (F/C)², Σ a², Σ c²).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sp
from numba import njit

from physinv.certify.cost import diagonal_cost
from physinv.certify.program import ExactProgram, NotCovered
from physinv.certify.relaxation import Relaxation

__all__ = ["ChainDual", "DualResult"]

PAD = 1e-9
"""Relative pad subtracted from each muscle's DP minimum against rounding."""


@dataclass
class DualResult:
    """The best bound found, its multipliers, and the bound at every evaluation."""

    lower_bound: float
    lam: np.ndarray
    mu: np.ndarray
    evaluations: int
    wall_s: float
    history: list[float] = field(default_factory=list)
    traj: np.ndarray | None = None  # the muscles' DP trajectories [K*J] at the best multipliers
    converged: bool = False  # the bundle's predicted increase fell below its tolerance


class ChainDual:
    """g(λ, μ) of one block's program (module docstring) on the grids of ``rx``'s rate bounds, their
    cells split to at most ``width`` (activation) when given."""

    def __init__(self, rx: Relaxation, *, width: float | None = None) -> None:
        prog: ExactProgram = rx.prog
        if prog.scheme not in ("backward_euler", "exact_zoh"):
            raise NotCovered(f"the chain dual covers backward_euler and exact_zoh, not {prog.scheme!r}")
        cost = diagonal_cost(prog.tr)
        if cost is None:
            raise NotCovered("the chain dual covers costs of squares of a and c only (not Σ (F/C)³)")
        self.rx, self.prog = rx, prog
        K, J = prog.K, prog.J
        self.P, self.Q, self.R = (v.reshape(K, J) for v in cost["a"])
        self.cost_c = cost.get("c")
        # per group of muscles: the grid, the predecessor cell range of every cell, the initial cells
        self.groups = []
        muscle_group = self._muscle_groups()
        for g, b in enumerate(rx.rel.bounds):
            js = np.flatnonzero(muscle_group == g)
            if js.size:
                b = b if width is None else b.refined(width)
                self.groups.append((js, b.x, *self._predecessors(b), self._first_cells(js, b.x)))
        self.Ea = prog.tr.eq_a.tocsc()
        self.Ec = prog.tr.eq_c.tocsc() if prog.A else None

    def _muscle_groups(self) -> np.ndarray:
        rel = self.rx.rel
        out = np.full(self.prog.J, -1)
        out[rel.muscle] = rel.group
        return out

    def _first_cells(self, js: np.ndarray, g: np.ndarray) -> np.ndarray:
        """[len(js), n cells] cost offsets of a(0)'s cells: the steady condition a(0) ∈ [u_lo, u_hi]
        excludes (inf) the cells outside it; the others add nothing."""
        if self.prog.initial != "steady":
            return np.zeros((js.size, g.size - 1))
        ulo, uhi = self.prog.u_lo[js][:, None], self.prog.u_hi[js][:, None]
        return np.where((g[None, 1:] >= ulo) & (g[None, :-1] <= uhi), 0.0, np.inf)

    def _predecessors(self, b: Any) -> tuple[np.ndarray, np.ndarray]:
        """(P_lo, P_hi) [n cells]: the cells at k−1 that may precede each cell at k."""
        g, ts, n = b.x, self.prog.ts, b.x.size - 1
        if self.prog.scheme == "backward_euler":  # a(k−1) ∈ [a − ts·U(a), a − ts·L(a)], a = a(k)
            lo_end, hi_end = g - ts * b.upper, g - ts * b.lower
            lo = np.minimum(lo_end[:-1], lo_end[1:])
            hi = np.maximum(hi_end[:-1], hi_end[1:])
            p_lo = np.searchsorted(g, lo, side="right") - 1
            p_hi = np.searchsorted(g, hi, side="left") - 1
        else:  # a(k) ∈ [a + ts·L(a), a + ts·U(a)], a = a(k−1): cells p whose successor interval meets q
            lo_end, hi_end = g + ts * b.lower, g + ts * b.upper
            s_lo = np.minimum(lo_end[:-1], lo_end[1:])
            s_hi = np.maximum(hi_end[:-1], hi_end[1:])
            # the contiguous hull of {p : [s_lo(p), s_hi(p)] ∩ cell q ≠ ∅} (monotone envelopes: a superset)
            p_lo = np.searchsorted(np.maximum.accumulate(s_hi), g[:-1], side="left")
            p_hi = n - 1 - np.searchsorted(np.maximum.accumulate(-s_lo[::-1]), -g[1:], side="left")
        p_lo = np.clip(p_lo, 0, n - 1).astype(np.int64)
        p_hi = np.clip(p_hi, -1, n - 1).astype(np.int64)
        return p_lo, p_hi

    # -- one evaluation ---------------------------------------------------------------------
    def _chain(self, js: np.ndarray, g: np.ndarray, p_lo: np.ndarray, p_hi: np.ndarray, pi: np.ndarray,
               first: np.ndarray, last: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """DP minima [len(js)] and argmin trajectories [K, len(js)] of muscles ``js``; ``pi`` [K, len(js)]
        linear coefficients, ``first`` [len(js), n] cost offsets of a(0)'s cells (inf: excluded),
        ``last`` [len(js)] linear coefficients on a(K−1)."""
        f64 = lambda x: np.ascontiguousarray(x, dtype=np.float64)  # noqa: E731
        return _chain_dp(f64(self.P[:, js]), f64(self.Q[:, js] + pi), f64(self.R[:, js]), f64(g), p_lo, p_hi,
                         f64(first), f64(last))

    def value(self, lam: np.ndarray, mu: np.ndarray | None = None) -> tuple[float, np.ndarray, np.ndarray]:
        """(g(λ, μ), the muscles' argmin trajectories [K*J], the actuator controls' minimizers [K*A])."""
        prog, tr = self.prog, self.prog.tr
        K, J = prog.K, prog.J
        mu = np.zeros(J) if mu is None or prog.initial != "periodic" else np.asarray(mu, float)
        pi = (self.Ea.T @ lam).reshape(K, J)
        total = -float(lam @ tr.eq_rhs)
        traj = np.empty((K, J))
        for js, g, p_lo, p_hi, first in self.groups:
            pik = pi[:, js].copy()
            pik[0] += mu[js]  # μ (a(0) − a(K−1))
            val, tj = self._chain(js, g, p_lo, p_hi, pik, first, -mu[js])
            total += float(np.sum(val - PAD * (1.0 + np.abs(val))))
            traj[:, js] = tj
        value_c, c = self._controls(lam)
        return (total + value_c if np.isfinite(value_c) else -np.inf), traj.ravel(), c

    def start(self, sol: Any) -> tuple[np.ndarray, np.ndarray]:
        """(λ, μ) from a solved relaxation (``RelaxationSolution``): its equilibrium multipliers and, for
        the periodic initial condition, those of its rows a(0) − a(K−1) = 0 (the only rows of
        ``Relations.E`` under backward Euler and exact_zoh with that condition)."""
        J = self.prog.J
        mu = sol.extra_dual if self.prog.initial == "periodic" and sol.extra_dual.size == J else np.zeros(J)
        return np.asarray(sol.equilibrium_dual, float), np.asarray(mu, float)

    def _controls(self, lam: np.ndarray) -> tuple[float, np.ndarray]:
        """min over the actuator controls c in their bounds of φ_c(c) + (E_cᵀλ)ᵀc: (value, minimizer [K*A])."""
        if not self.prog.A:
            return 0.0, np.zeros(0)
        gc = self.Ec.T @ lam
        Pc, Qc, Rc = self.cost_c if self.cost_c is not None else (np.zeros_like(gc),) * 3
        Qt = Qc + gc
        with np.errstate(divide="ignore", invalid="ignore"):
            v = np.where(Pc > 0, -Qt / (2 * np.where(Pc > 0, Pc, 1.0)), np.where(Qt >= 0, -np.inf, np.inf))
        c = np.clip(v, self.prog.c_lo, self.prog.c_hi)
        if not np.all(np.isfinite(c)):
            return -np.inf, c
        return float(np.sum(Pc * c * c + Qt * c + Rc)), c

    def _columns(self, traj: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Each muscle's column of a trajectory set [K*J]: its coupling rows (equilibrium, then for the
        periodic condition a(0) − a(K−1) in the muscle's own row) [rows, J] and its exact cost [J]."""
        K, J = self.prog.K, self.prog.J
        X = np.asarray(traj, float).reshape(K, J)
        B = self.Ea @ sp.csc_matrix((X.ravel(), (np.arange(K * J), np.tile(np.arange(J), K))), shape=(K * J, J))
        B = B.toarray()
        if self.prog.initial == "periodic":
            B = np.vstack([B, np.diag(X[0] - X[-1])])
        return B, (self.P * X * X + self.Q * X + self.R).sum(axis=0)

    def maximize(self, lam0: np.ndarray, *, mu0: np.ndarray | None = None, stop: float = np.inf,
                 time_limit_s: float = 60.0, max_evaluations: int = 200, tol: float = 1e-6, step: float = 10.0,
                 stall: float = 0.0) -> DualResult:
        """Maximize g from (λ0, μ0) by a proximal bundle method: each muscle keeps the DP trajectories met
        so far as columns; a master QP (Clarabel) over convex combinations of each muscle's columns and
        the controls, with a proximal term (step t) around the current centre, gives the next (λ, μ) =
        centre + t·(coupling residual); the centre moves when g rises by ≥ 10 % of the increase the
        columns predict (t doubles at ≥ 50 %, halves otherwise). Converged when the predicted increase
        is ≤ ``tol``·max(1, |g|) (no multiplier gives more than that above the centre on these columns)
        or, with a finite ``stop``, ≤ ``stall``·(stop − g) (what is left to gain here is small beside
        what is missing). Stops at ``stop``, ``time_limit_s`` or ``max_evaluations``. Every value is a valid bound; the
        best is kept. Measured on the He 60 Hz study (40 muscles × 68 samples, default grid): 37.984 in
        66 evaluations, 30 s, where Polyak-step subgradient ascent had reached 37.971 in 116."""
        import clarabel

        t0 = time.perf_counter()
        prog, tr = self.prog, self.prog.tr
        J, periodic = prog.J, prog.initial == "periodic"
        m = tr.eq_rhs.size
        y = np.concatenate([np.asarray(lam0, float), np.zeros(J) if mu0 is None else np.asarray(mu0, float)]) \
            if periodic else np.asarray(lam0, float).copy()
        split = lambda yy: (yy[:m], yy[m:] if periodic else None)  # noqa: E731
        rhs = np.concatenate([tr.eq_rhs, np.zeros(J)]) if periodic else tr.eq_rhs
        M = rhs.size
        C = prog.K * prog.A
        Ec = sp.vstack([self.Ec, sp.csc_matrix((J, C))]) if (periodic and C) else (self.Ec if C else None)
        Pc, Qc, Rc = self.cost_c if (C and self.cost_c is not None) else (np.zeros(C),) * 3
        fl, fh = (np.isfinite(prog.c_lo), np.isfinite(prog.c_hi)) if C else (np.zeros(0, bool),) * 2

        def evaluate(yy: np.ndarray) -> tuple[float, np.ndarray]:
            v, traj, _ = self.value(*split(yy))
            return v, traj

        g_c, traj = evaluate(y)
        best = (g_c, y.copy(), traj)
        cols_B, cols_F, owner = [], [], []

        def add(trj: np.ndarray) -> None:
            B, F = self._columns(trj)
            cols_B.extend(B.T)
            cols_F.extend(F)
            owner.extend(range(J))

        add(traj)
        hist, t, evals, converged = [g_c], float(step), 1, False
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = 1e-10
        while evals < max_evaluations and time.perf_counter() - t0 < time_limit_s and best[0] < stop:
            T = len(cols_F)
            B = sp.csc_matrix(np.column_stack(cols_B))
            F = np.asarray(cols_F)
            own = np.asarray(owner)
            # x = [w (T), c (C), r (M)]: min F·w + φ_c(c) + ŷ·r + t/2 |r|², r = B w + E_c c − rhs, Σ_j w = 1
            P = sp.diags(np.concatenate([np.zeros(T), 2 * Pc, np.full(M, t)])).tocsc()
            q = np.concatenate([F, Qc, y])
            blocks = [[-B, -Ec, sp.eye(M)] if C else [-B, sp.eye(M)],
                      [sp.csc_matrix((np.ones(T), (own, np.arange(T))), shape=(J, T))] + [None] * (2 if C else 1)]
            ineq = [sp.hstack([-sp.eye(T), sp.csc_matrix((T, C + M))])]
            b_in = [np.zeros(T)]
            for mask, sign, bound in ((fl, -1.0, prog.c_lo if C else None), (fh, 1.0, prog.c_hi if C else None)):
                if mask.any():
                    E = sign * sp.eye(C, format="csr")[np.flatnonzero(mask)]
                    ineq.append(sp.hstack([sp.csc_matrix((E.shape[0], T)), E, sp.csc_matrix((E.shape[0], M))]))
                    b_in.append(sign * bound[mask])
            A_eq, A_in = sp.bmat(blocks).tocsc(), sp.vstack(ineq).tocsc()
            sol = clarabel.DefaultSolver(P, q, sp.vstack([A_eq, A_in]).tocsc(),
                                         np.concatenate([-rhs, np.ones(J)] + b_in),
                                         [clarabel.ZeroConeT(A_eq.shape[0]), clarabel.NonnegativeConeT(A_in.shape[0])],
                                         settings).solve()
            if str(sol.status) not in ("Solved", "AlmostSolved"):
                break  # the bound so far stands
            x = np.asarray(sol.x)
            w, r = x[:T], x[T + C:]
            y_new = y + t * r
            # the columns' model of g at y_new: the increase they predict
            per = F + y_new @ B
            model = sum(float(per[own == j].min()) for j in range(J)) - float(y_new @ rhs)
            model += self._controls(split(y_new)[0])[0]
            predicted = model - g_c
            if predicted <= max(tol * max(1.0, abs(g_c)), stall * (stop - g_c) if np.isfinite(stop) else 0.0):
                converged = True
                break
            g_new, traj = evaluate(y_new)
            evals += 1
            hist.append(g_new)
            if g_new > best[0]:
                best = (g_new, y_new.copy(), traj)
            if g_new - g_c >= 0.1 * predicted:  # a serious step
                if g_new - g_c >= 0.5 * predicted:
                    t *= 2.0
                y, g_c = y_new, g_new
            else:
                t = max(t / 2.0, 1e-8)
            keep = w > 1e-7  # columns without weight leave the master (one per muscle stays: Σ_j w = 1)
            cols_B[:] = [b for b, k in zip(cols_B, keep) if k]
            cols_F[:] = [f for f, k in zip(cols_F, keep) if k]
            owner[:] = [o for o, k in zip(owner, keep) if k]
            add(traj)
        lam, mu = split(best[1])
        return DualResult(best[0], lam, np.zeros(J) if mu is None else mu, evals, time.perf_counter() - t0, hist,
                          best[2], converged)


@njit(cache=True)
def _chain_dp(P, Q, R, g, p_lo, p_hi, first, last):  # pragma: no cover (compiled)
    """Per muscle j (columns of P, Q, R [K, m]), the DP of ``ChainDual._chain``: V_0(q) = cost_0(q) +
    first[j, q], V_k(q) = cost_k(q) + min over p in [p_lo(q), p_hi(q)] of V_k−1(p), cost_k(q) the
    minimum of P a² + Q a + R over cell q (plus last[j]·a at k = K−1). The ranges are monotone in q
    (both ends of the rate interval increase with a), so each minimum comes from a sliding-window deque:
    O(n) per sample. Returns (minima [m], argmin trajectories [K, m])."""
    K, m = P.shape
    n = g.size - 1
    val = np.empty(m)
    traj = np.empty((K, m))
    back = np.empty((K, n), np.int32)  # 68 samples × 162 920 cells: 44 MB
    V = np.empty(n)
    W = np.empty(n)
    dq = np.empty(n, np.int64)
    for j in range(m):
        for k in range(K):
            p, qq, r = P[k, j], Q[k, j] + (last[j] if k == K - 1 else 0.0), R[k, j]
            v = -qq / (2.0 * p) if p > 0 else (-np.inf if qq >= 0 else np.inf)
            if k == 0:
                for q in range(n):
                    a = min(max(v, g[q]), g[q + 1])
                    V[q] = p * a * a + qq * a + r + first[j, q]
                continue
            head, tail, nxt = 0, 0, 0
            for q in range(n):
                while nxt <= p_hi[q]:  # push the new predecessors, keeping the deque's values increasing
                    while tail > head and V[dq[tail - 1]] >= V[nxt]:
                        tail -= 1
                    dq[tail] = nxt
                    tail += 1
                    nxt += 1
                while tail > head and dq[head] < p_lo[q]:
                    head += 1
                if p_hi[q] < p_lo[q] or tail == head:
                    W[q] = np.inf
                    back[k, q] = 0
                    continue
                a = min(max(v, g[q]), g[q + 1])
                W[q] = p * a * a + qq * a + r + V[dq[head]]
                back[k, q] = dq[head]
            V[:] = W
        qb = int(np.argmin(V))
        val[j] = V[qb]
        for k in range(K - 1, -1, -1):
            p, qq = P[k, j], Q[k, j] + (last[j] if k == K - 1 else 0.0)
            v = -qq / (2.0 * p) if p > 0 else (-np.inf if qq >= 0 else np.inf)
            traj[k, j] = min(max(v, g[qb]), g[qb + 1])
            if k:
                qb = back[k, qb]
    return val, traj
