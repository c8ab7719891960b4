"""The twin oblique camera model: mounting, pose, projection, horizon and ideal silhouette.

Conventions (sim/frames.py, docs/theory.md): camera frame ``_cam`` has X right, Y down,
Z along the optical axis; a camera is yawed by ``yaw_deg`` (beta_C, positive towards the
right wing), then pitched up by ``pitch_deg``, then rolled by ``roll_deg``. The cameras sit
at the own aircraft's centre of gravity.

Image coordinates:

* ``x_px, y_px`` (theory.md): right and down, in pixels **relative to the principal point**;
  ``x = f Xc / Zc`` for a distortion-free camera.
* Pixel indices ``col, row`` of a rendered ``(H, W)`` array: pixel centres at integers
  (OpenCV convention), so ``col = x_px + cx_px`` and ``row = y_px + cy_px``. The default
  principal point is the image centre ``((W - 1) / 2, (H - 1) / 2)``.

Lens distortion (optional, radial, k1/k2) maps the normalised pinhole point ``(u, v)`` to
``(u, v) (1 + k1 r^2 + k2 r^4)``, ``r^2 = u^2 + v^2``, before scaling by f.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .config import spec
from .frames import rot_cam_from_ned, rot_ned_from_body
from .scenario import register_section
from .state import AircraftState

__all__ = [
    "CameraConfig",
    "CameraRig",
    "CameraPose",
    "HorizonLine",
    "SilhouetteBox",
    "camera_pose",
    "project_ned",
    "project_cam_px",
    "distort_normalised",
    "undistort_normalised",
    "horizon_line",
    "silhouette_box",
    "pixel_index_from_image",
    "image_from_pixel_index",
]


@dataclass(frozen=True)
class CameraConfig:
    """One camera: intrinsics (pixels) and mounting on the own body (degrees).

    The frame rate is the scenario's ``[rates] camera_hz``. The defaults are the flight-test
    Basler dcA 1280 (1280 x 960 monochrome, f = 997.3 px, 65.4 deg horizontal FOV) as the
    left camera, yawed -30 deg.
    """

    name: str = spec("left")
    width_px: int = spec(1280, ge=16, le=8192)
    height_px: int = spec(960, ge=16, le=8192)
    focal_px: float = spec(997.3, gt=0.0)
    cx_px: float | None = spec(None, doc="principal point column; default (width_px - 1) / 2")
    cy_px: float | None = spec(None, doc="principal point row; default (height_px - 1) / 2")
    k1: float = spec(0.0, ge=-1.0, le=1.0, doc="radial distortion, r^2 term (normalised coordinates)")
    k2: float = spec(0.0, ge=-1.0, le=1.0, doc="radial distortion, r^4 term")
    yaw_deg: float = spec(-30.0, ge=-180.0, le=180.0, doc="beta_C, positive towards the right wing")
    pitch_deg: float = spec(0.0, ge=-90.0, le=90.0, doc="positive up")
    roll_deg: float = spec(0.0, ge=-180.0, le=180.0, doc="about the optical axis, positive to the right")

    @property
    def cx(self) -> float:
        """Principal point column (pixel index coordinates)."""
        return (self.width_px - 1) / 2.0 if self.cx_px is None else float(self.cx_px)

    @property
    def cy(self) -> float:
        """Principal point row (pixel index coordinates)."""
        return (self.height_px - 1) / 2.0 if self.cy_px is None else float(self.cy_px)

    @property
    def has_distortion(self) -> bool:
        return self.k1 != 0.0 or self.k2 != 0.0

    @property
    def beta_c_rad(self) -> float:
        return math.radians(self.yaw_deg)

    @property
    def hfov_deg(self) -> float:
        """Horizontal field of view of the pinhole model, degrees."""
        return math.degrees(2.0 * math.atan(self.width_px / (2.0 * self.focal_px)))


@dataclass(frozen=True)
class CameraRig:
    """The ``[camera]`` scenario section: cameras sharing one model, each with its mounting.

    ``names``, ``yaw_deg``, ``pitch_deg`` and ``roll_deg`` are parallel lists (one entry per
    camera); the intrinsics are shared. Default: the flight-test pair "left" at -30 deg and
    "right" at +30 deg.
    """

    names: tuple[str, ...] = spec(("left", "right"))
    yaw_deg: tuple[float, ...] = spec((-30.0, 30.0), ge=-180.0, le=180.0)
    pitch_deg: tuple[float, ...] = spec((0.0, 0.0), ge=-90.0, le=90.0)
    roll_deg: tuple[float, ...] = spec((0.0, 0.0), ge=-180.0, le=180.0)
    width_px: int = spec(1280, ge=16, le=8192)
    height_px: int = spec(960, ge=16, le=8192)
    focal_px: float = spec(997.3, gt=0.0)
    cx_px: float | None = spec(None)
    cy_px: float | None = spec(None)
    k1: float = spec(0.0, ge=-1.0, le=1.0)
    k2: float = spec(0.0, ge=-1.0, le=1.0)

    def validate(self) -> None:
        n = len(self.names)
        if n == 0:
            raise ValueError("names: at least one camera is needed")
        if len(set(self.names)) != n:
            raise ValueError(f"names: camera names must be unique, got {list(self.names)}")
        for fname in ("yaw_deg", "pitch_deg", "roll_deg"):
            if len(getattr(self, fname)) != n:
                raise ValueError(f"{fname}: needs one value per camera ({n}: {list(self.names)}), got {len(getattr(self, fname))}")

    @property
    def cameras(self) -> dict[str, CameraConfig]:
        """The cameras by name, in rig order."""
        return {
            name: CameraConfig(
                name=name,
                width_px=self.width_px,
                height_px=self.height_px,
                focal_px=self.focal_px,
                cx_px=self.cx_px,
                cy_px=self.cy_px,
                k1=self.k1,
                k2=self.k2,
                yaw_deg=float(self.yaw_deg[i]),
                pitch_deg=float(self.pitch_deg[i]),
                roll_deg=float(self.roll_deg[i]),
            )
            for i, name in enumerate(self.names)
        }

    def __getitem__(self, name: str) -> CameraConfig:
        cams = self.cameras
        if name not in cams:
            raise KeyError(f"no camera {name!r} in the rig (cameras: {list(cams)})")
        return cams[name]


register_section("camera", CameraRig)


@dataclass(frozen=True)
class CameraPose:
    """A camera's pose: position (NED, m) and the rotation mapping NED vectors to camera axes."""

    pos_ned_m: np.ndarray
    rot_cam_from_ned: np.ndarray

    @property
    def rot_ned_from_cam(self) -> np.ndarray:
        return self.rot_cam_from_ned.T

    def to_cam(self, points_ned_m: np.ndarray) -> np.ndarray:
        """NED points (..., 3) in metres to camera-frame points (..., 3) in metres."""
        return (np.asarray(points_ned_m, dtype=float) - self.pos_ned_m) @ self.rot_cam_from_ned.T


