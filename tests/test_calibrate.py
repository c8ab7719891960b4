"""`encsim calibrate` recovers a known analytic-sensor model (detection against size and
contrast, the collapse mixture, relative size errors, centroid errors and the AR(1) time
constants) from frame sequences the analytic sensor generated with it, and rejects bad input
with one clear line."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from sim.cli import main
from sim.core.camera import CameraRig, SilhouetteBox
from sim.offline.calibrate import CalibrationError, bivariate_normal_cdf, fit_model, load_calibration_data
from sim.sensors.analytic import AnalyticSensor, AnalyticSensorModel
from sim.sensors.base import TruthView

SIZES = (3.0, 6.0, 12.0, 24.0)
VIEWS = (3.0, 15.0)
TRUE_MODEL = AnalyticSensorModel(
    model_file="none",
    det_contrast_nodes=(-0.8, 0.0), det_s50_table_px=(3.0, 14.0), det_log_scale=0.25, p_max=0.97, det_tau_s=0.6,
    det_size_factor_table=(1.0, 1.0, 1.0, 0.8),
    size_nodes_px=SIZES, view_nodes_deg=VIEWS,
    # size-major: (size, view) = (3, 3), (3, 15), (6, 3), ...
    sx_collapse_table=(0.05, 0.02, 0.30, 0.10, 0.25, 0.10, 0.20, 0.05),
    sy_collapse_table=(0.0, 0.0, 0.05, 0.05, 0.10, 0.10, 0.05, 0.05),
    sx_bias_table=(-0.20, -0.15, -0.12, -0.10, -0.06, -0.05, -0.03, -0.02),
    sy_bias_table=(0.60, 0.50, 0.30, 0.25, -0.05, -0.05, -0.05, -0.05),
    sx_sigma_table=(0.12, 0.12, 0.10, 0.10, 0.05, 0.05, 0.03, 0.03),
    sy_sigma_table=(0.30, 0.30, 0.15, 0.15, 0.10, 0.10, 0.05, 0.05),
    sx_collapse_ratio_quantiles=(0.15, 0.22, 0.32, 0.45, 0.57),
    sy_collapse_ratio_quantiles=(0.35, 0.45, 0.52, 0.56, 0.59),
    cx_bias_table_px=(0.1, 0.1, 0.2, 0.3), cy_bias_table_px=(-0.1, -0.1, 0.0, 0.1),
    cx_sigma_table_px=(0.3, 0.4, 0.6, 0.8), cy_sigma_table_px=(0.2, 0.3, 0.4, 0.5), collapse_shift=0.3,
    sx_tau_s=0.15, sy_tau_s=0.1, cx_tau_s=0.1, cy_tau_s=0.25, sx_collapse_tau_s=0.6, sy_collapse_tau_s=0.4,
    sy_slow_frac=0.5, sy_slow_tau_s=3.0, sx_collapse_slow_frac=0.4, sx_collapse_slow_tau_s=4.0,
    min_size_px=0.5, sky_only=False,
)
DT = 1.0 / 7.5


def _synthetic_frames(model: AnalyticSensorModel, n_runs: int = 320, n_frames: int = 70, seed: int = 7) -> pa.Table:
    """Frame sequences of the calibration log as the analytic sensor with ``model`` produces
    them: per run a closing target (size growing from 2.5 to 40 px), a contrast and a view
    elevation of its own, camera frames every DT (the generating model is the truth)."""
    rng = np.random.default_rng(seed)
    cols = ("run_id", "camera", "t_s", "true_visible", "true_x_px", "true_y_px", "true_sx_px", "true_sy_px", "true_contrast",
            "true_view_elev_deg", "det_x_px", "det_y_px", "det_sx_px", "det_sy_px")
    rows = {c: [] for c in cols}
    for run in range(n_runs):
        sensor = AnalyticSensor(CameraRig(), np.zeros((1, 3)), model, cameras=["right"])
        c = float(rng.uniform(-0.8, 0.0))
        view = float(rng.uniform(0.0, 20.0)) * (1 if rng.random() < 0.5 else -1)
        s0 = math.log(2.5) + rng.uniform(0, 0.3)
        for k in range(n_frames):
            t = k * DT
            sx = math.exp(s0 + (math.log(40.0) - s0) * k / (n_frames - 1))
            sy = sx * 0.4
            x, y = 100.0 + 3 * k, -50.0
            box = SilhouetteBox(x, y, sx, sy, x - sx / 2, x + sx / 2, y - sy / 2, y + sy / 2, 100.0, True, True)
            dets = sensor.observe(t, None, None, rng, TruthView({"right": box}, {}, c, view)).detections["right"].detections
            d = dets[0] if dets else None
            for key, v in zip(cols, (run, "right", t, True, x, y, sx, sy, c, view, d and d.x_px, d and d.y_px, d and d.sx_px, d and d.sy_px)):
                rows[key].append(v)
    return pa.table(rows)


@pytest.fixture(scope="module")
def synthetic_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("calib")
    pq.write_table(_synthetic_frames(TRUE_MODEL), d / "frames.parquet")
    (d / "summary.json").write_text(json.dumps({"sensor": "rendered"}))
    return d


@pytest.fixture(scope="module")
def fitted(synthetic_dir):
    return fit_model(load_calibration_data([synthetic_dir]), base=replace(AnalyticSensorModel(), sky_only=False))


# The tests on the 22 400-frame synthetic log spend ~25 s generating and fitting it: slow,
# so the fast suite stays under a minute (CI runs them).
@pytest.mark.slow
def test_fit_recovers_detection_against_size_and_contrast(fitted):
    """The fitted probability of detection (logistic, p_max and size factor together: they
    trade off) against the generating one, over sizes and contrasts."""
    from sim.sensors.analytic import detection_probability

    m = fitted.model
    for c in (-0.6, -0.4, -0.2):
        for size in (3.0, 6.0, 10.0, 16.0, 30.0):
            got, want = float(detection_probability(size, c, m)), float(detection_probability(size, c, TRUE_MODEL))
            # Frames of a run are correlated (tau 0.6 s): a cell's data hold some 100 independent
            # frames, a sampling error of about 0.05.
            assert got == pytest.approx(want, abs=0.1), (c, size)
    assert float(m.s50_px(-0.4)) == pytest.approx(float(TRUE_MODEL.s50_px(-0.4)), rel=0.12)


@pytest.mark.slow
def test_fit_recovers_the_collapse_mixture_and_the_core_errors(fitted):
    m = fitted.model
    # The model's predictions (tables with their contrast terms; the generating model has none,
    # so the fitted terms must leave them as they are at every contrast). Conditioned on a
    # contrast, a cell holds the encounters near that contrast only (~80 of the 320, whose
    # collapses persist for seconds): a sampling error of about 0.02 in S_y's 10 % collapse,
    # 0.03 in S_x's 25 %, so the tolerances are 3 of these.
    for c in (-0.7, -0.4, -0.1):
        for size in (6.0, 12.0, 24.0):
            for view in (3.0, 15.0):
                for ax, tol in (("sx", 0.09), ("sy", 0.06)):
                    got, want = m.collapse_probability(ax, size, view, c), TRUE_MODEL.collapse_probability(ax, size, view, c)
                    assert float(got) == pytest.approx(float(want), abs=tol), (ax, size, view, c)
                for ax, tb, ts in (("sx", 0.025, 0.025), ("sy", 0.05, 0.04)):
                    (gb, gs), (wb, ws) = m.core_error(ax, size, view, c), TRUE_MODEL.core_error(ax, size, view, c)
                    assert (float(gb), float(gs)) == pytest.approx((float(wb), float(ws)), abs=max(tb, ts)), (ax, size, view, c)
    assert m.sx_collapse_ratio_quantiles == pytest.approx(TRUE_MODEL.sx_collapse_ratio_quantiles, abs=0.04)
    for size in (6.0, 12.0, 24.0):
        for name, tol in (("cx_bias_table_px", 0.08), ("cx_sigma_table_px", 0.08), ("cy_bias_table_px", 0.06), ("cy_sigma_table_px", 0.06)):
            assert float(m.size_table(name, size)) == pytest.approx(float(TRUE_MODEL.size_table(name, size)), abs=tol), (name, size)
    assert m.collapse_shift == pytest.approx(TRUE_MODEL.collapse_shift, abs=0.1)


@pytest.mark.slow
def test_fit_recovers_the_frame_to_frame_correlation(fitted):
    """The fitted fast/slow AR(1) mixtures reproduce the generating model's correlation at
    short and long lags (the parameters themselves trade off: compare what they predict)."""
    m = fitted.model
    for ch in ("det", "sx_collapse", "sx", "sy", "cx", "cy"):
        for k in (1, 3, 8):
            got, want = float(m.correlation(ch, k * DT)), float(TRUE_MODEL.correlation(ch, k * DT))
            assert got == pytest.approx(want, abs=0.1), (ch, k)
    # The slow part of S_y: half its variance still correlated after 8 frames.
    assert float(m.correlation("sy", 8 * DT)) == pytest.approx(0.5 * math.exp(-8 * DT / 3.0), abs=0.08)
    # The printed residuals: the model's correlation matches the data's at every lag.
    for row in fitted.residuals["correlation"]:
        for lag in row["lags"]:
            if lag["n_pairs"] >= 1000 and lag["observed"] is not None:
                assert lag["model"] == pytest.approx(lag["observed"], abs=0.06), (row["channel"], lag)


@pytest.mark.slow
def test_residual_table_rates_and_collapse_match_per_bin(fitted):
    for r in fitted.residuals["by_size"]:
        if r["n_frames"] >= 500:
            assert abs(r["rate_rendered"] - r["rate_model"]) < 0.05, r
        if r["n_detected"] >= 500:
            assert abs(r["sx_collapse_rendered"] - r["sx_collapse_model"]) < 0.05, r


def test_collapse_logit_and_detection_curve_recover_their_contrast_terms():
    """Unit fits on Bernoulli draws from known models: the additive collapse logit with its
    contrast term, and the probit detection curve with a width and a plateau per contrast node."""
    from scipy.special import ndtr

    from sim.offline.calibrate import additive_collapse, fit_detection_curve, hat_weights

    rng = np.random.default_rng(11)
    n = 20000
    si, vi = rng.integers(0, 3, n), rng.integers(0, 2, n)
    c = rng.uniform(-0.8, 0.2, n)
    nodes = (-0.8, -0.3, 0.2)
    a, b, d = np.array([-2.0, -1.0, -1.5]), np.array([0.0, -0.5]), np.array([-1.0, 0.0, 2.0])
    z = a[si] + b[vi] + np.interp(c, nodes, d)
    hit = rng.random(n) < 1 / (1 + np.exp(-z))
    table, dd = additive_collapse(si, vi, hit, 3, 2, hat_weights(nodes, c))
    # The fitted predictions at every cell and contrast node, against the truth.
    for i in range(3):
        for j in range(2):
            for k in range(3):
                want = 1 / (1 + np.exp(-(a[i] + b[j] + d[k])))
                p = np.clip(table[i, j], 1e-9, 1 - 1e-9)
                got = 1 / (1 + (1 - p) / p * np.exp(-dd[k]))
                assert got == pytest.approx(want, abs=0.05), (i, j, k)
    n = 6000
    c = c[:n]
    size = np.exp(rng.uniform(math.log(1.5), math.log(60.0), n))
    s50, w, pm = np.array([3.0, 8.0, 12.0]), np.array([0.3, 0.2, 0.25]), np.array([1.0, 0.9, 0.4])
    p_true = np.interp(c, nodes, pm) * ndtr((np.log(size) - np.interp(c, nodes, np.log(s50))) / np.interp(c, nodes, w))
    det = rng.random(n) < p_true
    fs50, fw, fpm = fit_detection_curve(size, c, det, nodes, per_node_width=True, link="probit", per_node_pmax=True)
    assert fs50 == pytest.approx(tuple(s50), rel=0.15)
    assert fw == pytest.approx(tuple(w), abs=0.08)
    assert fpm == pytest.approx(tuple(pm), abs=0.07)


# A whole fit_model on a synthetic log: ~8 s before the detection curve had a width and a
# plateau per contrast node (21 parameters by numerical gradients), ~18 s since under load:
# slow, so the fast suite stays near a minute (CI runs it).
@pytest.mark.slow
def test_independent_frames_fit_a_zero_time_constant(tmp_path):
    """Frames drawn independently (tau 0) must not come out correlated."""
    model = replace(TRUE_MODEL, det_tau_s=0.0, sx_tau_s=0.0, sx_collapse_tau_s=0.0, sx_collapse_slow_frac=0.0)
    pq.write_table(_synthetic_frames(model, n_runs=120), tmp_path / "frames.parquet")
    m = fit_model(load_calibration_data([tmp_path]), base=replace(AnalyticSensorModel(), sky_only=False)).model
    for ch in ("det", "sx", "sx_collapse"):
        assert float(m.correlation(ch, DT)) < 0.08, ch


def test_bivariate_normal_cdf_against_scipy():
    from scipy.stats import multivariate_normal

    for h, k, rho in ((0.3, -0.5, 0.2), (-1.2, -0.8, 0.7), (1.5, 0.5, 0.95), (0.0, 0.0, 0.0)):
        want = multivariate_normal(mean=[0, 0], cov=[[1, rho], [rho, 1]]).cdf([h, k])
        assert float(bivariate_normal_cdf(h, k, rho)) == pytest.approx(want, abs=2e-5)


@pytest.mark.slow
def test_fitted_model_file_loads_into_a_scenario(synthetic_dir, tmp_path, capsys):
    out = tmp_path / "model.toml"
    assert main(["calibrate", str(synthetic_dir), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    for part in ("Sx collapse", "frame-to-frame correlation", "lag 1", "detection rate per contrast bin", "wrote"):
        assert part in text, part
    loaded = AnalyticSensorModel(model_file=str(out)).resolved()
    assert float(loaded.s50_px(-0.4)) == pytest.approx(float(TRUE_MODEL.s50_px(-0.4)), rel=0.1)
    # Explicit scenario values still win over the file's.
    assert AnalyticSensorModel(model_file=str(out), det_tau_s=1.5).resolved().det_tau_s == 1.5
    # The large targets lost again (size factor 0.8 at 24 px): the size factor and the plateau
    # per contrast node trade off, so compare what they predict.
    from sim.sensors.analytic import detection_probability

    for c in (-0.6, -0.3):
        assert float(detection_probability(30.0, c, loaded)) == pytest.approx(float(detection_probability(30.0, c, TRUE_MODEL)), abs=0.08)
    assert "size errors per contrast bin" in text


def test_shipped_models_load_and_are_the_default():
    """Unset, the model file is the shipped fit of the detector's size method."""
    from sim.sensors.analytic import SHIPPED_MODEL_FILES

    for method, path in SHIPPED_MODEL_FILES.items():
        m = AnalyticSensorModel().resolved(size_method=method)
        f = AnalyticSensorModel(model_file=str(path)).resolved()
        assert m == f and float(m.correlation("det", 0.2)) > 0.3 and len(m.sx_collapse_table) == len(m.size_nodes_px) * len(m.view_nodes_deg)
    assert AnalyticSensorModel().resolved(size_method="blob") != AnalyticSensorModel().resolved()


