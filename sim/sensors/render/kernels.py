"""Per-pixel loops of the camera chain and of the fast background, compiled with numba.

Each is one pass over a frame where the OpenCV formulation took several (a 1280 x 960
float32 pass costs ~0.4 ms here, and the sensor stage took six of them plus copies):

* :func:`sensor_u8`: gain map, photon-transfer noise, offset map, rounding and saturation
  (the arithmetic of :meth:`sim.sensors.render.effects.CameraChain.sensor`, in float32 and in
  the same order, so that it gives the same bytes);
* :func:`compose_sky`: the rendered frame's ground and haze, and where the draw left a pixel
  empty (0) the sky sampled bilinearly from a wider key frame through a homography
  (sim/sensors/render/renderer.py, "Fast path"); :func:`sky_fill` computes those samples for
  the first rows ahead, in another thread while the ground is drawn.

Compiled on first use (about 2 s) and cached beside this module (``__pycache__``), so a
worker process pays it once. No threads of their own (numba's ``parallel`` measured a small gain and a loss under
load, docs/rendering.md); ``nogil``, so a caller's thread may run one beside a GL draw.
"""

from __future__ import annotations

import numpy as np

__all__ = ["sensor_u8", "compose_sky", "sky_fill", "warm_up"]

_JIT: dict = {}


def _compiled():
    if _JIT:
        return _JIT
    import numba as nb

    @nb.njit(cache=True, nogil=True)
    def _sensor(signal, gain, offset, noise, dy, dx, inv_k, read_var, gamma_inv, scale, out):
        h, w = signal.shape
        use_noise = noise.shape[0] > 0
        linear = gamma_inv == np.float32(1.0)
        zero = np.float32(0.0)
        inv255 = np.float32(1.0 / 255.0)
        f255 = np.float32(255.0)
        scaled = scale != np.float32(1.0)
        for r in range(h):
            for c in range(w):
                if scaled:
                    s = scale * signal[r, c] * gain[r, c]
                else:
                    s = signal[r, c] * gain[r, c]
                o = offset[r, c]
                if use_noise:
                    sig = np.sqrt(s * inv_k + s * zero + read_var)
                    o = noise[r + dy, c + dx] * sig + o
                x = s + o
                if not linear:
                    x = max(x, zero)
                    x = (x * inv255) ** gamma_inv * f255
                x = np.rint(x)
                if x < 0.0:
                    x = 0.0
                elif x > 255.0:
                    x = 255.0
                out[r, c] = np.uint8(x)

    @nb.njit(inline="always")
    def _row_terms(hm, r):
        """The homography's terms of image row r (the column-independent part of hm @ (c, r, 1))."""
        return hm[0, 1] * r + hm[0, 2], hm[1, 1] * r + hm[1, 2], hm[2, 1] * r + hm[2, 2]

    @nb.njit(inline="always")
    def _bilinear(key, hm, x0, y0, z0, c):
        """The key's bilinear sample at hm @ (c, r, 1), with the row's terms x0, y0, z0."""
        iz = 1.0 / (z0 + hm[2, 0] * c)
        x = (x0 + hm[0, 0] * c) * iz
        y = (y0 + hm[1, 0] * c) * iz
        xi = int(x)
        yi = int(y)
        fx = np.float32(x - xi)
        fy = np.float32(y - yi)
        a = np.float32(key[yi, xi])
        b = np.float32(key[yi, xi + 1])
        cc = np.float32(key[yi + 1, xi])
        d = np.float32(key[yi + 1, xi + 1])
        top = a + (b - a) * fx
        bot = cc + (d - cc) * fx
        return np.uint8(np.rint(top + (bot - top) * fy))

    @nb.njit(cache=True, nogil=True)
    def _compose(lower, key, hm, fill, fill_rows, out):
        h, w = lower.shape
        for r in range(h):
            x0, y0, z0 = _row_terms(hm, r)
            for c in range(w):
                v = lower[r, c]
                if v != 0:
                    out[r, c] = v
                elif r < fill_rows:
                    out[r, c] = fill[r, c]
                else:
                    out[r, c] = _bilinear(key, hm, x0, y0, z0, c)

    @nb.njit(cache=True, nogil=True)
    def _fill(key, hm, out):
        rows, w = out.shape
        for r in range(rows):
            x0, y0, z0 = _row_terms(hm, r)
            for c in range(w):
                out[r, c] = _bilinear(key, hm, x0, y0, z0, c)

    _JIT.update(sensor=_sensor, compose=_compose, fill=_fill)
    return _JIT


