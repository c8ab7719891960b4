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
    # On floats: numpy's (3, 3) @ (3,) and 3-vector dot products sum their three terms left to
    # right, as these do (tests/test_truth.py compares with the matrix form to the bit).
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = rot_ned_from_traj(track_course_rad).tolist()  # traj -> NED
    (pi0, pi1, pi2), (po0, po1, po2) = np.asarray(intruder_pos_ned_m, float).tolist(), np.asarray(own_pos_ned_m, float).tolist()
    (vi0, vi1, vi2), (vo0, vo1, vo2) = np.asarray(intruder_vel_ned_mps, float).tolist(), np.asarray(own_vel_ned_mps, float).tolist()
    d0, d1, d2 = pi0 - po0, pi1 - po1, pi2 - po2
    w0, w1, w2 = vi0 - vo0, vi1 - vo1, vi2 - vo2
    # Into the trajectory frame: the transpose of traj -> NED.
    p0, p1, p2 = r00 * d0 + r10 * d1 + r20 * d2, r01 * d0 + r11 * d1 + r21 * d2, r02 * d0 + r12 * d1 + r22 * d2
    v0, v1, v2 = r00 * w0 + r10 * w1 + r20 * w2, r01 * w0 + r11 * w1 + r21 * w2, r02 * w0 + r12 * w1 + r22 * w2
    vv = v0 * v0 + v1 * v1 + v2 * v2
    tau = -(p0 * v0 + p1 * v1 + p2 * v2) / vv if vv > 1e-12 else 0.0
    px, py, pz = p0 + tau * v0, p1 + tau * v1, p2 + tau * v2
    return Truth.make(
        t_s=float(t_s),
        range_m=math.sqrt(p0 * p0 + p1 * p1 + p2 * p2),  # = np.linalg.norm (sqrt of the dot product)
        ttcpa_s=tau,
        cpa_h=math.hypot(px, pz) / span_m,
        cpa_v=py / span_m,
        cpa_v_h=py / height_m,
        beta_cpa_rad=float(wrap_pi(math.atan2(px, pz))),
        cpa_distance_m=math.sqrt(px * px + py * py + pz * pz),
        rel_pos_traj_m=(p0, p1, p2),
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