def camera_pose(own: AircraftState, cam: CameraConfig) -> CameraPose:
    """Pose of a body-mounted camera from the own aircraft's state (camera at the CG)."""
    phi, theta, psi = (float(a) for a in own.euler_rad)
    rot = rot_cam_from_ned(phi, theta, psi, math.radians(cam.yaw_deg), math.radians(cam.pitch_deg), math.radians(cam.roll_deg))
    return CameraPose(pos_ned_m=np.asarray(own.pos_ned_m, dtype=float).copy(), rot_cam_from_ned=rot)


def distort_normalised(uv: np.ndarray, k1: float, k2: float) -> np.ndarray:
    """Apply the radial model to normalised pinhole coordinates (..., 2) (X/Z, Y/Z)."""
    uv = np.asarray(uv, dtype=float)
    if k1 == 0.0 and k2 == 0.0:
        return uv
    r2 = np.sum(uv * uv, axis=-1, keepdims=True)
    return uv * (1.0 + k1 * r2 + k2 * r2 * r2)


def undistort_normalised(uv_d: np.ndarray, k1: float, k2: float, iterations: int = 20) -> np.ndarray:
    """Invert :func:`distort_normalised` by fixed-point iteration (moderate distortion)."""
    uv_d = np.asarray(uv_d, dtype=float)
    if k1 == 0.0 and k2 == 0.0:
        return uv_d
    uv = uv_d.copy()
    for _ in range(iterations):
        r2 = np.sum(uv * uv, axis=-1, keepdims=True)
        uv = uv_d / (1.0 + k1 * r2 + k2 * r2 * r2)
    return uv


def project_cam_px(p_cam: np.ndarray, cam: CameraConfig) -> np.ndarray:
    """Camera-frame points (..., 3), m, to image (x, y) pixels relative to the principal
    point, with the camera's distortion. Points behind the camera give NaN."""
    p = np.asarray(p_cam, dtype=float)
    z = p[..., 2:3]
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = np.where(z > 0, p[..., :2] / z, np.nan)
    return cam.focal_px * distort_normalised(uv, cam.k1, cam.k2)


def project_ned(points_ned_m: np.ndarray, own: AircraftState, cam: CameraConfig) -> np.ndarray:
    """NED points (..., 3), m, to image (x, y) pixels relative to the principal point."""
    return project_cam_px(camera_pose(own, cam).to_cam(points_ned_m), cam)


def pixel_index_from_image(xy_px: np.ndarray, cam: CameraConfig) -> np.ndarray:
    """Image coordinates (relative to the principal point) to (col, row) pixel indices."""
    return np.asarray(xy_px, dtype=float) + np.array([cam.cx, cam.cy])


def image_from_pixel_index(colrow: np.ndarray, cam: CameraConfig) -> np.ndarray:
    """(col, row) pixel indices to image coordinates relative to the principal point."""
    return np.asarray(colrow, dtype=float) - np.array([cam.cx, cam.cy])


