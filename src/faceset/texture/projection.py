"""Projection mapping: each texel's surface point, projected into the photo and sampled where
the photo sees it.

For texel t with surface point X_t on the fitted mesh: its image position x_t = proj(R X_t +
t) (the fitted camera), visible when its depth is within a tolerance of the photo's
z-buffer there (``DEPTH_TOLERANCE`` plus what the z-buffer's nearest pixel can differ on a
surface seen at that angle: depth_tolerance), and its weight the facing term: the cosine
between the surface normal and the direction to the camera, ramped from 0 at ``MIN_FACING``
to 1 at ``FULL_FACING``, so texels seen edge-on (stretched) count little and the mirrored
side can win there.

The ramp is low on purpose: the photo's own sample is this person's skin under this light,
the mirror only a guess (faces are not exactly symmetric), so the direct view is trusted fully
until it is foreshortened about seven times (cos 0.15, 81 degrees), and counts down to cos
0.03. With a higher ramp the mirror blended into the sides of the nose and the cheeks of
frontal photos and the re-render drifted from the photo; with this one the far cheek of turned
photos keeps its own outline (hair falling over it, its shadow) instead of a light line of the
near cheek's skin. The price is in other views: rendered with the fit of another photo of the
same person, the stretched grazing samples do slightly worse than the mirror did (the figures:
docs/texture.md).

The photo is sampled by bicubic convolution (Keys 1981; OpenCV's INTER_CUBIC, a = -0.75), not
bilinearly: the texture is sampled again by the renderer, and a bilinear reconstruction of the
photo at the texels' sub-pixel positions is a low-pass filter (between two pixel centres it
averages them) that, with the re-render's 2x2 supersampling, blurred the round trip by about a
Gaussian of half a pixel (docs/texture.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..geometry.normals import vertex_normals
from ..geometry.projection import project, view
from ..render import Raster
from ..scene import Scene
from .atlas import TexelMap

DEPTH_TOLERANCE = 0.4  # cm, beyond the z-buffer's own error (depth_tolerance)
SUBPIXEL_REACH = 0.5 * np.sqrt(2.0)  # px: the farthest a point lies from its nearest pixel centre
MIN_FACING = 0.03
FULL_FACING = 0.15


@dataclass(frozen=True)
class PhotoSample:
    """The photo as the texels see it."""

    colour: np.ndarray  # (H, W, 3) float32, 0 where unseen
    weight: np.ndarray  # (H, W) float32 in [0, 1], 0 where unseen
    normal: np.ndarray  # (H, W, 3) world-space unit normals of covered texels (0 elsewhere)
    facing: np.ndarray  # (H, W) float32: the cosine to the camera where seen, 0 elsewhere
    excluded: np.ndarray | None = None  # (H, W) bool: visible texels on the ``exclude`` pixels


def sample_photo(
    photo: np.ndarray,
    texels: TexelMap,
    triangles: np.ndarray,
    vertices: np.ndarray,
    scene: Scene,
    raster: Raster,
    region: np.ndarray | None = None,
    exclude: np.ndarray | None = None,
) -> PhotoSample:
    """Sample an RGB float photo into texture space (see the module docstring).

    ``raster`` is the mesh rasterised under ``scene`` (its z-buffer decides visibility);
    ``region`` (H, W) bool of the photo limits sampling to those pixels (the head's
    segmentation: background never lands on the face); ``exclude`` (H, W) bool pixels are not
    sampled either, and the texels that see them are returned as ``excluded`` (a glasses
    frame: filled from the surrounding skin, not from the mirrored side).
    """
    camera, pose = scene.camera, scene.pose
    projected = view(vertices, pose, camera)
    normals = vertex_normals(projected.world, triangles)
    covered = texels.covered
    rows, cols = np.nonzero(covered)
    t = texels.triangle[rows, cols]
    b = texels.barycentric[rows, cols].astype(np.float64)
    corners = triangles[t]
    world = np.einsum("mk,mkc->mc", b, projected.world[corners].astype(np.float64))
    n = np.einsum("mk,mkc->mc", b, normals[corners].astype(np.float64))
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-9)
    xy, depth = project(world, camera, reference_depth=camera.distance - pose.translation[2])
    h, w = raster.depth.shape
    col = np.clip(np.rint(xy[:, 0]).astype(int), 0, w - 1)
    row = np.clip(np.rint(xy[:, 1]).astype(int), 0, h - 1)
    inside = (xy[:, 0] >= 0) & (xy[:, 0] <= w - 1) & (xy[:, 1] >= 0) & (xy[:, 1] <= h - 1)
    if camera.projection == "perspective":
        to_camera = np.array([0.0, 0.0, camera.distance]) - world
        to_camera /= np.linalg.norm(to_camera, axis=1, keepdims=True)
        facing = np.einsum("mc,mc->m", n, to_camera)
    else:
        facing = n[:, 2]
    tolerance = depth_tolerance(facing, camera.focal / (camera.distance - pose.translation[2]))
    visible = inside & (depth <= raster.depth[row, col] + tolerance)
    if region is not None:
        visible &= region[row, col]
    excluded = None
    if exclude is not None:
        hit = visible & exclude[row, col]
        visible &= ~hit
        excluded = np.zeros(texels.shape, bool)
        excluded[rows[hit], cols[hit]] = True
    weight = np.clip((facing - MIN_FACING) / (FULL_FACING - MIN_FACING), 0.0, 1.0) * visible
    sampled = bicubic(photo, xy)
    colour = np.zeros(texels.shape + (3,), np.float32)
    weights = np.zeros(texels.shape, np.float32)
    normal_map = np.zeros(texels.shape + (3,), np.float32)
    colour[rows, cols] = sampled * (weight > 0)[:, None]
    weights[rows, cols] = weight
    normal_map[rows, cols] = n
    facing_map = np.zeros(texels.shape, np.float32)
    facing_map[rows, cols] = np.where(visible, facing, 0.0)
    return PhotoSample(colour, weights, normal_map, facing_map, excluded)


def depth_tolerance(facing: np.ndarray, pixels_per_cm: float) -> np.ndarray:
    """(M,) cm: how far behind the z-buffer a texel of cosine ``facing`` to the camera may lie
    and still count as seen. The z-buffer is read at the pixel nearest the texel's image
    position, up to half a pixel's diagonal (0.71 px) away, and a surface seen at angle theta
    to the view changes its depth by tan(theta) per unit of image distance:
    tolerance = DEPTH_TOLERANCE + 0.71 tan(theta) / pixels_per_cm, tan(theta) =
    sqrt(1 - f^2) / f with f at least ``FULL_FACING`` (the cosine below which a texel's weight
    falls off anyway). With a fixed tolerance every other texel of a surface seen at a grazing
    angle (under the jaw, behind the ears) failed the test against its own surface, and the
    seen half of that stipple, next to texels the mirror filled, drew a lace of dashes across
    the neck. Grown without that floor (to tan(theta) of 33 at cos 0.03), it let through the
    grazing surfaces up to 2 cm behind an occluder: the tops of the teeth behind closed lips
    took the lips' colour for the teeth's."""
    f = np.clip(facing, FULL_FACING, 1.0)
    slope = np.sqrt(1.0 - f * f) / f
    return DEPTH_TOLERANCE + SUBPIXEL_REACH * slope / pixels_per_cm


def bicubic(image: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """(M, C) bicubic samples, clipped to [0, 1], of a float image (H, W, C) at pixel positions
    xy (M, 2) (pixel centres at integers; edge pixels repeat beyond the border)."""
    n = len(xy)
    width = 4096  # OpenCV's remap takes maps below 32767 in each dimension
    rows = max(1, -(-n // width))
    maps = np.zeros((2, rows * width), np.float32)
    maps[:, :n] = xy.T
    out = cv2.remap(
        np.ascontiguousarray(image, np.float32),
        maps[0].reshape(rows, width),
        maps[1].reshape(rows, width),
        cv2.INTER_CUBIC,
        borderMode=cv2.BORDER_REPLICATE,
    )
    return np.clip(out.reshape(rows * width, -1)[:n], 0.0, 1.0)
