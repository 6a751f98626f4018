"""Joint reaction (contact) forces from physinv's muscle forces, by OpenSim's JointReaction analysis.

Parent side: never imports ``opensim``. `joint_reactions` writes the force sets as ``.sto`` tables
and a JSON request, runs ``python -m physinv.io.opensim.worker request.json`` (request kind
``"joint_reactions"``) in a clean environment, and reads the worker's npz. The worker

1. builds the model as the importer did (``model_processing``, residuals, reserves, extra coordinate
   actuators; a run folder's provenance records them) but keeps the model's **geometric** muscle
   paths: a ``FunctionBasedPath`` applies its tension as generalized (mobility) forces, so the muscle
   forces would not pass through the joints and the "contact" force would be only the
   intersegmental force (about 1 BW at the knee instead of 4 on the shared walking trial);
2. processes the kinematics as the importer did (to radians, optional low-pass, the same time
   window, assembly of the coupled coordinates, quintic GCV splines) and writes a states file with
   q and qdot at the forces' time stamps;
3. runs the ``AnalyzeTool`` with one ``JointReaction`` analysis per force set whose ``forces_file``
   holds exactly the model's actuators (muscles, reserves, residuals, coordinate actuators) in
   model order, with the ExternalLoads; the setup XML (``jr_setup.xml``) can be re-run with
   ``opensim-cmd run-tool`` when the work folder is kept (``keep_workdir``);
4. checks the forces: the generalized forces they leave unexplained at the measured accelerations
   (``InverseDynamicsSolver``; coupled coordinates folded), on the geometric-path model and, when
   the function-based paths are known, on the model physinv's moment arms came from (there it
   should be physinv's own equilibrium residual, ~0). JointReaction takes the accelerations from
   forward dynamics with the applied forces, so what the forces leave unexplained becomes extra
   acceleration.

Units and frames: forces in N (and in body weights, BW = N / (body mass · g), g = 9.80665 m/s²),
the reaction the joint applies **on** ``apply_on`` (default the child body: femur at the hip, tibia
at the knee, talus at the ankle) **expressed in** ``express_in`` (default the same child body's
frame; y is the long axis of femur and tibia, so compression is a negative Fy there). The
resultant magnitude does not depend on the frame. In the Rajagopal-family models the quadriceps
insert on the patella, which a coupler constraint moves with the knee angle: the walker_knee
reaction then holds no patellar-tendon force (it passes through the patellofemoral joint and the
coupler), the same definition as MocoInverse's knee-load goal on this model.

Output files (`write_joint_reactions`): ``joint_reactions.csv`` (``time`` then, per method and joint,
``{method}_{joint}_resultant_N`` first, then ``_fx_N``/``_fy_N``/``_fz_N``, then the same in ``_BW``)
and ``joint_reactions.json`` (peaks in BW and N with their times, frames, body mass, the force check,
inputs with sha256, OpenSim version, timings, warnings).
"""
from __future__ import annotations

import datetime as _dt
import json
import math
import os
import re
import shutil
import tempfile
import time as _time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence, Union

import numpy as np

from physinv.errors import OpenSimUnavailableError, PhysinvInputError
from physinv.io.opensim.cache import sha256_file as _sha256
from physinv.io.opensim.importer import _file, opensim_available, run_worker
from physinv.atomic import atomic_write
from physinv.io.sto import PhysinvDataWarning, write_table
from physinv.text import distinct

__all__ = ["joint_reactions", "joint_reactions_for_run", "forces_from_run", "resolve_run_inputs",
           "JointReactionResult", "write_joint_reactions", "plot_joint_reactions", "DEFAULT_JOINTS",
           "STANDARD_GRAVITY", "CSV_FILE", "JSON_FILE", "PNG_FILE"]

DEFAULT_JOINTS = ("auto",)
"""``("auto",)``: the model's hip, knee and ankle joints of both sides, found by the coordinates they carry
(hip_flexion_r, knee_angle_r, ankle_angle_r, ...: walker_knee_r in Rajagopal models, knee_r in gait2392)."""
STANDARD_GRAVITY = 9.80665  # m/s², OpenSim's default gravity; BW = N / (mass · g)
CSV_FILE, JSON_FILE, PNG_FILE = "joint_reactions.csv", "joint_reactions.json", "joint_reactions.png"
#: peak knee contact force measured with instrumented implants in walking (docs/PEERS.md), BW
IN_VIVO_KNEE_PEAK_BW = (1.8, 3.0)

#: one force set: (time [T] s, column names [C] = model muscle/actuator names, forces [T, C] N | N·m)
ForceSet = tuple[np.ndarray, Sequence[str], np.ndarray]
_METHOD_RE = re.compile(r"^[A-Za-z0-9-]+$")
_COMPONENTS = ("fx", "fy", "fz")


