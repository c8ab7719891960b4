"""The fast rendering path (sim/sensors/render/fast.py, kernels.py) against independent truth:
the compiled sensor pass against the OpenCV formulation, the sky composite against a numpy
bilinear sample, the key homography against projecting a direction, and (slow) fast frames
against the full draw of the same states with the same noise."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from sim.core.camera import CameraConfig, camera_pose
from sim.core.state import AircraftState
from sim.sensors.render.effects import CameraChain, Exposure, SensorEffectsConfig
from sim.sensors.render.fast import RenderConfig, SkyKey, key_covers, sky_homography
from sim.sensors.render.kernels import compose_sky


def _own(euler, pos=(0.0, 0.0, -120.0)):
    return AircraftState(t_s=0.0, pos_ned_m=np.array(pos, float), vel_ned_mps=np.array([20.0, 0, 0]),
                         euler_rad=np.array(euler, float), rates_body_radps=np.zeros(3), airspeed_mps=20.0)


@pytest.mark.parametrize("gamma", [1.0, 2.2])
def test_compiled_sensor_pass_gives_the_opencv_bytes(gamma):
    cfg = SensorEffectsConfig(tone_gamma=gamma)
    chain = CameraChain(cfg, Exposure(time_s=1e-4, full_scale_kcd=12.0, metered_kcd=6.0))
    cam = CameraConfig(name="right", width_px=320, height_px=240, focal_px=250.0)
    rng = np.random.default_rng(3)
    # Sky-like levels, a dark blob, saturation and black: every branch of the arithmetic.
    signal = (rng.uniform(0, 300, (240, 320)) * np.linspace(0.2, 1.0, 320)[None, :]).astype(np.float32)
    signal[100:120, 50:90] = 3.0
    for seed, scale in ((0, 1.0), (1, 1.0), (2, 0.83), (3, 1.27)):
        a = chain.sensor(signal, cam, np.random.default_rng(seed), scale)
        b = chain.sensor_opencv(signal, cam, np.random.default_rng(seed), scale)
        assert a.dtype == np.uint8 and a.shape == signal.shape
        if gamma == 1.0:
            assert np.array_equal(a, b)
        else:  # cv2.pow and the compiled power may round a last bit apart
            assert np.abs(a.astype(int) - b.astype(int)).max() <= 1 and (a != b).mean() < 1e-3
    assert np.array_equal(chain.sensor(signal, cam, None), chain.sensor_opencv(signal, cam, None))


def test_compose_fills_empty_pixels_with_the_bilinear_key_sample():
    rng = np.random.default_rng(0)
    key = rng.integers(1, 255, (80, 100)).astype(np.uint8)
    lower = np.zeros((40, 60), np.uint8)
    lower[25:, :] = rng.integers(1, 255, (15, 60))
    hm = np.array([[0.98, 0.05, 12.3], [-0.04, 1.01, 9.7], [1e-4, -2e-4, 1.0]])
    out = compose_sky(lower, key, hm)
    rows, cols = np.mgrid[0:40, 0:60]
    p = hm @ np.stack([cols.ravel(), rows.ravel(), np.ones(cols.size)])
    x, y = (p[0] / p[2]).reshape(40, 60), (p[1] / p[2]).reshape(40, 60)
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    fx, fy = x - x0, y - y0
    k = key.astype(float)
    want = (k[y0, x0] * (1 - fx) * (1 - fy) + k[y0, x0 + 1] * fx * (1 - fy) + k[y0 + 1, x0] * (1 - fx) * fy
            + k[y0 + 1, x0 + 1] * fx * fy)
    sky = lower == 0
    assert np.array_equal(out[~sky], lower[~sky])
    assert np.abs(out[sky].astype(float) - want[sky]).max() <= 0.5 + 1e-3


def test_key_homography_maps_a_direction_to_its_pixel_in_the_key():
    cam = CameraConfig(name="right", yaw_deg=30.0)
    key_own, now_own = _own((0.02, 0.01, 0.3)), _own((-0.05, 0.03, 0.34), pos=(300.0, 40.0, -131.0))
    key = SkyKey(np.zeros((cam.height_px + 256, cam.width_px + 256), np.uint8), camera_pose(key_own, cam).rot_cam_from_ned, 128, 120.0, cam)
    rot_now = camera_pose(now_own, cam).rot_cam_from_ned
    hm = sky_homography(key, rot_now, cam)
    for col, row in ((0.0, 0.0), (640.2, 300.7), (1279.0, 959.0)):
        d_cam = np.array([(col - cam.cx) / cam.focal_px, (row - cam.cy) / cam.focal_px, 1.0])
        d_ned = rot_now.T @ d_cam
        k = key.rot_cam_from_ned @ d_ned
        want = (cam.focal_px * k[0] / k[2] + cam.cx + 128, cam.focal_px * k[1] / k[2] + cam.cy + 128)
        p = hm @ np.array([col, row, 1.0])
        assert math.hypot(p[0] / p[2] - want[0], p[1] / p[2] - want[1]) < 1e-6
    assert key_covers(hm, key, cam)
    far = camera_pose(_own((0.0, 0.0, 0.3 + math.radians(20))), cam).rot_cam_from_ned
    assert not key_covers(sky_homography(key, far, cam), key, cam)


def test_render_section_is_validated(tmp_path):
    from sim.core.config import ConfigError
    from sim.scenario import load_scenario

    p = tmp_path / "s.toml"
    p.write_text('name = "s"\n[render]\nfast_path = false\nsky_key_margin_px = 64\n')
    s = load_scenario(str(p))
    assert s.render == RenderConfig(fast_path=False, sky_key_margin_px=64)
    p.write_text('name = "s"\n[render]\nsky_key_margin_px = 2\n')
    with pytest.raises(ConfigError, match="sky_key_margin_px"):
        load_scenario(str(p))
    p.write_text('name = "s"\n[render]\nfast = true\n')
    with pytest.raises(ConfigError, match="fast"):
        load_scenario(str(p))


@pytest.fixture(scope="session")
def paper_renderer():
    """One renderer for the session: a Renderer freed by the cyclic garbage collector in the
    middle of another renderer's draw unbinds that draw's vertex array (pyrender's __del__
    deletes GL objects in the shared context), so the tests never let one go mid-run."""
    from sim.scenario import load_scenario
    from sim.sensors.render.renderer import Renderer

    sc = load_scenario("paper_close")
    return sc, Renderer(rig=sc.camera, scene=sc.scene, effects=sc.sensor_effects, intruder_aircraft=sc.intruder.aircraft)


@pytest.mark.slow
@pytest.mark.parametrize("preset", ["clear", "broken_clouds"])
def test_fast_frames_match_the_full_draw(preset, paper_renderer):
    """A few frames of paper_close (flown-like attitudes and heights, both cameras): the fast
    path against the full draw of the same states with the same noise, within the fidelity
    bounds (docs/rendering.md), and the same detections."""
    from detector import Detector, mount_from
    from sim.sensors.render.renderer import states_at

    sc, r = paper_renderer
    r.set_scene(dataclasses.replace(sc.scene, preset=preset, **sc.scene.PRESETS[preset]))
    r.reset_keys()
    keys0 = r.stats.sky_keys_drawn
    det = Detector(sc.detector)
    fast, full = RenderConfig(), RenderConfig(fast_path=False)
    diffs, n_big, n_px = [], 0, 0
    for k, t in enumerate(np.linspace(8.0, 24.5, 6)):
        own, intr = states_at(sc, float(t))
        own = dataclasses.replace(own, euler_rad=own.euler_rad + np.array([0.06 * math.sin(t), 0.03 * math.cos(t), 0.02 * math.sin(0.5 * t)]),
                                  pos_ned_m=own.pos_ned_m + np.array([0.0, 0.0, -1.5 * math.sin(t)]))
        for cam in r.cameras:
            r.set_render(full)
            a = r.render_frame(own, intr, cam, rng=np.random.default_rng(k))
            r.render_cfg = fast
            b = r.render_frame(own, intr, cam, rng=np.random.default_rng(k))
            d = np.abs(a.astype(int) - b.astype(int))
            diffs.append(d.mean())
            n_big += int((d > 2).sum())
            n_px += d.size
            mount = mount_from(r.camera(cam), cam)
            da, db = det.detect(a, t, mount, own.euler_rad), det.detect(b, t, mount, own.euler_rad)
            assert len(da.detections) == len(db.detections)
            for x, y in zip(da.detections, db.detections):
                assert abs(x.x_px - y.x_px) <= 0.25 and abs(x.y_px - y.y_px) <= 0.25
                assert abs(x.sx_px - y.sx_px) <= 0.25 and abs(x.sy_px - y.sy_px) <= 0.25
    # Clear sky: the sky comes from keys; with clouds it is drawn every frame.
    keys = r.stats.sky_keys_drawn - keys0
    assert (keys >= 1) if preset == "clear" else (keys == 0)
    assert max(diffs) < 0.5
    assert n_big / n_px < 1e-3


class _FakeRenderer:
    """The RenderedSensor's view of a renderer, without GL: a raw frame per camera, and a
    chain whose bytes depend on the generator's state and on the frames finished before."""

    def __init__(self, overlap):
        self.render_cfg = RenderConfig(overlap_cameras=overlap)
        self.finished = []

    def render_raw(self, own, intruder, camera_name, quality="fast"):
        return (camera_name, float(own.t_s))

    def finish_frame(self, raw, rng):
        self.finished.append(raw[0])
        return np.full((4, 4), len(self.finished), np.uint8) + rng.integers(0, 100, (4, 4)).astype(np.uint8)

    def render_frame(self, own, intruder, camera_name, rng=None):
        return self.finish_frame(self.render_raw(own, intruder, camera_name), rng)


