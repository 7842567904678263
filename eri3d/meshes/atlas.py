"""Fresh UV atlases for meshes without a usable layout: xatlas, through a proxy when large.

xatlas segments and parameterises a mesh in time that grows fast with its size: a
152k-triangle head took it 76-83 s on this 2-core machine, most of the ``map3d --target``
run (``scripts/bench/bench_atlas.py``: the path below 5.9 s). So for meshes above :data:`PROXY_ABOVE` triangles
:func:`fresh_atlas` lets xatlas choose the charts on a simplified copy and lays them out
on the full mesh itself:

1. **Proxy.** The mesh simplified to :data:`PROXY_FACES` triangles (fast-simplification's
   quadric decimation); xatlas cuts the proxy into charts.
2. **Chart of each triangle**: the chart of the proxy triangle closest to its centroid
   (libigl's AABB tree). Labels along the transferred borders are cleaned up: a triangle
   whose neighbours agree on another chart takes theirs (:data:`SMOOTHING_ROUNDS`), and
   connected pieces smaller than :data:`MIN_CHART_FACES` join their largest neighbour.
   Each chart is a connected piece of one label.
3. **Flattening**: every chart that is a consistently wound topological disk (Euler
   characteristic 1, no edge shared by three of its triangles) is flattened by a
   least-squares conformal map (libigl's ``lscm``, all charts in one solve, two pins
   each), mirrored if it came out mirrored, and scaled to its 3D area. A chart that is no
   disk (a ring around an ear), or whose map flips a triangle or stretches one beyond
   :data:`MAX_AREA_STRETCH`, is cut in two across its longest axis and tried again (up
   to :data:`CUT_ROUNDS` times); what is still left gets xatlas on itself, which is fast
   on that small remainder.
4. **Packing**: xatlas packs the flattened charts (``add_uv_mesh``), nothing else.

The result is checked like any layout: when its charts overlap on more than
:data:`eri3d.texture.udim.OVERLAP_TOLERANCE` of the covered texels, or the proxy path
fails for any reason, xatlas runs on the whole mesh instead. Both paths return the same
kind of atlas: the input triangles in their order, seams where the charts meet.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from ..core.raster import coverage_count
from ..errors import InputError
from ..geometry.closest import SurfaceQuery
from ..geometry.graph import components, edge_counts
from ..texture.rasterize import uv_to_texel
from ..texture.udim import OVERLAP_TOLERANCE

__all__ = ["fresh_atlas", "xatlas_atlas", "proxy_atlas", "uv_overlap", "PROXY_ABOVE", "PROXY_FACES"]

PROXY_FACES = 10_000  # triangles of the simplified copy xatlas segments
PROXY_ABOVE = 2 * PROXY_FACES  # meshes with more triangles than this go through the proxy
SMOOTHING_ROUNDS = 3  # majority votes over edge neighbours on the transferred chart labels
MIN_CHART_FACES = 100  # smaller connected pieces of one label join their largest neighbour
_MERGE_ROUNDS = 10
CUT_ROUNDS = 6  # halvings of a chart that is not a disk, or flattens badly, before xatlas takes it
MAX_AREA_STRETCH = 4.0  # a flattened triangle's texel density within this factor of its chart's


def uv_overlap(uv, faces, size: int) -> float:
    """Fraction (0..1) of the texels covered by the UV triangles that two or more of them
    contain, in a ``size`` x ``size`` raster (0 for a layout without overlaps)."""
    xy = uv_to_texel(uv, int(size))
    counts = coverage_count(np.asarray(xy)[np.asarray(faces)], (size, size))
    covered = int(np.count_nonzero(counts))
    return 0.0 if covered == 0 else float(np.count_nonzero(counts >= 2)) / covered


def _padding(size: int, padding: int | None) -> int:
    return int(max(2, size // 256) if padding is None else padding)


def _unit_scale(v: np.ndarray) -> np.ndarray:
    """The vertices moved and scaled to a bounding-box diagonal of 100. xatlas's epsilons are
    absolute: a dense head in metres came back with 2.3 % of its triangles at zero UV area
    (0 % in centimetres)."""
    low, high = v.min(axis=0), v.max(axis=0)
    return (v - low) * (100.0 / max(float(np.linalg.norm(high - low)), 1e-300))


def xatlas_atlas(vertices, faces, size: int, *, padding: int | None = None):
    """A fresh UV atlas from xatlas on the whole mesh for a ``size`` x ``size`` texture.

    Parameters
    ----------
    vertices : (V, 3) float, faces : (F, 3) int
        The mesh (welded or not; xatlas cuts seams where it chooses).
    padding : int, optional
        Texels between charts (default ``max(2, size // 256)``).

    Returns
    -------
    vertex_of : (V', 3) int64   the input vertex each output vertex copies.
    faces : (F, 3) int64        the same triangles in the same order, on output vertices.
    uv : (V', 2) float64        in [0, 1], u right, v up.
    """
    import xatlas

    v = np.asarray(vertices, dtype=np.float64)
    f = np.ascontiguousarray(faces, dtype=np.uint32)
    atlas = xatlas.Atlas()
    atlas.add_mesh(np.ascontiguousarray(_unit_scale(v), np.float32), f)
    atlas.generate(xatlas.ChartOptions(), _pack_options(size, padding))
    vertex_of, new_faces, uv = atlas[0]
    vertex_of, new_faces = vertex_of.astype(np.int64), new_faces.astype(np.int64)
    if new_faces.shape != f.shape or not np.array_equal(vertex_of[new_faces], f.astype(np.int64)):
        raise InputError(
            f"mesh: xatlas changed the triangles ({len(f)} in, {len(new_faces)} out); "
            "remove degenerate and duplicate faces first"
        )
    return vertex_of, new_faces, uv.astype(np.float64)


def fresh_atlas(vertices, faces, size: int, *, padding: int | None = None):
    """A fresh UV atlas for a ``size`` x ``size`` texture: :func:`xatlas_atlas` on meshes of
    at most :data:`PROXY_ABOVE` triangles, :func:`proxy_atlas` on larger ones (falling back
    to the whole-mesh xatlas when its layout overlaps). Same parameters and returns as
    :func:`xatlas_atlas`."""
    f = np.asarray(faces)
    if len(f) > PROXY_ABOVE:
        try:
            out = proxy_atlas(vertices, f, size, padding=padding)
        except (ValueError, RuntimeError, np.linalg.LinAlgError, InputError):
            out = None
        if out is not None and uv_overlap(out[2], out[1], int(size)) <= OVERLAP_TOLERANCE:
            return out
    return xatlas_atlas(vertices, f, size, padding=padding)


def proxy_atlas(vertices, faces, size: int, *, padding: int | None = None, proxy_faces: int = PROXY_FACES):
    """The proxy path of :func:`fresh_atlas` (steps 1-4 of the module docstring), without
    the overlap check. Same returns as :func:`xatlas_atlas`."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    chart = proxy_charts(v, f, proxy_faces)
    vertex_of, chart_faces, uv = flatten_charts(v, f, chart)
    return pack_charts(vertex_of, chart_faces, uv, size, padding=padding)


def proxy_charts(vertices, faces, proxy_faces: int = PROXY_FACES) -> np.ndarray:
    """(F,) int64 chart of each triangle: connected pieces of the charts xatlas cuts on a
    simplified copy, transferred by closest point and cleaned (steps 1-2)."""
    import fast_simplification
    import xatlas

    v, f = np.asarray(vertices, dtype=np.float64), np.asarray(faces, dtype=np.int64)
    if len(f) > proxy_faces:
        pv, pf = fast_simplification.simplify(
            v.astype(np.float32), f.astype(np.int32), target_reduction=1.0 - proxy_faces / len(f)
        )
    else:  # small enough to be its own proxy
        pv, pf = v, f
    atlas = xatlas.Atlas()
    atlas.add_mesh(np.ascontiguousarray(_unit_scale(pv), np.float32), np.ascontiguousarray(pf, np.uint32))
    atlas.generate(xatlas.ChartOptions(), xatlas.PackOptions())
    proxy_label = np.zeros(len(pf), np.int64)
    for c in range(atlas.get_mesh_chart_count(0)):
        proxy_label[np.asarray(atlas.get_mesh_chart(0, c).faces, dtype=np.int64)] = c + 1
    near = SurfaceQuery(np.asarray(pv, np.float64), np.asarray(pf, np.int64)).closest(v[f].mean(axis=1))
    label = proxy_label[near.face]
    pairs = _face_pairs(f)
    label = _majority(label, pairs, len(f))
    return _merge_small(label, pairs, len(f))


def _face_pairs(faces: np.ndarray) -> np.ndarray:
    """(P, 2) int64 triangles sharing an edge (each pair once per shared edge; a
    non-manifold edge chains its triangles)."""
    key = _side_keys(faces, np.int64(faces.max()) + 1)
    order = np.argsort(key, kind="stable")
    same = key[order][1:] == key[order][:-1]
    face = order % len(faces)
    return np.stack([face[:-1][same], face[1:][same]], axis=1)


def _majority(label: np.ndarray, pairs: np.ndarray, n_faces: int) -> np.ndarray:
    """Each triangle takes the label two of its (first three) edge neighbours share."""
    both = np.concatenate([pairs, pairs[:, ::-1]])
    both = both[np.argsort(both[:, 0], kind="stable")]
    start = np.searchsorted(both[:, 0], np.arange(n_faces))
    rank = np.arange(len(both)) - start[both[:, 0]]
    keep = rank < 3
    nb = np.full((n_faces, 3), -1, np.int64)
    nb[both[keep, 0], rank[keep]] = both[keep, 1]
    for _ in range(SMOOTHING_ROUNDS):
        near = np.where(nb >= 0, label[np.maximum(nb, 0)], -1)
        a, b, c = near[:, 0], near[:, 1], near[:, 2]
        vote = np.where((a == c) & (a >= 0), a, label)
        vote = np.where((b == c) & (b >= 0), b, vote)
        vote = np.where((a == b) & (a >= 0), a, vote)
        if np.array_equal(vote, label):
            break
        label = vote
    return label


def _pieces(label: np.ndarray, pairs: np.ndarray, n_faces: int) -> np.ndarray:
    """(F,) connected piece of each triangle among the edge neighbours of its own label."""
    keep = label[pairs[:, 0]] == label[pairs[:, 1]]
    p = pairs[keep]
    graph = sp.coo_matrix((np.ones(len(p)), (p[:, 0], p[:, 1])), shape=(n_faces, n_faces))
    return connected_components(graph, directed=False)[1].astype(np.int64)


def _merge_small(label: np.ndarray, pairs: np.ndarray, n_faces: int) -> np.ndarray:
    """Pieces under :data:`MIN_CHART_FACES` triangles take the label of their largest
    edge-neighbouring piece; returns the final pieces (F,) int64."""
    piece = _pieces(label, pairs, n_faces)
    both = np.concatenate([pairs, pairs[:, ::-1]])
    for _ in range(_MERGE_ROUNDS):
        size = np.bincount(piece)
        mine, theirs = piece[both[:, 0]], piece[both[:, 1]]
        ok = (mine != theirs) & (size[mine] < MIN_CHART_FACES) & (size[theirs] > size[mine])
        if not ok.any():
            break
        mine, other = mine[ok], both[ok, 1]
        order = np.lexsort((size[piece[other]], mine))  # per small piece, its largest neighbour last
        last = np.r_[mine[order][1:] != mine[order][:-1], True]
        target = np.full(len(size), -1, np.int64)
        target[mine[order][last]] = label[other[order][last]]
        moved = target[piece] >= 0
        label = np.where(moved, target[piece], label)
        piece = _pieces(label, pairs, n_faces)
    return piece


def flatten_charts(vertices, faces, chart):
    """Step 3: each chart flattened on its own vertices.

    A chart is flattened by LSCM when it is a disk (:func:`_disks`) and the map keeps every
    triangle unflipped and within a factor :data:`MAX_AREA_STRETCH` of the chart's texel
    density; other charts are cut in two across their longest axis (up to
    :data:`CUT_ROUNDS` times), and what is still left gets xatlas on itself.

    Returns ``vertex_of`` (V',) int64 (the input vertex each chart vertex copies),
    ``faces`` (F, 3) int64 on chart vertices (the input order) and ``uv`` (V', 2) float64,
    each chart's area equal to its 3D area (in the mesh's units squared).
    """
    v, f = np.asarray(vertices, dtype=np.float64), np.asarray(faces, dtype=np.int64)
    chart = np.asarray(chart, dtype=np.int64)
    corner = np.zeros((len(f), 3, 2))
    done = np.zeros(len(f), bool)
    pairs = None
    for round_ in range(CUT_ROUNDS + 1):
        n_charts = int(chart.max()) + 1
        vertex_of, cf, vertex_chart = _chart_vertices(f, chart, len(v))
        todo = np.zeros(n_charts, bool)
        todo[chart[~done]] = True
        good = _disks(cf, chart, vertex_chart, n_charts) & todo
        if good.any():
            uv = _conformal_each(v[vertex_of], cf, chart, vertex_chart, good, n_charts)
            good &= _undistorted(uv, cf, _areas(v, f), chart, n_charts)
            take = good[chart]
            corner[take] = uv[cf[take]]
            done |= take
        bad = todo & ~good
        if not bad.any() or round_ == CUT_ROUNDS:
            break
        pairs = _face_pairs(f) if pairs is None else pairs
        chart = _halve(v, f, chart, bad, pairs)
    vertex_of, cf, _ = _chart_vertices(f, np.where(done, chart, -1) + 1, len(v))
    uv = np.zeros((len(vertex_of), 2))
    uv[cf[done].reshape(-1)] = corner[done].reshape(-1, 2)
    if not done.all():  # xatlas on the rest alone, its UVs scaled to their 3D area
        rest = ~done
        ids, local = np.unique(f[rest], return_inverse=True)
        # (its packing size is moot: the charts are rescaled here and packed again)
        r_of, r_faces, r_uv = xatlas_atlas(v[ids], local.reshape(-1, 3), 1024)
        r_uv = r_uv * np.sqrt(_areas(v, f[rest]).sum() / max(np.abs(_signed_areas(r_uv, r_faces)).sum(), 1e-300))
        cf[rest] = len(vertex_of) + r_faces
        vertex_of, uv = np.r_[vertex_of, ids[r_of]], np.r_[uv, r_uv]
    used, cf = np.unique(cf, return_inverse=True)
    return vertex_of[used], cf.reshape(-1, 3), uv[used]


def _chart_vertices(faces, chart, n_vertices: int):
    """One vertex per (input vertex, chart): ``vertex_of`` (V',) int64, the triangles on
    them (F, 3) int64 and each one's chart (V',) int64."""
    n = np.int64(n_vertices)
    keys, inverse = np.unique((chart[:, None] * n + faces).reshape(-1), return_inverse=True)
    return keys % n, inverse.reshape(-1, 3), keys // n


def _halve(v, f, chart, bad, pairs) -> np.ndarray:
    """The charts ``bad`` (C,) bool cut in two across their longest axis at the median;
    every chart relabelled by connectivity. (F,) int64."""
    centroid = v[f].mean(axis=1)
    label = chart.copy()
    n_charts = len(bad)
    for i, c in enumerate(np.flatnonzero(bad)):
        idx = np.flatnonzero(chart == c)
        if len(idx) < 2:
            continue
        x = centroid[idx] - centroid[idx].mean(axis=0)
        t = x @ np.linalg.svd(x, full_matrices=False)[2][0]
        label[idx[t > np.median(t)]] = n_charts + i
    return _pieces(label, pairs, len(f))


def _undistorted(uv, cf, area3, chart, n_charts) -> np.ndarray:
    """(C,) bool: no triangle of the chart is flipped, and each one's UV area over its 3D
    area (``area3`` (F,)) is within :data:`MAX_AREA_STRETCH` of the chart's (degenerate 3D
    triangles aside)."""
    signed = _signed_areas(uv, cf)
    density = np.bincount(chart, np.abs(signed), n_charts) / np.maximum(np.bincount(chart, area3, n_charts), 1e-300)
    real = area3 > 1e-12 * max(float(area3.max()), 1e-300)
    stretch = signed / np.maximum(area3, 1e-300) / np.maximum(density[chart], 1e-300)
    off = real & ((stretch < 1.0 / MAX_AREA_STRETCH) | (stretch > MAX_AREA_STRETCH))
    return np.bincount(chart, off, n_charts) == 0


def _disks(cf, chart, vertex_chart, n_charts) -> np.ndarray:
    """(C,) bool: the chart is a consistently wound topological disk (V - E + F = 1, every
    edge on at most two of its triangles, no edge twice in one direction)."""
    n = np.int64(len(vertex_chart))
    e, count = edge_counts(cf)
    edge_chart = vertex_chart[e[:, 0]]
    n_e = np.bincount(edge_chart, minlength=n_charts)
    manifold = np.bincount(edge_chart, count > 2, minlength=n_charts) == 0
    directed = (cf[:, [0, 1, 2]] * n + cf[:, [1, 2, 0]]).reshape(-1)
    d, d_count = np.unique(directed, return_counts=True)
    wound = np.bincount(vertex_chart[d // n], d_count > 1, minlength=n_charts) == 0
    euler = np.bincount(vertex_chart, minlength=n_charts) - n_e + np.bincount(chart, minlength=n_charts)
    return (euler == 1) & manifold & wound


def _side_keys(faces: np.ndarray, n: np.int64) -> np.ndarray:
    """(3F,) int64 one key ``low * n + high`` per triangle side (``n`` > every index)."""
    a = np.concatenate([faces[:, 0], faces[:, 1], faces[:, 2]])
    b = np.concatenate([faces[:, 1], faces[:, 2], faces[:, 0]])
    return np.minimum(a, b) * n + np.maximum(a, b)


def _conformal_each(cv, cf, chart, vertex_chart, charts, n_charts) -> np.ndarray:
    """:func:`_conformal` of the charts ``charts`` (C,) bool in one solve, or one by one when
    that fails (a chart whose system is singular is dropped from ``charts``, in place)."""
    try:
        return _conformal(cv, cf, chart, vertex_chart, charts, n_charts)
    except RuntimeError:
        uv = np.zeros((len(cv), 2))
        for c in np.flatnonzero(charts):
            one = np.zeros(n_charts, bool)
            one[c] = True
            try:
                uv += _conformal(cv, cf, chart, vertex_chart, one, n_charts)
            except RuntimeError:
                charts[c] = False
        return uv


def _conformal(cv, cf, chart, vertex_chart, disk, n_charts) -> np.ndarray:
    """LSCM of the charts ``disk`` (C,) bool in one solve; (V', 2), zero on other vertices."""
    import igl

    cf = cf[disk[chart]]
    used = np.zeros(len(cv), bool)
    used[cf.reshape(-1)] = True
    ids = np.flatnonzero(used)
    local = np.full(len(cv), -1, np.int64)
    local[ids] = np.arange(len(ids))
    lv, lf, lc = cv[ids], local[cf], vertex_chart[ids]
    order = np.argsort(lc, kind="stable")
    charts = np.flatnonzero(disk)
    first = order[np.searchsorted(lc[order], charts)]
    far_d = np.linalg.norm(lv - lv[first[np.searchsorted(charts, lc)]], axis=1)
    by_far = np.lexsort((far_d, lc))
    far = by_far[np.r_[np.flatnonzero(lc[by_far][1:] != lc[by_far][:-1]), len(lc) - 1]]
    span = np.maximum(far_d[far], 1e-12)
    pins = np.r_[first, far]
    targets = np.zeros((len(pins), 2))
    targets[len(first) :, 0] = span
    uv, _ = igl.lscm(lv, lf, pins, targets)
    uv = np.asarray(uv, dtype=np.float64)
    if not np.isfinite(uv).all():
        raise ValueError("lscm: non-finite UVs")
    face_chart = lc[lf[:, 0]]
    signed = _signed_areas(uv, lf)
    mirrored = np.bincount(face_chart, signed < 0, n_charts) > np.bincount(face_chart, signed > 0, n_charts)
    uv[mirrored[lc], 0] *= -1.0
    area3 = np.bincount(face_chart, _areas(lv, lf), n_charts)
    area2 = np.bincount(face_chart, np.abs(signed), n_charts)
    uv *= np.sqrt(area3 / np.maximum(area2, 1e-300))[lc][:, None]
    out = np.zeros((len(cv), 2))
    out[ids] = uv
    return out


def _signed_areas(uv, faces) -> np.ndarray:
    t = uv[faces]
    d1, d2 = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
    return 0.5 * (d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0])


def _areas(v, faces) -> np.ndarray:
    t = v[faces]
    return 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1)


def _pack_options(size: int, padding: int | None):
    import xatlas

    pack = xatlas.PackOptions()
    pack.resolution = int(size)
    pack.padding = _padding(int(size), padding)
    return pack


def pack_charts(vertex_of, faces, uv, size: int, *, padding: int | None = None):
    """Step 4: xatlas packs the flattened charts (``uv`` in 3D-area units) into a
    ``size`` x ``size`` atlas. Returns ``vertex_of`` (into the original vertices),
    ``faces`` and ``uv`` in [0, 1] as :func:`xatlas_atlas`."""
    import xatlas

    f = np.asarray(faces, dtype=np.int64)
    # xatlas drops UV triangles under its area epsilon: work at a mean triangle area of 1
    total = float(np.abs(_signed_areas(uv, f)).sum())
    scaled = uv * np.sqrt(len(f) / max(total, 1e-300))
    # and joins charts that touch in UV: lay the charts out apart, one per grid cell
    island = components(f, len(scaled))
    n = int(island.max()) + 1
    low = np.full((n, 2), np.inf)
    np.minimum.at(low, island, scaled)
    low[~np.isfinite(low)] = 0.0
    scaled = scaled - low[island]
    cell = float(scaled.max()) * 1.01 + 1.0
    side = int(np.ceil(np.sqrt(n)))
    scaled += np.stack([island % side, island // side], axis=1) * cell
    atlas = xatlas.Atlas()
    atlas.add_uv_mesh(np.ascontiguousarray(scaled, np.float32), np.ascontiguousarray(f, np.uint32))
    atlas.generate(xatlas.ChartOptions(), _pack_options(size, padding))
    out_of, out_faces, out_uv = atlas[0]
    out_of, out_faces = out_of.astype(np.int64), out_faces.astype(np.int64)
    if out_faces.shape != f.shape or not np.array_equal(out_of[out_faces], f):
        raise ValueError("xatlas packing changed the triangles")
    return np.asarray(vertex_of, np.int64)[out_of], out_faces, out_uv.astype(np.float64)
