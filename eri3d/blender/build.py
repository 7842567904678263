"""A ``.blend`` that carries eri3d's wrinkle maps: open it in Blender, move a shape key, and the
creases come with it, with no eri3d installed (issue 19, item 1).

What :func:`write_wrinkle_blend` writes (names in Blender's conventions):

* object and mesh ``Head``: the identity's neutral smooth head, welded (one vertex per
  surface point: Blender's smooth normals are continuous across UV seams), Z up and
  facing -Y (:mod:`eri3d.blender.convert`), smooth shaded, UV map ``UVMap``;
* shape keys ``Basis`` and the 52 ARKit blendshapes by their ARKit names
  (``mouthSmileLeft``: the subject's left), each the blendshape at weight 1, relative to
  ``Basis``, sliders 0..1;
* images, packed into the file (a relative ``//textures/...`` name, no absolute path):
  ``Albedo`` (16-bit sRGB PNG) and ``Wrinkle Maps 1`` .. ``n`` (float32 OpenEXR, ZIP,
  Non-Color): ``log R_i`` of three blendshapes per image, in R, G, B
  (:class:`~eri3d.texture.wrinklemaps.WrinkleMaps`, unquantised);
* node group ``ERI Wrinkle Maps``: inputs ``Albedo`` and one weight per map, outputs
  ``Color = Albedo * Ratio`` and ``Ratio = exp(sum_i s_i log R_i)``, a chain of
  Multiply Add math nodes and one Exponent (:func:`eri3d.texture.wrinklemaps.compose`);
* material ``Skin``: ``Albedo`` image -> ``ERI Wrinkle Maps`` -> Diffuse BSDF (roughness 0:
  Lambert, the shading the maps were baked for) -> Material Output. Each weight input of
  the group node is driven by its shape key's value: ``s_i = w_i`` (``mode='product'``, an
  Averaged Value driver, no Python) or ``min(1, g_i w_i)`` (``'saturating'``, a simple
  expression, which Blender evaluates without running Python scripts);
* the scene's camera ``Camera`` and lamps (``Key Light``, ...) and the world ``World``
  (background = the ambient term) of ``scene`` (default: the maps' baking rig
  :data:`~eri3d.texture.wrinklemaps.CANONICAL_RIG` seen by
  :func:`~eri3d.render.scene.front_camera`), Cycles as the render engine;
* custom property ``eri3d`` on the object: the blend recipe
  (:func:`~eri3d.texture.wrinkle_export.blend_description`, its ``decode`` and ``uv`` for
  these images) as JSON.
"""

from __future__ import annotations

import json
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..io.images import encode_png
from ..render.scene import Scene, front_camera
from ..texture.wrinkle_export import blend_description
from ..texture.wrinklemaps import CANONICAL_AMBIENT, CANONICAL_RIG, WrinkleMaps
from ._bpy import bpy_module, quiet
from .convert import HeadMesh, blender_camera, blender_light, head_mesh, to_blender

__all__ = [
    "OBJECT_NAME",
    "MATERIAL_NAME",
    "GROUP_NAME",
    "ALBEDO_IMAGE",
    "BlendInfo",
    "write_wrinkle_blend",
    "reset_blender",
    "apply_scene",
    "baking_scene",
    "map_images",
]

OBJECT_NAME = "Head"
MATERIAL_NAME = "Skin"
GROUP_NAME = "ERI Wrinkle Maps"
GROUP_NODE = "ERI Wrinkle Maps"  # the group node's name in the material
ALBEDO_IMAGE = "Albedo"
DIFFUSE_NODE = "Diffuse BSDF"
LIGHT_NAMES = ("Key Light", "Fill Light", "Top Light", "Light 4", "Light 5", "Light 6", "Light 7", "Light 8")


@dataclass(frozen=True)
class BlendInfo:
    """What :func:`write_wrinkle_blend` wrote: the file, its size in bytes, the vertex and
    face counts, the shape keys (``Basis`` first) and the maps' blendshapes."""

    path: Path
    bytes: int
    vertices: int
    faces: int
    shape_keys: tuple
    maps: tuple


