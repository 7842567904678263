"""eri3d for Blender: map an expression, with its creases, onto the selected head mesh (Liu,
Shan, Zhang 2001, in texture space).

A panel in the 3D view's sidebar (N), tab *eri3d*: pick the source -- a built-in person and
expression, your own mesh pair A, A' (neutral, with the expression) or your own ARKit rig
with weights, with A's landmarks unless A and the head share a topology -- the head's
landmarks file, and press *Map Expression*. The operator exports the active
mesh object as OBJ (Blender's own exporter: the mesh's vertex order, its active UV map and
its material's image), runs eri3d in Blender's Python on it
(``eri3d.app.blender_cmd.map_mesh_file``: what ``eri3d map3d`` computes), and adds the new
texture to the object's material as an Image Texture node linked into the shader's base
colour of every material that uses it (UDIM tiles as one tiled image; the previous image
node stays, unlinked). Errors are reported in the status bar.

The files go to ``//eri3d/<object>/`` next to a saved ``.blend`` (a temporary folder
otherwise): ``mesh/<object>.obj`` (what eri3d read) and ``<source>_<expression>/`` (what
it wrote: ``texture<suffix>.png`` per texture set and tile, as ``eri3d map3d`` names them,
``texture_linear.npz``, ``eri...``, ``B_prime...``, ``mapping.json``).

eri3d must be installed in Blender's Python (see eri3d's README, "Blender").
"""

bl_info = {
    "name": "eri3d: Expression Mapping",
    "author": "eri3d",
    "version": (0, 2, 0),
    "blender": (4, 2, 0),
    "location": "View3D > Sidebar > eri3d",
    "description": "Map an expression with its creases onto a head mesh (expression ratio images)",
    "category": "Mesh",
}

import re  # noqa: E402
import tempfile  # noqa: E402
import traceback  # noqa: E402
from pathlib import Path  # noqa: E402

import bpy  # noqa: E402
from bpy.props import EnumProperty, IntProperty, PointerProperty, StringProperty  # noqa: E402

INSTALL = "install eri3d into Blender's Python (eri3d README, section Blender)"
_ITEMS = {}  # enum items must outlive the callbacks that return them


def _eri3d():
    """(eri3d.app.blender_cmd, None), or (None, a one-line reason) when eri3d is missing."""
    try:
        from eri3d.app import blender_cmd
    except Exception as exc:  # ImportError, or a broken install: said in the panel
        return None, f"eri3d not found in Blender's Python ({type(exc).__name__}: {exc}); {INSTALL}"
    return blender_cmd, None


def _items(key):
    cmd, _ = _eri3d()
    if key not in _ITEMS:
        names = () if cmd is None else getattr(cmd, key)
        _ITEMS[key] = [(n, n, "") for n in names] or [("none", "(eri3d not installed)", "")]
    return _ITEMS[key]


class ERI3D_Settings(bpy.types.PropertyGroup):
    source_kind: EnumProperty(
        name="Source",
        description="Whose expression is mapped",
        items=[
            ("builtin", "Built-in", "A built-in person's expression preset"),
            ("pair", "Mesh Pair", "Your own A and A' (the same person neutral and with the expression: OBJ, GLB, PLY)"),
            ("rig", "Rig", "Your own ARKit-named rig (a folder with neutral.obj, or a GLB's morph targets)"),
        ],
    )
    source_a: StringProperty(name="A", description="The source person, neutral", subtype="FILE_PATH")
    source_a_prime: StringProperty(name="A'", description="The same person with the expression", subtype="FILE_PATH")
    source_rig: StringProperty(name="Rig", description="A rig folder or a .glb with morph targets", subtype="FILE_PATH")
    weights: StringProperty(
        name="Weights", description="ARKit weights (name=value,...) or a preset name; empty: the expression's preset"
    )
    source_landmarks: StringProperty(
        name="A's Landmarks",
        description="A's iBUG-68 landmarks (needed unless A and the head share a topology)",
        subtype="FILE_PATH",
    )
    source: EnumProperty(
        name="Person",
        description="The built-in person whose expression is mapped",
        items=lambda s, c: _items("SOURCES"),
    )
    expression: EnumProperty(
        name="Expression", description="The expression preset", items=lambda s, c: _items("MAPPABLE_EXPRESSIONS")
    )
    landmarks: StringProperty(
        name="Landmarks",
        description="The head's iBUG-68 landmarks (.json or .txt: vertex indices or x y z in the exported OBJ's "
        "frame, Y up), or 'auto' to find them on a render (needs the eri3d[landmarks] extra)",
        subtype="FILE_PATH",
    )
    texture_size: IntProperty(
        name="Texture Size", description="Size of the new texture", default=1024, min=64, max=8192
    )
    subdivisions: IntProperty(
        name="Model Level", description="Subdivision level of eri3d's face model", default=2, min=0, max=3
    )
    frames: EnumProperty(
        name="Frames",
        description="How the expression's displacements are carried onto the head",
        items=[
            ("global", "Global", "Unrotated (the default: best on every head with a known truth)"),
            ("local", "Local", "In surface frames (a head shaped far from the model's)"),
        ],
        default="global",
    )
    use: EnumProperty(
        name="Texture Use",
        items=[
            ("shaded", "Albedo", "The texture is an albedo for a shader that lights the mesh"),
            ("appearance", "Appearance", "The texture already holds lighting (a photo scan), shown unlit"),
        ],
    )


