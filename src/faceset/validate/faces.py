"""Faces as the recognisers see them: landmarks (detected, or predicted in the labelled face
box), an aligned grey crop for eigenfaces and dlib's 128-D embedding."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..image.detect import FaceBox, NoFaceError, find_face
from ..image.identity import face_descriptor
from ..image.landmarks import eye_alignment
from ..image.registry import landmarker as get_landmarker

CROP = 64  # eigenface crops are CROP x CROP
LEFT_EYE, RIGHT_EYE = (0.32, 0.38), (0.68, 0.38)  # where the eye centres go, in crop units


@dataclass(frozen=True)
class Face:
    grey: np.ndarray  # (CROP * CROP,) float32, aligned, histogram-equalised, zero mean
    embedding: np.ndarray  # (128,); (0,) where the run does not use dlib's recogniser
    landmarks: np.ndarray  # (68, 2)
    found_by: str = "rendered"  # how the face was found: a detector, "labelled", "full image"


Box = tuple[float, float, float, float]  # x, y, w, h


def find_landmarks(
    rgb: np.ndarray, box: Box | None, detector: str = "hog", landmarker: str = "dlib"
) -> tuple[np.ndarray, str]:
    """68 landmarks (by ``landmarker``, image/registry.py) and how the face was found: in the
    labelled ``box`` if there is one ("labelled"), else in the face ``detector`` finds (its
    method, image/detect.py's fallbacks included), else in the whole image ("full image": a
    tight crop, or a face no detector finds, such as Extended Yale B's darkest images)."""
    marker = get_landmarker(landmarker)
    if box is not None:
        face = FaceBox(*box, method="labelled")
    else:
        try:
            face = find_face(rgb, detector).box
        except NoFaceError:
            h, w = rgb.shape[:2]
            face = FaceBox(0.0, 0.0, float(w), float(h), "full image")
    points = marker.landmarks(rgb, face)
    if points is None:
        raise NoFaceError(f"the {marker.name} landmarker found no face in the {face.method} box")
    return points, face.method


def aligned_grey(rgb: np.ndarray, landmarks: np.ndarray, size: int = CROP) -> np.ndarray:
    """The face rotated, scaled and shifted so that the eye centres land on fixed points
    (a similarity transform), grey, histogram-equalised, as a zero-mean unit-norm vector."""
    M = eye_alignment(landmarks, np.multiply(LEFT_EYE, size), np.multiply(RIGHT_EYE, size))
    grey = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
    crop = cv2.warpAffine(
        grey, M, (size, size), flags=cv2.INTER_AREA, borderMode=cv2.BORDER_REPLICATE
    )
    vector = cv2.equalizeHist(crop).astype(np.float32).ravel()
    vector -= vector.mean()
    return vector / max(float(np.linalg.norm(vector)), 1e-6)


def describe(
    rgb: np.ndarray, landmarks: np.ndarray, found_by: str = "rendered", embed: bool = True
) -> Face:
    """Both recognisers' views of one face with known landmarks (without ``embed`` only the
    eigenface crop: dlib's descriptor is most of a run's time)."""
    embedding = face_descriptor(rgb, landmarks) if embed else np.zeros(0, np.float32)
    return Face(aligned_grey(rgb, landmarks), embedding, landmarks, found_by)