def test_errors_name_the_file(tmp_path, capsys):
    assert main(["calibrate", str(tmp_path / "nowhere")]) == 2
    err = capsys.readouterr().err
    assert "nowhere" in err and "not found" in err and "Traceback" not in err
    pq.write_table(pa.table({"t_s": [0.0]}), tmp_path / "frames.parquet")
    assert main(["calibrate", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "frames.parquet" in err and "missing column" in err and "det_x_px" in err
    analytic = tmp_path / "a"
    analytic.mkdir()
    pq.write_table(_synthetic_frames(TRUE_MODEL, n_runs=2), analytic / "frames.parquet")
    (analytic / "summary.json").write_text(json.dumps({"sensor": "analytic"}))
    with pytest.raises(CalibrationError, match="rendered"):
        load_calibration_data([analytic])


@pytest.mark.slow  # ~5.5 s idle (a whole clutter fit): the fast suite stays under a minute
def test_clutter_fit_recovers_the_rate_elevations_and_persistence(tmp_path, straight_flight):
    """World-fixed clutter objects of a known model (under 40 % cloud) through the loop, then
    `encsim calibrate --clutter`: the false detections per frame, their elevations above the
    horizon and the objects' persistence come back."""
    from sim.loop import run_encounter
    from sim.scenario import load_scenario
    from sim.sensors.analytic import AnalyticSensor
    from sim.offline.calibrate import fit_clutter

    truth = replace(AnalyticSensorModel().resolved(), clutter_per_frame=0.8, clutter_cloud_cover=0.4, clutter_detect_prob=0.5,
                    clutter_tau_s=0.05, clutter_slow_frac=0.6, clutter_slow_tau_s=2.0,
                    clutter_elev_quantiles_deg=(0.5, 1.5, 3.0, 6.0, 12.0), clutter_size_quantiles_px=(2.0, 3.0, 4.0, 6.0, 10.0))
    s = load_scenario("paper_close")
    s = replace(s, duration_s=20.0, geometry=replace(s.geometry, time_to_cpa_s=30.0),
                sections={**s.sections, "analytic_sensor": replace(truth, model_file="none"),
                          "scene": replace(s.section("scene"), cloud_cover=0.4)})
    assert AnalyticSensor(s.camera, np.zeros((1, 3)), truth)._clutter_rate == 0.0  # no scene: no clutter
    import pyarrow as pa

    tables = []
    for seed in range(1, 31):
        r = run_encounter(s, seed=seed, sensor="analytic", avoid=False, flight_factory=straight_flight)
        t = r.frames
        tables.append(t.append_column("run_id", pa.array([seed] * t.num_rows, pa.int64())))
    d = tmp_path / "cloudy"
    d.mkdir()
    pq.write_table(pa.concat_tables(tables, promote_options="default"), d / "frames.parquet")
    (d / "manifest.json").write_text(json.dumps({"sensor": "rendered", "config": {"scenario": {"scene": {"cloud_cover": 0.4}}}}))
    m, info = fit_clutter([d], AnalyticSensorModel().resolved())
    # Objects out of the view (azimuth drawn across it, the own aircraft turning little) and
    # under the horizon margin are never seen: the rate is that of the visible ones, a bit less.
    assert 0.6 <= m.clutter_per_frame <= 0.85
    assert m.clutter_cloud_cover == pytest.approx(0.4)
    assert m.clutter_detect_prob == pytest.approx(0.5, abs=0.1)  # from the within-stream dispersion
    # Elevations: the largest false detection's, against the geometric horizon (no dip).
    assert m.clutter_elev_quantiles_deg[2] == pytest.approx(3.0, abs=1.0)
    for k in (1, 8):
        assert float(m.correlation("clutter", k * DT)) == pytest.approx(float(truth.correlation("clutter", k * DT)), abs=0.15), k
