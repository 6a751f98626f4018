"""The certificate per case: Phase II's objective, a valid lower bound, the certified gap, its cost, random starts.

    python benchmarks/certified_gap.py [--cases demo,gait10dof,he60,gc5] [--starts 50] [--time-limit 60]
                                       [--repeat 3] [--global-time-limit 600] [--workers 2] [--out DIR]
    python benchmarks/certified_gap.py --smoke --out /tmp/x      # gait10dof, 2 starts, no global search
    python benchmarks/certified_gap.py --cases he60 --update     # rerun one case, keep the others

Cases (each block certified separately):

* ``demo``: the embedded default trial (``physinv demo``: 40 muscles × 114 samples per leg), ``Settings()``;
* ``gait10dof``: ``shared/reference/export/gait10dof_dt0.01`` (18 muscles), ``Settings()``;
* ``moco3dwalking``: imported from ``shared/data/opensim/moco3dwalking`` (model, coordinates, GRF) with
  the import defaults, t = 0.48–1.61 s (the MocoInverse window), ``Settings()``;
* ``he60``: the paper's study, as ``benchmarks/random_starts.py`` ran it for the issue (right leg of
  the 80-muscle walking trial resampled to 60 Hz, 40 muscles × 68 samples, He activation 11/68 ms,
  Σ (F/Fmax)² + Σ reserve²: the default objective when that study ran);
* ``gc5``: GC5 ss1 imported from its OpenSim files with the import defaults (as
  ``benchmarks/phase1_hot_start.py imported_cases``), ``Settings()``;
* ``compliant``: the demo's right leg with every tendon compliant under the affine contraction
  (``--tendon-compliance all --contraction affine``, the compliant program the certificate covers; with
  the tendon force a state, ``--contraction exact``, it is refused with the reason).

Per block, in this one process: Phase I + Phase II as the pipeline runs them (``PreparedBlock.phase1().
solve()``, ``phase2().solve`` warm-started with Phase I's multipliers; fresh programs each repeat,
identification cached) and ``physinv.certify.certify(mode="bound")`` (a fresh relaxation each repeat;
the rate bounds are cached per model after the first) alternate ``--repeat`` times: wall and CPU
medians, the ratio bound/solve. Then ``--starts`` random starts of Phase II
(``physinv.experiments.random_starts.run_random_starts``, ``--workers`` processes, chunks of 5, start i
seeded 0 + i) against the bound (``physinv.certify.checks.starts_below_bound``: must be 0), and for
``he60`` the global certificate (``certify(mode="global")``, ``--global-time-limit`` s; its chain dual's
bound per grid in ``global.details.chain_dual.grids``).

Output ``DIR/certified_gap.json``: ``{"cases": {CASE: {"phase2_objective", "lower_bound",
"certified_gap", "bound_s", "solve_s", "random_starts", "best_random", "random_below_bound", ...}}}``.
"""
from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
from benchmarks.common import DEFAULT_SHARED, git_state, machine_info, median_range, write_json  # noqa: E402

CASES = ("demo", "gait10dof", "moco3dwalking", "he60", "gc5", "compliant")


def case(name: str, shared: Path) -> tuple[Any, Any, list[str] | None]:
    """(problem, settings, block labels or None for all) of a case (module docstring)."""
    from physinv.datasets import default_trial_path
    from physinv.objective import Objective
    from physinv.problem import Problem
    from physinv.settings import Settings

    if name == "demo":
        return Problem.load(default_trial_path()), Settings(), None
    if name == "gait10dof":
        return Problem.load(shared / "reference" / "export" / "gait10dof_dt0.01" / "bundle.npz"), Settings(), None
    if name == "he60":
        p = Problem.load(shared / "reference" / "export" / "3dwalking_dt0.01" / "bundle.npz").resample(60.0)
        return p, Settings(activation="he", time_constants=(0.011, 0.068), objective=Objective()), ["right"]
    if name == "moco3dwalking":
        from physinv.io.opensim import import_trial

        m = shared / "data" / "opensim" / "moco3dwalking"
        arrays = import_trial(m / "subject_walk_scaled.osim", m / "coordinates.sto", external_loads=m / "grf_walk.xml",
                              t0=0.48, t1=1.61)
        return Problem.from_arrays(arrays, name="moco3dwalking"), Settings(), None
    if name == "gc5":
        from physinv.io.opensim import import_trial

        gc5 = shared / "data" / "gc5"
        ss1 = gc5 / "PS_ngait_og_ss1"
        arrays = import_trial(gc5 / "GC5.osim", ss1 / "PS_ngait_og_ss1_kinematics.mot",
                              external_loads=ss1 / "PS_ngait_og_ss1_External_Forces.xml",
                              ground_forces="nearest_foot", lowpass=6.0)
        return Problem.from_arrays(arrays, name="gc5_ss1"), Settings(), None
    if name == "compliant":
        return Problem.load(default_trial_path()), Settings(tendon_compliance="all", contraction="affine"), ["right"]
    raise SystemExit(f"unknown case {name!r}; choose from {CASES}")


