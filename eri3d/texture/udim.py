"""UDIM tiles: a UV layout spread over unit tiles, packed into one square working atlas.

A UV in ``[k, k+1) x [m, m+1)`` belongs to tile ``1001 + k + 10 m``
(:func:`eri3d.io.meshfiles.udim_number`; a triangle's tile is that of its UV centroid,
:func:`eri3d.io.meshfiles.face_tiles`). The texture-space pipeline (UV rasterisation,
baking, gutters, the ERI resampling) works on one square texture; :class:`TileLayout`
gives every used tile of every texture set its own ``S x S`` block of that atlas, in a
``g x g`` grid (``g = ceil(sqrt(blocks))``, row-major in set then tile order), by an
exact affine map per block: texel ``(r, c)`` of a tile's own ``S x S`` image is texel
``(row + r, col + c)`` of the atlas, so splitting the atlas into tiles (:meth:`split`)
and merging tiles into it (:meth:`merge`) copies texels without resampling.

Texture sets
------------
Materials that use one texture (one file, or one UDIM set of files) share it; a material
without a texture joins the first untextured set whose charts it does not overlap in any
tile (else it starts its own set), so ICT FaceKit's face, scalp, teeth and lashes (one
tile each) form one set while the eyes, whose UVs lie over the face's in tile 1001, get
their own. :func:`plan_tiles` decides, per material, whether its UVs are usable: every
triangle inside one tile of a valid UDIM number, and no texels covered twice (more than
:data:`OVERLAP_TOLERANCE` of the covered texels) within the material or its set. Materials
whose UVs are not usable (none or zero area for more than :data:`NO_UV_FRACTION` of their
surface, straddling tiles, overlapping) are re-unwrapped together
into one more set (``unwrapped``), one tile.

Blocks are separate regions of the atlas: :meth:`TileLayout.regions` labels them, so
gutters are filled per block (:func:`eri3d.texture.gutters.fill_gutters` with
``regions``) and no filter or bilinear tap reads another tile's texels.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core.raster import coverage_count
from ..errors import InputError
from ..io.meshfiles import face_tiles, udim_number
from .rasterize import MAX_SIZE, uv_to_texel

__all__ = ["Block", "TextureGroup", "TileLayout", "plan_tiles", "tile_of_number", "OVERLAP_TOLERANCE", "CHECK_SIZE"]

OVERLAP_TOLERANCE = 1e-3
"""Fraction of covered texels that may be covered twice before UVs count as overlapping."""

CHECK_SIZE = 1024
"""Largest raster (texels per tile side) the overlap checks use."""

NO_UV_FRACTION = 0.01
"""A material more of whose surface than this (3D area, or triangle count without areas)
lies on triangles of zero UV area (no ``vt``, all at one point) has no usable UVs. By area,
because an atlas may collapse slivers: xatlas leaves 187 of 15,999 triangles of a remeshed
head (1.2 %) at zero UV area, holding a small share of its surface."""


def tile_of_number(tile: int) -> tuple[int, int]:
    """``(k, m)``, the lower-left corner of UDIM tile ``tile`` in UV space."""
    return (int(tile) - 1001) % 10, (int(tile) - 1001) // 10


@dataclass(frozen=True)
class Block:
    """One tile of one texture set in the atlas: ``set`` index into :attr:`TileLayout.groups`,
    ``tile`` its UDIM number in the mesh's own UVs, ``row``/``col`` its top-left atlas texel."""

    set: int
    tile: int
    row: int
    col: int


@dataclass(frozen=True)
class TextureGroup:
    """A texture set: ``materials`` (indices into the mesh's materials; -1 for triangles
    without one), ``label`` (file-name suffix: "" for the main set, else ``_<material>`` or
    ``_unwrapped``), ``unwrapped`` (its UVs are a fresh atlas, in tile 1001)."""

    materials: tuple
    label: str
    unwrapped: bool = False


