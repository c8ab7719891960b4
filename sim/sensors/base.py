"""The sensor contract: what every sensor gives the perception stage each camera tick.

A sensor turns the two aircraft states at a capture instant into detections per camera
(:class:`SensorFrame`), optionally with the images it detected them in. Implementations:

- ``rendered`` (:class:`sim.sensors.rendered.RenderedSensor`): pyrender frames through the
  detector (sim/sensors/render/ -> detector/);
- ``analytic`` (:class:`sim.sensors.analytic.AnalyticSensor`): the exact projection of the
  intruder with a detection-probability and noise model, calibrated against the rendered path;
- recorded frames and logged detections (:mod:`sim.sensors.recorded`): what was recorded or
  flown elsewhere, through the same perception (``encsim replay``, ``encsim import-log``);
- ``none``: fly only (no sensor, no perception).

Every sensor is handed its settings and its random generator; none looks into a Scenario.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Mapping, Protocol, runtime_checkable

from sim.core.config import spec
from sim.core.frozen import with_make

if TYPE_CHECKING:  # annotations only
    import numpy as np

    from detector.base import FrameDetections
    from sim.core.camera import SilhouetteBox
    from sim.core.state import AircraftState

__all__ = ["SensorConfig", "SensorFrame", "TruthView", "Sensor", "SENSOR_KINDS"]

#: The sensor kinds a scenario or the CLI may choose.
SENSOR_KINDS = ("rendered", "analytic", "none")


@dataclass(frozen=True)
class SensorConfig:
    """``[sensor]`` section."""

    kind: str = spec("rendered", choices=SENSOR_KINDS)
    latency_s: float = spec(0.0, ge=0.0, le=2.0, doc="processing latency from capture to the decision's effect")
    jitter_ticks: int = spec(0, ge=0, le=8, doc="each frame's capture is shifted by a random whole number of FDM ticks in [-j, j]")
    cameras: tuple[str, ...] = spec(("left", "right"), doc="cameras that are processed")


@with_make
@dataclass(frozen=True)
class TruthView:
    """The intruder's exact image in each processed camera at the capture instant: its
    silhouette box, and the box centre's distance above the visible horizon (pixels, only for
    boxes in front of the camera and inside the image). Computed once per frame by the
    perception stage for the log; a sensor that models the detector (analytic) may use it."""

    boxes: Mapping[str, "SilhouetteBox"]
    above_horizon_px: Mapping[str, float]
    #: The intruder's clear-sky Weber contrast and the view elevation onto its wing plane (deg)
    #: (sim/sensors/appearance.py); None when not computed (no scene given).
    contrast: float | None = None
    view_elev_deg: float | None = None


@with_make
@dataclass(frozen=True)
class SensorFrame:
    """One capture instant: ``detections`` ``{camera: FrameDetections}`` for every processed
    camera (in rig order), and the images they came from (``{camera: uint8 (H, W)}``) when the
    sensor has images, else None."""

    t_s: float
    detections: Mapping[str, "FrameDetections"]
    images: Mapping[str, "np.ndarray"] | None = None
    timing_s: Mapping[str, float] = field(default_factory=dict)


@runtime_checkable
class Sensor(Protocol):
    """``observe(t_s, own, intruder, rng, truth) -> SensorFrame``; ``kind`` names it
    ("rendered", "analytic", "replay", "log"), ``cameras`` the processed cameras in order.
    ``rng`` is the encounter's sensor stream; a sensor draws the same numbers whatever it sees,
    so one seed reproduces a run exactly. ``timing_s`` of the returned frame holds the seconds
    spent per sub-stage ("render", "detect")."""

    kind: str
    cameras: tuple[str, ...]

    def observe(self, t_s: float, own: "AircraftState", intruder: "AircraftState", rng: "np.random.Generator", truth: TruthView) -> SensorFrame: ...
