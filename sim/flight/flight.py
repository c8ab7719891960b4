"""Flight: JSBSim aircraft, the pair of them on the integer tick clock, open-loop flights.

* :class:`Aircraft` wraps one ``jsbsim.FGFDMExec``: initialised from a start position NED
  (relative to the encounter origin on the terrain), course and airspeed, trimmed so it is
  in steady flight from t = 0, with the steady wind and turbulence set so that they survive
  ``run_ic`` and the trim, and its own turbulence seed.
* :class:`Flight` builds both aircraft and their autopilots from a scenario, an encounter
  plan and a seed, and steps them together: ``t = tick * dt``; the autopilots run every
  ``fdm_hz / control_hz`` ticks.
* :func:`fly_open_loop` flies a whole scenario on the tracks and returns arrays.

Units: metres, m/s, radians (frames in sim/core/frames.py). JSBSim's own output is routed to
the ``logging`` logger ``sim.flight.flight.jsbsim`` (debug level): the library never prints.
No module state: any number of flights coexist in one process.
"""

from __future__ import annotations

import logging
import math
import operator
from dataclasses import dataclass, field
from typing import Callable

import jsbsim
import numpy as np

from aircraft import AIRCRAFT_DIR, AirframeLimits, airframe_limits

from sim.flight.autopilot import Autopilot, ControlCommand, TrimPoint, Track, gains_for
from sim.scenario import AtmosphereConfig, EncounterPlan, Scenario, plan_encounter, wind_ned_mps, wind_triangle
from sim.core.camera import silhouette_vertices
from sim.core.frames import rot_ned_from_body
from sim.core.state import AircraftState
from sim.flight.navigation import NavigationError, navigation_seeds

__all__ = [
    "REF_LAT_DEG",
    "REF_LON_DEG",
    "FT",
    "Aircraft",
    "Flight",
    "Trajectory",
    "FlightResult",
    "turbulence_seeds",
    "fly_open_loop",
    "lowest_point_height_m",
    "ned_to_geodetic",
    "geodetic_to_ned",
]

log = logging.getLogger(__name__)
_jsb_log = logging.getLogger(__name__ + ".jsbsim")

#: metres per foot (JSBSim's properties are mostly in feet)
FT = 0.3048
#: Reference point of the flat-earth NED frame (any fixed point works; the encounters span
#: a few km, so the local-tangent approximation is good to centimetres).
REF_LAT_DEG = 47.0
REF_LON_DEG = 8.0
_WGS84_A = 6378137.0
_WGS84_E2 = 6.69437999014e-3
#: Stream key of the turbulence seeds in the encounter's SeedSequence (see turbulence_seeds).
_TURBULENCE_STREAM = 0x7475726


def _radii(lat_rad: float) -> tuple[float, float]:
    """Meridian and prime-vertical radii of curvature (m) of WGS84 at a latitude."""
    s2 = math.sin(lat_rad) ** 2
    w = math.sqrt(1.0 - _WGS84_E2 * s2)
    return _WGS84_A * (1.0 - _WGS84_E2) / w**3, _WGS84_A / w


def ned_to_geodetic(north_m: float, east_m: float, h_asl_m: float, ref_lat_deg: float = REF_LAT_DEG, ref_lon_deg: float = REF_LON_DEG) -> tuple[float, float]:
    """Flat-earth (local tangent) NED offsets to geodetic latitude and longitude (rad)."""
    lat0, lon0 = math.radians(ref_lat_deg), math.radians(ref_lon_deg)
    rm, rn = _radii(lat0)
    return lat0 + north_m / (rm + h_asl_m), lon0 + east_m / ((rn + h_asl_m) * math.cos(lat0))


def geodetic_to_ned(lat_rad: float, lon_rad: float, h_asl_m: float, ref_lat_deg: float = REF_LAT_DEG, ref_lon_deg: float = REF_LON_DEG) -> tuple[float, float]:
    """Inverse of :func:`ned_to_geodetic`: (north, east) in metres."""
    lat0, lon0 = math.radians(ref_lat_deg), math.radians(ref_lon_deg)
    rm, rn = _radii(lat0)
    return (lat_rad - lat0) * (rm + h_asl_m), (lon_rad - lon0) * (rn + h_asl_m) * math.cos(lat0)


