"""Benchmark eri3d.render against a bare pyrender render of the same scene, in one run.

Prints renders/second at 512x512 and 1024x1024 (Lambert and PBR, with and without the
geometry passes) and the ratio "A/A'/B/B' set with passes / four bare renders" (goal
<= 1.5). The bare render is pyrender's own ``Renderer.render`` with ``OFFSCREEN`` on the
same EGL context, i.e. what ``pyrender.OffscreenRenderer.render`` runs (a second
OffscreenRenderer per process is unreliable): default PBR shader, 4x MSAA, 8-bit colour
and depth read back, meshes already resident. Timings are medians of repeats, after a
warm-up render that uploads meshes and compiles shaders; the variants take turns in
every repeat so that they share the machine's load.

Meshes: the wrinkled head of :mod:`eri3d.faces` when it can be loaded (A, A' = default
identity neutral / smiling, B, B' = another identity), else a UV sphere of ~150k
triangles (said in the output).

Usage: ``python scripts/bench/bench_render.py [--repeats 7] [--json]`` (``--json``: table on
stderr, ratios as JSON on stdout, for ``scripts/bench/bench_all.py``).
"""

from __future__ import annotations

import argparse
import functools

import numpy as np
from benchlib import json_mode, median_times, record  # noqa: E402  (scripts/ is on sys.path when a script runs)

from eri3d.geometry.camera import Camera, look_at
from eri3d.geometry.mesh import TexturedMesh
from eri3d.render import DirectionalLight, PointLight, shared_renderer
from eri3d.render.renderer import _gl

ALL_PASSES = ("color", "uv", "normal", "depth", "face_id", "bary")


def albedo_texture(size=1024, seed=0) -> np.ndarray:
    """A seeded, smooth linear albedo (H, W, 3) float32 in [0.2, 0.8]."""
    import cv2

    rng = np.random.default_rng(seed)
    noise = cv2.resize(
        rng.uniform(0.2, 0.8, (32, 32, 3)).astype(np.float32), (size, size), interpolation=cv2.INTER_CUBIC
    )
    return np.clip(noise, 0.0, 1.0)


def scene_meshes():
    """(description, [A, A', B, B'], camera target, camera distance)."""
    tex = albedo_texture()
    try:
        from eri3d import faces

        model = faces.load_face_model()
        other = next(iter(faces.IDENTITIES))
        meshes = [
            model.mesh(identity, expression, albedo=tex)
            for identity in ("default", other)
            for expression in ("neutral", "smile")
        ]
        return f"wrinkled head (eri3d.faces), {len(meshes[0].faces)} triangles", meshes, 0.55
    except Exception as exc:  # the face model is optional for this benchmark
        import trimesh

        s = trimesh.creation.uv_sphere(radius=0.1, count=(275, 276))
        uv = np.c_[
            np.arctan2(s.vertices[:, 0], s.vertices[:, 2]) / (2 * np.pi) + 0.5,
            np.arcsin(np.clip(s.vertices[:, 1] / 0.1, -1, 1)) / np.pi + 0.5,
        ]
        base = TexturedMesh(s.vertices, s.faces, uv, s.vertex_normals, tex)
        meshes = [
            TexturedMesh(base.vertices * k, base.faces, base.uv, base.normals, tex) for k in (1.0, 1.01, 0.98, 0.99)
        ]
        return f"UV sphere, {len(s.faces)} triangles (eri3d.faces unavailable: {exc})", meshes, 0.55


LIGHTS = [
    DirectionalLight((-0.4, -0.3, -1.0), intensity=1.0),
    DirectionalLight((0.8, 0.0, -0.5), color=(0.8, 0.9, 1.0), intensity=0.4),
    PointLight((0.3, 0.4, 0.8), intensity=0.5),
]


def bare_pyrender(mesh: TexturedMesh, camera: Camera):
    """pyrender's own render of the same scene, on eri3d's EGL context."""
    g = _gl()
    pyrender = g.pyrender
    g.platform.make_current()
    prim = pyrender.Primitive(
        positions=mesh.vertices.astype(np.float32),
        normals=mesh.normals.astype(np.float32),
        texcoord_0=mesh.uv.astype(np.float32),
        indices=mesh.faces.astype(np.uint32),
        material=pyrender.MetallicRoughnessMaterial(
            baseColorTexture=pyrender.Texture(source=mesh.texture, source_channels="RGB"), metallicFactor=0.0
        ),
    )
    scene = pyrender.Scene(ambient_light=np.zeros(3))
    scene.add(pyrender.Mesh([prim]))
    scene.add(pyrender.PerspectiveCamera(yfov=camera.yfov, znear=camera.znear, zfar=camera.zfar), pose=camera.pose)
    for light in LIGHTS:
        pose = np.eye(4)
        if isinstance(light, PointLight):
            pose[:3, 3] = light.position
            scene.add(pyrender.PointLight(color=light.color, intensity=light.intensity), pose=pose)
        else:
            pose[:3, :3] = look_at((0, 0, 0), light.direction)[:3, :3]
            scene.add(pyrender.DirectionalLight(color=light.color, intensity=light.intensity), pose=pose)
    renderer = pyrender.Renderer(camera.width, camera.height)

    def render():
        g.platform.make_current()
        renderer.render(scene, pyrender.RenderFlags.OFFSCREEN)

    return render, renderer


def main(repeats: int = 7) -> None:
    description, meshes, distance = scene_meshes()
    print(f"scene: {description}; lights: 2 directional + 1 point; median of {repeats} repeats")
    renderer = shared_renderer()
    for size in (512, 1024):
        camera = Camera(size, size, pose=look_at((0.0, 0.0, distance)), yfov=0.5)
        bare_fn, bare = bare_pyrender(meshes[0], camera)
        fns = {"bare pyrender (PBR, 4x MSAA, 8-bit)": bare_fn}
        for shading in ("lambert", "pbr"):
            for passes in (("color",), ALL_PASSES):
                name = f"eri3d {shading:7s} {'all passes' if len(passes) > 1 else 'colour+mask'}"
                fns[name] = functools.partial(
                    renderer.render, meshes[0], camera, LIGHTS, shading=shading, passes=passes
                )
        fns["set"] = lambda: [renderer.render(m, camera, LIGHTS, passes=ALL_PASSES) for m in meshes]
        times = median_times(fns, repeats, warmup=True)
        bare.delete()
        t_set, t_bare = times.pop("set"), times["bare pyrender (PBR, 4x MSAA, 8-bit)"]
        rows = list(times.items())
        print(f"\n{size}x{size}")
        for name, t in rows:
            print(f"  {name:40s} {1 / t:7.2f} renders/s  ({1000 * t:7.1f} ms, {t / t_bare:4.2f}x bare)")
        print(
            f"  A/A'/B/B' Lambert set with all passes: {1000 * t_set:.1f} ms; "
            f"set / four bare renders = {t_set / (4 * t_bare):.2f} (goal <= 1.5)"
        )
        record(
            f"render A/A'/B/B' Lambert + all passes, {size}^2: time",
            t_set / (4 * t_bare),
            baseline="4 bare pyrender renders",
            goal="<= 1.5",
        )
        record(
            f"render one PBR colour+mask, {size}^2: time",
            times[f"eri3d {'pbr':7s} colour+mask"] / t_bare,
            baseline="1 bare pyrender render",
        )


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7, help="repeats per timing (median); default 7")
    parser.add_argument("--json", action="store_true", help="print the results as JSON on stdout (table on stderr)")
    args = parser.parse_args()
    if args.json:
        json_mode("bench_render.py")
    main(args.repeats)
