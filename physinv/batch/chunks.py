"""Random-start studies in chunks: each chunk of starts is one task, written atomically, resumable.

``run_chunked_random_starts`` splits starts 0..N-1 into chunks of ``chunk`` consecutive starts.
Chunk i is one task calling ``run_random_starts(..., start_indices=[...])`` (start s uses seed
``seed + s``, so a chunk gives the same points wherever and whenever it runs); it writes
``DIR/chunks/chunk_XXXX.json`` atomically. A rerun reuses every chunk file of the same study key
and start indices and computes only the others; raising N later reuses the chunks already done.
The merged result is ``DIR/summary.json`` (``RandomStartStudy.summary()`` over all starts; every
chunk recomputes the hot start, the one of median wall time is kept) and ``DIR/starts.csv`` (one
row per start).

The study key hashes the problem file's sha256, the problem transforms, the settings, block,
seed, per-start time limit and chunk size; ``DIR/study.json`` records it, and a run whose key
differs from the one in DIR is refused (use another --out). A chunk's wall-clock limit is
``(starts + 1) · time_limit · 1.1 + 60 s`` (each Phase II solve is limited to ``time_limit``).
"""
from __future__ import annotations

import csv
import io
import json
import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from physinv.atomic import atomic_write
from physinv.batch.hashing import canonical_hash, file_sha256, settings_record
from physinv.batch.progress import BatchProgress
from physinv.batch.resources import (
    PER_MUSCLE_SAMPLE_BYTES,
    WORKER_BASE_BYTES,
    muscle_samples,
    plan_workers,
)
from physinv.batch.supervise import Task, TaskOutcome, supervise
from physinv.batch.trial import utc_now
from physinv.errors import PhysinvError, PhysinvInputError
from physinv.io.paths import recorded_path
from physinv.io.results import write_json
from physinv.locks import folder_lock
from physinv.status import Status

CHUNKS_FOLDER = "chunks"
STUDY_FILE = "study.json"
CHUNK_GRACE_S = 60.0
PRELOAD = ("physinv.experiments.random_starts", "physinv.io.results")


@dataclass(frozen=True)
class ChunkJob:
    """One chunk of a random-start study (picklable)."""

    problem: str
    transforms: dict[str, float]
    settings: Any
    block: str | int
    seed: int
    time_limit_s: float
    chunk: int
    start_indices: tuple[int, ...]
    study_key: str
    path: str


def chunk_path(out: Path, chunk: int) -> Path:
    """``out/chunks/chunk_XXXX.json``."""
    return Path(out) / CHUNKS_FOLDER / f"chunk_{chunk:04d}.json"


def plan_chunks(n_starts: int, chunk: int) -> list[tuple[int, ...]]:
    """Start indices of each chunk: consecutive runs of ``chunk`` starts covering 0..n_starts-1."""
    if n_starts < 1 or chunk < 1:
        raise PhysinvInputError(f"--starts and --chunk must be at least 1, got {n_starts} and {chunk}")
    return [tuple(range(i, min(i + chunk, n_starts))) for i in range(0, n_starts, chunk)]


def run_chunk(job: ChunkJob) -> dict[str, Any]:
    """Worker side: the chunk's starts (and the hot start), written to ``job.path``; a status dict."""
    t0 = time.perf_counter()
    try:
        from physinv.experiments.random_starts import run_random_starts

        problem = load_study_problem(job.problem, job.transforms)
        study = run_random_starts(problem, job.settings, block=job.block, n_starts=len(job.start_indices),
                                  seed=job.seed, time_limit_s=job.time_limit_s,
                                  start_indices=list(job.start_indices))
        meta = {k: getattr(study, k) for k in ("block", "muscles", "samples", "sample_rate_hz", "phase1_s")}
        write_json(Path(job.path), {"study_key": job.study_key, "chunk": job.chunk,
                                    "start_indices": list(job.start_indices), "meta": meta,
                                    "hot": asdict(study.hot), "starts": [asdict(s) for s in study.starts],
                                    "wall_s": time.perf_counter() - t0, "finished_utc": utc_now()})
        return {"status": "done", "chunk": job.chunk, "wall_s": time.perf_counter() - t0}
    except PhysinvError as exc:
        return {"status": Status.ERROR, "chunk": job.chunk, "error": str(exc), "wall_s": time.perf_counter() - t0}


