"""The vertical rule (docs/estimator.md, "Vertical rule") on the disc-model oracle plus
realistic measurement errors: level tracks in turbulence read as parallel, a genuine
descent through the own altitude as a crossing.

The geometry is the flight test's close set (opposite tracks, 37 m/s closing, 15 m side
distance) seen by the right camera (+30 deg), from 6 s before the horizontal closest point
to the point where the intruder leaves the camera's view. What the disc model leaves out,
and what made level windows read as crossings (issue 15), is added on top of it:

* turbulence: both aircraft hold their altitude, but their relative height wanders, a
  Gauss-Markov vertical speed of 0.6 m/s rms with a 2 s correlation time (the flown replica
  set's relative vertical speed near the CPA: median 0.45 m/s, 95th percentile 1.7 m/s);
* the silhouette: the measured vertical size is that of a body of height H = k R and depth
  D = 0.8 R along the line of sight seen at the elevation ``el``,
  ``S_y = S_y'(disc) (k cos el + (D/R) |sin el|)``: it grows as the planform comes into view
  (the true silhouette box of the flown replica set grows from S_y/S_x = 0.28 at 140 m to
  0.66 at 40 m, 15 m above);
* detector errors: relative size errors correlated from frame to frame (AR(1), rho = 0.7),
  10 % on S_y and 5 % on S_x, and 0.5 px of centroid noise;
* k = H/R estimated as the running average of S_y/S_x (MeasuredSizeEstimator, the loop's);
* the collapse mode (issue 15): the detector loses a wing and S_x falls to 20-60 % of the true
  size, for several consecutive frames (a two-state Markov chain, runs of 3 frames on average),
  in a fraction of the frames that depends on the view (the rendered sensor near the CPA: 6 %
  of the level replica's frames, 44 % of the descending crossing's); S_y collapses less often
  and less deeply (40-60 %; 1 % and 31 %); on an S_x collapse the box centre moves sideways by
  0.36 x the lost half width (sd; the analytic fit of the rendered detector).
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from dataclasses import replace

import numpy as np
import pytest

from estimator import EstimatorConfig, MeasuredSizeEstimator, estimate, estimate_batch, modified_image_parameters
from estimator.oracle import disc_image_parameters

R_M = 1.27
K = 0.26
DEPTH_R = 0.8
F_PX = 997.3
FPS = 7.5
CAM_RAD = math.radians(30.0)
HALF_W_PX, HALF_H_PX = 640.0, 480.0
CLOSING_MPS = 37.0
SIDE_M = 15.0
#: Floor of a residual standard deviation in the former rules' t statistics (noise-free input).
_SIGMA_FLOOR = 1e-9
#: Centroid shift on an S_x collapse, sd in units of the lost half width (the analytic fit of
#: the rendered detector, docs/analytic_sensor.md): the remaining blob sits off centre.
COLLAPSE_SHIFT = 0.36


def _wander_m(rng, t_s, sigma_mps=0.6, tau_s=2.0, dt_s=0.01):
    """Relative height wander (m) at times t_s: integrated Gauss-Markov vertical speed."""
    n = int(math.ceil((t_s[-1] - t_s[0]) / dt_s)) + 2
    a = math.exp(-dt_s / tau_s)
    w = np.empty(n)
    w[0] = rng.normal(0.0, sigma_mps)
    kicks = rng.normal(0.0, sigma_mps * math.sqrt(1 - a * a), n)
    for i in range(1, n):
        w[i] = a * w[i - 1] + kicks[i]
    z = np.concatenate(([0.0], np.cumsum(w[:-1]) * dt_s))
    return np.interp(t_s, t_s[0] + dt_s * np.arange(n), z)


def _ar1(rng, n, sigma, rho=0.7):
    e = np.empty(n)
    e[0] = rng.normal(0.0, sigma)
    kicks = rng.normal(0.0, sigma * math.sqrt(1 - rho * rho), n)
    for i in range(1, n):
        e[i] = rho * e[i - 1] + kicks[i]
    return e


def _collapse_factor(rng, n, fraction, lo, hi, run_frames=3.0):
    """Per-frame size factors of the collapse mode: 1, or uniform in [lo, hi] on collapsed
    frames; collapsed frames come in runs (a two-state Markov chain whose stationary share is
    ``fraction`` and mean run ``run_frames`` frames)."""
    if fraction <= 0.0:
        return np.ones(n)
    p_stay = 1.0 - 1.0 / run_frames
    p_enter = fraction * (1.0 - p_stay) / (1.0 - fraction)
    c = np.empty(n, dtype=bool)
    c[0] = rng.random() < fraction
    u = rng.random(n)
    for i in range(1, n):
        c[i] = u[i] < (p_stay if c[i - 1] else p_enter)
    return np.where(c, rng.uniform(lo, hi, n), 1.0)


def _plain_l3x_crossing(window, k, e, config: EstimatorConfig) -> bool:
    """The former rule (before the collapse handling): the L3x line over every frame of the
    window, the t test at ``crossing_t_stat_min`` and the same horizons."""
    t, x, y, sx, sy = (np.array(c) for c in zip(*window))
    m = modified_image_parameters(x, y, sx, sy / k, F_PX)
    l3x = m.y_bar_px / m.sx_bar_px
    tau = t - t[-1]
    a, c = np.polyfit(tau, l3x, 1)
    resid = l3x - (c + a * tau)
    se = max(math.sqrt(resid @ resid / (len(t) - 2)), _SIGMA_FLOOR) / math.sqrt(((tau - tau.mean()) ** 2).sum())
    tc = -c / a
    horizon = min(config.crossing_horizon_s, config.crossing_horizon_ratio * max(abs(e.ttcpa_x_s), config.crossing_horizon_min_s))
    return bool(abs(a) / se >= config.crossing_t_stat_min and abs(tc) <= horizon)


def _encounter_windows(rng, vertical_speed_mps: float, offset_at_cpa_m: float, config: EstimatorConfig,
                       collapse_x: float = 0.0, collapse_y: float = 0.0):
    """Estimates of one encounter: list of (time to horizontal CPA s, CpaEstimate, L3-slope t
    stat, the former plain-L3x rule's flag). ``collapse_x``, ``collapse_y``: the share of
    frames whose S_x (S_y) collapses."""
    t = np.arange(-6.0, 0.0, 1.0 / FPS)  # time relative to the horizontal closest point
    # Camera-style body frame: X right, Y down, Z forward; the intruder passes on the right.
    y_m = -(offset_at_cpa_m + vertical_speed_mps * t) + _wander_m(rng, t)  # Y down: above is negative
    p = np.stack([np.full_like(t, SIDE_M), y_m, -CLOSING_MPS * t], axis=1)
    img = disc_image_parameters(p, R_M, CAM_RAD, F_PX)
    el = np.arctan2(-y_m, np.hypot(p[:, 0], p[:, 2]))
    sy = img.sy_px * (K * np.cos(el) + DEPTH_R * np.abs(np.sin(el))) * (1.0 + _ar1(rng, t.size, 0.10))
    sx = img.sx_px * (1.0 + _ar1(rng, t.size, 0.05))
    sy = sy * _collapse_factor(rng, t.size, collapse_y, 0.4, 0.6)
    sx_whole = sx
    sx = sx * _collapse_factor(rng, t.size, collapse_x, 0.2, 0.6)
    x = img.x_px + rng.normal(0.0, 0.5, t.size) + COLLAPSE_SHIFT * 0.5 * (sx_whole - sx) * rng.normal(0.0, 1.0, t.size)
    y = img.y_px + rng.normal(0.0, 0.5, t.size)
    in_view = np.isfinite(img.sx_px) & (np.abs(img.x_px) < HALF_W_PX) & (np.abs(img.y_px) < HALF_H_PX) & (img.sx_px >= 8.0)
    est = MeasuredSizeEstimator(CAM_RAD, F_PX, config)
    window = deque(maxlen=config.window_frames)
    out = []
    inv_sxx = 1.0 / (np.var(np.arange(config.window_frames)) * config.window_frames / FPS**2)
    for i in np.flatnonzero(in_view):
        e = est.push(t[i], x[i], y[i], sx[i], sy[i])
        window.append((t[i], x[i], y[i], sx[i], sy[i]))
        if e is not None:
            f = e.fit
            l3_t = abs(f.a3) / (max(f.sigma3, _SIGMA_FLOOR) * math.sqrt(inv_sxx))
            out.append((-t[i], e, l3_t, _plain_l3x_crossing(window, est.size_ratio.k, e, config)))
    return out


def _fractions(vertical_speed_mps, offset_at_cpa_m, n_encounters=40, seed=15, config=None, collapse_x=0.0, collapse_y=0.0):
    """(fraction flagged crossing, fraction an L3-slope t test >= 3 flags, windows, fraction the
    former plain-L3x rule flags), over the windows within 3 s of the horizontal closest point."""
    cfg = config or EstimatorConfig()
    rng = np.random.default_rng(seed)
    flags, l3_flags, plain = [], [], []
    for _ in range(n_encounters):
        for tt, e, l3_t, plain_flag in _encounter_windows(rng, vertical_speed_mps, offset_at_cpa_m, cfg, collapse_x, collapse_y):
            if tt <= 3.0:
                flags.append(e.crossing)
                l3_flags.append(l3_t >= cfg.crossing_t_stat_min)
                plain.append(plain_flag)
    return float(np.mean(flags)), float(np.mean(l3_flags)), len(flags), float(np.mean(plain))


def test_level_tracks_in_turbulence_read_as_parallel():
    frac, l3_frac, n, _ = _fractions(0.0, 15.0)
    assert n > 300
    assert frac < 0.05, f"{frac:.3f} of {n} level windows near the CPA read as crossings"
    # The data carry the effect the rule must withstand: the vertical size's growth makes the
    # L3 slope itself (the old rule's test) significant in many of these windows.
    assert l3_frac > 0.2


@pytest.mark.parametrize("offset_at_cpa_m", [0.0, 3.0])
def test_descent_through_the_own_altitude_reads_as_crossing(offset_at_cpa_m):
    """3 m/s down, crossing the own altitude at the CPA or 1 s before it."""
    frac, _, n, _ = _fractions(3.0, offset_at_cpa_m)
    assert n > 300
    assert frac >= 0.9, f"only {frac:.3f} of {n} crossing windows near the CPA read as crossings"


def test_descent_crossing_after_the_cpa_mostly_reads_as_crossing():
    """Crossing 1 s after the CPA the intruder is 3-12 m above in these windows and its
    crossing lies beyond the CPA, where the relative horizon and the slope's noise (the
    relative height error grows with the offset) let fewer windows pass (docs/estimator.md
    gives the figure, about 80 %)."""
    frac, _, n, _ = _fractions(3.0, -3.0)
    assert 0.7 <= frac, f"only {frac:.3f} of {n} windows read as crossings"


def test_climb_reads_as_crossing_too():
    frac, _, n, _ = _fractions(-3.0, 0.0, seed=16)
    assert frac >= 0.9, f"only {frac:.3f} of {n} climbing windows near the CPA read as crossings"


def test_level_tracks_with_the_collapse_mode_read_as_parallel():
    """The rendered replica's collapse rates near the CPA (S_x 6 %, S_y 1 % of the frames):
    collapsed sizes are left out of the fit and the height line carries no size, instead of
    making its slope (1.8 %; the plain L3x rule 5.6 %; with the former analytic fit's 13 % and
    7 %, 1.9 % against 6.3 %; docs/estimator.md)."""
    frac, _, n, plain = _fractions(0.0, 15.0, collapse_x=0.06, collapse_y=0.01)
    assert n > 300
    assert frac < 0.05, f"{frac:.3f} of {n} level windows near the CPA read as crossings (plain L3x rule {plain:.3f})"


def test_descent_with_the_collapse_mode_reads_as_crossing():
    """The descending crossing seen nearly edge-on: the rendered sensor's S_x collapses in 44 %
    of the frames near the CPA, S_y in 31 %, and the box centre moves with a lost wing. The
    plain L3x fit loses most crossings (its slope test fails on the jumps, 22 %); the
    projective fit keeps 87 %: the height line carries no size and the depth comes from the
    bearings and the consistent sizes. With the lighter collapse of the former analytic fit
    (13 %, 7 %) 94 % remain (plain: 64 %)."""
    frac, _, n, plain = _fractions(3.0, 0.0, collapse_x=0.45, collapse_y=0.30)
    assert n > 300
    assert frac >= 0.8 and plain <= 0.35, f"{frac:.3f} of {n} crossing windows read as crossings (plain L3x rule {plain:.3f})"


def _oracle_window(vertical_speed_mps, offset_m, t_end_s=-2.0):
    """Exact disc-model images of the close geometry's last 7 frames ending t_end_s before the
    horizontal CPA (intruder ``offset_m`` above at the CPA, descending at ``vertical_speed_mps``)."""
    t = t_end_s + (np.arange(7) - 6) / FPS
    y_m = -(offset_m + vertical_speed_mps * t)
    p = np.stack([np.full_like(t, SIDE_M), y_m, -CLOSING_MPS * t], axis=1)
    img = disc_image_parameters(p, R_M, CAM_RAD, F_PX)
    return t, img.x_px, img.y_px, img.sx_px.copy(), img.sy_px.copy()


def test_collapsed_frames_are_left_out_of_the_slope_test():
    # Level 15 m above; the last three frames lose a wing (S_x halved): the plain L3x line
    # would see a climb of the ratio (a step), the rule ignores the three frames.
    t, x, y, sx, sy = _oracle_window(0.0, 15.0)
    cfg = EstimatorConfig()
    assert not estimate(t, x, y, sx, sy, CAM_RAD, F_PX, cfg).crossing
    sx_c = sx.copy()
    sx_c[4:] *= 0.5
    e = estimate(t, x, y, sx_c, sy, CAM_RAD, F_PX, cfg)
    assert not e.crossing
    assert _plain_l3x_crossing(list(zip(t, x, y, sx_c, sy)), 1.0, e, cfg)
    # A 3 m/s descent through the own altitude at the CPA stays a crossing with two frames lost.
    t, x, y, sx, sy = _oracle_window(3.0, 0.0)
    sx[[2, 3]] *= 0.4
    assert estimate(t, x, y, sx, sy, CAM_RAD, F_PX, cfg).crossing


def test_a_collapse_setting_in_gradually_is_not_read_as_a_shrinking_image():
    """Level 15 m above, the wing lost progressively over the window (S_x at 91, 94, 81, 43,
    36, 30, 27 % of the disc, a flown analytic window of the agreement set): a line from the
    second frame down to the last would take five frames as consistent (an image shrinking
    2.4-fold in 0.7 s) and read the ratio's climb as a crossing (t = 9.6); the rule admits no
    line on which the size shrinks while the intruder closes."""
    t, x, y, sx, sy = _oracle_window(0.0, 15.0)
    y = y + np.random.default_rng(1).normal(0.0, 0.3, 7)
    sx_c = sx * np.array([0.91, 0.94, 0.81, 0.43, 0.36, 0.30, 0.27])
    e = estimate(t, x, y, sx_c, sy, CAM_RAD, F_PX)
    assert not e.crossing


def test_with_every_size_collapsed_the_bearings_decide():
    """Four of seven S_x and four of seven S_y lost: no size has four consistent frames, so the
    fit has the positions alone, whose shared depth still tells a descent through the own
    altitude from a level track 15 m above."""
    rng = np.random.default_rng(3)
    sx_loss = np.array([1.0, 0.5, 1.0, 0.3, 0.45, 0.5, 1.0])
    sy_loss = np.array([0.5, 1.0, 0.3, 1.0, 0.45, 1.0, 0.5])
    for speed, offset, crossing in ((3.0, 0.0, True), (0.0, 15.0, False)):
        t, x, y, sx, sy = _oracle_window(speed, offset)
        x, y = x + rng.normal(0.0, 0.5, 7), y + rng.normal(0.0, 0.5, 7)  # residuals well above rounding
        e = estimate(t, x, y, sx * sx_loss, sy * sy_loss, CAM_RAD, F_PX)
        assert e.crossing is crossing, (speed, offset, e.a3_t_stat)


def test_a_window_that_leaves_the_depth_undetermined_reads_parallel():
    """An image that stays on the optical axis and no size with four consistent frames: the
    fit's normal matrix is singular. The window reads as parallel with a NaN t statistic, in a
    batch beside an ordinary window too (no exception for the whole batch)."""
    t = 10.0 + np.arange(7) / FPS
    sizes = np.array([10.0, 5.0, 2.5, 10.0, 5.0, 2.5, 10.0])  # three frames per line at most
    e = estimate(t, np.zeros(7), np.zeros(7), sizes, sizes, CAM_RAD, F_PX)
    assert not e.crossing and math.isnan(e.a3_t_stat)
    t2, x2, y2, sx2, sy2 = _oracle_window(3.0, 0.0)
    batch = estimate_batch(np.stack((t, t2)), np.stack((np.zeros(7), x2)), np.stack((np.zeros(7), y2)),
                           np.stack((sizes, sx2)), np.stack((sizes, sy2)), CAM_RAD, F_PX)
    assert not batch.crossing[0] and math.isnan(batch.a3_t_stat[0]) and batch.crossing[1]


def _projective_t(t, x, y, sx, sy, cfg: EstimatorConfig, size_rows: tuple[np.ndarray | None, np.ndarray | None]):
    """The vertical rule's fit written out row by row and solved by numpy's least squares: the
    height line's slope t statistic and its degrees of freedom (``size_rows``: the consistent
    frames of S̄x and S̄y', or None for a size left out)."""
    m = modified_image_parameters(x, y, sx, sy, F_PX)
    tau = t - t[-1]
    rows, rhs = [], []
    n_sizes = sum(r is not None for r in size_rows)
    for i in range(t.size):
        rows.append([1.0, tau[i], 0.0, 0.0, -tau[i] * m.x_bar_px[i]] + [0.0] * n_sizes)
        rhs.append(m.x_bar_px[i])
        rows[-1] = [v / cfg.crossing_centroid_x_sigma_px for v in rows[-1]]
        rhs[-1] /= cfg.crossing_centroid_x_sigma_px
        rows.append([0.0, 0.0, 1.0, tau[i], -tau[i] * m.y_bar_px[i]] + [0.0] * n_sizes)
        rhs.append(m.y_bar_px[i])
        rows[-1] = [v / cfg.crossing_centroid_y_sigma_px for v in rows[-1]]
        rhs[-1] /= cfg.crossing_centroid_y_sigma_px
    col = 5
    for size, frames in zip((m.sx_bar_px, m.sy_bar_px), size_rows):
        if frames is None:
            continue
        for i in frames:
            row = [0.0] * (5 + n_sizes)
            row[4], row[col] = -tau[i] * size[i], 1.0
            wgt = 1.0 / (cfg.crossing_size_sigma * size[i])
            rows.append([v * wgt for v in row])
            rhs.append(size[i] * wgt)
        col += 1
    a, b = np.array(rows), np.array(rhs)
    sol, *_ = np.linalg.lstsq(a, b, rcond=None)
    res = b - a @ sol
    dof = a.shape[0] - a.shape[1]
    cov = (res @ res / dof) * np.linalg.inv(a.T @ a)
    return abs(sol[3]) / math.sqrt(cov[3, 3]), dof


