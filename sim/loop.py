"""The closed loop of one encounter on an integer tick clock.

Every FDM tick (``t = tick / fdm_hz``) both JSBSim aircraft advance; every control tick the
autopilots act; every camera tick (optionally jittered by whole ticks) the sensor looks:

    states -> camera poses -> sensor (render + detect, or analytic) -> track
           -> egomotion compensation -> estimator (per camera) -> decision -> avoidance

A decision takes effect ``latency_s`` after the frame it was computed from. Ground truth
(sim/truth.py) is logged beside every frame. The loop is the tick clock only: the flight
(sim/flight/), the perception stage (sim/perception.py, with its sensor from sim/sensors/) and
avoidance (sim/avoidance.py) are handed in or built from the scenario; video, frame recorder
and progress are sinks handed in by the driver (sim/sinks/, the CLI).
"""

from __future__ import annotations

import itertools
import logging
import math
import time
from dataclasses import dataclass, replace
from typing import Any, Sequence

import numpy as np

from sim.core.airframe_geometry import airframe_dimensions
from sim.core.seeding import encounter_streams
from sim.core.state import AircraftState
from sim.perception import build_perception, decision_summary, frame_records
from sim.records import FRAME_COLUMNS, frame_table
from sim.scenario import Scenario, plan_encounter
from sim.sensors.rendered import RendererCache
from sim.truth import instantaneous_truth, trajectory_cpa
from sim.avoidance import avoidance_height_m

__all__ = ["EncounterContext", "EncounterResult", "RecordedFlight", "run_encounter", "fly_to", "FRAME_COLUMNS"]

log = logging.getLogger(__name__)

#: Per-process resources reused across encounters (the EGL renderer).
EncounterContext = RendererCache


@dataclass
class EncounterResult:
    """Everything one encounter produced."""

    summary: dict
    trajectories: Any  # pyarrow.Table, one row per logged tick per aircraft
    frames: Any  # pyarrow.Table (FRAME_COLUMNS) or None without a sensor


