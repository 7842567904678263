"""Offscreen rendering of textured meshes under fixed lights: exact linear Lambert, pyrender's
PBR, and the geometry passes the texture-space pipeline needs.

The paper's ratio image (Eq. 4, ``R = I' / I``) is exact only for Lambertian surfaces
(Eqs. 1-3); to validate it we need renders whose maths is known exactly. Two shading
models are offered:

``shading="lambert"``
    A custom GLSL program plugged into pyrender's program cache computes, at each pixel
    centre (no multisampling: every pixel is exactly one surface point),
    ``I = rho * (ambient + sum_i I_i c_i max(n . l_i, 0))`` (Eqs. 1-2 of the paper).
    Directional light ``i``: ``l_i = -direction / |direction|``. Point light ``i`` at
    ``p_i``: ``l_i = (p_i - x) / |p_i - x|`` and the term is divided by ``|p_i - x|**2``
    (inverse-square falloff). ``n`` is the mesh's vertex normals interpolated
    (perspective-correctly) and renormalised per pixel. ``rho`` is the albedo texture
    sampled bilinearly (``GL_LINEAR``, no mipmaps, clamp to edge, no sRGB conversion,
    stored as 32-bit float), or 1 with ``albedo=False`` or no texture. The result is read
    back as float32 linear light: no gamma, no clamp, no 8-bit quantisation.
``shading="pbr"``
    pyrender's own ``mesh.frag`` (GGX specular, dielectric, roughness 0.6, 4x MSAA),
    for realism. Its output is ``clamp(pow(c, 1/2.2), 0, 1)`` read back as 8 bits;
    ``RenderResult.color`` holds those bytes / 255, i.e. *gamma-2.2-encoded* values in
    [0, 1], not linear light. The albedo texture is handed over sRGB-encoded (exact
    curve), which pyrender's shader decodes exactly, so ``rho`` is the same as above. Its
    diffuse term carries a ``1/pi`` and a ``(1 - F)`` factor: light intensities mean
    something different than in the Lambert model. Passes (and the mask) come from an
    extra single-sample draw of the Lambert/geometry program.

All arrays in :class:`RenderResult` have row 0 at the top of the image and pixel centres
at integers, as :meth:`eri3d.geometry.camera.Camera.project`.

UVs follow the package convention (u right, v up, texture row 0 is ``v = 1``): texel
``(row, col)`` is sampled at ``((1 - v) * H - 0.5, u * W - 0.5)``.

Only this module touches OpenGL. One EGL context is created per process (a second one
is unreliable with Mesa) and shared by every :class:`Renderer`; meshes and textures are
uploaded once and cached by the identity of their arrays (bounded, least recently used
dropped first), so re-rendering with another camera or other lights uploads nothing; the
arrays of a rendered :class:`~eri3d.geometry.mesh.TexturedMesh` must therefore not be modified in
place.
"""

from __future__ import annotations

import dataclasses
import functools
import os
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core.checks import check_vec3
from ..core.color import linear_to_srgb
from ..errors import InputError, RenderingUnavailableError
from ..geometry.camera import Camera
from ..geometry.mesh import TexturedMesh
from .lights import DirectionalLight, PointLight
from .masks import interior_mask, pixel_footprint

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

MAX_LIGHTS_PER_TYPE = 4
PASSES = ("color", "uv", "normal", "depth", "face_id", "bary")
CACHE_SIZE = 8
"""GPU meshes and GPU textures kept per renderer (least recently used are dropped)."""
PBR_ROUGHNESS = 0.6

_SHADER_DIR = Path(__file__).parent / "shaders"
_INSTALL_HINT = (
    "eri3d renders headless through EGL with Mesa. On Debian/Ubuntu install it with "
    "`apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri`, and leave PYOPENGL_PLATFORM "
    "unset or set it to 'egl'."
)


# --- results ------------------------------------------------------------------------


