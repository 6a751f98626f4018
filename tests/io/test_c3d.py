"""C3D in: markers and force plates in OpenSim's frame, centre of pressure, plate-to-foot assignment,
external loads per foot, and (slow) GC5 ss1 from its .c3d alone to a solved trial."""
from __future__ import annotations

import json

import numpy as np
import pytest

from physinv.io.c3d import centre_of_pressure, lab_to_opensim, read_c3d, write_trc
from physinv.io.c3d_loads import assign_plates, foot_loads, write_external_loads
from physinv.io.grf import vertical_grf
from physinv.io.sto import read_table
from tests.conftest import requires_opensim, shared_path

SS1 = ("data", "gc5", "PS_ngait_og_ss1")


def _source_t0(trc_path) -> float:
    """Time of the source's frame 0 in the C3D's clock: its TRC's OrigDataStartFrame (1-based) at 120 Hz."""
    head = trc_path.read_text().splitlines()[2].split("\t")
    return (int(head[6]) - 1) / float(head[0])


def test_centre_of_pressure_of_a_known_wrench():
    # 700 N straight down... up, applied at (0.1, 0, -0.05) of a plate centred at the origin, free moment 3 N·m
    n = np.array([0.0, 1.0, 0.0])
    F = np.array([[10.0, 700.0, -5.0], [0.0, 5.0, 0.0]])
    r = np.array([0.1, 0.0, -0.05])
    M = np.cross(r, F) + np.array([[0.0, 3.0, 0.0], [0.0, 0.0, 0.0]])
    cop, torque, loaded = centre_of_pressure(F, M, np.zeros(3), n, threshold_n=20.0)
    np.testing.assert_allclose(cop[0], r, atol=1e-12)
    np.testing.assert_allclose(torque[0], [0.0, 3.0, 0.0], atol=1e-12)
    assert loaded.tolist() == [True, False]
    np.testing.assert_allclose(cop[1], cop[0])  # unloaded: held at the nearest loaded sample, no 0/0 spike
    np.testing.assert_allclose(torque[1], 0.0)


def test_lab_to_opensim_is_a_rotation_with_y_up_and_x_forward():
    R = lab_to_opensim(np.array([0.0, 0.0, 1.0]), np.array([-1.0, 0.2, 0.0]))
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)
    np.testing.assert_allclose(R @ [0, 0, 1], [0, 1, 0], atol=1e-12)
    assert (R @ np.array([-1.0, 0.2, 0.0]))[0] > 0


def test_gc5_markers_and_plates_match_the_source_trc_and_kinetics():
    d = shared_path(*SS1)
    trial = read_c3d(d / "PS_ngait_og_ss1.c3d")
    t0 = _source_t0(d / "PS_ngait_og_ss1.trc")
    # markers: the source's TRC is in OpenSim's frame (mm): same numbers after the automatic rotation
    trc = (d / "PS_ngait_og_ss1.trc").read_text().splitlines()
    names = [x for x in trc[3].split("\t")[2:] if x]
    first = next(line for line in trc[5:] if line.strip())
    row = np.array([float(x) for x in first.split("\t")[2:2 + 3 * len(names)]]).reshape(-1, 3) / 1000.0
    k = int(np.argmin(np.abs(trial.time - t0)))
    for j, name in enumerate(names):
        np.testing.assert_allclose(trial.markers[k, trial.marker_names.index(name)], row[j], atol=1e-6, err_msg=name)
    # plates: force, centre of pressure and free moment against the source's kinetics.mot while loaded
    kin = read_table(d / "PS_ngait_og_ss1_kinetics.mot")
    assert len(trial.plates) == 3
    for pl in trial.plates:
        i = pl.index
        ref_f = kin.data[:, [kin.columns.index(f"{i}_ground_force_v{c}") for c in "xyz"]]
        ref_p = kin.data[:, [kin.columns.index(f"{i}_ground_force_p{c}") for c in "xyz"]]
        mine_f = np.stack([np.interp(kin.time + t0, pl.time, pl.force[:, a]) for a in range(3)], axis=1)
        mine_p = np.stack([np.interp(kin.time + t0, pl.time, pl.cop[:, a]) for a in range(3)], axis=1)
        on = ref_f[:, 1] > 100.0
        assert on.sum() > 50
        # the source low-passed its plates: a few N and a few cm apart at most
        assert np.max(np.abs(mine_f - ref_f)[on]) < 15.0, i
        assert np.max(np.abs(mine_p - ref_p)[on]) < 0.03, i
        assert np.sqrt(np.mean((mine_f[on, 1] - ref_f[on, 1]) ** 2)) < 3.0, i


def _plate(index, t, x_cop, loaded_mask, fz=700.0):
    from physinv.io.c3d import ForcePlate

    F = np.zeros((t.size, 3))
    F[loaded_mask, 1] = fz
    cop = np.zeros((t.size, 3))
    cop[:, 0] = x_cop
    return ForcePlate(index, t, F, cop, np.zeros((t.size, 3)), np.array([x_cop, 0.0, 0.0]),
                      np.array([0.0, 1.0, 0.0]), loaded_mask, 20.0)


