"""The embedded default trial (physinv/datasets/walking3d.npz): contents, size, agreement with the
OpenSim reference export (fast, no OpenSim)."""
from __future__ import annotations

import json

import numpy as np
import pytest

from physinv.datasets import default_trial_path, load_default_bundle
from tests.conftest import shared_path


@pytest.fixture(scope="module")
def bundle():
    if not default_trial_path().is_file():
        pytest.skip("walking3d.npz not built (python -m physinv.datasets.build_default --shared ../shared)")
    return load_default_bundle()


def test_contents_and_size(bundle):
    assert default_trial_path().stat().st_size < 1.5e6
    assert bundle["time"].size == 114 and bundle["time"][0] == 0.48
    assert bundle["time"][-1] == pytest.approx(1.61, abs=1e-12)
    T, M, J = 114, 80, 29
    assert bundle["moment_arm"].shape == (T, M, J) and bundle["lmt"].shape == (T, M)
    assert bundle["tau_id"].shape == (T, J) and bundle["q"].shape == (T, J)
    assert bundle["emg"].shape == (T, 10) and np.all(np.isfinite(bundle["emg"]))
    assert bundle["grf_vertical"].shape == (T, 2) and 50 < float(bundle["body_mass"]) < 120
    for k in ("param_max_isometric_force", "flag_ignore_tendon_compliance", "act_names", "fmax_eff", "f_damping",
              "fl_active", "fv", "cos_pennation", "emg_map_channel", "emg_map_muscle", "qdot", "vmt"):
        assert k in bundle, k
    pairs = set(zip(bundle["emg_map_channel"].tolist(), bundle["emg_map_muscle"].tolist()))
    assert {("soleus", "soleus_r"), ("gastrocnemius", "gasmed_r"), ("tibialis_anterior", "tibant_r")} <= pairs
    assert all(m.endswith("_r") for _, m in pairs)
    assert set(bundle["emg_map_channel"].tolist()) == set(bundle["emg_channel_names"].tolist())


def test_provenance(bundle):
    prov = json.loads(str(bundle["provenance"]))
    assert prov["bundle"]["command"] == "python -m physinv.datasets.build_default --shared ../shared"
    assert prov["inputs"]["coordinates"]["path"].startswith("shared/")
    assert len(prov["inputs"]["coordinates"]["sha256"]) == 64
    assert prov["settings"]["model_processing"] == "mocoinverse"
    chk = prov.get("reference_check")
    if chk:
        assert chk["names_equal"] and max(chk["max_abs_diff"].values()) < 1e-6
    attribution = default_trial_path().with_name("ATTRIBUTION.md").read_text()
    for s in ("Apache", "Rajagopal", "Lai", "Uhlrich", "full_body", "build_default --shared ../shared"):
        assert s in attribution


def test_matches_reference_export(bundle):
    ref = np.load(shared_path("reference", "export", "3dwalking_dt0.01", "bundle.npz"))
    for k in ("time", "q", "qdot", "tau_id", "lmt", "vmt", "moment_arm", "fmax_eff", "f_damping",
              "param_max_isometric_force", "param_optimal_fiber_length", "act_optimal_force"):
        np.testing.assert_allclose(bundle[k], ref[k], rtol=0, atol=1e-6 if k == "tau_id" else 1e-10, err_msg=k)
    for k in ("coord_names", "muscle_names", "act_names"):
        assert bundle[k].tolist() == ref[k].tolist()
