"""EMG-informed physinv vs OpenSim MocoInverse's EMG tracking on the 3-D walking trial.

    python benchmarks/emg_tracking.py [--quick] [--weight 50] [--shared ../shared] [--out benchmarks/results]

Both sides track the same EMG channels as exampleMocoInverse.py's solveMocoInverseWithEMG()
(soleus -> soleus_r, gastrocnemius -> gasmed_r + gaslat_r, tibialis_anterior -> tibant_r) with
the same cost definition (∫ Σ u² over excitations and actuator controls + w ∫ Σ (u − s·EMG)², w = 50,
trapezoidal integral) and compare the other seven channels' muscles with their EMG (untracked).

* physinv: ``physinv demo --objective mocoinverse --phases phase1,phase2 --emg-weight W --emg-track
  ...`` on the embedded trial (114 samples at 0.01 s), scale factors fitted in [0.01, 1] (one per
  channel), each run as a whole process (interpreter start-up, imports, identification, Phase I,
  Phase II of both legs, files written), timed from outside (``common.run_child``). The effort-only
  run (same command without EMG) gives ``r_effort``; it is not part of the timed tracking run.
* MocoInverse: full runs start ``opensim_runners/run_mocoinverse.py --emg-weight W --emg-scales
  S`` (mesh 0.02 s) in the same run, whole process timed from outside; ``--moco-scales example``
  (default) uses exampleMocoInverse's fixed scales 0.77/0.87/0.37 as the stored reference run,
  ``fitted`` lets Moco fit one scale factor per tracked control in [0.01, 1] (addScaleFactor; on
  this machine that run ended with a segmentation fault after 12 CPU-minutes, before IPOPT's
  first iteration). ``--quick`` reuses the stored reference run
  ``shared/reference/peers/mocoinverse_3dwalking_emg_mesh0.02`` instead — exampleMocoInverse's
  fixed scales (0.77/0.87/0.37), weight 50, a run on another occasion — and says so (``quick``,
  ``mocoinverse_source``): its time ratio is indicative only.

r is Pearson's correlation of a muscle's excitation with its channel's EMG envelope on the run's
own grid; reserves are max_t |reserve| / max_t |joint moment| per dof (the worst dof reported).
Writes OUT/emg_tracking.json.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
from benchmarks.common import (DEFAULT_SHARED, PYTHON, corr_columns, git_state, machine_info,  # noqa: E402
                               python_versions, run_child, write_json)

TRACK = ("soleus", "gastrocnemius", "tibialis_anterior")
STORED = Path("reference") / "peers" / "mocoinverse_3dwalking_emg_mesh0.02"
TARGETS = {"tracked_median_r": 0.90, "untracked_drop_max": 0.05, "reserve_max_rel": 0.01, "speedup": 50.0}


def read_csv(path: Path) -> tuple[np.ndarray, list[str], np.ndarray]:
    import pandas as pd

    df = pd.read_csv(path)
    return df["time"].to_numpy(float), [str(c) for c in df.columns[1:]], df.iloc[:, 1:].to_numpy(float)


def physinv_run(out: Path, extra: list[str], env: dict) -> dict:
    cmd = [PYTHON, "-m", "physinv", "demo", "--objective", "mocoinverse", "--phases", "phase1,phase2",
           "--quiet", "--out", str(out), *extra]
    r = run_child(cmd, log=out.with_suffix(".log"), env=env)
    if r.returncode != 0:
        raise SystemExit(f"physinv failed (exit {r.returncode}); see {r.log}")
    return {"cmd": " ".join(cmd[1:]), "outside": r.to_dict(), "summary": json.loads((out / "summary.json").read_text())}


def agreement(run_dir: Path, emg_t: np.ndarray, emg_names: list[str], emg: np.ndarray, muscle_map: dict,
              excitations: str = "excitations.csv", prefix: str = "") -> dict[str, float | None]:
    """muscle -> r of its excitation with its channel's EMG (EMG interpolated onto the run's grid)."""
    t, cols, U = read_csv(run_dir / excitations)
    out: dict[str, float | None] = {}
    for c, ms in muscle_map.items():
        e = np.interp(t, emg_t, emg[:, emg_names.index(c)])
        for m in ms:
            r = float(corr_columns(U[:, [cols.index(prefix + m)]], e[:, None])[0])
            out[m] = r if np.isfinite(r) else None
    return out


def reserve_rel(run_dir: Path) -> float:
    s = json.loads((run_dir / "summary.json").read_text())
    rel = (s.get("emg_tracking") or {}).get("reserve_max_rel")
    if rel is not None:
        return float(max(rel.values()))
    _, names, F = read_csv(run_dir / "actuator_forces.csv")
    _, dofs, tau = read_csv(run_dir / "joint_moments.csv")
    worst = 0.0
    for i, a in enumerate(names):
        if a.startswith("reserve_"):
            d = max((d for d in dofs if a.endswith("_" + d)), key=len)
            worst = max(worst, float(np.max(np.abs(F[:, i])) / np.max(np.abs(tau[:, dofs.index(d)]))))
    return worst


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0], formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog=__doc__)
    ap.add_argument("--quick", action="store_true", help="use the stored MocoInverse EMG-tracking run (no OpenSim)")
    ap.add_argument("--smoke", action="store_true", help="same as --quick (about a minute)")
    ap.add_argument("--weight", type=float, default=50.0, help="EMG tracking weight of both sides (default 50, "
                                                                  "exampleMocoInverse's)")
    ap.add_argument("--moco-scales", choices=("example", "fitted"), default="example",
                    help="full runs: MocoInverse's EMG scale factors, fixed as exampleMocoInverse (default) or fitted")
    ap.add_argument("--shared", default=str(DEFAULT_SHARED))
    ap.add_argument("--work", default=None, help="folder for the runs (default: a temporary folder, removed)")
    ap.add_argument("--out", default=str(HERE / "results"), help="folder for emg_tracking.json")
    args = ap.parse_args()
    quick = args.quick or args.smoke
    shared = Path(args.shared).resolve()
    from physinv.datasets import default_trial_path
    from physinv.io.opensim.importer import clean_environment, opensim_available
    from physinv.problem import Problem

    stored = shared / STORED
    if quick and not (stored / "stats.json").is_file():
        sys.exit(f"stored MocoInverse EMG run not found: {stored} (use --shared)")
    if not quick and not opensim_available():
        sys.exit("OpenSim is not installed: run with --quick to use the stored MocoInverse EMG-tracking run")
    env = clean_environment()
    env["PYTHONPATH"] = str(HERE.parent)
    work = Path(args.work) if args.work else Path(tempfile.mkdtemp(prefix="physinv_emg_tracking_"))
    work.mkdir(parents=True, exist_ok=True)
    p = Problem.load(default_trial_path())
    emg_t, emg_names, emg = np.asarray(p.time), list(p.emg.channels), np.asarray(p.emg.data)
    mmap = {c: list(ms) for c, ms in p.emg.muscle_map.items() if ms}
    t_start = time.perf_counter()
    print(f"EMG tracking benchmark: weight {args.weight:g}, tracked {', '.join(TRACK)}; MocoInverse "
          f"{'STORED reference run (--quick)' if quick else 'run now'}; work folder {work}", flush=True)

    # ---- physinv: effort only, then tracking (the timed run)
    eff = physinv_run(work / "physinv_effort", [], env)
    trk = physinv_run(work / "physinv_tracking", ["--emg-weight", f"{args.weight:g}", "--emg-track", ",".join(TRACK),
                                                   "--emg-reference", "false"], env)
    print(f"physinv tracking run: {trk['outside']['wall_s']:.1f} s wall, {trk['outside']['cpu_s']:.1f} s CPU", flush=True)

    # ---- MocoInverse
    if quick:
        st = json.loads((stored / "stats.json").read_text())
        moco_dir = stored
        moco = {"source": f"stored reference run {STORED} (exampleMocoInverse: fixed scales 0.77/0.87/0.37, weight 50, "
                          "mesh 0.02 s; run on another occasion — time ratio indicative only)",
                "wall_s": st["timings_s"]["solve_total"] + st["timings_s"].get("model_process", 0.0),
                "wall_s_counts": "model processing + study solve inside the process (no interpreter start-up, no "
                                 "imports): less than a whole process, so the ratio is conservative",
                "cpu_s": st.get("cpu_time_process_s"), "iterations": st.get("iterations"), "status": st.get("status"),
                "objective_terms": st.get("objective_terms"), "scales": {"soleus": 0.77, "gastrocnemius": 0.87,
                                                                        "tibialis_anterior": 0.37}}
    else:
        moco_dir = work / "mocoinverse_emg"
        cmd = [PYTHON, HERE / "opensim_runners" / "run_mocoinverse.py", "--trial", "3dwalking", "--shared", shared,
               "--out", moco_dir, "--emg-weight", f"{args.weight:g}", "--emg-scales", args.moco_scales]
        r = run_child(cmd, log=moco_dir.with_suffix(".log"), env=clean_environment(), timeout_s=4 * 3600)
        if r.returncode != 0:
            raise SystemExit(f"MocoInverse failed (exit {r.returncode}); see {r.log}")
        st = json.loads((moco_dir / "stats.json").read_text())
        moco = {"source": f"run now: opensim_runners/run_mocoinverse.py --emg-scales {args.moco_scales}",
                "wall_s": r.wall_s, "wall_s_counts": "whole process, measured from outside", "cpu_s": r.cpu_s,
                "iterations": st.get("iterations"), "status": st.get("status"),
                "objective_terms": st.get("objective_terms"),
                "scales": st.get("emg_scales") if args.moco_scales == "fitted" else
                {"soleus": 0.77, "gastrocnemius": 0.87, "tibialis_anterior": 0.37}}
    moco_r = agreement(moco_dir, emg_t, emg_names, emg, {c: mmap[c] for c in TRACK}, "controls_excitations.csv",
                       prefix="/forceset/")

    # ---- agreement
    r_eff = agreement(work / "physinv_effort", emg_t, emg_names, emg, mmap)
    r_trk = agreement(work / "physinv_tracking", emg_t, emg_names, emg, mmap)
    scales = trk["summary"]["emg_tracking"]["scales"]
    muscles = {}
    for c, ms in mmap.items():
        for m in ms:
            muscles[m] = {"channel": c, "tracked": c in TRACK, "r_effort": r_eff[m], "r_tracking": r_trk[m],
                          "scale": scales.get(c) if c in TRACK else None}
            if c in TRACK:
                muscles[m]["r_mocoinverse_emg"] = moco_r.get(m)
    med = lambda xs: float(np.median([x for x in xs if x is not None]))  # noqa: E731
    tracked_med = med(v["r_tracking"] for v in muscles.values() if v["tracked"])
    un_eff = med(v["r_effort"] for v in muscles.values() if not v["tracked"])
    un_trk = med(v["r_tracking"] for v in muscles.values() if not v["tracked"])
    reserve = reserve_rel(work / "physinv_tracking")
    phys_s, moco_s = trk["outside"]["wall_s"], moco["wall_s"]
    speedup = moco_s / phys_s
    cpu_speedup = (moco["cpu_s"] / trk["outside"]["cpu_s"]) if moco.get("cpu_s") else None
    et = trk["summary"]["emg_tracking"]
    doc = {
        "muscles": muscles,
        "tracked_median_r": tracked_med,
        "untracked_median_r_effort": un_eff,
        "untracked_median_r_tracking": un_trk,
        "reserve_max_rel": reserve,
        "physinv_s": phys_s,
        "mocoinverse_emg_s": moco_s,
        "speedup_vs_mocoinverse_emg": speedup,
        "speedup_cpu_vs_mocoinverse_emg": cpu_speedup,
        "targets": {
            "tracked_median_r >= 0.90": tracked_med >= TARGETS["tracked_median_r"],
            "untracked median r drop <= 0.05": un_eff - un_trk <= TARGETS["untracked_drop_max"],
            "reserves <= 1 % of each dof's peak moment": reserve <= TARGETS["reserve_max_rel"],
            "speedup >= 50 (whole processes)": speedup >= TARGETS["speedup"],
        },
        "quick": quick,
        "mocoinverse_source": moco["source"],
        "mocoinverse": {**moco, "tracked_median_r": med(moco_r.values()), "r": moco_r},
        "physinv": {"cmd": trk["cmd"], "effort_cmd": eff["cmd"], "outside": trk["outside"],
                    "effort_outside": eff["outside"], "scales": scales, "status": trk["summary"]["status"],
                    "objective_terms": trk["summary"]["objective_terms"],
                    "effort_only_objective": eff["summary"]["objective"],
                    "timed_work": "whole process: interpreter start-up, imports, identification, Phase I and Phase II "
                                  "of both legs, result files; no effort-only reference solve (--emg-reference false)",
                    "tracking_rms": {r_["muscle"]: r_["rms"] for r_ in et["muscles"] if r_["tracked"]}},
        "weight": args.weight, "tracked_channels": list(TRACK),
        "command": "python benchmarks/emg_tracking.py " + " ".join(sys.argv[1:]),
        "machine": machine_info(), "versions": python_versions(), "git": git_state(),
        "loadavg_at_end": list(os.getloadavg()), "benchmark_wall_s": time.perf_counter() - t_start,
        "note": "The machine is a shared 2-core VM; absolute times are inflated by its load (loadavg in 'machine').",
    }
    out = write_json(Path(args.out) / "emg_tracking.json", doc)
    if not args.work:
        import shutil

        shutil.rmtree(work, ignore_errors=True)
    print(f"tracked median r {tracked_med:.3f} (MocoInverse {doc['mocoinverse']['tracked_median_r']:.3f}); untracked "
          f"median r {un_trk:.3f} vs effort-only {un_eff:.3f}; worst reserve {100 * reserve:.2f} % of peak moment; "
          f"physinv {phys_s:.1f} s vs MocoInverse {moco_s:.0f} s = {speedup:.0f}x"
          f" ({'stored MocoInverse run' if quick else 'same run'}); wrote {out}")
    for k, ok in doc["targets"].items():
        print(f"  {'met    ' if ok else 'NOT MET'}  {k}")


if __name__ == "__main__":
    main()
