"""The `physinv` command (also `python -m physinv`).

    physinv demo [--out DIR] [--json]               the whole pipeline on the embedded walking trial
    physinv run PROBLEM.npz [options]               on a problem file
    physinv run --model M.osim --coordinates Q.sto [--external-loads GRF.xml] [--emg EMG.sto] [options]
    physinv import --model ... --coordinates ... --output PROBLEM.npz   OpenSim inputs -> problem file
    physinv import --model M.osim --c3d TRIAL.c3d [--ik-tasks TASKS.xml] --output PROBLEM.npz   a lab's C3D
    physinv identify --fs 60 [--emg FILE] [--json]  identified linear activation models
    physinv inspect FILE                            what a problem file contains
    physinv report OUTDIR [OUTDIR ...] [--batch-out FILE]   OUTDIR/report.html (+ a batch page for several)
    physinv joint-loads OUTDIR [--shared DIR | --model M.osim --coordinates Q.sto ...]   joint reaction forces (OpenSim)
    physinv batch MANIFEST --out DIR [--scheduler ADDRESS] [--workers N] [--time-limit S] [--report]
    physinv random-starts PROBLEM --starts N --chunk C --out DIR [--scheduler ADDRESS]
    physinv calibrate-emg PROBLEM [PROBLEM ...] --emg-weight W --output scales.json [--emg-fit-delays]
                                                    EMG scale factors (and delays) of a subject, for --emg-scales

Heavy modules (cvxpy, CasADi, OpenSim's worker) are imported only by the commands that need them.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any, Sequence

from physinv.errors import PhysinvError

EXIT_CODES = """exit codes:
  0    success: every block optimal (or acceptable)
  1    error in the inputs or options (the message says which file, column, dof or option)
  2    solved, but not successfully: infeasible (the console explains which dofs, when, by how much, and
       what to change; the elastic solution is written), time or iteration limit, solver error; also
       argparse's code for a malformed command line
  130  interrupted (Ctrl-C or SIGTERM; a second one ends the command at once)"""


def _progress_printer(quiet: bool):
    if quiet:
        return None
    if sys.stderr.isatty():
        from rich.console import Console

        console = Console(stderr=True)
        return lambda msg: console.print(f"[bold cyan]physinv[/] {msg}")
    return lambda msg: print(f"physinv: {msg}", file=sys.stderr, flush=True)


# ----------------------------------------------------------------------------- options
class _Serial(argparse.Action):
    """The deprecated ``--serial`` switch: ``--parallel false``."""

    def __call__(self, parser: Any, namespace: argparse.Namespace, values: Any, option_string: Any = None) -> None:
        print("physinv: note: --serial is deprecated; use --parallel false", file=sys.stderr)
        namespace.parallel = "false"


def _add_solve_options(p: argparse.ArgumentParser, command: str, report: bool = False) -> None:
    """The solve options of ``command`` (from the options table) and the output flags."""
    from physinv.options import add_arguments

    g = p.add_argument_group("solve options (see docs/options.md)")
    add_arguments(g, command, kinds=("objective", "settings", "limit", "transform"))
    g.add_argument("--serial", dest="parallel", action=_Serial, nargs=0, help=argparse.SUPPRESS)
    o = p.add_argument_group("output")
    o.add_argument("--out", default=None, metavar="DIR",
                   help="output folder (default physinv-runs/<trial>-<UTC time>, never an existing run)")
    o.add_argument("--json", action="store_true", help="print the run summary as JSON (same as DIR/summary.json)")
    o.add_argument("--quiet", action="store_true", help="no progress messages")
    if report:
        o.add_argument("--report", action="store_true",
                       help="also write DIR/report.html: a self-contained clinical-style report (EMG agreement, gait "
                            "events, forces, reserves, solver statuses; same as `physinv report DIR`)")


def _add_import_inputs(p: argparse.ArgumentParser, required: bool, command: str) -> None:
    """OpenSim input files, plus the import options ``command`` has that the solve options do not."""
    from physinv.options import add_arguments

    g = p.add_argument_group("OpenSim inputs (needs pip install 'physinv[opensim]')")
    g.add_argument("--model", required=required, help="model .osim")
    g.add_argument("--coordinates",
                   help="kinematics .sto/.mot (IK or RRA output)" + (" (required without --c3d)" if required else ""))
    g.add_argument("--c3d", default=None, metavar="TRIAL.c3d",
                   help="a lab's C3D trial instead of --coordinates/--external-loads: markers -> OpenSim inverse "
                        "kinematics, force plates -> external loads per foot (assignment printed), analog EMG -> "
                        "envelopes; with --coordinates, that IK .mot is used instead of solving IK")
    g.add_argument("--ik-tasks", default=None, metavar="TASKS.xml",
                   help="IKTaskSet .xml (marker weights) for --c3d; default every model marker in the file, weight 1")
    g.add_argument("--external-loads", help="ExternalLoads .xml with its GRF data file")
    g.add_argument("--emg-file", dest="emg", help="EMG envelopes .sto/.mot/.csv or raw .c3d")
    g.add_argument("--function-based-paths", help="FunctionBasedPathSet .xml replacing the muscle paths")
    # run: the transforms (t0, t1, sample_rate) are listed with the solve options
    # (import: the transforms and the one setting it uses, reserves)
    add_arguments(g, command, kinds=("import", "transform", "settings") if command == "import" else ("import",))


def _add_emg_map_options(p: argparse.ArgumentParser, command: str) -> None:
    """The EMG channel-map options of a command that solves problem files (demo, calibrate-emg)."""
    from physinv.options import add_arguments

    add_arguments(p.add_argument_group("EMG channels"), command, kinds=("import",))


def _options(args: argparse.Namespace) -> dict[str, Any]:
    """The options given on the command line, parsed and checked by the options table."""
    from physinv.options import parsed_options

    return parsed_options(args, args.command)


def _settings(args: argparse.Namespace):
    from physinv.settings import settings_from_options

    return settings_from_options(_options(args), command=args.command, where="command line")


def _inputs(args: argparse.Namespace) -> dict[str, Any]:
    from physinv.io.load import OPENSIM_INPUTS

    keys = ("problem",) + OPENSIM_INPUTS
    return {k: getattr(args, k) for k in keys if getattr(args, k, None)}


def _load_problem(args: argparse.Namespace, output: str | None = None):
    from physinv.io.load import load_problem

    # --c3d: the files derived from it (TRC, IK .mot, external loads) stay in the run folder
    c3d_files = Path(args.out) / "c3d_inputs" if getattr(args, "out", None) and not output else None
    p = load_problem(_inputs(args), _options(args), save_import_to=output, c3d_files=c3d_files,
                        progress=_progress_printer(getattr(args, "quiet", False)))
    _say_window_choices(p.provenance, args)
    return p


def _say_window_choices(prov: dict, args: argparse.Namespace) -> None:
    """Print what the loading chose for the user: auto residual strengths, the gait cycle."""
    say = _progress_printer(getattr(args, "quiet", False))
    settings = prov.get("settings") or {}
    if not say:
        return
    if settings.get("residuals") == "auto" and getattr(args, "residuals", None):
        say("residuals auto (1.2 × peak inverse dynamics): " + ", ".join(
            f"{r['coordinate']} {r['optimal_force']:.4g} {'N' if r['kind'] == 'translational' else 'N·m'}"
            for r in settings.get("residual_actuators") or []))
    paths = settings.get("muscle_paths") or {}
    if paths.get("source") == "shipped":
        fit = paths.get("fit_vs_geometric") or {}
        say(f"muscle paths: the polynomials shipped beside the model ({Path(paths['function_based_paths']).name}), as "
            "exampleMocoInverse" + (f"; fit vs the geometric paths at {fit['poses']} poses: length max "
                                    f"{1e3 * fit['max_length_m']:.1f} mm (rms {1e3 * fit['rms_length_m']:.1f}), moment arm "
                                    f"max {1e3 * fit['max_moment_arm_m']:.1f} mm" if fit else "")
            + "; --muscle-paths geometric for the model's own paths")
    g = prov.get("time_grid")
    if g and getattr(args, "t1", None) is not None:
        say(f"time grid: {g['t0_s']:.6g}..{g['t1_s']:.6g} s in {g['samples'] - 1} equal steps of "
            f"{1e3 * (g['t1_s'] - g['t0_s']) / (g['samples'] - 1):.4g} ms ({g['rate_hz']:.4g} Hz): t1 is not a whole "
            f"number of {g['requested_hz']:g} Hz periods after t0, so the step is shortened to end at t1")
    c = settings.get("cycle")
    if c and getattr(args, "cycle", None):
        say(f"{c['side']} gait cycle: heel strike {c['heel_strike_s']:.3f} s to {c['next_heel_strike_s']:.3f} s"
            + (f", toe off {c['toe_off_s']:.3f} s" if c.get("toe_off_s") else "") + f" ({c['threshold_N']:g} N threshold)"
            + ("" if c.get("complete", True) else
               f"; the data cover {c['window_s'][0]:.3f}..{c['window_s'][1]:.3f} s = {100 * c['fraction']:.0f} %"))


def _print_emg_map(problem, settings, quiet: bool) -> None:
    """The EMG channel -> muscle table on stderr (tracked, compared only, unmapped); nothing without EMG."""
    if quiet or problem.emg is None or not problem.emg.channels:
        return
    from physinv.emg_tracking import emg_active, tracked_channels
    from physinv.io.emg import mapping_table

    e = problem.emg
    tracked = tracked_channels(settings.objective.emg, e.channels, e.muscle_map, problem.name) \
        if settings is not None and emg_active(settings.objective) else None
    print("EMG channels:\n" + mapping_table(e.channels, e.muscle_map, tracked), file=sys.stderr)


def _check_out(args: argparse.Namespace) -> None:
    """--out refused before anything is loaded or solved when no run can be published there."""
    if getattr(args, "out", None):
        from physinv.io.run_folder import check_output_folder

        check_output_folder(args.out)


def _run(problem, args: argparse.Namespace, extra: dict[str, Any] | None = None) -> int:
    from physinv.locks import run_folder_lock
    from physinv.io.results import default_output_dir

    settings = _settings(args)
    out = Path(args.out) if args.out else default_output_dir(problem.name)
    try:
        with run_folder_lock(out):  # one writer per folder, from before the solve until the run is published
            return _solve_and_write(problem, settings, out, args, extra)
    except BaseException:
        if not args.out:
            try:
                out.rmdir()  # the empty folder default_output_dir reserved; a published run is never empty
            except OSError:
                pass
        raise


def _solve_and_write(problem, settings, out: Path, args: argparse.Namespace, extra: dict[str, Any] | None) -> int:
    from physinv.cores import start_sampling

    start_sampling()  # the free cores for parallel blocks are then measured over the imports, not a sleep
    from physinv.analysis.infeasibility import explain as explain_infeasibility
    from physinv.analysis.residual_quality import residual_quality
    from physinv.io.results import write_result
    from physinv.solver.pipeline import solve

    say = _progress_printer(args.quiet)
    if say:
        say(f"{problem.name}: {problem.n_muscles} muscles, {problem.n_dofs} dofs, {problem.n_samples} samples at "
            f"{problem.sample_rate:.4g} Hz; phases {', '.join(settings.phases)}")
    _print_emg_map(problem, settings, args.quiet)
    t0 = time.perf_counter()
    result = solve(problem, settings, progress=say)
    wall = time.perf_counter() - t0
    why = explain_infeasibility(result)
    rerun = _rerun(args, why.rerun)
    quality = residual_quality(result)
    summary = write_result(result, out, extra_summary={"wall_s": wall, "output_dir": str(out),
                                                       "infeasibility": why.to_dict(),
                                                       "residual_quality": quality.to_dict() if quality else None,
                                                       "rerun_command": rerun.command, **(extra or {})})
    if args.json:
        print(json.dumps(summary, indent=1))
    else:
        print(result.table())
    if quality is not None:
        if say:
            say(quality.text())
        auto = (problem.provenance.get("settings") or {}).get("residuals") == "auto"
        exceeded = quality.auto_exceeded() if auto else None
        if exceeded:  # a warning on stderr, also with --quiet: the user asked for auto and should know
            print(f"physinv: warning: {exceeded}", file=sys.stderr, flush=True)
    if why:  # why the run did not succeed and what to change: on stderr, whatever stdout carries (table or JSON)
        print(why.text(), file=sys.stderr, flush=True)
        if rerun.command:
            print(f"rerun with these fixes (same time window):\n  {rerun.command}", file=sys.stderr, flush=True)
        if rerun.left_out:
            print(f"{', '.join(rerun.left_out)}: these act at the OpenSim import; import the trial again with them "
                  "(physinv import or physinv run --model ...)", file=sys.stderr, flush=True)
    if not args.json:
        print(f"wrote {out}/ in {wall:.2f} s (status {result.status})")
    joint_loads_failed = False
    if getattr(args, "joint_loads", False):
        try:
            _joint_loads(out, args)
        except PhysinvError as exc:  # the solve and the report must not be lost to an optional analysis
            from physinv.report.sections import record_joint_loads_error

            record_joint_loads_error(out, exc)
            print(f"physinv: error: joint loads: {exc}", file=sys.stderr)
            joint_loads_failed = True
    if getattr(args, "report", False):
        path = _write_reports([out], quiet=args.quiet)[0]
        if not args.json:
            print(f"wrote {path}")
    if joint_loads_failed:
        return 1
    return 0 if result.success else 2


def _rerun(args: argparse.Namespace, options: Sequence[str]):
    """The user's command with the explanation's rerun ``options`` applied (`physinv.rerun`)."""
    from physinv.rerun import Rerun, rerun_command

    argv = getattr(args, "argv", None)
    if not options or not argv:
        return Rerun(None)
    sub = build_parser()._subparsers._group_actions[0].choices[args.command]  # noqa: SLF001
    return rerun_command(sub, argv, options, problem_file=not getattr(args, "model", None))


def _add_joint_load_options(p: argparse.ArgumentParser, flag: bool) -> None:
    """--joint-loads (run/demo) or the joint-loads command's options; --shared for both."""
    g = p.add_argument_group("joint loads (needs pip install 'physinv[opensim]')")
    if flag:
        g.add_argument("--joint-loads", action="store_true",
                       help="also compute hip, knee and ankle joint reaction forces with OpenSim's JointReaction "
                            "(physiological and classical inverse): DIR/joint_reactions.csv/.json/.png, same as "
                            "`physinv joint-loads DIR`")
    g.add_argument("--shared", default=None, metavar="DIR",
                   help="folder holding data/opensim/... for inputs recorded as shared/... (the embedded demo trial); "
                        "default: $PHYSINV_SHARED, ../shared, ./shared")


