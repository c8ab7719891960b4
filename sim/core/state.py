"""The state of one aircraft at one tick, as every stage sees it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.core.frozen import with_make

__all__ = ["AircraftState"]


@with_make
@dataclass(frozen=True)
class AircraftState:
    """Snapshot of one aircraft (frames in sim/core/frames.py).

    ``euler_rad`` is (phi, theta, psi), JSBSim's 3-2-1 attitude; ``pos_ned_m`` is relative
    to the encounter origin on the terrain surface (so ``-pos_ned_m[2]`` is the height above
    terrain); ``controls`` are the normalised JSBSim commands
    (elevator, aileron, rudder in [-1, 1], throttle in [0, 1]).
    """

    t_s: float
    pos_ned_m: np.ndarray
    vel_ned_mps: np.ndarray
    euler_rad: np.ndarray
    rates_body_radps: np.ndarray
    airspeed_mps: float
    alpha_rad: float = 0.0
    beta_rad: float = 0.0
    controls: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)

    @property
    def phi_rad(self) -> float:
        return float(self.euler_rad[0])

    @property
    def theta_rad(self) -> float:
        return float(self.euler_rad[1])

    @property
    def psi_rad(self) -> float:
        return float(self.euler_rad[2])

    @property
    def height_m(self) -> float:
        return float(-self.pos_ned_m[2])
