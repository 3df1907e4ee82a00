"""The fit folder: what a reconstruction writes, how it is read back, and the key that says
what it was made from.

    fit.json            the fit's summary (fitting/result.py) + the photo's digest (its
                        pixels), the texture's method, tiles and de-lighting light, and the
                        re-render fidelity
    fit.npz             the fit's arrays (vertices, landmarks, coefficients, learning curves)
    landmarks.json/.pts the landmarks (to correct and pass back with --landmarks)
    overlay.png, stages.png, learning_curve.png   the fit's pictures (fitting/report.py)
    mesh.obj            the fitted mesh
    texture.png, albedo.png, visibility.png, opacity.png, textured.obj (+ .mtl), face.glb
                        the texture maps, where the reconstruction has them
    face_asset.npz      the face asset (dataset/asset.py), where it was baked
    make.json           the key (``faceset make``): the inputs' digest, the model, the fit and
                        asset settings it was made from

``faceset fit``, ``faceset make``, the web page and the benchmarks all write through
:func:`save`; :func:`state` compares a folder's key with a new one: everything current, only
the asset to make again (a changed framing, blendshape list or asset format), or the fit too.
:func:`check_reuse` says whether a folder ``faceset fit`` wrote is a fit of a given photo with a
given model (``faceset make --fit DIR``), :func:`fit_digest` names that fit in make's key.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..atomic import atomic_path, write_bytes, write_text
from ..dataset.asset import ASSET_FILE, ASSET_FORMAT, FaceAsset
from ..errors import FacesetError
from ..fitting.report import learning_curves, overlay, stages_image
from ..fitting.result import FIT_JSON, FIT_NPZ, FitResult
from ..image.io import encode_image, write_image
from ..image.landmarks import FORMATS, write_landmarks
from ..image.observation import Observation, markup_of
from ..model.morphable import MorphableModel
from ..model.obj import write_obj
from ..scene import scene_to_dict

if TYPE_CHECKING:
    from . import Reconstruction

__all__ = [
    "ASSET_FILE",
    "FIT_JSON",
    "FIT_KEYS",
    "FIT_NPZ",
    "MAKE_KEY",
    "check_reuse",
    "fit_digest",
    "input_digest",
    "photo_digest",
    "load",
    "make_key",
    "read_key",
    "save",
    "state",
    "write_key",
]

MAKE_KEY = "make.json"  # what the fit in the folder was made from
# what the fit itself depends on: with the rest of the key changed (framing, blendshapes, the
# asset format) the saved fit is textured and baked again
FIT_KEYS = ("photos", "model", "fit", "restart")


def _save_texture(
    out: Path, model: MorphableModel, result: FitResult, maps, photo, own_descriptor=None
) -> dict:
    """texture.png, albedo.png, visibility.png, opacity.png and a textured OBJ (+ MTL) and
    glTF; returns the re-render fidelity (PSNR, SSIM in the face mask; ``own_descriptor``:
    the photo's, where it was made for another fit of it)."""
    from ..texture.fidelity import fidelity
    from ..texture.gltf import write_glb

    write_image(out / "texture.png", maps.texture)
    albedo_png = encode_image(maps.albedo, ".png")  # albedo.png, and face.glb's texture
    write_bytes(out / "albedo.png", albedo_png)
    write_image(out / "visibility.png", maps.visibility)
    if maps.opacity is not None:
        write_image(out / "opacity.png", maps.opacity)
    surfaces = model.surfaces()
    atlas_uv = maps.texels.corner_uv.reshape(-1, 2)
    corners = np.arange(len(atlas_uv)).reshape(-1, 3)
    write_text(out / "textured.mtl", "newmtl face\nKa 1 1 1\nKd 1 1 1\nmap_Kd albedo.png\n")
    vertices = result.vertices[model.surface_indices()]
    write_obj(
        out / "textured.obj",
        vertices,
        surfaces.triangles,
        atlas_uv,
        corners,
        material_library="textured.mtl",
        material="face",
    )
    write_glb(out / "face.glb", vertices, surfaces.triangles, maps.texels.corner_uv, albedo_png)
    return fidelity(
        photo, model, result.vertices, result.scene, maps, result.landmarks, own_descriptor
    )


def save(reconstruction: Reconstruction, out_dir: str | os.PathLike) -> Path:
    """Write the reconstruction into ``out_dir`` (the module docstring's files: the texture
    maps where it has them, ``asset.npz`` where it has an asset)."""
    model, result = reconstruction.model, reconstruction.fit
    photo, texture = reconstruction.observation.photo, reconstruction.texture
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    summary = result.summary()
    summary["photo"] = photo_digest(photo)
    if texture is not None:
        summary["texture"] = {
            "method": texture.method,
            "tile_size": texture.texels.size,
            "tiles": texture.texels.tiles,
            "segmentation": texture.segmentation,  # what found the head region (person.py)
            # the fitted light rescaled so that albedo.png times its shading is the photo
            "lighting": scene_to_dict(result.scene.replace(lighting=texture.lighting))["lighting"],
        }
        shared = reconstruction.shared
        own = None if shared is None else shared.descriptor()
        summary["fidelity"] = _save_texture(out, model, result, texture, photo, own)
    write_text(out / FIT_JSON, json.dumps(summary, indent=1))
    with atomic_path(out / FIT_NPZ) as tmp, open(tmp, "wb") as fh:
        np.savez_compressed(fh, **result.arrays())
    write_landmarks(out / "landmarks.json", result.landmarks, source=result.landmarks_source)
    write_landmarks(out / "landmarks.pts", result.landmarks)
    write_image(out / "overlay.png", overlay(photo, model, result))
    write_image(out / "stages.png", stages_image(photo, model, result))
    learning_curves(result, out / "learning_curve.png")
    surfaces = model.surfaces()
    keep = model.surface_indices()
    write_obj(
        out / "mesh.obj",
        result.vertices[keep],
        surfaces.triangles,
        surfaces.uv,
        surfaces.triangle_uv,
    )
    if reconstruction.asset is not None:
        reconstruction.asset.save(out / ASSET_FILE)
    return out


def load(fit_dir: str | os.PathLike, model: MorphableModel, photo: np.ndarray) -> Reconstruction:
    """The reconstruction in ``fit_dir`` of ``photo`` with ``model``: the fit, its observation
    (the landmarks it was fitted to) and the face asset where the folder has one. The texture
    maps are not read back: :func:`faceset.reconstruct.texture` samples them again."""
    from . import Reconstruction

    result = FitResult.load(fit_dir)
    observation = Observation(
        photo,
        result.face_box,
        result.landmarks,
        result.landmarks_source,
        markup_of(result.landmarks_source),
        candidates=(result.face_box,),
    )
    asset_path = Path(fit_dir) / ASSET_FILE
    asset = FaceAsset.load(asset_path) if asset_path.is_file() else None
    return Reconstruction(model, observation, result, asset=asset)


def photo_digest(photo: np.ndarray) -> str:
    """A hash of the photo's pixels (as read: the same image in another file is the same)."""
    digest = hashlib.sha256(str(photo.shape).encode())
    digest.update(np.ascontiguousarray(photo).tobytes())
    return digest.hexdigest()


def fit_digest(fit_dir: str | os.PathLike) -> str:
    """A hash of a folder's fit (``fit.npz``): make's key for a fit it was given."""
    return hashlib.sha256((Path(fit_dir) / FIT_NPZ).read_bytes()).hexdigest()


def check_reuse(fit_dir: str | os.PathLike, photo: np.ndarray, model_name: str) -> None:
    """Raise a one-line error unless ``fit_dir`` holds a fit of ``photo`` (its pixels'
    digest) with the model named ``model_name``."""
    path = Path(fit_dir) / FIT_JSON
    try:
        summary = json.loads(path.read_text())
    except (OSError, ValueError):
        raise FacesetError(f"{fit_dir} holds no fit (no readable {FIT_JSON})") from None
    if not (Path(fit_dir) / FIT_NPZ).is_file():
        raise FacesetError(f"{fit_dir} holds no fit (no {FIT_NPZ})")
    if summary.get("model") != model_name:
        raise FacesetError(
            f"{fit_dir} is a fit with model {summary.get('model')}, not {model_name}: pass "
            "--model to match, or fit again"
        )
    if summary.get("photo") != photo_digest(photo):
        raise FacesetError(f"{fit_dir} is the fit of another photo (its pixels differ)")


def input_digest(photos) -> str:
    """A hash of the photos' bytes and of the hand-made landmarks beside them: a changed photo
    or a corrected annotation is fitted again, a moved one is not."""
    digest = hashlib.sha256()
    for photo in photos:
        for path in [Path(photo), *(Path(photo).with_suffix(s) for s in FORMATS)]:
            if path.is_file():
                digest.update(path.suffix.encode() + path.read_bytes())
    return digest.hexdigest()


def make_key(
    photos,
    model_name: str,
    fit: dict,
    framing,
    blendshapes: list[str],
    restart: int = 0,
    photographed: bool = False,
) -> dict:
    """What a fit folder of ``faceset make`` is made from: the photos (their digest), the
    model, the spec's ``fit`` settings, the asset's framing and blendshapes, the asset format,
    and for the k-th fit of a photo (spec ``fits``) ``restart`` k; ``photographed`` only where
    the asset keeps the fitted expression (the other specs' keys stay as they were)."""
    key = {
        "photos": input_digest(photos),
        "model": model_name,
        "fit": fit,
        "framing": framing,
        "blendshapes": blendshapes,
        "asset": ASSET_FORMAT,
    }
    if photographed:
        key["photographed"] = True
    if restart:
        key["restart"] = restart
    return key


def read_key(fit_dir: str | os.PathLike) -> dict | None:
    path = Path(fit_dir) / MAKE_KEY
    return json.loads(path.read_text()) if path.exists() else None


def write_key(fit_dir: str | os.PathLike, key: dict) -> Path:
    """Write the key (atomically), with the current asset format."""
    path = Path(fit_dir) / MAKE_KEY
    write_text(path, json.dumps({**key, "asset": ASSET_FORMAT}, indent=1))
    return path


def state(fit_dir: str | os.PathLike, key: dict) -> str:
    """``"current"`` (the folder's asset was made from ``key``), ``"asset"`` (its fit was:
    texture and bake again) or ``"fit"`` (fit again)."""
    fit_dir = Path(fit_dir)
    saved = read_key(fit_dir)
    if (fit_dir / ASSET_FILE).exists() and saved == key:
        return "current"
    if (
        (fit_dir / FIT_NPZ).exists()
        and saved is not None
        and all(saved.get(k) == key.get(k) for k in FIT_KEYS)
    ):
        return "asset"
    return "fit"