# ----------------------------------------------------------------------------- result
@dataclass
class JointReactionResult:
    """Joint reaction forces per force set ("method") and joint.

    ``force_N[method]`` is [T, J, 3] (Fx, Fy, Fz in N of the reaction on ``on_body[j]``, expressed in
    ``frame[j]``), ``moment_Nm[method]`` [T, J, 3] the reaction moment about the joint centre
    (N·m, same frame), ``time[method]`` [T] in s.
    """

    joints: tuple[str, ...]
    methods: tuple[str, ...]
    time: dict[str, np.ndarray]
    force_N: dict[str, np.ndarray]
    moment_Nm: dict[str, np.ndarray]
    on_body: tuple[str, ...]
    frame: tuple[str, ...]
    body_mass_kg: float
    body_mass_source: str = ""
    #: per method: {"coordinates", "max_abs_geometry", "max_abs_function_based", "max_abs_tau_id"} (N·m | N)
    consistency: dict[str, Any] = field(default_factory=dict)
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def body_weight_N(self) -> float:
        """Body weight (N) = body mass (kg) · 9.80665 m/s²."""
        return float(self.body_mass_kg) * STANDARD_GRAVITY

    def _j(self, joint: str) -> int:
        if joint not in self.joints:
            raise PhysinvInputError(f"joint {joint!r} was not analysed; joints: {list(self.joints)}")
        return self.joints.index(joint)

    def _m(self, method: str) -> str:
        if method not in self.methods:
            raise PhysinvInputError(f"method {method!r} was not analysed; methods: {list(self.methods)}")
        return method

    def resultant_N(self, method: str, joint: str) -> np.ndarray:
        """|F| [T] in N of one joint's reaction force."""
        return np.linalg.norm(self.force_N[self._m(method)][:, self._j(joint), :], axis=1)

    def resultant_bw(self, method: str, joint: str) -> np.ndarray:
        """|F| [T] in body weights."""
        return self.resultant_N(method, joint) / self.body_weight_N

    def peaks(self) -> dict[str, dict[str, dict[str, Any]]]:
        """{method: {joint: {peak_BW, peak_N, time_s, components_N (at the peak)}}}."""
        out: dict[str, dict[str, dict[str, Any]]] = {}
        for m in self.methods:
            out[m] = {}
            for j, jn in enumerate(self.joints):
                r = self.resultant_N(m, jn)
                if not r.size or not np.any(np.isfinite(r)):
                    out[m][jn] = dict(peak_BW=None, peak_N=None, time_s=None, components_N=None)
                    continue
                k = int(np.nanargmax(r))
                out[m][jn] = dict(peak_BW=float(r[k] / self.body_weight_N), peak_N=float(r[k]),
                                  time_s=float(self.time[m][k]),
                                  components_N=[float(x) for x in self.force_N[m][k, j]])
        return out

    def peaks_bw(self) -> dict[str, dict[str, float]]:
        """{method: {joint: peak resultant in BW}}."""
        return {m: {j: v["peak_BW"] for j, v in d.items()} for m, d in self.peaks().items()}

    def to_table(self) -> tuple[np.ndarray, list[str], np.ndarray]:
        """(time [T] s, columns, data [T, C]) on the union of the methods' times (NaN where a method has
        no sample): resultants in N first, then fx/fy/fz in N, then the same in BW."""
        t = np.unique(np.round(np.concatenate([self.time[m] for m in self.methods]), 9))
        blocks_n: list[tuple[str, np.ndarray]] = []
        comps_n: list[tuple[str, np.ndarray]] = []
        for m in self.methods:
            rows = np.searchsorted(t, np.round(self.time[m], 9))
            for j, jn in enumerate(self.joints):
                full = np.full((t.size, 4), np.nan)
                full[rows, 0] = self.resultant_N(m, jn)
                full[rows, 1:] = self.force_N[m][:, j, :]
                blocks_n.append((f"{m}_{jn}_resultant", full[:, 0]))
                for c in range(3):
                    comps_n.append((f"{m}_{jn}_{_COMPONENTS[c]}", full[:, 1 + c]))
        cols = [(n + "_N", x) for n, x in blocks_n + comps_n]
        cols += [(n + "_BW", x / self.body_weight_N) for n, x in blocks_n + comps_n]
        return t, [c for c, _ in cols], np.column_stack([x for _, x in cols])

    def summary(self) -> dict[str, Any]:
        """What joint_reactions.json holds."""
        return dict(
            tool="physinv.io.opensim.joint_reactions (OpenSim AnalyzeTool + JointReaction)",
            units=dict(force="N and BW", moment="N·m", time="s"), gravity_m_s2=STANDARD_GRAVITY,
            body_mass_kg=float(self.body_mass_kg), body_mass_source=self.body_mass_source,
            body_weight_N=self.body_weight_N, joints=list(self.joints), methods=list(self.methods),
            frames={j: dict(on_body=b, expressed_in=f) for j, b, f in zip(self.joints, self.on_body, self.frame)},
            peaks_bw=self.peaks_bw(), peaks=self.peaks(), consistency=self.consistency,
            in_vivo_knee_peak_bw=list(IN_VIVO_KNEE_PEAK_BW),
            notes=["Reaction on the child body (femur, tibia, talus) by default, components in that body's frame; "
                   "the resultant is frame-independent.",
                   "Muscle forces act along the model's geometric paths (a FunctionBasedPath would transmit no "
                   "force through the joints).",
                   "walker_knee holds no patellar-tendon force in this model family (quadriceps insert on the "
                   "coupled patella), as MocoInverse's knee-load goal on the same model.",
                   "Instrumented implants measure 1.8-3.0 BW peak knee contact force in walking; effort-minimizing "
                   "estimates are known to over-predict it (MocoInverse: 5.0 BW)."],
            info=self.info)

    def table_text(self) -> str:
        """Peak resultant (BW) per joint and method, as a small text table."""
        pk = self.peaks()
        w = max(8, *(len(j) for j in self.joints))
        head = f"{'joint':<{w}}  " + "  ".join(f"{m:>20}" for m in self.methods)
        lines = [f"peak joint reaction force, body weights (body mass {self.body_mass_kg:.4g} kg)", head,
                 "-" * len(head)]
        for j in self.joints:
            cells = []
            for m in self.methods:
                v = pk[m][j]
                cells.append(f"{'n/a':>20}" if v["peak_BW"] is None else
                             f"{v['peak_BW']:>7.2f} BW @ {v['time_s']:6.3f} s")
            lines.append(f"{j:<{w}}  " + "  ".join(cells))
        return "\n".join(lines)

    @staticmethod
    def from_csv(path: str | os.PathLike) -> "JointReactionResult":
        """Rebuild the forces (not the moments) from a joint_reactions.csv (and the .json beside it)."""
        import pandas as pd

        p = Path(path)
        try:
            df = pd.read_csv(p)
        except (OSError, ValueError) as exc:
            raise PhysinvInputError(f"{p}: cannot read the joint reactions table ({exc}); rerun physinv joint-loads") from None
        if "time" not in df.columns:
            raise PhysinvInputError(f"{p}: no time column; not a physinv joint_reactions.csv")
        pat = re.compile(r"^([A-Za-z0-9-]+)_(.+)_(fx|fy|fz)_N$")
        found: dict[str, dict[str, dict[str, str]]] = {}
        for c in df.columns:
            mm = pat.match(c)
            if mm:
                found.setdefault(mm.group(1), {}).setdefault(mm.group(2), {})[mm.group(3)] = c
        if not found:
            raise PhysinvInputError(f"{p}: no {{method}}_{{joint}}_fx_N columns; not a physinv joint_reactions.csv")
        methods = tuple(found)
        joints = tuple(dict.fromkeys(j for m in methods for j in found[m]))
        t_all = df["time"].to_numpy(float)
        time, force = {}, {}
        for m in methods:
            F = np.full((t_all.size, len(joints), 3), np.nan)
            for j, jn in enumerate(joints):
                for c, comp in enumerate(_COMPONENTS):
                    col = found[m].get(jn, {}).get(comp)
                    if col is not None:
                        F[:, j, c] = df[col].to_numpy(float)
            ok = np.any(np.isfinite(F.reshape(t_all.size, -1)), axis=1)
            time[m], force[m] = t_all[ok], F[ok]
        meta: dict[str, Any] = {}
        js = p.with_suffix(".json")
        if js.is_file():
            try:
                meta = json.loads(js.read_text())
            except (OSError, json.JSONDecodeError):
                meta = {}
        mass = meta.get("body_mass_kg")
        if mass is None:  # from the N and BW columns
            m0, j0 = methods[0], joints[0]
            n, bw = df.get(f"{m0}_{j0}_resultant_N"), df.get(f"{m0}_{j0}_resultant_BW")
            if n is None or bw is None:
                raise PhysinvInputError(f"{p}: no body mass ({js.name} missing and no _resultant_N/_BW columns)")
            k = int(np.nanargmax(n.to_numpy(float)))
            mass = float(n.iloc[k] / bw.iloc[k] / STANDARD_GRAVITY)
        frames = meta.get("frames") or {}
        return JointReactionResult(
            joints=joints, methods=methods, time=time, force_N=force,
            moment_Nm={m: np.full_like(force[m], np.nan) for m in methods},
            on_body=tuple(frames.get(j, {}).get("on_body", "") for j in joints),
            frame=tuple(frames.get(j, {}).get("expressed_in", "") for j in joints),
            body_mass_kg=float(mass), body_mass_source=str(meta.get("body_mass_source", "csv")),
            consistency=dict(meta.get("consistency") or {}), info=dict(meta.get("info") or {}))


