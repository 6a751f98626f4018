from __future__ import annotations

import numpy as np
import pytest

from identification import IdentificationError, burst_signals, from_envelopes, split_fit_validation

TS = 1 / 60


def test_burst_signals_shape_range_and_coverage() -> None:
    s = burst_signals(50, 1200, TS, rng=1)
    assert s.shape == (50, 1200)
    assert s.min() >= 0.0 and s.max() <= 1.0
    counts, _ = np.histogram(s, bins=10, range=(0, 1))
    assert np.all(counts > 0)  # every tenth of [0, 1] is visited
    assert np.median(s) < 0.2  # mostly near rest
    assert np.any(s == 1.0) and np.any(s == 0.0)  # full-range steps


def test_burst_signals_reproducible_and_smooth() -> None:
    a = burst_signals(3, 300, TS, rng=5, step_probability=0.0)
    np.testing.assert_array_equal(
        a, burst_signals(3, 300, TS, rng=np.random.default_rng(5), step_probability=0.0)
    )
    assert np.max(np.abs(np.diff(a, axis=1))) < 1.0  # no steps when step_probability = 0
    assert not np.array_equal(a, burst_signals(3, 300, TS, rng=6, step_probability=0.0))


def test_burst_durations_follow_settings() -> None:
    s = burst_signals(
        1,
        3000,
        0.001,
        rng=0,
        burst_rate=0.5,
        duration_range=(0.2, 0.2),
        rest_range=(0.0, 0.0),
        amplitude_range=(0.5, 0.5),
        step_probability=0.0,
    )
    active = s[0] > 0
    runs = np.diff(np.flatnonzero(np.diff(np.concatenate([[0], active.astype(int), [0]]))))[::2]
    assert runs.max() <= 200 and runs.min() >= 1


@pytest.mark.parametrize(
    ("kwargs", "word"),
    [
        ({"n_signals": 0}, "n_signals"),
        ({"n_samples": 1}, "n_samples"),
        ({"ts": 0.0}, "ts"),
        ({"duration_range": (0.4, 0.05)}, "duration_range"),
        ({"amplitude_range": (0.0, 2.0)}, "amplitude_range"),
        ({"step_probability": 1.5}, "step_probability"),
        ({"burst_rate": -1.0}, "burst_rate"),
    ],
)
def test_burst_signals_bad_arguments(kwargs: dict, word: str) -> None:
    args = {"n_signals": 2, "n_samples": 100, "ts": TS} | kwargs
    with pytest.raises(IdentificationError, match=word):
        burst_signals(args.pop("n_signals"), args.pop("n_samples"), args.pop("ts"), **args)


def test_from_envelopes_resamples_and_normalizes() -> None:
    t = np.arange(0, 2.0 + 1e-12, 0.001)
    env = np.stack([2 + np.sin(2 * np.pi * t), 5 * t])
    out = from_envelopes(env, 0.001, TS)
    assert out.shape == (2, 121)
    assert out.min() == 0.0 and out.max() == 1.0
    t_out = np.arange(121) * TS
    np.testing.assert_allclose(out[1], t_out / t_out[-1], atol=5e-3)
    out_max = from_envelopes(env[1], 0.001, TS, normalize="max", antialias=False)
    np.testing.assert_allclose(out_max, t_out / 2.0, atol=1e-9)
    up = from_envelopes(env[1, ::100], 0.1, 0.05, normalize="none")
    np.testing.assert_allclose(up, 5 * np.arange(41) * 0.05, atol=1e-12)


def test_from_envelopes_rejects_bad_input() -> None:
    env = np.random.default_rng(0).uniform(size=(3, 100))
    env[1, 17] = np.nan
    with pytest.raises(IdentificationError, match=r"envelopes must be finite.*\(1, 17\)"):
        from_envelopes(env, 0.001, TS)
    with pytest.raises(IdentificationError, match="row 0 is constant"):
        from_envelopes(np.ones((2, 50)), 0.001, 0.002)
    with pytest.raises(IdentificationError, match="ts must be"):
        from_envelopes(np.ones(50), -1.0, 0.002)


def test_split_fit_validation() -> None:
    signals = np.arange(20.0).reshape(10, 2)
    fit, val = split_fit_validation(signals, 0.7, rng=0)
    assert fit.shape == (7, 2) and val.shape == (3, 2)
    assert sorted(np.concatenate([fit[:, 0], val[:, 0]]).tolist()) == signals[:, 0].tolist()
    f2, v2 = split_fit_validation(list("abcd"), 0.5, rng=0)
    assert len(f2) == 2 and sorted(f2 + v2) == list("abcd")
    with pytest.raises(IdentificationError, match="fraction"):
        split_fit_validation(signals, 1.0)
    with pytest.raises(IdentificationError, match="at least 2"):
        split_fit_validation(signals[:1], 0.5)
