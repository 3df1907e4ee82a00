"""What the reconstructions of one observed photo share: the work on the photo and its
landmarks alone, made for its first fit and kept for the next.

Several fits of one photo (``faceset make``'s spec ``fits``: the Differential Evolution seeds
differ, the observation does not) texture and score the same pixels at the same landmarks, so
these do not depend on the fit:

- what the texture reads of the photo alone (texture/extract.py ``read_photo_alone``: the
  person segmentation and the glasses frame), for each copy of the photo it is sampled from
  (texture_photo.py: the photo shrunk by k; a fit of another face size may take another k);
- the photo's own face descriptor, which the fidelity of ``fit.json`` compares the
  re-render's with (texture/fidelity.py ``photo_descriptor``).

A :class:`SharedWork` belongs to one :class:`~faceset.image.observation.Observation` (the same
object: the photo and the landmarks every fit of it reads); it holds the person probability of
each copy (photo-sized float32) for as long as it is kept.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..image.observation import Observation

__all__ = ["SharedWork"]


@dataclass(eq=False)
class SharedWork:
    """The fit-independent work on ``observation``'s photo, each piece made on first use."""

    observation: Observation
    _readings: dict = field(default_factory=dict, repr=False)  # (k, glasses) -> PhotoReading
    _descriptor: np.ndarray | None = field(default=None, repr=False)

    def reading(self, copy: np.ndarray, landmarks: np.ndarray, factor: int, glasses: bool):
        """``read_photo_alone`` of ``copy``, the photo shrunk by ``factor`` (texture_photo.py)
        with the landmarks mapped to it, segmented, glasses looked for where ``glasses``."""
        from ..texture.extract import read_photo_alone

        key = (int(factor), bool(glasses))
        if key not in self._readings:
            self._readings[key] = read_photo_alone(copy, landmarks, glasses=glasses)
        return self._readings[key]

    def descriptor(self) -> np.ndarray:
        """The photo's own face descriptor at its landmarks (texture/fidelity.py)."""
        from ..texture.fidelity import photo_descriptor

        if self._descriptor is None:
            self._descriptor = photo_descriptor(self.observation.photo, self.observation.landmarks)
        return self._descriptor

    def check(self, observation: Observation) -> None:
        """Raise ValueError unless this is the work on ``observation`` (the same object)."""
        if observation is not self.observation:
            raise ValueError("shared work of another observation: one SharedWork per photo")
