"""What the hot start buys: Phase II from random starts versus from the Phase I optimum [P08 §7.3].

For one block, Phase II is compiled once and solved (1) from the Phase I optimum and (2) from N
random points that meet only the bounds (a, u uniform within their bounds; bounded actuator
controls uniform within theirs, unbounded ones 0), seeded, each with a time limit. Reported per
start: exit class, objective, iterations, wall time, and excitation "nervousness" (mean total
variation of the excitations over time, Σ_k |u_k+1 − u_k| averaged over muscles), and in the
summary: exit-class counts, (f − f_hot)/f_hot and time relative to the hot start for the starts
that converged, and the distinct local optima (objectives 1e-6 apart) with the hot start's rank among
them. Compliant tendons: the tendon forces start uniformly within their bounds too.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any, Callable

import numpy as np

from physinv.problem import Problem
from physinv.settings import Settings
from physinv.solver.phase2 import Phase2
from physinv.solver.prepare import prepare
from physinv.status import SOLVER_OUTCOMES, Status


OPTIMA_RTOL = 1e-6
"""Objectives within this relative difference are the same local optimum (``RandomStartStudy.optima``)."""


def nervousness(u: np.ndarray, K: int, J: int) -> float:
    """Mean over muscles of the total variation of the excitation history (1 = one full swing)."""
    U = np.asarray(u).reshape(K, J)
    return float(np.abs(np.diff(U, axis=0)).sum(axis=0).mean())


@dataclass
class StartOutcome:
    start: int  # -1 = hot start
    status: str
    objective: float
    iterations: int
    wall_s: float
    nervousness: float
    seed: int | None = None


@dataclass
class RandomStartStudy:
    """Hot start and random starts of Phase II on one block."""

    block: str
    muscles: int
    samples: int
    sample_rate_hz: float
    phase1_s: float
    hot: StartOutcome
    starts: list[StartOutcome] = field(default_factory=list)
    time_limit_s: float | None = None
    seed: int = 0
    certificate: dict[str, Any] | None = None  # the hot start's ``Certificate.to_dict()`` (None: not asked)

    def below_bound(self) -> list[StartOutcome]:
        """The converged solves (hot start included) below the certificate's lower bound
        (``physinv.certify.checks.starts_below_bound``): empty for a valid bound."""
        from physinv.certify.checks import starts_below_bound

        lb = (self.certificate or {}).get("lower_bound")
        return starts_below_bound(self, float(lb)) if lb is not None else []

    def certificate_summary(self) -> dict[str, Any]:
        """The certified lower bound beside the starts: the bound, its gap, (bound − f_hot)/f_hot (on the
        scale of the starts' relative objectives: no start can lie below it) and the starts below it."""
        cert = self.certificate
        if not cert:
            return {"certificate_status": None}
        lb, f_hot = cert.get("lower_bound"), self.hot.objective
        rel = (lb - f_hot) / abs(f_hot) if lb is not None and np.isfinite(lb) and np.isfinite(f_hot) else None
        below = self.below_bound()
        return {"certificate_status": cert.get("status"), "certificate_mode": cert.get("mode"),
                "lower_bound": lb, "certified_gap": cert.get("certified_gap"), "relative_lower_bound": rel,
                "certificate_method": cert.get("method"), "certificate_message": cert.get("message", ""),
                "starts_below_bound": [s.start for s in below]}

    def summary(self) -> dict[str, Any]:
        """Counts per exit class, the converged starts' objective and time relative to the hot start,
        and the certified lower bound beside them (``certificate_summary``)."""
        conv = [s for s in self.starts if Status.of(s.status).success]
        f_hot, t_hot = self.hot.objective, self.hot.wall_s
        rel = [(s.objective - f_hot) / abs(f_hot) for s in conv] if np.isfinite(f_hot) else []
        ratio = [s.wall_s / t_hot for s in conv] if t_hot > 0 else []
        pct = lambda x, q: float(np.percentile(x, q)) if len(x) else None  # noqa: E731
        return {
            "block": self.block,
            "muscles": self.muscles,
            "samples": self.samples,
            "sample_rate_hz": self.sample_rate_hz,
            "n_starts": len(self.starts),
            "time_limit_s": self.time_limit_s,
            "seed": self.seed,
            "exit_classes": {c.value: sum(s.status == c for s in self.starts) for c in SOLVER_OUTCOMES},
            "converged_fraction": len(conv) / len(self.starts) if self.starts else None,
            "hot_status": self.hot.status,
            "hot_objective": f_hot,
            "hot_time_s": t_hot,
            "hot_iterations": self.hot.iterations,
            "hot_nervousness": self.hot.nervousness,
            "phase1_s": self.phase1_s,
            "best_random_objective": min((s.objective for s in conv), default=None),
            "median_random_time_s": pct([s.wall_s for s in conv], 50),
            "median_random_iterations": pct([s.iterations for s in conv], 50),
            "relative_objective": {"min": pct(rel, 0), "median": pct(rel, 50), "max": pct(rel, 100)},
            "time_ratio": {"min": pct(ratio, 0), "median": pct(ratio, 50), "max": pct(ratio, 100)},
            "at_hot_optimum_fraction": (sum(abs(r) <= 1e-6 for r in rel) / len(conv)) if conv else None,
            "better_than_hot": sum(r < -1e-6 for r in rel),
            "median_random_nervousness": pct([s.nervousness for s in conv], 50),
            **self.optima(),
            **self.certificate_summary(),
        }

    def optima(self, rtol: float = OPTIMA_RTOL) -> dict[str, Any]:
        """The distinct local optima among the converged solves (hot start included): objectives that
        differ by more than ``rtol`` relative are different optima. ``hot_start_rank``: 1 when the hot
        start reached the lowest of them, 2 the second lowest, ...; ``time_per_start_s``: the median wall
        time of a random start (converged or not)."""
        conv = [s.objective for s in ([self.hot] + self.starts) if Status.of(s.status).success and np.isfinite(s.objective)]
        levels: list[float] = []
        for f in sorted(conv):
            if not levels or abs(f - levels[-1]) > rtol * max(abs(levels[-1]), 1e-300):
                levels.append(f)
        rank = None
        if Status.of(self.hot.status).success and np.isfinite(self.hot.objective):
            rank = 1 + sum(lv < self.hot.objective and abs(self.hot.objective - lv) > rtol * abs(lv) for lv in levels)
        times = [s.wall_s for s in self.starts]
        return {"distinct_optima": len(levels), "optima": levels, "hot_start_rank": rank, "optima_rtol": rtol,
                "time_per_start_s": float(np.median(times)) if times else None}

    def to_dict(self) -> dict[str, Any]:
        return {"summary": self.summary(), "hot": asdict(self.hot), "starts": [asdict(s) for s in self.starts],
                "certificate": self.certificate}


def random_point(ph2: Phase2, rng: np.random.Generator) -> np.ndarray:
    """A point drawn uniformly within the bounds (unbounded coordinates at 0)."""
    lo, hi = ph2.lbx, ph2.ubx
    bounded = np.isfinite(lo) & np.isfinite(hi)
    x = np.zeros(ph2.nx)
    x[bounded] = rng.uniform(lo[bounded], hi[bounded])
    return x


def run_random_starts(problem: Problem, settings: Settings | None = None, *, block: str | int = 0,
                      n_starts: int = 10, seed: int = 0, time_limit_s: float | None = 60.0,
                      start_indices: list[int] | None = None,
                      progress: Callable[[StartOutcome], None] | None = None,
                      certify: bool = False) -> RandomStartStudy:
    """Hot start and ``n_starts`` random starts of Phase II on one block of ``problem``.

    ``block`` is a block label ("right") or index. Start i uses seed ``seed + i`` so any subset of
    starts (``start_indices``) can be run separately (batches, resumption) with the same points.
    ``certify``: the hot start's certificate (``physinv.certify``, ``settings.certify`` mode, gap and
    time limit; ``bound`` when that is ``none``) in ``RandomStartStudy.certificate``.
    """
    blk = prepare(problem, settings).block(block)
    tr = blk.transcription
    ph1 = blk.phase1().solve()
    ph2 = blk.phase2()
    K, J = tr.K, tr.J
    if not ph1.report.success:
        hot = StartOutcome(-1, ph1.report.status, float("nan"), 0, 0.0, float("nan"))
    else:
        h = ph2.solve(ph1.a, ph1.u, ph1.c, hot=True, time_limit_s=time_limit_s, multipliers=ph1.multipliers,
                      ft0=ph1["ft"] if ph1["ft"].size else None)
        hot = StartOutcome(-1, h.report.status, h.report.objective, h.report.iterations, h.report.wall_s,
                           nervousness(h.u, K, J) if h.report.success else float("nan"))
    study = RandomStartStudy(blk.label, J, K, blk.problem.sample_rate, ph1.report.wall_s + ph1.report.build_s, hot,
                             time_limit_s=time_limit_s, seed=seed)
    if certify:
        study.certificate = hot_start_certificate(blk, h if ph1.report.success else None)
    indices = list(range(n_starts)) if start_indices is None else list(start_indices)
    for i in indices:
        rng = np.random.default_rng(seed + i)
        x0 = ph2.layout.split(random_point(ph2, rng))  # every quantity within its bounds (compliant: F~T too)
        s = ph2.solve(x0["a"], x0["u"], x0.get("c"), hot=False, time_limit_s=time_limit_s, ft0=x0.get("ft"))
        out = StartOutcome(i, s.report.status, s.report.objective, s.report.iterations, s.report.wall_s,
                           nervousness(s.u, K, J) if s.report.success else float("nan"), seed + i)
        study.starts.append(out)
        if progress:
            progress(out)
    return study


def hot_start_certificate(blk: Any, hot: Any) -> dict[str, Any]:
    """``Certificate.to_dict()`` of the hot start's Phase II solution ``hot`` (None: Phase I failed) on
    ``blk`` (``PreparedBlock``), in ``blk.settings``' certificate mode (``bound`` when ``none``)."""
    from physinv.certify import certify
    from physinv.status import Certification

    s = blk.settings
    mode = "bound" if s.certify == "none" else s.certify
    if hot is None or not hot.report.success:
        why = "Phase I failed" if hot is None else f"the hot start's Phase II ended {hot.report.status.value}"
        return {"block": blk.label, "mode": mode, "status": Certification.NOT_RUN.value, "lower_bound": None,
                "message": f"block {blk.label!r}: no certificate: {why}"}
    try:
        cert = certify(blk, phase2=(hot.report.objective, hot.a, hot.c), mode=mode, tol=s.certify_gap,
                       time_limit_s=s.certify_time_limit_s)
    except Exception as exc:  # the study stands; a certificate that could not be computed says why
        return {"block": blk.label, "mode": mode, "status": Certification.ERROR.value, "lower_bound": None,
                "message": f"block {blk.label!r}: the certificate failed: {type(exc).__name__}: {exc}"}
    d = cert.to_dict()
    if not Certification(cert.status).has_bound:
        d["lower_bound"] = None
    return d


def plot_random_starts(summary: dict[str, Any], starts: list[dict[str, Any]], path: Any) -> Any:
    """One figure of a study (``RandomStartStudy.summary()`` and its per-start rows): the exit classes
    (bars), and the converged starts' relative objective (f − f_hot)/f_hot against their time ratio
    (log scale) with the hot start at (1, 0) and the certified lower bound (bound − f_hot)/f_hot as a
    line no start may cross. Written to ``path`` (PNG, atomically); returns the path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from physinv.atomic import atomic_write

    classes = {k: v for k, v in (summary.get("exit_classes") or {}).items() if v}
    f_hot, t_hot = summary.get("hot_objective"), summary.get("hot_time_s")
    conv = [s for s in starts if Status.of(s["status"]).success and s.get("objective") is not None
            and np.isfinite(s["objective"])]
    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(11, 4.2), gridspec_kw={"width_ratios": [1, 2]})
    names = list(classes) or ["(no starts)"]
    ax0.bar(range(len(names)), [classes.get(n, 0) for n in names], color="0.45")
    ax0.set_xticks(range(len(names)), names, rotation=30, ha="right")
    ax0.set_ylabel("random starts")
    ax0.set_title(f"exit classes ({summary.get('n_starts', 0)} starts)")
    span = 1.0
    if conv and f_hot and t_hot:
        rel = np.array([(s["objective"] - f_hot) / abs(f_hot) for s in conv])
        ratio = np.array([s["wall_s"] / t_hot for s in conv])
        ax1.scatter(ratio, rel, s=14, color="tab:blue", label=f"converged starts ({len(conv)})")
        span = float(max(ratio.max(), 1.0) / max(min(ratio.min(), 1.0), 1e-12))
    ax1.scatter([1.0], [0.0], marker="*", s=120, color="tab:orange", zorder=3, label="hot start (Phase I)")
    lb = summary.get("relative_lower_bound")
    if lb is not None:
        below = summary.get("starts_below_bound") or []
        ax1.axhline(lb, color="tab:green", ls="--", label=f"certified lower bound ({summary.get('certificate_status')}, "
                                                          f"gap {summary.get('certified_gap'):.1e})")
        if below:
            ax1.set_title(f"{len(below)} start(s) BELOW THE BOUND: the bound is invalid", color="red")
    if span > 4:  # the paper's 2–54x: a log axis; a narrow range reads better on a linear one
        ax1.set_xscale("log")
    ax1.set_xlabel("wall time / hot start's")
    ax1.set_ylabel("(f − f_hot) / f_hot")
    if not (summary.get("starts_below_bound") or []):
        ax1.set_title(f"block {summary.get('block')}: hot objective {f_hot:.6g}" if f_hot else "no hot start")
    ax1.legend(loc="best", fontsize=8)
    fig.tight_layout()

    def write(f: Any) -> None:
        fig.savefig(f, format="png", dpi=110)

    atomic_write(path, write)
    plt.close(fig)
    return path
