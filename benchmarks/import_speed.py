"""Speed and memory of the OpenSim importer, side by side with the previous importer and MocoInverse.

    python benchmarks/import_speed.py [--quick] [--no-moco] [--shared S] [--work DIR] [--out DIR]

Every import runs in its own fresh process, one after the other, measured from outside with
``os.wait4`` (wall; peak RSS = the largest of the process and its OpenSim worker):

* ``import_s``: the current importer, empty per-model cache (a fresh cache folder) = a new subject;
* ``import_cached_s``: the same import again with that cache filled = the next trial of the subject;
* ``previous_importer_s``: the importer before issue 11 (`PREVIOUS_IMPORTER_REF`; its
  worker.py, written to a temporary module, run by the current host side, which it understands);
* ``max_moment_arm_err_m`` / ``max_length_err_m`` / ``max_tau_diff``: max |current - previous| over
  all samples, muscles and coordinates (the previous importer = ``computeMomentArm`` for every
  coordinate, the assembler for coupled coordinates); ``max_tau_diff_exact_assembly``: the same
  for tau_id with ``assembly="opensim"`` (MocoInverse's assembler, bit-compatible).

Trials: moco3dwalking (80 muscles, 0.48-1.61 s = 114 samples; ``physinv import`` finds the
FunctionBasedPathSet shipped beside the model, as MocoInverse uses it), the same with the model's
GeometryPaths (moco3dwalking_geometric, ``--muscle-paths geometric``: what the previous importer
did for the same command, the case measured in the issue; so the moco3dwalking row's
``speedup_vs_previous_same_command`` = that row's previous importer over this row's import, and
``speedup_vs_previous`` compares both importers on the polynomial paths), gait10dof18musc (18 muscles, geometric paths, 0.6-1.9 s = 131 samples) and a 5-cycle walk: the
moco3dwalking gait cycle (0.48-1.61 s) repeated five times, pelvis_tx and the centres of pressure
advanced by one cycle's displacement each time (the other coordinates jump slightly at the
seams; good enough for timing, not for biomechanics). The previous importer is not run on the
5-cycle trial: it keeps a State per kinematics row (~1.1 MB each, 5650 rows), more memory than
this shared machine has free; the reason is recorded.

End to end (``--no-moco`` skips it): MocoInverse's whole process from its OpenSim files
(``opensim_runners/run_mocoinverse.py``: model processing, solve, writing its files) against
physinv's whole process (``physinv_runner.py --source import``: import with an empty cache, the
full solve, writing its files), both on moco3dwalking, one after the other.
``end_to_end_vs_mocoinverse`` = the ratio of the two walls.

Also measured: the other shared models (gait2354, gc5; cold and cached) and the per-frame cost of
the worker, from which the break-even of splitting a trial over worker processes is computed.
The machine is shared: absolute times are inflated by the load (recorded); ratios are side by side.
``--quick``: moco3dwalking and gait10dof only, no MocoInverse, no other models.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
from benchmarks.common import DEFAULT_SHARED, PYTHON, git_state, machine_info, run_child, write_json  # noqa: E402

HERE = REPO / "benchmarks"
TARGETS = dict(import_s=4.0, import_cached_s=1.5, peak_rss_mb=600.0, speedup_vs_previous=10.0,
               end_to_end_vs_mocoinverse=15.0)


def trial_specs(shared: Path) -> dict[str, dict]:
    d = shared / "data" / "opensim"
    w, g = d / "moco3dwalking", d / "gait10dof18musc"
    return {
        # `physinv import --model ... --coordinates ... --external-loads ...`: the FunctionBasedPathSet
        # shipped beside the model is found (muscle_paths auto), as exampleMocoInverse uses it
        "moco3dwalking": dict(model=w / "subject_walk_scaled.osim", coordinates=w / "coordinates.sto",
                              external_loads=w / "grf_walk.xml", time_range=[0.48, 1.61],
                              note="the FunctionBasedPathSet shipped beside the model, found by muscle_paths='auto'"),
        # the model's GeometryPaths (--muscle-paths geometric), which the importer before issue 11 used
        # for this command: the 42 s / 2.9 GB
        "moco3dwalking_geometric": dict(model=w / "subject_walk_scaled.osim", coordinates=w / "coordinates.sto",
                                        external_loads=w / "grf_walk.xml", time_range=[0.48, 1.61],
                                        muscle_paths="geometric",
                                        note="the .osim's GeometryPaths (muscle_paths='geometric')"),
        "gait10dof18musc": dict(model=g / "subject01.osim", coordinates=g / "subject_adjusted_Kinematics_q_dedup.sto",
                                external_loads=g / "subject01_walk_grf.xml", time_range=[0.6, 1.9],
                                extra_coordinate_actuators=[["lumbar_extension", 100.0, -1.0, 1.0, "lumbar_ext"]],
                                kinematics_padding=None),
    }


def other_specs(shared: Path) -> dict[str, dict]:
    g23, gc5 = shared / "data" / "opensim" / "gait2354", shared / "data" / "gc5"
    return {
        "gait2354": dict(model=g23 / "subject01_simbody.osim", coordinates=g23 / "subject01_walk1_ik.mot",
                         external_loads=g23 / "subject01_walk1_grf.xml", time_range=[0.5, 1.5]),
        # its External_Forces.xml names its data by an absolute Windows path: imported without GRF
        "gc5": dict(model=gc5 / "GC5.osim", coordinates=gc5 / "PS_ngait_og_ss1" / "PS_ngait_og_ss1_kinematics.mot",
                    time_range=[0.05, 1.05], note="no external loads (the .xml names a Windows path)"),
    }


def build_long_trial(shared: Path, work: Path, cycles: int = 5) -> dict:
    """moco3dwalking's gait cycle repeated ``cycles`` times (kinematics and GRF), see the module docstring."""
    from physinv.io.sto import read_table, write_table

    import warnings

    d = shared / "data" / "opensim" / "moco3dwalking"
    t0, t1 = 0.48, 1.61
    period = t1 - t0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        kin = read_table(d / "coordinates.sto")
        grf = read_table(d / "grf_walk.mot")

    def repeat(tab, shift_cols, shift_per_cycle):
        rows = (tab.time >= t0 - 1e-9) & (tab.time < t1 - 1e-9)
        t, X = tab.time[rows], tab.data[rows]
        ts, Xs = [], []
        for c in range(cycles):
            Y = X.copy()
            for j, s in zip(shift_cols, shift_per_cycle):
                Y[:, j] += c * s
            ts.append(t + c * period)
            Xs.append(Y)
        return np.concatenate(ts), np.vstack(Xs)

    cols = list(kin.columns)
    jtx = next(j for j, c in enumerate(cols) if c.endswith("pelvis_tx/value") or c == "pelvis_tx")
    dx = float(np.interp(t1, kin.time, kin.data[:, jtx]) - np.interp(t0, kin.time, kin.data[:, jtx]))
    tk, Xk = repeat(kin, [jtx], [dx])
    work.mkdir(parents=True, exist_ok=True)
    write_table(work / "coordinates_5cycles.sto", tk, cols, Xk, name="Coordinates", in_degrees=False)
    pcols = [j for j, c in enumerate(grf.columns) if c.endswith("_px")]
    tg, Xg = repeat(grf, pcols, [dx] * len(pcols))
    write_table(work / "grf_5cycles.mot", tg, list(grf.columns), Xg, name="grf_walk", in_degrees=False)
    xml = (d / "grf_walk.xml").read_text().replace("grf_walk.mot", "grf_5cycles.mot")
    (work / "grf_5cycles.xml").write_text(xml)
    return dict(model=d / "subject_walk_scaled.osim", coordinates=work / "coordinates_5cycles.sto",
                external_loads=work / "grf_5cycles.xml",
                function_based_paths=d / "subject_walk_scaled_FunctionBasedPathSet.xml",
                time_range=[t0, t0 + cycles * period - 0.01],
                note=f"moco3dwalking's cycle {t0}-{t1} s repeated {cycles} times; pelvis_tx and COP x advanced "
                     f"by {dx:.4f} m a cycle")


