"""Flight: trim at t = 0, track following, turns, determinism, divergence."""

import math

import numpy as np
import pytest

from sim.flight.autopilot import Autopilot, Track, cross_track_error, gains_for
from sim.core.camera import silhouette_vertices
from sim.flight.flight import Aircraft, Flight, fly_open_loop, geodetic_to_ned, lowest_point_height_m, ned_to_geodetic, turbulence_seeds
from sim.scenario import scenario_from_dict

G = 9.80665


def _errors(traj, start, course, airspeed, settle_s=5.0):
    tr = Track(np.asarray(start), course, -start[2], airspeed)
    ey = np.array([cross_track_error(p, tr) for p in traj.pos_ned_m])
    eh = -traj.pos_ned_m[:, 2] - (-start[2])
    s = traj.t_s >= settle_s
    return float(np.sqrt(np.mean(ey[s] ** 2))), float(np.sqrt(np.mean(eh[s] ** 2)))


def test_flat_earth_round_trip():
    lat, lon = ned_to_geodetic(1234.5, -987.6, 220.0)
    n, e = geodetic_to_ned(lat, lon, 220.0)
    assert n == pytest.approx(1234.5, abs=1e-6) and e == pytest.approx(-987.6, abs=1e-6)


@pytest.mark.parametrize("name,v", [("ultrastick", 17.0), ("sindy", 20.0)])
@pytest.mark.slow
def test_trimmed_from_t0(name, v):
    start = np.array([100.0, -50.0, -120.0])
    ac = Aircraft(name, start, math.radians(30.0), v, terrain_altitude_m=300.0)
    s0 = ac.state()
    assert s0.pos_ned_m == pytest.approx(start, abs=1e-3)
    assert s0.airspeed_mps == pytest.approx(v, abs=1e-3)
    assert math.atan2(s0.vel_ned_mps[1], s0.vel_ned_mps[0]) == pytest.approx(math.radians(30.0), abs=1e-3)
    for _ in range(240):  # 2 s with fixed trim controls
        ac.step()
    s = ac.state()
    assert abs(s.height_m - 120.0) < 0.05
    assert abs(s.airspeed_mps - v) < 0.02
    assert abs(s.phi_rad) < math.radians(0.5)
    assert ac.diverged_reason() is None


@pytest.mark.slow
def test_track_following_calm():
    sc = scenario_from_dict({"name": "calm", "duration_s": 60.0, "geometry": {"kind": "crossing", "crossing_angle_deg": 70.0, "own_course_deg": 20.0}})
    r = fly_open_loop(sc, 3)
    assert r.diverged is None and r.duration_s == pytest.approx(60.0)
    p = r.plan
    for traj, start, course, v in ((r.own, p.own_start_ned_m, p.own_course_rad, p.own_airspeed_mps), (r.intruder, p.intruder_start_ned_m, p.intruder_course_rad, p.intruder_airspeed_mps)):
        ey, eh = _errors(traj, start, course, v)
        assert ey < 0.5, traj.name
        assert eh < 1.0, traj.name
        assert np.sqrt(np.mean((traj.airspeed_mps - v) ** 2)) < 0.2


@pytest.mark.slow
def test_track_following_steady_wind():
    sc = scenario_from_dict({"name": "wind", "duration_s": 40.0, "atmosphere": {"wind_speed_mps": 6.0, "wind_from_deg": 60.0}})
    r = fly_open_loop(sc, 3)
    p = r.plan
    ey, eh = _errors(r.own, p.own_start_ned_m, p.own_course_rad, p.own_airspeed_mps, settle_s=10.0)
    assert ey < 0.5 and eh < 1.0
    flight = Flight(sc, 3)
    assert flight.own.fdm["atmosphere/wind-north-fps"] * 0.3048 == pytest.approx(-6.0 * math.cos(math.radians(60)), abs=1e-6)


@pytest.mark.slow
def test_track_following_moderate_turbulence_bounded():
    sc = scenario_from_dict(
        {
            "name": "turb",
            "duration_s": 60.0,
            "atmosphere": {"turbulence": "milspec", "wind_at_20ft_mps": 15.0, "wind_speed_mps": 5.0, "wind_from_deg": 40.0},
        }
    )
    r = fly_open_loop(sc, 11)
    assert r.diverged is None
    p = r.plan
    for traj, start, course, v in ((r.own, p.own_start_ned_m, p.own_course_rad, p.own_airspeed_mps), (r.intruder, p.intruder_start_ned_m, p.intruder_course_rad, p.intruder_airspeed_mps)):
        ey, eh = _errors(traj, start, course, v)
        assert ey < 5.0 and eh < 5.0, (traj.name, ey, eh)
        assert np.abs(traj.euler_rad[:, 0]).max() < math.radians(40.0)


