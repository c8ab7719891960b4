"""The rendered world: sky, horizon, ground, clouds, sun and the intruder's shade.

Pure numpy here (textures and geometry arrays); sim/render.py turns them into pyrender
objects. Grey levels are display values in [0, 1] (255 = the sensor's white before the
sensor effects): the fast renderer writes them unchanged, the lit reference renderer
reproduces them up to its gamma and MSAA.

Geometry, in a NED frame centred on the camera (the renderer draws camera-relative so that
float32 keeps millimetres):

* the sky is a textured upper hemisphere of radius ``dome_radius_m`` centred on the camera
  (it is at infinity: it moves with the camera). Its texture is equirectangular in
  (azimuth from north, elevation), with a zenith-to-horizon gradient, a glow around the sun
  and optional seeded clouds;
* a lower hemisphere in the ground's far-field shade closes the view below the horizon: its
  rim at exactly zero elevation makes the sky/ground edge the true flat-earth horizon,
  whatever the aircraft height, while a finite ground plane alone would end visibly below it;
* the ground is a textured plane at the terrain (NED z = 0), fixed in the world (its texture
  does not swim as the aircraft moves), with a seamless procedural texture.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .config import spec
from .scenario import register_section

__all__ = ["SceneConfig", "sky_texture", "ground_texture", "hemisphere", "ground_plane", "sun_direction_ned"]


@dataclass(frozen=True)
class SceneConfig:
    """The ``[scene]`` section: sky and ground radiance, sun, clouds, intruder shade.

    Grey levels in [0, 1]. The defaults give a clear, bright sky (a sky near the horizon is
    brighter than at the zenith under a clear atmosphere) with a darker, textured ground and a
    dark intruder: the situation of the flight tests, where the intruder was seen above the
    horizon against the sky.
    """

    sky_zenith_gray: float = spec(0.62, ge=0.0, le=1.0)
    sky_horizon_gray: float = spec(0.86, ge=0.0, le=1.0)
    sky_gradient_exponent: float = spec(0.5, gt=0.0, le=10.0, doc="shape of the zenith-horizon blend in sin(elevation)")
    sun_azimuth_deg: float = spec(135.0, ge=-360.0, le=360.0, doc="from north, clockwise")
    sun_elevation_deg: float = spec(45.0, ge=-90.0, le=90.0)
    sun_glow_gray: float = spec(0.12, ge=0.0, le=1.0, doc="extra brightness at the sun")
    sun_glow_width_deg: float = spec(25.0, gt=0.0, le=180.0)
    ground_gray: float = spec(0.36, ge=0.0, le=1.0, doc="mean ground shade; also the far-field shade")
    ground_texture_contrast: float = spec(0.35, ge=0.0, le=1.0, doc="relative amplitude of the ground texture")
    ground_texture_period_m: float = spec(800.0, gt=1.0, doc="the texture repeats every this many metres")
    ground_extent_m: float = spec(30000.0, gt=100.0, doc="half-size of the ground plane")
    cloud_cover: float = spec(0.0, ge=0.0, le=1.0, doc="fraction of the sky covered by clouds (0: clear)")
    cloud_gray: float = spec(0.97, ge=0.0, le=1.0)
    cloud_softness: float = spec(0.08, ge=0.0, le=1.0, doc="width of the cloud edges in noise units")
    cloud_scale_deg: float = spec(25.0, gt=0.5, le=180.0, doc="typical cloud size")
    cloud_seed: int = spec(0, ge=0)
    intruder_gray: float = spec(0.18, ge=0.0, le=1.0, doc="shade of the intruder (flat shading)")
    sky_texture_width_px: int = spec(4096, ge=256, le=16384, doc="equirectangular sky texture width (360 deg)")
    dome_radius_m: float = spec(40000.0, gt=1000.0)

    def validate(self) -> None:
        if self.dome_radius_m <= self.ground_extent_m * 1.0:
            raise ValueError("dome_radius_m: must exceed ground_extent_m (the sky must lie behind the ground)")

    @property
    def intruder_contrast(self) -> float:
        """Weber contrast of the intruder against the horizon sky, (I - B) / B."""
        return (self.intruder_gray - self.sky_horizon_gray) / max(self.sky_horizon_gray, 1e-9)


register_section("scene", SceneConfig)


def sun_direction_ned(cfg: SceneConfig) -> np.ndarray:
    """Unit vector towards the sun, NED."""
    az, el = math.radians(cfg.sun_azimuth_deg), math.radians(cfg.sun_elevation_deg)
    return np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), -math.sin(el)])


def _periodic_noise(shape: tuple[int, int], scale_px: tuple[float, float], rng: np.random.Generator) -> np.ndarray:
    """Seamless (periodic in both axes) fractal noise, zero mean, unit std."""
    h, w = shape
    fy = np.fft.fftfreq(h)[:, None] * scale_px[0]
    fx = np.fft.rfftfreq(w)[None, :] * scale_px[1]
    k = np.sqrt(fx * fx + fy * fy)
    # A 1/f^1.8 spectrum with a low-frequency roll-off: cloud- and field-like blobs.
    amp = 1.0 / (1.0 + k) ** 1.8
    amp[0, 0] = 0.0
    spec_ = amp * (rng.standard_normal(amp.shape) + 1j * rng.standard_normal(amp.shape))
    field_ = np.fft.irfft2(spec_, s=shape)
    return (field_ - field_.mean()) / (field_.std() + 1e-12)


def sky_texture(cfg: SceneConfig) -> np.ndarray:
    """The equirectangular sky texture, (H, W) uint8, W covering 360 deg of azimuth from
    north and H covering elevations 90 deg (row 0) down to 0 deg (last row)."""
    w = int(cfg.sky_texture_width_px)
    h = w // 4
    el = (1.0 - (np.arange(h) + 0.5) / h) * (math.pi / 2)
    az = (np.arange(w) + 0.5) / w * 2 * math.pi
    sin_el = np.sin(el)[:, None]
    blend = (1.0 - sin_el) ** (1.0 / cfg.sky_gradient_exponent)
    sky = cfg.sky_zenith_gray + (cfg.sky_horizon_gray - cfg.sky_zenith_gray) * blend
    s = sun_direction_ned(cfg)
    cos_el = np.cos(el)[:, None]
    dirs_dot_sun = cos_el * np.cos(az)[None, :] * s[0] + cos_el * np.sin(az)[None, :] * s[1] + sin_el * (-s[2])
    ang = np.arccos(np.clip(dirs_dot_sun, -1.0, 1.0))
    sky = sky + cfg.sun_glow_gray * np.exp(-((ang / math.radians(cfg.sun_glow_width_deg)) ** 2))
    if cfg.cloud_cover > 0.0:
        rng = np.random.default_rng(np.random.SeedSequence([cfg.cloud_seed, 0xC10D]))
        px_per_deg = w / 360.0
        scale = cfg.cloud_scale_deg * px_per_deg
        n = _periodic_noise((h, w), (h / scale * 4.0, w / scale * 4.0), rng)
        # Threshold at the quantile that leaves the requested cover, soft edges either side.
        thr = float(np.quantile(n, 1.0 - cfg.cloud_cover)) if cfg.cloud_cover < 1.0 else -np.inf
        soft = max(cfg.cloud_softness, 1e-6)
        alpha = np.clip((n - thr) / soft, 0.0, 1.0)
        alpha = alpha * alpha * (3.0 - 2.0 * alpha)
        # Clouds lie nearer the horizon in perspective; fade them out in the last degree so
        # the horizon edge itself stays the sky/ground edge.
        alpha = alpha * np.clip(np.degrees(el)[:, None] / 1.0, 0.0, 1.0)
        sky = sky * (1.0 - alpha) + cfg.cloud_gray * alpha
    return np.clip(np.rint(sky * 255.0), 0, 255).astype(np.uint8)


def ground_texture(cfg: SceneConfig, size_px: int = 1024) -> np.ndarray:
    """A seamless procedural ground texture, (size, size) uint8, mean ``ground_gray``."""
    rng = np.random.default_rng(np.random.SeedSequence([cfg.cloud_seed, 0x6A0D]))
    n = _periodic_noise((size_px, size_px), (size_px / 24.0, size_px / 24.0), rng)
    # Fields: a few flat patches with sharper borders, plus fine grain.
    patches = np.tanh(1.5 * n)
    grain = rng.standard_normal((size_px, size_px)) * 0.25
    t = patches + grain
    t = t / (np.abs(t).max() + 1e-12)
    g = cfg.ground_gray * (1.0 + cfg.ground_texture_contrast * t)
    return np.clip(np.rint(g * 255.0), 0, 255).astype(np.uint8)


def hemisphere(radius_m: float, upper: bool, n_az: int = 128, n_el: int = 32) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A UV-mapped hemisphere centred on the origin (NED, m): vertices (N, 3), faces (M, 3),
    uv (N, 2) with u = azimuth / 360 deg, v = elevation / 90 deg (upper) or its magnitude
    (lower). The rim ring lies exactly at zero elevation."""
    az = np.linspace(0.0, 2 * math.pi, n_az + 1)
    el = np.linspace(0.0, math.pi / 2, n_el + 1)
    # Denser rings near the horizon, where the camera looks.
    el = (math.pi / 2) * (el / (math.pi / 2)) ** 1.6
    sgn = -1.0 if upper else 1.0
    A, E = np.meshgrid(az, el)
    verts = np.stack([np.cos(E) * np.cos(A), np.cos(E) * np.sin(A), sgn * np.sin(E)], axis=-1).reshape(-1, 3) * radius_m
    uv = np.stack([A / (2 * math.pi), E / (math.pi / 2)], axis=-1).reshape(-1, 2)
    faces = []
    row = n_az + 1
    for i in range(n_el):
        for j in range(n_az):
            a, b, c, d = i * row + j, i * row + j + 1, (i + 1) * row + j, (i + 1) * row + j + 1
            faces.append((a, b, d))
            faces.append((a, d, c))
    return verts, np.asarray(faces, dtype=np.int64), uv


def ground_plane(cfg: SceneConfig, n: int = 16) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The ground: an (n x n)-quad grid at NED z = 0 over +-ground_extent_m, world-fixed uv
    repeating every ``ground_texture_period_m``. Returns vertices (N, 3), faces, uv."""
    e = cfg.ground_extent_m
    s = np.linspace(-e, e, n + 1)
    N, E = np.meshgrid(s, s, indexing="ij")
    verts = np.stack([N, E, np.zeros_like(N)], axis=-1).reshape(-1, 3)
    uv = np.stack([E / cfg.ground_texture_period_m, N / cfg.ground_texture_period_m], axis=-1).reshape(-1, 2)
    faces = []
    for i in range(n):
        for j in range(n):
            a, b, c, d = i * (n + 1) + j, i * (n + 1) + j + 1, (i + 1) * (n + 1) + j, (i + 1) * (n + 1) + j + 1
            faces.append((a, b, d))
            faces.append((a, d, c))
    return verts, np.asarray(faces, dtype=np.int64), uv