# the importer before issue 11: the parent of af601a1, the commit that brought the per-model cache,
# spanned coordinates and polynomial paths (computeMomentArm for every coordinate, the assembler)
PREVIOUS_IMPORTER_REF = "af601a1^"


def previous_worker(work: Path) -> tuple[str, str, Path]:
    """(module name, commit, folder) of `PREVIOUS_IMPORTER_REF`'s worker.py, written to a temporary module."""
    base = subprocess.run(["git", "rev-parse", PREVIOUS_IMPORTER_REF], cwd=REPO, capture_output=True, text=True,
                          check=True).stdout.strip()
    src = subprocess.run(["git", "show", f"{base}:physinv/io/opensim/worker.py"], cwd=REPO, capture_output=True,
                         text=True, check=True).stdout
    folder = work / "previous_worker"
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "physinv_previous_worker.py").write_text(src)
    return "physinv_previous_worker", base, folder


def run_import(spec: dict, out: Path, env: dict, *, cache: str = "off", previous: str | None = None,
               assembly: str = "auto") -> dict:
    out.mkdir(parents=True, exist_ok=True)
    (out / "spec.json").write_text(json.dumps({k: (str(v) if isinstance(v, Path) else v) for k, v in spec.items()}))
    cmd = [PYTHON, HERE / "import_runner.py", "--spec", out / "spec.json", "--out", out, "--cache", cache,
           "--assembly", assembly]
    if previous:
        cmd += ["--previous-worker", previous]
    r = run_child(cmd, log=out / "run.log", env=env)
    if r.returncode != 0:
        raise SystemExit(f"import failed (exit {r.returncode}); see {r.log}:\n{Path(r.log).read_text()[-3000:]}")
    st = json.loads((out / "stats.json").read_text())
    return dict(wall_s=r.wall_s, peak_rss_mb=r.peak_rss_mb, cpu_s=r.cpu_s, inside=st)


