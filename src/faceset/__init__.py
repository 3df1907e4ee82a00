"""faceset: one face photo in, a large labelled face dataset out.

The pipeline (see DESIGN.md): detect the face and its landmarks, fit a 3D morphable model,
map the photo onto the fitted face, and render it under many poses, lights and expressions.
"""

__version__ = "0.1.0"
