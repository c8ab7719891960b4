"""Ground truth of an encounter: the collision parameters the estimator should recover.

Two kinds (theory.md, "Ground truth"):

* :func:`instantaneous_truth` — straight-line extrapolation of the relative position and
  velocity at time t, in the trajectory frame (X right of the track, Y down, Z along it).
  This is what the estimator is compared with frame by frame.
* :func:`trajectory_cpa` — the minimum of the actual 3D distance over the flown
  trajectories, as the flight-test analysis did from GPS.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sim.core.frames import rot_ned_from_traj, wrap_pi
from sim.core.frozen import with_make

__all__ = ["Truth", "TrajectoryCpa", "instantaneous_truth", "trajectory_cpa"]


@with_make
@dataclass(frozen=True)
class Truth:
    """True collision parameters at time ``t_s``.

    ``cpa_h`` and ``cpa_v`` are relative to the intruder span R; ``cpa_v`` is signed in
    the Y-down convention (positive: the intruder passes below). ``beta_cpa_rad`` is the
    direction of the closest point from +Z (along track) towards +X (right).
    """

    t_s: float
    range_m: float
    ttcpa_s: float
    cpa_h: float
    cpa_v: float
    cpa_v_h: float
    beta_cpa_rad: float
    cpa_distance_m: float
    rel_pos_traj_m: tuple[float, float, float]


def instantaneous_truth(
    t_s: float,
    own_pos_ned_m: np.ndarray,
    own_vel_ned_mps: np.ndarray,
    intruder_pos_ned_m: np.ndarray,
    intruder_vel_ned_mps: np.ndarray,
    track_course_rad: float,
    span_m: float,
    height_m: float,
) -> Truth:
    """Truth from the straight-line extrapolation of the relative motion at ``t_s``."""
    r_traj = rot_ned_from_traj(track_course_rad).T
    rel_p = r_traj @ (np.asarray(intruder_pos_ned_m, float) - np.asarray(own_pos_ned_m, float))
    rel_v = r_traj @ (np.asarray(intruder_vel_ned_mps, float) - np.asarray(own_vel_ned_mps, float))
    vv = float(rel_v @ rel_v)
    tau = -float(rel_p @ rel_v) / vv if vv > 1e-12 else 0.0
    p_cpa = rel_p + tau * rel_v
    px, py, pz = p_cpa.tolist()  # the components as floats, once
    return Truth.make(
        t_s=float(t_s),
        range_m=math.sqrt(float(rel_p @ rel_p)),  # = np.linalg.norm (sqrt of the dot product)
        ttcpa_s=tau,
        cpa_h=math.hypot(px, pz) / span_m,
        cpa_v=py / span_m,
        cpa_v_h=py / height_m,
        beta_cpa_rad=float(wrap_pi(math.atan2(px, pz))),
        cpa_distance_m=math.sqrt(float(p_cpa @ p_cpa)),
        rel_pos_traj_m=tuple(rel_p.tolist()),
    )


@dataclass(frozen=True)
class TrajectoryCpa:
    """The closest point of two flown trajectories (metres, seconds)."""

    t_s: float
    distance_m: float
    horizontal_m: float
    vertical_m: float  # positive: intruder above the own aircraft

    def as_dict(self) -> dict:
        return {"t_s": self.t_s, "distance_m": self.distance_m, "horizontal_m": self.horizontal_m, "vertical_m": self.vertical_m}


def trajectory_cpa(t_s: np.ndarray, own_pos_ned_m: np.ndarray, intruder_pos_ned_m: np.ndarray) -> TrajectoryCpa:
    """Minimum 3D distance over sampled trajectories, refined between samples.

    Between two samples the relative motion is taken as linear, so the minimum is found to
    much better than the sample spacing.
    """
    t = np.asarray(t_s, float)
    rel = np.asarray(intruder_pos_ned_m, float) - np.asarray(own_pos_ned_m, float)
    d = np.linalg.norm(rel, axis=1)
    i = int(np.argmin(d))
    best_t, best_p = t[i], rel[i]
    for j in (i - 1, i):
        if j < 0 or j + 1 >= len(t):
            continue
        seg = rel[j + 1] - rel[j]
        ss = float(seg @ seg)
        if ss <= 0:
            continue
        u = min(1.0, max(0.0, -float(rel[j] @ seg) / ss))
        p = rel[j] + u * seg
        if np.linalg.norm(p) < np.linalg.norm(best_p):
            best_p, best_t = p, t[j] + u * (t[j + 1] - t[j])
    return TrajectoryCpa(
        t_s=float(best_t),
        distance_m=float(np.linalg.norm(best_p)),
        horizontal_m=float(math.hypot(best_p[0], best_p[1])),
        vertical_m=float(-best_p[2]),
    )