class _LoggingBridge(jsbsim.FGLogger):
    """JSBSim logger that forwards its messages to Python logging instead of the console."""

    def __init__(self) -> None:
        super().__init__()
        self._buf: list[str] = []

    def set_level(self, level) -> None:
        pass

    def file_location(self, filename, line) -> None:
        pass

    def format(self, fmt) -> None:
        pass

    def message(self, msg) -> None:
        self._buf.append(str(msg))

    def flush(self) -> None:
        if self._buf:
            text = "".join(self._buf).strip()
            self._buf.clear()
            if text:
                _jsb_log.debug("%s", text)


def _quiet_jsbsim() -> None:
    # JSBSim's logger is per thread; installing the bridge again is harmless.
    jsbsim.set_logger(_LoggingBridge())


def turbulence_seeds(seed: int | np.random.SeedSequence) -> tuple[int, int]:
    """JSBSim turbulence seeds (own, intruder) of an encounter seed.

    Derived from a fixed spawn key below the encounter's SeedSequence, so they do not
    depend on how many other streams were spawned from it, and differ between aircraft.
    """
    ss = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(int(seed))
    out = []
    for i in range(2):
        child = np.random.SeedSequence(ss.entropy, spawn_key=(*ss.spawn_key, _TURBULENCE_STREAM, i))
        out.append(int(child.generate_state(1, dtype=np.uint32)[0] & 0x7FFFFFFF) or 1)
    return out[0], out[1]


# Properties read every tick, in the order of Aircraft._raw().
_STATE_PROPS = (
    "position/lat-geod-rad",
    "position/long-gc-rad",
    "position/h-sl-meters",
    "velocities/v-north-fps",
    "velocities/v-east-fps",
    "velocities/v-down-fps",
    "attitude/phi-rad",
    "attitude/theta-rad",
    "attitude/psi-rad",
    "velocities/p-rad_sec",
    "velocities/q-rad_sec",
    "velocities/r-rad_sec",
    "velocities/vt-fps",
    "aero/alpha-rad",
    "aero/beta-rad",
    "fcs/elevator-cmd-norm",
    "fcs/aileron-cmd-norm",
    "fcs/rudder-cmd-norm",
    "fcs/throttle-cmd-norm",
)
#: The state properties read from JSBSim every tick: all but the four commands.
_N_READ = len(_STATE_PROPS) - 4


