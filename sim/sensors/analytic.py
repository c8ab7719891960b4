"""The analytic camera sensor: the fast rung of the fidelity ladder.

Behind the same contract as the rendered sensor (per camera, a tuple of
:class:`detector.base.Detection`), it skips pixels altogether. Per camera frame:

1. the exact projection of the intruder's mesh (sim/core/camera.py ``silhouette_box``), posed
   from its JSBSim attitude, into each camera: the true box (continuous pixels), its larger
   side ``S``;
2. the covariates: the intruder's clear-sky Weber contrast ``c`` and the view elevation onto
   its wing plane (sim/sensors/appearance.py, computed once per frame by the perception stage);
3. **detection**: ``p = min(1, g(S) p_max(c) F((ln S - ln S50(c)) / w(c)))``, ``F`` the logistic
   or (``det_link = "probit"``) the normal distribution function,
   ``S50(c)`` interpolated (in ln) in a table over contrast nodes, the width ``w(c)`` in a
   table over the same nodes (or one ``det_log_scale``), the plateau ``p_max(c)`` likewise (or
   one ``p_max``), ``g`` a factor per size node
   (large targets are lost again); the frame is detected when a latent
   AR(1) standard normal lies below ``Phi^-1(p)`` (so misses come in runs, as the rendered
   detector's do near its threshold);
4. **sizes**: a mixture per axis. With probability ``pi(S, view)`` (a table over size and
   view-elevation nodes) the measured side *collapses* (the rendered detector loses the thin
   edge-on wing, or a part falls under its threshold): ``S_meas = r S_true`` with ``r`` drawn
   from the fitted collapsed-ratio quantiles (all below ``COLLAPSE_RATIO``); otherwise
   ``S_meas = S_true (1 + b(S, view) + s(S, view) z)``, a relative bias and spread;
5. **centroid**: ``x = x_true + b_x(S) + s_x(S) z``, plus on an S_x collapse a shift of
   ``collapse_shift`` x (lost half width) x z (the remaining blob sits off centre);
6. every error channel (detection, each collapse state and its ratio, each size and centroid
   error) is a latent standard normal that mixes a fast and a slow AR(1) process of one
   camera, ``sqrt(1 - w) z_fast + sqrt(w) z_slow``, each evolving as
   ``z_t = rho z_{t-1} + sqrt(1 - rho^2) e_t`` with ``rho = exp(-dt / tau)`` for the frame
   step ``dt``: the rendered errors keep part of their correlation over seconds (they follow
   the attitude, the sun on the faces and the quantisation phase) and lose part within a frame;
7. **clutter** (under clouds): world-fixed false objects per camera, a Poisson number drawn at
   its first frame with the fitted rate per frame (scaled with the scene's cloud cover),
   placed at the fitted elevations above the horizon and sizes, each detected while its own
   AR(1) latent is under the threshold of ``clutter_detect_prob``; they move in the image
   with the own attitude as clouds do, so the tracker can confirm them.

Every frame draws the same random numbers whether the target is visible or not, so one seed
gives one noise stream (the clutter has a stream of its own, split off once). The parameters
live in :class:`AnalyticSensorModel` (scenario section ``[analytic_sensor]``); by default they are the fit that ``encsim calibrate`` made to the shipped
rendered ``calibration`` campaign, read from scenarios/models/ (one file per detector size
method). docs/analytic_sensor.md describes the model, the fit and its residuals.
"""

from __future__ import annotations

import bisect
import json
import math
import tomllib
from dataclasses import dataclass, fields, replace
from pathlib import Path

import numpy as np

from sim.core.config import ConfigError, build, spec

from .base import SensorFrame

__all__ = ["AnalyticSensorModel", "AnalyticSensor", "detection_probability", "COLLAPSE_RATIO", "RATIO_PROBS", "CHANNELS", "DRAWS",
           "SHIPPED_MODEL_FILES", "IDEAL_MODEL_FILE", "norm_cdf", "interp_table", "CONTRAST_TERMS"]

#: A measured side under this fraction of the true side is a collapse (issue 15's measure).
COLLAPSE_RATIO = 0.6
#: Probabilities of the collapsed-ratio quantiles the model stores.
RATIO_PROBS = (0.05, 0.25, 0.5, 0.75, 0.95)
#: The shipped fits, per detector size method ([detector] size_method).
MODELS_DIR = Path(__file__).resolve().parents[2] / "scenarios" / "models"
SHIPPED_MODEL_FILES = {"grown": MODELS_DIR / "analytic_sensor.toml", "dark_pixels": MODELS_DIR / "analytic_sensor_dark_pixels.toml",
                       "blob": MODELS_DIR / "analytic_sensor_blob.toml"}
#: ``model_file = "ideal"``: an idealised camera (not a fit; docs/analytic_sensor.md).
IDEAL_MODEL_FILE = MODELS_DIR / "analytic_sensor_ideal.toml"
#: The error channels, each with a latent standard normal that mixes a fast and a slow AR(1)
#: process: ``sqrt(1 - w) z_fast + sqrt(w) z_slow``, w = the channel's ``*_slow_frac``.
CHANNELS = ("det", "sx_collapse", "sy_collapse", "sx", "sy", "cx", "cy")
#: The latent draws per camera frame (each a fast and a slow normal), and their channel: a
#: collapsed ratio's latent evolves like its collapse state.
DRAWS = ("det", "sx_collapse", "sy_collapse", "sx_ratio", "sy_ratio", "sx", "sy", "cx", "cy")
DRAW_CHANNEL = {"sx_ratio": "sx_collapse", "sy_ratio": "sy_collapse", **{c: c for c in CHANNELS}}

