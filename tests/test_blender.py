"""eri3d in Blender (issue 19).

Without ``bpy``: Blender's conventions (frame, camera, lamp units), the exact shape-key
offsets, the packed maps, the add-on zip, the command line's message when ``bpy`` is
missing, and the validation check's skip.

With ``bpy`` (``pip install 'eri3d[blender]'``, Python 3.11; otherwise skipped, saying so):
Cycles' lamp and world units against the closed form; the ``.blend``'s contents (shape
keys, packed images, no absolute paths, drivers that follow the shape keys); moving
``mouthSmileLeft`` deepens the left nasolabial fold and only it (rendered); ``eri3d
validate``'s Cycles check passes and fails when the maps are cut off; the add-on,
installed with Blender's installer, maps an expression onto an imported head exactly as
``eri3d map3d`` does on the same file; and a head exported from Blender goes back into
eri3d.
"""

import ast
import json
import math
import re
import zipfile
from dataclasses import replace

import numpy as np
import pytest
from typer.testing import CliRunner

from eri3d import __version__
from eri3d.app.blender_cmd import ADDON_MODULE, addon_zip
from eri3d.app.cli import app
from eri3d.blender import INSTALL_HINT, BlenderUnavailableError, blender_available
from eri3d.blender.build import map_images
from eri3d.blender.convert import (
    BLENDER_FROM_ERI3D,
    angle_weighted_normals,
    blender_camera,
    blender_light,
    head_mesh,
    to_blender,
)
from eri3d.errors import InputError
from eri3d.faces import load_face_model
from eri3d.faces.wrinkles import WRINKLES
from eri3d.geometry.subdivision import vertex_normals
from eri3d.render import DirectionalLight, PointLight, Scene
from eri3d.render.scene import front_camera
from eri3d.texture.wrinklemaps import bake_wrinkle_maps

HAVE_BPY = blender_available()
needs_bpy = pytest.mark.skipif(not HAVE_BPY, reason=f"bpy not importable here; {INSTALL_HINT}")


@pytest.fixture(scope="module")
def model():
    return load_face_model()


# --- conventions, no bpy ----------------------------------------------------------------------


def test_blender_frame_is_z_up_with_the_face_to_minus_y():
    assert np.isclose(np.linalg.det(BLENDER_FROM_ERI3D), 1.0)
    np.testing.assert_array_equal(to_blender([[0, 1, 0], [0, 0, 1], [1, 0, 0]]), [[0, 0, 1], [0, -1, 0], [1, 0, 0]])


def test_camera_keeps_pose_and_field_of_view():
    cam = front_camera(200, yaw_deg=20.0)
    bc = blender_camera(cam)
    np.testing.assert_allclose(bc.matrix_world[:3, :3], BLENDER_FROM_ERI3D @ cam.pose[:3, :3])
    np.testing.assert_allclose(bc.matrix_world[:3, 3], to_blender(cam.pose[None, :3, 3])[0])
    assert bc.angle_y == cam.yfov and (bc.width, bc.height) == (200, 200)


def test_lamp_units_sun_pi_point_four_pi_squared():
    sun = blender_light(DirectionalLight((0.3, -0.5, -1.0), color=(1.0, 0.5, 0.25), intensity=0.8))
    assert sun.type == "SUN" and math.isclose(sun.energy, math.pi * 0.8) and sun.color == (1.0, 0.5, 0.25)
    shines = -sun.matrix_world[:3, 2]  # a sun shines along its local -Z
    d = np.array([0.3, -0.5, -1.0]) / np.linalg.norm([0.3, -0.5, -1.0])
    np.testing.assert_allclose(shines, to_blender(d[None])[0], atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(sun.matrix_world[:3, :3]), 1.0)
    point = blender_light(PointLight((0.1, 0.2, 0.5), intensity=0.12))
    assert point.type == "POINT" and math.isclose(point.energy, 4 * math.pi**2 * 0.12)
    np.testing.assert_allclose(point.matrix_world[:3, 3], [0.1, -0.5, 0.2])


