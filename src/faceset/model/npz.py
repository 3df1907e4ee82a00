"""The faceset npz model format (a superset of the ICT Face Model Light npz).

Keys (N vertices, P polygons, U texture coordinates):

| key | shape | meaning |
|---|---|---|
| neutral | (N, 3) | mean shape, cm |
| identity | (K, N, 3) | shape modes with sigma folded in (coefficients ~N(0, 1)) |
| expression, expression_names | (E, N, 3), (E,) | blendshape deltas and names |
| faces, face_uv | (P, 4) | polygons (a triangle repeats its last index) and UV indices |
| uv | (U, 2) | texture coordinates |
| landmarks68 | (68,) | optional: vertex of each iBUG point |
| geometry_names, geometry_vertex_range | (R,), (R, 2) | optional contiguous parts |
| region_names, region_offsets, region_vertices | (R,), (R+1,), (M,) | optional parts |
| colour_mean, colour_basis | (N, 3), (Kc, N, 3) | optional colour model (RGB in [0, 1]) |
| name | () | optional model name |
"""

from __future__ import annotations

import os
import zipfile
from pathlib import Path

import numpy as np

from ..atomic import atomic_path
from ..errors import ModelFormatError
from .checks import check_layout, check_model, npz_members
from .mesh import pad_triangles, triangulate
from .morphable import MorphableModel

# The ICT Face Model Light's "narrow face area": its first 6,706 vertices (ICT-FaceKit README).
ICT_NARROW_FACE_VERTICES = 6706
ICT_VERTEX_COUNT = 26719

REQUIRED = ("neutral", "identity", "faces")


def _regions(data) -> dict[str, np.ndarray]:
    regions: dict[str, np.ndarray] = {}
    if "geometry_names" in data and "geometry_vertex_range" in data:
        for name, (start, stop) in zip(
            data["geometry_names"], data["geometry_vertex_range"], strict=True
        ):
            regions[str(name)] = np.arange(start, stop, dtype=np.int32)
    if "region_names" in data:
        offsets = data["region_offsets"]
        for i, name in enumerate(data["region_names"]):
            regions[str(name)] = data["region_vertices"][offsets[i] : offsets[i + 1]].astype(
                np.int32
            )
    if (
        "narrow_face" not in regions
        and len(data["neutral"]) == ICT_VERTEX_COUNT
        and "face" in regions
    ):
        regions["narrow_face"] = np.arange(ICT_NARROW_FACE_VERTICES, dtype=np.int32)
    return regions


# The layout of each array (letters: sizes that must agree across arrays; digits: fixed).
LAYOUT = {
    "neutral": "N3",
    "identity": "KN3",
    "expression": "EN3",
    "expression_names": "E",
    "faces": "P4",
    "face_uv": "P4",
    "uv": "U2",
    "colour_mean": "N3",
    "colour_basis": "CN3",
    "landmarks68": "L",
}


def load_npz(path: str | os.PathLike, name: str | None = None) -> MorphableModel:
    """Load a faceset / ICT npz model (float16 deltas become float32 once, here), validated
    completely first (:mod:`faceset.model.checks`): one line naming the file and the problem."""
    path = Path(path)
    if path.is_dir():
        raise ModelFormatError(f"{path} is a folder, not an .npz model file")
    members = npz_members(path)
    missing = [k for k in REQUIRED if k not in members]
    if missing:
        raise ModelFormatError(f"{path} is not a faceset model: missing {', '.join(missing)}")
    check_layout(path, members, LAYOUT)
    try:
        model = _read_npz(path, name)
    except ModelFormatError as exc:
        raise ModelFormatError(f"{path}: {exc}") from None
    except (OSError, ValueError, TypeError, IndexError, KeyError, EOFError) as exc:
        raise ModelFormatError(f"{path}: not a valid faceset model ({exc})") from None
    except zipfile.BadZipFile as exc:
        raise ModelFormatError(f"{path}: a damaged .npz ({exc})") from None
    check_model(model, path)
    return model


def _read_npz(path: Path, name: str | None) -> MorphableModel:
    data = np.load(path, allow_pickle=False)
    with data:
        n = len(data["neutral"])
        faces = data["faces"]
        triangles, _ = triangulate(faces)
        uv = triangle_uv = None
        if "uv" in data.files and "face_uv" in data.files:
            uv = data["uv"].astype(np.float32)
            triangle_uv, _ = triangulate(data["face_uv"], is_quad=faces[:, 3] != faces[:, 2])
        has_colour = "colour_mean" in data.files
        model_name = name or (str(data["name"]) if "name" in data.files else path.stem)
        return MorphableModel(
            name=model_name,
            mean=data["neutral"].astype(np.float32),
            shape_basis=data["identity"].astype(np.float32),
            triangles=triangles,
            expression_basis=(
                data["expression"].astype(np.float32)
                if "expression" in data.files
                else np.zeros((0, n, 3), np.float32)
            ),
            expression_names=(
                tuple(str(s) for s in data["expression_names"])
                if "expression_names" in data.files
                else ()
            ),
            colour_mean=data["colour_mean"].astype(np.float32) if has_colour else None,
            colour_basis=data["colour_basis"].astype(np.float32) if has_colour else None,
            uv=uv,
            triangle_uv=triangle_uv,
            landmarks=(
                data["landmarks68"].astype(np.int32) if "landmarks68" in data.files else None
            ),
            regions=_regions(data),
        )


def model_arrays(model: MorphableModel, delta_dtype=np.float32) -> dict[str, np.ndarray]:
    """The npz arrays of a model (deltas stored as ``delta_dtype``)."""
    arrays: dict[str, np.ndarray] = {
        "name": np.array(model.name),
        "neutral": model.mean.astype(np.float32),
        "identity": model.shape_basis.astype(delta_dtype),
        "expression": model.expression_basis.astype(delta_dtype),
        "expression_names": np.array(model.expression_names, dtype=str),
        "faces": pad_triangles(model.triangles),
    }
    if model.uv is not None:
        arrays["uv"] = model.uv.astype(np.float32)
        arrays["face_uv"] = pad_triangles(model.triangle_uv)
    if model.landmarks is not None:
        arrays["landmarks68"] = model.landmarks.astype(np.int32)
    if model.colour_mean is not None:
        arrays["colour_mean"] = model.colour_mean.astype(np.float32)
        arrays["colour_basis"] = model.colour_basis.astype(np.float32)
    if model.regions:
        names = sorted(model.regions)
        lists = [np.asarray(model.regions[k], dtype=np.int32) for k in names]
        arrays["region_names"] = np.array(names, dtype=str)
        arrays["region_offsets"] = np.cumsum([0] + [len(v) for v in lists]).astype(np.int64)
        arrays["region_vertices"] = np.concatenate(lists)
    return arrays


def save_npz(model: MorphableModel, path: str | os.PathLike, delta_dtype=np.float32) -> Path:
    """Write a model as a compressed faceset npz, atomically."""
    path = Path(path)
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        np.savez_compressed(fh, **model_arrays(model, delta_dtype))
    return path
