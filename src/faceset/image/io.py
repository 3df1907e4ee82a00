"""Writing images: RGB at the edges (OpenCV's BGR is converted here, once), atomic files."""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np

from ..atomic import atomic_path


def to_uint8(image: np.ndarray) -> np.ndarray:
    """A float image in [0, 1] (or uint8 already) as uint8, rounded and clipped."""
    if image.dtype == np.uint8:
        return image
    return np.clip(np.rint(np.asarray(image, dtype=np.float32) * 255.0), 0, 255).astype(np.uint8)


def encode_image(image: np.ndarray, suffix: str = ".png", jpeg_quality: int = 95) -> bytes:
    """Encode an RGB (H, W, 3) or grey (H, W) image as PNG or JPEG bytes."""
    pixels = to_uint8(image)
    if pixels.ndim == 3:
        pixels = cv2.cvtColor(pixels, cv2.COLOR_RGB2BGR)
    params = [cv2.IMWRITE_JPEG_QUALITY, int(jpeg_quality)] if suffix in (".jpg", ".jpeg") else []
    ok, data = cv2.imencode(suffix, pixels, params)
    if not ok:
        raise ValueError(f"cannot encode an image as {suffix}")
    return data.tobytes()


def write_image(path: str | os.PathLike, image: np.ndarray, jpeg_quality: int = 95) -> Path:
    """Write an RGB image atomically; the format follows the suffix (.png, .jpg)."""
    path = Path(path)
    data = encode_image(image, path.suffix.lower(), jpeg_quality)
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return path
