"""The muscle-model ladder, every rung side by side in one run → benchmarks/results/model_ladder.json.

    python benchmarks/model_ladder.py [--shared ../shared] [--repeat 3] [--out benchmarks/results/model_ladder.json]
    python benchmarks/model_ladder.py --trials moco3dwalking --repeat 1 --no-scaling     # a quick look

Which muscle physiology does an inverse study need, and what does it cost? Every rung of
``physinv.muscle_model`` (``--muscle-model``), synergies (``--synergies``) and look-up tables
(``--path-tables``) solved by the same prepare → Phase I → Phase II path, on

* ``moco3dwalking``: the 3-D walking trial with the most muscles (80, 40 per leg: Rajagopal 2015),
  the whole ``coordinates.sto`` at 100 Hz;
* ``hamner_running``: one right gait cycle of the running IK file (``--cycle right --lowpass 6
  --residuals auto --actuators Actuators_CMC.xml``, 92 muscles: Gait2392's 43 per leg + 6 trunk),
  the fast motion (the source used a vertical jump).

Each trial is imported three times (paths as the model has them; tables at 5° and 10°) with
passive fiber forces kept (the source's H1, H2 and H3 all have F_PE). The rungs, all with physinv's
default objective (Σa²) and settings otherwise: ``h1`` (all tendons compliant), ``mixed`` (H1 where
l_TS > l_opt, H2 elsewhere), ``h2``, ``h3``, ``np``, ``mtg`` (torque generators fitted per trial to
its muscles at full activation), ``synergies_N`` (H2 with a = W·s, W from NMF of H2's activations,
N = 2…6), ``tables_5deg`` / ``tables_10deg`` (H1 on the tabulated paths). Errors are against H1 on
the same trial (the source's definition): per muscle the RMS over time of the difference of u, a
and F (F divided by H1's peak force), then the mean over muscles; long tendons: l_TS > l_opt
(``physinv.muscle_model.long_tendons``). The torque RMSE is the RMS over time and the muscle-driven
rotational dofs of τ − Σ r F (what the reserves carry). MTG: the RMS over time of each generator's
activation against H1's force-weighted mean activation of its dof direction's muscles,
ā = Σ a F0 |r| / Σ F0 |r| (the source's Table 5).

Timing: each rung is prepared and its blocks solved one after the other in this process
(``prepare`` + ``solve_block``, parallel off), wall and CPU, ``--repeat`` rounds interleaved (the
rung order rotates), medians; a warm-up solve first (imports, identification cache). Per leg: the
blocks of that leg's muscles. Scaling: the right leg's 8, 16 and 40 muscles (and all 80) of the
walking trial with h1, h2, h3 and np. The machine's load average is recorded at every rung (the
shared 2-core machine is loaded by other jobs: compare ratios, not absolute times). The time
conclusions use this process's CPU time (``time.process_time``: the solves run in-process with
parallel off), which a loaded machine inflates far less than the wall time.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
import traceback
import warnings
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
from benchmarks.common import DEFAULT_SHARED, git_state, machine_info, write_json  # noqa: E402

DATA = "data/opensim"
TRIALS: dict[str, dict[str, Any]] = {
    "moco3dwalking": dict(kind="walking", model="moco3dwalking/subject_walk_scaled.osim",
                          coordinates="moco3dwalking/coordinates.sto", external_loads="moco3dwalking/grf_walk.xml",
                          options={}),
    "hamner_running": dict(kind="running", model="hamner_running/subject02_RRA_Adjusted.osim",
                           coordinates="hamner_running/subject02_running_ik.mot",
                           external_loads="hamner_running/External_Loads.xml",
                           options=dict(cycle="right", lowpass=6.0, residuals="auto",
                                        actuator_file="hamner_running/Actuators_CMC.xml")),
}
SYNERGIES = (2, 3, 4, 5, 6)
RUNGS: dict[str, dict[str, Any]] = {
    "h1": dict(muscle_model="h1"), "mixed": dict(muscle_model="mixed"), "h2": dict(muscle_model="h2"),
    "h3": dict(muscle_model="h3"), "np": dict(muscle_model="np"), "mtg": dict(muscle_model="mtg"),
    **{f"synergies_{n}": dict(muscle_model="h2", synergies=n) for n in SYNERGIES},
    "tables_5deg": dict(muscle_model="h1", tables=5), "tables_10deg": dict(muscle_model="h1", tables=10),
}
SCALING_RUNGS = ("h1", "h2", "h3", "np")
#: the right leg's muscles of the scaling runs (Rajagopal names): the source's simplified 8 (gluteus
#: maximus, iliopsoas, hamstrings, rectus femoris, vasti, gastrocnemius, soleus, tibialis anterior), 16
SCALING_SETS = {8: ["glmax2_r", "iliacus_r", "semimem_r", "recfem_r", "vaslat_r", "gasmed_r", "soleus_r", "tibant_r"]}
SCALING_SETS[16] = SCALING_SETS[8] + ["glmed2_r", "psoas_r", "bflh_r", "bfsh_r", "vasmed_r", "gaslat_r", "addlong_r",
                                      "tibpost_r"]

# ---------------------------------------------------------------- the source's figures
SOURCE: dict[str, Any] = {
    "document": "the muscle-modelling comparison: alternatives for forward dynamics of captured gait and a vertical jump "
                "(43 Gait2392 muscles per leg; shared/docs/SEEDS_001_000_004.md, section 001)",
    "table1": {"gait": {"h2": {"e_u": .069, "e_a": .051, "e_F": .269, "e_F_long": .328, "e_F_short": .147},
                        "h3": {"e_u": .089, "e_a": .070, "e_F": .341, "e_F_long": .416, "e_F_short": .186},
                        "np": {"e_u": None, "e_a": None, "e_F": .333, "e_F_long": .404, "e_F_short": .187}},
               "jump": {"h2": {"e_u": .049, "e_a": .031, "e_F": .189, "e_F_long": .238, "e_F_short": .089},
                        "h3": {"e_u": .076, "e_a": .061, "e_F": .240, "e_F_long": .282, "e_F_short": .152},
                        "np": {"e_u": None, "e_a": None, "e_F": .223, "e_F_long": .255, "e_F_short": .156}},
               "long_tendons": 29, "short_tendons": 14},
    "per_muscle_e_F": {"gait": {"gluteus medius (middle)": [.095, .159, .166], "rectus femoris": [.096, .146, .141],
                                "tensor fasciae latae": [2.347, 2.396, 1.315], "piriformis": [2.872, 3.974, 4.522],
                                "medial gastrocnemius": [.890, .784, .731]},
                       "jump": {"gluteus medius (middle)": [.056, .119, .125], "rectus femoris": [.030, .142, .140],
                                "flexor digitorum longus": [2.398, 1.742, 1.358],
                                "flexor hallucis longus": [1.325, 1.116, .926],
                                "biceps femoris long head": [1.053, 1.011, .939]},
                       "columns": ["h2", "h3", "np"]},
    "run_time_s": {"gait": {"86": [1.077, .256, .240, .237], "43": [.453, .120, .113, .108],
                            "16": [.151, .040, .038, .036], "8": [.072, .026, .025, .023], "skeleton": .01},
                   "jump": {"86": [1.831, .518, .471, .451], "43": [.750, .239, .218, .217],
                            "16": [.253, .080, .075, .070], "8": [.131, .053, .050, .047], "skeleton": .02},
                   "columns": ["h1", "h2", "h3", "np"],
                   "what": "forward dynamics of one trial (gait 1.23 s, jump 1.90 s), one thread, i7-6700K, C++/Eigen: "
                           "per 10 ms step a force-sharing QP min Σ(F/Fmax)² s.t. Jᵀ F = Q, F bounds from the muscle "
                           "model, then implicit trapezoidal integration"},
    "mtg": {"mean_activation_error": {"gait": .0516, "jump": .0346},
            "examples": {"knee extension": [.0477, .0783], "plantarflexion": [.0270, .0429]},
            "run_time": "that of the skeleton alone (0.01 / 0.02 s)"},
    "synergies": {"n": list(SYNERGIES), "gait_activation_error": [.0886, .0919, .0819, .0832, .0663],
                  "gait_e_F": [.4907, .5637, .9299, 1.2619, .8146],
                  "gait_torque_rmse_Nm": [5.38, 4.29, 2.88, 1.68, 1.60], "jump_torque_rmse_Nm": [4.30, None, None, None, 1.02],
                  "gait_time_s": [.0907, None, None, None, .0981], "gait_time_without_s": .113,
                  "jump_time_s": [.1758, None, None, None, .2016], "jump_time_without_s": .218},
    "tables": {"h1_e_F": {"5deg": {"gait": 4.55e-3, "jump": 7.95e-3}, "10deg": {"gait": 6.21e-3, "jump": 15.70e-3}},
               "size_MB_gait": {"5deg": 32.5, "10deg": 1.49},
               "gait_time_s_5deg": {"h1": .346, "h2": .049, "h3": .045, "np": .040},
               "savings": "~60 % (H2/H3/NP) and 16-24 % (H1) of the run time"},
    "conclusions": ["H2 is the best compromise, above all for short-tendon muscles (H1 for long tendons, H2 for short "
                    "can be mixed)", "H3 is no better than NP", "run time grows faster than linearly with the muscles",
                    "MTGs are cheap with ~5 % / 3.5 % activation error",
                    "synergies are not recommended (<= 20 % faster, less accurate)",
                    "tables save ~60 % (H2/H3/NP) and 16-24 % (H1)"],
}
#: the source's per-muscle rows -> the models' names
SOURCE_MUSCLES = {
    "moco3dwalking": {"gluteus medius (middle)": "glmed2_r", "rectus femoris": "recfem_r", "tensor fasciae latae": "tfl_r",
                      "piriformis": "piri_r", "medial gastrocnemius": "gasmed_r", "flexor digitorum longus": "fdl_r",
                      "flexor hallucis longus": "fhl_r", "biceps femoris long head": "bflh_r"},
    "hamner_running": {"gluteus medius (middle)": "glut_med2_r", "rectus femoris": "rect_fem_r", "tensor fasciae latae": "tfl_r",
                       "piriformis": "peri_r", "medial gastrocnemius": "med_gas_r", "flexor digitorum longus": "flex_dig_r",
                       "flexor hallucis longus": "flex_hal_r", "biceps femoris long head": "bifemlh_r"},
}


def load() -> list[float]:
    return [round(x, 2) for x in os.getloadavg()]


# ---------------------------------------------------------------- import and solve
def import_bundles(shared: Path, trial: str, tables: tuple[int | None, ...]) -> dict[Any, dict]:
    """{tables step or None: importer bundle} of one trial (passive fiber forces kept)."""
    from physinv.io.opensim import import_trial

    spec = TRIALS[trial]
    d = shared / DATA
    opts = {k: (str(d / v) if k == "actuator_file" else v) for k, v in spec["options"].items()}
    out = {}
    for step in tables:
        tic = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            b = import_trial(d / spec["model"], d / spec["coordinates"], external_loads=d / spec["external_loads"],
                             passive_fiber_forces=True, path_tables=step, **opts)
        prov = json.loads(str(b["provenance"]))
        b["_import_s"] = time.perf_counter() - tic
        b["_timings"] = prov.get("timings_s", {})
        b["_tables"] = prov.get("settings", {}).get("muscle_paths", {}).get("tables")
        out[step] = b
        print(f"{trial}: imported (tables {step}) in {b['_import_s']:.1f} s", flush=True)
    return out


def problem_of(bundle: dict, name: str) -> Any:
    from physinv.problem import Problem

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return Problem.from_arrays({k: v for k, v in bundle.items() if not k.startswith("_")}, name=name)


def run_rung(problem: Any, settings_kw: dict[str, Any], synergy_weights: dict[str, np.ndarray] | None = None
             ) -> dict[str, Any]:
    """prepare + each block's solve_block (timed) + merge: {"result", "blocks", "prepare_s", "total_s", ...}."""
    from physinv.settings import Settings
    from physinv.solver.pipeline import merge, solve_block
    from physinv.solver.prepare import prepare

    kw = {k: v for k, v in settings_kw.items() if k != "tables"}
    st = Settings(parallel=False, **kw)
    w0, c0, l0 = time.perf_counter(), time.process_time(), load()
    prep = prepare(problem, st)
    prep_s, prep_cpu = time.perf_counter() - w0, time.process_time() - c0
    outs, blocks = [], []
    for blk in prep.blocks:
        if synergy_weights is not None:
            blk = replace(blk, synergy_weights=synergy_weights[blk.label], _cache={})
        bw, bc = time.perf_counter(), time.process_time()
        o = solve_block(blk)
        wall, cpu = time.perf_counter() - bw, time.process_time() - bc
        ph = {k.value: v for k, v in o.result.phases.items()}
        p1 = ph.get("phase1")
        t1 = (p1.wall_s + p1.build_s + float(p1.details.get("identification_s", 0.0))
              + float((p1.details.get("tendon_identification") or {}).get("wall_s", 0.0))) if p1 else 0.0
        p2 = ph.get("phase2")
        blocks.append(dict(label=blk.label, muscles=list(blk.problem.muscle_names), status=o.result.status,
                           phase1_s=t1, phase2_s=(p2.wall_s + p2.build_s) if p2 else 0.0, block_s=wall, block_cpu_s=cpu,
                           phase1_iterations=p1.iterations if p1 else None, phase2_iterations=p2.iterations if p2 else None))
        outs.append(o)
    res = merge(prep.problem, [b.block for b in prep.blocks], outs, prep.actuator_only, st)
    total, cpu = time.perf_counter() - w0, time.process_time() - c0
    return dict(result=res, problem=prep.problem, blocks=blocks, prepare_s=prep_s, prepare_cpu_s=prep_cpu, total_s=total,
                total_cpu_s=cpu, status=res.status, load=[l0, load()], choice=prep.muscle_model.to_dict(),
                compliant=list(prep.tendons.compliant) if prep.tendons else [])