def load_study_problem(path: str, transforms: dict[str, float]) -> Any:
    """The problem file with t0/t1 (s) and sample_rate (Hz) applied."""
    from physinv.io.load import load_problem

    return load_problem({"problem": path}, transforms)


def read_chunk(path: Path, key: str, indices: tuple[int, ...]) -> dict[str, Any] | None:
    """A finished chunk file of this study and these starts, or None (missing, partial, other study)."""
    try:
        doc = json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(doc, dict) or doc.get("study_key") != key or tuple(doc.get("start_indices", ())) != indices:
        return None
    return doc


@dataclass
class StudyRun:
    """The merged study and how its chunks went."""

    summary: dict[str, Any]
    interrupted: bool = False
    computed: list[int] = field(default_factory=list)
    failed: list[dict[str, Any]] = field(default_factory=list)
    rows: list[dict[str, Any]] = field(default_factory=list)  # one per start (DIR/starts.csv's)

    @property
    def exit_code(self) -> int:
        """0 every chunk done, 2 some failed, 130 interrupted."""
        if self.interrupted:
            return 130
        return 2 if self.failed else 0


def run_chunked_random_starts(problem: str | Path, out: str | Path, *, starts: int, chunk: int = 50,
                              settings: Any = None, block: str | int = 0, seed: int = 0,
                              time_limit_s: float = 60.0, transforms: dict[str, float] | None = None,
                              scheduler: str | None = None, workers: int | None = None,
                              progress: bool = True, tty: bool | None = None) -> StudyRun:
    """``starts`` random starts of Phase II on one block, in chunks (see module docstring).

    Args:
        problem: the problem file (.npz).
        settings: `Settings` (default physinv's); ``time_limit_s`` is per Phase II solve (s).
        scheduler, workers: as :func:`physinv.batch.runner.run_batch`.
    """
    from physinv.settings import Settings

    settings = (settings or Settings()).replace(parallel=False)
    transforms = dict(transforms or {})
    if not (math.isfinite(time_limit_s) and time_limit_s > 0):
        raise PhysinvInputError(f"--time-limit must be positive seconds, got {time_limit_s}")
    plan = plan_chunks(starts, chunk)
    out = Path(out)
    problem = Path(problem)
    from physinv.solver.prepare import prepare

    prepare(load_study_problem(str(problem), transforms), settings).block(block)  # a bad file or block: an error now
    sha = file_sha256(problem, "problem")
    key = canonical_hash({"v": 1, "problem_sha256": sha, "transforms": transforms,
                          "settings": settings_record(settings), "block": block, "seed": seed,
                          "time_limit_s": time_limit_s, "chunk": chunk})
    try:
        (out / CHUNKS_FOLDER).mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise PhysinvInputError(f"output folder {out} cannot be created: {exc}; choose another --out") from None
    t_start = time.perf_counter()
    with folder_lock(out):
        from physinv.batch.runner import remove_stale_temporaries

        remove_stale_temporaries(out)
        remove_stale_temporaries(out / CHUNKS_FOLDER)
        _check_study(out, key)
        study_meta = {"key": key, "problem": recorded_path(problem), "problem_sha256": sha, "transforms": transforms,
                      "settings": settings.to_dict(), "block": block, "seed": seed, "time_limit_s": time_limit_s,
                      "chunk": chunk, "n_starts": starts, "started_utc": utc_now()}
        write_json(out / STUDY_FILE, study_meta)
        tasks, reused = [], []
        for i, idx in enumerate(plan):
            path = chunk_path(out, i)
            if read_chunk(path, key, idx) is not None:
                reused.append(i)
                continue
            job = ChunkJob(str(problem), transforms, settings, block, seed, time_limit_s, i, idx, key, str(path))
            tasks.append(Task(key=f"chunk_{i:04d}", fn=run_chunk, arg=job,
                              marker=out / CHUNKS_FOLDER / f".chunk_{i:04d}.started",
                              limit_s=(len(idx) + 1) * time_limit_s * 1.1 + CHUNK_GRACE_S))
        bar = BatchProgress(len(plan), label="random-starts", enabled=progress, tty=tty)
        for i in reused:
            bar.finished(f"chunk_{i:04d}", "done", True, skipped=True)
        computed: list[int] = []
        failed: list[dict[str, Any]] = []
        interrupted = False
        executor_text = "none (every chunk reused)"
        if tasks:
            try:
                ex = _executor(scheduler, workers, problem, len(tasks))
            except BaseException:
                bar.close()
                raise
            executor_text = ex.describe()
            bar.message(f"{len(tasks)} chunk(s) of <= {chunk} starts to run, {len(reused)} reused; {executor_text}")

            def done(o: TaskOutcome) -> None:
                i = int(o.key.split("_")[1])
                v = o.value or {}
                ok = o.failure is None and v.get("status") == "done"
                if o.failure is not Status.NOT_RUN:
                    computed.append(i)
                if not ok:
                    failed.append({"chunk": i, "status": o.failure or v.get("status"),
                                   "error": o.message or v.get("error")})
                wall = v.get("wall_s", o.wall_s)
                bar.finished(o.key, "done" if ok else (o.failure or Status.ERROR), ok,
                             detail=f"{wall:.1f} s" if wall is not None else (o.message or ""))

            try:
                res = supervise(tasks, ex, on_done=done, on_start=lambda t: bar.started(t.key))
                interrupted = res.interrupted
            finally:
                try:
                    ex.close(kill=interrupted)
                finally:
                    bar.close()
        else:
            bar.close()
        cert = None if settings.certify == "none" or interrupted else \
            study_certificate(out, key, str(problem), transforms, settings, block, time_limit_s)
        merged = merge_chunks(out, key, plan, time_limit_s=time_limit_s, seed=seed, certificate=cert)
        doc = {"study": {**study_meta, "finished_utc": utc_now()}, "summary": merged["summary"],
               "chunks": {"total": len(plan), "done": merged["chunks_done"], "reused": len(reused),
                          "computed": len(computed), "failed": failed, "missing": merged["chunks_missing"]},
               "executor": executor_text, "wall_s": time.perf_counter() - t_start, "interrupted": interrupted}
        write_json(out / "summary.json", doc)
        text = _starts_csv(merged["rows"])
        atomic_write(out / "starts.csv", lambda f: f.write(text.encode("utf-8")))
        return StudyRun(doc, interrupted, computed, failed, merged["rows"])


