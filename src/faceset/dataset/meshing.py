"""The photo's frame turned with the head: 3D image meshing (Zhu, Lei, Liu, Shi and Li 2016,
"Face Alignment Across Large Poses: A 3D Solution", sec 3.2, face profiling).

Behind a head turned away from the photo's pose, the photo as it is keeps its hair, ears
and neck beyond the model where they were (a ghost beside the turned head), and the plate
removes them (a bald outline). Here the frame is a mesh that turns with the head. Anchors on
a grid over the frame each get a point M in the model's frame:

- inside the fitted head's silhouette, the surface point the pixel shows (the z-buffer at
  the fitted pose);
- outside it, the nearest vertex Q of the head's outline (its occluding contour or open
  border), moved by the pixel's offset from Q's in the plane through Q parallel to the image
  (the hair, ears and neck beyond the model continue its outline, at its depth).

A view moves each anchor x by w times the displacement of its point from the fitted pose to
the view's,

    x' = x + w (P_view(M) - P_fitted(M)),   w = 1 inside,  w = exp(-(d / r)^2) outside,

with d the anchor's distance to the silhouette and r ``REACH`` of the frame's longer side:
what lies around the head turns with it, the room far from it stays, and so do the frame's
edges (w = 0 there: no strip of the frame is left empty). Given the photo's head region (the
part of the frame the head-removed plate fills: hair, ears and neck beyond the model, grown by
the plate's margin), the weight outside the silhouette is also times the anchor's share h of
that region, softened by a Gaussian of ``HEAD_TAPER`` of the frame's longer side,

    w = exp(-(d / r)^2) h,

so that the room beside the head stays where it was: moved by the decaying weight alone, a
patterned wall, curtains or a crowd were dragged along the turned outline into radial streaks.
With the head region the frame's edges are held only beside and below the head, where the
body goes on past them: above the silhouette's top (hair reaching the top edge of a
close-framed head) the edge's anchors move with the head, and what the head uncovers there
shows the room, the head-removed plate (``warp``'s ``fill``). Held at w = 0, the strip between
the edge and a head pitched away from it was stretched over the gap: the hair at the frame's
top edge drawn out into a spike above the scalp. (Let go below too, a neck and collar pitched
up left the plate in a band along the bottom edge.)

The anchor mesh is drawn at the moved positions with a z-buffer (where it folds, the nearer
surface wins) and the photo sampled at the anchors' own positions (a piecewise-affine
backward mapping). At the photo's pose no anchor moves and the frame is the photo; inside the
rendered silhouette the photo's face lands under the rendered face (the same surface points),
so what shows is the hair and the rest of the head around it.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numba
import numpy as np
from scipy.spatial import cKDTree

from ..geometry.projection import pose_matrix, view
from ..geometry.visibility import silhouette_vertices
from ..kernels import KERNEL_OPTIONS
from ..render.raster import rasterize
from ..scene import Camera, Pose
from .background import nearest_covered

REACH = 0.2  # of the frame's longer side: how far beyond the head the frame turns with it
ANCHOR_SPACING = 48  # anchors along the frame's longer side (at least 2 px apart)
HEAD_TAPER = 0.02  # of the frame's longer side: the head region's share softened by this


def _anchor_grid(height: int, width: int) -> tuple[np.ndarray, np.ndarray]:
    """Anchor pixels (A, 2) on a grid that includes the frame's edges, and its triangles."""
    step = max(2.0, max(height, width) / ANCHOR_SPACING)
    xs = np.linspace(0, width - 1, max(2, int(np.ceil((width - 1) / step)) + 1))
    ys = np.linspace(0, height - 1, max(2, int(np.ceil((height - 1) / step)) + 1))
    gx, gy = np.meshgrid(xs, ys)
    nx = len(xs)
    i = (np.arange(len(ys) - 1)[:, None] * nx + np.arange(nx - 1)[None, :]).ravel()
    triangles = np.concatenate(
        [np.stack([i, i + 1, i + nx], 1), np.stack([i + 1, i + nx + 1, i + nx], 1)]
    )
    return np.stack([gx.ravel(), gy.ravel()], 1).astype(np.float32), triangles.astype(np.int32)


