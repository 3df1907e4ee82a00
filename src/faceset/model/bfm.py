"""Basel Face Model loaders: BFM 2009 (``01_MorphableModel.mat``) and BFM 2017/2019 (``.h5``).

Both store PCA models of shape and colour, S = mu + U diag(sigma) alpha (eq 3.4), in
millimetres with RGB per vertex; they are converted to centimetres with sigma folded into the
basis, so coefficients are ~N(0, 1) as everywhere in faceset.

- BFM 2009: ``shapeMU`` (3N, 1), ``shapePC`` (3N, K), ``shapeEV`` (K, 1) standard deviations,
  ``texMU``, ``texPC``, ``texEV`` likewise in 0-255, ``tl`` (T, 3) 1-based triangles.
- BFM 2017/2019: groups ``shape``, ``color`` and optionally ``expression``, each with
  ``model/mean`` (3N,), ``model/pcaBasis`` (3N, K) orthonormal columns and
  ``model/pcaVariance`` (K,); the mesh in ``shape/representer/points`` (3, N) and ``cells``
  (3, T), colour in [0, 1]. The expression modes are a PCA too, so their weights are ~N(0, 1).

Neither has UVs: a cylindrical unwrap (u from the angle around the vertical axis, v from
height) is made so textures work. Neither has the 68-point markup; pass ``landmarks`` (68 vertex
indices, e.g. from a text file) to fit photos with it.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..errors import ModelFormatError
from .checks import check_model
from .mesh import orient_outward
from .morphable import MorphableModel

MM_PER_CM = 10.0


def cylindrical_uv(vertices: np.ndarray) -> np.ndarray:
    """Per-vertex texture coordinates of a cylindrical unwrap around the +y axis, with the
    face (+z) at u = 0.5 and the seam at the back."""
    v = np.asarray(vertices, dtype=np.float64)
    centred = v - (v.min(axis=0) + v.max(axis=0)) / 2
    u = 0.5 + np.arctan2(centred[:, 0], centred[:, 2]) / (2 * np.pi)
    height = v[:, 1]
    vv = (height - height.min()) / max(np.ptp(height), 1e-9)
    return np.stack([u, vv], axis=1).astype(np.float32)


def _modes(basis: np.ndarray, sigma: np.ndarray, scale: float) -> np.ndarray:
    """(3N, K) basis columns times sigma, as (K, N, 3) deltas divided by ``scale``."""
    k = basis.shape[1]
    deltas = (basis * sigma[None, :]).T.reshape(k, -1, 3) / scale
    return deltas.astype(np.float32)


def _assemble(name, mean, shape_basis, triangles, colour_mean, colour_basis, landmarks, **extra):
    triangles = orient_outward(mean, triangles.astype(np.int32))
    lm = None if landmarks is None else np.asarray(landmarks, dtype=np.int32).ravel()
    if lm is not None and len(lm) != 68:
        raise ModelFormatError(f"landmarks must list 68 vertex indices, got {len(lm)}")
    return MorphableModel(
        name=name,
        mean=mean.astype(np.float32),
        shape_basis=shape_basis,
        triangles=triangles,
        colour_mean=np.clip(colour_mean, 0, 1).astype(np.float32),
        colour_basis=colour_basis,
        uv=cylindrical_uv(mean),
        triangle_uv=triangles,
        landmarks=lm,
        regions={"face": np.arange(len(mean), dtype=np.int32)},
        **extra,
    )


def load_bfm2009(path: str | os.PathLike, landmarks=None, name: str = "bfm2009") -> MorphableModel:
    """Load ``01_MorphableModel.mat`` of the Basel Face Model 2009."""
    import scipy.io

    path = Path(path)
    try:
        data = scipy.io.loadmat(path)
    except (OSError, ValueError, NotImplementedError) as exc:
        raise ModelFormatError(f"cannot read {path} as a BFM 2009 .mat file: {exc}") from None
    needed = ("shapeMU", "shapePC", "shapeEV", "texMU", "texPC", "texEV", "tl")
    missing = [k for k in needed if k not in data]
    if missing:
        raise ModelFormatError(f"{path} is not a BFM 2009 model: missing {', '.join(missing)}")
    try:
        arrays = {k: np.asarray(data[k], dtype=np.float64) for k in needed}
        mean = arrays["shapeMU"].reshape(-1, 3) / MM_PER_CM
        model = _assemble(
            name,
            mean,
            _modes(arrays["shapePC"], arrays["shapeEV"].ravel(), MM_PER_CM),
            arrays["tl"].astype(np.int64) - 1,
            arrays["texMU"].reshape(-1, 3) / 255.0,
            _modes(arrays["texPC"], arrays["texEV"].ravel(), 255.0),
            landmarks,
        )
    except ModelFormatError as exc:
        raise ModelFormatError(f"{path}: {exc}") from None
    except (ValueError, TypeError, IndexError) as exc:
        raise ModelFormatError(f"{path}: not a BFM 2009 layout ({exc})") from None
    check_model(model, path)
    return model


def load_bfm_h5(path: str | os.PathLike, landmarks=None, name: str | None = None):
    """Load a BFM 2017 / 2019 ``.h5`` model (shape, colour and expression PCA)."""
    try:
        import h5py
    except ImportError:
        raise ModelFormatError(
            f"{path}: reading .h5 models needs h5py: pip install 'faceset[bfm]'"
        ) from None

    path = Path(path)
    try:
        fh = h5py.File(path, "r")
    except (OSError, ValueError) as exc:
        raise ModelFormatError(f"cannot read {path} as an HDF5 model: {exc}") from None
    with fh:

        def pca(group: str, scale: float):
            g = fh[group]["model"]
            mean = np.asarray(g["mean"], dtype=np.float64).reshape(-1, 3) / scale
            sigma = np.sqrt(np.maximum(np.asarray(g["pcaVariance"], dtype=np.float64), 0))
            return mean, _modes(np.asarray(g["pcaBasis"], dtype=np.float64), sigma, scale)

        try:
            mean, shape_basis = pca("shape", MM_PER_CM)
            colour_mean, colour_basis = pca("color", 1.0)
            cells = np.asarray(fh["shape/representer/cells"]).T
            expression = {}
            if "expression" in fh:
                expr_mean, expr_basis = pca("expression", MM_PER_CM)
                mean = mean + expr_mean  # BFM 2017 keeps the neutral offset in the expression mean
                expression = {
                    "expression_basis": expr_basis,
                    "expression_names": tuple(f"pca{i:02d}" for i in range(len(expr_basis))),
                }
        except KeyError as exc:
            raise ModelFormatError(f"{path} is not a BFM 2017/2019 model: {exc}") from None
        except (ValueError, TypeError, IndexError, AttributeError, OSError) as exc:
            raise ModelFormatError(f"{path}: not a BFM 2017/2019 layout ({exc})") from None
    try:
        model = _assemble(
            name or path.stem,
            mean,
            shape_basis,
            cells,
            colour_mean,
            colour_basis,
            landmarks,
            **expression,
        )
    except ModelFormatError as exc:
        raise ModelFormatError(f"{path}: {exc}") from None
    except (ValueError, TypeError, IndexError) as exc:
        raise ModelFormatError(f"{path}: not a BFM 2017/2019 layout ({exc})") from None
    check_model(model, path)
    return model