def reset_blender():
    """Blender's factory settings with an empty scene; returns ``bpy``."""
    bpy = bpy_module()
    with quiet():
        bpy.ops.wm.read_factory_settings(use_empty=True)
    return bpy


def map_images(maps: WrinkleMaps) -> list[np.ndarray]:
    """``ceil(K / 3)`` (N, N, 3) float32 images, row 0 at the top: ``log R`` of maps
    ``3j, 3j + 1, 3j + 2`` in channels R, G, B (0 in unused channels)."""
    lr = np.asarray(maps.log_ratio, np.float32)
    pad = (-len(lr)) % 3
    if pad:
        lr = np.concatenate([lr, np.zeros((pad,) + lr.shape[1:], np.float32)])
    return [np.moveaxis(lr[i : i + 3], 0, -1).copy() for i in range(0, len(lr), 3)]


def _rgba_rows_up(image: np.ndarray) -> np.ndarray:
    """(H, W, 3) row-0-at-top -> Blender's flat RGBA float32 pixels (row 0 at the bottom)."""
    h, w, _ = image.shape
    out = np.ones((h, w, 4), np.float32)
    out[..., :3] = image[::-1]
    return out.ravel()


def _float_image(bpy, name: str, image: np.ndarray, relpath: str):
    """A float32 data image (Non-Color), packed as a ZIP-compressed OpenEXR file written by
    Blender itself (exact: the values read back are the float32 given)."""
    h, w, _ = image.shape
    gen = bpy.data.images.new(f"{name} (generated)", w, h, float_buffer=True, alpha=False)
    gen.colorspace_settings.name = "Non-Color"
    gen.pixels.foreach_set(_rgba_rows_up(image))
    bsc = bpy.context.scene
    f = bsc.render.image_settings
    saved = (f.file_format, f.color_mode, f.color_depth, f.exr_codec)
    with tempfile.TemporaryDirectory(prefix="eri3d-blend-") as tmp:
        path = Path(tmp) / Path(relpath).name
        f.file_format, f.color_mode, f.color_depth, f.exr_codec = "OPEN_EXR", "RGB", "32", "ZIP"
        gen.save_render(str(path), scene=bsc)
        f.file_format, f.color_mode, f.color_depth, f.exr_codec = saved
        bpy.data.images.remove(gen)
        img = bpy.data.images.load(str(path))
        img.colorspace_settings.name = "Non-Color"
        img.pack()
    img.filepath_raw = relpath  # no reload (filepath would re-read the image)
    img.name = name
    return img


def _png_image(bpy, name: str, png: bytes, relpath: str, colorspace: str = "sRGB"):
    """An image read from PNG bytes and packed (the bytes themselves)."""
    with tempfile.TemporaryDirectory(prefix="eri3d-blend-") as tmp:
        path = Path(tmp) / Path(relpath).name
        path.write_bytes(png)
        img = bpy.data.images.load(str(path))
        img.colorspace_settings.name = colorspace
        img.pack()
    img.filepath_raw = relpath  # no reload (filepath would re-read the image)
    img.name = name
    return img


def _head_object(bpy, head: HeadMesh, name: str = OBJECT_NAME):
    mesh = bpy.data.meshes.new(name)
    verts = to_blender(head.vertices)
    mesh.from_pydata(verts.tolist(), [], head.faces.tolist())
    uv = mesh.uv_layers.new(name="UVMap")
    uv.data.foreach_set("uv", head.corner_uv.reshape(-1).astype(np.float32))
    mesh.polygons.foreach_set("use_smooth", np.ones(len(head.faces), bool))
    mesh.validate()
    mesh.update()
    obj = bpy.data.objects.new(name, mesh)
    bpy.context.scene.collection.objects.link(obj)
    obj.shape_key_add(name="Basis", from_mix=False)
    for n, d in zip(head.names, head.offsets):
        kb = obj.shape_key_add(name=n, from_mix=False)
        kb.slider_min, kb.slider_max, kb.value = 0.0, 1.0, 0.0
        kb.data.foreach_set("co", to_blender(head.vertices + d).astype(np.float32).ravel())
    mesh.shape_keys.name = f"{name} Keys"
    return obj