@dataclass
class RenderResult:
    """What :meth:`Renderer.render` returns; every array is ``(H, W[, C])``, row 0 at the top.

    Attributes
    ----------
    color : (H, W, 3) float32
        ``shading="lambert"``: exact linear ``rho * (ambient + sum_i I_i c_i max(n.l_i, 0))``,
        unclamped, no gamma, 0 on the background. ``shading="pbr"``: pyrender's 8-bit
        output / 255, gamma-2.2-encoded, in [0, 1], background 0.
    mask : (H, W) bool
        Pixels fully inside one mesh's image: see :func:`interior_mask`.
    uv : (H, W, 2) float32 or None
        Interpolated texture coordinates (u right, v up); 0 on the background.
    normal : (H, W, 3) float32 or None
        World-space unit normals used for shading; 0 on the background.
    depth : (H, W) float32 or None
        Distance along the camera's viewing axis in metres (as ``Camera.project``);
        ``inf`` on the background.
    face_id : (H, W) int32 or None
        Index of the triangle seen at the pixel centre in its mesh's ``faces``; -1 on the
        background.
    bary : (H, W, 3) float32 or None
        Barycentric coordinates of the pixel centre's surface point in that triangle
        (perspective-correct, summing to 1); 0 on the background.
    mesh_index : (H, W) int32 or None
        Which of the rendered meshes is seen (-1 background); with ``face_id``.
    shading : str
        ``"lambert"`` or ``"pbr"``: says how ``color`` is encoded.
    """

    color: np.ndarray
    mask: np.ndarray
    uv: np.ndarray | None = None
    normal: np.ndarray | None = None
    depth: np.ndarray | None = None
    face_id: np.ndarray | None = None
    bary: np.ndarray | None = None
    mesh_index: np.ndarray | None = None
    shading: str = "lambert"

    @property
    def linear(self) -> np.ndarray:
        """``color`` as linear light: itself for Lambert, pyrender's ``c ** 2.2`` decoded for PBR."""
        return self.color if self.shading == "lambert" else pbr_to_linear(self.color)

    @property
    def display(self) -> np.ndarray:
        """``color`` display-encoded in [0, 1]: exact sRGB of the clipped linear Lambert
        output, or pyrender's own gamma-2.2 PBR output."""
        return linear_to_srgb(np.clip(self.color, 0.0, 1.0)) if self.shading == "lambert" else self.color


PBR_GAMMA = 2.2
"""pyrender's PBR shader encodes its output with ``pow(c, 1 / 2.2)``."""


def pbr_to_linear(display) -> np.ndarray:
    """pyrender's gamma-2.2 PBR output in [0, 1] -> linear light, float32."""
    return (np.asarray(display, np.float32) ** np.float32(PBR_GAMMA)).astype(np.float32)


def linear_to_pbr(linear) -> np.ndarray:
    """Linear light -> the gamma-2.2 encoding of pyrender's PBR output, clipped to [0, 1]."""
    return (np.clip(np.asarray(linear, np.float32), 0.0, 1.0) ** np.float32(1.0 / PBR_GAMMA)).astype(np.float32)


# --- OpenGL (imported lazily, so `import eri3d.render.renderer` works without a GL stack) -----------


@functools.cache
def _gl():
    """The GL-side classes and the process's single EGL context, created on first use."""
    try:
        platform_name = os.environ.get("PYOPENGL_PLATFORM")
        if platform_name != "egl":
            raise RuntimeError(f"PYOPENGL_PLATFORM={platform_name!r} is not supported (only 'egl')")
        import pyrender
        from OpenGL import GL
        from pyrender.platforms import egl

        platform = egl.EGLPlatform(1, 1, device=egl.get_device_by_index(0))
        platform.init_context()
        platform.make_current()
    except Exception as exc:  # any failure of the GL stack, deep inside PyOpenGL/EGL
        raise RenderingUnavailableError(
            f"cannot create an OpenGL context ({type(exc).__name__}: {exc}). {_INSTALL_HINT}"
        ) from exc
    return _build_gl_classes(pyrender, GL, platform)


