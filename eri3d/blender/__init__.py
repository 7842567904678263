"""eri3d's wrinkle maps in Blender (issue 19), built and rendered with Blender's own Python
module ``bpy`` (the optional ``eri3d[blender]`` extra: ``bpy==5.0.1``, Python 3.11).

* :mod:`eri3d.blender.convert` -- no ``bpy``: eri3d's frame, camera, lights and ambient term
  in Blender's conventions (Z up, Cycles light strengths), and the head's Blender mesh
  (welded vertices, per-corner UVs, 52 shape-key offsets).
* :mod:`eri3d.blender.build` -- :func:`~eri3d.blender.build.write_wrinkle_blend`: a ``.blend``
  holding the head with its 52 shape keys, the albedo and the wrinkle maps as packed images,
  and a material whose node tree computes ``albedo * exp(sum_i w_i log R_i)`` with every
  ``w_i`` driven by its shape key.
* :mod:`eri3d.blender.cycles` -- :func:`~eri3d.blender.cycles.render_blend`: that ``.blend``
  rendered in Cycles (diffuse BSDF, direct light only) under an eri3d
  :class:`~eri3d.render.scene.Scene`, the second independent renderer ``eri3d validate``
  compares against.

``bpy`` is imported on first use (:func:`eri3d.blender.bpy_module`); importing this package
does not import it. ``bpy`` owns one Blender session per process: the functions here start
from Blender's factory settings and are for a Python process of their own (the command
line, the tests), never for a running Blender whose scene they would replace.
"""

from ._bpy import INSTALL_HINT, BlenderUnavailableError, blender_available, bpy_module, quiet

__all__ = ["INSTALL_HINT", "BlenderUnavailableError", "blender_available", "bpy_module", "quiet"]
