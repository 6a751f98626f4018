"""The random-start study of [P08 §7.3] on real walking: Phase II from the Phase I hot start vs from random points.

    python benchmarks/random_starts.py [--starts 100] [--time-limit 60] [--rates 60,native]
                                       [--variants dgf,he] [--workers 2] [--chunk 10] [--out DIR]
    python benchmarks/random_starts.py --smoke --out /tmp/x        # 2 starts, 60 Hz, dgf, ~1 min

Right leg (40 muscles, 5 dofs with reserves) of the 80-muscle walking trial
(``shared/reference/export/3dwalking_dt0.01/bundle.npz``, or physinv's embedded default trial when
``shared`` is absent) at 60 Hz (``problem.resample(60.0)``, the paper's rate) and at the trial's own
100 Hz. Per rate and physiology variant:
``physinv.experiments.random_starts.run_random_starts(problem, settings, block="right",
n_starts=N, seed=0, time_limit_s=T, start_indices=chunk)``; start i uses seed 0 + i, so chunks are
reproducible and independent. Chunks run in ``--workers`` processes (concurrent.futures, spawn);
every chunk solves its own hot start too, so each random start is timed against a hot start
measured in the same process under the same load (time ratio = random / hot of its chunk).

Variants (``--variants``):
* ``dgf``: the project's default physiology, ``Settings()`` (OpenSim's DeGrooteFregly activation,
  15/60 ms, objective Σ (F/Fmax)² + Σ reserve², physinv's default discretization unless ``--scheme``);
* ``he``: the paper's physiology, ``Settings(activation="he", time_constants=(0.011, 0.068))``.

Output: ``DIR/random_starts.json`` (per study: exit classes, converged fraction, hot and random
objectives and times, relative objective, time ratios, nervousness, every start; top-level keys
for the 60 Hz dgf study) and ``DIR/random_starts.png`` (like [P08 Fig. 5]: relative objective vs
time relative to the hot start, exit-class histogram). Then the classical-vs-physiological and
Phase I-vs-Phase II comparison (``benchmarks/physiology_comparison.py``; ``--no-physiology``
skips it).
"""
from __future__ import annotations

import argparse
import multiprocessing as mp
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))  # the repository first, before the scripts folder
from benchmarks.common import (  # noqa: E402
    DEFAULT_SHARED,
    git_state,
    machine_info,
    median_range,
    python_versions,
    write_json,
)
from benchmarks.physiology_comparison import VARIANTS  # noqa: E402
from physinv.status import Status  # noqa: E402

AT_OPTIMUM_TOL = 1e-4  # |f - f_hot| / f_hot below this counts as "at the hot-start optimum"


def settings_of(variant: str, scheme: str | None = None):
    from physinv.settings import Settings

    s = Settings(**VARIANTS[variant][1])
    return s if scheme is None else s.replace(scheme=scheme)


def problem_at(shared: str, rate: float | None):
    sys.path.insert(0, str(REPO))
    from benchmarks.physiology_comparison import load_walking

    p, source, _ = load_walking(Path(shared))
    return (p if rate is None else p.resample(rate)), source


def run_chunk(shared: str, rate: float | None, variant: str, indices: list[int], seed: int,
              time_limit: float, scheme: str | None = None) -> dict[str, Any]:
    """One worker task: hot start + the random starts ``indices`` (a fresh Phase I/II compile)."""
    from physinv.experiments.random_starts import run_random_starts

    p, _ = problem_at(shared, rate)
    t0 = time.perf_counter()
    settings = settings_of(variant, scheme)
    st = run_random_starts(p, settings, block="right", n_starts=len(indices), seed=seed,
                           time_limit_s=time_limit, start_indices=indices)
    d = st.to_dict()
    d["chunk_wall_s"] = time.perf_counter() - t0
    d["scheme"] = settings.scheme
    d["indices"] = indices
    return d


