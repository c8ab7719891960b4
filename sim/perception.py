"""The perception stage: sensor -> tracker -> egomotion compensation -> estimator -> decision.

One :meth:`Perception.step` per camera tick returns a frozen :class:`PerceptionStep`: what
each processed camera saw (:class:`CameraView`), the straight-line truth of that instant and
the decision this frame took, if any. The stage holds its components, each handed its own
settings; :func:`build_perception` is the one place that reads them from a Scenario. The
closed loop (sim/loop.py), ``encsim replay`` and ``encsim import-log`` (sim/offline/) run the
same stage with different sensors (sim/sensors/).
"""

from __future__ import annotations

import logging
import math
import os
import time
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any, Mapping

import numpy as np

from estimator import DecisionRule

from sim.core.camera import SilhouetteProjector, distance_above_visible_horizon_px
from sim.core.frozen import with_make
from sim.records import FrameRecord, finite_or_nan
from sim.sensors.base import SensorFrame, TruthView
from sim.truth import Truth, instantaneous_truth

if TYPE_CHECKING:  # annotations only
    from detector.base import Detection, FrameDetections
    from detector.egomotion import CompensatedMeasurement
    from sim.core.camera import SilhouetteBox
    from sim.core.state import AircraftState

__all__ = ["CameraView", "PerceptionStep", "Perception", "build_perception", "scenario_renderer", "frame_records", "decision_summary", "FirstDetection"]

log = logging.getLogger(__name__)


@with_make
@dataclass(frozen=True)
class CameraView:
    """One processed camera at one camera tick."""

    camera: str
    frame: "FrameDetections"  # every detection the sensor made in this camera
    true_box: "SilhouetteBox"  # the intruder's exact image
    above_horizon_px: float | None  # the true centre's distance above the visible horizon (visible boxes only)
    nearest: "Detection | None"  # the detection nearest the true box (None without a visible box)
    measurement: "Detection | None" = None  # the confirmed track's detection in this camera
    compensated: "CompensatedMeasurement | None" = None  # ... after egomotion compensation
    estimate: Any = None  # the camera's estimator output (estimator.CpaEstimate or a plug-in's), or None
    decision_input: bool = False  # this camera's estimate was the one handed to the decision rule
    contrast: float | None = None  # the intruder's clear-sky Weber contrast (visible boxes only)
    view_elev_deg: float | None = None  # the view elevation onto its wing plane, deg (visible boxes only)

    @property
    def tracked(self) -> bool:
        return self.measurement is not None


@dataclass(frozen=True)
class FirstDetection:
    """The first frame with a confirmed track."""

    t_s: float
    range_m: float
    ttcpa_true_s: float
    camera: str

    def as_dict(self) -> dict:
        return {"t_s": self.t_s, "range_m": self.range_m, "ttcpa_true_s": self.ttcpa_true_s, "camera": self.camera}


@with_make
@dataclass(frozen=True)
class PerceptionStep:
    """The perception stage's output for one camera tick."""

    t_s: float
    truth: Truth
    cameras: tuple[CameraView, ...]
    decision: Any = None  # the decision taken at this frame (estimator.Decision or a plug-in's), else None
    images: Mapping[str, np.ndarray] | None = None  # the frames the sensor detected in, when it has images


def decision_summary(decision, t_s: float, truth: Truth) -> dict:
    """The JSON summary of a decision taken at ``t_s`` with the truth of that instant, and
    the rule that took it (``rule``: the preset label, ``pair``: the threshold pair; None for a
    plug-in's decision that does not say)."""
    from sim.records import finite_or_none as f

    pair = getattr(decision, "pair", None)
    return {
        "rule": getattr(decision, "preset", None),
        "pair": getattr(pair, "label", None) if pair is not None else None,
        "t_s": float(t_s),
        "range_m": truth.range_m,
        "ttcpa_true_s": truth.ttcpa_s,
        "ttcpa_est_s": f(decision.ttcpa_est_s),
        "cpa_h_est": f(decision.cpa_h_est),
        "cpa_v_est": f(decision.cpa_v_est),
        "collision": bool(decision.collision),
        "side": decision.side,
    }