def test_shape_key_offsets_reproduce_the_model_exactly(model):
    head = head_mesh(model, "diego", subdivisions=1)
    w = {"mouthSmileLeft": 0.85, "jawOpen": 0.3, "browInnerUp": 1.0}
    pos = head.vertices + np.tensordot([w.get(n, 0.0) for n in head.names], head.offsets.astype(np.float64), 1)
    ref = model.mesh("diego", w, wrinkles=False, subdivisions=1)
    np.testing.assert_allclose(pos[head.split], ref.vertices, rtol=0, atol=1e-7)  # float32 offsets (metres)
    np.testing.assert_array_equal(head.split[model.level(1).topology.faces], head.faces)
    assert head.names == model.blendshape_names and len(head.names) == 52


def test_angle_weighted_normals_differ_from_area_weighted_where_angles_do():
    # a corner with one big and two small faces: area weighting leans to the big one
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 0.1]], float)
    f = np.array([[0, 1, 2], [0, 2, 3], [0, 3, 1]])
    angle, area = angle_weighted_normals(v, f)[0], vertex_normals(v, f)[0]
    np.testing.assert_allclose(angle, np.ones(3) / np.sqrt(3), atol=1e-12)  # three right angles: equal weights
    np.testing.assert_allclose(area, np.array([0.05, 0.05, 0.5]) / np.linalg.norm([0.05, 0.05, 0.5]), atol=1e-12)