@pytest.mark.parametrize("name,v,bank_deg", [("ultrastick", 17.0, 30.0), ("sindy", 20.0, 30.0), ("sindy", 20.0, 40.0)])
@pytest.mark.slow
def test_steady_turn_radius(name, v, bank_deg):
    ac = Aircraft(name, np.array([0.0, 0.0, -120.0]), 0.0, v)
    track = Track(np.array([0.0, 0.0, -120.0]), 0.0, 120.0, v)
    ap = Autopilot(gains_for(name), ac.trim, track, 1.0 / 40.0)
    ap.command_bank(math.radians(bank_deg))
    pos, spd, phi = [], [], []
    for k in range(120 * 40):
        if k % 3 == 0:
            ac.apply(ap.update(ac.state()))
        ac.step()
        if k >= 120 * 15:
            s = ac.state()
            pos.append(s.pos_ned_m[:2])
            spd.append(math.hypot(s.vel_ned_mps[0], s.vel_ned_mps[1]))
            phi.append(s.phi_rad)
    pos = np.array(pos)
    # Least-squares circle: x^2 + y^2 = 2 a x + 2 b y + c
    A = np.c_[2 * pos, np.ones(len(pos))]
    a, b, c = np.linalg.lstsq(A, (pos**2).sum(1), rcond=None)[0]
    radius = math.sqrt(c + a * a + b * b)
    expected = np.mean(spd) ** 2 / (G * math.tan(np.mean(phi)))
    assert radius == pytest.approx(expected, rel=0.05)
    assert np.mean(phi) == pytest.approx(math.radians(bank_deg), abs=math.radians(2.0))
    assert ac.diverged_reason() is None


def _turb_scenario():
    return scenario_from_dict({"name": "det", "duration_s": 10.0, "atmosphere": {"turbulence": "milspec", "wind_at_20ft_mps": 15.0}})


@pytest.mark.slow
def test_same_seed_bit_identical_and_seeds_differ():
    sc = _turb_scenario()
    a = fly_open_loop(sc, 42)
    b = fly_open_loop(sc, 42)
    c = fly_open_loop(sc, 43)
    assert np.array_equal(a.own.pos_ned_m, b.own.pos_ned_m) and np.array_equal(a.intruder.euler_rad, b.intruder.euler_rad)
    assert not np.array_equal(a.own.pos_ned_m, c.own.pos_ned_m)
    s1, s2 = turbulence_seeds(42)
    assert s1 != s2 and turbulence_seeds(np.random.SeedSequence(42)) == (s1, s2)


@pytest.mark.slow
def test_two_flights_coexist_interleaved():
    sc = _turb_scenario()
    ref = fly_open_loop(sc, 5)
    f1, f2 = Flight(sc, 5), Flight(sc, 6)
    for _ in range(600):
        f1.step()
        f2.step()
    i = int(np.argmin(np.abs(ref.t_s - f1.t_s)))
    assert np.array_equal(np.array(f1.own.raw()), np.r_[ref.own.pos_ned_m[i], ref.own.vel_ned_mps[i], ref.own.euler_rad[i], ref.own.rates_body_radps[i], ref.own.airspeed_mps[i], ref.own.alpha_rad[i], ref.own.beta_rad[i], ref.own.controls[i]])


@pytest.mark.slow
def test_bank_override_hook_and_resume():
    sc = scenario_from_dict({"name": "hook", "duration_s": 20.0})

    def hook(flight):
        if flight.t_s < 8.0:
            flight.own_autopilot.command_bank(math.radians(35.0))
        else:
            flight.own_autopilot.resume_track()

    r = fly_open_loop(sc, 1, on_tick=hook)
    assert r.diverged is None
    assert r.own.mode[(r.t_s > 0.01) & (r.t_s < 7.9)].all() and not r.own.mode[r.t_s > 8.1].any()
    assert np.degrees(r.own.euler_rad[(r.t_s > 4) & (r.t_s < 8), 0]).mean() == pytest.approx(35.0, abs=2.0)


def test_lowest_point_of_the_airframe_geometry():
    # The ground check's oracle, Sindy's geometry (aircraft/sindy/geometry.toml). Level, the
    # lowest point is the fuselage's underside, z = 0.04 + 0.22 / 2 = 0.15 m below the CG. At a
    # bank phi it is the wing tip (y = b/2 = 1.75 m, z = -0.09 +- 0.025 m, z down), sitting
    # (b/2) sin(phi) + z cos(phi) below the CG.
    v = silhouette_vertices("sindy")
    assert lowest_point_height_m(v, 10.0, 0.0, 0.0, 0.3) == pytest.approx(10.0 - 0.15, abs=1e-12)
    phi = math.radians(60.0)
    tip = max(1.75 * math.sin(phi) + z * math.cos(phi) for z in (-0.09 - 0.025, -0.09 + 0.025))
    assert lowest_point_height_m(v, 1.4, phi, 0.0, 1.0) == pytest.approx(1.4 - tip, abs=1e-12)
    assert 1.4 - tip < 0.0 < 1.6 - tip
    # Pitched 90 deg nose down, the nose leads: the fuselage's front end, x = -0.2 + 1.0 = 0.8 m.
    assert lowest_point_height_m(v, 5.0, 0.0, -math.pi / 2, 0.0) == pytest.approx(5.0 - 0.8, abs=1e-9)


