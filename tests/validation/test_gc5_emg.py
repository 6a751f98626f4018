"""The GC5 EMG channel table, flat-channel rule and c3d-to-kinematics alignment (no OpenSim)."""
from __future__ import annotations

import numpy as np
import pytest

from physinv.errors import PhysinvInputError
from physinv.validation.gc5_emg import GC5_EMG_TABLE, c3d_offset, check_table, flat_channels, model_muscles
from tests.conftest import shared_path


def test_table_naming_a_muscle_missing_from_the_model_raises_naming_channel_and_muscle():
    muscles = [m for ms in GC5_EMG_TABLE.values() for m in ms]
    check_table(GC5_EMG_TABLE, muscles)  # complete: fine
    bad = {**GC5_EMG_TABLE, "soleus": ("soleus_l", "soleus_left")}
    with pytest.raises(PhysinvInputError, match=r"'soleus'.*'soleus_left'.*not in the model"):
        check_table(bad, muscles)
    with pytest.raises(PhysinvInputError, match="'gmax' maps to no muscle"):
        check_table({"gmax": ()}, muscles)


def test_table_channel_missing_from_the_recording_raises():
    muscles = [m for ms in GC5_EMG_TABLE.values() for m in ms]
    chans = [c for c in GC5_EMG_TABLE if c != "peronl"]
    with pytest.raises(PhysinvInputError, match=r"\['peronl'\] are not in the recording"):
        check_table(GC5_EMG_TABLE, muscles, chans)


def test_every_table_muscle_is_a_left_leg_muscle_of_gc5():
    muscles = model_muscles(shared_path("data", "gc5", "GC5.osim"))
    assert len(muscles) == 80
    check_table(GC5_EMG_TABLE, muscles)
    assert all(m.endswith("_l") for ms in GC5_EMG_TABLE.values() for m in ms)


def test_flat_channel_rule():
    t = np.linspace(0, 1, 500)
    burst = 0.02 + np.exp(-((t - 0.5) / 0.05) ** 2)  # peak / P10 ~ 50
    noise = 0.01 + 0.002 * np.abs(np.sin(40 * t))  # peak / P10 ~ 1.2
    assert flat_channels(np.stack([burst, noise], axis=1), ["burst", "noise"]) == ["noise"]


def test_c3d_offset_matches_the_trc_header_on_gc5():
    pytest.importorskip("ezc3d")
    folder = shared_path("data", "gc5", "PS_ngait_og_ss1")
    offset, mismatch = c3d_offset(folder / "PS_ngait_og_ss1.c3d", folder / "PS_ngait_og_ss1_kinetics.mot")
    # .trc header: OrigDataStartFrame 618 at 120 Hz (1-based) -> 617 / 120 s
    assert offset == pytest.approx(617 / 120, abs=1e-9)
    assert mismatch < 10.0  # N, over forces up to ~900 N


def test_trial_emg_refuses_a_table_with_a_muscle_missing_from_the_model_and_aligns_the_envelopes():
    pytest.importorskip("ezc3d")
    from physinv.validation.gc5_emg import trial_emg
    from physinv.validation.knee_loads import find_trials

    data = shared_path("data", "gc5")
    trial = find_trials(data, ["ss1"])[0]
    with pytest.raises(PhysinvInputError, match=r"'tibant' maps to muscle\(s\) \['tibant_left'\]"):
        trial_emg(trial, data / "GC5.osim", {"tibant": ("tibant_left",)})
    emg, info = trial_emg(trial, data / "GC5.osim")
    assert info["flat"] == ["gracilis", "gmed"]  # the README's flat gracilis; gmed as flat on this trial
    assert set(info["map"]) == set(GC5_EMG_TABLE) - {"gracilis", "gmed"}
    assert emg.channel_names == list(info["map"])
    t0, t1 = trial.time_range()
    assert emg.time[0] <= t0 and emg.time[-1] >= t1  # covers the gait cycle on the kinematics' time axis
    assert np.allclose(emg.data.max(axis=0), 1.0) and emg.data.min() >= 0.0
