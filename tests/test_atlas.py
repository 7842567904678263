"""Fresh atlases for large meshes (issue 20): xatlas's charts cut on a proxy, flattened on
the mesh itself, packed by xatlas, checked like any layout.

Measured on data we did not make: the ICT FaceKit's mean head with its UVs dropped
(centimetres, quads, eyes, teeth, lashes, welded by position: 52,220 triangles). On the
152k-triangle built-in head (metres) the proxy path took 6.4 s against 76 s for xatlas on
the whole mesh, with 2.8x its median texel density (scripts/bench/bench_interactive.md).
"""

import gzip
import shutil
from pathlib import Path

import numpy as np
import pytest

from eri3d.core.rows import unique_rows
from eri3d.faces import load_face_model
from eri3d.io.meshfiles import read_mesh
from eri3d.meshes import atlas
from eri3d.meshes.atlas import fresh_atlas, proxy_atlas, uv_overlap, xatlas_atlas
from eri3d.texture.udim import OVERLAP_TOLERANCE

ICT = Path(__file__).parent / "data" / "ict"


def _welded(vertices, faces):
    positions, ids = unique_rows(vertices, return_inverse=True)
    return positions, ids[faces]


@pytest.fixture(scope="module")
def ict_head(tmp_path_factory):
    out = tmp_path_factory.mktemp("ict")
    (out / "generic_neutral_mesh.obj").write_bytes(gzip.decompress((ICT / "generic_neutral_mesh.obj.gz").read_bytes()))
    shutil.copy(ICT / "ICTFaceModelMaterial.mtl", out)
    data = read_mesh(out / "generic_neutral_mesh.obj")
    return _welded(data.vertices, data.faces)


def _areas(v, f):
    t = v[f]
    return 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1)


def _uv_areas(uv, f):
    t = uv[f]
    d1, d2 = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
    return 0.5 * (d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0])


def _check_layout(vertices, faces, out, size):
    """The contract of every fresh atlas, and the layout's measured quality."""
    vertex_of, new_faces, uv = out
    assert new_faces.shape == faces.shape and np.array_equal(vertex_of[new_faces], faces)
    assert uv.min() >= 0.0 and uv.max() <= 1.0
    assert uv_overlap(uv, new_faces, size) <= OVERLAP_TOLERANCE
    density = np.abs(_uv_areas(uv, new_faces)) / _areas(vertices, faces)
    return np.percentile(density, [5, 95]) / np.median(density), np.mean(density < 1e-3 * np.median(density))


def test_the_ict_head_without_its_uvs_gets_a_proxy_atlas(ict_head, monkeypatch):
    v, f = ict_head
    assert len(f) > atlas.PROXY_ABOVE
    whole = []
    real = atlas.xatlas_atlas
    monkeypatch.setattr(atlas, "xatlas_atlas", lambda vv, ff, *a, **k: whole.append(len(ff)) or real(vv, ff, *a, **k))
    out = fresh_atlas(v, f, 1024)
    assert len(f) not in whole  # xatlas ran on parts at most, never on the whole head
    (p5, p95), collapsed = _check_layout(v, f, out, 1024)
    # measured: 0.73 / 1.27 of the median texel density (xatlas on the whole head: 0.84 /
    # 1.19); 22 sliver triangles of the lashes (0.04 %) packed to no area
    assert p5 > 0.5 and p95 < 2.0
    assert collapsed < 1e-3
    assert np.unique(out[0]).size == len(v)  # every position has a UV


def test_the_built_in_head_at_level_1_gets_a_proxy_atlas():
    head = load_face_model().mesh("diego", "neutral", subdivisions=1)
    v, f = _welded(head.vertices, head.faces)
    (p5, p95), collapsed = _check_layout(v, f, proxy_atlas(v, f, 1024), 1024)
    assert p5 > 0.6 and p95 < 1.6 and collapsed == 0


def _tube(n_around=48, n_along=20):
    """An open cylinder (a ring: Euler characteristic 0), radius 1, length 3."""
    a = np.linspace(0, 2 * np.pi, n_around, endpoint=False)
    z = np.linspace(0, 3, n_along)
    v = np.stack([np.cos(a)[None].repeat(n_along, 0), np.sin(a)[None].repeat(n_along, 0),
                  z[:, None].repeat(n_around, 1)], axis=-1).reshape(-1, 3)  # fmt: skip
    i, j = np.meshgrid(np.arange(n_along - 1), np.arange(n_around), indexing="ij")
    p, q = i * n_around + j, i * n_around + (j + 1) % n_around
    lower, upper = np.stack([p, q, p + n_around], -1), np.stack([q, q + n_around, p + n_around], -1)
    f = np.concatenate([lower, upper]).reshape(-1, 3)
    return v, f


def test_a_chart_that_is_a_ring_is_cut_into_disks_and_flattened():
    v, f = _tube()
    vertex_of, cf, uv = atlas.flatten_charts(v, f, np.zeros(len(f), np.int64))
    assert np.array_equal(vertex_of[cf], f)
    assert len(vertex_of) > len(v)  # cut: seam copies
    signed = _uv_areas(uv, cf)
    assert (signed > 0).all()
    np.testing.assert_allclose(np.abs(signed).sum(), _areas(v, f).sum(), rtol=1e-9)  # scaled to 3D area
    _check_layout(v, f, atlas.pack_charts(vertex_of, cf, uv, 512), 512)
    _check_layout(v, f, proxy_atlas(v, f, 512), 512)  # fewer triangles than a proxy: its own proxy


def test_fresh_atlas_falls_back_to_xatlas_on_the_whole_mesh(monkeypatch):
    v, f = _tube()
    monkeypatch.setattr(atlas, "PROXY_ABOVE", 10)
    expected = xatlas_atlas(v, f, 256)

    def stacked(vertices, faces, size, **_):  # every triangle on one spot: all overlap
        uv = np.tile([[0.1, 0.1], [0.2, 0.1], [0.1, 0.2]], (len(faces), 1))
        return np.asarray(faces).reshape(-1), np.arange(3 * len(faces)).reshape(-1, 3), uv

    for proxy in (stacked, lambda *a, **k: (_ for _ in ()).throw(RuntimeError("igl::lscm failed"))):
        monkeypatch.setattr(atlas, "proxy_atlas", proxy)
        out = fresh_atlas(v, f, 256)
        for got, want in zip(out, expected):
            np.testing.assert_array_equal(got, want)
