"""Files at the package edge: images (linear float in memory, sRGB in files), feature-point
files, mesh files (OBJ/glTF/PLY), the face assets, and the one atomic writer of results;
and feature points detected on photos (:mod:`eri3d.io.detect`, the optional
``eri3d[landmarks]`` extra, imported only when called)."""

from .assets import assets_dir
from .detect import detect_landmarks
from .images import read_image, write_png, write_text
from .meshfiles import MeshData, read_mesh, write_glb, write_mesh, write_obj, write_ply
from .pointfiles import load_points, save_points

__all__ = [
    "assets_dir",
    "read_image",
    "write_png",
    "write_text",
    "load_points",
    "save_points",
    "detect_landmarks",
    "MeshData",
    "read_mesh",
    "write_mesh",
    "write_obj",
    "write_glb",
    "write_ply",
]
