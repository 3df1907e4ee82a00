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

from dataclasses import dataclass

import numpy as np

from ..geometry.projection import pose_matrix, view
from ..image.landmarks import inter_ocular
from ..model.morphable import MorphableModel
from ..scene import Camera, Pose

LANDMARK_NOISE = 0.03  # expected landmark error, in inter-ocular distances
# Prior spread of the expression weights: small for the face's expressions (looser weights
# trade head pose accuracy for asymmetric mouth shapes; docs/fitting.md), wider for the
# eyelids, which the eye landmarks measure directly and which decide how much eyeball the
# texture shows.
EXPRESSION_SCALE = 0.1
EYELID_SCALE = 0.5  # for the model's eyelid expressions (its data file's eyelid_expressions)


@dataclass(frozen=True)
class LineTargets:
    """Extra 2D targets of model vertices, each measured along one image direction only
    (point-to-line: the outline may slide along itself): the residual of vertex v_j is
    n_j . (x_j - y_j), weighted by w_j like a landmark's (in inter-ocular units)."""

    vertices: np.ndarray  # (M,) model vertices (indices into the fitted model)
    targets: np.ndarray  # (M, 2) image points y_j
    normals: np.ndarray  # (M, 2) unit image directions n_j
    weights: np.ndarray  # (M,) w_j


def fit_shape_to_landmarks(
    model: MorphableModel,
    vertices_index: np.ndarray,
    weights: np.ndarray,
    image_landmarks: np.ndarray,
    pose: Pose,
    camera: Camera,
    shape_modes: int,
    expressions: np.ndarray,
    extra: LineTargets | None = None,
    rows: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """(alpha, expression weights) minimising the regularised landmark error at ``pose``.

    ``expressions`` lists the expression indices to fit (the others stay 0). ``extra`` adds
    point-to-line targets to the same least squares (the silhouette term, silhouette.py):

        + sum_j w_j (n_j . (x_j - y_j))^2 / iod^2

    and ``rows`` = (C, d) any further weighted rows |C c - d|^2 over the same unknowns c (the
    K shape modes, then the listed expressions).
    """
    k_modes = min(shape_modes, model.n_shape_modes)
    modes = (k_modes, expressions)
    scale = max(inter_ocular(image_landmarks), 1e-6)
    A, base = _image_motion(model, np.asarray(vertices_index), pose, camera, modes)
    sw = np.sqrt(weights)[:, None] / scale
    rows_ = [(A * sw[None]).reshape(len(A), -1).T]
    rhs = [((image_landmarks - base) * sw).ravel()]
    if extra is not None and len(extra.vertices):
        A_e, base_e = _image_motion(model, np.asarray(extra.vertices), pose, camera, modes)
        se = np.sqrt(extra.weights) / scale
        rows_.append(np.einsum("jmc,mc->mj", A_e, extra.normals) * se[:, None])
        rhs.append(np.einsum("mc,mc->m", extra.targets - base_e, extra.normals) * se)
    if rows is not None:
        rows_.append(rows[0])
        rhs.append(rows[1])
    names = [model.expression_names[i] for i in expressions]
    eyelids = model.data.eyelid_expressions
    spread = np.array([EYELID_SCALE if n.startswith(eyelids) else EXPRESSION_SCALE for n in names])
    prior = np.concatenate([np.full(k_modes, LANDMARK_NOISE), LANDMARK_NOISE / spread])
    solution = _bounded_ridge(np.concatenate(rows_), np.concatenate(rhs), prior**2, k_modes)
    weights_full = np.zeros(model.n_expressions)
    weights_full[expressions] = solution[k_modes:]
    return solution[:k_modes].astype(np.float32), weights_full.astype(np.float32)


def _image_motion(
    model: MorphableModel,
    index: np.ndarray,
    pose: Pose,
    camera: Camera,
    modes: tuple[int, np.ndarray],
) -> tuple[np.ndarray, np.ndarray]:
    """The image motion (J, n, 2) of the mean's vertices ``index`` per unit coefficient (the
    first K shape modes, then the listed expressions) and their projections (n, 2) at
    ``pose``: x = base + A c, linear at fixed depths (module docstring)."""
    k_modes, expressions = modes
    R = pose_matrix(pose)
    mean = model.mean[index].astype(np.float64)
    cx, cy = camera.center
    if camera.projection == "perspective":
        k = camera.focal / view(mean, pose, camera).depth.astype(np.float64)
    elif camera.projection == "weak_perspective":
        k = np.full(len(mean), camera.focal / (camera.distance - pose.translation[2]))
    else:
        k = np.full(len(mean), camera.focal / camera.distance)
    flip = np.array([1.0, -1.0])
    basis = np.concatenate(
        [model.shape_basis[:k_modes, index], model.expression_basis[expressions][:, index]]
    ).astype(np.float64)  # (J, n, 3)
    A = (basis @ R.T)[:, :, :2] * flip * k[None, :, None]
    t = np.asarray(pose.translation)
    rotated = mean @ R.T
    base = np.stack([cx + k * (rotated[:, 0] + t[0]), cy - k * (rotated[:, 1] + t[1])], 1)
    return A, base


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