class _FakeDetector:
    def detect(self, img, t_s, mount, euler_rad):
        return (t_s, int(img.sum()))


def test_overlapped_cameras_give_the_sequential_frames_in_order():
    """The rendered sensor's overlapped path (chain and detection in a second thread) draws
    the noise in camera order and returns what the sequential loop returns."""
    from sim.sensors.rendered import RenderedSensor

    out = {}
    for overlap in (False, True):
        r = _FakeRenderer(overlap)
        s = RenderedSensor(r, _FakeDetector(), {"left": None, "right": None}, ("left", "right"))
        rng = np.random.default_rng(5)
        frames = [s.observe(0.1 * k, _own((0.0, 0.0, 0.0)), None, rng, None) for k in range(6)]
        out[overlap] = ([f.detections for f in frames], [{n: f.images[n].tolist() for n in f.images} for f in frames], r.finished,
                        rng.integers(0, 1 << 30))
    assert out[True] == out[False]
    assert out[True][2] == ["left", "right"] * 6


@pytest.mark.slow
def test_overlapped_cameras_fly_the_same_rendered_encounter(paper_renderer):
    """A short rendered closed loop gives the same frame records with the cameras overlapped
    ([render] overlap_cameras) as drawn and finished one after the other."""
    import pyarrow as pa

    from sim.loop import EncounterContext, run_encounter

    sc, r = paper_renderer
    r.set_scene(sc.scene)
    ctx = EncounterContext()
    ctx.renderer = r
    tables = []
    for overlap in (False, True):
        s = dataclasses.replace(sc, duration_s=2.5, sections={**sc.sections, "render": RenderConfig(overlap_cameras=overlap)})
        tables.append(run_encounter(s, sensor="rendered", avoid=True, context=ctx).frames)
    a, b = tables
    assert a.num_rows > 10 and a.column_names == b.column_names
    for name in a.column_names:
        x, y = a.column(name), b.column(name)
        if pa.types.is_floating(x.type):
            assert np.array_equal(np.asarray(x.to_numpy(zero_copy_only=False), float), np.asarray(y.to_numpy(zero_copy_only=False), float), equal_nan=True), name
        else:
            assert x.equals(y), name


