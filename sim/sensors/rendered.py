"""The rendered sensor: off-screen frames of each camera (sim/sensors/render/) through a
detector (detector.Detector or a plug-in with the same ``detect``)."""

from __future__ import annotations

import time
from typing import Any, Mapping

from .base import SensorFrame, TruthView

__all__ = ["RenderedSensor", "RendererCache", "detect_images"]


def detect_images(detector: Any, images: Mapping[str, Any], t_s: float, mounts: Mapping[str, Any], euler_rad, cameras) -> tuple[dict, float]:
    """``{camera: FrameDetections}`` of given frames, and the seconds the detector took."""
    t0 = time.perf_counter()
    out = {n: detector.detect(images[n], t_s, mounts[n], euler_rad) for n in cameras}
    return out, time.perf_counter() - t0


class RenderedSensor:
    """Renders each processed camera with the encounter's sensor stream and detects in it."""

    kind = "rendered"

    def __init__(self, renderer: Any, detector: Any, mounts: Mapping[str, Any], cameras: tuple[str, ...]):
        self.renderer = renderer
        self.detector = detector
        self.mounts = dict(mounts)
        self.cameras = tuple(cameras)

    def observe(self, t_s, own, intruder, rng, truth: TruthView) -> SensorFrame:
        if len(self.cameras) > 1 and self.renderer.render_cfg.overlap_cameras:
            return self._observe_overlapped(t_s, own, intruder, rng)
        images = {}
        render_s = detect_s = 0.0
        detections = {}
        for n in self.cameras:
            t0 = time.perf_counter()
            images[n] = self.renderer.render_frame(own, intruder, n, rng=rng)
            t1 = time.perf_counter()
            detections[n] = self.detector.detect(images[n], t_s, self.mounts[n], own.euler_rad)
            render_s += t1 - t0
            detect_s += time.perf_counter() - t1
        return SensorFrame(float(t_s), detections, images, {"render": render_s, "detect": detect_s})

    def _observe_overlapped(self, t_s, own, intruder, rng) -> SensorFrame:
        """The same frames and detections as the sequential loop: the GL draws stay in this
        thread, in camera order; each camera's chain (which draws its noise from ``rng``) and
        detection run in one second thread, first in, first out, so in camera order too. The
        next camera is drawn meanwhile (OpenCV, numba and GL release the GIL). The stage
        times are each thread's own, so they add up to more than the wall time."""
        pool = _finish_pool()
        renderer, detector = self.renderer, self.detector

        def finish(raw, n):
            t0 = time.perf_counter()
            img = renderer.finish_frame(raw, rng)
            t1 = time.perf_counter()
            det = detector.detect(img, t_s, self.mounts[n], own.euler_rad)
            return img, det, t1 - t0, time.perf_counter() - t1

        jobs = []
        render_s = detect_s = 0.0
        try:
            for n in self.cameras:
                t0 = time.perf_counter()
                raw = renderer.render_raw(own, intruder, n)
                render_s += time.perf_counter() - t0
                jobs.append((n, pool.submit(finish, raw, n)))
        except BaseException:
            for _, job in jobs:  # let the frames already handed over finish before raising
                job.exception()
            raise
        results = {n: job.result() for n, job in jobs}
        images = {n: v[0] for n, v in results.items()}
        detections = {n: v[1] for n, v in results.items()}
        render_s += sum(v[2] for v in results.values())
        detect_s += sum(v[3] for v in results.values())
        return SensorFrame(float(t_s), detections, images, {"render": render_s, "detect": detect_s})


_POOL: list = []


def _finish_pool():
    """The process's one thread for finishing frames (camera chain and detection)."""
    if not _POOL:
        from concurrent.futures import ThreadPoolExecutor

        _POOL.append(ThreadPoolExecutor(max_workers=1, thread_name_prefix="encsim-frame"))
    return _POOL[0]


class RendererCache:
    """The process's one EGL renderer, reused across encounters and reconfigured for each
    (it is costly to make and must never be deleted: pyrender's EGL teardown breaks the
    process's other renderers)."""

    def __init__(self):
        self.renderer = None

    def get_renderer(self, rig, scene, effects, intruder_aircraft: str, render=None):
        from sim.sensors.render.env import apply_render_env

        apply_render_env()
        from sim.sensors.render.renderer import Renderer

        from sim.sensors.render.fast import RenderConfig

        render = render or RenderConfig()
        if self.renderer is None:
            from sim.sensors.render.kernels import warm_up

            self.renderer = Renderer(rig=rig, scene=scene, effects=effects, intruder_aircraft=intruder_aircraft, render=render)
            warm_up()  # a one-off per process, like the context
        else:
            r = self.renderer
            if r.rig != rig:
                r.rig = rig
                r.cameras = rig.cameras
            if r.scene_cfg != scene:
                r.set_scene(scene)
            r.effects = effects
            if r.intruder_aircraft != intruder_aircraft:
                r.set_intruder(intruder_aircraft)
            r.set_render(render)
        # Each encounter starts without sky keys: its frames do not depend on the process's
        # earlier encounters (so a campaign gives the same runs on any number of workers).
        self.renderer.reset_keys()
        return self.renderer
