"""Blendshape rigs as users keep them: a folder of ARKit-named meshes with a neutral, or a
glTF/GLB with named morph targets.

:func:`read_rig` returns a :class:`Rig`: the neutral (:class:`~eri3d.io.meshfiles.MeshData`,
the file's own index space) and one per-vertex displacement per blendshape, keyed by its
ARKit name (:func:`arkit_name`), in the neutral's loaded-vertex order.

* **Folder** (ICT FaceKit's layout, ``write_obj.py rig``): ``neutral.<ext>`` and one file
  per shape, all OBJ/GLB/PLY of one topology (the same file vertices and faces); a shape's
  displacement is its file positions minus the neutral's. Files whose stem is neither the
  neutral nor a blendshape name are refused by name, as are shapes of another topology.
* **GLB/glTF**: the mesh's morph targets (``POSITION`` deltas, dense or sparse accessors,
  glTF 2.0 section 3.7.2.2), named by ``mesh.extras.targetNames`` (the convention three.js,
  Blender and eri3d's own wrinkle GLB use), moved by the node's transform like the base.
  One mesh (of any number of primitives, concatenated in file order as
  :func:`~eri3d.io.meshfiles.read_mesh` does).

Names: ARKit's 52 (``mouthSmileLeft``) or the ``_L``/``_R`` spelling (``mouthSmile_L``,
ICT's); a sided name whose ARKit form is unsided (``browInnerUp_L``, ``cheekPuff_R``) is
that blendshape's half, and a weight for the whole applies to both halves.
"""

from __future__ import annotations

import json
import re
import struct
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError
from .meshfiles import MESH_FORMATS, MeshData, read_mesh

__all__ = ["ARKIT_NAMES", "Rig", "arkit_name", "read_rig", "parse_weights", "same_topology"]

ARKIT_NAMES = (
    "browDownLeft", "browDownRight", "browInnerUp", "browOuterUpLeft", "browOuterUpRight", "cheekPuff",
    "cheekSquintLeft", "cheekSquintRight", "eyeBlinkLeft", "eyeBlinkRight", "eyeLookDownLeft", "eyeLookDownRight",
    "eyeLookInLeft", "eyeLookInRight", "eyeLookOutLeft", "eyeLookOutRight", "eyeLookUpLeft", "eyeLookUpRight",
    "eyeSquintLeft", "eyeSquintRight", "eyeWideLeft", "eyeWideRight", "jawForward", "jawLeft", "jawOpen", "jawRight",
    "mouthClose", "mouthDimpleLeft", "mouthDimpleRight", "mouthFrownLeft", "mouthFrownRight", "mouthFunnel",
    "mouthLeft", "mouthLowerDownLeft", "mouthLowerDownRight", "mouthPressLeft", "mouthPressRight", "mouthPucker",
    "mouthRight", "mouthRollLower", "mouthRollUpper", "mouthShrugLower", "mouthShrugUpper", "mouthSmileLeft",
    "mouthSmileRight", "mouthStretchLeft", "mouthStretchRight", "mouthUpperUpLeft", "mouthUpperUpRight",
    "noseSneerLeft", "noseSneerRight", "tongueOut",
)  # fmt: skip
"""ARKit's blendshape names (Apple's ARFaceAnchor.BlendShapeLocation), with tongueOut."""

NEUTRAL_NAMES = ("neutral", "Neutral", "NEUTRAL", "base", "Basis")


def arkit_name(name: str) -> tuple[str, str] | None:
    """``(ARKit name, side)`` of a shape name: ``("mouthSmileLeft", "")`` for
    ``mouthSmileLeft`` or ``mouthSmile_L``; ``("browInnerUp", "L")`` for ``browInnerUp_L``
    (half of an unsided blendshape); None for a name that is no ARKit blendshape."""
    if name in ARKIT_NAMES:
        return name, ""
    m = re.fullmatch(r"(.+?)[_.]?(L|R|Left|Right|left|right)", name)
    if not m:
        return None
    base, side = m.group(1), m.group(2)[0].upper()
    sided = base + ("Left" if side == "L" else "Right")
    if sided in ARKIT_NAMES:
        return sided, ""
    if base in ARKIT_NAMES:
        return base, side
    return None