def test_maps_are_packed_three_per_image_unquantised(model):
    maps = bake_wrinkle_maps(model, "diego", size=32, subdivisions=0)
    images = map_images(maps)
    assert len(images) == -(-len(maps.names) // 3) and images[0].dtype == np.float32
    back = np.concatenate([np.moveaxis(im, -1, 0) for im in images])
    np.testing.assert_array_equal(back[: len(maps.names)], maps.log_ratio)
    assert not back[len(maps.names) :].any()


def test_addon_zip_has_the_module_manifest_and_this_version():
    with zipfile.ZipFile(__import__("io").BytesIO(addon_zip())) as zf:
        names = set(zf.namelist())
        init = zf.read(f"{ADDON_MODULE}/__init__.py").decode()
        manifest = zf.read(f"{ADDON_MODULE}/blender_manifest.toml").decode()
    assert names == {f"{ADDON_MODULE}/__init__.py", f"{ADDON_MODULE}/blender_manifest.toml"}
    bl_info = next(
        ast.literal_eval(n.value)
        for n in ast.parse(init).body
        if isinstance(n, ast.Assign) and n.targets[0].id == "bl_info"
    )
    assert ".".join(map(str, bl_info["version"])) == __version__
    assert re.search(rf'^version = "{re.escape(__version__)}"$', manifest, re.M)
    assert re.search(rf'^id = "{ADDON_MODULE}"$', manifest, re.M)


def test_addon_command_writes_the_zip(tmp_path):
    result = CliRunner().invoke(app, ["blender", "addon", "-o", str(tmp_path)])
    assert result.exit_code == 0, result.output
    assert (tmp_path / f"{ADDON_MODULE}.zip").read_bytes() == addon_zip()


def test_without_bpy_the_command_says_how_to_install_it(tmp_path, monkeypatch):
    def missing():
        raise BlenderUnavailableError(f"bpy is not importable on Python 3.12 (no module); {INSTALL_HINT}")

    monkeypatch.setattr("eri3d.blender.bpy_module", missing)
    result = CliRunner().invoke(app, ["blender", "wrinklemaps", "-o", str(tmp_path / "o")])
    assert result.exit_code == 1, result.output
    assert "pip install 'eri3d[blender]'" in result.stderr and "Traceback" not in result.output
    assert not (tmp_path / "o").exists() or not list((tmp_path / "o").iterdir())


def test_validate_check_is_skipped_without_bpy():
    from eri3d.validate.checks.blender import check_blender

    res = check_blender(None, backend=(lambda: False, None, None))
    assert res.passed is None and "pip install 'eri3d[blender]'" in res.skipped


def test_add_on_mapping_refuses_bad_input_by_name(tmp_path):
    from eri3d.app.blender_cmd import map_mesh_file

    with pytest.raises(InputError, match="source: 'nobody'"):
        map_mesh_file(tmp_path / "x.obj", tmp_path / "l.json", tmp_path / "o", source="nobody")
    with pytest.raises(InputError, match="landmarks: .*no such file"):
        map_mesh_file(tmp_path / "x.obj", tmp_path / "l.json", tmp_path / "o")


# --- with bpy ---------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def small_maps(model):
    return bake_wrinkle_maps(model, "diego", size=128, subdivisions=1)


@pytest.fixture(scope="module")
def blend(tmp_path_factory, model, small_maps):
    from eri3d.blender.build import write_wrinkle_blend
    from eri3d.faces import skin_albedo

    path = tmp_path_factory.mktemp("blend") / "head.blend"
    albedo = skin_albedo(model.identity_tone("diego"), size=128, model=model)
    return write_wrinkle_blend(path, model, small_maps, albedo=albedo, subdivisions=1)


@needs_bpy
def test_cycles_units_match_the_closed_form(tmp_path):
    """A white diffuse plane facing +Z (eri3d), seen head-on by an orthographic-like
    narrow camera (a pixel is 0.5 um wide there): sun, point lamp and world give rho E
    exactly (float32)."""
    from eri3d.blender.build import apply_scene, reset_blender
    from eri3d.blender.cycles import _cycles, _render_exr

    bpy = reset_blender()
    mesh = bpy.data.meshes.new("Plane")
    mesh.from_pydata(to_blender([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]]).tolist(), [], [[0, 1, 2, 3]])
    obj = bpy.data.objects.new("Plane", mesh)
    bpy.context.scene.collection.objects.link(obj)
    mat = bpy.data.materials.new("White")
    nt = mat.node_tree
    diffuse = nt.nodes.new("ShaderNodeBsdfDiffuse")
    diffuse.inputs["Color"].default_value = (1, 1, 1, 1)
    diffuse.inputs["Roughness"].default_value = 0.0
    nt.links.new(diffuse.outputs[0], nt.nodes["Material Output"].inputs["Surface"])
    mesh.materials.append(mat)
    cam = replace(front_camera(15, distance=2.0, yfov_deg=0.002), pose=front_camera(15, distance=2.0).pose.copy())
    cam.pose[:3, 3] = (0.0, 0.0, 2.0)  # on the plane's normal through the origin: the centre pixel is (0, 0, 0)
    direction = np.array([0.3, -0.2, -1.0])
    cases = [
        (DirectionalLight(direction, color=(1.0, 0.8, 0.5), intensity=0.7), (0.0, 0.0, 0.0)),
        (PointLight((0.2, 0.1, 0.4), color=(0.5, 1.0, 0.9), intensity=0.12), (0.0, 0.0, 0.0)),
        (None, (0.06, 0.04, 0.02)),
    ]
    for light, ambient in cases:
        apply_scene(bpy, Scene(cam, lights=() if light is None else (light,), ambient=ambient))
        _cycles(bpy.context.scene, 4, 0, 0)
        px = _render_exr(bpy, tmp_path, "units")[7, 7, :3]
        if light is None:
            expected = np.array(ambient)
        elif isinstance(light, DirectionalLight):
            expected = light.intensity * light.color * max(0.0, -light.direction[2])
        else:
            d = light.position - np.zeros(3)
            expected = light.intensity * light.color * (d[2] / np.linalg.norm(d)) / (d @ d)
        np.testing.assert_allclose(px, expected, rtol=2e-5, err_msg=f"{light}")


