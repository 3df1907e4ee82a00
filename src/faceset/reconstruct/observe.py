"""Observe: a photo to its face box and 68 landmarks (an :class:`Observation`).

The detector finds the face on the photo's working copy (image/working.py; image/detect.py's
fallbacks for tight crops and turned heads, or the box the user gives), the landmarker marks
it on a full-resolution crop around the box (image/registry.py: dlib's shape predictor,
MediaPipe's face mesh, or a registered plug-in); landmarks the user gives skip both. A
landmarker that finds no face in the box hands over to dlib's, with a note.
"""

from __future__ import annotations

import os
import time

import numpy as np

from ..image.io import check_image, read_image
from ..image.observation import Observation
from ..image.registry import landmarker as get_landmarker
from ..image.working import find_face_working, landmarks_working

__all__ = ["Observation", "observe", "read_photo"]

FALLBACK_LANDMARKER = "dlib"


def read_photo(photo: str | os.PathLike | np.ndarray) -> np.ndarray:
    """An RGB uint8 photo from a path or an array (checked: image/io.py)."""
    return check_image(photo) if isinstance(photo, np.ndarray) else read_image(photo)


def observe(
    photo: str | os.PathLike | np.ndarray,
    *,
    detector: str = "hog",
    landmarker: str = "dlib",
    face_index: int | None = None,
    face_box: str | tuple[float, float, float, float] | None = None,
    landmarks: np.ndarray | None = None,
    source: str = "file",
) -> Observation:
    """The face in ``photo``: found by ``detector`` (or ``face_box``: "full" or (x, y, w, h);
    ``face_index``: which of several, 0 = the largest) and marked by ``landmarker``; or, with
    ``landmarks`` (68, 2), those (``source``: "mediapipe" for MediaPipe's points, as
    image.landmarks.read_marked_landmarks tells)."""
    rgb = read_photo(photo)
    started = time.perf_counter()
    if landmarks is not None:
        given = Observation.given(rgb, landmarks, source)
        return Observation(
            given.photo,
            given.box,
            given.landmarks,
            given.source,
            given.markup,
            seconds=time.perf_counter() - started,
            candidates=given.candidates,
        )
    marker = get_landmarker(landmarker)  # an unknown name fails before the detector runs
    detection = find_face_working(rgb, detector, face_index, face_box)
    messages = [detection.message] if detection.message else []
    points = landmarks_working(rgb, detection.box, marker)
    if points is None:
        fallback = get_landmarker(FALLBACK_LANDMARKER)
        title = getattr(marker, "title", f"the {marker.name} landmarker")
        messages.append(f"{title} found no face in the box: dlib's landmarks instead")
        marker, points = fallback, landmarks_working(rgb, detection.box, fallback)
    return Observation(
        rgb,
        detection.box,
        np.asarray(points, dtype=np.float64),
        marker.name,
        marker.markup,
        tuple(messages),
        time.perf_counter() - started,
        detection.candidates,
    )
