"""What faceset knows about a model beyond its arrays, kept beside it as one JSON file per
model kind (``model/data/<kind>.json``, as eos keeps its landmark mappings and contours next
to a model): a new model is a loader plus such a file.

    kind                the model kind (the file's name)
    extends             another kind whose entries this file's complete (optional)
    vertices            the vertex count the file's vertex indices are for (optional)
    fitted_expressions  name prefixes of the expressions the fit estimates (movements of the
                        face's shape, not of the gaze)
    eyelid_expressions  name prefixes of the eyelid expressions (a wider prior in the landmark
                        solve: linear_shape.py)
    presets             named expressions as blendshape weights ({"smile": {...}})
    part_colours        region-name prefix -> RGB in [0, 1] of the parts that are not skin (the
                        colour of a model without a colour basis)
    iris_part           the region-name prefix of the eyeballs, whose front is painted as iris
    overlay_parts       region-name prefixes of overlay shells, left out of renders
    inner_parts         region-name prefixes of the parts seen only through the skin's
                        openings (render/occlusion.py)
    mouth_parts         the mouth's interior: "teeth", "gums" (gums and tongue) and "socket"
                        -> region-name prefix (texture/mouth.py; optional, default none)
    landmark_vertices   surface markup -> the model vertex of each of its 68 points (markups
                        whose points never slide: image/registry.py)

ICT's ``mediapipe`` table was found on renders of five fitted heads at known yaws (-20..20):
for each mesh point the vertex whose projections lie nearest to it over the renders; the
eyelids and the inner lips keep the iBUG vertices (the mesh's closed-mouth inner lips meet at
one vertex and its eyelid points fall on the eyeball, which would leave the mouth and blink
expressions unmeasured).

A model's file is chosen by its name (``ict``, ``synthetic``; a restricted model's
``ict[face]`` is an ``ict``), else by its vertex count, else ``default.json``: the ARKit
expression names, their presets and ICT-FaceKit's part names with no landmark tables, which
``ict.json`` and ``synthetic.json`` extend (the synthetic head names no parts). A dataset spec's
presets are read before a model is chosen: they are ``default.json``'s (:func:`presets`).
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass
from importlib import resources

import numpy as np

from ..errors import ModelFormatError

__all__ = ["ModelData", "model_data", "presets"]

DEFAULT_KIND = "default"


@dataclass(frozen=True, eq=False)
class ModelData:
    kind: str
    vertices: int | None
    fitted_expressions: tuple[str, ...]
    eyelid_expressions: tuple[str, ...]
    presets: dict[str, dict[str, float]]
    part_colours: dict[str, tuple[float, float, float]]
    iris_part: str | None
    overlay_parts: tuple[str, ...]
    inner_parts: tuple[str, ...]
    markups: dict[str, np.ndarray]
    mouth_parts: dict[str, str]

    @classmethod
    def parse(cls, data: dict, where: str) -> ModelData:
        try:
            return cls(
                kind=str(data["kind"]),
                vertices=data.get("vertices"),
                fitted_expressions=tuple(data["fitted_expressions"]),
                eyelid_expressions=tuple(data["eyelid_expressions"]),
                presets={k: dict(v) for k, v in data["presets"].items()},
                part_colours={k: tuple(v) for k, v in data["part_colours"].items()},
                iris_part=data["iris_part"],
                overlay_parts=tuple(data["overlay_parts"]),
                inner_parts=tuple(data["inner_parts"]),
                markups={k: np.asarray(v, np.int64) for k, v in data["landmark_vertices"].items()},
                mouth_parts={str(k): str(v) for k, v in data.get("mouth_parts", {}).items()},
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise ModelFormatError(f"{where}: not a model data file ({exc!r})") from None

    def landmark_vertices(self, markup: str, n_vertices: int) -> np.ndarray | None:
        """The vertices of a surface markup's 68 points (None: the file has no table for it,
        or its table is for a model of another vertex count)."""
        table = self.markups.get(markup)
        if table is None or (self.vertices is not None and self.vertices != n_vertices):
            return None
        return table.copy()

    @staticmethod
    def expression_indices(names, prefixes: tuple[str, ...]) -> np.ndarray:
        """The indices of the expression ``names`` that start with one of ``prefixes``."""
        return np.array([i for i, n in enumerate(names) if n.startswith(prefixes)], np.int64)


def _files() -> dict[str, ModelData]:
    raw = {
        entry.name[: -len(".json")]: json.loads(entry.read_text())
        for entry in resources.files(__package__).joinpath("data").iterdir()
        if entry.name.endswith(".json")
    }

    def merged(kind: str, seen: tuple[str, ...] = ()) -> dict:
        data = raw[kind]
        base = data.get("extends")
        if base is None:
            return data
        if base not in raw or base in seen:
            raise ModelFormatError(f"{kind}.json: extends {base!r}, which is not a data file")
        return {**merged(base, (*seen, kind)), **data}

    return {kind: ModelData.parse(merged(kind), f"{kind}.json") for kind in raw}


@functools.cache
def _all() -> dict[str, ModelData]:
    return _files()


@functools.cache
def model_data(name: str, n_vertices: int) -> ModelData:
    """The data file of the model ``name`` with ``n_vertices`` vertices (module docstring)."""
    files = _all()
    kind = name.split("[", 1)[0]
    if kind in files and kind != DEFAULT_KIND:
        return files[kind]
    for data in files.values():
        if data.vertices is not None and data.vertices == n_vertices:
            return data
    return files[DEFAULT_KIND]


def presets() -> dict[str, dict[str, float]]:
    """The named expressions a dataset spec may use (``default.json``'s); each model refuses
    the blendshapes it does not have when the spec meets it."""
    return _all()[DEFAULT_KIND].presets