@needs_bpy
def test_blend_holds_keys_packed_images_drivers_and_no_absolute_path(blend, small_maps, model):
    from eri3d.blender import bpy_module

    bpy = bpy_module()
    bpy.ops.wm.open_mainfile(filepath=str(blend.path), load_ui=False)
    head = bpy.data.objects["Head"]
    keys = head.data.shape_keys.key_blocks
    assert [k.name for k in keys] == ["Basis", *model.blendshape_names] == list(blend.shape_keys)
    assert all((k.slider_min, k.slider_max, k.value) == (0.0, 1.0, 0.0) for k in keys[1:])
    co = np.empty(3 * len(head.data.vertices))
    head.data.vertices.foreach_get("co", co)
    co = co.reshape(-1, 3)
    split = head_mesh(model, "diego", subdivisions=1).split
    nose, chin, brow = (split[model.landmark_indices[i]] for i in (30, 8, 19))  # iBUG-68: nose tip, chin, brow
    assert co[nose, 1] < np.percentile(co[:, 1], 1), "the face looks along -Y"
    assert co[chin, 2] < co[nose, 2] < co[brow, 2], "+Z is up"
    images = {im.name: im for im in bpy.data.images}
    assert set(images) >= {"Albedo", *(f"Wrinkle Maps {k + 1}" for k in range(len(map_images(small_maps))))}
    for im in images.values():
        assert im.packed_file is not None and im.filepath.startswith("//textures/"), im.name
    assert bpy.utils.blend_paths(absolute=False) == []
    assert all(str(blend.path.parent) not in (im.filepath_raw or "") for im in images.values())
    wm = images["Wrinkle Maps 1"]
    px = np.empty(4 * wm.size[0] * wm.size[1], np.float32)
    wm.pixels.foreach_get(px)
    np.testing.assert_array_equal(px.reshape(128, 128, 4)[::-1, :, 0], small_maps.log_ratio[0])  # float32, exact
    nt = head.active_material.node_tree
    drivers = {d.data_path: d.driver for d in nt.animation_data.drivers}
    assert len(drivers) == len(small_maps.names)
    group = nt.nodes["ERI Wrinkle Maps"]
    driven = set()
    for path, drv in drivers.items():
        name = group.inputs[
            int(re.fullmatch(r'nodes\["ERI Wrinkle Maps"\]\.inputs\[(\d+)\]\.default_value', path)[1])
        ].name
        target = drv.variables[0].targets[0]
        assert drv.is_valid and target.id == head.data.shape_keys and target.data_path == f'key_blocks["{name}"].value'
        driven.add(name)
    assert driven == set(small_maps.names)
    keys["mouthSmileLeft"].value = 0.7
    bpy.context.view_layer.update()
    assert math.isclose(group.inputs["mouthSmileLeft"].default_value, 0.7, rel_tol=1e-6)
    assert group.inputs["mouthSmileRight"].default_value == 0.0
    assert json.loads(head["eri3d"])["maps"][0]["blendshape"] == small_maps.names[0]


@needs_bpy
@pytest.mark.slow
def test_mouth_smile_left_deepens_the_left_nasolabial_fold_only(blend, model, renderer):
    from eri3d.blender.build import baking_scene
    from eri3d.blender.cycles import render_blend
    from eri3d.faces.regions import pixel_region

    scene = baking_scene(128)
    on = render_blend(blend.path, {"mouthSmileLeft": 1.0}, scene, samples=8)
    off = render_blend(blend.path, {"mouthSmileLeft": 1.0}, scene, samples=8, maps=False)
    zero_on = render_blend(blend.path, {}, scene, samples=8)
    zero_off = render_blend(blend.path, {}, scene, samples=8, maps=False)
    np.testing.assert_array_equal(zero_on.color, zero_off.color)  # weight 0: exp(0) = 1 exactly, same samples
    mesh = model.mesh("diego", {"mouthSmileLeft": 1.0}, wrinkles=False, subdivisions=1)
    passes = scene.render(renderer, mesh, albedo=False, passes=("face_id", "bary"))
    canon = model.canonical_positions(1)
    weld = model.level(1).topology.weld
    fold = {
        w.side: pixel_region((w.window(canon) > 0)[weld], mesh.faces, passes.face_id, passes.bary) & passes.mask
        for w in WRINKLES
        if w.name == "nasolabial"
    }
    log_r = {side: np.log(on.color.sum(-1)[m] / off.color.sum(-1)[m]) for side, m in fold.items()}
    left, right = float(log_r[1].mean()), float(log_r[-1].mean())
    cols = np.nonzero(fold[1])[1].mean(), np.nonzero(fold[-1])[1].mean()
    print(f"mean log R over the left fold {left:.4f}, right fold {right:.4f} ({fold[1].sum()}, {fold[-1].sum()} px)")
    assert cols[0] > cols[1]  # the subject's left is the image's right
    assert left < -0.02 and abs(right) < 1e-3 and (log_r[1] < -0.05).mean() > 0.2


