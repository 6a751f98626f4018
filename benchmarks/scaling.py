"""How Phase I, Phase II and the classical inverse scale with samples K and muscles J (synthetic problems).

    python benchmarks/scaling.py [--k 60,120,250,500,1000] [--j 10,20,40,80,160] [--repeat 3] [--out DIR]
    python benchmarks/scaling.py --smoke --out /tmp/x       # tiny sizes, ~1 min

Problems: ``physinv.experiments.synthetic.make_problem(J, K, N, fs, seed=0)`` (feasible by
construction, no reserves, He-generated activations, rigid tendons), fs = 100 Hz. K sweep at
J = ``--k-muscles`` (40, N = 4: a leg-sized block); J sweep at K = ``--j-samples`` (120) with
N = 4 for J ≤ 40 and N = J/10 above (J ≥ 2N always). One block each, default ``Settings()``
(stress objective, DeGrooteFregly activation, trapezoidal).

Each configuration runs in its own fresh process (so its peak RSS, from ``os.wait4``, is its own;
the RSS of a process that only imports physinv is measured too and subtracted as "baseline"),
using the lower-level API to time the phases separately, each ``--repeat`` times (median and range):
``PreparedBlock.transcription`` (transcription), ``PreparedBlock.identified`` (once: it does not depend on K or J beyond
the number of distinct time constants), ``Phase1(tr, lin_models).solve()`` (build + compile + solve),
``Phase2(tr, model).solve(ph1.a, ph1.u, ph1.c, multipliers=ph1.multipliers)`` (build + solve), ``solve_classical(tr)``.

Growth exponents: least-squares slope of log(time) on log(K) (or log(J)), and the local slopes
between consecutive sizes, for wall time and (less sensitive to other load) the process CPU time of
each phase. Output ``DIR/scaling.json`` and ``DIR/scaling.png``. No timing is
asserted anywhere; the machine is shared, so the exponents carry noise (see the ranges).
"""
from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))  # the repository first, before the scripts folder
from benchmarks.common import (PYTHON, git_state, machine_info, median_range, python_versions, run_child,  # noqa: E402
                               write_json)

FS = 100.0


def dofs_for(J: int) -> int:
    return 4 if J <= 40 else J // 10


def worker(J: int, K: int, N: int, repeat: int, out: Path) -> None:
    """Time one configuration (run in a child process)."""
    t_imp = time.perf_counter()
    from physinv.solver.classical import solve_classical
    from physinv.experiments.synthetic import make_problem
    from physinv.solver.phase1 import Phase1
    from physinv.solver.phase2 import Phase2
    from physinv.solver.prepare import PreparedBlock
    from physinv.settings import Settings

    t_imp = time.perf_counter() - t_imp
    settings = Settings()
    p = make_problem(J, K, N, FS, seed=0).problem
    t0 = time.perf_counter()
    lin_models, _, _ = PreparedBlock.whole(p, settings).identified()
    ident = time.perf_counter() - t0
    rec: dict[str, Any] = {"J": J, "K": K, "N": N, "fs": FS, "import_s": t_imp, "identification_s": ident,
                           "prepare_s": [], "phase1_s": [], "phase2_s": [], "classical_s": [],
                           "phase1_iterations": [], "phase2_iterations": [], "classical_iterations": [],
                           "phase1_cpu_s": [], "phase2_cpu_s": [], "classical_cpu_s": []}
    for _ in range(repeat):
        t0 = time.perf_counter()
        fresh = PreparedBlock.whole(p, settings)  # built anew in every repeat
        tr, model = fresh.transcription, fresh.activation
        t1, c1 = time.perf_counter(), time.process_time()
        ph1 = Phase1(tr, lin_models, initial=settings.initial).solve()
        t2, c2 = time.perf_counter(), time.process_time()
        ph2 = Phase2(tr, model, scheme=settings.scheme, initial=settings.initial).solve(
            ph1.a, ph1.u, ph1.c, multipliers=ph1.multipliers)
        t3, c3 = time.perf_counter(), time.process_time()
        cl = solve_classical(tr)
        t4, c4 = time.perf_counter(), time.process_time()
        rec["prepare_s"].append(t1 - t0)
        rec["phase1_s"].append(t2 - t1)
        rec["phase2_s"].append(t3 - t2)
        rec["classical_s"].append(t4 - t3)
        rec["phase1_cpu_s"].append(c2 - c1)
        rec["phase2_cpu_s"].append(c3 - c2)
        rec["classical_cpu_s"].append(c4 - c3)
        rec["phase1_iterations"].append(ph1.report.iterations)
        rec["phase2_iterations"].append(ph2.report.iterations)
        rec["classical_iterations"].append(cl.report.iterations)
    rec.update(phase1_status=ph1.report.status, phase2_status=ph2.report.status, classical_status=cl.report.status,
               phase1_variables=ph1.report.n_variables, phase2_variables=ph2.report.n_variables,
               phase2_constraints=ph2.report.n_constraints, phase2_objective=ph2.report.objective,
               phase1_objective=ph1.report.objective)
    out.write_text(json.dumps(rec))