def write_joint_reactions(result: JointReactionResult, out_dir: str | os.PathLike, *,
                          plot: bool = False) -> list[Path]:
    """Write ``joint_reactions.csv`` and ``joint_reactions.json`` (and ``.png`` when ``plot``) into
    ``out_dir``, atomically."""
    from physinv.io.results import _csv, write_json

    out = Path(out_dir)
    t, cols, data = result.to_table()
    files = [_csv(out / CSV_FILE, t, cols, data), write_json(out / JSON_FILE, result.summary())]
    if plot:
        fig = plot_joint_reactions(result)
        files.append(atomic_write(out / PNG_FILE, lambda f: fig.savefig(f, format="png", dpi=120)))
    return files


# ----------------------------------------------------------------------------- run folders
def forces_from_run(out_dir: str | os.PathLike, *, problem: Any = None) -> tuple[dict[str, ForceSet], dict[str, Any]]:
    """The force sets of a physinv output folder, and its summary.json.

    ``physiological``: forces.csv (muscles, N) + actuator_forces.csv (N·m | N).
    ``classical`` (when the classical inverse ran): classical_force.csv + the actuator forces
    classical_actuator_control.csv × optimal force. The optimal forces come from ``problem`` (a
    `Problem` or its file) when given, else from the physiological run (actuator force / control,
    the same actuators).
    """
    from physinv.io.results import read_result

    out = Path(out_dir)
    res = read_result(out)
    summary = json.loads((out / "summary.json").read_text())
    acts = list(res.actuator_names)
    sets: dict[str, ForceSet] = {
        "physiological": (res.time, list(res.muscle_names) + acts, np.hstack([res.force, res.actuator_force]))}
    if "force" in res.classical:
        cf = res.classical["force"]
        if acts:
            if "actuator_control" not in res.classical:
                raise PhysinvInputError(f"{out}: classical_force.csv but no classical_actuator_control.csv; rerun the solve")
            fopt = _optimal_forces(res, problem, out)
            ca = res.classical["actuator_control"] * fopt[None, :]
        else:
            ca = np.zeros((res.time.size, 0))
        sets["classical"] = (res.time, list(res.muscle_names) + acts, np.hstack([cf, ca]))
    return sets, summary