@needs_bpy
@pytest.mark.slow
def test_validate_check_passes_and_fails_without_the_maps():
    from eri3d.validate.checks import Context, Settings
    from eri3d.validate.checks.blender import _backend, check_blender

    ctx = Context(replace(Settings.quick(), blender_spp=8))
    good = check_blender(ctx)
    assert good.passed, [(c.what, c.measured) for c in good.criteria]
    available, write, render = _backend()

    def no_maps(*args, **kwargs):  # the drivers cut off: every render without the creases
        return render(*args, **{**kwargs, "maps": False})

    bad = check_blender(ctx, backend=(available, write, no_maps))
    assert not bad.passed
    assert bad.criterion("crease pixels").passed is False and bad.criterion("node tree").passed is False


@pytest.fixture(scope="module")
def user_head(tmp_path_factory, model):
    """diego's head as a user's OBJ (metres, albedo texture) and its landmarks (vertex indices)."""
    from eri3d.faces import skin_albedo
    from eri3d.io.meshfiles import MeshData, write_obj

    folder = tmp_path_factory.mktemp("user")
    albedo = skin_albedo(model.identity_tone("diego"), seed=1, size=128, model=model)
    a = model.mesh("diego", "neutral", subdivisions=0, albedo=albedo)
    path = write_obj(folder / "head.obj", MeshData(a.vertices, a.faces, uv=a.uv, normals=a.normals, texture=albedo))
    marks = folder / "head.json"
    marks.write_text(json.dumps([int(i) for i in model.landmark_indices]))
    return path, marks


def _install_addon(bpy, folder):
    zip_path = folder / f"{ADDON_MODULE}.zip"
    zip_path.write_bytes(addon_zip())
    repo = bpy.context.preferences.extensions.repos.new(
        name="eri3d test", module="eri3d_test", custom_directory=str(folder / "extensions"), source="USER"
    )
    assert bpy.ops.extensions.package_install_files(
        filepath=str(zip_path), repo=repo.module, enable_on_install=True
    ) == {"FINISHED"}
    return repo


@needs_bpy
@pytest.mark.slow
def test_addon_maps_an_expression_as_map3d_does(tmp_path, user_head):
    from eri3d.blender.build import reset_blender

    path, marks = user_head
    bpy = reset_blender()
    repo = _install_addon(bpy, tmp_path)
    try:
        assert f"bl_ext.{repo.module}.{ADDON_MODULE}" in bpy.context.preferences.addons
        bpy.ops.wm.obj_import(filepath=str(path), forward_axis="NEGATIVE_Z", up_axis="Y")
        obj = bpy.context.selected_objects[0]
        bpy.context.view_layer.objects.active = obj
        bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "scene.blend"))  # files go to //eri3d/
        s = bpy.context.scene.eri3d
        s.source, s.expression, s.landmarks, s.texture_size, s.subdivisions = "erik", "frown", str(marks), 128, 0
        s.landmarks = str(tmp_path / "missing.json")
        with pytest.raises(RuntimeError, match=r"eri3d: landmarks: .*missing.json: no such file") as err:
            bpy.ops.eri3d.map_expression()
        assert "Traceback" not in str(err.value)
        s.landmarks = str(marks)
        assert bpy.ops.eri3d.map_expression() == {"FINISHED"}
        node = obj.active_material.node_tree.nodes["eri3d erik frown"]
        link = node.outputs["Color"].links[0]
        assert link.to_node.type == "BSDF_PRINCIPLED" and link.to_socket.name == "Base Color"
        assert node.image.filepath.startswith("//eri3d/")
        px = np.empty(4 * 128 * 128, np.float32)
        node.image.pixels.foreach_get(px)
        pixels = px.reshape(128, 128, 4)[::-1, :, :3]
        exported = tmp_path / "eri3d" / obj.name / "mesh" / f"{obj.name}.obj"
        addon_out = tmp_path / "eri3d" / obj.name / "erik_frown"
    finally:
        bpy.ops.preferences.addon_disable(module=f"bl_ext.{repo.module}.{ADDON_MODULE}")
        bpy.context.preferences.extensions.repos.remove(repo)
    runs = {}
    for name, target in (("exported", exported), ("original", path)):
        args = [
            "map3d",
            "--source",
            "erik",
            "--expression",
            "frown",
            "--target",
            str(target),
            "--landmarks",
            str(marks),
        ]
        args += ["--texture-size", "128", "--size", "64", "--subdivisions", "0", "-o", str(tmp_path / name)]
        result = CliRunner().invoke(app, args)
        assert result.exit_code == 0, result.output
        runs[name] = np.load(tmp_path / name / "texture_linear.npz")["texture"]
    # on the file the add-on exported, eri3d map3d writes the very same texture
    assert (addon_out / "texture.png").read_bytes() == (tmp_path / "exported" / "texture.png").read_bytes()
    np.testing.assert_array_equal(np.load(addon_out / "texture_linear.npz")["texture"], runs["exported"])
    # the material's image is that 16-bit sRGB PNG as Blender decodes it
    np.testing.assert_allclose(pixels, np.clip(runs["exported"], 0, 1), atol=1e-4)
    # and the original file, before Blender's import and export: Blender writes six decimals
    # per coordinate, which moves the fit a little (measured: p99 1.2e-7, max 1.4e-3 on a few texels)
    diff = np.abs(runs["exported"] - runs["original"])
    print(f"add-on vs map3d on the original OBJ: max {diff.max():.2e}, p99 {np.percentile(diff, 99):.2e}")
    assert np.percentile(diff, 99) < 1e-5 and diff.max() < 1e-2


