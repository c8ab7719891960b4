"""Ground truth against hand-worked straight-line encounters."""

import math

import numpy as np
import pytest

from sim.truth import instantaneous_truth, trajectory_cpa


def test_head_on_with_side_offset_truth():
    # Own flies north at 20 m/s; intruder 370 m ahead, 15 m east, 15 m up, flying south at 17 m/s.
    t = instantaneous_truth(
        0.0, np.zeros(3), np.array([20.0, 0, 0]), np.array([370.0, 15.0, -15.0]), np.array([-17.0, 0, 0]), 0.0, 1.27, 0.33
    )
    assert t.ttcpa_s == pytest.approx(10.0)
    assert t.cpa_h == pytest.approx(15.0 / 1.27)
    assert t.cpa_v == pytest.approx(-15.0 / 1.27)  # above = negative Y (Y down)
    assert t.cpa_v_h == pytest.approx(-15.0 / 0.33)
    assert t.beta_cpa_rad == pytest.approx(math.pi / 2)  # closest point straight to the right
    assert t.range_m == pytest.approx(math.sqrt(370**2 + 2 * 15**2))


def test_truth_is_in_the_track_frame():
    # The same encounter flown on an east course: the answer must not change.
    t = instantaneous_truth(
        0.0, np.zeros(3), np.array([0, 20.0, 0]), np.array([-15.0, 370.0, -15.0]), np.array([0, -17.0, 0]), math.pi / 2, 1.27, 0.33
    )
    assert t.ttcpa_s == pytest.approx(10.0)
    assert t.beta_cpa_rad == pytest.approx(math.pi / 2)
    assert t.rel_pos_traj_m == pytest.approx((15.0, -15.0, 370.0))


def test_trajectory_cpa_refines_between_samples():
    ts = np.arange(0.0, 20.0, 0.5)
    own = np.stack([20.0 * ts, 0 * ts, -100 + 0 * ts], axis=1)
    intr = np.stack([370.0 - 17.0 * (ts), 3.0 + 0 * ts, -104 + 0 * ts], axis=1)
    cpa = trajectory_cpa(ts, own, intr)
    assert cpa.t_s == pytest.approx(10.0, abs=1e-9)
    assert cpa.distance_m == pytest.approx(5.0)
    assert cpa.horizontal_m == pytest.approx(3.0)
    assert cpa.vertical_m == pytest.approx(4.0)
