"""API contracts: configuration, input checks, streaming, size ratio."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from estimator import (
    EstimatorConfig,
    MeasuredSizeEstimator,
    SizeRatioConfig,
    SizeRatioEstimator,
    StreamingEstimator,
    estimate,
    estimate_batch,
    extend_vertical_size,
    wrap_angle_rad,
)
from estimator.oracle import disc_image_parameters, straight_line_positions, straight_line_truth

R_M, H_M, F_PX, DT_S = 1.27, 0.33, 997.3, 1.0 / 7.5
K = H_M / R_M
CAM = math.radians(-30.0)


def _track(n_frames=20, t0=50.0):
    """A head-on encounter, 15 m to the left and 15 m above, in the left camera."""
    t = t0 + DT_S * np.arange(n_frames)
    p0, v = np.array([-15.0, -15.0, 300.0]), np.array([0.0, 0.0, -37.0])
    pos = straight_line_positions(p0, v, t[0], t)
    return t, p0, v, disc_image_parameters(pos, R_M, CAM, F_PX)


def test_config_validate_names_the_field():
    EstimatorConfig().validate()
    for kwargs, name in (
        ({"window_frames": 2}, "window_frames"),
        ({"window_frames": 7.0}, "window_frames"),
        ({"crossing_horizon_s": 0.0}, "crossing_horizon_s"),
        ({"crossing_horizon_s": math.inf}, "crossing_horizon_s"),
        ({"crossing_t_stat_min": -1.0}, "crossing_t_stat_min"),
        ({"crossing_size_tolerance": 0.0}, "crossing_size_tolerance"),
        ({"crossing_size_tolerance": 1.0}, "crossing_size_tolerance"),
        ({"crossing_size_tolerance": math.nan}, "crossing_size_tolerance"),
        ({"crossing_min_frames": 2}, "crossing_min_frames"),
        ({"crossing_min_frames": 3.5}, "crossing_min_frames"),
        ({"crossing_centroid_x_sigma_px": 0.0}, "crossing_centroid_x_sigma_px"),
        ({"crossing_centroid_y_sigma_px": -1.0}, "crossing_centroid_y_sigma_px"),
        ({"crossing_size_sigma": math.inf}, "crossing_size_sigma"),
        ({"crossing_residual_floor": math.nan}, "crossing_residual_floor"),
    ):
        with pytest.raises(ValueError, match=rf"^{name}: "):
            EstimatorConfig(**kwargs).validate()
    with pytest.raises(dataclasses.FrozenInstanceError):
        EstimatorConfig().window_frames = 5  # type: ignore[misc]


def test_estimate_rejects_malformed_windows():
    t, _, _, img = _track(7)
    args = [t, img.x_px, img.y_px, img.sx_px, img.sy_px]
    with pytest.raises(ValueError, match="^t_s: times must be strictly increasing"):
        estimate(t[::-1], *args[1:], CAM, F_PX)
    with pytest.raises(ValueError, match="^sx_px: sizes"):
        estimate(t, img.x_px, img.y_px, -img.sx_px, img.sy_px, CAM, F_PX)
    with pytest.raises(ValueError, match="^y_px: length"):
        estimate(t, img.x_px, img.y_px[:-1], img.sx_px, img.sy_px, CAM, F_PX)
    with pytest.raises(ValueError, match="^t_s: a window needs >= 3"):
        estimate(t[:2], img.x_px[:2], img.y_px[:2], img.sx_px[:2], img.sy_px[:2], CAM, F_PX)
    with pytest.raises(ValueError, match="^x_px: contains non-finite"):
        estimate(t, np.full(7, np.nan), img.y_px, img.sx_px, img.sy_px, CAM, F_PX)
    with pytest.raises(ValueError, match="^f_px"):
        estimate(*args, CAM, 0.0)
    with pytest.raises(ValueError, match="^size_ratio"):
        estimate(*args, CAM, F_PX, size_ratio=-0.2)
    with pytest.raises(ValueError, match="^sy_px: shape"):
        estimate_batch(t[None], img.x_px[None], img.y_px[None], img.sx_px[None], img.sy_px[None, :-1], CAM, F_PX)
    with pytest.raises(ValueError, match="^beta_c_rad"):
        estimate_batch(t[None], img.x_px[None], img.y_px[None], img.sx_px[None], img.sy_px[None], [CAM, CAM], F_PX)


def test_estimate_fields_and_units():
    t, p0, v, img = _track(7)
    est = estimate(t, img.x_px, img.y_px, img.sx_px, img.sy_px, CAM, F_PX, size_ratio=K)
    assert est.t_s == t[-1]
    assert est.t_cpa_s == pytest.approx(est.t_s + est.ttcpa_s)
    tr = straight_line_truth(p0 + v * (t[-1] - t[0]), v, t[-1], R_M, H_M)
    assert est.ttcpa_s == pytest.approx(float(tr.ttcpa_s), rel=1e-3)
    assert est.cpa_h == pytest.approx(15.0 / R_M, rel=1e-3)  # 15 m to the left
    assert est.cpa_v == pytest.approx(-15.0 / R_M, rel=1e-3)  # 15 m above (Y down)
    assert est.cpa_v_h == pytest.approx(est.cpa_v / K)
    assert est.cpa_v_h == pytest.approx(float(tr.cpa_v_h), rel=1e-3)
    assert est.beta_cpa_rad == pytest.approx(-math.pi / 2, abs=1e-3)  # to the left
    assert not est.crossing
    assert math.isnan(estimate(t, img.x_px, img.y_px, img.sx_px, img.sy_px, CAM, F_PX).cpa_v_h)
    assert est.fit.t_ref_s == t[-1]


def test_no_relative_motion_is_flagged_invalid():
    t = 10.0 + DT_S * np.arange(7)
    est = estimate(t, np.full(7, 40.0), np.full(7, -5.0), np.full(7, 8.0), np.full(7, 8.0), CAM, F_PX)
    assert not est.valid and math.isnan(est.ttcpa_s)


def test_t_critical_keeps_the_full_window_significance():
    """The vertical rule's t threshold at its fit's degrees of freedom (docs/estimator.md): the
    Student t quantile of a line over the window's two-sided significance, in closed form."""
    from scipy.stats import t as student_t

    from estimator.core import student_t_central_mass, t_critical

    for dof in (1, 2, 3, 5, 8, 31):
        for tv in (0.2, 1.0, 3.0, 12.0):
            assert student_t_central_mass(tv, dof) == pytest.approx(1.0 - 2.0 * student_t.sf(tv, dof), abs=1e-12)
    for t_min, dof_ref in ((3.0, 5), (2.0, 5), (3.0, 10)):
        assert t_critical(t_min, dof_ref, dof_ref) == t_min
        for dof in (1, 2, 3, 4, 7, 9, 16, 23):
            assert t_critical(t_min, dof_ref, dof) == pytest.approx(student_t.isf(student_t.sf(t_min, dof_ref), dof), rel=1e-10)
    # A 7-frame window's t = 3 (5 dof) at the fit's usual 9 to 19 degrees of freedom.
    assert [round(t_critical(3.0, 5, d), 2) for d in (2, 9, 19)] == [5.63, 2.57, 2.34]
    assert t_critical(0.0, 5, 2) == 0.0 and t_critical(1e6, 5, 2) == math.inf


