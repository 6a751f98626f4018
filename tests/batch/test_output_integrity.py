"""No output folder ever claims results it does not hold: one writer per folder, outputs confined
to ``--out``, folders replaced as a whole, crashes and full disks leave the old run readable.

Each test is named after the fault it reproduces (docs/hostile_inputs.md, round 2, is the table).
"""
from __future__ import annotations

import errno
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from physinv.batch.manifest import read_manifest
from physinv.batch.runner import run_batch
from physinv.cli import main
from physinv.errors import PhysinvInputError
from physinv.experiments.synthetic import make_problem
from tests.conftest import tmpfs
from physinv.io import run_folder
from physinv.io.results import is_complete, read_result
from physinv.plausibility import DEFAULT_TIME_LIMIT_S
from tests.batch.guards import no_solver

REPO = Path(__file__).resolve().parents[2]
ENV = {**os.environ, "PYTHONPATH": str(REPO)}


@pytest.fixture(scope="module")
def pfile(tmp_path_factory) -> Path:
    return make_problem(8, 30, 3, 60.0, seed=0).problem.save(tmp_path_factory.mktemp("p") / "p.npz")


def _listing(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def _consistent(folder: Path) -> None:
    """The folder holds exactly the files its summary.json lists, and read_result loads it."""
    summary = json.loads((folder / "summary.json").read_text())
    assert sorted(p.name for p in folder.iterdir()) == sorted(summary["files"])
    read_result(folder)


def _leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.parent.iterdir() if p.name.startswith(f".{folder.name}."))


# ------------------------------------------------------------------------------ 1 and 4: batch outputs
def _manifest(tmp_path: Path, pfile: Path, outputs: list[str]) -> Path:
    m = tmp_path / "m.csv"
    rows = [f"t{i},{pfile},{o},{obj}" for i, (o, obj) in enumerate(zip(outputs, ["stress2", "excitation"] * 5))]
    m.write_text("id,problem,output,objective\n" + "\n".join(rows) + "\n")
    return m


@pytest.mark.parametrize("outputs", [["shared", "sub/../shared"], ["shared", "./shared"], ["Shared", "shared"],
                                     ["a", "a/b"]])
def test_two_trials_never_share_a_folder(tmp_path, pfile, outputs):
    m = _manifest(tmp_path, pfile, outputs)
    out = tmp_path / "out"
    with pytest.raises(PhysinvInputError, match="output"):
        run_batch(m, out, progress=False)
    assert not (out / "shared").exists() and not (out / "a").exists()  # refused before anything ran


def test_symlink_alias_is_refused(tmp_path, pfile):
    out = tmp_path / "out"
    (out / "real").mkdir(parents=True)
    (out / "alias").symlink_to(out / "real")
    with pytest.raises(PhysinvInputError, match="same folder"):
        run_batch(_manifest(tmp_path, pfile, ["real", "alias"]), out, progress=False)


@pytest.mark.parametrize("output", ["../../escaped_out", "{abs}", "~/escaped", "..", ".", "trials/x", "summary.json",
                                    ".hidden", "link/inside"])
def test_output_escaping_out_is_refused(tmp_path, pfile, output):
    outside = tmp_path / "outside"
    outside.mkdir()
    out = tmp_path / "deep" / "out"
    out.mkdir(parents=True)
    (out / "link").symlink_to(outside)
    m = _manifest(tmp_path, pfile, [output.replace("{abs}", str(outside))])
    with pytest.raises(PhysinvInputError, match="column 'output'"):
        run_batch(m, out, progress=False)
    assert list(outside.iterdir()) == [] and not (tmp_path / "escaped_out").exists()


def test_plain_outputs_still_run(tmp_path, pfile):
    out = tmp_path / "out"
    run = run_batch(_manifest(tmp_path, pfile, ["group/a", "group/b"]), out, progress=False, workers=1)
    assert run.exit_code == 0
    for name in ("a", "b"):
        _consistent_trial(out / "group" / name)
    assert read_manifest(tmp_path / "m.csv")[1].output == Path("group/b")


def _consistent_trial(folder: Path) -> None:
    summary = json.loads((folder / "summary.json").read_text())
    assert sorted(p.name for p in folder.iterdir()) == sorted(summary["files"] + [".physinv-key"])