def summarize(chunks: list[dict[str, Any]], n_starts: int, time_limit: float) -> dict[str, Any]:
    chunks = sorted(chunks, key=lambda c: c["indices"][0])
    hot = [c["hot"] for c in chunks]
    s0 = chunks[0]["summary"]
    hot_obj = [h["objective"] for h in hot]
    f_hot = float(np.median(hot_obj))
    starts, ratio, ratio_incl = [], [], []
    for c in chunks:
        th = c["hot"]["wall_s"]
        tp1 = c["summary"]["phase1_s"]
        for s in c["starts"]:
            s = dict(s)
            ok = Status.of(s["status"]).success
            s["relative_objective"] = (s["objective"] - f_hot) / abs(f_hot) if ok else None
            s["time_ratio"] = s["wall_s"] / th if th > 0 else None
            s["time_ratio_vs_hot_incl_phase1"] = s["wall_s"] / (th + tp1) if th > 0 else None
            starts.append(s)
            if ok:
                ratio.append(s["time_ratio"])
                ratio_incl.append(s["time_ratio_vs_hot_incl_phase1"])
    starts.sort(key=lambda s: s["start"])
    conv = [s for s in starts if Status.of(s["status"]).success]
    rel = [s["relative_objective"] for s in conv]
    classes: dict[str, int] = {}
    for s in starts:
        classes[s["status"]] = classes.get(s["status"], 0) + 1
    hot_t = median_range([h["wall_s"] for h in hot])
    med_rand = float(np.median([s["wall_s"] for s in conv])) if conv else None
    pct = lambda x, q: float(np.percentile(x, q)) if len(x) else None  # noqa: E731
    return {
        "block": s0["block"], "muscles": s0["muscles"], "samples": s0["samples"], "sample_rate_hz": s0["sample_rate_hz"],
        "n_starts": len(starts), "requested_starts": n_starts, "time_limit_s": time_limit, "seed": s0["seed"],
        "exit_classes": classes,
        "converged_fraction": len(conv) / len(starts) if starts else None,
        "hot_status": [h["status"] for h in hot][0], "hot_objective": f_hot,
        "hot_objective_spread": float(np.max(hot_obj) - np.min(hot_obj)),
        "hot_time_s": hot_t["median"], "hot_time_s_range": [hot_t["min"], hot_t["max"]], "hot_time_measurements": hot_t["n"],
        "hot_iterations": int(np.median([h["iterations"] for h in hot])),
        "hot_nervousness": float(np.median([h["nervousness"] for h in hot])),
        "phase1_s": float(np.median([c["summary"]["phase1_s"] for c in chunks])),
        "best_random_objective": min((s["objective"] for s in conv), default=None),
        "worst_random_objective": max((s["objective"] for s in conv), default=None),
        "median_random_time_s": med_rand,
        "random_time_s": median_range([s["wall_s"] for s in conv]),
        "median_random_iterations": pct([s["iterations"] for s in conv], 50),
        "relative_objective": {"min": pct(rel, 0), "median": pct(rel, 50), "max": pct(rel, 100)},
        "time_ratio": {"min": pct(ratio, 0), "median": pct(ratio, 50), "max": pct(ratio, 100),
                       "note": "random start wall / hot-start Phase II wall of the same chunk (same process, same load)"},
        "time_ratio_vs_hot_incl_phase1": {"min": pct(ratio_incl, 0), "median": pct(ratio_incl, 50),
                                          "max": pct(ratio_incl, 100)},
        "hot_speedup_vs_median_random": (med_rand / hot_t["median"]) if med_rand and hot_t["median"] else None,
        "at_hot_optimum_fraction": (sum(abs(r) <= AT_OPTIMUM_TOL for r in rel) / len(conv)) if conv else None,
        "at_hot_optimum_tolerance": AT_OPTIMUM_TOL,
        "worse_than_hot_by_more_than_1pct": sum(r > 0.01 for r in rel),
        "better_than_hot": sum(r < -AT_OPTIMUM_TOL for r in rel),
        "median_random_nervousness": pct([s["nervousness"] for s in conv], 50),
        "starts": starts, "hot_runs": hot,
    }


