"""OpenSim side of the importer: with :mod:`~physinv.io.opensim.ik_worker` (C3D inverse kinematics,
request kind ``"inverse_kinematics"``), the only physinv modules that import ``opensim``.

Run as ``python -m physinv.io.opensim.worker request.json`` by `physinv.io.opensim.importer`, in a
process started with a clean environment (``opensim`` cannot share a process with ``casadi``).
Besides opensim it uses only the standard library, numpy and its numpy-only helpers in this package
(`constraints`, `paths`, `polynomial_paths`, `cache`, `progress`), reads the JSON request, and writes

* ``request["output"]``: an npz with every OpenSim-derived array (written atomically), and
* ``request["status"]``: a JSON file ``{"ok": true, ...}`` or ``{"ok": false, "error": "..."}``.

The processing reproduces ``shared/reference/scripts/export_bundle.py`` (OpenSim 4.6):

1. model: `physinv.io.opensim.processing` (MocoInverse's operators without their restrictions:
   residuals on the root joint's coordinates of any motion type, every Hill-type muscle class
   converted to DeGrooteFregly2016), or the model as is; optional function-based paths, extra
   ``CoordinateActuator`` s and an actuator file added before ``ModOpAddReserves``;
   or, when the request names an existing per-model cache entry, that processed model (`cache`);
2. kinematics: ``TableProcessor(...).processAndConvertToRadians(model)`` (optional
   ``TabOpLowPassFilter``), then dependent (coupled) coordinates recomputed from the independent
   ones: from the coupler functions, or with OpenSim's assembler row by row (`constraints`;
   ``assembly="opensim"`` = ``StatesTrajectory.createFromStatesTable(..., assemble=True)``'s numbers);
3. quintic ``GCVSplineSet`` of the assembled coordinates -> q, qdot, qddot on the grid;
4. muscle paths, once per model (cached): the coordinates each muscle spans and how to evaluate
   its moment arms (`paths`); per grid time: lengths, lengthening speeds and moment arms about the
   spanned coordinates (function-based path polynomials: all frames at once with numpy), and
   DeGrooteFregly2016 fiber quantities at activation 1;
5. inverse dynamics as ``InverseDynamicsTool`` computes it (``InverseDynamicsSolver`` with the
   external loads, actuators excluded), in this process, at the grid's q, qdot, qddot;
   coupled-coordinate forces folded onto the independent coordinate
   (``tau[ind] += tau[dep] * d dep / d ind``).

A cold import (empty cache) runs this module once per trial, so its fixed costs count. On
moco3dwalking (80 muscles, MocoInverse's 115-point grid, the shipped FunctionBasedPathSet; the same
request, each run with its own empty cache, interleaved, medians of 5) the worker process took
3.32 s of CPU with main ad5d228's worker and 2.35 s with this one at load 6-8 (2.79 s and 2.07 s,
medians of 3 against 8da719c, at load 5-7); the arrays and the cache entry are identical. What
changed: the model is processed in place (`processing.apply_operators`; OpenSim's ModelProcessor
copied the model twice per step), the muscle conversion and the residuals finalize the model once
instead of once per force, the fiber quantities of rigid-tendon muscles are read without realizing
Dynamics, and the process loads only what it uses (`physinv.io` and `physinv.io.opensim` export on
first use, no physinv.options; this module is imported from its bytecode,
`physinv.io.opensim.importer.worker_command`). Its own timers in the load-5-7 runs: model 0.57 s
(was 1.65 s), splines 0.23 s (OpenSim fits the GCV spline of each kinematics column, 1350 rows, at
its first evaluation), muscle paths 0.37 s (of which 0.21 s is ``computeMomentArm`` on the
geometric paths for the fit report, from a profile), inverse dynamics 0.25-0.42 s; Python, numpy
and opensim themselves ~0.45 s. `serve` runs it before its request is ready.
"""
from __future__ import annotations

import json
import os
import re
import sys
import tempfile
import time
import traceback

import numpy as np

from physinv.io.opensim import cache, paths, polynomial_paths, progress
from physinv.io.opensim.constraints import assemble_rows
from physinv.io.opensim.constraints import coord_of_label as _coord_of_label
from physinv.io.opensim.constraints import table_to_numpy as _table_to_numpy
from physinv.io.opensim import processing

#: output arrays with one row per grid time (a trial split across workers is joined along them)
TIME_ROW_KEYS = ("time", "q", "qdot", "qddot", "q_all", "qdot_all", "qddot_all", "tau_id", "tau_id_all", "lmt", "vmt",
                 "moment_arm", "norm_fiber_length", "norm_fiber_velocity", "cos_pennation", "fl_active", "fv",
                 "f_passive", "fmax_eff", "f_damping", "f_passive_tendon", "coupler_ddep_dind")

PARAMS = ["max_isometric_force", "optimal_fiber_length", "tendon_slack_length", "pennation_angle_at_optimal",
          "max_contraction_velocity", "activation_time_constant", "deactivation_time_constant",
          "tendon_strain_at_one_norm_force", "passive_fiber_strain_at_one_norm_force",
          "active_force_width_scale", "fiber_damping", "default_activation", "min_control", "max_control"]
FLAGS = ["ignore_tendon_compliance", "ignore_passive_fiber_force", "ignore_activation_dynamics"]


class WorkerInputError(Exception):
    """A problem with the inputs, reported to the parent as a PhysinvInputError message."""


def _atomic_savez(path: str, arrays: dict) -> None:
    d = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix=".worker.", suffix=".npz.tmp", dir=d)
    try:
        with os.fdopen(fd, "wb") as f:
            np.savez(f, **arrays)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _atomic_json(path: str, obj: dict) -> None:
    d = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix=".worker.", suffix=".json.tmp", dir=d)
    with os.fdopen(fd, "w") as f:
        json.dump(obj, f, indent=1, default=str)
    os.replace(tmp, path)


def _build_model(osim, req, info, warns):
    """The processed model (external loads NOT added): `physinv.io.opensim.processing.build_model`."""
    try:
        return processing.build_model(osim, req, info, warns)
    except processing.ProcessingError as e:
        raise WorkerInputError(str(e)) from None


def _uniform(osim, kin, where: str, warns: list):
    """The table on a uniform grid (median step, linear interpolation) if it is not uniform.

    OpenSim's low-pass filter resamples a non-uniform table at its *smallest* step: RRA output
    (gait10dof18musc) has integrator stamps 2e-5 s apart, which would make ~10^5 rows per second.
    """
    t = np.array(kin.getIndependentColumn(), dtype=float)
    d = np.diff(t)
    if d.size == 0 or (d.max() - d.min()) <= 1e-9 * max(1.0, abs(t[-1])):
        return kin
    dt = float(np.median(d))
    n = int(np.floor((t[-1] - t[0]) / dt + 1e-6)) + 1
    tu = t[0] + dt * np.arange(n)
    labels = list(kin.getColumnLabels())
    out = osim.TimeSeriesTable(osim.StdVectorDouble([float(x) for x in tu]))
    for lab in labels:
        x = kin.getDependentColumn(lab).to_numpy()
        out.appendColumn(lab, osim.Vector([float(v) for v in np.interp(tu, t, x)]))
    for key in kin.getTableMetaDataKeys():
        try:
            out.addTableMetaDataString(key, kin.getTableMetaDataAsString(key))
        except Exception:  # non-string metadata is not needed downstream
            pass
    from physinv.text import span

    warns.append(f"{where}: time stamps are not uniform (steps {span(d.min(), d.max(), unit='s')}); resampled "
                 f"linearly to a uniform {dt:.6g} s step before low-pass filtering (OpenSim's filter would "
                 "resample at the smallest step).")
    return out