def test_the_t_statistic_is_that_of_the_projective_fit():
    """The batched normal-equation solve equals numpy's least squares on the rows written out,
    with both sizes in the fit, with S_x left out (four frames lost), and with neither."""
    from estimator.core import t_critical

    cfg = EstimatorConfig()
    rng = np.random.default_rng(5)
    t, x, y, sx, sy = _oracle_window(3.0, 1.0)
    x, y = x + rng.normal(0.0, 0.5, 7), y + rng.normal(0.0, 0.5, 7)
    sx, sy = sx * (1.0 + rng.normal(0.0, 0.03, 7)), sy * (1.0 + rng.normal(0.0, 0.03, 7))
    everything = np.arange(7)
    sx_loss = np.array([1.0, 0.5, 1.0, 0.3, 0.45, 0.5, 1.0])
    sy_loss = np.array([0.5, 1.0, 0.3, 1.0, 0.45, 1.0, 0.5])
    for sx_c, sy_c, size_rows in ((sx, sy, (everything, everything)), (sx * sx_loss, sy, (None, everything)),
                                  (sx * sx_loss, sy * sy_loss, (None, None))):
        e = estimate(t, x, y, sx_c, sy_c, CAM_RAD, F_PX, cfg)
        t_ref, dof = _projective_t(t, x, y, sx_c, sy_c, cfg, size_rows)
        assert e.a3_t_stat == pytest.approx(t_ref, rel=1e-7)
        assert e.crossing == (t_ref >= t_critical(cfg.crossing_t_stat_min, cfg.window_frames - 2, dof))


