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
intermediate excitation), though with its own duality gap. ``ChainDual.maximize`` climbs g from a
starting λ by projected-free subgradient steps toward a target (Polyak's step); every value it
reports is a valid bound, the best one is kept.

Covered: backward Euler and exact_zoh (each step ties a(k−1) and a(k) only), costs whose terms are
squares of a and c (Σ (F/C)², Σ a², Σ c²).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from physinv.certify.cost import diagonal_cost
from physinv.certify.program import ExactProgram, NotCovered
from physinv.certify.relaxation import Relaxation

__all__ = ["ChainDual", "DualResult", "DualCeiling", "ceiling"]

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


class ChainDual:
    """g(λ, μ) of one block's program (module docstring) on the grids of ``rx``'s rate bounds."""

    def __init__(self, rx: Relaxation) -> None:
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
                self.groups.append((js, b.x, *self._predecessors(b)))
        self.Ea = prog.tr.eq_a.tocsc()
        self.Ec = prog.tr.eq_c.tocsc() if prog.A else None

    def _muscle_groups(self) -> np.ndarray:
        rel = self.rx.rel
        out = np.full(self.prog.J, -1)
        out[rel.muscle] = rel.group
        return out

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
        p_lo = np.clip(p_lo, 0, n - 1)
        p_hi = np.clip(p_hi, -1, n - 1)
        return p_lo, p_hi

    # -- one evaluation ---------------------------------------------------------------------
    def _chain(self, js: np.ndarray, g: np.ndarray, p_lo: np.ndarray, p_hi: np.ndarray, pi: np.ndarray,
               first: np.ndarray, last: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """DP minima [len(js)] and argmin trajectories [K, len(js)] of muscles ``js``; ``pi`` [K, len(js)]
        linear coefficients, ``first`` [len(js), n] cost offsets of a(0)'s cells (inf: excluded),
        ``last`` [len(js)] linear coefficients on a(K−1)."""
        K = self.prog.K
        n = g.size - 1
        lo_, hi_ = g[None, :-1], g[None, 1:]
        empty = p_hi < p_lo
        length = np.maximum(p_hi - p_lo + 1, 1)
        level = np.floor(np.log2(length)).astype(int)
        by_level = [(lv, np.flatnonzero((level == lv) & ~empty)) for lv in np.unique(level)]
        V = None
        back = []
        argpts = []
        for k in range(K):
            P, Q, R = self.P[k, js][:, None], (self.Q[k, js] + pi[k])[:, None], self.R[k, js][:, None]
            if k == K - 1:
                Q = Q + last[:, None]
            with np.errstate(divide="ignore", invalid="ignore"):
                v = np.where(P > 0, -Q / (2 * np.where(P > 0, P, 1.0)), np.where(Q >= 0, -np.inf, np.inf))
            a = np.clip(v, lo_, hi_)
            cm = P * a * a + Q * a + R
            argpts.append(a)
            if k == 0:
                V = cm + first
                back.append(None)
                continue
            # range minima of V over [p_lo(q), p_hi(q)] from a sparse table of minima and argmins
            tabs, args = [V], [np.broadcast_to(np.arange(n), V.shape)]
            for lv in range(int(level.max())):
                s = 1 << lv
                T, I = tabs[-1], args[-1]
                m = T.shape[1] - s
                take = T[:, :m] <= T[:, s:s + m]
                tabs.append(np.where(take, T[:, :m], T[:, s:s + m]))
                args.append(np.where(take, I[:, :m], I[:, s:s + m]))
            best = np.full(V.shape, np.inf)
            arg = np.zeros(V.shape, np.int32)
            for lv, q in by_level:
                s = 1 << lv
                i1, i2 = p_lo[q], p_hi[q] - s + 1
                v1, v2 = tabs[lv][:, i1], tabs[lv][:, i2]
                take = v1 <= v2
                best[:, q] = np.where(take, v1, v2)
                arg[:, q] = np.where(take, args[lv][:, i1], args[lv][:, i2])
            V = cm + best
            back.append(arg)
        q = np.argmin(V, axis=1)
        val = V[np.arange(js.size), q]
        traj = np.empty((K, js.size))
        rows = np.arange(js.size)
        for k in range(K - 1, -1, -1):
            traj[k] = argpts[k][rows, q]
            if k:
                q = back[k][rows, q]
        return val, traj

    def value(self, lam: np.ndarray, mu: np.ndarray | None = None
              ) -> tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(g(λ, μ), its supergradient in λ [K*N] and μ [J], the muscles' argmin trajectories [K*J] and
        the actuator controls' minimizers [K*A])."""
        prog, tr = self.prog, self.prog.tr
        K, J = prog.K, prog.J
        periodic = prog.initial == "periodic"
        mu = np.zeros(J) if mu is None or not periodic else np.asarray(mu, float)
        pi = (self.Ea.T @ lam).reshape(K, J)
        total = -float(lam @ tr.eq_rhs)
        traj = np.empty((K, J))
        for js, g, p_lo, p_hi in self.groups:
            first = np.zeros((js.size, g.size - 1))
            if prog.initial == "steady":
                ulo, uhi = prog.u_lo[js][:, None], prog.u_hi[js][:, None]
                first = np.where((g[None, 1:] >= ulo) & (g[None, :-1] <= uhi), 0.0, np.inf)
            pik = pi[:, js].copy()
            pik[0] += mu[js]  # μ (a(0) − a(K−1))
            val, tj = self._chain(js, g, p_lo, p_hi, pik, first, -mu[js])
            total += float(np.sum(val - PAD * (1.0 + np.abs(val))))
            traj[:, js] = tj
        c = np.zeros(K * prog.A)
        if prog.A:
            gc = self.Ec.T @ lam
            Pc, Qc, Rc = self.cost_c if self.cost_c is not None else (np.zeros_like(gc),) * 3
            Qt = Qc + gc
            with np.errstate(divide="ignore", invalid="ignore"):
                v = np.where(Pc > 0, -Qt / (2 * np.where(Pc > 0, Pc, 1.0)), np.where(Qt >= 0, -np.inf, np.inf))
            c = np.clip(v, prog.c_lo, prog.c_hi)
            if not np.all(np.isfinite(c)):
                return -np.inf, np.zeros_like(lam), np.zeros(J), traj.ravel(), c
            total += float(np.sum(Pc * c * c + Qt * c + Rc))
        sub = tr.eq_a @ traj.ravel() + (tr.eq_c @ c if prog.A else 0.0) - tr.eq_rhs
        sub_mu = traj[0] - traj[-1] if periodic else np.zeros(J)
        return total, sub, sub_mu, traj.ravel(), c

    def start(self, sol: Any) -> tuple[np.ndarray, np.ndarray]:
        """(λ, μ) from a solved relaxation (``RelaxationSolution``): its equilibrium multipliers and, for
        the periodic initial condition, those of its rows a(0) − a(K−1) = 0 (the only rows of
        ``Relations.E`` under backward Euler and exact_zoh with that condition)."""
        J = self.prog.J
        mu = sol.extra_dual if self.prog.initial == "periodic" and sol.extra_dual.size == J else np.zeros(J)
        return np.asarray(sol.equilibrium_dual, float), np.asarray(mu, float)

    def maximize(self, lam0: np.ndarray, *, target: float, time_limit_s: float = 60.0, max_evaluations: int = 200,
                 mu0: np.ndarray | None = None, stop: float | None = None) -> DualResult:
        """Subgradient ascent from λ0 with Polyak's step toward ``target`` (an incumbent objective);
        the step factor halves after 5 evaluations without improvement, restarting from the best λ.
        Stops once the bound reaches ``stop`` (default ``target``: e.g. the incumbent less the gap tolerance)."""
        stop = target if stop is None else stop
        t0 = time.perf_counter()
        J = self.prog.J
        lam, mu = np.asarray(lam0, float).copy(), (np.zeros(J) if mu0 is None else np.asarray(mu0, float).copy())
        best, best_lam, best_mu = -np.inf, lam.copy(), mu.copy()
        theta, stall, hist = 1.0, 0, []
        for _ in range(max_evaluations):
            v, s, s_mu, _, _ = self.value(lam, mu)
            hist.append(v)
            if v > best:
                best, best_lam, best_mu, stall = v, lam.copy(), mu.copy(), 0
            else:
                stall += 1
                if stall >= 5:
                    theta, stall = theta / 2, 0
                    lam, mu = best_lam.copy(), best_mu.copy()
            norm2 = float(s @ s + s_mu @ s_mu)
            if theta < 1e-3 or norm2 <= 0 or time.perf_counter() - t0 > time_limit_s or best >= stop:
                break
            step = theta * max(target - v, 1e-12 * abs(target)) / norm2
            lam, mu = lam + step * s, mu + step * s_mu
        return DualResult(best, best_lam, best_mu, len(hist), time.perf_counter() - t0, hist)


@dataclass
class DualCeiling:
    """``ChainDual.ceiling``: ``upper`` ≥ max_λ g(λ) (the Dantzig–Wolfe master's value: no multiplier
    gives a better bound than that), ``lower`` the best g met on the way (a valid bound), after
    ``columns`` trajectories per muscle."""

    upper: float
    lower: float
    columns: int
    wall_s: float
    history: list[tuple[float, float]] = field(default_factory=list)  # (lower, upper) per iteration


def _master(dual: ChainDual, B: np.ndarray, F: np.ndarray, T: int) -> tuple[float, np.ndarray]:
    """The Dantzig–Wolfe master: min Σ w φ + cost(c) over convex weights w of each muscle's T columns
    and controls c in bounds, s.t. equilibrium B w + E_c c = τ; (value, equilibrium multipliers)."""
    import warnings

    import cvxpy as cp
    import scipy.sparse as sp

    from physinv.certify.relaxation import CLARABEL_CERTIFY_OPTIONS

    prog, tr = dual.prog, dual.prog.tr
    J = prog.J
    w = cp.Variable(T * J, nonneg=True)
    lhs = B @ w
    cost: Any = F @ w
    cons = []
    if prog.A:
        c = cp.Variable(prog.K * prog.A)
        Pc, Qc, Rc = dual.cost_c if dual.cost_c is not None else (np.zeros(c.size),) * 3
        lhs = lhs + tr.eq_c @ c
        cost = cost + cp.sum(cp.multiply(Pc, cp.square(c))) + Qc @ c + float(np.sum(Rc))
        fl, fh = np.isfinite(prog.c_lo), np.isfinite(prog.c_hi)
        if fl.any():
            cons.append(c[np.flatnonzero(fl)] >= prog.c_lo[fl])
        if fh.any():
            cons.append(c[np.flatnonzero(fh)] <= prog.c_hi[fh])
    eq = lhs == tr.eq_rhs
    cons += [eq, sp.kron(np.ones((1, T)), sp.eye(J)) @ w == 1]
    prob = cp.Problem(cp.Minimize(cost), cons)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        prob.solve(solver=cp.CLARABEL, **CLARABEL_CERTIFY_OPTIONS)
    if prob.status != "optimal":
        return float("nan"), np.zeros(tr.eq_rhs.size)
    return float(prob.value), np.asarray(eq.dual_value, float)


def ceiling(dual: ChainDual, lam0: np.ndarray, feasible_a: np.ndarray, *, iterations: int = 60,
            time_limit_s: float = 600.0) -> DualCeiling:
    """How high the chain dual can go: Dantzig–Wolfe column generation from λ0, the columns the DP's
    trajectories (at their exact costs φ) and an exact feasible point's (``feasible_a``, e.g. Phase
    II's: the master is feasible from the start). The master's optimum is over convex combinations of
    points of the muscles' chain sets at costs ≥ their convex envelope, so it is ≥ the convexified
    program's optimum = max_λ g(λ): an upper estimate of every bound the dual can give, which falls as
    columns are added. Not for the periodic initial condition (its μ couples a(0) and a(K−1))."""
    prog = dual.prog
    if prog.initial == "periodic":
        raise NotCovered("the dual's ceiling does not cover the periodic initial condition")
    t0 = time.perf_counter()
    K, J = prog.K, prog.J
    Ea = dual.Ea
    cols_of = [Ea[:, np.arange(K) * J + j] for j in range(J)]  # [m, K] per muscle

    def column(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        X = np.asarray(a, float).reshape(K, J)
        B = np.stack([cols_of[j] @ X[:, j] for j in range(J)], axis=1)  # [m, J]
        return B, (dual.P * X * X + dual.Q * X + dual.R).sum(axis=0)

    Bs, Fs = [], []
    for a in (feasible_a,):
        b, f = column(a)
        Bs.append(b)
        Fs.append(f)
    lam, lower, upper, hist = np.asarray(lam0, float), -np.inf, np.inf, []
    for _ in range(iterations):
        g, _, _, traj, _ = dual.value(lam)
        lower = max(lower, g)
        b, f = column(traj)
        Bs.append(b)
        Fs.append(f)
        value, lam_new = _master(dual, np.concatenate(Bs, axis=1), np.concatenate(Fs), len(Bs))
        if np.isfinite(value):
            upper = min(upper, value)
            lam = lam_new
        hist.append((lower, upper))
        if time.perf_counter() - t0 > time_limit_s or upper - lower <= 1e-9 * abs(upper):
            break
    return DualCeiling(upper, lower, len(Bs), time.perf_counter() - t0, hist)
