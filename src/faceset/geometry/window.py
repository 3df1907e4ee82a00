"""A window of a camera's image, drawn at a scale: the camera that renders just that window
(a crop, a display-size copy), the photo's pixels and points in it."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import cv2
import numpy as np

if TYPE_CHECKING:
    from ..scene import Camera


@dataclass(frozen=True)
class ImageWindow:
    """A window (x0, y0, x1, y1) of an image in pixels (x1, y1 exclusive), drawn ``scale``
    times its size.

    A drawn pixel j covers the image's [x0 + j / s, x0 + (j + 1) / s), so an image point x
    (pixel centres at integers) lands at j = (x - x0 + 0.5) s - 0.5; the camera drawing the
    window has focal f s and principal point (c - x0 + 0.5) s - 0.5 (c the image camera's)."""

    x0: int
    y0: int
    x1: int
    y1: int
    scale: float

    @classmethod
    def fitting(cls, x0: int, y0: int, x1: int, y1: int, size: int) -> ImageWindow:
        """The window shown at most ``size`` px on its long side (never enlarged)."""
        return cls(x0, y0, x1, y1, min(1.0, size / max(x1 - x0, y1 - y0)))

    @property
    def shape(self) -> tuple[int, int]:
        """(height, width) of the drawn window."""
        height = max(1, int(round((self.y1 - self.y0) * self.scale)))
        return height, max(1, int(round((self.x1 - self.x0) * self.scale)))

    def points(self, xy: np.ndarray) -> np.ndarray:
        """Image points (..., 2) in the drawn window's pixels."""
        return (np.asarray(xy, float) - (self.x0, self.y0) + 0.5) * self.scale - 0.5

    def camera(self, camera: Camera) -> Camera:
        """The camera that draws the window of what ``camera`` sees."""
        cx, cy = camera.center
        height, width = self.shape
        return camera.replace(
            width=width,
            height=height,
            focal=camera.focal * self.scale,
            principal_point=tuple(self.points((cx, cy))),
        )

    def photo(self, photo: np.ndarray) -> np.ndarray:
        """The window of ``photo`` at the drawn size (area-averaged where it shrinks)."""
        part = photo[self.y0 : self.y1, self.x0 : self.x1]
        height, width = self.shape
        if part.shape[:2] == (height, width):
            return part
        return cv2.resize(part, (width, height), interpolation=cv2.INTER_AREA)

    @classmethod
    def around(cls, xy: np.ndarray, shape: tuple[int, int], margin: int) -> ImageWindow:
        """The window at scale 1 holding the points ``xy`` (N, 2) with ``margin`` px around
        them, within an image of ``shape`` (height, width)."""
        low = np.floor(np.nanmin(xy, axis=0)).astype(int) - margin
        high = np.ceil(np.nanmax(xy, axis=0)).astype(int) + margin + 1
        x0, y0 = max(0, int(low[0])), max(0, int(low[1]))
        x1, y1 = min(shape[1], int(high[0])), min(shape[0], int(high[1]))
        return cls(x0, y0, max(x1, x0 + 1), max(y1, y0 + 1), 1.0)