def _build_gl_classes(pyrender, GL, platform):
    """Define the pyrender subclasses (needs pyrender imported); returns a namespace."""

    class LinearTexture(pyrender.Texture):
        """A float32 RGB texture: GL_RGB32F, bilinear, no mipmaps, clamp to edge.

        Rows are flipped on upload, as pyrender does, so texture row 0 is ``v = 1``.
        (pyrender's own ``Texture`` quantises float sources to 8 bits, and mipmaps.)
        """

        @property
        def source(self):
            return self._source

        @source.setter
        def source(self, value):
            self._source = None if value is None else np.ascontiguousarray(value, dtype=np.float32)
            self._is_transparent = False

        def _add_to_context(self):
            self._texid = GL.glGenTextures(1)
            GL.glBindTexture(GL.GL_TEXTURE_2D, self._texid)
            h, w = self.source.shape[:2]
            data = np.ascontiguousarray(self.source[::-1], dtype=np.float32)
            GL.glPixelStorei(GL.GL_UNPACK_ALIGNMENT, 1)
            GL.glTexImage2D(GL.GL_TEXTURE_2D, 0, GL.GL_RGB32F, w, h, 0, GL.GL_RGB, GL.GL_FLOAT, data)
            for param, value in (
                (GL.GL_TEXTURE_MIN_FILTER, GL.GL_LINEAR),
                (GL.GL_TEXTURE_MAG_FILTER, GL.GL_LINEAR),
                (GL.GL_TEXTURE_WRAP_S, GL.GL_CLAMP_TO_EDGE),
                (GL.GL_TEXTURE_WRAP_T, GL.GL_CLAMP_TO_EDGE),
                (GL.GL_TEXTURE_MAX_LEVEL, 0),
            ):
                GL.glTexParameteri(GL.GL_TEXTURE_2D, param, value)
            GL.glBindTexture(GL.GL_TEXTURE_2D, 0)

    class ProgramCache(pyrender.shader_program.ShaderProgramCache):
        """pyrender's cache; in Lambert mode ``mesh.*`` is replaced by eri3d's program."""

        lambert = False

        def get_program(self, vertex_shader, fragment_shader, geometry_shader=None, defines=None):
            if self.lambert and fragment_shader == "mesh.frag":
                vertex_shader, fragment_shader, geometry_shader = (
                    str(_SHADER_DIR / f"lambert.{ext}") for ext in ("vert", "frag", "geom")
                )
            return super().get_program(vertex_shader, fragment_shader, geometry_shader, defines)

    class FloatPassRenderer(pyrender.Renderer):
        """pyrender's renderer with a float, single-sample, 4-target framebuffer for the
        Lambert/geometry program, and GPU resources kept across scenes (eri3d's caches
        decide what to free)."""

        def __init__(self, width, height):
            super().__init__(width, height)
            self._program_cache = ProgramCache()
            self.float_mode = False
            self.reads = (0, 1)
            self.labels = {}
            self.lights = ()
            self.ambient = np.zeros(3)
            self._float_fb = None
            self._float_dims = None

        def _update_context(self, scene, flags):
            for mesh in scene.meshes:
                for p in mesh.primitives:
                    if not p._in_context():
                        p._add_to_context()
                    for t in p.material.textures:
                        if not t._in_context():
                            t._add_to_context()

        def _sorted_mesh_nodes(self, scene):
            return sorted(scene.mesh_nodes, key=self.labels.__getitem__)  # fixed draw order

        def _bind_lighting(self, scene, program, node, flags):
            # pyrender iterates a set of light nodes: the order (and so the float sum)
            # would change between runs; bind eri3d's lights in the order given instead.
            program.set_uniform("ambient_light", np.asarray(self.ambient, np.float32))
            program.set_uniform("mesh_label", float(self.labels[node]))
            counts = {"directional_lights": 0, "point_lights": 0}
            for light in self.lights:
                kind = "directional_lights" if isinstance(light, DirectionalLight) else "point_lights"
                base = f"{kind}[{counts[kind]}]."
                counts[kind] += 1
                if kind == "point_lights":
                    program.set_uniform(base + "position", light.position)
                else:
                    program.set_uniform(base + "direction", light.direction)
                program.set_uniform(base + "color", light.color)
                program.set_uniform(base + "intensity", light.intensity)
            for kind, n in counts.items():
                program.set_uniform(f"n_{kind}", n)
            program.set_uniform("n_spot_lights", 0)

        def _configure_forward_pass_viewport(self, flags):
            if not self.float_mode:
                return super()._configure_forward_pass_viewport(flags)
            self._configure_float_framebuffer()
            GL.glBindFramebuffer(GL.GL_DRAW_FRAMEBUFFER, self._float_fb)
            GL.glDrawBuffers(4, [GL.GL_COLOR_ATTACHMENT0 + i for i in range(4)])
            GL.glViewport(0, 0, self.viewport_width, self.viewport_height)
            GL.glEnable(GL.GL_DEPTH_TEST)
            GL.glDepthMask(GL.GL_TRUE)
            GL.glDepthFunc(GL.GL_LESS)
            GL.glDepthRange(0.0, 1.0)

        def _configure_float_framebuffer(self):
            dims = (self.viewport_width, self.viewport_height)
            if self._float_fb is not None and self._float_dims == dims:
                return
            self._delete_float_framebuffer()
            self._float_rbs = list(GL.glGenRenderbuffers(5))
            self._float_fb = GL.glGenFramebuffers(1)
            GL.glBindFramebuffer(GL.GL_FRAMEBUFFER, self._float_fb)
            for i, rb in enumerate(self._float_rbs):
                GL.glBindRenderbuffer(GL.GL_RENDERBUFFER, rb)
                fmt = GL.GL_DEPTH_COMPONENT24 if i == 4 else GL.GL_RGBA32F
                GL.glRenderbufferStorage(GL.GL_RENDERBUFFER, fmt, *dims)
                att = GL.GL_DEPTH_ATTACHMENT if i == 4 else GL.GL_COLOR_ATTACHMENT0 + i
                GL.glFramebufferRenderbuffer(GL.GL_FRAMEBUFFER, att, GL.GL_RENDERBUFFER, rb)
            status = GL.glCheckFramebufferStatus(GL.GL_FRAMEBUFFER)
            if status != GL.GL_FRAMEBUFFER_COMPLETE:
                raise RenderingUnavailableError(f"float framebuffer incomplete (status {status}). {_INSTALL_HINT}")
            self._float_dims = dims

        def _delete_float_framebuffer(self):
            if self._float_fb is not None:
                GL.glDeleteFramebuffers(1, [self._float_fb])
                GL.glDeleteRenderbuffers(5, self._float_rbs)
            self._float_fb = None

        def _read_main_framebuffer(self, scene, flags):
            if not self.float_mode:
                return super()._read_main_framebuffer(scene, flags)
            w, h = self._float_dims
            GL.glBindFramebuffer(GL.GL_READ_FRAMEBUFFER, self._float_fb)
            out = {}
            for i in self.reads:
                GL.glReadBuffer(GL.GL_COLOR_ATTACHMENT0 + i)
                buf = GL.glReadPixels(0, 0, w, h, GL.GL_RGBA, GL.GL_FLOAT)
                out[i] = np.frombuffer(buf, dtype=np.float32).reshape(h, w, 4)[::-1]
            return out

        def delete(self):
            self._delete_float_framebuffer()
            super().delete()

    class MatrixCamera(pyrender.camera.Camera):
        """A pyrender camera whose projection is exactly ``Camera.projection_matrix()``."""

        def __init__(self, camera: Camera):
            super().__init__(znear=camera.znear, zfar=camera.zfar)
            self._P = camera.projection_matrix()

        def get_projection_matrix(self, width=None, height=None):
            return self._P

    return _GLNamespace(pyrender, GL, platform, LinearTexture, FloatPassRenderer, MatrixCamera)