class Aircraft:
    """One JSBSim aircraft in the encounter's NED frame.

    ``start_ned_m`` is relative to the encounter origin on the terrain (``-start[2]`` is the
    height above terrain), ``course_rad`` the ground course to fly (the heading is crabbed
    into a steady wind), ``airspeed_mps`` the true airspeed. The model is trimmed (JSBSim
    full trim: straight, wings-level, level flight) before t = 0; turbulence is switched
    on after the trim, seeded with ``turbulence_seed``.
    """

    #: Below this height above terrain (m) of the centre of gravity the flight counts as a
    #: ground contact; so does any vertex of the airframe's geometry at or below the terrain.
    GROUND_HEIGHT_M = 1.0
    #: Stall: angle of attack beyond alpha_stall + this margin (deg), or airspeed below
    #: this fraction of the stall speed.
    STALL_ALPHA_MARGIN_DEG = 6.0
    STALL_SPEED_FRACTION = 0.75

    def __init__(
        self,
        name: str,
        start_ned_m: np.ndarray,
        course_rad: float,
        airspeed_mps: float,
        *,
        terrain_altitude_m: float = 0.0,
        fdm_hz: float = 120.0,
        atmosphere: AtmosphereConfig | None = None,
        turbulence_seed: int = 1,
        ref_lat_deg: float = REF_LAT_DEG,
        ref_lon_deg: float = REF_LON_DEG,
    ):
        self.name = name
        self.limits: AirframeLimits = airframe_limits(name)
        self.terrain_altitude_m = float(terrain_altitude_m)
        self.dt_s = 1.0 / float(fdm_hz)
        self.ref = (float(ref_lat_deg), float(ref_lon_deg))
        self.turbulence_seed = int(turbulence_seed)
        self.tick = 0
        _quiet_jsbsim()
        fdm = jsbsim.FGFDMExec(str(AIRCRAFT_DIR.parent), None)
        fdm.set_debug_level(0)
        fdm.disable_output()
        if not fdm.load_model(name):
            raise RuntimeError(f"JSBSim could not load aircraft {name!r} from {AIRCRAFT_DIR}")
        fdm.set_dt(self.dt_s)
        self.fdm = fdm
        self._n_engines = self.limits.engines

        start = np.asarray(start_ned_m, dtype=float)
        h_asl = self.terrain_altitude_m - start[2]
        lat, lon = ned_to_geodetic(start[0], start[1], h_asl, *self.ref)
        wind = wind_ned_mps(atmosphere)
        self.wind_ned_mps = wind
        # Crab: the heading whose air velocity plus the wind makes good the course.
        try:
            heading, _ = wind_triangle(course_rad, airspeed_mps, wind)
        except ValueError as exc:
            raise RuntimeError(f"{name}: {exc}") from None
        fdm["ic/lat-geod-rad"] = lat
        fdm["ic/long-gc-rad"] = lon
        fdm["ic/terrain-elevation-ft"] = self.terrain_altitude_m / FT
        fdm["ic/h-sl-ft"] = h_asl / FT
        fdm["ic/psi-true-rad"] = heading
        fdm["ic/vt-fps"] = airspeed_mps / FT
        fdm["ic/gamma-rad"] = 0.0
        fdm["atmosphere/turb-type"] = 0
        if not fdm.run_ic():
            raise RuntimeError(f"{name}: JSBSim run_ic failed")
        for i in range(self._n_engines):
            fdm[f"propulsion/engine[{i}]/set-running"] = 1
        # Trim in still air. A steady uniform wind changes nothing relative to the air mass,
        # so the still-air trim at the crab heading is the trim in the wind; JSBSim's own
        # full trim in wind would instead hold the ground track with sideslip (its heading
        # maintenance axis trims beta), and run_ic resets a wind set before the trim.
        try:
            fdm.do_trim(1)
        except jsbsim.TrimFailureError as exc:
            raise RuntimeError(f"{name}: JSBSim could not trim at {airspeed_mps} m/s") from exc
        # Move the trim from the trim inputs into the commands the autopilot drives.
        ele = fdm["fcs/pitch-trim-cmd-norm"] + fdm["fcs/elevator-cmd-norm"]
        ail = fdm["fcs/roll-trim-cmd-norm"] + fdm["fcs/aileron-cmd-norm"]
        rud = fdm["fcs/yaw-trim-cmd-norm"] + fdm["fcs/rudder-cmd-norm"]
        thr = fdm["fcs/throttle-cmd-norm"]
        if np.any(wind != 0.0):
            self._add_wind(wind)
        for prop in ("pitch", "roll", "yaw"):
            fdm[f"fcs/{prop}-trim-cmd-norm"] = 0.0
        fdm["fcs/elevator-cmd-norm"] = ele
        fdm["fcs/aileron-cmd-norm"] = ail
        fdm["fcs/rudder-cmd-norm"] = rud
        for i in range(self._n_engines):
            fdm[f"fcs/throttle-cmd-norm[{i}]"] = thr
        self.trim = TrimPoint(
            airspeed_mps=fdm["velocities/vt-fps"] * FT,
            alpha_rad=fdm["aero/alpha-rad"],
            theta_rad=fdm["attitude/theta-rad"],
            elevator_norm=ele,
            aileron_norm=ail,
            rudder_norm=rud,
            throttle_norm=thr,
            elevator_rad=fdm["fcs/elevator-pos-rad"],
        )
        self._set_turbulence(atmosphere)
        pm = fdm.get_property_manager()
        self._nodes = [pm.get_node(p) for p in _STATE_PROPS]
        self._set_nodes = [pm.get_node(p) for p in ("fcs/elevator-cmd-norm", "fcs/aileron-cmd-norm", "fcs/rudder-cmd-norm")]
        self._thr_nodes = [pm.get_node(f"fcs/throttle-cmd-norm[{i}]") for i in range(self._n_engines)]
        # The airframe's shape for the ground check (the models have no JSBSim contact points):
        # its rendering geometry's vertices, and their largest distance from the CG, above
        # which no vertex can reach the terrain.
        self._vertices_body_m = silhouette_vertices(name)
        self._reach_m = float(np.sqrt((self._vertices_body_m ** 2).sum(axis=1)).max())
        # Hot-path caches: bound property getters/setters and the flat-earth constants of
        # geodetic_to_ned (the same values it computes, so raw() is bit-identical to it).
        # The state properties but the last four, the commands: those are the values this
        # object set (a double property reads back the value written), kept in ``_cmd``.
        self._getters = [n.get_double_value for n in self._nodes[:_N_READ]]
        self._cmd = tuple(n.get_double_value() for n in self._nodes[_N_READ:])
        self._setters = [n.set_double_value for n in self._set_nodes]
        self._thr_setters = [n.set_double_value for n in self._thr_nodes]
        self._run = fdm.run
        lat0, lon0 = math.radians(self.ref[0]), math.radians(self.ref[1])
        rm, rn = _radii(lat0)
        self._geo = (lat0, lon0, rm, rn, math.cos(lat0))
        # raw() of the current tick, reused until the next step or control change (the
        # loop, the autopilot, the recorder and the divergence check read the same tick).
        self._raw: list[float] | None = None
        self._raw_tick = -1
        self._ready = True

    def _add_wind(self, wind: np.ndarray) -> None:
        """Put the still-air trim into the steady wind: the same attitude, body rates and
        air-relative velocity, with the ground velocity = air velocity + wind.

        A second run_ic from the trimmed state (the propeller speed and the control
        commands survive it; they are restored anyway), then the wind, then one model
        evaluation without integration so that the t = 0 outputs (airspeed, alpha, ...)
        are those in the wind.
        """
        fdm = self.fdm
        names = ("fcs/elevator-cmd-norm", "fcs/aileron-cmd-norm", "fcs/rudder-cmd-norm",
                 "fcs/pitch-trim-cmd-norm", "fcs/roll-trim-cmd-norm", "fcs/yaw-trim-cmd-norm")
        controls = {k: fdm[k] for k in names}
        throttle = [fdm[f"fcs/throttle-cmd-norm[{i}]"] for i in range(self._n_engines)]
        v_air = [fdm[f"velocities/v-{a}-fps"] for a in ("north", "east", "down")]
        # Attitude first: JSBSim keeps the NED velocity set after it.
        for a in ("phi", "theta"):
            fdm[f"ic/{a}-rad"] = fdm[f"attitude/{a}-rad"]
        fdm["ic/psi-true-rad"] = fdm["attitude/psi-rad"]
        for a in ("p", "q", "r"):
            fdm[f"ic/{a}-rad_sec"] = fdm[f"velocities/{a}-rad_sec"]
        for a, v, w in zip(("vn", "ve", "vd"), v_air, wind):
            fdm[f"ic/{a}-fps"] = v + w / FT
        if not fdm.run_ic():
            raise RuntimeError(f"{self.name}: JSBSim run_ic failed")
        for k, v in controls.items():
            fdm[k] = v
        for i, v in enumerate(throttle):
            fdm[f"fcs/throttle-cmd-norm[{i}]"] = v
        fdm["atmosphere/wind-north-fps"] = wind[0] / FT
        fdm["atmosphere/wind-east-fps"] = wind[1] / FT
        fdm["atmosphere/wind-down-fps"] = wind[2] / FT
        fdm.suspend_integration()
        fdm.run()
        fdm.resume_integration()

    def _set_turbulence(self, atmosphere: AtmosphereConfig | None) -> None:
        fdm = self.fdm
        fdm["atmosphere/randomseed"] = self.turbulence_seed
        if atmosphere is None or atmosphere.turbulence == "none":
            fdm["atmosphere/turb-type"] = 0
            return
        fdm["atmosphere/turb-type"] = 3 if atmosphere.turbulence == "milspec" else 4
        fdm["atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps"] = atmosphere.milspec_wind_at_20ft_mps() / FT
        fdm["atmosphere/turbulence/milspec/severity"] = atmosphere.milspec_severity()

    @property
    def t_s(self) -> float:
        """Simulation time (s) on the integer clock."""
        return self.tick * self.dt_s

    def step(self) -> None:
        """Advance one FDM tick."""
        self._run()
        self.tick += 1

    def invalidate(self) -> None:
        """Forget the cached state of this tick: call after writing JSBSim properties
        directly (``aircraft.fdm[...] = ...``) between two steps."""
        self._raw_tick = -1
        self._cmd = tuple(n.get_double_value() for n in self._nodes[_N_READ:])

    def set_controls(self, elevator_norm: float | None = None, aileron_norm: float | None = None, rudder_norm: float | None = None, throttle_norm: float | None = None) -> None:
        """Set the normalised JSBSim commands (None leaves one unchanged); throttle on all engines."""
        self._raw_tick = -1
        cmd = list(self._cmd)
        for i, (setter, v) in enumerate(zip(self._setters, (elevator_norm, aileron_norm, rudder_norm))):
            if v is not None:
                setter(float(v))
                cmd[i] = float(v)
        if throttle_norm is not None:
            for setter in self._thr_setters:
                setter(float(throttle_norm))
            cmd[3] = float(throttle_norm)
        self._cmd = tuple(cmd)

    def apply(self, cmd: ControlCommand) -> None:
        """Set the commands of an autopilot output."""
        self.set_controls(cmd.elevator_norm, cmd.aileron_norm, cmd.rudder_norm, cmd.throttle_norm)

    def apply_values(self, cmd: tuple[float, float, float, float]) -> None:
        """Set (elevator, aileron, rudder, throttle), all given (the flight's hot path)."""
        self._raw_tick = -1
        s = self._setters
        s[0](cmd[0])
        s[1](cmd[1])
        s[2](cmd[2])
        for setter in self._thr_setters:
            setter(cmd[3])
        self._cmd = cmd

    def _raw_cached(self) -> list[float]:
        """raw() of this tick, shared: read-only for the caller."""
        if self._raw_tick != self.tick:
            v = list(map(operator.call, self._getters))  # the getters called in C, no comprehension frame
            h = v[2]
            lat0, lon0, rm, rn, clat0 = self._geo
            # geodetic_to_ned(v[0], v[1], h, *self.ref), inlined with its constants.
            c = self._cmd
            self._raw = [(v[0] - lat0) * (rm + h), (v[1] - lon0) * (rn + h) * clat0, self.terrain_altitude_m - h,
                         v[3] * FT, v[4] * FT, v[5] * FT, v[6], v[7], v[8], v[9], v[10], v[11], v[12] * FT, v[13], v[14], c[0], c[1], c[2], c[3]]
            self._raw_tick = self.tick
        return self._raw

    def raw(self) -> list[float]:
        """The state as a flat list of floats (SI, NED relative to the origin), in the order
        pos NED (3), vel NED (3), euler (3), body rates (3), airspeed, alpha, beta, controls (4)."""
        return list(self._raw_cached())

    def state(self) -> AircraftState:
        """The current :class:`AircraftState`."""
        r = self._raw_cached()
        # One array for the four vectors (views of it, read-only: a state is a snapshot).
        a = np.array(r[0:12])
        a.flags.writeable = False
        return AircraftState.make(
            t_s=self.t_s,
            pos_ned_m=a[0:3],
            vel_ned_mps=a[3:6],
            euler_rad=a[6:9],
            rates_body_radps=a[9:12],
            airspeed_mps=r[12],
            alpha_rad=r[13],
            beta_rad=r[14],
            controls=(r[15], r[16], r[17], r[18]),
        )

    def lowest_point_height_m(self) -> float:
        """Height above the terrain (m) of the airframe's lowest point in the current attitude
        (:func:`lowest_point_height_m` of its geometry's vertices)."""
        r = self._raw_cached()
        return lowest_point_height_m(self._vertices_body_m, -r[2], r[6], r[7], r[8])

    def diverged_reason(self) -> str | None:
        """None while flying normally, else ``"nan"``, ``"ground"`` (the CG below
        :attr:`GROUND_HEIGHT_M`, or any point of the airframe at or below the terrain) or ``"stall"``."""
        r = self._raw_cached()
        # A sum is finite only if every term is (NaN and inf propagate; flight states are far
        # from overflowing it): one call instead of one per value while flying normally.
        if not math.isfinite(sum(r)) and not all(map(math.isfinite, r)):
            return "nan"
        height = -r[2]
        if height < self.GROUND_HEIGHT_M or (height <= self._reach_m and self.lowest_point_height_m() <= 0.0):
            return "ground"
        if math.degrees(r[13]) > self.limits.alpha_stall_deg + self.STALL_ALPHA_MARGIN_DEG or r[12] < self.STALL_SPEED_FRACTION * self.limits.stall_speed_mps:
            return "stall"
        return None