def test_wrap_angle_half_open_interval():
    assert wrap_angle_rad(math.pi) == math.pi
    assert wrap_angle_rad(-math.pi) == math.pi
    assert wrap_angle_rad(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert wrap_angle_rad(0.0) == 0.0
    a = wrap_angle_rad(np.linspace(-20, 20, 1001))
    assert np.all((a > -math.pi) & (a <= math.pi))


def test_streaming_matches_pure_function_and_resets():
    t, _, _, img = _track(12)
    cfg = EstimatorConfig(window_frames=5)
    s = StreamingEstimator(CAM, F_PX, cfg, size_ratio=K)
    outs = [s.push(t[i], img.x_px[i], img.y_px[i], img.sx_px[i], img.sy_px[i]) for i in range(12)]
    assert all(o is None for o in outs[:4]) and all(o is not None for o in outs[4:])
    ref = estimate(t[7:], img.x_px[7:], img.y_px[7:], img.sx_px[7:], img.sy_px[7:], CAM, F_PX, cfg, K)
    np.testing.assert_equal(dataclasses.asdict(outs[-1]), dataclasses.asdict(ref))
    assert len(s) == 5
    with pytest.raises(ValueError, match="^t_s: "):
        s.push(t[5], img.x_px[5], img.y_px[5], img.sx_px[5], img.sy_px[5])
    with pytest.raises(ValueError, match="sizes"):
        s.push(t[-1] + 1, 0.0, 0.0, 0.0, 1.0)
    assert len(s) == 5
    s.reset()
    assert len(s) == 0
    assert s.push(t[0], img.x_px[0], img.y_px[0], img.sx_px[0], img.sy_px[0]) is None
    with pytest.raises(ValueError, match="^window_frames"):
        StreamingEstimator(CAM, F_PX, EstimatorConfig(window_frames=1))


def test_extend_vertical_size():
    assert extend_vertical_size(2.6, 0.26) == pytest.approx(10.0)


def test_size_ratio_known_and_running_average():
    assert SizeRatioEstimator(SizeRatioConfig(known_k=0.26)).update(10.0, 5.0) == 0.26
    s = SizeRatioEstimator(SizeRatioConfig(min_frames=2))
    assert math.isnan(s.update(10.0, 2.0))
    assert s.update(10.0, 4.0) == pytest.approx(0.3)
    assert s.update(20.0, 2.0) == pytest.approx((0.2 + 0.4 + 0.1) / 3)
    assert s.frames == 3
    s.reset()
    assert s.frames == 0 and math.isnan(s.k)
    with pytest.raises(ValueError, match="^known_k: "):
        SizeRatioConfig(known_k=0.0).validate()
    with pytest.raises(ValueError, match="^min_frames: "):
        SizeRatioConfig(min_frames=0).validate()
    with pytest.raises(ValueError):
        s.update(0.0, 1.0)


@pytest.mark.parametrize("mode", ["known", "modified"])
def test_measured_size_estimator_equals_extended_size_path(mode):
    """An intruder whose measured S_y is k S_y' gives the disc-model estimate back."""
    t, _, _, img = _track(9)
    sy_measured = K * img.sy_px
    cfg = SizeRatioConfig(known_k=K) if mode == "known" else SizeRatioConfig(modified_sizes=True)
    m = MeasuredSizeEstimator(CAM, F_PX, size_ratio_config=cfg)
    s = StreamingEstimator(CAM, F_PX, size_ratio=K)
    for i in range(9):
        a = m.push(t[i], img.x_px[i], img.y_px[i], img.sx_px[i], sy_measured[i])
        b = s.push(t[i], img.x_px[i], img.y_px[i], img.sx_px[i], img.sy_px[i])
    # The cosine-corrected ratio is k up to second-order terms of the disc model.
    rel = 1e-12 if mode == "known" else 1e-4
    assert m.size_ratio.k == pytest.approx(K, rel=rel)
    assert a.ttcpa_s == pytest.approx(b.ttcpa_s, rel=rel)
    assert a.cpa_h == pytest.approx(b.cpa_h, rel=rel)
    assert a.cpa_v_h == pytest.approx(b.cpa_v_h, rel=rel)
    m.reset()
    assert m.size_ratio.frames == 0


def test_plain_size_ratio_is_biased_by_cos_theta_off_axis():
    """The paper's plain S_y/S_x average gives about k cos(theta) for an ideal image."""
    t, p0, v, img = _track(9)
    m = MeasuredSizeEstimator(CAM, F_PX)
    for i in range(9):
        est = m.push(t[i], img.x_px[i], img.y_px[i], img.sx_px[i], K * img.sy_px[i])
    theta = np.arctan(img.x_px / F_PX)
    assert m.size_ratio.k == pytest.approx(K * np.mean(np.cos(theta)), rel=2e-3)
    assert m.size_ratio.k < 0.95 * K
    assert est.cpa_v_h == pytest.approx(est.cpa_v / m.size_ratio.k)
    with pytest.raises(ValueError, match="^f_px: "):
        SizeRatioEstimator(SizeRatioConfig(modified_sizes=True))