# ------------------------------------------------------------------------------ 2: concurrent runs
@pytest.mark.slow
def test_concurrent_runs_into_one_folder(tmp_path, pfile):
    out = tmp_path / "shared_out"
    cmd = [sys.executable, "-m", "physinv", "run", str(pfile), "--out", str(out), "--quiet"]
    procs = [subprocess.Popen(cmd + extra, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for extra in (["--objective", "stress2"], ["--objective", "excitation", "--phases", "phase1,phase2"])]
    results = [(p.wait(timeout=300), p.stdout.read(), p.stderr.read()) for p in procs]
    codes = sorted(r[0] for r in results)
    assert all("Traceback" not in r[2] for r in results), results
    if codes == [0, 1]:  # one ran, the other was refused before solving
        refused = next(r for r in results if r[0] == 1)
        assert "another physinv run (pid" in refused[2] and "choose another --out" in refused[2]
    else:  # the first finished before the second took the lock: one run replaced the other whole
        assert codes == [0, 0], results
    _consistent(out)
    assert _leftovers(out) == []


def test_second_writer_refused_while_the_first_holds_the_folder(tmp_path, pfile):
    out = tmp_path / "o"
    holder = subprocess.Popen([sys.executable, "-c", (
        "import sys, time; from physinv.locks import run_folder_lock\n"
        f"with run_folder_lock({str(out)!r}):\n    print('held', flush=True); time.sleep(60)")],
        env=ENV, stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        with no_solver(), pytest.raises(PhysinvInputError, match=rf"another physinv run \(pid {holder.pid}\) is using"):
            main_raise(["run", str(pfile), "--out", str(out), "--quiet"])
        assert not out.exists()
    finally:
        holder.kill()
        holder.wait()
    assert main(["run", str(pfile), "--out", str(out), "--quiet", "--phases", "phase1"]) == 0  # released by the kill


def main_raise(argv: list[str]) -> int:
    """The CLI's command function itself (main() turns errors into exit code 1)."""
    from physinv.cli import build_parser

    args = build_parser().parse_args(argv)
    return args.func(args)


# ------------------------------------------------------------------------------ 3: stale files
def test_rerun_with_fewer_phases_leaves_no_stale_files(tmp_path, pfile, capsys):
    out = tmp_path / "D"
    assert main(["run", str(pfile), "--out", str(out), "--quiet"]) == 0
    assert (out / "classical_force.csv").is_file()
    (out / "report.html").write_text("a report of the first run")
    assert main(["run", str(pfile), "--phases", "phase1,phase2", "--objective", "excitation", "--out", str(out),
                 "--quiet"]) == 0
    assert not list(out.glob("classical_*")) and not (out / "report.html").exists()
    assert read_result(out).classical == {}
    _consistent(out)


def test_a_folder_of_other_files_is_refused_before_solving(tmp_path, pfile, capsys):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "thesis.tex").write_text("precious")
    assert main(["run", str(pfile), "--out", str(out), "--quiet"]) == 1
    assert "not a physinv run" in capsys.readouterr().err
    assert _listing(out) == {"thesis.tex": b"precious"}


# ------------------------------------------------------------------------------ 5: runaway values, time limit
def test_fmax_1e30_refused_when_the_problem_is_loaded(tmp_path, pfile):
    """Refused by the data model itself (it ran past 5 min in a solve before), so every way in is covered."""
    from physinv.problem import Problem

    arrays = dict(np.load(pfile, allow_pickle=False))
    arrays["muscle_max_isometric_force"] = np.full_like(arrays["muscle_max_isometric_force"], 1e30)
    bad = tmp_path / "fmax.npz"
    np.savez(bad, **arrays)
    with pytest.raises(PhysinvInputError, match=r"max_isometric_force of muscle 'm\d+' is 1e\+30 N, outside the "
                                                r"plausible range \(0, 100000\] N"):
        Problem.load(bad)


def test_emg_times_1e30_refused(tmp_path):
    from physinv.problem import EMG

    p = make_problem(8, 30, 3, 60.0, seed=0).problem
    emg = EMG(("c0",), np.full((p.n_samples, 1), 1e30), {"c0": (p.muscle_names[0],)})
    with pytest.raises(PhysinvInputError, match=r"emg channel 'c0' is 1e\+30 .* outside the plausible range"):
        p.replace(emg=emg)


def test_default_time_limit_in_run_and_batch(tmp_path, pfile):
    from physinv.batch.runner import _plan
    from physinv.cli import _settings, build_parser
    from physinv.options import parsed_options, with_defaults

    parse = build_parser().parse_args
    assert _settings(parse(["run", str(pfile)])).time_limit_s == DEFAULT_TIME_LIMIT_S
    assert _settings(parse(["demo"])).time_limit_s == DEFAULT_TIME_LIMIT_S
    assert _settings(parse(["run", str(pfile), "--time-limit", "5"])).time_limit_s == 5.0
    assert _settings(parse(["run", str(pfile), "--time-limit", "none"])).time_limit_s is None
    args = parse(["batch", "m.csv", "--out", "o"])
    assert with_defaults(parsed_options(args, "batch"), "batch")["time_limit_s"] == DEFAULT_TIME_LIMIT_S
    spec = read_manifest(_manifest(tmp_path, pfile, ["x"]))[0]
    _, task = _plan(spec, tmp_path / "out", DEFAULT_TIME_LIMIT_S, force=False, retry_failed=False)
    assert task.arg.settings.time_limit_s == DEFAULT_TIME_LIMIT_S and task.limit_s > DEFAULT_TIME_LIMIT_S


# ------------------------------------------------------------------------------ 6: failed rewrites
KILLER = """
import sys, time
import physinv.io.results as R
orig, n = R._csv, [0]
def slow(*a, **k):
    n[0] += 1
    if n[0] == 3:
        print("writing", flush=True)
        time.sleep(120)
    return orig(*a, **k)
R._csv = slow
from physinv.cli import main
sys.exit(main(["run", sys.argv[1], "--out", sys.argv[2], "--quiet", "--phases", "phase1"]))
"""


def test_sigkill_during_a_rewrite_leaves_the_old_run_readable(tmp_path, pfile):
    out = tmp_path / "D"
    assert main(["run", str(pfile), "--out", str(out), "--quiet"]) == 0
    before = _listing(out)
    proc = subprocess.Popen([sys.executable, "-c", KILLER, str(pfile), str(out)], env=ENV, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "writing", proc.stderr.read()
        assert _leftovers(out)  # the new run is being written beside the old one
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        proc.kill()
    assert _listing(out) == before and is_complete(out)  # the old run, whole, with its marker
    _consistent(out)
    assert main(["run", str(pfile), "--out", str(out), "--quiet", "--phases", "phase1"]) == 0
    assert _leftovers(out) == []  # the killed writer's staging folder was cleared
    assert not (out / "classical_force.csv").exists()
    _consistent(out)


def test_killed_between_the_two_renames_is_recovered(tmp_path):
    target = tmp_path / "D"
    aside = tmp_path / ".D.old-abc"
    aside.mkdir()
    (aside / "summary.json").write_text("{}")
    (tmp_path / ".D.staging-xyz").mkdir()
    run_folder.recover(target)
    assert (target / "summary.json").is_file() and _leftovers(target) == []


def test_publish_without_rename_exchange(tmp_path, pfile, monkeypatch):
    monkeypatch.setattr(run_folder, "_exchange", lambda a, b: False)
    out = tmp_path / "D"
    assert main(["run", str(pfile), "--out", str(out), "--quiet"]) == 0
    assert main(["run", str(pfile), "--out", str(out), "--quiet", "--phases", "phase1"]) == 0
    assert not (out / "classical_force.csv").exists() and _leftovers(out) == []
    _consistent(out)


def test_injected_enospc_is_a_clear_error_and_the_folder_is_unchanged(tmp_path, pfile, monkeypatch, capsys):
    import physinv.io.results as results

    out = tmp_path / "D"
    assert main(["run", str(pfile), "--out", str(out), "--quiet"]) == 0
    before = _listing(out)
    calls = [0]
    real = results.atomic_write

    def full(path, write):
        calls[0] += 1
        if calls[0] > 4:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
        return real(path, write)

    monkeypatch.setattr(results, "atomic_write", full)
    monkeypatch.setattr(results, "write_table", lambda p, *a, **k: full(p, lambda f: f.write(b"x")))
    capsys.readouterr()
    assert main(["run", str(pfile), "--out", str(out), "--quiet", "--phases", "phase1"]) == 1
    err = capsys.readouterr().err
    assert "No space left on device" in err and "the folder is unchanged" in err and "free disk space" in err
    assert f"cannot write the run to {out}:" in err
    assert _listing(out) == before and _leftovers(out) == []


@pytest.fixture
def small_tmpfs(tmp_path):
    """A 1 MB tmpfs (needs root and a kernel that lets this container mount; skipped otherwise: the
    injected ENOSPC test covers it)."""
    with tmpfs(tmp_path / "tmpfs", "1m") as mnt:
        yield mnt


def test_full_disk_is_a_clear_error_and_no_broken_folder(tmp_path, small_tmpfs):
    p = make_problem(12, 400, 3, 100.0, seed=1).problem.save(tmp_path / "big.npz")
    out = small_tmpfs / "D"
    cmd = [sys.executable, "-m", "physinv", "run", str(p), "--out", str(out), "--quiet", "--phases", "phase1"]
    first = subprocess.run(cmd, env=ENV, capture_output=True, text=True)
    if first.returncode != 0:
        pytest.skip(f"one run does not fit the 1 MB tmpfs: {first.stderr[-300:]}")
    before = _listing(out)
    filler = small_tmpfs / "filler"
    free = os.statvfs(small_tmpfs).f_bavail * os.statvfs(small_tmpfs).f_frsize
    filler.write_bytes(b"\0" * max(0, free - sum(map(len, before.values())) // 2))  # room for half a run
    second = subprocess.run(cmd, env=ENV, capture_output=True, text=True)
    assert second.returncode == 1, second
    assert "No space left on device" in second.stderr and "Traceback" not in second.stderr
    assert _listing(out) == before and _leftovers(out) == []
    _consistent(out)


# ------------------------------------------------------------------------------ 7: Dask, killed worker
@pytest.mark.slow
def test_dask_worker_killed_mid_batch_every_trial_computed_once(tmp_path):
    p = make_problem(24, 300, 3, 100.0, seed=2).problem.save(tmp_path / "p.npz")
    m = tmp_path / "m.csv"
    m.write_text("id,problem,seed\n" + "".join(f"t{i},{p},{i}\n" for i in range(6)))
    out = tmp_path / "out"
    box: dict = {}
    th = threading.Thread(target=lambda: box.update(run=run_batch(m, out, scheduler="local", workers=2,
                                                                    progress=False)))
    th.start()
    logs = out / ".physinv-running"
    killed = None
    end = time.monotonic() + 240
    while th.is_alive() and killed is None and time.monotonic() < end:
        time.sleep(0.1)
        events = {f.stem: [json.loads(x) for x in f.read_text().splitlines() if x.strip()] for f in logs.glob("*.log")}
        published_pids = {e["pid"] for ev in events.values() for e in ev if e["event"] == "published"}
        for tid, ev in events.items():  # a trial running on a worker that already finished one
            if ev and ev[-1]["event"] == "started" and ev[-1]["pid"] in published_pids:
                os.kill(ev[-1]["pid"], signal.SIGKILL)
                killed = tid
                break
    th.join(timeout=600)
    assert killed is not None, "no worker was killed (trials too fast?)"
    run = box["run"]
    assert run.exit_code == 0, run.rows
    for r in run.rows:
        ev = [json.loads(x) for x in (logs / f"{r['id']}.log").read_text().splitlines()]
        assert [e["event"] for e in ev].count("published") == 1, (r["id"], ev)  # computed and written exactly once
        assert r["attempts"] == [e["event"] for e in ev].count("started")
    assert next(r for r in run.rows if r["id"] == killed)["attempts"] == 2


# ------------------------------------------------------------------------------ 9: large tables
def test_read_table_in_chunks_equals_the_whole(tmp_path, monkeypatch):
    from physinv.io import sto

    rng = np.random.default_rng(0)
    t = np.arange(103) / 100.0
    data = rng.standard_normal((103, 3))
    path = sto.write_table(tmp_path / "t.sto", t, ["a", "b", "c"], data)
    whole = sto.read_table(path)
    monkeypatch.setattr(sto, "_CHUNK_LINES", 7)
    chunked = sto.read_table(path)
    assert np.array_equal(whole.data, chunked.data) and np.array_equal(whole.time, chunked.time)
    lines = path.read_text().splitlines()
    k = next(i for i, ln in enumerate(lines) if ln.startswith("time")) + 50
    lines[k] = lines[k].replace("\t", "\tx", 1)
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(PhysinvInputError, match=rf"line {k + 1}, column 'a': cell 'x"):
        sto.read_table(path)


@pytest.mark.parametrize("fs", ["1", "3", "1e6", "0", "-5", "nan"])
def test_identify_rejects_rates_outside_the_range(fs, capsys):
    assert main(["identify", "--sample-rate", fs]) == 1
    assert "expected a number in [10, 2000] Hz" in capsys.readouterr().err


def test_every_staged_file_is_flushed_before_the_publish_and_an_fsync_error_fails_it(tmp_path, pfile,
                                                                                          monkeypatch, capsys):
    out = tmp_path / "D"
    synced: list[str] = []
    real_fsync, real_rename = os.fsync, os.rename

    def fsync(fd):
        synced.append(os.readlink(f"/proc/self/fd/{fd}") if os.path.exists("/proc/self/fd") else str(fd))
        return real_fsync(fd)

    def rename(a, b):  # the publish: every staged file is on disk by then
        if ".staging-" in str(a):
            staged = {str(p) for p in Path(a).iterdir()}
            assert staged <= set(synced), sorted(staged - set(synced))
        return real_rename(a, b)

    monkeypatch.setattr(run_folder.os, "fsync", fsync)
    monkeypatch.setattr(run_folder.os, "rename", rename)
    assert main(["run", str(pfile), "--out", str(out), "--quiet"]) == 0
    _consistent(out)
    before = _listing(out)

    def failing(fd):
        raise OSError(errno.EIO, os.strerror(errno.EIO))

    monkeypatch.setattr(run_folder.os, "fsync", failing)
    assert main(["run", str(pfile), "--out", str(out), "--quiet", "--phases", "phase1"]) != 0
    assert "Input/output error; the folder is unchanged" in capsys.readouterr().err
    assert _listing(out) == before and _leftovers(out) == []
