"""The photo's own head region (face, hair and neck against the background), so that texture
sampling never takes background pixels where the model's silhouette is wider than the person
(the white streaks behind ears and neck of a naive mapping).

GrabCut (Rother, Kolmogorov & Blake 2004) on a colour model seeded by the fit: the landmark
hull is certain foreground, the fitted head's silhouette (dilated) probable foreground, a band
around it probable background and what lies well outside certain background.
"""

from __future__ import annotations

import cv2
import numpy as np

from ..image.face_mask import face_mask

ITERATIONS = 4
MAX_SIDE = 400  # GrabCut runs on the photo scaled to at most this


def head_region(photo: np.ndarray, landmarks: np.ndarray, silhouette: np.ndarray) -> np.ndarray:
    """(H, W) bool mask of the person's head and neck in an RGB uint8 ``photo``, given the
    68 landmarks and the fitted model's coverage ``silhouette`` (H, W) at the photo's size."""
    h, w = photo.shape[:2]
    scale = min(1.0, MAX_SIDE / max(h, w))
    small = (max(1, round(w * scale)), max(1, round(h * scale)))
    img = cv2.resize(photo, small, interpolation=cv2.INTER_AREA) if scale < 1 else photo
    sil = cv2.resize(silhouette.astype(np.uint8), small, interpolation=cv2.INTER_NEAREST)
    face = face_mask(landmarks * scale, (small[1], small[0]))
    iod = np.linalg.norm(landmarks[36] - landmarks[45]) * scale
    grow = max(3, int(0.5 * iod))
    near = cv2.dilate(sil, np.ones((grow, grow), np.uint8))
    far = cv2.dilate(sil, np.ones((4 * grow, 4 * grow), np.uint8))
    mask = np.full(sil.shape, cv2.GC_BGD, np.uint8)
    mask[far > 0] = cv2.GC_PR_BGD
    mask[near > 0] = cv2.GC_PR_FGD
    mask[face] = cv2.GC_FGD
    if not (mask == cv2.GC_BGD).any() or not face.any():
        return np.ones((h, w), bool)  # nothing to contrast with: the whole photo is the head
    bgd, fgd = np.zeros((1, 65)), np.zeros((1, 65))
    cv2.grabCut(np.ascontiguousarray(img), mask, None, bgd, fgd, ITERATIONS, cv2.GC_INIT_WITH_MASK)
    fg = ((mask == cv2.GC_FGD) | (mask == cv2.GC_PR_FGD)).astype(np.uint8)
    if scale < 1:
        fg = cv2.resize(fg, (w, h), interpolation=cv2.INTER_NEAREST)
    return fg.astype(bool)
