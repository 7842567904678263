"""``eri3d render``: a built-in face or a user's mesh file under given lights, with passes.

Registered on the command line by :mod:`eri3d.app.cli`. Writes into the output folder:

* ``render.png`` -- 8-bit sRGB: the exact sRGB encoding of the clipped linear Lambert
  render, or pyrender's own gamma-2.2 output for ``--shading pbr``;
* ``render.exr`` -- linear light, float32 R, G, B, unclipped (uncompressed OpenEXR,
  :mod:`eri3d.io.exr`); omitted with ``--no-exr``;
* ``render.npz`` -- ``numpy.load(...)``: ``color`` (H, W, 3) float32 linear light (as the
  EXR), ``mask`` (H, W) bool (pixels wholly inside the mesh), ``uv`` (H, W, 2) float32,
  ``normal`` (H, W, 3) float32 world-space unit normals, ``depth`` (H, W) float32 metres
  along the viewing axis, ``face_id`` (H, W) int32 triangle index in the mesh's faces,
  ``bary`` (H, W, 3) float32 barycentrics of the pixel centre in that triangle. The
  background (``face_id == -1``) holds 0 in ``uv``, ``normal``, ``depth`` (not the
  renderer's ``inf``: every stored value is finite) and ``bary``;
* ``render.json`` -- what was rendered: the mesh, the camera (pose, field of view, size),
  the lights and ambient term, shading, supersampling; written last.

Built-in faces are framed by :func:`eri3d.render.scene.front_camera` (0.72 m away); a user
mesh by :func:`eri3d.render.scene.framing_camera` (its bounding sphere fills the view).
"""

from __future__ import annotations

import io
import json
from enum import Enum
from pathlib import Path

import numpy as np
import typer

from ..errors import InputError
from ..faces.albedo import SKIN_TONES_SRGB, skin_albedo
from ..faces.model import load_face_model
from ..faces.presets import EXPRESSIONS, IDENTITIES
from ..geometry.mesh import TexturedMesh
from ..io.exr import encode_exr
from ..io.jsonfiles import parse_json
from ..io.meshfiles import MeshData, read_mesh, welded_normals
from ..io.outputs import OutputFolder
from ..render.renderer import shared_renderer
from ..render.scene import DEFAULT_AMBIENT, DEFAULT_LIGHTS, Scene, framing_camera, front_camera, lights_from_dict
from .commands import MAX_RENDER_SIDE, detail, guarded, say, warn

__all__ = ["textured_mesh", "read_lights", "RENDER_FILES", "MAX_RENDER_SIDE", "MAX_LIGHTS_FILE_BYTES"]

RENDER_PASSES = ("uv", "normal", "depth", "face_id", "bary")
RENDER_FILES = ("render.png", "render.exr", "render.npz", "render.json")
MAX_LIGHTS_FILE_BYTES = 1 << 20


class Shading(str, Enum):
    lambert = "lambert"
    pbr = "pbr"


def textured_mesh(data: MeshData) -> TexturedMesh:
    """A :class:`~eri3d.geometry.TexturedMesh` of a mesh read from a file: the file's UVs
    (zeros if it has none), its normals (area-weighted normals of the position-welded
    surface, :func:`~eri3d.io.meshfiles.welded_normals`, if it has none) and its texture
    (linear RGB; ``None``: albedo 1). Vertex colours are not carried over."""
    v, f = data.vertices, data.faces
    uv = data.uv if data.uv is not None else np.zeros((len(v), 2))
    normals = data.normals if data.normals is not None else welded_normals(v, f)
    return TexturedMesh(v, f, uv, normals, data.texture)