def _joint_loads(out: Path, args: argparse.Namespace) -> None:
    """joint_reactions.csv/.json/.png in the run folder ``out`` (OpenSim worker; inputs from the provenance
    unless --model/--coordinates/... are given)."""
    from physinv.io.opensim.joint_reactions import (
        DEFAULT_JOINTS,
        joint_reactions_for_run,
    )

    say = _progress_printer(getattr(args, "quiet", False))
    if say:
        say(f"joint reaction forces for {out} (OpenSim AnalyzeTool + JointReaction)")
    joints = getattr(args, "joints", None)
    joint_list = tuple(j.strip() for j in joints.split(",") if j.strip()) if joints else DEFAULT_JOINTS
    res = joint_reactions_for_run(
        out, shared=getattr(args, "shared", None), model=getattr(args, "model", None),
        coordinates=getattr(args, "coordinates", None), external_loads=getattr(args, "external_loads", None),
        function_based_paths=getattr(args, "function_based_paths", None),
        joints=joint_list, express_in=getattr(args, "express_in", None) or "child", body_mass_kg=getattr(args, "body_mass", None),
        keep_workdir=getattr(args, "keep_workdir", None))
    if not getattr(args, "no_plot", False):
        from physinv.report.joint_reactions import write_joint_reactions_plot

        write_joint_reactions_plot(res, out)
    if getattr(args, "json", False) and getattr(args, "func", None) is cmd_joint_loads:
        print(json.dumps(json.loads((out / "joint_reactions.json").read_text()), indent=1))
    elif not getattr(args, "json", False):
        print(res.table_text())
        print(f"wrote {out / 'joint_reactions.csv'} and joint_reactions.json"
              + ("" if getattr(args, "no_plot", False) else " and joint_reactions.png")
              + f" ({res.info['timings_s']['total']:.1f} s)")


