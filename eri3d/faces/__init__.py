"""The built-in faces: MakeHuman heads (CC0) with identities, ARKit expressions, expression
wrinkles, procedural skin albedo, 68 landmarks and expression regions."""

from .albedo import SKIN_TONES_SRGB, skin_albedo
from .landmarks import LANDMARK_NAMES, project_landmarks, support_points
from .model import FaceModel, load_face_model
from .presets import EXPRESSIONS, IDENTITIES, compose_expressions
from .regions import expression_region_mask, pixel_region, region_vertices
from .wrinkles import WRINKLES, wrinkle_displacement, wrinkle_region

__all__ = [
    "FaceModel",
    "load_face_model",
    "EXPRESSIONS",
    "IDENTITIES",
    "compose_expressions",
    "SKIN_TONES_SRGB",
    "skin_albedo",
    "LANDMARK_NAMES",
    "project_landmarks",
    "support_points",
    "expression_region_mask",
    "pixel_region",
    "region_vertices",
    "WRINKLES",
    "wrinkle_displacement",
    "wrinkle_region",
]