def fit(x: list[float], y: list[float]) -> dict[str, Any]:
    """Slope of log y on log x (least squares) and the local slopes."""
    lx, ly = np.log(np.asarray(x, float)), np.log(np.asarray(y, float))
    b, a = np.polyfit(lx, ly, 1)
    local = list(np.diff(ly) / np.diff(lx))
    return {"exponent": float(b), "prefactor": float(np.exp(a)), "local_exponents": [float(v) for v in local],
            "max_local_exponent": float(max(local)) if local else None}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    ap.add_argument("--k", default="60,120,250,500,1000", help="K values of the K sweep")
    ap.add_argument("--j", default="10,20,40,80,160", help="J values of the J sweep")
    ap.add_argument("--k-muscles", type=int, default=40, help="J of the K sweep (default 40)")
    ap.add_argument("--j-samples", type=int, default=120, help="K of the J sweep (default 120)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--out", default=str(REPO / "benchmarks" / "results"))
    ap.add_argument("--smoke", action="store_true", help="K 30,60 and J 8,16 at K 30, repeat 1")
    ap.add_argument("--worker", nargs=4, metavar=("J", "K", "N", "REPEAT"), help=argparse.SUPPRESS)
    ap.add_argument("--worker-out", help=argparse.SUPPRESS)
    ap.add_argument("--baseline", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--replot", action="store_true", help="only redraw DIR/scaling.png from DIR/scaling.json")
    args = ap.parse_args()
    if args.replot:
        d = json.loads((Path(args.out) / "scaling.json").read_text())
        ks = [r for r in d["rows"] if r["sweep"] == "K"]
        js = [r for r in d["rows"] if r["sweep"] == "J"]
        args.k_muscles = ks[0]["J"] if ks else args.k_muscles
        args.j_samples = js[0]["K"] if js else args.j_samples
        plot(Path(args.out) / "scaling.png", d["rows"], d["fits"], args)
        print(f"wrote {Path(args.out) / 'scaling.png'}")
        return
    if args.baseline:
        import physinv.solver.phase1  # noqa: F401
        import physinv.solver.phase2  # noqa: F401
        import physinv.solver.pipeline  # noqa: F401
        return
    if args.worker:
        J, K, N, R = map(int, args.worker)
        worker(J, K, N, R, Path(args.worker_out))
        return
    if args.smoke:
        args.k, args.j, args.k_muscles, args.j_samples, args.repeat = "30,60", "8,16", 8, 30, 1
    ks = [int(x) for x in args.k.split(",") if x]
    js = [int(x) for x in args.j.split(",") if x]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix="physinv_scaling_"))
    cmd = "python benchmarks/scaling.py " + " ".join(sys.argv[1:])
    t_start = time.perf_counter()
    base = run_child([PYTHON, __file__, "--baseline"], log=tmp / "baseline.log")
    print(f"baseline (import only): peak RSS {base.peak_rss_mb:.0f} MB", flush=True)
    configs = [("K", args.k_muscles, k, dofs_for(args.k_muscles)) for k in ks] + \
              [("J", j, args.j_samples, dofs_for(j)) for j in js]
    print(f"{len(configs)} configurations, each in its own process, {args.repeat} repeat(s)", flush=True)
    rows = []
    for sweep, J, K, N in configs:
        f = tmp / f"{sweep}_J{J}_K{K}.json"
        r = run_child([PYTHON, __file__, "--worker", J, K, N, args.repeat, "--worker-out", f], log=tmp / f"{sweep}_J{J}_K{K}.log",
                      timeout_s=1800)
        if r.returncode != 0:
            sys.exit(f"scaling worker J={J} K={K} failed; see {r.log}")
        rec = json.loads(f.read_text())
        rec.update(sweep=sweep, peak_rss_mb=r.peak_rss_mb, rss_above_baseline_mb=r.peak_rss_mb - base.peak_rss_mb,
                   process_wall_s=r.wall_s)
        for key in ("prepare_s", "phase1_s", "phase2_s", "classical_s", "phase1_cpu_s", "phase2_cpu_s", "classical_cpu_s"):
            rec[key + "_stats"] = median_range(rec[key])
        rows.append(rec)
        print(f"  {sweep}-sweep J={J:4d} K={K:5d} N={N:3d}: Phase I {rec['phase1_s_stats']['median']:.3f} s, "
              f"Phase II {rec['phase2_s_stats']['median']:.3f} s ({rec['phase2_iterations'][0]} it, "
              f"{rec['phase2_status']}), classical {rec['classical_s_stats']['median']:.3f} s, "
              f"RSS {r.peak_rss_mb:.0f} MB", flush=True)
    fits: dict[str, Any] = {}
    for sweep, var in (("K", "K"), ("J", "J")):
        sel = [r for r in rows if r["sweep"] == sweep]
        if len(sel) < 2:
            continue
        x = [r[var] for r in sel]
        fits[sweep] = {ph: fit(x, [r[f"{ph}_s_stats"]["median"] for r in sel])
                       for ph in ("phase1", "phase2", "classical", "prepare")}
        for ph in ("phase1", "phase2", "classical"):
            fits[sweep][ph + "_cpu"] = fit(x, [r[f"{ph}_cpu_s_stats"]["median"] for r in sel])
        fits[sweep]["rss_above_baseline"] = fit(x, [max(r["rss_above_baseline_mb"], 1.0) for r in sel])
        fits[sweep]["phase2_iterations"] = [int(np.median(r["phase2_iterations"])) for r in sel]
    checks = {}
    if "K" in fits:
        for ph in ("phase1", "phase2", "classical"):
            f = fits["K"][ph]
            checks[f"{ph}_exponent_in_K"] = f["exponent"]
            checks[f"{ph}_cpu_exponent_in_K"] = fits["K"][ph + "_cpu"]["exponent"]
            checks[f"{ph}_no_super_quadratic_growth_in_K"] = bool(f["exponent"] <= 2.0)
    print()
    for sweep in fits:
        print(f"{sweep}-sweep exponents: " + ", ".join(f"{ph} {fits[sweep][ph]['exponent']:.2f} "
                                                        f"(local max {fits[sweep][ph]['max_local_exponent']:.2f})"
                                                        for ph in ("phase1", "phase2", "classical")))
    result = {"benchmark": "scaling", "command": cmd, "fs_hz": FS, "repeat": args.repeat,
              "generator": "physinv.experiments.synthetic.make_problem(J, K, N, 100.0, seed=0)",
              "baseline_peak_rss_mb": base.peak_rss_mb, "rows": rows, "fits": fits, "checks": checks,
              "machine": machine_info(), "versions": python_versions(), "git": git_state(),
              "total_wall_s": time.perf_counter() - t_start}
    path = write_json(out / "scaling.json", result)
    print(f"wrote {path}")
    plot(out / "scaling.png", rows, fits, args)
    print(f"wrote {out / 'scaling.png'}")
    shutil.rmtree(tmp, ignore_errors=True)