@pytest.mark.slow
def test_diverged_stall_and_ground():
    ac = Aircraft("ultrastick", np.array([0.0, 0.0, -120.0]), 0.0, 17.0)
    ac.set_controls(elevator_norm=-1.0, throttle_norm=0.0)
    reasons = set()
    for _ in range(120 * 20):
        ac.step()
        r = ac.diverged_reason()
        if r:
            reasons.add(r)
            break
    assert reasons == {"stall"}
    low = Aircraft("sindy", np.array([0.0, 0.0, -15.0]), 0.0, 20.0)
    low.set_controls(elevator_norm=0.6, throttle_norm=0.0)
    for _ in range(120 * 20):
        low.step()
        if low.diverged_reason():
            break
    assert low.diverged_reason() == "ground"
    # A wing tip on the terrain with the CG above GROUND_HEIGHT_M: still a ground contact.
    tip = Aircraft("sindy", np.array([0.0, 0.0, -1.4]), 0.0, 20.0)
    assert tip.diverged_reason() is None and tip.lowest_point_height_m() == pytest.approx(1.4 - 0.15, abs=0.05)
    tip.fdm["ic/phi-rad"] = math.radians(60.0)
    assert tip.fdm.run_ic()
    tip.invalidate()
    assert math.degrees(tip.state().phi_rad) == pytest.approx(60.0) and -tip.state().pos_ned_m[2] == pytest.approx(1.4, abs=1e-6)
    assert tip.lowest_point_height_m() < 0.0 and tip.diverged_reason() == "ground"


@pytest.mark.slow
@pytest.mark.parametrize("name,v", [("ultrastick", 17.0), ("sindy", 20.0)])
@pytest.mark.parametrize("wind_from_deg", [0.0, 60.0, 180.0, 290.0])
def test_straight_and_level_at_t0_in_wind(name, v, wind_from_deg):
    """Trimmed in the steady wind: from t = 0+ on, with the trim controls fixed, the air-relative
    state is the commanded one (airspeed, no sideslip, wings level, no climb) and the ground
    velocity is the wind triangle's (the air velocity along the crabbed heading plus the wind)."""
    from sim.scenario import AtmosphereConfig, wind_ned_mps, wind_triangle

    atm = AtmosphereConfig(wind_speed_mps=0.6 * 17.0, wind_from_deg=wind_from_deg)
    course = math.radians(30.0)
    ac = Aircraft(name, np.array([0.0, 0.0, -120.0]), course, v, atmosphere=atm)
    heading, vg = wind_triangle(course, v, wind_ned_mps(atm))
    still = Aircraft(name, np.array([0.0, 0.0, -120.0]), heading, v)
    for k in range(121):  # t = 0 .. 1 s
        s = ac.state()
        assert abs(s.airspeed_mps - v) < 0.05, (k, s.airspeed_mps)
        assert abs(s.beta_rad) < math.radians(0.2)
        assert abs(s.phi_rad) < math.radians(0.5)
        assert abs(s.vel_ned_mps[2]) < 0.05
        assert abs(s.height_m - 120.0) < 0.05
        assert math.hypot(s.vel_ned_mps[0], s.vel_ned_mps[1]) == pytest.approx(vg, abs=0.05)
        assert math.atan2(s.vel_ned_mps[1], s.vel_ned_mps[0]) == pytest.approx(course, abs=math.radians(0.3))
        ac.step()
    # The air-relative trim is the still-air trim at the crab heading (Galilean invariance).
    assert ac.trim.alpha_rad == pytest.approx(still.trim.alpha_rad, abs=1e-6)
    assert ac.trim.throttle_norm == pytest.approx(still.trim.throttle_norm, abs=1e-6)
    assert ac.trim.elevator_norm == pytest.approx(still.trim.elevator_norm, abs=1e-6)


