"""Per-frame (streaming) estimator: a sliding window over one camera's detections."""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from .core import CpaEstimate, EstimatorConfig, check_camera_args, estimate_window

__all__ = ["StreamingEstimator"]


class StreamingEstimator:
    """Sliding-window estimator for one camera (yaw ``beta_c_rad``, focal length ``f_px``).

    ``push(t_s, x_px, y_px, sx_px, sy_px)`` adds one frame (``sy_px`` is the *extended*
    vertical size S_y'; see :class:`estimator.sizeratio.MeasuredSizeEstimator` for measured
    S_y) and returns a :class:`CpaEstimate` over the last ``config.window_frames`` frames
    once the window is full, None before. A frame without a detection is simply not pushed;
    ``reset()`` empties the window (e.g. when the track is lost). ``size_ratio`` (k = H/R),
    when given, fills ``cpa_v_h``.
    """

    def __init__(
        self,
        beta_c_rad: float,
        f_px: float,
        config: EstimatorConfig | None = None,
        size_ratio: float | None = None,
    ):
        self.config = config if config is not None else EstimatorConfig()
        self.config.validate()
        check_camera_args(beta_c_rad, f_px, size_ratio)
        self.beta_c_rad = float(beta_c_rad)
        self.f_px = float(f_px)
        self.size_ratio = size_ratio
        self._frames: deque[tuple[float, float, float, float, float]] = deque(maxlen=self.config.window_frames)

    def __len__(self) -> int:
        """Frames currently in the window."""
        return len(self._frames)

    def reset(self) -> None:
        """Forget all frames."""
        self._frames.clear()

    def push(self, t_s: float, x_px: float, y_px: float, sx_px: float, sy_px: float) -> CpaEstimate | None:
        """Add one frame; the estimate over the window once it is full, else None.

        Raises ValueError for non-finite values, non-positive sizes or a time not after the
        previous frame's (the window is left unchanged).
        """
        frame = (float(t_s), float(x_px), float(y_px), float(sx_px), float(sy_px))
        if not all(math.isfinite(v) for v in frame):
            raise ValueError(f"push: non-finite value in frame {frame}")
        if frame[3] <= 0 or frame[4] <= 0:
            raise ValueError(f"push: sizes must be > 0, got sx_px={frame[3]}, sy_px={frame[4]}")
        if self._frames and frame[0] <= self._frames[-1][0]:
            raise ValueError(f"t_s: {frame[0]} is not after the previous frame's {self._frames[-1][0]}")
        self._frames.append(frame)
        if len(self._frames) < self.config.window_frames:
            return None
        arr = np.array(self._frames)
        # Every frame was checked on push: the window needs no second check.
        return estimate_window(arr[:, 0], arr[:, 1], arr[:, 2], arr[:, 3], arr[:, 4], self.beta_c_rad, self.f_px, self.config, self.size_ratio)