# ---------------------------------------------------------------- metrics
def rms(x: np.ndarray, axis: int = 0) -> np.ndarray:
    return np.sqrt(np.mean(np.square(x), axis=axis))


def muscle_errors(ref: Any, res: Any, long: np.ndarray, activations: bool) -> dict[str, Any]:
    """Per muscle and mean e_u, e_a, e_F against the reference (H1) result, long/short split."""
    names = list(ref.muscle_names)
    idx = [list(res.muscle_names).index(m) for m in names]
    peak = np.max(np.abs(ref.force), axis=0)
    eF = rms(res.force[:, idx] - ref.force, 0) / np.where(peak > 0, peak, np.nan)
    eu = rms(res.excitation[:, idx] - ref.excitation, 0) if activations else None
    ea = rms(res.activation[:, idx] - ref.activation, 0) if activations else None
    mean = lambda x, m=slice(None): None if x is None else float(np.nanmean(x[m]))  # noqa: E731
    per = {m: {"e_F": float(eF[j]), "long": bool(long[j]), "peak_force_h1_N": float(peak[j]),
               **({"e_u": float(eu[j]), "e_a": float(ea[j])} if activations else {})} for j, m in enumerate(names)}
    legs = {side: [j for j, m in enumerate(names) if m.endswith(f"_{side}")] for side in ("r", "l")}
    return dict(e_u=mean(eu), e_a=mean(ea), e_F=mean(eF), e_F_long=mean(eF, long), e_F_short=mean(eF, ~long),
                e_F_median=float(np.nanmedian(eF)),
                e_F_per_leg={s: mean(eF, np.array(v)) for s, v in legs.items() if v},
                e_a_per_leg={s: mean(ea, np.array(v)) for s, v in legs.items() if v} if activations else None,
                per_muscle=per)


