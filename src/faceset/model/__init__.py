"""Morphable models: the model itself, its loaders, the model store and a synthetic head."""

from .morphable import MorphableModel
from .npz import load_npz, save_npz
from .store import describe, install, list_models, load_model, locate
from .synthetic import synthetic_model

__all__ = [
    "MorphableModel",
    "describe",
    "install",
    "list_models",
    "load_model",
    "load_npz",
    "locate",
    "save_npz",
    "synthetic_model",
]
