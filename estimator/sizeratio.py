"""The size ratio k = H/R and the extended vertical size S_y' = S_y / k (docs/theory.md).

The intruder's vertical image is an ellipse of height H << R; the method extends it to a
disc of diameter R: ``S_y' = S_y / k``. k is either known (configured) or estimated as the
running time average of ``S_y / S_x`` since the last reset (the paper's choice; it notes
that this overestimates k in practice).

Off the optical axis the plain ratio is biased even for ideal images: a horizontal view
angle theta stretches S_x by about 1/cos(theta) but not S_y, so ``S_y / S_x ≈ k cos(theta)``
(-13 % at 30 deg). ``SizeRatioConfig(modified_sizes=True)`` averages the ratio of the
cosine-corrected sizes ``S_y (cos a1 + cos a2) / (S_x (cos b1 + cos b2))`` of theory.md
instead, which removes that first-order bias (the edge angles come from the measured sizes).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from .core import CpaEstimate, EstimatorConfig, check_camera_args, estimate_window, modified_image_parameters

__all__ = ["SizeRatioConfig", "SizeRatioEstimator", "MeasuredSizeEstimator", "extend_vertical_size"]


def extend_vertical_size(sy_px, k):
    """Extended vertical size ``S_y' = S_y / k`` (px) from a measured ``S_y`` (px) and k = H/R."""
    return np.asarray(sy_px, dtype=float) / np.asarray(k, dtype=float)


@dataclass(frozen=True)
class SizeRatioConfig:
    """How k = H/R is obtained.

    ``known_k``: a configured size ratio (e.g. 0.26 for the Ultra Stick 25e); None means
    estimate it as the running average of ``S_y / S_x``. ``min_frames``: frames averaged
    before an estimated k is used (k is NaN before). ``modified_sizes``: average the ratio
    of the cosine-corrected sizes instead of the plain one (module docstring; False is the
    paper's estimator).
    """

    known_k: float | None = field(default=None, metadata={"gt": 0, "doc": "known H/R; None: estimate"})
    min_frames: int = field(default=1, metadata={"ge": 1, "doc": "frames before an estimated k is used"})
    modified_sizes: bool = field(default=False, metadata={"doc": "average the cosine-corrected size ratio"})

    def validate(self) -> None:
        """Raise ``ValueError('field: reason')`` for the first invalid field."""
        if self.known_k is not None:
            if isinstance(self.known_k, bool) or not isinstance(self.known_k, (int, float)) or not math.isfinite(self.known_k):
                raise ValueError(f"known_k: must be a finite number or None, got {self.known_k!r}")
            if not self.known_k > 0:
                raise ValueError(f"known_k: must be > 0, got {self.known_k}")
        if isinstance(self.min_frames, bool) or not isinstance(self.min_frames, int) or self.min_frames < 1:
            raise ValueError(f"min_frames: must be an integer >= 1, got {self.min_frames!r}")
        if not isinstance(self.modified_sizes, bool):
            raise ValueError(f"modified_sizes: must be true or false, got {self.modified_sizes!r}")


class SizeRatioEstimator:
    """Running estimate of k: the known value, or the time average of ``S_y / S_x``.

    The average is the arithmetic mean over the frames since :meth:`reset`, i.e. the time
    average at a constant frame rate (the camera clock is regular, theory.md).
    """

    def __init__(self, config: SizeRatioConfig | None = None, f_px: float | None = None):
        self.config = config if config is not None else SizeRatioConfig()
        self.config.validate()
        if self.config.modified_sizes and not (f_px is not None and math.isfinite(f_px) and f_px > 0):
            raise ValueError(f"f_px: modified_sizes needs a finite focal length > 0, got {f_px!r}")
        self.f_px = f_px
        self._sum = 0.0
        self._count = 0

    def reset(self) -> None:
        """Forget the averaged frames."""
        self._sum = 0.0
        self._count = 0

    @property
    def frames(self) -> int:
        """Frames averaged so far."""
        return self._count

    @property
    def k(self) -> float:
        """Current k = H/R (NaN while fewer than ``min_frames`` frames are averaged)."""
        if self.config.known_k is not None:
            return float(self.config.known_k)
        if self._count < self.config.min_frames:
            return math.nan
        return self._sum / self._count

    def update(self, sx_px: float, sy_px: float, x_px: float = 0.0, y_px: float = 0.0) -> float:
        """Add one frame's measured sizes (px, > 0) and centroid (px, used only with
        ``modified_sizes``); returns the updated k."""
        if not (math.isfinite(sx_px) and math.isfinite(sy_px) and sx_px > 0 and sy_px > 0):
            raise ValueError(f"update: sizes must be finite and > 0, got sx_px={sx_px}, sy_px={sy_px}")
        ratio = sy_px / sx_px
        if self.config.modified_sizes:
            m = modified_image_parameters(x_px, y_px, sx_px, sy_px, self.f_px)
            ratio = float(m.sy_bar_px / m.sx_bar_px)
        self._sum += ratio
        self._count += 1
        return self.k


class MeasuredSizeEstimator:
    """Streaming estimator fed with the *measured* vertical size S_y.

    Keeps the window's measured S_y and, at each estimate, extends the whole window with the
    current k (so a running k that changes applies consistently to every frame of the
    window); ``cpa_v_h`` uses the same k. Otherwise as
    :class:`estimator.streaming.StreamingEstimator`.
    """

    def __init__(
        self,
        beta_c_rad: float,
        f_px: float,
        config: EstimatorConfig | None = None,
        size_ratio_config: SizeRatioConfig | None = None,
    ):
        self.config = config if config is not None else EstimatorConfig()
        self.config.validate()
        check_camera_args(beta_c_rad, f_px)
        self.beta_c_rad = float(beta_c_rad)
        self.f_px = float(f_px)
        self.size_ratio = SizeRatioEstimator(size_ratio_config, f_px)
        self._frames: deque[tuple[float, float, float, float, float]] = deque(maxlen=self.config.window_frames)

    def reset(self) -> None:
        """Forget the window and the k average."""
        self._frames.clear()
        self.size_ratio.reset()

    def push(self, t_s: float, x_px: float, y_px: float, sx_px: float, sy_measured_px: float) -> CpaEstimate | None:
        """Add one frame with the measured S_y; the estimate once the window is full and k is known."""
        frame = (float(t_s), float(x_px), float(y_px), float(sx_px), float(sy_measured_px))
        if not all(math.isfinite(v) for v in frame):
            raise ValueError(f"push: non-finite value in frame {frame}")
        if self._frames and frame[0] <= self._frames[-1][0]:
            raise ValueError(f"t_s: {frame[0]} is not after the previous frame's {self._frames[-1][0]}")
        k = self.size_ratio.update(frame[3], frame[4], frame[1], frame[2])
        self._frames.append(frame)
        if len(self._frames) < self.config.window_frames or not math.isfinite(k):
            return None
        arr = np.array(self._frames)
        sy_ext = extend_vertical_size(arr[:, 4], k)
        # The frames were checked on push; the extended sizes get estimate()'s checks here.
        if not np.isfinite(sy_ext).all():
            raise ValueError("sy_px: contains non-finite values")
        if not (sy_ext > 0).all():
            raise ValueError("sy_px: sizes must be > 0")
        return estimate_window(arr[:, 0], arr[:, 1], arr[:, 2], arr[:, 3], sy_ext, self.beta_c_rad, self.f_px, self.config, k)