def torque_rmse(res: Any, problem: Any) -> float:
    """RMS over time and the muscle-driven rotational dofs of τ − Σ r F (N·m): the reserves' share."""
    R = np.asarray(problem.moment_arms)
    driven = [n for n in range(problem.n_dofs) if problem.dof_types[n] == "rotational" and np.abs(R[:, n, :]).max() > 1e-6]
    names = [problem.dof_names[n] for n in driven]
    cols = [list(res.dof_names).index(d) for d in names]
    return float(rms((res.joint_moments - res.muscle_moments)[:, cols].ravel()))


def mtg_activation_errors(h1: Any, h1_problem: Any, mtg: Any) -> dict[str, Any]:
    """Per generator the RMS over time of a_mtg − ā_H1, ā = Σ a F0 |r| / Σ F0 |r| over the muscles
    pulling its dof that way (the source's Table 5), and the mean."""
    R = np.asarray(h1_problem.moment_arms)
    F0 = np.asarray(h1_problem.muscles.max_isometric_force)
    names = list(h1_problem.muscle_names)
    idx = [list(h1.muscle_names).index(m) for m in names]
    a1 = h1.activation[:, idx]
    out = {}
    for g, name in enumerate(mtg.muscle_names):
        if not name.startswith("mtg_"):
            continue
        dof, side = name[4:].rsplit("_", 1)
        n = list(h1_problem.dof_names).index(dof)
        r = R[:, n, :] * (1.0 if side == "pos" else -1.0)
        w = np.maximum(r, 0.0) * F0[None, :]
        abar = np.sum(a1 * w, axis=1) / np.maximum(np.sum(w, axis=1), 1e-12)
        out[name] = {"error": float(rms(mtg.activation[:, g] - abar)), "dof": dof, "direction": side,
                     "mean_activation_h1": float(abar.mean()), "mean_activation_mtg": float(mtg.activation[:, g].mean())}
    return dict(mean=float(np.mean([v["error"] for v in out.values()])), per_generator=out)


