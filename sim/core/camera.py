"""The twin oblique camera model: mounting, pose, projection, horizon and ideal silhouette.

Conventions (sim/core/frames.py, docs/theory.md): camera frame ``_cam`` has X right, Y down,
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

import functools
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from sim.core.config import spec
from sim.core.frames import rot_cam_from_cb, rot_cam_from_ned, rot_cb_from_ned, rot_ned_from_body
from sim.core.frozen import with_make
from sim.core.state import AircraftState

__all__ = [
    "CameraConfig",
    "CameraRig",
    "CameraPose",
    "HorizonLine",
    "SilhouetteBox",
    "SilhouetteProjector",
    "silhouette_vertices",
    "camera_pose",
    "project_ned",
    "project_cam_px",
    "distort_normalised",
    "undistort_normalised",
    "horizon_line",
    "silhouette_box",
    "pixel_index_from_image",
    "image_from_pixel_index",
    "EARTH_RADIUS_M",
    "visible_horizon_dip_rad",
    "distance_above_visible_horizon_px",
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
        """Mounting yaw beta_C (rad), positive towards the right wing."""
        return math.radians(self.yaw_deg)

    @property
    def pitch_c_rad(self) -> float:
        return math.radians(self.pitch_deg)

    @property
    def roll_c_rad(self) -> float:
        return math.radians(self.roll_deg)

    @property
    def principal_point_px(self) -> tuple[float, float]:
        """Principal point (u, v) in absolute pixel coordinates."""
        return self.cx, self.cy

    @classmethod
    def mounted(cls, name: str, beta_c_rad: float, focal_px: float = 997.3, width_px: int = 1280, height_px: int = 960,
                pitch_c_rad: float = 0.0, roll_c_rad: float = 0.0, cx_px: float | None = None, cy_px: float | None = None,
                k1: float = 0.0, k2: float = 0.0) -> "CameraConfig":
        """A camera from its mounting angles in radians (the detector's and estimator's units)."""
        return cls(name=name, width_px=int(width_px), height_px=int(height_px), focal_px=float(focal_px), cx_px=cx_px, cy_px=cy_px,
                   k1=k1, k2=k2, yaw_deg=math.degrees(beta_c_rad), pitch_deg=math.degrees(pitch_c_rad), roll_deg=math.degrees(roll_c_rad))

    def rot_cam_from_cb(self) -> np.ndarray:
        """Rotation mapping camera-style body vectors to this camera's frame."""
        return rot_cam_from_cb(self.beta_c_rad, self.pitch_c_rad, self.roll_c_rad)

    def ray_cb(self, x_px: float, y_px: float) -> np.ndarray:
        """Unit direction in camera-style body axes of an image point (relative pixels, pinhole)."""
        r = self.rot_cam_from_cb().T @ np.array([x_px, y_px, self.focal_px], dtype=float)
        return r / np.linalg.norm(r)

    def project_cb(self, d_cb: np.ndarray) -> tuple[float, float] | None:
        """Image point (relative pixels, pinhole) of a camera-style body direction; None when
        it is behind the camera."""
        p = self.rot_cam_from_cb() @ np.asarray(d_cb, dtype=float)
        if p[2] <= 1e-9:
            return None
        return float(self.focal_px * p[0] / p[2]), float(self.focal_px * p[1] / p[2])

    def contains(self, x_px: float, y_px: float, margin_px: float = 0.0) -> bool:
        """Whether a relative image point lies inside the image (shrunk by ``margin_px``)."""
        u, v = x_px + self.cx, y_px + self.cy
        return (-0.5 + margin_px <= u <= self.width_px - 0.5 - margin_px) and (-0.5 + margin_px <= v <= self.height_px - 0.5 - margin_px)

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
        """The cameras by name, in rig order (a new dict; the configs are frozen)."""
        # Asked for at every frame (poses, horizons, boxes): built once per rig and reused
        # while its fields are unchanged (the cache is not a field: eq, hash, repr, replace
        # and asdict do not see it).
        key = (tuple(self.names), tuple(self.yaw_deg), tuple(self.pitch_deg), tuple(self.roll_deg),
               self.width_px, self.height_px, self.focal_px, self.cx_px, self.cy_px, self.k1, self.k2)
        cached = self.__dict__.get("_cameras_cache")
        if cached is None or cached[0] != key:
            cached = (key, self._build_cameras())
            object.__setattr__(self, "_cameras_cache", cached)
        return dict(cached[1])

    def _build_cameras(self) -> dict[str, CameraConfig]:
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
    """The geometric horizon (the horizontal directions, flat-earth horizon at infinity) in a
    distortion-free image. The visible horizon of the rendered spherical earth lies below it
    by the dip (:func:`visible_horizon_dip_rad`, :func:`distance_above_visible_horizon_px`).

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
    looks_down: bool = False  # without a horizon (valid False): the camera sees only ground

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


_DOWN_NED = np.array([0.0, 0.0, 1.0])
_DOWN_NED.flags.writeable = False


def horizon_line(own: AircraftState, cam: CameraConfig) -> HorizonLine:
    """The horizon in the image from the own attitude and the camera mounting.

    The horizon is the set of horizontal viewing directions: rays ``p_cam`` with
    ``d_cam . p_cam = 0`` where ``d_cam`` is NED down in camera axes, i.e. the image line
    ``d_x x + d_y y + d_z f = 0``. Ignores lens distortion (the line is curved then).
    """
    phi, theta, psi = (float(a) for a in own.euler_rad)
    return geometric_horizon(phi, theta, psi, math.radians(cam.yaw_deg), math.radians(cam.pitch_deg), math.radians(cam.roll_deg), cam.focal_px)


@functools.lru_cache(maxsize=16)
def geometric_horizon(phi: float, theta: float, psi: float, yaw_rad: float, pitch_rad: float, roll_rad: float, focal_px: float) -> HorizonLine:
    """:func:`horizon_line` from the attitude (rad, 3-2-1) and the mounting angles (rad): the
    one model of the geometric horizon (the detector's predicted horizon is this line in
    absolute pixel coordinates). A frame asks for each camera's horizon more than once (the
    sensor's sky test, the detector, the log): the last few are kept (HorizonLine is immutable).
    Without a horizon in the image, ``valid`` is False and ``looks_down`` says whether the
    camera sees only ground."""
    d = rot_cam_from_ned(phi, theta, psi, yaw_rad, pitch_rad, roll_rad) @ _DOWN_NED  # = camera_pose's
    n = math.hypot(d[0], d[1])
    if n < 1e-12:
        return HorizonLine(0.0, 1.0, 0.0, 0.0, valid=False, looks_down=bool(d[2] > 0))
    a, b, c = d[0] / n, d[1] / n, d[2] * focal_px / n
    # Direction along the line: (b, -a) or (-b, a); pick the one with +x.
    tx, ty = (b, -a) if b >= 0 else (-b, a)
    return HorizonLine(float(a), float(b), float(c), float(math.atan2(ty, tx)), valid=True)


#: Mean earth radius (IUGG), m: the rendered ground is a sphere of this radius (sim/sensors/render/scene.py).
EARTH_RADIUS_M = 6371000.0


def visible_horizon_dip_rad(altitude_m: float) -> float:
    """Dip of the visible horizon below the horizontal seen from ``altitude_m`` above a
    spherical earth of radius ``EARTH_RADIUS_M``: arccos(R / (R + h)) ~ sqrt(2 h / R)
    (6.14 mrad = 0.35 deg at 120 m, 12.5 mrad at 500 m). Heights below zero count as zero."""
    h = max(float(altitude_m), 0.0)
    # arccos near 1 loses digits; atan of the tangent's slope is the same angle, exactly:
    # tan(dip) = sqrt((R + h)^2 - R^2) / R.
    return math.atan2(math.sqrt(h * (2.0 * EARTH_RADIUS_M + h)), EARTH_RADIUS_M)


def distance_above_visible_horizon_px(own: AircraftState, cam: CameraConfig, x_px, y_px):
    """Signed distance (pixels, positive on the sky side) of image points ``(x_px, y_px)``
    (relative to the principal point, pinhole; scalars or arrays) from the visible, dipped
    horizon of the rendered spherical earth.

    Altitude: the camera sits at the own CG, and its height is ``own.height_m`` =
    ``-own.pos_ned_m[2]``, the height above the terrain (NED z = 0 is the terrain surface at
    the encounter origin: sim/core/state.py), which is also where the renderer puts the top of its
    spherical ground (sim/sensors/render/scene.py). The scenario's ``terrain_altitude_m`` (above sea level)
    does not enter: only the height above the local terrain sets the dip.

    The visible horizon is the image of the rays at depression ``dip`` =
    :func:`visible_horizon_dip_rad`: with ``d`` the NED down axis in camera axes and
    ``p = (x, y, f)``, the curve ``F(x, y) = sin(dip) |p| - d . p = 0``, F > 0 on the sky side
    (a ray's elevation is above -dip exactly when F > 0: the sign is exact). The distance is
    the first-order one, ``F / |grad F|``: exact on the curve, with an error of second order in
    the distance from it (measured against the exact distance: below 0.01 px within 20 px of
    the horizon, below 0.06 px within 100 px up to 500 m, 0.1 px at 3000 m). With dip = 0 it
    is exactly ``-horizon_line(own, cam).signed_distance_px(x_px, y_px)``.

    To first order in the dip this is the geometric line :func:`horizon_line` moved towards the
    ground along its normal by ``sin(dip) |p| / hypot(d_x, d_y)``, i.e. ``f tan(dip)`` at the
    foot of the principal point for a camera with a level optical axis; the shift grows away
    from the principal point with |p| / f (the dipped horizon is a conic, not a line): at the
    side edges of the 1280 px image by 16 % (7.1 px instead of 6.1 px at 120 m), which is
    where a head-on intruder appears in the +-30 deg cameras. The simpler constant shift
    ``f tan(dip)`` is therefore not used.
    """
    h = -float(np.asarray(own.pos_ned_m, dtype=float)[2])
    s = math.sin(visible_horizon_dip_rad(h))
    phi, theta, psi = np.asarray(own.euler_rad, dtype=float).tolist()  # = float() of each, in one call
    d = rot_cam_from_ned(phi, theta, psi, math.radians(cam.yaw_deg), math.radians(cam.pitch_deg), math.radians(cam.roll_deg)) @ _DOWN_NED
    f = float(cam.focal_px)
    if isinstance(x_px, (float, int)) and isinstance(y_px, (float, int)):
        # Scalar fast path (the loop calls this per camera per frame): the same arithmetic, on
        # floats (numpy's float64 scalars round as floats do).
        x, y = float(x_px), float(y_px)
        dx, dy, dz = d.tolist()
        norm_p = math.sqrt(x * x + y * y + f * f)
        big_f = s * norm_p - (dx * x + dy * y + dz * f)
        g = math.hypot(s * x / norm_p - dx, s * y / norm_p - dy)
        return float(big_f / g) if g > 1e-12 else math.copysign(math.inf, big_f)
    x = np.asarray(x_px, dtype=float)
    y = np.asarray(y_px, dtype=float)
    norm_p = np.sqrt(x * x + y * y + f * f)
    big_f = s * norm_p - (d[0] * x + d[1] * y + d[2] * f)
    gx = s * x / norm_p - d[0]
    gy = s * y / norm_p - d[1]
    g = np.hypot(gx, gy)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.where(g > 1e-12, big_f / np.where(g > 1e-12, g, 1.0), np.copysign(np.inf, big_f))
    return float(out) if out.ndim == 0 else out


@with_make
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


class SilhouetteProjector:
    """:func:`silhouette_box` of one intruder mesh in every camera of a rig, per frame.

    Gives the boxes of calling :func:`silhouette_box` camera by camera, with the per-frame
    work done once: the intruder's posed vertices, the own attitude rotation, and each
    camera's mounting rotation (fixed, computed here once). Distortion-free cameras of one
    focal length (a :class:`CameraRig`'s) take one compiled pass over the vertices
    (sim/core/silhouette_kernel.py: the same arithmetic with each dot product summed left to
    right, so equal to rounding, 1e-12 px, not to the bit); others take numpy camera by
    camera. ``vertices_body_m``: (N, 3) body-axes vertices; ``cameras``: the
    :class:`CameraConfig` by name (e.g. ``CameraRig().cameras``).
    """

    def __init__(self, vertices_body_m: np.ndarray, cameras: dict[str, CameraConfig]):
        self.vertices = np.ascontiguousarray(vertices_body_m, dtype=float)
        self.cameras = dict(cameras)
        self._mount = {
            n: rot_cam_from_cb(math.radians(c.yaw_deg), math.radians(c.pitch_deg), math.radians(c.roll_deg)) for n, c in self.cameras.items()
        }
        # Image extent in image coordinates (see silhouette_box), and whether it distorts.
        self._limits = {n: (-c.cx - 0.5, c.width_px - 0.5 - c.cx, -c.cy - 0.5, c.height_px - 0.5 - c.cy, c.has_distortion) for n, c in self.cameras.items()}
        # One focal length and no distortion (a CameraRig's cameras): all cameras in one pass.
        focals = {c.focal_px for c in self.cameras.values()}
        plain = not any(c.has_distortion for c in self.cameras.values())
        self._shared_focal = float(next(iter(focals))) if plain and len(focals) == 1 else None
        # Per tuple of camera names: their mounting rotations stacked (3k, 3) and the compiled
        # pass's output buffer (k, 5).
        self._stacked: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}
        if self._shared_focal is not None:
            from sim.core.silhouette_kernel import project_extents

            self._project = project_extents
            self._vertices_c = np.array(self.vertices, dtype=float, order="C")  # a writable copy

    def boxes(self, own: AircraftState, intruder: AircraftState, names=None) -> dict[str, SilhouetteBox]:
        """``{camera: SilhouetteBox}`` for the cameras ``names`` (default: all, rig order)."""
        names = tuple(self.cameras) if names is None else tuple(names)
        r_cb = rot_cb_from_ned(*np.asarray(own.euler_rad, dtype=float).tolist())
        rot_i = rot_ned_from_body(*np.asarray(intruder.euler_rad, dtype=float).tolist())
        pos_o = np.asarray(own.pos_ned_m, dtype=float)
        pos_i = np.asarray(intruder.pos_ned_m, dtype=float)
        d = pos_i - pos_o
        rng_m = math.sqrt(float(d @ d))  # = np.linalg.norm(d)
        if self._shared_focal is not None:
            # Every camera in one compiled pass over the vertices (sim/core/silhouette_kernel.py).
            stacked = self._stacked.get(names)
            if stacked is None:
                stacked = self._stacked[names] = (np.ascontiguousarray(np.concatenate([self._mount[n] for n in names], axis=0)),
                                                  np.empty((len(names), 5)))
            mounts, ext = stacked
            self._project(self._vertices_c, rot_i, *pos_i.tolist(), *pos_o.tolist(), mounts, r_cb, self._shared_focal, ext)
            out = {}
            for n, (behind, x0, x1, y0, y1) in zip(names, ext.tolist()):
                out[n] = _behind_box(rng_m) if behind else self._box(n, (x0, y0), (x1, y1), rng_m)
            return out
        # A distorting camera, or cameras of different focal lengths: numpy, camera by camera.
        rel = (self.vertices @ rot_i.T + pos_i) - pos_o
        out = {}
        for n in names:
            p_cam = rel @ (self._mount[n] @ r_cb).T
            z = p_cam[:, 2]
            if (z <= 1e-6).any():
                out[n] = _behind_box(rng_m)
                continue
            if self._limits[n][4]:
                xy = project_cam_px(p_cam, self.cameras[n])
            else:
                xy = self.cameras[n].focal_px * (p_cam[:, :2] / z[:, None])
            out[n] = self._box(n, xy.min(axis=0).tolist(), xy.max(axis=0).tolist(), rng_m)
        return out

    def _box(self, name: str, lo, hi, rng_m: float) -> SilhouetteBox:
        (x0, y0), (x1, y1) = lo, hi
        lo_x, hi_x, lo_y, hi_y, _ = self._limits[name]
        return SilhouetteBox.make(
            x_px=0.5 * (x0 + x1),
            y_px=0.5 * (y0 + y1),
            sx_px=x1 - x0,
            sy_px=y1 - y0,
            x_min_px=x0,
            x_max_px=x1,
            y_min_px=y0,
            y_max_px=y1,
            range_m=rng_m,
            in_front=True,
            in_image=x1 >= lo_x and x0 <= hi_x and y1 >= lo_y and y0 <= hi_y,
        )


def _behind_box(rng_m: float) -> SilhouetteBox:
    """The box of an intruder (partly) behind the camera: NaN but its range."""
    nan = math.nan
    return SilhouetteBox.make(x_px=nan, y_px=nan, sx_px=nan, sy_px=nan, x_min_px=nan, x_max_px=nan, y_min_px=nan, y_max_px=nan,
                              range_m=rng_m, in_front=False, in_image=False)


#: Sections of a ``cylinder_x`` part: sim/sensors/render/meshes.py builds it with the same number.
CYLINDER_SECTIONS = 16


@functools.lru_cache(maxsize=None)
def silhouette_vertices(name: str, aircraft_dir: str | None = None) -> np.ndarray:
    """Body-axes vertices (m, read-only (N, 3)) of an airframe's rendering geometry
    ``aircraft/<name>/geometry.toml``, for :func:`silhouette_box`: the corners of its box
    parts and the rims of its cylinders, the vertices of the mesh sim/sensors/render/meshes.py builds (to
    rounding) less the cylinders' cap centres, so the projected bounding box is the same.

    Read without building the trimesh mesh: trimesh's import is most of a process's first
    analytic encounter. Raises ``ValueError`` naming the file, as sim/sensors/render/meshes.py does, when
    the parts do not reproduce the declared ``span_m`` and ``height_m``.
    """
    from .airframe_geometry import BoxPart, check_extents, read_geometry

    geometry = read_geometry(name, aircraft_dir)
    theta = np.linspace(0.0, 2.0 * np.pi, CYLINDER_SECTIONS + 1)[:-1]
    corners = np.array([[i, j, k] for i in (-0.5, 0.5) for j in (-0.5, 0.5) for k in (-0.5, 0.5)])
    pts = []
    for part in geometry.parts:
        center = np.asarray(part.center_m, dtype=float)
        if isinstance(part, BoxPart):
            pts.append(corners * np.asarray(part.size_m, dtype=float) + center)
        else:
            # The mesh's cylinder along z (rim (r cos t, r sin t, +-L/2)) turned onto body x
            # by +90 deg about y: (x, y, z) -> (z, y, -x).
            for end in (-0.5 * part.length_m, 0.5 * part.length_m):
                pts.append(np.column_stack([np.full(len(theta), end), part.radius_m * np.sin(theta), -part.radius_m * np.cos(theta)]) + center)
    v = np.ascontiguousarray(np.concatenate(pts))
    check_extents(geometry, v.max(axis=0) - v.min(axis=0))
    v.flags.writeable = False
    return v
