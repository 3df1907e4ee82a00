"""Shape and expression from landmarks by regularised linear least squares (the fast path).

At a fixed pose the projected landmarks are linear in the coefficients: for landmark vertex
c_i, x_i = c + k_i M R S (mu_ci + B_ci alpha + E_ci w) + k_i M t, with M = diag(1, -1) the
image's y flip and k_i = f / Z_avg (weak perspective) or f / d_i at the current depths
(perspective, linearised). Minimising

    sum_i w_i |x_i - L_i|^2 / iod^2 + sigma^2 (|alpha|^2 + |w|^2 / tau^2)

is a bounded linear least-squares problem (expression weights in [0, 1]): eq 5.1 with the
Gaussian prior of eq 3.5, as eos's ``fit_shape_to_landmarks_linear``. It is solved through the
regularised normal equations with a small active set: weights that leave [0, 1] are clamped
to the bound and the rest solved again, until none leaves (a few rounds at most).
"""

from __future__ import annotations

import numpy as np

from ..geometry.projection import pose_matrix, view
from ..image.landmarks import inter_ocular
from ..model.morphable import MorphableModel
from ..scene import Camera, Pose

LANDMARK_NOISE = 0.03  # expected landmark error, in inter-ocular distances
# Prior spread of the expression weights: small for the face's expressions (0.5 -> 0.1 took
# the Pointing'04 yaw MAE from 5.2 to 5.1: looser weights trade yaw for asymmetric mouth
# shapes), wider for the eyelids, which the eye landmarks measure directly and which decide
# how much eyeball the texture shows.
EXPRESSION_SCALE = 0.1
EYELID_SCALE = 0.5
EYELID_PREFIXES = ("eyeBlink", "eyeSquint", "eyeWide")


def fit_shape_to_landmarks(
    model: MorphableModel,
    vertices_index: np.ndarray,
    weights: np.ndarray,
    image_landmarks: np.ndarray,
    pose: Pose,
    camera: Camera,
    shape_modes: int,
    expressions: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """(alpha, expression weights) minimising the regularised landmark error at ``pose``.

    ``expressions`` lists the expression indices to fit (the others stay 0).
    """
    k_modes = min(shape_modes, model.n_shape_modes)
    R = pose_matrix(pose)
    mean = model.mean[vertices_index].astype(np.float64)
    p = view(mean, pose, camera)
    cx, cy = camera.center
    if camera.projection == "perspective":
        k = camera.focal / p.depth.astype(np.float64)
    elif camera.projection == "weak_perspective":
        k = np.full(len(mean), camera.focal / (camera.distance - pose.translation[2]))
    else:
        k = np.full(len(mean), camera.focal / camera.distance)
    flip = np.array([1.0, -1.0])
    basis = np.concatenate(
        [
            model.shape_basis[:k_modes, vertices_index],
            model.expression_basis[expressions][:, vertices_index],
        ]
    ).astype(np.float64)  # (J, 68, 3)
    # columns: the image motion of each landmark per unit coefficient
    A = (basis @ R.T)[:, :, :2] * flip * k[None, :, None]  # (J, 68, 2)
    t = np.asarray(pose.translation)
    base = np.stack([cx + k * ((mean @ R.T)[:, 0] + t[0]), cy - k * ((mean @ R.T)[:, 1] + t[1])], 1)
    scale = max(inter_ocular(image_landmarks), 1e-6)
    sw = np.sqrt(weights)[:, None] / scale
    A = (A * sw[None]).reshape(len(basis), -1).T
    b = ((image_landmarks - base) * sw).ravel()
    names = [model.expression_names[i] for i in expressions]
    scale = np.array([EYELID_SCALE if n.startswith(EYELID_PREFIXES) else EXPRESSION_SCALE
                      for n in names])  # fmt: skip
    prior = np.concatenate([np.full(k_modes, LANDMARK_NOISE), LANDMARK_NOISE / scale])
    solution = _bounded_ridge(A, b, prior**2, k_modes)
    weights_full = np.zeros(model.n_expressions)
    weights_full[expressions] = solution[k_modes:]
    return solution[:k_modes].astype(np.float32), weights_full.astype(np.float32)


def _bounded_ridge(A: np.ndarray, b: np.ndarray, ridge: np.ndarray, n_free: int) -> np.ndarray:
    """argmin |A x - b|^2 + sum ridge_j x_j^2 with x_j in [0, 1] for j >= n_free."""
    n = A.shape[1]
    gram = A.T @ A + np.diag(ridge)
    rhs = A.T @ b
    x = np.zeros(n)
    fixed = np.zeros(n, dtype=bool)
    for _ in range(10):
        free = ~fixed
        x[free] = np.linalg.solve(
            gram[np.ix_(free, free)], rhs[free] - gram[np.ix_(free, fixed)] @ x[fixed]
        )
        bounded = np.arange(n) >= n_free
        low = bounded & free & (x < 0.0)
        high = bounded & free & (x > 1.0)
        if not (low.any() or high.any()):
            break
        x[low], x[high] = 0.0, 1.0
        fixed |= low | high
    return x
