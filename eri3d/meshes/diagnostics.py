"""Pictures that say how a registration went: the landmarks on the mesh, the fit's residual
and the mesh's parts, each a front render of the user's own mesh in its own frame.

``eri3d map3d --target`` writes them into the output folder whether the fit passes or
fails (``landmarks.png``, ``fit_residual.png``), so a refused fit can be read without
running anything else. Scalars and parts are coloured with the UV-coded lookup trick:
each vertex's UV points into a one-row colour-map texture, so the package's own
renderer (unlit) paints them, interpolated across triangles as the residual is.
"""

from __future__ import annotations

import numpy as np

from ..core.color import srgb_to_linear
from ..geometry.mesh import TexturedMesh
from ..io.meshfiles import welded_normals
from ..render.scene import DEFAULT_AMBIENT, DEFAULT_LIGHTS, Scene, framing_camera
from .parts import HeadParts
from .register import MAX_P95_MM, Registration

__all__ = ["landmarks_picture", "residual_picture", "DIAGNOSTIC_SIZE"]

PART_COLOURS = {"skin": (0.85, 0.72, 0.62), "rigid": (0.30, 0.55, 0.95), "follow": (0.95, 0.75, 0.15)}
"""Display (sRGB) colours of the parts' roles; unmapped skin is drawn grey."""
UNMAPPED = (0.55, 0.55, 0.55)
DIAGNOSTIC_SIZE = 512
"""Pixels per side of each diagnostic render (3x supersampled). 768 px took the three
renders of an ICT head 2.9 s; 512 px draws 4/9 of those pixels."""


def _lookup_mesh(vertices, faces, u, table_srgb: np.ndarray) -> TexturedMesh:
    """A mesh whose colour at vertex i is ``table_srgb`` (K, 3) at ``u[i]`` in [0, 1]."""
    v = np.asarray(vertices, np.float64)
    uv = np.c_[np.clip(np.asarray(u, np.float64), 0.0, 1.0), np.full(len(v), 0.5)]
    texture = np.repeat(srgb_to_linear(np.asarray(table_srgb, np.float32))[None], 2, axis=0)
    return TexturedMesh(v, faces, uv, welded_normals(v, faces), texture)


def _render(renderer, mesh: TexturedMesh, size: int, *, lit: bool) -> np.ndarray:
    scene = Scene(
        framing_camera(mesh.vertices, size), DEFAULT_LIGHTS if lit else (), DEFAULT_AMBIENT if lit else (1, 1, 1)
    )
    return scene.render(renderer, mesh, supersample=3).display


def landmarks_picture(renderer, mesh: TexturedMesh, points, size: int = DIAGNOSTIC_SIZE) -> np.ndarray:
    """The mesh lit from the front (its own frame, +Z side) with ``points`` (K, 3, the
    mesh's units) drawn as green discs with a dark rim; display-encoded (S, S, 3) float32."""
    from skimage.draw import disk

    grey = TexturedMesh(mesh.vertices, mesh.faces, mesh.uv, mesh.normals, mesh.texture)
    image = _render(renderer, grey, size, lit=True).copy()
    camera = framing_camera(mesh.vertices, size)
    xy = camera.project(np.asarray(points, np.float64).reshape(-1, 3))[0]
    r = max(2.0, size / 200)
    for x, y in xy:
        if np.isfinite(x) and np.isfinite(y):
            image[disk((y, x), r + 1.2, shape=image.shape[:2])] = (0.05, 0.2, 0.05)
            image[disk((y, x), r, shape=image.shape[:2])] = (0.1, 0.95, 0.2)
    return image


def residual_picture(renderer, mesh: TexturedMesh, reg: Registration, size: int = DIAGNOSTIC_SIZE) -> np.ndarray:
    """Two front renders side by side, titled, with a colour bar: the distance of every
    vertex to the fitted model (0 .. :data:`MAX_P95_MM` mm, magma; unmapped grey), and the
    parts by role (skin, rigid, follow; unmapped skin grey). Display-encoded float32 RGB."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib import cm

    d = reg.vertex_map.distance_mm
    mapped = reg.vertex_map.mapped
    scale = np.linspace(0.0, 1.0, 254)
    table = np.r_[np.asarray(cm.magma(scale))[:, :3], [UNMAPPED, UNMAPPED]]
    u = np.where(mapped, np.clip(d / MAX_P95_MM, 0, 1) * (253 / 255) + 0.5 / 255, 254.5 / 255)
    heat = _render(renderer, _lookup_mesh(mesh.vertices, mesh.faces, u, table), size, lit=False)
    parts: HeadParts | None = reg.parts
    role = np.full(len(mesh.vertices), "skin", object) if parts is None else np.asarray(parts.role, object)[parts.piece]
    colours = [PART_COLOURS["skin"], PART_COLOURS["rigid"], PART_COLOURS["follow"], UNMAPPED]
    code = np.select([role == "rigid", role == "follow", ~mapped], [1, 2, 3], 0)
    piece_pic = _render(renderer, _lookup_mesh(mesh.vertices, mesh.faces, (code + 0.5) / 4, colours), size, lit=False)
    r = reg.residual
    fig, axes = plt.subplots(1, 2, figsize=(2 * size / 100 + 1.0, size / 100 + 1.0), dpi=100)
    axes[0].imshow(np.clip(heat, 0, 1))
    axes[0].set_title(
        f"Distance to the fitted model\nskin {r.rms_mm:.2f} mm RMS, {r.p95_mm:.2f} mm p95 (grey: unmapped)", fontsize=12
    )
    axes[1].imshow(np.clip(piece_pic, 0, 1))
    worst = f"\nworst skin part: {r.worst}" if r.worst else ""
    axes[1].set_title(f"Parts: skin, rigid (blue), follow (yellow){worst}", fontsize=12)
    for ax in axes:
        ax.axis("off")
    bar = fig.colorbar(cm.ScalarMappable(cmap="magma", norm=plt.Normalize(0, MAX_P95_MM)), ax=axes[0], fraction=0.04)
    bar.set_label("mm (at the model's scale)", fontsize=11)
    fig.tight_layout()
    fig.canvas.draw()
    out = np.asarray(fig.canvas.buffer_rgba())[..., :3].astype(np.float32) / 255.0
    plt.close(fig)
    return out
