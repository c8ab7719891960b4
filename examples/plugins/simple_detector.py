"""Example ``[plugins] detector``: the largest dark blob against a median-filtered sky.

A deliberately different, small detector (docs/plugins.md): instead of the flight-test
morphology (erosion, Gaussian, adaptive threshold, false-object filter; docs/detector.md)
it estimates the sky background with a heavy median filter, where an object narrower than
about half the kernel disappears, and thresholds the difference globally:

1. the predicted horizon (detector.horizon.predict_horizon, from the attitude and the
   mounting) moved up by ``horizon_margin_px``; only the sky above it is searched;
2. background = ``cv2.medianBlur`` with a ``blur_px`` kernel, computed on the frame
   shrunk by ``downscale`` (the median is the cost; the sky is smooth) and scaled back;
3. foreground = pixels at least ``threshold`` grey levels darker than the background;
4. the largest 8-connected component with at least ``min_area_px`` pixels is the one
   detection; its box (pixel edges) gives the centre and the size.

Use it with ``detector = "simple_detector.py:make_detector"`` in ``[plugins]`` (a path
relative to the scenario file) and the rendered sensor. No state is kept between frames,
so the result depends only on the frame, the camera and the attitude (deterministic).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from detector.base import CameraMount, Detection, FrameDetections
from detector.horizon import predict_horizon

__all__ = ["MedianDifferenceConfig", "MedianDifferenceDetector", "make_detector"]


@dataclass(frozen=True)
class MedianDifferenceConfig:
    """Parameters (pixels of the full-size frame; grey levels of the uint8 frame)."""

    blur_px: int = 61  # background median kernel; objects up to ~blur_px / 2 wide are found whole
    downscale: int = 4  # the background is computed on a frame this many times smaller
    threshold: int = 16  # foreground: at least this much darker than the background
    horizon_margin_px: float = 12.0  # the band above the predicted horizon that is not searched
    min_area_px: int = 2  # smaller components are noise

    def __post_init__(self) -> None:
        if self.downscale < 1 or self.blur_px < 3:
            raise ValueError("blur_px: must be >= 3 and downscale >= 1")
        if self.threshold < 1 or self.min_area_px < 1:
            raise ValueError("threshold and min_area_px must be >= 1")


class MedianDifferenceDetector:
    """``detect(frame, t_s, camera, euler_rad) -> FrameDetections`` (the DetectorPlugin interface)."""

    def __init__(self, config: MedianDifferenceConfig | None = None):
        self.config = config or MedianDifferenceConfig()

    def detect(self, frame: np.ndarray, t_s: float, camera: CameraMount, euler_rad) -> FrameDetections:
        cfg = self.config
        horizon = predict_horizon(euler_rad, camera)
        height, width = frame.shape
        sky = horizon.sky_polygon(width, height, cfg.horizon_margin_px)
        none = FrameDetections(t_s=t_s, camera=camera.name, detections=(), rejected=(), horizon=horizon)
        if len(sky) == 0:
            return none
        # Work on the bounding rows/columns of the sky only.
        u0, v0 = max(0, math.floor(sky[:, 0].min() + 0.5)), max(0, math.floor(sky[:, 1].min() + 0.5))
        u1, v1 = min(width, math.ceil(sky[:, 0].max() + 0.5)), min(height, math.ceil(sky[:, 1].max() + 0.5))
        if u1 - u0 < 3 or v1 - v0 < 3:
            return none
        crop = np.ascontiguousarray(frame[v0:v1, u0:u1])
        background = self._background(crop)
        diff = cv2.subtract(background, crop)  # saturating: dark on bright sky is positive
        mask = (diff >= cfg.threshold).astype(np.uint8)
        sky_mask = np.zeros_like(mask)
        cv2.fillPoly(sky_mask, [np.round(sky - (u0, v0)).astype(np.int32)], 1)
        mask &= sky_mask
        n, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
        if n <= 1:
            return none
        areas = stats[1:, cv2.CC_STAT_AREA]
        best = 1 + int(np.argmax(areas))
        if stats[best, cv2.CC_STAT_AREA] < cfg.min_area_px:
            return none
        x, y, w, h, area = (int(v) for v in stats[best])
        cx, cy = camera.principal_point_px
        # Pixel centres are at integer indices; the component's box spans [x - 0.5, x + w - 0.5].
        u_c, v_c = u0 + x + (w - 1) / 2.0, v0 + y + (h - 1) / 2.0
        obj = labels[y : y + h, x : x + w] == best
        window = crop[y : y + h, x : x + w].astype(float)
        bg = float(np.mean(background[y : y + h, x : x + w][obj]))
        ys, xs = np.nonzero(obj)
        weights = np.maximum(bg - window[obj], 0.0) + 1e-9
        det = Detection(
            t_s=t_s,
            camera=camera.name,
            x_px=u_c - cx,
            y_px=v_c - cy,
            sx_px=float(w),
            sy_px=float(h),
            area_px=int(area),
            contrast=float(bg - window[obj].min()),
            neighbourhood_var=float(self._ring_var(crop, x, y, w, h)),
            centroid_x_px=float(u0 + x + np.average(xs, weights=weights) - cx),
            centroid_y_px=float(v0 + y + np.average(ys, weights=weights) - cy),
            background=bg,
            blob_area_px=int(area),
            blob_sx_px=float(w),
            blob_sy_px=float(h),
        )
        return FrameDetections(t_s=t_s, camera=camera.name, detections=(det,), rejected=(), horizon=horizon)

    def _background(self, crop: np.ndarray) -> np.ndarray:
        cfg = self.config
        k = max(3, (cfg.blur_px // cfg.downscale) | 1)  # odd kernel on the small frame
        if cfg.downscale == 1:
            return cv2.medianBlur(crop, k)
        small = cv2.resize(crop, (max(1, crop.shape[1] // cfg.downscale), max(1, crop.shape[0] // cfg.downscale)), interpolation=cv2.INTER_AREA)
        return cv2.resize(cv2.medianBlur(small, k), (crop.shape[1], crop.shape[0]), interpolation=cv2.INTER_LINEAR)

    @staticmethod
    def _ring_var(crop: np.ndarray, x: int, y: int, w: int, h: int, gap: int = 3, width: int = 4) -> float:
        """Grey-level variance of a ring around the box (the detector's clutter statistic)."""
        H, W = crop.shape
        a0, b0 = max(0, y - gap - width), max(0, x - gap - width)
        a1, b1 = min(H, y + h + gap + width), min(W, x + w + gap + width)
        outer = crop[a0:a1, b0:b1].astype(float)
        keep = np.ones(outer.shape, bool)
        keep[max(0, y - gap) - a0 : min(H, y + h + gap) - a0, max(0, x - gap) - b0 : min(W, x + w + gap) - b0] = False
        vals = outer[keep]
        return float(vals.var()) if vals.size else 0.0


def make_detector(scenario) -> MedianDifferenceDetector:
    """The factory named in ``[plugins] detector``: ``factory(scenario) -> DetectorPlugin``.

    The scenario is available for settings derived from it; this example uses its defaults
    (a different parameter set is another factory, e.g. ``functools.partial``).
    """
    return MedianDifferenceDetector(MedianDifferenceConfig())
