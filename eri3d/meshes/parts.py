"""The parts of a user's head: skin, rigid parts (eyes, teeth) and parts that follow the skin.

Heads from rigs and DCC tools are not one surface: ICT FaceKit's has a face, head and neck,
mouth socket, gums and tongue, 32 teeth, two eyeballs, lacrimal and occlusion shells and
eyelashes. Only the skin is registered to the face model and carries the ERI; the other
parts are left out of the fit and its bounds and move with what carries them
(:mod:`eri3d.meshes.transfer`). :func:`find_parts` splits a mesh by these rules, in order:

1. **Pieces.** Connected pieces of the triangles, vertices joined where the file has one
   vertex (``join``: the OBJ ``v`` index of each loaded vertex, so UV seams do not cut)
   and where two vertices of one material share a position (glTF, and exporters that
   split ``v`` lines at seams). Parts that merely touch (lashes on a lid) stay apart.
2. **Names.** A piece whose material (or group) names say what it is takes that role
   (:data:`ROLE_WORDS`, checked in order, case-insensitive): lashes, hair, brows, tear
   and occlusion shells -> ``follow``; eyes, iris, sclera, cornea, teeth, gums, tongue ->
   ``rigid``; skin, face, head, body, neck -> ``skin``.
3. **The skin.** The piece holding most of the landmarks is skin (without landmarks, the
   largest by area), and so is every piece sharing a material with it.
4. **Geometry,** for pieces nothing above decided: a thin shell on the skin (at least
   :data:`SHELL` of its vertices within :data:`TOUCH` of the skin piece's bounding-box
   diagonal from the skin, as tear and occlusion shells are) follows it; any other piece
   is rigid, the safe default: it keeps its shape, and one lying on the skin (an unnamed
   lash card) still moves with the skin under it (:func:`eri3d.meshes.transfer.move_parts`).
   Eyeballs and teeth touch the lids and lips, but most of them is elsewhere.
5. **Overrides.** ``overrides`` ``{material, group or "piece:N": role}`` has the last word.

Roles: ``skin`` is fitted and carries the expression and the ERI; ``rigid`` moves as one
body with what carries it; ``follow`` keeps its place on the skin it sits on.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from ..core.rows import unique_rows
from ..errors import InputError
from ..geometry.closest import SurfaceQuery
from ..geometry.graph import components

__all__ = ["ROLES", "ROLE_WORDS", "TOUCH", "SHELL", "HeadParts", "find_parts", "parse_part_overrides"]

ROLES = ("skin", "rigid", "follow")

ROLE_WORDS = (
    ("follow", r"lash|hair|brow|fur|lacrimal|tear|occlusion|blend|meniscus|caruncle|shell|fluid"),
    ("rigid", r"eye|iris|sclera|cornea|pupil|teeth|tooth|gum|tongue"),
    ("skin", r"skin|face|head|body|neck|ear"),
)
"""(role, regular expression) checked in order against a piece's material and group
names (lower case); the first that matches decides (so "EyeLashes" is a lash, not an eye)."""

TOUCH = 0.005
"""A vertex lies on the skin within this fraction of the skin piece's bounding-box
diagonal from the skin's surface (1.3 mm on a 25 cm head)."""
SHELL = 0.95
"""A piece with at least this fraction of its vertices on the skin is a shell on it."""