@dataclass(frozen=True, eq=False)
class Rig:
    """A blendshape rig: ``neutral`` (MeshData), ``deltas`` ``{shape name as in the file:
    (V, 3) float64}`` in the neutral's loaded-vertex order and units, ``keys`` ``{shape
    name: (ARKit name, side)}`` and ``source`` (the folder or file)."""

    neutral: MeshData
    deltas: dict[str, np.ndarray]
    keys: dict[str, tuple[str, str]]
    source: Path
    files: dict[str, Path] = field(default_factory=dict)

    def displacement(self, weights: dict[str, float]) -> np.ndarray:
        """(V, 3) the neutral's displacement at ARKit-named ``weights`` (a weight for an
        unsided blendshape drives both halves of a rig that splits it)."""
        out = np.zeros_like(self.neutral.vertices)
        for shape, (name, _side) in self.keys.items():
            w = weights.get(name, 0.0)
            if w:
                out += w * self.deltas[shape]
        return out

    def missing(self, weights: dict[str, float]) -> list[str]:
        """The ARKit names of ``weights`` (non-zero) that no shape of the rig drives."""
        have = {name for name, _ in self.keys.values()}
        return [k for k, w in weights.items() if w and k not in have]


def parse_weights(text, name: str = "--weights") -> dict[str, float]:
    """``"mouthSmileLeft=0.8,browInnerUp=0.5"`` (ARKit or ``_L``/``_R`` names) or a dict, as
    ``{ARKit name: weight}``; weights finite, in [0, 1]."""
    items = (
        text.items() if isinstance(text, dict) else [p.partition("=")[::2] for p in str(text).split(",") if p.strip()]
    )
    out: dict[str, float] = {}
    for key, value in items:
        key = str(key).strip()
        found = arkit_name(key)
        if found is None:
            raise InputError(f"{name}: {key!r} is no ARKit blendshape name (e.g. mouthSmileLeft, browInnerUp)")
        try:
            w = float(value)
        except (TypeError, ValueError):
            raise InputError(f"{name}: {key}={value!r}; expected a number in [0, 1]") from None
        if not (np.isfinite(w) and 0.0 <= w <= 1.0):
            raise InputError(f"{name}: {key}={w}; expected a number in [0, 1]")
        out[found[0]] = w
    if not out:
        raise InputError(f"{name}: no weights given; expected NAME=VALUE,... or a preset name")
    return out


# --- folders ------------------------------------------------------------------------------


def same_topology(a: MeshData, b: MeshData) -> bool:
    """Whether two read meshes have one topology in their files' own index space: as many
    file vertices, the same triangles on them (vertex ``i`` of one is vertex ``i`` of the other)."""
    return (
        a.n_file_vertices == b.n_file_vertices
        and a.faces.shape == b.faces.shape
        and np.array_equal(a.file_vertex[a.faces], b.file_vertex[b.faces])
    )


