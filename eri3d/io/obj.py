"""Wavefront OBJ text in the file's own index spaces: parse it into arrays, edit it line by line.

:func:`parse_obj` reads ``v`` (with optional ``w`` or ``r g b`` colour values), ``vt``,
``vn`` and ``f`` lines, numpy-vectorised over bytes (no Python loop per line), and
``usemtl``, ``mtllib``, ``g`` and ``o`` statements; polygons of any corner count in the
forms ``v``, ``v/vt``, ``v//vn`` and ``v/vt/vn``, with positive (1-based) or negative
(counted back from the face line) indices. Other statements (``s``, ``l``, ``p``, ``vp``,
comments, free-form geometry) are kept in the text but not read. A ``\\`` at the end of a
line joins it with the next, and a ``#`` after the data of a ``v``/``vt``/``vn``/``f``
line starts a comment.

:class:`ObjFile` keeps every index as the file has it (0-based), the polygon of every
corner, the material and group of every polygon, and where each line is in the text, so
:meth:`ObjFile.rewrite` can give back the same text with chosen lines replaced
(:mod:`eri3d.io.meshfiles` writes a deformed mesh so).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from . import _obj_kernels as K

__all__ = ["ObjFile", "parse_obj", "format_floats"]



@dataclass(frozen=True, eq=False)
class ObjFile:
    """An OBJ file as arrays (0-based indices into the file's own ``v``/``vt``/``vn`` lines).

    Attributes
    ----------
    text : bytes                       the file as parsed (continuation lines joined).
    v : (Nv, 3) float64                positions, one row per ``v`` line, file order.
    v_color : (Nv, 3) float64 or None  the ``r g b`` of ``v`` lines with 6 or 7 numbers, as
                                       written (only when every ``v`` line has them).
    v_count : (Nv,) int64              how many numbers each ``v`` line has (3, 4, 6 or 7).
    vt : (Nt, 2) float64               one row per ``vt`` line (``u`` alone: ``v`` = 0).
    vn : (Nn, 3) float64               one row per ``vn`` line.
    corner_v : (C,) int64              the ``v`` index of every polygon corner, in file order.
    corner_vt, corner_vn : (C,) int64 or None   likewise (None: no corner has one; -1: this
                                       corner has none).
    poly_start : (P + 1,) int64        polygon p has corners ``poly_start[p]:poly_start[p+1]``.
    poly_material, poly_group : (P,) int64   index into ``materials`` / ``groups``, -1 for none.
    materials, groups : tuple of str   names in order of first use (``usemtl``; ``g``/``o``).
    mtllibs : tuple of str             the text after each ``mtllib``, as written.
    line_start, line_end : (L,) int64  byte range of every line of ``text`` (end excludes
                                       the newline).
    lines : dict                       line numbers (0-based) of the ``"v"``, ``"vt"``,
                                       ``"vn"``, ``"f"`` (one per polygon) and ``"mtllib"`` lines.
    """

    text: bytes
    v: np.ndarray
    v_color: np.ndarray | None
    v_count: np.ndarray
    vt: np.ndarray
    vn: np.ndarray
    corner_v: np.ndarray
    corner_vt: np.ndarray | None
    corner_vn: np.ndarray | None
    poly_start: np.ndarray
    poly_material: np.ndarray
    poly_group: np.ndarray
    materials: tuple
    groups: tuple
    mtllibs: tuple
    line_start: np.ndarray
    line_end: np.ndarray
    lines: dict

    @property
    def n_polygons(self) -> int:
        return len(self.poly_start) - 1

    def poly_sizes(self) -> np.ndarray:
        """(P,) int64 corner count of every polygon."""
        return np.diff(self.poly_start)

    def fan(self) -> tuple[np.ndarray, np.ndarray]:
        """Fan triangulation, polygon by polygon in file order: ``(corners (T, 3) int64``
        (corner indices ``(0, i, i + 1)`` of each polygon), ``polygon (T,) int64)``."""
        sizes = self.poly_sizes()
        n_tri = sizes - 2
        polygon = np.repeat(np.arange(len(sizes)), n_tri)
        first = np.repeat(self.poly_start[:-1], n_tri)
        before = np.cumsum(n_tri) - n_tri
        i = np.arange(len(polygon)) - np.repeat(before, n_tri) + 1
        return np.stack([first, first + i, first + i + 1], axis=1), polygon

    def line_text(self, i: int) -> str:
        return self.text[self.line_start[i] : self.line_end[i]].decode("utf-8", errors="replace")

    def rewrite(self, replacements: dict[int, bytes], inserts: dict[int, bytes] | None = None) -> bytes:
        """The text with line ``i`` replaced by ``replacements[i]`` (bytes without the
        newline; a line ending in ``\\r`` keeps it) and ``inserts[i]`` (whole lines, with
        newlines) placed before line ``i`` (``i = L`` for the end); every other byte as read."""
        inserts = inserts or {}
        keys = sorted(set(replacements) | set(inserts))
        text, n_lines = self.text, len(self.line_start)
        inside = [k for k in keys if k < n_lines]
        starts = dict(zip(inside, self.line_start[inside].tolist()))
        ends = dict(zip(inside, self.line_end[inside].tolist()))
        out, pos = [], 0
        for i in keys:
            if i < n_lines:
                start, end = starts[i], ends[i]
            else:
                start = end = len(text)
                if start and text[-1:] != b"\n" and i in inserts:
                    out.append(text[pos:start] + b"\n")
                    pos = start
            if start > pos:
                out.append(text[pos:start])
            if i in inserts:
                out.append(inserts[i])
            if i in replacements:
                out.append(replacements[i])
                if end > start and text[end - 1] == 13:  # keep a \\r\\n line ending
                    out.append(b"\r")
                pos = end
            else:
                pos = start
        out.append(text[pos:])
        return b"".join(out)


def format_floats(rows, prefix: str = "") -> list[bytes]:
    """Each row of a float array as ``prefix`` and space-separated shortest round-trip
    decimals (``repr``), so reading the text back gives the same float64."""
    arr = np.asarray(rows, dtype=np.float64)
    if arr.size == 0:
        return []
    line = prefix + " ".join(["%r"] * arr.shape[1]) + "\n"
    return (line * len(arr) % tuple(arr.ravel().tolist())).encode().split(b"\n")[:-1]


# --- parsing ------------------------------------------------------------------------------

_NAMES = {K.KIND_V: "v", K.KIND_VT: "vt", K.KIND_VN: "vn", K.KIND_F: "f"}
_FORM_TEXT = "v, v/vt, v//vn or v/vt/vn"


def parse_obj(data: bytes, name: str) -> ObjFile:
    """Parse OBJ bytes (see the module docstring); errors are InputErrors starting with
    ``name`` and giving the line number."""
    if b"\x00" in data:
        raise InputError(f"{name}: binary data; an OBJ file is text (v/vt/vn/f lines)")
    if b"\\\n" in data or b"\\\r\n" in data:
        data = data.replace(b"\\\r\n", b"  ").replace(b"\\\n", b" ")
    buf = np.frombuffer(data, dtype=np.uint8)
    n_lines = int(np.count_nonzero(buf == 10)) + 1
    line_start, line_end, kind, count = K.scan_lines(buf, n_lines)
    lines = {_NAMES[k]: np.flatnonzero(kind == k) for k in _NAMES}
    v_rows, v_counts = _numbers(name, data, buf, line_start, line_end, count, lines["v"], "v", (3, 4, 6, 7))
    vt_rows, vt_counts = _numbers(name, data, buf, line_start, line_end, count, lines["vt"], "vt", (1, 2, 3))
    vn_rows, _ = _numbers(name, data, buf, line_start, line_end, count, lines["vn"], "vn", (3,))
    v = np.ascontiguousarray(v_rows[:, :3])
    v_color = np.ascontiguousarray(v_rows[:, 3:6]) if len(v_rows) and v_counts.min() >= 6 else None
    vt = np.zeros((len(vt_rows), 2))
    vt[:, 0] = vt_rows[:, 0]
    if vt_rows.shape[1] > 1:
        vt[:, 1] = np.where(vt_counts >= 2, vt_rows[:, 1], 0.0)  # "vt u": v = 0
    faces = _faces(name, data, buf, line_start, line_end, count, lines, len(v), len(vt), len(vn_rows))
    statements = _statements(data, buf, kind, line_start, line_end)
    materials, poly_material = _assign(lines["f"], *statements["usemtl"])
    groups, poly_group = _assign(lines["f"], *statements["group"])
    lines["mtllib"] = np.asarray(statements["mtllib"][0], dtype=np.int64)
    return ObjFile(
        data,
        v,
        v_color,
        v_counts,
        vt,
        np.ascontiguousarray(vn_rows),
        *faces,
        poly_material,
        poly_group,
        materials,
        groups,
        tuple(statements["mtllib"][1]),
        line_start,
        line_end,
        lines,
    )


def _line(data: bytes, line_start, line_end, i: int) -> str:
    return data[int(line_start[i]) : int(line_end[i])].decode("utf-8", errors="replace").strip()[:80]


def _numbers(name, data, buf, line_start, line_end, count, rows, what, allowed) -> tuple[np.ndarray, np.ndarray]:
    """((lines, max count) float64 table of the numbers on the ``rows`` lines, NaN padded;
    (lines,) count of each); each line's count must be in ``allowed``."""
    if len(rows) == 0:
        return np.zeros((0, max(allowed))), np.zeros(0, np.int64)
    counts = count[rows]
    bad = ~np.isin(counts, allowed)
    if bad.any():
        i = int(rows[np.flatnonzero(bad)[0]])
        want = " or ".join(map(str, allowed)) if len(allowed) < 4 else f"{allowed[0]} to {allowed[-1]}"
        raise InputError(
            f"{name}: line {i + 1} is a {what} line with {count[i]} numbers "
            f"({_line(data, line_start, line_end, i)!r}); expected {want}"
        )
    width = int(counts.max())
    table, slow = K.parse_numbers(buf, line_start, line_end, len(what), rows, width)
    for r, c in zip(*np.nonzero(slow)):
        i = int(rows[r])
        text = data[int(line_start[i]) : int(line_end[i])].split(b"#", 1)[0]
        token = text.split()[1 + int(c)]
        try:
            table[r, c] = float(token)
        except ValueError:
            raise InputError(
                f"{name}: line {i + 1}: {token.decode('utf-8', 'replace')[:40]!r} is not a number "
                f"({_line(data, line_start, line_end, i)!r}); cannot read as OBJ (ValueError)"
            ) from None
    return table, counts


def _faces(name, data, buf, line_start, line_end, count, lines, nv, nvt, nvn):
    """(corner_v, corner_vt, corner_vn, poly_start) from the f lines (0-based, checked)."""
    f_lines = lines["f"]
    if len(f_lines) == 0:
        return np.zeros(0, np.int64), None, None, np.zeros(1, np.int64)
    per_line = count[f_lines]
    short = per_line < 3
    if short.any():
        i = int(f_lines[np.flatnonzero(short)[0]])
        raise InputError(
            f"{name}: line {i + 1} is a face with fewer than 3 corners ({_line(data, line_start, line_end, i)!r})"
        )
    poly_start = np.r_[0, np.cumsum(per_line)].astype(np.int64)
    cv, cvt, cvn, form = K.parse_faces(buf, line_start, line_end, f_lines, poly_start[:-1], int(poly_start[-1]))
    corner_line = np.repeat(f_lines, per_line)
    if (form < 0).any():
        c = int(np.flatnonzero(form < 0)[0])
        i = int(corner_line[c])
        text = _line(data, line_start, line_end, i)
        if form[c] == K.FORM_BAD_CHAR:
            raise InputError(
                f"{name}: line {i + 1}: a face corner is not made of integers ({text!r}); "
                "cannot read as OBJ (ValueError)"
            )
        raise InputError(
            f"{name}: line {i + 1} has a face corner that is not {_FORM_TEXT} ({text!r}); "
            "cannot read as OBJ (ValueError)"
        )
    has_vt = (form == 1) | (form == 2)
    has_vn = form >= 2
    out = []
    for kind, idx, n_all, present in (
        ("v", cv, nv, None),
        ("vt", cvt if has_vt.any() else None, nvt, has_vt),
        ("vn", cvn if has_vn.any() else None, nvn, has_vn),
    ):
        if idx is None:
            out.append(None)
            continue
        resolved = idx - 1
        neg = idx < 0
        if neg.any():  # negative indices count back from the face's line
            resolved[neg] = np.searchsorted(lines[kind], corner_line[neg]) + idx[neg]
        ok = (idx != 0) & (resolved >= 0) & (resolved < n_all)
        if present is not None:
            ok |= ~present
            resolved[~present] = -1
        if not ok.all():
            c = int(np.flatnonzero(~ok)[0])
            raise InputError(
                f"{name}: a face uses {kind} index {int(idx[c])} but the file has {n_all} {kind} lines "
                f"(OBJ indices are 1..{n_all}, or -1..-{n_all} counted back from the face; "
                f"line {int(corner_line[c]) + 1})"
            )
        out.append(resolved)
    return out[0], out[1], out[2], poly_start


def _statements(data, buf, kind, line_start, line_end) -> dict:
    """Line numbers and names of usemtl, g/o and mtllib statements."""
    found = {"usemtl": ([], []), "group": ([], []), "mtllib": ([], [])}
    other = np.flatnonzero(kind == K.KIND_OTHER)
    if len(other) == 0:
        return found
    first = buf[np.minimum(line_start[other], len(buf) - 1)] if len(buf) else np.zeros(0, np.uint8)
    maybe = other[np.isin(first, np.frombuffer(b"umgo \t", np.uint8))]
    for i in maybe.tolist():
        text = data[int(line_start[i]) : int(line_end[i])].decode("utf-8", errors="replace").strip()
        parts = text.split(None, 1)
        if not parts:
            continue
        word, rest = (parts[0], parts[1].strip()) if len(parts) == 2 else (parts[0], "")
        if word != "mtllib":
            rest = rest.split("#", 1)[0].strip()
        if word == "usemtl":
            found["usemtl"][0].append(i)
            found["usemtl"][1].append(rest)
        elif word in ("g", "o"):
            found["group"][0].append(i)
            found["group"][1].append(rest or "default")
        elif word == "mtllib" and rest:
            found["mtllib"][0].append(i)
            found["mtllib"][1].append(rest)
    return found


def _assign(poly_lines: np.ndarray, stmt_lines: list, names: list) -> tuple[tuple, np.ndarray]:
    """(names some polygon uses, in order of first use; (P,) index of the name in force at
    each polygon, -1 for none)."""
    if not stmt_lines:
        return (), np.full(len(poly_lines), -1, np.int64)
    which = np.searchsorted(np.asarray(stmt_lines), poly_lines) - 1
    unique: dict[str, int] = {}
    code = np.array([unique.setdefault(nm, len(unique)) for nm in names], np.int64)
    idx = np.where(which >= 0, code[np.maximum(which, 0)], -1)
    used = idx[idx >= 0]
    order = {int(c): j for j, c in enumerate(used[np.sort(np.unique(used, return_index=True)[1])])}
    remap = np.full(len(unique), -1, np.int64)
    for c, j in order.items():
        remap[c] = j
    by_code = {c: nm for nm, c in unique.items()}
    return tuple(by_code[c] for c in order), np.where(idx >= 0, remap[np.maximum(idx, 0)], -1)
