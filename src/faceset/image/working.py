"""The working size of detection and landmarks: a photo is searched on a copy whose longest
side is at most ``WORKING_SIDE`` pixels, and what is found there is mapped back to the photo.

Face detectors build image pyramids over the whole input (dlib's HOG doubles it in its second,
upsampled pass), so their memory and time grow with the photo's pixels while a face needs no
more than a few hundred pixels across to be found and marked. Working on a copy bounds both
whatever the camera: the copy is at most ``WORKING_SIDE``\\ :sup:`2` pixels.

Coordinates map between the two with pixel centres at integers: a point x on the copy scaled
by s (copy / photo) is the photo's ``(x + 0.5) / s - 0.5``; a box's corner maps the same way
from its pixel edge, ``x / s``, and its side as ``w / s``.

Landmarks need no copy: every landmarker runs at full resolution on a crop around the box
(:func:`landmarks_working`). Everything that finds a face or its landmarks on a photo
calls :func:`find_face_working` and :func:`landmarks_working` with the full-resolution photo.
"""

from __future__ import annotations

import cv2
import numpy as np

from .detect import Detection, FaceBox, find_face
from .registry import Landmarker, landmarker

WORKING_SIDE = 1024
CROP_MARGIN = 1.0


def working_scale(width: int, height: int, side: int = WORKING_SIDE) -> float:
    """The scale s <= 1 of the working copy of a ``width`` x ``height`` photo."""
    return min(1.0, side / max(width, height))


def working_copy(rgb: np.ndarray, side: int = WORKING_SIDE) -> tuple[np.ndarray, float]:
    """The photo at its working size (area-averaged, so no aliasing) and its scale s."""
    h, w = rgb.shape[:2]
    scale = working_scale(w, h, side)
    if scale == 1.0:
        return rgb, 1.0
    size = (max(1, round(w * scale)), max(1, round(h * scale)))
    return cv2.resize(rgb, size, interpolation=cv2.INTER_AREA), scale


def box_to_photo(box: FaceBox, scale: float) -> FaceBox:
    """A box found on the working copy, in the photo's pixels."""
    if scale == 1.0:
        return box
    return FaceBox(
        box.x / scale, box.y / scale, box.width / scale, box.height / scale, box.method, box.score
    )


def box_to_working(box: FaceBox, scale: float) -> FaceBox:
    """A box in the photo's pixels, on the working copy."""
    return box_to_photo(box, 1.0 / scale)


def points_to_photo(points: np.ndarray, scale: float) -> np.ndarray:
    """Points (N, 2) found on the working copy, in the photo's pixels (centres at integers)."""
    if scale == 1.0:
        return np.asarray(points, dtype=np.float64)
    return (np.asarray(points, dtype=np.float64) + 0.5) / scale - 0.5


def find_face_working(
    rgb: np.ndarray,
    method: str = "hog",
    face_index: int | None = None,
    face_box=None,
    side: int = WORKING_SIDE,
) -> Detection:
    """:func:`~faceset.image.detect.find_face` on the working copy, boxes in photo pixels."""
    if face_box is not None:  # nothing to detect: the box is the photo's own
        return find_face(rgb, method, face_index, face_box)
    small, scale = working_copy(rgb, side)
    found = find_face(small, method, face_index, None)
    if scale == 1.0:
        return found
    return Detection(
        box_to_photo(found.box, scale),
        tuple(box_to_photo(b, scale) for b in found.candidates),
        found.message,
    )


def landmarks_working(rgb: np.ndarray, box: FaceBox, marker: Landmarker | None = None):
    """A landmarker's 68 points of the face in ``box`` (photo pixels), in photo pixels; None
    when it finds no face there. ``marker``: a registered landmarker (image/registry.py;
    default dlib's shape predictor).

    Landmarkers look at the face, not the photo: dlib's shape predictor samples pixels at
    offsets relative to the box and builds no pyramid, MediaPipe's face mesh crops and scales
    the face itself. So each runs at full resolution on a crop of the photo around the box
    (``CROP_MARGIN`` box sides on each side, room for the mesh's own re-crops and for
    HOG-like boxes): dlib gives the same landmarks as on the whole photo, for the memory of
    the crop."""
    marker = marker or landmarker("dlib")
    h, w = rgb.shape[:2]
    margin = CROP_MARGIN * max(box.width, box.height)
    x0, y0 = max(0, int(box.x - margin)), max(0, int(box.y - margin))
    x1 = min(w, int(np.ceil(box.x + box.width + margin)))
    y1 = min(h, int(np.ceil(box.y + box.height + margin)))
    crop = np.ascontiguousarray(rgb[y0:y1, x0:x1])
    shifted = FaceBox(box.x - x0, box.y - y0, box.width, box.height, box.method, box.score)
    points = marker.landmarks(crop, shifted)
    if points is None:
        return None
    return np.asarray(points, dtype=np.float64) + np.array([x0, y0], dtype=np.float64)