def cmd_joint_loads(args: argparse.Namespace) -> int:
    out = Path(args.dir)
    if not (out / "summary.json").is_file():
        raise PhysinvError(f"{out}: no summary.json; give an output folder of physinv demo/run (--out DIR)")
    _joint_loads(out, args)
    return 0


def _write_reports(dirs: Sequence[Path], quiet: bool = True) -> list[Path]:
    """report.html for each run folder (matplotlib on its Agg backend, imported only here)."""
    import matplotlib

    if "matplotlib.pyplot" not in sys.modules:
        matplotlib.use("Agg")
    from physinv.report import write_report

    say = _progress_printer(quiet)
    paths = []
    for d in dirs:
        if say:
            say(f"report for {d}")
        paths.append(write_report(d))
    return paths


# ----------------------------------------------------------------------------- commands
def cmd_demo(args: argparse.Namespace) -> int:
    from physinv.datasets import default_trial_path

    args.problem = str(default_trial_path())
    _check_out(args)
    return _run(_load_problem(args), args,
                {"trial": "embedded default: 3-D walking, 80 muscles (see physinv/datasets/ATTRIBUTION.md)"})


def cmd_run(args: argparse.Namespace) -> int:
    if not args.problem and not (args.model and (args.coordinates or args.c3d)):
        raise PhysinvError("physinv run needs a problem file, or --model and --coordinates (OpenSim inputs), or "
                           "--model and --c3d (a C3D trial)")
    _check_out(args)
    if not args.model:
        return _run(_load_problem(args), args)
    # the solver's imports, then its activation identification, overlap the OpenSim worker process
    from physinv.io.opensim.progress import on_worker_facts
    from physinv.solver import overlap_with_import

    with on_worker_facts(overlap_with_import(_settings(args))):
        problem = _load_problem(args)
    return _run(problem, args)


