"""The analytic sensor against the exact projection it is built on, its error mixture and its
AR(1) correlation against their definitions, and the appearance covariates against oracles."""

import math
from dataclasses import replace

import numpy as np
import pytest

from sim.core.camera import CameraRig, SilhouetteBox, silhouette_box
from sim.core.state import AircraftState
from sim.sensors.analytic import AnalyticSensor, AnalyticSensorModel, detection_probability
from sim.sensors.appearance import IntruderAppearance
from sim.sensors.base import TruthView
from sim.sensors.render.meshes import load_geometry
from sim.sensors.render.scene import SceneConfig

#: A model without errors: every frame detected, sizes and centre exact.
EXACT = AnalyticSensorModel(model_file="none", det_contrast_nodes=(0.0,), det_s50_table_px=(0.01,), det_log_scale=0.01, p_max=1.0,
                            det_size_factor_table=(1.0,),
                            size_nodes_px=(10.0,), view_nodes_deg=(0.0,), sx_collapse_table=(0.0,), sy_collapse_table=(0.0,),
                            sx_bias_table=(0.0,), sy_bias_table=(0.0,), sx_sigma_table=(0.0,), sy_sigma_table=(0.0,),
                            cx_bias_table_px=(0.0,), cy_bias_table_px=(0.0,), cx_sigma_table_px=(0.0,), cy_sigma_table_px=(0.0,),
                            min_size_px=0.0)


def _state(pos, psi=0.0, theta=0.0):
    return AircraftState(0.0, np.array(pos, float), np.zeros(3), np.array([0.0, theta, psi]), np.zeros(3), 20.0)


def test_noise_free_sensor_reproduces_the_projected_box():
    rig = CameraRig()
    verts = load_geometry("ultrastick").vertices_body_m
    sensor = AnalyticSensor(rig, verts, EXACT)
    own, intr = _state([0, 0, -100]), _state([120.0, 40.0, -104.0], psi=math.pi)
    out = sensor.observe(0.0, own, intr, np.random.default_rng(1)).detections
    box = silhouette_box(own, intr, verts, rig["right"])
    (det,) = out["right"].detections
    assert (det.x_px, det.y_px, det.sx_px, det.sy_px) == pytest.approx((box.x_px, box.y_px, box.sx_px, box.sy_px))
    # Pinhole oracle: the span seen from 126 m is about f R / Z.
    assert det.sx_px == pytest.approx(997.3 * 1.27 / box.range_m, rel=0.15)
    assert out["left"].detections == ()


def test_detection_probability_rises_with_size_and_with_darker_contrast():
    m = replace(EXACT, det_contrast_nodes=(-0.6, 0.0), det_s50_table_px=(4.0, 16.0), det_log_scale=0.3, p_max=0.95)
    p = detection_probability(np.array([1.0, 3.0, 6.0, 12.0, 60.0]), -0.3, m)
    assert np.all(np.diff(p) > 0) and p[-1] <= 0.95
    assert float(m.s50_px(-0.3)) == pytest.approx(8.0)  # interpolated in ln S50: the geometric mean
    assert float(detection_probability(8.0, -0.3, m)) == pytest.approx(0.95 / 2)
    assert detection_probability(6.0, -0.6, m) > detection_probability(6.0, -0.3, m) > detection_probability(6.0, 0.0, m)


def test_noise_is_reproducible_by_seed():
    rig = CameraRig()
    verts = load_geometry("ultrastick").vertices_body_m
    own, intr = _state([0, 0, -100]), _state([80.0, 30.0, -104.0], psi=math.pi)
    model = AnalyticSensorModel().resolved()
    runs = []
    for seed in (7, 7, 8):
        sensor = AnalyticSensor(rig, verts, model, appearance=IntruderAppearance(SceneConfig(), "ultrastick"))
        rng = np.random.default_rng(seed)
        runs.append([sensor.observe(k / 7.5, own, intr, rng).detections["right"].detections for k in range(30)])
    assert runs[0] == runs[1] and runs[0] != runs[2]


