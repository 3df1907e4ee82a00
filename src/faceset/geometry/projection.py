"""Camera projections: orthographic (eq 3.8), perspective (eq 3.9), weak perspective (eq 3.10).

The camera sits at (0, 0, D) on the +z axis looking toward -z, so a point p in camera-aligned
("world") space has depth d = D - p_z. With focal length f in pixels and principal point
(cx, cy), and image y growing downward:

- orthographic (eq 3.8, with a fixed scale f / D):    x = cx + f p_x / D
- weak perspective (eq 3.10):                          x = cx + f p_x / Z_avg
- perspective (eq 3.9):                                x = cx + f p_x / d

and y likewise with -p_y. For weak perspective Z_avg is the depth of the model's origin after
the pose (D - t_z), so every subset of vertices (landmarks, a region) projects consistently.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from ..kernels import KERNEL_OPTIONS
from ..scene import Camera, Pose
from .rotation import rotation_matrix


@dataclass(frozen=True)
class Projected:
    """Vertices seen by a camera: world positions, pixel coordinates and depths."""

    world: np.ndarray  # (N, 3) float32, camera-aligned model-space positions (cm)
    xy: np.ndarray  # (N, 2) float32 pixel coordinates (x right, y down)
    depth: np.ndarray  # (N,) float32 distance along the viewing axis, smaller is nearer


PROJECTION_CODES = {"orthographic": 0, "weak_perspective": 1, "perspective": 2}


@numba.njit(cache=True, **KERNEL_OPTIONS)
def project_into(vertices, R, translation, focal, cx, cy, distance, code, z_avg, world, xy, depth):
    """Pose and project in one pass: world = R X + t (R carries the per-axis scale), then
    eq 3.8 (code 0), 3.10 (code 1, dividing by ``z_avg``) or 3.9 (code 2)."""
    for i in range(vertices.shape[0]):
        x = vertices[i, 0]
        y = vertices[i, 1]
        z = vertices[i, 2]
        wx = R[0, 0] * x + R[0, 1] * y + R[0, 2] * z + translation[0]
        wy = R[1, 0] * x + R[1, 1] * y + R[1, 2] * z + translation[1]
        wz = R[2, 0] * x + R[2, 1] * y + R[2, 2] * z + translation[2]
        world[i, 0] = wx
        world[i, 1] = wy
        world[i, 2] = wz
        d = distance - wz
        if code == 2:
            scale = focal / d
        elif code == 1:
            scale = focal / z_avg
        else:
            scale = focal / distance
        xy[i, 0] = cx + scale * wx
        xy[i, 1] = cy - scale * wy
        depth[i] = d


def pose_matrix(pose: Pose) -> np.ndarray:
    """R(yaw, pitch, roll) diag(scale): the linear part of the model-to-world map."""
    return rotation_matrix(pose.yaw, pose.pitch, pose.roll) * np.asarray(pose.scale)[None, :]


def _project(vertices, R, translation, camera: Camera, z_avg: float) -> Projected:
    if camera.projection == "weak_perspective" and z_avg <= 0:
        raise ValueError("the face lies behind the camera (Z_avg <= 0)")
    vertices = np.ascontiguousarray(vertices, dtype=np.float32)
    n = len(vertices)
    world = np.empty((n, 3), np.float32)
    xy = np.empty((n, 2), np.float32)
    depth = np.empty(n, np.float32)
    cx, cy = camera.center
    project_into(
        vertices,
        np.asarray(R, np.float32),
        np.asarray(translation, np.float32),
        float(camera.focal),
        float(cx),
        float(cy),
        float(camera.distance),
        PROJECTION_CODES[camera.projection],
        float(z_avg),
        world,
        xy,
        depth,
    )
    if camera.projection == "perspective" and n and depth.min() <= 1e-6:
        raise ValueError("a vertex lies at or behind the perspective camera")
    return Projected(world=world, xy=xy, depth=depth)


def transform(vertices: np.ndarray, pose: Pose) -> np.ndarray:
    """World positions R (s * X) + t of model vertices under a pose (sec 5.1.2)."""
    return np.asarray(vertices, np.float32) @ pose_matrix(pose).T.astype(np.float32) + np.asarray(
        pose.translation, np.float32
    )


def project(
    world: np.ndarray, camera: Camera, reference_depth: float | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Pixel coordinates (N, 2) and depths (N,) of world points (eq 3.8-3.10).

    ``reference_depth`` is Z_avg for the weak-perspective camera; it defaults to the camera
    distance (the model origin at the world origin).
    """
    z_avg = camera.distance if reference_depth is None else reference_depth
    p = _project(world, np.eye(3), np.zeros(3), camera, z_avg)
    return p.xy, p.depth


def view(vertices: np.ndarray, pose: Pose, camera: Camera) -> Projected:
    """Pose, then project, model vertices: the single entry point used by renderer and fit."""
    return _project(
        vertices, pose_matrix(pose), pose.translation, camera, camera.distance - pose.translation[2]
    )


def intrinsics(camera: Camera) -> np.ndarray:
    """The 3x3 pinhole matrix K (OpenCV convention, y down) of a camera."""
    cx, cy = camera.center
    return np.array([[camera.focal, 0.0, cx], [0.0, camera.focal, cy], [0.0, 0.0, 1.0]])


def default_focal(width: int, height: int) -> float:
    """A focal-length guess for an unknown photo: the image diagonal in pixels
    (a field of view of about 53 degrees, typical of phone and webcam photos)."""
    return float(np.hypot(width, height))


def frame(
    vertices: np.ndarray,
    width: int,
    height: int,
    fill: float = 0.85,
    distance: float = 100.0,
    projection: str = "weak_perspective",
) -> tuple[Camera, np.ndarray]:
    """A camera and a centring translation that show ``vertices`` (the part to frame, e.g.
    the face region) filling ``fill`` of the image's smaller side, seen frontally."""
    lo, hi = np.min(vertices, axis=0), np.max(vertices, axis=0)
    centre = (lo + hi) / 2.0
    extent = max(hi[0] - lo[0], hi[1] - lo[1])
    # after the shift the centre sits at depth D; weak perspective divides by the depth of
    # the model origin instead, D - t_z = D + centre_z
    depth = distance + centre[2] if projection == "weak_perspective" else distance
    focal = fill * min(width, height) * depth / extent
    camera = Camera(
        width=width, height=height, focal=focal, distance=distance, projection=projection
    )
    return camera, -centre