def max_diff(a: Path, b: Path, key: str) -> float:
    with np.load(a) as x, np.load(b) as y:
        return float(np.max(np.abs(x[key] - y[key]), initial=0.0))


def bench_trial(name: str, spec: dict, work: Path, env: dict, prev: tuple | None, *, exact: bool = True) -> dict:
    wd = work / name
    cache = str(wd / "cache")
    shutil.rmtree(cache, ignore_errors=True)
    print(f"[{name}] cold import ...", flush=True)
    cold = run_import(spec, wd / "cold", env, cache=cache)
    print(f"[{name}]   {cold['wall_s']:.2f} s, {cold['peak_rss_mb']:.0f} MB; cached import ...", flush=True)
    warm = run_import(spec, wd / "warm", env, cache=cache)
    print(f"[{name}]   {warm['wall_s']:.2f} s, {warm['peak_rss_mb']:.0f} MB", flush=True)
    row = dict(trial=name, muscles=cold["inside"]["muscles"], samples=cold["inside"]["samples"],
               import_s=cold["wall_s"], import_cached_s=warm["wall_s"],
               peak_rss_mb=max(cold["peak_rss_mb"], warm["peak_rss_mb"]),
               cache_status=[cold["inside"]["settings"]["model_cache"]["status"],
                             warm["inside"]["settings"]["model_cache"]["status"]],
               assembly=cold["inside"]["settings"]["assembly_method"],
               muscle_paths=cold["inside"]["settings"]["muscle_paths"],
               worker_timings_cold_s=cold["inside"]["timings_s"], worker_timings_cached_s=warm["inside"]["timings_s"],
               note=spec.get("note"))
    if prev is None:
        row.update(previous_importer_s=None, max_moment_arm_err_m=None, max_length_err_m=None,
                   previous_importer_note="not run (see the module docstring)")
        return row
    print(f"[{name}] previous importer ...", flush=True)
    old = run_import(spec, wd / "previous", env, previous=prev[0])
    print(f"[{name}]   {old['wall_s']:.2f} s, {old['peak_rss_mb']:.0f} MB", flush=True)
    a, b = wd / "cold" / "bundle.npz", wd / "previous" / "bundle.npz"
    row.update(previous_importer_s=old["wall_s"], previous_peak_rss_mb=old["peak_rss_mb"],
               previous_worker_timings_s=old["inside"]["timings_s"],
               speedup_vs_previous=old["wall_s"] / cold["wall_s"],
               speedup_cached_vs_previous=old["wall_s"] / warm["wall_s"],
               max_moment_arm_err_m=max_diff(a, b, "moment_arm"), max_length_err_m=max_diff(a, b, "lmt"),
               max_vmt_diff_m_s=max_diff(a, b, "vmt"), max_q_all_diff=max_diff(a, b, "q_all"),
               max_tau_diff=max_diff(a, b, "tau_id"), max_fmax_eff_diff_N=max_diff(a, b, "fmax_eff"))
    if exact:
        print(f"[{name}] cached import with assembly='opensim' ...", flush=True)
        ex = run_import(spec, wd / "exact", env, cache=cache, assembly="opensim")
        e = wd / "exact" / "bundle.npz"
        row.update(import_cached_exact_assembly_s=ex["wall_s"],
                   max_tau_diff_exact_assembly=max_diff(e, b, "tau_id"),
                   max_moment_arm_err_exact_assembly_m=max_diff(e, b, "moment_arm"),
                   max_length_err_exact_assembly_m=max_diff(e, b, "lmt"))
    return row