#: The size errors' contrast terms (one value per ``size_contrast_nodes``).
CONTRAST_TERMS = ("sx_collapse_contrast_logit", "sy_collapse_contrast_logit", "sx_core_contrast_shift", "sy_core_contrast_shift",
                  "sx_core_contrast_scale", "sy_core_contrast_scale")

_SQRT2 = math.sqrt(2.0)


def norm_cdf(z: float) -> float:
    return 0.5 * (1.0 + math.erf(z / _SQRT2))


@dataclass(frozen=True)
class AnalyticSensorModel:
    """``[analytic_sensor]`` section: detection probability and the error mixture.

    ``model_file`` names a model written by ``encsim calibrate``; unset, the shipped fit for
    the detector's size method is used (scenarios/models/analytic_sensor.toml for ``grown``,
    the default, analytic_sensor_dark_pixels.toml and analytic_sensor_blob.toml for the
    others); ``"ideal"`` an idealised camera (analytic_sensor_ideal.toml, not a fit);
    ``"none"`` the values below alone. Keys given beside it replace the file's values. Tables over two covariates are
    flattened size-major: ``table[i * len(view_nodes_deg) + j]`` holds at size node i and view
    node j. Sizes are the true box's larger side S (px), views the absolute view elevation onto
    the wing plane (deg), contrasts the clear-sky Weber contrast. Relative size errors are
    measured / true - 1.
    """

    model_file: str | None = spec(None, doc="TOML or JSON written by `encsim calibrate`; unset: the shipped fit for the detector's size method; \"ideal\": an idealised camera (not a fit); \"none\": no file")
    # Detection.
    det_contrast_nodes: tuple[float, ...] = spec((-0.3, 0.0), ge=-1.0, le=10.0, doc="Weber contrasts at which det_s50_table_px holds (increasing)")
    det_s50_table_px: tuple[float, ...] = spec((8.0, 8.0), gt=0.0, le=5000.0, doc="larger true side (px) with 50 % detection probability at each contrast node")
    det_log_scale: float = spec(0.2, gt=0.0, le=5.0, doc="logistic width of the detection probability in ln(size)")
    det_link: str = spec("logistic", choices=("logistic", "probit"), doc="the detection curve against (ln S - ln S50(c)) / w(c): the logistic function or the normal distribution function (thinner tails: the rendered detector sees no faint target far below its S50)")
    det_log_scale_table: tuple[float, ...] = spec((), gt=0.0, le=5.0, doc="the logistic width per contrast node (det_contrast_nodes; linear between, constant beyond); empty: det_log_scale at every contrast")
    p_max: float = spec(1.0, gt=0.0, le=1.0)
    det_pmax_table: tuple[float, ...] = spec((), gt=0.0, le=1.0, doc="the detection probability's plateau per contrast node (det_contrast_nodes; linear between, constant beyond): a bright intruder is seen only while a dark enough part of it shows, at any size; empty: p_max at every contrast")
    det_size_factor_table: tuple[float, ...] = spec((1.0, 1.0), ge=0.0, le=10.0, doc="factor on the detection probability per size node (the rendered detector loses large, resolved targets: their parts split or their ring's variance rejects them); capped at 1 overall")
    det_tau_s: float = spec(0.0, ge=0.0, le=100.0, doc="AR(1) time constant of the fast component of the detection latent (0: white)")
    contrast: float | None = spec(None, ge=-1.0, le=10.0, doc="the intruder's Weber contrast; unset: computed from the scene each frame")
    # Size errors.
    size_nodes_px: tuple[float, ...] = spec((4.0, 16.0), gt=0.0, le=5000.0, doc="true larger-side sizes at which the tables hold (increasing; interpolated in ln size, constant beyond the ends)")
    view_nodes_deg: tuple[float, ...] = spec((0.0,), ge=0.0, le=90.0, doc="absolute view elevations at which the tables hold (increasing)")
    sx_collapse_table: tuple[float, ...] = spec((0.0, 0.0), ge=0.0, le=1.0, doc="probability that S_x collapses (under 0.6 of truth), per size x view node")
    sy_collapse_table: tuple[float, ...] = spec((0.0, 0.0), ge=0.0, le=1.0, doc="the same for S_y")
    sx_bias_table: tuple[float, ...] = spec((0.0, 0.0), ge=-1.0, le=5.0, doc="relative S_x bias of the uncollapsed frames (median of measured / true - 1)")
    sy_bias_table: tuple[float, ...] = spec((0.0, 0.0), ge=-1.0, le=5.0)
    sx_sigma_table: tuple[float, ...] = spec((0.0, 0.0), ge=0.0, le=5.0, doc="relative S_x spread of the uncollapsed frames (1.4826 MAD)")
    sy_sigma_table: tuple[float, ...] = spec((0.0, 0.0), ge=0.0, le=5.0)
    sx_collapse_ratio_quantiles: tuple[float, ...] = spec((0.4, 0.45, 0.5, 0.55, 0.58), ge=0.0, le=1.0, doc="measured / true S_x of a collapsed frame at probabilities 0.05, 0.25, 0.5, 0.75, 0.95")
    sy_collapse_ratio_quantiles: tuple[float, ...] = spec((0.4, 0.45, 0.5, 0.55, 0.58), ge=0.0, le=1.0)
    # The size errors against the contrast (a faint intruder loses its thin parts first).
    size_contrast_nodes: tuple[float, ...] = spec((0.0,), ge=-1.0, le=10.0, doc="Weber contrasts at which the size errors' contrast terms hold (increasing; linear between, constant beyond)")
    sx_collapse_contrast_logit: tuple[float, ...] = spec((0.0,), ge=-20.0, le=20.0, doc="added to the logit of the S_x collapse probability, per size contrast node")
    sy_collapse_contrast_logit: tuple[float, ...] = spec((0.0,), ge=-20.0, le=20.0)
    sx_core_contrast_shift: tuple[float, ...] = spec((0.0,), ge=-10.0, le=10.0, doc="shift of the uncollapsed S_x error in units of its spread, per size contrast node: measured = true (1 + b + s (shift + scale z))")
    sy_core_contrast_shift: tuple[float, ...] = spec((0.0,), ge=-10.0, le=10.0)
    sx_core_contrast_scale: tuple[float, ...] = spec((1.0,), ge=0.0, le=10.0, doc="factor on the uncollapsed S_x error's spread, per size contrast node")
    sy_core_contrast_scale: tuple[float, ...] = spec((1.0,), ge=0.0, le=10.0)
    # Centroid.
    cx_bias_table_px: tuple[float, ...] = spec((0.0, 0.0), ge=-50.0, le=50.0, doc="centroid bias in x per size node (detected minus true, px)")
    cy_bias_table_px: tuple[float, ...] = spec((0.0, 0.0), ge=-50.0, le=50.0)
    cx_sigma_table_px: tuple[float, ...] = spec((0.0, 0.0), ge=0.0, le=50.0)
    cy_sigma_table_px: tuple[float, ...] = spec((0.0, 0.0), ge=0.0, le=50.0)
    collapse_shift: float = spec(0.0, ge=0.0, le=5.0, doc="centroid x shift on an S_x collapse, sd in units of the lost half width")
    # Frame-to-frame correlation.
    sx_tau_s: float = spec(0.0, ge=0.0, le=100.0, doc="AR(1) time constant of the fast component of the S_x error latent")
    sy_tau_s: float = spec(0.0, ge=0.0, le=100.0)
    cx_tau_s: float = spec(0.0, ge=0.0, le=100.0)
    cy_tau_s: float = spec(0.0, ge=0.0, le=100.0)
    sx_collapse_tau_s: float = spec(0.0, ge=0.0, le=100.0, doc="the same for the S_x collapse latent (and its ratio's)")
    sy_collapse_tau_s: float = spec(0.0, ge=0.0, le=100.0)
    det_slow_frac: float = spec(0.0, ge=0.0, le=1.0, doc="variance fraction of the slow component of the detection latent")
    sx_collapse_slow_frac: float = spec(0.0, ge=0.0, le=1.0)
    sy_collapse_slow_frac: float = spec(0.0, ge=0.0, le=1.0)
    sx_slow_frac: float = spec(0.0, ge=0.0, le=1.0)
    sy_slow_frac: float = spec(0.0, ge=0.0, le=1.0)
    cx_slow_frac: float = spec(0.0, ge=0.0, le=1.0)
    cy_slow_frac: float = spec(0.0, ge=0.0, le=1.0)
    det_slow_tau_s: float = spec(0.0, ge=0.0, le=100.0, doc="AR(1) time constant of the slow component of the detection latent")
    sx_collapse_slow_tau_s: float = spec(0.0, ge=0.0, le=100.0)
    sy_collapse_slow_tau_s: float = spec(0.0, ge=0.0, le=100.0)
    sx_slow_tau_s: float = spec(0.0, ge=0.0, le=100.0)
    sy_slow_tau_s: float = spec(0.0, ge=0.0, le=100.0)
    cx_slow_tau_s: float = spec(0.0, ge=0.0, le=100.0)
    cy_slow_tau_s: float = spec(0.0, ge=0.0, le=100.0)
    # Clutter: false detections (cloud edges) from world-fixed objects.
    clutter_per_frame: float = spec(0.0, ge=0.0, le=100.0, doc="mean false detections per camera frame at clutter_cloud_cover (0: none)")
    clutter_cloud_cover: float = spec(0.0, ge=0.0, le=1.0, doc="the cloud cover clutter_per_frame was fitted at; the rate scales as c (1 - c) with the scene's cover c (0: no clutter)")
    clutter_detect_prob: float = spec(0.5, gt=0.0, le=1.0, doc="a clutter object's probability of detection per frame (fitted from the false counts' dispersion within a camera's stream)")
    clutter_tau_s: float = spec(0.0, ge=0.0, le=100.0, doc="fast AR(1) time constant of a clutter object's detection latent")
    clutter_slow_frac: float = spec(0.0, ge=0.0, le=1.0)
    clutter_slow_tau_s: float = spec(0.0, ge=0.0, le=100.0)
    clutter_elev_quantiles_deg: tuple[float, ...] = spec((0.5, 1.0, 2.0, 4.0, 8.0), ge=-90.0, le=90.0, doc="the false detections' angle above the horizon at probabilities 0.05 .. 0.95")
    clutter_size_quantiles_px: tuple[float, ...] = spec((1.5, 2.0, 3.0, 5.0, 9.0), gt=0.0, le=2000.0, doc="their sqrt(S_x S_y) at probabilities 0.05 .. 0.95")
    clutter_aspect: float = spec(0.7, gt=0.0, le=20.0, doc="their median S_y / S_x")
    min_size_px: float = spec(1.0, ge=0.0, le=20.0, doc="a detected blob's measured sides are at least this")
    sky_only: bool = spec(True, doc="no detection below the visible horizon plus horizon_margin_px (the detector masks the ground)")
    horizon_margin_px: float = spec(2.5, ge=-500.0, le=500.0, doc="the box centre must lie this far above the visible (dipped) horizon")

    def validate(self) -> None:
        def increasing(name):
            v = getattr(self, name)
            if not v:
                raise ValueError(f"{name}: needs at least one value")
            if any(b <= a for a, b in zip(v, v[1:])):
                raise ValueError(f"{name}: must be strictly increasing")

        for name in ("det_contrast_nodes", "size_nodes_px", "view_nodes_deg", "size_contrast_nodes"):
            increasing(name)
        for name in CONTRAST_TERMS:
            if len(getattr(self, name)) != len(self.size_contrast_nodes):
                raise ValueError(f"{name}: expected {len(self.size_contrast_nodes)} values, one per size contrast node, got {len(getattr(self, name))}")
        if self.det_log_scale_table and len(self.det_log_scale_table) != len(self.det_contrast_nodes):
            raise ValueError(f"det_log_scale_table: expected {len(self.det_contrast_nodes)} values, one per contrast node, or none, got {len(self.det_log_scale_table)}")
        if self.det_pmax_table and len(self.det_pmax_table) != len(self.det_contrast_nodes):
            raise ValueError(f"det_pmax_table: expected {len(self.det_contrast_nodes)} values, one per contrast node, or none, got {len(self.det_pmax_table)}")
        if len(self.det_s50_table_px) != len(self.det_contrast_nodes):
            raise ValueError(f"det_s50_table_px: expected {len(self.det_contrast_nodes)} values, one per contrast node, got {len(self.det_s50_table_px)}")
        n2 = len(self.size_nodes_px) * len(self.view_nodes_deg)
        for name in ("sx_collapse_table", "sy_collapse_table", "sx_bias_table", "sy_bias_table", "sx_sigma_table", "sy_sigma_table"):
            if len(getattr(self, name)) != n2:
                raise ValueError(f"{name}: expected {n2} values (size nodes x view nodes), got {len(getattr(self, name))}")
        for name in ("det_size_factor_table", "cx_bias_table_px", "cy_bias_table_px", "cx_sigma_table_px", "cy_sigma_table_px"):
            if len(getattr(self, name)) != len(self.size_nodes_px):
                raise ValueError(f"{name}: expected {len(self.size_nodes_px)} values, one per size node, got {len(getattr(self, name))}")
        for name in ("clutter_elev_quantiles_deg", "clutter_size_quantiles_px"):
            v = getattr(self, name)
            if len(v) != len(RATIO_PROBS) or any(b < a for a, b in zip(v, v[1:])):
                raise ValueError(f"{name}: expected {len(RATIO_PROBS)} non-decreasing values (at probabilities {RATIO_PROBS})")
        for name in ("sx_collapse_ratio_quantiles", "sy_collapse_ratio_quantiles"):
            v = getattr(self, name)
            if len(v) != len(RATIO_PROBS) or any(b < a for a, b in zip(v, v[1:])):
                raise ValueError(f"{name}: expected {len(RATIO_PROBS)} non-decreasing values (at probabilities {RATIO_PROBS})")

    def resolved(self, source: str = "", size_method: str = "dark_pixels") -> "AnalyticSensorModel":
        """This model with its model file's values applied under the explicit ones (the
        shipped fit for ``size_method`` when ``model_file`` is unset)."""
        if self.model_file == "none":
            return self
        if self.model_file == "ideal":
            path = IDEAL_MODEL_FILE
        elif self.model_file:
            path = Path(self.model_file)
            if not path.is_absolute() and not path.exists() and source:
                # Relative to the scenario file that names it.
                near = Path(source).parent / path
                if near.exists():
                    path = near
        else:
            path = SHIPPED_MODEL_FILES.get(size_method, SHIPPED_MODEL_FILES["grown"])
        base = _read_model_file(path, source)
        defaults = AnalyticSensorModel()
        explicit = {f.name: getattr(self, f.name) for f in fields(self) if getattr(self, f.name) != getattr(defaults, f.name)}
        explicit.pop("model_file", None)
        out = replace(base, **explicit)
        try:
            out.validate()
        except ValueError as exc:
            raise ConfigError(str(path), "analytic_sensor", f"{exc} (after the scenario's keys were applied)") from None
        return out

    # ---- the model's functions (vectorised for the calibration; scalars for the sensor) ----
    def s50_px(self, contrast):
        """S50 at a contrast (interpolated in ln S50, constant beyond the end nodes)."""
        return np.exp(np.interp(contrast, self.det_contrast_nodes, np.log(self.det_s50_table_px)))

    def log_scale(self, contrast):
        """The logistic width in ln size at a contrast (det_log_scale_table interpolated, or
        det_log_scale)."""
        if not self.det_log_scale_table:
            return self.det_log_scale
        return np.interp(contrast, self.det_contrast_nodes, self.det_log_scale_table)

    def plateau(self, contrast):
        """The detection probability's plateau at a contrast (det_pmax_table interpolated, or
        p_max)."""
        if not self.det_pmax_table:
            return self.p_max
        return np.interp(contrast, self.det_contrast_nodes, self.det_pmax_table)

    def view_table(self, name: str, size_px, view_deg):
        """A size x view table (``name``) interpolated at sizes and absolute view elevations."""
        return interp_table(self.size_nodes_px, self.view_nodes_deg, getattr(self, name), size_px, view_deg)

    def contrast_term(self, name: str, contrast):
        """A size-error contrast term (``name``, one of CONTRAST_TERMS) at contrasts."""
        return np.interp(contrast, self.size_contrast_nodes, getattr(self, name))

    def collapse_probability(self, axis: str, size_px, view_deg, contrast):
        """Probability that the side ``axis`` ("sx", "sy") collapses: the size x view table's,
        its logit shifted by the contrast term."""
        p = np.clip(np.asarray(self.view_table(f"{axis}_collapse_table", size_px, view_deg), float), 1e-9, 1 - 1e-9)
        d = self.contrast_term(f"{axis}_collapse_contrast_logit", contrast)
        return 1.0 / (1.0 + (1.0 - p) / p * np.exp(-d))

    def core_error(self, axis: str, size_px, view_deg, contrast):
        """(bias, spread) of the uncollapsed relative error of ``axis`` at sizes, views and
        contrasts: ``b + s shift(c)`` and ``s scale(c)``."""
        b = np.asarray(self.view_table(f"{axis}_bias_table", size_px, view_deg), float)
        sg = np.asarray(self.view_table(f"{axis}_sigma_table", size_px, view_deg), float)
        return (b + sg * self.contrast_term(f"{axis}_core_contrast_shift", contrast),
                sg * self.contrast_term(f"{axis}_core_contrast_scale", contrast))

    def size_table(self, name: str, size_px):
        """A per-size table (``name``) interpolated in ln size."""
        return np.interp(np.log(np.maximum(size_px, 1e-9)), np.log(self.size_nodes_px), getattr(self, name))

    def ratio_quantile(self, axis: str, u):
        """Collapsed measured/true ratio at probability ``u`` (linear between the stored
        quantiles, flat beyond them)."""
        return np.interp(u, RATIO_PROBS, getattr(self, f"{axis}_collapse_ratio_quantiles"))

    def latent_params(self) -> tuple[tuple[float, float, float], ...]:
        """(fast tau, slow fraction, slow tau) of each latent draw, in :data:`DRAWS` order (the
        collapsed ratios share their collapse channel's)."""
        return tuple((getattr(self, f"{c}_tau_s"), getattr(self, f"{c}_slow_frac"), getattr(self, f"{c}_slow_tau_s"))
                     for c in (DRAW_CHANNEL[d] for d in DRAWS))

    def correlation(self, channel: str, dt_s):
        """The model's correlation of a channel's latent between frames ``dt_s`` apart:
        ``(1 - w) exp(-dt / tau) + w exp(-dt / tau_slow)``."""
        dt = np.asarray(dt_s, float)

        def ar(tau):
            return np.exp(-dt / tau) if tau > 0 else (dt <= 0).astype(float)

        w = getattr(self, f"{channel}_slow_frac")
        return (1 - w) * ar(getattr(self, f"{channel}_tau_s")) + w * ar(getattr(self, f"{channel}_slow_tau_s"))

    def clutter_rate(self, cloud_cover: float) -> float:
        """Mean false detections per camera frame under ``cloud_cover``: the fitted rate scaled
        as c (1 - c), the fraction of boundary between cloud and clear sky of a two-phase
        random field (an assumption; 0 without clouds or without a fit)."""
        ref = self.clutter_cloud_cover
        if self.clutter_per_frame <= 0.0 or ref <= 0.0 or ref >= 1.0 or cloud_cover <= 0.0:
            return 0.0
        return self.clutter_per_frame * cloud_cover * (1.0 - cloud_cover) / (ref * (1.0 - ref))


