"""Solver core on the real 80-muscle walking arrays (both legs): times, iterations, objectives,
and the MocoInverse-compatible cost on MocoInverse's own time grid.

    python benchmarks/solver_walking.py [--repeat 3] [--shared ../shared] [--out benchmarks/results/solver_walking.json]

Inputs (read-only): ../shared/reference/export/3dwalking_dt0.01/bundle.npz (114 samples, 0.01 s)
and ../shared/reference/export/3dwalking_mocogrid/bundle.npz (the 115 points of the MocoInverse
reference solution, mesh 0.02 s), with the MocoInverse objective from
../shared/reference/peers/mocoinverse_3dwalking_mesh0.02/stats.json.
Times are medians over ``--repeat`` runs in this process (range printed beside them; CPU seconds of
this process beside the wall ones, the steadier figure on a shared machine); no timing is asserted
anywhere. Phase I is the program ``solve`` runs (``phase1_program``), Phase II the default settings.

Whole processes, measured from outside (``benchmarks.common.run_child``, median of ``--repeat``):
``demo_command_s`` = ``physinv demo --json --out DIR`` (imports, identification, both legs' Phase I
and II, the classical inverse, files) with a warm identification cache and Python's bytecode cache
(one run first fills a private cache folder and writes the bytecode: ``demo_command_cold_cache_s``), and ``import_physinv_s`` = the
``import physinv`` statement timed inside a fresh interpreter.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from physinv.io.results import write_json  # noqa: E402
from physinv.objective import Objective  # noqa: E402
from physinv.problem import Problem  # noqa: E402
from physinv.settings import Settings  # noqa: E402
from benchmarks.common import PYTHON, machine_info, run_child  # noqa: E402
from physinv.solver.windows import phase1_program  # noqa: E402
from physinv.solver.phase2 import Phase2  # noqa: E402
from physinv.solver.pipeline import solve  # noqa: E402
from physinv.solver.prepare import PreparedBlock, prepare  # noqa: E402


def corr_columns(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Pearson correlation of matching columns (NaN where a column is constant)."""
    xc, yc = x - x.mean(0), y - y.mean(0)
    den = np.sqrt((xc**2).sum(0) * (yc**2).sum(0))
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0, (xc * yc).sum(0) / den, np.nan)


def time_blocks(problem: Problem, settings: Settings, repeat: int) -> list[dict]:
    rows = []
    for b in prepare(problem, settings).blocks:
        t0 = time.perf_counter()
        lin_models, _, _ = b.identified()
        ident_s = time.perf_counter() - t0
        p1, p2, c1, c2, it, st, obj, p1_it = [], [], [], [], [], [], [], []
        for _ in range(repeat):
            t0, q0 = time.perf_counter(), time.process_time()
            fresh = PreparedBlock(b.block, settings)  # build the programs anew in every repeat
            tr, model = fresh.transcription, fresh.activation
            # as solve() builds it when Phase II follows: the hot-start tolerances (PreparedBlock.phase1)
            ph1 = phase1_program(tr, lin_models, initial=settings.initial, hot_start=True).solve()
            t1, q1 = time.perf_counter(), time.process_time()
            ph2 = Phase2(tr, model, scheme=settings.scheme, initial=settings.initial)
            sol = ph2.solve(ph1.a, ph1.u, ph1.c, multipliers=ph1.multipliers)  # as the pipeline does
            t2, q2 = time.perf_counter(), time.process_time()
            p1.append(t1 - t0)
            p2.append(t2 - t1)
            c1.append(q1 - q0)
            c2.append(q2 - q1)
            it.append(sol.report.iterations)
            p1_it.append(ph1.report.iterations)
            st.append(sol.report.status)
            obj.append(sol.report.objective)
        U1, U2 = ph1.u.reshape(tr.K, tr.J), sol.u.reshape(tr.K, tr.J)
        c = corr_columns(U1, U2)
        rows.append({
            "block": b.label, "muscles": tr.J, "samples": tr.K,
            "phase1_s": float(np.median(p1)), "phase1_s_range": [min(p1), max(p1)],
            "phase2_s": float(np.median(p2)), "phase2_s_range": [min(p2), max(p2)],
            "phase1_cpu_s": float(np.median(c1)), "phase2_cpu_s": float(np.median(c2)),
            "identification_s": ident_s,
            "phase1_iterations": int(np.median(p1_it)), "phase2_iterations": int(np.median(it)),
            "status": st[-1], "objective": obj[-1], "phase1_objective": ph1.report.objective,
            "phase1_variables": ph1.report.n_variables, "phase2_variables": sol.report.n_variables,
            "phase2_constraints": sol.report.n_constraints,
            "phase1_vs_phase2_excitation": {"median_corr": float(np.nanmedian(c)), "min_corr": float(np.nanmin(c)),
                                            "rms": float(np.sqrt(np.mean((U1 - U2) ** 2)))},
        })
    return rows