def per_leg_s(blocks: list[dict], key: str = "block_s") -> dict[str, float]:
    """{"r", "l"}: the summed block time ``key`` (wall ``block_s`` or CPU ``block_cpu_s``) of the
    blocks whose muscles end with _r / _l."""
    out: dict[str, float] = {}
    for b in blocks:
        sides = {m.rsplit("_", 1)[-1] for m in b["muscles"]}
        if len(sides) == 1 and next(iter(sides)) in ("r", "l"):
            s = next(iter(sides))
            out[s] = out.get(s, 0.0) + b[key]
    return out


def timing(runs: list[dict]) -> dict[str, Any]:
    """Medians over the repeated runs of one rung: prepare, Phase I, Phase II, total (wall, CPU), per leg."""
    med = lambda xs: float(statistics.median(xs))  # noqa: E731
    legs = [per_leg_s(r["blocks"]) for r in runs]
    legs_cpu = [per_leg_s(r["blocks"], "block_cpu_s") for r in runs]
    return dict(prepare_s=med([r["prepare_s"] for r in runs]),
                phase1_s=med([sum(b["phase1_s"] for b in r["blocks"]) for r in runs]),
                phase2_s=med([sum(b["phase2_s"] for b in r["blocks"]) for r in runs]),
                time_s=med([r["total_s"] for r in runs]), cpu_s=med([r["total_cpu_s"] for r in runs]),
                per_leg_s={s: med([lg[s] for lg in legs if s in lg]) for s in ("r", "l") if any(s in lg for lg in legs)},
                per_leg_cpu_s={s: med([lg[s] for lg in legs_cpu if s in lg]) for s in ("r", "l")
                               if any(s in lg for lg in legs_cpu)},
                repeats=len(runs), time_s_all=[round(r["total_s"], 3) for r in runs],
                load=[r["load"] for r in runs],
                iterations=[{b["label"]: [b["phase1_iterations"], b["phase2_iterations"]] for b in runs[0]["blocks"]}][0])