#: Models read from files, by (path, modification time, size): an encounter's sensor reads
#: its model file once per process, not once per encounter (parsing the TOML and checking
#: every field cost ~10 % of an analytic encounter). The model is frozen, so sharing it is safe.
_MODEL_FILE_CACHE: dict[tuple[str, int, int], "AnalyticSensorModel"] = {}


def _read_model_file(path: Path, source: str) -> "AnalyticSensorModel":
    """The model of a file written by ``encsim calibrate`` (its ``[analytic_sensor]`` table)."""
    try:
        st = path.stat()
        key = (str(path.resolve()), st.st_mtime_ns, st.st_size)
    except OSError as exc:
        raise ConfigError(source, "analytic_sensor.model_file", f"cannot read {path}: {exc}") from None
    base = _MODEL_FILE_CACHE.get(key)
    if base is not None:
        return base
    try:
        text = path.read_bytes()
        data = json.loads(text) if path.suffix == ".json" else tomllib.loads(text.decode())
    except (OSError, ValueError) as exc:
        raise ConfigError(source, "analytic_sensor.model_file", f"cannot read {path}: {exc}") from None
    data = data.get("analytic_sensor", data)
    names = {f.name for f in fields(AnalyticSensorModel)}
    data = {k: v for k, v in data.items() if k in names and k != "model_file"}
    base = build(AnalyticSensorModel, data, source=str(path), section="analytic_sensor")
    if len(_MODEL_FILE_CACHE) > 32:
        _MODEL_FILE_CACHE.clear()
    _MODEL_FILE_CACHE[key] = base
    return base


