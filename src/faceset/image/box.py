"""A face rectangle: what a detector finds and a landmarker reads the face in."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["FaceBox"]


@dataclass(frozen=True)
class FaceBox:
    """A face rectangle in pixels (x, y: top-left corner) and how it was found."""

    x: float
    y: float
    width: float
    height: float
    method: str = "hog"
    score: float = 0.0

    @property
    def area(self) -> float:
        return self.width * self.height