def _socket(interface, name: str, in_out: str, kind: str, *, lo=None, hi=None, default=None):
    s = interface.new_socket(name=name, in_out=in_out, socket_type=kind)
    if lo is not None:
        s.min_value, s.max_value = lo, hi
    if default is not None:
        s.default_value = default
    return s


def _wrinkle_group(bpy, maps: WrinkleMaps, images):
    """The node group ``albedo * exp(sum_i s_i log R_i)`` (module docstring)."""
    ng = bpy.data.node_groups.new(GROUP_NAME, "ShaderNodeTree")
    ng.description = "eri3d: Albedo times the product of the wrinkle maps' ratios, R = exp(sum_i s_i log R_i)"
    _socket(ng.interface, "Albedo", "INPUT", "NodeSocketColor", default=(1.0, 1.0, 1.0, 1.0))
    for n in maps.names:
        _socket(ng.interface, n, "INPUT", "NodeSocketFloat", lo=0.0, hi=1.0, default=0.0)
    _socket(ng.interface, "Color", "OUTPUT", "NodeSocketColor")
    _socket(ng.interface, "Ratio", "OUTPUT", "NodeSocketFloat")
    nodes, links = ng.nodes, ng.links
    step = 180  # one map per row; one image per three rows
    gin = nodes.new("NodeGroupInput")
    gin.location, gin.width = (-1560, 0), 180
    channels = []
    for k, img in enumerate(images):
        tex = nodes.new("ShaderNodeTexImage")
        tex.image, tex.interpolation, tex.extension = img, "Linear", "EXTEND"
        tex.name = tex.label = img.name
        tex.location, tex.width = (-1320, -k * 3 * step), 240
        sep = nodes.new("ShaderNodeSeparateColor")
        sep.mode = "RGB"
        sep.location, sep.width = (-1030, -k * 3 * step), 150
        sep.label = f"log R of maps {3 * k + 1}-{min(3 * k + 3, len(maps.names))}"
        links.new(tex.outputs["Color"], sep.inputs["Color"])
        channels += [sep.outputs[c] for c in ("Red", "Green", "Blue")]
    acc = None
    for i, n in enumerate(maps.names):
        m = nodes.new("ShaderNodeMath")
        m.operation = "MULTIPLY_ADD" if acc is not None else "MULTIPLY"
        m.name, m.label = f"log R {n}", n
        m.location, m.width = (-800, -i * step), 190
        links.new(channels[i], m.inputs[0])
        links.new(gin.outputs[n], m.inputs[1])
        if acc is not None:
            links.new(acc, m.inputs[2])
        acc = m.outputs[0]
    ex = nodes.new("ShaderNodeMath")
    ex.operation, ex.name, ex.label = "EXPONENT", "Ratio", "Ratio = exp(sum)"
    ex.location, ex.width = (-520, -(len(maps.names) - 1) * step), 170
    scale = nodes.new("ShaderNodeVectorMath")
    scale.operation, scale.name, scale.label = "SCALE", "Albedo x Ratio", "Albedo x Ratio"
    scale.location, scale.width = (-300, -(len(maps.names) - 1) * step + 150), 170
    gout = nodes.new("NodeGroupOutput")
    gout.location = (-60, -(len(maps.names) - 1) * step + 100)
    if acc is None:  # no maps: the ratio is exactly 1
        ex.inputs[0].default_value = 0.0
    else:
        links.new(acc, ex.inputs[0])
    links.new(gin.outputs["Albedo"], scale.inputs[0])
    links.new(ex.outputs[0], scale.inputs["Scale"])
    links.new(scale.outputs[0], gout.inputs["Color"])
    links.new(ex.outputs[0], gout.inputs["Ratio"])
    return ng


