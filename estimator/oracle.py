"""Ideal disc-model image parameters and straight-line ground truth (the estimator's oracle).

Usable by tests, by an analytic sensor and by anyone who needs exact image parameters of
an intruder modelled as discs of diameter R (docs/estimator.md, 'The oracle').

Frames: positions are in the camera-style body / trajectory frame (``_cb``: X right,
Y down, Z forward, metres); a camera is yawed by ``beta_c_rad`` about Y
(``Xc = X cos b - Z sin b, Yc = Y, Zc = X sin b + Z cos b``).

The disc model
    * Horizontal: a disc of diameter R in the horizontal plane at the intruder centre.
      Image x depends only on (Xc, Zc) (``x = f Xc / Zc``), so the image's horizontal edges
      are the two tangent lines from the camera centre to the disc's circle in the Zc-Xc
      plane, at view angles ``beta_1,2 = theta -/+ asin(R / (2 d_h))`` with
      ``theta = atan2(Xc, Zc)``, ``d_h = hypot(Xc, Zc)``; ``x -/+ S_x/2 = f tan(beta_1,2)``.
    * Vertical: a disc of diameter R in the camera's vertical plane through the intruder
      centre, i.e. the plane ``Xc = const`` spanned by the camera's Y axis and its optical
      axis. Image y depends only on (Yc, Zc) (``y = f Yc / Zc``) and this disc projects onto
      the Zc-Yc plane as a full circle of diameter R, so the vertical geometry is exactly the
      horizontal one with Yc in place of Xc: ``alpha_1,2 = phi -/+ asin(R / (2 d_v))`` with
      ``phi = atan2(Yc, Zc)``, ``d_v = hypot(Yc, Zc)``; ``y -/+ S_y'/2 = f tan(alpha_1,2)``.
      This choice makes ``L3 = ȳ/S̄y'`` and the vertical half of L1 linear in time to the
      same order as the horizontal laws (a disc in the plane through the line of sight
      would mix the horizontal offset into S_y' at first order). S_y' is the *extended*
      vertical size; a measured size of an intruder of height H is ``S_y ≈ k S_y'``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .core import wrap_angle_rad

__all__ = [
    "DiscImage",
    "TrueCpa",
    "camera_from_cb",
    "disc_image_parameters",
    "straight_line_positions",
    "straight_line_truth",
]


@dataclass(frozen=True)
class DiscImage:
    """Ideal image parameters (px, relative to the principal point), arrays like the input.

    NaN where the disc is not wholly in front of the camera (an edge view angle at or
    beyond 90 deg, or the camera inside the disc's circle).
    """

    x_px: np.ndarray
    y_px: np.ndarray
    sx_px: np.ndarray
    sy_px: np.ndarray


@dataclass(frozen=True)
class TrueCpa:
    """Ground truth of a straight-line encounter at time ``t_s`` (distances in units of R).

    ``ttcpa_s`` time to the 3D closest point; ``cpa_h`` horizontal distance there; ``cpa_v``
    signed vertical offset (positive: intruder below, Y down); ``cpa_v_h`` the same in units
    of H (NaN without ``h_m``); ``beta_cpa_rad`` direction in the horizontal plane from +Z
    towards +X, in (-pi, pi]. The horizontal closest point (the estimator's P1):
    ``ttcpa_x_s``, ``cpa_h_x``, ``beta_cpa_x_rad``; the vertical crossing ``ttc_y_s``
    (time to Y = 0; inf when the vertical velocity is zero).
    """

    t_s: np.ndarray
    ttcpa_s: np.ndarray
    cpa_h: np.ndarray
    cpa_v: np.ndarray
    cpa_v_h: np.ndarray
    beta_cpa_rad: np.ndarray
    ttcpa_x_s: np.ndarray
    cpa_h_x: np.ndarray
    beta_cpa_x_rad: np.ndarray
    ttc_y_s: np.ndarray


def camera_from_cb(p_cb_m, beta_c_rad):
    """(Xc, Yc, Zc) of camera-style body points (..., 3) for a camera yawed by ``beta_c_rad``.

    ``beta_c_rad`` broadcasts against the leading dimensions of ``p_cb_m``.
    """
    p = np.asarray(p_cb_m, dtype=float)
    b = np.asarray(beta_c_rad, dtype=float)
    cb, sb = np.cos(b), np.sin(b)
    x, y, z = p[..., 0], p[..., 1], p[..., 2]
    return x * cb - z * sb, y, x * sb + z * cb


def _tangent_pair(lateral, zc, r_m, f_px):
    d = np.hypot(lateral, zc)
    centre = np.arctan2(lateral, zc)
    with np.errstate(invalid="ignore"):
        half = np.arcsin(0.5 * r_m / d)
    lo, hi = centre - half, centre + half
    ok = (zc > 0) & (d > 0.5 * r_m) & (lo > -0.5 * np.pi) & (hi < 0.5 * np.pi)
    with np.errstate(invalid="ignore"):
        t_lo, t_hi = f_px * np.tan(lo), f_px * np.tan(hi)
    return np.where(ok, 0.5 * (t_lo + t_hi), np.nan), np.where(ok, t_hi - t_lo, np.nan)


def disc_image_parameters(p_cb_m, r_m: float, beta_c_rad, f_px: float) -> DiscImage:
    """Exact tangent-line image of the two discs of diameter ``r_m`` (module docstring).

    ``p_cb_m`` (..., 3) intruder centre relative to the camera, camera-style body frame (m);
    returns centroids ``x_px, y_px`` and sizes ``sx_px`` (horizontal) and ``sy_px`` (the
    extended vertical size S_y'), each of shape ``p_cb_m.shape[:-1]``.
    """
    xc, yc, zc = camera_from_cb(p_cb_m, beta_c_rad)
    x, sx = _tangent_pair(xc, zc, r_m, f_px)
    y, sy = _tangent_pair(yc, zc, r_m, f_px)
    return DiscImage(x, y, sx, sy)


def straight_line_positions(p_cb_m, v_cb_mps, t_ref_s, t_s) -> np.ndarray:
    """Relative positions ``p + v (t - t_ref)`` (m) of straight-line motion.

    ``p_cb_m`` and ``v_cb_mps`` (..., 3) at ``t_ref_s`` (...,); ``t_s`` (..., w).
    Returns (..., w, 3).
    """
    p = np.asarray(p_cb_m, dtype=float)[..., None, :]
    v = np.asarray(v_cb_mps, dtype=float)[..., None, :]
    dt = (np.asarray(t_s, dtype=float) - np.asarray(t_ref_s, dtype=float)[..., None])[..., None]
    return p + v * dt


def straight_line_truth(p_cb_m, v_cb_mps, t_s, r_m: float, h_m: float | None = None) -> TrueCpa:
    """Ground truth from the relative position ``p_cb_m`` (m) and velocity ``v_cb_mps`` (m/s)
    at time ``t_s`` (straight-line extrapolation), arrays (..., 3). Distances / ``r_m``."""
    p = np.asarray(p_cb_m, dtype=float)
    v = np.asarray(v_cb_mps, dtype=float)
    t = np.broadcast_to(np.asarray(t_s, dtype=float), p.shape[:-1])
    vv = np.einsum("...i,...i->...", v, v)
    with np.errstate(divide="ignore", invalid="ignore"):
        tt = np.where(vv > 0, -np.einsum("...i,...i->...", p, v) / vv, 0.0)
    pm = p + tt[..., None] * v
    vh2 = v[..., 0] ** 2 + v[..., 2] ** 2
    with np.errstate(divide="ignore", invalid="ignore"):
        tx = np.where(vh2 > 0, -(p[..., 0] * v[..., 0] + p[..., 2] * v[..., 2]) / vh2, 0.0)
        ty = np.where(v[..., 1] != 0, -p[..., 1] / v[..., 1], np.inf)
    px = p + tx[..., None] * v
    cpa_v = pm[..., 1] / r_m
    return TrueCpa(
        t_s=t,
        ttcpa_s=tt,
        cpa_h=np.hypot(pm[..., 0], pm[..., 2]) / r_m,
        cpa_v=cpa_v,
        cpa_v_h=cpa_v * r_m / h_m if h_m is not None else np.full_like(cpa_v, np.nan),
        beta_cpa_rad=wrap_angle_rad(np.arctan2(pm[..., 0], pm[..., 2])),
        ttcpa_x_s=tx,
        cpa_h_x=np.hypot(px[..., 0], px[..., 2]) / r_m,
        beta_cpa_x_rad=wrap_angle_rad(np.arctan2(px[..., 0], px[..., 2])),
        ttc_y_s=ty,
    )
