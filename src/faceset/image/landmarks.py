"""The 68 facial landmarks (iBUG / Multi-PIE markup): dlib's shape predictor, and annotation
files in JSON, CSV and iBUG ``.pts`` so a user can correct landmarks by hand and re-run.

Coordinates are (x, y) pixels with pixel centres at integers. iBUG's ``.pts`` files count
from 1 (the 300-W convention), so 1 is subtracted on reading and added on writing.
"""

from __future__ import annotations

import csv
import functools
import io
import json
import os
from pathlib import Path

import numpy as np

from ..atomic import write_text
from ..errors import FacesetError
from .box import FaceBox
from .dlib_models import models_folder
from .registry import landmarker_markup, landmarker_names

__all__ = [
    "DlibLandmarker",
    "FORMATS",
    "N_LANDMARKS",
    "eye_alignment",
    "hog_like_box",
    "inter_ocular",
    "predict_landmarks",
    "read_landmarks",
    "read_marked_landmarks",
    "write_landmarks",
]

N_LANDMARKS = 68
FORMATS = (".json", ".csv", ".pts")
# The groups of the markup, for drawing and for weighting.
JAW = slice(0, 17)
INTERIOR = slice(17, 68)


@functools.cache
def _predictor():
    import dlib

    path = models_folder() / "shape_predictor_68_face_landmarks.dat"
    if not path.is_file():
        raise FacesetError(f"dlib's landmark model is missing at {path}")
    return dlib.shape_predictor(str(path))


# Where dlib's HOG detector puts its box relative to the interior landmarks (17-67): centre
# offset and side in units of their RMS radius (the medians over photos with HOG boxes,
# bench/fit_quality.py's photos). The shape predictor was trained on HOG boxes.
HOG_BOX_OFFSET = (-0.01, -0.04)
HOG_BOX_SIDE = 3.67


def hog_like_box(landmarks: np.ndarray) -> FaceBox:
    """The box the HOG detector would give for a face with these landmarks."""
    interior = landmarks[INTERIOR]
    centre = interior.mean(axis=0)
    radius = float(np.sqrt(np.sum((interior - centre) ** 2, axis=1).mean()))
    cx = centre[0] + HOG_BOX_OFFSET[0] * radius
    cy = centre[1] + HOG_BOX_OFFSET[1] * radius
    side = HOG_BOX_SIDE * radius
    return FaceBox(cx - side / 2, cy - side / 2, side, side, "hog-like")


def _predict(rgb: np.ndarray, box: FaceBox) -> np.ndarray:
    import dlib

    rect = dlib.rectangle(
        int(round(box.x)),
        int(round(box.y)),
        int(round(box.x + box.width)),
        int(round(box.y + box.height)),
    )
    shape = _predictor()(rgb, rect)
    return np.array([(p.x, p.y) for p in shape.parts()], dtype=np.float64)


def predict_landmarks(rgb: np.ndarray, box: FaceBox, refinements: int | None = None) -> np.ndarray:
    """dlib's 68 landmarks (68, 2) for the face in ``box`` (Kazemi & Sullivan 2014).

    dlib's predictor expects boxes as its HOG detector draws them; for a box from elsewhere
    (Viola-Jones, the CNN detector, padding, the whole image) the landmarks are predicted
    again from the HOG-like box of the first estimate (``refinements`` times, default 2 for
    such boxes and 0 for HOG's): on a turned face a box from another detector can give
    landmarks whose fit turns the wrong way, and the refined ones do not.
    """
    if refinements is None:
        refinements = 0 if box.method == "hog" else 2
    landmarks = _predict(rgb, box)
    for _ in range(refinements):
        landmarks = _predict(rgb, hog_like_box(landmarks))
    return landmarks


class DlibLandmarker:
    """dlib's shape predictor (:func:`predict_landmarks`): the iBUG markup, jaw on the
    visible outline."""

    name = "dlib"
    markup = "ibug"

    def landmarks(self, rgb: np.ndarray, box: FaceBox) -> np.ndarray:
        return predict_landmarks(rgb, box)


def _check(points: np.ndarray, path: Path) -> np.ndarray:
    points = np.asarray(points, dtype=np.float64)
    if points.shape != (N_LANDMARKS, 2):
        raise FacesetError(
            f"{path}: expected {N_LANDMARKS} (x, y) landmarks, found {points.shape[0]} "
            f"values of width {points.shape[1] if points.ndim == 2 else '?'}"
        )
    if not np.all(np.isfinite(points)):
        raise FacesetError(f"{path}: landmarks must be finite numbers")
    return points


