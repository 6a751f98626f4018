"""Faulty trials in a batch each give a clear error naming the culprit (or a documented repair with a
warning) while the others complete; changed settings never mix with earlier results."""
from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import pytest

from physinv.batch.runner import run_batch
from physinv.experiments.synthetic import make_problem
from physinv.io.results import is_complete


def _save_arrays(path: Path, arrays: dict) -> None:
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    path.write_bytes(buf.getvalue())


@pytest.fixture(scope="module")
def inputs(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("faulty")
    p = make_problem(6, 12, 3, 60.0, seed=4).problem
    p.save(d / "ok.npz")
    arrays = {k: np.asarray(v) for k, v in p.to_arrays().items()}
    _save_arrays(d / "nmm.npz", {**arrays, "joint_moments": arrays["joint_moments"] * 1e6})  # N·mm, not N·m
    _save_arrays(d / "idle.npz", with_idle_muscle(arrays))
    return d


def with_idle_muscle(arrays: dict) -> dict:
    """The problem file's arrays plus a muscle 'idle' with zero moment arms about every dof."""
    out = dict(arrays)
    header = json.loads(str(arrays["header"]))
    header["muscle_names"] = header["muscle_names"] + ["idle"]
    out["header"] = np.array(json.dumps(header))
    out["moment_arms"] = np.concatenate([arrays["moment_arms"], np.zeros(arrays["moment_arms"].shape[:2] + (1,))], 2)
    for k in ("lmt", "vmt"):
        out[k] = np.concatenate([arrays[k], arrays[k][:, :1]], 1)
    for k, v in arrays.items():
        if v.ndim == 1 and v.shape[0] == arrays["lmt"].shape[1] and (k.startswith("muscle_") or k in (
                "activation_time_constant", "deactivation_time_constant", "min_excitation", "max_excitation")):
            out[k] = np.concatenate([v, v[:1]])
    return out


def _manifest(d: Path, name: str, rows: list[str]) -> Path:
    m = d / name
    m.write_text("id,problem,activation,emg_weight,output\n" + "\n".join(rows) + "\n")
    return m


@pytest.mark.slow
def test_faults_are_reported_and_settings_never_mix(inputs, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "afile").write_text("a regular file where a folder should be")
    rows = ["ok,ok.npz,,,", "nmm,nmm.npz,,,", "idle,idle.npz,,,", "noemg,ok.npz,,1.0,", "unwritable,ok.npz,,,afile/sub",
            "explicit,ok.npz,,,kept/explicit"]
    run = run_batch(_manifest(inputs, "m1.csv", rows), out, workers=1, progress=False)
    r = {row["id"]: row for row in run.rows}
    assert run.exit_code == 2
    assert r["ok"]["success"] and r["explicit"]["success"]
    assert r["explicit"]["output_dir"] == str(out / "kept" / "explicit") and is_complete(out / "kept" / "explicit")
    assert "joint_moments is" in r["nmm"]["error"] and "units look wrong (N·mm" in r["nmm"]["error"]
    assert "dof 'dof" in r["nmm"]["error"]
    assert "no EMG mapped" in r["noemg"]["error"]
    assert "not writable" in r["unwritable"]["error"] and "afile/sub" in r["unwritable"]["error"]
    # documented repair: the idle muscle is removed with a warning, recorded in the trial's summary
    assert r["idle"]["success"] and r["idle"]["muscles"] == 6 and len(r["idle"]["warnings"]) == 1
    assert "['idle']" in r["idle"]["warnings"][0] and "removed" in r["idle"]["warnings"][0]
    summary = json.loads((Path(r["idle"]["output_dir"]) / "summary.json").read_text())
    assert summary["provenance"]["dropped_idle_muscles"] == ["idle"] and summary["batch"]["warnings"]
    assert r["idle"]["objective"] == pytest.approx(r["ok"]["objective"], rel=1e-6)  # as if it were not there

    # other settings: a new folder for a default one, a refusal for an explicit one; the rest reused
    rows2 = ["ok,ok.npz,he,,", "idle,idle.npz,,,", "explicit,ok.npz,he,,kept/explicit"]
    again = run_batch(_manifest(inputs, "m2.csv", rows2), out, workers=1, progress=False)
    r2 = {row["id"]: row for row in again.rows}
    assert r2["idle"]["skipped"] and again.computed == ["ok"]
    assert r2["ok"]["success"] and r2["ok"]["output_dir"] != r["ok"]["output_dir"]
    assert r2["ok"]["input_hash"] != r["ok"]["input_hash"] and is_complete(r["ok"]["output_dir"])
    assert not r2["explicit"]["success"] and "holds results of other inputs or settings" in r2["explicit"]["error"]
    kept = json.loads((out / "kept" / "explicit" / "summary.json").read_text())
    assert kept["settings"]["activation"] == "degroote_fregly"  # the earlier results were left alone
