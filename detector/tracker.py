"""Tracking detections across frames and across the two cameras.

Each track keeps the intruder's line-of-sight direction, in NED when the own attitude is
given (so the own rotation does not move the prediction) or else in camera-style body axes.
A prediction (constant angular velocity over the last two directions) is projected into
every camera, so the same gate associates a detection in the track's camera or, when the
intruder crosses from one field of view to the other, in the other camera: the track then
moves there keeping its id and history (hand-over). In the overlap of the two fields of view
the detection in the track's current camera is preferred and the duplicate in the other is
absorbed rather than starting a second track.

A track is confirmed after ``confirm_frames`` consecutive associated frames and lost after
``max_misses`` consecutive missed frames. The first confirmation is the detection event:
its time and the truth at that time give the detection time and distance.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

from sim.core.frames import rot_cb_from_ned
from sim.core.frozen import with_make

from .base import CameraMount, Detection, FrameDetections, mount_from
from .config import TrackerConfig

__all__ = ["Track", "Tracker", "TrackerFrame"]

log = logging.getLogger(__name__)


@dataclass
class Track:
    """One track: its id, current camera, associated detections (``history``) and the
    line-of-sight unit vectors (tracking frame) with their times."""

    track_id: int
    camera: str
    history: list[Detection] = field(default_factory=list)
    dirs: list[tuple[float, np.ndarray]] = field(default_factory=list)
    consecutive_hits: int = 0
    misses: int = 0
    confirmed: bool = False
    confirmed_t_s: float | None = None
    confirmed_detection: Detection | None = None
    cameras_seen: list[str] = field(default_factory=list)

    @property
    def last(self) -> Detection:
        return self.history[-1]

    def predict_dir(self, t_s: float, use_velocity: bool) -> np.ndarray:
        """Predicted line-of-sight unit vector at ``t_s``."""
        t2, d2 = self.dirs[-1]
        if use_velocity and len(self.dirs) >= 2:
            t1, d1 = self.dirs[-2]
            if t2 > t1:
                d = d2 + (d2 - d1) * (t_s - t2) / (t2 - t1)
                return d / np.linalg.norm(d)
        return d2


def _flatten(detections) -> list[Detection]:
    # dict first: isinstance against typing.Mapping goes through the ABC machinery (~1.5 us a frame).
    items = detections.values() if isinstance(detections, dict) or isinstance(detections, Mapping) else detections
    out: list[Detection] = []
    for it in items:
        if isinstance(it, FrameDetections):
            out.extend(it.detections)
        else:
            out.append(it)
    return out


@with_make
@dataclass(frozen=True)
class TrackerFrame:
    """Tracker output for one frame: the primary confirmed track's detection in this frame
    (None when there is no confirmed track or it was missed), its id, whether it became
    confirmed in this frame, and the ids of all confirmed tracks."""

    t_s: float
    detection: Detection | None
    track_id: int | None
    newly_confirmed: bool
    confirmed_ids: tuple[int, ...] = ()

    @property
    def confirmed(self) -> Detection | None:
        """The confirmed track's detection in this frame (same as ``detection``)."""
        return self.detection


