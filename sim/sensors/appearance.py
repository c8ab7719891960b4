"""How the intruder looks from the own aircraft, without pixels: its contrast against the sky
behind it and the view angle onto its wing plane.

Both are covariates of the analytic sensor's error model (sim/sensors/analytic.py): the
perception stage computes them once per frame for the log (``true_contrast``,
``true_view_elev_deg`` of frames.parquet), so that ``encsim calibrate`` can fit the rendered
detector's errors against them and the analytic sensor can apply the fit.

* **Contrast** (Weber, signed: negative = darker than the sky): the projected-area weighted
  mean apparent luminance of the intruder's faces turned towards the camera, against the clear
  sky's luminance in the line of sight. Face luminance, sky luminance and haze are the
  renderer's own models (sim/sensors/render/scene.py ``face_luminance_kcd``'s formula
  ``lambertian_luminance_kcd``, compiled for the per-face loop of
  sim/sensors/appearance_kernel.py; ``sky_luminance_kcd``, ``haze_transmittance``: one
  implementation); the faces are the flat
  faces of the geometry file's parts (boxes: 6, cylinders: ``CYLINDER_FACETS`` side facets and 2
  caps), so no render mesh is built. Occlusion between parts is not modelled (each camera-facing
  face counts with its full projected area) and clouds behind the intruder are not seen: this is
  the clear-sky contrast.
* **View elevation**: the angle of the line of sight from the intruder to the camera above the
  intruder's wing plane (its body x-y plane), degrees; 0 = edge-on (the wing's 3 cm thickness
  is all the camera sees of it), +-90 = the planform from above or below.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from sim.core.airframe_geometry import BoxPart, read_geometry
from sim.core.frames import rot_ned_from_body

__all__ = ["IntruderAppearance", "airframe_faces", "CYLINDER_FACETS"]

#: Side facets of a cylinder part (cowl, nacelle) in the contrast's face set.
CYLINDER_FACETS = 12


@functools.lru_cache(maxsize=None)
def airframe_faces(aircraft: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(normals (N, 3) body axes, areas (N,) m^2, albedo (N,)) of the flat faces of an
    airframe's parts (aircraft/<name>/geometry.toml)."""
    geo = read_geometry(aircraft)
    normals, areas, albedo = [], [], []
    for p in geo.parts:
        if isinstance(p, BoxPart):
            sx, sy, sz = p.size_m
            for axis, area in ((0, sy * sz), (1, sx * sz), (2, sx * sy)):
                for sign in (1.0, -1.0):
                    n = np.zeros(3)
                    n[axis] = sign
                    normals.append(n)
                    areas.append(area)
                    albedo.append(p.albedo)
        else:  # cylinder along body x
            side = 2.0 * p.radius_m * math.sin(math.pi / CYLINDER_FACETS) * p.length_m
            for k in range(CYLINDER_FACETS):
                a = 2.0 * math.pi * (k + 0.5) / CYLINDER_FACETS
                normals.append(np.array([0.0, math.cos(a), math.sin(a)]))
                areas.append(side)
                albedo.append(p.albedo)
            cap = math.pi * p.radius_m ** 2
            for sign in (1.0, -1.0):
                normals.append(np.array([sign, 0.0, 0.0]))
                areas.append(cap)
                albedo.append(p.albedo)
    out = (np.asarray(normals), np.asarray(areas), np.asarray(albedo))
    for a in out:
        a.setflags(write=False)
    return out


@functools.lru_cache(maxsize=64)
def _scene_daylight(scene):
    """The scene's daylight (sim/sensors/render/scene.py ``daylight``), computed once per
    scene configuration: it integrates the sky over a 180 x 360 grid (~10 ms), once per
    encounter otherwise (5 % of an analytic encounter). A pure function of the frozen scene
    configuration, so the cached value is the same object's value."""
    from sim.sensors.render.scene import daylight

    return daylight(scene)