def test_batch_equals_single_windows_with_collapses():
    rng = np.random.default_rng(7)
    rows = []
    for i in range(60):
        t, x, y, sx, sy = _oracle_window(rng.choice([0.0, 3.0]), rng.choice([0.0, 15.0]), t_end_s=-rng.uniform(1.0, 4.0))
        sx = sx * (1.0 + rng.normal(0.0, 0.03, 7)) * _collapse_factor(rng, 7, 0.4, 0.2, 0.6)
        sy = sy * (1.0 + rng.normal(0.0, 0.05, 7)) * _collapse_factor(rng, 7, 0.3, 0.4, 0.6)
        rows.append((t + 100.0 * i, x + rng.normal(0.0, 0.5, 7), y + rng.normal(0.0, 0.5, 7), sx, sy))
    t, x, y, sx, sy = (np.array(c) for c in zip(*rows))
    batch = estimate_batch(t, x, y, sx, sy, CAM_RAD, F_PX)
    assert 0 < batch.crossing.sum() < len(batch) and np.isfinite(batch.a3_t_stat).all()
    for i in range(len(batch)):
        single = estimate(t[i], x[i], y[i], sx[i], sy[i], CAM_RAD, F_PX)
        np.testing.assert_equal(dataclasses.asdict(single), dataclasses.asdict(batch.item(i)))