def cmd_import(args: argparse.Namespace) -> int:
    from physinv.io.run_folder import check_output_file

    check_output_file(args.output, ".npz")  # before the (minutes-long) import
    p = _load_problem(args, output=args.output)
    print(p.describe())
    _print_emg_map(p, None, False)
    print(f"wrote {args.output}")
    return 0


def cmd_cache(args: argparse.Namespace) -> int:
    from physinv.io.opensim import cache

    root = Path(args.dir).expanduser() if args.dir else cache.cache_root()
    if root is None:
        print("the per-model cache is off (PHYSINV_CACHE=off)")
        return 0
    if args.action == "info":
        entries = cache.entries(root)
        total = sum(e["bytes"] for e in entries)
        print(f"{root}: {len(entries)} model entr{'y' if len(entries) == 1 else 'ies'}, {total / 1e6:.1f} MB")
        for e in entries:
            print(f"  {e['key']}  {e['bytes'] / 1e6:7.2f} MB  {e['created'] or '?'}  OpenSim {e['opensim_version'] or '?'}"
                  f"  {e['model'] or '?'}")
            if e["problem"]:
                print(f"      {e['problem']}: the next import of its model replaces it; `physinv cache clear` removes it")
        return 0
    days = args.older_than
    done = cache.clear(root, older_than_s=None if days is None else days * 86400.0)
    print(f"removed {done.removed} entr{'y' if done.removed == 1 else 'ies'} from {root}")
    if done.kept:
        n = len(done.kept)
        print(f"error: could not remove {n} entr{'y' if n == 1 else 'ies'}: "
              + "; ".join(f"{p} ({why})" for p, why in done.kept), file=sys.stderr)
        return 1
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    from physinv.report.batch import (
        default_batch_path,
        expand_run_dirs,
        write_batch_report,
    )

    dirs = expand_run_dirs(args.dirs)
    for path in _write_reports(dirs, quiet=args.quiet):
        print(f"wrote {path}")
    if args.batch_out or len(dirs) > 1:
        target = Path(args.batch_out) if args.batch_out else default_batch_path(args.dirs)
        print(f"wrote {write_batch_report(dirs, target)}")
    return 0


def cmd_calibrate_emg(args: argparse.Namespace) -> int:
    from physinv.emg_calibration import calibrate
    from physinv.io.emg_scales import save_calibration
    from physinv.io.load import load_problem

    settings = _settings(args)
    problems = []
    for path in args.problems:
        p = load_problem({"problem": path}, _options(args))
        _print_emg_map(p, settings, args.quiet)
        problems.append(p)
    doc = calibrate(problems, settings, fit_delay=args.emg_fit_delays, progress=_progress_printer(args.quiet))
    path = save_calibration(doc, args.output)
    if args.json:
        print(json.dumps(doc, indent=1))
        return 0
    print(f"{'scale factor':<24}{'value':>8}{'spread':>8}{'delay ms':>10}")
    for g, v in doc["scales"].items():
        d = doc["delays_s"].get(g)
        print(f"{g:<24}{v:>8.3f}{doc['scale_spread'][g]:>8.3f}{'' if d is None else format(1000 * d, '.0f'):>10}")
    print(f"wrote {path} ({len(doc['trials'])} calibration trial(s))")
    return 0


def cmd_inspect(args: argparse.Namespace) -> int:
    from physinv.problem import Problem
    from physinv.solver.blocks import decompose

    p = Problem.load(args.file)
    print(p.describe())
    blocks, only = decompose(p)
    for b in blocks:
        print(f"  block {b.label}: {b.problem.n_muscles} muscles on {', '.join(b.problem.dof_names)}")
    if only.dof_index.size:
        print(f"  actuator-only dofs (closed form): {', '.join(p.dof_names[n] for n in only.dof_index)}")
    for dof, times in only.infeasible.items():
        print(f"  WARNING: dof {dof} cannot meet its moment at {len(times)} samples (first t = {times[0]:.4g} s)")
    return 0


