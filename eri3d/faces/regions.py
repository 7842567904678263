"""An expression's region: where its wrinkles are, on the surface, in the texture and in a
render. Scores of the paper's claim ("the ERI carries the creases") are taken there
(:mod:`eri3d.validate.scoring`).

The region of an expression is the union of the windows of the wrinkles it drives
(:func:`eri3d.faces.wrinkles.wrinkle_region`), on skin only, defined on the canonical head,
so it is the same surface patch on every identity.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from .model import FaceModel
from .wrinkles import wrinkle_region

__all__ = ["region_vertices", "expression_region_mask", "pixel_region", "face_texel_box"]


def region_vertices(model: FaceModel, expression, subdivisions: int) -> np.ndarray:
    """Bool (V,) over the split vertices of a level: inside a wrinkle region that
    ``expression`` drives, on skin."""
    weights = model.expression_weights(expression)
    lv = model.level(subdivisions)
    skin = lv.part == model.part_names.index("skin")
    return model.wrinkle_terms(subdivisions).region(weights)[lv.topology.weld] & skin


def expression_region_mask(model: FaceModel, expression, size: int = 1024, *, dilation: int = 2) -> np.ndarray:
    """Bool (size, size) texture-space mask of the expression's wrinkle regions.

    The texels (UV layout of :class:`~eri3d.faces.FaceModel`, row 0 at v = 1) whose
    canonical surface point lies in the region of a wrinkle the expression drives,
    dilated by ``dilation`` texels, on skin; all False for the neutral face.
    """
    weights = model.expression_weights(expression)
    p, part = model.texel_map(size)
    skin = part == model.part_names.index("skin")
    inside = skin & wrinkle_region(p.reshape(-1, 3), weights).reshape(part.shape)
    if dilation > 0 and inside.any():
        inside = ndimage.binary_dilation(inside, iterations=int(dilation)) & skin
    return inside


def pixel_region(inside_vertices: np.ndarray, faces: np.ndarray, face_id: np.ndarray, bary: np.ndarray) -> np.ndarray:
    """Bool (H, W): pixels whose surface point is in a vertex region.

    ``inside_vertices`` (V,) bool over the rendered mesh's vertices, ``faces`` (F, 3) its
    triangles, ``face_id`` (H, W) int32 and ``bary`` (H, W, 3) float32 the renderer's
    passes. A pixel is inside when the vertices inside the region carry at least half of
    its barycentric weight.
    """
    covered = face_id >= 0
    corner = faces[np.where(covered, face_id, 0)]
    weight = (inside_vertices[corner] * bary).sum(axis=-1)
    return covered & (weight >= 0.5)


def face_texel_box(model: FaceModel, size: int, *, margin: float = 0.03) -> tuple[int, int, int, int]:
    """``(row0, row1, col0, col1)``: the texels of the face's chart in a ``size`` x ``size``
    texture of the model's UV layout (row 0 at v = 1), widened by ``margin`` of its size.

    The face is the largest connected patch of skin texels whose canonical point lies in
    front of the landmarks' depth (less 3 cm), within their width, from the chin to 6 cm
    above the brows: the face without scalp, ears, neck or the separate eyelid charts.
    """
    p, part = model.texel_map(size)
    marks = model.canonical_positions(0)[model.level(0).topology.weld][model.landmark_indices]
    x, y, z = p[..., 0], p[..., 1], p[..., 2]
    front = (part == model.part_names.index("skin")) & (z > marks[:, 2].min() - 0.03)
    front &= (np.abs(x) <= np.abs(marks[:, 0]).max()) & (y >= marks[:, 1].min()) & (y <= marks[:, 1].max() + 0.06)
    labels, n = ndimage.label(front)
    if n == 0:
        return 0, size, 0, size
    face = labels == 1 + int(np.argmax(np.bincount(labels.ravel())[1:]))
    rows, cols = np.flatnonzero(face.any(axis=1)), np.flatnonzero(face.any(axis=0))
    r0, r1, c0, c1 = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1
    dr, dc = round(margin * (r1 - r0)), round(margin * (c1 - c0))
    return int(max(r0 - dr, 0)), int(min(r1 + dr, size)), int(max(c0 - dc, 0)), int(min(c1 + dc, size))
