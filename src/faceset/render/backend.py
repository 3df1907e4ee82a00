"""The renderer interface every backend implements, and the factory that picks a backend.

A renderer draws one mesh topology (triangles, optional per-corner UVs) many times: posed,
lit, coloured or textured. What the interface promises, whatever draws the pixels:

- ``render(vertices, scene, colours, texture, supersample, background)``: one image under a
  :class:`~faceset.scene.Scene` (its pose, camera and lighting: ambient, directional lights with
  a Phong lobe or spherical harmonics, eq 3.7; cast shadows when ``lighting.shadows``), the
  albedo from per-vertex colours or a UV texture (a fourth texture channel is the opacity:
  coverage o, colour o * shaded, premultiplied), on a grid ``supersample`` times finer, box
  filtered, optionally composited over a background. The :class:`Rendering` carries the
  image, the coverage and the raster buffers (depth, triangle id, barycentric coordinates)
  that masks, depth maps and per-pixel normals are made from.
- ``render_batch(vertices, scenes, colours, texture, with_depth, edge_antialiasing)``: many
  scenes sharing one camera in one call (the optimizer's populations, a dataset chunk's
  views), the same pixels as one ``render`` each; or, with ``edge_antialiasing`` f > 1, the
  images at 1/f of the camera's grid by edge antialiasing (one sample at each pixel's centre,
  the f x f samples of the camera's grid averaged only where the silhouette crosses the pixel:
  supersampling's edges at a fraction of its shading).
- back-face culling (``cull_back``) and the occlusion order (``occluders``: the triangles after
  the first ``occluders`` are inner parts, drawn only where the outer surface leaves them
  visible; a backend may ignore the hint, the images are the same).

The base class owns what is the same for every backend: the mesh's arrays and their checks,
the albedo's normalisation, supersampling, compositing and the batch's one-camera rule. A
backend implements :meth:`Renderer.draw` (one image at the scene's own resolution) and
:meth:`Renderer.render_batch`. To add one (an OpenGL/EGL or GPU rasteriser): a module in this
package with a :class:`Renderer` subclass, and its name in :data:`BACKENDS`.
"""

from __future__ import annotations

import importlib
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..geometry.normals import vertex_normals
from ..geometry.projection import Projected, view
from ..scene import Camera, Scene
from .composite import downsample, over
from .raster import Raster, rasterize

DEFAULT_ALBEDO = (0.75, 0.75, 0.75)  # the neutral grey of a mesh without colours or texture
DEFAULT_BACKEND = "numba"
BACKENDS = {  # name -> "module:class", imported when first asked for (optional dependencies)
    "numba": "faceset.render.renderer:MeshRenderer",
}


@dataclass(frozen=True)
class Rendering:
    """One rendered image and what produced it."""

    image: np.ndarray  # (H, W, 3) float32; composited when a background was given
    alpha: np.ndarray  # (H, W) float32 coverage in [0, 1] (fractional with supersampling)
    raster: Raster  # buffers at the rendering resolution (supersampled grid if any)
    projected: Projected  # the vertices as seen at the output resolution

    def pixel_normals(self, triangles: np.ndarray) -> np.ndarray:
        """:func:`pixel_normals` of this rendering's raster and posed vertices."""
        return pixel_normals(self.raster, self.projected.world, triangles)