@dataclass(frozen=True)
class _GLNamespace:
    pyrender: object
    GL: object
    platform: object
    LinearTexture: type
    FloatPassRenderer: type
    MatrixCamera: type


class _LRU:
    """A bounded cache keyed by array identity; evicted values are handed to ``drop``."""

    def __init__(self, size: int, drop):
        self._items: OrderedDict = OrderedDict()
        self._size, self._drop = size, drop

    def get(self, arrays: tuple, make):
        key = tuple(id(a) for a in arrays)
        if key in self._items:
            self._items.move_to_end(key)
            return self._items[key][1]
        value = make()
        self._items[key] = (arrays, value)  # holding the arrays keeps their ids unique
        while len(self._items) > self._size:
            self._drop(self._items.popitem(last=False)[1][1])
        return value

    def clear(self):
        while self._items:
            self._drop(self._items.popitem()[1][1])


# --- the public renderer ----------------------------------------------------------------------


class Renderer:
    """Offscreen renderer: one per process is enough (see :func:`shared_renderer`).

    Parameters
    ----------
    width, height : int
        Initial framebuffer size; each render uses its camera's ``width``/``height``.

    Raises
    ------
    RenderingUnavailableError
        No usable EGL/OpenGL stack; the message says what to install.
    """

    def __init__(self, width: int = 512, height: int = 512):
        self._g = _gl()
        self._g.platform.make_current()
        self._r = self._g.FloatPassRenderer(int(width), int(height))
        self._geometry = _LRU(CACHE_SIZE, lambda mesh: [p.delete() for p in mesh.primitives])
        self._textures = _LRU(2 * CACHE_SIZE, lambda tex: tex.delete())

    def render(
        self,
        meshes: TexturedMesh | Sequence[TexturedMesh],
        camera: Camera,
        lights: Sequence[DirectionalLight | PointLight] = (),
        *,
        shading: str = "lambert",
        ambient=(0.0, 0.0, 0.0),
        albedo: bool = True,
        passes: Sequence[str] = ("color",),
        supersample: int = 1,
    ) -> RenderResult:
        """Render meshes seen by ``camera`` under fixed ``lights``.

        Parameters
        ----------
        meshes : TexturedMesh or sequence of TexturedMesh
            Geometry in world coordinates (metres).
        camera : eri3d.geometry.camera.Camera
            Pose, projection and image size (``camera.width`` x ``camera.height``).
        lights : sequence of DirectionalLight / PointLight
            At most 4 of each type. No shadows.
        shading : {"lambert", "pbr"}
            See the module docstring for exactly what each returns.
        ambient : (3,) float
            Ambient irradiance added to the lights' (linear RGB, >= 0).
        albedo : bool
            ``False`` renders shading only (albedo 1), so a shading ratio can be read
            directly.
        passes : sequence of str
            Any of ``"color", "uv", "normal", "depth", "face_id", "bary"``; colour and mask
            are always returned, the others are ``None`` unless asked for (``face_id``
            also fills ``mesh_index``).
        supersample : odd int >= 1
            Antialiasing for ``shading="lambert"``: render at ``k`` times the size and
            average each ``k x k`` block of colour. The average is linear, so the render
            stays an exact linear function of albedo and lights (Eq. 5 and Section 3.2
            hold for it as for a single-sample render); with ``k`` odd the centre
            sub-sample lies on the pixel centre, and every pass (uv, normal, depth, face
            id, barycentrics) is that centre sub-sample's. A pixel is in ``mask`` when
            all its sub-samples are.

        Returns
        -------
        RenderResult
        """
        k = supersample
        if not isinstance(k, (int, np.integer)) or k < 1 or k % 2 == 0:
            raise InputError(f"supersample: {k!r}; expected an odd integer >= 1 (1 = no antialiasing)")
        if k > 1:
            if shading != "lambert":
                raise InputError("supersample: only for shading='lambert' (pyrender's PBR output is 8-bit)")
            big = dataclasses.replace(camera, width=camera.width * k, height=camera.height * k)
            res = self.render(meshes, big, lights, shading=shading, ambient=ambient, albedo=albedo, passes=passes)
            return _downsample(res, camera, int(k))
        if self._r is None:
            raise RuntimeError("this Renderer was closed; use eri3d.render.renderer.shared_renderer()")
        meshes = [meshes] if isinstance(meshes, TexturedMesh) else list(meshes)
        self._check(meshes, camera, lights, shading, passes)
        ambient = check_vec3(ambient, "ambient", non_negative=True)
        g = self._g
        g.platform.make_current()
        r = self._r
        r.viewport_width, r.viewport_height = camera.width, camera.height
        r.lights, r.ambient, r.labels = list(lights), ambient, {}
        scene = g.pyrender.Scene(bg_color=np.zeros(4))
        for label, mesh in enumerate(meshes, start=1):
            r.labels[scene.add(self._gpu_mesh(mesh, albedo, shading == "pbr"))] = label
        scene.add(g.MatrixCamera(camera), pose=camera.pose)
        r.float_mode = r._program_cache.lambert = True
        r.reads = sorted({0, 1} | ({2} if "normal" in passes else set()) | ({3} if "bary" in passes else set()))
        targets = r.render(scene, g.pyrender.RenderFlags.OFFSCREEN)
        pbr = None
        if shading == "pbr":
            r.float_mode = r._program_cache.lambert = False
            pbr, _ = r.render(scene, g.pyrender.RenderFlags.OFFSCREEN)
        return self._result(targets, pbr, camera, passes)

    def _result(self, targets, pbr, camera, passes) -> RenderResult:
        label, geo = targets[0][..., 3], targets[1]
        covered = label > 0
        depth = np.where(covered, geo[..., 2], np.float32(np.inf))
        mask = interior_mask(label, depth, pixel_footprint(camera, depth))
        color = targets[0][..., :3] if pbr is None else pbr.astype(np.float32) / np.float32(255)
        res = RenderResult(color=np.ascontiguousarray(color), mask=mask, shading="lambert" if pbr is None else "pbr")
        if "uv" in passes:
            res.uv = np.ascontiguousarray(geo[..., :2])
        if "depth" in passes:
            res.depth = depth
        if "face_id" in passes:
            res.face_id = np.where(covered, geo[..., 3], -1).astype(np.int32)
            res.mesh_index = (label - 1).astype(np.int32)
        if "normal" in passes:
            res.normal = np.ascontiguousarray(targets[2][..., :3])
        if "bary" in passes:
            res.bary = np.ascontiguousarray(targets[3][..., :3])
        return res

    # --- helpers -------------------------------------------------------------------------

    @staticmethod
    def _check(meshes, camera, lights, shading, passes):
        if not meshes or not all(isinstance(m, TexturedMesh) for m in meshes):
            raise InputError("meshes must be a TexturedMesh or a non-empty sequence of TexturedMesh")
        if any(len(m.faces) >= 2**24 for m in meshes):
            raise InputError("meshes: at most 2**24 - 1 triangles per mesh (face ids are read back as float32)")
        if not isinstance(camera, Camera):
            raise InputError(f"camera must be an eri3d.geometry.camera.Camera, got {type(camera).__name__}")
        for kind in (DirectionalLight, PointLight):
            if sum(isinstance(light, kind) for light in lights) > MAX_LIGHTS_PER_TYPE:
                raise InputError(f"lights: at most {MAX_LIGHTS_PER_TYPE} {kind.__name__}s")
        if not all(isinstance(light, (DirectionalLight, PointLight)) for light in lights):
            raise InputError("lights must be eri3d.render.DirectionalLight or PointLight objects")
        if shading not in ("lambert", "pbr"):
            raise InputError(f"shading must be 'lambert' or 'pbr', got {shading!r}")
        if isinstance(passes, str) or not set(passes) <= set(PASSES):
            raise InputError(f"passes must be a sequence drawn from {PASSES}, got {passes!r}")

    def _gpu_mesh(self, mesh: TexturedMesh, albedo: bool, pbr: bool):
        """The cached pyrender mesh of ``mesh``'s geometry, with this render's material."""
        pyrender = self._g.pyrender

        def upload():
            prim = pyrender.Primitive(
                positions=mesh.vertices.astype(np.float32),
                normals=mesh.normals.astype(np.float32),
                texcoord_0=mesh.uv.astype(np.float32),
                indices=mesh.faces.astype(np.uint32),
            )
            return pyrender.Mesh([prim])

        gpu = self._geometry.get((mesh.vertices, mesh.faces, mesh.uv, mesh.normals), upload)
        texture = None
        if albedo and mesh.texture is not None:
            encode = linear_to_srgb if pbr else (lambda t: t)
            texture = self._textures.get(
                (mesh.texture, pbr), lambda: self._g.LinearTexture(source=encode(mesh.texture), source_channels="RGB")
            )
        gpu.primitives[0].material = pyrender.MetallicRoughnessMaterial(
            baseColorFactor=np.ones(4),
            baseColorTexture=texture,
            metallicFactor=0.0,
            roughnessFactor=PBR_ROUGHNESS,
        )
        return gpu

    def close(self) -> None:
        """Free this renderer's GPU meshes, textures and framebuffers (the context stays)."""
        if self._r is None:
            return
        self._g.platform.make_current()
        self._geometry.clear()
        self._textures.clear()
        self._r.delete()
        self._r = None


