"""Image degradations for robustness training: Gaussian blur, down-scaling, Gaussian noise and
JPEG compression, applied in that order (the order of a camera pipeline: optics, resolution,
sensor noise, compression), each drawn per image from the spec's ranges."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..image.io import to_uint8
from .spec import Degradation


@dataclass(frozen=True)
class Applied:
    """The degradation values drawn for one image (its labels)."""

    blur: float = 0.0
    noise: float = 0.0
    jpeg: int | None = None
    downscale: float = 1.0


def draw(degradation: Degradation, rng: np.random.Generator) -> Applied:
    """One image's values, uniform within each range."""
    jpeg = None if degradation.jpeg is None else int(round(rng.uniform(*degradation.jpeg)))
    return Applied(
        blur=round(float(rng.uniform(*degradation.blur)), 4),
        noise=round(float(rng.uniform(*degradation.noise)), 5),
        jpeg=jpeg,
        downscale=round(float(rng.uniform(*degradation.downscale)), 4),
    )


def degrade(image: np.ndarray, applied: Applied, rng: np.random.Generator) -> np.ndarray:
    """The float RGB ``image`` (H, W, 3) degraded as ``applied`` says (same size)."""
    h, w = image.shape[:2]
    out = image
    if applied.blur > 0:
        out = cv2.GaussianBlur(out, (0, 0), applied.blur)
    if applied.downscale > 1:
        small = (max(1, round(w / applied.downscale)), max(1, round(h / applied.downscale)))
        out = cv2.resize(
            cv2.resize(out, small, interpolation=cv2.INTER_AREA),
            (w, h),
            interpolation=cv2.INTER_LINEAR,
        )
    if applied.noise > 0:
        out = out + rng.normal(0.0, applied.noise, out.shape).astype(np.float32)
    out = np.clip(out, 0.0, 1.0)
    if applied.jpeg is not None:
        ok, data = cv2.imencode(".jpg", to_uint8(out), [cv2.IMWRITE_JPEG_QUALITY, applied.jpeg])
        out = cv2.imdecode(data, cv2.IMREAD_UNCHANGED).astype(np.float32) / 255.0
    return out.astype(np.float32)
