"""OpenSim table reader/writer: round trip, defects of real files, degree handling (fast, no OpenSim)."""
from __future__ import annotations

import json
import math
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from physinv.errors import PhysinvInputError
from physinv.io.sto import (
    PhysinvDataWarning,
    coordinate_name,
    detect_degrees_mislabelled,
    read_table,
    to_radians,
    write_table,
)
from tests.conftest import requires_opensim

DATA = Path(__file__).resolve().parents[1] / "data"


def _write(tmp_path: Path, text: str, name: str = "t.sto") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


HEADER = "demo\nversion=1\nnRows={n}\nnColumns={c}\ninDegrees=no\nendheader\n"


# ---------------------------------------------------------------- round trip
def test_round_trip_exact(tmp_path):
    rng = np.random.default_rng(0)
    t = np.linspace(0.0, 0.1, 11)
    cols = ["/jointset/hip_r/hip_flexion_r/value", "knee_angle_r", "force_vy"]
    X = rng.normal(size=(t.size, 3)) * [1.0, 1e-7, 1e4]
    p = write_table(tmp_path / "out.sto", t, cols, X, name="Coordinates", metadata={"Units": "SI"})
    tab = read_table(p)
    assert tab.columns == cols
    np.testing.assert_array_equal(tab.time, t)
    np.testing.assert_array_equal(tab.data, X)
    assert tab.warnings == [] and tab.name == "Coordinates" and tab.metadata["Units"] == "SI"
    assert not tab.in_degrees
    assert not list(tmp_path.glob(".*tmp"))  # no temporary left behind
    df = tab.to_dataframe()
    assert list(df.columns) == cols and df.index.name == "time"
    np.testing.assert_array_equal(df.to_numpy(), X)


def test_write_degrees_flag_and_overwrite_atomic(tmp_path):
    p = tmp_path / "q.mot"
    write_table(p, [0, 1], ["a"], [[1.0], [2.0]], in_degrees=True)
    assert read_table(p).in_degrees
    write_table(p, [0, 1, 2], ["a"], [[1.0], [2.0], [3.0]])
    tab = read_table(p)
    assert tab.n_rows == 3 and not tab.in_degrees


def test_write_rejects_bad_input(tmp_path):
    with pytest.raises(PhysinvInputError, match="shape"):
        write_table(tmp_path / "x.sto", [0, 1], ["a", "b"], np.zeros((2, 3)))
    with pytest.raises(PhysinvInputError, match="unique"):
        write_table(tmp_path / "x.sto", [0, 1], ["a", "a"], np.zeros((2, 2)))
    with pytest.raises(PhysinvInputError, match="time must increase"):
        write_table(tmp_path / "x.sto", [0, 0], ["a"], np.zeros((2, 1)))
    assert not (tmp_path / "x.sto").exists()


# ---------------------------------------------------------------- defects (synthetic)
def test_wrong_counts_warn_and_use_real(tmp_path):
    p = _write(tmp_path, HEADER.format(n=9, c=40) + "time\ta\tb\n0\t1\t2\n0.1\t3\t4\n")
    with pytest.warns(PhysinvDataWarning) as rec:
        tab = read_table(p)
    msgs = [str(w.message) for w in rec]
    assert any("nRows=9" in m and "2 data rows" in m for m in msgs)
    assert any("nColumns=40" in m and "3 columns" in m for m in msgs)
    assert tab.data.shape == (2, 2) and len(tab.warnings) == 2


def test_duplicate_last_row_dropped(tmp_path):
    p = _write(tmp_path, HEADER.format(n=3, c=2) + "time\ta\n0\t1\n0.1\t2\n0.1\t2\n")
    with pytest.warns(PhysinvDataWarning, match="dropped 1 duplicate"):
        tab = read_table(p)
    np.testing.assert_array_equal(tab.time, [0, 0.1])


