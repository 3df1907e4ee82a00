"""Fitting the morphable model to a photo: optimizers, cost functions, the staged pipeline.

(The package is ``fitting`` rather than DESIGN.md's ``fit`` so that ``faceset.fit(photo)``
can be the one-call API: a subpackage named ``fit`` would shadow that function.)
"""

__all__ = ["FitOptions", "FitResult", "Fitter", "StageRecord"]


def __getattr__(name: str):
    """The pipeline's names, imported on first use: rendering workers need the landmark
    contour (fitting/landmarks.py) but not the optimizers and scipy behind the pipeline."""
    if name in ("FitResult", "StageRecord"):
        from . import result

        return getattr(result, name)
    if name in __all__:
        from . import pipeline

        return getattr(pipeline, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
