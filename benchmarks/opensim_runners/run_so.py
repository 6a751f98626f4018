"""OpenSim Static Optimization (AnalyzeTool) on a shared walking trial (own, clean process).

    python benchmarks/opensim_runners/run_so.py --trial 3dwalking --out DIR [--step 10]

Settings are those of the project's reference peer runs (shared/reference/scripts/run_so.py, case
``*_dgf``), re-stated here: the model processed exactly like MocoInverse's (see run_mocoinverse.py:
mtp welded, residuals 250/50 ±1, DeGrooteFregly2016, rigid tendon, no passive fiber force, width
×1.5, FunctionBasedPaths for 3dwalking, 1-N·m reserves; gait10dof with the 100-N·m lumbar
actuator), activation exponent 2, muscle physiology on (force–length–velocity), convergence
1e-4, at most 100 iterations per frame, every 10th frame of the 1-kHz kinematics (0.01 s), no
low-pass filter, external loads = the trial's GRF. For 3dwalking the kinematics are first
assembled (the file's knee_angle_*_beta columns are in degrees although labelled radians) and
written with plain coordinate names, as the reference run did.

Writes into DIR: stats.json (frames, failures, performance, timings, own CPU time and peak RSS),
so_activations.csv (muscles and actuator controls), so_forces.csv (N and N·m), the setup XML and
OpenSim's log.
"""
import argparse
import os
import re
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _osimutil import TRIALS, Timer, dump_json, table_to_csv, usage, versions  # noqa: E402

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("--trial", choices=TRIALS, default="3dwalking")
ap.add_argument("--shared", required=True, help="the shared/ folder (data/opensim/...)")
ap.add_argument("--out", required=True, help="output folder")
ap.add_argument("--step", type=int, default=10, help="analyze every STEP-th kinematics frame (default 10)")
ap.add_argument("--maxiter", type=int, default=100)
args = ap.parse_args()

t_import = time.perf_counter()
import numpy as np  # noqa: E402
import opensim as osim  # noqa: E402
t_import = time.perf_counter() - t_import

out = os.path.abspath(args.out)
os.makedirs(out, exist_ok=True)
logf = os.path.join(out, "opensim.log")
if os.path.exists(logf):
    os.remove(logf)
osim.Logger.addFileSink(logf)
DATA = os.path.join(args.shared, "data", "opensim")
info = dict(trial=args.trial, step_interval=args.step, max_iterations=args.maxiter, versions=versions(osim),
            import_opensim_s=t_import)
T = Timer()


def dgf_ops(mp):
    mp.append(osim.ModOpIgnoreTendonCompliance())
    mp.append(osim.ModOpReplaceMusclesWithDeGrooteFregly2016())
    mp.append(osim.ModOpIgnorePassiveFiberForcesDGF())
    mp.append(osim.ModOpScaleActiveFiberForceCurveWidthDGF(1.5))


with T("model_build"):
    if args.trial == "3dwalking":
        D = os.path.join(DATA, "moco3dwalking")
        mp = osim.ModelProcessor(os.path.join(D, "subject_walk_scaled.osim"))
        weld = osim.StdVectorString()
        weld.append("mtp_r")
        weld.append("mtp_l")
        mp.append(osim.ModOpReplaceJointsWithWelds(weld))
        mp.append(osim.ModOpAddResiduals(250.0, 50.0, 1.0))
        dgf_ops(mp)
        mp.append(osim.ModOpReplacePathsWithFunctionBasedPaths(
            os.path.join(D, "subject_walk_scaled_FunctionBasedPathSet.xml")))
        mp.append(osim.ModOpAddReserves(1.0))
        m = mp.process()
        m.initSystem()
        grf = os.path.join(D, "grf_walk.xml")
        # assemble the coupled coordinates (knee_angle_*_beta in the file are in degrees)
        tab = osim.TableProcessor(os.path.join(D, "coordinates.sto")).processAndConvertToRadians(m)
        traj = osim.StatesTrajectory.createFromStatesTable(m, tab, True, True, True)
        cs = [m.getCoordinateSet().get(i) for i in range(m.getCoordinateSet().getSize())]
        tt = [traj.get(i).getTime() for i in range(traj.getSize())]
        ctab = osim.TimeSeriesTable(osim.StdVectorDouble(tt))
        for c in cs:
            ctab.appendColumn(c.getName(), osim.Vector([c.getValue(traj.get(i)) for i in range(traj.getSize())]))
        ctab.addTableMetaDataString("inDegrees", "no")
        coords = os.path.join(out, "coordinates_plainnames.sto")
        osim.STOFileAdapter.write(ctab, coords)
        t0, t1 = 0.48, 1.61
    else:
        D = os.path.join(DATA, "gait10dof18musc")
        mp = osim.ModelProcessor(os.path.join(D, "subject01.osim"))
        mp.append(osim.ModOpAddResiduals(250.0, 50.0, 1.0))
        dgf_ops(mp)
        m0 = mp.process()
        m0.initSystem()
        ca = osim.CoordinateActuator("lumbar_extension")
        ca.setName("lumbar_ext")
        ca.setOptimalForce(100.0)
        ca.setMinControl(-1.0)
        ca.setMaxControl(1.0)
        m0.addForce(ca)
        m0.finalizeConnections()
        mp2 = osim.ModelProcessor(m0)
        mp2.append(osim.ModOpAddReserves(1.0))
        m = mp2.process()
        m.initSystem()
        grf = os.path.join(D, "subject01_walk_grf.xml")
        coords = os.path.join(D, "subject_adjusted_Kinematics_q_dedup.sto")
        t0, t1 = 0.6, 1.9
    model_file = os.path.join(out, "so_model.osim")
    m.printToXML(model_file)