def same_command(row: dict, geometric: dict | None) -> None:
    """The user's command on moco3dwalking, before and now: the previous importer read the shipped
    FunctionBasedPathSet only when named, so without it (the issue's command) it evaluated the
    geometric paths, measured in this run as the moco3dwalking_geometric row's previous importer.
    ``speedup_vs_previous`` (both with the polynomial paths) stays beside it."""
    if not geometric or not geometric.get("previous_importer_s") or row["muscle_paths"].get("source") != "shipped":
        return
    prev = geometric["previous_importer_s"]
    row.update(previous_importer_same_command_s=prev, speedup_vs_previous_same_command=prev / row["import_s"],
               speedup_cached_vs_previous_same_command=prev / row["import_cached_s"],
               same_command_note="previous importer: geometric paths (it used a FunctionBasedPathSet only when "
                                 "given); current: the set shipped beside the model, found by muscle_paths='auto'")


def end_to_end(shared: Path, work: Path, env: dict) -> dict:
    from benchmarks.peers import read_csv, run_moco, run_physinv

    wd = work / "end_to_end"
    wd.mkdir(parents=True, exist_ok=True)
    print("[end to end] MocoInverse (whole process) ...", flush=True)
    moco = run_moco("3dwalking", shared, wd / "moco", env)
    tg, _, _ = read_csv(wd / "moco" / "controls_excitations.csv")
    np.save(wd / "grid.npy", tg)
    print(f"[end to end]   {moco['outside']['wall_s']:.1f} s; physinv (import with an empty cache + solve + files) ...",
          flush=True)
    penv = dict(env, PHYSINV_CACHE=str(wd / "physinv_cache"))
    shutil.rmtree(wd / "physinv_cache", ignore_errors=True)
    phys = run_physinv(["--source", "import", "--trial", "3dwalking", "--shared", shared, "--grid", wd / "grid.npy",
                        "--no-classical"], wd / "physinv", penv)
    print(f"[end to end]   {phys['outside']['wall_s']:.1f} s", flush=True)
    st = phys["stats"]
    return dict(mocoinverse_whole_process_s=moco["outside"]["wall_s"],
                physinv_whole_process_s=phys["outside"]["wall_s"],
                end_to_end_vs_mocoinverse=moco["outside"]["wall_s"] / phys["outside"]["wall_s"],
                detail=dict(mocoinverse=dict(moco, counted="python + import opensim + model processing + MocoInverse "
                                                            "solve (IPOPT, its default threads) + writing its files"),
                            physinv=dict(outside=phys["outside"], import_s=st.get("import_s"),
                                         pipeline_wall_s=st.get("pipeline_wall_s"), status=st.get("status"),
                                         objective=st.get("objective"), mocoinverse_objective=moco.get("objective"),
                                         counted="python + import physinv + import_trial (OpenSim worker process, "
                                                 "empty cache) + full solve + writing stats.json, solution.npz, "
                                                 "imported_bundle.npz")))


def split_break_even(rows: list[dict]) -> dict:
    """When splitting a trial over two worker processes would pay, from the measured per-frame cost."""
    long = next((r for r in rows if r["trial"] == "moco3dwalking_5cycles"), None)
    short = next((r for r in rows if r["trial"] == "moco3dwalking"), None)
    if not long or not short:
        return {}
    per_frame = {k: (long["worker_timings_cached_s"].get(k, 0) - short["worker_timings_cached_s"].get(k, 0))
                 / (long["samples"] - short["samples"]) for k in ("muscle_loop", "inverse_dynamics", "splines", "assemble")}
    frame_s = sum(per_frame.values())
    fixed_s = short["import_cached_s"] - frame_s * short["samples"]  # process start, model load, ...
    return dict(per_frame_s=per_frame, per_frame_total_s=frame_s, fixed_per_worker_s=fixed_s,
                break_even_samples_two_idle_cores=(2 * fixed_s / frame_s) if frame_s > 0 else None,
                rule="two workers pay when samples * per_frame / 2 > one more worker's fixed cost, and only with a "
                     "second idle core")