def interp_table(size_nodes, view_nodes, table, size_px, view_deg):
    """Bilinear interpolation of a flattened size x view table, in (ln size, |view|), constant
    beyond the end nodes. Arrays or floats."""
    ls = np.log(np.maximum(np.asarray(size_px, float), 1e-9))
    v = np.abs(np.asarray(view_deg, float))
    t = np.asarray(table, float).reshape(len(size_nodes), len(view_nodes))
    lsn = np.log(np.asarray(size_nodes, float))
    rows = np.stack([np.interp(v, view_nodes, t[i]) for i in range(len(size_nodes))], axis=-1)  # (..., n_size)
    if rows.ndim == 1:
        return float(np.interp(ls, lsn, rows))
    i = np.clip(np.searchsorted(lsn, ls) - 1, 0, max(len(lsn) - 2, 0))
    if len(lsn) == 1:
        return rows[..., 0]
    w = np.clip((ls - lsn[i]) / (lsn[i + 1] - lsn[i]), 0.0, 1.0)
    take = np.take_along_axis
    return (1 - w) * take(rows, i[..., None], -1)[..., 0] + w * take(rows, (i + 1)[..., None], -1)[..., 0]


def detection_probability(size_px, contrast, model: AnalyticSensorModel):
    """Probability that the intruder (larger true side ``size_px``, Weber ``contrast``) is detected."""
    z = (np.log(np.maximum(np.asarray(size_px, float), 1e-9)) - np.log(model.s50_px(contrast))) / model.log_scale(contrast)
    if model.det_link == "probit":
        from scipy.special import ndtr

        curve = ndtr(z)
    else:
        curve = 1.0 / (1.0 + np.exp(-z))
    return np.minimum(model.plateau(contrast) * curve * model.size_table("det_size_factor_table", size_px), 1.0)


