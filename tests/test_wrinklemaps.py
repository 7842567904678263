"""Per-blendshape wrinkle maps (issue 14): composed ERIs are exactly 1 at weight 0 and the
baked map at weight 1, beat geometry alone against ground truth at combined weights, and
the normal-map deltas relight where the ERI cannot. Small setting: 256^2, level 1."""

import numpy as np
import pytest

from eri3d.faces.model import load_face_model
from eri3d.faces.presets import EXPRESSIONS
from eri3d.texture import bake_ratio, uv_rasterize
from eri3d.texture import wrinklemaps as wm

SIZE, SUB = 256, 1


@pytest.fixture(scope="module")
def model():
    return load_face_model()


@pytest.fixture(scope="module")
def maps(model):
    return wm.bake_wrinkle_maps(model, "default", size=SIZE, subdivisions=SUB)


def test_creasing_blendshapes_are_the_wrinkle_drivers(model):
    names = wm.creasing_blendshapes(model.blendshape_names)
    assert "browInnerUp" in names and "mouthSmileLeft" in names and "noseSneerRight" in names
    assert "jawOpen" not in names and "eyeBlinkLeft" not in names
    assert wm.blendshape_gain("noseSneerLeft") == 2.5 and wm.blendshape_gain("jawOpen") == 0.0


@pytest.mark.parametrize("mode", ["product", "saturating"])
def test_weight_zero_composes_to_exactly_one(maps, mode):
    r = wm.compose(maps, {n: 0.0 for n in maps.names}, mode=mode)
    assert r.dtype == np.float32 and r.shape == (SIZE, SIZE)
    assert np.all(r == 1.0)
    assert np.all(wm.compose(maps, {"jawOpen": 1.0}, mode=mode) == 1.0)  # no map: no crease


@pytest.mark.parametrize("name", ["browInnerUp", "noseSneerLeft", "mouthSmileRight"])
def test_single_blendshape_at_one_reproduces_its_baked_map(model, maps, name):
    for mode in ("product", "saturating"):
        assert np.array_equal(wm.compose(maps, {name: 1.0}, mode=mode), maps.ratio(name))
    # and that map is the detail ERI of eri3d.texture (Eq. 4 per texel) to float32 rounding
    smooth = model.mesh("default", {name: 1.0}, wrinkles=False, subdivisions=SUB)
    wrinkled = model.mesh("default", {name: 1.0}, wrinkles=True, subdivisions=SUB)
    ref = bake_ratio(smooth, wrinkled, wm.CANONICAL_RIG, uv_rasterize(smooth, SIZE), ambient=wm.CANONICAL_AMBIENT)
    ok = ref.valid & maps.valid
    np.testing.assert_allclose(maps.ratio(name)[ok], ref.ratio[ok], rtol=2e-6)
    assert np.abs(maps.log_ratio[maps.names.index(name)]).max() > 0.02  # it does crease


def test_maps_are_exactly_one_outside_the_wrinkles(model, maps):
    from scipy import ndimage

    regions = wm.family_regions(model, SIZE, {"browInnerUp": 1.0})
    # the window on the texels, grown by the normals' one-ring (a level-1 triangle spans texels)
    outside = ~ndimage.binary_dilation(regions["forehead"], iterations=8)
    assert np.all(maps.log_ratio[maps.names.index("browInnerUp")][outside] == 0.0)


@pytest.mark.parametrize("expression", ["smile", "frown", "sad", "frown_on_smile"])
def test_composed_maps_beat_geometry_alone_against_ground_truth(model, maps, expression):
    """Product composition at the presets' weights, shading PSNR in each driven wrinkle
    family's region against the wrinkled mesh of the combined expression."""
    err = wm.composition_error(model, maps, EXPRESSIONS[expression], modes=("product",))
    assert "all" in err
    for region, row in err.items():
        assert row["product"] > row["geometry"] + 2.0, (region, row)


@pytest.mark.parametrize(
    "weights",
    [{"browDownLeft": 0.5}, {"browInnerUp": 0.6, "browOuterUpLeft": 0.6}, {"mouthFrownLeft": 0.4}],
)
def test_composed_maps_beat_geometry_for_singles_and_pairs(model, maps, weights):
    err = wm.composition_error(model, maps, weights)
    for region, row in err.items():
        assert max(row["product"], row["saturating"]) > row["geometry"], (region, row)


def test_pair_correction_is_exact_at_the_pair_and_helps_nearby(model):
    pair = ("cheekSquintLeft", "mouthSmileLeft")
    m = wm.bake_wrinkle_maps(model, size=SIZE, subdivisions=SUB, names=pair, pairs=[pair])
    smooth = model.mesh("default", dict.fromkeys(pair, 1.0), wrinkles=False, subdivisions=SUB)
    wrinkled = model.mesh("default", dict.fromkeys(pair, 1.0), wrinkles=True, subdivisions=SUB)
    ref = bake_ratio(smooth, wrinkled, wm.CANONICAL_RIG, uv_rasterize(smooth, SIZE), ambient=wm.CANONICAL_AMBIENT)
    ok = ref.valid & m.valid
    r = wm.compose(m, dict.fromkeys(pair, 1.0))
    np.testing.assert_allclose(r[ok], ref.ratio[ok], rtol=1e-5)
    err = wm.composition_error(model, m, dict.fromkeys(pair, 0.7), modes=("product",))
    assert err["all"]["product+pairs"] > err["all"]["product"]


def test_normal_map_relights_the_eri_does_not(model):
    """Under the baking rig both carriers are exact; under a different rig the normal map
    still is (same normals), the ERI is not (it holds the old rig's shading ratio)."""
    r = wm.relight_comparison(model, "browInnerUp", size=SIZE, subdivisions=SUB)
    assert r["psnr_eri_bake"] > 100 and r["psnr_normal_map_bake"] > 100
    assert r["psnr_normal_map"] > 100
    assert r["psnr_eri"] < r["psnr_normal_map"] - 50


def test_bad_weights_are_refused(maps):
    from eri3d.errors import InputError

    with pytest.raises(InputError, match="weight"):
        wm.compose(maps, {"browInnerUp": 1.5})
    with pytest.raises(InputError, match="mode"):
        wm.compose(maps, {}, mode="sum")
