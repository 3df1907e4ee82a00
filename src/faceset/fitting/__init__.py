"""Fitting the morphable model to a photo: optimizers, cost functions, the staged pipeline.

(The package is ``fitting`` rather than DESIGN.md's ``fit`` so that ``faceset.fit(photo)``
can be the one-call API: a subpackage named ``fit`` would shadow that function.)
"""

from .pipeline import FitOptions, FitResult, Fitter

__all__ = ["FitOptions", "FitResult", "Fitter"]
