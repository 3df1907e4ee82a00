"""Rendering: the renderer interface and its backends (``make_renderer``), the rasterizer,
Phong / SH shading, textures, compositing."""

from .backend import Renderer, Rendering, backends, make_renderer
from .composite import downsample, over
from .raster import Raster, rasterize
from .shading import light_vector, sh_basis, shading_terms
from .texture import sample_texture

__all__ = [
    "Raster",
    "Renderer",
    "Rendering",
    "backends",
    "downsample",
    "light_vector",
    "make_renderer",
    "over",
    "rasterize",
    "sample_texture",
    "sh_basis",
    "shading_terms",
]