def test_sky_fill_ahead_gives_the_same_composite():
    """compose_sky with the first rows' samples computed ahead (sky_fill, in another thread
    while the ground is drawn) gives the bytes of compose_sky alone, for any number of rows."""
    from sim.sensors.render.kernels import sky_fill

    rng = np.random.default_rng(1)
    key = rng.integers(1, 255, (80, 100)).astype(np.uint8)
    lower = np.zeros((40, 60), np.uint8)
    lower[22:, :] = rng.integers(1, 255, (18, 60))
    lower[30:33, 10:20] = 0  # a hole in the ground (haze seen between parts of it)
    hm = np.array([[0.98, 0.05, 12.3], [-0.04, 1.01, 9.7], [1e-4, -2e-4, 1.0]])
    want = compose_sky(lower, key, hm)
    for rows in (0, 1, 21, 31, 40):
        fill = sky_fill(key, hm, rows, 60)
        assert fill.shape == (rows, 60)
        assert np.array_equal(compose_sky(lower, key, hm, fill), want), rows


@pytest.mark.slow
def test_sky_rows_bound_the_pixels_the_ground_leaves_empty(paper_renderer):
    """Every pixel the ground's draw leaves empty (sky or haze) lies in the rows that
    fast.sky_rows gives (the rows whose sky is computed ahead), at several attitudes and heights."""
    from sim.sensors.render.fast import sky_rows

    sc, r = paper_renderer
    r.set_scene(sc.scene)
    for euler in ((0.0, 0.0, 0.3), (0.4, 0.1, 1.0), (-0.7, -0.2, 2.0), (0.1, 0.35, 3.0), (1.2, 0.0, 0.5)):
        for height in (25.0, 120.0, 1500.0):
            own = _own(euler, pos=(100.0, -50.0, -height))
            for name in r.cameras:
                cam = r.camera(name)
                ground = r.render_ground_only(own, name)
                empty_rows = np.nonzero((ground == 0).any(axis=1))[0]
                bound = sky_rows(camera_pose(own, cam).rot_cam_from_ned, cam, height, sc.scene.ground_extent_m, sc.scene.ground_texture_period_m)
                assert empty_rows.size == 0 or empty_rows[-1] < bound, (euler, height, name)
