"""ICT-FaceKit: convert a ``FaceXModel/`` OBJ folder into a :class:`MorphableModel`.

The folder holds ``generic_neutral_mesh.obj`` (the quad mesh with UVs), ``identity000.obj``
... (one full mesh per identity mode, each carrying its standard deviation, so coefficients are
~N(0, 1)), one OBJ per expression named in ``vertex_indices.json`` ("expressions") and that
JSON. Modes are stored as deltas from the neutral mesh (ICT-FaceKit's face_model_io.py does the
same). The 68 landmark vertices and the part ranges are facts of ICT's published topology
(26,719 vertices) and are given here; a folder with another vertex count converts without them.
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

import numpy as np
from tqdm import tqdm

from ..errors import ModelFormatError
from .checks import check_model
from .mesh import triangulate
from .morphable import MorphableModel
from .npz import ICT_NARROW_FACE_VERTICES, ICT_VERTEX_COUNT
from .obj import read_obj

ICT_LANDMARKS68 = (
    1225,
    1888,
    1052,
    367,
    1719,
    1722,
    2199,
    1447,
    966,
    3661,
    4390,
    3927,
    3924,
    2608,
    3272,
    4088,
    3443,
    268,
    493,
    1914,
    2044,
    1401,
    3615,
    4240,
    4114,
    2734,
    2509,
    978,
    4527,
    4942,
    4857,
    1140,
    2075,
    1147,
    4269,
    3360,
    1507,
    1542,
    1537,
    1528,
    1518,
    1511,
    3742,
    3751,
    3756,
    3721,
    3725,
    3732,
    5708,
    5695,
    2081,
    0,
    4275,
    6200,
    6213,
    6346,
    6461,
    5518,
    5957,
    5841,
    5702,
    5711,
    5533,
    6216,
    6207,
    6470,
    5517,
    5966,
)

# (name, vertex range, polygon range) of each part of the ICT Face Model Light mesh.
ICT_PARTS = (
    ("face", (0, 9409), (0, 9230)),
    ("head_and_neck", (9409, 11248), (9230, 11144)),
    ("mouth_socket", (11248, 13294), (11144, 13226)),
    ("eye_socket_left", (13294, 13678), (13226, 13630)),
    ("eye_socket_right", (13678, 14062), (13630, 14034)),
    ("gums_and_tongue", (14062, 17039), (14034, 17006)),
    ("teeth", (17039, 21451), (17006, 21496)),
    ("eyeball_left", (21451, 23021), (21496, 23094)),
    ("eyeball_right", (23021, 24591), (23094, 24692)),
    ("lacrimal_fluid_left", (24591, 24795), (24692, 24855)),
    ("lacrimal_fluid_right", (24795, 24999), (24855, 25018)),
    ("eye_blend_left", (24999, 25023), (25018, 25033)),
    ("eye_blend_right", (25023, 25047), (25033, 25048)),
    ("eye_occlusion_left", (25047, 25199), (25048, 25176)),
    ("eye_occlusion_right", (25199, 25351), (25176, 25304)),
    ("eyelashes_left", (25351, 26035), (25304, 25844)),
    ("eyelashes_right", (26035, 26719), (25844, 26384)),
)


def find_facex_folder(root: str | os.PathLike) -> Path:
    """The ``FaceXModel`` folder inside ``root`` (``root`` itself, a repository checkout or an
    unpacked archive with one top folder)."""
    root = Path(root)
    for candidate in (root, root / "FaceXModel", *sorted(root.glob("*/FaceXModel"))):
        if (candidate / "generic_neutral_mesh.obj").is_file():
            return candidate
    raise ModelFormatError(
        f"{root} holds no ICT-FaceKit FaceXModel folder (no generic_neutral_mesh.obj found)"
    )


def _identity_files(folder: Path) -> list[Path]:
    files = sorted(folder.glob("identity[0-9][0-9][0-9].obj"))
    numbers = [int(re.search(r"(\d{3})", f.name).group(1)) for f in files]
    if numbers != list(range(len(numbers))):
        raise ModelFormatError(f"{folder}: identity OBJs are not numbered 000, 001, ... in order")
    return files


def load_ict_folder(root: str | os.PathLike, name: str = "ict", progress: bool = True):
    """Read an ICT-FaceKit FaceXModel folder into a model (identity and expression deltas)."""
    folder = find_facex_folder(root)
    config_path = folder / "vertex_indices.json"
    try:
        config = json.loads(config_path.read_text())
        expression_names = [str(e) for e in config["expressions"]]
    except (OSError, ValueError, KeyError) as exc:
        raise ModelFormatError(f"cannot read the expression list in {config_path}: {exc}") from None
    neutral = read_obj(folder / "generic_neutral_mesh.obj")
    if neutral.polygon_uv is None:
        raise ModelFormatError(f"{folder}/generic_neutral_mesh.obj has no texture coordinates")
    identity_files = _identity_files(folder)
    if not identity_files:
        raise ModelFormatError(f"{folder} has no identity000.obj")
    targets = identity_files + [folder / f"{e}.obj" for e in expression_names]
    missing = [t.name for t in targets if not t.is_file()]
    if missing:
        raise ModelFormatError(f"{folder} lacks {len(missing)} morph targets, e.g. {missing[0]}")
    n = len(neutral.vertices)
    deltas = np.empty((len(targets), n, 3), dtype=np.float32)
    for i, path in enumerate(tqdm(targets, desc="reading ICT morph targets", disable=not progress)):
        mesh = read_obj(path, vertices_only=True)
        if mesh.vertices.shape != (n, 3):
            raise ModelFormatError(f"{path.name} has {len(mesh.vertices)} vertices, expected {n}")
        deltas[i] = mesh.vertices - neutral.vertices
    polygons = neutral.polygons
    triangles, _ = triangulate(polygons)
    triangle_uv, _ = triangulate(neutral.polygon_uv, is_quad=polygons[:, 3] != polygons[:, 2])
    landmarks, regions = None, {}
    if n == ICT_VERTEX_COUNT:
        landmarks = np.array(ICT_LANDMARKS68, dtype=np.int32)
        regions = {part: np.arange(*vr, dtype=np.int32) for part, vr, _ in ICT_PARTS}
        regions["narrow_face"] = np.arange(ICT_NARROW_FACE_VERTICES, dtype=np.int32)
    k = len(identity_files)
    model = MorphableModel(
        name=name,
        mean=neutral.vertices.astype(np.float32),
        shape_basis=deltas[:k],
        triangles=triangles,
        expression_basis=deltas[k:],
        expression_names=tuple(expression_names),
        uv=neutral.uv.astype(np.float32),
        triangle_uv=triangle_uv,
        landmarks=landmarks,
        regions=regions,
    )
    check_model(model, folder)
    return model
