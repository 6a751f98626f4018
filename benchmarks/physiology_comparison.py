"""Classical versus physiological inverse [P08 Fig. 4] and Phase I versus Phase II, on real walking.

    python benchmarks/physiology_comparison.py [--rates 60,native] [--out DIR] [--smoke]

(also run by ``benchmarks/random_starts.py`` unless ``--no-physiology``.)

Input: ``shared/reference/export/3dwalking_dt0.01/bundle.npz`` (80 muscles, 100 Hz, both legs),
or physinv's embedded default trial (the same trial through the project's own importer) when the
shared folder is absent; at 60 Hz it is ``problem.resample(60.0)``. One solve per rate and
physiology variant: ``solve(problem, Settings(phases=("phase1", "phase2", "classical"), ...))``
(objective Σ (F/Fmax)² + Σ reserve², trapezoidal), which gives ``result.classical["force"]``
beside ``result.force`` and ``result.phase1["excitation"]`` beside ``result.excitation``. Variants:
``dgf`` = ``Settings()`` (OpenSim's DeGrooteFregly activation, 15/60 ms, smoothing 0.1: the
project's default) and ``he`` = ``Settings(activation="he", time_constants=(0.011, 0.068))``
(the paper's physiology). The classical inverse is the same in both.

Numbers (``DIR/physiology_comparison.json``), for soleus_r, gasmed_r, gaslat_r, tibant_r (and
the right leg overall):
* peak forces, correlation and RMS difference classical vs Phase II;
* steepest force fall (N/s, and per Fmax) and the time of the late-stance fall (force below 20 %
  of its peak after the peak) in each;
* physiological feasibility of each activation history: the fraction of samples where it falls
  (rises) faster than the activation dynamics allow in one sample (a trapezoidal step, Phase II's
  discretization, with the excitation in [u_min, 1] that makes the activation fall (rise) fastest;
  tolerance 1e-4), and the largest excess;
* mean forces from 50 ms before to 100 ms after the right toe-off (vertical GRF of the embedded
  default trial < 20 N), and tibialis anterior force while soleus falls (antagonist activity,
  [P08 §7.2]);
* Phase I vs Phase II: objectives, and excitation/activation correlation over muscles.
Figures: ``DIR/physiology_classical_vs_phase2_<rate>.png`` (both variants),
``DIR/physiology_phase1_vs_phase2_<rate>_<variant>.png``.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))  # the repository first, before the scripts folder
from benchmarks.common import (DEFAULT_SHARED, corr_summary, git_state, machine_info, python_versions,  # noqa: E402
                               write_json)

FOCUS = ["soleus_r", "gasmed_r", "gaslat_r", "tibant_r"]
VARIANTS = {
    "dgf": ("Settings() — DeGrooteFregly activation (OpenSim), problem's 15/60 ms, objective Σ(F/Fmax)² + Σ reserve²",
            {}),
    "he": ("Settings(activation='he', time_constants=(0.011, 0.068)) — He et al. activation, [P08]'s time constants",
           {"activation": "he", "time_constants": (0.011, 0.068)}),
}
PHASE_MUSCLES = ["soleus_r", "gasmed_r", "tibant_r", "vaslat_r", "glmax1_r", "recfem_r", "bflh_r", "glmed1_r"]


def load_walking(shared: Path):
    """(Problem at the trial's 100 Hz, description, right-foot vertical GRF [K] or None)."""
    from physinv.datasets import load_default_bundle
    from physinv.problem import Problem

    d = load_default_bundle()
    grf = None
    if "grf_vertical" in d and "grf_body_names" in d:
        names = [str(x) for x in d["grf_body_names"]]
        if "calcn_r" in names:
            grf = (np.asarray(d["time"]), np.asarray(d["grf_vertical"])[:, names.index("calcn_r")])
    b = shared / "reference" / "export" / "3dwalking_dt0.01" / "bundle.npz"
    if b.is_file():
        return Problem.load(b, name="3dwalking_dt0.01"), f"Problem.load({b})", grf
    return Problem.from_arrays(d, name="walking3d_default"), "physinv embedded default trial (shared absent)", grf


def rates_of(spec: str) -> list[tuple[str, float | None]]:
    out = []
    for r in spec.split(","):
        r = r.strip()
        if r:
            out.append(("native", None) if r == "native" else (f"{float(r):g}hz", float(r)))
    return out


def extreme_rate(model: Any, a: np.ndarray, u_min: np.ndarray, sign: float, n_grid: int = 51) -> np.ndarray:
    """min (sign = -1) or max (sign = +1) over u in [u_min, 1] of rate(a, u), elementwise (grid search:
    He's deactivation is fastest at an intermediate u, not at u_min)."""
    lo = np.broadcast_to(u_min, a.shape)
    best = None
    for s in np.linspace(0.0, 1.0, n_grid):
        r = sign * model.rate(a, lo + s * (1.0 - lo))
        best = r if best is None else np.maximum(best, r)
    return sign * best


def extreme_step(model: Any, a0: np.ndarray, ts: float, u_min: np.ndarray, sign: float) -> np.ndarray:
    """Trapezoidal step a1 = a0 + ts/2 (g(a0) + g(a1)) with g the fastest fall (rise) rate over u."""
    g0 = extreme_rate(model, a0, u_min, sign)
    lo, hi = (np.zeros_like(a0), a0.copy()) if sign < 0 else (a0.copy(), np.ones_like(a0))
    for _ in range(40):  # bisection: the defect x − a0 − ts/2 (g0 + g(x)) increases with x here
        x = 0.5 * (lo + hi)
        d = x - a0 - 0.5 * ts * (g0 + extreme_rate(model, x, u_min, sign))
        hi = np.where(d > 0, x, hi)
        lo = np.where(d > 0, lo, x)
    return 0.5 * (lo + hi)


def feasibility(model: Any, a: np.ndarray, ts: float, u_min: np.ndarray, tol: float = 1e-4) -> dict[str, Any]:
    """Where an activation history [K, J] changes faster than the activation dynamics allow.

    Bound: one trapezoidal step (the discretization Phase II uses) from a[k] with, at both ends,
    the excitation in [u_min, 1] that makes the activation fall (rise) fastest. A history "falls
    too fast" at k when a[k+1] < bound − tol.
    """
    a0, a1 = np.clip(a[:-1], 0, 1), np.clip(a[1:], 0, 1)
    lo = extreme_step(model, a0, ts, u_min, -1.0)
    hi = extreme_step(model, a0, ts, u_min, +1.0)
    return {"fraction_samples_falling_too_fast": (a1 < lo - tol).mean(axis=0),
            "fraction_samples_rising_too_fast": (a1 > hi + tol).mean(axis=0),
            "max_fall_excess": np.maximum(lo - a1, 0).max(axis=0), "max_rise_excess": np.maximum(a1 - hi, 0).max(axis=0)}


def fall_time(t: np.ndarray, F: np.ndarray, frac: float = 0.2) -> float:
    """First time after the peak where F drops below frac·peak (NaN if never)."""
    k = int(np.argmax(F))
    below = np.flatnonzero(F[k:] < frac * F[k])
    return float(t[k + below[0]]) if below.size else float("nan")


def compare(problem, label: str, grf, variant: str = "dgf") -> dict[str, Any]:
    from physinv.solver.pipeline import solve
    from physinv.settings import Settings, activation_model

    settings = Settings(phases=("phase1", "phase2", "classical"), **VARIANTS[variant][1])
    t0 = time.perf_counter()
    res = solve(problem, settings)
    wall = time.perf_counter() - t0
    t, names = res.time, res.muscle_names
    ts = problem.sample_period
    Fc, Fp = res.classical["force"], res.force
    fmax = np.asarray(problem.muscles.max_isometric_force, float)
    J = problem.n_muscles
    if settings.time_constants is not None:
        ta, td = np.full(J, settings.time_constants[0]), np.full(J, settings.time_constants[1])
    else:
        ta, td = np.asarray(problem.activation_time_constant), np.asarray(problem.deactivation_time_constant)
    model = activation_model(settings.activation, ta, td, settings.smoothing)
    umin = np.asarray(problem.min_excitation, float) * np.ones(problem.n_muscles)
    feas_c = feasibility(model, res.classical["activation"], ts, umin)
    feas_p = feasibility(model, res.activation, ts, umin)
    right = [j for j, n in enumerate(names) if n.endswith("_r")]
    muscles: dict[str, Any] = {}
    for m in FOCUS:
        j = names.index(m)
        dc, dp = np.diff(Fc[:, j]) / ts, np.diff(Fp[:, j]) / ts
        muscles[m] = {
            "peak_force_N": {"classical": float(Fc[:, j].max()), "phase2": float(Fp[:, j].max())},
            "time_of_peak_s": {"classical": float(t[np.argmax(Fc[:, j])]), "phase2": float(t[np.argmax(Fp[:, j])])},
            "corr_classical_vs_phase2": float(np.corrcoef(Fc[:, j], Fp[:, j])[0, 1]),
            "rms_diff_N": float(np.sqrt(np.mean((Fc[:, j] - Fp[:, j]) ** 2))),
            "steepest_fall_N_per_s": {"classical": float(-dc.min()), "phase2": float(-dp.min())},
            "steepest_fall_Fmax_per_s": {"classical": float(-dc.min() / fmax[j]), "phase2": float(-dp.min() / fmax[j])},
            "fall_below_20pct_of_peak_s": {"classical": fall_time(t, Fc[:, j]), "phase2": fall_time(t, Fp[:, j])},
            "fraction_samples_activation_falls_too_fast": {
                "classical": float(feas_c["fraction_samples_falling_too_fast"][j]),
                "phase2": float(feas_p["fraction_samples_falling_too_fast"][j])},
            "fraction_samples_activation_rises_too_fast": {
                "classical": float(feas_c["fraction_samples_rising_too_fast"][j]),
                "phase2": float(feas_p["fraction_samples_rising_too_fast"][j])},
            "max_activation_fall_excess": {"classical": float(feas_c["max_fall_excess"][j]),
                                           "phase2": float(feas_p["max_fall_excess"][j])},
        }
    toe_off = None
    if grf is not None:
        tg, fz = grf
        on = fz > 20.0
        off_idx = np.flatnonzero(on[:-1] & ~on[1:])
        toe_off = [float(tg[i + 1]) for i in off_idx]
    if toe_off:
        # force around the first right toe-off: what the classical inverse drops and physiology keeps
        w_to = (t >= toe_off[0] - 0.05) & (t <= toe_off[0] + 0.1)
        for m in FOCUS:
            j = names.index(m)
            muscles[m]["mean_force_toe_off_window_N"] = {"window_s": [toe_off[0] - 0.05, toe_off[0] + 0.1],
                                                         "classical": float(Fc[w_to, j].mean()),
                                                         "phase2": float(Fp[w_to, j].mean())}
    # antagonist tibialis anterior while soleus falls (from its peak to 20 % of it, Phase II timing)
    js, jt = names.index("soleus_r"), names.index("tibant_r")
    kpk = int(np.argmax(Fp[:, js]))
    t_end = fall_time(t, Fp[:, js])
    win = (t >= t[kpk]) & (t <= (t_end if np.isfinite(t_end) else t[-1]))
    antagonist = {"window_s": [float(t[kpk]), float(t_end)],
                  "tibant_mean_force_N": {"classical": float(Fc[win, jt].mean()), "phase2": float(Fp[win, jt].mean())},
                  "tibant_max_force_N": {"classical": float(Fc[win, jt].max()), "phase2": float(Fp[win, jt].max())}}
    right_leg = {
        "fraction_samples_activation_falls_too_fast": {
            "classical": float(feas_c["fraction_samples_falling_too_fast"][right].mean()),
            "phase2": float(feas_p["fraction_samples_falling_too_fast"][right].mean())},
        "muscles_with_any_too_fast_fall": {
            "classical": int((feas_c["fraction_samples_falling_too_fast"][right] > 0).sum()),
            "phase2": int((feas_p["fraction_samples_falling_too_fast"][right] > 0).sum())},
        "force_classical_vs_phase2": corr_summary(Fc[:, right], Fp[:, right], [names[j] for j in right]),
    }
    b_right = [b for b in res.blocks if b.label == "right"][0]
    p1, p2 = b_right.phases["phase1"], b_right.phases["phase2"]
    U1, U2 = res.phase1["excitation"], res.excitation
    phase = {
        "phase1_objective_right": p1.objective, "phase2_objective_right": p2.objective,
        "phase2_minus_phase1_pct": 100 * (p2.objective - p1.objective) / p1.objective,
        "phase2_iterations_right": p2.iterations, "phase1_s_right": p1.wall_s + p1.build_s,
        "phase2_s_right": p2.wall_s + p2.build_s,
        "excitation_right": corr_summary(U1[:, right], U2[:, right], [names[j] for j in right]),
        "activation_right": corr_summary(res.phase1["activation"][:, right], res.activation[:, right],
                                         [names[j] for j in right]),
        "force_right": corr_summary(res.phase1["force"][:, right], Fp[:, right], [names[j] for j in right]),
        "identified_model": (b_right.identified_model or {}).get("runs", [None])[0],
    }
    return {"label": label, "variant": variant, "settings": VARIANTS[variant][0], "scheme": settings.scheme, "samples": problem.n_samples, "sample_rate_hz": problem.sample_rate, "solve_wall_s": wall,
            "status": res.status, "objective": res.objective, "muscles": muscles, "antagonist": antagonist,
            "right_leg": right_leg, "phase1_vs_phase2": phase, "right_toe_off_s": toe_off,
            "_arrays": {"t": t, "names": names, "Fc": Fc, "Fp": Fp, "U1": U1, "U2": U2,
                        "Ac": res.classical["activation"], "Ap": res.activation}}


def plot_classical(path: Path, cs: dict[str, dict[str, Any]]) -> None:
    """Forces of soleus, gastrocnemius medialis, tibialis anterior: classical vs Phase II per variant."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    first = next(iter(cs.values()))
    A0 = first["_arrays"]
    t, names = A0["t"], A0["names"]
    show = [("soleus_r", "soleus"), ("gasmed_r", "gastrocnemius medialis"), ("tibant_r", "tibialis anterior")]
    colors = {"dgf": "C0", "he": "C3"}
    fig, axes = plt.subplots(len(show), 1, figsize=(8, 7.8), sharex=True)
    for ax, (m, title) in zip(axes, show):
        j = names.index(m)
        ax.plot(t, A0["Fc"][:, j], color="k", lw=1.3, ls="--", zorder=5, label="classical inverse (static optimization)")
        txt = []
        for v, c in cs.items():
            A = c["_arrays"]
            ax.plot(t, A["Fp"][:, j], color=colors.get(v, "C2"), lw=1.6,
                    label=f"physiological inverse, Phase II ({'DeGrooteFregly 15/60 ms' if v == 'dgf' else 'He 11/68 ms'})")
            mm = c["muscles"].get(m)
            if mm:
                txt.append(f"{v} {mm['steepest_fall_N_per_s']['phase2']:.0f}")
        for x in first["right_toe_off_s"] or []:
            ax.axvline(x, color="0.5", lw=0.8, ls=":")
        mm = first["muscles"].get(m)
        if mm:
            ax.text(0.01, 0.95, f"steepest fall (N/s): classical {mm['steepest_fall_N_per_s']['classical']:.0f}; "
                    + "; ".join(txt), transform=ax.transAxes, fontsize=8, va="top")
        ax.set_ylabel(f"{title}\nforce (N)", fontsize=9)
        ax.tick_params(labelsize=8)
    axes[0].legend(fontsize=7.5, loc="upper right")
    axes[-1].set_xlabel("time (s)   (dotted: right toe-off from the vertical GRF)", fontsize=9)
    fig.suptitle(f"Classical vs physiological inverse, right leg, {first['sample_rate_hz']:.0f} Hz "
                 f"(cf. [P08] Fig. 4)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_phases(path: Path, c: dict[str, Any]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    A = c["_arrays"]
    t, names = A["t"], A["names"]
    model_name = "DeGrooteFregly 15/60 ms" if c["variant"] == "dgf" else "He 11/68 ms"
    fig, axes = plt.subplots(4, 2, figsize=(10, 8), sharex=True)
    for ax, m in zip(axes.ravel(), PHASE_MUSCLES):
        j = names.index(m)
        ax.plot(t, A["U1"][:, j], color="C2", lw=1.4, ls="--", label="Phase I (identified linear model)")
        ax.plot(t, A["U2"][:, j], color="C0", lw=1.6, label=f"Phase II (exact {model_name} dynamics)")
        r = np.corrcoef(A["U1"][:, j], A["U2"][:, j])[0, 1] if np.std(A["U1"][:, j]) > 0 else float("nan")
        ax.set_title(f"{m} excitation (r = {r:.2f})", fontsize=9)
        ax.tick_params(labelsize=8)
    axes[0, 0].legend(fontsize=7)
    for ax in axes[-1]:
        ax.set_xlabel("time (s)", fontsize=9)
    ph = c["phase1_vs_phase2"]
    fig.suptitle(f"Phase I vs Phase II excitations, right leg, {c['sample_rate_hz']:.0f} Hz, {model_name}: objective "
                 f"{ph['phase1_objective_right']:.4g} → {ph['phase2_objective_right']:.4g} "
                 f"({ph['phase2_minus_phase1_pct']:+.1f} %), median r {ph['excitation_right']['median_corr']:.2f}",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run(shared: Path, rates: list[tuple[str, float | None]], out: Path, command: str, figures: bool = True,
        variants: tuple[str, ...] = ("dgf", "he")) -> dict:
    p, source, grf = load_walking(shared)
    studies = {}
    for tag, rate in rates:
        q = p if rate is None else p.resample(rate)
        cs = {v: compare(q, tag, grf, v) for v in variants}
        if figures:
            plot_classical(out / f"physiology_classical_vs_phase2_{tag}.png", cs)
            for v, c in cs.items():
                plot_phases(out / f"physiology_phase1_vs_phase2_{tag}_{v}.png", c)
        for v, c in cs.items():
            c.pop("_arrays")
            studies[f"{tag}_{v}"] = c
            m = c["muscles"]
            print(f"physiology {tag} {v}: soleus steepest fall classical "
                  f"{m['soleus_r']['steepest_fall_N_per_s']['classical']:.0f} vs Phase II "
                  f"{m['soleus_r']['steepest_fall_N_per_s']['phase2']:.0f} N/s; right-leg samples whose activation "
                  f"falls too fast: classical {100 * c['right_leg']['fraction_samples_activation_falls_too_fast']['classical']:.1f} %, "
                  f"Phase II {100 * c['right_leg']['fraction_samples_activation_falls_too_fast']['phase2']:.1f} %; "
                  f"Phase I→II objective {c['phase1_vs_phase2']['phase2_minus_phase1_pct']:+.2f} %, excitation "
                  f"median r {c['phase1_vs_phase2']['excitation_right']['median_corr']:.3f}", flush=True)
    result = {"benchmark": "physiology_comparison", "command": command, "input": source,
              "settings": {v: "phases=('phase1','phase2','classical'), " + VARIANTS[v][0] for v in variants},
              "note": "the classical inverse does not depend on the activation dynamics: it is the same in every "
                      "variant; its feasibility is judged against each variant's dynamics",
              "machine": machine_info(), "versions": python_versions(), "git": git_state(), "studies": studies}
    path = write_json(out / "physiology_comparison.json", result)
    print(f"wrote {path}")
    return result


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    ap.add_argument("--rates", default="60,native", help="comma list of Hz values and/or 'native' (default 60,native)")
    ap.add_argument("--shared", default=str(DEFAULT_SHARED))
    ap.add_argument("--out", default=str(REPO / "benchmarks" / "results"))
    ap.add_argument("--smoke", action="store_true", help="60 Hz only")
    ap.add_argument("--no-figures", action="store_true")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rates = rates_of("60" if args.smoke else args.rates)
    run(Path(args.shared), rates, out, "python benchmarks/physiology_comparison.py " + " ".join(sys.argv[1:]),
        figures=not args.no_figures)


if __name__ == "__main__":
    main()