def _model_for_request(osim, req, info, timings):
    """(model, state, cached meta or None): the processed model from the per-model cache entry when
    it exists, else built (`_build_model`)."""
    tic = time.perf_counter()
    entry = req.get("cache_entry")
    meta = None
    if entry and cache.is_complete(entry):
        with open(os.path.join(entry, "meta.json")) as f:
            meta = json.load(f)
        model = osim.Model(os.path.join(entry, "model.osim"))
        # An .osim file does not keep a muscle's control bounds (e.g. MocoInverse's 0.01 minimum
        # excitation) once they equal the class default on reload: restore them from the entry.
        acts = model.updActuators()
        for name, (lo, hi) in meta.get("controls", {}).items():
            act = osim.ScalarActuator.safeDownCast(acts.get(name))
            act.setMinControl(float(lo))
            act.setMaxControl(float(hi))
        info.update(meta.get("build_info", {}))
        info["cache"] = dict(status="hit", entry=entry)
    else:
        pw: list = []
        model = _build_model(osim, req, info, pw)
        info["processing_warnings"] = pw  # replayed on a cache hit (build_info)
        info["cache"] = dict(status="miss" if entry else "off", entry=entry)
    state = model.initSystem()
    timings["build_model"] = time.perf_counter() - tic
    return model, state, meta


def _store_in_cache(osim, req, model, meta, info) -> None:
    """Write the cache entry (atomically; a concurrent writer's equal entry wins)."""
    all_acts = model.getActuators()
    acts = [osim.ScalarActuator.safeDownCast(all_acts.get(i)) for i in range(all_acts.getSize())]
    controls = {a.getName(): [a.getMinControl(), a.getMaxControl()] for a in acts if a is not None}

    def fill(tmp):
        model.printToXML(os.path.join(tmp, "model.osim"))
        _atomic_json(os.path.join(tmp, "meta.json"), {**meta, "controls": controls})

    try:
        _, written = cache.write_entry(req["cache_root"], req["cache_key"], fill)
        info["cache"]["written"] = written
    except OSError as e:  # a read-only or full cache must not fail the import
        info["cache"]["error"] = f"could not write the cache entry: {e}"


def _time_constant_pairs(osim, model) -> list[list[float]]:
    """Distinct (activation, deactivation) time constants (s) of the model's DeGrooteFregly2016 muscles."""
    muscles = model.getMuscles()
    pairs = set()
    for i in range(muscles.getSize()):
        d = osim.DeGrooteFregly2016Muscle.safeDownCast(muscles.get(i))
        if d is not None:
            pairs.add((float(d.get_activation_time_constant()), float(d.get_deactivation_time_constant())))
    return sorted([list(p) for p in pairs])


#: the request entries `_model_for_request` reads: what a worker started before its request
#: (`serve`) is given first, to build the model while the parent reads the trial's files
MODEL_REQUEST_KEYS = ("model", "function_based_paths", *cache.MODEL_OPTIONS, "cache_root", "cache_key", "cache_entry",
                      "cache_desc", "log_level")


def model_request(req: dict) -> dict:
    """The entries of ``req`` that decide its processed model (`MODEL_REQUEST_KEYS`)."""
    return {k: req.get(k) for k in MODEL_REQUEST_KEYS}


def _prebuild(osim, pre: dict):
    """(model request, (model, state, meta, info, timings) or the exception the build raised)."""
    info, timings = {}, {}
    try:
        return pre, (*_model_for_request(osim, pre, info, timings), info, timings)
    except Exception as e:  # noqa: BLE001 - raised again with the request, where main reports it
        return pre, e


