"""The photo's own head region (face, hair and neck against the background), so that texture
sampling never takes background pixels where the model's silhouette is wider than the person
(the white streaks behind ears and neck of a naive mapping).

GrabCut (Rother, Kolmogorov & Blake 2004) on a colour model seeded by the fit: the landmark
hull is certain foreground (the skin mask with its holes closed: the eyes and the mouth's
interior are the head's, though a white sclera or white teeth match a pale wall's colour),
the fitted head's silhouette (dilated) probable foreground, a band around it probable
background and what lies well outside certain background. With a person
segmentation (person.py: MediaPipe's selfie network, where installed) the pixels it gives
less than ``PERSON_OUT`` of being the person are certain background (outside the landmark
hull) and the region keeps to the person's pixels grown by ``PERSON_GROW`` of the eye
distance: a wall of skin or hair colour beside the head no longer passes for the head.
"""

from __future__ import annotations

import cv2
import numpy as np

from ..image.face_mask import face_mask

ITERATIONS = 4
MAX_SIDE = 400  # GrabCut runs on the photo scaled to at most this
PERSON_OUT = 0.2  # person probability below which a pixel is certainly background
PERSON_IN = 0.5  # ... at or above which it is the person
PERSON_GROW = 0.05  # of the eye distance: the person's outline widened by this (its soft edge)
MIN_FACE_SHARE = 0.9  # of the landmark hull the person segmentation must hold to be used


def trusted_person(person: np.ndarray | None, landmarks: np.ndarray) -> np.ndarray | None:
    """The ``person`` probability (H, W) where it holds the face (at least
    ``MIN_FACE_SHARE`` of the landmark hull at ``PERSON_IN`` or more), else None: a network
    that misses the face (a render, a mask, a painting) is not used."""
    if person is None:
        return None
    face = face_mask(np.asarray(landmarks, float), person.shape)
    if not face.any() or float((person[face] >= PERSON_IN).mean()) < MIN_FACE_SHARE:
        return None
    return person


def landmark_hull(landmarks: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """(H, W) bool: the convex hull of the 68 ``landmarks``, eyes and mouth included."""
    mask = np.zeros(shape, np.uint8)
    hull = cv2.convexHull(np.round(np.asarray(landmarks, float)).astype(np.int32))
    cv2.fillConvexPoly(mask, hull, 1)
    return mask.astype(bool)


def head_region(
    photo: np.ndarray,
    landmarks: np.ndarray,
    silhouette: np.ndarray,
    person: np.ndarray | None = None,
) -> np.ndarray:
    """(H, W) bool mask of the person's head and neck in an RGB uint8 ``photo``, given the
    68 landmarks, the fitted model's coverage ``silhouette`` (H, W) at the photo's size and,
    optionally, the ``person`` probability (H, W) of a person segmentation (person.py)."""
    h, w = photo.shape[:2]
    scale = min(1.0, MAX_SIDE / max(h, w))
    small = (max(1, round(w * scale)), max(1, round(h * scale)))
    img = cv2.resize(photo, small, interpolation=cv2.INTER_AREA) if scale < 1 else photo
    sil = cv2.resize(silhouette.astype(np.uint8), small, interpolation=cv2.INTER_NEAREST)
    face = face_mask(landmarks * scale, (small[1], small[0])) | landmark_hull(
        landmarks * scale, (small[1], small[0])
    )
    iod = np.linalg.norm(landmarks[36] - landmarks[45]) * scale
    grow = max(3, int(0.5 * iod))
    near = cv2.dilate(sil, np.ones((grow, grow), np.uint8))
    far = cv2.dilate(sil, np.ones((4 * grow, 4 * grow), np.uint8))
    mask = np.full(sil.shape, cv2.GC_BGD, np.uint8)
    mask[far > 0] = cv2.GC_PR_BGD
    mask[near > 0] = cv2.GC_PR_FGD
    person_small = None
    if person is not None:
        person_small = cv2.resize(person.astype(np.float32), small, interpolation=cv2.INTER_AREA)
        mask[person_small < PERSON_OUT] = cv2.GC_BGD
    mask[face] = cv2.GC_FGD
    if not (mask == cv2.GC_BGD).any() or not face.any():
        return np.ones((h, w), bool)  # nothing to contrast with: the whole photo is the head
    bgd, fgd = np.zeros((1, 65)), np.zeros((1, 65))
    # GrabCut starts its colour models by k-means on OpenCV's global random generator: seeded
    # here, the same photo gets the same region whatever ran in the process before
    cv2.setRNGSeed(0)
    cv2.grabCut(np.ascontiguousarray(img), mask, None, bgd, fgd, ITERATIONS, cv2.GC_INIT_WITH_MASK)
    fg = ((mask == cv2.GC_FGD) | (mask == cv2.GC_PR_FGD)).astype(np.uint8)
    if person_small is not None:
        side = 2 * max(1, round(PERSON_GROW * iod)) + 1
        within = cv2.dilate((person_small >= PERSON_IN).astype(np.uint8), np.ones((side, side)))
        fg &= within | face.astype(np.uint8)
    if scale < 1:
        fg = cv2.resize(fg, (w, h), interpolation=cv2.INTER_NEAREST)
    return fg.astype(bool)
