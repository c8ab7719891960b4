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

import numba
import numpy as np

from sim.core.frames import wrap_pi_float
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


def _compiled(fn):
    """The law compiled with numba (cached beside this module): the one implementation, which
    both Python callers and the compiled :meth:`Autopilot.update_values` call."""
    return numba.njit(cache=True)(fn)


# CPython's math.hypot is its own algorithm and numba's differs from it in the last bit, so
# the compiled laws take the ground speed computed by CPython. wrap_pi_float is the plain
# function of sim/core/frames.py, compiled here.
wrap_pi_compiled = _compiled(wrap_pi_float)


@_compiled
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


@_compiled
def slew(target: float, previous: float, max_step: float) -> float:
    """``target`` limited to within ``max_step`` of ``previous``."""
    d = target - previous
    d = -max_step if d < -max_step else d  # min(max(d, -max_step), max_step), as in pi_step
    return previous + (max_step if d > max_step else d)


@_compiled
def _cross_track(north_m: float, east_m: float, point_north_m: float, point_east_m: float, course_rad: float) -> float:
    dn = north_m - point_north_m
    de = east_m - point_east_m
    return -math.sin(course_rad) * dn + math.cos(course_rad) * de


def cross_track_error(pos_ned_m: np.ndarray, track: Track) -> float:
    """Signed horizontal distance (m) from the track line, positive right of it."""
    p = track.point_ned_m
    return _cross_track(float(pos_ned_m[0]), float(pos_ned_m[1]), float(p[0]), float(p[1]), track.course_rad)


@_compiled
def _vector_field_course(cross_track_m: float, path_course_rad: float, chi_inf_rad: float, k_path_per_m: float) -> float:
    return path_course_rad - chi_inf_rad * (2.0 / math.pi) * math.atan(k_path_per_m * cross_track_m)


def vector_field_course(cross_track_m: float, path_course_rad: float, gains: AutopilotGains) -> float:
    """Course command (rad) of the straight-line vector field (Beard and McLain, ch. 10):
    ``chi_c = chi_path - chi_inf (2/pi) atan(k_path e_y)``: far from the line the aircraft
    approaches at ``chi_inf``, near it the approach angle falls linearly with ``e_y``."""
    return _vector_field_course(float(cross_track_m), float(path_course_rad), gains.chi_inf_rad, gains.k_path_per_m)


@_compiled
def _course_to_bank(course_cmd_rad: float, course_rad: float, ground_speed_mps: float, k_chi_per_s: float, bank_limit_rad: float) -> float:
    err = wrap_pi_compiled(course_cmd_rad - course_rad)
    phi = math.atan((1.0 if ground_speed_mps < 1.0 else ground_speed_mps) * k_chi_per_s * err / G_MPS2)  # max(V, 1.0)
    phi = -bank_limit_rad if phi < -bank_limit_rad else phi  # min(max(phi, -limit), limit)
    return bank_limit_rad if phi > bank_limit_rad else phi


def course_to_bank(course_cmd_rad: float, course_rad: float, ground_speed_mps: float, gains: AutopilotGains, bank_limit_rad: float) -> float:
    """Bank command (rad) turning the ground course towards the command at a rate
    ``k_chi`` times the course error (coordinated turn: ``chi_dot = g tan(phi) / V``)."""
    return _course_to_bank(float(course_cmd_rad), float(course_rad), float(ground_speed_mps), gains.k_chi_per_s, float(bank_limit_rad))


@_compiled
def _bank_to_aileron(bank_cmd_rad, phi_rad, p_radps, integ, k_phi, ki_phi, kd_p, dt_s, aileron_trim):
    err = bank_cmd_rad - phi_rad
    return pi_step(err, integ, k_phi, ki_phi, dt_s, -1.0, 1.0, aileron_trim - kd_p * p_radps)


def bank_to_aileron(bank_cmd_rad: float, phi_rad: float, p_radps: float, integ: float, gains: AutopilotGains, dt_s: float, aileron_trim: float = 0.0):
    """Aileron (normalised) holding a bank angle: PI on the bank error, damping on roll
    rate. Returns ``(aileron_norm, integ_new)``."""
    return _bank_to_aileron(float(bank_cmd_rad), float(phi_rad), float(p_radps), float(integ), gains.k_phi_per_rad, gains.ki_phi_per_rad_s,
                            gains.kd_p_per_radps, float(dt_s), float(aileron_trim))


