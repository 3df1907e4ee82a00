"""Face detection: dlib's HOG detector (default), Viola-Jones (OpenCV Haar cascades, the
dissertation's Appendix A) and dlib's CNN (MMOD) detector, with fallbacks.

Face datasets often ship tight crops (Extended Yale B: 168x192) on which detectors miss the
face because it touches the border, and frontal detectors miss turned heads (Pointing'04 at
+45 degrees with hair over the cheek). ``find_face`` therefore tries, in order: the chosen
detector; the same on the image padded by a replicated border; Viola-Jones / HOG (the other
one), also padded; the CNN detector (much slower, but it finds turned faces); and only then
reports "no face". The whole image can be taken as the face box on request
(``face_box="full"``), never silently: on a photo without a face that would invent one.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import cv2
import numpy as np

from ..errors import FacesetError
from .box import FaceBox
from .dlib_models import models_folder
from .registry import check_detector, detector

__all__ = [
    "BUILT_IN",
    "CnnDetector",
    "Detection",
    "FaceBox",
    "HogDetector",
    "NoFaceError",
    "ViolaJonesDetector",
    "detect_faces",
    "find_face",
    "parse_face_box",
]

# The detectors tried in turn when the chosen one finds no face (a plug-in is tried first
# when chosen, then these).
BUILT_IN = ("hog", "viola-jones", "cnn")

PAD_FRACTION = 0.3
# When a detector finds several faces, candidates scoring below this fraction of the best are
# dropped: on a photo of two people HOG also fires weakly on a round badge (score 0.13 beside
# faces at 1.2-1.5), while a turned real face alone may score as low as 0.01.
RELATIVE_SCORE = 0.25


class NoFaceError(FacesetError):
    """No face was found in an image."""


@functools.cache
def _hog():
    import dlib

    return dlib.get_frontal_face_detector()


@functools.cache
def _cascade():
    path = cv2.data.haarcascades + "haarcascade_frontalface_default.xml"
    cascade = cv2.CascadeClassifier(path)
    if cascade.empty():
        raise FacesetError(f"cannot load OpenCV's Haar cascade {path}")
    return cascade


@functools.cache
def _cnn():
    import dlib

    return dlib.cnn_face_detection_model_v1(str(models_folder() / "mmod_human_face_detector.dat"))


class CnnDetector:
    """dlib's CNN (MMOD) face detector: slower, but it finds turned faces."""

    name = "cnn"
    retry_padded = False  # it finds faces at the border; a padded copy only costs time

    def detect(self, rgb: np.ndarray) -> list[FaceBox]:
        boxes = [
            FaceBox(
                d.rect.left(), d.rect.top(), d.rect.width(), d.rect.height(), "cnn", d.confidence
            )
            for d in _cnn()(rgb, 0)
        ]
        return sorted(boxes, key=lambda b: -b.area)


class HogDetector:
    """dlib's HOG + linear SVM frontal face detector (the default)."""

    name = "hog"
    retry_padded = True

    def detect(self, rgb: np.ndarray) -> list[FaceBox]:
        detector = _hog()
        boxes: list[FaceBox] = []
        for upsample in (0, 1):  # a second, finer pass finds faces smaller than 80 px
            rects, scores, _ = detector.run(rgb, upsample, 0.0)
            if rects:
                boxes = [
                    FaceBox(r.left(), r.top(), r.width(), r.height(), "hog", float(s))
                    for r, s in zip(rects, scores, strict=True)
                ]
                break
        if len(boxes) > 1:
            best = max(b.score for b in boxes)
            boxes = [b for b in boxes if b.score >= RELATIVE_SCORE * best]
        return sorted(boxes, key=lambda b: -b.area)


