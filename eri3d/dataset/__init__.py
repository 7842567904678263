"""Synthetic ground-truth sets: ``eri3d dataset``.

Thousands of exact (A, A', B, B') cases with every parameter recorded, for testing
expression transfer, relighting and wrinkle methods: deterministic (same seed and config,
same bytes, whatever the number of workers), resumable after a crash, parallel in local
processes or on a Dask cluster, and scored (the paper's claim, measured).

* :mod:`~eri3d.dataset.config` -- the config keys, their defaults and limits
* :mod:`~eri3d.dataset.sample` -- one sample, from its seed to its arrays
* :mod:`~eri3d.dataset.layout` -- the files, the manifest, crash-safe writes, checks
* :mod:`~eri3d.dataset.run` -- :func:`generate` (local or Dask)
* :mod:`~eri3d.dataset.verify` -- :func:`verify` a finished set
* :mod:`~eri3d.dataset.score` -- :func:`score` a set (PSNR/SSIM per expression, with CIs)
* :mod:`~eri3d.dataset.card` -- the README and contact sheet written into a set
"""

from .config import SPEC, default_config, load_config, resolve_config
from .run import RunReport, generate
from .sample import draw_parameters, render_sample, sample_seed

__all__ = [
    "SPEC",
    "default_config",
    "load_config",
    "resolve_config",
    "generate",
    "RunReport",
    "draw_parameters",
    "render_sample",
    "sample_seed",
]
