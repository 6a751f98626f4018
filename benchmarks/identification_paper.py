"""The paper's identification (§4–5) reproduced: activation models at 60/100/200 Hz, validation on
the walking trial's measured EMG envelopes, and the contraction lines' R² on real gait data.

    python benchmarks/identification_paper.py [--shared ../shared] [--out benchmarks/results/identification.json]
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from identification import simulation_error  # noqa: E402
from identification.design import from_envelopes  # noqa: E402
from physinv.io.sto import read_table  # noqa: E402
from physinv.solver.linearize import identify_activation, linearize_contraction  # noqa: E402
from physinv.physiology import discretization  # noqa: E402
from physinv.physiology.activation import HeActivation  # noqa: E402
from physinv.io.results import write_json  # noqa: E402
from physinv.problem import Problem  # noqa: E402

PAPER = {"R1": "0.557/(q - 0.443)", "R1_rms": 0.021, "R2": "(0.623 q - 0.339)/(q^2 - 0.844 q + 0.129)", "R2_rms": 0.020}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shared", default=str(HERE.parent.parent / "shared"))
    ap.add_argument("--out", default=str(HERE / "results" / "identification.json"))
    args = ap.parse_args()
    shared = Path(args.shared)
    he = HeActivation(0.011, 0.068)
    emg_path = shared / "data" / "opensim" / "moco3dwalking" / "electromyography.sto"
    emg = read_table(emg_path) if emg_path.exists() else None
    rows = []
    for scheme in ("backward_euler", "trapezoidal", "exact_zoh"):
        for fs in (60.0, 100.0, 200.0):
            r = identify_activation(fs, model=he, scheme=scheme)
            row = {"fs": fs, "scheme": scheme, "preferred_order": r.preferred_order, "models": r.candidates}
            if emg is not None:
                ts = 1.0 / fs
                env = from_envelopes(emg.data.T, float(np.median(np.diff(emg.time))), ts)
                a = discretization.simulate(he, env.T, ts, scheme=scheme).T
                row["rms_on_measured_emg"] = {str(o): simulation_error(m, env, a) for o, m in r.models.items()}
            rows.append(row)
            m1 = r.models[1]
            tau = -1 / fs / np.log(float(np.real(m1.poles[0])))
            print(f"{scheme:>11} {fs:5.0f} Hz  order 1: {m1!r}  pole {float(np.real(m1.poles[0])):.4f} "
                  f"(tau {1000 * tau:.1f} ms)  RMS val {r.candidates[0]['rms_validation']:.4f}"
                  + (f"  on EMG {row['rms_on_measured_emg']['1']:.4f}" if emg is not None else "")
                  + f"  | order 2 RMS val {r.candidates[1]['rms_validation']:.4f}")
    contraction = {}
    bundle = shared / "reference" / "export" / "3dwalking_dt0.01" / "bundle.npz"
    if bundle.exists():
        p = Problem.load(bundle)
        rigid = linearize_contraction(p)
        comp = linearize_contraction(p, compliant=True)
        r2 = comp.model.r2
        contraction = {
            "rigid_r2_min": float(rigid.model.r2.min()),
            "compliant": comp.r2_summary() | {"p01": float(np.percentile(r2, 1)), "p25": float(np.percentile(r2, 25)),
                                              "fraction_above_0.96": float(np.mean(r2 >= 0.96))},
            "note": "compliant = every tendon treated as compliant (DeGrooteFregly tendon curve, strain 0.049 at "
                    "Fmax), static fiber-tendon equilibrium, lines over 11 equidistant a in [0, 1]",
        }
        print(f"contraction lines: rigid R² min {contraction['rigid_r2_min']}; compliant R² min "
              f"{contraction['compliant']['min']:.4f}, 1 % {contraction['compliant']['p01']:.4f}, "
              f"median {contraction['compliant']['median']:.5f}, ≥ 0.96 for "
              f"{100 * contraction['compliant']['fraction_above_0.96']:.1f} % of (sample, muscle) pairs (paper: 0.96–1.00)")
    out = {"command": "python benchmarks/identification_paper.py", "paper": PAPER, "activation": rows,
           "contraction": contraction}
    path = write_json(Path(args.out), out)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