tool = osim.AnalyzeTool()
tool.setName("so_" + args.trial)
tool.setModelFilename(model_file)
tool.setReplaceForceSet(False)
tool.setForceSetFiles(osim.ArrayStr())
tool.setResultsDir(out)
tool.setInitialTime(t0)
tool.setFinalTime(t1)
tool.setExternalLoadsFileName(grf)
tool.setCoordinatesFileName(coords)
tool.setLowpassCutoffFrequency(-1.0)
tool.setSolveForEquilibrium(False)
so = osim.StaticOptimization()
so.setName("StaticOptimization")
so.setStartTime(t0)
so.setEndTime(t1)
so.setStepInterval(args.step)
so.setUseModelForceSet(True)
so.setActivationExponent(2.0)
so.setUseMusclePhysiology(True)
so.setConvergenceCriterion(1e-4)
so.setMaxIterations(args.maxiter)
tool.getAnalysisSet().cloneAndAppend(so)
setup = os.path.join(out, "so_setup.xml")
tool.printToXML(setup)

with T("analyzetool_construct"):
    tool2 = osim.AnalyzeTool(setup)
cpu0 = time.process_time()
with T("analyzetool_run"):
    ok = tool2.run()
info["cpu_s_run_process"] = time.process_time() - cpu0
info["run_returned"] = bool(ok)
info["num_muscles"] = m.getMuscles().getSize()
info["num_actuators"] = m.getActuators().getSize()
log = open(logf).read()
pairs = re.findall(r"time\s*=\s*([-+0-9.eE]+)\s+Performance\s*=\s*([-+0-9.eE]+)", log)
info["num_frames_logged"] = len(pairs)
if pairs:
    tp = np.array([float(a) for a, b in pairs])
    pp = np.array([float(b) for a, b in pairs])
    info["performance_time_integral"] = float(np.trapezoid(pp, tp))
viol = [float(x) for x in re.findall(r"[Cc]onstraint violation\s*=\s*([-+0-9.eE]+)", log)]
info["constraint_violation_max"] = float(np.max(viol)) if viol else None
info["num_optimizer_failures"] = len(re.findall(r"(?i)optimizer failed|failed to converge", log))
for fn in os.listdir(out):
    if fn.endswith("_StaticOptimization_activation.sto"):
        table_to_csv(osim.TimeSeriesTable(os.path.join(out, fn)), os.path.join(out, "so_activations.csv"))
    if fn.endswith("_StaticOptimization_force.sto"):
        table_to_csv(osim.TimeSeriesTable(os.path.join(out, fn)), os.path.join(out, "so_forces.csv"))
info["time_range"] = [t0, t1]
info["timings_s"] = T.t
info.update(usage())
dump_json(os.path.join(out, "stats.json"), info)
print("frames", info["num_frames_logged"], "failures", info["num_optimizer_failures"], "run_s", T.t["analyzetool_run"])