def _drive(socket, key, name: str, mode: str, gain: float) -> None:
    """Drive ``socket.default_value`` by ``key.key_blocks[name].value`` (module docstring)."""
    drv = socket.driver_add("default_value").driver
    var = drv.variables.new()
    var.name, var.type = "w", "SINGLE_PROP"
    var.targets[0].id_type = "KEY"
    var.targets[0].id = key
    var.targets[0].data_path = f'key_blocks["{name}"].value'
    if mode == "product":
        drv.type = "AVERAGE"
    else:
        drv.type = "SCRIPTED"
        drv.expression = f"min(1.0, {gain!r} * w)"


def _material(bpy, obj, maps: WrinkleMaps, albedo_img, group, mode: str):
    mat = bpy.data.materials.new(MATERIAL_NAME)
    nt = mat.node_tree
    for node in list(nt.nodes):
        nt.nodes.remove(node)
    tex = nt.nodes.new("ShaderNodeTexImage")
    tex.image, tex.interpolation, tex.extension = albedo_img, "Linear", "EXTEND"
    tex.name = tex.label = ALBEDO_IMAGE
    tex.location = (-700, 200)
    g = nt.nodes.new("ShaderNodeGroup")
    g.node_tree = group
    g.name = g.label = GROUP_NODE
    g.location = (-400, 200)
    g.width = 240
    bsdf = nt.nodes.new("ShaderNodeBsdfDiffuse")
    bsdf.name = DIFFUSE_NODE
    bsdf.inputs["Roughness"].default_value = 0.0
    bsdf.location = (-80, 200)
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    out.location = (150, 200)
    nt.links.new(tex.outputs["Color"], g.inputs["Albedo"])
    nt.links.new(g.outputs["Color"], bsdf.inputs["Color"])
    nt.links.new(bsdf.outputs[0], out.inputs["Surface"])
    key = obj.data.shape_keys
    for n, gain in zip(maps.names, maps.gains):
        _drive(g.inputs[n], key, n, mode, float(gain))
    obj.data.materials.append(mat)
    return mat


def apply_scene(bpy, scene: Scene) -> None:
    """Replace the Blender scene's camera, lamps and world by ``scene``'s (module
    :mod:`eri3d.blender.convert`): camera ``Camera``, lamps named :data:`LIGHT_NAMES`
    in order, world ``World`` with the ambient term as its background."""
    from mathutils import Matrix

    bsc = bpy.context.scene
    for obj in [o for o in bsc.objects if o.type in ("CAMERA", "LIGHT")]:
        data = obj.data
        bpy.data.objects.remove(obj)
        (bpy.data.cameras if isinstance(data, bpy.types.Camera) else bpy.data.lights).remove(data)
    cam = blender_camera(scene.camera)
    cdata = bpy.data.cameras.new("Camera")
    cdata.type, cdata.sensor_fit, cdata.angle_y = "PERSP", "VERTICAL", cam.angle_y
    cdata.clip_start, cdata.clip_end = cam.clip_start, cam.clip_end
    cobj = bpy.data.objects.new("Camera", cdata)
    cobj.matrix_world = Matrix(cam.matrix_world.tolist())
    bsc.collection.objects.link(cobj)
    bsc.camera = cobj
    bsc.render.resolution_x, bsc.render.resolution_y = cam.width, cam.height
    bsc.render.resolution_percentage = 100
    bsc.render.pixel_aspect_x = bsc.render.pixel_aspect_y = 1.0
    if len(scene.lights) > len(LIGHT_NAMES):
        raise InputError(f"scene: {len(scene.lights)} lights; at most {len(LIGHT_NAMES)}")
    for name, light in zip(LIGHT_NAMES, scene.lights):
        bl = blender_light(light)
        ldata = bpy.data.lights.new(name, bl.type)
        ldata.energy, ldata.color = bl.energy, bl.color
        if bl.type == "SUN":
            ldata.angle = 0.0
        else:
            ldata.shadow_soft_size = 0.0
        lobj = bpy.data.objects.new(name, ldata)
        lobj.matrix_world = Matrix(bl.matrix_world.tolist())
        bsc.collection.objects.link(lobj)
    world = bsc.world or bpy.data.worlds.new("World")
    world.name = "World"
    bsc.world = world
    nt = world.node_tree
    bg = next((n for n in nt.nodes if n.type == "BACKGROUND"), None) or nt.nodes.new("ShaderNodeBackground")
    bg.inputs["Color"].default_value = (*scene.ambient, 1.0)
    bg.inputs["Strength"].default_value = 1.0
    out = next((n for n in nt.nodes if n.type == "OUTPUT_WORLD"), None) or nt.nodes.new("ShaderNodeOutputWorld")
    nt.links.new(bg.outputs[0], out.inputs["Surface"])


