import numpy as np
import pytest

from eri3d.core.color import linear_to_srgb, srgb_to_linear
from eri3d.errors import InputError
from eri3d.io.images import image_shape, read_image, write_png, write_text


def test_srgb_curve_round_trips_and_hits_reference_values():
    x = np.linspace(0, 1, 1001, dtype=np.float32)
    np.testing.assert_allclose(srgb_to_linear(linear_to_srgb(x)), x, atol=2e-6)
    # IEC 61966-2-1 reference points: the linear segment and mid grey.
    np.testing.assert_allclose(srgb_to_linear(np.float32(0.04045)), 0.04045 / 12.92, rtol=1e-6)
    np.testing.assert_allclose(linear_to_srgb(np.float32(0.18)), 0.46135613, rtol=1e-5)


def test_png_round_trip_is_within_8bit_quantisation(tmp_path):
    rng = np.random.default_rng(0)
    img = rng.random((17, 23, 3), dtype=np.float32)
    path = write_png(tmp_path / "x.png", img)
    back = read_image(path)
    assert back.shape == img.shape and back.dtype == np.float32
    # Half an 8-bit step in sRGB, mapped to linear (slope of the curve is at most 1/12.92 * ... <= 1).
    assert np.max(np.abs(linear_to_srgb(back) - linear_to_srgb(img))) <= 0.5 / 255 + 1e-6


def test_write_refuses_to_overwrite_an_input(tmp_path):
    src = write_png(tmp_path / "in.png", np.zeros((4, 4), np.float32))
    before = src.read_bytes()
    with pytest.raises(InputError, match="refusing to overwrite"):
        write_png(src, np.ones((4, 4), np.float32), protect=[src])
    assert src.read_bytes() == before


def test_written_files_get_the_usual_permissions(tmp_path):
    import os

    mask = os.umask(0o022)
    try:
        path = write_png(tmp_path / "p.png", np.zeros((2, 2), np.float32))
    finally:
        os.umask(mask)
    assert path.stat().st_mode & 0o777 == 0o644


def test_write_leaves_no_temporary_files(tmp_path):
    write_text(tmp_path / "r.json", "{}")
    write_png(tmp_path / "a.png", np.zeros((3, 3, 3), np.float32))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.png", "r.json"]


def test_unreadable_and_missing_files_are_named(tmp_path):
    bad = tmp_path / "bad.png"
    bad.write_bytes(b"not a png")
    with pytest.raises(InputError, match="bad.png: not a readable image"):
        read_image(bad)
    with pytest.raises(InputError, match="missing.png: image file not found"):
        read_image(tmp_path / "missing.png")


def test_nan_image_is_not_written(tmp_path):
    img = np.zeros((2, 2), np.float32)
    img[0, 0] = np.nan
    with pytest.raises(InputError, match="NaN"):
        write_png(tmp_path / "n.png", img)
    assert not (tmp_path / "n.png").exists()


@pytest.mark.parametrize("content", [b"", b"hello, I am a text file\n", b"\x89PNG\r\n\x1a\n"])
def test_a_file_that_is_not_an_image_says_so_without_install_hints(tmp_path, content):
    """A 0-byte file, a text file and a bare PNG signature, each named .png: the message
    says the file is not a readable image (once it suggested installing imageio[pyav])."""
    path = tmp_path / "photo.png"
    path.write_bytes(content)
    with pytest.raises(InputError) as info:
        read_image(path)
    message = str(info.value)
    assert message.startswith(f"{path}: ") and "not a readable image" in message
    assert "pip install" not in message and "pyav" not in message and "backend" not in message


def test_a_truncated_png_is_not_a_readable_image(tmp_path):
    good = write_png(tmp_path / "good.png", np.random.default_rng(1).random((40, 30, 3), dtype=np.float32))
    cut = tmp_path / "cut.png"
    cut.write_bytes(good.read_bytes()[:-200])
    with pytest.raises(InputError, match="cut.png: not a readable image: cannot decode it"):
        read_image(cut)


def png_header(path, width, height):
    """A PNG whose header says ``width`` x ``height`` (8-bit RGB) with no pixel data."""
    import struct
    import zlib

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    ihdr = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(b"\0" * 64)))
    return path


def test_image_shape_reads_the_header_only(tmp_path):
    huge = png_header(tmp_path / "huge.png", 12000, 9000)
    assert image_shape(huge) == (9000, 12000)
    assert image_shape(write_png(tmp_path / "s.png", np.zeros((5, 7, 3), np.float32))) == (5, 7)


def test_max_pixels_refuses_a_large_image_before_decoding_it(tmp_path):
    import tracemalloc

    huge = png_header(tmp_path / "huge.png", 12000, 12000)  # 432 MB if decoded
    tracemalloc.start()
    try:
        with pytest.raises(InputError) as info:
            read_image(huge, max_pixels=10**8)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert "huge.png: 12000x12000 image (144.0 megapixels) is larger than max_pixels = 100000000" in str(info.value)
    assert peak < 10**7  # nothing decoded
    small = write_png(tmp_path / "small.png", np.zeros((10, 10, 3), np.float32))
    assert read_image(small, max_pixels=100).shape == (10, 10, 3)
    with pytest.raises(InputError, match="small.png: 10x10 image .* larger than max_pixels = 99"):
        read_image(small, max_pixels=99)
