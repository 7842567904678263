"""Compiled kernels of :mod:`eri3d.io.obj` (numba, cached on disk): the OBJ text scanned
line by line and its numbers parsed, without a Python loop per line.

Numbers are parsed exactly: a decimal whose digits fit in 2^53 and whose power of ten is
within 10^±22 is converted by one correctly rounded multiplication or division (Clinger's
fast path); every other token (more digits, larger exponents, ``nan``, ``inf``, garbage)
is flagged and left to Python's ``float`` by the caller, so the result always equals
``float(token)``.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

KIND_OTHER, KIND_V, KIND_VT, KIND_VN, KIND_F = 0, 1, 2, 3, 4
FORM_BAD_SYNTAX, FORM_BAD_CHAR = -1, -2
_POW10 = np.array([10.0**k for k in range(23)])
_MAX_MANTISSA = 2**53
_INT_CAP = 10**17  # face indices beyond this are out of range anyway


@njit(cache=True, nogil=True)
def _blank(c):  # pragma: no cover - compiled
    return c == 32 or c == 9 or c == 13


@njit(cache=True, nogil=True)
def scan_lines(buf, n_lines):  # pragma: no cover - compiled
    """Per line: start, end (the newline's offset, or the text's end), kind (KIND_*) and,
    for v/vt/vn/f lines, the number of tokens after the keyword (up to a ``#``)."""
    n = len(buf)
    start = np.empty(n_lines, np.int64)
    end = np.empty(n_lines, np.int64)
    kind = np.zeros(n_lines, np.int8)
    count = np.zeros(n_lines, np.int64)
    i = 0
    line = 0
    while i < n and line < n_lines:
        start[line] = i
        j = i
        while j < n and _blank(buf[j]):
            j += 1
        k = KIND_OTHER
        skip = 0
        if j < n:
            c0 = buf[j]
            c1 = buf[j + 1] if j + 1 < n else 10
            c2 = buf[j + 2] if j + 2 < n else 10
            t1 = _blank(c1) or c1 == 10 or c1 == 35
            t2 = _blank(c2) or c2 == 10 or c2 == 35
            if c0 == 118:  # v
                if t1:
                    k, skip = KIND_V, 1
                elif c1 == 116 and t2:
                    k, skip = KIND_VT, 2
                elif c1 == 110 and t2:
                    k, skip = KIND_VN, 2
            elif c0 == 102 and t1:  # f
                k, skip = KIND_F, 1
        kind[line] = k
        j += skip
        tokens = 0
        in_token = False
        while j < n and buf[j] != 10:
            c = buf[j]
            if k != KIND_OTHER:
                if c == 35:  # a comment ends the data
                    while j < n and buf[j] != 10:
                        j += 1
                    break
                if _blank(c):
                    in_token = False
                elif not in_token:
                    in_token = True
                    tokens += 1
            j += 1
        count[line] = tokens
        end[line] = j
        i = j + 1
        line += 1
    return start[:line], end[:line], kind[:line], count[:line]


@njit(cache=True, nogil=True)
def _parse_float(buf, s, e):  # pragma: no cover - compiled
    """(value, ok): the decimal in buf[s:e] by the fast path, ok False when it does not apply."""
    i = s
    neg = False
    if i < e and (buf[i] == 45 or buf[i] == 43):
        neg = buf[i] == 45
        i += 1
    mant = 0
    exp10 = 0
    digits = False
    exact = True
    while i < e and 48 <= buf[i] <= 57:
        d = buf[i] - 48
        if mant < 10**17:
            mant = mant * 10 + d
        else:
            exp10 += 1
            if d != 0:
                exact = False
        digits = True
        i += 1
    if i < e and buf[i] == 46:
        i += 1
        while i < e and 48 <= buf[i] <= 57:
            d = buf[i] - 48
            if mant < 10**17:
                mant = mant * 10 + d
                exp10 -= 1
            elif d != 0:
                exact = False
            digits = True
            i += 1
    if not digits:
        return 0.0, False
    if i < e and (buf[i] == 101 or buf[i] == 69):
        i += 1
        eneg = False
        if i < e and (buf[i] == 45 or buf[i] == 43):
            eneg = buf[i] == 45
            i += 1
        if i >= e or not (48 <= buf[i] <= 57):
            return 0.0, False
        ex = 0
        while i < e and 48 <= buf[i] <= 57:
            if ex < 100000:
                ex = ex * 10 + (buf[i] - 48)
            i += 1
        exp10 += -ex if eneg else ex
    if i != e or not exact:
        return 0.0, False
    if mant == 0:
        return -0.0 if neg else 0.0, True
    if mant > _MAX_MANTISSA or exp10 < -22 or exp10 > 22:
        return 0.0, False
    v = float(mant)
    v = v * _POW10[exp10] if exp10 >= 0 else v / _POW10[-exp10]
    return -v if neg else v, True


@njit(parallel=True, cache=True, nogil=True)
def parse_numbers(buf, start, end, skip, rows, width):  # pragma: no cover - compiled
    """(len(rows), width) float64 numbers of the given lines (NaN padded) and a bool table
    of the tokens the fast path could not read (the caller parses those with ``float``)."""
    out = np.full((len(rows), width), np.nan)
    slow = np.zeros((len(rows), width), np.bool_)
    for r in prange(len(rows)):
        line = rows[r]
        j = start[line]
        e = end[line]
        while j < e and _blank(buf[j]):
            j += 1
        j += skip
        col = 0
        while j < e and col < width:
            while j < e and _blank(buf[j]):
                j += 1
            if j >= e or buf[j] == 35:
                break
            s = j
            while j < e and not _blank(buf[j]) and buf[j] != 35:
                j += 1
            v, ok = _parse_float(buf, s, j)
            if ok:
                out[r, col] = v
            else:
                slow[r, col] = True
            col += 1
    return out, slow


@njit(cache=True, nogil=True)
def _parse_int(buf, s, e):  # pragma: no cover - compiled
    """(value, ok) of the optionally signed decimal integer buf[s:e] (capped in magnitude)."""
    i = s
    neg = False
    if i < e and (buf[i] == 45 or buf[i] == 43):
        neg = buf[i] == 45
        i += 1
    if i >= e:
        return 0, False
    v = 0
    while i < e:
        c = buf[i]
        if not (48 <= c <= 57):
            return 0, False
        if v < _INT_CAP:
            v = v * 10 + (c - 48)
        i += 1
    return (-v if neg else v), True


@njit(parallel=True, cache=True, nogil=True)
def parse_faces(buf, start, end, rows, offset, n_corners):  # pragma: no cover - compiled
    """Corners of the given f lines: v, vt, vn indices as written (0 where absent) and the
    form of each corner (0 ``v``, 1 ``v/vt``, 2 ``v/vt/vn``, 3 ``v//vn``; FORM_BAD_SYNTAX
    for another slash pattern, FORM_BAD_CHAR for a field that is not an integer)."""
    cv = np.zeros(n_corners, np.int64)
    cvt = np.zeros(n_corners, np.int64)
    cvn = np.zeros(n_corners, np.int64)
    form = np.zeros(n_corners, np.int8)
    for r in prange(len(rows)):
        line = rows[r]
        j = start[line]
        e = end[line]
        while j < e and _blank(buf[j]):
            j += 1
        j += 1  # the keyword
        c = offset[r]
        while j < e:
            while j < e and _blank(buf[j]):
                j += 1
            if j >= e or buf[j] == 35:
                break
            s = j
            while j < e and not _blank(buf[j]) and buf[j] != 35:
                j += 1
            # fields between slashes
            fs = s
            field = 0
            v0 = v1 = v2 = 0
            h0 = h1 = h2 = False
            bad = False
            for p in range(s, j + 1):
                if p == j or buf[p] == 47:
                    if field < 3 and p > fs:
                        v, ok = _parse_int(buf, fs, p)
                        if not ok:
                            bad = True
                        if field == 0:
                            v0, h0 = v, True
                        elif field == 1:
                            v1, h1 = v, True
                        else:
                            v2, h2 = v, True
                    field += 1
                    fs = p + 1
            f = FORM_BAD_SYNTAX
            if bad:
                f = FORM_BAD_CHAR
            elif field == 1 and h0:
                f = 0
            elif field == 2 and h0 and h1:
                f = 1
            elif field == 3 and h0 and h1 and h2:
                f = 2
            elif field == 3 and h0 and not h1 and h2:
                f = 3
            if c < n_corners:
                cv[c] = v0
                cvt[c] = v1
                cvn[c] = v2
                form[c] = f
            c += 1
    return cv, cvt, cvn, form
