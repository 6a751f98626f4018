"""Heel strike / toe off from the vertical GRF, hysteresis, and the gait-cycle axis."""
from __future__ import annotations

import numpy as np
import pytest

from physinv.analysis.gait import GaitTimeline, detect_gait_events, events_from_grf
from physinv.datasets import load_default_bundle
from physinv.errors import PhysinvInputError

from tests.report.helpers import CYCLE_S, FIRST_HS_S, STANCE_FRACTION, foot_force


def test_events_of_a_periodic_gait_are_exact_to_interpolation():
    t = np.arange(0.0, 2.2, 0.01)
    ev = detect_gait_events(t, foot_force(t, FIRST_HS_S), body="calcn_r")
    assert ev.side == "r"
    hs = FIRST_HS_S + CYCLE_S * np.arange(3)
    to = hs[:2] + STANCE_FRACTION * CYCLE_S
    # the 20 N crossing is a little after the true contact start and before its end
    assert np.allclose(ev.heel_strikes, hs, atol=0.006) and np.all(np.array(ev.heel_strikes) >= hs)
    assert np.allclose(ev.toe_offs, to, atol=0.006) and np.all(np.array(ev.toe_offs) <= to)
    assert ev.contact[t.searchsorted(0.3)] and not ev.contact[t.searchsorted(0.7)]


def test_hysteresis_and_short_phases_do_not_make_extra_events():
    t = np.arange(0.0, 1.0, 0.001)
    f = 600.0 * np.clip(np.minimum(t - 0.2, 0.7 - t) / 0.2, 0.0, 1.0)  # stance 0.2–0.7 s, 200 ms ramps
    f = f + 8.0 * np.sin(2 * np.pi * 400 * t) + 6.0  # ripple: the force crosses 20 N several times on each ramp
    f[int(0.45 / 0.001)] = 5.0  # a one-sample drop-out in stance
    f[(t > 0.85) & (t < 0.87)] = 100.0  # a 20 ms blip in swing (shorter than min_phase_s)
    ev = detect_gait_events(t, f, body="foot")
    assert len(ev.heel_strikes) == 1 and len(ev.toe_offs) == 1
    assert ev.heel_strikes[0] == pytest.approx(0.2 + 0.2 * 14 / 600, abs=0.004)
    assert ev.toe_offs[0] == pytest.approx(0.7 - 0.2 * 14 / 600, abs=0.004)
    loose = detect_gait_events(t, f, body="foot", hysteresis_n=0.0, min_phase_s=0.0)
    assert len(loose.heel_strikes) > 3  # without hysteresis and merging, ripple, drop-out and blip count


def test_timeline_percent_of_cycle_and_partial_cycle_fallback():
    t = np.arange(0.0, 2.2, 0.01)
    grf = np.stack([foot_force(t, FIRST_HS_S), foot_force(t, FIRST_HS_S + CYCLE_S / 2)], axis=1)
    events = events_from_grf(t, grf, ["calcn_r", "calcn_l"])
    tl = GaitTimeline.build(t, events, "r")
    assert tl.is_cycle and tl.xlabel == "% of gait cycle (right)" and tl.xlim == (0.0, 100.0)
    assert tl.cycle.stance_percent == pytest.approx(60.0, abs=1.0)
    k = t.searchsorted(tl.cycle.start + 0.4)
    assert tl.x[k] == pytest.approx(100 * (t[k] - tl.cycle.start) / tl.cycle.duration)
    assert tl.mask.sum() == pytest.approx(80, abs=1)
    assert tl.stance_spans() == [(0.0, pytest.approx(60.0, abs=1.0))]
    names = [(name, side) for _, name, side in tl.event_marks()]
    assert ("TO", "r") in names and ("HS", "l") in names
    second = GaitTimeline.build(t, events, "r", cycle=1)
    assert second.cycle.start == pytest.approx(tl.cycle.end)
    with pytest.raises(PhysinvInputError, match="cycle 2 out of range"):
        GaitTimeline.build(t, events, "r", cycle=2)
    # cut to less than one cycle: time axis with the events marked
    cut = t < 0.9
    part = GaitTimeline.build(t[cut], events_from_grf(t[cut], grf[cut], ["calcn_r", "calcn_l"]), "r")
    assert not part.is_cycle and part.xlabel == "time (s)" and "no full right gait cycle" in part.note
    assert part.stance_spans()[0][0] == pytest.approx(FIRST_HS_S, abs=0.01)
    with pytest.raises(PhysinvInputError, match="no gait events for side 'x'"):
        GaitTimeline.build(t, events, "x")


def test_embedded_trial_events():
    b = load_default_bundle()
    events = events_from_grf(b["time"], b["grf_vertical"], [str(s) for s in b["grf_body_names"]])
    r, l = events["r"], events["l"]
    # the trial starts in right stance: right toe off, right heel strike; left heel strike, left toe off
    assert r.toe_offs == pytest.approx((1.024,), abs=0.01) and r.heel_strikes == pytest.approx((1.411,), abs=0.01)
    assert l.heel_strikes == pytest.approx((0.835,), abs=0.01) and l.toe_offs == pytest.approx((1.590,), abs=0.01)
    tl = GaitTimeline.build(b["time"], events, "r")
    assert not tl.is_cycle and len(tl.stance_spans()) == 2


def test_bad_inputs_name_the_foot():
    with pytest.raises(PhysinvInputError, match="'calcn_l' is NaN/inf at t = 0.1"):
        detect_gait_events([0.0, 0.1, 0.2], [0.0, np.nan, 1.0], body="calcn_l")
    with pytest.raises(PhysinvInputError, match="2 columns but 1 body names"):
        events_from_grf([0.0, 0.1], np.zeros((2, 2)), ["calcn_r"])