# ---------------------------------------------------------------- the study
def study_trial(trial: str, bundles: dict, repeat: int) -> dict[str, Any]:
    from physinv.muscle_model import long_tendons
    from physinv.solver.synergies import nmf

    problems = {k: problem_of(b, trial) for k, b in bundles.items()}
    base = problems[None]
    run_rung(base, RUNGS["h2"])  # warm-up: imports, identification cache
    runs: dict[str, list[dict]] = {r: [] for r in RUNGS}
    weights: dict[int, dict[str, np.ndarray]] = {}
    nmf_s: dict[int, float] = {}
    vaf: dict[int, dict[str, float]] = {}
    order = list(RUNGS)
    for rep in range(repeat):
        rot = order[rep % len(order):] + order[:rep % len(order)]
        # H2 first in every round: the synergies' weights come from its activations
        rot.remove("h2")
        rot.insert(0, "h2")
        for rung in rot:
            kw = RUNGS[rung]
            prob = problems[kw.get("tables")]
            W = None
            if "synergies" in kw:
                n = kw["synergies"]
                if n not in weights:
                    h2 = runs["h2"][0]
                    t0 = time.perf_counter()
                    weights[n], vaf[n] = {}, {}
                    for b in h2["blocks"]:
                        cols = [list(h2["result"].muscle_names).index(m) for m in b["muscles"]]
                        fit = nmf(h2["result"].activation[:, cols], n)
                        weights[n][b["label"]], vaf[n][b["label"]] = fit.W, fit.vaf
                    nmf_s[n] = time.perf_counter() - t0
                W = weights[n]
            r = run_rung(prob, kw, W)
            runs[rung].append(r if rep == 0 else {k: v for k, v in r.items() if k not in ("result", "problem")})
            print(f"{trial} round {rep + 1}/{repeat}: {rung:<13} {r['status']:<10} {r['total_s']:6.2f} s wall "
                  f"{r['total_cpu_s']:6.2f} s CPU (load {r['load'][0][0]})", flush=True)
    ref = runs["h1"][0]
    long = long_tendons(ref["problem"])
    out: dict[str, Any] = {"muscles": int(ref["problem"].n_muscles), "samples": int(base.n_samples),
                           "duration_s": float(base.time[-1] - base.time[0]), "sample_rate_hz": float(base.sample_rate),
                           "long_tendons": int(long.sum()), "short_tendons": int((~long).sum()),
                           "long_rule": "tendon slack length > optimal fiber length",
                           "compliant_h1": len(ref["compliant"]), "rungs": {}}
    for rung, rs in runs.items():
        first = rs[0]
        row: dict[str, Any] = {"status": first["status"], **timing(rs), "muscle_model": first["choice"]}
        row["time_s_per_leg_mean"] = float(np.mean(list(row["per_leg_s"].values()))) if row["per_leg_s"] else None
        row["cpu_s_per_leg_mean"] = float(np.mean(list(row["per_leg_cpu_s"].values()))) if row["per_leg_cpu_s"] else None
        row["torque_rmse_Nm"] = torque_rmse(first["result"], base)
        if first["status"] != "optimal":
            row["note"] = "not optimal: errors not computed"
        elif rung == "mtg":
            row["mtg_activation_error"] = mtg_activation_errors(ref["result"], ref["problem"], first["result"])
            row["generators"] = first["choice"].get("torque_generators")
            row["fit_s"] = row["prepare_s"]
            row.update(e_u=None, e_a=None, e_F=None, e_F_long=None, e_F_short=None)
        else:
            row.update(muscle_errors(ref["result"], first["result"], long, activations=rung != "np"))
        if rung.startswith("synergies_"):
            n = RUNGS[rung]["synergies"]
            row.update(synergies=n, vaf=vaf[n], nmf_s=nmf_s[n], base="h2")
        if rung.startswith("tables_"):
            step = RUNGS[rung]["tables"]
            row.update(table=bundles[step]["_tables"], import_s=bundles[step]["_import_s"],
                       import_timings_s=bundles[step]["_timings"])
        if first["choice"].get("compliant_kept"):
            row["compliant_kept"] = first["choice"]["compliant_kept"]
        out["rungs"][rung] = row
    out["import_s"] = {str(k): b["_import_s"] for k, b in bundles.items()}
    out["import_timings_s"] = {str(k): b["_timings"] for k, b in bundles.items()}
    names = SOURCE_MUSCLES.get(trial, {})
    out["source_muscles"] = {src: {"muscle": m, **{rg: out["rungs"][rg].get("per_muscle", {}).get(m, {}).get("e_F")
                                                   for rg in ("h2", "h3", "np")}}
                             for src, m in names.items() if m in ref["result"].muscle_names}
    return out