@needs_bpy
def test_addon_maps_your_own_mesh_pair_as_map3d_does(tmp_path, user_head, model):
    """Source 'Mesh Pair' in the panel: A, A' files (erik neutral and smiling, as a user's
    OBJs) and A's landmarks; the material's texture is what `eri3d map3d --source A
    --source-expression A'` writes on the OBJ the add-on exported."""
    from eri3d.blender.build import reset_blender
    from eri3d.io.meshfiles import MeshData, write_obj

    path, marks = user_head
    pair = {}
    for name, expression in (("A", "neutral"), ("A_prime", "smile")):
        m = model.mesh("erik", expression, subdivisions=0)
        pair[name] = write_obj(tmp_path / f"{name}.obj", MeshData(m.vertices, m.faces, uv=m.uv, normals=m.normals))
    bpy = reset_blender()
    repo = _install_addon(bpy, tmp_path)
    try:
        bpy.ops.wm.obj_import(filepath=str(path), forward_axis="NEGATIVE_Z", up_axis="Y")
        obj = bpy.context.selected_objects[0]
        bpy.context.view_layer.objects.active = obj
        bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "scene.blend"))
        s = bpy.context.scene.eri3d
        s.source_kind, s.landmarks, s.texture_size, s.subdivisions = "pair", str(marks), 128, 0
        s.source_a = str(pair["A"])
        with pytest.raises(RuntimeError, match="set A and A'"):
            bpy.ops.eri3d.map_expression()
        s.source_a_prime, s.source_landmarks = str(pair["A_prime"]), str(marks)
        assert bpy.ops.eri3d.map_expression() == {"FINISHED"}
        assert obj.active_material.node_tree.nodes["eri3d A_prime"].outputs["Color"].links
        exported = tmp_path / "eri3d" / obj.name / "mesh" / f"{obj.name}.obj"
        addon_out = tmp_path / "eri3d" / obj.name / "A_prime"
    finally:
        bpy.ops.preferences.addon_disable(module=f"bl_ext.{repo.module}.{ADDON_MODULE}")
        bpy.context.preferences.extensions.repos.remove(repo)
    args = ["map3d", "--source", str(pair["A"]), "--source-expression", str(pair["A_prime"])]
    args += ["--source-landmarks", str(marks), "--target", str(exported), "--landmarks", str(marks)]
    args += ["--texture-size", "128", "--size", "64", "--subdivisions", "0", "-o", str(tmp_path / "cli")]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    ours, theirs = np.load(addon_out / "texture_linear.npz"), np.load(tmp_path / "cli" / "texture_linear.npz")
    for key in theirs.files:
        np.testing.assert_array_equal(ours[key], theirs[key])


