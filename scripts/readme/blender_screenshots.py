"""Pictures of the wrinkle maps' ``.blend`` (issue 19), made headless with ``bpy``:

* ``node_tree.png`` -- the material ``Skin`` and the node group ``ERI Wrinkle Maps`` as
  stored in the file (node names, positions, sockets and links read back from the
  ``.blend``, drawn with matplotlib: Blender's node editor needs a window to draw in);
* ``viewport_solid.png`` -- Blender's viewport engine (Workbench, Solid shading, headless
  through EGL) at ``mouthSmileLeft`` 0 and 1: the shape key moves the mesh;
* ``viewport_rendered.png`` -- Cycles (the viewport's Rendered mode) at ``mouthSmileLeft`` 0,
  at 1 with the wrinkle maps' group muted, and at 1 with the maps, with close-ups of both
  nasolabial folds: only the subject's left one (the image's right) deepens.

Usage: ``python scripts/readme/blender_screenshots.py OUT_FOLDER [--blend head.blend] [--size 512]
[--samples 32]`` (without ``--blend``, bakes diego's maps at 1024^2 and writes one).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from eri3d.blender import bpy_module, quiet  # noqa: E402
from eri3d.blender.build import GROUP_NAME, MATERIAL_NAME, OBJECT_NAME, baking_scene, write_wrinkle_blend  # noqa: E402
from eri3d.blender.cycles import render_blend, set_weights  # noqa: E402
from eri3d.core.color import linear_to_srgb  # noqa: E402

COLOURS = {
    "TEX_IMAGE": "#c98a3a",
    "SEPARATE_COLOR": "#4b78b4",
    "MATH": "#4b78b4",
    "VECT_MATH": "#4b78b4",
    "GROUP": "#3d8a5a",
    "BSDF_DIFFUSE": "#5aa05a",
    "OUTPUT_MATERIAL": "#a04040",
    "GROUP_INPUT": "#777777",
    "GROUP_OUTPUT": "#777777",
}
ROW = 22.0
HEADER = 28.0


def _socket_rows(node):
    """{socket: row} in Blender's order (outputs, then the image node's image row, then inputs)."""
    rows, r = {}, 0
    for s in node.outputs:
        if s.enabled and not s.hide:
            rows[("out", s.identifier)] = r
            r += 1
    if node.type == "TEX_IMAGE":
        r += 3  # image, interpolation, projection rows
    for s in node.inputs:
        if s.enabled and not s.hide:
            rows[("in", s.identifier)] = r
            r += 1
    return rows, max(r, 1)


def draw_node_tree(ax, tree, title: str) -> None:
    """Draw ``tree``'s nodes and links as stored; driven inputs in purple, as Blender shows them."""
    import re

    import matplotlib.patches as mp

    driven = set()
    for d in tree.animation_data.drivers if tree.animation_data else ():
        m = re.fullmatch(r'nodes\["(.+)"\]\.inputs\[(\d+)\]\.default_value', d.data_path)
        if m:
            driven.add((m[1], tree.nodes[m[1]].inputs[int(m[2])].identifier))
    geo = {}
    for n in tree.nodes:
        rows, count = _socket_rows(n)
        x, y, w = n.location.x, n.location.y, n.width
        h = HEADER + ROW * count + 8
        geo[n.name] = (x, y, w, rows, h)
        ax.add_patch(
            mp.FancyBboxPatch((x, y - h), w, h, boxstyle="round,pad=0,rounding_size=6", fc="#3a3a3a", ec="#111")
        )
        ax.add_patch(mp.Rectangle((x, y - HEADER), w, HEADER, fc=COLOURS.get(n.type, "#666666"), ec="none"))
        label = n.label or n.name
        if n.type == "MATH":
            label = f"{label}  [{n.operation.replace('_', ' ').title()}]"
        ax.text(x + 8, y - HEADER / 2, label, va="center", ha="left", color="white", fontsize=6, clip_on=True)
        for (side, ident), r in rows.items():
            sock = (n.outputs if side == "out" else n.inputs)[ident]
            sy = y - HEADER - ROW * (r + 0.5)
            sx = x + w if side == "out" else x
            ax.add_patch(mp.Circle((sx, sy), 4, fc="#c7c729" if sock.type == "RGBA" else "#a1a1a1", ec="#111"))
            text, colour = sock.name, "#dddddd"
            if side == "in" and (n.name, ident) in driven:
                text, colour = f"{sock.name}  (driver)", "#c58ce6"
            elif side == "in" and not sock.is_linked and sock.type == "VALUE" and hasattr(sock, "default_value"):
                text += f"  {sock.default_value:.3g}"
            ax.text(sx + (-8 if side == "out" else 8), sy, text, va="center", ha="right" if side == "out" else "left",
                    color=colour, fontsize=4.5, clip_on=True)  # fmt: skip
    for link in tree.links:
        a, b = link.from_node, link.to_node
        ax_, ay, aw, arows, _ = geo[a.name]
        bx, by, _, brows, _ = geo[b.name]
        r0, r1 = arows.get(("out", link.from_socket.identifier)), brows.get(("in", link.to_socket.identifier))
        if r0 is None or r1 is None:
            continue
        p0 = np.array([ax_ + aw, ay - HEADER - ROW * (r0 + 0.5)])
        p1 = np.array([bx, by - HEADER - ROW * (r1 + 0.5)])
        t = np.linspace(0, 1, 40)[:, None]
        d = max(40.0, 0.4 * abs(p1[0] - p0[0]))
        c0, c1 = p0 + [d, 0], p1 - [d, 0]
        curve = (1 - t) ** 3 * p0 + 3 * (1 - t) ** 2 * t * c0 + 3 * (1 - t) * t**2 * c1 + t**3 * p1
        ax.plot(curve[:, 0], curve[:, 1], color="#bbbbbb", lw=0.6)
    xs = [g[0] for g in geo.values()] + [g[0] + g[2] for g in geo.values()]
    ys = [g[1] for g in geo.values()] + [g[1] - g[4] for g in geo.values()]
    ax.set_xlim(min(xs) - 40, max(xs) + 40)
    ax.set_ylim(min(ys), max(ys) + 40)
    ax.set_aspect("equal")
    ax.set_facecolor("#1d1d1d")
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_title(title, fontsize=8)