def scaling(bundle: dict, repeat: int) -> dict[str, Any]:
    """Wall time (median of ``repeat``, interleaved) of h1, h2, h3, np on the walking trial's right-leg
    subsets of 8, 16 and 40 muscles and all 80."""
    base = problem_of(bundle, "moco3dwalking")
    right = [m for m in base.muscle_names if m.endswith("_r")]
    sets = {**{str(k): v for k, v in SCALING_SETS.items()}, str(len(right)): right, str(base.n_muscles): list(base.muscle_names)}
    probs = {k: base.subset(muscles=[base.muscle_names.index(m) for m in v]) if len(v) < base.n_muscles else base
             for k, v in sets.items()}
    runs: dict[str, dict[str, list[dict]]] = {r: {k: [] for k in sets} for r in SCALING_RUNGS}
    for rep in range(repeat):
        for k, p in probs.items():
            for rung in SCALING_RUNGS:
                r = run_rung(p, RUNGS[rung])
                runs[rung][k].append(r)
                print(f"scaling round {rep + 1}/{repeat}: {k:>3} muscles {rung:<3} {r['status']:<10} "
                      f"{sum(b['block_s'] for b in r['blocks']):6.2f} s blocks (load {r['load'][0][0]})", flush=True)
    med = lambda xs: float(statistics.median(xs))  # noqa: E731
    out: dict[str, Any] = {}
    for rung, by in runs.items():
        out[rung] = {k: med([r["prepare_s"] + sum(b["block_s"] for b in r["blocks"] if b["muscles"]) for r in rs])
                     for k, rs in by.items()}
        out[rung + "_cpu"] = {k: med([r["prepare_cpu_s"] + sum(b["block_cpu_s"] for b in r["blocks"] if b["muscles"])
                                      for r in rs]) for k, rs in by.items()}
        out[rung + "_status"] = {k: rs[0]["status"] for k, rs in by.items()}
    out["what"] = ("median wall s (RUNG) and CPU s (RUNG_cpu) of prepare + the muscle blocks' solve (Phase I + II), "
                   "right-leg subsets (8, 16: "
                   f"{SCALING_SETS[16]}; 40: the right leg; 80: both legs), the other dofs' moments on their actuators")
    return out


# ---------------------------------------------------------------- conclusions
def _r(x: float | None, d: int = 3) -> str:
    return "–" if x is None else f"{x:.{d}f}"


def _iterations(row: dict[str, Any]) -> tuple[int, int]:
    """(Phase I, Phase II) iterations summed over a rung's blocks (first round)."""
    its = list(row.get("iterations", {}).values())
    return sum(i[0] or 0 for i in its), sum(i[1] or 0 for i in its)


def _conclusion(parts: list[str], ok: list[bool], rule: str, reason: str) -> dict[str, Any]:
    """One conclusion's entry: reproduced when at least one case was checked and every checked case
    (``ok``) reproduces it; the why lists the cases' figures (``parts``), then ``reason`` where not."""
    reproduced = bool(ok) and all(ok)
    why = "; ".join(parts)
    if not reproduced:
        why += (". " if why else "") + reason
    return {"reproduced": reproduced, "why": why, "rule": rule}