class Tracker:
    """Multi-frame, two-camera track management (see the module docstring).

    ``config``: a :class:`TrackerConfig`; ``cameras``: the mounts by camera name
    (CameraMount or anything :func:`mount_from` accepts), or a sequence of CameraMounts.
    Stateful by design: one instance per encounter.
    """

    def __init__(self, config: TrackerConfig, cameras: Mapping[str, CameraMount] | Sequence[CameraMount]):
        if not isinstance(config, TrackerConfig):
            raise TypeError(f"config: expected a TrackerConfig, got {type(config).__name__} (signature: Tracker(config, cameras))")
        if isinstance(cameras, Mapping):
            self.cameras = {name: mount_from(m, name) for name, m in cameras.items()}
        else:
            self.cameras = {m.name: m for m in (mount_from(c) for c in cameras)}
        self.config = config
        self.tracks: list[Track] = []
        self.lost: list[Track] = []
        self._next_id = 1
        self.first_confirmation: tuple[float, int, Detection] | None = None

    def _frame_rot(self, euler_rad) -> np.ndarray | None:
        """R_frame_cb: camera-style body -> tracking frame (NED), or None for body tracking."""
        if euler_rad is None or not self.config.world_frame:
            return None
        return rot_cb_from_ned(*(float(v) for v in euler_rad)).T

    def _direction(self, det: Detection, rot: np.ndarray | None) -> np.ndarray:
        d = self.cameras[det.camera].ray_cb(det.x_px, det.y_px)
        return d if rot is None else rot @ d

    def _project(self, d: np.ndarray, camera: str, rot: np.ndarray | None) -> tuple[float, float] | None:
        d_cb = d if rot is None else rot.T @ d
        return self.cameras[camera].project_cb(d_cb)

    def update(self, t_s: float, detections, euler_rad=None) -> TrackerFrame:
        """Associate one capture instant's detections with the tracks.

        ``detections``: every camera's detections at ``t_s``, as ``{camera: FrameDetections}``,
        a sequence of FrameDetections or a flat sequence of Detections. ``euler_rad``: own
        (phi, theta, psi) radians at ``t_s``, or None (then directions are tracked in body
        axes)."""
        cfg = self.config
        dets = [d for d in _flatten(detections) if d.camera in self.cameras]
        # The frame rotation is needed only to turn detections into directions (most frames
        # of an encounter have none).
        rot = self._frame_rot(euler_rad) if dets else None
        dirs = [self._direction(d, rot) for d in dets]
        pairs = []
        gated: dict[int, list[int]] = {}
        for ti, tr in enumerate(self.tracks):
            pred = tr.predict_dir(t_s, cfg.use_velocity)
            size = max(tr.last.sx_px, tr.last.sy_px)
            proj: dict[str, tuple[float, float] | None] = {}
            for di, det in enumerate(dets):
                other = det.camera != tr.camera
                if other and not cfg.handover:
                    continue
                if det.camera not in proj:
                    proj[det.camera] = self._project(pred, det.camera, rot)
                p = proj[det.camera]
                if p is None:
                    continue
                dist = float(np.hypot(p[0] - det.x_px, p[1] - det.y_px))
                gate = cfg.gate_px + cfg.gate_size_frac * max(size, det.sx_px, det.sy_px)
                if dist <= gate:
                    # Confirmed tracks choose first; within a track the current camera wins.
                    pairs.append((not tr.confirmed, other, dist, ti, di))
                    gated.setdefault(di, []).append(ti)
        pairs.sort()
        used_t: dict[int, int] = {}
        used_d: set[int] = set()
        for _, _, _, ti, di in pairs:
            if ti in used_t or di in used_d:
                continue
            used_t[ti] = di
            used_d.add(di)
        newly: int | None = None
        survivors = []
        for ti, tr in enumerate(self.tracks):
            if ti in used_t:
                di = used_t[ti]
                det = Detection.replaced(dets[di], track_id=tr.track_id)
                if det.camera != tr.camera:
                    log.debug("track %d handed over %s -> %s at t=%.3f s", tr.track_id, tr.camera, det.camera, t_s)
                tr.camera = det.camera
                tr.history.append(det)
                tr.dirs.append((float(t_s), dirs[di]))
                tr.consecutive_hits += 1
                tr.misses = 0
                if det.camera not in tr.cameras_seen:
                    tr.cameras_seen.append(det.camera)
                if not tr.confirmed and tr.consecutive_hits >= cfg.confirm_frames:
                    tr.confirmed, tr.confirmed_t_s, tr.confirmed_detection = True, float(t_s), det
                    if self.first_confirmation is None:
                        self.first_confirmation = (float(t_s), tr.track_id, det)
                    newly = tr.track_id if newly is None else newly
                survivors.append(tr)
            else:
                tr.misses += 1
                tr.consecutive_hits = 0
                if tr.misses >= cfg.max_misses:
                    self.lost.append(tr)
                else:
                    survivors.append(tr)
        self.tracks = survivors
        if not dets:
            # Nothing to start or merge (no track was fed this frame).
            return self._output(t_s, newly)
        # Two cameras see the same object in their overlap: directions closer than the gate
        # (as an angle) are one object.
        same_obj_cos = float(np.cos(cfg.gate_px / max(m.focal_px for m in self.cameras.values())))
        born: list[np.ndarray] = []
        for di, det in enumerate(dets):
            # A detection that gated with a track already fed this frame is the same object
            # seen by the other camera in the overlap: absorbed, not a new track.
            if di in used_d or di in gated:
                continue
            if any(float(b @ dirs[di]) >= same_obj_cos for b in born):
                continue
            if len(self.tracks) >= cfg.max_tracks:
                break
            born.append(dirs[di])
            tr = Track(self._next_id, det.camera)
            self._next_id += 1
            d = Detection.replaced(det, track_id=tr.track_id)
            tr.history.append(d)
            tr.dirs.append((float(t_s), dirs[di]))
            tr.consecutive_hits = 1
            tr.cameras_seen.append(det.camera)
            if cfg.confirm_frames <= 1:
                tr.confirmed, tr.confirmed_t_s, tr.confirmed_detection = True, float(t_s), d
                if self.first_confirmation is None:
                    self.first_confirmation = (float(t_s), tr.track_id, d)
                newly = tr.track_id if newly is None else newly
            self.tracks.append(tr)
        self._merge_duplicates(float(t_s), same_obj_cos)
        return self._output(t_s, newly)

    def _output(self, t_s: float, newly: int | None) -> TrackerFrame:
        confirmed = [tr for tr in self.tracks if tr.confirmed]
        confirmed.sort(key=lambda tr: (tr.confirmed_t_s, tr.track_id))
        primary = confirmed[0] if confirmed else None
        out = None
        if primary is not None and primary.misses == 0 and primary.history[-1].t_s == float(t_s):
            out = primary.history[-1]
        return TrackerFrame.make(
            t_s=float(t_s),
            detection=out,
            track_id=primary.track_id if primary is not None else None,
            newly_confirmed=newly is not None and primary is not None and newly == primary.track_id,
            confirmed_ids=tuple(tr.track_id for tr in confirmed),
        )

    def _merge_duplicates(self, t_s: float, same_obj_cos: float) -> None:
        """Drop a track that followed the same object as an older one in the other camera
        this frame (the older keeps the id; a confirmed track outranks a tentative one)."""
        fed = [tr for tr in self.tracks if tr.misses == 0 and tr.dirs and tr.dirs[-1][0] == t_s]
        drop: set[int] = set()
        for i, a in enumerate(fed):
            for b in fed[i + 1 :]:
                if a.track_id in drop or b.track_id in drop or a.camera == b.camera:
                    continue
                if float(a.dirs[-1][1] @ b.dirs[-1][1]) >= same_obj_cos:
                    keep, lose = sorted((a, b), key=lambda tr: (not tr.confirmed, tr.track_id))
                    log.debug("track %d duplicates track %d in the other camera: merged", lose.track_id, keep.track_id)
                    drop.add(lose.track_id)
        if drop:
            self.lost.extend(tr for tr in self.tracks if tr.track_id in drop)
            self.tracks = [tr for tr in self.tracks if tr.track_id not in drop]

    def track(self, track_id: int) -> Track | None:
        """A live or lost track by id."""
        for tr in (*self.tracks, *self.lost):
            if tr.track_id == track_id:
                return tr
        return None