def figure(path: Path, studies: dict[str, dict[str, Any]]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rates = sorted({s["rate_tag"] for s in studies.values()}, key=lambda r: (r != "60hz", r))
    variants = sorted({s["variant"] for s in studies.values()})
    fig, axes = plt.subplots(2, len(rates), figsize=(5.6 * len(rates), 8.0), squeeze=False,
                             gridspec_kw={"height_ratios": [1.6, 1.0]})
    colors = {"dgf": "C0", "he": "C3"}
    markers = {"dgf": "o", "he": "s"}
    order = [c.value for c in sorted(Status, key=lambda s: s.severity) if c is not Status.SKIPPED]
    for col, rate in enumerate(rates):
        ax, axh = axes[0, col], axes[1, col]
        for v in variants:
            key = f"{rate}_{v}"
            if key not in studies:
                continue
            s = studies[key]
            conv = [x for x in s["starts"] if x["relative_objective"] is not None]
            x = [c["time_ratio"] for c in conv]
            y = [100 * c["relative_objective"] for c in conv]
            ax.scatter(x, y, s=18, alpha=0.6, color=colors.get(v, "k"), marker=markers.get(v, "o"),
                       label=f"{v}: {len(conv)}/{s['n_starts']} converged")
        ax.axhline(0, color="k", lw=0.8)
        ax.axvline(1, color="k", lw=0.8)
        ax.plot([1], [0], marker="*", ms=16, color="gold", mec="k", ls="none", label="hot start (Phase I optimum)")
        ax.set_xscale("log")
        ax.set_yscale("symlog", linthresh=0.1, linscale=0.6)
        ax.set_xlabel("Phase II time relative to the hot start of the same worker task (log)", fontsize=9)
        ax.set_ylabel("objective relative to the hot start (%)\n(symmetric log, linear within ±0.1 %)", fontsize=9)
        s_any = next(studies[f"{rate}_{v}"] for v in variants if f"{rate}_{v}" in studies)
        ax.set_title(f"right leg, {s_any['muscles']} muscles, {s_any['samples']} samples "
                     f"({s_any['sample_rate_hz']:.0f} Hz)", fontsize=10)
        ymax = max([100 * x["relative_objective"] for v in variants if f"{rate}_{v}" in studies
                    for x in studies[f"{rate}_{v}"]["starts"] if x["relative_objective"] is not None] + [1.0])
        ax.set_ylim(-0.5, ymax * 2.5)
        ax.legend(fontsize=8, loc="lower right")
        ax.grid(alpha=0.3, which="both")
        w = 0.8 / max(1, len(variants))
        for i, v in enumerate(variants):
            key = f"{rate}_{v}"
            if key not in studies:
                continue
            cnt = [studies[key]["exit_classes"].get(c, 0) for c in order]
            xs = np.arange(len(order)) + (i - (len(variants) - 1) / 2) * w
            bars = axh.bar(xs, cnt, width=w, color=colors.get(v, "k"), label=v)
            for b, n in zip(bars, cnt):
                if n:
                    axh.text(b.get_x() + b.get_width() / 2, n, str(n), ha="center", va="bottom", fontsize=7)
        axh.set_xticks(np.arange(len(order)))
        axh.set_xticklabels([o.replace("_", "\n") for o in order], fontsize=8)
        axh.set_ylabel("random starts", fontsize=9)
        axh.set_title("exit classes of the random starts", fontsize=9)
        axh.legend(fontsize=8)
    fig.suptitle("Phase II from random starts vs from the Phase I hot start (cf. [P08] Fig. 5); "
                 "dgf = DeGrooteFregly 15/60 ms, he = He et al. 11/68 ms", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    ap.add_argument("--starts", type=int, default=100, help="random starts per rate and variant (default 100)")
    ap.add_argument("--starts-native", type=int, default=None, help="starts at the native rate (default --starts)")
    ap.add_argument("--time-limit", type=float, default=60.0, help="wall-time limit per Phase II solve, s (default 60)")
    ap.add_argument("--rates", default="60,native", help="comma list of Hz and/or 'native' (default 60,native)")
    ap.add_argument("--variants", default="dgf,he", help=f"comma list of {sorted(VARIANTS)} (default dgf,he)")
    ap.add_argument("--workers", type=int, default=2, help="worker processes (default 2)")
    ap.add_argument("--chunk", type=int, default=10, help="starts per worker task (each with its own hot start)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--scheme", default=None, help="discretization (default: physinv's default Settings().scheme)")
    ap.add_argument("--shared", default=str(DEFAULT_SHARED))
    ap.add_argument("--out", default=str(REPO / "benchmarks" / "results"))
    ap.add_argument("--no-physiology", action="store_true", help="skip the classical/Phase I comparison")
    ap.add_argument("--smoke", action="store_true", help="2 starts, 60 Hz, dgf, time limit 30 s, chunk 1")
    ap.add_argument("--replot", action="store_true", help="only redraw DIR/random_starts.png from DIR/random_starts.json")
    args = ap.parse_args()
    if args.replot:
        import json

        d = json.loads((Path(args.out) / "random_starts.json").read_text())
        figure(Path(args.out) / "random_starts.png", d["studies"])
        print(f"wrote {Path(args.out) / 'random_starts.png'}")
        return
    if args.smoke:
        args.starts, args.rates, args.variants, args.time_limit, args.chunk = 2, "60", "dgf", 30.0, 1
    from benchmarks.physiology_comparison import rates_of

    rates = rates_of(args.rates)
    variants = [v.strip() for v in args.variants.split(",") if v.strip()]
    bad = [v for v in variants if v not in VARIANTS]
    if bad:
        sys.exit(f"unknown variants {bad}; choose from {sorted(VARIANTS)}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    cmd = "python benchmarks/random_starts.py " + " ".join(sys.argv[1:])
    t_start = time.perf_counter()
    _, source = problem_at(args.shared, None)
    jobs = []
    for tag, rate in rates:
        n = args.starts if rate is not None or args.starts_native is None else args.starts_native
        for v in variants:
            for i in range(0, n, args.chunk):
                jobs.append((tag, rate, v, list(range(i, min(i + args.chunk, n))), n))
    print(f"random starts: {len(jobs)} chunks on {args.workers} workers; rates {[r for r, _ in rates]}, variants "
          f"{variants}, time limit {args.time_limit:g} s; input {source}", flush=True)
    results: dict[str, list[dict[str, Any]]] = {}
    nreq: dict[str, int] = {}
    with ProcessPoolExecutor(max_workers=args.workers, mp_context=mp.get_context("spawn")) as ex:
        futs = {ex.submit(run_chunk, args.shared, rate, v, idx, args.seed, args.time_limit, args.scheme): (tag, v, idx, n)
                for tag, rate, v, idx, n in jobs}
        for f in as_completed(futs):
            tag, v, idx, n = futs[f]
            d = f.result()
            key = f"{tag}_{v}"
            results.setdefault(key, []).append(d)
            nreq[key] = n
            st = [s["status"] for s in d["starts"]]
            print(f"  {key} starts {idx[0]}–{idx[-1]}: hot {d['hot']['wall_s']:.2f} s, random "
                  f"{np.median([s['wall_s'] for s in d['starts']]):.2f} s median, "
                  f"{sum(x in ('optimal', 'acceptable') for x in st)}/{len(st)} converged "
                  f"({time.perf_counter() - t_start:.0f} s elapsed)", flush=True)
    studies = {}
    for key, chunks in results.items():
        tag, v = key.rsplit("_", 1)
        s = summarize(chunks, nreq[key], args.time_limit)
        s.update(rate_tag=tag, variant=v, settings=VARIANTS[v][0], scheme=sorted({c["scheme"] for c in chunks}))
        studies[key] = s
    print()
    print(f"{'study':<12}{'conv':>9}{'f_hot':>11}{'best rand':>11}{'rel obj med [min,max] %':>26}"
          f"{'t_hot s':>9}{'t_rand s':>9}{'ratio med [min,max]':>22}{'at hot':>8}")
    for key, s in sorted(studies.items()):
        ro, tr = s["relative_objective"], s["time_ratio"]
        fmt = lambda x, f: "-" if x is None else format(x, f)  # noqa: E731
        print(f"{key:<12}{len(s['starts']) and sum(x['relative_objective'] is not None for x in s['starts']):>4}/"
              f"{s['n_starts']:<4}{s['hot_objective']:>11.5g}{fmt(s['best_random_objective'], '.5g'):>11}"
              f"{fmt(ro['median'] and 100 * ro['median'], '.2f'):>10} [{fmt(ro['min'] and 100 * ro['min'], '.2f')},"
              f"{fmt(ro['max'] and 100 * ro['max'], '.2f')}]".ljust(26) +
              f"{s['hot_time_s']:>9.2f}{fmt(s['median_random_time_s'], '.2f'):>9}"
              f"{fmt(tr['median'], '.2f'):>10} [{fmt(tr['min'], '.2f')},{fmt(tr['max'], '.2f')}]"
              f"{fmt(s['at_hot_optimum_fraction'], '.2f'):>8}")
    main_key = next((k for k in ("60hz_dgf", "60hz_he") if k in studies), next(iter(studies)))
    m = studies[main_key]
    targets = {}
    for key, s in studies.items():
        sp = s["hot_speedup_vs_median_random"]
        targets[key] = {
            "hot_at_least_3x_faster_than_median_converged_random": {"measured": sp, "met": bool(sp and sp >= 3.0)},
            "hot_no_worse_in_objective": {"best_random_minus_hot_rel": None if s["best_random_objective"] is None else
                                          (s["best_random_objective"] - s["hot_objective"]) / abs(s["hot_objective"]),
                                          "met": s["better_than_hot"] == 0},
            "converged_fraction": s["converged_fraction"],
        }
    result = {
        "benchmark": "random_starts", "command": cmd, "input": source, "block": "right",
        "what_ran": {"starts_per_study": {k: s["n_starts"] for k, s in studies.items()}, "time_limit_s": args.time_limit,
                     "workers": args.workers, "chunk": args.chunk, "seed": args.seed, "rates": args.rates,
                     "scheme": args.scheme or settings_of("dgf").scheme,
                     "variants": {v: VARIANTS[v][0] for v in variants}},
        "main_study": main_key,
        "hot_time_s": m["hot_time_s"], "median_random_time_s": m["median_random_time_s"],
        "converged_fraction": m["converged_fraction"], "hot_objective": m["hot_objective"],
        "best_random_objective": m["best_random_objective"],
        "hot_speedup_vs_median_random": m["hot_speedup_vs_median_random"],
        "per_rate": {k: {kk: vv for kk, vv in s.items() if kk not in ("starts", "hot_runs")} for k, s in studies.items()},
        "targets": targets, "studies": studies, "machine": machine_info(), "versions": python_versions(),
        "git": git_state(), "total_wall_s": time.perf_counter() - t_start,
    }
    path = write_json(out / "random_starts.json", result)
    print(f"wrote {path}")
    figure(out / "random_starts.png", studies)
    print(f"wrote {out / 'random_starts.png'}")
    if not args.no_physiology:
        from benchmarks.physiology_comparison import run as run_phys

        run_phys(Path(args.shared), rates, out, cmd + "  (physiology part)", variants=tuple(variants))


if __name__ == "__main__":
    main()
