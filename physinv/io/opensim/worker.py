"""OpenSim side of the importer: the ONLY physinv module that imports ``opensim``.

Run as ``python -m physinv.io.opensim.worker request.json`` by `physinv.io.opensim.importer`, in a
process started with a clean environment (``opensim`` cannot share a process with ``casadi``).
It imports only the standard library, numpy and opensim (not physinv's other modules), reads the
JSON request, and writes

* ``request["output"]``: an npz with every OpenSim-derived array (written atomically), and
* ``request["status"]``: a JSON file ``{"ok": true, ...}`` or ``{"ok": false, "error": "..."}``.

The processing reproduces ``shared/reference/scripts/export_bundle.py`` (OpenSim 4.6):

1. model: ``ModelProcessor`` with the MocoInverse operators (or none), optional function-based
   paths, optional extra ``CoordinateActuator``s added before ``ModOpAddReserves``;
2. kinematics: ``TableProcessor(...).processAndConvertToRadians(model)`` (optional
   ``TabOpLowPassFilter``), then ``StatesTrajectory.createFromStatesTable(..., assemble=True)``:
   dependent (coupled) coordinates are recomputed from the independent ones;
3. quintic ``GCVSplineSet`` of the assembled coordinates -> q, qdot, qddot on the grid;
4. per grid time: muscle lengths, lengthening speeds, ``computeMomentArm`` for each free
   coordinate, DeGrooteFregly2016 fiber quantities at activation 1;
5. ``InverseDynamicsTool`` on the assembled kinematics with the external loads, actuators
   excluded, interpolated linearly onto the grid; coupled-coordinate forces folded onto the
   independent coordinate (``tau[ind] += tau[dep] * d dep / d ind``).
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


def _build_model(osim, req, info):
    """The processed model, as in export_bundle.py build() (external loads NOT added)."""
    path = req["model"]
    processing = req["model_processing"]
    base = osim.Model(path)
    joints = {base.getJointSet().get(i).getName() for i in range(base.getJointSet().getSize())}
    mp = osim.ModelProcessor(path)
    if processing == "mocoinverse":
        weld = [j for j in ("mtp_r", "mtp_l") if j in joints]
        if weld:
            v = osim.StdVectorString()
            for j in weld:
                v.append(j)
            mp.append(osim.ModOpReplaceJointsWithWelds(v))
        info["welded_joints"] = weld
        r = req["residuals"]
        mp.append(osim.ModOpAddResiduals(float(r[0]), float(r[1]), float(r[2])))
        mp.append(osim.ModOpIgnoreTendonCompliance())
        mp.append(osim.ModOpReplaceMusclesWithDeGrooteFregly2016())
        mp.append(osim.ModOpIgnorePassiveFiberForcesDGF())
        mp.append(osim.ModOpScaleActiveFiberForceCurveWidthDGF(float(req.get("active_force_width_scale", 1.5))))
    elif processing != "none":
        raise WorkerInputError(f"model_processing must be 'mocoinverse' or 'none', got {processing!r}")
    if req.get("function_based_paths"):
        mp.append(osim.ModOpReplacePathsWithFunctionBasedPaths(req["function_based_paths"]))
    extras = req.get("extra_coordinate_actuators") or []
    reserves = processing == "mocoinverse"
    if extras:
        m0 = mp.process()
        m0.initSystem()
        cset = m0.getCoordinateSet()
        for e in extras:
            if not cset.contains(e["coordinate"]):
                names = [cset.get(i).getName() for i in range(cset.getSize())]
                raise WorkerInputError(
                    f"extra_coordinate_actuators: coordinate {e['coordinate']!r} is not in model {path} "
                    f"(coordinates: {names})")
            ca = osim.CoordinateActuator(e["coordinate"])
            ca.setName(e["name"])
            ca.setOptimalForce(float(e["optimal_force"]))
            ca.setMinControl(float(e["min_control"]))
            ca.setMaxControl(float(e["max_control"]))
            m0.addForce(ca)
        m0.finalizeConnections()
        mp = osim.ModelProcessor(m0)
    if reserves:
        mp.append(osim.ModOpAddReserves(float(req["reserves_optimal_force"])))
    return mp.process()


def _table_to_numpy(table):
    t = np.array(table.getIndependentColumn(), dtype=float)
    labels = list(table.getColumnLabels())
    X = np.empty((len(t), len(labels)))
    for j, lab in enumerate(labels):
        col = table.getDependentColumn(lab)
        X[:, j] = [col[i] for i in range(col.size())]
    return t, labels, X


def _coord_of_label(label: str) -> str:
    m = re.match(r"^/?(?:.*/)?([^/]+)/value$", label)
    return m.group(1) if (m and "/" in label) else label


def _assemble(osim, model, kin, coords_all):
    """``StatesTrajectory.createFromStatesTable(model, kin, True, True, True)`` -> (t [N], q [N, Ja]).

    As MocoInverse and the reference export: each row's coordinates are set and the model is
    assembled, so dependent (coupled) coordinates are recomputed from the independent ones.
    (~15 ms per row for the 3-D model. Splitting the rows over processes was tried: it changes q
    by ~1e-16 because the assembler carries state from row to row, which the quintic splines
    amplify to ~2e-3 N·m in tau_id; so it stays serial.)
    """
    st = osim.StatesTrajectory.createFromStatesTable(model, kin, True, True, True)
    tab = st.exportToTable(model)
    t = np.array(tab.getIndependentColumn(), dtype=float)
    q = np.column_stack([tab.getDependentColumn(c.getAbsolutePathString() + "/value").to_numpy()
                         for c in coords_all]) if coords_all else np.zeros((t.size, 0))
    return t, q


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
    warns.append(f"{where}: time stamps are not uniform (steps {d.min():.3g}..{d.max():.3g} s); resampled "
                 f"linearly to a uniform {dt:.6g} s step before low-pass filtering (OpenSim's filter would "
                 "resample at the smallest step).")
    return out


def run(req: dict) -> dict:
    import opensim as osim

    osim.Logger.setLevelString(req.get("log_level", "error"))
    timings, info, warns = {}, {}, []
    tic = time.perf_counter()
    model = _build_model(osim, req, info)
    state = model.initSystem()
    timings["build_model"] = time.perf_counter() - tic
    grid = np.asarray(req["grid"], dtype=float)
    NT = grid.size

    # ---------------- kinematics: processed + assembled, as MocoInverse / export_bundle.py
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
    tk, qk = _assemble(osim, model, kin, coords_all)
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

    tic = time.perf_counter()
    assembled = osim.TimeSeriesTable(osim.StdVectorDouble(list(tk)))
    for j, p in enumerate(all_paths):
        assembled.appendColumn(p + "/value", osim.Vector(list(qk[:, j])))
    splines = osim.GCVSplineSet(assembled)
    d1, d2 = osim.StdVectorInt([0]), osim.StdVectorInt([0, 0])
    Q = np.zeros((NT, len(all_names)))
    QD, QDD = np.zeros_like(Q), np.zeros_like(Q)
    for j, p in enumerate(all_paths):
        f = splines.get(p + "/value")
        for i, t in enumerate(grid):
            x = osim.Vector(1, float(t))
            Q[i, j] = f.calcValue(x)
            QD[i, j] = f.calcDerivative(d1, x)
            QDD[i, j] = f.calcDerivative(d2, x)
    free = [j for j, c in enumerate(coords_all) if not c.isConstrained(state) and not c.get_locked()]
    coord_names = [all_names[j] for j in free]
    mtype = {j: ("rotational" if coords_all[j].getMotionType() == 1 else "translational")
             for j in range(len(coords_all))}
    coord_types = [mtype[j] for j in free]
    timings["splines"] = time.perf_counter() - tic

    couplers = []
    cs = model.getConstraintSet()
    for k in range(cs.getSize()):
        cc = osim.CoordinateCouplerConstraint.safeDownCast(cs.get(k))
        if cc is None:
            continue
        ind = cc.getIndependentCoordinateNames()
        ind = [ind.get(i) for i in range(ind.getSize())]
        dep = cc.getDependentCoordinateName()
        if len(ind) != 1:
            raise WorkerInputError(f"CoordinateCouplerConstraint {cc.getName()!r}: {len(ind)} independent "
                                   "coordinates; only one is supported for folding joint moments")
        fn = cc.getFunction()
        ji = all_names.index(ind[0])
        dd = np.array([fn.calcDerivative(d1, osim.Vector(1, float(Q[i, ji]))) for i in range(NT)])
        couplers.append(dict(dependent=dep, independent=ind[0], ddep_dind=dd))

    # ---------------- muscles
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
    LMT, VMT = np.zeros((NT, M)), np.zeros((NT, M))
    R = np.zeros((NT, M, len(free)))
    LMN, VMN, COSA = np.zeros((NT, M)), np.zeros((NT, M)), np.zeros((NT, M))
    FL, FV, FP = np.zeros((NT, M)), np.zeros((NT, M)), np.zeros((NT, M))
    for i in range(M):
        if dgf[i] is not None:
            dgf[i].setActivation(state, 1.0)
    for it, t in enumerate(grid):
        state.setTime(float(t))
        for j, c in enumerate(coords_all):
            c.setValue(state, Q[it, j], False)
            c.setSpeedValue(state, QD[it, j])
        model.realizeVelocity(state)
        for i in range(M):
            mu = muscles.get(i)
            LMT[it, i] = mu.getLength(state)
            VMT[it, i] = mu.getLengtheningSpeed(state)
            for jj, j in enumerate(free):
                R[it, i, jj] = mu.computeMomentArm(state, coords_all[j])
        model.realizeDynamics(state)
        for i in range(M):
            d = dgf[i]
            if d is None:  # other muscle models: their fiber state is not defined by q alone
                continue
            LMN[it, i] = d.getNormalizedFiberLength(state)
            VMN[it, i] = d.getNormalizedFiberVelocity(state)
            COSA[it, i] = d.getCosPennationAngle(state)
            FL[it, i] = d.getActiveForceLengthMultiplier(state)
            FV[it, i] = d.getForceVelocityMultiplier(state)
            FP[it, i] = d.getPassiveForceMultiplier(state)
    for i in range(M):
        if dgf[i] is None:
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
                         is_reserve=bool(re.match(r".*reserve_.*", "/forceset/" + ca.getName()))))

    # ---------------- inverse dynamics (InverseDynamicsTool, actuators excluded)
    tic = time.perf_counter()
    wd = req["workdir"]
    id_model = os.path.join(wd, "id_model.osim")
    model.printToXML(id_model)
    idk = os.path.join(wd, "id_coordinates.sto")
    tab = osim.TimeSeriesTable(osim.StdVectorDouble(list(tk)))
    for j, n in enumerate(all_names):
        tab.appendColumn(n, osim.Vector(list(qk[:, j])))
    tab.addTableMetaDataString("inDegrees", "no")
    osim.STOFileAdapter.write(tab, idk)
    t0, t1 = float(grid[0]), float(grid[-1])
    idt = osim.InverseDynamicsTool()
    idt.setName("physinv_id")
    idt.setModelFileName(id_model)
    idt.setCoordinatesFileName(idk)
    if req.get("external_loads"):
        idt.setExternalLoadsFileName(req["external_loads"])
    idt.setLowpassCutoffFrequency(-1)  # a requested filter was applied to the kinematics already
    idt.setStartTime(max(t0 - 0.05, tk[0]))
    idt.setEndTime(min(t1 + 0.05, tk[-1]))
    ex = osim.ArrayStr()
    ex.append("Actuators")
    idt.setExcludedForces(ex)
    idt.setResultsDir(wd)
    idt.setOutputGenForceFileName("id_tool_generalized_forces.sto")
    setup = os.path.join(wd, "id_setup.xml")
    idt.printToXML(setup)
    if not osim.InverseDynamicsTool(setup).run():
        raise WorkerInputError("OpenSim InverseDynamicsTool failed (see the log lines above)")
    idtab = osim.TimeSeriesTable(os.path.join(wd, "id_tool_generalized_forces.sto"))
    tid, idl, IDX = _table_to_numpy(idtab)
    TAU_ALL = np.zeros((NT, len(all_names)))
    for j, n in enumerate(all_names):
        lab = [lb for lb in idl if lb in (n + "_moment", n + "_force")]
        if not lab:
            TAU_ALL[:, j] = np.nan
            continue
        TAU_ALL[:, j] = np.interp(grid, tid, IDX[:, idl.index(lab[0])])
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
                opensim_build=osim.GetVersionAndDate(), body_mass=float(model.getTotalMass(state)),
                kinematics_time=[float(tk[0]), float(tk[-1]), int(tk.size)], timings_s=timings,
                all_coord_types=[mtype[j] for j in range(len(coords_all))], actuators=acts,
                muscle_classes=sorted({muscles.get(i).getConcreteClassName() for i in range(M)}),
                id_time_range=[float(idt.getStartTime()), float(idt.getEndTime())])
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


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        print("usage: python -m physinv.io.opensim.worker request.json", file=sys.stderr)
        return 2
    with open(argv[0]) as f:
        req = json.load(f)
    status = req["status"]
    try:
        arrays = run(req)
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