def read_lights(path: Path):
    """``(lights, ambient)`` from a JSON lights file (format: :func:`eri3d.render.scene.lights_from_dict`)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: lights file not found")
    if path.stat().st_size > MAX_LIGHTS_FILE_BYTES:
        raise InputError(
            f"{path}: {path.stat().st_size} bytes; a lights file is a small JSON document (at most "
            f"{MAX_LIGHTS_FILE_BYTES} bytes)"
        )
    try:
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError:
        raise InputError(f"{path}: not UTF-8 text; expected a JSON lights file") from None
    return lights_from_dict(parse_json(text, path, "lights"), name=str(path))


def _builtin_face(identity: str, expression: str, tone: str | None, wrinkles: bool, subdivisions, texture_size, seed):
    if identity not in IDENTITIES and identity != "default":
        raise InputError(f"--identity: unknown identity {identity!r}; valid: default, {', '.join(IDENTITIES)}")
    if expression not in EXPRESSIONS:
        raise InputError(f"--expression: unknown expression {expression!r}; valid: {', '.join(EXPRESSIONS)}")
    if tone is not None and tone not in SKIN_TONES_SRGB:
        raise InputError(f"--tone: unknown skin tone {tone!r}; valid: {', '.join(SKIN_TONES_SRGB)}")
    if not 0 <= subdivisions <= 3:
        raise InputError(f"--subdivisions: {subdivisions}; expected 0..3")
    if not 8 <= texture_size <= 8192:
        raise InputError(f"--texture-size: {texture_size}; expected 8..8192 texels")
    if seed < 0:
        raise InputError(f"--seed: {seed}; expected an integer >= 0")
    model = load_face_model()
    tone = tone or (model.identity_tone(identity) if identity != "default" else "medium")
    albedo = skin_albedo(tone, seed=seed, size=texture_size, model=model)
    detail(f"built-in face {identity}, {expression}, tone {tone}, subdivisions {subdivisions}")
    mesh = model.mesh(identity, expression, wrinkles=wrinkles, subdivisions=subdivisions, albedo=albedo)
    return mesh, {"identity": identity, "expression": expression, "tone": tone, "wrinkles": wrinkles, "seed": seed}


def _npz(**arrays) -> bytes:
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    return buf.getvalue()


@guarded
def render(
    mesh_file: Path | None = typer.Argument(
        None,
        metavar="MESH",
        show_default=False,
        help="A mesh file to render (.obj with its .mtl and texture, .glb, .gltf, .ply); omit it to render a "
        "built-in face (--identity, --expression, --tone).",
    ),
    identity: str = typer.Option(
        "erik", "--identity", help=f"Built-in person: default, {', '.join(IDENTITIES)}. Ignored with MESH."
    ),
    expression: str = typer.Option(
        "neutral", "--expression", help=f"Built-in expression: {', '.join(EXPRESSIONS)}. Ignored with MESH."
    ),
    tone: str | None = typer.Option(
        None,
        "--tone",
        show_default=False,
        help=f"Skin tone of the built-in face's albedo: {', '.join(SKIN_TONES_SRGB)} (default: the person's own).",
    ),
    wrinkles: bool = typer.Option(True, "--wrinkles/--no-wrinkles", help="The built-in expression's creases."),
    subdivisions: int = typer.Option(2, "--subdivisions", help="Loop subdivision level of the built-in face (0-3)."),
    texture_size: int = typer.Option(1024, "--texture-size", help="Built-in albedo texture size in texels (8-8192)."),
    seed: int = typer.Option(0, "--seed", help="Seed of the built-in albedo (blotches, pores, iris colour)."),
    yaw: float = typer.Option(
        0.0, "--yaw", help="Turn the camera this many degrees about the vertical axis (+: towards the subject's left)."
    ),
    size: int = typer.Option(512, "--size", help="Image width and height in pixels (16-4096)."),
    lights_file: Path | None = typer.Option(
        None,
        "--lights",
        show_default=False,
        help='JSON file: {"lights": [{"type": "directional", "direction": [x, y, z], "color": [r, g, b], '
        '"intensity": 1}, {"type": "point", "position": [x, y, z], ...}], "ambient": [r, g, b]} (linear RGB, '
        "metres, +Y up, the face looks +Z; at most 4 lights of each type). Default: the demo's key and fill "
        "lights, ambient 0.06.",
    ),
    shading: Shading = typer.Option(
        Shading.lambert,
        "--shading",
        help="lambert: the paper's exact linear Lambert model; pbr: pyrender's physically based shader (8-bit, "
        "gamma 2.2).",
    ),
    supersample: int | None = typer.Option(
        None,
        "--supersample",
        show_default=False,
        help="Antialiasing: render K times larger and average K x K blocks (odd K; default 3 for lambert; pbr "
        "uses its own 4x MSAA and takes only 1).",
    ),
    albedo: bool = typer.Option(
        True, "--albedo/--no-albedo", help="Use the texture; --no-albedo renders shading only (albedo 1)."
    ),
    exr: bool = typer.Option(True, "--exr/--no-exr", help="Also write render.exr (linear float32 RGB)."),
    out: Path = typer.Option(Path("eri3d-render"), "--out", "-o", help="Output folder (created if missing)."),
) -> None:
    """Render a built-in face or a mesh file under given lights: render.png (8-bit sRGB),
    render.exr (linear float32), render.npz (linear colour and the uv, normal, depth,
    face_id, bary and mask passes) and render.json (camera, lights, settings)."""
    k = supersample if supersample is not None else (3 if shading is Shading.lambert else 1)
    if not 16 <= size <= MAX_RENDER_SIDE:
        raise InputError(f"--size: {size}; expected 16..{MAX_RENDER_SIDE} pixels")
    if k < 1 or k % 2 == 0:
        raise InputError(f"--supersample: {k}; expected an odd integer >= 1 (1 = no antialiasing)")
    if shading is Shading.pbr and k != 1:
        raise InputError("--supersample: only 1 with --shading pbr (pyrender's output is 8-bit, with its own MSAA)")
    if size * k > MAX_RENDER_SIDE:
        raise InputError(
            f"--size {size} x --supersample {k} = {size * k} pixels per side; at most {MAX_RENDER_SIDE} "
            "(the float render targets take about 80 bytes per pixel): lower --size or --supersample"
        )
    if not np.isfinite(yaw):
        raise InputError(f"--yaw: {yaw}; expected a finite angle in degrees")
    lights, ambient = read_lights(lights_file) if lights_file is not None else (DEFAULT_LIGHTS, DEFAULT_AMBIENT)
    inputs = [p for p in (mesh_file, lights_file) if p is not None]
    folder = OutputFolder(out, protect=inputs, last="render.json")
    try:
        folder.check_names(RENDER_FILES)
        if mesh_file is not None:
            data = read_mesh(mesh_file)
            if data.texture is None and data.vertex_colors is not None:
                warn(f"{mesh_file}: vertex colours are not rendered (only a texture is); rendering with albedo 1")
            mesh = textured_mesh(data)
            camera = framing_camera(mesh.vertices, size, yaw_deg=yaw)
            source = {"file": str(mesh_file), "vertices": len(mesh.vertices), "faces": len(mesh.faces)}
            detail(f"read {mesh_file}: {len(mesh.vertices)} vertices, {len(mesh.faces)} triangles")
        else:
            mesh, source = _builtin_face(identity, expression, tone, wrinkles, subdivisions, texture_size, seed)
            camera = front_camera(size, yaw_deg=yaw)
        scene = Scene(camera, lights, ambient)
        detail(f"rendering {size}x{size}, {shading.value}, supersample {k}, {len(lights)} lights")
        res = scene.render(
            shared_renderer(size, size),
            mesh,
            shading=shading.value,
            albedo=albedo,
            passes=RENDER_PASSES,
            supersample=k,
        )
        linear = res.linear
        if not np.all(np.isfinite(linear)):
            raise InputError("the render overflows float32 (Inf): the lights are too bright; lower their intensities")
        folder.write_png("render.png", res.display, linear=False)
        if exr:
            folder.write_bytes("render.exr", encode_exr(linear))
        background = res.face_id < 0
        folder.write_bytes(
            "render.npz",
            _npz(
                color=linear,
                mask=res.mask,
                uv=res.uv,
                normal=res.normal,
                depth=np.where(background, np.float32(0), res.depth),
                face_id=res.face_id,
                bary=res.bary,
            ),
        )
        doc = {
            "mesh": source,
            "shading": shading.value,
            "supersample": k,
            "albedo": albedo and mesh.texture is not None,
            "camera": {
                "width": camera.width,
                "height": camera.height,
                "yfov_deg": float(np.rad2deg(camera.yfov)),
                "yaw_deg": yaw,
                "pose": camera.pose.tolist(),
                "znear": camera.znear,
                "zfar": camera.zfar,
            },
            "lights": [_light_doc(light) for light in lights],
            "ambient": list(ambient),
            "covered_pixels": int((~background).sum()),
            "color_space": {"render.png": "sRGB 8-bit (display)", "render.exr": "linear", "render.npz": "linear"},
        }
        folder.write_text("render.json", json.dumps(doc, indent=2) + "\n")
    except BaseException:
        folder.abort()
        raise
    written = folder.commit()
    if not doc["covered_pixels"]:
        warn("the mesh covers no pixel of the image (is the camera behind it, or the mesh off-screen?)")
    say(
        f"eri3d render: {size}x{size} {shading.value}; wrote {', '.join(p.name for p in written)} "
        f"to {Path(out).resolve()}"
    )


def _light_doc(light) -> dict:
    if hasattr(light, "direction"):
        return {
            "type": "directional",
            "direction": light.direction.tolist(),
            "color": light.color.tolist(),
            "intensity": light.intensity,
        }
    return {
        "type": "point",
        "position": light.position.tolist(),
        "color": light.color.tolist(),
        "intensity": light.intensity,
    }
