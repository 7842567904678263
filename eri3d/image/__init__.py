"""The paper's Steps 2-5 on images (Section 3), with the Section 3.2 and Section 4 options:
pure functions on arrays, no file I/O."""

from .mapping import (
    MappingResult,
    PrecomputedRatio,
    hull_mask,
    map_expression,
    map_with_ratio,
    motion_transform,
    precompute_ratio,
    similarity_transform,
)

__all__ = [
    "MappingResult",
    "PrecomputedRatio",
    "map_expression",
    "map_with_ratio",
    "precompute_ratio",
    "hull_mask",
    "motion_transform",
    "similarity_transform",
]