def _optimal_forces(res: Any, problem: Any, out: Path) -> np.ndarray:
    acts = list(res.actuator_names)
    if problem is not None:
        from physinv.problem import Problem

        p = problem if isinstance(problem, Problem) else Problem.load(problem)
        names = list(p.actuators.names)
        missing = [a for a in acts if a not in names]
        if missing:
            raise PhysinvInputError(f"problem {getattr(problem, 'name', problem)}: no actuator(s) {missing[:5]} of the run {out}")
        return np.array([float(p.actuators.optimal_force[names.index(a)]) for a in acts])
    U, F = np.asarray(res.actuator_control, float), np.asarray(res.actuator_force, float)
    fopt = np.full(len(acts), np.nan)
    for i, a in enumerate(acts):
        ok = np.abs(U[:, i]) > 1e-8 * max(1.0, float(np.nanmax(np.abs(U[:, i]))) if U[:, i].size else 1.0)
        if np.any(ok):
            r = F[ok, i] / U[ok, i]
            fopt[i] = float(np.median(r))
            if not np.allclose(r, fopt[i], rtol=1e-5, atol=1e-9):
                raise PhysinvInputError(f"{out}: actuator {a!r}: force / control is not constant "
                                        f"({r.min():.6g}..{r.max():.6g}); pass the problem file (problem=...)")
        elif np.any(np.abs(res.classical["actuator_control"][:, i]) > 0):
            raise PhysinvInputError(f"{out}: actuator {a!r} has zero control in the physiological solution, so its "
                                    "optimal force cannot be read from the run; pass the problem file (problem=...)")
        else:
            fopt[i] = 0.0
    return fopt


def _shared_candidates(shared: str | os.PathLike | None) -> list[Path]:
    if shared is not None:
        return [Path(shared).expanduser()]
    c = []
    if os.environ.get("PHYSINV_SHARED"):
        c.append(Path(os.environ["PHYSINV_SHARED"]))
    c += [Path.cwd().parent / "shared", Path.cwd() / "shared", Path(__file__).resolve().parents[4] / "shared"]
    return list(dict.fromkeys(c))