@dataclass(frozen=True)
class ImageMesh:
    """The frame as a mesh on the fitted head (see the module docstring)."""

    source: np.ndarray  # (A, 2) float32 anchor pixels in the frame
    points: np.ndarray  # (A, 3) float32 their points in the model's frame
    weight: np.ndarray  # (A,) how much of the head's motion each anchor follows
    triangles: np.ndarray  # (T, 3) int32 over the anchors
    fitted: Pose
    camera: Camera
    at_fitted: tuple[np.ndarray, np.ndarray]  # P_fitted(M): (A, 2) pixels and (A,) depths
    head: np.ndarray | None = None  # (H, W) float32: the photo's head region's share h
    core: np.ndarray | None = None  # (H, W) float32: the same without the plate's margin

    @classmethod
    def of(
        cls,
        vertices: np.ndarray,
        triangles: np.ndarray,
        fitted: Pose,
        camera: Camera,
        head: np.ndarray | None = None,
        core: np.ndarray | None = None,
    ) -> ImageMesh:
        """The image mesh of a head (model-space ``vertices``, outward ``triangles``) seen at
        its ``fitted`` pose by ``camera`` (the output frame); ``head`` (H, W) float in [0, 1]
        on the camera's grid: the share h of each pixel in the photo's head region
        (:func:`head_share`; None: everything within the reach turns with the head); ``core``
        the same of the head itself, the plate's margin left out
        (:meth:`TurnedFrame.head_share`)."""
        projected = view(vertices, fitted, camera)
        raster = rasterize(
            projected.xy,
            projected.depth,
            triangles,
            camera.height,
            camera.width,
            camera.projection == "perspective",
            cull_back=True,
        )
        source, grid_triangles = _anchor_grid(camera.height, camera.width)
        covered = raster.mask
        if not covered.any():  # the head outside the frame: nothing turns with it
            still = np.zeros(len(source), np.float32)
            return cls(
                source,
                np.zeros((len(source), 3), np.float32),
                still,
                grid_triangles,
                fitted,
                camera,
                (source, still),
                head,
                core,
            )
        distance = nearest_covered(covered)[0]
        col, row = np.rint(source).astype(int).T
        outside = ~covered[row, col]
        q = np.zeros((len(source), 3))
        inside = ~outside  # the surface point the pixel shows
        tri = raster.triangle[row[inside], col[inside]]
        q[inside] = np.einsum(
            "ak,akc->ac", raster.barycentric[row[inside], col[inside]], vertices[triangles[tri]]
        )
        # beyond the outline: the nearest outline vertex (on the occluding contour, or the
        # mesh's open border), moved in the plane through it parallel to the image
        contour = silhouette_vertices(projected.world, triangles, camera, include_border=True)
        nearest = contour[cKDTree(projected.xy[contour]).query(source[outside])[1]]
        q[outside] = vertices[nearest]
        offset = source[outside] - projected.xy[nearest]
        world_to_model = np.linalg.inv(pose_matrix(fitted))
        steps = world_to_model[:, :2].T  # (2, 3): one world cm along x, along y, in the model
        at_q = view(q[outside], fitted, camera).xy  # the pixel offset a step makes: any camera
        jacobian = np.stack([view(q[outside] + s, fitted, camera).xy - at_q for s in steps], 2)
        points = q.copy()
        points[outside] += np.linalg.solve(jacobian, offset[..., None])[..., 0] @ steps
        d = distance[row, col] / (REACH * max(camera.height, camera.width))
        weight = np.where(outside, np.exp(-np.square(d)), 1.0)
        if head is not None:
            weight = np.where(outside, weight * head[row, col], weight)
        # the frame's edges stay (no strip of it is left unfilled) but above the head, where
        # the hair reaches them: there the head uncovers the room
        edge = (col == 0) | (row == 0) | (col == camera.width - 1) | (row == camera.height - 1)
        above = row < np.nonzero(covered.any(axis=1))[0][0]
        weight[edge & ((head is None) | ~above)] = 0.0
        points = points.astype(np.float32)
        at_fitted = view(points, fitted, camera)
        return cls(
            source,
            points,
            weight.astype(np.float32),
            grid_triangles,
            fitted,
            camera,
            (at_fitted.xy, at_fitted.depth),
            head,
            core,
        )

    def turned(self, pose: Pose) -> TurnedFrame:
        """The frame's sampling maps with the head at ``pose``: x' = x + w (P_view(M) -
        P_fitted(M)) per anchor, the anchor mesh drawn there with a z-buffer, each pixel
        mapped back to the frame position its barycentrics give on the anchors' own
        positions (a piecewise-affine backward mapping). One drawing serves every frame
        warped to that pose (the photo, the head's shares)."""
        h, w = self.camera.height, self.camera.width
        if pose == self.fitted:
            return TurnedFrame((h, w), None, None, None, self.head, self.core)
        xy, depth = self.at_fitted
        after = view(self.points, pose, self.camera)
        moved = self.source + self.weight[:, None] * (after.xy - xy)
        moved_depth = depth + self.weight * (after.depth - depth)
        raster = rasterize(moved, moved_depth, self.triangles, h, w)
        map_x, map_y = np.empty((h, w), np.float32), np.empty((h, w), np.float32)
        source_maps(raster.triangle, raster.barycentric, self.triangles, self.source, map_x, map_y)
        return TurnedFrame((h, w), map_x, map_y, raster.triangle < 0, self.head, self.core)

    def warp(self, frame: np.ndarray, pose: Pose, fill: np.ndarray | None = None) -> np.ndarray:
        """:meth:`TurnedFrame.warp` at ``pose``."""
        return self.turned(pose).warp(frame, fill)


