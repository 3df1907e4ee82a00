"""Face detectors and landmarkers by name: the one place where ``--detector`` and
``--landmarker`` (and the web page's and validate's choices) become objects.

A detector is a class with a ``name`` and ``detect(rgb) -> list[FaceBox]`` (every face it
finds, largest first); a landmarker a class with a ``name``, a ``markup`` and
``landmarks(rgb, box) -> (68, 2) | None`` (None: it found no face in the box). The markup says
which model vertices the points are: ``"ibug"``, the 68-point iBUG markup whose jaw points lie
on the visible outline (they slide over the mesh as the head turns: fitting/landmarks.py), or
the name of a surface markup whose 68 vertices the model's data file lists (model/data/,
``landmark_vertices``: MediaPipe's face mesh puts its jaw points on the face oval).

The built-in ones are named here by module path, imported on first use (dlib, OpenCV's
cascade and mediapipe load only when asked for); a plug-in registers its class::

    from faceset.image.registry import register_landmarker

    @register_landmarker("mine")
    class MyLandmarker:
        name, markup = "mine", "ibug"

        def landmarks(self, rgb, box):
            ...
"""

from __future__ import annotations

import functools
import importlib
from typing import Protocol

import numpy as np

from ..errors import ParameterError
from .box import FaceBox

__all__ = [
    "Detector",
    "check_detector",
    "check_landmarker",
    "Landmarker",
    "detector",
    "detector_names",
    "landmarker",
    "landmarker_markup",
    "landmarker_names",
    "register_detector",
    "register_landmarker",
]


class Detector(Protocol):
    name: str

    def detect(self, rgb: np.ndarray) -> list[FaceBox]:
        """Every face found in an RGB uint8 image, largest first."""


class Landmarker(Protocol):
    name: str
    markup: str  # "ibug" (sliding jaw) or a surface markup of the model's data file

    def landmarks(self, rgb: np.ndarray, box: FaceBox) -> np.ndarray | None:
        """The 68 (x, y) points of the face in ``box``; None when there is no face in it."""


# name -> a class, or "module:Class" of a built-in (imported on first use)
_DETECTORS: dict[str, type | str] = {
    "hog": "faceset.image.detect:HogDetector",
    "viola-jones": "faceset.image.detect:ViolaJonesDetector",
    "cnn": "faceset.image.detect:CnnDetector",
}
_LANDMARKERS: dict[str, type | str] = {
    "dlib": "faceset.image.landmarks:DlibLandmarker",
    "mediapipe": "faceset.image.mesh:MediaPipeLandmarker",
    "facemesh": "faceset.image.facemesh:FaceMeshLandmarker",
}


def register_detector(name: str):
    """Class decorator: make ``name`` a detector (``--detector name``)."""

    def register(cls: type) -> type:
        _DETECTORS[name] = cls
        _instance.cache_clear()
        return cls

    return register


def register_landmarker(name: str):
    """Class decorator: make ``name`` a landmarker (``--landmarker name``)."""

    def register(cls: type) -> type:
        _LANDMARKERS[name] = cls
        _instance.cache_clear()
        return cls

    return register


def detector_names() -> tuple[str, ...]:
    return tuple(_DETECTORS)


def landmarker_names() -> tuple[str, ...]:
    return tuple(_LANDMARKERS)


def _resolve(entry: type | str) -> type:
    if isinstance(entry, str):
        module, _, cls = entry.partition(":")
        return getattr(importlib.import_module(module), cls)
    return entry


@functools.cache
def _instance(kind: str, name: str):
    table = _DETECTORS if kind == "detector" else _LANDMARKERS
    return _resolve(table[name])()


def check_detector(name: str) -> str:
    """``name`` when it is a registered detector, else a ParameterError listing them."""
    if name not in _DETECTORS:
        raise ParameterError(
            f"unknown detector {name!r}: the registered ones are {', '.join(_DETECTORS)}"
        )
    return name


def check_landmarker(name: str) -> str:
    """``name`` when it is a registered landmarker, else a ParameterError listing them."""
    if name not in _LANDMARKERS:
        raise ParameterError(
            f"unknown landmarker {name!r}: the registered ones are {', '.join(_LANDMARKERS)}"
        )
    return name


def detector(name: str) -> Detector:
    """The detector registered as ``name`` (one instance per name)."""
    return _instance("detector", check_detector(name))


def landmarker_markup(name: str) -> str:
    """The markup of the landmarker registered as ``name`` (``"ibug"`` or a surface markup),
    read from its class: nothing is loaded."""
    return _resolve(_LANDMARKERS[check_landmarker(name)]).markup


def landmarker(name: str) -> Landmarker:
    """The landmarker registered as ``name`` (one instance per name)."""
    return _instance("landmarker", check_landmarker(name))
