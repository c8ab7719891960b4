"""Detector metrics against the truth."""

from __future__ import annotations

import math

import pytest

from detector import Detection
from detector.metrics import FrameRecord, FrameTruth, encounter_detection_rate, evaluate, first_detection, matches


def d(t, x, y, s=10.0, cam="right"):
    return Detection(t_s=t, camera=cam, x_px=x, y_px=y, sx_px=s, sy_px=s / 4, area_px=5, contrast=50.0, neighbourhood_var=1.0)


def truth(t, x, y, s, rng_m, cam="right", visible=True):
    return FrameTruth(t, cam, visible, x, y, s, s / 4, rng_m, 30.0 - t)


def test_match_needs_camera_visibility_and_box():
    tr = truth(0.0, 0.0, 0.0, 10.0, 100.0)
    assert matches(d(0, 4.0, 0.5), tr) and not matches(d(0, 8.0, 0.0), tr) and matches(d(0, 6.5, 0.0), tr, margin_px=2.0)
    assert not matches(d(0, 0.0, 0.0, cam="left"), tr) and not matches(d(0, 0.0, 0.0), truth(0, 0, 0, 10, 100, visible=False))


def test_evaluate_counts():
    recs = []
    for k in range(10):
        t = k / 7.5
        rng_m = 400.0 - 40.0 * k
        dets = ((d(t, 1.0, -0.5, 11.0),) if rng_m < 250 else ()) + ((d(t, 300.0, 100.0),) if k % 5 == 0 else ())
        recs.append(FrameRecord(t, dets, (truth(t, 0.0, 0.0, 10.0, rng_m), truth(t, 0, 0, 10, rng_m, cam="left", visible=False)), dets[0] if (dets and k >= 6) else None))
    m = evaluate(recs, range_bins_m=(0.0, 200.0, 300.0, 500.0))
    assert m.n_frames == 10 and m.n_matched == 6 and m.n_false_positives == 2
    assert m.n_visible_by_range == (4, 3, 3)
    assert m.pd_by_range == pytest.approx((1.0, 2 / 3, 0.0))
    assert m.centroid_err_mean_px == pytest.approx((1.0, -0.5)) and m.centroid_err_rms_px == pytest.approx(math.hypot(1.0, 0.5))
    assert m.size_err_mean_px[0] == pytest.approx(1.0)
    assert m.fp_per_frame == pytest.approx(0.2) and m.fp_per_hour == pytest.approx(0.2 * 7.5 * 3600)
    assert m.first_detection == {"t_s": pytest.approx(6 / 7.5), "range_m": 160.0, "ttcpa_true_s": pytest.approx(30.0 - 6 / 7.5), "camera": "right"}
    assert m.as_dict()["pd_by_range"][0] == 1.0


def test_first_detection_skips_false_tracks():
    recs = [FrameRecord(0.0, (), (truth(0, 0, 0, 5, 300),), d(0, 200, 200)), FrameRecord(0.2, (), (truth(0.2, 0, 0, 5, 290),), d(0.2, 0, 0))]
    assert first_detection(recs)["t_s"] == 0.2
    assert first_detection(recs, require_match=False)["t_s"] == 0.0
    assert first_detection(recs[:0]) is None


def test_encounter_detection_rate():
    fds = [{"range_m": 300.0, "ttcpa_true_s": 8.0}, {"range_m": 150.0, "ttcpa_true_s": 3.0}, None, {"range_m": 220.0, "ttcpa_true_s": 5.5}]
    assert encounter_detection_rate(fds) == 0.75
    assert encounter_detection_rate(fds, min_range_m=200.0) == 0.5
    assert encounter_detection_rate(fds, min_ttcpa_s=5.0, min_range_m=250.0) == 0.25
    assert math.isnan(encounter_detection_rate([]))