class ViolaJonesDetector:
    """OpenCV's Haar cascade (Viola & Jones 2001; the dissertation's Appendix A)."""

    name = "viola-jones"
    retry_padded = True

    def detect(self, rgb: np.ndarray) -> list[FaceBox]:
        grey = cv2.equalizeHist(cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY))
        side = min(grey.shape)
        found = _cascade().detectMultiScale(
            grey, scaleFactor=1.1, minNeighbors=4, minSize=(max(24, side // 8),) * 2
        )
        boxes = [
            FaceBox(float(x), float(y), float(w), float(h), "viola-jones") for x, y, w, h in found
        ]
        return sorted(boxes, key=lambda b: -b.area)


def detect_faces(rgb: np.ndarray, method: str = "hog") -> list[FaceBox]:
    """All faces one detector (a registered name: image/registry.py) finds, largest first."""
    return detector(method).detect(rgb)


def _detect_padded(rgb: np.ndarray, method: str) -> list[FaceBox]:
    h, w = rgb.shape[:2]
    pad = int(PAD_FRACTION * max(h, w))
    padded = cv2.copyMakeBorder(rgb, pad, pad, pad, pad, cv2.BORDER_REPLICATE)
    boxes = []
    for b in detect_faces(padded, method):
        x0, y0 = max(b.x - pad, 0.0), max(b.y - pad, 0.0)
        x1, y1 = min(b.x + b.width - pad, w), min(b.y + b.height - pad, h)
        if x1 - x0 > 0.3 * b.width and y1 - y0 > 0.3 * b.height:
            boxes.append(FaceBox(x0, y0, x1 - x0, y1 - y0, f"{method}+padding", b.score))
    return boxes


def parse_face_box(text: str) -> str | tuple[float, float, float, float]:
    """``--face-box``: "full" or "x,y,w,h" in pixels."""
    if text.strip().lower() == "full":
        return "full"
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 4 or values[2] <= 0 or values[3] <= 0:
        raise FacesetError(f"--face-box takes 'full' or x,y,w,h with w, h > 0; got {text!r}")
    return values


@dataclass(frozen=True)
class Detection:
    """The face chosen in an image, the other candidates, and what to tell the user."""

    box: FaceBox
    candidates: tuple[FaceBox, ...]
    message: str | None


def find_face(
    rgb: np.ndarray,
    method: str = "hog",
    face_index: int | None = None,
    face_box: str | tuple[float, float, float, float] | None = None,
) -> Detection:
    """The face to fit: the largest one (or ``face_index``), with fallbacks for tight crops.

    ``face_box`` skips detection: "full" (the whole image) or (x, y, w, h).
    """
    h, w = rgb.shape[:2]
    if face_box == "full":
        box = FaceBox(0.0, 0.0, float(w), float(h), "full image")
        return Detection(box, (box,), None)
    if face_box is not None:
        x, y, bw, bh = face_box
        if x < 0 or y < 0 or x + bw > w or y + bh > h:
            raise FacesetError(
                f"--face-box {x:g},{y:g},{bw:g},{bh:g} lies outside the {w}x{h} image"
            )
        box = FaceBox(float(x), float(y), float(bw), float(bh), "given")
        return Detection(box, (box,), None)
    check_detector(method)
    order = [method] + [m for m in BUILT_IN if m != method]
    attempts = []
    for m in order:
        attempts.append(lambda m=m: detect_faces(rgb, m))
        if getattr(detector(m), "retry_padded", True):
            attempts.append(lambda m=m: _detect_padded(rgb, m))
    candidates: list[FaceBox] = []
    for attempt in attempts:
        candidates = attempt()
        if candidates:
            break
    if not candidates:
        raise NoFaceError(
            "no face found (tried HOG, Viola-Jones and the CNN detector, with and without "
            "padding); for a tight face crop pass --face-box full, or give the box as "
            "--face-box x,y,w,h"
        )
    index = 0 if face_index is None else face_index
    if not 0 <= index < len(candidates):
        raise FacesetError(
            f"--face {index}: the image has {len(candidates)} face(s), numbered 0 to "
            f"{len(candidates) - 1} from the largest"
        )
    box = candidates[index]
    message = None
    if len(candidates) > 1:
        which = "the largest" if face_index is None else f"number {index}"
        listing = "; ".join(
            f"{i}: {int(c.width)}x{int(c.height)} at ({int(c.x)}, {int(c.y)})"
            for i, c in enumerate(candidates)
        )
        message = (
            f"{len(candidates)} faces found ({listing}); using {which} "
            "(pick another with --face INDEX)"
        )
    return Detection(box, tuple(candidates), message)
