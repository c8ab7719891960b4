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


def _matrix_truth(own_p, own_v, intr_p, intr_v, course, span, height):
    """instantaneous_truth as matrix products (before its float form)."""
    from sim.core.frames import rot_ned_from_traj

    r = rot_ned_from_traj(course).T
    rel_p = r @ (np.asarray(intr_p, float) - np.asarray(own_p, float))
    rel_v = r @ (np.asarray(intr_v, float) - np.asarray(own_v, float))
    vv = float(rel_v @ rel_v)
    tau = -float(rel_p @ rel_v) / vv if vv > 1e-12 else 0.0
    p = rel_p + tau * rel_v
    return (float(np.linalg.norm(rel_p)), tau, math.hypot(p[0], p[2]) / span, p[1] / span, p[1] / height,
            math.sqrt(float(p @ p)), tuple(rel_p.tolist()))


def test_instantaneous_truth_is_the_matrix_form_to_the_bit():
    rng = np.random.default_rng(4)
    for _ in range(2000):
        own_p, intr_p = rng.normal(size=3) * 200, rng.normal(size=3) * 200
        own_v, intr_v = rng.normal(size=3) * 20, rng.normal(size=3) * 20
        course = float(rng.uniform(-math.pi, math.pi))
        t = instantaneous_truth(1.0, own_p, own_v, intr_p, intr_v, course, 1.27, 0.33)
        ref = _matrix_truth(own_p, own_v, intr_p, intr_v, course, 1.27, 0.33)
        assert (t.range_m, t.ttcpa_s, t.cpa_h, t.cpa_v, t.cpa_v_h, t.cpa_distance_m, t.rel_pos_traj_m) == ref
    # No relative motion: the closest point is now.
    t = instantaneous_truth(0.0, [0, 0, -100], [20, 0, 0], [50, 0, -100], [20, 0, 0], 0.0, 1.27, 0.33)
    assert t.ttcpa_s == 0.0 and t.range_m == t.cpa_distance_m == 50.0
