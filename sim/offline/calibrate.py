"""``encsim calibrate``: fit the analytic sensor's error model to rendered runs.

The closed loop logs, per camera frame, the true silhouette box (``true_*``, with the
intruder's clear-sky contrast and the view elevation onto its wing plane) and the camera's
detection nearest to it (``det_*``, tracked or not; sim/perception.py). From the rendered
frames whose true box lies inside the image this module fits every table of
:class:`sim.sensors.analytic.AnalyticSensorModel` (its docstring gives the model):

- **the horizon rule**: the distance above the visible horizon below which the detector
  misses even well-resolved targets; frames below it are left out of the detection fit;
- **detection**: maximum likelihood of ``g(S) p_max(c) Phi((ln S - ln S50(c)) / w(c))`` (the
  probit link, ``DET_LINK``) with ``ln S50``, the width and the plateau piecewise linear in the
  contrast on ``DET_CONTRAST_NODES`` nodes evenly spaced between the frames' 5 % and 95 %
  contrast quantiles (a weak penalty on the change of slope keeps nodes the data hardly
  constrains smooth), alternated twice with the factor ``g`` per size node (detected over
  predicted frames of the node, shrunk towards 1 by ten predicted frames);
- **sizes**, per axis and per (size node, view node) cell (each frame in its nearest cell):
  the collapse probability (measured under ``COLLAPSE_RATIO`` of truth) as an additive logit
  model in size, view and contrast (the contrast term linear between nodes at the detected
  frames' contrast quantiles; fitted by maximum likelihood over all frames), and the median
  and robust spread (1.4826 MAD) of the relative error of the other frames, each shrunk
  towards its size row's pooled value with the weight of ``CELL_PRIOR`` frames; a cell with
  fewer than ``MIN_CELL`` frames takes its size row's pooled values (or all frames'); with
  a shift and scale of the standardised error per contrast node, by backfitting against the
  tables; the collapsed ratio's quantiles pooled over all cells;
- **centroid**: per size node the median and robust spread of detected minus true centre of
  the uncollapsed frames; on collapsed frames the spread of the x shift in units of the lost
  half width;
- **frame-to-frame correlation**, per channel: pairs of frames of one run and camera at most
  ``LAGS`` camera periods apart; for the Gaussian channels the normal scores under
  the fitted marginals, for the binary channels (detection, collapse) the bivariate-normal
  (Gaussian copula) likelihood of the pair's outcomes with the fitted probabilities; the AR(1)
  time constant tau maximises the pairs' composite likelihood with correlation exp(-dt / tau)
  (binary channels), or the fast and slow AR(1) mixture's correlations match the scores'
  correlations at the lags LAGS in least squares (Gaussian channels); frames enter at their
  own step dt.

It writes the fitted model as TOML (an ``[analytic_sensor]`` table a scenario loads with
``model_file``) and prints the residuals: per size bin the rendered against the model's
detection rate, collapse fractions and relative size bias and spread; the detection rate and
the size errors per contrast bin; per channel the fitted tau and the lag-1..3 correlation, model against rendered.
docs/analytic_sensor.md describes the procedure, the shipped fit and its limits.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from sim.records import ResultsInputError as TuneInputError, column_as_numpy
from sim.sensors.analytic import CHANNELS, COLLAPSE_RATIO, RATIO_PROBS, AnalyticSensorModel, detection_probability

__all__ = ["CalibrationError", "CalibrationData", "CalibrationResult", "load_calibration_data", "fit_model", "fit_clutter",
           "residual_table", "format_residuals", "write_model", "model_toml", "add_calibrate_arguments", "run_calibrate",
           "bivariate_normal_cdf", "additive_collapse", "fit_detection_curve", "hat_weights", "SIZE_NODES_PX", "VIEW_NODES_DEG"]

#: Columns of frames.parquet the fit needs.
REQUIRED = ("true_visible", "true_x_px", "true_y_px", "true_sx_px", "true_sy_px",
            "det_x_px", "det_y_px", "det_sx_px", "det_sy_px")
#: Columns read when present.
OPTIONAL = ("true_above_horizon_px", "true_contrast", "true_view_elev_deg", "t_s", "run_id")
#: Size nodes (true larger side, px) and view-elevation nodes (|deg|) of the fitted tables.
SIZE_NODES_PX = (2.0, 3.0, 4.5, 6.5, 9.0, 13.0, 19.0, 28.0, 40.0)
VIEW_NODES_DEG = (2.0, 6.0, 12.0, 24.0)
#: Size bins (true larger side, px) of the residual table.
SIZE_BINS_PX = (0.0, 2.5, 3.5, 5.0, 7.0, 10.0, 15.0, 22.0, 32.0, math.inf)
#: Fewest frames of a table cell fitted on its own, and the weight (frames) of its size row's
#: pooled values in the cell's estimate.
MIN_CELL = 12
CELL_PRIOR = 8.0
#: Lags (camera periods) of the frame pairs of the correlation fit and of its residuals.
LAGS = (1, 2, 3, 5, 8, 12)
MAX_LAG_FRAMES = max(LAGS)
#: Candidate AR(1) time constants (s); slow components, and slow-variance fractions.
TAU_GRID_S = np.concatenate([[0.0], np.geomspace(0.02, 20.0, 90)])
SLOW_TAU_GRID_S = np.geomspace(0.3, 30.0, 40)
SLOW_FRAC_GRID = np.linspace(0.0, 1.0, 41)


#: The detection curve's link: the normal distribution function (its tails are thinner than
#: the logistic's; on the shipped calibration campaign 11 log-likelihood units better with the
#: same parameters, and it keeps faint targets far below their S50 undetected, as the
#: rendered detector leaves them: 0 of 730 frames of 3.5-5 px at contrasts above -0.35).
DET_LINK = "probit"
#: Contrast nodes of the detection curve (S50, width and plateau on each).
DET_CONTRAST_NODES = 7


class CalibrationError(ValueError):
    """Bad calibration input: the message names the file and what is wrong."""


@dataclass(frozen=True)
class CalibrationData:
    """Frames of rendered runs with the intruder wholly inside the image (pixels), in log
    order; ``group`` numbers each (input, run, camera), ``t_s`` the frame time."""

    sources: tuple[str, ...]
    true_x: np.ndarray
    true_y: np.ndarray
    true_sx: np.ndarray
    true_sy: np.ndarray
    det_x: np.ndarray  # NaN where the camera had no detection
    det_y: np.ndarray
    det_sx: np.ndarray
    det_sy: np.ndarray
    n_frames_read: int
    above_horizon: np.ndarray | None = None
    contrast: np.ndarray | None = None
    view_deg: np.ndarray | None = None
    group: np.ndarray | None = None
    t_s: np.ndarray | None = None

    @property
    def n(self) -> int:
        return int(self.true_x.size)


@dataclass(frozen=True)
class CalibrationResult:
    model: AnalyticSensorModel
    n_frames: int
    n_detected: int
    gate_px: float
    residuals: dict[str, Any]
    overall: dict[str, Any]


def _read_frames(folder: Path):
    import pyarrow.parquet as pq

    path = folder / "frames.parquet" if folder.is_dir() else folder
    if not path.exists():
        raise CalibrationError(f"{path}: not found (give a run or campaign folder written by `encsim run`/`encsim campaign` with the rendered sensor)")
    try:
        table = pq.read_table(path)
    except Exception as exc:  # pyarrow raises several types for a corrupt file
        raise CalibrationError(f"{path}: not a readable Parquet file ({exc})") from None
    missing = [c for c in REQUIRED if c not in table.column_names]
    if missing:
        raise CalibrationError(f"{path}: missing column(s) {', '.join(missing)} (written by encsim runs since the calibration columns were added; rerun the runs)")
    sensor = _sensor_of(path.parent)
    if "sensor" in table.column_names:
        import pyarrow.compute as pc

        table = table.filter(pc.equal(table.column("sensor"), "rendered"))
        if table.num_rows == 0:
            raise CalibrationError(f"{path}: no frames of the rendered sensor (column 'sensor')")
    elif sensor is not None and sensor != "rendered":
        raise CalibrationError(f"{path}: these are {sensor!r}-sensor frames; calibration needs rendered runs (sensor = \"rendered\")")
    return path, table


def _sensor_of(folder: Path) -> str | None:
    """The sensor of a run folder (summary.json) or single-sensor campaign (manifest.json)."""
    for name in ("summary.json", "manifest.json"):
        p = folder / name
        if p.is_file():
            try:
                s = json.loads(p.read_text()).get("sensor")
            except (OSError, ValueError):
                return None
            return s if isinstance(s, str) else None
    return None


def load_calibration_data(folders: Sequence[str | Path], width_px: int = 1280, height_px: int = 960, margin_px: float = 2.0) -> CalibrationData:
    """Frames of rendered runs whose true box lies wholly inside the image (``margin_px``
    from the edges), in front of the camera. Raises CalibrationError on bad input."""
    import pyarrow as pa

    if not folders:
        raise CalibrationError("no input folders given")
    cols: dict[str, list[np.ndarray]] = {c: [] for c in REQUIRED + OPTIONAL + ("group",)}
    have = {c: True for c in OPTIONAL}
    sources = []
    n_read = 0
    n_groups = 0
    for f in folders:
        path, table = _read_frames(Path(f))
        sources.append(str(path))
        n_read += table.num_rows
        for c in OPTIONAL:
            have[c] &= c in table.column_names
        for c in REQUIRED + OPTIONAL:
            if c not in table.column_names:
                cols[c].append(np.full(table.num_rows, np.nan))
                continue
            try:
                if c == "true_visible":
                    cols[c].append(table.column(c).fill_null(False).to_numpy(zero_copy_only=False).astype(bool))
                elif c == "run_id":
                    cols[c].append(column_as_numpy(table, c, path, "int").astype(float))
                else:
                    cols[c].append(column_as_numpy(table, c, path, "float"))
            except (TuneInputError, pa.ArrowException) as exc:
                raise CalibrationError(str(exc) if isinstance(exc, TuneInputError) else f"{path}: column {c}: {exc}") from None
        # One group per (run, camera) of this input: the frames of one camera's stream.
        run = cols["run_id"][-1] if "run_id" in table.column_names else np.zeros(table.num_rows)
        cam = np.asarray(table.column("camera").to_pylist(), dtype=object) if "camera" in table.column_names else np.full(table.num_rows, "", dtype=object)
        keys = {}
        g = np.empty(table.num_rows, dtype=np.int64)
        for i, k in enumerate(zip(run.tolist(), cam.tolist())):
            g[i] = keys.setdefault(k, n_groups + len(keys))
        n_groups += len(keys)
        cols["group"].append(g)
    data = {c: np.concatenate(v) for c, v in cols.items()}
    vis = data["true_visible"]
    tx, ty, tsx, tsy = data["true_x_px"], data["true_y_px"], data["true_sx_px"], data["true_sy_px"]
    finite = np.isfinite(tx) & np.isfinite(ty) & np.isfinite(tsx) & np.isfinite(tsy) & (tsx > 0) & (tsy > 0)
    inside = finite & (np.abs(tx) + tsx / 2 < width_px / 2 - margin_px) & (np.abs(ty) + tsy / 2 < height_px / 2 - margin_px)
    keep = vis & inside
    if not keep.any():
        raise CalibrationError(f"{', '.join(sources)}: no frame with the intruder wholly inside the image")

    def opt(c):
        return data[c][keep] if have[c] else None

    return CalibrationData(
        sources=tuple(sources),
        true_x=tx[keep], true_y=ty[keep], true_sx=tsx[keep], true_sy=tsy[keep],
        det_x=data["det_x_px"][keep], det_y=data["det_y_px"][keep], det_sx=data["det_sx_px"][keep],
        det_sy=data["det_sy_px"][keep], n_frames_read=n_read,
        above_horizon=opt("true_above_horizon_px"), contrast=opt("true_contrast"), view_deg=opt("true_view_elev_deg"),
        group=data["group"][keep], t_s=opt("t_s"),
    )


# ----------------------------------------------------------------------------- statistics
_GL_X, _GL_W = np.polynomial.legendre.leggauss(24)


def bivariate_normal_cdf(h, k, rho):
    """P(X < h, Y < k) of a standard bivariate normal with correlation ``rho`` (arrays,
    ``0 <= rho < 1``): Phi(h) Phi(k) + the integral over r in [0, rho] of the bivariate
    density (Plackett's identity), by 24-point Gauss-Legendre quadrature."""
    from scipy.special import ndtr

    h, k, rho = np.broadcast_arrays(np.asarray(h, float), np.asarray(k, float), np.asarray(rho, float))
    r = 0.5 * rho[..., None] * (_GL_X + 1.0)
    one = 1.0 - r * r
    dens = np.exp(-(h[..., None] ** 2 - 2.0 * r * h[..., None] * k[..., None] + k[..., None] ** 2) / (2.0 * one)) / (2.0 * math.pi * np.sqrt(one))
    return ndtr(h) * ndtr(k) + 0.5 * rho * (dens * _GL_W).sum(-1)


def _pairs(data: CalibrationData, ok: np.ndarray, dt0: float, lags=None):
    """Index pairs (i, j) of frames of one group, both ``ok``, j a whole number k of camera
    periods after i (k in ``lags``, default LAGS; within half a period), and
    their time steps."""
    if data.group is None or data.t_s is None or not np.isfinite(data.t_s).any() or not math.isfinite(dt0):
        return np.zeros(0, int), np.zeros(0, int), np.zeros(0)
    idx = np.flatnonzero(ok & np.isfinite(data.t_s))
    order = idx[np.lexsort((data.t_s[idx], data.group[idx]))]
    g, t = data.group[order], data.t_s[order]
    # A key that orders by group, then time: groups lie far apart on it.
    span = float(np.nanmax(data.t_s) - np.nanmin(data.t_s)) + 10.0 * dt0 * (MAX_LAG_FRAMES + 1)
    key = g * span + (t - np.nanmin(data.t_s))
    out_i, out_j = [], []
    for k in (lags or LAGS):
        target = key + k * dt0
        pos = np.clip(np.searchsorted(key, target - 0.5 * dt0), 0, max(key.size - 1, 0))
        good = (np.abs(key[pos] - target) < 0.5 * dt0) & (g[pos] == g)
        out_i.append(order[good])
        out_j.append(order[pos[good]])
    i, j = np.concatenate(out_i), np.concatenate(out_j)
    return i, j, data.t_s[j] - data.t_s[i]


def _frame_period(data: CalibrationData) -> float:
    """The camera period (s): the commonest positive step between a group's frames."""
    if data.group is None or data.t_s is None:
        return float("nan")
    order = np.lexsort((data.t_s, data.group))
    g, t = data.group[order], data.t_s[order]
    d = np.diff(t)[(np.diff(g) == 0)]
    d = d[d > 1e-6]
    return float(np.median(d)) if d.size else float("nan")


def _normal_scores(v: np.ndarray) -> np.ndarray:
    """Rank-based (van der Waerden) normal scores: the Gaussian copula's latent values."""
    from scipy.special import ndtri
    from scipy.stats import rankdata

    out = np.full(v.shape, np.nan)
    fin = np.isfinite(v)
    if fin.sum():
        out[fin] = ndtri(rankdata(v[fin]) / (fin.sum() + 1.0))
    return out


def _lag_correlations(z1, z2, dt, dt0):
    """(lags, Pearson correlations, pair counts) of latent scores at each lag of LAGS with at
    least 10 pairs."""
    ks, rs, ns = [], [], []
    for k in LAGS:
        m = np.abs(dt - k * dt0) < 0.5 * dt0
        fin = m & np.isfinite(z1) & np.isfinite(z2)
        if fin.sum() >= 10:
            ks.append(k)
            rs.append(float(np.corrcoef(z1[fin], z2[fin])[0, 1]))
            ns.append(int(fin.sum()))
    return np.asarray(ks, float), np.asarray(rs), np.asarray(ns, float)


def _fit_mixture(ks, rs, ns, dt0, transform=None) -> tuple[float, float, float]:
    """(fast tau, slow variance fraction, slow tau) of a latent that mixes two AR(1)
    processes, whose correlation at lag k frames is (1 - w) exp(-k dt0 / tau_f) + w exp(-k dt0
    / tau_s): the grid point whose predicted statistics (``transform[i](rho)`` for lag ks[i],
    default the correlation itself) match the observed ones ``rs`` in least squares weighted
    by the pair counts ``ns``."""
    if len(ks) == 0:
        return 0.0, 0.0, 0.0
    lag_t = np.asarray(ks, float) * dt0
    fast = np.stack([np.exp(-lag_t / t) if t > 0 else np.zeros_like(lag_t) for t in TAU_GRID_S])  # (n_tau, n_lag)
    slow = np.stack([np.exp(-lag_t / t) for t in SLOW_TAU_GRID_S])
    w = SLOW_FRAC_GRID[:, None, None, None]
    rho = (1 - w) * fast[None, :, None, :] + w * slow[None, None, :, :]  # (w, fast, slow, lag)
    if transform is not None:
        rho = np.stack([transform[i](rho[..., i]) for i in range(len(ks))], axis=-1)
    err = np.sum(np.asarray(ns, float) * (np.asarray(rs) - rho) ** 2, axis=-1)
    # Among equally good points (an AR(1) is both w = 0 and w = 1), the simplest: fewest slow.
    a, b, c = np.unravel_index(int(np.argmin(err + 1e-9 * SLOW_FRAC_GRID[:, None, None])), err.shape)
    wf = float(SLOW_FRAC_GRID[a])
    return (float(TAU_GRID_S[b]) if wf < 1 else 0.0), wf, (float(SLOW_TAU_GRID_S[c]) if wf > 0 else 0.0)


def _fit_tau_gauss(z1, z2, dt, dt0) -> tuple[float, float, float]:
    """The fast/slow AR(1) mixture of a Gaussian channel's latent from the Pearson
    correlations of its scores (from ranks, so heavy tails do not bias them) at the lags LAGS."""
    ks, rs, ns = _lag_correlations(z1, z2, dt, dt0)
    return _fit_mixture(ks, rs, ns, dt0)


#: Latent correlations at which a binary channel's pooled indicator correlation is tabulated.
RHO_GRID = np.linspace(0.0, 0.99, 45)


def _fit_tau_binary(a1, a2, p1, p2, dt, dt0) -> tuple[float, float, float]:
    """The fast/slow AR(1) mixture of a binary channel's latent (the event ``a`` is its lower
    tail of probability p): the pooled indicator correlations the Gaussian copula predicts at
    each lag (tabulated against the latent correlation) against the observed ones."""
    ks, rs, ns, tr = [], [], [], []
    for k in LAGS:
        m = np.abs(dt - k * dt0) < 0.5 * dt0
        if m.sum() < 10:
            continue
        obs, _ = _binary_lag_corr(a1[m], a2[m], p1[m], p2[m], 0.0)
        if obs is None:
            continue
        table = np.asarray([_binary_lag_corr(a1[m], a2[m], p1[m], p2[m], r)[1] or 0.0 for r in RHO_GRID])
        ks.append(k)
        rs.append(obs)
        ns.append(int(m.sum()))
        tr.append(lambda rho, table=table: np.interp(rho, RHO_GRID, table))
    return _fit_mixture(ks, rs, ns, dt0, tr)


def _binary_lag_corr(a1, a2, p1, p2, rho):
    """(observed, model) pooled correlation of the indicator pairs: Pearson's r of (a1, a2),
    and the same statistic's expectation under the model (E[a1 a2] from the copula, the
    means and variances of the pooled Bernoulli mixtures)."""
    from scipy.special import ndtri

    if a1.size < 5:
        return None, None
    x, y = a1.astype(float), a2.astype(float)
    sx, sy = x.std(), y.std()
    obs = float(np.mean((x - x.mean()) * (y - y.mean())) / (sx * sy)) if sx > 0 and sy > 0 else None
    q1, q2 = np.clip(p1, 1e-6, 1 - 1e-6), np.clip(p2, 1e-6, 1 - 1e-6)
    e12 = float(np.mean(bivariate_normal_cdf(ndtri(q1), ndtri(q2), rho)))
    m1, m2 = float(q1.mean()), float(q2.mean())
    var = math.sqrt(m1 * (1 - m1) * m2 * (1 - m2))
    return obs, ((e12 - m1 * m2) / var if var > 0 else None)


def _channel_scores(model: AnalyticSensorModel, ax: str, err: np.ndarray, size, view, ok, contrast=None) -> np.ndarray:
    """The latent normal scores of one Gaussian channel over the frames ``ok``: the error
    standardised by the model's bias and spread at each frame's size (and view and contrast),
    then rank-transformed (NaN elsewhere)."""
    if ax in ("sx", "sy"):
        b, s = model.core_error(ax, size, view, np.zeros(np.shape(size)) if contrast is None else contrast)
    else:
        b, s = model.size_table(f"{ax}_bias_table_px", size), model.size_table(f"{ax}_sigma_table_px", size)
    return _normal_scores(np.where(ok, (err - b) / np.maximum(s, 1e-6), np.nan))


def _robust(v: np.ndarray) -> tuple[float, float]:
    med = float(np.median(v))
    return med, float(1.4826 * np.median(np.abs(v - med)))


def _nearest(nodes, v, log: bool):
    n = np.asarray(nodes, float)
    x = np.log(np.maximum(v, 1e-9)) if log else np.abs(v)
    c = np.log(n) if log else n
    return np.argmin(np.abs(x[:, None] - c[None, :]), axis=1)


def fit_detection_curve(size, contrast, hit, nodes, factor=None, per_node_width: bool = False, link: str = "logistic",
                  per_node_pmax: bool = False):
    """(S50 per contrast node, log-size width, p_max) by penalised maximum likelihood, the
    probability multiplied by ``factor`` per frame (default 1). ``per_node_width``: the width
    is a tuple, one per contrast node (linear between nodes, as the model interpolates it),
    with the same smoothness penalty on its logarithm as on ln S50. ``per_node_pmax``: the
    plateau p_max too (a tuple; the same penalty on its logit)."""
    factor = np.ones(size.size) if factor is None else factor
    from scipy.optimize import minimize
    from scipy.special import ndtr

    ls = np.log(size)
    nodes = np.asarray(nodes, float)
    n = len(nodes)
    h = float(np.mean(np.diff(nodes))) if n >= 2 else 1.0

    nw = n if per_node_width else 1
    npm = n if per_node_pmax else 1

    def unpack(theta):
        return theta[:n], np.exp(theta[n:n + nw]), 1.0 / (1.0 + np.exp(-theta[n + nw:n + nw + npm]))

    def smooth(v):
        # The change of slope between neighbouring segments (zero for a value linear in the
        # contrast, whatever the node spacing), in units of the mean spacing.
        return 2.0 * float(np.sum((np.diff(np.diff(v) / np.diff(nodes)) * h) ** 2)) if n >= 3 else 0.0

    def nll(theta):
        l50, w, pm = unpack(theta)
        wf = np.interp(contrast, nodes, w) if per_node_width else w[0]
        pmf = np.interp(contrast, nodes, pm) if per_node_pmax else pm[0]
        z = (ls - np.interp(contrast, nodes, l50)) / wf
        curve = ndtr(np.clip(z, -50, 50)) if link == "probit" else 1.0 / (1.0 + np.exp(-np.clip(z, -50, 50)))
        p = np.clip(factor * pmf * curve, 1e-12, 1 - 1e-12)
        pen = smooth(l50) + (smooth(np.log(w)) if per_node_width else 0.0) + (smooth(theta[n + nw:]) if per_node_pmax else 0.0)
        return -float(np.sum(hit * np.log(p) + (~hit) * np.log1p(-p))) + pen

    l0 = math.log(float(np.median(size[hit]))) if hit.any() else math.log(float(np.median(size)))
    best = None
    for start in (l0, l0 + 0.5, l0 - 0.5):
        theta0 = np.array([start] * n + [math.log(0.25)] * nw + [4.0 if npm == 1 else 3.0] * npm)
        r = minimize(nll, theta0, method="L-BFGS-B",
                     bounds=[(math.log(0.5), math.log(2000.0))] * n + [(math.log(0.02), math.log(3.0))] * nw + [(0.0 if npm == 1 else -8.0, 12.0)] * npm)
        if best is None or r.fun < best.fun:
            best = r
    l50, w, pm = unpack(best.x)
    if hit.all():
        pm = np.ones(npm)
    width = tuple(round(float(v), 4) for v in w) if per_node_width else float(w[0])
    plateau = tuple(round(float(v), 4) for v in pm) if per_node_pmax else float(pm[0])
    return tuple(round(float(math.exp(v)), 4) for v in l50), width, plateau


def _fit_margin(above: np.ndarray, hit: np.ndarray, size: np.ndarray, min_size_px: float = 6.0, min_frames: int = 10) -> float | None:
    """The distance above the visible horizon (px) that best separates detected from missed
    frames among targets of at least ``min_size_px`` (which the detector sees in open sky):
    the threshold with the fewest frames on the wrong side. None without ``min_frames`` such
    frames both within 30 px of the horizon and above it."""
    ok = np.isfinite(above) & (size >= min_size_px)
    a, h = above[ok], hit[ok]
    if (np.abs(a) < 30).sum() < min_frames or (a >= 30).sum() < min_frames:
        return None
    cands = np.unique(np.round(a[np.abs(a) < 30], 1))
    if cands.size == 0:
        return None
    errors = [int((h & (a < m)).sum() + (~h & (a >= m)).sum()) for m in cands]
    best = np.flatnonzero(np.asarray(errors) == min(errors))
    return float(np.round(np.median(cands[best]), 1))


def _clip(name: str, value: float) -> float:
    """Clip a fitted value into the model field's declared bounds."""
    f = next(f for f in fields(AnalyticSensorModel) if f.name == name)
    meta = f.metadata
    if meta.get("ge") is not None:
        value = max(value, meta["ge"])
    if meta.get("gt") is not None:
        value = max(value, meta["gt"] + 1e-6)
    if meta.get("le") is not None:
        value = min(value, meta["le"])
    return float(value)


def _cell_tables(size, view, values, is_collapse, min_cell=MIN_CELL, prior=CELL_PRIOR, wc=None, collapse=True):
    """Per (size node, view node) cell: collapse probability, median and robust spread of the
    uncollapsed values. Each cell's values are shrunk towards its size row's pooled ones with
    the weight of ``prior`` frames (n x cell + prior x row) / (n + prior): frames of one
    encounter are correlated, so a cell of few frames holds fewer independent ones. Cells
    with fewer than ``min_cell`` frames take the row's values, rows short of data their
    nearest populated row's."""
    si, vi = _nearest(SIZE_NODES_PX, size, True), _nearest(VIEW_NODES_DEG, view, False)
    ns, nv = len(SIZE_NODES_PX), len(VIEW_NODES_DEG)
    pc, bias, sig = np.full((ns, nv), np.nan), np.full((ns, nv), np.nan), np.full((ns, nv), np.nan)
    row = [None] * ns

    def stats(m):
        c = is_collapse[m]
        core = values[m & ~is_collapse]
        b, s = _robust(core) if core.size >= 3 else (np.nan, np.nan)
        return float(c.mean()), b, s, int(m.sum())

    for i in range(ns):
        mi = si == i
        if mi.sum() >= min_cell:
            row[i] = stats(mi)
    allv = stats(np.ones(size.size, bool))
    filled = [i for i in range(ns) if row[i] is not None]
    for i in range(ns):
        r = row[i]
        if r is None:
            r = row[min(filled, key=lambda k: abs(k - i))] if filled else allv
        if not np.isfinite(r[1]):
            r = (r[0], allv[1], allv[2], r[3])
        mi = si == i
        for j in range(nv):
            m = mi & (vi == j)
            if m.sum() >= min_cell:
                c = stats(m)
                w = c[3] / (c[3] + prior)
                pc[i, j] = w * c[0] + (1 - w) * r[0]
                bias[i, j] = (w * c[1] + (1 - w) * r[1]) if np.isfinite(c[1]) else r[1]
                sig[i, j] = (w * c[2] + (1 - w) * r[2]) if np.isfinite(c[2]) else r[2]
            else:
                pc[i, j], bias[i, j], sig[i, j] = r[0], r[1], r[2]
    table, d = additive_collapse(si, vi, is_collapse, ns, nv, wc) if collapse else (None, None)
    return table, d, np.nan_to_num(bias), np.nan_to_num(sig)


def _contrast_core_terms(size, view, contrast, values, is_collapse, nodes, min_cell=MIN_CELL, prior=CELL_PRIOR):
    """The size x view tables of the uncollapsed relative error (bias, spread) and, per
    contrast node, the shift and scale of the standardised error (see
    AnalyticSensorModel.core_error), by backfitting: the contrast terms from the errors
    standardised by the tables, the tables from the errors with the contrast terms taken out,
    twice. A node's terms are the robust median and spread of the standardised errors of the
    frames nearest it, shrunk towards (0, 1) with the weight of ``prior`` frames; with fewer
    than ``min_cell`` frames (0, 1)."""
    ci = np.argmin(np.abs(contrast[:, None] - np.asarray(nodes, float)[None, :]), axis=1)
    nc = len(nodes)
    shift, scale = np.zeros(nc), np.ones(nc)
    adj = values.copy()
    core = ~is_collapse
    for _ in range(3):
        _, _, bias, sig = _cell_tables(size, view, adj, is_collapse, min_cell, prior, collapse=False)
        tmp = AnalyticSensorModel(size_nodes_px=tuple(SIZE_NODES_PX), view_nodes_deg=tuple(VIEW_NODES_DEG),
                                  sx_bias_table=tuple(np.ravel(bias)), sx_sigma_table=tuple(np.ravel(sig)))
        b = tmp.view_table("sx_bias_table", size, view)
        s_ = np.maximum(tmp.view_table("sx_sigma_table", size, view), 1e-6)
        u = (values - b) / s_
        for k in range(nc):
            m = core & (ci == k)
            if m.sum() >= min_cell:
                med, spr = _robust(u[m])
                w = m.sum() / (m.sum() + prior)
                shift[k], scale[k] = w * med, w * spr + (1 - w) * 1.0
            else:
                shift[k], scale[k] = 0.0, 1.0
        # Normalise: over the uncollapsed frames the terms average to (0, 1), the tables keep the level.
        sh_f, sc_f = np.interp(contrast, nodes, shift), np.interp(contrast, nodes, scale)
        mean_sh, mean_sc = float(np.mean(sh_f[core])) if core.any() else 0.0, float(np.mean(sc_f[core])) if core.any() else 1.0
        shift, scale = (shift - mean_sh) / max(mean_sc, 1e-6), scale / max(mean_sc, 1e-6)
        sh_f, sc_f = np.interp(contrast, nodes, shift), np.interp(contrast, nodes, scale)
        adj = b + s_ * (u - sh_f) / np.maximum(sc_f, 1e-6)
    _, _, bias, sig = _cell_tables(size, view, adj, is_collapse, min_cell, prior, collapse=False)
    return bias, sig, shift, scale


def hat_weights(nodes, v) -> np.ndarray:
    """(n, len(nodes)) weights of linear interpolation on ``nodes`` (constant beyond the
    ends), as np.interp applies them."""
    nodes = np.asarray(nodes, float)
    eye = np.eye(nodes.size)
    return np.stack([np.interp(v, nodes, eye[k]) for k in range(nodes.size)], axis=-1)


#: Ridge penalty per contrast term of the collapse logit (the same weak one as the size and
#: view terms'): it only keeps a node without data near the others.
CONTRAST_RIDGE = 0.05


def additive_collapse(si, vi, is_collapse, ns: int, nv: int, wc: np.ndarray | None = None):
    """Collapse probability per (size node, view node) cell as ``logistic(a_i + b_j)``, and
    with contrast weights ``wc`` (frames x contrast nodes) the contrast term ``d_k`` added to
    the logit, ``logistic(a_i + b_j + sum_k wc_k d_k)``: an additive logit model fitted by
    maximum likelihood to every detected frame (a weak ridge penalty of 0.05 per parameter
    keeps rows and columns without data near the others), so a sparse cell borrows from its
    size row, its view column and its contrast node alike. Returns (table, d); d is centred
    so that its mean over the frames is 0 (the table holds the frames' typical contrast)."""
    from scipy.optimize import minimize

    c = is_collapse.astype(float)
    nc = 0 if wc is None else wc.shape[1]
    if c.size == 0:
        return np.zeros((ns, nv)), np.zeros(nc)

    def nll(theta):
        a, b, d = theta[:ns], np.concatenate([[0.0], theta[ns:ns + nv - 1]]), theta[ns + nv - 1:]
        z = a[si] + b[vi]
        if nc:
            z = z + wc @ d
        ll = c * z - np.logaddexp(0.0, z)
        return -float(ll.sum()) + 0.05 * float(np.sum((a - a.mean()) ** 2) + np.sum(theta[ns:ns + nv - 1] ** 2)) + CONTRAST_RIDGE * float(np.sum((d - d.mean()) ** 2))

    p0 = min(max(c.mean(), 1e-3), 1 - 1e-3)
    theta0 = np.concatenate([np.full(ns, math.log(p0 / (1 - p0))), np.zeros(nv - 1), np.zeros(nc)])
    r = minimize(nll, theta0, method="L-BFGS-B")
    a, b, d = r.x[:ns], np.concatenate([[0.0], r.x[ns:ns + nv - 1]]), r.x[ns + nv - 1:]
    if nc:
        shift = float(np.mean(wc @ d))
        a, d = a + shift, d - shift
    return 1.0 / (1.0 + np.exp(-(a[:, None] + b[None, :]))), d


def _size_tables_1d(size, values, min_cell=MIN_CELL):
    si = _nearest(SIZE_NODES_PX, size, True)
    b, s = np.full(len(SIZE_NODES_PX), np.nan), np.full(len(SIZE_NODES_PX), np.nan)
    for i in range(len(SIZE_NODES_PX)):
        m = si == i
        if m.sum() >= min_cell:
            b[i], s[i] = _robust(values[m])
    allb, alls = _robust(values) if values.size else (0.0, 0.0)
    filled = np.flatnonzero(np.isfinite(b))
    for i in range(len(SIZE_NODES_PX)):
        if not np.isfinite(b[i]):
            k = filled[np.argmin(np.abs(filled - i))] if filled.size else None
            b[i], s[i] = (b[k], s[k]) if k is not None else (allb, alls)
    return b, s


def fit_model(data: CalibrationData, base: AnalyticSensorModel | None = None, gate_px: float = 3.0) -> CalibrationResult:
    """Fit the analytic sensor model to calibration data (see the module docstring).

    ``gate_px``: a detection counts as the intruder's when its centre is within
    ``gate_px + max(true size) / 2`` of the true centre. ``base`` supplies what is not fitted
    (the smallest measured side, sky_only)."""
    from scipy.special import ndtr

    base = base or AnalyticSensorModel()
    notes: list[str] = []
    size = np.maximum(data.true_sx, data.true_sy)
    contrast = data.contrast if data.contrast is not None else np.zeros(data.n)
    if data.contrast is None or not np.isfinite(data.contrast).any():
        notes.append("no true_contrast column (runs older than the appearance covariates): detection fitted against size alone")
        contrast = np.zeros(data.n)
    contrast = np.where(np.isfinite(contrast), contrast, np.nanmedian(contrast) if np.isfinite(contrast).any() else 0.0)
    view = data.view_deg if data.view_deg is not None else np.zeros(data.n)
    view = np.where(np.isfinite(view), np.abs(view), 0.0)
    if data.view_deg is None:
        notes.append("no true_view_elev_deg column: the size tables do not depend on the view angle")
    gate = gate_px + 0.5 * size
    err = np.hypot(data.det_x - data.true_x, data.det_y - data.true_y)
    hit = np.isfinite(err) & (err <= gate) & np.isfinite(data.det_sx) & np.isfinite(data.det_sy)
    n_hit = int(hit.sum())
    if n_hit < 10:
        raise CalibrationError(f"{', '.join(data.sources)}: only {n_hit} frames with the intruder detected; need at least 10 (use longer or more runs)")

    # The horizon rule.
    margin = base.horizon_margin_px
    sky = np.ones(data.n, bool)
    if base.sky_only and data.above_horizon is not None:
        # Among the darkest frames (the lowest third of the contrasts), which the detector
        # sees in open sky: a miss there is the horizon's doing, not the contrast's.
        dark = contrast <= np.quantile(contrast, 1.0 / 3.0) if data.contrast is not None else np.ones(data.n, bool)
        fitted = _fit_margin(np.where(dark, data.above_horizon, np.nan), hit, size)
        if fitted is None:
            notes.append(f"horizon margin not constrained (too few resolved frames near the horizon): kept {margin:g} px")
        else:
            margin = fitted
        sky = ~(np.isfinite(data.above_horizon) & (data.above_horizon < margin))

    # Detection against size and contrast.
    hs, ms = int(hit[sky].sum()), int((~hit[sky]).sum())
    if min(hs, ms) < 10:
        c_nodes, s50, w, p_max = base.det_contrast_nodes, base.det_s50_table_px, base.det_log_scale, base.p_max
        w_table, pm_table = base.det_log_scale_table, base.det_pmax_table
        size_factor = (1.0,) * len(SIZE_NODES_PX)
        notes.append(f"detection probability not constrained ({hs} detected, {ms} missed frames above the horizon rule; need 10 of each): kept the base model's")
    else:
        cs = contrast[sky]
        # Nodes evenly spaced between the frames' 5 % and 95 % contrast quantiles: the rendered
        # detector's S50 changes fastest between the dark and the moderate contrasts, where
        # quantile nodes lie far apart (calibration campaign: 740 against 759 log-likelihood
        # units with five nodes each way; seven even nodes 716).
        q05, q95 = (float(v) for v in np.quantile(cs, (0.05, 0.95)))
        q = np.unique(np.round(np.linspace(q05, q95, DET_CONTRAST_NODES), 3))
        c_nodes = tuple(float(v) for v in q) if q.size >= 2 else (float(q[0]) - 0.05, float(q[0]) + 0.05)
        # The logistic, then the factor per size node (detected over predicted frames, shrunk
        # towards 1 by 10 frames' worth of prediction), then the logistic again under it.
        g = np.ones(len(SIZE_NODES_PX))
        si = _nearest(SIZE_NODES_PX, size[sky], True)
        for _ in range(2):
            fac = np.minimum(np.interp(np.log(size[sky]), np.log(SIZE_NODES_PX), g), 10.0)
            # The width per contrast node: the rendered detector's probability rises within a
            # factor of ~1.5 in size at moderate contrast, over a wider range for the darkest
            # and the brightest targets (calibration campaign: 53 log-likelihood units better
            # than one width, for 4 more parameters).
            # and the plateau per contrast node: a bright intruder is detected only while a dark
            # part of it shows, at any size (43 units better again, for 4 more parameters).
            s50, w_table, pm_table = fit_detection_curve(size[sky], cs, hit[sky], c_nodes, fac, per_node_width=True, link=DET_LINK,
                                                   per_node_pmax=True)
            w = float(np.exp(np.mean(np.log(w_table))))
            p_max = 1.0
            tmp = replace(base, det_contrast_nodes=c_nodes, det_s50_table_px=s50, det_log_scale=w, det_log_scale_table=w_table, p_max=p_max,
                          det_pmax_table=pm_table, det_link=DET_LINK,
                          size_nodes_px=tuple(SIZE_NODES_PX), det_size_factor_table=(1.0,) * len(SIZE_NODES_PX))
            p0 = detection_probability(size[sky], cs, tmp)
            g = np.asarray([(hit[sky][si == k].sum() + 10.0 * 1.0) / (p0[si == k].sum() + 10.0) for k in range(len(SIZE_NODES_PX))])
            g = np.clip(g, 0.0, 1.0 / max(float(np.max(pm_table)), 1e-6))
        size_factor = tuple(round(float(v), 4) for v in g)

    # Sizes: the collapse mixture and the relative core error per size x view cell.
    rx, ry = data.det_sx / data.true_sx, data.det_sy / data.true_sy
    h = hit
    col_x, col_y = rx[h] < COLLAPSE_RATIO, ry[h] < COLLAPSE_RATIO
    # The contrast terms on nodes at the detected frames' contrast quantiles (where the size
    # errors have their data).
    qc = np.unique(np.round(np.quantile(contrast[h], (0.05, 0.25, 0.5, 0.75, 0.95)), 3))
    size_cn = tuple(float(v) for v in qc) if qc.size >= 2 else (float(qc[0]) - 0.05, float(qc[0]) + 0.05)
    wc = hat_weights(size_cn, contrast[h])
    pcx, dcx, _, _ = _cell_tables(size[h], view[h], rx[h] - 1.0, col_x, wc=wc)
    pcy, dcy, _, _ = _cell_tables(size[h], view[h], ry[h] - 1.0, col_y, wc=wc)
    bx, sgx, shx, scx = _contrast_core_terms(size[h], view[h], contrast[h], rx[h] - 1.0, col_x, size_cn)
    by, sgy, shy, scy = _contrast_core_terms(size[h], view[h], contrast[h], ry[h] - 1.0, col_y, size_cn)

    def ratio_q(r, c, default):
        if c.sum() >= 5:
            return tuple(round(float(v), 4) for v in np.quantile(r[c], RATIO_PROBS))
        notes.append(f"fewer than 5 collapsed frames on one axis: its collapsed-ratio quantiles kept at {default}")
        return default

    rqx = ratio_q(rx[h], col_x, base.sx_collapse_ratio_quantiles)
    rqy = ratio_q(ry[h], col_y, base.sy_collapse_ratio_quantiles)
    # Centroid (uncollapsed frames) and the collapse shift.
    ex, ey = data.det_x - data.true_x, data.det_y - data.true_y
    core = h & (rx >= COLLAPSE_RATIO)
    cbx, csx = _size_tables_1d(size[core], ex[core])
    cby, csy = _size_tables_1d(size[h], ey[h])
    coll = h & (rx < COLLAPSE_RATIO)
    shift = 0.0
    if coll.sum() >= 5:
        # The model's centroid error on a collapse is (sigma + shift x lost half width) z:
        # the shift that gives the standardised errors a robust spread of 1 (bisection; the
        # spread falls as the shift grows).
        lost = 0.5 * np.maximum(data.true_sx[coll] - data.det_sx[coll], 0.0)
        dev = ex[coll] - np.interp(np.log(size[coll]), np.log(SIZE_NODES_PX), cbx)
        sig = np.interp(np.log(size[coll]), np.log(SIZE_NODES_PX), csx)

        def spread(k):
            return _robust(dev / np.maximum(sig + k * lost, 1e-6))[1]

        lo, hi = 0.0, 5.0
        if spread(lo) > 1.0:
            for _ in range(40):
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if spread(mid) > 1.0 else (lo, mid)
            shift = 0.5 * (lo + hi)
    nodes = tuple(float(v) for v in SIZE_NODES_PX)
    views = tuple(float(v) for v in VIEW_NODES_DEG)

    def tbl(a, lo, hi):
        return tuple(round(float(min(max(v, lo), hi)), 4) for v in np.ravel(a))

    model = replace(
        base, model_file="none", contrast=None,
        det_contrast_nodes=tuple(round(v, 4) for v in c_nodes), det_s50_table_px=tuple(s50),
        det_link=DET_LINK if min(hs, ms) >= 10 else base.det_link,
        det_pmax_table=tuple(max(float(v), 1e-4) for v in pm_table),
        det_log_scale=_clip("det_log_scale", w), det_log_scale_table=tuple(round(_clip("det_log_scale", v), 4) for v in w_table), p_max=_clip("p_max", p_max), det_size_factor_table=size_factor,
        size_nodes_px=nodes, view_nodes_deg=views,
        sx_collapse_table=tbl(pcx, 0, 1), sy_collapse_table=tbl(pcy, 0, 1),
        sx_bias_table=tbl(bx, -1, 5), sy_bias_table=tbl(by, -1, 5), sx_sigma_table=tbl(sgx, 0, 5), sy_sigma_table=tbl(sgy, 0, 5),
        sx_collapse_ratio_quantiles=rqx, sy_collapse_ratio_quantiles=rqy,
        size_contrast_nodes=tuple(round(v, 4) for v in size_cn),
        sx_collapse_contrast_logit=tbl(dcx, -20, 20), sy_collapse_contrast_logit=tbl(dcy, -20, 20),
        sx_core_contrast_shift=tbl(shx, -10, 10), sy_core_contrast_shift=tbl(shy, -10, 10),
        sx_core_contrast_scale=tbl(scx, 0, 10), sy_core_contrast_scale=tbl(scy, 0, 10),
        cx_bias_table_px=tbl(cbx, -50, 50), cy_bias_table_px=tbl(cby, -50, 50),
        cx_sigma_table_px=tbl(csx, 0, 50), cy_sigma_table_px=tbl(csy, 0, 50),
        collapse_shift=_clip("collapse_shift", shift), horizon_margin_px=_clip("horizon_margin_px", margin),
    )

    # Frame-to-frame correlation.
    dt0 = _frame_period(data)
    taus: dict[str, float] = {}
    corr_rows = []
    if not math.isfinite(dt0):
        notes.append("no t_s/run columns: frame-to-frame correlation not fitted (frames independent)")
    else:
        p_det = detection_probability(size, contrast, model)
        i, j, dt = _pairs(data, sky, dt0)
        taus["det"] = _fit_tau_binary(hit[i], hit[j], p_det[i], p_det[j], dt, dt0)
        for ax, r, col in (("sx", rx, None), ("sy", ry, None)):
            pc = model.collapse_probability(ax, size, view, contrast)
            c = h & (r < COLLAPSE_RATIO)
            i, j, dt = _pairs(data, h, dt0)
            taus[f"{ax}_collapse"] = _fit_tau_binary(c[i], c[j], pc[i], pc[j], dt, dt0)
            ok = h & (r >= COLLAPSE_RATIO)
            z = _channel_scores(model, ax, r - 1.0, size, view, ok, contrast)
            i, j, dt = _pairs(data, ok, dt0)
            taus[ax] = _fit_tau_gauss(z[i], z[j], dt, dt0)
        for ax, e, ok in (("cx", ex, core), ("cy", ey, h)):
            z = _channel_scores(model, ax, e, size, view, ok)
            i, j, dt = _pairs(data, ok, dt0)
            taus[ax] = _fit_tau_gauss(z[i], z[j], dt, dt0)
        upd = {}
        for ch in CHANNELS:
            upd[f"{ch}_tau_s"], upd[f"{ch}_slow_frac"], upd[f"{ch}_slow_tau_s"] = taus[ch]
        model = replace(model, **{k: round(_clip(k, v), 4) for k, v in upd.items()})
    model = replace(model, det_log_scale=round(model.det_log_scale, 4), p_max=round(model.p_max, 4), collapse_shift=round(model.collapse_shift, 4))
    model.validate()
    residuals = residual_table(model, data, hit, sky, size, contrast, view, dt0)
    overall = dict(residuals.pop("overall"))
    overall.update(notes=notes, n_below_horizon_rule=int((~sky).sum()),
                   rate_rendered_below_horizon_rule=float(hit[~sky].mean()) if (~sky).any() else None, frame_period_s=dt0)
    return CalibrationResult(model=model, n_frames=data.n, n_detected=n_hit, gate_px=gate_px, residuals=residuals, overall=overall)


def fit_clutter(folders: Sequence[str | Path], model: AnalyticSensorModel, gate_px: float = 3.0,
                cloud_cover: float | None = None) -> tuple[AnalyticSensorModel, dict[str, Any]]:
    """The clutter fields of ``model`` fitted to rendered runs under clouds (see
    AnalyticSensorModel's clutter_*): the false detections per camera frame (every detection
    but the intruder's), a clutter object's detection probability from the within-stream
    dispersion of the false counts (var / mean = 1 - p for a fixed set of objects), its
    persistence from their within-stream autocorrelation, the angle
    above the horizon of the largest false detection of each frame (``other_det_*``) against
    the geometric horizon of the default rig's camera at the logged attitude, and its size.
    ``cloud_cover``: the runs' cover, else read from each campaign's manifest."""
    import pyarrow.compute as pc

    from scipy.special import ndtri

    from sim.core.camera import CameraRig, geometric_horizon

    rig = CameraRig()
    counts, groups, times, elev, size, aspect, covers = [], [], [], [], [], [], []
    n_groups = 0
    for f in folders:
        path, table = _read_frames(Path(f))
        need = ("n_detections", "other_det_x_px", "other_det_y_px", "other_det_sx_px", "other_det_sy_px", "own_phi_rad", "own_theta_rad", "own_psi_rad", "camera", "t_s")
        missing = [c for c in need if c not in table.column_names]
        if missing:
            raise CalibrationError(f"{path}: missing column(s) {', '.join(missing)} for the clutter fit (runs older than the clutter columns; rerun them)")
        cover = cloud_cover
        if cover is None:
            try:
                cfg = json.loads((path.parent / "manifest.json").read_text()).get("config", {})
                cover = float(cfg["scenario"]["scene"]["cloud_cover"])
            except (OSError, ValueError, KeyError, TypeError):
                raise CalibrationError(f"{path.parent}: no [scenario.scene] cloud_cover in manifest.json; give --clutter-cover") from None
        covers.append(cover)
        d = {c: table.column(c).to_pylist() for c in need + ("true_x_px", "true_y_px", "true_sx_px", "true_sy_px", "det_x_px", "det_y_px", "true_visible")}
        run = table.column("run_id").to_pylist() if "run_id" in table.column_names else [0] * table.num_rows
        keys: dict = {}
        for i in range(table.num_rows):
            nd = int(d["n_detections"][i] or 0)
            hit = 0
            if d["true_visible"][i] and d["det_x_px"][i] is not None and d["true_x_px"][i] is not None:
                gate = gate_px + 0.5 * max(d["true_sx_px"][i] or 0.0, d["true_sy_px"][i] or 0.0)
                hit = int(math.hypot(d["det_x_px"][i] - d["true_x_px"][i], d["det_y_px"][i] - d["true_y_px"][i]) <= gate)
            counts.append(max(nd - hit, 0))
            groups.append(keys.setdefault((run[i], d["camera"][i]), n_groups + len(keys)))
            times.append(float(d["t_s"][i]))
            if d["other_det_x_px"][i] is not None:
                cam = rig.cameras.get(d["camera"][i])
                if cam is None:
                    continue
                hl = geometric_horizon(float(d["own_phi_rad"][i]), float(d["own_theta_rad"][i]), float(d["own_psi_rad"][i]), math.radians(cam.yaw_deg),
                                       math.radians(cam.pitch_deg), math.radians(cam.roll_deg), cam.focal_px)
                if hl.valid:
                    elev.append(math.degrees(-float(hl.signed_distance_px(d["other_det_x_px"][i], d["other_det_y_px"][i])) / cam.focal_px))
                sx, sy = float(d["other_det_sx_px"][i]), float(d["other_det_sy_px"][i])
                size.append(math.sqrt(max(sx * sy, 1e-6)))
                aspect.append(sy / max(sx, 1e-6))
        n_groups += len(keys)
    c = np.asarray(counts, float)
    if c.size == 0:
        raise CalibrationError("clutter: no frames")
    cover = float(np.median(covers))
    lam = float(c.mean())
    info: dict[str, Any] = {"n_frames": int(c.size), "false_per_frame": lam, "cloud_cover": cover, "n_false_sampled": len(elev)}
    upd: dict[str, Any] = {"clutter_per_frame": round(lam, 4), "clutter_cloud_cover": round(cover, 4)}
    if len(elev) >= 5:
        upd["clutter_elev_quantiles_deg"] = tuple(round(float(v), 4) for v in np.quantile(elev, RATIO_PROBS))
        upd["clutter_size_quantiles_px"] = tuple(round(float(v), 4) for v in np.quantile(size, RATIO_PROBS))
        upd["clutter_aspect"] = round(float(np.median(aspect)), 4)
    # Persistence: within-stream deviations of the false counts at each lag. With K independent
    # objects of detection probability p and latent correlation rho, their correlation is
    # (Phi2(h, h; rho) - p^2) / (p (1 - p)), h = Phi^-1(p), whatever K.
    g, t = np.asarray(groups), np.asarray(times)
    dev = c.copy()
    for k in np.unique(g):
        m = g == k
        dev[m] -= c[m].mean()
    data = CalibrationData(sources=(), true_x=c, true_y=c, true_sx=c, true_sy=c, det_x=c, det_y=c, det_sx=c, det_sy=c,
                           n_frames_read=int(c.size), group=g, t_s=t)
    dt0 = _frame_period(data)
    # The detection probability of a clutter object: within one camera's stream the objects
    # are fixed (world-fixed, the own aircraft flies straight), so the false count's variance
    # about the stream's mean is K p (1 - p) against its mean K p: p = 1 - var / mean.
    within = float(np.sum(dev ** 2))
    p = model.clutter_detect_prob
    if lam > 0 and c.sum() > 0:
        p = float(np.clip(1.0 - within / float(c.sum()), 0.05, 0.99))
        upd["clutter_detect_prob"] = round(p, 4)
        info["dispersion_within_stream"] = within / float(c.sum())
    h = float(ndtri(p))
    if math.isfinite(dt0) and lam > 0:
        i, j, dt = _pairs(data, np.ones(c.size, bool), dt0)
        ks, rs, ns = _lag_correlations(dev[i], dev[j], dt, dt0)
        table = np.asarray([(float(bivariate_normal_cdf(h, h, r)) - p * p) / (p * (1 - p)) for r in RHO_GRID])
        tf, wf, ts = _fit_mixture(ks, rs, ns, dt0, [lambda rho, table=table: np.interp(rho, RHO_GRID, table)] * len(ks))
        upd.update(clutter_tau_s=round(tf, 4), clutter_slow_frac=round(wf, 4), clutter_slow_tau_s=round(ts, 4))
        fitted = replace(model, **upd)
        info["lags"] = [{"lag_frames": int(k), "n_pairs": int(n), "observed": float(r),
                         "model": float(np.interp(float(fitted.correlation("clutter", k * dt0)), RHO_GRID, table))} for k, r, n in zip(ks, rs, ns)]
    return replace(model, **upd), info


def residual_table(model: AnalyticSensorModel, data: CalibrationData, hit, sky, size, contrast, view, dt0) -> dict[str, Any]:
    """The fitted model against the rendered frames: per size bin, per contrast bin, per
    channel's correlation (see the module docstring)."""
    from scipy.special import ndtr

    p = detection_probability(size, contrast, model)
    rx, ry = data.det_sx / data.true_sx, data.det_sy / data.true_sy
    h = hit
    # The model's uncollapsed errors drawn for the same frames (10 each, a fixed seed): its
    # bias and spread of a bin are the same robust statistics of these, so that a bin that
    # pools frames of different biases (sizes, contrasts) is compared like for like.
    draw_rng = np.random.default_rng(12345)
    n_draw = 10

    def model_core(ax, sz, vw, ct):
        mb, ms = model.core_error(ax, sz, vw, ct)
        return _robust((mb[:, None] + ms[:, None] * draw_rng.standard_normal((mb.size, n_draw))).ravel())

    def size_errors(mh):
        """Per axis over the detected frames ``mh``: the collapse rate and the uncollapsed
        errors' bias and spread, rendered and model (the model's draws in call order)."""
        row = {}
        for ax, r in (("sx", rx), ("sy", ry)):
            c = r[mh] < COLLAPSE_RATIO
            row[f"{ax}_collapse_rendered"] = float(c.mean())
            row[f"{ax}_collapse_model"] = float(model.collapse_probability(ax, size[mh], view[mh], contrast[mh]).mean())
            core = r[mh][~c] - 1.0
            if core.size >= 3:
                b, s = _robust(core)
                mb, ms = model_core(ax, size[mh][~c], view[mh][~c], contrast[mh][~c])
                row.update({f"{ax}_bias_rendered": b, f"{ax}_sd_rendered": s, f"{ax}_bias_model": mb, f"{ax}_sd_model": ms})
        return row

    by_size = []
    for lo, hi in zip(SIZE_BINS_PX[:-1], SIZE_BINS_PX[1:]):
        m = sky & (size >= lo) & (size < hi)
        if not m.any():
            continue
        mh = m & h
        row = {"size_lo_px": lo, "size_hi_px": hi, "n_frames": int(m.sum()), "n_detected": int(mh.sum()),
               "rate_rendered": float(h[m].mean()), "rate_model": float(p[m].mean())}
        if mh.any():
            row.update(size_errors(mh))
        by_size.append(row)
    # The size errors per contrast bin (detected frames at their quintiles).
    by_contrast_sizes = []
    cqh = np.quantile(contrast[h], np.linspace(0, 1, 6)) if h.sum() >= 10 else []
    for lo, hi in zip(cqh[:-1], cqh[1:]):
        mh = h & (contrast >= lo) & (contrast <= hi)
        if not mh.any():
            continue
        row = {"contrast_lo": float(lo), "contrast_hi": float(hi), "n_detected": int(mh.sum())}
        row.update(size_errors(mh))
        by_contrast_sizes.append(row)
    by_contrast = []
    cq = np.quantile(contrast[sky], np.linspace(0, 1, 6)) if sky.any() else []
    for lo, hi in zip(cq[:-1], cq[1:]):
        m = sky & (contrast >= lo) & (contrast <= hi)
        if m.any():
            by_contrast.append({"contrast_lo": float(lo), "contrast_hi": float(hi), "n_frames": int(m.sum()),
                                "rate_rendered": float(h[m].mean()), "rate_model": float(p[m].mean())})
    by_view = []
    for lo, hi in ((0, 4), (4, 9), (9, 18), (18, 35), (35, 90)):
        m = h & (view >= lo) & (view < hi)
        if m.sum():
            by_view.append({"view_lo_deg": lo, "view_hi_deg": hi, "n_detected": int(m.sum()),
                            "sx_collapse_rendered": float((rx[m] < COLLAPSE_RATIO).mean()),
                            "sx_collapse_model": float(model.collapse_probability("sx", size[m], view[m], contrast[m]).mean()),
                            "sy_collapse_rendered": float((ry[m] < COLLAPSE_RATIO).mean()),
                            "sy_collapse_model": float(model.collapse_probability("sy", size[m], view[m], contrast[m]).mean())})
    corr = []
    if math.isfinite(dt0):
        chans = [("det", "binary", sky, h, p)]
        for ax, r in (("sx", rx), ("sy", ry)):
            chans.append((f"{ax}_collapse", "binary", h, r < COLLAPSE_RATIO, model.collapse_probability(ax, size, view, contrast)))
            ok = h & (r >= COLLAPSE_RATIO)
            chans.append((ax, "gauss", ok, _channel_scores(model, ax, r - 1.0, size, view, ok, contrast), None))
        for ax, e in (("cx", data.det_x - data.true_x), ("cy", data.det_y - data.true_y)):
            ok = h & (rx >= COLLAPSE_RATIO) if ax == "cx" else h
            chans.append((ax, "gauss", ok, _channel_scores(model, ax, e, size, view, ok), None))
        for name, kind, ok, v, prob in chans:
            i, j, dt = _pairs(data, ok, dt0)
            tau = getattr(model, f"{name}_tau_s")
            row = {"channel": name, "tau_s": tau, "n_pairs": int(i.size), "lags": [],
                   "slow_frac": getattr(model, f"{name}_slow_frac"), "slow_tau_s": getattr(model, f"{name}_slow_tau_s")}
            for lag in LAGS:
                m = np.abs(dt - lag * dt0) < 0.5 * dt0
                rho = model.correlation(name, dt[m])
                if kind == "gauss":
                    a, b = v[i][m], v[j][m]
                    fin = np.isfinite(a) & np.isfinite(b)
                    obs = float(np.corrcoef(a[fin], b[fin])[0, 1]) if fin.sum() >= 5 else None
                    mod = float(np.mean(rho[fin])) if fin.sum() >= 5 else None
                else:
                    obs, mod = _binary_lag_corr(v[i][m], v[j][m], prob[i][m], prob[j][m], np.minimum(rho, 0.99))
                row["lags"].append({"lag_frames": lag, "n_pairs": int(m.sum()), "observed": obs, "model": mod})
            corr.append(row)
    pc = np.clip(p[sky], 1e-9, 1 - 1e-9)
    hs = h[sky]
    overall = {"n_frames": int(sky.sum()), "n_detected": int(hs.sum()), "brier": float(np.mean((pc - hs) ** 2)),
               "log_loss": float(-np.mean(hs * np.log(pc) + (~hs) * np.log1p(-pc))),
               "sx_collapse_rendered": float((rx[h] < COLLAPSE_RATIO).mean()), "sy_collapse_rendered": float((ry[h] < COLLAPSE_RATIO).mean())}
    return {"by_size": by_size, "by_contrast": by_contrast, "by_contrast_sizes": by_contrast_sizes, "by_view": by_view, "correlation": corr,
            "overall": overall}


def format_residuals(result: CalibrationResult) -> str:
    """The residual tables as text."""
    R = result.residuals

    def f(v, fmt="{:.2f}"):
        return "-" if v is None else fmt.format(v)

    def pair(row, a, fmt="{:.2f}"):
        return f"{f(row.get(a + '_rendered'), fmt)}/{f(row.get(a + '_model'), fmt)}"

    lines = ["per size bin (true larger side; cells rendered/model; sizes: median and 1.4826 MAD of the relative error of the uncollapsed "
             "frames, the model's from 10 draws per frame)",
             f"{'size (px)':>12} {'frames':>6} {'det.':>5} {'rate':>11} {'Sx collapse':>11} {'Sy collapse':>11} "
             f"{'Sx bias':>13} {'Sx sd':>11} {'Sy bias':>13} {'Sy sd':>11}"]
    for r in R["by_size"]:
        hi = "inf" if not math.isfinite(r["size_hi_px"]) else f"{r['size_hi_px']:g}"
        lines.append(f"{r['size_lo_px']:>5g} - {hi:<5} {r['n_frames']:>6d} {r['n_detected']:>5d} {pair(r, 'rate'):>11} "
                     f"{pair(r, 'sx_collapse'):>11} {pair(r, 'sy_collapse'):>11} {pair(r, 'sx_bias', '{:+.2f}'):>13} "
                     f"{pair(r, 'sx_sd'):>11} {pair(r, 'sy_bias', '{:+.2f}'):>13} {pair(r, 'sy_sd'):>11}")
    if R["by_contrast"]:
        lines.append("detection rate per contrast bin (clear-sky Weber contrast; rendered/model)")
        lines.append("  " + "   ".join(f"[{r['contrast_lo']:+.2f}, {r['contrast_hi']:+.2f}] n={r['n_frames']}: "
                                       f"{r['rate_rendered']:.2f}/{r['rate_model']:.2f}" for r in R["by_contrast"]))
    if R.get("by_contrast_sizes"):
        lines.append("size errors per contrast bin (detected frames; rendered/model)")
        for r in R["by_contrast_sizes"]:
            lines.append(f"  [{r['contrast_lo']:+.2f}, {r['contrast_hi']:+.2f}] n={r['n_detected']:<4d} collapse Sx {pair(r, 'sx_collapse')} "
                         f"Sy {pair(r, 'sy_collapse')}   Sx bias {pair(r, 'sx_bias', '{:+.2f}')} sd {pair(r, 'sx_sd')}   "
                         f"Sy bias {pair(r, 'sy_bias', '{:+.2f}')} sd {pair(r, 'sy_sd')}")
    if R["by_view"]:
        lines.append("collapse fraction per view-elevation bin (detected frames; rendered/model)")
        lines.append("  " + "   ".join(f"{r['view_lo_deg']}-{r['view_hi_deg']} deg n={r['n_detected']}: Sx {r['sx_collapse_rendered']:.2f}/"
                                       f"{r['sx_collapse_model']:.2f} Sy {r['sy_collapse_rendered']:.2f}/{r['sy_collapse_model']:.2f}" for r in R["by_view"]))
    if R["correlation"]:
        lines.append(f"frame-to-frame correlation (AR(1) time constants fitted; the correlation at lags of {', '.join(map(str, LAGS))} frames, rendered/model)")
        for c in R["correlation"]:
            lags = " ".join(f"{l['lag_frames']}: {f(l['observed'])}/{f(l['model'])}" for l in c["lags"])
            taus = f"tau {c['tau_s']:.2f} s" + (f" + {c['slow_frac']:.2f} slow {c['slow_tau_s']:.1f} s" if c.get("slow_frac") else "")
            lines.append(f"  {c['channel']:<11} {taus:<27} lag (frames): {lags}  (n={c['lags'][0]['n_pairs']} at lag 1)")
    o = result.overall
    if o.get("n_below_horizon_rule"):
        rate = o["rate_rendered_below_horizon_rule"]
        lines.append(f"left out of the detection fit: {o['n_below_horizon_rule']} frames below the horizon rule "
                     f"(rendered detection rate there {rate:.3f}; the model's is 0)")
    lines.append(f"overall: {o['n_frames']} frames above the horizon rule, {o['n_detected']} detected; Brier {o['brier']:.4f}, "
                 f"log loss {o['log_loss']:.4f}; collapsed Sx {o['sx_collapse_rendered']:.3f}, Sy {o['sy_collapse_rendered']:.3f} of the detected frames")
    return "\n".join(lines)


_NOT_WRITTEN = {"model_file", "contrast"}


def model_toml(result: CalibrationResult, sources: Sequence[str]) -> str:
    m = result.model
    lines = ["# Analytic sensor model fitted by `encsim calibrate` (docs/analytic_sensor.md).",
             f"# {result.n_frames} frames with the intruder inside the image, {result.n_detected} detected;",
             "# from: " + ", ".join(sources),
             "# Use it from a scenario: [analytic_sensor] model_file = \"<this file>\"", "", "[analytic_sensor]"]
    for fld in fields(m):
        if fld.name in _NOT_WRITTEN:
            continue
        v = getattr(m, fld.name)
        if isinstance(v, bool):
            lines.append(f"{fld.name} = {'true' if v else 'false'}")
        elif isinstance(v, str):
            lines.append(f'{fld.name} = "{v}"')
        elif isinstance(v, tuple):
            lines.append(f"{fld.name} = [{', '.join(repr(round(float(x), 4)) for x in v)}]")
        else:
            lines.append(f"{fld.name} = {round(float(v), 4)!r}")
    return "\n".join(lines) + "\n"


def write_model(result: CalibrationResult, path: Path, sources: Sequence[str]) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(model_toml(result, sources))
    tmp.replace(path)
    return path


def add_calibrate_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    parser.add_argument("inputs", nargs="+", type=Path, help="rendered run or campaign folders (each with frames.parquet)")
    parser.add_argument("--out", type=Path, default=Path("results/calibration/analytic_sensor.toml"), help="fitted model file (TOML)")
    parser.add_argument("--gate-px", type=float, default=3.0, help="a detection within this (+ half the true size) of the true centre is the intruder's")
    parser.add_argument("--json", action="store_true", help="print the fitted model and residuals as JSON")
    parser.add_argument("--clutter", type=Path, nargs="+", default=None, help="rendered runs under clouds (e.g. the cloudy_sky campaign) to fit the false detections from")
    parser.add_argument("--clutter-cover", type=float, default=None, help="their cloud cover (default: from each campaign's manifest)")
    return parser


def run_calibrate(args: argparse.Namespace) -> int:
    if not (args.gate_px > 0 and math.isfinite(args.gate_px)):
        print(f"encsim calibrate: error: --gate-px: must be a positive number, got {args.gate_px}", file=sys.stderr)
        return 2
    try:
        data = load_calibration_data(args.inputs)
        result = fit_model(data, gate_px=args.gate_px)
        clutter = None
        if getattr(args, "clutter", None):
            model, clutter = fit_clutter(args.clutter, result.model, gate_px=args.gate_px, cloud_cover=args.clutter_cover)
            result = replace(result, model=model, overall={**result.overall, "clutter": clutter})
        path = write_model(result, args.out, list(data.sources) + [f"clutter: {c}" for c in (args.clutter or [])])
    except CalibrationError as exc:
        print(f"encsim calibrate: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"encsim calibrate: error: {exc.filename or args.out}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    if args.json:
        from sim.core.config import to_dict

        print(json.dumps({"model": to_dict(result.model), "residuals": result.residuals, "overall": result.overall, "model_file": str(path)}, indent=2))
        return 0
    m = result.model
    print(f"fitted on {data.n} frames from {len(data.sources)} input(s)")
    if m.det_log_scale_table:
        pm = m.det_pmax_table or (m.p_max,) * len(m.det_contrast_nodes)
        print("detection   p = p_max(c) {}((ln S - ln S50(c)) / w(c)); S50, w, p_max at contrast: {}".format(
            "Phi" if m.det_link == "probit" else "logistic",
            ", ".join(f"{c:+.2f}: {s:.1f} px, {w:.3f}, {p:.3f}" for c, s, w, p in zip(m.det_contrast_nodes, m.det_s50_table_px, m.det_log_scale_table, pm))))
    else:
        print("detection   p = {:.3f} / (1 + exp(-(ln S - ln S50(c)) / {:.3f})); S50 at contrast: {}".format(
            m.p_max, m.det_log_scale, ", ".join(f"{c:+.2f}: {s:.1f} px" for c, s in zip(m.det_contrast_nodes, m.det_s50_table_px))))
    print(f"collapsed   ratio quantiles (p {', '.join(f'{p:g}' for p in RATIO_PROBS)}): Sx {m.sx_collapse_ratio_quantiles}, Sy {m.sy_collapse_ratio_quantiles}; "
          f"centroid shift {m.collapse_shift:.2f} x lost half width")
    print("AR(1)       fast tau + slow fraction x slow tau: " + ", ".join(
        f"{ch} {getattr(m, ch + '_tau_s'):.2f} s + {getattr(m, ch + '_slow_frac'):.2f} x {getattr(m, ch + '_slow_tau_s'):.1f} s" for ch in CHANNELS))
    print(f"horizon     centre at least {m.horizon_margin_px:g} px above the visible horizon")
    print(format_residuals(result))
    if clutter is not None:
        lags = " ".join(f"{l['lag_frames']}: {l['observed']:.2f}/{l['model']:.2f}" for l in clutter.get("lags", []))
        print(f"clutter     {clutter['false_per_frame']:.3f} false detections per camera frame at cloud cover {clutter['cloud_cover']:g} "
              f"({clutter['n_frames']} frames); elevation quantiles {m.clutter_elev_quantiles_deg} deg, sizes {m.clutter_size_quantiles_px} px; "
              f"count autocorrelation at lags (frames) rendered/model: {lags}")
    for note in result.overall.get("notes", []):
        print(f"note: {note}")
    print(f"wrote {path}")
    return 0
