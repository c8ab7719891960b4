"""Camera model without rendering: rig config, projection, horizon, silhouette box, meshes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.camera import (
    CameraConfig,
    CameraRig,
    camera_pose,
    distort_normalised,
    horizon_line,
    project_ned,
    silhouette_box,
    undistort_normalised,
)
from sim.config import ConfigError, build
from sim.meshes import load_geometry
from sim.state import AircraftState


def state(pos, euler=(0.0, 0.0, 0.0)):
    return AircraftState(0.0, np.asarray(pos, float), np.zeros(3), np.asarray(euler, float), np.zeros(3), 20.0)


def test_rig_defaults_and_validation():
    rig = CameraRig()
    assert list(rig.cameras) == ["left", "right"]
    assert rig["left"].yaw_deg == -30.0 and rig["right"].yaw_deg == 30.0
    assert rig["right"].focal_px == 997.3 and rig["right"].cx == 639.5 and rig["right"].cy == 479.5
    assert abs(rig["left"].hfov_deg - 65.4) < 0.1
    with pytest.raises(ConfigError, match="yaw_deg"):
        build(CameraRig, {"yaw_deg": [10.0]}, source="x.toml", section="camera")
    with pytest.raises(ConfigError, match="focal_px"):
        build(CameraRig, {"focal_px": -1.0}, source="x.toml", section="camera")


def test_projection_of_axis_point_and_offsets():
    own = state([0.0, 0.0, -100.0], (0.0, 0.0, 0.7))
    cam = CameraConfig(yaw_deg=30.0)
    pose = camera_pose(own, cam)
    axis = pose.rot_ned_from_cam @ np.array([0.0, 0.0, 1.0])
    # Optical axis: yawed 30 deg right of the heading, level.
    assert math.isclose(math.atan2(axis[1], axis[0]), 0.7 + math.radians(30.0), abs_tol=1e-12)
    p = pose.pos_ned_m + pose.rot_ned_from_cam @ np.array([2.0, -1.0, 50.0])
    xy = project_ned(p, own, cam)
    np.testing.assert_allclose(xy, [997.3 * 2 / 50, -997.3 / 50], atol=1e-9)


def test_distortion_round_trip():
    uv = np.array([[0.3, -0.2], [0.0, 0.0], [-0.5, 0.4]])
    d = distort_normalised(uv, -0.2, 0.05)
    np.testing.assert_allclose(undistort_normalised(d, -0.2, 0.05), uv, atol=1e-9)


def test_horizon_pitch_and_roll_forward_camera():
    cam = CameraConfig(yaw_deg=0.0)
    h = horizon_line(state([0, 0, -100], (0.0, 0.1, 0.0)), cam)
    assert math.isclose(h.y_at(0.0), 997.3 * math.tan(0.1), rel_tol=1e-12)  # nose up: horizon moves down
    assert abs(h.tilt_rad) < 1e-12
    h = horizon_line(state([0, 0, -100], (0.2, 0.0, 0.0)), cam)
    assert math.isclose(h.tilt_rad, -0.2, abs_tol=1e-12)  # right wing down: horizon rises on the right
    assert abs(h.y_at(0.0)) < 1e-9
    assert h.signed_distance_px(0.0, -10.0) < 0  # above the line is sky


def test_silhouette_box_is_f_r_over_z():
    geo = load_geometry("ultrastick")
    own = state([0, 0, -100], (0, 0, 0))
    cam = CameraConfig(yaw_deg=0.0)
    for rng in (30.0, 100.0, 300.0):
        intr = state([rng, 0, -100], (0, 0, math.pi))
        box = silhouette_box(own, intr, geo.vertices_body_m, cam)
        assert abs(box.sx_px - 997.3 * geo.span_m / rng) < 0.02 * 997.3 * geo.span_m / rng
        assert abs(box.x_px) < 1e-9 and box.in_image
    behind = silhouette_box(own, state([-50, 0, -100]), geo.vertices_body_m, cam)
    assert not behind.in_front


@pytest.mark.parametrize("name,span,height", [("ultrastick", 1.27, 0.33), ("sindy", 3.5, 0.55)])
def test_mesh_extents_exact(name, span, height):
    g = load_geometry(name)
    ext = g.mesh.extents
    assert g.span_m == span and g.height_m == height
    assert abs(ext[1] - span) < 1e-12 and abs(ext[2] - height) < 1e-12
    assert 0.8 * g.length_m < ext[0] < 1.2 * g.length_m
