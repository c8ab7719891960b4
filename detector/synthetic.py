"""Synthetic camera frames with known content, for tests and benchmarks: a sky gradient,
textured ground below a given horizon, dark anti-aliased targets (ellipses or small
aircraft-like crosses), soft bright/grey clouds and Gaussian noise. All randomness comes
from the caller's ``numpy.random.Generator``."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from .horizon import Horizon

__all__ = ["Target", "Cloud", "render_synthetic", "target_box"]


@dataclass(frozen=True)
class Target:
    """A dark object centred at absolute pixel (u_px, v_px) with bounding-box width and
    height (sx_px, sy_px) in pixels. ``shape``: "ellipse", "box" or "aircraft" (a wing bar of
    the full width and 30 % of the height plus a fuselage bar of 25 % width and full
    height). ``grey``: its grey level (0-255)."""

    u_px: float
    v_px: float
    sx_px: float
    sy_px: float
    grey: float = 60.0
    shape: str = "ellipse"


@dataclass(frozen=True)
class Cloud:
    """A soft cloud: an ellipse of semi-axes (rx_px, ry_px) at (u_px, v_px) with grey level
    ``grey`` inside, blended into the sky over ``softness_px``."""

    u_px: float
    v_px: float
    rx_px: float
    ry_px: float
    grey: float = 245.0
    softness_px: float = 6.0


def target_box(t: Target) -> tuple[float, float, float, float]:
    """True (u_min, v_min, u_max, v_max) in absolute pixel coordinates (pixel edges)."""
    return (t.u_px - t.sx_px / 2, t.v_px - t.sy_px / 2, t.u_px + t.sx_px / 2, t.v_px + t.sy_px / 2)


def _coverage(t: Target, u0: int, v0: int, w: int, h: int, ss: int = 8) -> np.ndarray:
    """Area coverage of a target over pixels [u0, u0+w) x [v0, v0+h) by supersampling."""
    offs = (np.arange(ss) + 0.5) / ss - 0.5
    uu = (u0 + np.arange(w))[:, None] + offs[None, :]
    vv = (v0 + np.arange(h))[:, None] + offs[None, :]
    U = uu.reshape(-1)[None, :]
    V = vv.reshape(-1)[:, None]
    du, dv = U - t.u_px, V - t.v_px
    ax, ay = t.sx_px / 2, t.sy_px / 2
    if t.shape == "ellipse":
        inside = (du / ax) ** 2 + (dv / ay) ** 2 <= 1.0
    elif t.shape == "box":
        inside = (np.abs(du) <= ax) & (np.abs(dv) <= ay)
    elif t.shape == "aircraft":
        wing = (np.abs(du) <= ax) & (np.abs(dv) <= 0.15 * t.sy_px)
        fus = (np.abs(du) <= 0.125 * t.sx_px) & (np.abs(dv) <= ay)
        inside = wing | fus
    else:
        raise ValueError(f"unknown target shape {t.shape!r}")
    return inside.reshape(h, ss, w, ss).mean(axis=(1, 3))


def render_synthetic(
    width_px: int,
    height_px: int,
    rng: np.random.Generator,
    *,
    horizon: Horizon | None = None,
    targets: tuple[Target, ...] = (),
    clouds: tuple[Cloud, ...] = (),
    sky_top_grey: float = 175.0,
    sky_horizon_grey: float = 215.0,
    ground_grey: float = 95.0,
    ground_texture_grey: float = 15.0,
    noise_sigma_grey: float = 2.0,
) -> np.ndarray:
    """A uint8 (H, W) frame. The sky brightens linearly from the top row to the horizon; the
    ground (``horizon`` signed distance > 0) is ``ground_grey`` with smooth texture."""
    v = np.arange(height_px, dtype=np.float64)[:, None]
    u = np.arange(width_px, dtype=np.float64)[None, :]
    if horizon is not None and not horizon.degenerate:
        s = horizon.signed_distance_px(u, v)
    elif horizon is not None:
        s = np.full((height_px, width_px), horizon.c)
    else:
        s = np.full((height_px, width_px), -1e9)
    frac = np.clip(1.0 - (-s) / max(height_px, 1), 0.0, 1.0) if horizon is not None else np.broadcast_to(v / height_px, (height_px, width_px))
    img = sky_top_grey + (sky_horizon_grey - sky_top_grey) * frac
    for c in clouds:
        d = np.sqrt(((u - c.u_px) / c.rx_px) ** 2 + ((v - c.v_px) / c.ry_px) ** 2)
        # Soft edge: 1 inside, falling to 0 over softness_px (measured on the mean radius).
        r_mean = 0.5 * (c.rx_px + c.ry_px)
        wgt = np.clip((1.0 - d) * r_mean / c.softness_px + 0.5, 0.0, 1.0)
        img = img * (1 - wgt) + c.grey * wgt
    if horizon is not None:
        tex = rng.normal(0.0, 1.0, (max(height_px // 16, 2), max(width_px // 16, 2)))
        tex = cv2.resize(tex, (width_px, height_px), interpolation=cv2.INTER_CUBIC)
        ground = ground_grey + ground_texture_grey * tex
        # Anti-aliased horizon edge.
        wgt = np.clip(s + 0.5, 0.0, 1.0)
        img = img * (1 - wgt) + ground * wgt
    for t in targets:
        u0 = int(np.floor(t.u_px - t.sx_px / 2)) - 1
        v0 = int(np.floor(t.v_px - t.sy_px / 2)) - 1
        w = int(np.ceil(t.sx_px)) + 3
        h = int(np.ceil(t.sy_px)) + 3
        uc0, vc0 = max(u0, 0), max(v0, 0)
        uc1, vc1 = min(u0 + w, width_px), min(v0 + h, height_px)
        if uc1 <= uc0 or vc1 <= vc0:
            continue
        cov = _coverage(t, uc0, vc0, uc1 - uc0, vc1 - vc0)
        patch = img[vc0:vc1, uc0:uc1]
        img[vc0:vc1, uc0:uc1] = patch * (1 - cov) + t.grey * cov
    if noise_sigma_grey > 0:
        img = img + rng.normal(0.0, noise_sigma_grey, img.shape)
    return np.clip(np.round(img), 0, 255).astype(np.uint8)