def run_encounter(
    scenario: Scenario,
    *,
    seed: int | None = None,
    sensor: str | None = None,
    avoid: bool = True,
    progress=None,
    context: EncounterContext | None = None,
    sinks: Sequence[Any] = (),
    flight_factory=None,
) -> EncounterResult:
    """Fly one encounter closed loop and return its logs and summary.

    ``sensor`` overrides the scenario's ``[sensor] kind``; ``avoid=False`` runs open loop
    (decisions are logged, no manoeuvre). ``progress`` is an object with ``update(dt_s)``.
    ``sinks``: objects with ``write(step, records, own, intruder)`` called after every camera
    tick (the overlay video, the frame recorder of sim/sinks/) and ``close()`` at the end.
    ``flight_factory(scenario, plan)`` replaces the JSBSim flight (sim/flight/flight.py Flight)
    with another object of its interface (the tests' straight-line flight): ``own``,
    ``intruder`` (``raw()``, ``state()``, ``name``, ``limits``), ``own_autopilot``, ``t_s``,
    ``advance(n_ticks)``, ``diverged_reason()``.
    """
    from sim.avoidance import AvoidanceState, step_avoidance

    if scenario.plugins.avoidance:
        from sim.plugins import make_plugin

        step_avoidance = make_plugin(scenario, "avoidance")  # noqa: F811 - the scenario's own avoidance

    wall0 = time.perf_counter()
    seed = scenario.seed if seed is None else int(seed)
    sensor_cfg = scenario.sensor
    kind = sensor or sensor_cfg.kind
    avoid_cfg = scenario.avoidance
    if not avoid:
        avoid_cfg = replace(avoid_cfg, enabled=False)
    plan = plan_encounter(scenario)
    streams = encounter_streams(seed)
    rates = scenario.rates
    n_ticks = int(round(scenario.duration_s * rates.fdm_hz))
    cam_period = rates.ticks(rates.camera_hz)
    ctl_period = rates.ticks(rates.control_hz)
    # Trajectories are logged at the control rate (40 Hz by default); the true CPA is refined
    # between samples (sim/truth.py), so this loses nothing measurable.
    log_period = ctl_period
    flight = RecordedFlight(scenario, plan, streams["flight"], flight=flight_factory(scenario, plan) if flight_factory is not None else None)
    dt = 1.0 / rates.fdm_hz
    span_m, height_m = airframe_dimensions(scenario.intruder.aircraft)
    bank_limit = math.radians(scenario.own.bank_limit_deg if scenario.own.bank_limit_deg is not None else flight.own_bank_limit_deg)

    pipeline = None
    if kind != "none":
        pipeline = build_perception(scenario, kind, streams, plan.own_course_rad, context=context or EncounterContext())
    jitter_rng = np.random.default_rng(streams["jitter"])
    from sim.avoidance import step_avoidance as _builtin_avoidance

    # While idle without a collision decision the built-in law changes nothing: not called then.
    idle_noop = step_avoidance is _builtin_avoidance
    next_capture = 0
    frame_index = 0
    pending: list[tuple[float, Any]] = []  # (effective time, decision)
    decision = None
    decision_info = None
    avoid_state = AvoidanceState()
    avoid_start = None
    bank_cmd = float("nan")
    records: list = []
    if sinks and (pipeline is None or pipeline.kind != "rendered"):
        raise ValueError("sinks of images (video, frame recorder) need the rendered sensor")
    status = "ok"
    terminated = "duration"
    last_progress_t = 0.0
    # Divergence is checked every this many ticks (0.1 s at 120 Hz).
    check_period = 12
    tick = 0
    try:
        while True:
            t = tick * dt
            if tick % ctl_period == 0:
                # Decisions whose processing latency has elapsed take effect now.
                while pending and pending[0][0] <= t + 1e-9:
                    _, d = pending.pop(0)
                    if decision is None:
                        decision = d
                if decision is None and avoid_cfg.forced_decision_t_s is not None and t >= avoid_cfg.forced_decision_t_s - 1e-9:
                    # Testing aid: a collision decision at a chosen time (lead-time sweeps).
                    decision = _ForcedDecision(t_s=t, side=avoid_cfg.forced_side)
                    own_f, intr_f = flight.own_state(), flight.intruder_state()
                    truth = instantaneous_truth(t, own_f.pos_ned_m, own_f.vel_ned_mps, intr_f.pos_ned_m, intr_f.vel_ned_mps, plan.own_course_rad, span_m, height_m)
                    decision_info = decision_summary(decision, t, truth)
                    decision_info["forced"] = True
                if idle_noop and avoid_state.phase == "idle" and (decision is None or not avoid_cfg.enabled or not getattr(decision, "collision", False)):
                    # Nothing to start: the built-in step_avoidance would return the same state
                    # and "track", which the own autopilot already follows (idle never banks).
                    pass
                else:
                    below = None
                    if decision is not None:
                        below = (decision.cpa_v_est or 0.0) > 0  # Y down: positive = intruder below
                    prev_phase = avoid_state.phase
                    avoid_state, cmd = step_avoidance(avoid_state, t, avoid_cfg, bank_limit, decision, below)
                    if avoid_state.phase == "manoeuvre" and prev_phase == "idle":
                        avoid_start = t
                    flight.apply_avoidance(cmd)
                    bank_cmd = cmd.bank_rad if cmd.mode == "bank" else float("nan")
            if pipeline is not None and tick == next_capture:
                own, intr = flight.own_state(), flight.intruder_state()
                decided = decision_info is not None
                step = pipeline.step(t, own, intr, decided)
                rows = frame_records(step, k_true=pipeline.k_true, decided=decided, avoid_phase=avoid_state.phase, own=own, bank_cmd_rad=bank_cmd)
                records.extend(rows)
                for sink in sinks:
                    sink.write(step, rows, own, intr)
                new_decision = step.decision
                if new_decision is not None and decision_info is None:
                    decision_info = decision_summary(new_decision, t, step.truth)
                    pending.append((t + sensor_cfg.latency_s, new_decision))
                jit = int(jitter_rng.integers(-sensor_cfg.jitter_ticks, sensor_cfg.jitter_ticks + 1)) if sensor_cfg.jitter_ticks else 0
                frame_index += 1
                next_capture = frame_index * cam_period + jit
                next_capture = max(next_capture, tick + 1)
            reason = flight.diverged_reason() if tick % check_period == 0 else None
            if reason is not None:
                status = f"diverged: {reason}"
                terminated = reason
                break
            if tick % log_period == 0 or tick == n_ticks:
                flight.record()
            if tick == n_ticks:
                if progress is not None:
                    progress.update(round(t - last_progress_t, 6))
                break
            # Fly on to the next tick with something to do (control, capture, check, log): the
            # ticks in between only step the flight, in one call. (Progress is reported from the
            # visited ticks, at most a control period apart.)
            nxt = min(n_ticks, tick - tick % ctl_period + ctl_period, tick - tick % log_period + log_period,
                      tick - tick % check_period + check_period)
            if pipeline is not None:
                nxt = min(nxt, next_capture)
            flight.advance(nxt - tick)
            if progress is not None and t - last_progress_t >= 0.5:
                progress.update(round(t - last_progress_t, 6))
                last_progress_t = t
            tick = nxt
    finally:
        for sink in sinks:
            sink.close()

    traj = flight.trajectories()
    cpa = trajectory_cpa(traj["t_s"], traj["own_pos_ned_m"], traj["intruder_pos_ned_m"])
    rel = traj["intruder_pos_ned_m"] - traj["own_pos_ned_m"]
    wall = time.perf_counter() - wall0
    sim_s = float(traj["t_s"][-1]) if len(traj["t_s"]) else 0.0
    summary = {
        "scenario": scenario.name,
        "seed": seed,
        "sensor": kind,
        "avoid": bool(avoid),
        "status": status,
        "terminated": terminated,
        "truncated": terminated == "duration" and cpa.t_s >= sim_s - 1e-6,
        "duration_s": sim_s,
        "min_separation_m": float(np.min(np.linalg.norm(rel, axis=1))),
        "true_cpa": cpa.as_dict(),
        "first_detection": pipeline.first_detection.as_dict() if pipeline is not None and pipeline.first_detection else None,
        "decision": decision_info,
        "avoidance_start_t_s": avoid_start,
        "wall_s": wall,
        "realtime_factor": sim_s / wall if wall > 0 else None,
    }
    if pipeline is not None:
        summary["timing_s"] = {k: round(v, 4) for k, v in pipeline.timing.items()}
    frames = frame_table(records) if pipeline is not None else None
    return EncounterResult(summary=summary, trajectories=flight.trajectory_table(), frames=frames)


