"""A model validated completely where it is loaded, so that a bad file fails there with one line
naming the file and the problem, never later in a fit (a LinAlgError from a NaN vertex, an
IndexError from a UV index past the end).

- :func:`npz_members`: the arrays an ``.npz`` declares, read from each member's ``.npy``
  header before anything is decoded: object arrays (which only a pickle can hold) and arrays
  that declare more than ``MAX_ARRAY_BYTES`` are refused.
- :func:`check_model`: the assembled model: finite vertices, modes, colours and texture
  coordinates, at least one triangle, UV indices within the texture coordinates, and a
  complete 68-point landmark list.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np

from ..errors import ModelFormatError

MAX_ARRAY_BYTES = 2**31  # one array of a model file, decoded
N_LANDMARKS = 68


def npz_members(path: Path) -> dict[str, tuple[tuple[int, ...], np.dtype]]:
    """Name -> (shape, dtype) of every array in an ``.npz``, from the headers alone."""
    try:
        archive = zipfile.ZipFile(path)
    except (OSError, zipfile.BadZipFile, ValueError) as exc:
        raise ModelFormatError(f"cannot read model file {path}: {exc}") from None
    members = {}
    with archive:
        for info in archive.infolist():
            if not info.filename.endswith(".npy"):
                continue
            name = info.filename[: -len(".npy")]
            try:
                with archive.open(info) as fh:
                    version = np.lib.format.read_magic(fh)
                    read_header = (
                        np.lib.format.read_array_header_1_0
                        if version == (1, 0)
                        else np.lib.format.read_array_header_2_0
                    )
                    shape, _, dtype = read_header(fh, max_header_size=10_000)
            except (OSError, ValueError, zipfile.BadZipFile, EOFError, SyntaxError) as exc:
                raise ModelFormatError(f"{path}: array {name!r} has a bad header ({exc})") from None
            if dtype.hasobject:
                raise ModelFormatError(
                    f"{path}: array {name!r} holds Python objects (a pickle), which faceset "
                    "never loads"
                )
            size = int(np.prod(shape, dtype=np.float64)) * dtype.itemsize
            if size > MAX_ARRAY_BYTES:
                raise ModelFormatError(
                    f"{path}: array {name!r} declares shape {shape} ({size / 2**30:.1f} GB), "
                    f"more than the {MAX_ARRAY_BYTES / 2**30:.0f} GB a model array may hold"
                )
            members[name] = (tuple(shape), dtype)
    if not members:
        raise ModelFormatError(f"{path}: the .npz holds no arrays")
    return members


def check_layout(path: Path, members: dict, expected: dict[str, str]) -> None:
    """Each ``expected`` array name -> its layout in letters ("N3": two axes, the second of
    length 3; "P4", "KN3"...): present arrays must have that many axes and those fixed
    lengths, and the letters must agree across arrays (every N the same)."""
    sizes: dict[str, tuple[int, str]] = {}
    for name, layout in expected.items():
        if name not in members:
            continue
        shape = members[name][0]
        if len(shape) != len(layout):
            raise ModelFormatError(
                f"{path}: {name} must have {len(layout)} axes ({layout}), got shape {shape}"
            )
        for axis, (letter, length) in enumerate(zip(layout, shape, strict=True)):
            if letter.isdigit():
                if length != int(letter):
                    raise ModelFormatError(
                        f"{path}: {name} must be {_pretty(layout)}, got shape {shape}"
                    )
                continue
            seen = sizes.setdefault(letter, (length, name))
            if seen[0] != length:
                raise ModelFormatError(
                    f"{path}: {name} has {length} along axis {axis}, but {seen[1]} has {seen[0]}"
                )


def _pretty(layout: str) -> str:
    return "(" + ", ".join(layout) + ")"


def _finite(path, what: str, values) -> None:
    if values is not None and np.asarray(values).size and not np.isfinite(values).all():
        bad = int(np.count_nonzero(~np.isfinite(values)))
        raise ModelFormatError(f"{path}: {what} holds {bad} NaN or infinite values")


def check_model(model, path) -> None:
    """Refuse a model that would load but break a fit later (see the module docstring)."""
    _finite(path, "the mean shape", model.mean)
    _finite(path, "the identity modes", model.shape_basis)
    _finite(path, "the expression modes", model.expression_basis)
    _finite(path, "the colour mean", model.colour_mean)
    _finite(path, "the colour modes", model.colour_basis)
    _finite(path, "the texture coordinates", model.uv)
    if len(model.triangles) == 0:
        raise ModelFormatError(f"{path}: the model has no faces")
    if model.uv is not None and model.triangle_uv is not None and len(model.triangle_uv):
        lo, hi = int(model.triangle_uv.min()), int(model.triangle_uv.max())
        if lo < 0 or hi >= len(model.uv):
            raise ModelFormatError(
                f"{path}: a face's texture coordinate index ({lo if lo < 0 else hi}) lies "
                f"outside the {len(model.uv)} texture coordinates"
            )
        if len(model.triangle_uv) != len(model.triangles):
            raise ModelFormatError(f"{path}: face_uv and faces differ in length")
    if model.landmarks is not None and len(model.landmarks) != N_LANDMARKS:
        raise ModelFormatError(
            f"{path}: the landmark list has {len(model.landmarks)} vertices, {N_LANDMARKS} needed"
        )