def baking_scene(size: int = 512) -> Scene:
    """The maps' baking rig seen from the front (the ``.blend``'s default camera and lamps)."""
    return Scene(front_camera(size), lights=CANONICAL_RIG, ambient=CANONICAL_AMBIENT)


def write_wrinkle_blend(
    path,
    model,
    maps: WrinkleMaps,
    *,
    albedo=None,
    subdivisions: int = 1,
    mode: str = "product",
    scene: Scene | None = None,
) -> BlendInfo:
    """Write the ``.blend`` of ``maps`` (module docstring) to ``path``.

    Parameters
    ----------
    path : path-like            the file (written by Blender; use a staging path for
        atomicity, :class:`eri3d.io.outputs.OutputFolder`).
    model : FaceModel
    maps : WrinkleMaps           baked for ``maps.identity`` (:func:`~eri3d.texture.wrinklemaps.bake_wrinkle_maps`).
    albedo : (N, N, 3) float32 or None   linear albedo in the model's UV layout (None: white).
    subdivisions : int          the mesh level of the head (0-3).
    mode : {"product", "saturating"}    the exponent ``s_i(w_i)`` the drivers compute.
    scene : Scene               camera, lamps and world (default :func:`baking_scene`).

    Starts from Blender's factory settings: the current ``bpy`` session is replaced.
    """
    if mode not in ("product", "saturating"):
        raise InputError(f"mode: {mode!r}; expected 'product' or 'saturating'")
    if maps.pairs:
        raise InputError("maps: pairwise corrections have no node-tree form yet; bake the maps without pairs")
    bpy = reset_blender()
    head = head_mesh(model, maps.identity, subdivisions=subdivisions)
    obj = _head_object(bpy, head)
    alb = np.ones((maps.size, maps.size, 3), np.float32) if albedo is None else np.asarray(albedo, np.float32)
    if alb.ndim != 3 or alb.shape[2] != 3:
        raise InputError(f"albedo: shape {alb.shape}; expected (N, N, 3) linear RGB")
    albedo_img = _png_image(bpy, ALBEDO_IMAGE, encode_png(alb, bits=16), "//textures/albedo.png")
    images = [
        _float_image(bpy, f"Wrinkle Maps {k + 1}", im, f"//textures/wrinkle_maps_{k + 1}.exr")
        for k, im in enumerate(map_images(maps))
    ]
    group = _wrinkle_group(bpy, maps, images)
    _material(bpy, obj, maps, albedo_img, group, mode)
    recipe = blend_description(maps, mode=mode, texture_files=[i.name for i in images])
    recipe["decode"] = {"logR": "the image channel's value as stored (float32 OpenEXR, Non-Color)"}
    recipe["uv"] = "the mesh's UV map 'UVMap' (Blender's convention: v up, row 0 of an image at the bottom)"
    obj["eri3d"] = json.dumps(recipe)
    bsc = bpy.context.scene
    bsc.render.engine = "CYCLES"
    bsc.view_settings.view_transform = "Standard"
    apply_scene(bpy, scene or baking_scene())
    for obj_ in bsc.objects:
        obj_.select_set(obj_ is obj)
    bpy.context.view_layer.objects.active = obj
    path = Path(path)
    with quiet():
        bpy.ops.wm.save_as_mainfile(filepath=str(path), compress=True, relative_remap=True)
    return BlendInfo(
        path,
        path.stat().st_size,
        len(head.vertices),
        len(head.faces),
        ("Basis", *head.names),
        tuple(maps.names),
    )
