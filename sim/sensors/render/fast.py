"""The ``[render]`` section and the fast path's sky key frames.

The sky dome is centred on the camera (it is at infinity), so the sky seen by a camera that
has only rotated since a wider *key frame* of it is that key frame through the homography of
the rotation, ``K_key R_key R_now^T K^-1``, exactly: no parallax, whatever the translation,
and no limit on the key frame's age. The sky is smooth at the pixel scale (its texture is
magnified about 1.5x and drawn bilinearly), so resampling the key bilinearly moves a sky pixel
by well under 1 DN. A key frame is drawn again only when the current view leaves it (the
frame's corners fall outside its margin). The ground and the haze are not at infinity and
their texture is aliased at the pixel scale (a sub-pixel resampling of the drawn ground
changes 0.5 DN on average and 1-3 % of its pixels by more than 2 DN), so they are drawn every
frame; only the sky, which is most of the draw's cost on llvmpipe, is reused.
docs/rendering.md ("Fast path") gives the measured fidelity against the full draw.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.core.config import spec

__all__ = ["RenderConfig", "SkyKey", "sky_homography", "key_covers", "dip_px", "rotation_angle_rad", "sky_rows", "KEY_MIN_FRAMES"]

#: A new key is drawn only when the camera's rotation over the last frame, kept up for this
#: many frames, stays within the key's margin; faster (a hard turn) the frame is drawn in full,
#: which costs less than a wide key serving one or two frames.
KEY_MIN_FRAMES = 3


def rotation_angle_rad(rot_a: np.ndarray, rot_b: np.ndarray) -> float:
    """The angle of the rotation between two camera attitudes (rotation matrices)."""
    c = (float(np.trace(np.asarray(rot_a) @ np.asarray(rot_b).T)) - 1.0) / 2.0
    return float(np.arccos(min(1.0, max(-1.0, c))))


@dataclass(frozen=True)
class RenderConfig:
    """The ``[render]`` section: how frames are drawn (not what they show).

    ``fast_path = false`` draws every frame in full (the straightforward path, against which
    the fast one is measured: scripts/fast_render_fidelity.py, tests/test_fast_render.py).
    """

    fast_path: bool = spec(True, doc="reuse sky key frames through the rotation's homography (docs/rendering.md)")
    sky_key_margin_px: int = spec(128, ge=8, le=1024, doc="a sky key frame is this many pixels wider than the frame on each side")
    key_dip_tolerance_px: float = spec(0.05, gt=0.0, le=2.0, doc="redraw the key when the height has moved the visible horizon's dip by more")
    sky_fill_thread: bool = spec(True, doc="clear sky: the key's sky samples are computed in a second thread while the ground is drawn (same bytes: docs/rendering.md)")
    overlap_cameras: bool = spec(False, doc="the rendered sensor runs a camera's chain and detection in a second thread while the next camera is drawn (same frames; faster only with a free core: docs/rendering.md)")


@dataclass
class SkyKey:
    """A frame of the sky and haze (no ground, no intruder) drawn ``margin_px`` wider on each
    side than the camera's, at the camera rotation ``rot_cam_from_ned`` and height ``height_m``."""

    image: np.ndarray
    rot_cam_from_ned: np.ndarray
    margin_px: int
    height_m: float
    camera: object = None
    frames_served: int = 0


def dip_px(height_m: float, camera) -> float:
    """The visible horizon's dip below the horizontal at ``height_m``, in pixels on axis."""
    import math

    from sim.core.camera import visible_horizon_dip_rad

    return camera.focal_px * math.tan(visible_horizon_dip_rad(max(height_m, 0.0)))


def _intrinsics(focal_px: float, cx: float, cy: float) -> np.ndarray:
    return np.array([[focal_px, 0.0, cx], [0.0, focal_px, cy], [0.0, 0.0, 1.0]])


def sky_homography(key: SkyKey, rot_cam_from_ned_now: np.ndarray, camera) -> np.ndarray:
    """The 3x3 map from a pixel index (col, row, 1) of ``camera``'s current frame to the key
    frame's pixel index (homogeneous): the direction of the pixel's ray in NED, seen from the
    key's rotation."""
    k_now = _intrinsics(camera.focal_px, camera.cx, camera.cy)
    m = key.margin_px
    k_key = _intrinsics(camera.focal_px, camera.cx + m, camera.cy + m)
    return k_key @ key.rot_cam_from_ned @ np.asarray(rot_cam_from_ned_now).T @ np.linalg.inv(k_now)


def key_covers(hm: np.ndarray, key: SkyKey, camera) -> bool:
    """Whether every pixel of the frame maps inside the key with a pixel to spare for the
    bilinear sample. The frame's rectangle maps to a convex quadrilateral when all its corners
    lie in front of the key's camera, so its corners decide."""
    hk, wk = key.image.shape
    w, h = camera.width_px, camera.height_px
    corners = np.array([[0.0, 0.0, 1.0], [w - 1.0, 0.0, 1.0], [0.0, h - 1.0, 1.0], [w - 1.0, h - 1.0, 1.0]]).T
    p = hm @ corners
    if np.any(p[2] <= 1e-9):
        return False
    x, y = p[0] / p[2], p[1] / p[2]
    return bool(np.all(x >= 0.0) and np.all(x <= wk - 2.0) and np.all(y >= 0.0) and np.all(y <= hk - 2.0))


def sky_rows(rot_cam_from_ned: np.ndarray, camera, height_m: float, ground_extent_m: float, period_m: float, pad_rows: int = 8) -> int:
    """How many rows from the top of ``camera``'s frame can hold a pixel that the ground's draw
    leaves empty (sky or haze): the cap (radius ``ground_extent_m`` about a centre within
    ``period_m`` / sqrt(2) of the camera's foot, its rim ``extent^2 / 2R`` below the tangent
    plane) covers every ray that points further down than its rim can be seen, so those pixels
    lie at depressions below that; the rows holding any such pixel on a grid of 17 columns x
    every 4th row, plus ``pad_rows``. Only a bound for work done ahead (:func:`sky_fill
    <sim.sensors.render.kernels.sky_fill>`): the composite computes any pixel beyond it itself."""
    from sim.core.camera import EARTH_RADIUS_M

    near = max(ground_extent_m - period_m, 1.0) * 0.99  # the rim's chords lie inside its circle (0.5 % for 32 segments)
    drop = ground_extent_m * ground_extent_m / (2.0 * EARTH_RADIUS_M)
    tan_max = (max(height_m, 0.0) + drop) / near + 1e-3
    sin2 = tan_max * tan_max / (1.0 + tan_max * tan_max)
    cols = np.linspace(0.0, camera.width_px - 1.0, 17)
    rows = np.arange(0.0, camera.height_px, 4.0)
    c, r = np.meshgrid(cols, rows)
    rmat = np.asarray(rot_cam_from_ned).T @ np.linalg.inv(_intrinsics(camera.focal_px, camera.cx, camera.cy))
    d = np.einsum("ij,jkl->ikl", rmat, np.stack([c, r, np.ones_like(c)]))
    up = ~((d[2] > 0.0) & (d[2] * d[2] > sin2 * (d * d).sum(axis=0)))
    hit = np.nonzero(up.any(axis=1))[0]
    if hit.size == 0:
        return 0
    return int(min(rows[hit[-1]] + 4 + pad_rows, camera.height_px))