def _flown_fraction(campaign: str, runs: int, model_file: str | None = None) -> tuple[float, int]:
    """Fraction of the loop's estimates within 3 s before the CPA flagged as crossings, over
    the first ``runs`` encounters of a shipped campaign flown with the analytic sensor
    (``model_file``: its [analytic_sensor] model, default the shipped fit)."""
    from sim.loop import run_encounter
    from sim.scenario.campaign import load_campaign
    from sim.sensors.analytic import AnalyticSensorModel

    flags = []
    for spec in load_campaign(campaign, runs=runs, sensor="analytic").run_specs():
        sc = spec.scenario
        if model_file is not None:
            sc = replace(sc, sections={**sc.sections, "analytic_sensor": AnalyticSensorModel(model_file=model_file)})
        frames = run_encounter(sc, seed=spec.seed, sensor="analytic", avoid=False).frames.to_pydict()
        for crossing, tt in zip(frames["crossing"], frames["ttcpa_true_s"]):
            if crossing is not None and tt is not None and 0.0 <= tt <= 3.0:
                flags.append(bool(crossing))
    return float(np.mean(flags)), len(flags)


@pytest.mark.slow
def test_flown_level_replica_and_descending_crossing():
    """JSBSim-flown encounters (turbulence, navigation errors) through the idealised analytic
    camera (no size collapse, 3 % size noise; docs/analytic_sensor.md): the replica close set's
    level tracks read as parallel, the descending intruder of scenarios/descending_crossing.toml
    as crossing. The rule's own behaviour on flown relative motion (0.036 of 223 level windows,
    0.958 of 165 crossing ones); the shipped fit of the physical camera, whose S_x collapses as
    the rendered detector's does, detects few of the crossing's encounters in 12 runs
    (docs/estimator.md gives the 40-run figures of both sensors)."""
    level, n_level = _flown_fraction("paper_replica_close", 12, model_file="ideal")
    crossing, n_crossing = _flown_fraction("descending_crossing", 12, model_file="ideal")
    assert n_level > 150 and n_crossing > 120
    assert level < 0.05, f"{level:.3f} of {n_level} level windows read as crossings"
    assert crossing >= 0.9, f"only {crossing:.3f} of {n_crossing} crossing windows read as crossings"