def node_tree_png(bpy, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    mat = bpy.data.materials[MATERIAL_NAME]
    group = bpy.data.node_groups[GROUP_NAME]
    fig, axes = plt.subplots(1, 2, figsize=(18, 12), gridspec_kw={"width_ratios": [1.0, 1.25]})
    draw_node_tree(axes[0], mat.node_tree, f"material '{MATERIAL_NAME}' (each weight input is driven by its shape key)")
    draw_node_tree(axes[1], group, f"node group '{GROUP_NAME}': Albedo x exp(sum_i w_i log R_i)")
    drivers = mat.node_tree.animation_data.drivers
    example = drivers[0]
    axes[0].text(
        0.02,
        0.02,
        f"{len(drivers)} drivers, e.g. {example.data_path}\n  = {example.driver.type.lower()} of "
        f"{example.driver.variables[0].targets[0].data_path}",
        transform=axes[0].transAxes,
        color="white",
        fontsize=6,
        va="bottom",
    )
    fig.tight_layout()
    fig.savefig(path, dpi=170, facecolor="#2b2b2b")
    plt.close(fig)


def workbench(bpy, blend: Path, weights: dict, size: int, tmp: Path) -> np.ndarray:
    with quiet():
        bpy.ops.wm.open_mainfile(filepath=str(blend), load_ui=False)
    set_weights(bpy, weights)
    sc = bpy.context.scene
    sc.render.engine = "BLENDER_WORKBENCH"
    sc.display.shading.light, sc.display.shading.color_type = "STUDIO", "TEXTURE"
    sc.render.resolution_x = sc.render.resolution_y = size
    sc.render.film_transparent = False
    sc.render.image_settings.file_format = "PNG"
    sc.render.filepath = str(tmp / "wb.png")
    with quiet():
        bpy.ops.render.render(write_still=True)
    import imageio.v3 as iio

    return iio.imread(tmp / "wb.png")[..., :3]


def _to_8bit(linear: np.ndarray) -> np.ndarray:
    return np.round(255 * linear_to_srgb(np.clip(linear, 0, 1))).astype(np.uint8)


def viewport_pngs(bpy, blend: Path, out: Path, size: int, samples: int) -> dict:
    import tempfile

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    timings = {}
    with tempfile.TemporaryDirectory() as tmp:
        solid = [workbench(bpy, blend, {"mouthSmileLeft": w}, size, Path(tmp)) for w in (0.0, 1.0)]
    fig, axes = plt.subplots(1, 2, figsize=(8, 4.3))
    for ax, img, w in zip(axes, solid, (0, 1)):
        ax.imshow(img)
        ax.set_title(f"Workbench (Solid), mouthSmileLeft = {w}", fontsize=9)
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(out / "viewport_solid.png", dpi=150)
    plt.close(fig)
    scene = baking_scene(size)
    shots = {}
    for name, w, maps in (("0", 0.0, True), ("1, maps muted", 1.0, False), ("1", 1.0, True)):
        t = time.perf_counter()
        shots[name] = render_blend(blend, {"mouthSmileLeft": w}, scene, samples=samples, maps=maps)
        timings[name] = time.perf_counter() - t
    h = size
    crop = (slice(int(0.55 * h), int(0.80 * h)), slice(int(0.22 * h), int(0.78 * h)))  # mouth and both folds
    fig, axes = plt.subplots(2, 3, figsize=(12, 7.2), gridspec_kw={"height_ratios": [1.0, 0.45]})
    for j, (name, r) in enumerate(shots.items()):
        img = _to_8bit(r.color)
        axes[0, j].imshow(img)
        axes[0, j].set_title(f"Cycles, mouthSmileLeft = {name}", fontsize=9)
        axes[1, j].imshow(img[crop])
        axes[1, j].set_title("close-up: subject's right | left fold", fontsize=8)
        for ax in axes[:, j]:
            ax.axis("off")
    fig.tight_layout()
    fig.savefig(out / "viewport_rendered.png", dpi=150)
    plt.close(fig)
    return timings


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("--blend", type=Path)
    ap.add_argument("--size", type=int, default=512)
    ap.add_argument("--samples", type=int, default=32)
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    bpy = bpy_module()
    blend = args.blend
    if blend is None:
        from eri3d.faces import load_face_model, skin_albedo
        from eri3d.texture.wrinklemaps import bake_wrinkle_maps

        model = load_face_model()
        maps = bake_wrinkle_maps(model, "diego", size=1024)
        albedo = skin_albedo(model.identity_tone("diego"), size=1024, model=model)
        blend = write_wrinkle_blend(args.out / "head.blend", model, maps, albedo=albedo).path
    with quiet():
        bpy.ops.wm.open_mainfile(filepath=str(blend), load_ui=False)
    assert OBJECT_NAME in bpy.data.objects
    node_tree_png(bpy, args.out / "node_tree.png")
    timings = viewport_pngs(bpy, blend, args.out, args.size, args.samples)
    print(f"wrote {args.out}/node_tree.png, viewport_solid.png, viewport_rendered.png; Cycles seconds {timings}")


if __name__ == "__main__":
    main()
