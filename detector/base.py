"""The detector's contract: what goes in (a frame and the camera that took it) and what comes
out (:class:`Detection`).

Pixel conventions (shared with sim/core/frames.py and docs/theory.md):

* Frames are ``uint8`` monochrome arrays of shape ``(height, width)``; pixel ``(row v,
  column u)`` has its centre at ``(u, v)`` (OpenCV's convention, the first pixel centre is
  at 0).
* The principal point ``(cx_px, cy_px)`` is given in the same absolute coordinates.
* Every position in a :class:`Detection` is **relative to the principal point**:
  ``x_px = u - cx_px`` (right), ``y_px = v - cy_px`` (down), so ``x = f Xc / Zc`` and
  ``y = f Yc / Zc`` with the camera axes of sim/core/frames.py.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any, Protocol, Sequence

import numpy as np

from sim.core.camera import CameraConfig
from sim.core.frozen import with_make

__all__ = ["CameraMount", "Detection", "FrameDetections", "DetectorProtocol", "mount_from"]


#: The camera type of the detector: the one camera model of the project,
#: :class:`sim.core.camera.CameraConfig` (name, intrinsics, distortion, mounting; the
#: mounting also in radians: ``beta_c_rad``, ``pitch_c_rad``, ``roll_c_rad``; ``ray_cb``,
#: ``project_cb``, ``contains``, ``principal_point_px``). ``CameraMount.mounted(name,
#: beta_c_rad, ...)`` makes one from radians.
CameraMount = CameraConfig


def mount_from(obj: Any, name: str | None = None) -> CameraConfig:
    """The camera of a CameraConfig (``name`` given: renamed) or of any object/dict carrying
    the same fields (``beta_c_rad`` or ``yaw_deg``/``beta_c_deg``, ``focal_px``, ``width_px``,
    ``height_px``, optional ``pitch_c_rad``/``pitch_deg``, ``roll_c_rad``/``roll_deg``,
    ``cx_px``, ``cy_px``, ``k1``, ``k2``)."""
    if isinstance(obj, CameraConfig):
        return obj if name is None or obj.name == name else replace(obj, name=str(name))
    get = (lambda k, d=None: obj.get(k, d)) if isinstance(obj, dict) else (lambda k, d=None: getattr(obj, k, d))

    def angle(rad_keys: Sequence[str], deg_keys: Sequence[str]) -> float:
        for k in rad_keys:
            if get(k) is not None:
                return float(get(k))
        for k in deg_keys:
            if get(k) is not None:
                return math.radians(float(get(k)))
        return 0.0

    return CameraConfig.mounted(
        name=str(name if name is not None else get("name", "cam")),
        beta_c_rad=angle(("beta_c_rad", "yaw_rad"), ("beta_c_deg", "yaw_deg")),
        pitch_c_rad=angle(("pitch_c_rad", "pitch_rad"), ("pitch_c_deg", "pitch_deg")),
        roll_c_rad=angle(("roll_c_rad", "roll_rad"), ("roll_c_deg", "roll_deg")),
        focal_px=float(get("focal_px", 997.3)),
        width_px=int(get("width_px", 1280)),
        height_px=int(get("height_px", 960)),
        cx_px=get("cx_px"),
        cy_px=get("cy_px"),
        k1=float(get("k1", 0.0) or 0.0),
        k2=float(get("k2", 0.0) or 0.0),
    )


@with_make
@dataclass(frozen=True)
class Detection:
    """One detected object in one camera frame.

    ``x_px, y_px`` is the centre of the object's bounding box and ``sx_px, sy_px`` its width
    and height (theory.md's S_x, S_y), pixels relative to the principal point, so that the
    box edges are exactly ``x ± S_x/2``. How the box is measured is set by
    ``DetectorConfig.size_method`` (docs/detector.md): by default the box of the original
    dark pixels (sub-pixel edges), not of the morphologically grown blob.

    ``centroid_x_px, centroid_y_px``: darkness-weighted centroid (relative pixels).
    ``area_px``: number of dark pixels; ``blob_area_px``, ``blob_sx_px``, ``blob_sy_px``:
    area and box of the pipeline's connected component. ``contrast``: background minus
    darkest object pixel, grey levels (positive for a dark object). ``background``: the
    neighbourhood's mean grey level. ``neighbourhood_var``: grey-level variance (grey²) of
    the ring around the object, the false-object filter's statistic. ``track_id``: set by the
    tracker.
    """

    t_s: float
    camera: str
    x_px: float
    y_px: float
    sx_px: float
    sy_px: float
    area_px: int
    contrast: float
    neighbourhood_var: float
    centroid_x_px: float = 0.0
    centroid_y_px: float = 0.0
    background: float = 0.0
    blob_area_px: int = 0
    blob_sx_px: float = 0.0
    blob_sy_px: float = 0.0
    track_id: int | None = None

    @property
    def box_px(self) -> tuple[float, float, float, float]:
        """(x_min, y_min, x_max, y_max) relative pixels."""
        return (self.x_px - self.sx_px / 2, self.y_px - self.sy_px / 2, self.x_px + self.sx_px / 2, self.y_px + self.sy_px / 2)


@with_make
@dataclass(frozen=True)
class FrameDetections:
    """Result of processing one frame: the accepted detections, the candidates the
    false-object filter rejected (for diagnostics and metrics), and the horizon used."""

    t_s: float
    camera: str
    detections: tuple[Detection, ...]
    rejected: tuple[Detection, ...]
    horizon: Any  # detector.horizon.Horizon (kept Any to avoid an import cycle)


class DetectorProtocol(Protocol):
    """What the closed loop needs from a pluggable detector."""

    def detect(self, frame: np.ndarray, t_s: float, camera: CameraMount, euler_rad: np.ndarray) -> FrameDetections: ...
