"""Compilation options shared by the numba kernels.

- ``error_model="numpy"``: division by zero gives inf/nan instead of raising, which removes
  a branch from every division in the inner loops (the kernels guard their divisions).
- ``fastmath``: reassociation, contraction (FMA), reciprocal and approximate functions, and
  no signed zeros; deliberately *not* ``nnan``/``ninf``, since z-buffers start at +inf.

Note for development: numba's on-disk cache (``cache=True``) keys a kernel on its own file
only; after editing a kernel that others call (``rasterize_into``, ``shading_terms_into``,
``bilinear_into``), delete the ``__pycache__`` folders (``find src -name '*.nb?' -delete``).
"""

KERNEL_OPTIONS = {
    "error_model": "numpy",
    "fastmath": {"reassoc", "contract", "arcp", "afn", "nsz"},
}