def _read_folder(folder: Path) -> Rig:
    files = sorted(p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in MESH_FORMATS)
    neutral = [p for p in files if p.stem in NEUTRAL_NAMES]
    if not neutral:
        raise InputError(
            f"{folder}: no neutral mesh (expected {NEUTRAL_NAMES[0]}.obj, .glb or .ply beside the ARKit-named shapes)"
        )
    if len(neutral) > 1:
        raise InputError(f"{folder}: several neutral meshes ({', '.join(p.name for p in neutral)}); keep one")
    base = read_mesh(neutral[0])
    base_file = base.file_positions()
    deltas, keys, paths = {}, {}, {}
    for p in files:
        if p == neutral[0]:
            continue
        key = arkit_name(p.stem)
        if key is None:
            raise InputError(
                f"{p}: {p.stem!r} is neither the neutral nor an ARKit blendshape name (mouthSmileLeft or "
                "mouthSmile_L, browInnerUp, ...); rename or remove it"
            )
        if key in keys.values():
            other = next(s for s, k in keys.items() if k == key)
            raise InputError(f"{p}: names the same blendshape as {paths[other].name}; keep one")
        shape = read_mesh(p)
        if not same_topology(base, shape):
            raise InputError(
                f"{p}: its topology differs from {neutral[0].name} ({shape.n_file_vertices} vertices, "
                f"{len(shape.faces)} triangles against {base.n_file_vertices}, {len(base.faces)}); a rig's shapes "
                "share the neutral's"
            )
        deltas[p.stem] = (shape.file_positions() - base_file)[base.file_vertex]
        keys[p.stem] = key
        paths[p.stem] = p
    if not deltas:
        raise InputError(f"{folder}: only a neutral mesh; expected ARKit-named shapes beside it")
    return Rig(base, deltas, keys, folder, paths)


# --- glTF morph targets ---------------------------------------------------------------------

_COMPONENT = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}
_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}


def _gltf(path: Path) -> tuple[dict, bytes]:
    data = path.read_bytes()
    if path.suffix.lower() == ".glb":
        if data[:4] != b"glTF" or len(data) < 20:
            raise InputError(f"{path}: not a GLB file (no glTF header)")
        length, kind = struct.unpack("<I4s", data[12:20])
        tree = json.loads(data[20 : 20 + length])
        rest = data[20 + length :]
        binary = rest[8 : 8 + struct.unpack("<I", rest[:4])[0]] if len(rest) >= 8 else b""
        return tree, binary
    tree = json.loads(data)
    uri = tree.get("buffers", [{}])[0].get("uri")
    binary = b""
    if uri:
        if uri.startswith("data:"):
            import base64

            binary = base64.b64decode(uri.split(",", 1)[1])
        else:
            ref = (path.parent / uri).resolve()
            if not ref.is_relative_to(path.parent.resolve()) or not ref.is_file():
                raise InputError(f"{path}: buffer {uri!r} is missing or outside the file's folder")
            binary = ref.read_bytes()
    return tree, binary


def _accessor(tree: dict, binary: bytes, index: int, path: Path) -> np.ndarray:
    """An accessor's values as float64 (count, width): dense, or zeros plus its sparse part."""
    try:
        acc = tree["accessors"][index]
        width, dtype = _WIDTH[acc["type"]], _COMPONENT[acc["componentType"]]
        count = int(acc["count"])
        out = np.zeros((count, width))
        if "bufferView" in acc:
            out[:] = _view(tree, binary, acc["bufferView"], acc.get("byteOffset", 0), count, width, dtype)
        sparse = acc.get("sparse")
        if sparse:
            n = int(sparse["count"])
            idx_t = _COMPONENT[sparse["indices"]["componentType"]]
            rows = _view(
                tree, binary, sparse["indices"]["bufferView"], sparse["indices"].get("byteOffset", 0), n, 1, idx_t
            )
            vals = _view(
                tree, binary, sparse["values"]["bufferView"], sparse["values"].get("byteOffset", 0), n, width, dtype
            )
            out[rows.reshape(-1).astype(np.int64)] = vals
        return out
    except (KeyError, IndexError, ValueError, TypeError) as exc:
        raise InputError(f"{path}: accessor {index} cannot be read ({exc.__class__.__name__}: {exc})") from None


