"""Autopilot: pure control laws plus a small stateful :class:`Autopilot`.

JSBSim does the flying; the autopilot only sets its normalised control inputs
(``fcs/elevator-cmd-norm``, ``aileron``, ``rudder`` in [-1, 1], ``throttle`` in [0, 1]).
Sign conventions are JSBSim's and those of the shipped models: positive elevator is
trailing edge down (nose down), positive aileron rolls right, positive rudder yaws the
nose left. Angles are radians, distances metres, speeds m/s.

Loop structure (gains in :class:`AutopilotGains`, per airframe in ``aircraft/<name>/<name>.toml``
under ``[autopilot]``; docs/flight.md explains the choice):

* lateral: track (point + course) --vector field--> course command --> bank command
  (limited to the bank limit) --PI + rate damping--> aileron; in ``"bank"`` mode the bank
  command comes from outside (avoidance) instead;
* directional: PI sideslip suppression (turn coordination) and a yaw damper on the rudder;
* longitudinal: altitude --PI + climb-rate damping--> pitch command (plus a turn
  feed-forward) --P + pitch-rate damping--> elevator; airspeed --PI--> throttle; a track
  with a ``climb_gradient`` commands a height growing along it (a straight climb or descent)
  and damps the climb rate towards the path's;
* every surface command is slew-limited to the airframe's surface rate limit.

Every law is a pure function of its inputs; integrator states are passed in and the new
state is returned, so the laws are testable without JSBSim.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np

from sim.core.frames import wrap_pi
from sim.core.state import AircraftState

__all__ = [
    "AutopilotGains",
    "ControlCommand",
    "TrimPoint",
    "Track",
    "gains_for",
    "pi_step",
    "slew",
    "cross_track_error",
    "vector_field_course",
    "course_to_bank",
    "bank_to_aileron",
    "sideslip_to_rudder",
    "altitude_to_pitch",
    "pitch_to_elevator",
    "airspeed_to_throttle",
    "Autopilot",
]

G_MPS2 = 9.80665


@dataclass(frozen=True)
class AutopilotGains:
    """Gains of all loops. Units: command (normalised) per unit of the error named."""

    # Roll: aileron_norm = k_phi (phi_c - phi) + ki_phi * int(phi_c - phi) - kd_p p
    k_phi_per_rad: float = 1.0
    ki_phi_per_rad_s: float = 0.3
    kd_p_per_radps: float = 0.02
    # Course: bank = atan(V k_chi (chi_c - chi) / g)
    k_chi_per_s: float = 0.35
    # Vector field: chi_c = chi_path - chi_inf (2/pi) atan(k_path e_y)
    chi_inf_rad: float = math.radians(60.0)
    k_path_per_m: float = 0.03
    # Rudder: rudder_norm = -k_beta beta - ki_beta int(beta) + k_r (r - r_turn)
    k_beta_per_rad: float = 2.0
    ki_beta_per_rad_s: float = 2.0
    k_r_per_radps: float = 0.05
    # Altitude: theta_c = theta_trim + k_h e_h + ki_h int(e_h) - k_hdot hdot + turn feed-forward
    k_h_rad_per_m: float = 0.03
    ki_h_rad_per_m_s: float = 0.006
    k_hdot_rad_per_mps: float = 0.03
    theta_limit_rad: float = math.radians(15.0)
    alpha_per_g_rad: float = 0.08
    # Pitch: elevator_norm = de_trim - k_theta (theta_c - theta) + kd_q q
    k_theta_per_rad: float = 2.0
    kd_q_per_radps: float = 0.08
    # Airspeed: throttle = thr_trim + k_v e_v + ki_v int(e_v)
    k_v_per_mps: float = 0.1
    ki_v_per_m: float = 0.04
    # Surface slew limit (normalised units per second): 150 deg/s over a 25 deg travel.
    surface_rate_per_s: float = 6.0


@dataclass(frozen=True)
class ControlCommand:
    """Normalised JSBSim commands."""

    elevator_norm: float
    aileron_norm: float
    rudder_norm: float
    throttle_norm: float


@dataclass(frozen=True)
class TrimPoint:
    """A trimmed straight-and-level flight condition (normalised controls)."""

    airspeed_mps: float
    alpha_rad: float
    theta_rad: float
    elevator_norm: float
    aileron_norm: float
    rudder_norm: float
    throttle_norm: float
    elevator_rad: float


@dataclass(frozen=True)
class Track:
    """A straight line through ``point_ned_m`` along ``course_rad``, flown at a height and airspeed."""

    point_ned_m: np.ndarray
    course_rad: float
    height_m: float
    airspeed_mps: float
    #: Height gained per metre flown along the course from ``point_ned_m`` (0: level). The
    #: height command is ``height_m + climb_gradient * s`` (s the along-track distance), a
    #: straight climbing or descending 3D line, flown at the climb rate ``climb_gradient * V_g``.
    climb_gradient: float = 0.0


def gains_for(name: str) -> AutopilotGains:
    """Gains of an airframe: the defaults overridden by its toml ``[autopilot]`` table."""
    from aircraft import airframe_table

    table: dict[str, Any] = airframe_table(name, "autopilot")
    known = {f.name for f in fields(AutopilotGains)}
    unknown = set(table) - known
    if unknown:
        raise ValueError(f"aircraft/{name}/{name}.toml: [autopilot]: unknown gains {sorted(unknown)}")
    return replace(AutopilotGains(), **{k: float(v) for k, v in table.items()})


def pi_step(error: float, integ: float, kp: float, ki: float, dt_s: float, lo: float, hi: float, bias: float = 0.0):
    """One PI step with conditional-integration anti-windup.

    Returns ``(u, integ_new)`` with ``u = bias + kp error + ki integ_new`` clipped to
    [lo, hi]; the integrator does not grow while the output is saturated in the same sense.
    """
    cand = integ + error * dt_s
    u = bias + kp * error + ki * cand
    if (u > hi and error > 0.0) or (u < lo and error < 0.0):
        cand = integ
        u = bias + kp * error + ki * cand
    # min(max(u, lo), hi) without the builtins' call cost (the same comparisons, NaN included).
    u = lo if u < lo else u
    return (hi if u > hi else u), cand


def slew(target: float, previous: float, max_step: float) -> float:
    """``target`` limited to within ``max_step`` of ``previous``."""
    d = target - previous
    d = -max_step if d < -max_step else d  # min(max(d, -max_step), max_step), as in pi_step
    return previous + (max_step if d > max_step else d)


def cross_track_error(pos_ned_m: np.ndarray, track: Track) -> float:
    """Signed horizontal distance (m) from the track line, positive right of it."""
    p = track.point_ned_m
    dn = float(pos_ned_m[0] - p[0])
    de = float(pos_ned_m[1] - p[1])
    c = track.course_rad
    return -math.sin(c) * dn + math.cos(c) * de


def vector_field_course(cross_track_m: float, path_course_rad: float, gains: AutopilotGains) -> float:
    """Course command (rad) of the straight-line vector field (Beard and McLain, ch. 10):
    ``chi_c = chi_path - chi_inf (2/pi) atan(k_path e_y)``: far from the line the aircraft
    approaches at ``chi_inf``, near it the approach angle falls linearly with ``e_y``."""
    return path_course_rad - gains.chi_inf_rad * (2.0 / math.pi) * math.atan(gains.k_path_per_m * cross_track_m)


def course_to_bank(course_cmd_rad: float, course_rad: float, ground_speed_mps: float, gains: AutopilotGains, bank_limit_rad: float) -> float:
    """Bank command (rad) turning the ground course towards the command at a rate
    ``k_chi`` times the course error (coordinated turn: ``chi_dot = g tan(phi) / V``)."""
    err = float(wrap_pi(course_cmd_rad - course_rad))
    phi = math.atan((1.0 if ground_speed_mps < 1.0 else ground_speed_mps) * gains.k_chi_per_s * err / G_MPS2)  # max(V, 1.0)
    phi = -bank_limit_rad if phi < -bank_limit_rad else phi  # min(max(phi, -limit), limit)
    return bank_limit_rad if phi > bank_limit_rad else phi


def bank_to_aileron(bank_cmd_rad: float, phi_rad: float, p_radps: float, integ: float, gains: AutopilotGains, dt_s: float, aileron_trim: float = 0.0):
    """Aileron (normalised) holding a bank angle: PI on the bank error, damping on roll
    rate. Returns ``(aileron_norm, integ_new)``."""
    err = bank_cmd_rad - phi_rad
    return pi_step(err, integ, gains.k_phi_per_rad, gains.ki_phi_per_rad_s, dt_s, -1.0, 1.0, aileron_trim - gains.kd_p_per_radps * p_radps)


def sideslip_to_rudder(beta_rad: float, r_radps: float, phi_rad: float, theta_rad: float, airspeed_mps: float, integ: float, gains: AutopilotGains, dt_s: float, rudder_trim: float = 0.0):
    """Rudder (normalised): PI sideslip suppression (turn coordination: a steady turn
    needs rudder to cancel the yaw-rate damping) and a yaw damper acting on the yaw rate in
    excess of the coordinated-turn rate ``g sin(phi) cos(theta) / V``.
    Returns ``(rudder_norm, integ_new)``."""
    r_turn = G_MPS2 * math.sin(phi_rad) * math.cos(theta_rad) / (1.0 if airspeed_mps < 1.0 else airspeed_mps)  # max(V, 1.0)
    bias = rudder_trim + gains.k_r_per_radps * (r_radps - r_turn)
    return pi_step(-beta_rad, integ, gains.k_beta_per_rad, gains.ki_beta_per_rad_s, dt_s, -1.0, 1.0, bias)


def altitude_to_pitch(height_cmd_m: float, height_m: float, climb_rate_mps: float, phi_rad: float, integ: float, gains: AutopilotGains, theta_trim_rad: float, dt_s: float,
                      climb_rate_cmd_mps: float = 0.0, gamma_cmd_rad: float = 0.0):
    """Pitch command (rad) holding a height: PI on the height error, damping on the climb
    rate (relative to the commanded one), plus the extra angle of attack a banked turn needs
    (load factor 1/cos(phi)). On a climbing path (``climb_rate_cmd_mps``) the pitch is
    biased by its flight-path angle ``gamma_cmd_rad`` (pitch = alpha + gamma in a steady
    climb). Returns ``(theta_cmd_rad, integ_new)``."""
    cphi = math.cos(phi_rad)
    cphi = 0.3 if cphi < 0.3 else cphi  # max(cos(phi), 0.3)
    ff = gains.alpha_per_g_rad * (1.0 / cphi - 1.0)
    err = height_cmd_m - height_m
    th0 = theta_trim_rad + gamma_cmd_rad
    lo, hi = th0 - gains.theta_limit_rad, th0 + gains.theta_limit_rad
    return pi_step(err, integ, gains.k_h_rad_per_m, gains.ki_h_rad_per_m_s, dt_s, lo, hi, th0 + ff - gains.k_hdot_rad_per_mps * (climb_rate_mps - climb_rate_cmd_mps))


def pitch_to_elevator(theta_cmd_rad: float, theta_rad: float, q_radps: float, gains: AutopilotGains, elevator_trim: float) -> float:
    """Elevator (normalised, positive nose down) holding a pitch angle, with pitch-rate damping."""
    u = elevator_trim - gains.k_theta_per_rad * (theta_cmd_rad - theta_rad) + gains.kd_q_per_radps * q_radps
    u = -1.0 if u < -1.0 else u  # min(max(u, -1.0), 1.0)
    return 1.0 if u > 1.0 else u


def airspeed_to_throttle(airspeed_cmd_mps: float, airspeed_mps: float, integ: float, gains: AutopilotGains, throttle_trim: float, dt_s: float):
    """Throttle in [0, 1] holding an airspeed (PI). Returns ``(throttle_norm, integ_new)``."""
    return pi_step(airspeed_cmd_mps - airspeed_mps, integ, gains.k_v_per_mps, gains.ki_v_per_m, dt_s, 0.0, 1.0, throttle_trim)


class Autopilot:
    """Stateful wrapper: holds the integrators, the mode and the previous surface commands.

    Modes: ``"track"`` follows a straight :class:`Track` at its height and airspeed;
    ``"bank"`` holds a commanded bank (set by :meth:`command_bank`, limited to
    ``bank_limit_rad``) at the track's height and airspeed. ``dt_s`` is the controller
    period (1 / control_hz).
    """

    def __init__(self, gains: AutopilotGains, trim: TrimPoint, track: Track, dt_s: float, bank_limit_rad: float = math.radians(40.0)):
        self.gains = gains
        self.trim = trim
        self.track = track
        self.dt_s = float(dt_s)
        self.bank_limit_rad = float(bank_limit_rad)
        self.mode = "track"
        self.bank_cmd_rad = 0.0
        self._i_phi = 0.0
        self._i_h = 0.0
        self._i_v = 0.0
        self._i_beta = 0.0
        # The previous commands (elevator, aileron, rudder, throttle), for the slew limit.
        self._last = (trim.elevator_norm, trim.aileron_norm, trim.rudder_norm, trim.throttle_norm)

    def command_bank(self, bank_rad: float) -> None:
        """Switch to (or stay in) bank mode holding ``bank_rad`` (clipped to the bank limit)."""
        self.mode = "bank"
        self.bank_cmd_rad = min(max(float(bank_rad), -self.bank_limit_rad), self.bank_limit_rad)

    def resume_track(self, track: Track | None = None) -> None:
        """Back to track mode (optionally on a new track)."""
        if track is not None:
            self.track = track
        self.mode = "track"

    def update(self, state: AircraftState) -> ControlCommand:
        """The commands for the next controller period, from the current state."""
        pos, vel = state.pos_ned_m, state.vel_ned_mps
        p, q, r = state.rates_body_radps
        return ControlCommand(*self.update_values(
            float(pos[0]), float(pos[1]), state.height_m, float(vel[0]), float(vel[1]), float(vel[2]),
            state.phi_rad, state.theta_rad, float(p), float(q), float(r), float(state.airspeed_mps), float(state.beta_rad),
        ))

    def update_raw(self, raw) -> tuple[float, float, float, float]:
        """:meth:`update` from :meth:`sim.flight.flight.Aircraft.raw`'s flat list (the flight's hot
        path: no state object); returns (elevator, aileron, rudder, throttle)."""
        return self.update_values(raw[0], raw[1], -raw[2], raw[3], raw[4], raw[5], raw[6], raw[7], raw[9], raw[10], raw[11], raw[12], raw[14])

    def update_values(self, north_m: float, east_m: float, height_m: float, v_north_mps: float, v_east_mps: float, v_down_mps: float,
                      phi: float, theta: float, p: float, q: float, r: float, airspeed_mps: float, beta_rad: float) -> tuple[float, float, float, float]:
        """The control laws above on plain floats (the one implementation: this method only
        chains them and keeps their integrators); returns (elevator, aileron, rudder, throttle)
        and remembers them for the slew limit."""
        g, trim, tr = self.gains, self.trim, self.track
        dt = self.dt_s
        if self.mode == "track":
            e_y = cross_track_error((north_m, east_m), tr)
            chi_c = vector_field_course(e_y, tr.course_rad, g)
            phi_c = course_to_bank(chi_c, math.atan2(v_east_mps, v_north_mps), math.hypot(v_north_mps, v_east_mps), g, self.bank_limit_rad)
        else:
            phi_c = self.bank_cmd_rad
        ail, self._i_phi = bank_to_aileron(phi_c, phi, p, self._i_phi, g, dt, trim.aileron_norm)
        rud, self._i_beta = sideslip_to_rudder(beta_rad, r, phi, theta, airspeed_mps, self._i_beta, g, dt, trim.rudder_norm)
        if tr.climb_gradient == 0.0:
            theta_c, self._i_h = altitude_to_pitch(tr.height_m, height_m, -v_down_mps, phi, self._i_h, g, trim.theta_rad, dt)
        else:  # a climbing path: the height command moves with the along-track distance
            c, s = math.cos(tr.course_rad), math.sin(tr.course_rad)
            along = c * (north_m - float(tr.point_ned_m[0])) + s * (east_m - float(tr.point_ned_m[1]))
            hdot_c = tr.climb_gradient * (c * v_north_mps + s * v_east_mps)
            gamma_c = math.asin(min(max(hdot_c / max(airspeed_mps, 1.0), -1.0), 1.0))
            theta_c, self._i_h = altitude_to_pitch(tr.height_m + tr.climb_gradient * along, height_m, -v_down_mps, phi, self._i_h, g, trim.theta_rad, dt,
                                                   climb_rate_cmd_mps=hdot_c, gamma_cmd_rad=gamma_c)
        ele = pitch_to_elevator(theta_c, theta, q, g, trim.elevator_norm)
        thr, self._i_v = airspeed_to_throttle(tr.airspeed_mps, airspeed_mps, self._i_v, g, trim.throttle_norm, dt)
        step = g.surface_rate_per_s * dt
        le, la, lr, _ = self._last
        cmd = (slew(ele, le, step), slew(ail, la, step), slew(rud, lr, step), thr)
        self._last = cmd
        return cmd