def resolve_run_inputs(summary_or_dir: Mapping[str, Any] | str | os.PathLike, *,
                       shared: str | os.PathLike | None = None, model: str | os.PathLike | None = None,
                       coordinates: str | os.PathLike | None = None,
                       external_loads: str | os.PathLike | None = None,
                       function_based_paths: str | os.PathLike | None = None) -> dict[str, Any]:
    """The OpenSim input files of a run (from its provenance) and the importer's settings.

    Explicit paths win. Provenance paths are used as they are when absolute and present; paths that
    start with ``shared/`` (the embedded demo trial) are looked up under ``shared`` (the folder holding
    ``data/opensim/...``), else ``$PHYSINV_SHARED``, ``../shared``, ``./shared`` and the folder beside the
    source checkout. A file whose sha256 differs from the provenance is used with a
    `PhysinvDataWarning`. Returns {model, coordinates, external_loads, function_based_paths (Path or
    None), settings (dict), body_mass_kg, warnings (list)}.
    """
    if isinstance(summary_or_dir, Mapping):
        summary, where = dict(summary_or_dir), "the run"
    else:
        d = Path(summary_or_dir)
        try:
            summary = json.loads((d / "summary.json").read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise PhysinvInputError(f"{d}: no readable summary.json ({exc}); give a complete physinv output folder") from None
        where = str(d)
    prov = summary.get("provenance") or {}
    inputs = prov.get("inputs") or {}
    msgs: list[str] = []
    explicit = dict(model=model, coordinates=coordinates, external_loads=external_loads,
                    function_based_paths=function_based_paths)
    found: dict[str, Path | None] = {}
    for role, given in explicit.items():
        if given is not None:
            found[role] = _file(given, role.replace("_", " "))
            continue
        rec = inputs.get(role)
        if not rec:
            found[role] = None
            continue
        p = _locate(str(rec["path"]), shared, Path(where) if where != "the run" else None)
        if p is None:
            if role == "function_based_paths":  # only needed for the force check
                msgs.append(f"function-based paths {rec['path']} (provenance of {where}) not found: the check of "
                            "the forces against physinv's own moment arms is skipped")
                found[role] = None
                continue
            looked = ", ".join(str(c) for c in _shared_candidates(shared))
            raise PhysinvInputError(
                f"{where}: the {role.replace('_', ' ')} file {rec['path']!r} recorded in its provenance was not found "
                + (f"(looked under the shared folder: {looked}). Pass --shared DIR (the folder holding "
                   "data/opensim/...), e.g. --shared ../shared, " if str(rec["path"]).startswith("shared/") else ". ")
                + "or the files themselves: --model M.osim --coordinates Q.sto --external-loads GRF.xml "
                  "[--function-based-paths F.xml]")
        if rec.get("sha256") and _sha256(p) != rec["sha256"]:
            msgs.append(f"{p}: sha256 differs from the one recorded when the run's problem was imported "
                        f"({rec['sha256'][:12]}...); the joint reactions may not match the run")
        found[role] = p
    if found["model"] is None or found["coordinates"] is None:
        raise PhysinvInputError(
            f"{where}: its problem records no OpenSim model/coordinates files (not imported from OpenSim?); pass "
            "--model M.osim --coordinates Q.sto [--external-loads GRF.xml]")
    if found["external_loads"] is None and "external_loads" in inputs and external_loads is None:
        raise PhysinvInputError(f"{where}: external loads file not found; pass --external-loads GRF.xml")
    for m in msgs:
        warnings.warn(m, PhysinvDataWarning, stacklevel=2)
    return dict(found, settings=dict(prov.get("settings") or {}), body_mass_kg=prov.get("body_mass_kg"),
                warnings=msgs)


def _locate(path: str, shared: str | os.PathLike | None, run_dir: Path | None) -> Path | None:
    p = Path(path).expanduser()
    if p.is_absolute():
        return p if p.is_file() else None
    parts = p.parts
    if parts and parts[0] == "shared":
        for root in _shared_candidates(shared):
            q = root.joinpath(*parts[1:])
            if q.is_file():
                return q.resolve()
        return None
    for base in [Path.cwd()] + ([run_dir] if run_dir is not None else []):
        q = base / p
        if q.is_file():
            return q.resolve()
    return None


# ----------------------------------------------------------------------------- main entry
def joint_reactions(
    model: str | os.PathLike | None,
    coordinates: str | os.PathLike | None,
    forces: Mapping[str, ForceSet] | str | os.PathLike,
    *,
    external_loads: str | os.PathLike | None = None,
    function_based_paths: str | os.PathLike | None = None,
    model_processing: str | None = None,
    joints: Sequence[str] = DEFAULT_JOINTS,
    express_in: str | Sequence[str] = "child",
    apply_on: str | Sequence[str] = "child",
    body_mass_kg: float | None = None,
    residuals: tuple[float, float, float] | None = None,
    reserves_optimal_force: float | None = None,
    extra_coordinate_actuators: Sequence[Mapping[str, Any]] | None = None,
    lowpass_hz: float | None = None,
    kinematics_window: tuple[float, float] | None = None,
    ground_forces: str | None = None,
    additional_actuators: Mapping[str, str] | None = None,
    shared: str | os.PathLike | None = None,
    problem: Any = None,
    exact_assembly: bool = False,
    timeout_s: float = 1800.0,
    keep_workdir: str | os.PathLike | None = None,
) -> JointReactionResult:
    """Hip, knee and ankle (any joints') reaction forces of force sets, by OpenSim's JointReaction.

    Parameters
    ----------
    model, coordinates : the ``.osim`` model and kinematics ``.sto``/``.mot`` the forces belong to. With a
        run folder as ``forces`` they may be None: its provenance names them (see `resolve_run_inputs`).
    forces : {method: (time [T] s, names [C], data [T, C])} with the model's muscle names (N) and actuator
        names (reserves, residuals, coordinate actuators: N·m | N) as columns; method names use letters,
        digits and '-'. Or a physinv output folder: ``physiological`` and ``classical`` (`forces_from_run`),
        with the import settings and inputs from its provenance. An unknown column or a missing muscle
        is an error; a missing non-muscle actuator applies no force (warned).
    external_loads : ExternalLoads ``.xml`` (ground reactions), as for the import.
    function_based_paths : the FunctionBasedPathSet the forces were computed with. It is NOT used for the
        reactions (the geometric paths are: a function-based path transmits no force through the joints)
        but for the check that the forces reproduce the motion with the moment arms physinv used.
    model_processing, residuals, reserves_optimal_force, extra_coordinate_actuators, lowpass_hz,
        kinematics_window, ground_forces : as `import_trial` (defaults: a run's provenance, else
        'mocoinverse', (250, 50, 1), 1.0, none, none, the forces' range ± 0.5 s, 'keep').
    joints : joint names of the model, or ``("auto",)`` (default, `DEFAULT_JOINTS`): its hip, knee and
        ankle joints, found in the worker by the coordinates they carry.
    express_in : frame of the components: 'child' (default), 'parent', 'ground' or a frame/body name;
        one for all joints or one per joint.
    apply_on : 'child' (default) or 'parent': the body the reported reaction acts on.
    body_mass_kg : for BW (default: the run's provenance, else the model's total mass).
    additional_actuators : {actuator name: coordinate} for actuators physinv added that the model lacks
        (``physinv run --reserves``); a run folder fills it in. Added as CoordinateActuators.
    shared : folder holding ``data/opensim/...`` for provenance paths starting with ``shared/``.
    problem : the run's `Problem` (or its file) for the classical actuators' optimal forces (run folders).
    exact_assembly : assemble every kinematics row with OpenSim's assembler, as MocoInverse does (and the
        importer with ``assembly="opensim"``; ~10 ms a row on the full-body model). Default False: when the
        model's only constraints are coordinate couplers, the coupled coordinates are computed from the
        coupler functions (the importer's default too): the same q to ~1e-8 rad;
        on the shared walking trial the reactions change by < 1e-5 N and the run takes ~15 s instead of ~50 s;
        only the force check's "function_based" residual grows (3e-7 -> 0.1 N, from the re-fitted splines'
        accelerations, which the reactions do not use).
    timeout_s : limit for the OpenSim worker process. keep_workdir : keep the worker's files (request,
        log, jr_setup.xml, jr_model.osim, jr_states.sto, jr_forces_*.sto, results) in this folder.
    """
    t_start = _time.perf_counter()
    msgs: list[str] = []
    settings: dict[str, Any] = {}
    prov_mass = None
    run_dir = None
    if isinstance(forces, (str, os.PathLike)):
        run_dir = Path(forces)
        sets, summary = forces_from_run(run_dir, problem=problem)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            inp = resolve_run_inputs(run_dir, shared=shared, model=model, coordinates=coordinates,
                                     external_loads=external_loads, function_based_paths=function_based_paths)
        for w in caught:
            _warn(msgs, str(w.message))
        model, coordinates = inp["model"], inp["coordinates"]
        external_loads, function_based_paths = inp["external_loads"], inp["function_based_paths"]
        settings, prov_mass = inp["settings"], inp["body_mass_kg"]
        if additional_actuators is None:
            # reserves physinv itself added (`physinv run --reserves`: reserve_<dof>) are not in the model
            dofs = list(summary.get("actuator_dofs") or [])
            act_names = list(sets["physiological"][1])[len(sets["physiological"][1]) - len(dofs):]
            additional_actuators = {a: d for a, d in zip(act_names, dofs) if a == f"reserve_{d}"}
    elif isinstance(forces, Mapping):
        sets = dict(forces)
    else:
        raise PhysinvInputError(f"forces must be a dict {{method: (time, names, data)}} or a physinv output folder, "
                                f"got {type(forces).__name__}")
    if not sets:
        raise PhysinvInputError("forces: no force sets given")
    model_p = _file(model, "model (.osim)")
    coords_p = _file(coordinates, "coordinates (kinematics .sto/.mot)")
    inputs = {"model": model_p, "coordinates": coords_p}
    if external_loads is not None:
        from physinv.io.grf import read_external_loads

        inputs["external_loads"] = _file(external_loads, "external loads (.xml)")
        data_p, _ = read_external_loads(inputs["external_loads"], warn=False)  # warned by prepare_external_loads
        inputs["external_loads_data"] = data_p.resolve()
    else:
        _warn(msgs, "no external_loads: the joint reactions contain no ground reaction forces and the pelvis "
                    "residuals carry the body weight. Pass the trial's ExternalLoads .xml.")
    if function_based_paths is not None:
        inputs["function_based_paths"] = _file(function_based_paths, "function-based paths (.xml)")

    # ---- settings: explicit > the run's provenance > importer defaults
    mp = model_processing or settings.get("model_processing") or "mocoinverse"
    if mp not in ("mocoinverse", "none"):
        raise PhysinvInputError(f"model_processing must be 'mocoinverse' or 'none', got {mp!r}")
    res_ = tuple(float(x) for x in (residuals or settings.get("residuals") or (250.0, 50.0, 1.0)))
    if len(res_) != 3:
        raise PhysinvInputError(f"residuals must be (rotational N·m, translational N, bound), got {residuals!r}")
    rof = float(reserves_optimal_force if reserves_optimal_force is not None
                else settings.get("reserves_optimal_force") or 1.0)
    extra = list(extra_coordinate_actuators if extra_coordinate_actuators is not None
                 else settings.get("extra_coordinate_actuators") or [])
    for e in extra:
        if not isinstance(e, Mapping) or not {"coordinate", "optimal_force", "min_control", "max_control", "name"} <= set(e):
            raise PhysinvInputError(f"extra_coordinate_actuators: {e!r}: need a dict with coordinate, optimal_force, "
                                    "min_control, max_control, name (CoordinateActuatorSpec.as_request())")
    lp = lowpass_hz if lowpass_hz is not None else settings.get("lowpass_hz")
    gf = ground_forces or settings.get("ground_forces") or "keep"

    # ---- force sets
    checked: dict[str, tuple[np.ndarray, list[str], np.ndarray]] = {}
    for name, fs in sets.items():
        if not _METHOD_RE.match(str(name)):
            raise PhysinvInputError(f"forces: method name {name!r} may hold only letters, digits and '-'")
        try:
            t, cols, X = fs
        except (TypeError, ValueError):
            raise PhysinvInputError(f"forces[{name!r}]: expected (time, names, data)") from None
        t = np.asarray(t, float).reshape(-1)
        X = np.asarray(X, float)
        cols = [str(c) for c in cols]
        if X.shape != (t.size, len(cols)):
            raise PhysinvInputError(f"forces[{name!r}]: data shape {X.shape}, expected (len(time), len(names)) = "
                                    f"({t.size}, {len(cols)})")
        if t.size < 1 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
            raise PhysinvInputError(f"forces[{name!r}]: time must be finite and strictly increasing (s)")
        if not np.all(np.isfinite(X)):
            i, j = np.argwhere(~np.isfinite(X))[0]
            raise PhysinvInputError(f"forces[{name!r}]: column {cols[j]!r} is NaN/inf at t = {t[i]:.6g} s")
        dup = sorted({c for c in cols if cols.count(c) > 1})
        if dup:
            raise PhysinvInputError(f"forces[{name!r}]: duplicated column(s) {dup}")
        checked[str(name)] = (t, cols, X)
    t_lo = min(float(v[0][0]) for v in checked.values())
    t_hi = max(float(v[0][-1]) for v in checked.values())
    window = kinematics_window if kinematics_window is not None else settings.get("kinematics_window")
    if window is None:
        window = (t_lo - 0.5, t_hi + 0.5)  # the importer's default padding (clipped to the file by the worker)
    window = [float(window[0]), float(window[1])]
    if t_lo < window[0] - 1e-9 or t_hi > window[1] + 1e-9:
        (a, c), (b, d) = distinct(t_lo, window[0], 6), distinct(t_hi, window[1], 6)
        raise PhysinvInputError(f"the forces cover {a}..{b} s, outside the kinematics window {c}..{d} s")

    joints = [str(j) for j in joints]
    if not joints or len(set(joints)) != len(joints):
        raise PhysinvInputError(f"joints must be distinct joint names, got {joints}")
    ex = [express_in] if isinstance(express_in, str) else [str(x) for x in express_in]
    on = [apply_on] if isinstance(apply_on, str) else [str(x) for x in apply_on]
    if any(o.lower() not in ("child", "parent") for o in on):
        raise PhysinvInputError(f"apply_on must be 'child' or 'parent' (one, or one per joint), got {apply_on!r}")
    if joints == ["auto"] and (len(ex) > 1 or len(on) > 1):
        raise PhysinvInputError("joints='auto' takes one express_in and one apply_on for all joints; name the joints "
                                "to give one per joint")
    for what, v in (("express_in", ex), ("apply_on", on)):
        if len(v) not in (1, len(joints)):
            raise PhysinvInputError(f"{what}: give one value or one per joint ({len(joints)}), got {len(v)}")

    if not opensim_available():
        raise OpenSimUnavailableError(
            "joint_reactions needs OpenSim (it runs in its own process): pip install \"physinv[opensim]\"")
    own_wd = keep_workdir is None
    wd = Path(tempfile.mkdtemp(prefix="physinv_jr_")) if own_wd else Path(keep_workdir)
    wd.mkdir(parents=True, exist_ok=True)
    try:
        loads = None
        if "external_loads" in inputs:
            from physinv.io.opensim.external_loads import prepare_external_loads

            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                loads = prepare_external_loads(inputs["external_loads"], model_p, coords_p, ground_forces=gf,
                                               workdir=wd, run_worker=run_worker, timeout_s=timeout_s).xml
            for w in caught:
                _warn(msgs, str(w.message))
        methods = []
        for k, (name, (t, cols, X)) in enumerate(checked.items()):
            p = write_table(wd / f"forces_in_{k}.sto", t, cols, X, name=f"physinv forces {name}")
            methods.append(dict(name=name, forces_file=str(p)))
        req = dict(
            kind="joint_reactions", model=str(model_p), coordinates=str(coords_p),
            external_loads=str(loads) if loads else None,
            function_based_paths=str(inputs["function_based_paths"]) if "function_based_paths" in inputs else None,
            model_processing=mp, residuals=list(res_), reserves_optimal_force=rof,
            extra_coordinate_actuators=extra, lowpass_hz=float(lp) if lp else None, kinematics_window=window,
            additional_actuators=[dict(name=str(a), coordinate=str(c)) for a, c in (additional_actuators or {}).items()],
            joints=joints, express_in=ex, apply_on=[o.lower() for o in on], methods=methods,
            exact_assembly=bool(exact_assembly), workdir=str(wd),
            output=str(wd / "worker_out.npz"), status=str(wd / "worker_status.json"))
        worker_s = run_worker(req, wd, timeout_s=timeout_s, show_log=not own_wd,
                              task=f"compute the joint reactions (model {model_p.name}, coordinates {coords_p.name})")
        with np.load(req["output"], allow_pickle=False) as z:
            res = {k: z[k] for k in z.files}
    finally:
        if own_wd:
            shutil.rmtree(wd, ignore_errors=True)
    info = json.loads(str(res.pop("worker_info")))
    for w in info.get("warnings", []):
        _warn(msgs, w)
    names = list(info["methods"])
    time_d = {m: res[f"time__{k}"] for k, m in enumerate(names)}
    force_d = {m: res[f"force__{k}"] for k, m in enumerate(names)}
    moment_d = {m: res[f"moment__{k}"] for k, m in enumerate(names)}

    # ---- the force check, per method
    coords = res["check_coordinates"].tolist()
    tau_max = np.max(np.abs(res["check_tau_id"]), axis=0)
    consistency: dict[str, Any] = {
        "what": "max |generalized force| (N·m or N) the forces leave unexplained at the measured accelerations "
                "(inverse dynamics with the model's actuators set to these forces, external loads applied); "
                "'function_based' = with the moment arms physinv used (~ its equilibrium residual), 'geometry' = "
                "with the geometric paths the joint reactions use (JointReaction turns it into extra acceleration)",
        "coordinates": coords, "max_abs_tau_id": tau_max.tolist()}
    for k, m in enumerate(names):
        d: dict[str, Any] = {}
        for variant in ("geometry", "function_based"):
            key = f"check_{variant}__{k}"
            if key in res:
                r = np.max(np.abs(res[key]), axis=0)
                j = int(np.argmax(r))
                d[variant] = dict(max_abs=r.tolist(), worst_coordinate=coords[j], worst_value=float(r[j]),
                                  worst_relative_to_tau_id=float(r[j] / tau_max[j]) if tau_max[j] > 0 else None)
        consistency[m] = d
    if body_mass_kg is not None:
        mass, src = float(body_mass_kg), "given"
    elif prov_mass is not None:
        mass, src = float(prov_mass), "the run's provenance (model total mass at import)"
    else:
        mass, src = float(info["body_mass"]), "the model's total mass"
    if not (math.isfinite(mass) and mass > 0):
        raise PhysinvInputError(f"body mass must be > 0 kg, got {mass!r}")
    from physinv import __version__ as physinv_version

    info_out = dict(
        created_utc=_dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"), physinv_version=physinv_version,
        opensim_version=info.get("opensim_version"), opensim_build=info.get("opensim_build"),
        run_dir=str(run_dir) if run_dir is not None else None,
        inputs={k: dict(path=str(v), sha256=_sha256(v)) for k, v in inputs.items()},
        settings=dict(model_processing=mp, residuals=list(res_), reserves_optimal_force=rof,
                      extra_coordinate_actuators=extra, lowpass_hz=lp, kinematics_window=window,
                      ground_forces=gf, additional_actuators=dict(additional_actuators or {}), express_in=ex, apply_on=on,
                      muscle_paths=info.get("muscle_paths"), kinematics_assembly=info.get("kinematics_assembly"),
                      model_total_mass_kg=info.get("body_mass")),
        opensim_labels={m: info["labels"][k][::9] for k, m in enumerate(names)},
        timings_s=dict(worker=worker_s, total=_time.perf_counter() - t_start, **info.get("timings_s", {})),
        warnings=msgs)
    return JointReactionResult(
        joints=tuple(info["joints"]), methods=tuple(names), time=time_d, force_N=force_d, moment_Nm=moment_d,
        on_body=tuple(info["on_body_names"]), frame=tuple(info["frame_names"]), body_mass_kg=mass,
        body_mass_source=src, consistency=consistency, info=info_out)


def joint_reactions_for_run(
    out_dir: str | os.PathLike,
    *,
    shared: str | os.PathLike | None = None,
    model: str | os.PathLike | None = None,
    coordinates: str | os.PathLike | None = None,
    external_loads: str | os.PathLike | None = None,
    function_based_paths: str | os.PathLike | None = None,
    joints: Sequence[str] = DEFAULT_JOINTS,
    express_in: str | Sequence[str] = "child",
    body_mass_kg: float | None = None,
    exact_assembly: bool = False,
    plot: bool = True,
    write: bool = True,
    timeout_s: float = 1800.0,
    keep_workdir: str | os.PathLike | None = None,
) -> JointReactionResult:
    """`joint_reactions` of a physinv output folder (physiological and classical inverse), written into
    it as joint_reactions.csv / .json (/ .png when ``plot``) unless ``write=False``."""
    out = Path(out_dir)
    res = joint_reactions(model, coordinates, out, external_loads=external_loads,
                          function_based_paths=function_based_paths, joints=joints, express_in=express_in,
                          body_mass_kg=body_mass_kg, shared=shared, exact_assembly=exact_assembly,
                          timeout_s=timeout_s, keep_workdir=keep_workdir)
    if write:
        write_joint_reactions(res, out, plot=plot)
    return res


def _warn(msgs: list[str], msg: str) -> None:
    msgs.append(msg)
    warnings.warn(msg, PhysinvDataWarning, stacklevel=3)


# ----------------------------------------------------------------------------- plot
_JOINT_KINDS = (("hip", "hip"), ("knee", "knee"), ("ankle", "ankle"))
#: physiological: broad, light; classical: thin dashed on top (they often nearly coincide)
_METHOD_STYLE = {"physiological": dict(ls="-", lw=2.8, alpha=0.5), "classical": dict(ls="--", lw=1.3, alpha=1.0)}
_OTHER_STYLE = dict(ls=":", lw=1.6, alpha=1.0)


def _style(method: str, secondary_side: bool) -> dict:
    st = dict(_METHOD_STYLE.get(method, _OTHER_STYLE))
    if secondary_side:
        st["alpha"] *= 0.45
    return st


def plot_joint_reactions(result_or_csv: Union[JointReactionResult, str, os.PathLike], ax: Any = None, *,
                         side: str = "r", methods: Sequence[str] | None = None, in_vivo_band: bool = True) -> Any:
    """Hip, knee and ankle contact (reaction) force in body weights vs time, one line per method
    (physiological solid, classical dashed). Returns the matplotlib Figure.

    ``result_or_csv``: a `JointReactionResult` or a joint_reactions.csv. With ``ax`` None: three panels
    (hip, knee, ankle) on a new Figure (no pyplot needed: ``fig.savefig(path)``); with an ``ax``: all
    three joints on it (hip, knee, ankle colours). ``side``: 'r', 'l' or 'both'. ``in_vivo_band``: shade
    the 1.8-3.0 BW peak knee contact force measured with instrumented implants.
    """
    res = result_or_csv if isinstance(result_or_csv, JointReactionResult) else JointReactionResult.from_csv(result_or_csv)
    if side not in ("r", "l", "both"):
        raise PhysinvInputError(f"side must be 'r', 'l' or 'both', got {side!r}")
    meths = list(methods) if methods is not None else list(res.methods)
    for m in meths:
        res._m(m)
    sides = ("r", "l") if side == "both" else (side,)

    def pick(kind: str, s: str) -> str | None:
        c = [j for j in res.joints if kind in j.lower() and j.lower().endswith("_" + s)]
        return c[0] if c else None

    colors = {"hip": "#1f77b4", "knee": "#d62728", "ankle": "#2ca02c"}
    if ax is None:
        from matplotlib.figure import Figure

        fig = Figure(figsize=(11.0, 3.4), layout="constrained")
        axes = fig.subplots(1, 3, sharey=True)
        ymax = IN_VIVO_KNEE_PEAK_BW[1] if in_vivo_band else 0.0
        for a, (kind, label) in zip(axes, _JOINT_KINDS):
            for s in sides:
                j = pick(kind, s)
                if j is None:
                    continue
                for m in meths:
                    y = res.resultant_bw(m, j)
                    ymax = max(ymax, float(np.nanmax(y)) if np.any(np.isfinite(y)) else 0.0)
                    a.plot(res.time[m], y, color=colors[kind], **_style(m, s != sides[0]),
                           label=f"{m} {j} (peak {np.nanmax(y):.2f} BW)")
            if kind == "knee" and in_vivo_band:
                a.axhspan(*IN_VIVO_KNEE_PEAK_BW, color="0.85", zorder=0, label="in vivo peak, implants (1.8-3.0 BW)")
            a.set_title(f"{label} contact force")
            a.set_xlabel("time (s)")
            a.grid(alpha=0.3)
            a.legend(fontsize=7, loc="upper right", frameon=False)
        axes[0].set_ylabel("resultant joint reaction (body weights)")
        axes[0].set_ylim(0.0, 1.45 * ymax if ymax > 0 else 1.0)  # room for the legends above the curves
        fig.suptitle(f"Joint reaction forces (OpenSim JointReaction), body mass {res.body_mass_kg:.4g} kg", fontsize=10)
        return fig
    for kind, _ in _JOINT_KINDS:
        for s in sides:
            j = pick(kind, s)
            if j is None:
                continue
            for m in meths:
                ax.plot(res.time[m], res.resultant_bw(m, j), color=colors[kind], **_style(m, s != sides[0]),
                        label=f"{j} {m}")
    if in_vivo_band:
        ax.axhspan(*IN_VIVO_KNEE_PEAK_BW, color="0.88", zorder=0, label="knee in vivo peak (1.8-3.0 BW)")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("joint reaction (body weights)")
    ax.legend(fontsize=7, frameon=False, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return ax.figure
