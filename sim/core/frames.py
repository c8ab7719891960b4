"""Reference frames and rotations: the one place where the axis conventions live.

Frames (suffixes used in names across the project):

``_ned``
    Local North-East-Down world frame, metres. Origin on the terrain surface at the
    encounter origin, so ``pos_ned_m[2] = -(height above terrain)``. Flat earth: the
    encounters span a few hundred metres.
``_body``
    Aerospace body axes: x forward, y right wing, z down. JSBSim's body frame.
``_cb`` ("camera-style body", theory.md)
    The body frame with the camera-style axis names of theory.md:
    **X right, Y down, Z forward**. ``X = y_body, Y = z_body, Z = x_body``.
    The horizontal plane is Z-X.
``_cam``
    A camera mounted on the body: yawed by ``beta_c`` about Y (positive towards the right
    wing, theory.md: optical axis ``(sin beta_c, 0, cos beta_c)`` in cb axes), then pitched
    up by ``pitch_c`` about its X axis, then rolled by ``roll_c`` about its optical axis
    (positive: the image x axis turns towards +Y, i.e. the camera is rolled to the right).
    Image coordinates are ``x = f Xc / Zc`` (right) and ``y = f Yc / Zc`` (down) in pixels
    relative to the principal point.
``_traj`` (trajectory frame)
    The cb frame of a virtual, level aircraft flying exactly along the straight track:
    Z along the track course, X to its right, Y down. Egomotion compensation and the
    ground truth work in this frame.

All angles in radians unless the name says ``_deg``. Euler angles are JSBSim's 3-2-1
(yaw psi, pitch theta, roll phi).
"""

from __future__ import annotations

import functools
import math

import numpy as np

__all__ = [
    "CB_FROM_BODY",
    "rot_ned_from_body",
    "rot_cam_from_cb",
    "rot_ned_from_traj",
    "rot_cb_from_ned",
    "rot_cam_from_ned",
    "project_cam",
    "wrap_pi",
    "wrap_pi_float",
]

#: Maps aerospace body vectors (x fwd, y right, z down) to camera-style body vectors
#: (X right, Y down, Z forward).
CB_FROM_BODY = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])


#: Scalar types of the math fast path below; anything else takes the numpy path.
_SCALARS = frozenset((float, int, np.float64))


def rot_ned_from_body(phi_rad: float, theta_rad: float, psi_rad: float) -> np.ndarray:
    """Direction cosine matrix mapping body vectors to NED (3-2-1 Euler sequence)."""
    if type(phi_rad) in _SCALARS and type(theta_rad) in _SCALARS and type(psi_rad) in _SCALARS:
        # Scalars (every frame's poses): math's sin/cos, a third of numpy's per-call cost.
        cph, sph = math.cos(phi_rad), math.sin(phi_rad)
        cth, sth = math.cos(theta_rad), math.sin(theta_rad)
        cps, sps = math.cos(psi_rad), math.sin(psi_rad)
    else:
        cph, sph = np.cos(phi_rad), np.sin(phi_rad)
        cth, sth = np.cos(theta_rad), np.sin(theta_rad)
        cps, sps = np.cos(psi_rad), np.sin(psi_rad)
    return np.array(
        [
            [cth * cps, sph * sth * cps - cph * sps, cph * sth * cps + sph * sps],
            [cth * sps, sph * sth * sps + cph * cps, cph * sth * sps - sph * cps],
            [-sth, sph * cth, cph * cth],
        ]
    )


def _memo_rotation(maxsize: int):
    """For rotations asked for again and again with the same scalar arguments (a rig's few
    fixed mountings, one track course per encounter, one own attitude per camera frame that
    every stage asks for): calls with hashable (scalar) arguments are computed once, kept
    read-only in an LRU cache, and return a fresh copy; array arguments, which do not hash,
    are computed as they are."""

    def wrap(compute):
        cached = functools.lru_cache(maxsize=maxsize)(lambda *args: _read_only(compute(*args)))

        @functools.wraps(compute)
        def rotation(*args, **kwargs):
            if kwargs:
                return compute(*args, **kwargs)
            try:
                return cached(*args).copy()
            except TypeError:  # array arguments: not hashable, computed as they are
                return compute(*args)

        return rotation

    return wrap


