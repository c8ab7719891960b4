"""Monocular estimation of TTCPA, CPA and direction from one camera (docs/theory.md eqs 1-15).

Pure, vectorised math: no state, no logging in the hot path, numpy only.

Frames (docs/theory.md, sim/core/frames.py): the camera-style body (``_cb``) frame has
**X right, Y down, Z forward**, the horizontal plane is Z-X; after egomotion compensation it
is the trajectory frame. A camera is yawed by ``beta_c_rad`` about Y:
``Xc = X cos b - Z sin b, Yc = Y, Zc = X sin b + Z cos b``. Image coordinates ``x`` (right)
and ``y`` (down) are pixels relative to the principal point, ``f_px`` the focal length.

Units: times in seconds, image quantities in pixels, every distance result (CPA, P1, P2) in
units of the intruder's characteristic horizontal size R (its wingspan), except
``cpa_v_h`` which is in units of the intruder height H (``cpa_v / k`` with ``k = H / R``).

Per window (arrays over the frames of one sliding window) the chain is:

1. modified image parameters ``S̄x, x̄, S̄y', ȳ`` (:func:`modified_image_parameters`);
2. the three linear laws ``L1 = (1/S̄x + 1/S̄y')/2``, ``L2 = x̄/S̄x``, ``L3 = ȳ/S̄y'``
   (:func:`linear_laws`) and their least-squares lines ``L = c + a tau``;
3. the horizontal closest point P1 (eqs 6-7);
4. the vertical rule: crossing the own horizontal plane or parallel to it, decided on the
   image *positions* with one depth shared by x̄, ȳ and the consistent sizes (a projective
   fit of straight-line relative motion; collapsed sizes, a lost wing, left out), the
   intruder's height line's slope tested for significance (:func:`_vertical_test`,
   :class:`EstimatorConfig`);
5. for a crossing, the crossing point P2 (eqs 9-10) and the 3D minimum by interpolation
   (eqs 11-14); for a parallel encounter P1 with ``CPA'_y/y = 2 mean(L3)`` (eq 8).

Two deliberate numerical choices, both algebraically identical to theory.md:

* The lines are fitted against ``tau = t - t_ref`` with ``t_ref`` the last sample time
  instead of the absolute time t, so ``c`` is the line's value at the estimate time and
  large absolute clocks do not cost precision; absolute times are ``t_ref + tau``.
* Eq 12's ``D = (P2 - P1) / (t_C/y - t_C/x)`` is evaluated as the fitted relative velocity
  (the slopes ``(2 a2, 2 a3, 2 f a1)`` rotated to body axes). P1 and P2 are points of the
  same fitted line at ``t_C/x`` and ``t_C/y``, so the two are equal; the slope form stays
  regular when ``t_C/y = t_C/x`` (the only singular case of the difference quotient) and is
  not ill-conditioned close to it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

__all__ = [
    "EstimatorConfig",
    "LineFit",
    "CpaEstimate",
    "CpaEstimateBatch",
    "ModifiedImageParameters",
    "modified_image_parameters",
    "linear_laws",
    "estimate",
    "estimate_batch",
    "estimate_window",
    "t_critical",
    "student_t_central_mass",
    "wrap_angle_rad",
]


def wrap_angle_rad(angle_rad):
    """Wrap angles (radians, scalar or array) to (-pi, pi]."""
    if type(angle_rad) is float or type(angle_rad) is np.float64:
        # Python's float modulo is numpy's (fmod, then the divisor's sign): the same result.
        return float(math.pi - (math.pi - angle_rad) % _TWO_PI)
    a = np.pi - np.mod(np.pi - np.asarray(angle_rad, dtype=float), 2.0 * np.pi)
    return a if np.ndim(a) else float(a)


_TWO_PI = 2.0 * np.pi


@dataclass(frozen=True)
class EstimatorConfig:
    """Parameters of the estimator (all validated by :meth:`validate`).

    ``window_frames``
        Frames in the sliding least-squares window (>= 3: the slope test needs residual
        degrees of freedom). The flight test used 7 frames (about 1 s at 7.5 fps).

    The vertical rule (docs/estimator.md, "Vertical rule") decides from the image
    *positions*, which a lost wing barely moves, with the sizes as evidence only where they are
    consistent. Straight-line relative motion keeps the camera-frame coordinates (Xc, Y, Zc)
    linear in time, so ``x̄ = f Xc / Zc`` and ``ȳ = f Y / Zc`` share one depth
    ``Zc ∝ 1 + r tau`` and every consistent size obeys ``S̄ (1 + r tau) = S̄0`` (the law L1).
    One weighted least-squares fit of the window's rows
    ``x̄ (1 + r tau) = px + qx tau``, ``ȳ (1 + r tau) = py + qy tau`` and
    ``S̄ (1 + r tau) = S̄0`` (for S̄x and S̄y' each, over its consistent frames) gives the
    height ``Y(tau) ∝ py + qy tau``: parallel iff ``qy = 0``, and the crossing time
    ``t_C/y^v = -py / qy`` (where ȳ = 0, the zero of L3 and L3x too). No size enters the
    height line: where every size is collapsed the bearings alone carry the depth (their
    curvature near the closest point). A crossing of the own horizontal plane is accepted iff
    all three hold:

    ``crossing_t_stat_min``
        the slope is significant: ``|qy| / se(qy)`` reaches the Student t value that has, at the
        fit's degrees of freedom (its rows less its unknowns), the two-sided significance that
        ``crossing_t_stat_min`` has at ``window_frames - 2`` (a line over the window's frames);
        ``se(qy)`` is scaled by the fit's own residuals;
    ``crossing_horizon_s``
        ``|t_C/y^v - t| <= crossing_horizon_s`` (an absolute cap: a slope that is zero up to
        rounding puts the crossing far away);
    ``crossing_horizon_ratio``, ``crossing_horizon_min_s``
        the crossing happens on the encounter's own time scale,
        ``|t_C/y^v - t| <= crossing_horizon_ratio * max(|t_C/x - t|, crossing_horizon_min_s)``:
        a crossing further away than that changes the vertical offset before the
        horizontal closest point by less than ``1 / crossing_horizon_ratio`` of the current
        offset (the parallel branch's error is bounded by it), and it is where the crossing
        times of turbulence-driven height wander and of slope noise lie (an offset Y and a
        spurious vertical speed dv put the crossing at Y / dv, many seconds away).

    The fit's weights are the measurement errors (only their ratios matter, since ``se(qy)``
    is scaled by the residuals), measured on the rendered sensor's windows near the closest
    point (docs/estimator.md):

    ``crossing_centroid_x_sigma_px``, ``crossing_centroid_y_sigma_px``
        the centroid's error about the fitted motion (px); x is the larger, since a lost wing
        moves the box centre sideways;
    ``crossing_size_sigma``
        a consistent size's relative error about its law;
    ``crossing_size_tolerance``
        Relative tolerance of ``1/S̄`` about the window's line of ``1/S̄`` against time (the law
        L1 holds for each size): a frame is consistent when ``|w / line - 1| <=`` it. The line
        is the one through two frames that most frames are consistent with, that no frame lies
        below by more than the tolerance (a frame's size may fall short of the true one, a
        lost wing, but not exceed it) and on which the size does not shrink (the range does
        not grow while the intruder closes); frames above it are collapsed and left out.
    ``crossing_min_frames``
        Fewest consistent frames of a size for its rows to enter the fit (>= 3); with fewer
        the size is left out of it.
    ``crossing_residual_floor``
        Lower bound of the fit's residual scale (in units of the stated errors) used in
        ``se(qy)``. Keeps the t statistic finite on noise-free input, where the residuals
        are rounding only; it is far below any real measurement noise.
    """

    window_frames: int = field(default=7, metadata={"ge": 3, "doc": "frames per least-squares window"})
    crossing_horizon_s: float = field(default=60.0, metadata={"gt": 0, "doc": "max |t_C/y - t| of an accepted crossing"})
    crossing_t_stat_min: float = field(default=3.0, metadata={"ge": 0, "doc": "significance of an accepted crossing's height slope, as the t value of a line over the window"})
    crossing_horizon_ratio: float = field(default=2.0, metadata={"gt": 0, "doc": "max |t_C/y - t| / max(|t_C/x - t|, crossing_horizon_min_s) of an accepted crossing"})
    crossing_horizon_min_s: float = field(default=2.0, metadata={"gt": 0, "doc": "floor of the time to the horizontal CPA in the relative horizon (s)"})
    crossing_size_tolerance: float = field(default=0.15, metadata={"gt": 0, "lt": 1, "doc": "relative tolerance of 1/S about its line for a frame to count as not collapsed"})
    crossing_min_frames: int = field(default=4, metadata={"ge": 3, "doc": "fewest consistent frames of a size for its rows to enter the vertical rule's fit"})
    crossing_centroid_x_sigma_px: float = field(default=1.0, metadata={"gt": 0, "doc": "centroid x error about the fitted motion (px), the vertical rule's weight"})
    crossing_centroid_y_sigma_px: float = field(default=0.7, metadata={"gt": 0, "doc": "centroid y error about the fitted motion (px), the vertical rule's weight"})
    crossing_size_sigma: float = field(default=0.10, metadata={"gt": 0, "doc": "relative error of a consistent size about its law, the vertical rule's weight"})
    crossing_residual_floor: float = field(default=1e-9, metadata={"ge": 0, "doc": "floor of the vertical rule fit's residual scale in se(qy)"})

    def validate(self) -> None:
        """Raise ``ValueError('field: reason')`` for the first invalid field."""
        if isinstance(self.window_frames, bool) or not isinstance(self.window_frames, (int, np.integer)):
            raise ValueError(f"window_frames: must be an integer, got {self.window_frames!r}")
        if self.window_frames < 3:
            raise ValueError(f"window_frames: must be >= 3 (the slope test needs residuals), got {self.window_frames}")
        if isinstance(self.crossing_min_frames, bool) or not isinstance(self.crossing_min_frames, (int, np.integer)):
            raise ValueError(f"crossing_min_frames: must be an integer, got {self.crossing_min_frames!r}")
        if self.crossing_min_frames < 3:
            raise ValueError(f"crossing_min_frames: must be >= 3 (the slope test needs residuals), got {self.crossing_min_frames}")
        for name, lo, strict in (
            ("crossing_horizon_s", 0.0, True),
            ("crossing_t_stat_min", 0.0, False),
            ("crossing_horizon_ratio", 0.0, True),
            ("crossing_horizon_min_s", 0.0, True),
            ("crossing_size_tolerance", 0.0, True),
            ("crossing_centroid_x_sigma_px", 0.0, True),
            ("crossing_centroid_y_sigma_px", 0.0, True),
            ("crossing_size_sigma", 0.0, True),
            ("crossing_residual_floor", 0.0, False),
        ):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)) or not math.isfinite(v):
                raise ValueError(f"{name}: must be a finite number, got {v!r}")
            if (strict and not v > lo) or (not strict and not v >= lo):
                raise ValueError(f"{name}: must be {'>' if strict else '>='} {lo}, got {v}")
        if not self.crossing_size_tolerance < 1.0:
            raise ValueError(f"crossing_size_tolerance: must be < 1, got {self.crossing_size_tolerance}")


@dataclass(frozen=True)
class LineFit:
    """Least-squares lines ``L_i(t) = c_i + a_i (t - t_ref_s)`` of the three laws.

    ``L1`` is in 1/px (``≈ Zc / (2 f R)``), ``L2`` and ``L3`` are dimensionless
    (``≈ Xc / (2 R)``, ``≈ Y / (2 R)``); slopes ``a_i`` are per second. ``c_i`` is the line's
    value at ``t_ref_s`` (the estimate time), ``sigma_i`` the residual standard deviation.
    """

    t_ref_s: float
    a1: float
    c1: float
    a2: float
    c2: float
    a3: float
    c3: float
    sigma1: float
    sigma2: float
    sigma3: float


@dataclass(frozen=True)
class CpaEstimate:
    """One window's estimate (distances in units of R unless stated, angles wrapped to (-pi, pi]).

    Final (3D-minimum) values:
      ``t_s`` time of the estimate (the window's last sample); ``ttcpa_s`` time to the 3D
      closest point from ``t_s`` (negative once it has passed); ``t_cpa_s`` its absolute time;
      ``cpa_h`` horizontal distance at the closest point (>= 0); ``cpa_v`` signed vertical
      offset at the closest point, positive when the intruder is *below* (Y down);
      ``cpa_v_h`` the same in units of the intruder height H (``cpa_v / k``; NaN when no
      size ratio was given); ``beta_cpa_rad`` direction of the closest point in the
      horizontal plane from +Z (forward) towards +X (right).
    Vertical situation:
      ``crossing`` True when the vertical rule accepted a crossing of the own horizontal
      plane (P2 and the interpolation were used), False for a parallel encounter (P1 is the
      3D minimum); ``tc_y_s`` the absolute crossing time ``-c3/a3`` of the L3 line (reported
      even when not accepted; inf/NaN when a3 = 0); ``a3_t_stat`` the t statistic of the
      slope the rule tests, the height line of its projective fit (:class:`EstimatorConfig`).
    Horizontal closest point P1 (eqs 6-8):
      ``tc_x_s`` absolute time, ``ttcpa_x_s = tc_x_s - t_s``, ``cpa_h_x = |CPA_x/x|``,
      ``beta_cpa_x_rad``, ``cpa_v_x`` vertical offset at P1 (``2 (c3 + a3 t_C/x)`` for a
      crossing, ``2 mean(L3)`` for a parallel encounter).
    Crossing point P2 (eqs 9-10), NaN unless ``crossing``:
      ``cpa_h_y = CPA_x/y`` and ``beta_cpa_y_rad``.
    ``p1_cb``, ``p2_cb``, ``pm_cb``: the points P1, P2 and the 3D minimum P_M as
    (X, Y, Z) in the camera-style body frame, units of R.
    ``fit``: the line fits. ``valid``: False when the horizontal geometry is degenerate (no
    relative motion in the image: a1 = a2 = 0) and every result is NaN.
    """

    t_s: float
    ttcpa_s: float
    t_cpa_s: float
    cpa_h: float
    cpa_v: float
    cpa_v_h: float
    beta_cpa_rad: float
    crossing: bool
    tc_x_s: float
    ttcpa_x_s: float
    cpa_h_x: float
    beta_cpa_x_rad: float
    cpa_v_x: float
    tc_y_s: float
    cpa_h_y: float
    beta_cpa_y_rad: float
    a3_t_stat: float
    p1_cb: tuple[float, float, float]
    p2_cb: tuple[float, float, float]
    pm_cb: tuple[float, float, float]
    fit: LineFit
    valid: bool


_SCALAR_FIELDS = (
    "t_s", "ttcpa_s", "t_cpa_s", "cpa_h", "cpa_v", "cpa_v_h", "beta_cpa_rad", "tc_x_s", "ttcpa_x_s",
    "cpa_h_x", "beta_cpa_x_rad", "cpa_v_x", "tc_y_s", "cpa_h_y", "beta_cpa_y_rad", "a3_t_stat",
)
_FIT_FIELDS = ("a1", "c1", "a2", "c2", "a3", "c3", "sigma1", "sigma2", "sigma3")


@dataclass(frozen=True)
class CpaEstimateBatch:
    """Many windows' estimates as arrays of shape (n_windows,) (``p*_cb``: (n_windows, 3)).

    Field meanings as in :class:`CpaEstimate`; the fit coefficients are flattened into
    ``a1 .. sigma3``. ``item(i)`` gives one :class:`CpaEstimate`.
    """

    t_s: np.ndarray
    ttcpa_s: np.ndarray
    t_cpa_s: np.ndarray
    cpa_h: np.ndarray
    cpa_v: np.ndarray
    cpa_v_h: np.ndarray
    beta_cpa_rad: np.ndarray
    crossing: np.ndarray
    tc_x_s: np.ndarray
    ttcpa_x_s: np.ndarray
    cpa_h_x: np.ndarray
    beta_cpa_x_rad: np.ndarray
    cpa_v_x: np.ndarray
    tc_y_s: np.ndarray
    cpa_h_y: np.ndarray
    beta_cpa_y_rad: np.ndarray
    a3_t_stat: np.ndarray
    p1_cb: np.ndarray
    p2_cb: np.ndarray
    pm_cb: np.ndarray
    a1: np.ndarray
    c1: np.ndarray
    a2: np.ndarray
    c2: np.ndarray
    a3: np.ndarray
    c3: np.ndarray
    sigma1: np.ndarray
    sigma2: np.ndarray
    sigma3: np.ndarray
    valid: np.ndarray

    def __len__(self) -> int:
        return int(self.t_s.shape[0])

    def item(self, i: int) -> CpaEstimate:
        """The i-th window's estimate as a :class:`CpaEstimate` of Python floats."""
        # ndarray.item gives the Python float of an element (the same value as float(a[i])).
        fit = LineFit(t_ref_s=float(self.t_s.item(i)), **{k: float(getattr(self, k).item(i)) for k in _FIT_FIELDS})
        return CpaEstimate(
            **{k: float(getattr(self, k).item(i)) for k in _SCALAR_FIELDS},
            crossing=bool(self.crossing[i]),
            p1_cb=tuple(self.p1_cb[i].tolist()),
            p2_cb=tuple(self.p2_cb[i].tolist()),
            pm_cb=tuple(self.pm_cb[i].tolist()),
            fit=fit,
            valid=bool(self.valid[i]),
        )


@dataclass(frozen=True)
class ModifiedImageParameters:
    """``S̄x, x̄, S̄y', ȳ`` (pixels) of docs/theory.md, arrays shaped like the inputs."""

    sx_bar_px: np.ndarray
    x_bar_px: np.ndarray
    sy_bar_px: np.ndarray
    y_bar_px: np.ndarray


def modified_image_parameters(x_px, y_px, sx_px, sy_px, f_px) -> ModifiedImageParameters:
    """Modified image size and position (theory.md, 'Image parameters per frame').

    ``sy_px`` is the *extended* vertical size S_y' (the vertical size of a disc of diameter
    R). The cosine factors and the ``1 - S̄²/(16 f²)`` correction remove the first-order
    projection effects of a finite-size object off the optical axis.
    """
    x = np.asarray(x_px, dtype=float)
    y = np.asarray(y_px, dtype=float)
    sx = np.asarray(sx_px, dtype=float)
    sy = np.asarray(sy_px, dtype=float)
    f = np.asarray(f_px, dtype=float)
    # cos(atan(u)) = 1/sqrt(1+u^2): avoids two transcendental calls per edge.
    u1, u2 = (x - 0.5 * sx) / f, (x + 0.5 * sx) / f
    sx_bar = sx * (1.0 / np.sqrt(1.0 + u1 * u1) + 1.0 / np.sqrt(1.0 + u2 * u2))
    v1, v2 = (y - 0.5 * sy) / f, (y + 0.5 * sy) / f
    sy_bar = sy * (1.0 / np.sqrt(1.0 + v1 * v1) + 1.0 / np.sqrt(1.0 + v2 * v2))
    inv16f2 = 1.0 / (16.0 * f * f)
    x_bar = x * (1.0 - sx_bar * sx_bar * inv16f2)
    y_bar = y * (1.0 - sy_bar * sy_bar * inv16f2)
    return ModifiedImageParameters(sx_bar, x_bar, sy_bar, y_bar)


def linear_laws(x_px, y_px, sx_px, sy_px, f_px) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The three laws of eqs 3-5 per frame: ``L1`` (1/px), ``L2``, ``L3`` (dimensionless).

    ``L1 = (1/S̄x + 1/S̄y')/2 ≈ Zc/(2 f R)``, ``L2 = x̄/S̄x ≈ Xc/(2 R)``,
    ``L3 = ȳ/S̄y' ≈ Y/(2 R)``; each is linear in time for straight-line relative motion.
    """
    return _laws(modified_image_parameters(x_px, y_px, sx_px, sy_px, f_px))


def _laws(m: ModifiedImageParameters):
    """L1, L2, L3 of modified image parameters (the one place their formulas live)."""
    l1 = 0.5 * (1.0 / m.sx_bar_px + 1.0 / m.sy_bar_px)
    return l1, m.x_bar_px / m.sx_bar_px, m.y_bar_px / m.sy_bar_px


def _as_windows(name: str, a, shape: tuple[int, int] | None) -> np.ndarray:
    arr = np.asarray(a, dtype=float)
    if arr.ndim != 2:
        raise ValueError(f"{name}: expected shape (n_windows, window), got {arr.shape}")
    if shape is not None and arr.shape != shape:
        raise ValueError(f"{name}: shape {arr.shape} differs from t_s's {shape}")
    return arr


def _per_window(name: str, a, n: int) -> np.ndarray:
    arr = np.asarray(a, dtype=float)
    if arr.ndim == 0:
        return np.full(n, float(arr))
    if arr.shape != (n,):
        raise ValueError(f"{name}: expected a scalar or shape ({n},), got {arr.shape}")
    return arr


def estimate_batch(
    t_s,
    x_px,
    y_px,
    sx_px,
    sy_px,
    beta_c_rad,
    f_px,
    config: EstimatorConfig | None = None,
    size_ratio=None,
) -> CpaEstimateBatch:
    """Estimate many windows at once.

    ``t_s`` (s), ``x_px``, ``y_px``, ``sx_px``, ``sy_px`` (px; ``sy_px`` is the extended
    vertical size S_y') have shape (n_windows, window); each row is one window in time
    order (strictly increasing times). ``beta_c_rad`` (camera yaw), ``f_px`` (focal length)
    and ``size_ratio`` (k = H/R, for ``cpa_v_h``; None gives NaN) are scalars or arrays of
    shape (n_windows,). The window length is the arrays' second dimension (>= 3);
    ``config`` supplies the vertical rule. Invalid inputs (non-positive sizes, non-finite
    values, non-increasing times) are not checked here, for speed: they give NaN or
    meaningless rows (use :func:`estimate` for a checked single window).
    """
    cfg = config if config is not None else EstimatorConfig()
    cfg.validate()
    t = _as_windows("t_s", t_s, None)
    n, w = t.shape
    if w < 3:
        raise ValueError(f"t_s: a window needs >= 3 frames, got {w}")
    x = _as_windows("x_px", x_px, t.shape)
    y = _as_windows("y_px", y_px, t.shape)
    sx = _as_windows("sx_px", sx_px, t.shape)
    sy = _as_windows("sy_px", sy_px, t.shape)
    beta_c = _per_window("beta_c_rad", beta_c_rad, n)
    f = _per_window("f_px", f_px, n)
    k = _per_window("size_ratio", np.nan if size_ratio is None else size_ratio, n)
    return _estimate_batch(t, x, y, sx, sy, beta_c, f, k, cfg)


def _fit_lines(t, x, y, sx, sy, f, cfg: EstimatorConfig):
    """The laws' least-squares lines of (n, w) windows and the vertical rule's test:
    ``(t_ref, a, c, sigma, mean, vt)``, ``t_ref`` (n,), the others (3n,) with rows L1 (first
    n), L2, L3, and ``vt`` the :func:`_vertical_test` of the windows."""
    w = t.shape[1]
    m = modified_image_parameters(x, y, sx, sy, f[:, None])
    l1, l2, l3 = _laws(m)

    # Least squares against tau = t - t_ref (t_ref = last sample): c is the value at t_ref.
    t_ref = t[:, -1]
    tau = t - t_ref[:, None]
    tau_mean = tau.mean(axis=1)
    dtau = tau - tau_mean[:, None]
    sxx = np.einsum("ij,ij->i", dtau, dtau)
    inv_sxx = 1.0 / sxx
    dof = w - 2

    # The three lines in one pass: rows [L1; L2; L3] (3n, w), each row fitted alone (the
    # same per-row sums as fitting the laws one by one).
    law = np.concatenate((l1, l2, l3))
    dtau3 = np.concatenate((dtau, dtau, dtau))
    mean = law.mean(axis=1)
    dev = law - mean[:, None]
    a = np.einsum("ij,ij->i", dtau3, dev) * np.concatenate((inv_sxx, inv_sxx, inv_sxx))
    c = mean - a * np.concatenate((tau_mean, tau_mean, tau_mean))
    resid = dev - a[:, None] * dtau3
    sigma = np.sqrt(np.einsum("ij,ij->i", resid, resid) / dof)
    vt = _vertical_test(tau, m, cfg)
    return t_ref, a, c, sigma, mean, vt


#: Windows per block of the consistent-frame search (its (block, pairs, w) arrays stay small).
_CONSISTENT_BLOCK = 4096


def _consistent_frames(tau, w, tol: float):
    """Frames of (n, m) windows whose ``w = 1/S̄`` is consistent with the linear law of the
    size: ``(mask (n, m) bool, count (n,) int)``.

    When every frame lies within ``|w / line - 1| <= tol`` of the window's least-squares line
    of w, all are consistent (the usual case: no collapse). Otherwise the candidate lines are
    those through two of the window's frames; a line is admissible when it is positive, does
    not rise (w = 1/S does not grow: the image of a closing intruder does not shrink; a line
    running from the whole aircraft's frames down a collapse's would) and no frame lies below
    it by more than ``tol`` (``w / line >= 1 - tol``: an image can lose part of the aircraft,
    a collapse, which raises w, but not show more than the aircraft). The
    chosen line has the most frames within ``tol``, ties going to the lower line (the larger
    sizes); those frames are the consistent ones. Without an admissible line the count is 0."""
    n, m = w.shape
    mask = np.ones((n, m), dtype=bool)
    count = np.full(n, m, dtype=np.int64)
    tm = tau.mean(axis=1, keepdims=True)
    dt = tau - tm
    wm = w.mean(axis=1, keepdims=True)
    line = wm + (np.einsum("ij,ij->i", dt, w - wm) / np.einsum("ij,ij->i", dt, dt))[:, None] * dt
    fits = np.all((line > 0.0) & (np.abs(w / line - 1.0) <= tol), axis=1)
    rest = np.flatnonzero(~fits)
    if rest.size == 0:
        return mask, count
    i, j = np.triu_indices(m, 1)
    for lo in range(0, rest.size, _CONSISTENT_BLOCK):
        rows_out = rest[lo : lo + _CONSISTENT_BLOCK]
        tb, wb = tau[rows_out], w[rows_out]
        ti, wi = tb[:, i], wb[:, i]
        slope = (wb[:, j] - wi) / (tb[:, j] - ti)
        line = wi[:, :, None] + slope[:, :, None] * (tb[:, None, :] - ti[:, :, None])  # (b, pairs, m)
        r = wb[:, None, :] / line
        inside = np.abs(r - 1.0) <= tol
        admissible = np.all((line > 0.0) & (r >= 1.0 - tol), axis=2) & (slope <= 0.0)
        cnt = np.where(admissible, inside.sum(axis=2), -1)
        lmean = line.mean(axis=2)
        # Most frames first, then the lowest line: the mean is > 0 on admissible lines, and
        # lmean / (2 max) lies in (0, 1/2], so it only breaks ties of the count.
        scale = 2.0 * np.max(np.where(admissible, lmean, 0.0), axis=1, keepdims=True)
        scale = np.where(scale > 0.0, scale, 1.0)
        best = np.argmax(cnt - np.where(admissible, lmean / scale, 0.5), axis=1)
        rows = np.arange(best.size)
        c = np.maximum(cnt[rows, best], 0)
        mask[rows_out] = inside[rows, best] & (c > 0)[:, None]
        count[rows_out] = c
    return mask, count


def student_t_central_mass(t: float, dof: int) -> float:
    """``P(|T| <= t)`` for a Student t variable with ``dof >= 1`` (integer) degrees of freedom
    and ``t >= 0``, in closed form (Abramowitz & Stegun 26.7.3-4; pure Python, so the
    estimator needs no statistics library)."""
    th = math.atan(t / math.sqrt(dof))
    s, c = math.sin(th), math.cos(th)
    if dof % 2 == 1:
        if dof == 1:
            return 2.0 * th / math.pi
        term = acc = c
        for k in range(1, (dof - 3) // 2 + 1):
            term *= (2 * k) / (2 * k + 1) * c * c
            acc += term
        return 2.0 / math.pi * (th + s * acc)
    term = acc = 1.0
    for k in range(1, (dof - 2) // 2 + 1):
        term *= (2 * k - 1) / (2 * k) * c * c
        acc += term
    return s * acc


@lru_cache(maxsize=64)
def t_critical(t_min: float, dof_ref: int, dof: int) -> float:
    """The Student t value with, at ``dof`` (>= 1) degrees of freedom, the two-sided
    significance that ``t_min`` has at ``dof_ref``: ``t_min`` itself for ``dof == dof_ref``,
    inf when that significance is below the float resolution."""
    if dof == dof_ref:
        return float(t_min)
    mass = student_t_central_mass(float(t_min), dof_ref)
    if mass >= 1.0:
        return math.inf
    if mass <= 0.0:
        return 0.0
    lo, hi = 0.0, 1.0
    while student_t_central_mass(hi, dof) < mass:
        lo, hi = hi, 2.0 * hi
        if hi > 1e300:
            return math.inf
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid in (lo, hi):
            break
        if student_t_central_mass(mid, dof) < mass:
            lo = mid
        else:
            hi = mid
    return hi


@lru_cache(maxsize=64)
def _t_critical_table(t_min: float, w: int) -> np.ndarray:
    """:func:`t_critical` against a line over ``w`` frames, indexed by the degrees of freedom
    0 .. 4 w (inf at 0)."""
    table = np.array([math.inf] + [t_critical(t_min, w - 2, d) for d in range(1, 4 * w + 1)])
    table.setflags(write=False)
    return table


def _vertical_test(tau, m: ModifiedImageParameters, cfg: EstimatorConfig) -> dict:
    """The vertical rule's slope test of (n, w) windows (EstimatorConfig, docs/estimator.md):
    one weighted least-squares fit per window of the rows ``x̄ (1 + r tau) = px + qx tau``
    (weight ``1 / crossing_centroid_x_sigma_px``), ``ȳ (1 + r tau) = py + qy tau``
    (``1 / crossing_centroid_y_sigma_px``) and, for S̄x and S̄y' each with at least
    ``crossing_min_frames`` consistent frames, ``S̄ (1 + r tau) = S̄0`` over those frames
    (divided by ``crossing_size_sigma S̄``). Returns (n,) arrays: the height line's slope
    ``a = qy`` and value ``c = py`` at tau = 0, the slope's t statistic ``t`` and the
    critical value ``t_crit`` at the fit's degrees of freedom.

    The nuisance unknowns (px, qx; each size's S̄0) enter one block of rows each, so they are
    projected out of their block (the Schur complement of the normal equations): a block's
    residual at depth r is ``h + r g`` (``h``, ``g`` its right-hand side and depth column with
    the nuisance projected out), and the solve is the 3 x 3 system of (py, qy, r): the full
    fit's solution and its (py, qy, r) covariance block exactly. Every sum comes from the
    Gram matrices of a few vectors per window (one ``einsum`` each)."""
    n, w = tau.shape
    wx2 = cfg.crossing_centroid_x_sigma_px ** -2.0
    wy2 = cfg.crossing_centroid_y_sigma_px ** -2.0
    ws2 = cfg.crossing_size_sigma ** -2.0
    xb, yb = m.x_bar_px, m.y_bar_px
    # Gram matrix of (1, tau, x̄, tau x̄, ȳ, tau ȳ) per window.
    v = np.stack((np.ones_like(tau), tau, xb, tau * xb, yb, tau * yb), axis=1)
    gm = np.einsum("nkw,nlw->nkl", v, v)
    s1, st, stt = gm[:, 0, 0], gm[:, 0, 1], gm[:, 1, 1]
    # x block: (px, qx) projected out, (P u).(P v) = u.v - [u.1, u.tau] G11^-1 [v.1, v.tau].
    det11 = s1 * stt - st * st

    def proj(i, j):
        ui0, ui1, uj0, uj1 = gm[:, i, 0], gm[:, i, 1], gm[:, j, 0], gm[:, j, 1]
        return gm[:, i, j] - (ui0 * (stt * uj0 - st * uj1) + ui1 * (s1 * uj1 - st * uj0)) / det11

    # Block residual h + r g with h = P x̄, g = P(tau x̄) (the depth column is -tau x̄): each
    # block adds g.g to the depth's normal term n_rr, g.h to n_rh, h.h to rss_h; its residual
    # sum of squares at depth r is h.h + 2 r g.h + r^2 g.g.
    n_rr = wx2 * proj(3, 3)
    n_rh = wx2 * proj(3, 2)
    rss_h = wx2 * proj(2, 2)
    rows = np.full(n, 2 * w)
    unknowns = np.full(n, 5)
    with np.errstate(divide="ignore", invalid="ignore"):
        for size in (m.sx_bar_px, m.sy_bar_px):
            mask, cnt = _consistent_frames(tau, 1.0 / size, cfg.crossing_size_tolerance)
            used = cnt >= cfg.crossing_min_frames
            keep = (mask & used[:, None]).astype(float)
            # S̄ = S̄0 - r tau S̄ over sigma S̄: 1 = S̄0 / S̄ - r tau on the kept rows; S̄0's
            # column a = 1/S̄ projected out: h = P_a 1, g = P_a tau (residual h + r g).
            u = np.stack((keep / size, keep, keep * tau), axis=1)
            gs = np.einsum("nkw,nlw->nkl", u, u)
            aa = np.where(used, gs[:, 0, 0], 1.0)
            hh = gs[:, 1, 1] - gs[:, 0, 1] ** 2 / aa
            gh = gs[:, 2, 1] - gs[:, 0, 2] * gs[:, 0, 1] / aa
            gg = gs[:, 2, 2] - gs[:, 0, 2] ** 2 / aa
            n_rr = n_rr + ws2 * gg
            n_rh = n_rh + ws2 * gh
            rss_h = rss_h + ws2 * hh
            rows = rows + np.where(used, cnt, 0)
            unknowns = unknowns + used
    # y block with (py, qy, r): columns 1, tau, -tau ȳ; right-hand side ȳ. The symmetric
    # 3 x 3 normal matrix [[a, b, c], [b, d, e], [c, e, f]] is equilibrated (unit diagonal:
    # the depth's column carries tau ȳ, hundreds of times the others) and solved by its
    # cofactors: a window whose depth the rows leave undetermined (an image that does not
    # move, no consistent size) has det = 0 and gives NaN, not an exception for the batch.
    with np.errstate(divide="ignore", invalid="ignore"):
        da, dd, df = 1.0 / np.sqrt(wy2 * s1), 1.0 / np.sqrt(wy2 * stt), 1.0 / np.sqrt(wy2 * gm[:, 5, 5] + n_rr)
        b, c, e = wy2 * st * da * dd, -wy2 * gm[:, 0, 5] * da * df, -wy2 * gm[:, 1, 5] * dd * df
        # The blocks' depth column is -g: their right-hand side term is -g.h.
        r0, r1, r2 = wy2 * gm[:, 0, 4] * da, wy2 * gm[:, 1, 4] * dd, (-wy2 * gm[:, 5, 4] - n_rh) * df
        c00, c01, c02 = 1.0 - e * e, c * e - b, b * e - c
        c11, c12, c22 = 1.0 - c * c, b * c - e, 1.0 - b * b
        inv_det = 1.0 / (c00 + b * c01 + c * c02)
        py = (c00 * r0 + c01 * r1 + c02 * r2) * inv_det * da
        qy = (c01 * r0 + c11 * r1 + c12 * r2) * inv_det * dd
        r = (c02 * r0 + c12 * r1 + c22 * r2) * inv_det * df
        var_qy = c11 * inv_det * dd * dd
    # y residual ȳ - py - qy tau + r tau ȳ = c . (1, tau, ȳ, tau ȳ) with c = (-py, -qy, 1, r).
    cv = np.stack((-py, -qy, np.ones(n), r), axis=1)
    gy = gm[:, [0, 1, 4, 5]][:, :, [0, 1, 4, 5]]
    rss = wy2 * np.einsum("ni,nij,nj->n", cv, gy, cv) + rss_h + 2.0 * r * n_rh + r * r * n_rr
    dof = rows - unknowns
    with np.errstate(invalid="ignore"):
        scale = np.maximum(np.sqrt(np.maximum(rss, 0.0) / dof), cfg.crossing_residual_floor)
        t = np.abs(qy) / (scale * np.sqrt(var_qy))
    crit = _t_critical_table(float(cfg.crossing_t_stat_min), w)[dof]
    return {"a": qy, "c": py, "t": t, "t_crit": crit}


def _where(cond, a, b):
    """``np.where`` for arrays; for one window (numpy bool scalar) a plain choice, which costs
    a fraction of ``np.where``'s array set-up and gives the same value."""
    if isinstance(cond, (bool, np.bool_)):
        return a if cond else b
    return np.where(cond, a, b)


def _solve(a1, a2, a3, c1, c2, c3, a_v, c_v, t_v, crit_v, l3_mean, beta_c, f, k, cfg: EstimatorConfig) -> dict:
    """Steps 3-5 of the module docstring from the fitted lines: the one implementation, for
    numpy float64 scalars (one window) and (n,) arrays (a batch) alike (only numpy ufuncs and
    ``np.where``; vectors are (X, Y, Z) tuples of components)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        sb, cb = np.sin(beta_c), np.cos(beta_c)
        inv_f = 1.0 / f
        # P1, eqs 6-7: the camera-angle perturbation that minimises the horizontal CPA ...
        dbeta_x = np.arctan2(-a2 * cb * inv_f - a1 * sb, -a2 * sb * inv_f + a1 * cb)
        beta_p = beta_c + dbeta_x
        m11, m12 = np.sin(beta_p) * inv_f, -a1
        m21, m22 = np.cos(beta_p), -a2
        det = m11 * m22 - m12 * m21
        # ... then [[sin b'/f, -a1], [cos b', -a2]] [CPA_x/x / 2, t_C/x] = [c1, c2] by Cramer.
        half_cpa_xx = (c1 * m22 - m12 * c2) / det
        tc_x = (m11 * c2 - m21 * c1) / det
        cpa_xx = 2.0 * half_cpa_xx
        beta_x = wrap_angle_rad(-dbeta_x + np.sign(cpa_xx) * (0.5 * np.pi))
        cpa_h_x = np.abs(cpa_xx)
        valid = np.isfinite(tc_x) & (det != 0.0)

        # Vertical rule (EstimatorConfig, docs/estimator.md): on the height line of the
        # projective fit (see _vertical_test), crossing iff its slope is significant AND its
        # crossing time is within the absolute horizon AND within the relative horizon of the
        # encounter's own time scale, the time to the horizontal closest point.
        tc_y = -c3 / a3
        tc_v = -c_v / a_v
        t_stat = t_v
        horizon_rel = cfg.crossing_horizon_ratio * np.maximum(np.abs(tc_x), cfg.crossing_horizon_min_s)
        crossing = (np.isfinite(tc_v) & (np.abs(tc_v) <= cfg.crossing_horizon_s) & (np.abs(tc_v) <= horizon_rel)
                    & (t_v >= crit_v) & valid)

        # P2, eqs 9-10: horizontal position where the intruder crosses Y = 0.
        b1 = a1 * tc_y + c1
        b2 = a2 * tc_y + c2
        beta_py = np.arctan2(f * b1, b2)
        cpa_xy = 2.0 * np.hypot(f * b1, b2)
        beta_y = wrap_angle_rad(-(beta_py - beta_c) + 0.5 * np.pi)

        cpa_v_x = _where(crossing, 2.0 * (c3 + a3 * tc_x), 2.0 * l3_mean)
        sbx, cbx = np.sin(beta_x), np.cos(beta_x)
        p1 = (sbx * cpa_h_x, cpa_v_x, cbx * cpa_h_x)
        p2 = (np.sin(beta_y) * cpa_xy, np.zeros_like(cpa_xy), np.cos(beta_y) * cpa_xy)

        # Eqs 11-14 with D = fitted relative velocity (= (P2 - P1)/(t_C/y - t_C/x), see module
        # doc): camera-frame rates (dXc, dY, dZc)/R = (2 a2, 2 a3, 2 f a1), rotated to body axes.
        dxc, dzc = 2.0 * a2, 2.0 * f * a1
        d = (dxc * cb + dzc * sb, 2.0 * a3, -dxc * sb + dzc * cb)
        dd = d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
        t_m = _where(dd > 0.0, -(p1[0] * d[0] + p1[1] * d[1] + p1[2] * d[2]) / dd, 0.0)
        pm = (p1[0] + t_m * d[0], p1[1] + t_m * d[1], p1[2] + t_m * d[2])

        # Parallel encounter (eq 8): P1 itself is the 3D minimum.
        t_m = _where(crossing, t_m, 0.0)
        pm = tuple(_where(crossing, a, b) for a, b in zip(pm, p1))
        p2 = tuple(_where(crossing, a, np.nan) for a in p2)

        # A degenerate horizontal geometry (no image motion) invalidates every result.
        bad = ~valid
        tc_x, t_m, cpa_h_x, beta_x, cpa_v_x = (_where(bad, np.nan, a) for a in (tc_x, t_m, cpa_h_x, beta_x, cpa_v_x))
        p1, p2, pm = (tuple(_where(bad, np.nan, a) for a in v) for v in (p1, p2, pm))

        ttcpa = tc_x + t_m
        cpa_v = pm[1]
        cpa_v_h = cpa_v / k
        beta_cpa = _where(crossing, np.arctan2(pm[0], pm[2]), beta_x)
        cpa_h = np.hypot(pm[0], pm[2])
    return {"valid": valid, "crossing": crossing, "tc_x": tc_x, "tc_y": tc_y, "t_stat": t_stat, "cpa_h_x": cpa_h_x, "beta_x": beta_x,
            "cpa_v_x": cpa_v_x, "cpa_xy": cpa_xy, "beta_y": beta_y, "p1": p1, "p2": p2, "pm": pm, "ttcpa": ttcpa, "cpa_v": cpa_v,
            "cpa_v_h": cpa_v_h, "beta_cpa": beta_cpa, "cpa_h": cpa_h}


def _estimate_batch(t, x, y, sx, sy, beta_c, f, k, cfg: EstimatorConfig) -> CpaEstimateBatch:
    """:func:`estimate_batch` on checked (n, w) float arrays and per-window (n,) arrays."""
    n = t.shape[0]
    t_ref, a, c, sigma, mean, vt = _fit_lines(t, x, y, sx, sy, f, cfg)
    a1, a2, a3 = a[:n], a[n : 2 * n], a[2 * n :]
    c1, c2, c3 = c[:n], c[n : 2 * n], c[2 * n :]
    sigma1, sigma2, sigma3 = sigma[:n], sigma[n : 2 * n], sigma[2 * n :]
    l3_mean = mean[2 * n :]

    r = _solve(a1, a2, a3, c1, c2, c3, vt["a"], vt["c"], vt["t"], vt["t_crit"], l3_mean, beta_c, f, k, cfg)
    crossing, nan = r["crossing"], np.full(n, np.nan)
    tc_x, tc_y, beta_x = r["tc_x"], r["tc_y"], r["beta_x"]
    return CpaEstimateBatch(
        t_s=t_ref,
        ttcpa_s=r["ttcpa"],
        t_cpa_s=t_ref + r["ttcpa"],
        cpa_h=r["cpa_h"],
        cpa_v=r["cpa_v"],
        cpa_v_h=r["cpa_v_h"],
        beta_cpa_rad=r["beta_cpa"],
        crossing=crossing,
        tc_x_s=t_ref + tc_x,
        ttcpa_x_s=tc_x,
        cpa_h_x=r["cpa_h_x"],
        beta_cpa_x_rad=beta_x,
        cpa_v_x=r["cpa_v_x"],
        tc_y_s=t_ref + tc_y,
        cpa_h_y=np.where(crossing, r["cpa_xy"], nan),
        beta_cpa_y_rad=np.where(crossing, r["beta_y"], nan),
        a3_t_stat=r["t_stat"],
        p1_cb=np.stack(r["p1"], axis=1),
        p2_cb=np.stack(r["p2"], axis=1),
        pm_cb=np.stack(r["pm"], axis=1),
        a1=a1, c1=c1, a2=a2, c2=c2, a3=a3, c3=c3,
        sigma1=sigma1, sigma2=sigma2, sigma3=sigma3,
        valid=r["valid"],
    )


def check_camera_args(beta_c_rad: float, f_px: float, size_ratio: float | None = None) -> None:
    """Raise ``ValueError("name: reason")`` for a non-finite camera angle, a non-positive
    focal length or size ratio."""
    if not (math.isfinite(f_px) and f_px > 0):
        raise ValueError(f"f_px: must be finite and > 0, got {f_px!r}")
    if not math.isfinite(beta_c_rad):
        raise ValueError(f"beta_c_rad: must be finite, got {beta_c_rad!r}")
    if size_ratio is not None and not (math.isfinite(size_ratio) and size_ratio > 0):
        raise ValueError(f"size_ratio: must be finite and > 0, got {size_ratio!r}")


def estimate(
    t_s,
    x_px,
    y_px,
    sx_px,
    sy_px,
    beta_c_rad: float,
    f_px: float,
    config: EstimatorConfig | None = None,
    size_ratio: float | None = None,
) -> CpaEstimate:
    """Estimate TTCPA, CPA and direction from one window of one camera's measurements.

    ``t_s`` (s, strictly increasing), ``x_px``, ``y_px`` (centroid relative to the principal
    point, px), ``sx_px`` (horizontal size, px), ``sy_px`` (the *extended* vertical size
    S_y', px; see :mod:`estimator.sizeratio`) are 1-D arrays over the window (>= 3 frames,
    normally ``config.window_frames``). ``beta_c_rad`` is the camera's yaw, ``f_px`` its
    focal length; ``size_ratio`` is k = H/R for ``cpa_v_h`` (None gives NaN). Returns a
    :class:`CpaEstimate` whose ``t_s`` is the last sample time. Raises ValueError naming the
    argument for malformed input.
    """
    cfg = config if config is not None else EstimatorConfig()
    arrays = {}
    for name, a in (("t_s", t_s), ("x_px", x_px), ("y_px", y_px), ("sx_px", sx_px), ("sy_px", sy_px)):
        arr = np.asarray(a, dtype=float)
        if arr.ndim != 1:
            raise ValueError(f"{name}: expected a 1-D array over the window, got shape {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name}: contains non-finite values")
        arrays[name] = arr
    w = arrays["t_s"].shape[0]
    for name, arr in arrays.items():
        if arr.shape[0] != w:
            raise ValueError(f"{name}: length {arr.shape[0]} differs from t_s's {w}")
    if w < 3:
        raise ValueError(f"t_s: a window needs >= 3 frames, got {w}")
    if np.any(np.diff(arrays["t_s"]) <= 0):
        raise ValueError("t_s: times must be strictly increasing")
    for name in ("sx_px", "sy_px"):
        if np.any(arrays[name] <= 0):
            raise ValueError(f"{name}: sizes must be > 0")
    check_camera_args(beta_c_rad, f_px, size_ratio)
    cfg.validate()
    return estimate_window(arrays["t_s"], arrays["x_px"], arrays["y_px"], arrays["sx_px"], arrays["sy_px"], beta_c_rad, f_px, cfg, size_ratio)


def estimate_window(t_s, x_px, y_px, sx_px, sy_px, beta_c_rad: float, f_px: float, config: EstimatorConfig, size_ratio: float | None = None) -> CpaEstimate:
    """:func:`estimate` of a window its caller has already checked (the streaming
    estimators check each frame as it arrives): 1-D float arrays of one length >= 3, finite,
    strictly increasing times, sizes > 0, valid camera arguments and a validated config.
    The same result as :func:`estimate`, without repeating the checks."""
    f = np.full(1, float(f_px))
    t_ref, a, c, sigma, mean, vt = _fit_lines(t_s[None, :], x_px[None, :], y_px[None, :], sx_px[None, :], sy_px[None, :], f, config)
    return _solve_window(
        t_ref[0], a[0], a[1], a[2], c[0], c[1], c[2], sigma[0], sigma[1], sigma[2], mean[2],
        vt["a"][0], vt["c"][0], vt["t"][0], np.float64(vt["t_crit"][0]),
        np.float64(beta_c_rad), f[0], np.float64(np.nan if size_ratio is None else size_ratio), config,
    )


def _solve_window(t_ref, a1, a2, a3, c1, c2, c3, sigma1, sigma2, sigma3, l3_mean, a_v, c_v, t_v, crit_v, beta_c, f, k,
                  cfg: EstimatorConfig) -> CpaEstimate:
    """Steps 3-5 of the module docstring for one window, on numpy float64 scalars: the one
    kernel :func:`_solve` (the batch path runs it on (n,) rows), so :func:`estimate` equals
    :func:`estimate_batch` by construction, without the batch path's array set-up, which costs
    more than the arithmetic for one window."""
    r = _solve(a1, a2, a3, c1, c2, c3, a_v, c_v, t_v, crit_v, l3_mean, beta_c, f, k, cfg)
    crossing, valid = bool(r["crossing"]), bool(r["valid"])
    tc_x, tc_y, ttcpa = r["tc_x"], r["tc_y"], r["ttcpa"]
    cpa_xy, beta_y, t_stat = r["cpa_xy"], r["beta_y"], r["t_stat"]
    p1, p2, pm = r["p1"], r["p2"], r["pm"]
    cpa_h_x, beta_x, cpa_v_x = r["cpa_h_x"], r["beta_x"], r["cpa_v_x"]
    cpa_h, cpa_v, cpa_v_h, beta_cpa = r["cpa_h"], r["cpa_v"], r["cpa_v_h"], r["beta_cpa"]
    fit = LineFit(t_ref_s=float(t_ref), a1=float(a1), c1=float(c1), a2=float(a2), c2=float(c2), a3=float(a3), c3=float(c3),
                  sigma1=float(sigma1), sigma2=float(sigma2), sigma3=float(sigma3))
    return CpaEstimate(
        t_s=float(t_ref),
        ttcpa_s=float(ttcpa),
        t_cpa_s=float(t_ref + ttcpa),
        cpa_h=float(cpa_h),
        cpa_v=float(cpa_v),
        cpa_v_h=float(cpa_v_h),
        beta_cpa_rad=float(beta_cpa),
        crossing=crossing,
        tc_x_s=float(t_ref + tc_x),
        ttcpa_x_s=float(tc_x),
        cpa_h_x=float(cpa_h_x),
        beta_cpa_x_rad=float(beta_x),
        cpa_v_x=float(cpa_v_x),
        tc_y_s=float(t_ref + tc_y),
        cpa_h_y=float(cpa_xy) if crossing else math.nan,
        beta_cpa_y_rad=float(beta_y) if crossing else math.nan,
        a3_t_stat=float(t_stat),
        p1_cb=tuple(float(v) for v in p1),
        p2_cb=tuple(float(v) for v in p2),
        pm_cb=tuple(float(v) for v in pm),
        fit=fit,
        valid=valid,
    )

