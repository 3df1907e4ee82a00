"""Stage I geometry: rigid registration of the model to the landmarks (sec 5.1.2).

The pose is rotation (yaw, pitch, roll), translation and per-axis scale; E_marks (eq 5.1) is
minimised over it. A closed-form start comes first: the affine camera that best maps the
model's landmark vertices to the image landmarks (a linear least-squares problem), whose
first two rows, orthonormalised, give the rotation and whose size gives the scale. LM and/or
DE then refine it, with the jaw points re-matched to the silhouette after each pass.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry.rotation import angles_from_matrix, rotation_matrices
from ..image.landmarks import inter_ocular
from ..scene import Camera, Pose
from .linear_shape import LANDMARK_NOISE
from .optimize import (
    DESettings,
    OptimizeResult,
    batched_jacobian,
    differential_evolution,
    levenberg_marquardt,
)

# Soft prior on the per-axis scales: their logs should not differ by much more than this.
# Real faces are deeper or flatter than the mean face, and the depth scale s_z lets the pose
# stop compensating for it; much tighter or looser, the head pose error grows (docs/fitting.md).
ANISOTROPY_SIGMA = 0.06
ANGLE_LIMITS = (89.0, 75.0, 75.0)  # |yaw|, |pitch|, |roll| bounds, degrees


@dataclass(frozen=True)
class PoseVector:
    """Maps a Pose to the optimiser's vector (yaw, pitch, roll, tx, ty[, tz], log s_x, log s_y,
    log s_z) and back; tz only for the perspective camera (under the parallel projections it
    is not observable apart from the scale)."""

    perspective: bool

    @property
    def size(self) -> int:
        return 9 if self.perspective else 8

    def to_vector(self, pose: Pose) -> np.ndarray:
        t = list(pose.translation) if self.perspective else list(pose.translation[:2])
        return np.array([pose.yaw, pose.pitch, pose.roll, *t, *np.log(pose.scale)], float)

    def to_pose(self, v: np.ndarray) -> Pose:
        t = (v[3], v[4], v[5]) if self.perspective else (v[3], v[4], 0.0)
        k = 6 if self.perspective else 5
        return Pose(
            yaw=v[0], pitch=v[1], roll=v[2], translation=t, scale=tuple(np.exp(v[k : k + 3]))
        )

    def bounds(self, centre: np.ndarray, face_size_cm: float) -> tuple[np.ndarray, np.ndarray]:
        span = np.array(
            [180.0, 150.0, 150.0, face_size_cm, face_size_cm]
            + ([3 * face_size_cm] if self.perspective else [])
            + [0.7, 0.7, 0.7]
        )
        lower, upper = centre - span / 2, centre + span / 2
        lower[:3] = np.maximum(lower[:3], -np.array(ANGLE_LIMITS))
        upper[:3] = np.minimum(upper[:3], ANGLE_LIMITS)
        return lower, upper


def project_population(
    points: np.ndarray, vectors: np.ndarray, pv: PoseVector, camera: Camera
) -> np.ndarray:
    """Pixel positions (P, N, 2) of model points (N, 3) under P pose vectors (eq 3.8-3.10);
    the batched twin of ``geometry.view`` for small point sets."""
    v = np.atleast_2d(vectors)
    R = rotation_matrices(v[:, 0], v[:, 1], v[:, 2])
    k = 6 if pv.perspective else 5
    scale = np.exp(v[:, k : k + 3])
    world = np.einsum("pij,pnj->pni", R, points[None, :, :] * scale[:, None, :])
    tz = v[:, 5] if pv.perspective else np.zeros(len(v))
    world += np.stack([v[:, 3], v[:, 4], tz], axis=1)[:, None, :]
    cx, cy = camera.center
    depth = camera.distance - world[..., 2]
    if camera.projection == "perspective":
        s = camera.focal / np.maximum(depth, 1e-6)
    elif camera.projection == "weak_perspective":
        s = np.broadcast_to((camera.focal / (camera.distance - tz))[:, None], depth.shape)
    else:
        s = np.full(depth.shape, camera.focal / camera.distance)
    return np.stack([cx + s * world[..., 0], cy - s * world[..., 1]], axis=-1)


def affine_start(points: np.ndarray, image_points: np.ndarray, camera: Camera) -> Pose:
    """Closed-form pose from the best affine camera x = A [X, 1] (least squares).

    Under weak perspective x - c = k (R_0 . X + t_x) and y - c_y = -k (R_1 . X + t_y) with
    k = f / D * s: the 2x3 block of A gives k R_0 and -k R_1, made orthonormal by an SVD;
    R_2 = R_0 x R_1 completes the rotation.
    """
    X = np.c_[points, np.ones(len(points))]
    A, *_ = np.linalg.lstsq(X, image_points, rcond=None)
    A = A.T  # (2, 4)
    M = np.stack([A[0, :3], -A[1, :3]])
    u, sv, vt = np.linalg.svd(M, full_matrices=False)
    rows = u @ vt
    R = np.vstack([rows, np.cross(rows[0], rows[1])])
    k = float(sv.mean())
    cx, cy = camera.center
    yaw, pitch, roll = angles_from_matrix(R)
    s = k * camera.distance / camera.focal
    t = ((A[0, 3] - cx) / k, -(A[1, 3] - cy) / k, 0.0)
    return Pose(yaw=yaw, pitch=pitch, roll=roll, translation=t, scale=(s, s, s))


def pose_cost_terms(
    vectors: np.ndarray,
    points: np.ndarray,
    image_landmarks: np.ndarray,
    weights: np.ndarray,
    pv: PoseVector,
    camera: Camera,
) -> np.ndarray:
    """Residuals (P, 136 + 3): weighted landmark errors over the inter-ocular distance, then
    the anisotropy prior on the log-scales."""
    xy = project_population(points, vectors, pv, camera)
    scale = max(inter_ocular(image_landmarks), 1e-6)
    lm = ((xy - image_landmarks[None]) * np.sqrt(weights)[None, :, None] / scale).reshape(
        len(xy), -1
    )
    k = 6 if pv.perspective else 5
    logs = np.atleast_2d(vectors)[:, k : k + 3]
    # in landmark-noise units, like the landmark residuals beside it (a MAP weighting)
    prior = (logs - logs.mean(axis=1, keepdims=True)) / ANISOTROPY_SIGMA * LANDMARK_NOISE
    return np.concatenate([lm, prior], axis=1)


def refine_pose(
    points: np.ndarray,
    image_landmarks: np.ndarray,
    weights: np.ndarray,
    start: Pose,
    camera: Camera,
    optimizer: str,
    de: DESettings,
    rng: np.random.Generator,
    face_size_cm: float,
) -> tuple[Pose, OptimizeResult]:
    """Minimise E_marks over the pose from ``start`` with "lm", "de" or "de+lm"."""
    pv = PoseVector(camera.projection == "perspective")
    x0 = pv.to_vector(start)
    lower, upper = pv.bounds(x0, face_size_cm)

    def cost(pop):
        r = pose_cost_terms(pop, points, image_landmarks, weights, pv, camera)
        return np.einsum("ij,ij->i", r, r)

    curve: list[float] = []
    result = None
    if "de" in optimizer:
        spread = np.array(
            [15.0, 10.0, 10.0, 1.0, 1.0] + ([5.0] if pv.perspective else []) + [0.05, 0.05, 0.05]
        )
        result = differential_evolution(
            cost, lower, upper, de, rng=rng, centre=x0, spread=spread, seed_members=x0[None]
        )
        x0 = result.x
        curve += result.curve
    if "lm" in optimizer:

        def terms(pop):
            return pose_cost_terms(pop, points, image_landmarks, weights, pv, camera)

        jacobian = batched_jacobian(terms)
        # unbounded MINPACK LM first (the bounds are rarely active and it is several times
        # faster than the bounded trust-region method), bounded only when it leaves the box
        polished = levenberg_marquardt(lambda v: terms(v[None])[0], x0, jacobian=jacobian)
        if np.any(polished.x < lower) or np.any(polished.x > upper):
            polished = levenberg_marquardt(
                lambda v: terms(v[None])[0], x0, lower, upper, jacobian=jacobian
            )
        if result is None or polished.cost <= result.cost:
            x0 = polished.x
        curve += polished.curve
        result = polished if result is None else result
        result.evaluations += polished.evaluations
    result.curve = curve
    result.cost = float(cost(x0[None])[0])
    result.x = x0
    return pv.to_pose(x0), result
