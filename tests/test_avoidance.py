"""The avoidance law as a pure state machine, and the avoidance-timing oracle."""

import math
from dataclasses import dataclass

import pytest

from sim.avoidance import AvoidanceConfig, AvoidanceState, miss_after_turn_m, step_avoidance, turn_radius_m


@dataclass(frozen=True)
class D:
    collision: bool
    side: str
    ttcpa_est_s: float = 3.0
    cpa_v_est: float = 0.0


LIMIT = math.radians(40)


def test_collision_decision_starts_max_bank_turn_to_the_side():
    cfg = AvoidanceConfig()
    s, cmd = step_avoidance(AvoidanceState(), 10.0, cfg, LIMIT, D(True, "left"))
    assert s.phase == "manoeuvre" and cmd.mode == "bank" and cmd.bank_rad == pytest.approx(-LIMIT)
    s, cmd = step_avoidance(AvoidanceState(), 10.0, cfg, LIMIT, D(True, "right"))
    assert cmd.bank_rad == pytest.approx(LIMIT)


def test_turn_held_until_estimated_cpa_plus_margin_then_returns():
    cfg = AvoidanceConfig(cpa_margin_s=1.5)
    s, _ = step_avoidance(AvoidanceState(), 10.0, cfg, LIMIT, D(True, "left", ttcpa_est_s=3.0))
    assert s.end_t_s == pytest.approx(14.5)
    s, cmd = step_avoidance(s, 14.4, cfg, LIMIT, None)
    assert cmd.mode == "bank"
    s, cmd = step_avoidance(s, 14.5, cfg, LIMIT, None)
    assert s.phase == "returning" and cmd.mode == "track"


def test_no_collision_or_disabled_does_nothing():
    s, cmd = step_avoidance(AvoidanceState(), 1.0, AvoidanceConfig(), LIMIT, D(False, "left"))
    assert s.phase == "idle" and cmd.mode == "track"
    s, cmd = step_avoidance(AvoidanceState(), 1.0, AvoidanceConfig(enabled=False), LIMIT, D(True, "left"))
    assert s.phase == "idle" and cmd.mode == "track"


def test_bank_never_exceeds_the_limit_and_vertical_mode_climbs_away():
    s, cmd = step_avoidance(AvoidanceState(), 0.0, AvoidanceConfig(bank_deg=60.0), LIMIT, D(True, "right"))
    assert cmd.bank_rad == pytest.approx(LIMIT)
    s, cmd = step_avoidance(AvoidanceState(), 0.0, AvoidanceConfig(mode="vertical", climb_m=20.0), LIMIT, D(True, "right"), intruder_below=True)
    assert cmd.mode == "track" and cmd.altitude_offset_m == pytest.approx(20.0)


def test_timing_relations():
    assert turn_radius_m(20.0, math.radians(40)) == pytest.approx(400 / (9.80665 * math.tan(math.radians(40))))
    # Geyer et al.: t_turn = sqrt(2 r cot(phi) / g) inverts r = g t^2 tan(phi) / 2.
    r = miss_after_turn_m(3.0, math.radians(40))
    assert math.sqrt(2 * r / (9.80665 * math.tan(math.radians(40)))) == pytest.approx(3.0)
