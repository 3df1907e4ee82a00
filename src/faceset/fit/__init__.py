"""Fitting the morphable model to a photo: optimizers, cost functions, the staged pipeline."""