@dataclass(frozen=True, eq=False)
class HeadParts:
    """The parts of a mesh (see the module docstring).

    ``piece`` (V,) int64 the piece of each vertex; per piece: ``role`` ("skin", "rigid" or
    "follow"), ``name`` (its material/group names, or "piece N") and ``why`` (the rule
    that decided).
    """

    piece: np.ndarray
    role: tuple[str, ...]
    name: tuple[str, ...]
    why: tuple[str, ...]

    def vertices_with(self, role: str) -> np.ndarray:
        """(V,) bool: the vertices of pieces with ``role``."""
        return np.isin(self.piece, [i for i, r in enumerate(self.role) if r == role])

    @property
    def skin(self) -> np.ndarray:
        return self.vertices_with("skin")

    def carried(self, vertex_of) -> HeadParts:
        """The same parts on another vertex set whose vertex ``i`` copies this one's
        ``vertex_of[i]`` (e.g. a re-unwrapped mesh's :attr:`UserMesh.source_vertex`)."""
        return HeadParts(self.piece[np.asarray(vertex_of, np.int64)], self.role, self.name, self.why)

    def summary(self) -> list[dict]:
        """One record per piece: index, name, role, why, vertex count (for scores.json)."""
        counts = np.bincount(self.piece, minlength=len(self.role))
        return [
            {"piece": i, "name": n, "role": r, "why": w, "vertices": int(c)}
            for i, (n, r, w, c) in enumerate(zip(self.name, self.role, self.why, counts))
        ]


def parse_part_overrides(text: str | None, name: str = "--parts") -> dict[str, str]:
    """``"M_Teeth=rigid,M_EyeLashes=follow"`` -> ``{name: role}``; '' or None -> {}."""
    out: dict[str, str] = {}
    for item in (text or "").split(","):
        if not item.strip():
            continue
        key, sep, role = item.rpartition("=")
        key, role = key.strip(), role.strip().lower()
        if not sep or not key or role not in ROLES:
            raise InputError(
                f"{name}: {item.strip()!r}; expected NAME=ROLE with ROLE one of {', '.join(ROLES)} "
                "(NAME a material, a group, or piece:N), e.g. M_Teeth=rigid,M_EyeLashes=follow"
            )
        out[key] = role
    return out


def _joined_pieces(vertices, faces, join, face_material) -> np.ndarray:
    """(V,) piece label: triangles, vertices of one ``join`` id, and vertices of one material
    at one position (glTF and some OBJ exporters split vertices at UV seams into separate
    ``v`` lines; so do meshes made in memory)."""
    v = np.asarray(vertices)
    f = np.asarray(faces, np.int64)
    n = len(v)
    vertex_material = np.full(n, -1, np.int64)
    if face_material is not None:
        vertex_material[f.reshape(-1)] = np.repeat(np.asarray(face_material, np.int64), 3)
    edges = [f]
    keys = [np.c_[v, vertex_material]] + ([] if join is None else [np.asarray(join, np.int64)[:, None]])
    for key in keys:
        _, first, ids = unique_rows(key, return_index=True, return_inverse=True)
        rep = first[ids.reshape(-1)]
        edges.append(np.c_[np.arange(n), rep, rep])
    return components(np.concatenate(edges), n)


def _matches(names: list[str]) -> tuple[str, str] | None:
    for role, pattern in ROLE_WORDS:
        for nm in names:
            if re.search(pattern, nm.lower()):
                return role, f"its name {nm!r} matches {role} ({pattern})"
    return None