class IntruderAppearance:
    """Contrast and view elevation of one airframe in one scene (see the module docstring)."""

    def __init__(self, scene, aircraft: str):
        self.scene = scene
        try:
            self.light = _scene_daylight(scene)
        except TypeError:  # an unhashable scene configuration
            from sim.sensors.render.scene import daylight

            self.light = daylight(scene)
        self.normals_body, self.areas, albedo = airframe_faces(aircraft)
        self.albedo = albedo * scene.intruder_albedo_scale
        self._uniform = scene.intruder_shading == "uniform"
        # The renderer's scene models, imported here once (lazily: not at module import).
        from sim.sensors.appearance_kernel import weighted_face_luminance
        from sim.sensors.render.scene import haze_transmittance, lambertian_illuminances_klx, sky_luminance_kcd, sun_direction_ned

        self._scene_models = (haze_transmittance, sky_luminance_kcd)
        # The compiled per-face loop and its fixed operands (writable, C-ordered copies: one
        # compiled specialisation): the faces, the sun, the illuminances' halves.
        self._weighted = weighted_face_luminance
        self._faces = (np.array(self.normals_body, dtype=float, order="C"), np.array(self.areas, dtype=float), np.array(self.albedo, dtype=float))
        self._light_terms = (*sun_direction_ned(scene).tolist(), *lambertian_illuminances_klx(scene, self.light))

    def contrast(self, own_pos_ned_m, intruder_pos_ned_m, intruder_euler_rad) -> float:
        """Weber contrast of the intruder against the clear sky in the line of sight."""
        return self._contrast(own_pos_ned_m, intruder_pos_ned_m, _rot_ned_from_body(intruder_euler_rad))

    @staticmethod
    def view_elevation_deg(own_pos_ned_m, intruder_pos_ned_m, intruder_euler_rad) -> float:
        """Elevation (deg) of the line of sight from the intruder to the camera above the
        intruder's wing plane (positive: seen from above, body z down)."""
        return _view_elevation_deg(own_pos_ned_m, intruder_pos_ned_m, _rot_ned_from_body(intruder_euler_rad))

    def covariates(self, own_pos_ned_m, intruder_pos_ned_m, intruder_euler_rad) -> tuple[float, float]:
        """(:meth:`contrast`, :meth:`view_elevation_deg`) of one frame, the intruder's attitude
        rotation computed once for both."""
        rot = _rot_ned_from_body(intruder_euler_rad)
        return self._contrast(own_pos_ned_m, intruder_pos_ned_m, rot), _view_elevation_deg(own_pos_ned_m, intruder_pos_ned_m, rot)

    def _contrast(self, own_pos_ned_m, intruder_pos_ned_m, rot_ned_from_body_i) -> float:
        haze_transmittance, sky_luminance_kcd = self._scene_models
        cfg = self.scene
        los = np.asarray(intruder_pos_ned_m, float) - np.asarray(own_pos_ned_m, float)
        dist = float(math.sqrt(los @ los))
        if dist <= 0.0:
            return float("nan")
        u = los / dist
        l_bg = float(sky_luminance_kcd(cfg, self.light.zenith_kcd, u))
        if self._uniform:
            lum = cfg.intruder_uniform_rel * self.light.horizon_mean_kcd
        else:
            # The faces turned towards the camera, weighted by their projected area (the
            # compiled loop of sim/sensors/appearance_kernel.py).
            normals, areas, albedo = self._faces
            swl, sw = self._weighted(normals, areas, albedo, np.ascontiguousarray(rot_ned_from_body_i, dtype=float), *u.tolist(), *self._light_terms)
            lum = swl / max(sw, 1e-12)
        tau = float(haze_transmittance(dist, cfg.visibility_km))
        return (lum * tau + l_bg * (1.0 - tau)) / max(l_bg, 1e-12) - 1.0


def _rot_ned_from_body(euler_rad) -> np.ndarray:
    """The intruder's attitude rotation from its (phi, theta, psi), rad (floats, as its state gives them)."""
    return rot_ned_from_body(*np.asarray(euler_rad, dtype=float).tolist())  # = float() of each, in one call


def _view_elevation_deg(own_pos_ned_m, intruder_pos_ned_m, rot_ned_from_body_i) -> float:
    d = np.asarray(own_pos_ned_m, float) - np.asarray(intruder_pos_ned_m, float)
    n = float(math.sqrt(d @ d))
    if n <= 0.0:
        return float("nan")
    d_body = rot_ned_from_body_i.T @ (d / n)
    return math.degrees(math.asin(max(-1.0, min(1.0, -float(d_body[2])))))
