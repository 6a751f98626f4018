"""read_result(out_dir) rebuilds the Result that write_result wrote, from the files alone."""
from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from physinv.errors import PhysinvInputError
from physinv.io.results import read_result, write_result


def test_round_trip_of_every_field_the_report_uses(gait_result, tmp_path):
    r = gait_result
    write_result(r, tmp_path / "run")
    back = read_result(tmp_path / "run")
    assert back.name == r.name and back.status == r.status == "optimal"
    assert back.muscle_names == r.muscle_names and back.dof_names == r.dof_names
    assert back.actuator_names == r.actuator_names and back.actuator_dofs == r.actuator_dofs
    for key in ("excitation", "activation", "force", "actuator_control", "actuator_force", "joint_moments",
                "muscle_moments", "equilibrium_residual"):
        np.testing.assert_allclose(getattr(back, key), getattr(r, key), rtol=1e-8, atol=1e-7, err_msg=key)
    assert back.time == pytest.approx(r.time)
    assert set(back.phase1) == set(r.phase1) and set(back.classical) == set(r.classical)
    np.testing.assert_allclose(back.classical["force"], r.classical["force"], rtol=1e-8, atol=1e-7)
    assert back.emg["channels"] == r.emg["channels"] and back.emg["muscle_map"] == r.emg["muscle_map"]
    np.testing.assert_allclose(back.emg["data"], r.emg["data"], atol=1e-9)
    np.testing.assert_allclose(back.extras["grf_vertical"], r.extras["grf_vertical"], atol=1e-7)
    assert back.provenance["grf_body_names"] == ["calcn_r", "calcn_l"] and back.provenance["body_mass_kg"] == 71.4
    assert back.identification == json.loads(json.dumps(r.identification))
    assert back.settings["activation"] == "he" and back.objective == pytest.approx(r.objective)
    assert len(back.blocks) == len(r.blocks) >= 1
    for b0, b1 in zip(r.blocks, back.blocks):
        assert b1.label == b0.label and b1.muscles == b0.muscles and b1.dofs == b0.dofs
        assert {k: p.status for k, p in b1.phases.items()} == {k: p.status for k, p in b0.phases.items()}
        assert b1.summary()["phase2_iterations"] == b0.summary()["phase2_iterations"]
    assert back.table().splitlines()[2].split()[:4] == r.table().splitlines()[2].split()[:4]


def test_old_folders_without_actuator_dofs_infer_them(gait_result, tmp_path):
    out = tmp_path / "run"
    write_result(gait_result, out)
    s = json.loads((out / "summary.json").read_text())
    del s["actuator_dofs"], s["block_members"]
    (out / "summary.json").write_text(json.dumps(s))
    back = read_result(out)
    assert back.actuator_dofs == gait_result.actuator_dofs  # reserve_dof0 -> dof0
    assert all(b.muscles == [] for b in back.blocks)


def test_errors_say_what_is_wrong_and_what_to_do(gait_result, tmp_path):
    with pytest.raises(PhysinvInputError, match="no such output folder"):
        read_result(tmp_path / "nope")
    out = tmp_path / "run"
    write_result(gait_result, out)
    partial = tmp_path / "partial"
    shutil.copytree(out, partial)
    (partial / "summary.json").unlink()
    with pytest.raises(PhysinvInputError, match="not a complete physinv run"):
        read_result(partial)
    (out / "forces.csv").write_text((out / "forces.csv").read_text().rsplit("\n", 2)[0] + "\n")
    with pytest.raises(PhysinvInputError, match=r"forces\.csv: \d+ rows but the run has \d+ samples"):
        read_result(out)
    (out / "muscle_moments.csv").unlink()
    with pytest.raises(PhysinvInputError, match=r"missing result file\(s\) \['muscle_moments.csv'\]"):
        read_result(out)
