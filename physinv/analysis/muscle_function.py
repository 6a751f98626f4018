"""What each muscle does, from its moment arms in the run's data (not from its name).

A muscle is a **plantarflexor** / **dorsiflexor**, **knee extensor** / **flexor** or **hip
extensor** / **flexor** of a side when its time-mean moment arm (``moment_arms.csv``) on that
side's ankle, knee or hip-flexion dof has the sign of that action and at least
:data:`MIN_MOMENT_ARM_M` (5 mm) magnitude. Its size in the group is its peak moment there,
|moment arm| × peak force (N·m); the largest is the group's representative.

The dofs are the side's coordinates named like OpenSim's gait models (``ankle_angle_r``,
``knee_angle_r``, ``hip_flexion_r``). Sign conventions: OpenSim's gait models all have hip
flexion and ankle dorsiflexion positive; the knee differs (knee_angle negative in flexion in
gait2392 / gait10dof18musc, positive in Rajagopal 2015), so its flexion sign is taken from the data:
the sign of the knee moment arm of the muscles that plantarflex the ankle and cross the knee
(gastrocnemii, knee flexors in every model), else of the hip extensors that cross the knee
(hamstrings), weighted by size.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from physinv.result import Result

__all__ = ["FUNCTIONS", "MuscleFunction", "function_dofs", "muscle_functions", "representatives",
           "MIN_MOMENT_ARM_M"]

MIN_MOMENT_ARM_M = 0.005
FUNCTIONS = ("plantarflexor", "dorsiflexor", "knee extensor", "knee flexor", "hip extensor", "hip flexor")
_JOINT_DOF = {"ankle": ("ankle_angle", "ankle"), "knee": ("knee_angle", "knee"), "hip": ("hip_flexion",)}


@dataclass(frozen=True)
class MuscleFunction:
    """One muscle in one functional group (moment arm in m, size in N·m)."""

    muscle: str
    function: str
    dof: str
    moment_arm_m: float
    size_nm: float


def function_dofs(dof_names: list[str], side: str) -> dict[str, str]:
    """'ankle'/'knee'/'hip' → the side's dof (ankle_angle_r, knee_angle_r, hip_flexion_r; coupled
    ``_beta`` dofs and rotations excluded); joints the model lacks are left out."""
    out = {}
    sfx = "_" + side
    for joint, stems in _JOINT_DOF.items():
        cands = [d for d in dof_names if d.lower().endswith(sfx) and "beta" not in d.lower()
                 and not any(w in d.lower() for w in ("rotation", "adduction", "subtalar", "mtp"))]
        for stem in stems:
            hit = [d for d in cands if d.lower().startswith(stem)]
            if hit:
                out[joint] = hit[0]
                break
    return out


def _knee_flexion_sign(R: np.ndarray, size: np.ndarray, n_ankle: int | None, n_knee: int, n_hip: int | None) -> float:
    """+1 or −1: the sign of knee flexion moments in this model (module docstring)."""
    knee = R[:, n_knee]
    for n_other, extends_sign in ((n_ankle, -1.0), (n_hip, -1.0)):  # plantarflexion / hip extension: negative
        if n_other is None:
            continue
        pick = (np.sign(R[:, n_other]) == extends_sign) & (np.abs(R[:, n_other]) >= MIN_MOMENT_ARM_M) \
            & (np.abs(knee) >= MIN_MOMENT_ARM_M)
        if pick.any():
            return float(np.sign(np.sum(knee[pick] * size[pick])) or -1.0)
    return -1.0


def muscle_functions(result: Result, side: str = "r") -> dict[str, list[MuscleFunction]]:
    """Function group → its muscles of ``side``, largest first (empty without moment arms)."""
    groups: dict[str, list[MuscleFunction]] = {f: [] for f in FUNCTIONS}
    if result.mean_moment_arms is None:
        return groups
    R = np.asarray(result.mean_moment_arms, float)
    F = np.nan_to_num(np.asarray(result.force, float))
    size = F.max(axis=0) if F.size else np.zeros(R.shape[0])
    dofs = function_dofs(list(result.dof_names), side)
    idx = {j: result.dof_names.index(d) for j, d in dofs.items()}
    signs: dict[str, tuple[str, str, float]] = {}  # joint -> (positive-moment function, negative one, sign)
    if "ankle" in idx:
        signs["ankle"] = ("dorsiflexor", "plantarflexor", 1.0)
    if "hip" in idx:
        signs["hip"] = ("hip flexor", "hip extensor", 1.0)
    if "knee" in idx:
        flex = _knee_flexion_sign(R, size, idx.get("ankle"), idx["knee"], idx.get("hip"))
        signs["knee"] = ("knee flexor", "knee extensor", flex)
    for joint, (pos, neg, s) in signs.items():
        n = idx[joint]
        r = R[:, n] * s
        for j in np.flatnonzero(np.abs(r) >= MIN_MOMENT_ARM_M):
            f = pos if r[j] > 0 else neg
            groups[f].append(MuscleFunction(result.muscle_names[j], f, dofs[joint], float(R[j, n]),
                                            float(abs(R[j, n]) * size[j])))
    for f in groups:
        groups[f].sort(key=lambda m: -m.size_nm)
    return groups


def representatives(result: Result, side: str = "r", functions: tuple[str, ...] = FUNCTIONS) -> list[MuscleFunction]:
    """The largest muscle of each group in ``functions`` (in that order), each muscle at most once."""
    groups = muscle_functions(result, side)
    out: list[MuscleFunction] = []
    used: set[str] = set()
    for f in functions:
        pick = next((m for m in groups.get(f, []) if m.muscle not in used), None)
        if pick is not None:
            out.append(pick)
            used.add(pick.muscle)
    return out
