"""Users' own meshes: UV layouts where there are none (xatlas), registration to the face
model (landmarks, given or found on a render; similarity, non-rigid ICP), and carrying
expressions and ERIs onto them."""

from .autolandmarks import MeshLandmarks, NoFaceFoundError, detect_mesh_landmarks
from .register import (
    FitResidual,
    LandmarkPairs,
    Registration,
    Similarity,
    SurfaceMap,
    landmark_pairs,
    register_to_model,
    similarity_from_points,
    surface_map,
)
from .transfer import TexelMap, UserMappingResult, map_to_user_mesh, resample_ratio, texel_map, transfer_expression
from .unwrap import UserMesh, layout_problem, prepare_user_mesh, uv_overlap, xatlas_atlas

__all__ = [
    "UserMesh",
    "prepare_user_mesh",
    "uv_overlap",
    "layout_problem",
    "xatlas_atlas",
    "Similarity",
    "similarity_from_points",
    "LandmarkPairs",
    "landmark_pairs",
    "SurfaceMap",
    "surface_map",
    "FitResidual",
    "Registration",
    "register_to_model",
    "TexelMap",
    "texel_map",
    "resample_ratio",
    "transfer_expression",
    "UserMappingResult",
    "map_to_user_mesh",
    "MeshLandmarks",
    "NoFaceFoundError",
    "detect_mesh_landmarks",
]
