"""Shared fixtures, and the guard that keeps the ``slow`` mark honest.

A test that flies (JSBSim), renders (EGL) or starts Ray must be marked ``@pytest.mark.slow``;
the fast suite (``-m "not slow"``) runs none of them. The guard makes an unmarked test that
tries any of the three fail with a message saying so, instead of silently slowing the fast
suite. (Subprocesses started by a test are outside the guard: such tests are marked by hand.)

Fixtures for fast unit tests of the loop: :class:`StraightFlight`, a flight of two aircraft on
their planned straight tracks (exact constant-velocity kinematics, no JSBSim), which
``run_encounter(..., flight=StraightFlight(...))`` flies like the real one; the analytic sensor
needs no renderer.
"""

from __future__ import annotations

import contextlib
import math
import sys
from dataclasses import replace
from unittest import mock

import numpy as np
import pytest

from sim.core.state import AircraftState

HEAVY = {
    "jsbsim": "flies JSBSim",
    "egl": "renders with EGL",
    "ray": "starts Ray",
}


def _forbid(what: str):
    def raiser(*args, **kwargs):
        raise RuntimeError(f"this test {what}: mark it @pytest.mark.slow (tests/conftest.py)")

    return raiser


class _RayGuard:
    """Refuses to import Ray (importing it costs seconds: patched only if a test tries)."""

    def find_spec(self, name, path=None, target=None):
        if name == "ray" or name.startswith("ray."):
            raise ImportError("this test starts Ray: mark it @pytest.mark.slow (tests/conftest.py)")
        return None


@contextlib.contextmanager
def _guard(item):
    """Forbid JSBSim, EGL and Ray for an item without the slow mark (setup, call, teardown:
    module-scoped fixtures are built in the setup of the module's first test)."""
    if item.get_closest_marker("slow") is not None:
        yield
        return
    import jsbsim

    from sim.sensors.render import renderer

    with contextlib.ExitStack() as stack:
        stack.enter_context(mock.patch.object(jsbsim, "FGFDMExec", _forbid(HEAVY["jsbsim"])))
        stack.enter_context(mock.patch.object(renderer.Renderer, "__init__", _forbid(HEAVY["egl"])))
        stack.enter_context(mock.patch.object(renderer, "gl_context", _forbid(HEAVY["egl"])))
        guard = None
        if "ray" in sys.modules:
            stack.enter_context(mock.patch.object(sys.modules["ray"], "init", _forbid(HEAVY["ray"])))
        else:
            guard = _RayGuard()
            sys.meta_path.insert(0, guard)
        try:
            yield
        finally:
            if guard is not None:
                sys.meta_path.remove(guard)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_setup(item):
    with _guard(item):
        yield


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_call(item):
    with _guard(item):
        yield


class _StraightAircraft:
    """One aircraft on its planned straight, level track at the planned ground velocity
    (wings level, heading along the track: the attitude does not crab into the wind)."""

    def __init__(self, name: str, track_point, speed_mps: float, bank_limit_deg: float):
        self.name = name
        self.start = np.asarray(track_point(0.0), float)
        self.vel = np.asarray(track_point(1.0), float) - self.start  # the planned ground velocity
        self.course_rad = math.atan2(self.vel[1], self.vel[0])
        self.speed_mps = speed_mps
        self.limits = type("Limits", (), {"bank_limit_deg": bank_limit_deg})()
        self.t_s = 0.0

    def raw(self) -> list[float]:
        p = self.start + self.vel * self.t_s
        return [*p, *self.vel, 0.0, 0.0, self.course_rad, 0.0, 0.0, 0.0, self.speed_mps, 0.0, 0.0, 0.0, 0.0, 0.0, 0.5]

    def state(self) -> AircraftState:
        r = self.raw()
        return AircraftState(t_s=self.t_s, pos_ned_m=np.array(r[0:3]), vel_ned_mps=np.array(r[3:6]), euler_rad=np.array(r[6:9]),
                             rates_body_radps=np.zeros(3), airspeed_mps=r[12], alpha_rad=0.0, beta_rad=0.0, controls=(0.0, 0.0, 0.0, 0.5))


class _HoldingAutopilot:
    """Takes the avoidance commands (the mode the loop logs); the straight flight ignores them."""

    def __init__(self, track):
        self.track = track
        self.mode = "track"

    def command_bank(self, bank_rad: float) -> None:
        self.mode = "bank"

    def resume_track(self, track) -> None:
        self.mode = "track"
        self.track = track


class StraightFlight:
    """Both aircraft exactly on the planned straight tracks: the flight interface the loop
    uses (``own``, ``intruder``, ``own_autopilot``, ``step``, ``advance``, ``t_s``, ``diverged_reason``)."""

    def __init__(self, scenario, plan, fdm_hz: float):
        from sim.flight.autopilot import Track

        self.dt_s = 1.0 / fdm_hz
        self.tick = 0
        self.own = _StraightAircraft(scenario.own.aircraft, plan.own_track_point, plan.own_airspeed_mps, 45.0)
        self.intruder = _StraightAircraft(scenario.intruder.aircraft, plan.intruder_track_point, plan.intruder_airspeed_mps, 45.0)
        track = Track(point_ned_m=plan.own_start_ned_m, course_rad=plan.own_course_rad, height_m=float(-plan.own_start_ned_m[2]), airspeed_mps=plan.own_airspeed_mps)
        self.own_autopilot = _HoldingAutopilot(track)

    @property
    def t_s(self) -> float:
        return self.tick * self.dt_s

    def step(self) -> None:
        self.advance(1)

    def advance(self, n_ticks: int) -> None:
        self.tick += n_ticks
        self.own.t_s = self.intruder.t_s = self.t_s

    def diverged_reason(self):
        return None


@pytest.fixture
def straight_flight():
    """``factory(scenario, plan) -> StraightFlight``."""
    return lambda scenario, plan: StraightFlight(scenario, plan, scenario.rates.fdm_hz)


@pytest.fixture
def short_paper_close():
    """paper_close, analytic sensor, 6 s before the planned closest point and 8 s long."""
    from sim.scenario import load_scenario

    s = load_scenario("paper_close")
    return replace(s, duration_s=8.0, geometry=replace(s.geometry, time_to_cpa_s=6.0))