class Perception:
    """Detections -> tracks -> estimates -> decision, per camera tick.

    ``sensor``: a :class:`sim.sensors.base.Sensor`; ``tracker``: detector.Tracker;
    ``estimators``: one per processed camera, ``{camera: object with push(t, x, y, sx, sy) and
    reset()}``; ``decision_rule``: an :class:`estimator.DecisionRule` (fed each chosen estimate
    with its image size, the larger side of the compensated measurement, for the rule's size
    gate) or a plug-in with ``update(estimate) -> decision | None`` (called every tick until it
    decides, with None when there is no estimate);
    ``mounts``: ``{camera: detector.CameraMount}``; ``rig_cameras``: ``{camera: CameraConfig}``;
    ``vertices_body_m``: the intruder's vertices for the true boxes; ``course_rad``: the own
    straight track (compensation, truth); ``span_m``, ``height_m``: the intruder's size R, H;
    ``max_gap_s``: a camera's window restarts after this long without a measurement.
    """

    def __init__(self, sensor, tracker, estimators: Mapping[str, Any], decision_rule, *, mounts, rig_cameras, vertices_body_m,
                 course_rad: float, span_m: float, height_m: float, max_gap_s: float, rng: np.random.Generator,
                 match_gate_rad: float = math.radians(1.0), history_to_estimator: bool = False, appearance=None):
        self.sensor = sensor
        self.kind = sensor.kind
        self.camera_names = list(sensor.cameras)
        self.tracker = tracker
        self.estimators = dict(estimators)
        self.decision_rule = decision_rule
        self.mounts = dict(mounts)
        self.rig_cameras = dict(rig_cameras)
        self.silhouettes = SilhouetteProjector(vertices_body_m, self.rig_cameras)
        #: sim.sensors.appearance.IntruderAppearance (contrast, view angle) or None
        self.appearance = appearance
        self.course_rad = course_rad
        self.span_m, self.height_m = span_m, height_m
        self.k_true = height_m / span_m
        self.max_gap_s = max_gap_s
        self.match_gate_rad = match_gate_rad
        self.rng = rng
        self.timing = {"render": 0.0, "detect": 0.0, "estimate": 0.0}
        self.first_detection: FirstDetection | None = None
        self._last_seen: dict[str, float] = {}
        self.history_to_estimator = history_to_estimator
        # Own attitudes of the last ticks, for compensating a new track's earlier detections.
        self._attitudes: dict[float, tuple] = {}

    def _match(self, detections, d_cb, mount):
        """The detection of another camera in the tracked direction (within the gate)."""
        best, best_ang = None, self.match_gate_rad
        for d in detections:
            ang = math.acos(min(1.0, float(np.dot(mount.ray_cb(d.x_px, d.y_px), d_cb))))
            if ang < best_ang:
                best, best_ang = d, ang
        return best

    def _push_history(self, track, t: float) -> None:
        """A newly confirmed track's earlier associated detections (its tentative frames, each in
        the camera that saw it) into that camera's estimator, oldest first, compensated with the
        own attitude of their tick: the window then fills from the first association instead of
        from the confirmation, which is the same object seen ``confirm_frames - 1`` or more
        frames earlier."""
        if track is None:
            return
        for h in track.history[:-1]:
            euler = self._attitudes.get(float(h.t_s))
            last = self._last_seen.get(h.camera)
            if euler is None or h.t_s >= t or h.camera not in self.estimators or (last is not None and h.t_s <= last):
                continue
            self._feed(h.camera, h, np.asarray(euler), float(h.t_s))

    def _feed(self, camera: str, det, euler_rad, t: float):
        """Compensate one detection with the own attitude of its tick and push it into that
        camera's estimator (the window restarts after a gap of more than ``max_gap_s``).
        Returns (compensated detection, estimate or None)."""
        from detector import compensate

        comp = compensate(det, euler_rad, self.course_rad, self.mounts[camera])
        e = None
        if comp.sx_px > 0 and comp.sy_px > 0:
            last = self._last_seen.get(camera)
            if last is not None and t - last > self.max_gap_s:
                self.estimators[camera].reset()
            self._last_seen[camera] = t
            try:
                e = self.estimators[camera].push(t, comp.x_px, comp.y_px, comp.sx_px, comp.sy_px)
            except ValueError as exc:
                log.debug("estimator skipped a frame: %s", exc)
        return comp, e

    def truth_view(self, own: "AircraftState", intr: "AircraftState") -> TruthView:
        """The true boxes of every processed camera, and the visible ones' height above the horizon."""
        boxes = self.silhouettes.boxes(own, intr, self.camera_names)
        above = {n: distance_above_visible_horizon_px(own, self.rig_cameras[n], b.x_px, b.y_px)
                 for n, b in boxes.items() if b.in_front and b.in_image}
        contrast = elev = None
        if self.appearance is not None and above:
            contrast, elev = self.appearance.covariates(own.pos_ned_m, intr.pos_ned_m, intr.euler_rad)
        return TruthView.make(boxes=boxes, above_horizon_px=above, contrast=contrast, view_elev_deg=elev)

    def step(self, t: float, own: "AircraftState", intr: "AircraftState", decided: bool) -> PerceptionStep:
        """One camera tick at ``t`` (s). ``decided``: a decision was taken before (the rule is
        not asked again)."""
        t_start = time.perf_counter()
        view = self.truth_view(own, intr)
        sensed: SensorFrame = self.sensor.observe(t, own, intr, self.rng, view)
        sensor_s = 0.0
        for k, v in sensed.timing_s.items():
            self.timing[k] = self.timing.get(k, 0.0) + v
            sensor_s += v
        frames = sensed.detections
        t0 = time.perf_counter()
        tracked = self.tracker.update(t, frames, own.euler_rad)
        truth = instantaneous_truth(t, own.pos_ned_m, own.vel_ned_mps, intr.pos_ned_m, intr.vel_ned_mps, self.course_rad, self.span_m, self.height_m)
        det = tracked.confirmed
        est = None
        chosen_camera = None
        per_cam: dict[str, tuple] = {}
        if self.history_to_estimator:
            self._attitudes[float(t)] = tuple(own.euler_rad)
            if len(self._attitudes) > 64:
                for k in sorted(self._attitudes)[:-32]:
                    del self._attitudes[k]
            if det is not None and tracked.newly_confirmed:
                self._push_history(self.tracker.track(tracked.track_id), t)
        if det is not None:
            if self.first_detection is None:
                self.first_detection = FirstDetection(float(t), truth.range_m, truth.ttcpa_s, det.camera)
            # The confirmed track's direction, found in every camera that sees it: near the
            # cameras' common edge (head-on, straight ahead) both do, and each camera's window
            # keeps going instead of restarting at every hand-over.
            d_cb = self.mounts[det.camera].ray_cb(det.x_px, det.y_px)
            for n in self.camera_names:
                match = det if n == det.camera else self._match(frames[n].detections, d_cb, self.mounts[n])
                if match is None:
                    continue
                comp, e = self._feed(n, match, own.euler_rad, t)
                per_cam[n] = (match, comp, e)
            # The decision uses the primary camera's estimate, or the other camera's when the
            # primary's window is not full yet.
            primary = per_cam.get(det.camera, (None, None, None))
            if primary[2] is not None:
                chosen_camera = det.camera
            else:
                chosen_camera = next((n for n, v in per_cam.items() if v[2] is not None), None)
            if chosen_camera is not None:
                est = per_cam[chosen_camera][2]
        new_decision = None
        if not decided:
            if not isinstance(self.decision_rule, DecisionRule):
                new_decision = self.decision_rule.update(est)  # a [plugins] decision: update(est), every tick
            elif est is not None:
                # The rule's size gate ([decision] min_size_px) reads the image behind the
                # estimate: the larger side of the compensated measurement.
                comp = per_cam[chosen_camera][1]
                new_decision = self.decision_rule.update(est, size_px=max(comp.sx_px, comp.sy_px))
        self.timing["estimate"] += time.perf_counter() - t0
        # Everything but the sensor's own stages counts as estimation (truth boxes included).
        self.timing["estimate"] += max(0.0, (t0 - t_start) - sensor_s)
        views = []
        for n in self.camera_names:
            fd = frames[n]
            box = view.boxes[n]
            m, comp, e = per_cam.get(n, (None, None, None))
            views.append(CameraView.make(
                camera=n, frame=fd, true_box=box, above_horizon_px=view.above_horizon_px.get(n),
                nearest=_nearest_detection(fd.detections, box), measurement=m, compensated=comp, estimate=e,
                decision_input=(n == chosen_camera and not decided),
                contrast=view.contrast if box.in_front and box.in_image else None,
                view_elev_deg=view.view_elev_deg if box.in_front and box.in_image else None,
            ))
        return PerceptionStep.make(t_s=float(t), truth=truth, cameras=tuple(views), decision=new_decision, images=sensed.images)