_NO_NOISE = np.zeros((0, 0), dtype=np.float32)
_NO_FILL = np.zeros((0, 0), dtype=np.uint8)


def sensor_u8(signal: np.ndarray, gain: np.ndarray, offset: np.ndarray, noise: np.ndarray | None, dy: int, dx: int,
              e_per_dn: float, read_noise_e: float, tone_gamma: float, exposure_scale: float = 1.0) -> np.ndarray:
    """The delivered 8-bit frame from the signal on the sensor (float32 DN at unit gain):
    ``s = exposure_scale x signal x gain``; with ``noise`` (a standard-normal float32 field, read at offset
    (dy, dx)) plus ``noise x sqrt(s / K + (sigma_read / K)^2)``; plus ``offset``; the tone
    curve 255 (x / 255)^(1 / gamma) (gamma 1: none); rounded half to even and saturated."""
    out = np.empty(signal.shape, dtype=np.uint8)
    k = float(e_per_dn)
    _compiled()["sensor"](
        np.ascontiguousarray(signal, dtype=np.float32), gain, offset, _NO_NOISE if noise is None else noise, int(dy), int(dx),
        np.float32(1.0 / k), np.float32((read_noise_e / k) ** 2), np.float32(1.0 / tone_gamma), np.float32(exposure_scale), out,
    )
    return out


def compose_sky(lower: np.ndarray, key: np.ndarray, hm: np.ndarray, fill: np.ndarray | None = None) -> np.ndarray:
    """``lower`` (uint8, 0 where the draw covered nothing) with its empty pixels filled from
    ``key`` (uint8) at ``hm`` @ (col, row, 1) (bilinear, rounded). The caller guarantees that
    every such position lies inside ``key`` with a pixel to spare. ``fill``: the first rows'
    samples already computed (:func:`sky_fill` with the same key and map), taken from there."""
    out = np.empty_like(lower)
    if fill is None:
        fill = _NO_FILL
    _compiled()["compose"](lower, key, np.ascontiguousarray(hm, dtype=np.float64), fill, int(fill.shape[0]), out)
    return out


def sky_fill(key: np.ndarray, hm: np.ndarray, rows: int, width: int) -> np.ndarray:
    """The key's bilinear samples of :func:`compose_sky` for every pixel of the first ``rows``
    rows (the same arithmetic, so the same bytes): computed while the ground is drawn (it
    releases the GIL), for :func:`compose_sky`'s ``fill``."""
    out = np.empty((max(int(rows), 0), int(width)), dtype=np.uint8)
    if out.size:
        _compiled()["fill"](key, np.ascontiguousarray(hm, dtype=np.float64), out)
    return out


def warm_up() -> None:
    """Compile (or load from the cache) both passes for the frame types, so that the first
    frame of an encounter does not pay for it."""
    z = np.zeros((4, 4), np.float32)
    sensor_u8(z, z, z, z, 0, 0, 24.7, 4.0, 1.0)
    sensor_u8(z, z, z, None, 0, 0, 24.7, 4.0, 1.0, 1.1)
    key = np.ones((4, 4), np.uint8)
    compose_sky(np.zeros((2, 2), np.uint8), key, np.eye(3), sky_fill(key, np.eye(3), 1, 2))
    compose_sky(np.zeros((2, 2), np.uint8), key, np.eye(3))
