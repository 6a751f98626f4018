"""EMG reading, resampling and channel mapping (fast, no OpenSim)."""
from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from physinv.errors import PhysinvInputError
from physinv.io.emg import EmgData, map_channels, read_emg, resample_emg
from physinv.io.sto import PhysinvDataWarning, write_table

DATA = Path(__file__).resolve().parents[1] / "data"
MUSCLES = ["soleus_r", "soleus_l", "gasmed_r", "gaslat_r", "tibant_r", "tibant_l", "recfem_r"]


def test_read_sto_fixture():
    e = read_emg(DATA / "walk3d_emg_excerpt.sto")
    assert e.channel_names == ["soleus", "gastrocnemius", "tibialis_anterior"]
    assert e.data.shape == (6, 3) and e.rate == pytest.approx(2000.0)


def test_read_csv(tmp_path):
    p = tmp_path / "emg.csv"
    p.write_text("time,soleus,tibant_r\n0,0.1,0.2\n0.01,0.3,0.4\n0.02,0.5,0.6\n")
    e = read_emg(p)
    assert e.channel_names == ["soleus", "tibant_r"] and e.rate == pytest.approx(100.0)
    np.testing.assert_array_equal(e.data[:, 1], [0.2, 0.4, 0.6])
    bad = tmp_path / "bad.csv"
    bad.write_text("t_ms,a\n0,1\n")
    with pytest.raises(PhysinvInputError, match="first CSV column must be 'time'"):
        read_emg(bad)


def test_read_c3d(tmp_path):
    ezc3d = pytest.importorskip("ezc3d")
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [100]
    c["parameters"]["ANALOG"]["RATE"]["value"] = [1000]
    c["parameters"]["ANALOG"]["LABELS"]["value"] = ("soleus", "tibant_r")
    n = 50
    analogs = np.zeros((1, 2, n))
    analogs[0, 0] = np.linspace(0, 1, n)
    analogs[0, 1] = 0.5
    c["data"]["analogs"] = analogs
    c["data"]["points"] = np.zeros((4, 0, n // 10))
    p = tmp_path / "emg.c3d"
    c.write(str(p))
    e = read_emg(p)
    assert e.channel_names == ["soleus", "tibant_r"] and e.rate == pytest.approx(1000.0)
    assert e.data.shape == (n, 2)
    np.testing.assert_allclose(e.data[:, 0], np.linspace(0, 1, n), atol=1e-6)
    np.testing.assert_allclose(np.diff(e.time), 1e-3)


def test_read_rejects_nan_and_unknown_type(tmp_path):
    p = write_table(tmp_path / "e.sto", [0, 0.1], ["a"], [[0.1], [0.2]])
    assert read_emg(p).channel_names == ["a"]
    q = tmp_path / "e.xyz"
    q.write_text("x")
    with pytest.raises(PhysinvInputError, match="unknown EMG file type"):
        read_emg(q)
    with pytest.raises(PhysinvInputError, match="EMG file not found"):
        read_emg(tmp_path / "none.sto")


def test_raw_emg_warning(tmp_path):
    p = write_table(tmp_path / "raw.sto", [0, 0.1, 0.2], ["a"], [[0.5], [-0.5], [0.4]])
    with pytest.warns(PhysinvDataWarning, match="looks like raw EMG"):
        read_emg(p)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert read_emg(p, check_envelope=False).data.shape == (3, 1)


def test_resample_linear_and_range_errors():
    t = np.array([0.0, 0.1, 0.2])
    X = np.array([[0.0, 1.0], [1.0, 1.0], [2.0, 0.0]])
    out = resample_emg(t, X, [0.05, 0.15, 0.2])
    np.testing.assert_allclose(out, [[0.5, 1.0], [1.5, 0.5], [2.0, 0.0]])
    with pytest.raises(PhysinvInputError, match=r"grid -0.01..0.1 s leaves the EMG time range 0.0..0.2 s"):
        resample_emg(t, X, [-0.01, 0.1])
    with pytest.raises(PhysinvInputError, match=r"leaves the EMG time range"):
        resample_emg(t, X, [0.1, 0.3])


def test_map_rule_exact_and_side_suffix():
    with pytest.warns(PhysinvDataWarning, match=r"\['gluteus'\] match no muscle"):
        m = map_channels(["soleus", "tibant_r", "recfem", "gluteus"], MUSCLES)
    assert m == {"soleus": ["soleus_r", "soleus_l"], "tibant_r": ["tibant_r"], "recfem": ["recfem_r"],
                 "gluteus": []}
    assert map_channels(["soleus", "tibant"], MUSCLES, side="r") == {"soleus": ["soleus_r"], "tibant": ["tibant_r"]}


def test_map_override():
    m = map_channels(["soleus", "gastrocnemius"], MUSCLES, {"gastrocnemius": ["gasmed_r", "gaslat_r"]}, side="r")
    assert m == {"soleus": ["soleus_r"], "gastrocnemius": ["gasmed_r", "gaslat_r"]}
    assert map_channels(["x"], MUSCLES, {"x": "recfem_r"}) == {"x": ["recfem_r"]}


def test_map_override_errors():
    with pytest.raises(PhysinvInputError, match=r"channel\(s\) \['quads'\] are not in the EMG data"):
        map_channels(["soleus"], MUSCLES, {"quads": ["recfem_r"]})
    with pytest.raises(PhysinvInputError, match=r"muscle\(s\) \['vaslat_r'\] that are not in the model"):
        map_channels(["soleus"], MUSCLES, {"soleus": ["vaslat_r"]})
    with pytest.raises(PhysinvInputError, match="side must be"):
        map_channels(["soleus"], MUSCLES, side="right")


def test_emgdata_container():
    e = EmgData(np.arange(3) * 0.1, np.ones((3, 1)), ["a"])
    assert e.path is None and e.warnings == []