class RecordedFlight:
    """The two-aircraft flight (sim/flight/flight.py) with the loop's recording and the avoidance
    commands applied to the own autopilot."""

    def __init__(self, scenario: Scenario, plan, seed_seq, flight=None):
        if flight is None:
            from sim.flight.flight import Flight

            flight = Flight(scenario, seed_seq, plan)
        self.flight = flight
        self.own_bank_limit_deg = self.flight.own.limits.bank_limit_deg
        self._track = self.flight.own_autopilot.track
        self._offset = 0.0
        # The ground floor of every avoidance command (built-in or plug-in): [avoidance] min_height_m.
        self.min_height_m = scenario.avoidance.min_height_m
        # Recorded rows (own raw() then intruder raw()), kept as lists and made arrays once, when
        # asked for (a list append per record is a fraction of a numpy row assignment's cost).
        self._rows: list[list[float]] = []
        self._t: list[float] = []
        self._mode: list[bool] = []
        self._arrays: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def own_state(self) -> AircraftState:
        return self.flight.own.state()

    def intruder_state(self) -> AircraftState:
        return self.flight.intruder.state()

    def apply_avoidance(self, cmd) -> None:
        ap = self.flight.own_autopilot
        if cmd.mode == "bank":
            ap.command_bank(cmd.bank_rad)
            return
        if ap.mode == "bank" or cmd.altitude_offset_m != self._offset:
            self._offset = cmd.altitude_offset_m
            height = avoidance_height_m(self._track.height_m, cmd.altitude_offset_m, self.min_height_m)
            ap.resume_track(replace(self._track, height_m=height))

    def diverged_reason(self) -> str | None:
        return self.flight.diverged_reason()

    def step(self) -> None:
        self.flight.step()

    def advance(self, n_ticks: int) -> None:
        self.flight.advance(n_ticks)

    def record(self) -> None:
        f = self.flight
        self._rows.append(f.own.raw() + f.intruder.raw())
        self._t.append(f.t_s)
        self._mode.append(f.own_autopilot.mode == "bank")
        self._arrays = None

    def _recorded(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(rows (k, 2 n), t_s (k,), own autopilot in bank mode (k,) int8) of the records so far."""
        if self._arrays is None:
            # np.fromiter over the flattened rows: the same values as np.array(rows), without
            # its per-element type discovery.
            rows = (np.fromiter(itertools.chain.from_iterable(self._rows), dtype=float, count=len(self._rows) * len(self._rows[0])).reshape(len(self._rows), -1)
                    if self._rows else np.empty((0, 0)))
            self._arrays = (rows, np.array(self._t, dtype=float), np.array(self._mode, dtype=np.int8))
        return self._arrays

    def trajectories(self) -> dict:
        rows, t, _ = self._recorded()
        n = rows.shape[1] // 2 if len(t) else 0
        return {"t_s": t, "own_pos_ned_m": rows[:, 0:3], "intruder_pos_ned_m": rows[:, n : n + 3], "rows": rows, "n": n}

    def trajectory_table(self):
        """Both trajectories, long format: one row per recorded tick per aircraft."""
        import pyarrow as pa

        tr = self.trajectories()
        rows, n, t = tr["rows"], tr["n"], tr["t_s"]
        names = ["north_m", "east_m", "down_m", "v_north_mps", "v_east_mps", "v_down_mps", "phi_rad", "theta_rad", "psi_rad",
                 "p_radps", "q_radps", "r_radps", "airspeed_mps", "alpha_rad", "beta_rad",
                 "elevator_norm", "aileron_norm", "rudder_norm", "throttle_norm"]
        cols = {"t_s": np.concatenate([t, t]), "aircraft": ["own"] * len(t) + ["intruder"] * len(t),
                "role_model": [self.flight.own.name] * len(t) + [self.flight.intruder.name] * len(t)}
        for i, name in enumerate(names):
            cols[name] = np.concatenate([rows[:, i], rows[:, n + i]])
        cols["autopilot_mode"] = ["bank" if m else "track" for m in self._recorded()[2].tolist()] + ["track"] * len(t)
        return pa.table(cols)


@dataclass(frozen=True)
class _ForcedDecision:
    t_s: float
    side: str
    collision: bool = True
    ttcpa_est_s: float | None = None
    cpa_h_est: float | None = None
    cpa_v_est: float | None = None


def fly_to(scenario: Scenario, seed: int, t_s: float) -> tuple[AircraftState, AircraftState]:
    """Both aircraft's states after flying the encounter open loop for ``t_s`` seconds, with
    the encounter's flight stream (the same flight as ``run_encounter`` up to any sensor or
    avoidance effect)."""
    from sim.flight.flight import Flight

    flight = Flight(scenario, encounter_streams(seed)["flight"], plan_encounter(scenario))
    flight.advance(int(round(t_s * scenario.rates.fdm_hz)))
    return flight.own.state(), flight.intruder.state()