class _Scalar:
    """The model's tables prepared for fast scalar look-ups in the per-frame loop."""

    def __init__(self, m: AnalyticSensorModel):
        self.m = m
        self.lsn = [math.log(s) for s in m.size_nodes_px]
        self.vn = list(m.view_nodes_deg)
        self.cn = list(m.det_contrast_nodes)
        self.ls50 = [math.log(s) for s in m.det_s50_table_px]
        nv = len(self.vn)
        self.t2 = {name: [list(getattr(m, name)[i * nv:(i + 1) * nv]) for i in range(len(self.lsn))]
                   for name in ("sx_collapse_table", "sy_collapse_table", "sx_bias_table", "sy_bias_table", "sx_sigma_table", "sy_sigma_table")}
        self.t1 = {name: list(getattr(m, name)) for name in ("det_size_factor_table", "cx_bias_table_px", "cy_bias_table_px", "cx_sigma_table_px", "cy_sigma_table_px")}
        self.rq = {"sx": list(m.sx_collapse_ratio_quantiles), "sy": list(m.sy_collapse_ratio_quantiles)}
        self.wn = list(m.det_log_scale_table)
        self.pn = list(m.det_pmax_table)
        self.probit = m.det_link == "probit"
        self.scn = list(m.size_contrast_nodes)
        self.tc = {name: list(getattr(m, name)) for name in CONTRAST_TERMS}
        # No contrast terms (a model fitted before them): skip them per frame.
        self.has_contrast_terms = any(v != 0.0 for n in CONTRAST_TERMS if not n.endswith("scale") for v in self.tc[n]) or any(
            v != 1.0 for n in CONTRAST_TERMS if n.endswith("scale") for v in self.tc[n])

    @staticmethod
    def _w(nodes, x):
        """(index, weight) of linear interpolation on ``nodes``, constant beyond the ends."""
        n = len(nodes)
        if n == 1 or x <= nodes[0]:
            return 0, 0.0
        if x >= nodes[-1]:
            return n - 2, 1.0
        i = bisect.bisect_right(nodes, x) - 1
        return i, (x - nodes[i]) / (nodes[i + 1] - nodes[i])

    def weights(self, size_px: float, view_deg: float):
        return self._w(self.lsn, math.log(max(size_px, 1e-9))), self._w(self.vn, abs(view_deg))

    def two(self, name, ws):
        (i, a), (j, b) = ws
        t = self.t2[name]
        nv = len(self.vn)
        j1 = min(j + 1, nv - 1)
        r0 = t[i][j] * (1 - b) + t[i][j1] * b
        if len(self.lsn) == 1:
            return r0
        r1 = t[i + 1][j] * (1 - b) + t[i + 1][j1] * b
        return r0 * (1 - a) + r1 * a

    def one(self, name, ws):
        i, a = ws[0]
        t = self.t1[name]
        return t[i] if len(t) == 1 else t[i] * (1 - a) + t[i + 1] * a

    def contrast(self, name, wc):
        i, a = wc
        t = self.tc[name]
        return t[i] if len(t) == 1 else t[i] * (1 - a) + t[i + 1] * a

    @staticmethod
    def shifted(p: float, d: float) -> float:
        """A probability with its logit shifted by ``d``."""
        if d == 0.0 or p <= 0.0 or p >= 1.0:
            return p
        return 1.0 / (1.0 + (1.0 - p) / p * math.exp(-d))

    def plateau(self, c: float) -> float:
        if not self.pn:
            return self.m.p_max
        i, a = self._w(self.cn, c)
        return self.pn[i] if len(self.pn) == 1 else self.pn[i] * (1 - a) + self.pn[i + 1] * a

    def log_scale(self, c: float) -> float:
        if not self.wn:
            return self.m.det_log_scale
        i, a = self._w(self.cn, c)
        return self.wn[i] if len(self.wn) == 1 else self.wn[i] * (1 - a) + self.wn[i + 1] * a

    def s50(self, c: float) -> float:
        i, a = self._w(self.cn, c)
        return math.exp(self.ls50[i] if len(self.ls50) == 1 else self.ls50[i] * (1 - a) + self.ls50[i + 1] * a)

    def ratio(self, axis: str, u: float) -> float:
        i, a = self._w(list(RATIO_PROBS), u)
        q = self.rq[axis]
        return q[i] * (1 - a) + q[i + 1] * a


