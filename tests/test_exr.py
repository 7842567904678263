"""eri3d.io.exr: the uncompressed float32 OpenEXR files ``eri3d render`` writes."""

import struct

import numpy as np
import pytest

from eri3d.errors import InputError
from eri3d.io.exr import encode_exr, read_exr


@pytest.mark.parametrize("shape", [(5, 7, 3), (4, 3), (1, 1, 3)])
def test_round_trip_is_exact_and_unclipped(tmp_path, shape):
    img = (np.random.default_rng(0).random(shape) * 10 - 2).astype(np.float32)  # linear, outside [0, 1]
    (tmp_path / "a.exr").write_bytes(encode_exr(img))
    np.testing.assert_array_equal(read_exr(tmp_path / "a.exr"), img)


def test_layout_follows_the_specification():
    data = encode_exr(np.zeros((2, 3, 3), np.float32))
    assert struct.unpack_from("<ii", data) == (20000630, 2)  # magic number, version 2 single-part scanline
    assert b"channels\0chlist\0" in data and b"B\0" in data and b"compression\0compression\0\x01\0\0\0\0" in data
    header_end = len(data) - 2 * 8 - 2 * (8 + 3 * 3 * 4)  # offset table + 2 scanline blocks
    offsets = struct.unpack_from("<QQ", data, header_end)
    assert offsets == (header_end + 16, header_end + 16 + 8 + 36)
    assert struct.unpack_from("<ii", data, offsets[1]) == (1, 36)  # y, byte count


def test_reference_library_reads_it(tmp_path):
    """Checked against the OpenEXR project's own Python bindings when they are installed
    (not a dependency; openexr 3.5.3 read these files exactly when this was written)."""
    OpenEXR = pytest.importorskip("OpenEXR")
    img = np.random.default_rng(1).random((6, 4, 3)).astype(np.float32)
    (tmp_path / "a.exr").write_bytes(encode_exr(img))
    with OpenEXR.File(str(tmp_path / "a.exr")) as f:
        ch = f.channels()
        rgb = ch["RGB"].pixels if "RGB" in ch else np.dstack([ch[c].pixels for c in "RGB"])
    np.testing.assert_array_equal(rgb, img)


@pytest.mark.parametrize(
    "bad", [np.zeros((2, 2, 3), np.uint8), np.zeros((2, 2, 4), np.float32), np.zeros((0, 2)), np.full((2, 2), np.nan)]
)
def test_refuses_what_it_cannot_store(bad):
    with pytest.raises(InputError, match="EXR image"):
        encode_exr(bad)


def test_reader_refuses_other_files(tmp_path):
    (tmp_path / "x.exr").write_bytes(b"\x89PNG not an exr")
    with pytest.raises(InputError, match="not an OpenEXR file"):
        read_exr(tmp_path / "x.exr")