@dataclass(frozen=True)
class HorizonLine:
    """The true (flat-earth, infinitely distant) horizon in a distortion-free image.

    The line is ``a x + b y + c = 0`` in image coordinates relative to the principal point
    (pixels), with ``a^2 + b^2 = 1``; the sky is where ``a x + b y + c < 0``.
    ``tilt_rad`` is the line's angle from the image x axis (positive clockwise on screen,
    i.e. towards +y as x grows). ``valid`` is False when the camera looks straight up or
    down (no horizon in the image plane).
    """

    a: float
    b: float
    c: float
    tilt_rad: float
    valid: bool = True

    def y_at(self, x_px):
        """Row of the horizon (relative to the principal point) at image x, pixels."""
        return -(self.a * np.asarray(x_px, dtype=float) + self.c) / self.b

    def signed_distance_px(self, x_px, y_px):
        """Signed distance from the line, pixels; negative on the sky side."""
        return self.a * np.asarray(x_px, dtype=float) + self.b * np.asarray(y_px, dtype=float) + self.c

    def sky_mask(self, cam: CameraConfig) -> np.ndarray:
        """(H, W) bool mask of the pixels above the horizon (pixel-centre test)."""
        cols = np.arange(cam.width_px) - cam.cx
        rows = np.arange(cam.height_px) - cam.cy
        return self.signed_distance_px(cols[None, :], rows[:, None]) < 0.0


def horizon_line(own: AircraftState, cam: CameraConfig) -> HorizonLine:
    """The horizon in the image from the own attitude and the camera mounting.

    The horizon is the set of horizontal viewing directions: rays ``p_cam`` with
    ``d_cam . p_cam = 0`` where ``d_cam`` is NED down in camera axes, i.e. the image line
    ``d_x x + d_y y + d_z f = 0``. Ignores lens distortion (the line is curved then).
    """
    d = camera_pose(own, cam).rot_cam_from_ned @ np.array([0.0, 0.0, 1.0])
    n = math.hypot(d[0], d[1])
    if n < 1e-12:
        return HorizonLine(0.0, 1.0, 0.0, 0.0, valid=False)
    a, b, c = d[0] / n, d[1] / n, d[2] * cam.focal_px / n
    # Direction along the line: (b, -a) or (-b, a); pick the one with +x.
    tx, ty = (b, -a) if b >= 0 else (-b, a)
    return HorizonLine(float(a), float(b), float(c), float(math.atan2(ty, tx)), valid=True)


@dataclass(frozen=True)
class SilhouetteBox:
    """The ideal image box of the intruder: the bounding box of its projected mesh.

    ``x_px, y_px`` is the box centre and ``sx_px, sy_px`` its size, image coordinates
    relative to the principal point (pixels, continuous: a box of size S covers about S
    pixels). ``x_min_px`` .. ``y_max_px`` are its edges. ``range_m`` is the distance from the
    camera to the intruder's CG; ``in_front`` is False when any vertex is behind the camera
    (then the box is NaN); ``in_image`` tells whether the box overlaps the image.
    """

    x_px: float
    y_px: float
    sx_px: float
    sy_px: float
    x_min_px: float
    x_max_px: float
    y_min_px: float
    y_max_px: float
    range_m: float
    in_front: bool
    in_image: bool


def silhouette_box(own: AircraftState, intruder: AircraftState, vertices_body_m: np.ndarray, cam: CameraConfig) -> SilhouetteBox:
    """Project the intruder's mesh vertices (body axes, m) posed by its state into a camera.

    For a polyhedron wholly in front of a distortion-free camera the bounding box of the
    projected vertices is exactly the silhouette's bounding box.
    """
    pose = camera_pose(own, cam)
    rot = rot_ned_from_body(*(float(a) for a in intruder.euler_rad))
    pts_ned = np.asarray(vertices_body_m, dtype=float) @ rot.T + np.asarray(intruder.pos_ned_m, dtype=float)
    p_cam = pose.to_cam(pts_ned)
    rng_m = float(np.linalg.norm(np.asarray(intruder.pos_ned_m, dtype=float) - pose.pos_ned_m))
    if np.any(p_cam[:, 2] <= 1e-6):
        nan = float("nan")
        return SilhouetteBox(nan, nan, nan, nan, nan, nan, nan, nan, rng_m, False, False)
    xy = project_cam_px(p_cam, cam)
    x0, y0 = xy.min(axis=0)
    x1, y1 = xy.max(axis=0)
    # Image extent in image coordinates: pixel centres span [-c - 0.5, W - 1 - c + 0.5].
    in_image = bool(
        x1 >= -cam.cx - 0.5 and x0 <= cam.width_px - 0.5 - cam.cx and y1 >= -cam.cy - 0.5 and y0 <= cam.height_px - 0.5 - cam.cy
    )
    return SilhouetteBox(
        x_px=float(0.5 * (x0 + x1)),
        y_px=float(0.5 * (y0 + y1)),
        sx_px=float(x1 - x0),
        sy_px=float(y1 - y0),
        x_min_px=float(x0),
        x_max_px=float(x1),
        y_min_px=float(y0),
        y_max_px=float(y1),
        range_m=rng_m,
        in_front=True,
        in_image=in_image,
    )