def cmd_identify(args: argparse.Namespace) -> int:
    import numpy as np

    from physinv.options import with_defaults
    from physinv.settings import activation_model
    from physinv.solver.linearize import identify_activation

    opts = _options(args)
    if args.tau_act is not None or args.tau_deact is not None:  # deprecated spelling of --time-constants
        print("physinv: note: --tau-act/--tau-deact are deprecated; use --time-constants TAU_ACT TAU_DEACT",
              file=sys.stderr)
        opts["time_constants"] = (args.tau_act, args.tau_deact)
    if opts.get("sample_rate") is None:
        raise PhysinvError("physinv identify needs --sample-rate HZ (the rate to identify at, e.g. 60)")
    o = with_defaults(opts, "identify")
    ta, td = o["time_constants"] or (None, None)
    model = activation_model(o["activation"], ta, td, o["smoothing"])
    fs = o["sample_rate"]
    env, env_fs = None, None
    if args.emg:
        from physinv.io.emg import read_emg
        from physinv.plausibility import check_sample_rate

        e = read_emg(args.emg)
        if e.time.size < 2 or not e.data.size:
            raise PhysinvError(f"{args.emg}: {e.time.size} EMG sample(s) in {len(e.channel_names)} channel(s); "
                               "identification needs envelopes of at least 2 samples (seconds of them)")
        env = np.asarray(e.data, float).T
        env_fs = check_sample_rate(1.0 / float(np.median(np.diff(e.time))), f"--emg {args.emg}")
    ident = identify_activation(fs, env, model, scheme=o["scheme"], excitations_fs=env_fs, seed=o["seed"])
    d = ident.to_dict()
    if args.json:
        print(json.dumps(d, indent=1))
        return 0
    print(f"activation model {model!r}, fs = {fs:g} Hz, scheme {o['scheme']}, signals: {ident.source}")
    if model.output_map:
        lo, hi = d["activation_model"]["activation_range"]
        print(f"  input: the steady activation in [{lo:.4g}, {hi:.4g}] (the model's activation is a static map of its "
              "state; u follows from it)")
    for m in d["models"]:
        lm = ident.models[m["order"]]
        print(f"  order {m['order']}: {lm!r}  poles {np.round(np.real_if_close(lm.poles), 4).tolist()}  "
              f"DC gain {m['dc_gain']:.12g}  RMS fit {m['rms_fit']:.4f}  RMS validation {m['rms_validation']:.4f}"
              + ("" if m["stable"] else "  (UNSTABLE: not used)"))
    print(f"  preferred: order {d['preferred_order']} (a higher order must cut the validation RMS by > 10 %)")
    return 0


def _add_batch_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run on this Dask scheduler (tcp://host:8786; inputs and DIR must be visible to every "
                        "worker), or 'local' for a Dask LocalCluster; default: local processes")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="local worker processes (default one per core, fewer when memory is short)")


def cmd_batch(args: argparse.Namespace) -> int:
    from physinv.batch.runner import run_batch
    from physinv.options import with_defaults

    limit = with_defaults(_options(args), "batch")["time_limit_s"]
    run = run_batch(args.manifest, args.out, scheduler=args.scheduler, workers=args.workers, time_limit_s=limit,
                    retry_failed=args.retry_failed, force=args.force, memory_per_trial_gb=args.memory_per_trial,
                    progress=True, report=args.report)
    if args.report:
        print((Path(args.out) / "report.md").read_text(), end="")
    ok = sum(bool(r.get("success")) for r in run.rows)
    reused = sum(bool(r.get("skipped")) for r in run.rows)
    print(f"{len(run.rows)} trials: {ok} succeeded, {len(run.rows) - ok} failed, {reused} reused from an earlier run"
          f"{' (interrupted: rerun to finish)' if run.interrupted else ''}; summary {Path(args.out) / 'summary.csv'}")
    return run.exit_code


def cmd_random_starts(args: argparse.Namespace) -> int:
    from physinv.batch.chunks import run_chunked_random_starts
    from physinv.options import with_defaults

    if not args.out:
        raise PhysinvError("physinv random-starts needs --out DIR (the study's folder, reused by reruns)")
    block: str | int = int(args.block) if args.block.isdigit() else args.block
    opts = _options(args)
    if "time_limit_s" in opts and opts["time_limit_s"] is None:
        raise PhysinvError("physinv random-starts needs a --time-limit per Phase II solve (default 60 s), not 'none'")
    transforms = {k: opts[k] for k in ("t0", "t1", "sample_rate") if opts.get(k) is not None}
    run = run_chunked_random_starts(args.problem, args.out, starts=args.starts, chunk=args.chunk,
                                    settings=_settings(args), block=block, seed=args.start_seed,
                                    time_limit_s=with_defaults(opts, "random-starts")["time_limit_s"],
                                    transforms=transforms,
                                    scheduler=args.scheduler, workers=args.workers, progress=not args.quiet)
    doc = run.summary
    s = doc["summary"] or {}
    plot = None
    if args.plot and doc["summary"]:
        from physinv.experiments.random_starts import plot_random_starts

        plot = plot_random_starts(s, run.rows, Path(args.out) / "random_starts.png")
    if args.json:
        print(json.dumps(doc, indent=1, default=str))
    else:
        c = doc["chunks"]
        print(f"{s.get('n_starts', 0)} random starts in {c['done']}/{c['total']} chunks ({c['reused']} reused, "
              f"{len(c['failed'])} failed) in {doc['wall_s']:.1f} s; exit classes {s.get('exit_classes')}; "
              f"hot objective {s.get('hot_objective')}, best random {s.get('best_random_objective')}, "
              f"at the hot optimum {s.get('at_hot_optimum_fraction')}; distinct optima {s.get('distinct_optima')}, hot "
              f"start rank {s.get('hot_start_rank')}; summary {Path(args.out) / 'summary.json'}")
        rel, ratio = s.get("relative_objective") or {}, s.get("time_ratio") or {}
        if rel.get("min") is not None:
            print(f"converged starts: (f - f_hot)/f_hot {rel['min']:.3g} .. {rel['max']:.3g} (median "
                  f"{rel['median']:.3g}), time / hot start's {ratio['min']:.3g} .. {ratio['max']:.3g} (median "
                  f"{ratio['median']:.3g})")
        if s.get("certificate_status"):
            print(_random_starts_bound_line(s))
        if plot:
            print(f"figure {plot}")
    if s.get("starts_below_bound"):
        return 3
    return run.exit_code


def _random_starts_bound_line(s: dict[str, Any]) -> str:
    """The console line of a random-start study's certified lower bound."""
    if s.get("lower_bound") is None:
        return f"certified lower bound: none ({s['certificate_status']}) — {s.get('certificate_message', '')}"
    below = s.get("starts_below_bound") or []
    tail = (f"{len(below)} start(s) BELOW it ({below[:10]}): the bound is INVALID, please report it" if below
            else "no start below it")
    return (f"certified lower bound {s['lower_bound']:.8g} ({s['certificate_method']}, {s['certificate_status']}): "
            f"(bound - f_hot)/f_hot {s['relative_lower_bound']:.3g}, certified gap {s['certified_gap']:.2e}; {tail}")