@_compiled
def _sideslip_to_rudder(beta_rad, r_radps, phi_rad, theta_rad, airspeed_mps, integ, k_beta, ki_beta, k_r, dt_s, rudder_trim):
    r_turn = G_MPS2 * math.sin(phi_rad) * math.cos(theta_rad) / (1.0 if airspeed_mps < 1.0 else airspeed_mps)  # max(V, 1.0)
    bias = rudder_trim + k_r * (r_radps - r_turn)
    return pi_step(-beta_rad, integ, k_beta, ki_beta, dt_s, -1.0, 1.0, bias)


def sideslip_to_rudder(beta_rad: float, r_radps: float, phi_rad: float, theta_rad: float, airspeed_mps: float, integ: float, gains: AutopilotGains, dt_s: float, rudder_trim: float = 0.0):
    """Rudder (normalised): PI sideslip suppression (turn coordination: a steady turn
    needs rudder to cancel the yaw-rate damping) and a yaw damper acting on the yaw rate in
    excess of the coordinated-turn rate ``g sin(phi) cos(theta) / V``.
    Returns ``(rudder_norm, integ_new)``."""
    return _sideslip_to_rudder(float(beta_rad), float(r_radps), float(phi_rad), float(theta_rad), float(airspeed_mps), float(integ),
                               gains.k_beta_per_rad, gains.ki_beta_per_rad_s, gains.k_r_per_radps, float(dt_s), float(rudder_trim))


@_compiled
def _altitude_to_pitch(height_cmd_m, height_m, climb_rate_mps, phi_rad, integ, k_h, ki_h, k_hdot, theta_limit_rad, alpha_per_g_rad, theta_trim_rad, dt_s,
                       climb_rate_cmd_mps, gamma_cmd_rad):
    cphi = math.cos(phi_rad)
    cphi = 0.3 if cphi < 0.3 else cphi  # max(cos(phi), 0.3)
    ff = alpha_per_g_rad * (1.0 / cphi - 1.0)
    err = height_cmd_m - height_m
    th0 = theta_trim_rad + gamma_cmd_rad
    lo, hi = th0 - theta_limit_rad, th0 + theta_limit_rad
    return pi_step(err, integ, k_h, ki_h, dt_s, lo, hi, th0 + ff - k_hdot * (climb_rate_mps - climb_rate_cmd_mps))


def altitude_to_pitch(height_cmd_m: float, height_m: float, climb_rate_mps: float, phi_rad: float, integ: float, gains: AutopilotGains, theta_trim_rad: float, dt_s: float,
                      climb_rate_cmd_mps: float = 0.0, gamma_cmd_rad: float = 0.0):
    """Pitch command (rad) holding a height: PI on the height error, damping on the climb
    rate (relative to the commanded one), plus the extra angle of attack a banked turn needs
    (load factor 1/cos(phi)). On a climbing path (``climb_rate_cmd_mps``) the pitch is
    biased by its flight-path angle ``gamma_cmd_rad`` (pitch = alpha + gamma in a steady
    climb). Returns ``(theta_cmd_rad, integ_new)``."""
    return _altitude_to_pitch(float(height_cmd_m), float(height_m), float(climb_rate_mps), float(phi_rad), float(integ), gains.k_h_rad_per_m, gains.ki_h_rad_per_m_s,
                              gains.k_hdot_rad_per_mps, gains.theta_limit_rad, gains.alpha_per_g_rad, float(theta_trim_rad), float(dt_s),
                              float(climb_rate_cmd_mps), float(gamma_cmd_rad))


@_compiled
def _pitch_to_elevator(theta_cmd_rad, theta_rad, q_radps, k_theta, kd_q, elevator_trim):
    u = elevator_trim - k_theta * (theta_cmd_rad - theta_rad) + kd_q * q_radps
    u = -1.0 if u < -1.0 else u  # min(max(u, -1.0), 1.0)
    return 1.0 if u > 1.0 else u


def pitch_to_elevator(theta_cmd_rad: float, theta_rad: float, q_radps: float, gains: AutopilotGains, elevator_trim: float) -> float:
    """Elevator (normalised, positive nose down) holding a pitch angle, with pitch-rate damping."""
    return _pitch_to_elevator(float(theta_cmd_rad), float(theta_rad), float(q_radps), gains.k_theta_per_rad, gains.kd_q_per_radps, float(elevator_trim))


@_compiled
def _airspeed_to_throttle(airspeed_cmd_mps, airspeed_mps, integ, k_v, ki_v, throttle_trim, dt_s):
    return pi_step(airspeed_cmd_mps - airspeed_mps, integ, k_v, ki_v, dt_s, 0.0, 1.0, throttle_trim)