@dataclass(frozen=True)
class Trajectory:
    """Recorded states of one aircraft, one row per recorded tick (SI, frames as AircraftState)."""

    name: str
    t_s: np.ndarray
    pos_ned_m: np.ndarray
    vel_ned_mps: np.ndarray
    euler_rad: np.ndarray
    rates_body_radps: np.ndarray
    airspeed_mps: np.ndarray
    alpha_rad: np.ndarray
    beta_rad: np.ndarray
    controls: np.ndarray  # (n, 4): elevator, aileron, rudder, throttle (normalised)
    mode: np.ndarray  # (n,) 0 = track, 1 = bank

    @staticmethod
    def from_rows(name: str, t_s: np.ndarray, rows: np.ndarray, mode: np.ndarray) -> "Trajectory":
        return Trajectory(
            name=name,
            t_s=t_s,
            pos_ned_m=rows[:, 0:3],
            vel_ned_mps=rows[:, 3:6],
            euler_rad=rows[:, 6:9],
            rates_body_radps=rows[:, 9:12],
            airspeed_mps=rows[:, 12],
            alpha_rad=rows[:, 13],
            beta_rad=rows[:, 14],
            controls=rows[:, 15:19],
            mode=mode,
        )


@dataclass(frozen=True)
class FlightResult:
    """An open-loop (or hooked) flight of both aircraft.

    ``diverged`` is None, or e.g. ``"own: stall"``: the flight was cut short at that tick
    (``terminated`` then), else it ran the full ``duration_s`` (``truncated`` by the time limit).
    """

    own: Trajectory
    intruder: Trajectory
    diverged: str | None
    duration_s: float
    turbulence_seeds: tuple[int, int]
    own_trim: TrimPoint
    intruder_trim: TrimPoint
    plan: EncounterPlan = field(repr=False)

    @property
    def t_s(self) -> np.ndarray:
        return self.own.t_s