def conclusions(study: dict[str, Any]) -> dict[str, Any]:
    """One entry per conclusion of the source: reproduced or not, and why (from the measured numbers)."""
    out: dict[str, Any] = {}
    T = study["trials"]
    rows = {t: T[t]["rungs"] for t in T}

    def eF(t: str, r: str, k: str = "e_F") -> float | None:
        return rows[t][r].get(k)

    parts, ok = [], []
    for t in rows:
        h2, h3, nn = eF(t, "h2"), eF(t, "h3"), eF(t, "np")
        if None in (h2, h3, nn):
            continue
        good = h2 < h3 and h2 < nn and abs(h3 - nn) <= 0.25 * max(h3, nn)
        ok.append(good)
        parts.append(f"{t}: e_F H2 {_r(h2)}, H3 {_r(h3)}, NP {_r(nn)}; e_a H2 {_r(eF(t, 'h2', 'e_a'))}, "
                     f"H3 {_r(eF(t, 'h3', 'e_a'))}")
    out["h2_lt_h3_approx_np"] = _conclusion(
        parts, ok, "e_F(H2) < e_F(H3), e_F(H2) < e_F(NP), |e_F(H3) - e_F(NP)| <= 25 %",
        ("In the inverse every rung meets the same measured joint moments at every sample, so the force sharing "
                "is decided by the cost (Σa²) and each rung's force bounds; without activation dynamics (H3) the "
                "activations follow the moments sample by sample while H1/H2 spread them over the activation time "
                "constants, and NP, with F0 as its only bound, shares the moment by Σ(F/F0)² alone."))
    parts, ok = [], []
    for t in rows:
        for r in ("h2", "h3", "np"):
            lo, sh = eF(t, r, "e_F_long"), eF(t, r, "e_F_short")
            if lo is None or sh is None:
                continue
            ok.append(lo > sh)
            parts.append(f"{t} {r}: long {_r(lo)} vs short {_r(sh)}")
    out["long_tendon_errors_gt_short"] = _conclusion(
        parts, ok, "e_F_long > e_F_short for H2, H3 and NP",
        "Where not: physinv's H1 differs from the rigid rungs in the tendon only (the "
        "same measured kinematics and moments); a long compliant tendon lets the fiber work at another length and "
        "speed, but the inverse redistributes the same moments among the muscles, so the error follows how much "
        "load a muscle takes in the sharing rather than its tendon alone.")
    parts, ok = [], []
    for t, kind in (("moco3dwalking", "gait"), ("hamner_running", "jump")):
        if t not in rows or "mtg_activation_error" not in rows[t]["mtg"]:
            continue
        e = rows[t]["mtg"]["mtg_activation_error"]["mean"]
        src = SOURCE["mtg"]["mean_activation_error"][kind]
        ok.append(0.5 * src <= e <= 2.0 * src)
        m = rows[t]["mtg"]
        parts.append(f"{t}: mean MTG activation error {e:.4f} vs the source's {src:.4f} ({kind}); MTG solve "
                     f"{m['time_s'] - m['prepare_s']:.2f} s wall after a {m['prepare_s']:.2f} s fit (CPU {m['cpu_s']:.2f} s "
                     f"in all), H2 {rows[t]['h2']['time_s']:.2f} s wall, {rows[t]['h2']['cpu_s']:.2f} s CPU")
    out["mtg_activation_error_about_5_percent"] = _conclusion(
        parts, ok, "within a factor 2 of the source's mean",
        ("The generators are fitted to the muscles' capacity at each sample's angles and speeds, and each "
                "dof direction's generator then carries that direction's whole net moment alone; H1's muscles "
                "co-contract and share moments across joints (biarticular muscles), which the force-weighted mean "
                "activation of one direction does not capture, so the two activations differ where co-contraction "
                "or coupling matter."))
    parts, ok = [], []
    for t in rows:
        syn = [rows[t][f"synergies_{n}"] for n in SYNERGIES]
        if any(s.get("e_a") is None for s in syn):
            continue
        rm = [s["torque_rmse_Nm"] for s in syn]
        ea = [s["e_a"] for s in syn]
        tt = [s["cpu_s"] for s in syn]
        h2t = rows[t]["h2"]["cpu_s"]
        its = [_iterations(s) for s in syn]
        acc = rm[-1] < rm[0] and ea[-1] <= ea[0]
        faster = max(tt) < h2t
        ok.append(acc and faster and min(tt) >= 0.8 * h2t)
        parts.append(f"{t}: torque RMSE {', '.join(f'{x:.2f}' for x in rm)} N·m and e_a {', '.join(f'{x:.3f}' for x in ea)} "
                     f"for {SYNERGIES[0]}…{SYNERGIES[-1]} synergies; CPU {', '.join(f'{x:.2f}' for x in tt)} s vs H2 "
                     f"{h2t:.2f} s; Clarabel / IPOPT iterations summed over the blocks "
                     f"{', '.join(f'{a}/{b}' for a, b in its)} vs H2 {'/'.join(map(str, _iterations(rows[t]['h2'])))}")
    out["synergies_accuracy_time_trade"] = _conclusion(
        parts, ok, "torque RMSE and e_a at 6 synergies below 2's and every synergy solve 0-20 % less CPU than H2",
        ("The accuracy side is the source's (fewer synergies, a larger torque RMSE: the reserves carry what "
                "W·s cannot). The time side is not: a = W·s removes no work from physinv's programs (the dynamics "
                "and the equilibrium stay per muscle, the synergy constraint adds K·G variables and K·J equality "
                "rows), and the tied activations make both programs harder (more iterations above), so a synergy "
                "solve costs several times H2's; the source's forward simulation saved the per-muscle excitation "
                "optimisation instead"))
    parts, ok = [], []
    for t in rows:
        for step in (5, 10):
            r = rows[t][f"tables_{step}deg"]
            if r.get("e_F") is None:
                continue
            saved = 1 - r["cpu_s"] / rows[t]["h1"]["cpu_s"]
            ok.append(saved >= 0.16)
            imp = T[t].get("import_s", {})
            parts.append(f"{t} {step}°: e_F {r['e_F']:.4f} vs H1, solve CPU {r['cpu_s']:.2f} s vs {rows[t]['h1']['cpu_s']:.2f} s "
                         f"({100 * saved:+.0f} % saved; wall {r['time_s']:.2f} vs {rows[t]['h1']['time_s']:.2f} s), "
                         f"iterations {'/'.join(map(str, _iterations(r)))} vs H1 {'/'.join(map(str, _iterations(rows[t]['h1'])))}, "
                         f"import {imp.get(str(step), float('nan')):.1f} s vs {imp.get('None', float('nan')):.1f} s "
                         f"without tables, table {((r.get('table') or {}).get('bytes') or 0) / 1e6:.2f} MB")
    out["tables_save_time"] = _conclusion(
        parts, ok, "solve CPU time saved >= 16 % vs H1 on the model's own paths",
        ("physinv evaluates the paths once per sample before the solve (polynomials with numpy or OpenSim "
                "in the import worker) and the programs hold the resulting numbers, so the solve never touches the "
                "geometry: a table changes the import, not the solve (the comparison's forward simulation evaluated "
                "the paths at every step and Newton iteration, where a table pays). The table's accuracy (e_F) is "
                "reproduced in magnitude."))
    sc = study.get("scaling")
    if sc:
        parts, ok = [], []
        for r in SCALING_RUNGS:
            ks = sorted((int(k) for k in sc[r]), key=int)
            t = [sc[r + "_cpu"][str(k)] for k in ks]
            super_lin = (t[-1] / t[0]) > (ks[-1] / ks[0])
            ok.append(super_lin)
            parts.append(f"{r}: {', '.join(f'{k}: {x:.2f} s CPU' for k, x in zip(ks, t))}")
        out["run_time_superlinear_in_muscles"] = _conclusion(
            parts, ok, "CPU time(all) / CPU time(8) > 80 / 8",
            "Per-muscle work dominates: the programs' size grows linearly with the muscles, with fixed costs "
            "(compile, identification) at small sizes")
    h = rows.get("moco3dwalking")
    if h:
        src = dict(zip(SOURCE["run_time_s"]["columns"], SOURCE["run_time_s"]["gait"]["43"]))
        cpu = {r: h[r].get("cpu_s_per_leg_mean") for r in src}
        below = [cpu[r] is not None and cpu[r] <= src[r] for r in src]
        out["per_leg_time_below_source"] = {
            "reproduced": all(below),
            "why": "moco3dwalking, per leg (40 muscles), CPU s of the leg's block (Phase I + II) vs the source's "
                   "forward-dynamics time at 43 muscles: " + ", ".join(f"{r} {_r(cpu[r], 2)} vs {src[r]}" for r in src)
                   + (". The work differs: physinv solves one trial's optimal control over all its samples at once "
                      "(Phase I's convex program, then Phase II's exact nonconvex program in IPOPT, with the "
                      "excitations, activations and tendon states of every sample as variables and the dynamics as "
                      "constraints), where the source solved one small force-sharing QP per 10 ms step and "
                      "integrated the states forward (C++/Eigen, no optimisation across time)" if not all(below) else ""),
            "rule": "per-leg CPU time <= the source's 43-muscle gait time for h1, h2, h3 and np"}
        e2, em = h["h2"].get("e_F"), h["mixed"].get("e_F")
        out["mixed_h1_long_h2_short_closer_to_h1"] = {
            "reproduced": bool(e2 is not None and em is not None and em < e2),
            "why": f"moco3dwalking: e_F mixed {_r(em)} vs H2 {_r(e2)} (H1 = 0 by definition); CPU mixed "
                   f"{h['mixed']['cpu_s']:.2f} s, H2 {h['h2']['cpu_s']:.2f} s, H1 {h['h1']['cpu_s']:.2f} s"}
    return out