def _downsample(res: RenderResult, camera: Camera, k: int) -> RenderResult:
    """A ``k``-times supersampled render reduced to ``camera``'s size: colour averaged over
    each ``k x k`` block (in float64, then float32), passes from the centre sub-sample,
    mask where the whole block is masked."""
    h, w = camera.height, camera.width
    c = k // 2

    def block(a):
        return a.reshape(h, k, w, k, *a.shape[2:])

    def centre(a):
        return None if a is None else np.ascontiguousarray(a[c::k, c::k])

    color = block(res.color.astype(np.float64)).mean(axis=(1, 3)).astype(np.float32)
    mask = block(res.mask).all(axis=(1, 3))
    return RenderResult(
        color,
        mask,
        centre(res.uv),
        centre(res.normal),
        centre(res.depth),
        centre(res.face_id),
        centre(res.bary),
        centre(res.mesh_index),
        res.shading,
    )


_SHARED: Renderer | None = None


def shared_renderer(width: int = 512, height: int = 512) -> Renderer:
    """The process-wide :class:`Renderer` (created on first call; each render sets its size
    from its camera, so ``width``/``height`` only matter the first time)."""
    global _SHARED
    if _SHARED is None or _SHARED._r is None:
        _SHARED = Renderer(width, height)
    return _SHARED