def cmd_validate_knee_loads(args: argparse.Namespace) -> int:
    import matplotlib

    matplotlib.use("Agg")
    from physinv.report.knee_loads import metrics_rows, write_knee_loads
    from physinv.validation.knee_loads import validate_knee_loads

    say = _progress_printer(args.quiet)
    split = lambda x: [v.strip() for v in x.split(",") if v.strip()] if x else None  # noqa: E731
    record = validate_knee_loads(args.data, model=args.model, trials=split(args.trials), methods=split(args.methods),
                                 lowpass_hz=args.lowpass, body_weight_n=args.body_weight, jobs=args.jobs, progress=say)
    files = write_knee_loads(record, args.out, stem=args.name)
    head, rows = metrics_rows(record)
    print("  ".join(head))
    for r in rows:
        print("  ".join(r))
    print("wrote " + ", ".join(str(f) for f in files))
    return 0


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="physinv",
        description="Physiological inverse of measured motion: muscle excitations, activations and forces "
                    "(Phase I convex program hot-starts the exact Phase II; Pipeleers et al. 2008).",
        epilog=EXIT_CODES, formatter_class=argparse.RawDescriptionHelpFormatter)
    from physinv import __version__

    ap.add_argument("--version", action="version", version=f"physinv {__version__}")
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for add in (_demo_parser, _run_parser, _import_parser, _cache_parser, _identify_parser, _inspect_parser,
                _report_parser, _joint_loads_parser, _validate_parser, _batch_parser, _random_starts_parser,
                _calibrate_emg_parser):
        add(sub)
    return ap


def _demo_parser(sub: Any) -> None:
    """The ``physinv demo`` subcommand."""
    p = sub.add_parser("demo", help="run the whole pipeline on the embedded 3-D walking trial (no OpenSim needed)",
                       description="Runs identification, Phase I, Phase II and the classical inverse on the embedded "
                                   "80-muscle walking trial and writes the output files.")
    _add_solve_options(p, "demo", report=True)
    _add_emg_map_options(p, "demo")
    _add_joint_load_options(p, flag=True)
    p.set_defaults(func=cmd_demo)