CERTIFICATE_FILE = "certificate.json"


def study_certificate(out: Path, key: str, problem: str, transforms: dict[str, float], settings: Any,
                      block: str | int, time_limit_s: float) -> dict[str, Any]:
    """The hot start's certificate (``random_starts.hot_start_certificate``: one more hot-start solve
    in this process, then ``physinv.certify``), kept in ``out/certificate.json`` for the study key and
    the certificate's settings (mode, gap, time limit) and reused by reruns with the same ones."""
    from physinv.experiments.random_starts import run_random_starts

    ident = {"study_key": key, "certify": settings.certify, "certify_gap": settings.certify_gap,
             "certify_time_limit_s": settings.certify_time_limit_s}
    path = Path(out) / CERTIFICATE_FILE
    try:
        doc = json.loads(path.read_text())
        if isinstance(doc, dict) and doc.get("for") == ident and isinstance(doc.get("certificate"), dict):
            return doc["certificate"]
    except (OSError, ValueError):
        pass
    study = run_random_starts(load_study_problem(problem, transforms), settings, block=block, n_starts=0,
                              time_limit_s=time_limit_s, certify=True)
    assert study.certificate is not None
    write_json(path, {"for": ident, "certificate": study.certificate, "finished_utc": utc_now()})
    return study.certificate


