"""The public API and command-line conventions a new user meets first."""

import numpy as np
import pytest
from typer.testing import CliRunner

import eri3d
from eri3d.app.cli import app
from eri3d.errors import InputError


def test_apply_ratio_accepts_what_expression_ratio_returns():
    rng = np.random.default_rng(0)
    a = rng.uniform(0.1, 1.0, (8, 9, 3)).astype(np.float32)
    a_prime = (a * rng.uniform(0.5, 1.5, (8, 9, 1))).astype(np.float32)
    for mode in ("luma", "yuv", "rgb", "single"):
        eri = eri3d.expression_ratio(a, a_prime, mode=mode)
        np.testing.assert_array_equal(eri3d.apply_ratio(a, eri), eri3d.apply_ratio(a, eri.ratio, mode=mode))
    with pytest.raises(InputError, match="differs from the ExpressionRatio's mode"):
        eri3d.apply_ratio(a, eri3d.expression_ratio(a, a_prime, mode="rgb"), mode="single")


def test_help_shows_flags_as_flags_and_no_fake_defaults():
    out = CliRunner().invoke(app, ["demo", "--help"]).output
    assert "--quick " in out and "<bool>" not in out and "[default: 0]" not in out
    assert "--version" in CliRunner().invoke(app, ["--help"]).output


def test_studio_albedo_is_keyed_by_person_not_name_and_uses_its_model(monkeypatch):
    """Issue 8: A == B (same identity, other seed) must not share a texture, and the model
    given to the studio makes the albedo."""
    import eri3d.validate.groundtruth as gt

    seen = []

    def fake_albedo(tone, *, seed, size, model):
        seen.append(model)
        return np.full((size, size, 3), seed / 10, np.float32)

    monkeypatch.setattr(gt, "skin_albedo", fake_albedo)
    model = eri3d.load_face_model()
    studio = gt.Studio(eri3d.default_scene(32), model=model, renderer=object(), texture_size=8)
    a, b = studio.albedo(gt.Person("erik", seed=0)), studio.albedo(gt.Person("erik", seed=1))
    assert a[0, 0, 0] != b[0, 0, 0]
    assert seen and all(m is model for m in seen)