class Flight:
    """Both aircraft and their autopilots, stepped together on the integer tick clock.

    ``seed`` (an int or the encounter's SeedSequence; default ``scenario.seed``) gives the
    two turbulence seeds (:func:`turbulence_seeds`). The autopilots start in track mode on
    the planned straight tracks; avoidance may call ``flight.own_autopilot.command_bank(rad)``
    and ``.resume_track()`` between steps.
    """

    def __init__(self, scenario: Scenario, seed: int | np.random.SeedSequence | None = None, plan: EncounterPlan | None = None):
        self.scenario = scenario
        self.plan = plan if plan is not None else plan_encounter(scenario)
        rates = scenario.rates
        rates.validate()
        self.dt_s = 1.0 / rates.fdm_hz
        self.control_ticks = rates.ticks(rates.control_hz)
        self.tick = 0
        self.turbulence_seeds = turbulence_seeds(scenario.seed if seed is None else seed)
        p = self.plan
        atm = scenario.atmosphere
        terrain = p.terrain_altitude_m
        ctrl_dt = self.control_ticks * self.dt_s
        # Navigation errors (None: the autopilot flies on the true position). Each aircraft
        # starts where its sensed position is on the planned track, as if it had been flying it.
        nav_seeds = navigation_seeds(scenario.seed if seed is None else seed)
        self.own_nav = self._navigation(scenario.own, ctrl_dt, nav_seeds[0])
        self.intruder_nav = self._navigation(scenario.intruder, ctrl_dt, nav_seeds[1])
        own_start = p.own_start_ned_m - (self.own_nav.value if self.own_nav else 0.0)
        intruder_start = p.intruder_start_ned_m - (self.intruder_nav.value if self.intruder_nav else 0.0)
        self.own = Aircraft(scenario.own.aircraft, own_start, p.own_course_rad, p.own_airspeed_mps,
                            terrain_altitude_m=terrain, fdm_hz=rates.fdm_hz, atmosphere=atm, turbulence_seed=self.turbulence_seeds[0])
        self.intruder = Aircraft(scenario.intruder.aircraft, intruder_start, p.intruder_course_rad, p.intruder_airspeed_mps,
                                 terrain_altitude_m=terrain, fdm_hz=rates.fdm_hz, atmosphere=atm, turbulence_seed=self.turbulence_seeds[1])
        self.own_autopilot = self._autopilot(self.own, scenario.own.bank_limit_deg, p.own_start_ned_m, p.own_course_rad, p.own_airspeed_mps, ctrl_dt)
        self.intruder_autopilot = self._autopilot(self.intruder, scenario.intruder.bank_limit_deg, p.intruder_start_ned_m, p.intruder_course_rad, p.intruder_airspeed_mps, ctrl_dt,
                                                  climb_gradient=p.intruder_climb_gradient)

    @staticmethod
    def _navigation(cfg, dt_s: float, seed: np.random.SeedSequence) -> NavigationError | None:
        if cfg.nav_error_horizontal_m == 0.0 and cfg.nav_error_vertical_m == 0.0:
            return None
        return NavigationError(cfg.nav_error_horizontal_m, cfg.nav_error_vertical_m, cfg.nav_error_tau_s, dt_s, seed)

    @staticmethod
    def _autopilot(ac: Aircraft, bank_limit_deg: float | None, start: np.ndarray, course: float, airspeed: float, dt_s: float,
                   climb_gradient: float = 0.0) -> Autopilot:
        limit = math.radians(bank_limit_deg if bank_limit_deg is not None else ac.limits.bank_limit_deg)
        track = Track(point_ned_m=np.asarray(start, dtype=float), course_rad=course, height_m=float(-start[2]), airspeed_mps=airspeed,
                      climb_gradient=climb_gradient)
        gains = gains_for(ac.name)
        gains = gains.__class__(**{**gains.__dict__, "surface_rate_per_s": ac.limits.surface_rate_limit_dps / ac.limits.surface_limit_deg})
        return Autopilot(gains, ac.trim, track, dt_s, limit)

    @property
    def t_s(self) -> float:
        return self.tick * self.dt_s

    def step(self) -> None:
        """One FDM tick of both aircraft; the autopilots act first on control ticks."""
        self.advance(1)

    def advance(self, n_ticks: int) -> None:
        """``n_ticks`` FDM ticks: the same as that many calls of :meth:`step` (the closed loop
        steps through the ticks between its events with one call)."""
        own, intr = self.own, self.intruder
        run_own, run_intr = own._run, intr._run
        ct = self.control_ticks
        tick = self.tick
        for _ in range(n_ticks):
            if tick % ct == 0:
                self._control()
            run_own()
            own.tick += 1
            run_intr()
            intr.tick += 1
            tick += 1
        self.tick = tick

    def _control(self) -> None:
        """The autopilots' commands of this control tick, from this tick's states."""
        own, intr = self.own, self.intruder
        if self.own_nav is None and self.intruder_nav is None:
            own.apply_values(self.own_autopilot.update_raw(own._raw_cached()))
            intr.apply_values(self.intruder_autopilot.update_raw(intr._raw_cached()))
            return
        for ac, ap, nav in ((own, self.own_autopilot, self.own_nav), (intr, self.intruder_autopilot, self.intruder_nav)):
            raw = ac._raw_cached()
            if nav is not None:
                raw = nav.sensed(raw)
                nav.step()
            ac.apply_values(ap.update_raw(raw))

    def diverged_reason(self) -> str | None:
        """None, or ``"own: <reason>"`` / ``"intruder: <reason>"``."""
        for label, ac in (("own", self.own), ("intruder", self.intruder)):
            reason = ac.diverged_reason()
            if reason is not None:
                return f"{label}: {reason}"
        return None


