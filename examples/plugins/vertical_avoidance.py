"""Example ``[plugins] avoidance``: climb (or descend) away from the intruder, never turn.

The built-in law (sim.avoidance.step_avoidance) banks at the airframe's limit, or with
``[avoidance] mode = "vertical"`` changes altitude to the side the sign of the estimated
vertical offset says. This variant always avoids vertically and prefers to **climb**: it
descends only when the intruder is estimated clearly above, ``cpa_v_est < -level_band``
(units of R; Y down, so negative = above). A near co-altitude estimate (the head-on
collision course, whose ``cpa_v`` sign is noise) thus climbs, away from the terrain.

On a collision decision it commands the own autopilot to its track with the altitude offset
``[avoidance] climb_m`` (``AvoidCommand("track", altitude_offset_m=...)``), held until the
estimated CPA plus ``cpa_margin_s`` (capped by ``hold_s``), then back to the original
altitude. ``[avoidance] enabled = false`` (``--no-avoid``) keeps it idle.

Use it with ``avoidance = "vertical_avoidance.py:make_avoidance"`` in ``[plugins]``. A pure
function of its arguments (deterministic), like the built-in law.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sim.avoidance import AvoidanceConfig, AvoidanceState, AvoidCommand, hold_time_s

__all__ = ["ClimbFirstAvoidance", "make_avoidance"]


@dataclass(frozen=True)
class ClimbFirstAvoidance:
    """``step(state, t_s, cfg, bank_limit_rad, decision, intruder_below) -> (state, AvoidCommand)``."""

    level_band: float = 1.0  # |cpa_v_est| below this (units of R) counts as co-altitude: climb

    def __call__(
        self,
        state: AvoidanceState,
        t_s: float,
        cfg: AvoidanceConfig,
        bank_limit_rad: float,
        decision=None,
        intruder_below: bool | None = None,
    ) -> tuple[AvoidanceState, AvoidCommand]:
        if state.phase == "idle" and cfg.enabled and decision is not None and getattr(decision, "collision", False):
            hold = hold_time_s(cfg, decision)  # the built-in avoidance's hold rule
            cpa_v = getattr(decision, "cpa_v_est", None)
            above = cpa_v is not None and math.isfinite(cpa_v) and cpa_v < -self.level_band
            state = AvoidanceState(phase="manoeuvre", start_t_s=t_s, end_t_s=t_s + hold, side=decision.side,
                                   vertical_sign=-1.0 if above else 1.0)
        if state.phase == "manoeuvre" and t_s >= state.end_t_s:
            state = AvoidanceState(phase="returning", start_t_s=state.start_t_s, end_t_s=state.end_t_s,
                                   side=state.side, vertical_sign=state.vertical_sign)
        if state.phase == "manoeuvre":
            return state, AvoidCommand("track", altitude_offset_m=state.vertical_sign * cfg.climb_m)
        return state, AvoidCommand("track")


def make_avoidance(scenario) -> ClimbFirstAvoidance:
    """The factory named in ``[plugins] avoidance``: ``factory(scenario) -> AvoidancePlugin``."""
    return ClimbFirstAvoidance()