def process_times(repeat: int, work: Path) -> dict:
    """Whole `physinv demo` processes and the `import physinv` statement, measured from outside."""
    env = {**os.environ, "PHYSINV_CACHE": str(work / "cache"), "PYTHONPATH": str(HERE.parent)}
    # Python's bytecode cache on, as in an installed package (pip compiles it); the first (cold) run
    # writes it. Without it every run recompiles physinv's ~70 imported modules (0.15–0.4 s CPU).
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    demo = [PYTHON, "-m", "physinv", "demo", "--json", "--quiet"]
    cold = run_child(demo + ["--out", work / "demo_cold"], log=work / "demo_cold.log", env=env)
    runs = [run_child(demo + ["--out", work / f"demo{i}"], log=work / f"demo{i}.log", env=env) for i in range(repeat)]
    probe = "import time; t = time.perf_counter(); import physinv; print(time.perf_counter() - t)"
    imports = []
    for i in range(max(repeat, 5)):
        r = run_child([PYTHON, "-c", probe], log=work / f"import{i}.log", env=env)
        imports.append(float(Path(r.log).read_text().split()[-1]))
    ok = all(r.returncode == 0 for r in [cold, *runs])
    return {"demo_command_s": float(np.median([r.wall_s for r in runs])) if ok else None,
            "demo_command_s_range": [min(r.wall_s for r in runs), max(r.wall_s for r in runs)],
            "demo_command_cpu_s": float(np.median([r.cpu_s for r in runs])),
            "demo_command_cold_cache_s": cold.wall_s, "demo_command_cold_cache_cpu_s": cold.cpu_s,
            "import_physinv_s": float(np.median(imports)), "import_physinv_s_range": [min(imports), max(imports)],
            "demo_command": " ".join(map(str, demo)) + " --out DIR"}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shared", default=str(HERE.parent.parent / "shared"))
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--out", default=str(HERE / "results" / "solver_walking.json"))
    args = ap.parse_args()
    machine = machine_info()  # the load average before the runs
    shared = Path(args.shared)
    export = shared / "reference" / "export"
    if not export.exists():
        sys.exit(f"shared data not found at {shared} (use --shared)")
    settings = Settings()
    p = Problem.load(export / "3dwalking_dt0.01" / "bundle.npz", name="3dwalking_dt0.01")
    import tempfile

    with tempfile.TemporaryDirectory(prefix="physinv_solver_walking_") as tmp:
        procs = process_times(args.repeat, Path(tmp))
    print(f"physinv demo process {procs['demo_command_s']:.2f} s wall, {procs['demo_command_cpu_s']:.2f} s CPU "
          f"(cold identification cache {procs['demo_command_cold_cache_s']:.2f} s); import physinv "
          f"{procs['import_physinv_s']:.3f} s")
    rows = time_blocks(p, settings, args.repeat)
    print(f"{'block':<7}{'J':>4}{'K':>5}{'PhI s':>8}{'PhII s':>8}{'it':>5}{'status':>9}{'objective':>11}  PhI~PhII corr")
    for r in rows:
        print(f"{r['block']:<7}{r['muscles']:>4}{r['samples']:>5}{r['phase1_s']:>8.3f}{r['phase2_s']:>8.3f}"
              f"{r['phase2_iterations']:>5}{r['status']:>9}{r['objective']:>11.5g}  "
              f"{r['phase1_vs_phase2_excitation']['median_corr']:.3f}")
    # MocoInverse-compatible cost on the MocoInverse grid
    bundle = dict(np.load(export / "3dwalking_mocogrid" / "bundle.npz"))
    pm = Problem.from_arrays(bundle, name="3dwalking_mocogrid")
    stats = json.loads((shared / "reference" / "peers" / "mocoinverse_3dwalking_mesh0.02" / "stats.json").read_text())
    moco_obj = float(stats.get("objective", 1.6658483660999812))
    t0 = time.perf_counter()
    res = solve(pm, Settings(objective=Objective.mocoinverse(), parallel=False))
    wall = time.perf_counter() - t0
    c = corr_columns(res.activation, bundle["moco_activation"])
    cf = corr_columns(res.force, bundle["moco_tendon_force"])
    worst = np.argsort(np.nan_to_num(c, nan=-2))[:5]
    moco = {
        "objective": res.objective, "moco_objective": moco_obj,
        "rel_diff": (res.objective - moco_obj) / moco_obj,
        "median_activation_corr": float(np.nanmedian(c)), "min_activation_corr": float(np.nanmin(c)),
        "lowest_activation_corr": {pm.muscle_names[j]: float(c[j]) for j in worst},
        "median_force_corr": float(np.nanmedian(cf)),
        "objective_terms": res.objective_terms, "status": res.status, "wall_s": wall,
        "max_reserve_Nm": max(b.max_reserve for b in res.blocks),
        "samples": pm.n_samples, "quadrature": "trapezoidal",
    }
    print(f"MocoInverse cost: physinv {moco['objective']:.5f} vs MocoInverse {moco_obj:.5f} "
          f"({100 * moco['rel_diff']:+.2f} %), median activation corr {moco['median_activation_corr']:.3f}, "
          f"min {moco['min_activation_corr']:.3f}; {wall:.2f} s for both legs")
    out = {
        "command": "python benchmarks/solver_walking.py --repeat %d" % args.repeat,
        "machine": machine,
        "versions": res.versions, "repeat": args.repeat, **procs, "blocks": rows, "mocoinverse_cost": moco,
        "loadavg_at_end": list(os.getloadavg()),
    }
    path = write_json(Path(args.out), out)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