def test_repeated_time_with_different_values_is_error(tmp_path):
    p = _write(tmp_path, HEADER.format(n=3, c=2) + "time\ta\n0\t1\n0.1\t2\n0.1\t5\n")
    with pytest.raises(PhysinvInputError, match=r"line 10: time 0.1 s repeats .*column 'a'"):
        read_table(p)


def test_time_going_backwards_is_error(tmp_path):
    p = _write(tmp_path, HEADER.format(n=3, c=2) + "time\ta\n0\t1\n0.2\t2\n0.1\t3\n")
    with pytest.raises(PhysinvInputError, match=r"line 10: time 0.1 s is earlier than .* 0.2"):
        read_table(p)


@pytest.mark.parametrize("cell", ["nan", "NaN", "-nan(ind)", "inf", "-1.#INF"])
def test_nonfinite_cell_is_error_naming_column_and_time(tmp_path, cell):
    p = _write(tmp_path, HEADER.format(n=2, c=3) + f"time\ta\tb\n0\t1\t2\n0.5\t3\t{cell}\n")
    with pytest.raises(PhysinvInputError, match=r"column 'b' at time 0.5 s"):
        read_table(p)
    tab = read_table(p, allow_nonfinite=True)
    assert not np.isfinite(tab.data[1, 1])


def test_duplicated_columns_is_error(tmp_path):
    p = _write(tmp_path, HEADER.format(n=1, c=3) + "time\ta\ta\n0\t1\t2\n")
    with pytest.raises(PhysinvInputError, match=r"duplicated column label\(s\) \['a'\]"):
        read_table(p)


def test_missing_endheader_is_error(tmp_path):
    p = _write(tmp_path, "demo\nversion=1\ntime\ta\n0\t1\n")
    with pytest.raises(PhysinvInputError, match="no 'endheader'"):
        read_table(p)


def test_ragged_row_is_error_naming_line(tmp_path):
    p = _write(tmp_path, HEADER.format(n=2, c=3) + "time\ta\tb\n0\t1\t2\n0.1\t3\n")
    with pytest.raises(PhysinvInputError, match=r"line 9: 2 cells but 3 column labels"):
        read_table(p)


def test_non_numeric_cell_and_missing_file(tmp_path):
    p = _write(tmp_path, HEADER.format(n=1, c=2) + "time\ta\n0\tabc\n")
    with pytest.raises(PhysinvInputError, match=r"line 8, column 'a': cell 'abc'"):
        read_table(p)
    with pytest.raises(PhysinvInputError, match="file not found"):
        read_table(tmp_path / "nope.sto")


def test_whitespace_separated_old_storage(tmp_path):
    p = _write(tmp_path, "old\nnRows=2\nnColumns=3\nendheader\ntime a b\n0 1 2\n0.1 3 4\n")
    tab = read_table(p)
    assert tab.columns == ["a", "b"] and tab.data.tolist() == [[1, 2], [3, 4]]


# ---------------------------------------------------------------- real fixtures (tests/data)
def test_fixture_3dwalking_excerpt_defects():
    with pytest.warns(PhysinvDataWarning, match="nColumns=40 but the file has 5 columns"):
        tab = read_table(DATA / "walk3d_coordinates_excerpt.sto")
    assert tab.n_rows == 5 and not tab.in_degrees
    assert coordinate_name(tab.columns[3]) == "knee_angle_r_beta"
    rot = ["pelvis_tilt", "knee_angle_r", "knee_angle_r_beta"]
    with pytest.warns(PhysinvDataWarning, match="knee_angle_r_beta.*probably in degrees"):
        flagged = detect_degrees_mislabelled(tab, rot)
    assert flagged == ["/jointset/patellofemoral_r/knee_angle_r_beta/value"]
    np.testing.assert_allclose(tab.column("knee_angle_r"), tab.data[:, 2])