def _nearest_detection(detections, box):
    """The detection whose centre is nearest the true box's centre (None without a visible box)."""
    if not detections or not (box.in_front and box.in_image):
        return None
    return min(detections, key=lambda d: (d.x_px - box.x_px) ** 2 + (d.y_px - box.y_px) ** 2)


def scenario_renderer(scenario, cache):
    """The renderer of ``cache`` (a :class:`sim.sensors.rendered.RendererCache`) set up for the
    scenario's camera rig, scene, sensor effects, ``[render]`` settings and intruder, its
    cameras' auto exposure converged again and its sky keys dropped (a new encounter must not
    inherit the last one's)."""
    renderer = cache.get_renderer(scenario.camera, scenario.scene, scenario.sensor_effects, scenario.intruder.aircraft, scenario.render)
    renderer.chain.reset()
    return renderer


def build_perception(scenario, kind: str, streams: Mapping[str, np.random.SeedSequence], course_rad: float, *, context=None) -> Perception:
    """The scenario's perception stage with a sensor of ``kind``: "rendered" (needs
    ``context``, a :class:`sim.sensors.rendered.RendererCache`), "analytic", "replay"
    (:class:`sim.sensors.recorded.RecordedFramesSensor`) or "log"
    (:class:`sim.sensors.recorded.LoggedDetectionsSensor`). The one place that reads the
    perception settings from a Scenario; plug-ins named in ``[plugins]`` replace the built-in
    detector, estimator and decision rule."""
    from detector import Tracker, mount_from

    from sim.core.airframe_geometry import airframe_dimensions
    from sim.core.camera import silhouette_vertices
    from sim.plugins import make_plugin

    from sim.sensors.appearance import IntruderAppearance

    rig = scenario.camera
    sensor_cfg = scenario.sensor
    appearance = IntruderAppearance(scenario.scene, scenario.intruder.aircraft)
    camera_names = tuple(c for c in rig.cameras if c in sensor_cfg.cameras)
    mounts = {n: mount_from(rig.cameras[n], n) for n in camera_names}
    plugins = scenario.plugins
    span_m, height_m = airframe_dimensions(scenario.intruder.aircraft)
    # The intruder's vertices for the true boxes (and the analytic sensor): read from its
    # geometry file without building the render mesh (trimesh's import is most of a
    # process's first encounter); the same projected boxes as the mesh's vertices.
    vertices = silhouette_vertices(scenario.intruder.aircraft)
    if kind in ("rendered", "replay"):
        if plugins.detector:
            detector = make_plugin(scenario, "detector")
        else:
            from detector import Detector

            det_cfg = scenario.detector
            cv_threads = os.environ.get("ENCSIM_CV_THREADS", "").strip()
            if cv_threads.isdigit():
                # A campaign worker beside others: one OpenCV thread (sim/sensors/render/env.py).
                det_cfg = replace(det_cfg, num_threads=int(cv_threads))
            detector = Detector(det_cfg)
        if kind == "rendered":
            from sim.sensors.rendered import RenderedSensor

            renderer = scenario_renderer(scenario, context)
            sensor = RenderedSensor(renderer, detector, mounts, camera_names)
        else:
            from sim.sensors.recorded import RecordedFramesSensor

            sensor = RecordedFramesSensor(detector, mounts, camera_names)
    elif kind == "log":
        from sim.sensors.recorded import LoggedDetectionsSensor

        sensor = LoggedDetectionsSensor(camera_names)
    elif kind == "analytic":
        from sim.sensors.analytic import AnalyticSensor

        model = scenario.analytic_sensor.resolved(scenario.source, size_method=scenario.detector.size_method)
        sensor = AnalyticSensor(rig, vertices, model, cameras=camera_names, appearance=appearance)
    else:
        raise ValueError(f"sensor: unknown kind {kind!r}")
    tracker = Tracker(scenario.tracker, mounts)
    if plugins.estimator:
        estimators = {n: make_plugin(scenario, "estimator", m.beta_c_rad, m.focal_px) for n, m in mounts.items()}
    else:
        from estimator import MeasuredSizeEstimator

        est_cfg, sr_cfg = scenario.estimator, scenario.size_ratio
        estimators = {n: MeasuredSizeEstimator(m.beta_c_rad, m.focal_px, est_cfg, sr_cfg) for n, m in mounts.items()}
    if plugins.decision:
        rule = make_plugin(scenario, "decision")
    else:
        rule = DecisionRule.from_config(scenario.decision)
    return Perception(
        sensor, tracker, estimators, rule, mounts=mounts, rig_cameras={n: rig.cameras[n] for n in camera_names},
        vertices_body_m=vertices, course_rad=course_rad, span_m=span_m, height_m=height_m,
        # A camera's window restarts after this long without a measurement (3 frames).
        max_gap_s=3.5 / scenario.rates.camera_hz, history_to_estimator=scenario.tracker.history_to_estimator,
        rng=np.random.default_rng(streams["sensor"]),
        appearance=appearance,
    )


