"""Reading and writing images: RGB uint8 at the edges, atomic writes.

Reading goes through Pillow, which reads the header before decoding: an image that declares
more than ``MAX_PIXELS`` is refused before any memory is spent on it (decompression bombs),
EXIF orientation is applied (a sideways phone photo comes out upright), and grayscale, 16-bit,
palette, CMYK and alpha images all become 8-bit RGB (alpha composited over white). OpenCV's
BGR order is converted once, here, when writing.
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import cv2
import numpy as np
from PIL import Image, ImageOps, UnidentifiedImageError

from ..atomic import atomic_path
from ..errors import FacesetError

MAX_PIXELS = 50_000_000
MIN_SIDE = 32


class ImageError(FacesetError):
    """An input image cannot be used (unreadable, not an image, too small or too large)."""


def _to_rgb(image: Image.Image) -> np.ndarray:
    mode = image.mode
    if mode in ("I;16", "I;16B", "I;16L", "I"):
        values = np.asarray(image, dtype=np.float64)
        top = 65535.0 if mode.startswith("I;16") or values.max() > 255 else 255.0
        grey = np.clip(np.rint(values / top * 255.0), 0, 255).astype(np.uint8)
        return np.repeat(grey[:, :, None], 3, axis=2)
    if mode == "F":
        values = np.asarray(image, dtype=np.float64)
        lo, hi = np.nanmin(values), np.nanmax(values)
        grey = np.rint((values - lo) / max(hi - lo, 1e-12) * 255.0).astype(np.uint8)
        return np.repeat(grey[:, :, None], 3, axis=2)
    if mode in ("RGBA", "LA", "PA") or (mode == "P" and "transparency" in image.info):
        rgba = image.convert("RGBA")
        white = Image.new("RGBA", rgba.size, (255, 255, 255, 255))
        return np.asarray(Image.alpha_composite(white, rgba).convert("RGB"))
    return np.asarray(image.convert("RGB"))


def read_image(path: str | os.PathLike) -> np.ndarray:
    """An image file as upright RGB uint8 (H, W, 3); a clear :class:`ImageError` otherwise."""
    path = Path(path)
    if not path.is_file():
        raise ImageError(f"{path}: no such file")
    if path.stat().st_size == 0:
        raise ImageError(f"{path}: the file is empty")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", Image.DecompressionBombWarning)
            with Image.open(path) as image:
                width, height = image.size
                if width * height > MAX_PIXELS:
                    raise ImageError(
                        f"{path}: the image declares {width}x{height} pixels "
                        f"({width * height / 1e6:.0f} MP), more than the "
                        f"{MAX_PIXELS / 1e6:.0f} MP limit; downscale it first"
                    )
                image.load()
                upright = ImageOps.exif_transpose(image)
                rgb = _to_rgb(upright)
    except ImageError:
        raise
    except (Image.DecompressionBombError, Image.DecompressionBombWarning):
        raise ImageError(
            f"{path}: the image declares too many pixels to decode safely (over "
            f"{MAX_PIXELS / 1e6:.0f} MP); downscale it first"
        ) from None
    except UnidentifiedImageError:
        raise ImageError(f"{path}: not an image in a format faceset can read") from None
    except (OSError, ValueError, SyntaxError) as exc:
        raise ImageError(f"{path}: cannot decode the image ({exc}); is it truncated?") from None
    return check_image(rgb, str(path))


def check_image(rgb: np.ndarray, name: str = "image") -> np.ndarray:
    """Validate an in-memory image: RGB uint8 of at least ``MIN_SIDE`` pixels a side."""
    rgb = np.asarray(rgb)
    if rgb.ndim == 2:
        rgb = np.repeat(rgb[:, :, None], 3, axis=2)
    if rgb.ndim != 3 or rgb.shape[2] not in (3, 4):
        raise ImageError(f"{name}: expected an RGB image, got an array of shape {rgb.shape}")
    rgb = rgb[:, :, :3]
    if rgb.dtype != np.uint8:
        rgb = to_uint8(rgb)
    h, w = rgb.shape[:2]
    if min(h, w) < MIN_SIDE:
        raise ImageError(
            f"{name}: the image is {w}x{h} pixels; a face needs at least {MIN_SIDE} a side"
        )
    return np.ascontiguousarray(rgb)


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
    if suffix in (".jpg", ".jpeg"):
        params = [cv2.IMWRITE_JPEG_QUALITY, int(jpeg_quality)]
    else:  # fast PNG (bench/make.py): the "up" filter and Huffman coding alone, about half
        # the time of level 1 (adaptive filters, run lengths) for slightly larger files
        params = [
            cv2.IMWRITE_PNG_COMPRESSION,
            1,
            cv2.IMWRITE_PNG_FILTER,
            cv2.IMWRITE_PNG_FILTER_UP,
            cv2.IMWRITE_PNG_STRATEGY,
            cv2.IMWRITE_PNG_STRATEGY_HUFFMAN_ONLY,
        ]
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