def split_import(spec: dict, wd: Path, env: dict) -> dict:
    """The cached import again, split over two worker processes (PHYSINV_IMPORT_WORKERS=2), side by
    side with the one-worker cached import of the same run; and how many the automatic rule chose."""
    cache = str(wd / "cache")
    print("[split] cached import, one worker ...", flush=True)
    one = run_import(spec, wd / "split1", dict(env, PHYSINV_IMPORT_WORKERS="1"), cache=cache)
    print(f"[split]   {one['wall_s']:.2f} s; two workers ...", flush=True)
    two = run_import(spec, wd / "split2", dict(env, PHYSINV_IMPORT_WORKERS="2"), cache=cache)
    print(f"[split]   {two['wall_s']:.2f} s; automatic ...", flush=True)
    auto_env = {k: v for k, v in env.items() if k != "PHYSINV_IMPORT_WORKERS"}
    auto = run_import(spec, wd / "split_auto", auto_env, cache=cache)
    return dict(import_cached_one_worker_s=one["wall_s"], import_cached_two_workers_s=two["wall_s"],
                import_cached_automatic_s=auto["wall_s"],
                automatic_workers=auto["inside"]["settings"].get("import_workers", {}).get("workers"),
                two_workers_vs_one=one["wall_s"] / two["wall_s"],
                max_moment_arm_diff_two_vs_one_m=max_diff(wd / "split1" / "bundle.npz", wd / "split2" / "bundle.npz",
                                                          "moment_arm"),
                max_tau_diff_two_vs_one=max_diff(wd / "split1" / "bundle.npz", wd / "split2" / "bundle.npz", "tau_id"))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--no-moco", action="store_true")
    ap.add_argument("--shared", default=str(DEFAULT_SHARED))
    ap.add_argument("--work", default=None)
    ap.add_argument("--out", default=str(HERE / "results"))
    ap.add_argument("--only", action="append", default=[], metavar="TRIAL",
                    help="re-measure only this trial (repeatable) and replace its row in the existing JSON")
    ap.add_argument("--end-to-end-repeats", type=int, default=0, metavar="N",
                    help="only run the end-to-end comparison N more times and add them to the existing JSON "
                         "(end_to_end_repeats, with the median ratio)")
    args = ap.parse_args()
    from physinv.io.opensim.importer import clean_environment, opensim_available

    if not opensim_available():
        sys.exit("OpenSim is not installed (pip install 'physinv[opensim]')")
    shared = Path(args.shared).resolve()
    work = Path(args.work) if args.work else Path(tempfile.mkdtemp(prefix="physinv_import_speed_"))
    work.mkdir(parents=True, exist_ok=True)
    mod, base, folder = previous_worker(work)
    os.environ["PYTHONPATH"] = os.pathsep.join([str(REPO), str(folder)] + [p for p in os.environ.get(
        "PYTHONPATH", "").split(os.pathsep) if p])
    # every row below is a one-worker import (comparable across runs); split_import measures splitting
    env = dict(clean_environment(), PHYSINV_IMPORT_WORKERS="1")
    t_start = time.perf_counter()
    meta = dict(command="python benchmarks/import_speed.py " + " ".join(sys.argv[1:]), machine=machine_info(),
                git=git_state(), previous_importer_commit=base, work=str(work), targets=TARGETS)
    specs = trial_specs(shared)
    if args.end_to_end_repeats:
        path = Path(args.out) / "import_speed.json"
        out = json.loads(path.read_text())
        reps = out.setdefault("end_to_end_repeats", [dict(end_to_end_vs_mocoinverse=out["end_to_end_vs_mocoinverse"],
                                                          mocoinverse_whole_process_s=out["mocoinverse_whole_process_s"],
                                                          physinv_whole_process_s=out["physinv_whole_process_s"],
                                                          run="the full run above")])
        for i in range(args.end_to_end_repeats):
            e = end_to_end(shared, work / f"e2e{i}", env)
            reps.append(dict({k: e[k] for k in ("end_to_end_vs_mocoinverse", "mocoinverse_whole_process_s",
                                                "physinv_whole_process_s")},
                             mocoinverse_cpu_s=e["detail"]["mocoinverse"]["outside"]["cpu_s"],
                             physinv_cpu_s=e["detail"]["physinv"]["outside"]["cpu_s"],
                             run=dict(meta, loadavg_at_end=list(os.getloadavg()))))
        out["end_to_end_median_of_repeats"] = float(np.median([r["end_to_end_vs_mocoinverse"] for r in reps]))
        print(f"wrote {write_json(path, out)}: ratios {[round(r['end_to_end_vs_mocoinverse'], 1) for r in reps]}")
        return
    if args.only:
        path = Path(args.out) / "import_speed.json"
        out = json.loads(path.read_text())
        new = {n: bench_trial(n, specs[n], work, env, (mod, base)) for n in args.only}
        names = [r["trial"] for r in out["trials"]]
        for n, row in new.items():
            if n in names:
                out["trials"][names.index(n)] = row
            else:
                out["trials"].insert(len([x for x in names if x in specs]), row)
        out["meta"].setdefault("remeasured", []).append(dict(meta, trials=args.only, loadavg_at_end=list(os.getloadavg())))
        print(f"wrote {write_json(path, out)}")
        return
    rows = [bench_trial(n, s, work, env, (mod, base)) for n, s in specs.items()]
    if not args.quick:
        long_spec = build_long_trial(shared, work / "long_trial")
        rows.append(bench_trial("moco3dwalking_5cycles", long_spec, work, env, None))
        rows[-1].update(split_import(long_spec, work / "moco3dwalking_5cycles", env))
    out = dict(trials=rows)
    if not args.quick:
        out["other_models"] = [bench_trial(n, s, work, env, None) for n, s in other_specs(shared).items()]
        out["split_across_workers"] = split_break_even(rows)
    if not args.no_moco and not args.quick:
        e2e = end_to_end(shared, work, env)
        out.update(end_to_end_vs_mocoinverse=e2e["end_to_end_vs_mocoinverse"],
                   mocoinverse_whole_process_s=e2e["mocoinverse_whole_process_s"],
                   physinv_whole_process_s=e2e["physinv_whole_process_s"], end_to_end_detail=e2e["detail"])
    else:
        out.update(end_to_end_vs_mocoinverse=None, mocoinverse_whole_process_s=None, physinv_whole_process_s=None)
    w = rows[0]  # moco3dwalking
    same_command(w, next((r for r in rows if r["trial"] == "moco3dwalking_geometric"), None))
    out["targets_met"] = dict(
        import_s=w["import_s"] <= TARGETS["import_s"], import_cached_s=w["import_cached_s"] <= TARGETS["import_cached_s"],
        peak_rss_mb=w["peak_rss_mb"] <= TARGETS["peak_rss_mb"],
        speedup_vs_previous=(w.get("speedup_vs_previous_same_command") or 0) >= TARGETS["speedup_vs_previous"],
        speedup_vs_previous_same_paths=(w.get("speedup_vs_previous") or 0) >= TARGETS["speedup_vs_previous"],
        end_to_end_vs_mocoinverse=None if out["end_to_end_vs_mocoinverse"] is None else
        out["end_to_end_vs_mocoinverse"] >= TARGETS["end_to_end_vs_mocoinverse"])
    meta["loadavg_at_end"] = list(os.getloadavg())
    meta["total_s"] = time.perf_counter() - t_start
    out["meta"] = meta
    path = write_json(Path(args.out) / "import_speed.json", out)
    for r in rows + out.get("other_models", []):
        print(f"{r['trial']:24s} muscles {r['muscles']:3d} samples {r['samples']:4d}  cold {r['import_s']:6.2f} s  "
              f"cached {r['import_cached_s']:6.2f} s  previous {r['previous_importer_s'] or float('nan'):6.2f} s  "
              f"peak {r['peak_rss_mb']:5.0f} MB")
    if out["end_to_end_vs_mocoinverse"]:
        print(f"end to end: MocoInverse {out['mocoinverse_whole_process_s']:.1f} s / physinv "
              f"{out['physinv_whole_process_s']:.1f} s = {out['end_to_end_vs_mocoinverse']:.1f}x")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