@dataclass(frozen=True, eq=False)
class TileLayout:
    """Texture sets, their tiles, and where each tile lies in the square working atlas.

    Attributes
    ----------
    tile_size : int           ``S``, texels per tile side (every block is ``S x S``).
    grid : int                blocks per atlas row; the atlas is ``grid * S`` texels square.
    groups : tuple of TextureGroup
    blocks : tuple of Block   in set order, tiles ascending within a set.
    face_block : (F,) int64   the block of every triangle.
    problems : dict           material index -> why its UVs were not usable (re-unwrapped).
    """

    tile_size: int
    grid: int
    groups: tuple
    blocks: tuple
    face_block: np.ndarray
    problems: dict

    @property
    def size(self) -> int:
        """Side of the atlas in texels."""
        return self.grid * self.tile_size

    @property
    def udim(self) -> bool:
        """Whether the layout uses a tile other than 1001 (its files carry tile numbers)."""
        return any(b.tile != 1001 for b in self.blocks)

    def block_affine(self) -> tuple[np.ndarray, np.ndarray]:
        """``(scale (B,), offset (B, 2))``: block ``b`` maps tile-local UV ``t`` (in [0, 1])
        to atlas UV ``scale[b] * t + offset[b]``."""
        s, n = self.tile_size, self.size
        offset = np.array([[b.col / n, (n - b.row - s) / n] for b in self.blocks], dtype=np.float64).reshape(-1, 2)
        return np.full(len(self.blocks), s / n), offset

    def to_atlas(self, uv, block) -> np.ndarray:
        """Atlas UVs of ``uv`` (..., 2) in the mesh's own UV space, each in block ``block`` (...)."""
        uv = np.asarray(uv, dtype=np.float64)
        block = np.asarray(block, dtype=np.int64)
        scale, offset = self.block_affine()
        km = np.array([tile_of_number(b.tile) for b in self.blocks], dtype=np.float64).reshape(-1, 2)
        return (uv - km[block]) * scale[block][..., None] + offset[block]

    def regions(self) -> np.ndarray:
        """(N, N) int32: the block of every atlas texel, -1 outside every block."""
        out = np.full((self.size, self.size), -1, np.int32)
        s = self.tile_size
        for i, b in enumerate(self.blocks):
            out[b.row : b.row + s, b.col : b.col + s] = i
        return out

    def split(self, image) -> list[np.ndarray]:
        """The ``S x S`` image of every block (copies), from an atlas image (N, N, ...)."""
        img = np.asarray(image)
        if img.shape[:2] != (self.size, self.size):
            raise InputError(f"image: shape {img.shape}; expected the atlas's ({self.size}, {self.size}, ...)")
        s = self.tile_size
        return [img[b.row : b.row + s, b.col : b.col + s].copy() for b in self.blocks]

    def merge(self, images, *, fill=0.0, dtype=np.float32) -> np.ndarray:
        """An atlas image from one ``S x S`` image per block (``fill`` outside the blocks)."""
        images = list(images)
        if len(images) != len(self.blocks):
            raise InputError(f"images: {len(images)} given; expected one per block ({len(self.blocks)})")
        s = self.tile_size
        first = np.asarray(images[0])
        out = np.full((self.size, self.size) + first.shape[2:], fill, dtype=dtype)
        for b, img in zip(self.blocks, images):
            img = np.asarray(img)
            if img.shape[:2] != (s, s):
                raise InputError(f"images: a block image is {img.shape}; expected ({s}, {s}, ...)")
            out[b.row : b.row + s, b.col : b.col + s] = img
        return out

    def set_tiles(self, set_index: int) -> list[int]:
        """UDIM numbers of the blocks of one set, ascending."""
        return [b.tile for b in self.blocks if b.set == set_index]


def _coverage(local_uv: np.ndarray, tris: np.ndarray, size: int) -> np.ndarray:
    """(size, size) uint8 how many of ``tris`` (indices into ``local_uv``) strictly cover
    each texel centre, clipped at 2."""
    xy = uv_to_texel(local_uv, size)
    return np.minimum(coverage_count(xy[tris], (size, size)), 2).astype(np.uint8)


def _overlap(count: np.ndarray) -> float:
    covered = int(np.count_nonzero(count))
    return 0.0 if covered == 0 else float(np.count_nonzero(count >= 2)) / covered


