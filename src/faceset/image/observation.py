"""What the photo shows of the face before any model is fitted: the face box, the 68
landmarks and whose markup they are (reconstruct/observe.py makes one)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .box import FaceBox
from .io import check_image
from .registry import landmarker_markup, landmarker_names

__all__ = ["Observation", "markup_of"]


def markup_of(source: str) -> str:
    """The markup of points marked by ``source``: a registered landmarker's own (a surface
    markup such as MediaPipe's face mesh), else (dlib, a file) the iBUG markup."""
    return landmarker_markup(source) if source in landmarker_names() else "ibug"


@dataclass(frozen=True)
class Observation:
    """A photo and its face: ``landmarks`` (68, 2) pixels inside ``box``; ``source`` is who
    marked them (a landmarker's name, or ``"file"``), ``markup`` which model vertices they
    are (``"ibug"``: sliding jaw points; else a surface markup named in the model's data
    file, image/registry.py). ``messages`` are the notes for the user (several faces, a
    fallback), ``seconds`` the time detection and landmarking took."""

    photo: np.ndarray  # (H, W, 3) RGB uint8
    box: FaceBox
    landmarks: np.ndarray  # (68, 2) float64
    source: str
    markup: str
    messages: tuple[str, ...] = ()
    seconds: float = 0.0
    candidates: tuple[FaceBox, ...] = ()  # every face found, largest first

    @classmethod
    def given(cls, photo: np.ndarray, landmarks, source: str = "file") -> Observation:
        """A photo with landmarks someone gave (a file, the web page's editor): the box is
        their bounds; ``source`` the name of a landmarker with a surface markup (MediaPipe's
        face mesh: ``"mediapipe"``, ``"facemesh"``) marks its points, anything else the iBUG
        markup."""
        rgb = check_image(photo)
        points = np.asarray(landmarks, dtype=np.float64)
        lo, hi = points.min(axis=0), points.max(axis=0)
        box = FaceBox(lo[0], lo[1], hi[0] - lo[0], hi[1] - lo[1], "landmarks")
        markup = markup_of(source)
        return cls(
            rgb, box, points, "file" if markup == "ibug" else source, markup, candidates=(box,)
        )

    @property
    def image_size(self) -> tuple[int, int]:
        """(width, height)."""
        return self.photo.shape[1], self.photo.shape[0]