def _run_parser(sub: Any) -> None:
    """The ``physinv run`` subcommand."""
    p = sub.add_parser("run", help="solve a problem file or OpenSim inputs",
                       description="Solve a problem file (.npz from `physinv import`) or OpenSim inputs directly.",
                       epilog=EXIT_CODES, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("problem", nargs="?", help="problem file (.npz)")
    _add_import_inputs(p, required=False, command="run")
    _add_solve_options(p, "run", report=True)
    _add_joint_load_options(p, flag=True)
    p.set_defaults(func=cmd_run)


def _import_parser(sub: Any) -> None:
    """The ``physinv import`` subcommand."""
    p = sub.add_parser("import", help="OpenSim model + kinematics (+ GRF, EMG) -> problem file",
                       description="Runs OpenSim in its own process and writes a problem file.")
    _add_import_inputs(p, required=True, command="import")
    p.add_argument("--output", "-o", required=True, help="problem file to write (.npz)")
    p.set_defaults(func=cmd_import)


def _cache_parser(sub: Any) -> None:
    """The ``physinv cache`` subcommand."""
    p = sub.add_parser("cache", help="show or clear the OpenSim importer's per-model cache",
                       description="The importer caches each processed model and its muscle-path analysis "
                                   "(location: $PHYSINV_CACHE, else ~/.cache/physinv).")
    p.add_argument("action", choices=["info", "clear"])
    p.add_argument("--dir", default=None, help="cache folder (default: $PHYSINV_CACHE or ~/.cache/physinv)")
    p.add_argument("--older-than", type=float, default=None, metavar="DAYS", help="clear: only entries older than this")
    p.set_defaults(func=cmd_cache)


def _identify_parser(sub: Any) -> None:
    """The ``physinv identify`` subcommand."""
    p = sub.add_parser("identify", help="identify linear activation models at a sample rate",
                       description="Simulates the nonlinear activation dynamics on gait-like excitations (or the "
                                   "envelopes in --emg) and fits output-error models of order 1 and 2 with DC gain 1.")
    from physinv.options import add_arguments

    add_arguments(p, "identify")
    p.add_argument("--emg", default=None, help="EMG envelopes (.sto/.mot/.csv) to use as excitation signals")
    p.add_argument("--tau-act", type=float, default=None, help=argparse.SUPPRESS)
    p.add_argument("--tau-deact", type=float, default=None, help=argparse.SUPPRESS)
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(func=cmd_identify)


def _inspect_parser(sub: Any) -> None:
    """The ``physinv inspect`` subcommand."""
    p = sub.add_parser("inspect", help="describe a problem file", description="Prints what a problem file contains.")
    p.add_argument("file")
    p.set_defaults(func=cmd_inspect)


def _report_parser(sub: Any) -> None:
    """The ``physinv report`` subcommand."""
    p = sub.add_parser("report", help="write a self-contained HTML report for run folders",
                       description="Writes OUTDIR/report.html for each run folder (from its files alone: tables, EMG "
                                   "agreement, gait events, forces, reserves vs the 5 % guideline, solver statuses, "
                                   "figures embedded) and, for several folders, a batch summary page. A `physinv batch` "
                                   "folder stands for all its trials.")
    p.add_argument("dirs", nargs="+", metavar="OUTDIR", help="output folder(s) of physinv demo/run/batch")
    p.add_argument("--batch-out", default=None, metavar="FILE",
                   help="batch summary page (default with several folders: batch_report.html in their common parent)")
    p.add_argument("--quiet", action="store_true", help="no progress messages")
    p.set_defaults(func=cmd_report)


def _joint_loads_parser(sub: Any) -> None:
    """The ``physinv joint-loads`` subcommand."""
    p = sub.add_parser("joint-loads", help="hip, knee and ankle joint reaction forces of a run folder (needs OpenSim)",
                       description="Runs OpenSim's AnalyzeTool with a JointReaction analysis on the muscle and actuator "
                                   "forces of a physinv output folder (physiological and classical inverse), on the model "
                                   "processed as at import but with its geometric muscle paths, and writes "
                                   "OUTDIR/joint_reactions.csv (N and body weights), joint_reactions.json (peaks, frames, "
                                   "force check) and joint_reactions.png. Inputs come from the run's provenance; for the "
                                   "embedded demo trial they live in ../shared (or give --shared DIR, or the files).")
    p.add_argument("dir", metavar="OUTDIR", help="output folder of physinv demo/run")
    g = p.add_argument_group("OpenSim inputs (default: the run's provenance)")
    g.add_argument("--model", help="model .osim the run's problem was imported from")
    g.add_argument("--coordinates", help="kinematics .sto/.mot of the import")
    g.add_argument("--external-loads", help="ExternalLoads .xml of the import")
    g.add_argument("--function-based-paths",
                   help="FunctionBasedPathSet .xml of the import (only for the force check; the reactions use the "
                        "geometric paths)")
    _add_joint_load_options(p, flag=False)
    p.add_argument("--joints", default=None, metavar="J1,J2,...",
                   help="joints of the model (default: its hip, knee and ankle joints of both sides, found by the "
                        "coordinates they carry: hip_flexion_r, knee_angle_r, ankle_angle_r, ...)")
    p.add_argument("--express-in", default="child", metavar="FRAME",
                   help="frame of the Fx/Fy/Fz components: child (default: femur, tibia, talus), parent, ground or a "
                        "body name; the resultant does not depend on it")
    p.add_argument("--body-mass", type=float, default=None, metavar="KG",
                   help="body mass for body weights (default: the run's provenance, else the model's mass)")
    p.add_argument("--keep-workdir", default=None, metavar="DIR",
                   help="keep OpenSim's files (jr_setup.xml for opensim-cmd run-tool, model, states, forces, log) here")
    p.add_argument("--no-plot", action="store_true", help="do not write joint_reactions.png")
    p.add_argument("--json", action="store_true", help="print joint_reactions.json")
    p.add_argument("--quiet", action="store_true", help="no progress messages")
    p.set_defaults(func=cmd_joint_loads)


def _validate_parser(sub: Any) -> None:
    """The ``physinv validate`` subcommand."""
    p = sub.add_parser("validate", help="validate physinv's estimates against measurements",
                       description="Validation harnesses; `physinv validate knee-loads` scores the methods against "
                                   "the in-vivo knee contact force of an instrumented implant (Grand Challenge data).")
    vsub = p.add_subparsers(dest="validation", required=True, metavar="WHAT")
    v = vsub.add_parser("knee-loads", help="left knee contact force vs the instrumented implant (needs OpenSim)",
                        description="For each trial folder of DATA (NAME_kinematics.mot, NAME_External_Forces.xml, "
                                    "NAME_eTibia_in_vivo.csv, reference_SO_JR/): import, solve with each method, "
                                    "compute the walker_knee_l reaction on tibia_l, and compare its total magnitude "
                                    "over the gait cycle (101 samples, body weights) with the measurement: RMSE, r, R², "
                                    "peak errors. Writes OUT/NAME.json, .png, _curves.csv, .html.")
    v.add_argument("--data", required=True, metavar="DIR", help="folder holding the model .osim and the trial folders "
                                                                "(e.g. ../shared/data/gc5)")
    v.add_argument("--model", default=None, help="model .osim (default: the one in DATA)")
    v.add_argument("--trials", default=None, metavar="T1,T2", help="trials (folder name's last part, e.g. ss1); default all")
    v.add_argument("--methods", default=None, metavar="M1,M2",
                   help="from physinv_default, classical, mocoinverse, stress3, activation2_mocoinverse_processing, "
                        "activation2_model_floor, activation2_widened_fl, emg_informed, emg_informed_w03, "
                        "emg_informed_w3, emg_informed_w10, emg_informed_model_floor, compliant_published_fl_passive; "
                        "diagnostics default_grf_as_given, default_passive; the muscle-model ladder's rungs rung_h1, "
                        "rung_mixed, rung_h2, rung_h3, rung_np (default: all but the diagnostics and the rungs)")
    v.add_argument("--lowpass", type=float, default=6.0, metavar="HZ", help="kinematics low-pass (default 6, as the source)")
    v.add_argument("--body-weight", type=float, default=735.75, metavar="N",
                   help="body weight for BW (default 735.75 N = 75 kg × 9.81, as the GC5 source)")
    v.add_argument("--jobs", type=int, default=1, metavar="N", help="trials solved at once, in separate processes")
    v.add_argument("--out", required=True, metavar="DIR", help="output folder")
    v.add_argument("--name", default="knee_loads", help="file stem of the outputs (default knee_loads)")
    v.add_argument("--quiet", action="store_true", help="no progress messages")
    v.set_defaults(func=cmd_validate_knee_loads)


def _batch_parser(sub: Any) -> None:
    """The ``physinv batch`` subcommand."""
    p = sub.add_parser("batch", help="solve every trial of a manifest (CSV/YAML), resumable, locally or on Dask",
                       description="Runs every trial of MANIFEST (one trial per row: id, problem file or OpenSim "
                                   "inputs, settings; see docs/batch.md) into DIR/trials/, with DIR/summary.csv and "
                                   "DIR/summary.json. A rerun reuses complete outputs of the same inputs and settings. "
                                   "Exit code 0: all trials succeeded, 2: some failed, 1: usage error, 130: interrupted.")
    p.add_argument("manifest", help="manifest .csv or .yaml")
    p.add_argument("--out", required=True, metavar="DIR", help="batch output folder")
    _add_batch_options(p)
    from physinv.options import add_arguments

    add_arguments(p, "batch")
    p.add_argument("--retry-failed", action="store_true",
                   help="also redo trials whose earlier outputs are complete but did not succeed")
    p.add_argument("--force", action="store_true", help="redo every trial, even with complete outputs")
    p.add_argument("--memory-per-trial", type=float, default=None, metavar="GB",
                   help="memory one trial needs (default: estimated from its size); caps the local workers")
    p.add_argument("--report", action="store_true", help="write DIR/report.md and print it")
    p.set_defaults(func=cmd_batch)


def _random_starts_parser(sub: Any) -> None:
    """The ``physinv random-starts`` subcommand."""
    p = sub.add_parser("random-starts", help="Phase II from N random starts vs the hot start, in resumable chunks",
                       description="Splits N random starts of Phase II on one block into chunks (one task each, "
                                   "DIR/chunks/chunk_XXXX.json), on local processes or Dask; --time-limit S "
                                   "limits each Phase II solve (default 60 s); a rerun computes only "
                                   "missing chunks; DIR/summary.json and DIR/starts.csv hold the merged study, "
                                   "with the hot start's certified lower bound (--certify bound by default, "
                                   "DIR/certificate.json) beside the starts; exit code 3 if a start lies below "
                                   "it (an invalid bound).")
    p.add_argument("problem", help="problem file (.npz)")
    p.add_argument("--starts", type=int, default=100, help="number of random starts N (default 100)")
    p.add_argument("--chunk", type=int, default=50, help="starts per chunk (default 50)")
    p.add_argument("--block", default="0", help="block label (right, left, ...) or index (default 0)")
    p.add_argument("--start-seed", type=int, default=0, metavar="SEED",
                   help="start i uses seed SEED + i (default 0); --seed sets the identification seed as in run")
    p.add_argument("--plot", action="store_true",
                   help="DIR/random_starts.png: exit classes, and the converged starts' (f - f_hot)/f_hot against "
                        "their time ratio, with the certified lower bound (--certify) as the line none may cross")
    _add_batch_options(p)
    _add_solve_options(p, "random-starts")
    p.set_defaults(func=cmd_random_starts)


def _calibrate_emg_parser(sub: Any) -> None:
    """The ``physinv calibrate-emg`` subcommand."""
    p = sub.add_parser("calibrate-emg", help="fit EMG scale factors (and delays) on a subject's calibration trials",
                       description="Solves each calibration trial with EMG tracking and the scale factors free, and "
                                   "writes their mean (and every trial's values) to --output, a small JSON file that "
                                   "`physinv run/demo/batch --emg-scales FILE` applies to the subject's other trials "
                                   "with the scale factors (and delays) fixed. See physinv.emg_calibration.")
    p.add_argument("problems", nargs="+", metavar="PROBLEM", help="calibration trials (.npz problem files), one subject")
    p.add_argument("--output", "-o", required=True, metavar="FILE", help="calibration file to write (.json)")
    p.add_argument("--emg-fit-delays", action="store_true",
                   help="also fit each tracked channel's electromechanical delay in 0–100 ms (Phase I search)")
    _add_solve_options(p, "calibrate-emg")
    _add_emg_map_options(p, "calibrate-emg")
    p.set_defaults(func=cmd_calibrate_emg)


def _show_warning(message: Any, category: type, filename: str, lineno: int, file: Any = None, line: Any = None) -> None:
    """warnings.showwarning for the command line: one line per warning, no echoed source line."""
    text = " ".join(str(message).split())
    print(f"physinv: warning: {text}", file=file or sys.stderr, flush=True)


def main(argv: Sequence[str] | None = None) -> int:
    import warnings

    from physinv.hints import cli_hints

    args = build_parser().parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)  # the command as given, for its rerun line
    previous = warnings.showwarning
    warnings.showwarning = _show_warning
    try:
        with cli_hints():
            return int(args.func(args) or 0)
    except PhysinvError as exc:
        print(f"physinv: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("physinv: interrupted", file=sys.stderr)
        return 130
    finally:
        warnings.showwarning = previous


def _fast_exit_allowed() -> bool:
    """Whether `run` may leave with ``os._exit``: nothing is left that the interpreter's teardown
    would still do for the user (no other live non-daemon thread to join, no tracer, profiler or
    coverage measurement that writes its data at exit, and ``PHYSINV_FULL_EXIT`` unset)."""
    import os
    import threading

    if os.environ.get("PHYSINV_FULL_EXIT") or sys.gettrace() is not None or sys.getprofile() is not None:
        return False
    if "coverage" in sys.modules:
        return False
    main_thread = threading.main_thread()
    return not any(t.is_alive() and not t.daemon for t in threading.enumerate() if t is not main_thread)


def run() -> None:
    """The command line's entry point (``physinv``, ``python -m physinv``): `main`, then exit.

    When the command is done its files are written (and fsynced) and its output is flushed here,
    so the process leaves with ``os._exit`` instead of tearing down the ~1000 modules of numpy,
    SciPy, cvxpy and CasADi first. ``PHYSINV_FULL_EXIT=1`` keeps the full teardown; alternating
    ``python -m physinv demo --json --quiet --out DIR`` with and without it, 6 runs each on the
    shared 2-core machine: wall median 4.26 → 3.90 s, CPU 2.89 → 2.54 s (load 2.5–3.5); with
    ``--parallel false`` wall median 2.69 → 2.50 s, minimum 2.34 → 2.22 s (load 3.5). A normal
    exit wherever the teardown still has work (`_fast_exit_allowed`). SIGTERM stops a command as
    Ctrl-C does (exit code 130); a second of either ends it at once (`interrupt_on_signals`).
    """
    import logging
    import os

    from physinv.processes import interrupt_on_signals

    interrupt_on_signals()
    code = main()
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    except (OSError, ValueError):  # a closed or broken stream: let the normal exit report it
        sys.exit(code)
    if not _fast_exit_allowed():
        sys.exit(code)
    logging.shutdown()  # flush any log handlers (what the teardown's atexit would do)
    os._exit(code)


if __name__ == "__main__":  # pragma: no cover
    run()