def plan_tiles(
    uv,
    faces,
    face_material,
    texture_key,
    tile_size: int,
    *,
    names=None,
    areas=None,
) -> TileLayout:
    """Plan the texture sets and atlas of a mesh (see the module docstring).

    Parameters
    ----------
    uv : (V, 2) float or None       the mesh's own UVs (None: no UVs; everything is re-unwrapped).
    faces : (F, 3) int
    face_material : (F,) int        material of each triangle (-1: none).
    texture_key : (M,) int          per material: materials with one non-negative key share
                                    a texture; -1 untextured.
    tile_size : int                 ``S``, texels per tile side of the atlas.
    names : sequence of str, optional   material names (for labels and messages).
    areas : (F,) float, optional    3D triangle areas: the set with the most area is the main one.

    Returns
    -------
    TileLayout
        Its ``face_block`` puts the re-unwrapped triangles into the ``unwrapped`` set's one
        block; their UVs are the caller's (a fresh atlas in [0, 1]).
    """
    f = np.asarray(faces, dtype=np.int64)
    fm = np.asarray(face_material, dtype=np.int64)
    keys = np.asarray(texture_key, dtype=np.int64).reshape(-1)
    n_mat = len(keys)
    names = list(names) if names is not None else [f"material_{i}" for i in range(n_mat)]
    check = int(min(tile_size, CHECK_SIZE))
    mats = [m for m in range(-1, n_mat) if np.any(fm == m)]
    problems: dict = {}
    if uv is None:
        problems = {m: "no UVs" for m in mats}
        tile_num = np.full(len(f), 1001)
    else:
        uv = np.asarray(uv, dtype=np.float64)
        tile, straddles = face_tiles(uv, f)
        tile_num = udim_number(tile[:, 0], tile[:, 1])
        local = uv[f] - tile[:, None, :]  # (F, 3, 2) in the triangle's own tile
        coverage: dict = {}  # (material, tile) -> counts
        cross = local[:, 1] - local[:, 0], local[:, 2] - local[:, 0]
        flat = np.abs(cross[0][:, 0] * cross[1][:, 1] - cross[0][:, 1] * cross[1][:, 0]) <= 1e-14
        weight = np.ones(len(f)) if areas is None else np.asarray(areas, dtype=np.float64)
        for m in mats:
            mine = fm == m
            # by 3D area when known: an atlas's slivers collapsed to zero UV area hold little of the surface
            share = weight[mine & flat].sum() / max(weight[mine].sum(), 1e-300)
            if share > NO_UV_FRACTION:
                problems[m] = (
                    f"no UVs ({int(flat[mine].sum())} of its {int(mine.sum())} triangles have none or zero UV area)"
                )
                continue
            if straddles[mine].any():
                problems[m] = f"UVs straddle tile borders ({int(straddles[mine].sum())} triangles)"
                continue
            if (tile_num[mine] < 0).any():
                lo, hi = uv[f[mine]].min(axis=(0, 1)), uv[f[mine]].max(axis=(0, 1))
                problems[m] = (
                    f"UVs outside the UDIM tiles (u from {lo[0]:.3g} to {hi[0]:.3g}, v from {lo[1]:.3g} to "
                    f"{hi[1]:.3g}; UDIM tiles span u 0..10, v >= 0)"
                )
                continue
            for t in np.unique(tile_num[mine]).tolist():
                sel = np.flatnonzero(mine & (tile_num == t))
                count = _coverage(local[sel].reshape(-1, 2), np.arange(3 * len(sel)).reshape(-1, 3), check)
                frac = _overlap(count)
                if frac > OVERLAP_TOLERANCE:
                    problems[m] = f"overlapping UVs ({100 * frac:.1f}% of the covered texels covered twice)"
                    break
                coverage[(m, t)] = count
        # materials sharing a texture must not overlap each other either
        for key in sorted(set(keys[keys >= 0].tolist())):
            members = [m for m in mats if m >= 0 and keys[m] == key and m not in problems]
            for t in sorted({t for (m, t) in coverage if m in members}):
                total = sum(coverage[(m, t)].astype(np.int32) for m in members if (m, t) in coverage)
                frac = _overlap(np.minimum(total, 2))
                if frac > OVERLAP_TOLERANCE:
                    for m in members:
                        problems[m] = (
                            f"overlapping UVs ({100 * frac:.1f}% of the covered texels of their shared texture covered "
                            "twice)"
                        )
                    break
    # texture sets
    sets: list[list[int]] = []
    set_cov: list[dict] = []
    textured: dict = {}
    for m in mats:
        if m in problems:
            continue
        key = keys[m] if m >= 0 else -1
        if key >= 0:
            if key not in textured:
                textured[key] = len(sets)
                sets.append([])
                set_cov.append({})
            sets[textured[key]].append(m)
            continue
        mine_tiles = {t: c for (mm, t), c in coverage.items() if mm == m} if uv is not None else {}
        placed = False
        for i, members in enumerate(sets):
            if any(keys[x] >= 0 for x in members if x >= 0):
                continue
            ok = all(
                _overlap(np.minimum(set_cov[i][t].astype(np.int32) + c, 2)) <= OVERLAP_TOLERANCE
                for t, c in mine_tiles.items()
                if t in set_cov[i]
            )
            if ok:
                members.append(m)
                for t, c in mine_tiles.items():
                    set_cov[i][t] = np.minimum(set_cov[i].get(t, 0) + c.astype(np.int32), 2).astype(np.uint8)
                placed = True
                break
        if not placed:
            sets.append([m])
            set_cov.append(dict(mine_tiles))
    unwrapped = [m for m in mats if m in problems]
    face_set = np.full(len(f), -1, np.int64)
    for i, members in enumerate(sets):
        face_set[np.isin(fm, members)] = i
    if unwrapped:
        face_set[np.isin(fm, unwrapped)] = len(sets)
    # the main set (most 3D area) first, the rest in order of their first material
    area = np.ones(len(f)) if areas is None else np.asarray(areas, dtype=np.float64)
    n_sets = len(sets) + bool(unwrapped)
    set_area = np.bincount(face_set, weights=area, minlength=n_sets)
    order = [int(np.argmax(set_area))] + [i for i in range(n_sets) if i != int(np.argmax(set_area))]
    groups, remap = [], np.empty(n_sets, np.int64)
    used_labels = {""}
    for new, old in enumerate(order):
        is_unwrapped = bool(unwrapped) and old == len(sets)
        members = tuple(unwrapped) if is_unwrapped else tuple(sets[old])
        label = ""
        if new > 0:
            base = "unwrapped" if is_unwrapped else _safe(names[members[0]] if members[0] >= 0 else "default")
            label, k = f"_{base}", 1
            while label in used_labels:
                k += 1
                label = f"_{base}{k}"
        used_labels.add(label)
        groups.append(TextureGroup(members, label, is_unwrapped))
        remap[old] = new
    face_set = remap[face_set]
    # blocks: every used tile of every set
    block_keys = []
    for i, g in enumerate(groups):
        tiles = [1001] if g.unwrapped else sorted(np.unique(tile_num[face_set == i]).tolist())
        block_keys += [(i, int(t)) for t in tiles]
    grid = max(1, math.ceil(math.sqrt(len(block_keys))))
    if grid * tile_size > MAX_SIZE:
        raise InputError(
            f"texture_size: {len(block_keys)} tiles of {tile_size} texels need a {grid * tile_size}-texel working "
            f"atlas, more than {MAX_SIZE}; use a texture size of at most {MAX_SIZE // grid}"
        )
    blocks = tuple(Block(s, t, (j // grid) * tile_size, (j % grid) * tile_size) for j, (s, t) in enumerate(block_keys))
    face_tile = np.where(np.array([g.unwrapped for g in groups])[face_set], 1001, tile_num)
    block_code = np.array([b.set * 10000 + b.tile for b in blocks], dtype=np.int64)  # ascending
    face_block = np.searchsorted(block_code, face_set * 10000 + face_tile).astype(np.int64)
    return TileLayout(int(tile_size), grid, tuple(groups), blocks, face_block, problems)


def _safe(name: str) -> str:
    """A material name as a file-name part (letters, digits, ``_ . -``)."""
    out = "".join(c if c.isalnum() or c in "_.-" else "_" for c in name).strip(".") or "material"
    return out[:48]