def test_no_detection_below_the_horizon_rule():
    """The detector masks the ground (and a margin above the horizon); so does the model."""
    rig = CameraRig()
    verts = load_geometry("ultrastick").vertices_body_m
    own = _state([0, 0, -100])
    above, below = _state([120.0, 40.0, -104.0], psi=math.pi), _state([120.0, 40.0, -96.0], psi=math.pi)
    sensor = AnalyticSensor(rig, verts, EXACT)
    assert sensor.observe(0.0, own, above, np.random.default_rng(1)).detections["right"].detections
    assert sensor.observe(0.0, own, below, np.random.default_rng(1)).detections["right"].detections == ()
    # 4 m above at 126 m is ~32 px above the horizon line: a 40 px margin hides it too.
    wide = AnalyticSensor(rig, verts, replace(EXACT, horizon_margin_px=40.0))
    assert wide.observe(0.0, own, above, np.random.default_rng(1)).detections["right"].detections == ()
    free = AnalyticSensor(rig, verts, replace(EXACT, sky_only=False))
    assert free.observe(0.0, own, below, np.random.default_rng(1)).detections["right"].detections


def _series(model, n=6000, dt=1.0 / 7.5, seed=3, sx=20.0, sy=6.0, view=5.0, contrast=-0.5):
    """n frames of one camera on a fixed box: the measured sides and centre."""
    sensor = AnalyticSensor(CameraRig(), np.zeros((1, 3)), model, cameras=["right"])
    box = SilhouetteBox(10.0, -20.0, sx, sy, 10 - sx / 2, 10 + sx / 2, -20 - sy / 2, -20 + sy / 2, 100.0, True, True)
    rng = np.random.default_rng(seed)
    out = np.full((n, 4), np.nan)
    for k in range(n):
        d = sensor.observe(k * dt, None, None, rng, TruthView({"right": box}, {}, contrast, view)).detections["right"].detections
        if d:
            out[k] = (d[0].sx_px, d[0].sy_px, d[0].x_px, d[0].y_px)
    return out


def test_size_errors_are_ar1_with_the_time_constant_and_step():
    """Lag-k correlation of the relative S_x error = exp(-k dt / tau) (the AR(1) definition)."""
    tau, dt = 0.4, 1.0 / 7.5
    m = replace(EXACT, sx_sigma_table=(0.1,), sx_tau_s=tau)
    e = _series(m, dt=dt)[:, 0] / 20.0 - 1.0
    assert e.std() == pytest.approx(0.1, rel=0.08)
    for k in (1, 2, 4):
        r = np.corrcoef(e[:-k], e[k:])[0, 1]
        assert r == pytest.approx(math.exp(-k * dt / tau), abs=0.05), k
    # A fast and a slow part: (1 - w) exp(-k dt / tau) + w exp(-k dt / tau_slow).
    mix = replace(m, sx_tau_s=0.05, sx_slow_frac=0.4, sx_slow_tau_s=2.0)
    e = _series(mix, n=12000, dt=dt)[:, 0] / 20.0 - 1.0
    assert e.std() == pytest.approx(0.1, rel=0.1)
    for k in (1, 5, 15):
        r = np.corrcoef(e[:-k], e[k:])[0, 1]
        assert r == pytest.approx(float(mix.correlation("sx", k * dt)), abs=0.05), k
    # Twice the frame step: the correlation of consecutive frames falls to exp(-2 dt / tau).
    e2 = _series(m, dt=2 * dt)[:, 0] / 20.0 - 1.0
    assert np.corrcoef(e2[:-1], e2[1:])[0, 1] == pytest.approx(math.exp(-2 * dt / tau), abs=0.05)


