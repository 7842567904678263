"""Files at the package edge: images (linear float in memory, sRGB in files), feature-point
files, the face assets, and the one atomic writer of results."""

from .assets import assets_dir
from .images import read_image, write_png, write_text
from .pointfiles import load_points, save_points

__all__ = ["assets_dir", "read_image", "write_png", "write_text", "load_points", "save_points"]