class AnalyticSensor:
    """Per-frame detections from the exact projection and the fitted error model."""

    kind = "analytic"

    def __init__(self, rig, intruder_vertices_body_m: np.ndarray, model: AnalyticSensorModel, cameras=None, appearance=None):
        self.rig = rig
        self.vertices = np.asarray(intruder_vertices_body_m, float)
        model.validate()
        self.model = model
        self.cameras = tuple(n for n in rig.cameras if cameras is None or n in cameras)
        # The rig's camera configs, looked up once (CameraRig.cameras builds its key and a new
        # dict on every call, and observe asks per camera per frame).
        self._camera_cfg = {n: c for n, c in rig.cameras.items() if n in self.cameras}
        # What observe calls, imported once here instead of on every frame.
        from detector.base import Detection, FrameDetections

        from sim.core.camera import distance_above_visible_horizon_px, silhouette_box

        self._observe_imports = (Detection, FrameDetections, distance_above_visible_horizon_px, silhouette_box)
        #: sim.sensors.appearance.IntruderAppearance for the contrast and view angle when the
        #: perception stage's truth does not carry them.
        self.appearance = appearance
        self._s = _Scalar(model)
        # Per draw: (fast tau, fast weight, slow tau, slow weight).
        self._lat = [(tf, math.sqrt(1.0 - w), ts, math.sqrt(w)) for tf, w, ts in model.latent_params()]
        self._latent: dict[str, list[float]] = {}
        self._coef: dict[float, list[tuple[float, float]]] = {}
        self._last_t: dict[str, float] = {}
        cover = float(getattr(getattr(appearance, "scene", None), "cloud_cover", 0.0) or 0.0)
        self._clutter_rate = model.clutter_rate(cover)
        self._clutter: dict[str, list] = {}  # camera -> [[direction NED, sx, sy, fast z, slow z]]
        self._clutter_rng: np.random.Generator | None = None

    def _clutter_detections(self, name: str, cam, t_s: float, own, rng, dt: float | None) -> list:
        """False detections of the world-fixed clutter objects of one camera (see the model's
        clutter_* fields): drawn once per camera at its first frame (a Poisson number of
        objects, azimuth uniform across the camera's view, elevation and size from the fitted
        quantiles), then each detected per frame while its AR(1) latent lies below the
        threshold of ``clutter_detect_prob``."""
        from detector.base import Detection

        from sim.core.camera import project_ned

        m = self.model
        if self._clutter_rng is None:
            # A stream of its own, split off once: the target's draws do not shift with clutter.
            self._clutter_rng = np.random.default_rng(int(rng.integers(2**63)))
        crng = self._clutter_rng
        objs = self._clutter.get(name)
        if objs is None:
            n = int(crng.poisson(self._clutter_rate / m.clutter_detect_prob))
            half = math.atan(0.5 * cam.width_px / cam.focal_px)
            heading = float(own.euler_rad[2]) + math.radians(cam.yaw_deg)
            objs = []
            for _ in range(n):
                az = heading + crng.uniform(-half, half)
                el = math.radians(float(np.interp(crng.random(), RATIO_PROBS, m.clutter_elev_quantiles_deg)))
                d = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), -math.sin(el)])
                size = float(np.interp(crng.random(), RATIO_PROBS, m.clutter_size_quantiles_px))
                sx = size / math.sqrt(m.clutter_aspect)
                objs.append([d, sx, sx * m.clutter_aspect, float(crng.standard_normal()), float(crng.standard_normal())])
            self._clutter[name] = objs
        if not objs:
            return []
        thr = m.clutter_detect_prob
        a, b = math.sqrt(1.0 - m.clutter_slow_frac), math.sqrt(m.clutter_slow_frac)
        out = []
        for o in objs:
            if dt is not None:
                for k, tau in ((3, m.clutter_tau_s), (4, m.clutter_slow_tau_s)):
                    rho = math.exp(-dt / tau) if tau > 0 else 0.0
                    o[k] = rho * o[k] + math.sqrt(max(1.0 - rho * rho, 0.0)) * float(crng.standard_normal())
            if norm_cdf(a * o[3] + b * o[4]) >= thr:
                continue
            xy = project_ned((np.asarray(own.pos_ned_m, float) + 1.0e4 * o[0])[None, :], own, cam)
            if not np.all(np.isfinite(xy)):
                continue
            x, y = float(xy[0, 0]), float(xy[0, 1])
            if not cam.contains(x, y):
                continue
            out.append(Detection(t_s=t_s, camera=name, x_px=x, y_px=y, sx_px=o[1], sy_px=o[2], area_px=int(round(o[1] * o[2] * 0.5)),
                                 contrast=0.0, neighbourhood_var=0.0, centroid_x_px=x, centroid_y_px=y))
        return out

    def _step_latents(self, name: str, t_s: float, eps) -> list[float]:
        """Advance the camera's AR(1) latents (a fast and a slow one per draw) to ``t_s`` with
        the innovations ``eps`` and return each draw's mixed standard normal."""
        z = self._latent.get(name)
        last = self._last_t.get(name)
        n = len(self._lat)
        if z is None or last is None:
            z = [float(e) for e in eps]
        else:
            dt = max(t_s - last, 0.0)
            coef = self._coef.get(dt)
            if coef is None:
                # (rho, sqrt(1 - rho^2)) of every fast and slow process for this step: the
                # frame steps repeat (one camera period, jitter of a tick or two), so each is
                # computed once per sensor.
                rhos = [math.exp(-dt / tau) if tau > 0 else 0.0 for tau in [tf for tf, _, _, _ in self._lat] + [ts for _, _, ts, _ in self._lat]]
                coef = [(r, math.sqrt(max(1.0 - r * r, 0.0))) for r in rhos]
                if len(self._coef) > 256:
                    self._coef.clear()
                self._coef[dt] = coef
            z = [r * zk + q * ek for (r, q), zk, ek in zip(coef, z, eps.tolist())]
        self._latent[name] = z
        self._last_t[name] = t_s
        return [a * zf + b * zs for (_, a, _, b), zf, zs in zip(self._lat, z, z[n:])]

    def observe(self, t_s: float, own, intruder, rng: np.random.Generator, truth=None) -> SensorFrame:
        """The detections of one capture instant (the :class:`sim.sensors.base.Sensor`
        contract). ``truth`` (:class:`sim.sensors.base.TruthView`: per camera the true box, its
        centre's distance above the visible horizon, the contrast and view elevation) is used
        when given, else computed; with ``own`` None (a box given without states) the sky-only
        rule is not applied and the contrast and view angle come from the model (``contrast``)
        or the truth."""
        import time

        Detection, FrameDetections, distance_above_visible_horizon_px, silhouette_box = self._observe_imports
        t0 = time.perf_counter()
        boxes = truth.boxes if truth is not None else None
        above_horizon_px = truth.above_horizon_px if truth is not None else None
        m, s = self.model, self._s
        contrast = view = None
        if truth is not None:
            contrast, view = truth.contrast, truth.view_elev_deg
        out = {}
        for name in self.cameras:
            cam = self._camera_cfg[name]
            box = boxes[name] if boxes is not None else silhouette_box(own, intruder, self.vertices, cam)
            # Draw every random number every frame so streams do not shift with visibility.
            last = self._last_t.get(name)
            z = self._step_latents(name, float(t_s), rng.standard_normal(2 * len(DRAWS)))
            zx, zy, zcx, zcy = z[5], z[6], z[7], z[8]
            dets = []
            if self._clutter_rate > 0.0 and own is not None:
                dets += self._clutter_detections(name, cam, float(t_s), own, rng, None if last is None else max(float(t_s) - last, 0.0))
            visible = box.in_front and box.in_image
            if visible and m.sky_only and own is not None:
                # The detector masks the ground up to the visible (dipped) horizon plus a margin.
                above = above_horizon_px[name] if above_horizon_px is not None and name in above_horizon_px else distance_above_visible_horizon_px(own, cam, box.x_px, box.y_px)
                visible = above >= m.horizon_margin_px
            if visible:
                if contrast is None and own is not None and self.appearance is not None:
                    contrast, view = self.appearance.covariates(own.pos_ned_m, intruder.pos_ned_m, intruder.euler_rad)
                c = m.contrast if m.contrast is not None else (contrast if contrast is not None else m.det_contrast_nodes[0])
                vw = view if view is not None else 0.0
                tsx, tsy = float(box.sx_px), float(box.sy_px)
                size = max(tsx, tsy)
                ws = s.weights(size, vw)
                zd = (math.log(max(size, 1e-9)) - math.log(s.s50(c))) / s.log_scale(c)
                p = s.plateau(c) * (norm_cdf(zd) if s.probit else 1.0 / (1.0 + math.exp(-zd)))
                if norm_cdf(z[0]) < min(p * s.one("det_size_factor_table", ws), 1.0):
                    pcx, pcy = s.two("sx_collapse_table", ws), s.two("sy_collapse_table", ws)
                    if s.has_contrast_terms:
                        wc = s._w(s.scn, c)
                        pcx = s.shifted(pcx, s.contrast("sx_collapse_contrast_logit", wc))
                        pcy = s.shifted(pcy, s.contrast("sy_collapse_contrast_logit", wc))
                        zx = s.contrast("sx_core_contrast_shift", wc) + s.contrast("sx_core_contrast_scale", wc) * zx
                        zy = s.contrast("sy_core_contrast_shift", wc) + s.contrast("sy_core_contrast_scale", wc) * zy
                    if norm_cdf(z[1]) < pcx:
                        sx = tsx * s.ratio("sx", norm_cdf(z[3]))
                        collapsed_x = True
                    else:
                        sx = tsx * (1.0 + s.two("sx_bias_table", ws) + s.two("sx_sigma_table", ws) * zx)
                        collapsed_x = False
                    if norm_cdf(z[2]) < pcy:
                        sy = tsy * s.ratio("sy", norm_cdf(z[4]))
                    else:
                        sy = tsy * (1.0 + s.two("sy_bias_table", ws) + s.two("sy_sigma_table", ws) * zy)
                    sx, sy = max(sx, m.min_size_px), max(sy, m.min_size_px)
                    x = box.x_px + s.one("cx_bias_table_px", ws) + s.one("cx_sigma_table_px", ws) * zcx
                    y = box.y_px + s.one("cy_bias_table_px", ws) + s.one("cy_sigma_table_px", ws) * zcy
                    if collapsed_x:
                        x += m.collapse_shift * 0.5 * max(tsx - sx, 0.0) * zcx
                    dets.append(
                        Detection.make(
                            t_s=t_s,
                            camera=name,
                            x_px=float(x),
                            y_px=float(y),
                            sx_px=float(sx),
                            sy_px=float(sy),
                            area_px=int(round(sx * sy * 0.35)),
                            contrast=float(c),
                            neighbourhood_var=0.0,
                            centroid_x_px=float(x),
                            centroid_y_px=float(y),
                        )
                    )
            out[name] = FrameDetections.make(t_s=t_s, camera=name, detections=tuple(dets), rejected=(), horizon=None)
        return SensorFrame.make(t_s=float(t_s), detections=out, images=None, timing_s={"detect": time.perf_counter() - t0})
