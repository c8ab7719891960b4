"""Off-screen rendering of the twin cameras with pyrender through EGL (Mesa llvmpipe or a GPU).

Usage::

    from sim.sensors.render.renderer import Renderer
    r = Renderer()                                   # default rig, scene, Ultra Stick intruder
    img = r.render_frame(own_state, intruder_state, "right")          # (960, 1280) uint8
    imgs = r.render_rig(own_state, intruder_state, rng=np.random.default_rng(1))

Two quality modes share the scene description (sim/sensors/render/scene.py):

``fast`` (default)
    Flat shading into a single-sample, one-channel (R8) framebuffer; only the colour is read
    back (``glReadPixels`` of ``GL_RED``). pyrender's own renderer always draws 4x MSAA, reads
    back depth and RGB, and has no switch for that: :class:`_FastPyrenderRenderer` overrides
    its framebuffer hooks. About 10x faster on llvmpipe.
``reference``
    pyrender's stock renderer: 4x MSAA, the intruder in one emissive shade, RGB and depth
    read back. For validating the fast path's rasterisation and antialiasing (bench).

The fast path's intruder is radiometric: the background is drawn without it, then its patch
is drawn s x s supersampled with one id per face, and each sub-sample takes its face's
apparent luminance (Lambertian faces under sun, sky and ground, through the haze;
sim/sensors/render/scene.py) before the box filter. The image is in units of the sensor's full scale at the
scene's auto exposure; :class:`sim.sensors.render.effects.CameraChain` makes the delivered frame.

Process rules (measured pyrender/EGL traps):

* One EGL context (one ``pyrender.OffscreenRenderer``) per process, created on first use by
  :func:`gl_context` and never deleted: deleting an EGL renderer terminates the display that
  all EGL renderers of the process share, which breaks the others. :class:`Renderer`
  instances own their scenes and pyrender renderers and share that context.
* A process forked after it has rendered hangs in its first render. Run parallel renderers
  in *spawned* processes (``multiprocessing.get_context("spawn")``, Ray workers);
  :func:`gl_context` refuses to run in a forked child of a process that owns a context.
* Mesa's shader cache goes to ``<cache_dir>/mesa`` (default ``<repo>/.cache/mesa``, or
  ``$ENCSIM_CACHE_DIR/mesa``) unless ``MESA_SHADER_CACHE_DIR`` is already set, so nothing is
  written under the user's home.
* ``PYOPENGL_PLATFORM`` is set to ``egl`` when this module is imported unless already set;
  import this module before anything imports OpenGL or pyrender.
"""

from __future__ import annotations

import logging
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

import numpy as np  # noqa: E402

from sim.core.camera import CameraConfig, CameraRig, camera_pose  # noqa: E402
from sim.core.frames import rot_ned_from_body  # noqa: E402
from sim.sensors.render.meshes import load_geometry  # noqa: E402
from sim.sensors.render.scene import (  # noqa: E402
    HAZE_RADIUS_FRAC,
    SKY_SKIRT_DEG,
    SceneConfig,
    daylight,
    face_luminance_kcd,
    haze_texture,
    ground_cap,
    ground_pose,
    ground_texture,
    haze_offset_m,
    haze_transmittance,
    hemisphere,
    sky_luminance_kcd,
    sky_texture,
)
from sim.sensors.render.effects import CameraChain, SensorEffectsConfig, exposure  # noqa: E402
from sim.sensors.render.env import side_thread_allowed  # noqa: E402
from sim.sensors.render.fast import (  # noqa: E402
    KEY_MIN_FRAMES,
    RenderConfig,
    SkyKey,
    dip_px,
    key_covers,
    rotation_angle_rad,
    sky_homography,
    sky_rows,
)
from sim.core.state import AircraftState  # noqa: E402

__all__ = ["Renderer", "RenderStats", "RawFrame", "VideoWriter", "gl_context", "render_scenario_frame", "states_at", "DEFAULT_CACHE_DIR"]

log = logging.getLogger(__name__)

DEFAULT_CACHE_DIR = Path(__file__).resolve().parents[3] / ".cache"

_ZNEAR_M = 0.25

# The process's GL context: module state on purpose (see the module docstring: the EGL
# display must be created once and never torn down). Scenes are not shared.
_GL: dict = {}
_POOL: list = []


def gl_context(cache_dir: str | os.PathLike | None = None):
    """The process's off-screen GL context (a ``pyrender.OffscreenRenderer``), made current.

    Created on the first call and reused for the life of the process; never delete it.
    Raises ``RuntimeError`` in a forked child of a process that created one (use spawn).
    """
    pid = os.getpid()
    if _GL:
        if _GL["pid"] != pid:
            raise RuntimeError(
                "this process was forked from one that already rendered: EGL contexts do not survive fork "
                "(rendering would hang). Start render workers with the 'spawn' start method."
            )
        _GL["osr"]._platform.make_current()
        return _GL["osr"]
    if os.environ.get("PYOPENGL_PLATFORM") != "egl":
        log.warning("PYOPENGL_PLATFORM=%s: off-screen rendering is tested with egl only", os.environ.get("PYOPENGL_PLATFORM"))
    base = Path(cache_dir or os.environ.get("ENCSIM_CACHE_DIR") or DEFAULT_CACHE_DIR)
    if "MESA_SHADER_CACHE_DIR" not in os.environ:
        shader_dir = base / "mesa"
        shader_dir.mkdir(parents=True, exist_ok=True)
        os.environ["MESA_SHADER_CACHE_DIR"] = str(shader_dir)
    import pyrender

    osr = pyrender.OffscreenRenderer(64, 64)
    _GL.update(pid=pid, osr=osr)
    osr._platform.make_current()
    log.info("created the EGL context (shader cache %s)", os.environ.get("MESA_SHADER_CACHE_DIR"))
    return osr


def _side_pool():
    """The process's one helper thread for compiled passes that run beside a GL draw."""
    if not _POOL:
        from concurrent.futures import ThreadPoolExecutor

        _POOL.append(ThreadPoolExecutor(max_workers=1, thread_name_prefix="encsim-render"))
    return _POOL[0]


