"""Geometry: the textured triangle mesh type, cameras, and Loop subdivision as matrices."""

from .camera import Camera, look_at
from .mesh import TexturedMesh
from .subdivision import SubdividedTopology, loop_subdivide, vertex_normals

__all__ = ["Camera", "look_at", "TexturedMesh", "SubdividedTopology", "loop_subdivide", "vertex_normals"]
