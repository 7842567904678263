"""The paper's Steps 2-5 on images (Section 3), with the Section 3.2 and Section 4 options:
pure functions on arrays, no file I/O."""

from .mapping import MappingResult, PrecomputedRatio, hull_mask, map_expression, map_with_ratio, precompute_ratio

__all__ = ["MappingResult", "PrecomputedRatio", "map_expression", "map_with_ratio", "precompute_ratio", "hull_mask"]
