"""How a solution of Hatze's two-control model shares the work between recruitment and rate
(physinv.experiments.ground_truth.controls)."""
from __future__ import annotations

import numpy as np
import pytest


def test_two_control_summary_on_a_hand_made_split():
    """Recruitment saturating at half the peak force and the rate rising with the force to its peak:
    recruitment saturates first, both rank-correlate with the force, the means by force level are the
    hand values; an inactive muscle is counted as neither."""
    from physinv.experiments.ground_truth.controls import summary

    t = np.linspace(0.0, 1.0, 11)
    level = t.copy()  # force over peak, rising
    r = np.column_stack([np.minimum(1.0, 2.0 * level), np.zeros(11)])
    nu = np.column_stack([level, np.zeros(11)])
    a = np.column_stack([0.005 + 0.9 * level, np.zeros(11)])
    force = np.column_stack([1000.0 * level, np.zeros(11)])
    s = summary(r, nu, a, force, t, ["m0", "m1"])
    active = a[:, 0] > 0.05  # samples 1..10
    assert s["active_fraction"] == pytest.approx(active.sum() / 22)
    assert s["first_to_saturate"]["recruitment"] == 1 and s["first_to_saturate"]["neither"] == 1
    assert s["first_to_saturate"]["force_over_peak_median"] == {"recruitment": pytest.approx(0.5),
                                                                "rate": pytest.approx(1.0)}
    assert s["spearman_with_force"]["rate"] == pytest.approx(1.0)
    assert 0.8 < s["spearman_with_force"]["recruitment"] < 1.0  # ties at r = 1 above half the force
    # levels 0.2 < x <= 0.4: samples 3, 4 (0.3, 0.4): r = 0.6, 0.8; nu = 0.3, 0.4
    b = s["by_force"][1]
    assert b["samples"] == 2 and b["recruitment_mean"] == pytest.approx(0.7) and b["rate_mean"] == pytest.approx(0.35)
    assert s["rate"]["bang_bang_fraction"] == pytest.approx((11 + 2) / 22)  # m1 all 0; m0 at 0 and 1
    assert s["recruitment_rising_vs_falling"][1] is None  # the force never falls
    assert s["per_muscle"]["m0"]["rate_median"] == pytest.approx(0.55) and "m1" not in s["per_muscle"]
