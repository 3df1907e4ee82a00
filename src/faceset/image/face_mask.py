"""The skin mask of a face from its 68 landmarks: where the photometric fit, the texture's
segmentation, the glasses search and the fidelity measure look at skin.

The mask is the hull of the jaw points and of the brows raised over the forehead (by 0.9 of
the nose bridge's length along the chin-to-bridge direction), less the eyes, the mouth
interior and the brows (each widened by 4% of the inter-ocular distance).
"""

from __future__ import annotations

import cv2
import numpy as np

__all__ = ["face_mask"]


def _polygon_mask(shape, polygons, dilate: int = 0) -> np.ndarray:
    mask = np.zeros(shape, np.uint8)
    for poly in polygons:
        cv2.fillPoly(mask, [np.round(poly).astype(np.int32)], 1)
    if dilate:
        mask = cv2.dilate(mask, np.ones((2 * dilate + 1,) * 2, np.uint8))
    return mask.astype(bool)


def face_mask(landmarks: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Skin mask: the hull of the jaw and the brows raised over the forehead, minus eyes,
    brows and mouth interior."""
    up = landmarks[27] - landmarks[8]
    up /= max(np.linalg.norm(up), 1e-6)
    nose = np.linalg.norm(landmarks[30] - landmarks[27])
    forehead = landmarks[17:27] + 0.9 * nose * up
    hull = cv2.convexHull(np.concatenate([landmarks[:17], forehead]).astype(np.float32))
    mask = _polygon_mask(shape, [hull[:, 0, :]])
    iod = np.linalg.norm(landmarks[36] - landmarks[45])
    pad = max(1, int(round(0.04 * iod)))
    holes = _polygon_mask(shape, [landmarks[36:42], landmarks[42:48], landmarks[60:68]], pad)
    brows = np.zeros(shape, np.uint8)
    for brow in (landmarks[17:22], landmarks[22:27]):
        cv2.polylines(brows, [np.round(brow).astype(np.int32)], False, 1, thickness=2 * pad + 1)
    return mask & ~holes & ~brows.astype(bool)
