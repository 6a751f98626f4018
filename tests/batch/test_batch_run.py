"""`physinv batch` end to end: 23 trials on local processes and on a Dask LocalCluster give identical
results, a broken trial is reported while the rest complete, and a rerun recomputes only what is missing."""
from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from physinv.batch.runner import run_batch
from physinv.datasets import default_trial_path
from physinv.experiments.synthetic import make_problem
from physinv.io.results import is_complete
from physinv.problem import Problem

N_SYNTHETIC = 20


@pytest.fixture(scope="module")
def manifest(tmp_path_factory) -> Path:
    """20 synthetic problem files, the embedded walking trial time-sliced (80 muscles), a truncated file."""
    d = tmp_path_factory.mktemp("trials")
    rows = ["id,problem,activation,phases,t0,t1,sample_rate"]
    for i in range(N_SYNTHETIC):
        J, K = (6, 30) if i % 2 else (8, 40)
        make_problem(J, K, 3, 60.0, seed=i).problem.save(d / f"syn{i:02d}.npz")
        opts = {3: "he,,,,", 5: ",phase1+phase2+classical,,,", 7: ",,0.1,0.4,", 9: "linear,,,,50"}.get(i, ",,,,")
        rows.append(f"syn{i:02d},syn{i:02d}.npz,{opts}")
    walk = Problem.load(default_trial_path())
    walk.time_slice(0.8, 0.9).save(d / "walk.npz")
    rows.append("walk,walk.npz,,phase1+phase2,,,")
    good = (d / "syn00.npz").read_bytes()
    (d / "broken.npz").write_bytes(good[: len(good) // 3])
    rows.append("broken,broken.npz,,,,,")
    m = d / "manifest.csv"
    m.write_text("\n".join(rows) + "\n")
    return m


@pytest.fixture(scope="module")
def local_run(manifest, tmp_path_factory):
    out = tmp_path_factory.mktemp("local")
    return out, run_batch(manifest, out, workers=2, progress=False)


@pytest.fixture(scope="module")
def dask_run(manifest, tmp_path_factory, dask_address):
    out = tmp_path_factory.mktemp("dask")
    return out, run_batch(manifest, out, scheduler=dask_address, progress=False)


def _rows(out: Path) -> dict[str, dict[str, str]]:
    with open(out / "summary.csv", newline="") as f:
        return {r["id"]: r for r in csv.DictReader(f)}


@pytest.mark.slow
def test_local_batch_reports_the_broken_trial_and_completes_the_rest(local_run):
    out, run = local_run
    assert run.exit_code == 2 and not run.interrupted
    rows = _rows(out)
    assert len(rows) == N_SYNTHETIC + 2
    broken = rows.pop("broken")
    assert broken["status"] == "error" and broken["success"] == "false"
    assert "broken.npz is not a readable problem file (corrupt or truncated?)" in broken["error"]
    for tid, r in rows.items():
        assert r["status"] == "optimal" and r["success"] == "true" and r["skipped"] == "false", (tid, r["error"])
        assert is_complete(r["output_dir"]) and float(r["objective"]) > 0
        summary = json.loads((Path(r["output_dir"]) / "summary.json").read_text())
        assert summary["batch"]["input_hash"] == r["input_hash"] and summary["settings"]["parallel"] is False
    assert rows["walk"]["muscles"] == "80" and rows["walk"]["samples"] == "11"
    assert rows["syn07"]["samples"] == "19"  # t0 = 0.1 s, t1 = 0.4 s at 60 Hz
    assert json.loads((Path(rows["syn03"]["output_dir"]) / "summary.json").read_text())["settings"]["activation"] == "he"
    doc = json.loads((out / "summary.json").read_text())
    assert doc["counts"]["succeeded"] == N_SYNTHETIC + 1 and doc["counts"]["failed"] == 1
    assert "local process" in doc["batch"]["executor"]


@pytest.mark.slow
def test_dask_cluster_gives_identical_results(local_run, dask_run):
    (lo, _), (do, drun) = local_run, dask_run
    assert drun.exit_code == 2 and "Dask cluster" in drun.meta["executor"]
    a, b = _rows(lo), _rows(do)
    assert a.keys() == b.keys()
    for tid in a:
        assert (a[tid]["status"], a[tid]["input_hash"]) == (b[tid]["status"], b[tid]["input_hash"]), tid
        if a[tid]["status"] != "optimal":
            continue
        assert float(b[tid]["objective"]) == pytest.approx(float(a[tid]["objective"]), rel=1e-9), tid
        for name in ("activations.csv", "excitations.csv"):
            x = np.loadtxt(Path(a[tid]["output_dir"]) / name, delimiter=",", skiprows=1)
            y = np.loadtxt(Path(b[tid]["output_dir"]) / name, delimiter=",", skiprows=1)
            np.testing.assert_allclose(y, x, rtol=1e-8, atol=1e-10, err_msg=f"{tid} {name}")


@pytest.mark.slow
def test_rerun_recomputes_only_what_is_missing(local_run, manifest):
    out, first = local_run
    before = {r["id"]: Path(r["output_dir"]) / "summary.json" for r in first.rows if r.get("success")}
    mtimes = {k: p.stat().st_mtime_ns for k, p in before.items()}
    again = run_batch(manifest, out, workers=1, progress=False)
    assert again.computed == ["broken"]  # the only trial without complete outputs
    assert {r["id"] for r in again.rows if r["skipped"]} == set(before)
    assert {k: p.stat().st_mtime_ns for k, p in before.items()} == mtimes  # nothing rewritten
    assert again.exit_code == 2


@pytest.mark.slow
@pytest.mark.shared
def test_shared_reference_bundle_in_a_batch(tmp_path):
    from tests.conftest import shared_path

    bundle = shared_path("reference", "export", "3dwalking_dt0.01", "bundle.npz")
    Problem.load(bundle).time_slice(1.0, 1.08).save(tmp_path / "ref.npz")
    (tmp_path / "m.yaml").write_text("trials:\n  - {id: ref, problem: ref.npz, phases: [phase1, phase2]}\n")
    run = run_batch(tmp_path / "m.yaml", tmp_path / "out", workers=1, progress=False)
    (row,) = run.rows
    assert run.exit_code == 0 and row["status"] == "optimal" and row["muscles"] == 80 and row["samples"] == 9