def test_collapse_mixture_fraction_ratio_and_persistence():
    q = (0.2, 0.3, 0.4, 0.5, 0.58)
    m = replace(EXACT, sx_collapse_table=(0.25,), sx_collapse_ratio_quantiles=q, sx_collapse_tau_s=0.6, sx_sigma_table=(0.02,))
    s = _series(m, n=12000)
    r = s[:, 0] / 20.0
    col = r < 0.6
    assert col.mean() == pytest.approx(0.25, abs=0.04)
    assert np.quantile(r[col], 0.5) == pytest.approx(0.4, abs=0.03)
    assert r[col].min() >= 0.2 - 1e-9 and r[col].max() <= 0.58 + 1e-9
    # Persistent: a collapsed frame is followed by a collapsed one far more often than 25 %.
    assert (col[1:] & col[:-1]).sum() / col[:-1].sum() > 0.6
    assert np.all(np.abs(r[~col] - 1.0) < 0.1)
    # Sizes never fall under min_size_px.
    tiny = _series(replace(m, min_size_px=5.0), n=500)[:, 0]
    assert np.nanmin(tiny) >= 5.0


def test_detection_misses_come_in_runs_with_a_time_constant():
    m = replace(EXACT, det_contrast_nodes=(0.0,), det_s50_table_px=(20.0,), det_log_scale=0.2, det_tau_s=1.0)
    hit = np.isfinite(_series(m, n=8000)[:, 0])
    assert hit.mean() == pytest.approx(0.5, abs=0.05)
    assert (hit[1:] & hit[:-1]).mean() > 0.4  # independent frames: 0.25
    free = np.isfinite(_series(replace(m, det_tau_s=0.0), n=8000)[:, 0])
    assert (free[1:] & free[:-1]).mean() == pytest.approx(0.25, abs=0.03)


def test_appearance_contrast_follows_koschmieder_and_uniform_shading():
    cfg = replace(SceneConfig(), intruder_shading="uniform", visibility_km=5.0)
    app = IntruderAppearance(cfg, "ultrastick")
    own = np.array([0.0, 0.0, -100.0])
    c0 = app.contrast(own, own + np.array([1.0, 0.0, 0.0]), (0.0, 0.0, 0.0))
    for d in (200.0, 1000.0, 5000.0):
        c = app.contrast(own, own + np.array([d, 0.0, 0.0]), (0.0, 0.0, 0.0))
        assert c / c0 == pytest.approx(math.exp(-3.912 * (d - 1.0) / 5000.0), rel=1e-3), d
    lit = IntruderAppearance(SceneConfig(), "ultrastick")
    # From below the shaded underside is darker than the sky; the sunlit top seen from above
    # against the same sky direction is brighter.
    under = lit.contrast(own, own + np.array([100.0, 0.0, -30.0]), (0.0, 0.0, 0.0))
    top = lit.contrast(own, own + np.array([100.0, 0.0, 30.0]), (0.0, 0.0, 0.0))
    assert under < 0.0 < top or under < top


def test_view_elevation_oracle():
    own = np.array([0.0, 0.0, -100.0])
    f = IntruderAppearance.view_elevation_deg
    assert f(own, own + np.array([50.0, 0.0, 50.0]), (0.0, 0.0, 0.0)) == pytest.approx(45.0)  # intruder 50 m below: seen from above
    assert f(own, own + np.array([50.0, 0.0, 0.0]), (0.0, 0.0, 0.0)) == pytest.approx(0.0)
    # A 10 deg nose-up intruder ahead, level with the camera: the camera sees its underside.
    assert f(own, own + np.array([50.0, 0.0, 0.0]), (0.0, math.radians(10.0), math.pi)) == pytest.approx(-10.0, abs=1e-9)