def read_landmarks(path: str | os.PathLike) -> np.ndarray:
    """68 landmarks from a .json (a list of [x, y] or {"landmarks": ...}), .csv (x, y columns,
    optionally an index column, optionally a header) or iBUG .pts file."""
    return read_marked_landmarks(path)[0]


def read_marked_landmarks(path: str | os.PathLike) -> tuple[np.ndarray, str]:
    """The landmarks of a file (as :func:`read_landmarks`) and whose markup they are:
    the landmarker's name for a ``landmarks.json`` written by a fit with a face mesh landmarker
    (``--landmarker mediapipe|facemesh``: its ``source``; the fit then uses the mesh markup's
    vertices and fixed jaw), else ``"file"``
    (the iBUG markup as dlib and annotators draw it)."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in FORMATS:
        raise FacesetError(f"{path}: landmark files are {', '.join(FORMATS)}")
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise FacesetError(f"cannot read landmarks from {path}: {exc}") from None
    markup = "file"
    try:
        if suffix == ".json":
            data = json.loads(text)
            points = data["landmarks"] if isinstance(data, dict) else data
            source = data.get("source") if isinstance(data, dict) else None
            if source in landmarker_names() and landmarker_markup(source) != "ibug":
                markup = source
        elif suffix == ".csv":
            rows = [r for r in csv.reader(io.StringIO(text)) if r and r[0].strip()]
            if rows and not _is_number(rows[0][0]):
                header = [h.strip().lower() for h in rows[0]]
                ix, iy = header.index("x"), header.index("y")
                rows = rows[1:]
            else:
                ix, iy = (1, 2) if rows and len(rows[0]) >= 3 else (0, 1)
            points = [(float(r[ix]), float(r[iy])) for r in rows]
        else:
            body = text[text.index("{") + 1 : text.index("}")]
            points = np.array(body.split(), dtype=float).reshape(-1, 2) - 1.0
    except (ValueError, KeyError, IndexError, TypeError) as exc:
        raise FacesetError(f"{path}: not a landmark file in the expected layout ({exc})") from None
    return _check(np.asarray(points, dtype=float), path), markup


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def write_landmarks(path: str | os.PathLike, points: np.ndarray, **extra) -> Path:
    """Write landmarks in the format of the suffix (atomically); JSON carries ``extra``."""
    path = Path(path)
    points = _check(points, path)
    suffix = path.suffix.lower()
    if suffix == ".json":
        text = json.dumps({"landmarks": np.round(points, 3).tolist(), **extra}, indent=1)
    elif suffix == ".csv":
        text = "index,x,y\n" + "".join(f"{i},{x:.3f},{y:.3f}\n" for i, (x, y) in enumerate(points))
    elif suffix == ".pts":
        body = "".join(f"{x + 1:.3f} {y + 1:.3f}\n" for x, y in points)
        text = f"version: 1\nn_points: {N_LANDMARKS}\n{{\n{body}}}\n"
    else:
        raise FacesetError(f"{path}: landmark files are {', '.join(FORMATS)}")
    write_text(path, text)
    return path


def inter_ocular(points: np.ndarray) -> float:
    """Distance between the outer eye corners (points 36 and 45), the usual NME normaliser."""
    return float(np.linalg.norm(points[36] - points[45]))


def eye_alignment(
    points: np.ndarray, left: tuple[float, float], right: tuple[float, float]
) -> np.ndarray:
    """The 2x3 similarity (rotation, uniform scale, shift) that takes the eye centres (the
    means of points 36-41, the image's left eye, and 42-47) to the pixels ``left`` and
    ``right``: the usual alignment of a face crop."""
    src = np.array([points[36:42].mean(axis=0), points[42:48].mean(axis=0)], np.float64)
    dst = np.array([left, right], np.float64)
    d_src, d_dst = src[1] - src[0], dst[1] - dst[0]
    scale = np.linalg.norm(d_dst) / max(float(np.linalg.norm(d_src)), 1e-6)
    angle = np.arctan2(d_dst[1], d_dst[0]) - np.arctan2(d_src[1], d_src[0])
    c, s = scale * np.cos(angle), scale * np.sin(angle)
    rotation = np.array([[c, -s], [s, c]])
    return np.hstack([rotation, (dst[0] - rotation @ src[0])[:, None]])