@needs_bpy
@pytest.mark.slow
def test_a_head_edited_in_blender_goes_back_into_eri3d(tmp_path, user_head, model):
    """Item 4, first version: a user's head imported into Blender, edited (moved), exported
    with Blender's OBJ and glTF exporters, read by eri3d. OBJ keeps the file's vertex order,
    faces, UVs and texture; glTF keeps the (position, UV) pairs and the texture (and here
    the order too: every vertex of this file has one UV and one normal, and the exporter
    splits vertices only where they have several); eri3d map3d accepts the GLB with
    landmarks given as points, which no vertex order can invalidate."""
    from eri3d.blender.build import reset_blender
    from eri3d.io.meshfiles import read_mesh

    path, _ = user_head
    original = read_mesh(path)
    bpy = reset_blender()
    bpy.ops.wm.obj_import(filepath=str(path), forward_axis="NEGATIVE_Z", up_axis="Y")
    obj = bpy.context.selected_objects[0]
    bpy.context.view_layer.objects.active = obj
    obj.location = (0.0, 0.0, 0.01)  # the edit: 1 cm up (Blender's +Z, eri3d's +Y)
    shift = np.array([0.0, 0.01, 0.0])
    obj_path, glb_path = tmp_path / "edited.obj", tmp_path / "edited.glb"
    bpy.ops.wm.obj_export(
        filepath=str(obj_path), export_selected_objects=True, export_materials=True, path_mode="COPY",
        forward_axis="NEGATIVE_Z", up_axis="Y",
    )  # fmt: skip
    bpy.ops.export_scene.gltf(filepath=str(glb_path), export_format="GLB", use_selection=True)
    from_obj, from_glb = read_mesh(obj_path), read_mesh(glb_path)
    assert len(from_obj.vertices) == len(original.vertices)
    np.testing.assert_allclose(from_obj.vertices, original.vertices + shift, atol=2e-6)  # order kept (6 decimals)
    np.testing.assert_allclose(from_obj.uv, original.uv, atol=2e-6)
    np.testing.assert_array_equal(from_obj.faces, original.faces)
    np.testing.assert_allclose(from_obj.texture, original.texture, atol=1e-6)
    kept = len(from_glb.vertices) == len(original.vertices) and np.allclose(
        from_glb.vertices, original.vertices + shift
    )
    from scipy.spatial import cKDTree

    a, b = np.c_[from_glb.vertices, from_glb.uv], np.c_[from_obj.vertices, from_obj.uv]
    assert cKDTree(b).query(a)[0].max() < 1e-5 and cKDTree(a).query(b)[0].max() < 1e-5  # the same (position, uv) set
    np.testing.assert_allclose(from_glb.texture, original.texture, atol=1e-6)
    print(f"GLB: {len(from_glb.vertices)} vertices (OBJ {len(from_obj.vertices)}), file order kept: {kept}")
    marks = tmp_path / "points.json"
    marks.write_text(json.dumps((original.vertices[model.landmark_indices] + shift).tolist()))
    args = [
        "map3d",
        "--target",
        str(glb_path),
        "--landmarks",
        str(marks),
        "--expression",
        "smile",
        "-o",
        str(tmp_path / "o"),
    ]
    result = CliRunner().invoke(app, [*args, "--texture-size", "128", "--size", "64", "--subdivisions", "0"])
    assert result.exit_code == 0, result.output
    assert json.loads((tmp_path / "o" / "scores.json").read_text())["registration"]["rms_mm"] < 1.0


