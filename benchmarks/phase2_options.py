"""Phase II option sets side by side: CPU per block, iterations and objective, interleaved in one process.

    python benchmarks/phase2_options.py [--problem demo|moco|g10|FILE.npz] [--repeat 7] [--configs JSON]
                                        [--objective PRESET] [--smoke] [--out benchmarks/results/phase2_options.json]

Every block of the problem is solved by Phase I once; then, ``--repeat`` times, every option set in
turn builds ``Phase2`` anew and solves it from that Phase I optimum (so the sets share the
machine's load). ``--configs`` is a JSON object
``{label: {"ipopt": {...}, "hot": {...}, "warm": 0|1, "warm_options": {...}, "blas": n, "heap": 0|1}}``:
``warm`` 1 = pass Phase I's multipliers (``Phase2.warm_start``; ``warm_options`` replaces
``WARM_START_OPTIONS``), 0 = the primal hot start alone; ``ipopt`` = IPOPT options (they
win over the module's defaults and hot-start options; ``"mumps_pivot_order": "metis above
threshold"`` is the former METIS-above-``METIS_THRESHOLD`` rule), ``hot`` = replaces
``HOT_START_OPTIONS``, ``blas`` = threads of CasADi's OpenBLAS, ``heap`` 0 = solve without
``phase2.heap_reused``. The default sets walk from IPOPT's MUMPS defaults to today's
(``physinv.solver.phase2``'s docstring quotes runs). Problems: ``demo`` the embedded default trial
(stress cost), ``demoN`` that trial tiled to N cycles (``benchmarks/long_trials.py``: 114·N
samples), ``demo@R`` that trial resampled to R Hz, ``moco`` ../shared 3dwalking_mocogrid with the MocoInverse cost, ``g10`` ../shared
gait10dof_dt0.01. CPU = ``time.process_time`` of build + solve, per block; no timing is asserted.
"""
from __future__ import annotations

import argparse
import contextlib
import ctypes
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
from benchmarks.common import DEFAULT_SHARED, machine_info, python_versions, write_json  # noqa: E402

from physinv.datasets import default_trial_path  # noqa: E402
from physinv.objective import Objective  # noqa: E402
from physinv.problem import Problem  # noqa: E402
from physinv.settings import Settings  # noqa: E402
from physinv.solver.prepare import prepare  # noqa: E402

METIS_THRESHOLD = 20000
"""Block size (muscle-samples J·K) above which Phase II ordered with METIS before ``MUMPS_OPTIONS``."""
MUMPS_OLD = {"mumps_permuting_scaling": 7, "mumps_pivot_order": "metis above threshold", "mumps_scaling": 77}
"""MUMPS as IPOPT sets it up (matching, automatic ordering, automatic scaling), with the METIS ordering
above ``METIS_THRESHOLD`` muscle-samples that Phase II used before AMD."""
OLD = {"mumps_mem_percent": 1000, "min_refinement_steps": 1, "constr_mult_init_max": 1000, **MUMPS_OLD}
DEFAULT_CONFIGS = {
    "IPOPT's MUMPS defaults": {"blas": 2, "heap": 0, "warm": 0, "ipopt": OLD},
    "+ mumps_mem_percent 20": {"blas": 2, "heap": 0, "warm": 0,
                               "ipopt": {"min_refinement_steps": 1, "constr_mult_init_max": 1000, **MUMPS_OLD}},
    "+ min_refinement_steps 0": {"blas": 2, "heap": 0, "warm": 0,
                                 "ipopt": {"constr_mult_init_max": 1000, **MUMPS_OLD}},
    "+ no multiplier estimate": {"blas": 2, "heap": 0, "warm": 0, "ipopt": MUMPS_OLD},
    "+ one BLAS thread": {"blas": 1, "heap": 0, "warm": 0, "ipopt": MUMPS_OLD},
    "+ no matching, AMD": {"blas": 1, "heap": 0, "warm": 0, "ipopt": {"mumps_scaling": 77}},
    "+ no MUMPS scaling": {"blas": 1, "heap": 0, "warm": 0},
    "+ heap reused": {"blas": 1, "warm": 0},
    "+ warm start from Phase I's multipliers (today)": {"blas": 1},
}


