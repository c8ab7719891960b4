"""The hot-path shortcuts of the closed loop give exactly what the plain code gives.

Each fast path (bench/bench_analytic.py) is checked against the straightforward
computation it replaces: bit-identical where it does the same arithmetic, to rounding where
it reads the same geometry another way.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from estimator import EstimatorConfig, MeasuredSizeEstimator, SizeRatioConfig, StreamingEstimator, estimate
from estimator.core import estimate_window
from sim.flight.autopilot import (
    Autopilot,
    ControlCommand,
    Track,
    airspeed_to_throttle,
    altitude_to_pitch,
    bank_to_aileron,
    course_to_bank,
    cross_track_error,
    gains_for,
    pitch_to_elevator,
    sideslip_to_rudder,
    slew,
    vector_field_course,
)
from sim.core.camera import CameraRig, SilhouetteProjector, horizon_line, silhouette_box, silhouette_vertices
from sim.flight.flight import Aircraft, Flight, fly_open_loop
from sim.core.frames import rot_cam_from_cb, rot_cam_from_ned, rot_cb_from_ned, rot_ned_from_body, rot_ned_from_traj, wrap_pi
from sim.sensors.render.meshes import load_geometry
from sim.scenario import load_scenario, scenario_from_dict
from sim.core.state import AircraftState


def _state(pos, euler, vel=(0.0, 0.0, 0.0)):
    return AircraftState(0.0, np.asarray(pos, float), np.asarray(vel, float), np.asarray(euler, float), np.zeros(3), 20.0)


def _same(a, b) -> bool:
    """Equal boxes, NaN equal to NaN (a box behind the camera is all NaN)."""
    return all(x == y or (x != x and y != y) for x, y in zip(dataclasses.astuple(a), dataclasses.astuple(b)))


def _random_pair(rng):
    own = _state(rng.uniform(-50, 50, 3), rng.uniform([-0.8, -0.3, -math.pi], [0.8, 0.3, math.pi]))
    d = rng.uniform(20, 1500)
    az, el = rng.uniform(-math.pi, math.pi), rng.uniform(-0.3, 0.3)
    rel = d * np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), -math.sin(el)])
    intr = _state(own.pos_ned_m + rel, rng.uniform([-0.8, -0.3, -math.pi], [0.8, 0.3, math.pi]))
    return own, intr


def test_wrap_pi_scalar_path_is_the_array_path():
    rng = np.random.default_rng(0)
    xs = [float(v) for v in rng.uniform(-40.0, 40.0, 20000)] + [k * math.pi for k in range(-9, 10)] + [0.0, -0.0, 1e-300]
    for x in xs:
        assert wrap_pi(x) == float(wrap_pi(np.array(x))), x
    assert wrap_pi(-math.pi) == math.pi and wrap_pi(3 * math.pi) == math.pi


def test_rotations_cached_and_scalar_paths_are_exact_and_fresh():
    rng = np.random.default_rng(1)
    for _ in range(200):
        phi, theta, psi = (float(v) for v in rng.uniform(-3.0, 3.0, 3))
        cph, sph, cth, sth, cps, sps = np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta), np.cos(psi), np.sin(psi)
        ref = np.array([
            [cth * cps, sph * sth * cps - cph * sps, cph * sth * cps + sph * sps],
            [cth * sps, sph * sth * sps + cph * cps, cph * sth * sps - sph * cps],
            [-sth, sph * cth, cph * cth],
        ])
        # math's sin/cos on scalars, numpy's on arrays: the same to the last bit where the two
        # libraries agree (they do on the development machine), to rounding anyway.
        assert np.allclose(rot_ned_from_body(phi, theta, psi), ref, rtol=0, atol=4e-16)
        assert np.array_equal(rot_ned_from_body(*np.array([phi, theta, psi])), rot_ned_from_body(phi, theta, psi))
        cb = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
        assert np.array_equal(rot_cb_from_ned(phi, theta, psi), cb @ rot_ned_from_body(phi, theta, psi).T)
    # Vectorised calls still work, and cached results come back as fresh, writable copies.
    many = rot_ned_from_body(np.zeros(4), np.zeros(4), np.linspace(0, 1, 4))
    assert many.shape == (3, 3, 4)
    for fn, args in ((rot_cam_from_cb, (0.5, 0.1, 0.0)), (rot_ned_from_traj, (0.7,)), (rot_cb_from_ned, (0.1, 0.2, 0.3))):
        a = fn(*args)
        a[0, 0] = 42.0
        b = fn(*args)
        assert b[0, 0] != 42.0 and b.flags.writeable


def _close(a, b) -> bool:
    """Boxes equal to rounding: the same flags, the numbers within 1e-12 relative or 1e-9 px
    (the compiled projector sums its dot products left to right, BLAS may fuse them), NaN
    where the other is NaN."""
    if (a.in_front, a.in_image) != (b.in_front, b.in_image):
        return False
    return dataclasses.astuple(a) == pytest.approx(dataclasses.astuple(b), rel=1e-12, abs=1e-9, nan_ok=True)


def test_silhouette_projector_equals_silhouette_box_per_camera():
    rng = np.random.default_rng(2)
    verts = load_geometry("ultrastick").vertices_body_m
    rig = CameraRig()
    proj = SilhouetteProjector(verts, rig.cameras)
    n_front = n_image = 0
    for _ in range(400):
        own, intr = _random_pair(rng)
        boxes = proj.boxes(own, intr)
        assert list(boxes) == ["left", "right"]
        for name, cam in rig.cameras.items():
            ref = silhouette_box(own, intr, verts, cam)
            assert _close(boxes[name], ref), (boxes[name], ref)
            n_front += ref.in_front
            n_image += ref.in_image
        one = proj.boxes(own, intr, ["right"])
        assert list(one) == ["right"] and _same(one["right"], boxes["right"])
    assert 50 < n_front < 800  # both sides of the behind-the-camera case were seen
    assert 20 < n_image < n_front  # and both sides of the image's edge
    # A NaN state (a diverged flight) gives NaN extents, as numpy's min and max do.
    own, intr = _state([0, 0, -100], [0.0, 0.0, 0.0]), _state([300, math.nan, -100], [0.0, 0.0, 0.0])
    for name, cam in rig.cameras.items():
        got, ref = proj.boxes(own, intr)[name], silhouette_box(own, intr, verts, cam)
        assert math.isnan(got.x_px) and math.isnan(ref.x_px) and got.in_front == ref.in_front
    # A distorting camera takes the general projection, still the same box.
    warped = CameraRig(k1=-0.1, k2=0.01)
    pw = SilhouetteProjector(verts, warped.cameras)
    own, intr = _state([0, 0, -100], [0.1, 0.05, 0.2]), _state([300, 150, -110], [0.0, 0.0, 2.0])
    got = pw.boxes(own, intr)
    assert got["left"].in_front or got["right"].in_front
    assert all(_same(got[n], silhouette_box(own, intr, verts, c)) for n, c in warped.cameras.items())


@pytest.mark.parametrize("name", ["ultrastick", "sindy"])
def test_silhouette_vertices_are_the_mesh_vertices(name):
    mine = silhouette_vertices(name)
    mesh = np.asarray(load_geometry(name).vertices_body_m)
    assert not mine.flags.writeable
    dist = np.linalg.norm(mine[:, None, :] - mesh[None, :, :], axis=2)
    assert dist.min(axis=1).max() < 1e-12  # every vertex is a mesh vertex
    # Every mesh vertex is one of them, but for the cylinders' cap centres (inside the rims).
    missing = mesh[dist.min(axis=0) > 1e-12]
    assert len(missing) == len(mesh) - len(mine)
    assert np.allclose(mine.min(axis=0), mesh.min(axis=0), atol=1e-12) and np.allclose(mine.max(axis=0), mesh.max(axis=0), atol=1e-12)
    rng = np.random.default_rng(3)
    cams = CameraRig().cameras
    a, b = SilhouetteProjector(mine, cams), SilhouetteProjector(mesh, cams)
    for _ in range(200):
        own, intr = _random_pair(rng)
        for n in cams:
            ba, bb = a.boxes(own, intr)[n], b.boxes(own, intr)[n]
            assert ba.in_front == bb.in_front and ba.in_image == bb.in_image
            assert dataclasses.astuple(ba) == pytest.approx(dataclasses.astuple(bb), rel=1e-12, abs=1e-9, nan_ok=True)


def test_silhouette_vertices_checks_the_declared_extents(tmp_path):
    d = tmp_path / "bad"
    d.mkdir()
    (d / "geometry.toml").write_text('span_m = 2.0\nheight_m = 0.1\n[[part]]\nkind = "box"\nsize_m = [1.0, 1.0, 0.1]\n')
    with pytest.raises(ValueError, match="span_m"):
        silhouette_vertices("bad", str(tmp_path))


def test_rig_cameras_cached_but_fresh():
    rig = CameraRig()
    a, b = rig.cameras, rig.cameras
    assert a == b and a is not b and a["left"] is b["left"]
    a.pop("left")
    assert list(rig.cameras) == ["left", "right"]
    other = dataclasses.replace(rig, yaw_deg=(-20.0, 20.0))
    assert other.cameras["left"].yaw_deg == -20.0 and rig.cameras["left"].yaw_deg == -30.0
    assert other != rig and rig == CameraRig() and hash(rig) == hash(CameraRig())


def test_horizon_line_memo_is_the_computation():
    rng = np.random.default_rng(4)
    cam = CameraRig().cameras["right"]
    for _ in range(50):
        own = _state([0, 0, -100], rng.uniform(-0.5, 0.5, 3))
        h1, h2 = horizon_line(own, cam), horizon_line(own, cam)
        d = rot_cam_from_ned(*own.euler_rad.tolist(), math.radians(cam.yaw_deg)) @ np.array([0.0, 0.0, 1.0])
        n = math.hypot(d[0], d[1])
        assert h1 is h2 and (h1.a, h1.b, h1.c) == (d[0] / n, d[1] / n, d[2] * cam.focal_px / n)


def _reference_update(ap: Autopilot, state: AircraftState, mem: dict) -> ControlCommand:
    """Autopilot.update as the laws composed in Python (the code before the compiled update),
    its integrators and last commands kept in ``mem``."""
    g, trim, tr = ap.gains, ap.trim, ap.track
    phi, theta = state.phi_rad, state.theta_rad
    vel = state.vel_ned_mps
    if ap.mode == "track":
        e_y = cross_track_error(state.pos_ned_m, tr)
        chi_c = vector_field_course(e_y, tr.course_rad, g)
        phi_c = course_to_bank(chi_c, math.atan2(vel[1], vel[0]), math.hypot(vel[0], vel[1]), g, ap.bank_limit_rad)
    else:
        phi_c = ap.bank_cmd_rad
    p, q, r = state.rates_body_radps
    last = mem.get("last", (trim.elevator_norm, trim.aileron_norm, trim.rudder_norm, trim.throttle_norm))
    ail, mem["phi"] = bank_to_aileron(phi_c, phi, p, mem.get("phi", 0.0), g, ap.dt_s, trim.aileron_norm)
    rud, mem["beta"] = sideslip_to_rudder(state.beta_rad, r, phi, theta, state.airspeed_mps, mem.get("beta", 0.0), g, ap.dt_s, trim.rudder_norm)
    theta_c, mem["h"] = altitude_to_pitch(tr.height_m, state.height_m, -float(vel[2]), phi, mem.get("h", 0.0), g, trim.theta_rad, ap.dt_s)
    ele = pitch_to_elevator(theta_c, theta, q, g, trim.elevator_norm)
    thr, mem["v"] = airspeed_to_throttle(tr.airspeed_mps, state.airspeed_mps, mem.get("v", 0.0), g, trim.throttle_norm, ap.dt_s)
    step = g.surface_rate_per_s * ap.dt_s
    le, la, lr, _ = last
    cmd = ControlCommand(slew(ele, le, step), slew(ail, la, step), slew(rud, lr, step), thr)
    mem["last"] = (cmd.elevator_norm, cmd.aileron_norm, cmd.rudder_norm, cmd.throttle_norm)
    return cmd


@pytest.mark.slow
def test_autopilot_fast_paths_are_the_pure_laws():
    ac = Aircraft("sindy", np.array([0.0, 0.0, -120.0]), 0.3, 20.0)
    track = Track(np.array([5.0, -3.0, -120.0]), 0.3, 121.0, 20.0)
    pilots = [Autopilot(gains_for("sindy"), ac.trim, track, 1.0 / 40.0) for _ in range(3)]
    mem: dict = {}
    for k in range(120 * 12):
        if k % 3 == 0:
            if k == 120 * 4:
                for ap in pilots:
                    ap.command_bank(math.radians(35.0))
            if k == 120 * 8:
                for ap in pilots:
                    ap.resume_track(Track(np.array([0.0, 10.0, -120.0]), 0.5, 118.0, 19.0))
            s = ac.state()
            ref = _reference_update(pilots[0], s, mem)
            assert pilots[1].update(s) == ref
            assert ControlCommand(*pilots[2].update_raw(ac.raw())) == ref
            assert pilots[1].integrators == (mem["phi"], mem["h"], mem["v"], mem["beta"]) and pilots[2].last_command == mem["last"]
            ac.apply(ref)
        ac.step()
    assert ac.diverged_reason() is None


@pytest.mark.slow
def test_aircraft_state_cache_follows_controls_and_steps():
    ac = Aircraft("ultrastick", np.array([0.0, 0.0, -100.0]), 0.0, 17.0)
    r0 = ac.raw()
    r0[0] = 1e9  # a copy: the cache is not touched
    assert ac.raw()[0] != 1e9
    ac.set_controls(aileron_norm=0.3)
    assert ac.raw()[16] == pytest.approx(0.3)  # the new command, not the cached one
    ac.apply_values((0.01, -0.2, 0.05, 0.6))
    assert ac.raw()[15:19] == pytest.approx([0.01, -0.2, 0.05, 0.6])
    before = ac.raw()
    ac.step()
    assert ac.raw()[0] != before[0]
    ac.fdm["fcs/rudder-cmd-norm"] = 0.4  # a direct property write needs invalidate()
    ac.invalidate()
    assert ac.raw()[17] == pytest.approx(0.4)
    s = ac.state()
    assert np.array_equal(np.r_[s.pos_ned_m, s.vel_ned_mps, s.euler_rad, s.rates_body_radps], ac.raw()[:12])


@pytest.mark.slow
def test_flight_step_is_the_state_based_autopilot():
    """Flight.step (raw lists) flies the same as stepping with AircraftState and update()."""
    sc = scenario_from_dict({"name": "fp", "duration_s": 5.0, "atmosphere": {"turbulence": "milspec", "wind_at_20ft_mps": 6.0}})
    fast, slow = Flight(sc, 7), Flight(sc, 7)
    for _ in range(600):
        fast.step()
        if slow.tick % slow.control_ticks == 0:
            slow.own.apply(slow.own_autopilot.update(slow.own.state()))
            slow.intruder.apply(slow.intruder_autopilot.update(slow.intruder.state()))
        slow.own.step()
        slow.intruder.step()
        slow.tick += 1
    assert fast.own.raw() == slow.own.raw() and fast.intruder.raw() == slow.intruder.raw()
    r = fly_open_loop(sc, 7)
    assert np.array_equal(r.own.pos_ned_m[-1], np.array(fast.own.raw()[:3]))


def test_estimate_window_is_estimate():
    rng = np.random.default_rng(5)
    cfg = EstimatorConfig()
    for _ in range(100):
        t = np.cumsum(rng.uniform(0.1, 0.2, 7)) + 10.0
        x = 200.0 + np.cumsum(rng.normal(-8, 2, 7))
        y = rng.normal(-30, 3, 7)
        sx = 8.0 + np.cumsum(rng.uniform(0.2, 1.0, 7))
        sy = sx * rng.uniform(0.9, 1.1, 7)
        k = float(rng.uniform(0.2, 0.4)) if rng.random() < 0.5 else None
        a = estimate(t, x, y, sx, sy, 0.5, 997.3, cfg, k)
        b = estimate_window(t, x, y, sx, sy, 0.5, 997.3, cfg, k)
        np.testing.assert_equal(dataclasses.asdict(a), dataclasses.asdict(b))


def test_streaming_estimators_give_estimate_of_their_window():
    rng = np.random.default_rng(6)
    frames = [(10.0 + i / 7.5, 150.0 - 6 * i + rng.normal(), -20 + rng.normal(), 9.0 + 0.7 * i, 2.6 + 0.2 * i) for i in range(20)]
    se, me = StreamingEstimator(0.5, 997.3, size_ratio=0.26), MeasuredSizeEstimator(0.5, 997.3, EstimatorConfig(), SizeRatioConfig())
    for i, fr in enumerate(frames):
        e1, e2 = se.push(*fr), me.push(*fr)
        if i < 6:
            assert e1 is None and e2 is None
            continue
        w = np.array(frames[i - 6 : i + 1])
        np.testing.assert_equal(dataclasses.asdict(e1), dataclasses.asdict(estimate(*w.T, 0.5, 997.3, size_ratio=0.26)))
        k = me.size_ratio.k
        np.testing.assert_equal(dataclasses.asdict(e2), dataclasses.asdict(estimate(w[:, 0], w[:, 1], w[:, 2], w[:, 3], w[:, 4] / k, 0.5, 997.3, size_ratio=k)))


@pytest.mark.slow
def test_closed_loop_trajectory_log_holds_the_recorded_states_and_advance_is_step():
    from sim.core.seeding import encounter_streams as _streams
    from sim.loop import RecordedFlight
    from sim.scenario import plan_encounter

    sc = load_scenario("paper_close")
    plan = plan_encounter(sc)
    stepped, advanced = RecordedFlight(sc, plan, _streams(3)["flight"]), RecordedFlight(sc, plan, _streams(3)["flight"])
    expected = []
    for k in range(0, 300, 3):
        stepped.record()
        advanced.record()
        expected.append(stepped.flight.own.raw() + stepped.flight.intruder.raw())
        for _ in range(3):
            stepped.step()
        advanced.advance(3)
    a, b = stepped.trajectories(), advanced.trajectories()
    assert len(a["t_s"]) == 100 and np.array_equal(a["rows"], np.array(expected)) and np.array_equal(a["t_s"], np.arange(0, 300, 3) * (1.0 / 120.0))
    assert np.array_equal(a["rows"], b["rows"]) and np.array_equal(a["t_s"], b["t_s"])
    assert stepped.trajectory_table().equals(advanced.trajectory_table())


def test_visible_horizon_distance_scalar_path_equals_array_path():
    from sim.core.camera import CameraRig, distance_above_visible_horizon_px
    from sim.core.state import AircraftState

    own = AircraftState(0.0, np.array([0.0, 0.0, -120.0]), np.zeros(3), np.array([0.1, 0.05, 0.3]), np.zeros(3), 20.0)
    for name in ("left", "right"):
        cam = CameraRig()[name]
        xs, ys = np.array([100.0, -575.0, 0.0, 600.0]), np.array([-30.0, 5.0, 0.0, 400.0])
        arr = distance_above_visible_horizon_px(own, cam, xs, ys)
        for x, y, a in zip(xs, ys, arr):
            assert distance_above_visible_horizon_px(own, cam, float(x), float(y)) == pytest.approx(a, abs=1e-9)


def _reference_sky_luminance(cfg, zenith_kcd, dirs_ned):
    """sim/sensors/render/scene.py sky_luminance_kcd as it was written before its fast path:
    np.clip, np.linalg.norm, the sun and the CIE normaliser computed on every call."""
    from sim.sensors.render.scene import CIE_SKY_TYPES, sun_direction_ned

    d = np.asarray(dirs_ned, dtype=float)
    up = np.clip(-d[..., 2], 0.0, 1.0)
    z = np.arccos(up)
    s = sun_direction_ned(cfg)
    dd = d.copy()
    dd[..., 2] = -up
    dd /= np.linalg.norm(dd, axis=-1, keepdims=True).clip(1e-12)
    chi = np.arccos(np.clip(dd @ s, -1.0, 1.0))
    a, b, c, dc, e = CIE_SKY_TYPES[cfg.cie_sky_type]
    zs = math.pi / 2 - math.radians(cfg.sun_elevation_deg)

    def grad(x):
        return 1.0 + a * np.exp(b / np.maximum(np.cos(x), 1e-6))

    def ind(x):
        return 1.0 + c * (np.exp(dc * x) - math.exp(dc * math.pi / 2)) + e * np.cos(x) ** 2

    return zenith_kcd * (ind(chi) * grad(z) / (ind(zs) * float(grad(0.0))))


def test_sky_and_face_luminance_fast_paths_are_the_plain_formulas():
    from sim.sensors.render.scene import CIE_SKY_TYPES, SceneConfig, daylight, face_luminance_kcd, sun_direction_ned

    rng = np.random.default_rng(11)
    dirs = rng.normal(size=(300, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    # Level, straight up and down, signed zeros, the sun's own direction.
    special = [[1.0, 0.0, 0.0], [0.0, 1.0, -0.0], [0.6, 0.8, 0.0], [0.0, 0.0, -1.0], [0.0, 0.0, 1.0], [-0.0, 0.0, 0.0]]
    for sky_type in sorted(CIE_SKY_TYPES):
        for elev in (5.0, 35.0, 89.0):
            cfg = dataclasses.replace(SceneConfig(), cie_sky_type=sky_type, sun_elevation_deg=elev)
            special_cfg = special + [sun_direction_ned(cfg).tolist()]
            from sim.sensors.render.scene import sky_luminance_kcd

            for _ in range(2):  # the second time from the per-configuration constants
                got = sky_luminance_kcd(cfg, 7.0, dirs)
                assert np.array_equal(got, _reference_sky_luminance(cfg, 7.0, dirs))
                # One direction takes the float path: libm's cos, exp and acos where numpy's
                # arrays may use their own SIMD loops (AVX-512: within an ulp or two), so to
                # 1e-15 relative; on libm-backed numpy (x86-64 AVX2) these are equal to the bit.
                for u in list(dirs[:40]) + [np.array(v) for v in special_cfg]:
                    one = sky_luminance_kcd(cfg, 7.0, u)
                    assert np.ndim(one) == 0
                    np.testing.assert_allclose(one, _reference_sky_luminance(cfg, 7.0, u), rtol=1e-15, atol=0.0)
            light = daylight(cfg)
            albedo = rng.uniform(0.1, 0.9, len(dirs))
            ref = albedo * (light.direct_normal_klx * np.clip(dirs @ sun_direction_ned(cfg), 0.0, None) + light.diffuse_horizontal_klx * 0.5 * (1.0 - dirs[:, 2])
                            + cfg.ground_albedo * light.global_horizontal_klx * 0.5 * (1.0 + dirs[:, 2])) / math.pi
            assert np.array_equal(face_luminance_kcd(cfg, light, dirs, albedo), ref)


def test_frame_record_from_dict_is_the_dataclass_init():
    from sim.records import FRAME_COLUMNS, FrameRecord

    rng = np.random.default_rng(5)
    required = dict(t_s=1.5, camera="left", detected=True, n_detections=2, tracked=False)
    optional = [c for c in FRAME_COLUMNS if c not in required]
    for k in range(20):
        row = dict(required)
        for c in rng.choice(optional, size=int(rng.integers(0, len(optional))), replace=False):
            row[str(c)] = float(rng.normal()) if k % 2 else None
        a, b = FrameRecord(**row), FrameRecord.from_dict(row)
        assert a == b and list(vars(a).items()) == list(vars(b).items()) and hash(a) == hash(b)
        with pytest.raises(dataclasses.FrozenInstanceError):
            b.t_s = 2.0
    with pytest.raises(TypeError, match="unknown"):
        FrameRecord.make(**required, no_such_column=1.0)
    with pytest.raises(TypeError, match="missing"):
        FrameRecord.make(t_s=1.0)


def test_compiled_wrap_pi_is_the_python_one():
    # The autopilot's compiled laws compile sim/core/frames.py's wrap_pi_float itself: the
    # same bits as CPython's arithmetic and as wrap_pi's array path.
    from sim.core.frames import wrap_pi, wrap_pi_float
    from sim.flight.autopilot import wrap_pi_compiled

    rng = np.random.default_rng(7)
    a = np.concatenate([rng.normal(0.0, 10.0, 2000), [math.pi, -math.pi, 3 * math.pi, 0.0, -0.0]])
    assert [wrap_pi_compiled(float(v)) for v in a] == [wrap_pi_float(float(v)) for v in a] == wrap_pi(a).tolist()


def test_frozen_make_and_replaced_are_init_and_replace():
    from detector.base import Detection, FrameDetections
    from detector.tracker import TrackerFrame
    from sim.core.camera import SilhouetteBox
    from sim.core.frozen import with_make
    from sim.perception import CameraView, PerceptionStep
    from sim.sensors.base import SensorFrame, TruthView
    from sim.truth import Truth

    rng = np.random.default_rng(7)
    for cls in (SilhouetteBox, Detection, FrameDetections, TrackerFrame, CameraView, PerceptionStep, SensorFrame, TruthView, Truth, AircraftState):
        flds = dataclasses.fields(cls)
        full = {f.name: float(rng.normal()) for f in flds}
        # Every field given, and only the ones without a plain default (the rest defaulted).
        required = {f.name: full[f.name] for f in flds if f.default is dataclasses.MISSING}
        for values in (full, required):
            a, b = cls(**values), cls.make(**values)
            assert a == b and hash(a) == hash(b) and repr(a) == repr(b) and vars(a) == vars(b)
            given = dict(values)
            c = cls.from_dict(given)
            assert c == a and list(vars(c).items()) == list(vars(a).items())
            given[flds[0].name] = "changed"  # the caller's dict is not the instance's
            assert c == a
            with pytest.raises(dataclasses.FrozenInstanceError):
                setattr(b, flds[0].name, 1.0)
            change = {flds[-1].name: 42.0}
            assert cls.replaced(b, **change) == dataclasses.replace(a, **change) and b == a  # the original unchanged
        with pytest.raises(TypeError, match="unknown"):
            cls.make(**full, no_such_field=1.0)
        with pytest.raises(TypeError, match="missing"):
            cls.make(**{k: v for k, v in full.items() if k != flds[0].name})
        with pytest.raises(TypeError, match="unknown"):
            cls.replaced(cls.make(**full), no_such_field=1.0)
    with pytest.raises(TypeError, match="frozen"):
        with_make(dataclasses.dataclass(type("Loose", (), {"__annotations__": {"x": float}})))


def _reference_contrast(app, own_pos, intr_pos, euler):
    """sim/sensors/appearance.py's contrast as numpy formulas (before its compiled loop): the
    renderer's face_luminance_kcd on every face, weighted by the camera-facing projected areas."""
    from sim.core.frames import rot_ned_from_body
    from sim.sensors.render.scene import face_luminance_kcd, haze_transmittance, sky_luminance_kcd

    cfg = app.scene
    los = np.asarray(intr_pos, float) - np.asarray(own_pos, float)
    dist = float(np.linalg.norm(los))
    u = los / dist
    l_bg = float(sky_luminance_kcd(cfg, app.light.zenith_kcd, u))
    n_ned = app.normals_body @ rot_ned_from_body(*euler).T
    facing = -(n_ned @ u)
    w = np.where(facing > 0.0, facing * app.areas, 0.0)
    lum = float(w @ face_luminance_kcd(cfg, app.light, n_ned, app.albedo) / max(float(w.sum()), 1e-12))
    tau = float(haze_transmittance(dist, cfg.visibility_km))
    return (lum * tau + l_bg * (1.0 - tau)) / max(l_bg, 1e-12) - 1.0


@pytest.mark.parametrize("aircraft", ["ultrastick", "sindy"])
def test_compiled_contrast_is_the_numpy_formula(aircraft):
    from sim.sensors.appearance import IntruderAppearance
    from sim.sensors.render.scene import SceneConfig

    rng = np.random.default_rng(17)
    for elev, albedo_scale in ((8.0, 1.0), (40.0, 0.6), (75.0, 1.4)):
        app = IntruderAppearance(dataclasses.replace(SceneConfig(), sun_elevation_deg=elev, intruder_albedo_scale=albedo_scale), aircraft)
        values = []
        for _ in range(150):
            own = rng.uniform([-100, -100, -150], [100, 100, -50])
            intr = own + rng.normal(size=3) * rng.uniform(10, 800)
            euler = rng.uniform([-1.2, -0.6, -math.pi], [1.2, 0.6, math.pi]).tolist()
            got, ref = app.contrast(own, intr, euler), _reference_contrast(app, own, intr, euler)
            assert got == pytest.approx(ref, rel=1e-12, abs=1e-13)
            values.append(got)
        assert np.ptp(values) > 0.05  # the attitude and the line of sight mattered
