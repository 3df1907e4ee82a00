"""Where dlib's trained models (the shape predictor, the CNN face detector, the face
recogniser) are found: the ``face_recognition_models`` package's folder."""

from __future__ import annotations

import importlib.util
from pathlib import Path

from ..errors import FacesetError

__all__ = ["models_folder"]


def models_folder() -> Path:
    # face_recognition_models imports pkg_resources, gone from setuptools 82+: locate the
    # package folder without importing it.
    spec = importlib.util.find_spec("face_recognition_models")
    if spec is None or spec.origin is None:
        raise FacesetError("the face_recognition_models package is missing: pip install it")
    return Path(spec.origin).parent / "models"