def problem_and_settings(which: str, shared: Path) -> tuple[Problem, Settings]:
    export = shared / "reference" / "export"
    if which == "demo":
        return Problem.load(default_trial_path()), Settings()
    if which == "moco":
        return Problem.load(export / "3dwalking_mocogrid" / "bundle.npz", name="3dwalking_mocogrid"), \
            Settings(objective=Objective.mocoinverse())
    if which == "g10":
        return Problem.load(export / "gait10dof_dt0.01" / "bundle.npz", name="gait10dof_dt0.01"), Settings()
    if which.startswith("demo@") and which[5:].replace(".", "").isdigit():  # resampled to that rate (Hz)
        return Problem.load(default_trial_path()).resample(float(which[5:])), Settings()
    if which.startswith("demo") and which[4:].isdigit():  # the default trial tiled to n cycles
        from benchmarks.long_trials import tile_cycles

        return tile_cycles(Problem.load(default_trial_path()), int(which[4:])), Settings()
    return Problem.load(which), Settings()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--problem", default="demo")
    ap.add_argument("--shared", default=str(DEFAULT_SHARED))
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--objective", default=None, help="objective preset instead of the problem's (e.g. stress2)")
    ap.add_argument("--configs", default=None, help="JSON object of option sets (module docstring)")
    ap.add_argument("--smoke", action="store_true", help="one repeat, two option sets")
    ap.add_argument("--out", default=str(REPO / "benchmarks" / "results" / "phase2_options.json"),
                    help="JSON file, or a folder to write phase2_options.json in")
    args = ap.parse_args()
    import casadi as ca

    from physinv.solver import phase2 as P2

    configs = json.loads(args.configs) if args.configs else DEFAULT_CONFIGS
    if args.smoke:
        args.repeat = 1
        configs = dict(list(configs.items())[:1] + list(configs.items())[-1:])
    out_path = Path(args.out)
    if out_path.is_dir() or not out_path.suffix:
        out_path = out_path / "phase2_options.json"
    blas_path = os.path.join(os.path.dirname(ca.__file__), "libcasadi-tp-openblas.so.0")
    blas = ctypes.CDLL(blas_path) if os.path.isfile(blas_path) else None
    load0 = list(os.getloadavg())
    problem, settings = problem_and_settings(args.problem, Path(args.shared))
    if args.objective:
        settings = Settings(objective=Objective.preset(args.objective))
    hots = [(b, b.phase1().solve()) for b in prepare(problem, settings).blocks]
    hot_default = dict(P2.HOT_START_OPTIONS)
    warm_default = dict(P2.WARM_START_OPTIONS)
    heap_reused = P2.heap_reused
    rows = {k: {"cpu_s": [], "wall_s": [], "iterations": None, "objective": None, "objectives": None} for k in configs}
    try:
        for _ in range(args.repeat):
            for label, cfg in configs.items():
                P2.HOT_START_OPTIONS.clear()
                P2.HOT_START_OPTIONS.update(cfg.get("hot", hot_default))
                P2.WARM_START_OPTIONS.clear()
                P2.WARM_START_OPTIONS.update(cfg.get("warm_options", warm_default))
                P2.single_threaded_casadi_blas()  # once per process; then the set's own count
                if blas is not None and "blas" in cfg:
                    blas.openblas_set_num_threads(int(cfg["blas"]))
                its, objs = [], []
                P2.heap_reused = heap_reused if cfg.get("heap", 1) else contextlib.nullcontext
                for b, ph1 in hots:
                    ipopt = dict(cfg.get("ipopt", {}))
                    if ipopt.get("mumps_pivot_order") == MUMPS_OLD["mumps_pivot_order"]:
                        tr = b.transcription
                        ipopt["mumps_pivot_order"] = 5 if tr.K * tr.J > METIS_THRESHOLD else 7
                    w, q = time.perf_counter(), time.process_time()
                    sol = P2.Phase2(b.transcription, b.activation, scheme=settings.scheme, initial=settings.initial,
                                    ipopt_options=ipopt).solve(
                        ph1.a, ph1.u, ph1.c, s0=ph1.s, multipliers=ph1.multipliers if cfg.get("warm", 1) else None)
                    rows[label]["cpu_s"].append(time.process_time() - q)
                    rows[label]["wall_s"].append(time.perf_counter() - w)
                    its.append(sol.report.iterations)
                    objs.append(sol.report.objective)
                rows[label]["iterations"], rows[label]["objective"] = its, float(np.sum(objs))
                rows[label]["objectives"] = [float(o) for o in objs]
    finally:
        P2.heap_reused = heap_reused
        P2.HOT_START_OPTIONS.clear()
        P2.HOT_START_OPTIONS.update(hot_default)
        P2.WARM_START_OPTIONS.clear()
        P2.WARM_START_OPTIONS.update(warm_default)
    ref = rows[next(iter(configs))]["objective"]
    refs = rows[next(iter(configs))]["objectives"]
    table = []
    for label, r in rows.items():
        row = {"config": label, "options": configs[label], "cpu_s_per_block_median": float(np.median(r["cpu_s"])),
               "cpu_s_per_block_range": [min(r["cpu_s"]), max(r["cpu_s"])],
               "wall_s_per_block_median": float(np.median(r["wall_s"])), "iterations": r["iterations"],
               "objective": r["objective"], "rel_objective_diff_vs_first": abs(r["objective"] - ref) / abs(ref),
               "block_objectives": r["objectives"],
               "max_block_rel_objective_diff_vs_first": max(abs(o - q) / abs(q) for o, q in zip(r["objectives"], refs))}
        table.append(row)
        print(f"{label:30s} CPU/block {row['cpu_s_per_block_median']:.3f} s [{row['cpu_s_per_block_range'][0]:.3f}–"
              f"{row['cpu_s_per_block_range'][1]:.3f}]  wall {row['wall_s_per_block_median']:.3f} s"
              f"  it {r['iterations']}"
              f"  objective {r['objective']:.10f} ({row['rel_objective_diff_vs_first']:.1e}; per block "
              f"≤ {row['max_block_rel_objective_diff_vs_first']:.1e})", flush=True)
    out = {"command": "python benchmarks/phase2_options.py " + " ".join(sys.argv[1:]), "problem": args.problem,
           "objective": settings.objective.to_dict(),
           "blocks": [b.label for b, _ in hots], "repeat": args.repeat, "machine": machine_info(),
           "versions": python_versions(), "loadavg_at_start": load0, "loadavg_at_end": list(os.getloadavg()),
           "configs": table}
    print(f"wrote {write_json(out_path, out)}")


if __name__ == "__main__":
    main()