def solve_block(blk: Any) -> tuple[Any, Any]:
    ph1 = blk.phase1().solve()
    ph2 = blk.phase2().solve(ph1.a, ph1.u, ph1.c, hot=True, multipliers=ph1.multipliers)
    return ph1, ph2


def timed(fn: Any) -> tuple[Any, float, float]:
    w, c = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - w, time.process_time() - c


def random_chunk(name: str, shared: str, label: str, indices: list[int], time_limit: float) -> list[dict]:
    """One worker task: the random starts ``indices`` of block ``label`` (its own hot start too)."""
    from dataclasses import asdict

    from physinv.experiments.random_starts import run_random_starts

    problem, settings, _ = case(name, Path(shared))
    st = run_random_starts(problem, settings, block=label, n_starts=len(indices), seed=0, time_limit_s=time_limit,
                           start_indices=indices)
    return [asdict(s) for s in st.starts]


def block_result(name: str, label: str, blk: Any, args: argparse.Namespace, pool: Any) -> dict[str, Any]:
    from physinv.certify.certificate import certify
    from physinv.certify.checks import starts_below_bound
    from physinv.experiments.random_starts import RandomStartStudy, StartOutcome
    from physinv.solver.prepare import prepare
    from physinv.status import Status

    problem, settings = blk.problem, blk.settings
    blk.identified()
    load0 = list(os.getloadavg())
    solve_w, solve_c, bound_w, bound_c, certs = [], [], [], [], []
    ph2 = None
    for _ in range(args.repeat):
        fresh = prepare(problem, settings).block(label)
        fresh.identified()  # cached in this process (and on disk across runs): not part of the timing
        (ph1, ph2), w, c = timed(lambda: solve_block(fresh))
        solve_w.append(w)
        solve_c.append(c)
        cert, w, c = timed(lambda: certify(fresh, phase2=(ph2.report.objective, ph2.a, ph2.c), mode="bound"))
        bound_w.append(w)
        bound_c.append(c)
        certs.append(cert)
    cert = certs[-1]
    f2 = ph2.report.objective
    out: dict[str, Any] = {
        "block": label, "muscles": problem.n_muscles, "samples": problem.n_samples,
        "phase2_status": ph2.report.status, "phase2_objective": f2, "lower_bound": cert.lower_bound,
        "certified_gap": cert.certified_gap, "certificate_status": cert.status, "method": cert.method,
        "certificate_details": cert.details,
        "bound_s": float(np.median(bound_w)), "solve_s": float(np.median(solve_w)),
        "bound_cpu_s": float(np.median(bound_c)), "solve_cpu_s": float(np.median(solve_c)),
        "bound_over_solve_cpu": float(np.median(bound_c) / np.median(solve_c)),
        "bound_wall_s_runs": median_range(bound_w), "solve_wall_s_runs": median_range(solve_w),
        "bound_cpu_s_runs": median_range(bound_c), "solve_cpu_s_runs": median_range(solve_c),
        "bound_over_solve_wall": float(np.median(bound_w) / np.median(solve_w)),
        "loadavg_at_start": load0, "loadavg_at_end": list(os.getloadavg()),
        "first_bound_wall_s": bound_w[0], "lower_bound_spread": float(np.ptp([c.lower_bound for c in certs])),
    }
    print(f"  {name}/{label}: Phase II {f2:.6f}, bound {cert.lower_bound:.6f} ({cert.method}), gap "
          f"{cert.certified_gap:.2e}, bound {out['bound_cpu_s']:.3f} s CPU vs Phase I+II {out['solve_cpu_s']:.3f} s "
          f"({out['bound_over_solve_cpu']:.0%})", flush=True)
    starts: list[dict] = []
    if args.starts:
        chunks = [list(range(i, min(i + 5, args.starts))) for i in range(0, args.starts, 5)]
        futs = [pool.submit(random_chunk, name, args.shared, label, ch, args.time_limit) for ch in chunks]
        for f in futs:
            starts += f.result()
        starts.sort(key=lambda s: s["start"])
    study = RandomStartStudy(label, problem.n_muscles, problem.n_samples, problem.sample_rate, 0.0,
                             StartOutcome(-1, ph2.report.status, f2, ph2.report.iterations, ph2.report.wall_s, 0.0),
                             [StartOutcome(**s) for s in starts])
    conv = [s for s in study.starts if Status.of(s.status).success]
    below = starts_below_bound(study, cert.lower_bound)
    classes: dict[str, int] = {}
    for s in study.starts:
        classes[s.status] = classes.get(s.status, 0) + 1
    out.update(random_starts=len(study.starts), random_converged=len(conv), random_exit_classes=classes,
               best_random=min((s.objective for s in conv), default=None),
               random_below_bound=len(below), random_below_bound_objectives=[s.objective for s in below],
               random_objectives=[s.objective for s in conv])
    if name == "he60" and args.global_time_limit > 0:
        g, w, c = timed(lambda: certify(blk, phase2=(f2, ph2.a, ph2.c), mode="global",
                                        time_limit_s=args.global_time_limit))
        study_g = RandomStartStudy(label, 0, 0, 0, 0, study.hot, study.starts)
        out["global"] = {"status": g.status, "lower_bound": g.lower_bound, "upper_bound": g.upper_bound,
                         "gap": g.gap, "certified_gap": g.certified_gap, "method": g.method, "wall_s": w, "cpu_s": c,
                         "time_limit_s": args.global_time_limit, "details": g.details,
                         "random_below_global_bound": len(starts_below_bound(study_g, g.lower_bound))}
        print(f"  {name}/{label} global: bound {g.lower_bound:.6f}, best {g.upper_bound:.6f} (gap {g.gap:.2e}, "
              f"Phase II's {g.certified_gap:.2e}), {w:.0f} s, {g.status}", flush=True)
    print(f"  {name}/{label}: {len(conv)}/{len(study.starts)} random starts converged, best "
          f"{out['best_random']}, below the bound: {len(below)}", flush=True)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    ap.add_argument("--cases", default=",".join(CASES), help=f"comma list of {CASES}")
    ap.add_argument("--starts", type=int, default=50, help="random starts per block (default 50)")
    ap.add_argument("--time-limit", type=float, default=60.0, help="wall-time limit per random start, s")
    ap.add_argument("--repeat", type=int, default=3, help="alternating timing repeats per block (default 3)")
    ap.add_argument("--global-time-limit", type=float, default=600.0, help="he60's global certificate, s (0: skip)")
    ap.add_argument("--workers", type=int, default=2, help="processes for the random starts")
    ap.add_argument("--shared", default=str(DEFAULT_SHARED))
    ap.add_argument("--out", default=str(REPO / "benchmarks" / "results"))
    ap.add_argument("--smoke", action="store_true", help="gait10dof, 2 starts, 1 repeat, no global search")
    ap.add_argument("--update", action="store_true",
                    help="replace only the cases run in DIR/certified_gap.json, keep the others (each case records "
                         "its own command, git state and load)")
    args = ap.parse_args()
    if args.smoke:
        args.cases, args.starts, args.repeat, args.global_time_limit = "gait10dof", 2, 1, 0.0
    from physinv.solver.prepare import prepare

    t0 = time.perf_counter()
    machine = machine_info()
    cases: dict[str, Any] = {}
    with ProcessPoolExecutor(max_workers=args.workers, mp_context=mp.get_context("spawn")) as pool:
        for name in [c.strip() for c in args.cases.split(",") if c.strip()]:
            problem, settings, labels = case(name, Path(args.shared))
            prep = prepare(problem, settings)
            for blk in prep.blocks:
                if labels is None or blk.label in labels:
                    key = name if labels is not None or len(prep.blocks) == 1 else f"{name}_{blk.label}"
                    cases[key] = block_result(name, blk.label, blk, args, pool)
    command = "python benchmarks/certified_gap.py " + " ".join(sys.argv[1:])
    for c in cases.values():
        c.update(command=command, git=git_state())
    if args.update and (Path(args.out) / "certified_gap.json").exists():
        import json

        old = json.loads((Path(args.out) / "certified_gap.json").read_text())["cases"]
        cases = {**old, **cases}
    result = {"benchmark": "certified_gap", "command": command,
              "cases": cases,
              "all_random_starts_above_bound": all(c["random_below_bound"] == 0 for c in cases.values()),
              "machine": machine, "loadavg_at_end": list(os.getloadavg()), "git": git_state(),
              "total_wall_s": time.perf_counter() - t0}
    path = write_json(Path(args.out) / "certified_gap.json", result)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