def _pyrender_classes():
    """Build the pyrender subclasses lazily (pyrender imports OpenGL, which needs the
    platform chosen first)."""
    if "classes" in _GL:
        return _GL["classes"]
    import pyrender
    from OpenGL import GL

    class _FastPyrenderRenderer(pyrender.Renderer):
        """pyrender's Renderer drawing into a single-sample R8 framebuffer and reading back
        only that colour channel (no MSAA resolve, no depth read-back)."""

        def _configure_main_framebuffer(self):
            # The buffer only grows: smaller viewports (regions of interest, the intruder's
            # supersampled patch) draw into its corner, so no reallocation per frame.
            cap = self._main_fb_dims
            if self._main_fb is not None and (self.viewport_width > cap[0] or self.viewport_height > cap[1]):
                self._delete_main_framebuffer()
                cap = (max(cap[0], self.viewport_width), max(cap[1], self.viewport_height))
            if self._main_fb is None:
                cap = (max(cap[0] or 0, self.viewport_width), max(cap[1] or 0, self.viewport_height))
                self._main_cb, self._main_db = GL.glGenRenderbuffers(2)
                GL.glBindRenderbuffer(GL.GL_RENDERBUFFER, self._main_cb)
                GL.glRenderbufferStorage(GL.GL_RENDERBUFFER, GL.GL_R8, cap[0], cap[1])
                GL.glBindRenderbuffer(GL.GL_RENDERBUFFER, self._main_db)
                GL.glRenderbufferStorage(GL.GL_RENDERBUFFER, GL.GL_DEPTH_COMPONENT24, cap[0], cap[1])
                self._main_fb = GL.glGenFramebuffers(1)
                GL.glBindFramebuffer(GL.GL_DRAW_FRAMEBUFFER, self._main_fb)
                GL.glFramebufferRenderbuffer(GL.GL_DRAW_FRAMEBUFFER, GL.GL_COLOR_ATTACHMENT0, GL.GL_RENDERBUFFER, self._main_cb)
                GL.glFramebufferRenderbuffer(GL.GL_DRAW_FRAMEBUFFER, GL.GL_DEPTH_ATTACHMENT, GL.GL_RENDERBUFFER, self._main_db)
                # pyrender binds _main_fb_ms for drawing: point it at the single-sample buffer.
                self._main_fb_ms = self._main_fb
                self._main_fb_dims = cap

        def _delete_main_framebuffer(self):
            if self._main_fb is not None:
                GL.glDeleteFramebuffers(1, [self._main_fb])
            if self._main_cb is not None:
                GL.glDeleteRenderbuffers(2, [self._main_cb, self._main_db])
            self._main_fb = self._main_cb = self._main_db = None
            self._main_fb_ms = self._main_cb_ms = self._main_db_ms = None

        def _configure_forward_pass_viewport(self, flags):
            super()._configure_forward_pass_viewport(flags)
            # Clear only the viewport (a region of interest, the intruder's patch) and not the
            # whole, larger buffer; the pixels read back are the viewport's either way.
            GL.glEnable(GL.GL_SCISSOR_TEST)
            GL.glScissor(0, 0, self.viewport_width, self.viewport_height)

        def _read_main_framebuffer(self, scene, flags):
            GL.glDisable(GL.GL_SCISSOR_TEST)  # the stock (reference) renderer shares the context
            width, height = self.viewport_width, self.viewport_height
            GL.glBindFramebuffer(GL.GL_READ_FRAMEBUFFER, self._main_fb)
            GL.glPixelStorei(GL.GL_PACK_ALIGNMENT, 1)
            buf = GL.glReadPixels(0, 0, width, height, GL.GL_RED, GL.GL_UNSIGNED_BYTE)
            img = np.frombuffer(buf, dtype=np.uint8).reshape(height, width)
            return np.ascontiguousarray(img[::-1])

    class _PinholeCamera(pyrender.Camera):
        """A pyrender camera with the project's pixel convention: pixel centres at integer
        indices, principal point (cx, cy) in index coordinates, one focal length."""

        def __init__(self, znear: float, zfar: float):
            super().__init__(znear=znear, zfar=zfar)
            self.focal_px = 1.0
            self.cx = 0.0
            self.cy = 0.0

        def get_projection_matrix(self, width=None, height=None):
            w, h = float(width), float(height)
            zn, zf = self.znear, self.zfar
            P = np.zeros((4, 4))
            # Window x = col + 0.5 with col = f X/Z + cx; window y = h - (row + 0.5).
            P[0, 0] = 2.0 * self.focal_px / w
            P[0, 2] = 1.0 - 2.0 * (self.cx + 0.5) / w
            P[1, 1] = 2.0 * self.focal_px / h
            P[1, 2] = 2.0 * (self.cy + 0.5) / h - 1.0
            P[2, 2] = -(zf + zn) / (zf - zn)
            P[2, 3] = -2.0 * zf * zn / (zf - zn)
            P[3, 2] = -1.0
            return P

    _GL["classes"] = (_FastPyrenderRenderer, _PinholeCamera)
    return _GL["classes"]


#: pyrender camera axes (x right, y up, z backwards) in the project's camera axes.
_CAM_FROM_GLCAM = np.diag([1.0, -1.0, -1.0])


@dataclass(frozen=True)
class RawFrame:
    """A frame as drawn (:meth:`Renderer.render_raw`), before the camera chain: the (H, W)
    uint8 image, the intruder's float patch (or None), the camera and the own state."""

    image: np.ndarray
    patch: tuple | None
    camera_name: str
    own: AircraftState | None


@dataclass(frozen=True)
class RenderStats:
    """Counters of a Renderer (for benchmarks and logs)."""

    frames_fast: int
    frames_reference: int
    sky_keys_drawn: int = 0