@needs_bpy
def test_wrinklemaps_command_writes_a_blend_whose_saturating_drivers_need_no_python(tmp_path, model):
    from eri3d.blender import bpy_module
    from eri3d.texture.wrinklemaps import blendshape_gain

    args = ["blender", "wrinklemaps", "--target", "amara", "--texture-size", "64", "--subdivisions", "0"]
    result = CliRunner().invoke(app, [*args, "--mesh-subdivisions", "0", "--mode", "saturating", "-o", str(tmp_path)])
    assert result.exit_code == 0, result.output
    assert [p.name for p in tmp_path.iterdir()] == ["head.blend"] and "53 shape keys" in result.stdout
    bpy = bpy_module()
    bpy.ops.wm.open_mainfile(filepath=str(tmp_path / "head.blend"), load_ui=False)
    head = bpy.data.objects["Head"]
    nt = head.active_material.node_tree
    assert all(d.driver.type == "SCRIPTED" and d.driver.is_simple_expression for d in nt.animation_data.drivers)
    head.data.shape_keys.key_blocks["mouthSmileLeft"].value = 0.3
    bpy.context.view_layer.update()
    got = nt.nodes["ERI Wrinkle Maps"].inputs["mouthSmileLeft"].default_value
    assert math.isclose(got, min(1.0, blendshape_gain("mouthSmileLeft") * 0.3), rel_tol=1e-6)
    bad = CliRunner().invoke(app, ["blender", "wrinklemaps", "--target", "nobody", "-o", str(tmp_path / "x")])
    assert bad.exit_code == 2 and "--target: unknown identity 'nobody'" in bad.stderr


@needs_bpy
@pytest.mark.slow
def test_addon_maps_onto_an_ict_head_tile_by_tile_as_map3d_does(tmp_path):
    """ICT FaceKit's piece (tests/data/ict: four materials, quads, UVs in UDIM tiles 1001,
    1005-1007, centimetres, no texture): imported into Blender, mapped by the add-on, every
    texture file as eri3d map3d writes it for the exported OBJ, each set wired as a tiled
    image into the materials that use it."""
    import gzip
    from pathlib import Path

    from eri3d.blender.build import reset_blender

    ict = Path(__file__).parent / "data" / "ict"
    src = tmp_path / "in"
    src.mkdir()
    (src / "head.obj").write_bytes(gzip.decompress((ict / "ict_piece.obj.gz").read_bytes()))
    (src / "ICTFaceModelMaterial.mtl").write_bytes((ict / "ICTFaceModelMaterial.mtl").read_bytes())
    marks = ict / "landmarks68.json"  # vertex indices below 9409: Blender keeps them (it drops unused v lines)
    bpy = reset_blender()
    repo = _install_addon(bpy, tmp_path)
    try:
        bpy.ops.wm.obj_import(filepath=str(src / "head.obj"), forward_axis="NEGATIVE_Z", up_axis="Y")
        obj = bpy.context.selected_objects[0]
        bpy.context.view_layer.objects.active = obj
        bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "scene.blend"))
        s = bpy.context.scene.eri3d
        s.source, s.expression, s.landmarks, s.texture_size, s.subdivisions = "erik", "smile", str(marks), 64, 0
        assert bpy.ops.eri3d.map_expression() == {"FINISHED"}
        wired = {}
        for slot in obj.material_slots:
            node = slot.material.node_tree.nodes.get("eri3d erik smile")
            if node is not None:
                wired[slot.material.name] = (node.image.source, sorted(t.number for t in node.image.tiles))
    finally:
        bpy.ops.preferences.addon_disable(module=f"bl_ext.{repo.module}.{ADDON_MODULE}")
        bpy.context.preferences.extensions.repos.remove(repo)
    assert wired == {
        "M_Face": ("TILED", [1001, 1005, 1006, 1007]),
        "M_LacrimalFluid": ("TILED", [1001, 1005, 1006, 1007]),
        "M_EyeLashes": ("TILED", [1001, 1005, 1006, 1007]),
        "M_ScleraLeft": ("TILED", [1001]),
    }, wired
    exported = tmp_path / "eri3d" / obj.name / "mesh" / f"{obj.name}.obj"
    args = ["map3d", "--source", "erik", "--expression", "smile", "--target", str(exported), "--landmarks", str(marks)]
    result = CliRunner().invoke(
        app, [*args, "--texture-size", "64", "--size", "64", "--subdivisions", "0", "-o", str(tmp_path / "m")]
    )
    assert result.exit_code == 0, result.output
    addon_out = tmp_path / "eri3d" / obj.name / "erik_smile"
    names = sorted(p.name for p in addon_out.glob("texture*.png"))
    assert names == sorted(p.name for p in (tmp_path / "m").glob("texture*.png")) and len(names) == 5, names
    for n in names:
        assert (addon_out / n).read_bytes() == (tmp_path / "m" / n).read_bytes(), n
