"""faceset: one face photo in, a large labelled face dataset out.

The pipeline (see docs/design.md): detect the face and its landmarks, fit a 3D morphable
model, map the photo onto the fitted face, and render it under many poses, lights and
expressions.

    >>> import faceset
    >>> result = faceset.fit("photo.jpg")                 # doctest: +SKIP
    >>> result.pose.yaw, result.nme                        # doctest: +SKIP
"""

from __future__ import annotations

__version__ = "0.1.0"


def fit(image, model=None, landmarks=None, progress=None, **options):
    """Fit a morphable model to one photo (a path or an RGB array) and return a
    :class:`faceset.fitting.FitResult`.

    ``model`` is a :class:`~faceset.model.MorphableModel`, a model name or path (default: the
    model store's default); ``landmarks`` (68, 2) skips detection; further keyword arguments
    are :class:`~faceset.fitting.FitOptions` fields (``optimizer="lm"``, ``shape_modes=40``...).
    """
    from .fitting.pipeline import FitOptions, Fitter
    from .model.morphable import MorphableModel
    from .model.store import load_model

    if not isinstance(model, MorphableModel):
        model = load_model(model)
    return Fitter(model, FitOptions(**options)).fit(image, landmarks, progress)