def _view(tree, binary, view_index, offset, count, width, dtype) -> np.ndarray:
    view = tree["bufferViews"][view_index]
    start = view.get("byteOffset", 0) + offset
    item = np.dtype(dtype).itemsize * width
    stride = view.get("byteStride", item)
    end = start + stride * (count - 1) + item
    if end > len(binary) or count < 0:
        raise ValueError(f"bufferView {view_index} reaches byte {end}, past the buffer's {len(binary)}")
    raw = np.frombuffer(binary, np.uint8, end - start, start)
    rows = np.lib.stride_tricks.as_strided(raw, (count, item), (stride, 1))
    return rows.copy().view(dtype).reshape(count, width).astype(np.float64)


def _node_matrix(node: dict) -> np.ndarray:
    if "matrix" in node:
        return np.asarray(node["matrix"], np.float64).reshape(4, 4).T
    from scipy.spatial.transform import Rotation

    m = np.eye(4)
    m[:3, :3] = Rotation.from_quat(node.get("rotation", [0, 0, 0, 1])).as_matrix() * np.asarray(
        node.get("scale", [1, 1, 1])
    )
    m[:3, 3] = node.get("translation", [0, 0, 0])
    return m


def _read_gltf_rig(path: Path) -> Rig:
    base = read_mesh(path)
    tree, binary = _gltf(path)
    meshes = tree.get("meshes", [])
    with_targets = [i for i, m in enumerate(meshes) if any(p.get("targets") for p in m.get("primitives", []))]
    if not with_targets:
        raise InputError(f"{path}: no morph targets; a rig GLB holds its blendshapes as the mesh's morph targets")
    if len(meshes) != 1:
        raise InputError(f"{path}: {len(meshes)} meshes; a rig GLB holds one mesh (of any number of primitives)")
    mesh = meshes[0]
    names = (mesh.get("extras") or {}).get("targetNames")
    prims = mesh["primitives"]
    n_targets = len(prims[0].get("targets", []))
    if not names or len(names) != n_targets or any(len(p.get("targets", [])) != n_targets for p in prims):
        raise InputError(
            f"{path}: its {n_targets} morph targets need names (mesh.extras.targetNames, one per target, the same on "
            "every primitive)"
        )
    nodes = [n for n in tree.get("nodes", []) if n.get("mesh") == 0]
    linear = _node_matrix(nodes[0])[:3, :3] if nodes else np.eye(3)
    # the parents' transforms: the node's world matrix is what read_mesh applied to the base
    parents = {c: i for i, n in enumerate(tree.get("nodes", [])) for c in n.get("children", [])}
    k = tree["nodes"].index(nodes[0]) if nodes else None
    while k is not None and k in parents:
        k = parents[k]
        linear = _node_matrix(tree["nodes"][k])[:3, :3] @ linear
    deltas, keys = {}, {}
    for t, name in enumerate(names):
        key = arkit_name(str(name))
        if key is None:
            raise InputError(f"{path}: morph target {name!r} is no ARKit blendshape name (mouthSmileLeft, ...)")
        parts = [
            _accessor(tree, binary, p["targets"][t]["POSITION"], path) for p in prims if "POSITION" in p["targets"][t]
        ]
        d = np.concatenate(parts) @ linear.T
        if d.shape != base.vertices.shape:
            raise InputError(f"{path}: morph target {name!r} has {len(d)} deltas for {len(base.vertices)} vertices")
        deltas[str(name)] = d
        keys[str(name)] = key
    return Rig(base, deltas, keys, path, {n: path for n in deltas})


def read_rig(path) -> Rig:
    """Read a rig: a folder (neutral + ARKit-named shapes) or a glTF/GLB with morph targets
    (see the module docstring). Raises :class:`~eri3d.errors.InputError` naming the file."""
    path = Path(path)
    if path.is_dir():
        return _read_folder(path)
    if path.suffix.lower() in (".glb", ".gltf"):
        if not path.is_file():
            raise InputError(f"{path}: rig file not found")
        return _read_gltf_rig(path)
    raise InputError(
        f"{path}: expected a folder of ARKit-named meshes with a neutral, or a .glb/.gltf with morph targets"
    )
