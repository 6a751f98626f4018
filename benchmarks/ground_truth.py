"""physinv's inverse against truths no inverse solver wrote: Hatze's kick, a squat jump, self-consistency.

    python benchmarks/ground_truth.py                 # -> benchmarks/results/ground_truth.json
    python benchmarks/ground_truth.py --only kick     # one benchmark (kick, jump, real_trial, self_consistency)
    python benchmarks/ground_truth.py --smoke --out /tmp   # the kick, two variants (about a minute)

Each truth (``physinv.experiments.ground_truth``: the kick with Audu's Model 3 muscles, the jump with
De Groote et al.'s compliant tendons, the self-consistency forward problem with physinv's own
objective) hands its kinematics, joint moments (and, for the jump, ground reaction forces) to
physinv's inverse, solved with every variant of :data:`VARIANTS` (the activation model with its
source's time constants, the fiber curves, rigid or compliant tendons). Per variant: e_u, e_a, e_F
(the comparison's errors: per muscle the RMS over time of inverse - truth, forces over the truth's peak
force of that muscle; the mean over muscles), the torque residual (RMS over samples and dofs of the
joint moments the muscles leave to the reserves, N m) and the solve's wall time (s). The kick's
features (Audu's findings: iliopsoas off for the last 15 %, vasti on for the last 50 %, the knee
dip) are computed on the truth and on each variant's recovered excitations and forces; the jump's
(proximal-to-distal order of the extensors' force peaks) likewise. Self-consistency: the inverse
must return the forward problem's excitations and forces to 1e-4 relative (also with Audu's and
Hatze's calcium models, whose stimulation is less determined: see tests/core/test_excitation_state.py).
Hatze's two controls: per benchmark (and on the embedded walking trial, ``real_trial``) a
``hatze2_controls`` section says how the hatze2 solutions share the work between recruitment and
stimulation rate under each cost (``physinv.experiments.ground_truth.controls.summary``). The kick's
``tendon_integration``: the truth's own muscle model at 100, 200 and 400 Hz with backward-Euler and
trapezoidal tendon integration (:func:`tendon_integration`).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import machine_info, write_json  # noqa: E402

OUT = Path(__file__).resolve().parent / "results" / "ground_truth.json"
CALCIUM = (1 / 11.25, 1 / 11.25)  # s: Audu's b3, Hatze's m = 11.25 1/s

VARIANTS: dict[str, dict[str, Any]] = {
    "degroote_fregly": {"activation": "degroote_fregly", "time_constants": (0.015, 0.060)},
    "he": {"activation": "he", "time_constants": (0.011, 0.068)},
    "h2": {"activation": "h2", "time_constants": (0.015, 0.050)},
    "audu": {"activation": "audu", "time_constants": CALCIUM},
    "hatze": {"activation": "hatze", "time_constants": CALCIUM},
    "hatze2": {"activation": "hatze2", "time_constants": CALCIUM},
    "hatze2_min_rate": {"activation": "hatze2", "time_constants": CALCIUM, "objective": "excitation"},
    "curves_audu": {"activation": "degroote_fregly", "time_constants": (0.015, 0.060), "curves": "audu"},
    "curves_hatze": {"activation": "degroote_fregly", "time_constants": (0.015, 0.060), "curves": "hatze"},
    "audu_model3": {"activation": "audu", "time_constants": CALCIUM, "curves": "audu"},
    "hatze_model4": {"activation": "hatze", "time_constants": CALCIUM, "curves": "hatze"},
    "h2_compliant": {"activation": "h2", "time_constants": (0.015, 0.050), "compliant": True},
    "h2_compliant_trapezoidal": {"activation": "h2", "time_constants": (0.015, 0.050), "compliant": True,
                                 "scheme": "trapezoidal"},
    "curves_audu_compliant": {"activation": "degroote_fregly", "time_constants": (0.015, 0.060), "curves": "audu",
                              "compliant": True},
    "curves_hatze_compliant": {"activation": "degroote_fregly", "time_constants": (0.015, 0.060), "curves": "hatze",
                               "compliant": True},
    "audu_model3_compliant": {"activation": "audu", "time_constants": CALCIUM, "curves": "audu", "compliant": True},
    "hatze_model4_compliant": {"activation": "hatze", "time_constants": CALCIUM, "curves": "hatze", "compliant": True},
}
"""The inverse's variants: activation model (its source's time constants), curve family
(``physinv.physiology.curve_variants``), rigid or compliant tendons. Compliant tendons have the exact
contraction (the tendon force a state of Phase I and II) on the family's curves: De Groote et al.'s, or
Audu's and Hatze's exponential series element with their force-velocity curves (``*_compliant``: Audu's
Model 3 and Hatze's Model 4 as their sources have them, with a series element); integrated by backward
Euler (the default) or, with the trapezoidal activation scheme, by the trapezoidal rule
(``physinv.physiology.contraction.tendon_scheme``). ``hatze2``: recruitment and stimulation rate as two
controls under the default cost (Σa²), whose split they do not determine; ``hatze2_min_rate``: under
Σu² (u = the rate)."""


def _settings(spec: dict[str, Any]) -> Any:
    from physinv.objective import Objective
    from physinv.settings import Settings

    return Settings(activation=spec["activation"], time_constants=spec["time_constants"],
                    curves=spec.get("curves", "degroote_fregly"), reserves=1.0,
                    tendon_compliance="all" if spec.get("compliant") else "none",
                    scheme=spec.get("scheme", "backward_euler"),
                    objective=Objective.preset(spec.get("objective", "activation")))


def _two_controls(problem: Any, settings: Any) -> dict[str, Any]:
    """Hatze's two controls at Phase II's optimum: how recruitment and rate share the work
    (``physinv.experiments.ground_truth.controls.summary``)."""
    from physinv.experiments.ground_truth import controls

    x = controls.two_controls(problem, settings)
    return controls.summary(x["r"], x["nu"], x["a"], x["F"], x["time"], list(problem.muscle_names))


def run_variants(truth: Any, features: Any = None, only: list[str] | None = None) -> dict[str, Any]:
    """Every variant's errors, torque residual, time (and features) against ``truth``."""
    from physinv import solve
    from physinv.experiments.ground_truth.common import errors

    out: dict[str, Any] = {}
    for name, spec in VARIANTS.items():
        if only and name not in only:
            continue
        settings = _settings(spec)
        problem = truth.problem
        t0 = time.perf_counter()
        result = solve(problem, settings)
        wall = time.perf_counter() - t0
        entry: dict[str, Any] = {"status": result.status.value, "time_s": wall}
        if not result.status.success:  # say which phase failed, and how
            entry["failures"] = [f"{b.label}/{ph.value}: {rep.solver_status} {rep.message}".strip()
                                 for b in result.blocks for ph, rep in b.phases.items() if not rep.success]
        if result.status.success:
            e = errors(truth, result.excitation, result.activation, result.force)
            torque = result.joint_moments - result.muscle_moments
            entry.update({k: e[k] for k in ("e_u", "e_a", "e_F")})
            entry["torque_rms_Nm"] = float(np.sqrt(np.mean(torque**2)))
            entry["objective"] = float(result.objective)
            entry["objective_terms"] = {k: float(v) for k, v in result.objective_terms.items()}
            if features is not None:
                entry["features"] = features(result.excitation, result.force)
            if spec["activation"] == "hatze2":
                entry["hatze2_controls"] = _two_controls(problem, settings)
        out[name] = entry
        print(f"  {name:26s} {entry['status']:10s} e_u {entry.get('e_u', float('nan')):.3f} "
              f"e_a {entry.get('e_a', float('nan')):.3f} e_F {entry.get('e_F', float('nan')):.3f} "
              f"torque {entry.get('torque_rms_Nm', float('nan')):.2f} N·m  {wall:.1f} s", flush=True)
    return out


HATZE_CLAIM = ("Hatze 1977: a minimum-energy criterion explains rate coding and motor-unit recruitment; maximum "
               "effort needs bang-bang stimulation rates")


def hatze2_section(variants: dict[str, Any], truth_excitation: np.ndarray | None = None) -> dict[str, Any]:
    """The ``hatze2_controls`` section of a benchmark: per hatze2 variant (its cost) the split of the work
    between recruitment and rate (``controls.summary``, moved out of the variant's entry), and the
    bang-bang fraction of the truth's single excitation (the kick's is a minimum-time optimum)."""
    from physinv.experiments.ground_truth.controls import SATURATED

    out: dict[str, Any] = {"claim": HATZE_CLAIM, "costs": {}}
    for name, v in variants.items():
        if "hatze2_controls" in v:
            out["costs"][name] = {"objective": VARIANTS[name].get("objective", "activation"),
                                  **v.pop("hatze2_controls")}
    if truth_excitation is not None:
        s = np.asarray(truth_excitation, float)
        out["truth_excitation_bang_bang_fraction"] = float(np.mean((s < 1 - SATURATED) | (s > SATURATED)))
    return out


def benchmark(truth: Any, truth_record: dict[str, Any], features: Any, only: list[str] | None) -> dict[str, Any]:
    """The schema's entry of one benchmark: the truth, every variant (with its features and whether each
    boolean one agrees with the truth's), the truth's features (booleans) and their values, and how the
    hatze2 variants share the work between recruitment and rate (:func:`hatze2_section`)."""
    truth_features = features(truth.excitation, truth.force)
    variants = run_variants(truth, features, only)
    for v in variants.values():
        if "features" in v:
            v["features_agree_with_truth"] = {k: v["features"][k] == truth_features[k]
                                              for k in truth_features if isinstance(truth_features[k], bool)}
    return {"truth": {**truth_record, "samples": truth.problem.n_samples, "peak_force_N": truth.force.max(axis=0),
                      "muscles": list(truth.problem.muscle_names)},
            "variants": variants,
            "features": {k: v for k, v in truth_features.items() if isinstance(v, bool)},
            "feature_values": {k: v for k, v in truth_features.items() if not isinstance(v, bool)},
            "hatze2_controls": hatze2_section(variants, truth.excitation)}


def _timed(generate: Any) -> tuple[Any, float]:
    t0 = time.perf_counter()
    return generate(), time.perf_counter() - t0


def kick(only: list[str] | None = None) -> dict[str, Any]:
    from physinv.experiments.ground_truth import kick as kick_truth

    truth, gen_s = _timed(kick_truth.generate)
    info, t = truth.info, truth.problem.time
    knee = info["q"][:, 1]

    def features(u: np.ndarray, F: np.ndarray) -> dict[str, Any]:
        return {**kick_truth.features(t, u.T, knee), **kick_truth.force_features(t, F)}

    print(f"kick: t_f {info['t_final_s']:.4f} s, {info['iterations']} IPOPT iterations, generated in {gen_s:.1f} s")
    record = {k: info[k] for k in ("t_final_s", "sample_rate_hz", "intervals", "status", "stages", "boundary_errors")}
    out = benchmark(truth, {**record, "generate_time_s": gen_s}, features, only)
    # Audu's findings on the optimal controls themselves (the collocation nodes), beside the sampled truth's
    out["truth"]["features_on_collocation"] = info["features"]
    if not only or "audu_model3_compliant" in only:
        out["tendon_integration"] = tendon_integration(kick_truth.generate)
    return out


def tendon_integration(generate: Any, rates: tuple[float, ...] = (100.0, 200.0, 400.0)) -> dict[str, Any]:
    """The truth's own muscle model (``audu_model3_compliant``) on the kick sampled at ``rates`` (Hz),
    the tendon force integrated by backward Euler and by the trapezoidal rule (the ``scheme``): how the
    torque left to the reserves and e_F shrink with the sample period (first vs second order)."""
    from physinv import solve
    from physinv.experiments.ground_truth.common import errors

    out: dict[str, Any] = {"variant": "audu_model3_compliant", "rates_hz": list(rates), "schemes": {}}
    for fs in rates:
        truth = generate(sample_rate=fs)
        for scheme in ("backward_euler", "trapezoidal"):
            result = solve(truth.problem, _settings({**VARIANTS["audu_model3_compliant"], "scheme": scheme}))
            e = errors(truth, result.excitation, result.activation, result.force)
            torque = float(np.sqrt(np.mean((result.joint_moments - result.muscle_moments) ** 2)))
            out["schemes"].setdefault(scheme, []).append(
                {"sample_rate_hz": fs, "status": result.status.value, "e_F": e["e_F"], "e_a": e["e_a"],
                 "torque_rms_Nm": torque, "objective_terms": {k: float(v) for k, v in result.objective_terms.items()}})
            print(f"  kick at {fs:g} Hz, {scheme:15s} e_F {e['e_F']:.4f} torque {torque:.3f} N·m", flush=True)
    return out


def jump(only: list[str] | None = None) -> dict[str, Any]:
    from physinv.experiments.ground_truth import jump as jump_truth

    truth, gen_s = _timed(jump_truth.generate)
    info, t = truth.info, truth.problem.time

    def features(u: np.ndarray, F: np.ndarray) -> dict[str, Any]:
        return jump_truth.features(t, F)

    print(f"jump: height {info['height_m']:.3f} m, push-off {info['t_final_s']:.3f} s, generated in {gen_s:.1f} s")
    keys = ("status", "iterations", "solve_time_s", "integrate_time_s", "t_final_s", "height_m",
            "takeoff_velocity_m_s", "optimal_height_m", "collocation_vs_integration_max_rad", "path_fit_rms_mm",
            "body_mass_kg", "moment_residual_Nm", "toe_moment_Nm", "intervals", "sample_rate_hz")
    record = {**{k: info[k] for k in keys}, "generate_time_s": gen_s,
              "peak_vertical_grf_N": float(info["grf_N"][:, 1].max())}
    return benchmark(truth, record, features, only)


def real_trial() -> dict[str, Any]:
    """The hatze2 variants on the embedded walking trial (``physinv demo``'s, 80 muscles): status,
    objective, time and the split of the work between recruitment and rate (no truth to compare with)."""
    from physinv import solve
    from physinv.datasets import default_trial_path
    from physinv.problem import Problem

    problem = Problem.load(default_trial_path())
    variants: dict[str, Any] = {}
    for name in ("hatze2", "hatze2_min_rate"):
        settings = _settings(VARIANTS[name])
        t0 = time.perf_counter()
        result = solve(problem, settings)
        entry: dict[str, Any] = {"status": result.status.value, "objective": float(result.objective),
                                 "time_s": time.perf_counter() - t0}
        if result.status.success:
            entry["hatze2_controls"] = _two_controls(problem, settings)
        variants[name] = entry
        print(f"  demo {name:22s} {entry['status']:10s} objective {entry['objective']:.3f}  {entry['time_s']:.1f} s",
              flush=True)
    return {"trial": "physinv demo (embedded 3-D walking, 80 muscles, physinv/datasets/ATTRIBUTION.md)",
            "samples": problem.n_samples, "variants": variants, "hatze2_controls": hatze2_section(variants)}


def self_consistency(activations: tuple[str, ...] = ("degroote_fregly", "audu", "hatze")) -> dict[str, Any]:
    from physinv import solve
    from physinv.experiments.ground_truth import self_consistency as sc
    from physinv.experiments.ground_truth.common import errors
    from physinv.settings import Settings

    out: dict[str, Any] = {}
    for activation in activations:
        t0 = time.perf_counter()
        truth = sc.generate(activation=activation)
        gen_s = time.perf_counter() - t0
        t1 = time.perf_counter()
        result = solve(truth.problem, Settings(activation=activation))
        e = errors(truth, result.excitation, result.activation, result.force)
        entry = {"u_max_rel_err": e["u_max_rel_err"], "F_max_rel_err": e["F_max_rel_err"],
                 "a_max_abs_err": float(np.abs(result.activation - truth.activation).max()),
                 "objective_rel_diff": float(abs(result.objective - truth.info["objective"]) / truth.info["objective"]),
                 "status": result.status.value, "forward_status": truth.info["status"],
                 "generate_time_s": gen_s, "time_s": time.perf_counter() - t1}
        print(f"self-consistency {activation}: u {entry['u_max_rel_err']:.2e}, F {entry['F_max_rel_err']:.2e}")
        if activation == "degroote_fregly":
            out.update(entry)
        else:
            out.setdefault("variants", {})[activation] = entry
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=OUT.parent, help="folder of ground_truth.json (default benchmarks/results)")
    ap.add_argument("--only", default="kick,jump,real_trial,self_consistency",
                    help="benchmarks to run (comma-separated: kick, jump, real_trial, self_consistency)")
    ap.add_argument("--variants", default="", help="variants to run (comma-separated; default all)")
    ap.add_argument("--smoke", action="store_true", help="the kick with two variants and the default self-consistency")
    args = ap.parse_args(argv)
    only = [s.strip() for s in args.only.split(",") if s.strip()]
    variants = [s.strip() for s in args.variants.split(",") if s.strip()] or None
    if args.smoke:
        only, variants = ["kick", "self_consistency"], variants or ["degroote_fregly", "audu_model3"]
    record: dict[str, Any] = {"machine": machine_info(), "benchmarks": {},
                              "command": "python benchmarks/ground_truth.py " + " ".join(argv or sys.argv[1:])}
    t0 = time.perf_counter()
    if "kick" in only:
        record["benchmarks"]["kick"] = kick(variants)
    if "jump" in only:
        record["benchmarks"]["jump"] = jump(variants)
    if "real_trial" in only:
        record["real_trial"] = real_trial()
    if "self_consistency" in only:
        record["self_consistency"] = self_consistency(("degroote_fregly",) if args.smoke else
                                                      ("degroote_fregly", "audu", "hatze"))
    record["total_time_s"] = time.perf_counter() - t0
    out = write_json(args.out / OUT.name, record)
    print(f"wrote {out} ({record['total_time_s']:.0f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