def plot(path: Path, rows: list[dict[str, Any]], fits: dict[str, Any], args) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.6))
    style = {"phase1": ("C2", "s", "Phase I (cvxpy/Clarabel)"), "phase2": ("C0", "o", "Phase II (CasADi/IPOPT)"),
             "classical": ("C1", "^", "classical inverse")}
    for ax, sweep, var, title in ((axes[0], "K", "K", f"samples K (J = {args.k_muscles}, N = {dofs_for(args.k_muscles)})"),
                                  (axes[1], "J", "J", f"muscles J (K = {args.j_samples}, N = max(4, J/10))")):
        sel = [r for r in rows if r["sweep"] == sweep]
        if not sel:
            continue
        x = np.array([r[var] for r in sel], float)
        for ph, (c, m, lab) in style.items():
            st = [r[f"{ph}_s_stats"] for r in sel]
            y = np.array([s["median"] for s in st])
            lo = y - np.array([s["min"] for s in st])
            hi = np.array([s["max"] for s in st]) - y
            e = fits.get(sweep, {}).get(ph, {}).get("exponent")
            ax.errorbar(x, y, yerr=[lo, hi], color=c, marker=m, ms=5, capsize=3,
                        label=f"{lab}: ∝ {var}^{e:.2f}" if e is not None else lab)
        ref = x / x[0]
        y0 = np.median([r["phase2_s_stats"]["median"] for r in sel[:1]])
        ax.plot(x, y0 * ref, color="0.6", ls=":", lw=1, label=f"∝ {var} (reference)")
        ax.plot(x, y0 * ref**2, color="0.6", ls="--", lw=1, label=f"∝ {var}² (reference)")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(title, fontsize=9)
        ax.set_ylabel("wall time per solve (s), median [min–max]", fontsize=9)
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7.5)
    ax = axes[2]
    for sweep, var, c in (("K", "K", "C0"), ("J", "J", "C3")):
        sel = [r for r in rows if r["sweep"] == sweep]
        if sel:
            ax.plot([r["J"] * r["K"] for r in sel], [r["peak_rss_mb"] for r in sel], marker="o", color=c,
                    label=f"{var} sweep")
    ax.set_xscale("log")
    from matplotlib.ticker import NullFormatter

    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.set_xlabel("muscle-samples J·K", fontsize=9)
    ax.set_ylabel("peak RSS of the process (MB)", fontsize=9)
    ax.set_title("memory (import-only baseline subtracted in the JSON)", fontsize=9)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.suptitle("physinv scaling on synthetic problems (one block, 100 Hz, default settings)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