def lowest_point_height_m(vertices_body_m: np.ndarray, height_m: float, phi_rad: float, theta_rad: float, psi_rad: float) -> float:
    """Height above the terrain (m) of the lowest of an airframe's body-axes vertices (m, (N, 3),
    e.g. :func:`sim.core.camera.silhouette_vertices`) when its centre of gravity is ``height_m``
    above the terrain in the attitude (phi, theta, psi)."""
    down = vertices_body_m @ rot_ned_from_body(phi_rad, theta_rad, psi_rad)[2]
    return height_m - float(down.max())


def fly_open_loop(
    scenario: Scenario,
    seed: int | np.random.SeedSequence | None = None,
    progress: Callable[[float], None] | None = None,
    *,
    on_tick: Callable[[Flight], None] | None = None,
    record_every: int = 1,
    check_every: int = 12,
) -> FlightResult:
    """Fly the whole scenario with both autopilots on their tracks and record the states.

    ``on_tick(flight)`` (optional) is called before every tick (e.g. to command the own
    aircraft's bank); ``progress(fraction)`` about once per simulated second; the state is
    recorded every ``record_every`` ticks starting at t = 0 and divergence checked every
    ``check_every`` ticks (the flight stops at the first divergence).
    """
    flight = Flight(scenario, seed)
    n_ticks = int(round(scenario.duration_s / flight.dt_s))
    n_rec = n_ticks // record_every + 1
    rows = np.empty((2, n_rec, len(_STATE_PROPS)))
    modes = np.zeros((2, n_rec), dtype=np.int8)
    ticks = np.empty(n_rec, dtype=np.int64)
    progress_ticks = max(1, int(round(1.0 / flight.dt_s)))
    diverged = None
    k = 0
    own, intr = flight.own, flight.intruder
    for tick in range(n_ticks + 1):
        if tick % record_every == 0:
            rows[0, k] = own._raw_cached()
            rows[1, k] = intr._raw_cached()
            modes[0, k] = flight.own_autopilot.mode == "bank"
            modes[1, k] = flight.intruder_autopilot.mode == "bank"
            ticks[k] = tick
            k += 1
        if tick % check_every == 0:
            diverged = flight.diverged_reason()
            if diverged is not None:
                log.info("flight stopped at t = %.2f s: %s", flight.t_s, diverged)
                break
        if tick == n_ticks:
            break
        if on_tick is not None:
            on_tick(flight)
        flight.step()
        if progress is not None and tick % progress_ticks == 0:
            progress(tick / n_ticks)
    t = ticks[:k] * flight.dt_s
    return FlightResult(
        own=Trajectory.from_rows(own.name, t, rows[0, :k], modes[0, :k]),
        intruder=Trajectory.from_rows(intr.name, t, rows[1, :k], modes[1, :k]),
        diverged=diverged,
        duration_s=float(t[-1]) if k else 0.0,
        turbulence_seeds=flight.turbulence_seeds,
        own_trim=own.trim,
        intruder_trim=intr.trim,
        plan=flight.plan,
    )