def source_comparison(study: dict[str, Any]) -> dict[str, Any]:
    """The source's Table 1 and run times beside the measured ones (walking = gait, running = jump)."""
    out: dict[str, Any] = {}
    for t, kind in (("moco3dwalking", "gait"), ("hamner_running", "jump")):
        if t not in study["trials"]:
            continue
        rows = study["trials"][t]["rungs"]
        out[t] = {"compared_with": kind, "table1": {
            r: {k: {"physinv": rows[r].get(k), "source": SOURCE["table1"][kind][r][k]}
                for k in ("e_u", "e_a", "e_F", "e_F_long", "e_F_short")} for r in ("h2", "h3", "np")}}
        legs = {r: rows[r].get("time_s_per_leg_mean") for r in ("h1", "h2", "h3", "np")}
        legs_cpu = {r: rows[r].get("cpu_s_per_leg_mean") for r in ("h1", "h2", "h3", "np")}
        src = dict(zip(SOURCE["run_time_s"]["columns"], SOURCE["run_time_s"][kind]["43"]))
        out[t]["per_leg_time_s"] = {r: {"physinv": legs[r], "physinv_cpu": legs_cpu[r], "source_43_muscles": src[r],
                                        "ratio": None if legs[r] is None else legs[r] / src[r],
                                        "cpu_ratio": None if legs_cpu[r] is None else legs_cpu[r] / src[r]}
                                    for r in legs}
        out[t]["per_leg_time_s"]["muscles_per_leg"] = study["trials"][t]["muscles"] // 2
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--shared", default=str(DEFAULT_SHARED))
    ap.add_argument("--trials", default=",".join(TRIALS))
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--no-scaling", action="store_true")
    ap.add_argument("--out", default=str(REPO / "benchmarks" / "results" / "model_ladder.json"))
    a = ap.parse_args(argv)
    shared = Path(a.shared)
    t0 = time.perf_counter()
    study: dict[str, Any] = {"command": "python benchmarks/model_ladder.py " + " ".join(argv or sys.argv[1:]),
                             "machine": machine_info(), "git": git_state(), "trials": {}}
    bundles = {}
    for t in a.trials.split(","):
        bundles[t] = import_bundles(shared, t, (None, 5, 10))
        study["trials"][t] = study_trial(t, bundles[t], a.repeat)
    if not a.no_scaling and "moco3dwalking" in bundles:
        try:
            study["scaling"] = scaling(bundles["moco3dwalking"][None], a.repeat)
        except Exception as e:  # the rungs' results are still written, with the failure named
            traceback.print_exc()
            study["scaling_error"] = f"{type(e).__name__}: {e}"
    study["source"] = SOURCE
    study["side_by_side"] = source_comparison(study)
    study["conclusions"] = conclusions(study)
    study["machine"]["loadavg_at_end"] = load()
    study["wall_s"] = time.perf_counter() - t0
    for t, tr in study["trials"].items():  # per-muscle rows stay; results objects are not JSON
        for r in tr["rungs"].values():
            r.pop("result", None)
    write_json(a.out, study)
    print(f"wrote {a.out} ({study['wall_s']:.0f} s)")
    for k, v in study["conclusions"].items():
        print(f"{k}: {'reproduced' if v['reproduced'] else 'NOT reproduced'} -- {v['why'][:300]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