class _SceneSet:
    """One pyrender scene with its camera and the nodes whose poses change per frame."""

    def __init__(self, scene, cam_node, sky, haze, ground, intruder, intruder_id=None, ground_fast=None):
        self.scene = scene
        self.cam_node = cam_node
        self.sky = sky
        self.haze = haze
        self.ground = ground
        #: The ground of the fast path's per-frame draw (hidden otherwise): the same mesh and
        #: texture, sampled from the nearest mip level instead of blending two.
        self.ground_fast = ground_fast
        self.intruder = intruder
        #: The intruder drawn with one colour per face (its face index + 1), for the
        #: radiometric composite of the fast path.
        self.intruder_id = intruder_id


def _srgb_precompensate(tex: np.ndarray) -> np.ndarray:
    """Texture for pyrender's lit shader, whose emissive path decodes sRGB and re-encodes
    with gamma 2.2: pre-compensate so the lit output reproduces the flat grey levels."""
    x = (np.arange(256) / 255.0) ** 2.2
    srgb = np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)
    lut = np.clip(np.rint(srgb * 255.0), 0, 255).astype(np.uint8)
    return lut[tex]


class Renderer:
    """Renders the intruder, sky, horizon and ground as seen by the rig's cameras.

    One instance per simulation (it owns its scenes); all instances of a process share the
    process's GL context (:func:`gl_context`). Scenes are built once; each frame only moves
    the camera, the ground and the intruder. ``set_scene`` rebuilds the environment (e.g. new
    seeded clouds for another encounter) and ``set_intruder`` swaps the airframe.
    """

    def __init__(
        self,
        rig: CameraRig | None = None,
        scene: SceneConfig | None = None,
        effects: SensorEffectsConfig | None = None,
        intruder_aircraft: str = "ultrastick",
        cache_dir: str | os.PathLike | None = None,
        intruder_supersampling: int = 4,
        render: RenderConfig | None = None,
    ):
        self.rig = rig or CameraRig()
        #: ``[render]``: the fast path (sky key frames) or every frame drawn in full.
        self.render_cfg = render or RenderConfig()
        self._sky_keys: dict[str, SkyKey] = {}
        self._last_rot: dict[str, np.ndarray] = {}
        #: Seconds spent per stage since construction (background: the draw, or the ground
        #: draw and the sky composite, sky keys included; intruder; optics; sensor), for benchmarks.
        self.timing_s: dict[str, float] = {}
        self._fast_bg_ok = False
        self._n_keys = 0
        self.cameras: dict[str, CameraConfig] = self.rig.cameras
        self.scene_cfg = scene or SceneConfig()
        self._effects = effects or SensorEffectsConfig()
        self._update_radiometry()
        self.intruder_aircraft = intruder_aircraft
        if not 1 <= int(intruder_supersampling) <= 8:
            raise ValueError(f"intruder_supersampling: must be in 1..8, got {intruder_supersampling}")
        self.intruder_supersampling = int(intruder_supersampling)
        self._cache_dir = cache_dir
        gl_context(cache_dir)
        fast_cls, self._cam_cls = _pyrender_classes()
        import pyrender

        self._pyrender = pyrender
        first = next(iter(self.cameras.values()))
        self._fast = fast_cls(first.width_px, first.height_px)
        self._ref = None
        self._fast_set: _SceneSet | None = None
        self._ref_set: _SceneSet | None = None
        self._distortion_maps: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self._n_fast = 0
        self._n_ref = 0
        self._fast_set = self._build_scene(reference=False)

    def set_render(self, render: RenderConfig) -> None:
        """Switch the ``[render]`` settings (the sky keys are dropped)."""
        if render != self.render_cfg:
            self.render_cfg = render
            self._sky_keys.clear()

    def reset_keys(self) -> None:
        """Forget the sky key frames: an encounter's frames then depend on that encounter
        alone, not on what the process rendered before (one seed, one result)."""
        self._sky_keys.clear()
        self._last_rot.clear()
    @property
    def effects(self) -> SensorEffectsConfig:
        return self._effects

    @effects.setter
    def effects(self, cfg: SensorEffectsConfig) -> None:
        if cfg != self._effects:
            old = self.exposure
            self._effects = cfg
            self._update_radiometry()
            if self.exposure.full_scale_kcd != old.full_scale_kcd and self._fast_set is not None:
                self._rebuild()

    def _update_radiometry(self) -> None:
        """Daylight of the scene, the converged auto exposure and the camera chain."""
        self.daylight = daylight(self.scene_cfg)
        self.exposure = exposure(self._effects, self.daylight.horizon_mean_kcd)
        self.chain = CameraChain(self._effects, self.exposure)

    @property
    def full_scale_kcd(self) -> float:
        """The luminance (kcd/m^2) written as 255 by the renderer (the sensor's full well)."""
        return self.exposure.full_scale_kcd

    def intruder_face_dn(self, own: AircraftState, intruder: AircraftState) -> np.ndarray:
        """Apparent luminance of each intruder face as seen from ``own`` (float DN at full
        scale 255): Lambertian faces (sim/sensors/render/scene.py face_luminance_kcd) through the haze
        towards the clear sky's luminance in the line of sight (Koschmieder)."""
        cfg = self.scene_cfg
        geo = load_geometry(self.intruder_aircraft)
        los = np.asarray(intruder.pos_ned_m, dtype=float) - np.asarray(own.pos_ned_m, dtype=float)
        dist = float(np.linalg.norm(los))
        l_bg = float(sky_luminance_kcd(cfg, self.daylight.zenith_kcd, los / max(dist, 1e-9)))
        if cfg.intruder_shading == "uniform":
            lum = np.full(len(geo.mesh.faces), cfg.intruder_uniform_rel * self.daylight.horizon_mean_kcd)
        else:
            n_ned = np.asarray(geo.mesh.face_normals) @ rot_ned_from_body(*(float(a) for a in intruder.euler_rad)).T
            lum = face_luminance_kcd(cfg, self.daylight, n_ned, geo.face_albedo * cfg.intruder_albedo_scale)
        tau = float(haze_transmittance(dist, cfg.visibility_km))
        return (lum * tau + l_bg * (1.0 - tau)) * (255.0 / self.full_scale_kcd)

    # ------------------------------------------------------------------ scene building
    def _build_scene(self, reference: bool) -> _SceneSet:
        pyrender = self._pyrender
        cfg = self.scene_cfg
        scene = pyrender.Scene(bg_color=[0.0, 0.0, 0.0, 1.0], ambient_light=[0.0, 0.0, 0.0])
        from OpenGL.GL import GL_CLAMP_TO_EDGE, GL_LINEAR, GL_LINEAR_MIPMAP_LINEAR, GL_LINEAR_MIPMAP_NEAREST, GL_REPEAT

        def textured(tex: np.ndarray, wrap_t: int, mipmaps: bool, min_filter=None):
            src = _srgb_precompensate(tex) if reference else tex
            # The sky is seen magnified everywhere but at the zenith: plain bilinear sampling
            # is enough there and cheaper on a software rasteriser; the ground needs mipmaps.
            if min_filter is None:
                min_filter = GL_LINEAR_MIPMAP_LINEAR if mipmaps else GL_LINEAR
            sampler = pyrender.Sampler(wrapS=GL_REPEAT, wrapT=wrap_t, magFilter=GL_LINEAR, minFilter=min_filter)
            t = pyrender.Texture(source=src, source_channels="R", sampler=sampler)
            if reference:
                return pyrender.MetallicRoughnessMaterial(
                    baseColorFactor=[0.0, 0.0, 0.0, 1.0], emissiveFactor=[1.0, 1.0, 1.0], emissiveTexture=t, doubleSided=True
                )
            return pyrender.MetallicRoughnessMaterial(baseColorFactor=[1.0, 1.0, 1.0, 1.0], baseColorTexture=t, doubleSided=True)

        def uniform(gray: float):
            if reference:
                # pyrender's lit shader applies the emissive factor twice (factor^2).
                e = math.sqrt(gray**2.2)
                return pyrender.MetallicRoughnessMaterial(baseColorFactor=[0.0, 0.0, 0.0, 1.0], emissiveFactor=[e, e, e], doubleSided=True)
            return pyrender.MetallicRoughnessMaterial(baseColorFactor=[gray, gray, gray, 1.0], doubleSided=True)

        def mesh_node(verts, faces, uv, material, name):
            # Built as a primitive directly: pyrender's from_trimesh drops uv without an image.
            normals = -verts / np.linalg.norm(verts, axis=1, keepdims=True).clip(1e-9)
            if name == "ground":
                normals = np.tile([0.0, 0.0, -1.0], (len(verts), 1))
            prim = pyrender.Primitive(
                positions=verts.astype(np.float32),
                normals=normals.astype(np.float32),
                texcoord_0=None if uv is None else uv.astype(np.float32),
                indices=faces.astype(np.uint32),
                material=material,
                mode=4,  # GL_TRIANGLES
            )
            return scene.add(pyrender.Mesh(primitives=[prim]), name=name)

        # Sky continued below the horizontal (skirt), the haze in front of the skirt with its rim
        # put at the visible horizon's dip per frame, the spherical ground cap (sim/sensors/render/scene.py).
        v, f, uv = hemisphere(cfg.dome_radius_m, upper=True, skirt_deg=SKY_SKIRT_DEG)
        fs = self.full_scale_kcd
        sky_tex = sky_texture(cfg, fs)
        sky = mesh_node(v, f, uv, textured(sky_tex, GL_CLAMP_TO_EDGE, mipmaps=False), "sky")
        v, f, uv = hemisphere(cfg.dome_radius_m * HAZE_RADIUS_FRAC, upper=False, n_az=64, n_el=8)
        haze_tex = haze_texture(cfg, self.daylight, sky_tex, fs)
        haze = mesh_node(v, f, uv, textured(haze_tex, GL_CLAMP_TO_EDGE, mipmaps=False), "haze")
        v, f, uv = ground_cap(cfg)
        ground_tex = ground_texture(cfg, fs)
        ground = mesh_node(v, f, uv, textured(ground_tex, GL_REPEAT, mipmaps=True), "ground")
        ground_fast = None
        if not reference:
            ground_fast = mesh_node(v, f, uv, textured(ground_tex, GL_REPEAT, mipmaps=True, min_filter=GL_LINEAR_MIPMAP_NEAREST), "ground_fast")
            ground_fast.mesh.is_visible = False
            # The fast path tells the ground from the sky and haze by the ground draw's empty
            # pixels (0): it needs a ground texture without a 0 texel (filtering then never
            # gives 0 either); a black ground (geometry tests) is drawn in full.
            self._fast_bg_ok = int(ground_tex.min()) >= 1

        geo = load_geometry(self.intruder_aircraft)
        # The reference draws the intruder in one emissive shade: the uniform shading's, or the
        # mean of the faces' unhazed Lambertian luminance (it validates the rasterisation and
        # antialiasing against 4x MSAA, not the shading; the fast path's per-face radiometry is
        # the model).
        if cfg.intruder_shading == "uniform":
            g_kcd = cfg.intruder_uniform_rel * self.daylight.horizon_mean_kcd
        else:
            n_level = np.asarray(geo.mesh.face_normals)
            g_kcd = float(np.mean(face_luminance_kcd(cfg, self.daylight, n_level, geo.face_albedo * cfg.intruder_albedo_scale)))
        g = float(np.clip(g_kcd / fs, 0.0, 1.0))
        intr_id = None
        if reference:
            mat = uniform(g)
        else:
            mat = uniform(g)
            faces = np.asarray(geo.mesh.faces)
            if len(faces) > 254:
                raise ValueError(f"aircraft/{self.intruder_aircraft}/geometry.toml: {len(faces)} faces; the renderer's face ids allow 254")
            tri = np.asarray(geo.mesh.vertices)[faces].reshape(-1, 3)
            ids = np.repeat(np.arange(1, len(faces) + 1, dtype=np.float32) / 255.0, 3)
            col = np.stack([ids, ids, ids, np.ones_like(ids)], axis=1)
            prim = pyrender.Primitive(
                positions=tri.astype(np.float32),
                normals=np.repeat(np.asarray(geo.mesh.face_normals, dtype=np.float32), 3, axis=0),
                color_0=col.astype(np.float32),
                indices=np.arange(len(tri), dtype=np.uint32).reshape(-1, 3),
                material=pyrender.MetallicRoughnessMaterial(baseColorFactor=[1.0, 1.0, 1.0, 1.0], doubleSided=True),
                mode=4,
            )
            intr_id = scene.add(pyrender.Mesh(primitives=[prim]), name="intruder_id")
            intr_id.mesh.is_visible = False
        intr = scene.add(pyrender.Mesh.from_trimesh(geo.mesh, material=mat, smooth=False), name="intruder")
        zfar = 2.5 * cfg.dome_radius_m
        cam_node = scene.add(self._cam_cls(znear=_ZNEAR_M, zfar=zfar), name="camera")
        scene.main_camera_node = cam_node
        return _SceneSet(scene, cam_node, sky, haze, ground, intr, intr_id, ground_fast)

    def _discard_scene(self, ss: _SceneSet | None) -> None:
        # Leave GL objects to pyrender's context bookkeeping: the next render of another
        # scene removes the meshes that left the scene from the context.
        if ss is not None:
            for node in list(ss.scene.nodes):
                if node in ss.scene.nodes:
                    ss.scene.remove_node(node)

    def set_scene(self, scene: SceneConfig) -> None:
        """Rebuild the environment (sky, clouds, ground, intruder shade)."""
        self.scene_cfg = scene
        self._update_radiometry()
        self._rebuild()

    def set_intruder(self, aircraft: str) -> None:
        """Swap the intruder airframe (a folder under aircraft/ with a geometry.toml)."""
        self.intruder_aircraft = aircraft
        self._rebuild()

    def _rebuild(self) -> None:
        gl_context(self._cache_dir)
        for ss in (self._fast_set, self._ref_set):
            self._discard_scene(ss)
        self._sky_keys.clear()
        self._fast_set = self._build_scene(reference=False)
        self._ref_set = None

    # ------------------------------------------------------------------ rendering
    def _pose_scene(self, ss: _SceneSet, own: AircraftState, intruder: AircraftState | None, cam: CameraConfig) -> None:
        pose = camera_pose(own, cam)
        c = pose.pos_ned_m
        m = np.eye(4)
        m[:3, :3] = pose.rot_ned_from_cam @ _CAM_FROM_GLCAM
        ss.scene.set_pose(ss.cam_node, m)
        # Camera-centred world: the sky dome is at infinity (centred on the camera); the haze
        # is lowered so that its rim is at the visible horizon's dip; the spherical ground has
        # its top under the camera; the intruder is placed relative to the camera.
        hz = np.eye(4)
        hz[2, 3] = haze_offset_m(self.scene_cfg, c)
        ss.scene.set_pose(ss.haze, hz)
        ss.scene.set_pose(ss.ground, ground_pose(self.scene_cfg, c))
        if ss.ground_fast is not None:
            ss.scene.set_pose(ss.ground_fast, ss.scene.get_pose(ss.ground))
        if intruder is None:
            ss.intruder.mesh.is_visible = False
        else:
            ss.intruder.mesh.is_visible = True
            t = np.eye(4)
            t[:3, :3] = rot_ned_from_body(*(float(a) for a in intruder.euler_rad))
            t[:3, 3] = np.asarray(intruder.pos_ned_m, dtype=float) - c
            ss.scene.set_pose(ss.intruder, t)
            if ss.intruder_id is not None:
                ss.scene.set_pose(ss.intruder_id, t)

    def camera(self, name: str) -> CameraConfig:
        if name not in self.cameras:
            raise KeyError(f"no camera {name!r} (cameras: {list(self.cameras)})")
        return self.cameras[name]

    def render_ideal(
        self,
        own: AircraftState,
        intruder: AircraftState | None,
        camera_name: str,
        quality: str = "fast",
        roi: tuple[int, int, int, int] | None = None,
    ) -> np.ndarray:
        """The noise-free image of one camera before the lens and the sensor, (H, W) uint8 in
        units of the sensor's full scale (or the ``roi`` = (col0, row0, width, height) part of
        it, pixel indices), lens distortion applied.

        ``quality`` is ``"fast"`` (flat sky and ground, the intruder's faces radiometric and
        area-sampled) or ``"reference"`` (lit, 4x MSAA). ``intruder=None`` renders the empty scene.
        """
        img, _ = self._render(own, intruder, camera_name, quality, roi)
        return img

    def _render(self, own, intruder, camera_name, quality, roi):
        """(uint8 image, patch) where patch = (float32 composite of the intruder's patch,
        col0, row0) in the image's indices, or None."""
        cam = self.camera(camera_name)
        osr = gl_context(self._cache_dir)
        col0, row0, w, h = roi if roi is not None else (0, 0, cam.width_px, cam.height_px)
        if roi is not None and cam.has_distortion:
            raise ValueError("roi: region-of-interest rendering is not supported with lens distortion")
        if w <= 0 or h <= 0:
            raise ValueError(f"roi: width and height must be positive, got {roi}")
        if quality == "fast":
            ss, rend = self._fast_set, self._fast
        elif quality == "reference":
            if self._ref_set is None:
                self._ref = self._pyrender.Renderer(w, h)
                self._ref_set = self._build_scene(reference=True)
            ss, rend = self._ref_set, self._ref
        else:
            raise ValueError(f"quality: must be 'fast' or 'reference', got {quality!r}")
        self._pose_scene(ss, own, intruder, cam)
        osr._platform.make_current()
        from pyrender.constants import RenderFlags

        patch = None
        if quality == "fast":
            # The background without the intruder, then the intruder's patch composited from
            # its face ids (exact per-face radiometry, s x s area sampling).
            ss.intruder.mesh.is_visible = False
            t0 = time.perf_counter()
            if roi is None and self.uses_fast_background(cam):
                img = self._fast_background(ss, own, cam)
            else:
                img = self._draw(ss, cam.focal_px, cam.cx - col0, cam.cy - row0, w, h)
            t1 = time.perf_counter()
            if intruder is not None:
                patch = self._composite_intruder(img, ss, own, intruder, cam, col0, row0, self.intruder_supersampling)
            self._tick("background", t1 - t0)
            self._tick("intruder", time.perf_counter() - t1)
            self._n_fast += 1
        else:
            self._set_camera(ss, cam.focal_px, cam.cx - col0, cam.cy - row0)
            rend.viewport_width = w
            rend.viewport_height = h
            color, _ = rend.render(ss.scene, RenderFlags.OFFSCREEN)
            img = np.ascontiguousarray(color[..., 0])
            self._n_ref += 1
        if cam.has_distortion:
            if patch is not None:
                pf, c0, r0 = patch
                img[r0 : r0 + pf.shape[0], c0 : c0 + pf.shape[1]] = np.clip(np.rint(pf), 0, 255).astype(np.uint8)
                patch = None
            img = self._distort(img, cam)
        return img, patch

    def uses_fast_background(self, cam: CameraConfig) -> bool:
        """Whether full frames of ``cam`` take the fast path's background (``[render]
        fast_path``, a pinhole camera, a ground texture without a 0 texel)."""
        return self.render_cfg.fast_path and self._fast_bg_ok and not cam.has_distortion

    def _fast_background(self, ss: _SceneSet, own: AircraftState, cam: CameraConfig) -> np.ndarray:
        """The background of a full frame (the scene posed for ``own``): the ground drawn (from
        its nearest mip level), and under a clear sky the pixels it leaves empty filled from the
        camera's key frame of the sky and haze through the rotation's homography
        (sim/sensors/render/fast.py); with clouds the sky and haze drawn with it. A new key is drawn
        when the view has left the last one or the height has moved the haze's rim (the
        visible horizon's dip) by more than ``[render] key_dip_tolerance_px``; drawn whole
        (with the fast ground) while the camera turns so fast that a new key would serve fewer
        than ``KEY_MIN_FRAMES`` frames (a hard avoidance turn)."""
        from sim.sensors.render.kernels import compose_sky, sky_fill

        if self.scene_cfg.cloud_cover > 0.0:
            # Cloud edges are sharp at the pixel scale: a resampled key would move them by up
            # to 35 DN. The sky is drawn every frame; only the ground's filter is the fast one.
            return self._draw_with_fast_ground(ss, cam)
        pose = camera_pose(own, cam)
        rot = pose.rot_cam_from_ned
        height_m = -float(pose.pos_ned_m[2])
        last = self._last_rot.get(cam.name)
        self._last_rot[cam.name] = rot
        step_rad = 0.0 if last is None else rotation_angle_rad(last, rot)
        key = self._sky_keys.get(cam.name)
        hm = None
        if key is not None and key.camera == cam and abs(dip_px(height_m, cam) - dip_px(key.height_m, cam)) <= self.render_cfg.key_dip_tolerance_px:
            hm = sky_homography(key, rot, cam)
            if not key_covers(hm, key, cam):
                hm = None
        if hm is None:
            m = int(self.render_cfg.sky_key_margin_px)
            if step_rad * KEY_MIN_FRAMES > math.atan(m / cam.focal_px):
                self._sky_keys.pop(cam.name, None)
                return self._draw_with_fast_ground(ss, cam)
            t_key = time.perf_counter()
            ss.ground.mesh.is_visible = False
            try:
                sky = self._draw(ss, cam.focal_px, cam.cx + m, cam.cy + m, cam.width_px + 2 * m, cam.height_px + 2 * m)
            finally:
                ss.ground.mesh.is_visible = True
            key = SkyKey(sky, rot.copy(), m, height_m, cam)
            self._tick("sky_key", time.perf_counter() - t_key)
            self._sky_keys[cam.name] = key
            self._n_keys += 1
            hm = sky_homography(key, rot, cam)
        # The sky's samples for the rows that can show sky are computed in a second thread
        # while llvmpipe draws the ground (whose second thread adds little, docs/rendering.md);
        # the composite takes them where the ground left a pixel empty: the same bytes.
        fill = None
        if self.render_cfg.sky_fill_thread and side_thread_allowed():
            rows = sky_rows(rot, cam, height_m, self.scene_cfg.ground_extent_m, self.scene_cfg.ground_texture_period_m)
            fill = _side_pool().submit(sky_fill, key.image, hm, rows, cam.width_px)
        try:
            ground = self._draw_ground_fast(ss, cam)
        finally:
            if fill is not None:
                fill = fill.result()
        key.frames_served += 1
        return compose_sky(ground, key.image, hm, fill)

    def _draw_ground_fast(self, ss: _SceneSet, cam: CameraConfig) -> np.ndarray:
        """The ground alone, from its nearest mip level (0 where it covers nothing)."""
        for node in (ss.sky, ss.haze, ss.ground):
            node.mesh.is_visible = False
        ss.ground_fast.mesh.is_visible = True
        try:
            return self._draw(ss, cam.focal_px, cam.cx, cam.cy, cam.width_px, cam.height_px)
        finally:
            for node in (ss.sky, ss.haze, ss.ground):
                node.mesh.is_visible = True
            ss.ground_fast.mesh.is_visible = False

    def render_ground_only(self, own: AircraftState, camera_name: str) -> np.ndarray:
        """The fast path's ground draw of one camera alone, (H, W) uint8, 0 where it covers
        nothing (sky and haze): for checks of the fast path (tests/test_fast_render.py)."""
        cam = self.camera(camera_name)
        osr = gl_context(self._cache_dir)
        ss = self._fast_set
        self._pose_scene(ss, own, None, cam)
        osr._platform.make_current()
        return self._draw_ground_fast(ss, cam)

    def _draw_with_fast_ground(self, ss: _SceneSet, cam: CameraConfig) -> np.ndarray:
        """The whole background in one draw, the ground from its nearest mip level."""
        ss.ground.mesh.is_visible = False
        ss.ground_fast.mesh.is_visible = True
        try:
            return self._draw(ss, cam.focal_px, cam.cx, cam.cy, cam.width_px, cam.height_px)
        finally:
            ss.ground.mesh.is_visible = True
            ss.ground_fast.mesh.is_visible = False

    @staticmethod
    def _set_camera(ss: _SceneSet, focal_px: float, cx: float, cy: float) -> None:
        glcam = ss.cam_node.camera
        glcam.focal_px = focal_px
        glcam.cx = cx
        glcam.cy = cy

    def _draw(self, ss: _SceneSet, focal_px: float, cx: float, cy: float, w: int, h: int) -> np.ndarray:
        """One flat, single-sample draw of a w x h viewport; (cx, cy) is the principal point
        in the viewport's pixel indices (a region of interest shifts it)."""
        from pyrender.constants import RenderFlags

        self._set_camera(ss, focal_px, cx, cy)
        self._fast.viewport_width = w
        self._fast.viewport_height = h
        return self._fast.render(ss.scene, RenderFlags.FLAT | RenderFlags.OFFSCREEN)

    def _composite_intruder(self, img, ss, own, intruder, cam, col0, row0, s):
        """Composite the intruder into ``img`` (in place, rounded) over its patch (silhouette
        box + 1 px): an s x s supersampled draw of its face ids, each sub-sample taking its
        face's apparent luminance (:meth:`intruder_face_dn`) or the background pixel's, box
        filtered to pixels (area-coverage antialiasing, as a real sensor integrates).
        Returns (float32 patch, col0, row0) in ``img``'s indices, or None when not in view."""
        from sim.core.camera import silhouette_box

        box = silhouette_box(own, intruder, load_geometry(self.intruder_aircraft).vertices_body_m, cam)
        if not (box.in_front and box.in_image):
            return None
        h, w = img.shape
        c0 = max(int(math.floor(box.x_min_px + cam.cx - col0)) - 1, 0)
        c1 = min(int(math.ceil(box.x_max_px + cam.cx - col0)) + 1, w - 1)
        r0 = max(int(math.floor(box.y_min_px + cam.cy - row0)) - 1, 0)
        r1 = min(int(math.ceil(box.y_max_px + cam.cy - row0)) + 1, h - 1)
        pw, ph = c1 - c0 + 1, r1 - r0 + 1
        if pw <= 0 or ph <= 0:
            return None
        # Keep the supersampled draw below about a full frame's pixels.
        while s > 1 and pw * ph * s * s > w * h:
            s -= 1
        # Sub-pixel (i, j) of patch pixel (c, r) is at index s (c - c0) + i; pixel centres
        # map as u_s = s (u - c0) + (s - 1) / 2.
        cx_s = s * (cam.cx - col0 - c0) + 0.5 * (s - 1)
        cy_s = s * (cam.cy - row0 - r0) + 0.5 * (s - 1)
        env = (ss.sky, ss.haze, ss.ground)
        for node in env:
            node.mesh.is_visible = False
        ss.intruder_id.mesh.is_visible = True
        try:
            ids = self._draw(ss, s * cam.focal_px, cx_s, cy_s, pw * s, ph * s)
        finally:
            for node in env:
                node.mesh.is_visible = True
            ss.intruder_id.mesh.is_visible = False
        lut = np.concatenate([[0.0], self.intruder_face_dn(own, intruder)]).astype(np.float32)
        ids = ids.reshape(ph, s, pw, s)
        covered = ids > 0
        lum = np.where(covered, lut[ids], 0.0).sum(axis=(1, 3), dtype=np.float32)
        frac = covered.sum(axis=(1, 3)).astype(np.float32) / np.float32(s * s)
        bg = img[r0 : r1 + 1, c0 : c1 + 1].astype(np.float32)
        patch = lum / np.float32(s * s) + bg * (np.float32(1.0) - frac)
        img[r0 : r1 + 1, c0 : c1 + 1] = np.clip(np.rint(patch), 0, 255).astype(np.uint8)
        return patch, c0, r0

    def _distort(self, img: np.ndarray, cam: CameraConfig) -> np.ndarray:
        import cv2

        from sim.core.camera import undistort_normalised

        maps = self._distortion_maps.get(cam.name)
        if maps is None:
            cols, rows = np.meshgrid(np.arange(cam.width_px, dtype=float), np.arange(cam.height_px, dtype=float))
            uv_d = np.stack([(cols - cam.cx) / cam.focal_px, (rows - cam.cy) / cam.focal_px], axis=-1)
            uv = undistort_normalised(uv_d, cam.k1, cam.k2)
            maps = ((uv[..., 0] * cam.focal_px + cam.cx).astype(np.float32), (uv[..., 1] * cam.focal_px + cam.cy).astype(np.float32))
            self._distortion_maps[cam.name] = maps
        return cv2.remap(img, maps[0], maps[1], interpolation=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)

    def render_frame(
        self,
        own: AircraftState,
        intruder: AircraftState | None,
        camera_name: str,
        rng: np.random.Generator | None = None,
        quality: str = "fast",
        roi: tuple[int, int, int, int] | None = None,
    ) -> np.ndarray:
        """One camera frame as the sensor delivers it, (H, W) uint8 monochrome.

        With ``rng`` the camera chain of ``self.effects`` (lens PSF, motion blur, vignetting,
        photon-transfer and fixed-pattern noise, tone curve, JPEG; sim/sensors/render/effects.py) is
        applied with that generator; ``rng=None`` gives the ideal image (:meth:`render_ideal`).
        """
        if rng is None or not self.effects.enabled:
            return self.render_ideal(own, intruder, camera_name, quality=quality, roi=roi)
        if roi is not None:
            raise ValueError("roi: the camera chain (vignetting, fixed pattern) needs the full frame")
        return self.finish_frame(self.render_raw(own, intruder, camera_name, quality), rng)

    def render_raw(self, own: AircraftState, intruder: AircraftState | None, camera_name: str, quality: str = "fast") -> "RawFrame":
        """The GL part of :meth:`render_frame`: the frame before the camera chain, to be
        finished by :meth:`finish_frame`. Only the thread that owns the GL context may call it."""
        img, patch = self._render(own, intruder, camera_name, quality, None)
        return RawFrame(img, patch, camera_name, own)

    def finish_frame(self, raw: "RawFrame", rng: np.random.Generator | None) -> np.ndarray:
        """The camera chain of :meth:`render_frame` on a :meth:`render_raw` frame (``rng=None``
        or effects off: the ideal image). It touches no GL state, so it may run in another
        thread while the next frame is drawn, one frame at a time and in the order the frames'
        noise is to be drawn from ``rng`` (the camera chain's auto exposure and the generator
        are sequential state)."""
        if rng is None or not self.effects.enabled:
            return raw.image
        img, patch, own = raw.image, raw.patch, raw.own
        cam = self.camera(raw.camera_name)
        # CameraChain.apply, stage by stage (timed): this frame's exposure from the camera's
        # auto-exposure loop, the optics, the sensor, then the loop meters the result.
        chain = self.chain
        t0 = time.perf_counter()
        t_exp = chain.frame_exposure_s(cam, own)
        signal = chain.optics(img, cam, own, patch, t_exp)
        t1 = time.perf_counter()
        out = chain.sensor(signal, cam, rng, t_exp / chain.exposure.time_s)
        if own is not None:
            chain.meter(cam, out, t_exp)
        self._tick("optics", t1 - t0)
        self._tick("sensor", time.perf_counter() - t1)
        return out

    def _tick(self, stage: str, seconds: float) -> None:
        self.timing_s[stage] = self.timing_s.get(stage, 0.0) + seconds

    def render_rig(
        self,
        own: AircraftState,
        intruder: AircraftState | None,
        rng: np.random.Generator | None = None,
        quality: str = "fast",
    ) -> dict[str, np.ndarray]:
        """All cameras of the rig, in rig order: ``{name: (H, W) uint8}``. The noise of the
        cameras is drawn from ``rng`` in that order."""
        return {name: self.render_frame(own, intruder, name, rng=rng, quality=quality) for name in self.cameras}

    @property
    def stats(self) -> RenderStats:
        return RenderStats(self._n_fast, self._n_ref, self._n_keys)