def test_plates_go_to_the_nearest_foot_and_sum_per_foot(tmp_path):
    t = np.linspace(0.0, 1.0, 1001)
    p1 = _plate(1, t, 0.3, (t > 0.1) & (t < 0.6))  # under the right foot
    p2 = _plate(2, t, 1.0, (t > 0.5) & (t < 0.95))  # under the left foot
    feet = {"calcn_r": (t, np.tile([0.25, 0.0, 0.1], (t.size, 1)), np.tile([0.45, 0.0, 0.1], (t.size, 1))),
            "calcn_l": (t, np.tile([0.95, 0.0, -0.1], (t.size, 1)), np.tile([1.15, 0.0, -0.1], (t.size, 1)))}
    contacts = assign_plates([p1, p2], feet)
    assert [(c.plate, c.foot) for c in contacts] == [(1, "calcn_r"), (2, "calcn_l")]
    assert contacts[0].distance_m == pytest.approx(0.1) and not contacts[0].ambiguous
    assert "plate 1" in contacts[0].describe() and "calcn_r" in contacts[0].describe()
    tt, loads = foot_loads([p1, p2], contacts, ["calcn_r", "calcn_l"])
    F_r, P_r, _ = loads["calcn_r"]
    on = (t > 0.2) & (t < 0.5)
    np.testing.assert_allclose(F_r[on, 1], 700.0)
    np.testing.assert_allclose(P_r[on, 0], 0.3, atol=1e-12)
    np.testing.assert_allclose(loads["calcn_l"][0][on, 1], 0.0)  # the left plate is not loaded yet
    xml, mot = write_external_loads(tmp_path / "loads.xml", tt, loads)
    table, bodies, fy = vertical_grf(xml)
    assert bodies == ["calcn_r", "calcn_l"]
    np.testing.assert_allclose(fy[:, 0], F_r[:, 1], atol=1e-6)


def test_trc_round_trip_keeps_missing_markers_as_nan(tmp_path):
    t = np.arange(4) / 100.0
    X = np.arange(4 * 2 * 3, dtype=float).reshape(4, 2, 3) / 10.0
    X[2, 1] = np.nan
    p = write_trc(tmp_path / "m.trc", t, ["A", "B"], X)
    lines = p.read_text().splitlines()
    assert lines[2].split("\t")[4] == "m"
    assert lines[6 + 2].split("\t")[-3:] == ["NaN", "NaN", "NaN"]
    assert len(lines[6 + 2].split("\t")) == len(lines[6].split("\t"))  # no column shift


@pytest.mark.slow
@requires_opensim
def test_gc5_ss1_from_its_c3d_alone_to_a_solved_trial(tmp_path):
    """`physinv run --model GC5.osim --c3d ss1.c3d --ik-tasks IK_Tasks.xml`: IK within 2° RMS of the
    source's IK on every joint angle, plates assigned as the source's README says, status optimal."""
    from physinv.cli import main

    g = shared_path("data", "gc5")
    d = g / "PS_ngait_og_ss1"
    out = tmp_path / "ss1"
    rc = main(["run", "--model", str(g / "GC5.osim"), "--c3d", str(d / "PS_ngait_og_ss1.c3d"),
               "--ik-tasks", str(g / "IK_Tasks.xml"), "--out", str(out), "--quiet"])
    summary = json.loads((out / "summary.json").read_text())
    assert rc == 0 and summary["status"] == "optimal"
    c3d = summary["provenance"]["c3d"]
    # plate 2 carries the right foot at the start, plate 1 the left (README: GRF1 on calcn_l)
    assign = {c["plate"]: c["foot"] for c in c3d["contacts"]}
    assert assign[1] == "calcn_l" and assign[2] == "calcn_r"
    mine = read_table(out / "c3d_inputs" / "PS_ngait_og_ss1_ik.mot")
    ref = read_table(d / "PS_ngait_og_ss1_kinematics.mot")
    t0 = _source_t0(d / "PS_ngait_og_ss1.trc")
    coupled = {"knee_angle_r_beta", "knee_angle_l_beta"}  # recomputed from the knee angle by the model
    rms = {}
    for c in ref.columns:
        if c in coupled or c in ("pelvis_tx", "pelvis_ty", "pelvis_tz"):
            continue
        y = np.interp(ref.time + t0, mine.time, mine.data[:, mine.columns.index(c)])
        rms[c] = float(np.sqrt(np.mean((y - ref.data[:, ref.columns.index(c)]) ** 2)))
    assert len(rms) >= 18
    assert max(rms.values()) < 2.0, rms
    assert c3d["ik_errors_m"]["rms_mean"] < 0.02
