"""Unique rows of a 2-D array: :func:`numpy.unique` with ``axis=0``, several times faster.

``np.unique(a, axis=0)`` sorts the rows as one structured dtype, which on a few hundred
thousand vertex positions or edges takes a large share of a user-mesh run
(scripts/bench_usermesh_speed.py). :func:`unique_rows` gives the same result -- rows in
lexicographic order, equal rows merged by ``==`` on each column, first occurrences for
``return_index`` -- through one stable ``np.lexsort`` of the columns.
"""

from __future__ import annotations

import numpy as np

__all__ = ["unique_rows"]


def unique_rows(a, *, return_index: bool = False, return_inverse: bool = False, return_counts: bool = False):
    """As ``np.unique(a, axis=0, return_index=..., return_inverse=..., return_counts=...)``
    for a 2-D array ``a`` (N, C) of numbers: the unique rows (U, C) in lexicographic
    order, then as asked the first index of each (U,) int64, the inverse (N,) int64 (flat)
    and the counts (U,) int64, in numpy's order. NaN rows are not merged."""
    a = np.asarray(a)
    if a.ndim != 2:
        raise ValueError(f"unique_rows: expected a 2-D array, got shape {a.shape}")
    n = len(a)
    if n == 0:
        empty = np.zeros(0, np.int64)
        out = (a.copy(),) + ((empty,) if return_index else ()) + ((empty,) if return_inverse else ())
        return _one(out + ((empty,) if return_counts else ()))
    order = np.lexsort(a.T[::-1]) if a.shape[1] else np.zeros(n, np.int64)
    s = a[order]
    start = np.ones(n, bool)
    if n > 1:
        start[1:] = (s[1:] != s[:-1]).any(axis=1)
    first = np.flatnonzero(start)
    out = (s[first],)
    if return_index:
        out += (order[first].astype(np.int64),)
    if return_inverse:
        inverse = np.empty(n, np.int64)
        inverse[order] = np.cumsum(start) - 1
        out += (inverse,)
    if return_counts:
        out += (np.diff(np.r_[first, n]).astype(np.int64),)
    return _one(out)


def _one(out: tuple):
    return out[0] if len(out) == 1 else out