def states_at(scenario, t_s: float) -> tuple[AircraftState, AircraftState]:
    """Both aircraft on their planned straight tracks at time ``t_s`` (level attitude,
    heading crabbed into the steady wind): the stand-in for flown states until the flight module provides them."""
    from sim.scenario import plan_encounter

    plan = plan_encounter(scenario)

    def state(p, course, ground_speed, heading, airspeed):
        v = ground_speed * np.array([math.cos(course), math.sin(course), 0.0])
        return AircraftState(
            t_s=float(t_s),
            pos_ned_m=np.asarray(p, dtype=float),
            vel_ned_mps=v,
            euler_rad=np.array([0.0, 0.0, heading]),
            rates_body_radps=np.zeros(3),
            airspeed_mps=float(airspeed),
        )

    own = state(plan.own_track_point(t_s), plan.own_course_rad, plan.own_ground_speed_mps, plan.own_heading_rad, plan.own_airspeed_mps)
    intr = state(plan.intruder_track_point(t_s), plan.intruder_course_rad, plan.intruder_ground_speed_mps, plan.intruder_heading_rad,
                 plan.intruder_airspeed_mps)
    return own, intr


def render_scenario_frame(
    scenario,
    t_s: float,
    camera_name: str,
    out_png: str | os.PathLike | None = None,
    *,
    own: AircraftState | None = None,
    intruder: AircraftState | None = None,
    renderer: Renderer | None = None,
    rng: np.random.Generator | None = None,
) -> np.ndarray:
    """Render one camera of a scenario at time ``t_s`` and optionally write it as a PNG.

    The states default to the planned straight tracks (:func:`states_at`); pass flown
    ``own``/``intruder`` states to render those instead. The rig, scene and sensor effects
    come from the scenario's ``[camera]``, ``[scene]`` and ``[sensor_effects]`` sections.
    ``rng=None`` renders the noise-free image. Returns the (H, W) uint8 image.
    """
    if own is None or intruder is None:
        planned_own, planned_intr = states_at(scenario, t_s)
        own = own or planned_own
        intruder = intruder or planned_intr
    if renderer is None:
        renderer = Renderer(
            rig=scenario.camera,
            scene=scenario.scene,
            effects=scenario.sensor_effects,
            intruder_aircraft=scenario.intruder.aircraft,
            render=scenario.render,
        )
    img = renderer.render_frame(own, intruder, camera_name, rng=rng)
    if out_png is not None:
        import cv2

        Path(out_png).parent.mkdir(parents=True, exist_ok=True)
        if not cv2.imwrite(str(out_png), img):
            raise OSError(f"cannot write {out_png}")
    return img