def test_probit_detection_with_width_and_plateau_per_contrast_node():
    """p = p_max(c) Phi((ln S - ln S50(c)) / w(c)), each table interpolated in the contrast
    (ln S50 in its logarithm); the sensor's detected fraction on a fixed box is that p."""
    from scipy.special import ndtr

    m = replace(EXACT, det_link="probit", det_contrast_nodes=(-0.6, 0.0), det_s50_table_px=(4.0, 16.0),
                det_log_scale_table=(0.2, 0.4), det_pmax_table=(1.0, 0.5))
    c, size = -0.15, np.array([2.0, 6.0, 12.0, 40.0])
    s50, w, pm = math.exp(0.25 * math.log(4.0) + 0.75 * math.log(16.0)), 0.25 * 0.2 + 0.75 * 0.4, 0.25 * 1.0 + 0.75 * 0.5
    assert detection_probability(size, c, m) == pytest.approx(pm * ndtr((np.log(size) - math.log(s50)) / w))
    assert float(detection_probability(s50, c, m)) == pytest.approx(pm / 2)
    # Beyond the end nodes the tables hold their end values.
    assert float(detection_probability(1e4, 0.5, m)) == pytest.approx(0.5)
    hit = np.isfinite(_series(m, n=6000, sx=12.0, sy=4.0, contrast=c)[:, 0])
    assert hit.mean() == pytest.approx(float(detection_probability(12.0, c, m)), abs=0.025)
    # The logistic link with the same tables: the logistic of the same argument.
    lg = replace(m, det_link="logistic")
    assert float(detection_probability(12.0, c, lg)) == pytest.approx(pm / (1 + math.exp(-(math.log(12.0) - math.log(s50)) / w)))


def test_size_errors_against_the_contrast():
    """The contrast terms: the collapse probability's logit shifted by d(c), the uncollapsed
    relative error b + s (shift(c) + scale(c) z); the sensor's frames follow them."""
    m = replace(EXACT, sx_collapse_table=(0.2,), sx_sigma_table=(0.05,), sy_bias_table=(0.1,), sy_sigma_table=(0.1,),
                size_contrast_nodes=(-0.6, 0.0), sx_collapse_contrast_logit=(0.0, 2.0), sy_collapse_contrast_logit=(0.0, 0.0),
                sx_core_contrast_shift=(0.0, 0.0), sy_core_contrast_shift=(0.0, -2.0),
                sx_core_contrast_scale=(1.0, 1.0), sy_core_contrast_scale=(1.0, 0.5))
    p_dark = float(m.collapse_probability("sx", 20.0, 5.0, -0.6))
    p_faint = float(m.collapse_probability("sx", 20.0, 5.0, 0.0))
    assert p_dark == pytest.approx(0.2)
    assert p_faint == pytest.approx(1 / (1 + 4.0 * math.exp(-2.0)))
    b, s = m.core_error("sy", 20.0, 5.0, 0.0)
    assert (float(b), float(s)) == pytest.approx((0.1 - 2.0 * 0.1, 0.05))
    for c, pc, (bb, ss) in ((-0.6, p_dark, (0.1, 0.1)), (0.0, p_faint, (-0.1, 0.05))):
        out = _series(m, n=6000, contrast=c)
        rx, ry = out[:, 0] / 20.0, out[:, 1] / 6.0 - 1.0
        assert (rx < 0.6).mean() == pytest.approx(pc, abs=0.03), c
        assert np.mean(ry) == pytest.approx(bb, abs=0.01) and np.std(ry) == pytest.approx(ss, rel=0.08), c
    # A model without contrast terms is unchanged by the contrast.
    plain = replace(m, **{k: (0.0,) if not k.endswith("scale") else (1.0,) for k in
                          ("sx_collapse_contrast_logit", "sy_collapse_contrast_logit", "sx_core_contrast_shift", "sy_core_contrast_shift",
                           "sx_core_contrast_scale", "sy_core_contrast_scale")}, size_contrast_nodes=(0.0,))
    a, b2 = _series(plain, n=300, contrast=-0.6), _series(plain, n=300, contrast=0.3)
    assert np.array_equal(a, b2)
