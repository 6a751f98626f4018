"""Phase I and Phase II cost against trial length on the real 80-muscle walking trial.

    python benchmarks/long_trials.py [--out benchmarks/results/long_trials.json] [--no-whole]
    python benchmarks/long_trials.py --smoke --out /tmp/long.json   # two small sizes

The embedded default trial (``Problem.load(default_trial_path())``, 114 samples at 100 Hz, one gait
cycle) made longer in two ways: resampled to 200/400/1000 Hz (same motion, more samples) and
tiled to 2/5/10 cycles at 100 Hz (a multi-stride trial; the tiled copies join with a small jump).
Each size solves the right-leg block (40 muscles, 5 reserves) with the default settings and again
with ``precise=True``; identification is done once beforehand (it depends on the rate only) and
is not timed. Phase I time = build + compile + solve (windowed above ``WINDOWED_ABOVE`` samples),
Phase II time = build + IPOPT from the Phase I point and multipliers (as ``solve`` starts it; the
whole-trial comparison too); wall and CPU seconds of this process.
``--no-whole`` skips, for windowed sizes, the whole-trial Phase I solve that measures the
windows' error (it is the slow K^1.5 solve).

Growth exponents: least-squares slope of log(time) on log(samples) over all sizes of a series and
over both series together. No timing is asserted anywhere; the machine is shared (the load
average is recorded), so CPU times are the steadier figure.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
from benchmarks.common import git_state, machine_info, python_versions, write_json  # noqa: E402

from physinv.datasets import default_trial_path  # noqa: E402
from physinv.problem import EMG, Problem  # noqa: E402
from physinv.settings import Settings  # noqa: E402
from physinv.solver.phase1 import Phase1  # noqa: E402
from physinv.solver.phase2 import Phase2  # noqa: E402
from physinv.solver.prepare import PreparedBlock, prepare  # noqa: E402
from physinv.solver.windows import WINDOW_OVERLAP, WINDOW_SAMPLES, WINDOWED_ABOVE, solve_phase1, windowed  # noqa: E402


def tile_cycles(p: Problem, n: int) -> Problem:
    """``p`` repeated ``n`` times back to back on its own sample period (a multi-cycle trial)."""
    rows = np.tile(np.arange(p.n_samples), n)
    t = p.time[0] + np.arange(rows.size) * p.sample_period
    emg = None if p.emg is None else EMG(p.emg.channels, p.emg.data[rows], p.emg.muscle_map)
    return p.replace(time=t, moment_arms=p.moment_arms[rows], joint_moments=p.joint_moments[rows],
                     lmt=p.lmt[rows], vmt=p.vmt[rows], emg=emg, extras={k: v[rows] for k, v in p.extras.items()},
                     name=f"{p.name}x{n}")


def timed(f):
    w, c = time.perf_counter(), time.process_time()
    out = f()
    return out, time.perf_counter() - w, time.process_time() - c


def run_size(p: Problem, whole: bool) -> dict:
    base = Settings()
    block = prepare(p, base).blocks[0].block
    bp = block.problem
    out: dict = {"samples": bp.n_samples, "muscles": bp.n_muscles, "rate_hz": bp.sample_rate,
                 "windowed": windowed(PreparedBlock(block, base).transcription, "steady")}
    lin = PreparedBlock(block, base).identified()[0]
    for label, s in (("default", base), ("precise", base.replace(precise=True))):
        def phase1():
            fresh = PreparedBlock(block, s)  # programs built anew, timed
            tr, model = fresh.transcription, fresh.activation
            # as solve() builds it when Phase II follows (hot-start tolerances unless precise)
            return tr, model, solve_phase1(tr, lin, initial=s.initial, precise=s.precise, hot_start=True)

        (tr, model, ph1), w1, c1 = timed(phase1)
        ph2, w2, c2 = timed(lambda: Phase2(tr, model, scheme=s.scheme, initial=s.initial, precise=s.precise
                                           ).solve(ph1.a, ph1.u, ph1.c, multipliers=ph1.multipliers))
        out[label] = {"phase1_s": w1, "phase1_cpu_s": c1, "phase2_s": w2, "phase2_cpu_s": c2,
                      "phase1_iterations": ph1.report.iterations, "phase2_iterations": ph2.report.iterations,
                      "phase1_status": ph1.report.status, "phase2_status": ph2.report.status,
                      "phase1_objective": ph1.report.objective, "objective": ph2.report.objective,
                      "phase1_windows": ph1.report.details.get("windows", 1)}
    d, q = out["default"], out["precise"]
    out["rel_objective_diff_vs_precise"] = abs(d["objective"] - q["objective"]) / abs(q["objective"])
    if out["windowed"] and whole:
        fresh = PreparedBlock(block, base)
        tr, model = fresh.transcription, fresh.activation
        ph1w, w1, c1 = timed(lambda: Phase1(tr, lin, initial=base.initial).solve())
        ph2w = Phase2(tr, model, scheme=base.scheme, initial=base.initial).solve(ph1w.a, ph1w.u, ph1w.c,
                                                                                multipliers=ph1w.multipliers)
        out["whole_phase1"] = {
            "phase1_s": w1, "phase1_cpu_s": c1, "phase1_iterations": ph1w.report.iterations,
            "phase1_objective": ph1w.report.objective,
            "windowed_phase1_objective_excess": (d["phase1_objective"] - ph1w.report.objective) / ph1w.report.objective,
            "phase2_objective_from_whole_hot_start": ph2w.report.objective,
            "phase2_iterations_from_whole_hot_start": ph2w.report.iterations,
            "phase2_rel_objective_diff_windowed_vs_whole_start":
                abs(d["objective"] - ph2w.report.objective) / abs(ph2w.report.objective),
        }
    return out


def exponent(samples: list[int], times: list[float]) -> float:
    return float(np.polyfit(np.log(samples), np.log(times), 1)[0])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(REPO / "benchmarks" / "results" / "long_trials.json"))
    ap.add_argument("--no-whole", action="store_true", help="skip the whole-trial Phase I of windowed sizes")
    ap.add_argument("--smoke", action="store_true", help="two small sizes per series")
    args = ap.parse_args()
    machine = machine_info()  # the load average before the runs
    p0 = Problem.load(default_trial_path())
    rates, cycles = ([100.0, 200.0], [1, 2]) if args.smoke else ([100.0, 200.0, 400.0, 1000.0], [1, 2, 5, 10])
    series = {"resampled": [(f"{r:g} Hz", lambda r=r: p0 if r == 100.0 else p0.resample(r)) for r in rates],
              "multi_cycle": [(f"{n} cycles", lambda n=n: tile_cycles(p0, n)) for n in cycles[1:]]}
    runs = []
    for name, sizes in series.items():
        for label, make in sizes:
            r = run_size(make(), whole=not args.no_whole)
            r["series"], r["label"] = name, label
            runs.append(r)
            d = r["default"]
            print(f"{name:<12}{label:<10} K={r['samples']:>5}  PhI {d['phase1_s']:7.2f} s ({d['phase1_cpu_s']:6.2f} cpu, "
                  f"{d['phase1_windows']} win)  PhII {d['phase2_s']:7.2f} s ({d['phase2_cpu_s']:6.2f} cpu, "
                  f"{d['phase2_iterations']} it)  obj {d['objective']:.8g}  vs precise {r['rel_objective_diff_vs_precise']:.1e}"
                  + (f"  whole PhI {r['whole_phase1']['phase1_s']:.2f} s" if "whole_phase1" in r else ""), flush=True)
    # The single 1-cycle 100 Hz run opens both series.
    base = runs[0]
    per_series = {}
    for name in series:
        rs = [base] + [r for r in runs if r["series"] == name and r is not base]
        ks = [r["samples"] for r in rs]
        per_series[name] = {
            "samples": ks,
            **{f"exponent_{ph}": exponent(ks, [r["default"][f"{ph}_s"] for r in rs]) for ph in ("phase1", "phase2")},
            **{f"exponent_{ph}_cpu": exponent(ks, [r["default"][f"{ph}_cpu_s"] for r in rs]) for ph in ("phase1", "phase2")},
            **{f"ratio_{ph}_longest": rs[-1]["default"][f"{ph}_cpu_s"] / base["default"][f"{ph}_cpu_s"]
               for ph in ("phase1", "phase2")},
            "samples_ratio_longest": ks[-1] / ks[0],
        }
    ks = [r["samples"] for r in runs]
    out = {
        "command": "python benchmarks/long_trials.py" + (" --smoke" if args.smoke else "") + (" --no-whole" if args.no_whole else ""),
        "trial": "embedded default (physinv/datasets/walking3d.npz), right-leg block",
        "samples": ks,
        "series": [r["series"] for r in runs],
        "phase1_s": [r["default"]["phase1_s"] for r in runs],
        "phase2_s": [r["default"]["phase2_s"] for r in runs],
        "phase1_cpu_s": [r["default"]["phase1_cpu_s"] for r in runs],
        "phase2_cpu_s": [r["default"]["phase2_cpu_s"] for r in runs],
        "exponent_phase1": exponent(ks, [r["default"]["phase1_s"] for r in runs]),
        "exponent_phase2": exponent(ks, [r["default"]["phase2_s"] for r in runs]),
        "exponent_phase1_cpu": exponent(ks, [r["default"]["phase1_cpu_s"] for r in runs]),
        "exponent_phase2_cpu": exponent(ks, [r["default"]["phase2_cpu_s"] for r in runs]),
        "max_rel_objective_diff_vs_precise": max(r["rel_objective_diff_vs_precise"] for r in runs),
        "per_series": per_series,
        "windows": {"window_samples": WINDOW_SAMPLES, "overlap": WINDOW_OVERLAP, "windowed_above": WINDOWED_ABOVE},
        "runs": runs,
        "machine": machine, "versions": python_versions(), "git": git_state(),
        "loadavg_at_end": list(os.getloadavg()),
        "notes": "wall and CPU seconds of this process; the machine is shared with other jobs (loadavg_at_start)",
    }
    print(f"exponents (wall): Phase I {out['exponent_phase1']:.2f}, Phase II {out['exponent_phase2']:.2f}; "
          f"(CPU): {out['exponent_phase1_cpu']:.2f}, {out['exponent_phase2_cpu']:.2f}; "
          f"max rel objective diff vs precise {out['max_rel_objective_diff_vs_precise']:.1e}")
    print(f"wrote {write_json(args.out, out)}")


if __name__ == "__main__":
    main()
