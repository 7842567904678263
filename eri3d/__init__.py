"""eri3d: expression ratio images (Liu, Shan, Zhang, SIGGRAPH 2001) in 2D and in UV space.

The main functions and types are importable from here; the sub-packages hold the rest:

* :mod:`eri3d.core` -- the paper's maths on arrays (ratios, colour, filtering, warp, points)
* :mod:`eri3d.image` -- Steps 2-5 on images
* :mod:`eri3d.geometry`, :mod:`eri3d.faces` -- meshes, cameras; the built-in MakeHuman faces
* :mod:`eri3d.render` -- exact Lambert and PBR rendering (the only OpenGL user)
* :mod:`eri3d.io` -- image, point, mesh and rig files; the one atomic writer of results
* :mod:`eri3d.meshes` -- users' meshes: registration to the face model, parts, carrying
  expressions and ERIs onto them, the user's own expression sources
* :mod:`eri3d.validate` -- ground-truth renders and scoring
* :mod:`eri3d.app` -- the command line, the demo and its report

Conventions used throughout the package (see README, "Conventions"):

* Images in memory are ``numpy.float32`` arrays of shape ``(H, W)`` or ``(H, W, 3)`` in
  **linear** light. sRGB appears only at file boundaries (:mod:`eri3d.io.images`).
* Points are ``(x, y)`` pixel coordinates with pixel centres at integers (the
  scikit-image convention): the top-left pixel's centre is ``(0, 0)``.
* Ratio images are float32 with a boolean validity mask; invalid pixels hold 1.0
  ("no change").
* UVs: ``u`` to the right, ``v`` up (OBJ/OpenGL convention); texel centre
  ``(row, col) = ((1 - v) * H - 0.5, u * W - 0.5)``.
* Every random thing takes an explicit seed.
"""

__version__ = "0.2.0"

from .core.filtering import FilterSettings, filter_ratio
from .core.points import FeaturePoints
from .core.ratio import ExpressionRatio, apply_ratio, compose_ratios, expression_ratio, scale_ratio
from .core.warp import PiecewiseAffineWarp, warp_image
from .errors import InputError, RenderingUnavailableError
from .faces import EXPRESSIONS, IDENTITIES, FaceModel, load_face_model, skin_albedo
from .geometry import Camera, TexturedMesh, look_at
from .image import MappingResult, map_expression, map_with_ratio, precompute_ratio
from .io import detect_landmarks, load_points, read_image, save_points, write_png
from .meshes.photos import map_photo_pair
from .meshes.source import map_mesh_expression
from .render import DirectionalLight, PointLight, Renderer, RenderResult, Scene, default_scene, shared_renderer

__all__ = [
    "__version__",
    "expression_ratio",
    "apply_ratio",
    "compose_ratios",
    "scale_ratio",
    "ExpressionRatio",
    "FilterSettings",
    "filter_ratio",
    "FeaturePoints",
    "PiecewiseAffineWarp",
    "warp_image",
    "map_expression",
    "map_with_ratio",
    "precompute_ratio",
    "MappingResult",
    "map_mesh_expression",
    "map_photo_pair",
    "FaceModel",
    "load_face_model",
    "EXPRESSIONS",
    "IDENTITIES",
    "skin_albedo",
    "Camera",
    "look_at",
    "TexturedMesh",
    "Renderer",
    "RenderResult",
    "shared_renderer",
    "DirectionalLight",
    "PointLight",
    "Scene",
    "default_scene",
    "read_image",
    "write_png",
    "load_points",
    "save_points",
    "detect_landmarks",
    "InputError",
    "RenderingUnavailableError",
]