def _check_study(out: Path, key: str) -> None:
    try:
        old = json.loads((out / STUDY_FILE).read_text())
    except (OSError, ValueError):
        return
    if isinstance(old, dict) and old.get("key") not in (None, key):
        raise PhysinvInputError(
            f"{out} holds a random-start study of other inputs or settings (key {str(old.get('key'))[:12]}, this one "
            f"{key[:12]}: problem, t0/t1/sample rate, settings, block, seed, time limit or chunk size differ); "
            "results are never mixed: choose another --out or delete the folder")


def _executor(scheduler: str | None, workers: int | None, problem: Path, n_tasks: int) -> Any:
    from physinv.batch.executors import DaskExecutor, LocalExecutor

    kj = muscle_samples(problem) or 100 * 200
    plan = plan_workers(workers, n_tasks, WORKER_BASE_BYTES + PER_MUSCLE_SAMPLE_BYTES * kj)
    if scheduler is None:
        return LocalExecutor(plan.workers, PRELOAD)
    return DaskExecutor(scheduler, plan.workers if scheduler == "local" else None, PRELOAD)


def merge_chunks(out: Path, key: str, plan: list[tuple[int, ...]], *, time_limit_s: float | None = None,
                 seed: int = 0, certificate: dict[str, Any] | None = None) -> dict[str, Any]:
    """The study over every finished chunk: summary (None without any), per-start rows, chunk counts;
    ``certificate``: the hot start's (``study_certificate``), beside the starts in the summary."""
    from physinv.experiments.random_starts import RandomStartStudy, StartOutcome

    docs = [(i, read_chunk(chunk_path(out, i), key, idx)) for i, idx in enumerate(plan)]
    have = [(i, d) for i, d in docs if d is not None]
    rows: list[dict[str, Any]] = []
    if not have:
        return {"summary": None, "rows": rows, "chunks_done": 0, "chunks_missing": [i for i, _ in docs]}

    def outcome(d: dict[str, Any]) -> StartOutcome:
        vals = {k: d.get(k) for k in ("start", "status", "objective", "iterations", "wall_s", "nervousness", "seed")}
        for k in ("objective", "wall_s", "nervousness"):
            vals[k] = float("nan") if vals[k] is None else float(vals[k])
        return StartOutcome(**vals)

    first = have[0][1]
    # Every chunk recomputes the hot start (same point, same objective); keep the one of median wall
    # time, so one chunk's cold-process overhead does not skew the time ratios.
    hots = sorted((d["hot"] for _, d in have), key=lambda h: (h.get("wall_s") is None, h.get("wall_s") or 0.0))
    hot = hots[(len(hots) - 1) // 2]
    starts = []
    for i, d in have:
        for s in d["starts"]:
            starts.append(outcome(s))
            rows.append({**s, "chunk": i})
    starts.sort(key=lambda s: s.start)
    rows.sort(key=lambda r: r["start"])
    m = first["meta"]
    study = RandomStartStudy(m["block"], m["muscles"], m["samples"], m["sample_rate_hz"], m["phase1_s"],
                             outcome(hot), starts, time_limit_s=time_limit_s, seed=seed, certificate=certificate)
    return {"summary": study.summary(), "rows": rows, "chunks_done": len(have),
            "chunks_missing": [i for i, d in docs if d is None]}


def _starts_csv(rows: list[dict[str, Any]]) -> str:
    cols = ["start", "seed", "chunk", "status", "objective", "iterations", "wall_s", "nervousness"]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: "" if r.get(k) is None else r.get(k) for k in cols})
    return buf.getvalue()
