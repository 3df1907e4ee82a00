"""The person against the background: MediaPipe's selfie segmentation (a small convolutional
network run on the photo scaled to 256 x 256, Bazarevsky et al. 2020, "Real-time on-device
person segmentation"; its model ships inside the ``mediapipe==0.10.14`` wheel, nothing is
downloaded). It is an optional dependency: without mediapipe :func:`person_probability`
returns None and the head region falls back to the colour model alone (segment.py).

The network knows people from backgrounds, which a colour model seeded by the fit does not
where the wall is the colour of skin or hair; it does not separate a person's head from the
clothes (segment.py and clothing.py do that) nor one person from the next (the fitted head's
silhouette seeds the region, so a second person is left out with the background).
"""

from __future__ import annotations

import atexit
import functools
import importlib.util

import numpy as np

from ..native_stderr import quiet_native_stderr
from ..released_import import import_released

NETWORK = "mediapipe-selfie"
FALLBACK = "colour"  # the GrabCut colour model alone


def available() -> bool:
    """Whether mediapipe (and with it the selfie segmentation model) can be imported."""
    return importlib.util.find_spec("mediapipe") is not None


@functools.cache
def _segmenter():
    """The selfie segmentation graph (general model), or None where mediapipe is missing or
    does not bundle it."""
    if not available():
        return None
    try:
        with quiet_native_stderr():
            selfie_segmentation = import_released("mediapipe.python.solutions.selfie_segmentation")
            segmenter = selfie_segmentation.SelfieSegmentation(model_selection=0)
    except (ImportError, RuntimeError, FileNotFoundError, AttributeError):
        return None
    atexit.register(_close, segmenter)
    return segmenter


def _close(segmenter) -> None:
    with quiet_native_stderr():
        segmenter.close()


def person_probability(photo: np.ndarray) -> np.ndarray | None:
    """(H, W) float32 in [0, 1]: how likely each pixel of an RGB uint8 ``photo`` is the
    person (head, hair, body, clothes); None without mediapipe."""
    segmenter = _segmenter()
    if segmenter is None:
        return None
    rgb = np.ascontiguousarray(photo[..., :3], dtype=np.uint8)
    with quiet_native_stderr():
        mask = segmenter.process(rgb).segmentation_mask
    if mask is None:
        return None
    return np.clip(np.asarray(mask, np.float32), 0.0, 1.0)
