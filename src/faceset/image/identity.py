"""Identity embeddings: dlib's 128-D face recognition network (a ResNet trained for face
verification; two photos of one person are usually closer than 0.6)."""

from __future__ import annotations

import functools

import numpy as np

from .box import FaceBox
from .dlib_models import models_folder

SAME_PERSON = 0.6  # dlib's verification threshold on the descriptor distance


@functools.cache
def _network():
    import dlib

    return dlib.face_recognition_model_v1(
        str(models_folder() / "dlib_face_recognition_resnet_model_v1.dat")
    )


def face_descriptor(rgb: np.ndarray, landmarks: np.ndarray, box: FaceBox | None = None):
    """The 128-D descriptor of the face with these 68 landmarks in an RGB uint8 image."""
    import dlib

    if box is None:
        lo, hi = landmarks.min(axis=0), landmarks.max(axis=0)
        box = FaceBox(lo[0], lo[1], hi[0] - lo[0], hi[1] - lo[1])
    rect = dlib.rectangle(int(box.x), int(box.y), int(box.x + box.width), int(box.y + box.height))
    shape = dlib.full_object_detection(
        rect, [dlib.point(int(round(x)), int(round(y))) for x, y in landmarks]
    )
    return np.array(_network().compute_face_descriptor(np.ascontiguousarray(rgb), shape))


def descriptor_distance(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(np.asarray(a) - np.asarray(b)))
