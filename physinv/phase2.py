"""Phase II: the exact nonconvex physiological inverse (CasADi + IPOPT), hot-started by Phase I.

The program is Phase I's with the identified linear activation model replaced by the exact
nonlinear activation dynamics, discretized with the same scheme the identification used
(``physinv.physiology.discretization``; trapezoidal by default). The affine contraction model is
kept, as in [P08] (exact for rigid tendons).

Formulation choices (each measured on this project's 2-core machines, METHOD.md §5):
* variables a, u ∈ [0, 1] and actuator controls c, forces eliminated (F = v + w·a) and the force
  cost written on F/Fmax, so every variable is O(1) (forces in newtons cost ~2× the iterations);
* a vectorized MX graph over the whole (J × K) activation matrix, simple bounds passed to IPOPT
  as variable bounds, linear equilibrium as a sparse matrix product;
* exact Hessian (limited-memory was 12–15× slower), MUMPS (SPRAL 4× slower), IPOPT's METIS
  ordering (``mumps_pivot_order=5``) only above ``METIS_THRESHOLD`` muscle-samples, where it pays;
* no IPOPT warm-start mode (it needed 154 iterations); the hot start is the primal point only,
  with a smaller initial barrier parameter (``HOT_START_OPTIONS``).
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from physinv.errors import PhysinvInputError
from physinv.objective import objective_terms
from physinv.phase1 import INITIAL_CONDITIONS, InitialCondition
from physinv.physiology import discretization
from physinv.status import PhaseReport, from_ipopt
from physinv.transcription import Transcription

METIS_THRESHOLD = 20000
"""Use METIS ordering in MUMPS when the block has more than this many muscle-samples (J·K)."""

DEFAULT_IPOPT_OPTIONS: dict[str, Any] = {
    "tol": 1e-8,
    "constr_viol_tol": 1e-9,
    "acceptable_tol": 1e-5,
    "max_iter": 3000,
    "linear_solver": "mumps",
    "print_level": 0,
    "sb": "yes",
}
HOT_START_OPTIONS: dict[str, Any] = {"mu_init": 1e-3}
"""From the Phase I optimum a smaller initial barrier parameter saves iterations (walking, right
leg, stress cost: 19 instead of 23; smaller bound_push/mu_init such as 1e-6 cost 26–50)."""


def _ca_wsum(w: np.ndarray, x: Any, p: int) -> Any:
    return ca.dot(ca.DM(w), x**2) if p == 2 else ca.dot(ca.DM(w), ca.fabs(x) ** p)


@dataclass
class Phase2Solution:
    """Phase II optimum (flat arrays), the terms of its objective and how the solve went."""

    a: np.ndarray
    u: np.ndarray
    c: np.ndarray
    report: PhaseReport
    terms: dict[str, float]


class Phase2:
    """The compiled nonlinear program of one block; ``solve(x0)`` may be called repeatedly."""

    def __init__(self, tr: Transcription, activation_model: Any, *, scheme: str = discretization.DEFAULT_SCHEME,
                 initial: InitialCondition = "steady", ipopt_options: dict[str, Any] | None = None) -> None:
        if initial not in INITIAL_CONDITIONS:
            raise PhysinvInputError(f"initial condition must be one of {INITIAL_CONDITIONS}, got {initial!r}")
        t0 = time.perf_counter()
        self.tr, self.model, self.scheme, self.initial = tr, activation_model, scheme, initial
        K, J, A = tr.K, tr.J, tr.A
        self.nx = 2 * K * J + K * A
        x = ca.MX.sym("x", self.nx)
        a, u, c = x[: K * J], x[K * J: 2 * K * J], x[2 * K * J:]
        # [K, J] views of the flat sample-major vectors: row k = sample k, so per-muscle
        # parameters broadcast along the last axis as in numpy.
        aK, uK = ca.reshape(a, J, K).T, ca.reshape(u, J, K).T
        dyn = discretization.residual(activation_model, scheme, aK[:-1, :], aK[1:, :], uK[:-1, :], uK[1:, :],
                                      tr.problem.sample_period)
        g = [ca.vec(dyn.T)]  # sample-major, like the variables
        eq = ca.mtimes(ca.DM(tr.eq_a.tocsc()), a) - ca.DM(tr.eq_rhs)
        if A:
            eq = eq + ca.mtimes(ca.DM(tr.eq_c.tocsc()), c)
        g.append(eq)
        if initial == "steady":
            g.append(a[:J] - u[:J])
        elif initial == "periodic":
            g.append(a[:J] - a[(K - 1) * J:])
        self.n_dyn = (K - 1) * J
        self.n_eq = K * tr.N
        off, slope = tr.force_normalized_parts()
        w = tr.weights
        emg_res = (u[w.emg_index.tolist()] - ca.DM(w.emg_target)) if w.emg_weight is not None else None
        terms = objective_terms(
            w, force_normalized=ca.DM(off) + ca.DM(slope) * a, activation=a, excitation=u,
            actuator=c if A else None, emg_residual=emg_res, wsum=_ca_wsum,
        )
        f = sum(terms.values())
        gg = ca.vertcat(*g)
        self.ng = int(gg.shape[0])
        opts = dict(DEFAULT_IPOPT_OPTIONS)
        if K * J > METIS_THRESHOLD:
            opts["mumps_pivot_order"] = 5
        opts.update(ipopt_options or {})
        self.ipopt_options = opts
        self._x = x
        self._nlp = {"x": x, "f": f, "g": gg}
        self._solvers: dict[tuple, Any] = {}
        b = tr.bounds()
        self.lbx = np.concatenate([b["a"][0], b["u"][0], b["c"][0]])
        self.ubx = np.concatenate([b["a"][1], b["u"][1], b["c"][1]])
        self.build_s = time.perf_counter() - t0

    def _solver(self, extra: dict[str, Any]) -> Any:
        key = tuple(sorted(extra.items()))
        if key not in self._solvers:
            opts = {**self.ipopt_options, **extra}
            self._solvers[key] = ca.nlpsol("phase2", "ipopt", self._nlp,
                                           {"ipopt": opts, "print_time": False, "error_on_fail": False})
        return self._solvers[key]

    def solve(self, a0: np.ndarray, u0: np.ndarray, c0: np.ndarray | None = None, *, hot: bool = True,
              time_limit_s: float | None = None, max_iter: int | None = None) -> Phase2Solution:
        """Solve from the start (a0, u0, c0) (flat); ``hot`` uses the hot-start IPOPT options."""
        tr = self.tr
        K, J, A = tr.K, tr.J, tr.A
        c0 = np.zeros(K * A) if c0 is None else np.asarray(c0, float)
        x0 = np.clip(np.concatenate([np.ravel(a0), np.ravel(u0), np.ravel(c0)]), self.lbx, self.ubx)
        extra: dict[str, Any] = dict(HOT_START_OPTIONS) if hot else {}
        if time_limit_s is not None:
            extra["max_wall_time"] = float(time_limit_s)
        if max_iter is not None:
            extra["max_iter"] = int(max_iter)
        t_build = time.perf_counter()
        message = ""
        try:
            solver = self._solver(extra)
            build = time.perf_counter() - t_build
            w0, c0t = time.perf_counter(), time.process_time()
            sol = solver(x0=x0, lbx=self.lbx, ubx=self.ubx, lbg=0.0, ubg=0.0)
            wall, cpu = time.perf_counter() - w0, time.process_time() - c0t
            stats = solver.stats()
            raw = str(stats.get("return_status", "unknown"))
            iters = int(stats.get("iter_count", 0))
            xs = np.asarray(sol["x"]).ravel()
            fval = float(sol["f"])
        except Exception as exc:  # CasADi/IPOPT raised: report, do not crash the caller
            build = time.perf_counter() - t_build
            wall = cpu = 0.0
            raw, iters, message = "NonIpopt_Exception_Thrown", 0, f"{type(exc).__name__}: {exc}"
            xs, fval = np.full(self.nx, np.nan), float("nan")
        status = from_ipopt(raw)
        if not np.all(np.isfinite(xs)):
            status = "error" if status in ("optimal", "acceptable") else status
        report = PhaseReport(
            phase="phase2", status=status, solver_status=raw, message=message, iterations=iters,
            wall_s=wall, cpu_s=cpu, build_s=self.build_s + build, n_variables=self.nx, n_constraints=self.ng,
            objective=fval if status in ("optimal", "acceptable") else float("nan"),
            details={"scheme": self.scheme, "initial": self.initial, "hot_start": hot,
                     "activation_model": type(self.model).__name__},
        )
        a, u, c = xs[: K * J], xs[K * J: 2 * K * J], xs[2 * K * J:]
        return Phase2Solution(a, u, c, report, {})

    def dynamics_residual(self, a: np.ndarray, u: np.ndarray) -> np.ndarray:
        """[K−1, J] residual of the exact discretized activation dynamics at a numeric point."""
        tr = self.tr
        A_ = np.asarray(a).reshape(tr.K, tr.J)
        U_ = np.asarray(u).reshape(tr.K, tr.J)
        return np.asarray(discretization.residual(self.model, self.scheme, A_[:-1], A_[1:], U_[:-1], U_[1:],
                                                  tr.problem.sample_period))