@dataclass(frozen=True)
class TurnedFrame:
    """The frame with the head at one pose (:meth:`ImageMesh.turned`): per output pixel the
    frame position it shows (``map_x``, ``map_y``; None at the fitted pose: the frame as it
    is), which pixels no anchor triangle reaches (where the head uncovers a frame edge it
    reached), and the mesh's head shares to warp."""

    shape: tuple[int, int]  # the output frame's (H, W)
    map_x: np.ndarray | None
    map_y: np.ndarray | None
    uncovered: np.ndarray | None
    head: np.ndarray | None = None
    core: np.ndarray | None = None

    def warp(self, frame: np.ndarray, fill: np.ndarray | None = None) -> np.ndarray:
        """The photo's ``frame`` (H, W, 3 or H, W float32, the output frame) with the head
        turned, sampled bilinearly. Pixels no triangle reaches take ``fill``'s (the same
        shape: the head-removed plate) or, without, keep their own."""
        if self.map_x is None:
            return frame
        warped = cv2.remap(
            frame, self.map_x, self.map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
        )
        if fill is not None:
            warped[self.uncovered] = np.asarray(fill)[self.uncovered]
        return warped

    def head_share(self) -> np.ndarray | None:
        """The share of the head itself (``core``; without it the head region's, h) with
        the head turned, warped as the frame is (0 where the head uncovers the room): what a
        relit frame lights as the head (background.head_matte); None where the mesh was
        made without either. The region's margin is the room beside the head, which the
        plate filled to be safe: lit as the head, a side light drew a bright halo round it."""
        share = self.head if self.core is None else self.core
        if share is None:
            return None
        return self.warp(share, np.zeros_like(share))

    def region_share(self) -> np.ndarray:
        """The share of the head region with the plate's margin (h) with the head turned,
        warped as the frame is (0 where the head uncovers the room); without a head region 1
        everywhere (no pixel is known to be the room)."""
        if self.head is not None:
            return self.warp(self.head, np.zeros_like(self.head))
        return np.ones(self.shape, np.float32)


def head_share(removed: np.ndarray, camera: Camera) -> np.ndarray:
    """(H, W) float32 on ``camera``'s grid: the share of each pixel in the photo's head region,
    from the ``removed`` mask (bool, the frame at any size: background.removed_region),
    softened by a Gaussian of ``HEAD_TAPER`` of the frame's longer side."""
    h, w = camera.height, camera.width
    share = cv2.resize(removed.astype(np.float32), (w, h), interpolation=cv2.INTER_AREA)
    sigma = HEAD_TAPER * max(h, w)
    return np.clip(cv2.GaussianBlur(share, (0, 0), sigma), 0.0, 1.0).astype(np.float32)


@numba.njit(cache=True, **KERNEL_OPTIONS)
def source_maps(triangle, barycentric, triangles, source, map_x, map_y):
    """Per pixel, the source position its barycentrics give on the anchor mesh; a pixel no
    triangle covers keeps its own position."""
    h, w = triangle.shape
    for row in numba.prange(h):
        for col in range(w):
            t = triangle[row, col]
            if t < 0:
                map_x[row, col], map_y[row, col] = col, row
                continue
            x = y = 0.0
            for k in range(3):
                b = barycentric[row, col, k]
                x += b * source[triangles[t, k], 0]
                y += b * source[triangles[t, k], 1]
            map_x[row, col], map_y[row, col] = x, y
