"""The rendered world: sky, horizon, ground, clouds, sun and the intruder's shade.

Pure numpy here (textures and geometry arrays); sim/sensors/render/renderer.py turns them into pyrender
objects. Grey levels are display values in [0, 1] (255 = the sensor's white before the
sensor effects): the fast renderer writes them unchanged, the lit reference renderer
reproduces them up to its gamma and MSAA.

Geometry, in a NED frame centred on the camera (the renderer draws camera-relative so that
float32 keeps millimetres):

* the earth is a sphere of radius ``EARTH_RADIUS_M`` (sim/core/camera.py): seen from a height h the
  visible horizon lies ``visible_horizon_dip_rad(h)`` = arccos(R / (R + h)) below the
  horizontal (0.35 deg, about 6 px at f = 997.3 px, at 120 m), so an aircraft at the own
  altitude is seen against the sky, a few pixels above the ground;
* the sky is a textured upper hemisphere of radius ``dome_radius_m`` centred on the camera
  (it is at infinity: it moves with the camera), continued below the horizontal by a skirt
  in the horizon's shade down to ``SKY_SKIRT_DEG``. Its texture is equirectangular in
  (azimuth from north, elevation), with a zenith-to-horizon gradient, a glow around the sun
  and optional seeded clouds;
* a lower hemisphere in the ground's far-field shade (the "haze", radius
  ``HAZE_RADIUS_FRAC * dome_radius_m``) closes the view below the horizon. The renderer moves
  it down by ``r tan(dip)`` every frame (:func:`haze_offset_m`), so that its rim lies exactly
  at the visible horizon's dip for the camera's height, whatever the height; it is drawn in
  front of the sky skirt;
* the ground is a textured spherical cap (:func:`ground_cap`, radius ``ground_extent_m``,
  vertices on the sphere: drop R - sqrt(R^2 - rho^2) ~ rho^2 / (2 R)) whose top the renderer
  puts under the camera at the terrain (NED z = 0) every frame (:func:`ground_pose`). Its
  texture is fixed in the world (it does not swim as the aircraft moves): the cap is centred on
  the camera's position snapped to the texture period, and tilted by the tiny angle (< 1e-4
  rad) that makes the sphere's top lie exactly under the camera. Being on the sphere, the cap
  never rises above the visible horizon: where it ends short of the horizon distance
  sqrt(2 h R) (above ~70 m for the default 30 km), the haze fills the last pixels up to the
  horizon, as the far ground is drawn in its mean shade by the mipmaps anyway.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import cv2
import numpy as np

from sim.core.camera import EARTH_RADIUS_M, visible_horizon_dip_rad
from sim.core.config import spec

__all__ = [
    "SceneConfig",
    "smooth_periodic",
    "Daylight",
    "daylight",
    "sky_luminance_kcd",
    "face_luminance_kcd",
    "lambertian_luminance_kcd",
    "lambertian_illuminances_klx",
    "haze_transmittance",
    "haze_texture",
    "KOSCHMIEDER",
    "sky_texture",
    "ground_texture",
    "hemisphere",
    "ground_cap",
    "ground_pose",
    "haze_offset_m",
    "sun_direction_ned",
    "SKY_SKIRT_DEG",
    "HAZE_RADIUS_FRAC",
]

#: The sky dome continues below the horizontal down to this elevation (the horizon's shade):
#: the visible horizon dips below the horizontal, 1.76 deg at 3000 m (the highest scenario
#: altitude), 3 deg at 8.7 km.
SKY_SKIRT_DEG = 3.0
#: The haze hemisphere's radius relative to the sky dome's: in front of the sky skirt by far
#: more than the depth buffer's resolution there (~0.4 km at 40 km).
HAZE_RADIUS_FRAC = 0.9


#: Extraterrestrial solar illuminance, klx (IES Lighting Handbook daylight model, E_xt;
#: the solar constant of 127.5 klx without the +-3.3 % annual eccentricity).
SOLAR_ILLUMINANCE_XT_KLX = 127.5
#: Koschmieder's constant: the meteorological optical range V is the distance at which the
#: contrast of a black object against the horizon sky falls to 2 % (-ln 0.02 = 3.912).
KOSCHMIEDER = -math.log(0.02)

#: CIE standard general sky (CIE S 011/E:2003, ISO 15469): gradation (a, b) and scattering
#: indicatrix (c, d, e) parameters of the sky types offered. 1: standard overcast (steep
#: gradation, no sun azimuth dependence), 12: CIE standard clear sky, low turbidity,
#: 13: CIE standard clear sky, polluted atmosphere.
CIE_SKY_TYPES = {
    1: (4.0, -0.70, 0.0, -1.0, 0.0),
    12: (-1.0, -0.32, 10.0, -3.0, 0.45),
    13: (-1.0, -0.32, 16.0, -3.0, 0.30),
}
#: IES daylight model (IES Lighting Handbook): direct normal E_dn = E_xt exp(-c m), horizontal
#: sky (diffuse) E_dh = A + B sin(alpha)^C klx, by sky condition.
IES_SKY_CONDITIONS = {
    "clear": {"c": 0.21, "A": 0.8, "B": 15.5, "C": 0.5},
    "partly_cloudy": {"c": 0.80, "A": 0.3, "B": 45.0, "C": 1.0},
    "overcast": {"c": None, "A": 0.3, "B": 21.0, "C": 1.0},
}


@dataclass(frozen=True)
class SceneConfig:
    """The ``[scene]`` section: sun, sky, atmosphere, clouds, ground and intruder surfaces.

    Radiometric: the sky's luminance distribution is a CIE standard general sky scaled to the
    IES daylight model's horizontal sky illuminance for the sun elevation; the intruder's
    faces are Lambertian with the albedo of their part, lit by the sun, the sky and the
    ground; the atmosphere between the camera and the intruder follows Koschmieder's law for
    the visibility. docs/camera.md gives every default's source or reasoning.
    """

    #: Named weather (``[scene] preset = "hazy"``): these keys unless the section gives them.
    #: clear: the defaults (20 km visibility, CIE type 12, no cloud). broken_clouds: METAR
    #: "broken", 5-7 oktas (cover 0.75), the IES partly-cloudy illuminance, 15 km under the cloud
    #: deck. hazy: 5 km visibility (haze is reported from 5 km down, WMO), CIE type 13 (clear sky
    #: of a turbid, polluted atmosphere). docs/camera.md.
    PRESETS: ClassVar[dict] = {
        "clear": {"sky_condition": "clear", "cie_sky_type": 12, "visibility_km": 20.0, "cloud_cover": 0.0},
        "broken_clouds": {"sky_condition": "partly_cloudy", "cie_sky_type": 12, "visibility_km": 15.0, "cloud_cover": 0.75},
        "hazy": {"sky_condition": "clear", "cie_sky_type": 13, "visibility_km": 5.0, "cloud_cover": 0.0},
    }

    preset: str | None = spec(None, choices=("clear", "broken_clouds", "hazy"), doc="named weather; keys given beside it win")
    sun_azimuth_deg: float = spec(90.0, ge=-360.0, le=360.0, doc="from north, clockwise; default: abeam of the northbound tracks, on the intruder's side")
    sun_elevation_deg: float = spec(45.0, ge=2.0, le=90.0, doc="daylight only: the IES model is fitted above a few degrees")
    sky_condition: str = spec("clear", choices=tuple(IES_SKY_CONDITIONS), doc="IES daylight model: sets the sun and sky illuminance")
    cie_sky_type: int = spec(12, choices=tuple(CIE_SKY_TYPES), doc="CIE standard general sky: luminance distribution")
    visibility_km: float = spec(20.0, gt=0.05, le=1.0e5, doc="meteorological optical range (2 % contrast distance); 1e5: no haze")
    ground_albedo: float = spec(0.15, ge=0.0, le=1.0, doc="diffuse reflectance of the ground (fields, grass)")
    ground_texture_contrast: float = spec(0.35, ge=0.0, le=1.0, doc="relative amplitude of the ground texture")
    ground_texture_period_m: float = spec(800.0, gt=1.0, doc="the texture repeats every this many metres")
    ground_extent_m: float = spec(30000.0, gt=100.0, le=1.0e6, doc="radius of the textured ground cap (the haze continues it to the horizon)")
    cloud_cover: float = spec(0.0, ge=0.0, le=1.0, doc="fraction of the sky covered by clouds (0: clear)")
    cloud_albedo: float = spec(0.6, ge=0.0, le=1.0, doc="cloud luminance = albedo x global illuminance / pi")
    cloud_shading_contrast: float = spec(0.4, ge=0.0, le=1.0, doc="rms of the cloud luminance's natural log (dark bases, bright tops)")
    cloud_softness: float = spec(0.08, ge=0.0, le=1.0, doc="width of the cloud edges in noise units")
    cloud_scale_deg: float = spec(25.0, gt=0.5, le=180.0, doc="typical cloud size")
    cloud_seed: int = spec(0, ge=0)
    cloud_edge_smoothing_deg: float = spec(0.3, ge=0.0, le=10.0, doc="Gaussian sigma of the cloud edges: the last optical depths of a cloud's rim (docs/camera.md)")
    cloud_shading_smoothing_deg: float = spec(1.5, ge=0.0, le=20.0, doc="Gaussian sigma of the cloud shading: radiative smoothing below the photon diffusion scale")
    intruder_albedo_scale: float = spec(1.0, ge=0.0, le=1.5, doc="multiplies the per-part albedo of the airframe file")
    intruder_shading: str = spec("lambert", choices=("lambert", "uniform"), doc="uniform: every face at intruder_uniform_rel (geometry checks)")
    intruder_uniform_rel: float = spec(0.2, ge=0.0, le=2.0, doc="uniform shading: luminance relative to the metered horizon sky")
    sky_texture_width_px: int = spec(4096, ge=256, le=16384, doc="equirectangular sky texture width (360 deg)")
    dome_radius_m: float = spec(40000.0, gt=1000.0)

    def validate(self) -> None:
        if self.dome_radius_m * HAZE_RADIUS_FRAC <= self.ground_extent_m * 1.05:
            raise ValueError(
                f"dome_radius_m: must exceed ground_extent_m / {HAZE_RADIUS_FRAC} by 5 % "
                "(the haze and the sky must lie behind the ground)"
            )




def sun_direction_ned(cfg: SceneConfig) -> np.ndarray:
    """Unit vector towards the sun, NED."""
    az, el = math.radians(cfg.sun_azimuth_deg), math.radians(cfg.sun_elevation_deg)
    return np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), -math.sin(el)])


def haze_transmittance(distance_m, visibility_km: float):
    """Koschmieder: the fraction of an object's radiance that survives ``distance_m`` of a
    homogeneous atmosphere of meteorological optical range ``visibility_km``,
    exp(-3.912 d / V). The rest is replaced by the air light, whose limit over a long path is
    the background sky: so a contrast against that sky falls as this transmittance."""
    return np.exp(-KOSCHMIEDER * np.asarray(distance_m, dtype=float) / (visibility_km * 1000.0))


class _FloatMath:
    """The functions the sky model takes from numpy, for the Python floats of one direction:
    math's (C's libm), a fraction of numpy's per-call cost on a scalar. The formulas below are
    written once and run on either (``xp``); on floats the operations are those numpy applies
    to a 0-d operand (``** 2`` is C's pow in both), and where numpy's own transcendental loops
    are libm's (as on x86-64 without AVX-512) the values are the same to the bit."""

    cos = staticmethod(math.cos)
    exp = staticmethod(math.exp)
    arccos = staticmethod(math.acos)
    maximum = staticmethod(max)  # NaN aside (the directions are finite): np.maximum's value
    minimum = staticmethod(min)


def _cie_gradation(coeffs, z, xp=np):
    """CIE gradation function phi(Z) of the sky type's coefficients (a, b, c, d, e)."""
    a, b = coeffs[0], coeffs[1]
    cz = xp.cos(z)
    return 1.0 + a * xp.exp(b / xp.maximum(cz, 1e-6))


def _cie_indicatrix(coeffs, x, xp=np):
    """CIE scattering indicatrix f(chi) of the sky type's coefficients (a, b, c, d, e)."""
    c, d, e = coeffs[2], coeffs[3], coeffs[4]
    return 1.0 + c * (xp.exp(d * x) - math.exp(d * math.pi / 2)) + e * xp.cos(x) ** 2


@dataclass(frozen=True)
class _SkyConstants:
    """What the clear-sky model needs of a scene configuration and does not change with the
    direction: the sun's direction (read-only), the CIE coefficients, the zenith's
    f(Z_sun) phi(0) normaliser."""

    cfg: SceneConfig
    sun_ned: np.ndarray
    coeffs: tuple
    norm: float


#: id(cfg) -> _SkyConstants of the few scene configurations in use (SceneConfig is frozen:
#: the same object gives the same constants; the entry keeps its object, so the id is its own).
_SKY_CONSTANTS: dict[int, _SkyConstants] = {}


def _sky_constants(cfg: SceneConfig) -> _SkyConstants:
    """The :class:`_SkyConstants` of ``cfg``, computed once per configuration object (every
    frame asks for them, per direction: the sky test, the intruder's contrast)."""
    k = _SKY_CONSTANTS.get(id(cfg))
    if k is None or k.cfg is not cfg:
        sun = sun_direction_ned(cfg)
        sun.flags.writeable = False
        coeffs = CIE_SKY_TYPES[cfg.cie_sky_type]
        zs = math.pi / 2 - math.radians(cfg.sun_elevation_deg)
        k = _SkyConstants(cfg, sun, coeffs, _cie_indicatrix(coeffs, zs) * float(_cie_gradation(coeffs, 0.0)))
        if len(_SKY_CONSTANTS) >= 16:
            _SKY_CONSTANTS.clear()
        _SKY_CONSTANTS[id(cfg)] = k
    return k


def _cie_relative(cfg: SceneConfig, zenith_rad, chi_rad, xp=np):
    """CIE general sky luminance relative to the zenith's, at zenith angle Z and angular
    distance chi from the sun."""
    k = _sky_constants(cfg)
    return _cie_indicatrix(k.coeffs, chi_rad, xp) * _cie_gradation(k.coeffs, zenith_rad, xp) / k.norm


@dataclass(frozen=True)
class Daylight:
    """Illuminances (klx) and luminances (kcd/m^2) of a scene, from :func:`daylight`."""

    direct_normal_klx: float
    diffuse_horizontal_klx: float
    global_horizontal_klx: float
    zenith_kcd: float
    ground_kcd: float
    horizon_mean_kcd: float


def sky_luminance_kcd(cfg: SceneConfig, zenith_kcd: float, dirs_ned) -> np.ndarray:
    """Clear-sky luminance (kcd/m^2) in the unit directions ``dirs_ned`` (..., 3), a scalar for
    one direction (3,); directions below the horizontal take the horizon's value (the air light
    of a long horizontal path)."""
    # The clips are np.minimum(np.maximum(...)) and the norm np.linalg.norm's own sum of
    # squares, without the per-call wrappers (a frame asks for one direction at a time). The
    # clips' values are np.clip's (NaN propagates in both); only the sign of a zero 'up' may
    # differ, which arccos and the sum of dd @ s do not see.
    d = np.asarray(dirs_ned, dtype=float)
    if d.shape == (3,):
        # One direction (each frame's line of sight to the intruder): the same steps on its
        # three floats (_FloatMath); the sums are numpy's for three terms, left to right.
        dx, dy, dz = d.tolist()
        up = min(max(-dz, 0.0), 1.0)
        s0, s1, s2 = _sky_constants(cfg).sun_ned.tolist()
        nrm = max(math.sqrt(dx * dx + dy * dy + up * up), 1e-12)
        dx, dy, dn = dx / nrm, dy / nrm, -up / nrm
        cos_chi = dx * s0 + dy * s1 + dn * s2
        return zenith_kcd * _cie_relative(cfg, math.acos(up), math.acos(min(max(cos_chi, -1.0), 1.0)), _FloatMath)
    up = np.minimum(np.maximum(-d[..., 2], 0.0), 1.0)
    z = np.arccos(up)
    s = _sky_constants(cfg).sun_ned
    # The angular distance from the sun, of the direction raised onto the horizon if below.
    dd = d.copy()
    dd[..., 2] = -up
    dd /= np.maximum(np.sqrt(np.add.reduce(dd * dd, axis=-1, keepdims=True)), 1e-12)
    chi = np.arccos(np.minimum(np.maximum(dd @ s, -1.0), 1.0))
    return zenith_kcd * _cie_relative(cfg, z, chi)


def daylight(cfg: SceneConfig) -> Daylight:
    """The scene's illuminances and reference luminances: IES daylight model for the sun
    elevation and sky condition; the CIE sky's zenith luminance scaled so that its integral
    over the hemisphere (cos-weighted) is the model's horizontal sky illuminance."""
    cond = IES_SKY_CONDITIONS[cfg.sky_condition]
    alpha = math.radians(cfg.sun_elevation_deg)
    sin_a = math.sin(alpha)
    if cond["c"] is None:
        e_dn = 0.0
    else:
        # Air mass of Kasten and Young (1989).
        m = 1.0 / (sin_a + 0.50572 * (cfg.sun_elevation_deg + 6.07995) ** -1.6364)
        e_dn = SOLAR_ILLUMINANCE_XT_KLX * math.exp(-cond["c"] * m)
    e_dh = cond["A"] + cond["B"] * sin_a ** cond["C"]
    e_gh = e_dn * sin_a + e_dh
    # Integrate the relative CIE sky over the upper hemisphere (midpoint rule, 0.5 deg).
    n_el, n_az = 180, 360
    el = (np.arange(n_el) + 0.5) / n_el * (math.pi / 2)
    az = (np.arange(n_az) + 0.5) / n_az * (2 * math.pi)
    E, A = np.meshgrid(el, az, indexing="ij")
    dirs = np.stack([np.cos(E) * np.cos(A), np.cos(E) * np.sin(A), -np.sin(E)], axis=-1)
    rel = sky_luminance_kcd(cfg, 1.0, dirs)
    d_omega = np.cos(E) * (math.pi / 2 / n_el) * (2 * math.pi / n_az)
    integral = float((rel * np.sin(E) * d_omega).sum())
    l_z = e_dh / integral
    # The metered horizon sky: mean over azimuth between 0 and 10 deg elevation.
    band = E < math.radians(10.0)
    horizon = float((rel * l_z)[band].mean())
    return Daylight(e_dn, e_dh, e_gh, l_z, cfg.ground_albedo * e_gh / math.pi, horizon)


def face_luminance_kcd(cfg: SceneConfig, light: Daylight, normals_ned, albedo) -> np.ndarray:
    """Lambertian luminance (kcd/m^2) of faces with unit outward normals ``normals_ned``
    (N, 3) and diffuse ``albedo`` (N,): the sun (direct normal illuminance times the cosine,
    zero on the shadowed side), the sky and the ground as isotropic hemispheres seen in the
    proportions (1 +- n.up) / 2 of the face's tilt. Self-shadowing between parts is not
    modelled (the underside of a high wing is already fully shadowed by its own facing)."""
    n = np.asarray(normals_ned, dtype=float)
    s = _sky_constants(cfg).sun_ned
    return lambertian_luminance_kcd(n @ s, -n[:, 2], np.asarray(albedo, dtype=float), *lambertian_illuminances_klx(cfg, light))


def lambertian_illuminances_klx(cfg: SceneConfig, light: Daylight) -> tuple[float, float, float]:
    """The illuminances (klx) :func:`lambertian_luminance_kcd` takes for a scene: the sun's
    direct normal one, half the sky's diffuse horizontal one, and half the ground's (its albedo
    times the global horizontal illuminance)."""
    return light.direct_normal_klx, light.diffuse_horizontal_klx * 0.5, cfg.ground_albedo * light.global_horizontal_klx * 0.5


def lambertian_luminance_kcd(n_dot_sun, n_up, albedo, direct_normal_klx: float, diffuse_half_klx: float, ground_half_klx: float):
    """:func:`face_luminance_kcd`'s formula from a face's cosine to the sun ``n_dot_sun``, its
    normal's up component ``n_up`` and its ``albedo``: numpy arrays, or floats (the intruder's
    contrast compiles this function with numba, sim/sensors/appearance_kernel.py). The
    illuminances are :func:`lambertian_illuminances_klx`'s."""
    e = direct_normal_klx * np.maximum(n_dot_sun, 0.0)  # = np.clip(n @ s, 0.0, None)
    e = e + diffuse_half_klx * (1.0 + n_up) + ground_half_klx * (1.0 - n_up)
    return albedo * e / math.pi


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


def smooth_periodic(field_: np.ndarray, sigma_px: float) -> np.ndarray:
    """A Gaussian blur of ``sigma_px`` texels of an equirectangular field: periodic in azimuth
    (columns), mirrored at the zenith and horizon rows. Texels, not angles: near the horizon,
    where the cameras look, a texel spans the same angle both ways."""
    if sigma_px <= 0.0:
        return field_
    r = int(math.ceil(4.0 * sigma_px))
    padded = np.pad(field_.astype(np.float32), ((r, r), (r, r)), mode="wrap")
    padded[:r] = padded[2 * r - 1 : r - 1 : -1]
    padded[-r:] = padded[-r - 1 : -2 * r - 1 : -1]
    out = cv2.GaussianBlur(padded, (2 * r + 1, 2 * r + 1), sigma_px, borderType=cv2.BORDER_REPLICATE)
    return out[r:-r, r:-r].astype(np.float64)


def sky_texture(cfg: SceneConfig, full_scale_kcd: float) -> np.ndarray:
    """The equirectangular sky texture, (H, W) uint8, W covering 360 deg of azimuth from
    north and H covering elevations 90 deg (row 0) down to 0 deg (last row): luminance in
    units of ``full_scale_kcd`` = 255 (the sensor's full scale at the scene's exposure),
    saturated above (the sun's aureole can exceed it, as on the real sensor)."""
    w = int(cfg.sky_texture_width_px)
    h = w // 4
    el = (1.0 - (np.arange(h) + 0.5) / h) * (math.pi / 2)
    az = (np.arange(w) + 0.5) / w * 2 * math.pi
    light = daylight(cfg)
    E, A = np.meshgrid(el, az, indexing="ij")
    dirs = np.stack([np.cos(E) * np.cos(A), np.cos(E) * np.sin(A), -np.sin(E)], axis=-1)
    sky = sky_luminance_kcd(cfg, light.zenith_kcd, dirs)
    if cfg.cloud_cover > 0.0:
        rng = np.random.default_rng(np.random.SeedSequence([cfg.cloud_seed, 0xC10D]))
        px_per_deg = w / 360.0
        scale = cfg.cloud_scale_deg * px_per_deg
        # The spectrum rolls off at the cloud size (k = 1 at a wavelength of cloud_scale_deg):
        # whole clouds of that size with fractal edges.
        n = _periodic_noise((h, w), (scale, scale), rng)
        # Threshold at the quantile that leaves the requested cover, soft edges either side.
        thr = float(np.quantile(n, 1.0 - cfg.cloud_cover)) if cfg.cloud_cover < 1.0 else -np.inf
        soft = max(cfg.cloud_softness, 1e-6)
        alpha = np.clip((n - thr) / soft, 0.0, 1.0)
        alpha = alpha * alpha * (3.0 - 2.0 * alpha)
        # A cloud's rim is not a step: its radiance falls over the last optical depths (tens of
        # metres), which also closes the texel-sized holes and islands a thresholded fractal
        # field leaves (point-like "objects" no real cloud shows).
        alpha = smooth_periodic(alpha, cfg.cloud_edge_smoothing_deg * px_per_deg)
        # Clouds lie nearer the horizon in perspective; fade them out in the last degree so
        # the horizon edge itself stays the sky/ground edge.
        alpha = alpha * np.clip(np.degrees(el)[:, None] / 1.0, 0.0, 1.0)
        # Cloud luminance: a diffuse reflector of the global illuminance, shaded by a second noise
        # field of the clouds' own scale, log-normally (sunlit tops brighter, bases darker than
        # the clear sky; never the black specks a clipped linear shading gives).
        shade = _periodic_noise((h, w), (0.5 * scale, 0.5 * scale), rng)
        # Radiative smoothing: photons diffusing through the cloud smooth its radiance below a
        # scale of a few hundred metres, so the shading has no fine texture; renormalised so
        # cloud_shading_contrast stays the rms of the log luminance.
        shade = smooth_periodic(shade, cfg.cloud_shading_smoothing_deg * px_per_deg)
        shade = (shade - shade.mean()) / (shade.std() + 1e-12)
        cloud = cfg.cloud_albedo * light.global_horizontal_klx / math.pi * np.exp(cfg.cloud_shading_contrast * shade)
        sky = sky * (1.0 - alpha) + cloud * alpha
    return np.clip(np.rint(sky / full_scale_kcd * 255.0), 0, 255).astype(np.uint8)


def haze_texture(cfg: SceneConfig, light: Daylight, sky_tex: np.ndarray, full_scale_kcd: float) -> np.ndarray:
    """The far ground's texture for the haze hemisphere, (4, W) uint8, u = azimuth like the
    sky's: the ground at the cap's rim (``ground_extent_m``) seen through the haze, i.e. the
    ground's luminance times the transmittance plus the horizon sky of that azimuth (the sky
    texture's last row) times the rest. It fills the last pixels before the visible horizon."""
    tau = float(haze_transmittance(cfg.ground_extent_m, cfg.visibility_km))
    row = light.ground_kcd / full_scale_kcd * 255.0 * tau + sky_tex[-1].astype(np.float64) * (1.0 - tau)
    return np.repeat(np.clip(np.rint(row), 0, 255).astype(np.uint8)[None, :], 4, axis=0)


def ground_texture(cfg: SceneConfig, full_scale_kcd: float, size_px: int = 1024) -> np.ndarray:
    """A seamless procedural ground texture, (size, size) uint8 in units of
    ``full_scale_kcd`` = 255, mean the ground's luminance (albedo x global illuminance / pi).
    The near ground is drawn without haze (it only matters below the masked horizon)."""
    rng = np.random.default_rng(np.random.SeedSequence([cfg.cloud_seed, 0x6A0D]))
    n = _periodic_noise((size_px, size_px), (size_px / 24.0, size_px / 24.0), rng)
    # Fields: a few flat patches with sharper borders, plus fine grain.
    patches = np.tanh(1.5 * n)
    grain = rng.standard_normal((size_px, size_px)) * 0.25
    t = patches + grain
    t = t / (np.abs(t).max() + 1e-12)
    g = daylight(cfg).ground_kcd / full_scale_kcd * (1.0 + cfg.ground_texture_contrast * t)
    return np.clip(np.rint(g * 255.0), 0, 255).astype(np.uint8)


def hemisphere(
    radius_m: float, upper: bool, n_az: int = 128, n_el: int = 32, skirt_deg: float = 0.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A UV-mapped hemisphere centred on the origin (NED, m): vertices (N, 3), faces (M, 3),
    uv (N, 2) with u = azimuth / 360 deg, v = elevation / 90 deg (upper) or its magnitude
    (lower). The rim ring lies exactly at zero elevation. ``skirt_deg`` > 0 continues it past
    the rim by a band down to (upper) or up to (lower) that elevation, with v = 0 (the rim's
    texture row)."""
    az = np.linspace(0.0, 2 * math.pi, n_az + 1)
    el = np.linspace(0.0, math.pi / 2, n_el + 1)
    # Denser rings near the horizon, where the camera looks.
    el = (math.pi / 2) * (el / (math.pi / 2)) ** 1.6
    v = el / (math.pi / 2)
    if skirt_deg > 0.0:
        el = np.concatenate([[-math.radians(skirt_deg)], el])
        v = np.concatenate([[0.0], v])
    sgn = -1.0 if upper else 1.0
    A, E = np.meshgrid(az, el)
    _, V = np.meshgrid(az, v)
    verts = np.stack([np.cos(E) * np.cos(A), np.cos(E) * np.sin(A), sgn * np.sin(E)], axis=-1).reshape(-1, 3) * radius_m
    uv = np.stack([A / (2 * math.pi), V], axis=-1).reshape(-1, 2)
    return verts, _grid_faces(len(el) - 1, n_az), uv


def _grid_faces(n_rows: int, n_cols: int) -> np.ndarray:
    """Two triangles per cell of an (n_rows + 1) x (n_cols + 1) vertex grid, row-major."""
    i, j = np.meshgrid(np.arange(n_rows), np.arange(n_cols), indexing="ij")
    row = n_cols + 1
    a = (i * row + j).ravel()
    b, c, d = a + 1, a + row, a + row + 1
    return np.stack([np.stack([a, b, d], axis=1), np.stack([a, d, c], axis=1)], axis=1).reshape(-1, 3).astype(np.int64)


def _cap_radii(extent_m: float, n_rings: int) -> np.ndarray:
    # Quadratic spacing: 300 m for the first ring of the default 30 km cap, 5.7 km at its rim.
    # The silhouette of an inscribed polyhedral cap lies on its vertex rings; between rings of
    # spacing D at distance rho it is low by at most about h D^2 / (4 rho^3), which with this
    # spacing is extent / (2 R n_rings^2) wherever the cap reaches the horizon (2.4e-5 rad,
    # 0.02 px, for the default), whatever the height.
    return extent_m * (np.arange(n_rings + 1) / n_rings) ** 2


def ground_cap(cfg: SceneConfig, n_az: int = 32, n_rings: int = 10) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The ground: a polar mesh of the spherical earth (radius ``EARTH_RADIUS_M``) out to the
    horizontal distance ``ground_extent_m`` from its top, which is the local frame's origin
    (NED axes, z down: vertex drop R - sqrt(R^2 - rho^2) ~ rho^2 / (2 R), 70 m at 30 km).
    The uv are the local (E, N) over ``ground_texture_period_m``, so a cap whose top is placed
    at a multiple of the period (:func:`ground_pose`) shows the world-fixed texture.
    ``n_az`` segments per ring: the chords of a ring lie inside the circle by 1 - cos(pi /
    n_az), so where the cap's rim is the horizon (below ~70 m) it is low by that fraction of
    the dip: 0.5 %, 0.02 px, for 32. The cap is inscribed in the sphere: it never rises above
    the visible horizon. Coarser is cheaper on llvmpipe, where every triangle in view costs: the
    whole scene with a 32 x 10 cap renders 0.2-0.5 ms slower than the former flat 16 x 16 grid,
    with 96 x 24 about 2 ms slower.
    Returns vertices (N, 3), faces, uv."""
    r_e = EARTH_RADIUS_M
    rho = _cap_radii(cfg.ground_extent_m, n_rings)
    az = np.linspace(0.0, 2 * math.pi, n_az + 1)
    R, A = np.meshgrid(rho, az, indexing="ij")
    drop = R * R / (r_e + np.sqrt(r_e * r_e - R * R))  # = R_e - sqrt(R_e^2 - rho^2), without cancellation
    verts = np.stack([R * np.cos(A), R * np.sin(A), drop], axis=-1).reshape(-1, 3)
    uv = np.stack([verts[:, 1], verts[:, 0]], axis=-1) / cfg.ground_texture_period_m
    faces = _grid_faces(n_rings, n_az)
    # The first row of cells has a degenerate edge at the centre: keep its non-degenerate half.
    first = n_az
    faces = np.concatenate([faces[1 : 2 * first : 2], faces[2 * first :]])
    return verts, faces, uv


def ground_pose(cfg: SceneConfig, camera_pos_ned_m) -> np.ndarray:
    """4x4 pose of the :func:`ground_cap` mesh in the camera-centred NED frame of a camera at
    ``camera_pos_ned_m``: the cap's local origin at the camera's horizontal position snapped to
    the texture period (so its uv repeat the world-fixed texture), tilted by the angle between
    the sphere's normal at the camera's foot and the vertical (|offset| / R < 1e-4 rad) so that
    the sphere's top is exactly under the camera at the terrain (NED z = 0). The camera then
    sees the sphere from its height above the terrain, and the visible horizon dips by
    ``visible_horizon_dip_rad(-camera_pos_ned_m[2])``."""
    c = np.asarray(camera_pos_ned_m, dtype=float)
    period = cfg.ground_texture_period_m
    snap = np.round(c[:2] / period) * period
    o = c[:2] - snap
    r_e = EARTH_RADIUS_M
    o2 = float(o @ o)
    drop = o2 / (r_e + math.sqrt(max(r_e * r_e - o2, 0.0)))
    foot = np.array([o[0], o[1], drop])
    # The unit upward normal of the sphere at the foot (centre at (0, 0, R) in the local frame)
    # rotated onto NED up (0, 0, -1) (Rodrigues).
    a = (foot - np.array([0.0, 0.0, r_e])) / r_e
    b = np.array([0.0, 0.0, -1.0])
    v = np.cross(a, b)
    cos_t = float(a @ b)
    vx = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    rot = np.eye(3) + vx + vx @ vx / (1.0 + cos_t)
    m = np.eye(4)
    m[:3, :3] = rot
    m[:3, 3] = -rot @ foot + np.array([0.0, 0.0, -c[2]])
    return m


def haze_offset_m(cfg: SceneConfig, camera_pos_ned_m) -> float:
    """How far below the camera (m, NED +z) the haze hemisphere's centre goes so that its rim
    is seen exactly at the visible horizon's dip for the camera's height above the terrain."""
    h = -float(np.asarray(camera_pos_ned_m, dtype=float)[2])
    return HAZE_RADIUS_FRAC * cfg.dome_radius_m * math.tan(visible_horizon_dip_rad(h))
