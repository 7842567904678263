"""eri3d: expression ratio images (Liu, Shan, Zhang, SIGGRAPH 2001) in 2D and in UV space.

Conventions used throughout the package (see README, "Conventions"):

* Images in memory are ``numpy.float32`` arrays of shape ``(H, W)`` or ``(H, W, 3)`` in
  **linear** light. sRGB appears only at file boundaries (:mod:`eri3d.imagefile`).
* Points are ``(x, y)`` pixel coordinates with pixel centres at integers (the
  scikit-image convention): the top-left pixel's centre is ``(0, 0)``.
* Ratio images are float32 with a boolean validity mask; invalid pixels hold 1.0
  ("no change").
* UVs: ``u`` to the right, ``v`` up (OBJ/OpenGL convention); texel centre
  ``(row, col) = ((1 - v) * H - 0.5, u * W - 0.5)``.
* Every random thing takes an explicit seed.
"""

__version__ = "0.1.0"
