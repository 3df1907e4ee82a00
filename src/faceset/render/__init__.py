"""Numba z-buffer rendering: rasterizer, Phong / SH shading, textures, compositing."""

from .composite import downsample, over
from .raster import Raster, rasterize
from .renderer import MeshRenderer, Rendering
from .shading import light_vector, sh_basis, shading_terms
from .texture import sample_texture

__all__ = [
    "MeshRenderer",
    "Raster",
    "Rendering",
    "downsample",
    "light_vector",
    "over",
    "rasterize",
    "sample_texture",
    "sh_basis",
    "shading_terms",
]
