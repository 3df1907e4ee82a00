"""Reading and writing images: RGB uint8 at the edges, atomic writes.

Reading goes through Pillow, which reads the header before decoding: an image that declares
more than ``MAX_DECODE_PIXELS`` is refused before any memory is spent on it (decompression
bombs); one above ``MAX_PIXELS`` is decoded (a JPEG at a reduced scale straight from its DCT
coefficients, Pillow's ``draft``) and downscaled to ``MAX_PIXELS`` with a
:class:`DownscaledWarning`, not refused. EXIF orientation is applied (a sideways phone photo
comes out upright), and grayscale, 16-bit, palette, CMYK and alpha images all become 8-bit RGB
(alpha composited over white). OpenCV's BGR order is converted once, here, when writing.
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import cv2
import numpy as np
from PIL import Image, UnidentifiedImageError

from ..atomic import atomic_path
from ..errors import FacesetError, FacesetWarning

MAX_PIXELS = 12_000_000  # kept at most (4000 x 3000); larger photos are downscaled to it
MAX_DECODE_PIXELS = 120_000_000  # declared by the header at most; larger ones are refused
MIN_SIDE = 32
# EXIF Orientation -> the transpose that makes the image upright (as ImageOps.exif_transpose)
_UPRIGHT = {
    2: Image.Transpose.FLIP_LEFT_RIGHT,
    3: Image.Transpose.ROTATE_180,
    4: Image.Transpose.FLIP_TOP_BOTTOM,
    5: Image.Transpose.TRANSPOSE,
    6: Image.Transpose.ROTATE_270,
    7: Image.Transpose.TRANSVERSE,
    8: Image.Transpose.ROTATE_90,
}


class ImageError(FacesetError):
    """An input image cannot be used (unreadable, not an image, too small or too large)."""


class DownscaledWarning(FacesetWarning):
    """A photo above ``MAX_PIXELS`` was downscaled on reading (the message says from what)."""


def kept_size(width: int, height: int) -> tuple[int, int]:
    """The size a ``width`` x ``height`` image is kept at: itself up to ``MAX_PIXELS``, else
    scaled by sqrt(MAX_PIXELS / (width height)), the aspect ratio kept."""
    if width * height <= MAX_PIXELS:
        return width, height
    scale = (MAX_PIXELS / (width * height)) ** 0.5
    return max(1, int(width * scale)), max(1, int(height * scale))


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


def _decode_bounded(image: Image.Image, path: Path) -> Image.Image:
    """Decode an opened image whose header declares at most ``MAX_DECODE_PIXELS``, upright
    and no larger than ``MAX_PIXELS`` (with a :class:`DownscaledWarning` when shrunk)."""
    width, height = image.size
    orientation = image.getexif().get(0x0112, 1)
    target = kept_size(width, height)
    if target != (width, height):
        if image.format == "JPEG":
            image.draft("RGB", target)  # decodes at 1/2, 1/4 or 1/8 scale, no smaller
        image.load()
        if image.mode.startswith("I;16"):
            image = image.convert("I")
        image = image.resize(target, Image.Resampling.BOX, reducing_gap=2.0)
        warnings.warn(
            f"{path.name}: {width}x{height} pixels ({width * height / 1e6:.0f} MP) is above "
            f"the {MAX_PIXELS / 1e6:.0f} MP kept; downscaled to {target[0]}x{target[1]}",
            DownscaledWarning,
            stacklevel=3,
        )
    else:
        image.load()
    if orientation in _UPRIGHT:
        image = image.transpose(_UPRIGHT[orientation])
    return image


def read_image(path: str | os.PathLike) -> np.ndarray:
    """An image file as upright RGB uint8 (H, W, 3), at most ``MAX_PIXELS``; a clear
    :class:`ImageError` otherwise. The header's size is checked before anything is decoded."""
    path = Path(path)
    if path.is_dir():
        raise ImageError(f"{path}: is a folder, not an image file")
    if not path.is_file():
        raise ImageError(f"{path}: no such file")
    if path.stat().st_size == 0:
        raise ImageError(f"{path}: the file is empty")
    try:
        with warnings.catch_warnings():
            # the size is checked below against MAX_DECODE_PIXELS; Pillow's own bound (an
            # error at twice Image.MAX_IMAGE_PIXELS) stays as a second guard
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            with Image.open(path) as image:
                width, height = image.size
                if width * height > MAX_DECODE_PIXELS:
                    raise ImageError(
                        f"{path}: the image declares {width}x{height} pixels "
                        f"({width * height / 1e6:.0f} MP), more than the "
                        f"{MAX_DECODE_PIXELS / 1e6:.0f} MP faceset decodes; downscale it first"
                    )
                rgb = _to_rgb(_decode_bounded(image, path))
    except ImageError:
        raise
    except Image.DecompressionBombError:
        raise ImageError(
            f"{path}: the image declares too many pixels to decode safely (over "
            f"{MAX_DECODE_PIXELS / 1e6:.0f} MP); downscale it first"
        ) from None
    except UnidentifiedImageError:
        raise ImageError(f"{path}: not an image in a format faceset can read") from None
    except MemoryError:
        raise ImageError(f"{path}: not enough memory to decode the image") from None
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


def to_float(image: np.ndarray) -> np.ndarray:
    """A uint8 image as float32 in [0, 1] (i / 255); a float image as it is."""
    return image.astype(np.float32) / 255.0 if image.dtype == np.uint8 else image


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