def test_fixture_gait10dof_duplicate_tail_and_degrees():
    with pytest.warns(PhysinvDataWarning, match=r"dropped 1 duplicate row.*t=2.499 s.*within 1e-10"):
        tab = read_table(DATA / "gait10dof_q_duplicate_tail.sto")
    assert tab.n_rows == 3 and tab.in_degrees
    assert "Angles are in degrees." in tab.metadata["header_text"]
    types = {"pelvis_tilt": "rotational", "hip_flexion_r": "rotational", "knee_angle_r": "rotational",
             "lumbar_extension": "rotational"}
    rad = to_radians(tab, types)
    assert not rad.in_degrees and rad.metadata["inDegrees"] == "no"
    np.testing.assert_allclose(rad.data, np.deg2rad(tab.data))
    assert tab.in_degrees  # the input is unchanged
    # unknown columns are left alone and reported
    with pytest.warns(PhysinvDataWarning, match="no coordinate type"):
        part = to_radians(tab, {"pelvis_tilt": "rotational"})
    np.testing.assert_array_equal(part.data[:, 1], tab.data[:, 1])
    assert detect_degrees_mislabelled(tab, list(types)) == []  # inDegrees=yes: nothing to flag


def test_fixture_grf_trailing_tabs():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        tab = read_table(DATA / "gait10dof_grf_excerpt.mot")
    assert tab.data.shape == (5, 18) and tab.columns[0] == "ground_force_vx"
    assert tab.metadata["nColumns"] == "19" and tab.name == "subject01_walk1_grf.mot"


def test_to_radians_noop_when_radians():
    tab = read_table(DATA / "walk3d_emg_excerpt.sto")
    out = to_radians(tab, {})
    np.testing.assert_array_equal(out.data, tab.data)
    assert out is not tab


def test_detect_degrees_by_range(tmp_path):
    t = np.linspace(0, 1, 5)
    p = write_table(tmp_path / "q.sto", t, ["a", "b"], np.column_stack([np.linspace(-3.5, 3.5, 5), 0.1 * t]))
    with pytest.warns(PhysinvDataWarning):
        assert detect_degrees_mislabelled(read_table(p), ["a", "b"]) == ["a"]


# ---------------------------------------------------------------- OpenSim can load what we write
@requires_opensim
def test_written_file_loads_in_opensim(tmp_path):
    from physinv.io.opensim.importer import clean_environment

    t = np.round(np.linspace(0.0, 0.05, 6), 6)
    cols = ["/jointset/hip_r/hip_flexion_r/value", "knee_angle_r"]
    X = np.column_stack([np.sin(t), np.cos(t) * 1e-3])
    p = write_table(tmp_path / "w.sto", t, cols, X, metadata={"Units": "SI"})
    script = (
        "import json, sys, opensim as osim\n"
        "tab = osim.TimeSeriesTable(sys.argv[1])\n"
        "sto = osim.Storage(sys.argv[1])\n"
        "cols = list(tab.getColumnLabels())\n"
        "data = [list(tab.getDependentColumn(c).to_numpy()) for c in cols]\n"
        "print(json.dumps(dict(t=list(tab.getIndependentColumn()), cols=cols, data=data,\n"
        "    deg=tab.getTableMetaDataAsString('inDegrees'), sto_rows=sto.getSize(),\n"
        "    sto_cols=sto.getColumnLabels().getSize())))\n"
    )
    # cwd=tmp_path: `import opensim` writes opensim.log into the working directory
    r = subprocess.run([sys.executable, "-c", script, str(p)], capture_output=True, text=True,
                       env=clean_environment(), cwd=str(tmp_path), timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    got = json.loads(r.stdout.strip().splitlines()[-1])
    assert got["cols"] == cols and got["deg"] == "no"
    assert got["sto_rows"] == 6 and got["sto_cols"] == 3
    np.testing.assert_array_equal(got["t"], t)
    np.testing.assert_array_equal(np.array(got["data"]).T, X)
    assert math.isclose(got["t"][-1], 0.05)
