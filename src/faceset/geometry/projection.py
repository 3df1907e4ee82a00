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

import numpy as np

from ..scene import Camera, Pose
from .rotation import rotation_matrix


@dataclass(frozen=True)
class Projected:
    """Vertices seen by a camera: world positions, pixel coordinates and depths."""

    world: np.ndarray  # (N, 3) float32, camera-aligned model-space positions (cm)
    xy: np.ndarray  # (N, 2) float32 pixel coordinates (x right, y down)
    depth: np.ndarray  # (N,) float32 distance along the viewing axis, smaller is nearer


def transform(vertices: np.ndarray, pose: Pose) -> np.ndarray:
    """World positions R (s * X) + t of model vertices under a pose (sec 5.1.2)."""
    R = rotation_matrix(pose.yaw, pose.pitch, pose.roll)
    scaled = np.asarray(vertices, dtype=np.float64) * np.asarray(pose.scale)
    return scaled @ R.T + np.asarray(pose.translation)


def project(
    world: np.ndarray, camera: Camera, reference_depth: float | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Pixel coordinates (N, 2) and depths (N,) of world points (eq 3.8-3.10).

    ``reference_depth`` is Z_avg for the weak-perspective camera; it defaults to the camera
    distance (the model origin at the world origin).
    """
    world = np.asarray(world, dtype=np.float64)
    cx, cy = camera.center
    depth = camera.distance - world[:, 2]
    if camera.projection == "perspective":
        if np.any(depth <= 1e-6):
            raise ValueError("a vertex lies at or behind the perspective camera")
        scale = camera.focal / depth
    elif camera.projection == "weak_perspective":
        z_avg = camera.distance if reference_depth is None else reference_depth
        if z_avg <= 0:
            raise ValueError("the face lies behind the camera (Z_avg <= 0)")
        scale = np.full(len(world), camera.focal / z_avg)
    else:
        scale = np.full(len(world), camera.focal / camera.distance)
    xy = np.empty((len(world), 2))
    xy[:, 0] = cx + scale * world[:, 0]
    xy[:, 1] = cy - scale * world[:, 1]
    return xy, depth


def view(vertices: np.ndarray, pose: Pose, camera: Camera) -> Projected:
    """Pose, then project, model vertices: the single entry point used by renderer and fit."""
    world = transform(vertices, pose)
    xy, depth = project(world, camera, reference_depth=camera.distance - pose.translation[2])
    return Projected(
        world=world.astype(np.float32), xy=xy.astype(np.float32), depth=depth.astype(np.float32)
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