def pixel_normals(raster: Raster, world: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """(H, W, 3) unit camera-space normals at the raster's resolution, zero where empty:
    the vertex normals of ``triangles`` at the posed vertices ``world`` interpolated with the
    rasterizer's barycentric coordinates, n = sum_k b_k n_k / |sum_k b_k n_k| (Phong's
    per-pixel normal)."""
    covered = raster.mask
    normals = vertex_normals(world, triangles)
    triangle = np.where(covered, raster.triangle, 0)
    weights = np.where(covered[..., None], raster.barycentric, 0.0)
    pixel = np.einsum("hwk,hwkc->hwc", weights, normals[triangles[triangle]])
    pixel /= np.maximum(np.linalg.norm(pixel, axis=2, keepdims=True), 1e-9)
    pixel[~covered] = 0.0
    return pixel


@dataclass(frozen=True)
class Albedo:
    """Where a render's albedo comes from: an (H, W, 3 or 4) texture (float32 in [0, 1], or
    uint8 read as i / 255) read through the UVs, or per-vertex colours (N, 3) / (B, N, 3)."""

    texture: np.ndarray | None
    colours: np.ndarray | None


@dataclass(frozen=True)
class Drawing:
    """What a backend's :meth:`Renderer.draw` returns: premultiplied colour, coverage and the
    raster buffers at the scene's camera resolution, and the projected vertices."""

    image: np.ndarray  # (H, W, 3) float32
    coverage: np.ndarray  # (H, W) float32
    raster: Raster
    projected: Projected


class Renderer(ABC):
    """Renders one mesh topology (triangles and optional per-corner UVs) many times.

    ``corner_uv`` is (T, 3, 2): the texture coordinate of each triangle corner, so that UV
    seams need no duplicated vertices. ``cull_back`` skips triangles facing away from the
    camera (right for closed, outward-oriented meshes; it also hides the inside of open ones).
    ``occluders``: the triangles after the first ``occluders`` are inner parts, drawn only
    where the outer surface leaves them visible (occlusion culling, ``render/occlusion.py``;
    the same images, faster); None draws every triangle. ``cavity`` (T, 3): the cavity depth
    of each triangle's corners, in [0, 1], for the mouth's interior lit through its opening
    (``render/cavity.py``); None: every point lit by its own normal.
    """

    def __init__(
        self,
        triangles: np.ndarray,
        corner_uv: np.ndarray | None = None,
        cull_back: bool = True,
        occluders: int | None = None,
        cavity: np.ndarray | None = None,
    ):
        self.triangles = np.ascontiguousarray(triangles, dtype=np.int32)
        self.occluders = len(self.triangles) if occluders is None else int(occluders)
        if corner_uv is None:
            self.corner_uv = np.zeros((0, 3, 2), dtype=np.float32)
        else:
            self.corner_uv = np.ascontiguousarray(corner_uv, dtype=np.float32)
            if self.corner_uv.shape != (len(self.triangles), 3, 2):
                raise ValueError("corner_uv must have shape (triangles, 3, 2)")
        self.cull_back = cull_back
        if cavity is None:
            self.cavity = np.zeros((0, 3), dtype=np.float32)
        else:
            self.cavity = np.ascontiguousarray(cavity, dtype=np.float32)
            if self.cavity.shape != (len(self.triangles), 3):
                raise ValueError("cavity must have shape (triangles, 3)")

    def albedo(self, n_vertices: int, colours, texture) -> Albedo:
        """The albedo source of a render: ``texture`` (RGB or RGBA) if given (uint8 kept as it
        is, read as i / 255 by the kernels: render/texture.py; anything else as float32 in
        [0, 1]), else ``colours``, else the neutral grey."""
        if texture is not None:
            if len(self.corner_uv) == 0:
                raise ValueError("this renderer has no UVs, so it cannot apply a texture")
            tex = np.asarray(texture)[:, :, :4]
            dtype = np.uint8 if tex.dtype == np.uint8 else np.float32
            return Albedo(np.ascontiguousarray(tex, dtype=dtype), None)
        if colours is None:
            colours = np.broadcast_to(np.float32(DEFAULT_ALBEDO), (n_vertices, 3))
        return Albedo(None, np.asarray(colours, dtype=np.float32))

    def render(
        self,
        vertices: np.ndarray,
        scene: Scene,
        colours: np.ndarray | None = None,
        texture: np.ndarray | None = None,
        supersample: int = 1,
        background=None,
    ) -> Rendering:
        """Render model-space vertices (N, 3) under a scene.

        Albedo comes from ``texture`` (H, W, 3, via the UVs; H, W, 4: the fourth channel is
        the opacity, module docstring) if given, else per-vertex
        ``colours`` (N, 3) in [0, 1], else a neutral grey. ``supersample`` renders on a grid
        that many times finer and box-filters it (anti-aliased edges). ``background`` (an RGB
        colour or an image) is composited under the face; without it the image is
        premultiplied by ``alpha`` (black where empty).
        """
        if supersample < 1:
            raise ValueError("supersample must be >= 1")
        camera = scene.camera
        fine = camera if supersample == 1 else camera.scaled(supersample)
        drawing = self.draw(
            vertices, scene.replace(camera=fine), self.albedo(len(vertices), colours, texture)
        )
        image = downsample(drawing.image, supersample)
        alpha = downsample(drawing.coverage, supersample)
        projected = drawing.projected
        if supersample > 1:
            projected = view(vertices, scene.pose, camera)
        if background is not None:
            image = over(image, alpha, background)
        return Rendering(image=image, alpha=alpha, raster=drawing.raster, projected=projected)

    def raster(self, vertices: np.ndarray, scene: Scene) -> Raster:
        """The raster buffers alone (depth, triangle id, barycentrics) of model-space
        vertices (N, 3) under the scene's pose and camera: ``render(vertices, scene).raster``
        without shading a pixel (the same triangles culled, the same buffers)."""
        camera = scene.camera
        projected = view(vertices, scene.pose, camera)
        return rasterize(
            projected.xy,
            projected.depth,
            self.triangles,
            camera.height,
            camera.width,
            perspective=camera.projection == "perspective",
            cull_back=self.cull_back,
            occluders=self.occluders,
        )

    @abstractmethod
    def draw(self, vertices: np.ndarray, scene: Scene, albedo: Albedo) -> Drawing:
        """Vertices (N, 3) under ``scene`` at its camera's resolution: shaded, premultiplied
        colour clipped to [0, 1], coverage (the texture's opacity where it has one) and the
        raster buffers."""

    @abstractmethod
    def render_batch(
        self,
        vertices: np.ndarray,
        scenes: Sequence[Scene],
        colours: np.ndarray | None = None,
        texture: np.ndarray | None = None,
        with_depth: bool = False,
        edge_antialiasing: int = 1,
    ) -> tuple[np.ndarray, ...]:
        """Render B parameter sets at once: vertices (B, N, 3) or (N, 3) shared, one scene
        each (all with the same camera, :func:`batch_camera`), colours (B, N, 3) or (N, 3)
        shared.

        Returns premultiplied images (B, H, W, 3) in [0, 1] and coverage masks (B, H, W);
        ``with_depth`` adds the z-buffers (B, H, W), the nearest depth per pixel (+inf where
        empty). Each member equals :meth:`render` of its scene.

        ``edge_antialiasing`` f > 1 (:func:`edge_factor`): the camera's grid is the sample
        grid of images f times coarser, (B, H / f, W / f, 3) and (B, H / f, W / f), each
        pixel shaded once at its centre (the coarse grid's own raster) unless its centre
        and its f x f samples disagree on coverage: there (the silhouette) it is the mean of
        its samples shaded, as :func:`~faceset.render.composite.downsample` of the fine
        render gives it. The z-buffers stay on the sample grid.
        """


def batch_camera(scenes: Sequence[Scene]) -> Camera:
    """The one camera of a batch's scenes (a batch renders on one image grid)."""
    camera = scenes[0].camera
    if any(s.camera != camera for s in scenes):
        raise ValueError("all scenes of a batch must share one camera")
    return camera


def edge_factor(camera: Camera, edge_antialiasing: int) -> int:
    """The checked factor of :meth:`Renderer.render_batch`'s ``edge_antialiasing``: a whole
    number >= 1 that divides the camera's grid."""
    factor = int(edge_antialiasing)
    if factor < 1 or factor != edge_antialiasing:
        raise ValueError("edge_antialiasing must be a whole number >= 1")
    if camera.width % factor or camera.height % factor:
        raise ValueError("edge_antialiasing must divide the camera's width and height")
    return factor


def backends() -> tuple[str, ...]:
    """The names of the renderer backends (:data:`BACKENDS`)."""
    return tuple(BACKENDS)


def make_renderer(
    triangles: np.ndarray,
    corner_uv: np.ndarray | None = None,
    *,
    cull_back: bool = True,
    occluders: int | None = None,
    cavity: np.ndarray | None = None,
    backend: str = DEFAULT_BACKEND,
) -> Renderer:
    """A renderer of one mesh topology by the backend named ``backend`` (:func:`backends`);
    the arguments are :class:`Renderer`'s."""
    if backend not in BACKENDS:
        raise ValueError(
            f"unknown renderer backend {backend!r} (known: {', '.join(sorted(BACKENDS))})"
        )
    module, name = BACKENDS[backend].split(":")
    cls = getattr(importlib.import_module(module), name)
    return cls(triangles, corner_uv, cull_back=cull_back, occluders=occluders, cavity=cavity)
