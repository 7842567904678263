"""Compiled kernel of :mod:`eri3d.io.meshfiles` (numba, cached on disk): the records of a
binary PLY element with list properties of varying length (faces mixing triangles and
quads), which trimesh's binary reader cannot read."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def scan_records(buf, start, n, is_list, count_size, item_size, big_endian):  # pragma: no cover - compiled
    """(offset (n, P) int64 of every property of every record, count (n, P) int64 items of
    each list property (1 for a scalar), end offset, ok). A scalar property ``p`` takes
    ``item_size[p]`` bytes; a list one a count of ``count_size[p]`` bytes (unsigned), then
    that many items of ``item_size[p]`` bytes. ``ok`` is False when the data ends early."""
    n_props = len(is_list)
    offset = np.zeros((n, n_props), np.int64)
    count = np.ones((n, n_props), np.int64)
    pos = start
    size = len(buf)
    for r in range(n):
        for p in range(n_props):
            if is_list[p]:
                c = count_size[p]
                if pos + c > size:
                    return offset, count, pos, False
                value = 0
                for k in range(c):
                    byte = buf[pos + (k if big_endian else c - 1 - k)]
                    value = value * 256 + byte
                pos += c
                offset[r, p] = pos
                count[r, p] = value
                pos += value * item_size[p]
            else:
                offset[r, p] = pos
                pos += item_size[p]
            if pos > size:
                return offset, count, pos, False
    return offset, count, pos, True