def airspeed_to_throttle(airspeed_cmd_mps: float, airspeed_mps: float, integ: float, gains: AutopilotGains, throttle_trim: float, dt_s: float):
    """Throttle in [0, 1] holding an airspeed (PI). Returns ``(throttle_norm, integ_new)``."""
    return _airspeed_to_throttle(float(airspeed_cmd_mps), float(airspeed_mps), float(integ), gains.k_v_per_mps, gains.ki_v_per_m, float(throttle_trim), float(dt_s))


# The parameters of one autopilot as the compiled update reads them (Autopilot._params).
(_K_PHI, _KI_PHI, _KD_P, _K_CHI, _CHI_INF, _K_PATH, _K_BETA, _KI_BETA, _K_R, _K_H, _KI_H, _K_HDOT, _THETA_LIM, _ALPHA_PER_G, _K_THETA, _KD_Q, _K_V, _KI_V,
 _SLEW_STEP, _TRIM_THETA, _TRIM_ELE, _TRIM_AIL, _TRIM_RUD, _TRIM_THR, _TR_N, _TR_E, _TR_COURSE, _TR_HEIGHT, _TR_AIRSPEED, _TR_CLIMB, _BANK_LIMIT, _DT,
 _N_PARAMS) = range(33)
# Its state (Autopilot._state): the four integrators, then the previous commands for the slew limit.
_I_PHI, _I_H, _I_V, _I_BETA, _LAST = 0, 1, 2, 3, 4


@_compiled
def _update(prm, st, track_mode, bank_cmd_rad, north_m, east_m, height_m, v_north_mps, v_east_mps, v_down_mps, phi, theta, p, q, r, airspeed_mps, beta_rad,
            ground_speed_mps):
    """Autopilot.update_values compiled: the laws above chained, the integrators and the
    previous commands in ``st`` updated in place."""
    dt = prm[_DT]
    if track_mode:
        e_y = _cross_track(north_m, east_m, prm[_TR_N], prm[_TR_E], prm[_TR_COURSE])
        chi_c = _vector_field_course(e_y, prm[_TR_COURSE], prm[_CHI_INF], prm[_K_PATH])
        phi_c = _course_to_bank(chi_c, math.atan2(v_east_mps, v_north_mps), ground_speed_mps, prm[_K_CHI], prm[_BANK_LIMIT])
    else:
        phi_c = bank_cmd_rad
    ail, st[_I_PHI] = _bank_to_aileron(phi_c, phi, p, st[_I_PHI], prm[_K_PHI], prm[_KI_PHI], prm[_KD_P], dt, prm[_TRIM_AIL])
    rud, st[_I_BETA] = _sideslip_to_rudder(beta_rad, r, phi, theta, airspeed_mps, st[_I_BETA], prm[_K_BETA], prm[_KI_BETA], prm[_K_R], dt, prm[_TRIM_RUD])
    climb = prm[_TR_CLIMB]
    if climb == 0.0:
        theta_c, st[_I_H] = _altitude_to_pitch(prm[_TR_HEIGHT], height_m, -v_down_mps, phi, st[_I_H], prm[_K_H], prm[_KI_H], prm[_K_HDOT], prm[_THETA_LIM],
                                               prm[_ALPHA_PER_G], prm[_TRIM_THETA], dt, 0.0, 0.0)
    else:  # a climbing path: the height command moves with the along-track distance
        c, s = math.cos(prm[_TR_COURSE]), math.sin(prm[_TR_COURSE])
        along = c * (north_m - prm[_TR_N]) + s * (east_m - prm[_TR_E])
        hdot_c = climb * (c * v_north_mps + s * v_east_mps)
        gamma_c = math.asin(min(max(hdot_c / max(airspeed_mps, 1.0), -1.0), 1.0))
        theta_c, st[_I_H] = _altitude_to_pitch(prm[_TR_HEIGHT] + climb * along, height_m, -v_down_mps, phi, st[_I_H], prm[_K_H], prm[_KI_H], prm[_K_HDOT],
                                               prm[_THETA_LIM], prm[_ALPHA_PER_G], prm[_TRIM_THETA], dt, hdot_c, gamma_c)
    ele = _pitch_to_elevator(theta_c, theta, q, prm[_K_THETA], prm[_KD_Q], prm[_TRIM_ELE])
    thr, st[_I_V] = _airspeed_to_throttle(prm[_TR_AIRSPEED], airspeed_mps, st[_I_V], prm[_K_V], prm[_KI_V], prm[_TRIM_THR], dt)
    step = prm[_SLEW_STEP]
    ele = slew(ele, st[_LAST], step)
    ail = slew(ail, st[_LAST + 1], step)
    rud = slew(rud, st[_LAST + 2], step)
    st[_LAST] = ele
    st[_LAST + 1] = ail
    st[_LAST + 2] = rud
    st[_LAST + 3] = thr
    return ele, ail, rud, thr