def _file_name(obj) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", obj.name).strip("._") or "mesh"


def _work_folder(obj) -> Path:
    """``//eri3d/<object>/`` next to a saved .blend, else a new temporary folder."""
    if bpy.data.filepath:
        return Path(bpy.path.abspath("//")) / "eri3d" / _file_name(obj)
    return Path(tempfile.mkdtemp(prefix=f"eri3d-{_file_name(obj)}-"))


def _export_obj(context, obj, path: Path) -> None:
    """Export ``obj`` alone with Blender's OBJ exporter (Y up, -Z forward: eri3d's frame;
    images copied next to it)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    selected = [o for o in context.view_layer.objects if o.select_get()]
    active = context.view_layer.objects.active
    try:
        for o in selected:
            o.select_set(False)
        obj.select_set(True)
        context.view_layer.objects.active = obj
        bpy.ops.wm.obj_export(
            filepath=str(path),
            export_selected_objects=True,
            export_uv=True,
            export_normals=True,
            export_materials=True,
            export_triangulated_mesh=False,
            path_mode="COPY",
            forward_axis="NEGATIVE_Z",
            up_axis="Y",
        )
    finally:
        obj.select_set(False)
        for o in selected:
            o.select_set(True)
        context.view_layer.objects.active = active


def _shader_input(material):
    """The base-colour input of the shader linked to the material's output (Principled
    BSDF's Base Color, a diffuse BSDF's Color), or None."""
    nt = material.node_tree
    out = next((n for n in nt.nodes if n.type == "OUTPUT_MATERIAL" and n.is_active_output), None)
    if out is None or not out.inputs["Surface"].is_linked:
        return None
    shader = out.inputs["Surface"].links[0].from_node
    for name in ("Base Color", "Color"):
        if name in shader.inputs:
            return shader.inputs[name]
    return None


def wire_texture(obj, material, image, label: str):
    """Link ``image`` (an Image Texture node named ``label``) into the base colour of
    ``material`` (``obj``'s active material, made with a Principled BSDF, when None);
    returns the node."""
    if material is None:
        material = obj.active_material
    if material is None:
        material = bpy.data.materials.new("Skin")
        obj.data.materials.append(material)
    nt = material.node_tree
    socket = _shader_input(material)
    if socket is None:
        bsdf = nt.nodes.new("ShaderNodeBsdfPrincipled")
        out = nt.nodes.get("Material Output") or nt.nodes.new("ShaderNodeOutputMaterial")
        nt.links.new(bsdf.outputs[0], out.inputs["Surface"])
        socket = bsdf.inputs["Base Color"]
    node = nt.nodes.new("ShaderNodeTexImage")
    node.image, node.label, node.name = image, label, label
    node.interpolation, node.extension = "Linear", "EXTEND"
    node.location = (socket.node.location.x - 420, socket.node.location.y + 60)
    for link in list(socket.links):
        nt.links.remove(link)
    nt.links.new(node.outputs["Color"], socket)
    uv = obj.data.uv_layers.active
    if uv is not None and not uv.active_render:  # the exporter wrote the active UV map, not the render one
        uvnode = nt.nodes.new("ShaderNodeUVMap")
        uvnode.uv_map = uv.name
        uvnode.location = (node.location.x - 220, node.location.y)
        nt.links.new(uvnode.outputs["UV"], node.inputs["Vector"])
    nt.nodes.active = node
    return node


def load_texture(entry, name: str):
    """A Blender image of one texture set eri3d wrote: one file, or UDIM tiles as a tiled
    image (Blender finds the tiles from the ``<UDIM>`` pattern)."""
    files = entry["files"]
    first = files[min(files)]
    image = bpy.data.images.load(str(first), check_existing=False)
    if entry["udim"]:
        image.source = "TILED"
        image.filepath = str(entry["pattern"])
    image.name = name
    if bpy.data.filepath:
        image.filepath = bpy.path.relpath(image.filepath)
    return image


def wire_textures(obj, textures, label: str) -> list:
    """Every texture set to the materials (by name) of ``obj`` that use it; a set for
    faces without a material goes to the active one. Returns the image nodes."""
    slots = {slot.material.name: slot.material for slot in obj.material_slots if slot.material is not None}
    nodes = []
    for k, entry in enumerate(textures):
        name = f"{obj.name} {label}" + (f" {k + 1}" if len(textures) > 1 else "")
        image = load_texture(entry, name)
        targets = [slots[m] for m in entry["materials"] if m in slots] or [None]
        nodes += [wire_texture(obj, mat, image, label) for mat in targets]
    return nodes


class ERI3D_OT_map_expression(bpy.types.Operator):
    """Map the chosen expression onto the active mesh: a new texture in its material"""

    bl_idname = "eri3d.map_expression"
    bl_label = "Map Expression"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        obj = context.active_object
        return obj is not None and obj.type == "MESH"

    def execute(self, context):
        cmd, missing = _eri3d()
        if missing:
            self.report({"ERROR"}, missing)
            return {"CANCELLED"}
        from eri3d.errors import InputError, RenderingUnavailableError

        s = context.scene.eri3d
        obj = context.active_object
        if not s.landmarks.strip():
            self.report({"ERROR"}, "eri3d: set Landmarks to the head's landmarks file (or 'auto')")
            return {"CANCELLED"}
        landmarks = "auto" if s.landmarks.strip() == "auto" else bpy.path.abspath(s.landmarks)

        def path(text):
            return bpy.path.abspath(text) if text.strip() else None

        own = {}
        label = f"{s.source}_{s.expression}"
        if s.source_kind == "pair":
            if not (s.source_a.strip() and s.source_a_prime.strip()):
                self.report({"ERROR"}, "eri3d: set A and A' to your source's mesh files")
                return {"CANCELLED"}
            own = {"source_mesh": path(s.source_a), "source_expression_mesh": path(s.source_a_prime)}
            label = f"{Path(s.source_a_prime).stem}"
        elif s.source_kind == "rig":
            if not s.source_rig.strip():
                self.report({"ERROR"}, "eri3d: set Rig to your rig's folder or .glb")
                return {"CANCELLED"}
            own = {"source_rig": path(s.source_rig), "weights": s.weights.strip() or None}
            label = f"rig_{s.expression}"
        if own:
            own["source_landmarks"] = path(s.source_landmarks)
        try:
            work = _work_folder(obj)
            mesh = work / "mesh" / f"{_file_name(obj)}.obj"
            _export_obj(context, obj, mesh)
            done = cmd.map_mesh_file(
                mesh,
                landmarks,
                work / label,
                source=s.source,
                expression=s.expression,
                use=s.use,
                texture_size=s.texture_size,
                subdivisions=s.subdivisions,
                frames=s.frames,
                **own,
            )
            wire_textures(obj, done["textures"], f"eri3d {label}" if own else f"eri3d {s.source} {s.expression}")
        except (InputError, RenderingUnavailableError, OSError) as exc:  # the user's input or machine: one line
            self.report({"ERROR"}, f"eri3d: {_one_line(exc)}")
            return {"CANCELLED"}
        except Exception as exc:  # a bug: the traceback goes to the system console, one line to the status bar
            traceback.print_exc()
            self.report({"ERROR"}, f"eri3d failed: {type(exc).__name__}: {_one_line(exc)} (details: system console)")
            return {"CANCELLED"}
        r = done["residual"]
        count = sum(len(t["files"]) for t in done["textures"])
        fit = "direct (one topology)" if r is None else f"fit {r['rms_mm']:.2f} mm RMS, {done['landmarks']} landmarks"
        self.report({"INFO"}, f"eri3d: {label} on {obj.name}: {fit}; {count} new texture file(s) in {work / label}")
        return {"FINISHED"}


def _one_line(exc) -> str:
    text = str(exc) if not isinstance(exc, OSError) else f"{exc.filename or ''}: {exc.strerror or exc}"
    return " ".join(text.split())


class ERI3D_PT_panel(bpy.types.Panel):
    bl_label = "Expression Mapping"
    bl_idname = "ERI3D_PT_expression_mapping"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "eri3d"

    def draw(self, context):
        layout = self.layout
        _, missing = _eri3d()
        if missing:
            col = layout.column()
            col.alert = True
            col.label(text="eri3d is not installed in Blender's Python", icon="ERROR")
            col.label(text="See eri3d's README, section Blender")
            return
        s = context.scene.eri3d
        layout.prop(s, "source_kind", expand=True)
        if s.source_kind == "builtin":
            layout.prop(s, "source")
        elif s.source_kind == "pair":
            layout.prop(s, "source_a")
            layout.prop(s, "source_a_prime")
        else:
            layout.prop(s, "source_rig")
            layout.prop(s, "weights")
        if s.source_kind != "builtin":
            layout.prop(s, "source_landmarks")
        if s.source_kind != "pair":
            layout.prop(s, "expression")
        layout.prop(s, "landmarks")
        col = layout.column(align=True)
        col.prop(s, "texture_size")
        col.prop(s, "subdivisions")
        layout.prop(s, "frames", expand=True)
        layout.prop(s, "use", expand=True)
        obj = context.active_object
        layout.label(text=f"Head: {obj.name}" if obj is not None and obj.type == "MESH" else "Select a head mesh")
        layout.operator(ERI3D_OT_map_expression.bl_idname, icon="SHADERFX")


_CLASSES = (ERI3D_Settings, ERI3D_OT_map_expression, ERI3D_PT_panel)


def register():
    for c in _CLASSES:
        bpy.utils.register_class(c)
    bpy.types.Scene.eri3d = PointerProperty(type=ERI3D_Settings)


def unregister():
    del bpy.types.Scene.eri3d
    for c in reversed(_CLASSES):
        bpy.utils.unregister_class(c)
