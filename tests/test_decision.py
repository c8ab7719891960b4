"""The threshold decision rule (theory.md Table 7)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from estimator import TABLE7_PAIRS, DecisionRule, StreamingEstimator, ThresholdPair, avoidance_side, decide, estimate
from estimator.oracle import disc_image_parameters, straight_line_positions

R_M, F_PX, DT_S = 1.27, 997.3, 1.0 / 7.5
T_CPA_S = 7.05  # off the frame clock, so the true TTCPA never equals a threshold at a frame


def _est(t_s=10.0, ttcpa_s=2.5, cpa_h=10.0, cpa_v=-3.0, beta=0.5, **p1):
    """A CpaEstimate with chosen final values (the rest from a real window)."""
    t = np.arange(7) * DT_S
    base = estimate(t, 10 + t, 5 + 0 * t, 10 + t, 10 + t, 0.0, F_PX)
    return dataclasses.replace(base, t_s=t_s, ttcpa_s=ttcpa_s, cpa_h=cpa_h, cpa_v=cpa_v, beta_cpa_rad=beta, **p1)


def test_table7_pairs():
    assert [(p.ttcpa_s, p.cpa_h, p.cpa_v) for p in TABLE7_PAIRS] == [
        (3.0, 26.0, None), (3.0, 20.0, None), (2.0, 20.0, None), (3.0, None, 5.0), (3.0, None, 20.0),
    ]


def test_threshold_pair_validation():
    with pytest.raises(ValueError, match="^cpa_h: give exactly one"):
        ThresholdPair(3.0)
    with pytest.raises(ValueError, match="^cpa_h: give exactly one"):
        ThresholdPair(3.0, cpa_h=1.0, cpa_v=1.0)
    with pytest.raises(ValueError, match="^ttcpa_s: "):
        ThresholdPair(-1.0, cpa_h=1.0)
    with pytest.raises(ValueError, match="^cpa_v: "):
        ThresholdPair(3.0, cpa_v=math.nan)


def test_first_estimate_below_ttcpa_threshold_decides():
    pair = ThresholdPair(3.0, cpa_h=20.0)
    seq = [
        _est(t_s=1.0, ttcpa_s=5.0),
        _est(t_s=2.0, ttcpa_s=math.nan),
        _est(t_s=3.0, ttcpa_s=-0.5),  # passed: ignored
        _est(t_s=4.0, ttcpa_s=3.0),  # not below
        _est(t_s=5.0, ttcpa_s=2.9, cpa_h=19.0, beta=0.3),
        _est(t_s=6.0, ttcpa_s=1.0, cpa_h=50.0, beta=-0.3),
    ]
    d = decide(seq, pair)
    assert d is not None and d.t_s == 5.0 and d.collision and d.side == "left"
    assert (d.ttcpa_est_s, d.cpa_h_est, d.cpa_v_est, d.pair) == (2.9, 19.0, -3.0, pair)
    assert decide(seq[:4], pair) is None
    rule = DecisionRule(pair)
    assert [rule.update(e) is not None for e in seq] == [False, False, False, False, True, False]
    assert rule.decision.t_s == 5.0
    rule.reset()
    assert rule.decision is None and rule.update(seq[-1]).t_s == 6.0


def test_collision_by_horizontal_or_vertical_threshold():
    assert not decide([_est(cpa_h=20.0)], TABLE7_PAIRS[1]).collision  # not below 20
    assert decide([_est(cpa_h=19.99)], TABLE7_PAIRS[1]).collision
    assert decide([_est(cpa_v=-4.0, cpa_h=100.0)], TABLE7_PAIRS[3]).collision  # |cpa_v| < 5
    assert not decide([_est(cpa_v=6.0, cpa_h=0.0)], TABLE7_PAIRS[3]).collision
    assert decide([_est(cpa_h=math.nan), _est(t_s=11.0, cpa_h=1.0)], TABLE7_PAIRS[0]).t_s == 11.0


def test_avoidance_side_away_from_intruder():
    assert avoidance_side(0.4) == "left"
    assert avoidance_side(-0.4) == "right"
    assert avoidance_side(math.pi) == "left"
    assert avoidance_side(0.0) == "right"
    assert avoidance_side(0.0, zero_side="left") == "left"
    assert decide([_est(beta=0.0)], TABLE7_PAIRS[0], zero_side="left").side == "left"
    with pytest.raises(ValueError, match="^zero_side"):
        DecisionRule(TABLE7_PAIRS[0], zero_side="up")


def test_use_p1_parameters():
    e = _est(ttcpa_s=10.0, cpa_h=100.0, ttcpa_x_s=1.0, cpa_h_x=5.0, cpa_v_x=0.0, beta_cpa_x_rad=-1.0)
    assert decide([e], TABLE7_PAIRS[2]) is None
    d = decide([e], TABLE7_PAIRS[2], use_p1=True)
    assert d.collision and d.side == "right" and d.ttcpa_est_s == 1.0


@pytest.mark.parametrize(
    "side_m, cam_deg, pair_no, collision, side",
    [
        (30.0, 30.0, 1, True, "left"),  # far track, 30 m = 23.6 R to the right: < 26 R
        (30.0, 30.0, 2, False, "left"),  # ... but not < 20 R
        (-15.0, -30.0, 3, True, "right"),  # close track to the left: 11.8 R
        (0.0, 0.0, 3, True, "right"),  # head-on zero miss: beta ~ 0 or pi -> a definite side
    ],
)
def test_end_to_end_flight_test_geometry(side_m, cam_deg, pair_no, collision, side):
    """Opposite-direction parallel tracks of the flight test, 37 m/s closing, 7.5 fps."""
    cam = math.radians(cam_deg)
    t = DT_S * np.arange(60)
    p0 = np.array([side_m, -15.0, 37.0 * T_CPA_S])
    pos = straight_line_positions(p0, np.array([0.0, 0.0, -37.0]), 0.0, t)
    img = disc_image_parameters(pos, R_M, cam, F_PX)
    s = StreamingEstimator(cam, F_PX)
    rule = DecisionRule(TABLE7_PAIRS[pair_no - 1])
    decision = None
    for i in range(len(t)):
        if not np.isfinite(img.sx_px[i]):
            break
        decision = decision or rule.update(s.push(t[i], img.x_px[i], img.y_px[i], img.sx_px[i], img.sy_px[i]))
    assert decision is not None
    pair = TABLE7_PAIRS[pair_no - 1]
    assert pair.ttcpa_s - DT_S <= T_CPA_S - decision.t_s < pair.ttcpa_s
    assert decision.collision == collision
    if side_m != 0.0:
        assert decision.side == side
    assert decision.cpa_h_est == pytest.approx(abs(side_m) / R_M, abs=1e-2)
