"""`physinv batch` with a ``c3d`` manifest column: GC5 ss1 from its .c3d alone, as ``physinv run --c3d``.

Slow (OpenSim inverse kinematics and import in the worker, a 19-muscle-per-leg solve).
"""
from __future__ import annotations

import csv
import json

import pytest

from physinv.cli import main
from tests.conftest import requires_opensim, shared_path

pytestmark = [pytest.mark.opensim, pytest.mark.slow, pytest.mark.shared, requires_opensim]


def test_a_c3d_row_is_imported_and_solved_like_physinv_run_c3d(tmp_path, capsys):
    g = shared_path("data", "gc5")
    c3d = g / "PS_ngait_og_ss1" / "PS_ngait_og_ss1.c3d"
    m = tmp_path / "manifest.csv"
    m.write_text("id,model,c3d,ik_tasks\n"
                 f"ss1,{g / 'GC5.osim'},{c3d},{g / 'IK_Tasks.xml'}\n")
    out = tmp_path / "out"
    rc = main(["batch", str(m), "--out", str(out)])
    err = capsys.readouterr().err
    with open(out / "summary.csv") as f:
        (row,) = list(csv.DictReader(f))
    assert rc == 0, (row["status"], row["error"], err)
    assert row["status"] == "optimal" and row["success"] == "true"
    folder = out / row["output_dir"] if not row["output_dir"].startswith("/") else type(out)(row["output_dir"])
    summary = json.loads((folder / "summary.json").read_text())
    prov = summary["provenance"]["c3d"]
    assert {c["plate"]: c["foot"] for c in prov["contacts"]}[1] == "calcn_l"  # GC5 README: GRF1 on calcn_l
    # the files derived from the C3D stay in the trial's folder, as `physinv run --c3d --out DIR` keeps them
    assert (folder / "c3d_inputs" / "PS_ngait_og_ss1_ik.mot").is_file()
    assert (folder / "problem.npz").is_file()
    assert summary["batch"]["key_record"]["inputs"]["c3d"]["path"] == str(c3d.resolve())