def run(req: dict, prebuilt=None) -> dict:
    """The import request ``req``; ``prebuilt`` (`serve`): the model built from a model request
    before ``req`` came, used when that request is ``req``'s `model_request`."""
    import opensim as osim

    osim.Logger.setLevelString(req.get("log_level", "error"))
    timings, info, warns = {}, {}, []
    progress.emit("model")
    if prebuilt is not None and prebuilt[0] == model_request(req):
        if isinstance(prebuilt[1], Exception):
            raise prebuilt[1]
        model, state, meta, info, timings = prebuilt[1]
        info["prestarted"] = True  # the model was built before the request came
    else:
        model, state, meta = _model_for_request(osim, req, info, timings)
    warns += info.get("processing_warnings", [])
    grid = np.asarray(req["grid"], dtype=float)
    # what the parent can start on now: its activation identification needs only the time constants
    # and the grid's rate (computed as physinv.problem.Problem.sample_rate does)
    progress.emit("kinematics", facts=dict(
        time_constants=_time_constant_pairs(osim, model),
        sample_rate_hz=1.0 / float((grid[-1] - grid[0]) / (grid.size - 1)) if grid.size > 1 else None))
    if req.get("rows"):  # one part of a trial split across workers: the same kinematics, these grid rows
        grid = grid[int(req["rows"][0]):int(req["rows"][1])]
    NT = grid.size

    # ---------------- kinematics: processed, then made consistent with the constraints
    tic = time.perf_counter()
    kin = osim.TableProcessor(req["coordinates"]).processAndConvertToRadians(model)
    if req.get("lowpass_hz"):
        kin = _uniform(osim, kin, req["coordinates"], warns)
        # = TabOpLowPassFilter: padded, 4th-order zero-phase IIR (Storage::lowpassIIR)
        osim.TableUtilities.filterLowpass(kin, float(req["lowpass_hz"]), True)
    if req.get("kinematics_window"):
        # assemble/spline only the rows within the window (long trials); the default is the
        # whole file, as MocoInverse and the reference export do
        ta, tb = (float(x) for x in req["kinematics_window"])
        times = np.array(kin.getIndependentColumn(), dtype=float)
        inside = np.flatnonzero((times >= ta - 1e-12) & (times <= tb + 1e-12))
        if inside.size < 6:
            raise WorkerInputError(f"{req['coordinates']}: fewer than 6 rows within {ta}..{tb} s")
        kin.trim(float(times[inside[0]]), float(times[inside[-1]]))
    coords_all = [model.getCoordinateSet().get(i) for i in range(model.getCoordinateSet().getSize())]
    all_names = [c.getName() for c in coords_all]
    all_paths = [c.getAbsolutePathString() for c in coords_all]
    kin_labels = list(kin.getColumnLabels())
    present = {_coord_of_label(lab): lab for lab in kin_labels}
    missing = [n for n, c in zip(all_names, coords_all) if n not in present and not c.isConstrained(state)
               and not c.get_locked()]
    if missing:
        warns.append(f"{req['coordinates']}: no column for free coordinate(s) {missing}; they are held at "
                     "their default values. Check the column names against the model.")
    try:
        tk, qk, info["assembly"] = assemble_rows(osim, model, state, kin, coords_all, req.get("assembly", "auto"),
                                                   progress=lambda i, n: progress.emit("assembly", i, n))
    except ValueError as e:
        raise WorkerInputError(f"{req['model']}: {e}") from None
    timings["assemble"] = time.perf_counter() - tic
    # how much assembly changed each file column (reports mislabelled dependent coordinates)
    _, _, Xk = _table_to_numpy(kin)
    changed = []
    for j, (n, c) in enumerate(zip(all_names, coords_all)):
        if n not in present:
            continue
        xf = Xk[:, kin_labels.index(present[n])]
        d = float(np.max(np.abs(xf - qk[:, j]))) if xf.size == qk.shape[0] else float("nan")
        changed.append(dict(coordinate=n, column=present[n], max_abs_change=d, dependent=bool(c.isConstrained(state)),
                            file_min=float(np.min(xf)), file_max=float(np.max(xf)),
                            assembled_min=float(np.min(qk[:, j])), assembled_max=float(np.max(qk[:, j]))))
    info["assembly_changes"] = changed
    del Xk

    tic = time.perf_counter()
    Q, QD, QDD = _splined(osim, all_paths, tk, qk, grid)
    free = [j for j, c in enumerate(coords_all) if not c.isConstrained(state) and not c.get_locked()]
    coord_names = [all_names[j] for j in free]
    mtype = {j: processing.coordinate_kind(osim, model, state, coords_all[j]) for j in range(len(coords_all))}
    coord_types = [mtype[j] for j in free]
    timings["splines"] = time.perf_counter() - tic

    model_couplers = _couplers(osim, model, strict=True)
    couplers = []
    for cpl in model_couplers:
        ji = all_names.index(cpl["independent"])
        dd = np.array([cpl["fn"](float(Q[i, ji])) for i in range(NT)])
        couplers.append(dict(dependent=cpl["dependent"], independent=cpl["independent"], ddep_dind=dd))

    # ---------------- muscle paths: per model (cached), then per frame
    progress.emit("muscle paths")
    tic = time.perf_counter()
    if meta is None and req.get("rows"):
        raise WorkerInputError("a trial split across workers needs the model's cache entry, which is gone; "
                               "import it again")
    if meta is None:
        # check poses: the model's default pose and two of the trial's frames
        poses = np.vstack([[c.getDefaultValue() for c in coords_all], Q[[NT // 3, (2 * NT) // 3]]])
        geometric = None
        if req.get("function_based_paths"):
            gmodel = osim.Model(req["model"])
            geometric = (gmodel, gmodel.initSystem())
        meta = dict(paths.analyse_paths(osim, model, state, coords_all, free, model_couplers, poses, geometric),
                    build_info={**{k: info[k] for k in ("welded_joints", "residuals", "muscle_conversion", "actuator_file")
                                   if k in info}, "processing_warnings": list(info.get("processing_warnings", []))},
                    key=req.get("cache_desc"),
                    created_utc=time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()))
        timings["analyse_paths"] = time.perf_counter() - tic
        if req.get("cache_entry"):
            _store_in_cache(osim, req, model, meta, info)
    spanning = paths.spanning_from_meta(meta, coord_names)
    added: dict[str, list[str]] = {}
    for m, c, r in spanning.added_numerically:
        added.setdefault(m, []).append(f"{c} ({r:.2g} m)")
    if added:
        warns.append(f"{len(added)} muscle(s) have moment arms (OpenSim's computeMomentArm) about coordinates their "
                     "path's bodies do not span, kept as OpenSim computes them (a path or wrapping defect?): "
                     + "; ".join(f"{m}: {', '.join(cs)}" for m, cs in added.items()))
    info["paths"] = {k: meta.get(k) for k in ("polynomial_vs_opensim", "fit_vs_geometric")}
    info["paths"]["moment_arms"] = sorted(set(spanning.method))
    info["paths"]["max_velocity_vs_computeMomentArm_m"] = spanning.max_velocity_vs_cma_m
    info["paths"]["n_spanned"] = int(sum(len(c) for c in spanning.coords))
    tic = time.perf_counter()
    muscles = model.getMuscles()
    M = muscles.getSize()
    mnames = [muscles.get(i).getName() for i in range(M)]
    dgf = [osim.DeGrooteFregly2016Muscle.safeDownCast(muscles.get(i)) for i in range(M)]
    not_dgf = [(mnames[i], muscles.get(i).getConcreteClassName()) for i in range(M) if dgf[i] is None]
    if not_dgf:
        warns.append(f"{len(not_dgf)} muscle(s) are not DeGrooteFregly2016Muscle (e.g. {not_dgf[:3]}): their "
                     "DGF-only parameters and the fiber quantities (norm_fiber_length ... f_passive_tendon) are "
                     "NaN; lengths, speeds and moment arms are valid. model_processing='mocoinverse' converts "
                     "them to DeGrooteFregly2016 with a rigid tendon.")
    compliant = [mnames[i] for i in range(M) if dgf[i] is not None and not dgf[i].get_ignore_tendon_compliance()]
    if compliant:
        warns.append(f"{len(compliant)} DeGrooteFregly2016 muscle(s) have a compliant tendon (e.g. {compliant[:3]}): "
                     "the fiber quantities assume the default normalized tendon force, not equilibrium.")
    par = {k: np.full(M, np.nan) for k in PARAMS}
    flags = {k: np.zeros(M, bool) for k in FLAGS}
    for i in range(M):
        mu, d = muscles.get(i), dgf[i]
        par["max_isometric_force"][i] = mu.getMaxIsometricForce()
        par["optimal_fiber_length"][i] = mu.getOptimalFiberLength()
        par["tendon_slack_length"][i] = mu.getTendonSlackLength()
        par["pennation_angle_at_optimal"][i] = mu.getPennationAngleAtOptimalFiberLength()
        par["max_contraction_velocity"][i] = mu.getMaxContractionVelocity()
        par["min_control"][i] = mu.getMinControl()
        par["max_control"][i] = mu.getMaxControl()
        flags["ignore_tendon_compliance"][i] = bool(mu.get_ignore_tendon_compliance())
        flags["ignore_activation_dynamics"][i] = bool(mu.get_ignore_activation_dynamics())
        if d is not None:
            par["activation_time_constant"][i] = d.get_activation_time_constant()
            par["deactivation_time_constant"][i] = d.get_deactivation_time_constant()
            par["tendon_strain_at_one_norm_force"][i] = d.get_tendon_strain_at_one_norm_force()
            par["passive_fiber_strain_at_one_norm_force"][i] = d.get_passive_fiber_strain_at_one_norm_force()
            par["active_force_width_scale"][i] = d.get_active_force_width_scale()
            par["fiber_damping"][i] = d.get_fiber_damping()
            par["default_activation"][i] = d.get_default_activation()
            flags["ignore_passive_fiber_force"][i] = bool(d.get_ignore_passive_fiber_force())
    LMN, VMN, COSA = np.zeros((NT, M)), np.zeros((NT, M)), np.zeros((NT, M))
    FL, FV, FP = np.zeros((NT, M)), np.zeros((NT, M)), np.zeros((NT, M))
    use_dgf = [(i, d) for i, d in enumerate(dgf) if d is not None]
    for i, d in use_dgf:
        d.setActivation(state, 1.0)

    report_at = progress.steps(NT)

    # With rigid tendons every quantity read below is a function of the path's length and speed
    # (DeGrooteFregly2016's length info at Position, velocity info at Velocity; activation does not
    # enter them): realizing Dynamics (every force of the model: 1 ms a frame on moco3dwalking) is
    # needed only for a compliant tendon, whose fiber velocity comes from the state derivatives.
    dynamics = bool(compliant)

    def fiber_quantities(it):  # the model is realized to Velocity at frame it
        if it in report_at:
            progress.emit("muscles", it + 1, NT)
        if dynamics:
            model.realizeDynamics(state)
        for i, d in use_dgf:
            LMN[it, i] = d.getNormalizedFiberLength(state)
            VMN[it, i] = d.getNormalizedFiberVelocity(state)
            COSA[it, i] = d.getCosPennationAngle(state)
            FL[it, i] = d.getActiveForceLengthMultiplier(state)
            FV[it, i] = d.getForceVelocityMultiplier(state)
            FP[it, i] = d.getPassiveForceMultiplier(state)

    evaluator = paths.PathEvaluator(osim, model, state, coords_all, free, model_couplers)
    if meta.get("polynomials") is not None:
        # polynomial paths: lengths, speeds and moment arms for all frames at once (numpy); OpenSim
        # only for the fiber quantities
        LMT, VMT, R = polynomial_paths.evaluate(paths.polynomials_for(meta["polynomials"], all_names), free, Q, QD)
        info["paths"]["evaluation"] = "polynomials (numpy)"
        if use_dgf:
            for it in range(NT):
                evaluator.set_pose(Q[it], QD[it], grid[it])
                model.realizeVelocity(state)
                fiber_quantities(it)
    else:
        LMT, VMT, R = evaluator.evaluate(Q, QD, grid, spanning, fiber_quantities if use_dgf else None)
        info["paths"]["evaluation"] = "OpenSim paths, spanned coordinates only"
    for i in range(M):
        if dgf[i] is None:  # other muscle models: their fiber state is not defined by q alone
            for X in (LMN, VMN, COSA, FL, FV, FP):
                X[:, i] = np.nan
    F0 = par["max_isometric_force"][None, :]
    FMAX_EFF = F0 * FL * FV * COSA
    damping = np.nan_to_num(par["fiber_damping"], nan=0.0)[None, :]
    FDAMP = F0 * COSA * damping * VMN
    FPAS_T = F0 * COSA * FP * (~flags["ignore_passive_fiber_force"])[None, :]
    timings["muscle_loop"] = time.perf_counter() - tic

    # ---------------- CoordinateActuators (residuals, reserves, torque actuators)
    acts = []
    for k in range(model.getActuators().getSize()):
        ca = osim.CoordinateActuator.safeDownCast(model.getActuators().get(k))
        if ca is None:
            continue
        acts.append(dict(name=ca.getName(), coordinate=ca.get_coordinate(), optimal_force=ca.getOptimalForce(),
                         min_control=ca.getMinControl(), max_control=ca.getMaxControl(),
                         is_reserve=bool(re.search(r"(^|_)reserve(_|$)", ca.getName()))))

    # ---------------- inverse dynamics (InverseDynamicsTool's computation, in this process)
    progress.emit("inverse dynamics")
    tic = time.perf_counter()
    body_mass = float(model.getTotalMass(state))  # before the system is rebuilt with the external loads
    TAU_ALL = _net_generalized_forces(osim, model, Q, QD, QDD, grid, req.get("external_loads"))
    TAU = TAU_ALL[:, free].copy()
    for c in couplers:
        TAU[:, coord_names.index(c["independent"])] += TAU_ALL[:, all_names.index(c["dependent"])] * c["ddep_dind"]
    timings["inverse_dynamics"] = time.perf_counter() - tic
    roots = []
    for k in range(model.getJointSet().getSize()):
        jnt = model.getJointSet().get(k)
        if jnt.getParentFrame().findBaseFrame().getName() == model.getGround().getName():
            roots += [jnt.get_coordinates(i).getName() for i in range(jnt.numCoordinates())]
    info.update(root_coordinates=roots, have_external_loads=bool(req.get("external_loads")), opensim_version=osim.__version__,
                opensim_build=osim.GetVersionAndDate(), body_mass=body_mass,
                kinematics_time=[float(tk[0]), float(tk[-1]), int(tk.size)], timings_s=timings,
                all_coord_types=[mtype[j] for j in range(len(coords_all))], actuators=acts,
                muscle_classes=sorted({muscles.get(i).getConcreteClassName() for i in range(M)}))
    arrays = dict(
        time=grid, coord_names=np.array(coord_names), coord_types=np.array(coord_types),
        q=Q[:, free], qdot=QD[:, free], qddot=QDD[:, free],
        all_coord_names=np.array(all_names), q_all=Q, qdot_all=QD, qddot_all=QDD,
        tau_id=TAU, tau_id_all=TAU_ALL,
        muscle_names=np.array(mnames), lmt=LMT, vmt=VMT, moment_arm=R,
        norm_fiber_length=LMN, norm_fiber_velocity=VMN, cos_pennation=COSA,
        fl_active=FL, fv=FV, f_passive=FP, fmax_eff=FMAX_EFF, f_damping=FDAMP, f_passive_tendon=FPAS_T,
        **{"param_" + k: v for k, v in par.items()},
        **{"flag_" + k: v for k, v in flags.items()},
        act_names=np.array([a["name"] for a in acts], dtype=str),
        act_coordinate=np.array([a["coordinate"] for a in acts], dtype=str),
        act_optimal_force=np.array([a["optimal_force"] for a in acts], dtype=float),
        act_min_control=np.array([a["min_control"] for a in acts], dtype=float),
        act_max_control=np.array([a["max_control"] for a in acts], dtype=float),
        act_is_reserve=np.array([a["is_reserve"] for a in acts], dtype=bool),
        coupler_dependent=np.array([c["dependent"] for c in couplers], dtype=str),
        coupler_independent=np.array([c["independent"] for c in couplers], dtype=str),
        coupler_ddep_dind=(np.array([c["ddep_dind"] for c in couplers]).T if couplers else np.zeros((NT, 0))),
    )
    info["warnings"] = warns
    arrays["worker_info"] = np.array(json.dumps(info, default=str))
    return arrays


# ============================================================================= joint reactions
# Request kind "joint_reactions" (physinv.io.opensim.joint_reactions): OpenSim's AnalyzeTool with one
# JointReaction analysis per force set ("method"), on the model processed as the importer did but
# with its GEOMETRIC muscle paths (a FunctionBasedPath applies its tension as generalized forces,
# so no muscle force would pass through the joints), the kinematics assembled and splined as the
# importer did, and the ExternalLoads.

def _str_array(osim, items):
    a = osim.ArrayStr()
    for x in items:
        a.append(str(x))
    return a


def _add_missing_actuators(osim, model, extra: list, where: str) -> list[str]:
    """CoordinateActuators (optimal force 1, so force = override) for actuators physinv added that
    the model lacks (``physinv run --reserves``); returns the names added."""
    have = {model.getActuators().get(i).getName() for i in range(model.getActuators().getSize())}
    cset = model.getCoordinateSet()
    added = []
    for e in extra:
        if e["name"] in have:
            continue
        if not cset.contains(e["coordinate"]):
            raise WorkerInputError(
                f"{where}: actuator {e['name']!r} acts on coordinate {e['coordinate']!r}, which is not in the model")
        ca = osim.CoordinateActuator(e["coordinate"])
        ca.setName(e["name"])
        ca.setOptimalForce(1.0)
        model.addForce(ca)
        added.append(e["name"])
    if added:
        model.finalizeConnections()
    return added


def _actuator_columns(labels: list, actuators: list, muscles: set, where: str, warns: list) -> dict:
    """Map of actuator -> column index of a forces table; unknown columns and missing muscles are errors,
    missing non-muscle actuators get zero force (warned)."""
    unknown = [c for c in labels if c not in set(actuators)]
    if unknown:
        import difflib

        hints = {c: difflib.get_close_matches(c, actuators, n=1) for c in unknown[:5]}
        hint = "; ".join(f"{c!r} (did you mean {h[0]!r}?)" if h else repr(c) for c, h in hints.items())
        raise WorkerInputError(
            f"{where}: column(s) not among the model's {len(actuators)} actuators: {hint}"
            + (f" and {len(unknown) - 5} more" if len(unknown) > 5 else "")
            + ". Columns must be the model's muscle and actuator names (as in physinv's forces.sto and "
              "actuator_forces.sto), on the model processed like the import (model_processing, residuals, reserves).")
    missing = [a for a in actuators if a not in labels]
    miss_mus = [a for a in missing if a in muscles]
    if miss_mus:
        raise WorkerInputError(f"{where}: no column for muscle(s) {miss_mus[:8]}"
                               + (f" and {len(miss_mus) - 8} more" if len(miss_mus) > 8 else "")
                               + "; every muscle of the model needs its force (N)")
    if missing:
        warns.append(f"{where}: no column for actuator(s) {missing[:8]}"
                     + (f" and {len(missing) - 8} more" if len(missing) > 8 else "")
                     + "; they apply zero force in the joint-reaction analysis")
    return {a: labels.index(a) for a in actuators if a in labels}


def _spline_kinematics(osim, model, state, req, times, warns):
    """q, qdot, qddot [T, all coordinates] at ``times``: the importer's kinematics processing
    (TableProcessor to radians, optional low-pass, the same window, assembly, quintic GCV splines)."""
    kin = osim.TableProcessor(req["coordinates"]).processAndConvertToRadians(model)
    if req.get("lowpass_hz"):
        kin = _uniform(osim, kin, req["coordinates"], warns)
        osim.TableUtilities.filterLowpass(kin, float(req["lowpass_hz"]), True)
    tfile = np.array(kin.getIndependentColumn(), dtype=float)
    ta, tb = (float(x) for x in (req.get("kinematics_window") or (tfile[0], tfile[-1])))
    inside = np.flatnonzero((tfile >= ta - 1e-12) & (tfile <= tb + 1e-12))
    if inside.size < 6:
        raise WorkerInputError(f"{req['coordinates']}: fewer than 6 rows within {ta}..{tb} s")
    kin.trim(float(tfile[inside[0]]), float(tfile[inside[-1]]))
    tk = np.array(kin.getIndependentColumn(), dtype=float)
    if times[0] < tk[0] - 1e-9 or times[-1] > tk[-1] + 1e-9:
        raise WorkerInputError(
            f"the forces cover {times[0]:.6g}..{times[-1]:.6g} s but the kinematics used span "
            f"{tk[0]:.6g}..{tk[-1]:.6g} s ({req['coordinates']}); cut the forces to the kinematics")
    coords_all = [model.getCoordinateSet().get(i) for i in range(model.getCoordinateSet().getSize())]
    present = {_coord_of_label(lab) for lab in kin.getColumnLabels()}
    missing = [c.getName() for c in coords_all if c.getName() not in present and not c.isConstrained(state)
               and not c.get_locked()]
    if missing:
        warns.append(f"{req['coordinates']}: no column for free coordinate(s) {missing}; they are held at "
                     "their default values")
    tk, qk, assembly_method = assemble_rows(osim, model, state, kin, coords_all,
                                            "opensim" if req.get("exact_assembly") else "auto")
    Q, QD, QDD = _splined(osim, [c.getAbsolutePathString() for c in coords_all], tk, qk, times)
    return coords_all, Q, QD, QDD, assembly_method


def _splined(osim, paths, tk, qk, times):
    """q, qdot, qddot [len(times), len(paths)] from the assembled coordinates qk [len(tk), len(paths)]
    through quintic GCV splines (OpenSim's GCVSplineSet, as MocoInverse's PositionMotion)."""
    assembled = osim.TimeSeriesTable(osim.StdVectorDouble(list(tk)))
    for j, p in enumerate(paths):
        assembled.appendColumn(p + "/value", osim.Vector(list(qk[:, j])))
    splines = osim.GCVSplineSet(assembled)
    d1, d2 = osim.StdVectorInt([0]), osim.StdVectorInt([0, 0])
    Q = np.zeros((len(times), len(paths)))
    QD, QDD = np.zeros_like(Q), np.zeros_like(Q)
    for j, p in enumerate(paths):
        f = splines.get(p + "/value")
        for i, t in enumerate(times):
            x = osim.Vector(1, float(t))
            Q[i, j], QD[i, j], QDD[i, j] = f.calcValue(x), f.calcDerivative(d1, x), f.calcDerivative(d2, x)
    return Q, QD, QDD


def _with_external_loads(osim, model_or_path, xml, times):
    """(model, state, data): a model (from a Model or an .osim path) with the ExternalForces of
    ``xml`` for evaluation at ``times`` (`_add_external_forces`; keep ``data`` alive while the
    model is used) and its initialized state."""
    model = osim.Model(model_or_path) if isinstance(model_or_path, str) else model_or_path
    data = _add_external_forces(osim, model, xml, np.asarray(times, dtype=float))
    return model, model.initSystem(), data


class _FrameInverseDynamics:
    """OpenSim's ``InverseDynamicsSolver`` frame by frame: the generalized forces (N·m or N, one per
    coordinate, in the model's coordinate order) that the model's applied forces leave for the given
    q, qdot (set per coordinate, constraints not enforced, as InverseDynamicsTool) and qddot."""

    def __init__(self, osim, model, state):
        self.osim, self.state = osim, state
        self.coords = [model.getCoordinateSet().get(i) for i in range(model.getCoordinateSet().getSize())]
        self.nu = state.getNU()
        self.uidx = []
        for c in self.coords:  # the mobility index of each coordinate
            state.updU().setToZero()
            c.setSpeedValue(state, 1.0)
            u = state.getU().to_numpy()
            self.uidx.append(int(np.argmax(np.abs(u))) if np.abs(u).max() > 0.5 else -1)
        state.updU().setToZero()
        self.solver = osim.InverseDynamicsSolver(model)

    def set_pose(self, t: float, q, qd) -> None:
        self.state.setTime(float(t))
        for j, c in enumerate(self.coords):
            c.setValue(self.state, float(q[j]), False)
            c.setSpeedValue(self.state, float(qd[j]))

    def solve(self, qdd) -> np.ndarray:
        """Generalized forces [coordinates] at the pose set last, for accelerations qdd [coordinates]."""
        udot = self.osim.Vector(self.nu, 0.0)
        for j, ui in enumerate(self.uidx):
            if ui >= 0:
                udot.set(ui, float(qdd[j]))
        tau = self.solver.solve(self.state, udot).to_numpy()
        return np.array([tau[ui] if ui >= 0 else 0.0 for ui in self.uidx])


def _net_generalized_forces(osim, model, Q, QD, QDD, times, external_loads) -> np.ndarray:
    """InverseDynamicsTool's result, computed in this process: the net generalized forces
    [len(times), all coordinates] (N·m or N) with every actuator excluded and the ExternalLoads of
    ``external_loads`` applied, at q, qdot, qddot [len(times), all coordinates]. The tool would
    re-read the model from a file (~1 s for 80 muscles) and interpolate its results linearly from
    the kinematics rows; here the grid is solved directly: the same numbers at grid times that are
    kinematics rows (within 1e-8 N·m), the inverse dynamics of the grid's own q, qdot, qddot between
    them (e.g. MocoInverse's Hermite–Simpson grid on moco3dwalking: up to 0.83 N from the
    interpolated values, at heel strike). The model's system is rebuilt: states made before this
    call are invalid after it."""
    acts = model.updActuators()
    for i in range(acts.getSize()):  # = InverseDynamicsTool's excluded force group "Actuators"
        acts.get(i).set_appliesForce(False)
    model, state, data = _with_external_loads(osim, model, external_loads, times)  # noqa: F841 (data: kept alive)
    frames = _FrameInverseDynamics(osim, model, state)
    tau = np.zeros((len(times), len(frames.coords)))
    for i, t in enumerate(times):
        frames.set_pose(t, Q[i], QD[i])
        tau[i] = frames.solve(QDD[i])
    return tau


# OpenSim's GCVSpline costs O(rows) per evaluation: a 2 kHz force file of 4778 rows costs 2.4 ms
# per frame for two feet, 20x the inverse dynamics itself. The ExternalForces only need their data
# at the solved times, so they get a Storage of fewer rows (see `_add_external_forces`).
EXTERNAL_LOADS_PAD_S = 0.1


def _add_external_forces(osim, model, xml, times):
    """Add the ExternalForces of the ExternalLoads file ``xml`` to ``model`` for evaluation at
    ``times`` (s) only. Their data: the rows at ``times`` when every time is a data row (the
    interpolating cubic spline through them equals the data there, like the spline through all
    rows); else the rows within ``times`` +- `EXTERNAL_LOADS_PAD_S` (the spline forgets the
    dropped rows within a few knots). Either way tau_id stays within 1e-8 N·m of
    InverseDynamicsTool on the whole file (tests/io/test_importer_reference.py). Returns the
    Storage the forces reference (keep it alive while the model is used); ``None`` without ``xml``."""
    if not xml:
        return None
    xml = os.path.abspath(xml)
    cwd = os.getcwd()
    try:  # the data file is resolved relative to the .xml, as OpenSim's tools do
        os.chdir(os.path.dirname(xml))
        loads = osim.ExternalLoads(xml, True)
        data = osim.Storage(os.path.abspath(loads.getDataFileName()))
    finally:
        os.chdir(cwd)
    tdata = np.array([data.getStateVector(i).getTime() for i in range(data.getSize())])
    rows = np.searchsorted(tdata, times).clip(1, tdata.size - 1)
    rows -= (times - tdata[rows - 1]) < (tdata[rows] - times)  # the nearest row
    if tdata.size > 3 and np.all(np.abs(tdata[rows] - times) <= 1e-9) and np.unique(rows).size > 3:
        kept = osim.Storage()
        kept.setName(data.getName())
        kept.setColumnLabels(data.getColumnLabels())
        for i in np.unique(rows):
            kept.append(data.getStateVector(int(i)))
        data = kept
    else:
        data.crop(max(tdata[0], float(times[0]) - EXTERNAL_LOADS_PAD_S),
                  min(tdata[-1], float(times[-1]) + EXTERNAL_LOADS_PAD_S))
    for i in range(loads.getSize()):
        force = loads.get(i).clone()
        force.setDataSource(data)
        model.addForce(force)
    return data


def _generalized_residuals(osim, model, state, coords_all, Q, QD, QDD, times, method_forces, couplers):
    """For each force set: max |tau| [free coordinates] of the generalized forces that the model's
    actuators with these forces (plus external loads and passive forces) leave unexplained at the
    measured accelerations (InverseDynamicsSolver; coupled coordinates folded); plus ``None`` = no
    actuator force (the net joint moments from inverse dynamics) as the scale."""
    acts = model.getActuators()
    sacts = [osim.ScalarActuator.safeDownCast(acts.get(i)) for i in range(acts.getSize())]
    names = [acts.get(i).getName() for i in range(acts.getSize())]
    all_names = [c.getName() for c in coords_all]
    free = [j for j, c in enumerate(coords_all) if not c.isConstrained(state) and not c.get_locked()]
    frames = _FrameInverseDynamics(osim, model, state)
    for a in sacts:
        if a is not None:
            a.overrideActuation(state, True)
    out = {}
    for key, (tm, F) in method_forces.items():  # F: {actuator: values at tm}
        rows = [int(np.argmin(np.abs(times - t))) for t in tm]
        R = np.zeros((len(rows), len(free)))
        for k, i in enumerate(rows):
            frames.set_pose(times[i], Q[i], QD[i])
            for a, n in zip(sacts, names):
                if a is not None:
                    a.setOverrideActuation(state, float(F[n][k]) if (F is not None and n in F) else 0.0)
            tau_all = frames.solve(QDD[i])
            r = tau_all[free].copy()
            for cpl in couplers:
                if cpl["independent"] in all_names and cpl["dependent"] in all_names:
                    jd, ji = all_names.index(cpl["dependent"]), all_names.index(cpl["independent"])
                    if ji in free:
                        r[free.index(ji)] += tau_all[jd] * cpl["fn"](float(Q[i, ji]))
            R[k] = r
        out[key] = R
    return [all_names[j] for j in free], out


def _couplers(osim, model, strict: bool = False):
    """The model's coordinate couplers: dependent, independent and fn(x) = d(dependent)/d(independent)
    at independent value x. Couplers with several independent coordinates raise when ``strict``
    (joint moments cannot be folded), else they are skipped."""
    d1 = osim.StdVectorInt([0])
    out = []
    cs = model.getConstraintSet()
    for k in range(cs.getSize()):
        cc = osim.CoordinateCouplerConstraint.safeDownCast(cs.get(k))
        if cc is None:
            continue
        ind = cc.getIndependentCoordinateNames()
        if ind.getSize() != 1:
            if strict:
                raise WorkerInputError(f"CoordinateCouplerConstraint {cc.getName()!r}: {ind.getSize()} independent "
                                       "coordinates; only one is supported for folding joint moments")
            continue
        fn = cc.getFunction()
        out.append(dict(dependent=cc.getDependentCoordinateName(), independent=ind.get(0),
                        fn=lambda x, fn=fn: fn.calcDerivative(d1, osim.Vector(1, x))))
    return out


GAIT_JOINT_COORDINATES = (("hip_flexion", "hip"), ("knee_angle", "knee"), ("ankle_angle", "ankle"))


def _gait_joints(jset, model_path: str) -> tuple:
    """(joints, missing): the hip, knee and ankle joints of each side (right first), the joints carrying
    the coordinates hip_flexion_<s>, knee_angle_<s> (not a coupled _beta) and ankle_angle_<s>,
    whatever their names; and the ones the model lacks."""
    carried = {}
    for i in range(jset.getSize()):
        j = jset.get(i)
        carried[j.getName()] = [j.get_coordinates(k).getName() for k in range(j.numCoordinates())]
    out, missing = [], []
    for side in ("r", "l"):
        for stem, what in GAIT_JOINT_COORDINATES:
            hit = [jn for jn, cs in carried.items()
                   if any(c.startswith(stem) and c.endswith("_" + side) and "beta" not in c for c in cs)]
            if hit:
                out.append(hit[0])
            else:
                missing.append(f"{what} ({stem}_{side})")
    if not out:
        raise WorkerInputError(f"model {model_path} has no joint carrying hip_flexion_r/l, knee_angle_r/l or "
                               f"ankle_angle_r/l; give the joints (--joints J1,J2,...). Its joints and coordinates: "
                               f"{carried}")
    return out, missing


def run_joint_reactions(req: dict) -> dict:
    """AnalyzeTool + JointReaction for each force set of ``req["methods"]`` (see the section comment)."""
    import opensim as osim

    osim.Logger.setLevelString(req.get("log_level", "error"))
    timings, info, warns = {}, {}, []
    wd = req["workdir"]
    tic = time.perf_counter()
    geo_req = dict(req, function_based_paths=None)
    model = _build_model(osim, geo_req, info, warns)
    added = _add_missing_actuators(osim, model, req.get("additional_actuators") or [], req["model"])
    state = model.initSystem()
    timings["build_model"] = time.perf_counter() - tic

    # ---- joints and frames
    jset = model.getJointSet()
    jnames = [jset.get(i).getName() for i in range(jset.getSize())]
    joints = list(req["joints"])
    if joints == ["auto"]:
        joints, missing = _gait_joints(jset, req["model"])  # the result's table names the joints found
        if missing:
            warns.append(f"model {req['model']} has no joint carrying {', '.join(missing)}: not analysed")
    bad = [j for j in joints if j not in jnames]
    if bad:
        raise WorkerInputError(f"joint(s) {bad} are not in model {req['model']}; its joints are {jnames}")

    def per_joint(x, what):
        x = [x] if isinstance(x, str) else list(x)
        if len(x) == 1:
            x = x * len(joints)
        if len(x) != len(joints):
            raise WorkerInputError(f"{what}: give one entry or one per joint ({len(joints)}), got {len(x)}")
        return x

    on_body = [s.lower() for s in per_joint(req.get("apply_on", "child"), "apply_on")]
    if any(s not in ("child", "parent") for s in on_body):
        raise WorkerInputError(f"apply_on must be 'child' or 'parent', got {on_body}")
    frames, frame_names, body_names = [], [], []
    for j, ex, on in zip(joints, per_joint(req.get("express_in", "child"), "express_in"), on_body):
        jnt = jset.get(j)
        body = (jnt.getChildFrame() if on == "child" else jnt.getParentFrame()).findBaseFrame()
        body_names.append(body.getName())
        key = ex.lower()
        if key in ("child", "parent"):
            fr = (jnt.getChildFrame() if key == "child" else jnt.getParentFrame()).findBaseFrame()
            frames.append(fr.getAbsolutePathString())
            frame_names.append(fr.getName())
        elif key == "ground":
            frames.append(model.getGround().getAbsolutePathString())
            frame_names.append(model.getGround().getName())
        else:
            path = ex if ex.startswith("/") else None
            if path is None:
                for cand in ("/bodyset/" + ex, "/" + ex):
                    if model.hasComponent(cand):
                        path = cand
                        break
            if path is None or not model.hasComponent(path):
                raise WorkerInputError(f"express_in {ex!r} (joint {j!r}) is neither child/parent/ground nor a frame "
                                       f"of model {req['model']}")
            frames.append(path)
            frame_names.append(path.rstrip("/").split("/")[-1])

    # ---- force sets -> OpenSim forces files (exactly the model's actuators, in model order: JointReaction
    # reads the first nA columns and indexes them by name, so extra or reordered columns would be misread)
    acts = model.getActuators()
    anames = [acts.get(i).getName() for i in range(acts.getSize())]
    muscles = {model.getMuscles().get(i).getName() for i in range(model.getMuscles().getSize())}
    methods, method_forces, all_t = [], {}, []
    for m in req["methods"]:
        tab = osim.TimeSeriesTable(m["forces_file"])
        tm, labels, X = _table_to_numpy(tab)
        cols = _actuator_columns(labels, anames, muscles, f"forces of {m['name']!r} ({m['forces_file']})", warns)
        if not np.all(np.isfinite(X)):
            i, j = np.argwhere(~np.isfinite(X))[0]
            raise WorkerInputError(f"forces of {m['name']!r}: column {labels[j]!r} is NaN/inf at t = {tm[i]:.6g} s")
        out_t = osim.TimeSeriesTable(osim.StdVectorDouble([float(t) for t in tm]))
        F = {}
        for a in anames:
            v = X[:, cols[a]] if a in cols else np.zeros(tm.size)
            F[a] = v
            out_t.appendColumn(a, osim.Vector([float(x) for x in v]))
        out_t.addTableMetaDataString("inDegrees", "no")
        path = os.path.join(wd, f"jr_forces_{len(methods)}.sto")
        osim.STOFileAdapter.write(out_t, path)
        methods.append(dict(name=m["name"], file=path, time=tm))
        method_forces[m["name"]] = (tm, F)
        all_t.append(tm)
    times = np.unique(np.round(np.concatenate(all_t), 9))

    # ---- kinematics as the importer -> states file at the forces' times
    tic = time.perf_counter()
    coords_all, Q, QD, QDD, info["kinematics_assembly"] = _spline_kinematics(osim, model, state, req, times, warns)
    st = osim.TimeSeriesTable(osim.StdVectorDouble([float(t) for t in times]))
    for j, c in enumerate(coords_all):
        p = c.getAbsolutePathString()
        st.appendColumn(p + "/value", osim.Vector([float(x) for x in Q[:, j]]))
        st.appendColumn(p + "/speed", osim.Vector([float(x) for x in QD[:, j]]))
    st.addTableMetaDataString("inDegrees", "no")
    states_file = os.path.join(wd, "jr_states.sto")
    osim.STOFileAdapter.write(st, states_file)
    timings["kinematics"] = time.perf_counter() - tic

    # ---- AnalyzeTool with one JointReaction per method, from a setup file (re-runnable: opensim-cmd run-tool)
    tic = time.perf_counter()
    model_file = os.path.join(wd, "jr_model.osim")
    model.printToXML(model_file)
    tool = osim.AnalyzeTool()
    tool.setName("physinv_jr")
    tool.setModelFilename(model_file)
    tool.setStatesFileName(states_file)
    if req.get("external_loads"):
        tool.setExternalLoadsFileName(req["external_loads"])
    tool.setLowpassCutoffFrequency(-1)
    tool.setSolveForEquilibrium(False)
    tool.setInitialTime(float(times[0]))
    tool.setFinalTime(float(times[-1]))
    tool.setResultsDir(wd)
    for k, m in enumerate(methods):
        jr = osim.JointReaction()
        jr.setName(f"jr{k}")
        jr.setForcesFileName(m["file"])
        jr.setJointNames(_str_array(osim, joints))
        jr.setOnBody(_str_array(osim, on_body))
        jr.setInFrame(_str_array(osim, frames))
        jr.setStartTime(float(times[0]))
        jr.setEndTime(float(times[-1]))
        tool.getAnalysisSet().cloneAndAppend(jr)
    setup = os.path.join(wd, "jr_setup.xml")
    tool.printToXML(setup)
    if not osim.AnalyzeTool(setup).run():
        raise WorkerInputError("OpenSim AnalyzeTool (JointReaction) failed (see the log lines above)")
    timings["analyze_tool"] = time.perf_counter() - tic

    arrays = {}
    labels_out = []
    for k, m in enumerate(methods):
        res_file = os.path.join(wd, f"physinv_jr_jr{k}_ReactionLoads.sto")
        if not os.path.isfile(res_file):
            raise WorkerInputError(f"JointReaction wrote no results ({res_file})")
        tr, lab, X = _table_to_numpy(osim.TimeSeriesTable(res_file))
        labels_out.append(lab)
        if len(lab) != 9 * len(joints) or any(not lab[9 * i].startswith(j + "_on_") for i, j in enumerate(joints)):
            raise WorkerInputError(f"{res_file}: unexpected columns {lab[:9]}... for joints {joints}")
        keep = [i for i, t in enumerate(tr) if np.min(np.abs(m["time"] - t)) < 1e-7]
        if len(keep) != m["time"].size:
            raise WorkerInputError(f"{res_file}: {len(keep)} of the {m['time'].size} force times were analysed")
        X = X[keep].reshape(len(keep), len(joints), 9)
        arrays[f"time__{k}"] = tr[keep]
        arrays[f"force__{k}"] = X[:, :, 0:3]
        arrays[f"moment__{k}"] = X[:, :, 3:6]
        arrays[f"point__{k}"] = X[:, :, 6:9]

    # ---- check: the generalized forces these forces leave unexplained (0 = they reproduce the motion)
    tic = time.perf_counter()
    couplers = _couplers(osim, model)
    chk_model, chk_state, chk_data = _with_external_loads(osim, model_file, req.get("external_loads"), times)  # noqa: F841
    forces_plus_id = dict(method_forces, __id__=(times, None))
    free_names, resid = _generalized_residuals(osim, chk_model, chk_state, coords_all=[
        chk_model.getCoordinateSet().get(i) for i in range(chk_model.getCoordinateSet().getSize())],
        Q=Q, QD=QD, QDD=QDD, times=times, method_forces=forces_plus_id, couplers=couplers)
    arrays["check_coordinates"] = np.array(free_names, dtype=str)
    arrays["check_tau_id"] = resid.pop("__id__")
    for k, m in enumerate(methods):
        arrays[f"check_geometry__{k}"] = resid[m["name"]]
    if req.get("function_based_paths"):
        fbp_model = _build_model(osim, req, {}, [])
        _add_missing_actuators(osim, fbp_model, req.get("additional_actuators") or [], req["model"])
        fbp_model, fbp_state, fbp_data = _with_external_loads(osim, fbp_model, req.get("external_loads"), times)  # noqa: F841
        _, resid_f = _generalized_residuals(osim, fbp_model, fbp_state, coords_all=[
            fbp_model.getCoordinateSet().get(i) for i in range(fbp_model.getCoordinateSet().getSize())],
            Q=Q, QD=QD, QDD=QDD, times=times, method_forces=method_forces, couplers=_couplers(osim, fbp_model))
        for k, m in enumerate(methods):
            arrays[f"check_function_based__{k}"] = resid_f[m["name"]]
    timings["check"] = time.perf_counter() - tic

    info.update(opensim_version=osim.__version__, opensim_build=osim.GetVersionAndDate(),
                body_mass=float(model.getTotalMass(state)), joints=joints, apply_on=on_body,
                on_body_names=body_names, frames=frames, frame_names=frame_names,
                methods=[m["name"] for m in methods], labels=labels_out, n_actuators=len(anames),
                n_muscles=len(muscles), added_actuators=added, timings_s=timings, warnings=warns,
                muscle_paths="geometry (GeometryPath of the .osim)", states_rows=int(times.size))
    arrays["worker_info"] = np.array(json.dumps(info, default=str))
    return arrays

# ============================================================================= body origins
def run_body_origins(req: dict) -> dict:
    """Request kind "body_origins": the origin of every body in ground (m) at each kinematics row.

    The model as given (no processing), the coordinates file converted to radians, each row's
    values set (missing coordinates at their defaults) and the position stage realized; no assembly
    (centimetre accuracy is all the plate-to-foot assignment needs). Also each body's parent body.
    """
    import opensim as osim

    osim.Logger.setLevelString(req.get("log_level", "error"))
    model = osim.Model(req["model"])
    state = model.initSystem()
    kin = osim.TableProcessor(req["coordinates"]).processAndConvertToRadians(model)
    t, labels, X = _table_to_numpy(kin)
    cset = model.getCoordinateSet()
    cols = [(cset.get(_coord_of_label(lab)), j) for j, lab in enumerate(labels) if cset.contains(_coord_of_label(lab))]
    bset = model.getBodySet()
    bodies = [bset.get(i) for i in range(bset.getSize())]
    P = np.zeros((t.size, len(bodies), 3))
    for k in range(t.size):
        for c, j in cols:
            c.setValue(state, float(X[k, j]), False)
        model.realizePosition(state)
        for b, body in enumerate(bodies):
            P[k, b] = body.getPositionInGround(state).to_numpy()
    parents = {}
    jset = model.getJointSet()
    for i in range(jset.getSize()):
        jnt = jset.get(i)
        parents[jnt.getChildFrame().findBaseFrame().getName()] = jnt.getParentFrame().findBaseFrame().getName()
    info = dict(bodies=[b.getName() for b in bodies], parents=parents, ground=model.getGround().getName(),
                opensim_version=osim.__version__)
    return dict(time=t, origins=P, worker_info=np.array(json.dumps(info)))


def serve(stream=None) -> int:
    """A worker started before its request is ready (`physinv.io.opensim.importer.PrestartedWorker`):
    Python, numpy and opensim are loaded now; the first line of ``stream`` (stdin) is a JSON
    `model_request`, whose model is built (or read from the cache) at once, while the parent reads
    the trial's files; the second line is the path of the whole request, run as `main` runs it
    (with the model already built when its model request is the same). No line (the parent gave up
    before sending it): exit 0 without output."""
    stream = sys.stdin if stream is None else stream
    import opensim as osim

    first = stream.readline()
    if not first.strip():
        return 0
    pre = json.loads(first)
    osim.Logger.setLevelString(pre.get("log_level") or "error")
    progress.emit("model")
    prebuilt = _prebuild(osim, pre)
    line = stream.readline()
    if not line.strip():
        return 0
    return main([line.strip()], prebuilt=prebuilt)


def main(argv: list[str], prebuilt=None) -> int:
    """Run the request file ``argv[0]`` (``prebuilt``: see `serve`)."""
    if len(argv) != 1:
        print("usage: python -m physinv.io.opensim.worker request.json", file=sys.stderr)
        return 2
    with open(argv[0]) as f:
        req = json.load(f)
    status = req["status"]
    try:
        kind = req.get("kind", "import")
        if kind == "import":
            arrays = run(req, prebuilt)
        elif kind == "joint_reactions":
            arrays = run_joint_reactions(req)
        elif kind == "inverse_kinematics":
            import opensim as osim

            from physinv.io.opensim.ik_worker import run_inverse_kinematics

            try:
                arrays = run_inverse_kinematics(osim, req)
            except ValueError as e:
                raise WorkerInputError(str(e)) from None
        elif kind == "body_origins":
            arrays = run_body_origins(req)
        elif kind == "metabolics":
            from physinv.io.opensim.metabolics_worker import run_metabolics

            arrays = run_metabolics(req, _build_model, WorkerInputError)
        else:
            raise WorkerInputError(f"unknown request kind {kind!r} (expected 'import', 'joint_reactions', "
                                   "'inverse_kinematics', 'body_origins' or 'metabolics')")
        _atomic_savez(req["output"], arrays)
        _atomic_json(status, {"ok": True, "output": req["output"]})
        return 0
    except WorkerInputError as e:
        _atomic_json(status, {"ok": False, "error": str(e), "kind": "input"})
        return 3
    except Exception as e:  # OpenSim exceptions (RuntimeError from SWIG) carry OpenSim's own message
        tb = traceback.format_exc(limit=4)
        _atomic_json(status, {"ok": False, "error": f"{type(e).__name__}: {e}", "kind": "opensim",
                              "traceback": tb})
        return 4


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