def frame_records(step: PerceptionStep, *, k_true: float, decided: bool, avoid_phase: str, own: "AircraftState", bank_cmd_rad: float) -> list:
    """The per-frame log rows (:class:`sim.records.FrameRecord`) of one perception step, one
    per processed camera. ``decided``: a decision was in effect before this frame."""
    _f = finite_or_nan
    truth = step.truth
    state = "decided" if (decided or step.decision is not None) else "pending"
    phi, theta, psi = np.asarray(own.euler_rad, dtype=float).tolist()  # = own.phi_rad, .theta_rad, .psi_rad
    # The fields every camera's row shares, once per step.
    common = dict(
        t_s=step.t_s, ttcpa_true_s=truth.ttcpa_s, cpa_h_true=truth.cpa_h, cpa_v_true=truth.cpa_v, cpa_v_h_true=truth.cpa_v_h,
        beta_cpa_true_rad=truth.beta_cpa_rad, k_true=k_true, range_m=truth.range_m, decision_state=state, avoid_phase=avoid_phase,
        own_phi_rad=phi, own_theta_rad=theta, own_psi_rad=psi, bank_cmd_rad=_f(bank_cmd_rad),
    )
    out = []
    for v in step.cameras:
        fd, box, near = v.frame, v.true_box, v.nearest
        row = dict(
            common, camera=v.camera, detected=bool(fd.detections), n_detections=len(fd.detections), tracked=v.tracked,
            true_visible=bool(box.in_front and box.in_image), true_x_px=_f(box.x_px), true_y_px=_f(box.y_px),
            true_sx_px=_f(box.sx_px), true_sy_px=_f(box.sy_px), decision_input=v.decision_input,
        )
        if v.above_horizon_px is not None:
            row["true_above_horizon_px"] = _f(v.above_horizon_px)
        if v.contrast is not None:
            row["true_contrast"] = _f(v.contrast)
        if v.view_elev_deg is not None:
            row["true_view_elev_deg"] = _f(v.view_elev_deg)
        if near is not None:
            row.update(det_x_px=near.x_px, det_y_px=near.y_px, det_sx_px=near.sx_px, det_sy_px=near.sy_px, det_contrast=near.contrast)
        others = [d for d in fd.detections if d is not near]
        if others:
            big = max(others, key=lambda d: d.sx_px * d.sy_px)
            row.update(other_det_x_px=big.x_px, other_det_y_px=big.y_px, other_det_sx_px=big.sx_px, other_det_sy_px=big.sy_px)
        if v.measurement is not None:
            m, comp, e = v.measurement, v.compensated, v.estimate
            row.update(meas_x_px=m.x_px, meas_y_px=m.y_px, meas_sx_px=m.sx_px, meas_sy_px=m.sy_px)
            row.update(comp_x_px=comp.x_px, comp_y_px=comp.y_px, comp_sx_px=comp.sx_px, comp_sy_px=comp.sy_px)
            if e is not None:
                row.update(
                    ttcpa_est_s=_f(e.ttcpa_s), cpa_h_est=_f(e.cpa_h), cpa_v_est=_f(e.cpa_v), cpa_v_h_est=_f(e.cpa_v_h),
                    beta_cpa_est_rad=_f(e.beta_cpa_rad), k_est=_f(getattr(e, "k", float("nan"))), crossing=bool(e.crossing),
                )
        out.append(FrameRecord.from_dict(row))
    return out