class VideoWriter:
    """Writes the rig's camera streams side by side (rig order, left to right) to an mp4
    (imageio-ffmpeg, H.264). ``overlay(frame_rgb, images, t_s) -> frame_rgb`` may draw on
    each composed (H, W_total, 3) uint8 frame (detections, horizon, text). Use as a context
    manager or call :meth:`close`."""

    def __init__(self, path: str | os.PathLike, fps: float, overlay=None, quality: int = 7):
        import imageio.v2 as imageio

        Path(path).parent.mkdir(parents=True, exist_ok=True)
        self.path = Path(path)
        self.overlay = overlay
        self._writer = imageio.get_writer(str(path), fps=float(fps), codec="libx264", quality=quality, macro_block_size=8)
        self.frames = 0

    def write(self, images: Mapping[str, np.ndarray], t_s: float | None = None) -> None:
        """Append one frame made of the cameras' (H, W) uint8 images."""
        frame = np.concatenate([np.asarray(im) for im in images.values()], axis=1)
        rgb = np.repeat(frame[..., None], 3, axis=2)
        if self.overlay is not None:
            rgb = self.overlay(rgb, images, t_s)
        self._writer.append_data(np.ascontiguousarray(rgb, dtype=np.uint8))
        self.frames += 1

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()
            self._writer = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