def find_parts(
    vertices,
    faces,
    *,
    join=None,
    face_material=None,
    material_names=(),
    face_group=None,
    group_names=(),
    landmarks=None,
    overrides=None,
) -> HeadParts:
    """Split a mesh into skin, rigid and follow parts (see the module docstring).

    Parameters
    ----------
    vertices : (V, 3) float, faces : (F, 3) int
        The mesh as loaded (any units).
    join : (V,) int, optional
        Vertices with one id are one file vertex (e.g. ``MeshData.file_vertex``).
    face_material, face_group : (F,) int, optional
        Index into ``material_names`` / ``group_names`` per triangle (-1: none).
    landmarks : (K, 3) float, optional
        Landmark points (the mesh's units) to find the skin by.
    overrides : dict, optional
        ``{material, group or "piece:N": role}``; an unknown name is an InputError.
    """
    v = np.asarray(vertices, np.float64)
    f = np.asarray(faces, np.int64)
    piece = _joined_pieces(v, f, join, face_material)
    _, piece = np.unique(piece, return_inverse=True)
    piece = piece.reshape(-1).astype(np.int64)
    n_pieces = int(piece.max()) + 1
    face_piece = piece[f[:, 0]]
    names: list[list[str]] = [[] for _ in range(n_pieces)]
    for labels, table in ((face_material, material_names), (face_group, group_names)):
        if labels is None:
            continue
        labels = np.asarray(labels, np.int64)
        for p in range(n_pieces):
            sel = labels[face_piece == p]
            sel = sel[sel >= 0]
            if len(sel):
                ids, counts = np.unique(sel, return_counts=True)
                names[p] += [str(table[i]) for i in ids[np.argsort(-counts)]]
    tri = v[f]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    piece_area = np.bincount(face_piece, weights=area, minlength=n_pieces)
    if landmarks is not None and len(landmarks):
        from scipy.spatial import cKDTree

        used = np.unique(f)
        near = used[cKDTree(v[used]).query(np.asarray(landmarks, np.float64))[1]]
        votes = np.bincount(piece[near], minlength=n_pieces)
        seed, seed_why = int(np.argmax(votes)), f"holds {int(votes.max())} of the {len(near)} landmarks"
    else:
        seed, seed_why = int(np.argmax(piece_area)), "the largest piece (no landmarks given)"
    role: list[str | None] = [None] * n_pieces
    why: list[str] = [""] * n_pieces
    for p in range(n_pieces):
        found = _matches(names[p])
        if found is not None:
            role[p], why[p] = found
    if role[seed] != "skin":
        why[seed] = seed_why + (f", although {why[seed]}" if role[seed] else "")
        role[seed] = "skin"
    if face_material is not None:
        fm = np.asarray(face_material, np.int64)
        skin_materials = set(np.unique(fm[(face_piece == seed) & (fm >= 0)]).tolist())
        for p in range(n_pieces):
            if role[p] is None and skin_materials & set(np.unique(fm[face_piece == p]).tolist()):
                role[p], why[p] = "skin", "shares a material with the skin"
    undecided = [p for p in range(n_pieces) if role[p] is None]
    if undecided:
        seed_faces = f[face_piece == seed]
        skin_query = SurfaceQuery(v, seed_faces)
        diag = float(np.linalg.norm(np.ptp(v[np.unique(seed_faces)], axis=0)))
        for p in undecided:
            pv = np.unique(f[face_piece == p])
            if len(pv) == 0:
                role[p], why[p] = "rigid", "no triangle uses it"
                continue
            on_skin = float(np.mean(skin_query.closest(v[pv]).distance <= TOUCH * diag))
            if on_skin >= SHELL:
                role[p], why[p] = (
                    "follow",
                    f"a shell on the skin ({100 * on_skin:.0f}% of it within {TOUCH:g} x its size)",
                )
            else:
                role[p], why[p] = "rigid", f"not a shell on the skin ({100 * on_skin:.0f}% of it on it)"
    label = [", ".join(dict.fromkeys(nm)) if nm else f"piece {p}" for p, nm in enumerate(names)]
    for key, r in (overrides or {}).items():
        if r not in ROLES:
            raise InputError(f"parts: role {r!r} for {key!r}; expected one of {', '.join(ROLES)}")
        if key.startswith("piece:"):
            try:
                hit = [int(key[6:])]
            except ValueError:
                hit = []
            hit = [p for p in hit if 0 <= p < n_pieces]
        else:
            hit = [p for p in range(n_pieces) if key in names[p]]
        if not hit:
            known = sorted({nm for nms in names for nm in nms})
            listed = (", ".join(known[:12]) or "(no names)") + (" ..." if len(known) > 12 else "")
            raise InputError(
                f"parts: {key!r} names no material, group or piece of the mesh; known: {listed}, "
                f"or piece:0..{n_pieces - 1}"
            )
        for p in hit:
            role[p], why[p] = r, f"override {key}={r}"
    if "skin" not in role:
        raise InputError("parts: no piece of the mesh is skin (check the --parts overrides)")
    return HeadParts(piece, tuple(role), tuple(label), tuple(why))