def _read_only(r: np.ndarray) -> np.ndarray:
    r.flags.writeable = False
    return r


def rot_cam_from_cb(beta_c_rad: float, pitch_c_rad: float = 0.0, roll_c_rad: float = 0.0) -> np.ndarray:
    """Rotation mapping camera-style body vectors to camera vectors for a mounting.

    Yaw alone gives theory.md's ``Xc = X cos b - Z sin b, Yc = Y, Zc = X sin b + Z cos b``.
    """
    return _rot_cam_from_cb(beta_c_rad, pitch_c_rad, roll_c_rad)


@_memo_rotation(256)
def _rot_cam_from_cb(beta_c_rad, pitch_c_rad, roll_c_rad) -> np.ndarray:
    cb, sb = np.cos(beta_c_rad), np.sin(beta_c_rad)
    yaw = np.array([[cb, 0.0, -sb], [0.0, 1.0, 0.0], [sb, 0.0, cb]])
    cp, sp = np.cos(pitch_c_rad), np.sin(pitch_c_rad)
    # Pitch up: the optical axis (0, -sin p, cos p) of the yawed frame becomes (0, 0, 1).
    pitch = np.array([[1.0, 0.0, 0.0], [0.0, cp, sp], [0.0, -sp, cp]])
    cr, sr = np.cos(roll_c_rad), np.sin(roll_c_rad)
    roll = np.array([[cr, sr, 0.0], [-sr, cr, 0.0], [0.0, 0.0, 1.0]])
    return roll @ pitch @ yaw


@_memo_rotation(256)
def rot_ned_from_traj(course_rad: float) -> np.ndarray:
    """Rotation mapping trajectory-frame (X right, Y down, Z along track) vectors to NED."""
    # A level body with heading = course, expressed in cb axes.
    return rot_ned_from_body(0.0, 0.0, course_rad) @ CB_FROM_BODY.T


@_memo_rotation(16)
def rot_cb_from_ned(phi_rad: float, theta_rad: float, psi_rad: float) -> np.ndarray:
    """Rotation mapping NED vectors to camera-style body vectors."""
    return CB_FROM_BODY @ rot_ned_from_body(phi_rad, theta_rad, psi_rad).T


def rot_cam_from_ned(
    phi_rad: float, theta_rad: float, psi_rad: float, beta_c_rad: float, pitch_c_rad: float = 0.0, roll_c_rad: float = 0.0
) -> np.ndarray:
    """Rotation mapping NED vectors to a body-mounted camera's frame."""
    return rot_cam_from_cb(beta_c_rad, pitch_c_rad, roll_c_rad) @ rot_cb_from_ned(phi_rad, theta_rad, psi_rad)


def project_cam(p_cam: np.ndarray, focal_px: float) -> np.ndarray:
    """Pinhole projection of camera-frame points (..., 3) to image (x, y) pixels relative to
    the principal point. Points behind the camera give NaN."""
    p = np.asarray(p_cam, dtype=float)
    z = p[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        x = np.where(z > 0, focal_px * p[..., 0] / z, np.nan)
        y = np.where(z > 0, focal_px * p[..., 1] / z, np.nan)
    return np.stack([x, y], axis=-1)


_TWO_PI = 2.0 * math.pi


def wrap_pi_float(angle_rad: float) -> float:
    """:func:`wrap_pi` of one float, in plain arithmetic: Python's float modulo is numpy's
    (fmod, then the divisor's sign), so the result is bit-identical to the array path. The
    autopilot's compiled laws (sim/flight/autopilot.py) compile this same function."""
    a = (angle_rad + math.pi) % _TWO_PI - math.pi
    return math.pi if a == -math.pi else a


def wrap_pi(angle_rad):
    """Wrap angles to (-pi, pi]."""
    if type(angle_rad) is float:
        return wrap_pi_float(angle_rad)
    a = np.mod(np.asarray(angle_rad, dtype=float) + np.pi, 2.0 * np.pi) - np.pi
    a = np.where(a == -np.pi, np.pi, a)
    return a if np.ndim(a) else float(a)