class Autopilot:
    """Stateful wrapper: holds the integrators, the mode and the previous surface commands.

    Modes: ``"track"`` follows a straight :class:`Track` at its height and airspeed;
    ``"bank"`` holds a commanded bank (set by :meth:`command_bank`, limited to
    ``bank_limit_rad``) at the track's height and airspeed. ``dt_s`` is the controller
    period (1 / control_hz). ``gains``, ``trim``, ``dt_s`` and ``bank_limit_rad`` are fixed at
    construction; the track changes through :meth:`resume_track` (or by assigning ``track``).
    """

    def __init__(self, gains: AutopilotGains, trim: TrimPoint, track: Track, dt_s: float, bank_limit_rad: float = math.radians(40.0)):
        self.gains = gains
        self.trim = trim
        self.dt_s = float(dt_s)
        self.bank_limit_rad = float(bank_limit_rad)
        self.mode = "track"
        self.bank_cmd_rad = 0.0
        # The integrators (roll, height, airspeed, sideslip) and the previous commands
        # (elevator, aileron, rudder, throttle), for the slew limit: the compiled update's state.
        self._state = np.array([0.0, 0.0, 0.0, 0.0, trim.elevator_norm, trim.aileron_norm, trim.rudder_norm, trim.throttle_norm], dtype=float)
        self.track = track

    @property
    def track(self) -> Track:
        return self._track

    @track.setter
    def track(self, track: Track) -> None:
        self._track = track
        g, t = self.gains, self.trim
        prm = np.empty(_N_PARAMS)
        prm[:_SLEW_STEP] = (g.k_phi_per_rad, g.ki_phi_per_rad_s, g.kd_p_per_radps, g.k_chi_per_s, g.chi_inf_rad, g.k_path_per_m, g.k_beta_per_rad,
                            g.ki_beta_per_rad_s, g.k_r_per_radps, g.k_h_rad_per_m, g.ki_h_rad_per_m_s, g.k_hdot_rad_per_mps, g.theta_limit_rad,
                            g.alpha_per_g_rad, g.k_theta_per_rad, g.kd_q_per_radps, g.k_v_per_mps, g.ki_v_per_m)
        prm[_SLEW_STEP] = g.surface_rate_per_s * self.dt_s
        prm[_TRIM_THETA:_TR_N] = (t.theta_rad, t.elevator_norm, t.aileron_norm, t.rudder_norm, t.throttle_norm)
        prm[_TR_N:_BANK_LIMIT] = (float(track.point_ned_m[0]), float(track.point_ned_m[1]), track.course_rad, track.height_m, track.airspeed_mps, track.climb_gradient)
        prm[_BANK_LIMIT] = self.bank_limit_rad
        prm[_DT] = self.dt_s
        self._params = prm

    @property
    def integrators(self) -> tuple[float, float, float, float]:
        """The integrator states (roll, height, airspeed, sideslip)."""
        st = self._state
        return float(st[_I_PHI]), float(st[_I_H]), float(st[_I_V]), float(st[_I_BETA])

    @property
    def last_command(self) -> tuple[float, float, float, float]:
        """The last commands (elevator, aileron, rudder, throttle), the slew limit's reference."""
        return tuple(float(v) for v in self._state[_LAST:])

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
        return _update(self._params, self._state, self.mode == "track", self.bank_cmd_rad, raw[0], raw[1], -raw[2], raw[3], raw[4], raw[5],
                       raw[6], raw[7], raw[9], raw[10], raw[11], raw[12], raw[14], math.hypot(raw[3], raw[4]))

    def update_values(self, north_m: float, east_m: float, height_m: float, v_north_mps: float, v_east_mps: float, v_down_mps: float,
                      phi: float, theta: float, p: float, q: float, r: float, airspeed_mps: float, beta_rad: float) -> tuple[float, float, float, float]:
        """The control laws above chained (compiled: the same laws, see ``_update``) on plain
        floats, keeping their integrators; returns (elevator, aileron, rudder, throttle) and
        remembers them for the slew limit."""
        return _update(self._params, self._state, self.mode == "track", self.bank_cmd_rad, north_m, east_m, height_m, v_north_mps, v_east_mps,
                       v_down_mps, phi, theta, p, q, r, airspeed_mps, beta_rad, math.hypot(v_north_mps, v_east_mps))