def _planned_and_flown_cpa(scenario_name, wind_mps, wind_from_deg):
    from dataclasses import replace

    from sim.scenario import AtmosphereConfig, load_scenario
    from sim.truth import trajectory_cpa

    sc = load_scenario(scenario_name)
    sc = replace(sc, atmosphere=AtmosphereConfig(wind_speed_mps=wind_mps, wind_from_deg=wind_from_deg))
    r = fly_open_loop(sc, record_every=3)
    p = r.plan
    planned = float(np.linalg.norm(p.intruder_track_point(p.t_cpa_s) - p.own_track_point(p.t_cpa_s)))
    return r, planned, trajectory_cpa(r.t_s, r.own.pos_ned_m, r.intruder.pos_ned_m)


@pytest.mark.slow
@pytest.mark.parametrize("scenario_name", ["crossing_90", "paper_close"])
@pytest.mark.parametrize("wind_mps", [0.0, 2.0, 6.0, 10.0, 0.6 * 17.0])
@pytest.mark.parametrize("wind_from_deg", [0.0, 90.0, 225.0, 300.0])
def test_flown_cpa_is_the_planned_one_in_wind(scenario_name, wind_mps, wind_from_deg):
    """Planned on ground velocities and trimmed in the wind, turbulence off: the flown CPA is
    within 2 m and 0.5 s of the planned one, the airspeed within 0.5 m/s of the command in the
    first second, and nothing stalls up to a wind of 60 % of the intruder's airspeed."""
    if wind_mps == 0.0 and wind_from_deg != 0.0:
        pytest.skip("no wind: one direction is enough")
    r, planned, cpa = _planned_and_flown_cpa(scenario_name, wind_mps, wind_from_deg)
    assert r.diverged is None
    assert abs(cpa.distance_m - planned) < 2.0, (planned, cpa)
    assert abs(cpa.t_s - r.plan.t_cpa_s) < 0.5
    first = r.t_s <= 1.0
    for traj, v in ((r.own, r.plan.own_airspeed_mps), (r.intruder, r.plan.intruder_airspeed_mps)):
        assert np.abs(traj.airspeed_mps[first] - v).max() < 0.5, traj.name


@pytest.mark.slow
def test_turbulence_intensity_is_the_requested_one_at_120m():
    """MIL-F-8785C below 1000 ft (the oracle): sigma_w = the requested gust rms (W20 = 10 sigma),
    sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h_ft)^0.4 = 1.32 sigma_w at 120 m; measured on
    JSBSim's turbulence at the own aircraft over 3 x 600 s."""
    from sim.flight.flight import FT

    sc = scenario_from_dict({"name": "sig", "duration_s": 600.0, "atmosphere": {"turbulence": "milspec", "turbulence_sigma_mps": 1.0}})
    samples = []
    for seed in (1, 2, 3):
        fly_open_loop(sc, seed, record_every=12, on_tick=lambda f: samples.append(
            (f.own.fdm["atmosphere/turb-north-fps"], f.own.fdm["atmosphere/turb-east-fps"], f.own.fdm["atmosphere/turb-down-fps"])))
    rms = np.sqrt(np.mean((np.array(samples) * FT) ** 2, axis=0))
    sigma_u = 1.0 / (0.177 + 0.000823 * 120.0 / FT) ** 0.4
    assert rms[2] == pytest.approx(1.0, rel=0.10)
    assert math.hypot(rms[0], rms[1]) / math.sqrt(2.0) == pytest.approx(sigma_u, rel=0.15)


def _turbulent(atmosphere: dict, terrain_m: float = 0.0, seed: int = 5):
    sc = scenario_from_dict({"name": "turb", "duration_s": 20.0, "geometry": {"terrain_altitude_m": terrain_m},
                             "atmosphere": {"turbulence": "milspec", **atmosphere}})
    r = fly_open_loop(sc, seed, record_every=12)
    assert r.diverged is None
    return np.concatenate([r.own.pos_ned_m, r.intruder.pos_ned_m])


@pytest.mark.slow
def test_each_turbulence_parameter_acts_where_it_is_accepted():
    """At 120 m the 20 ft wind and the gust rms change the flight (and sigma is W20 / 10 exactly);
    above 2000 ft ASL the severity does. Where a parameter would be inert the schema rejects it
    (tests/test_scenario.py)."""
    a, b = _turbulent({"wind_at_20ft_mps": 4.0}), _turbulent({"wind_at_20ft_mps": 8.0})
    assert np.abs(a - b).max() > 1.0
    c, d = _turbulent({"turbulence_sigma_mps": 0.4}), _turbulent({"turbulence_sigma_mps": 1.0})
    assert np.abs(c - d).max() > 1.0
    assert np.array_equal(a, c)  # sigma 0.4 m/s is W20 = 4 m/s
    hi1, hi5 = _turbulent({"turbulence_severity": 1}, terrain_m=1000.0), _turbulent({"turbulence_severity": 5}, terrain_m=1000.0)
    assert np.abs(hi1 - hi5).max() > 1.0
