"""The GLB container (glTF 2.0, binary): a JSON chunk and one BIN chunk, both 4-byte aligned."""

from __future__ import annotations

import json
import struct

__all__ = ["pack_glb"]


def pack_glb(doc: dict, binary: bytes | bytearray) -> bytes:
    """``doc`` (the glTF JSON, with one buffer) and its buffer's bytes as a GLB file's bytes.

    Sets ``doc["buffers"][0]["byteLength"]`` to the padded buffer's length; the JSON chunk
    is padded with spaces and the BIN chunk with zeros, as the format requires."""
    data = bytes(binary) + b"\x00" * (-len(binary) % 4)
    doc["buffers"][0]["byteLength"] = len(data)
    js = json.dumps(doc, separators=(",", ":")).encode()
    js += b" " * (-len(js) % 4)
    total = 12 + 8 + len(js) + 8 + len(data)
    return b"".join(
        [
            struct.pack("<4sII", b"glTF", 2, total),
            struct.pack("<I4s", len(js), b"JSON"),
            js,
            struct.pack("<I4s", len(data), b"BIN\x00"),
            data,
        ]
    )
