"""From a photo to a fitted, textured face asset: the one owner of that chain.

    observe(photo)                    -> Observation     face box, 68 landmarks, markup
    fit(observation, model, options)  -> Reconstruction  the staged fit (fitting/pipeline.py)
    texture(reconstruction)           -> Reconstruction  + texture maps (texture/extract.py)
    bake(reconstruction, ...)         -> FaceAsset       what ``faceset make`` renders
    store.save / store.load           the fit folder (fit.json, fit.npz, maps, asset.npz,
                                      make.json: reconstruct/store.py)
    SharedWork(observation)           what several fits of one photo share, made once
                                      (reconstruct/shared.py)

``reconstruct(photo, model, options)`` runs observe, fit and texture in one call, as
``faceset fit`` does; ``faceset make``, the web page, validate and the benchmarks call these
steps too, so that none of them writes the chain out again.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..errors import ParameterError
from ..fitting.pipeline import FitOptions, Fitter, Progress
from ..fitting.result import FitResult
from ..fitting.silhouette import Segmentation
from ..image.observation import Observation
from ..model.morphable import MorphableModel
from ..scene import Pose, Scene
from . import store, texture_photo
from .observe import observe, read_photo
from .shared import SharedWork

__all__ = [
    "Observation",
    "Reconstruction",
    "SharedWork",
    "bake",
    "fit",
    "fitter",
    "glasses_note",
    "not_modelled_note",
    "observe",
    "observe_with",
    "read_photo",
    "reconstruct",
    "store",
    "texture",
]

TEXTURE_METHODS = ("projection", "mls", "none")
DEFAULT_OPTIONS = FitOptions()


@dataclass
class Reconstruction:
    """One photo's reconstruction: its observation, the fit, and (once made) the texture
    maps and the face asset; ``shared``: the work on the photo it shares with the other fits
    of its observation (None: nothing shared, all made afresh)."""

    model: MorphableModel
    observation: Observation
    fit: FitResult
    texture: object | None = None  # texture.extract.FaceTexture
    asset: object | None = None  # dataset.asset.FaceAsset
    shared: SharedWork | None = None

    # the fit's figures, for the caller's convenience
    @property
    def pose(self) -> Pose:
        return self.fit.pose

    @property
    def scene(self) -> Scene:
        return self.fit.scene

    @property
    def nme(self) -> float:
        return self.fit.nme

    @property
    def landmarks(self) -> np.ndarray:
        return self.fit.landmarks

    @property
    def messages(self) -> list[str]:
        return self.fit.messages

    @property
    def seconds(self) -> float:
        return self.fit.seconds

    def save(self, out_dir: str | os.PathLike) -> Path:
        """Write the fit folder, exactly what ``faceset fit`` writes (reconstruct/store.py)."""
        return store.save(self, out_dir)

    @classmethod
    def load(cls, fit_dir: str | os.PathLike, model: MorphableModel, photo) -> Reconstruction:
        """A fit folder read back (its fit, observation and face asset; not the maps)."""
        return store.load(fit_dir, model, read_photo(photo))


def _segmentation() -> Segmentation:
    """The texture package's head region and skin model, for the silhouette stage."""
    from ..texture.hair import skin_distance
    from ..texture.segment import head_region

    return Segmentation(head_region=head_region, skin_distance=skin_distance)


def fitter(model: MorphableModel, options: FitOptions = DEFAULT_OPTIONS) -> Fitter:
    """A :class:`~faceset.fitting.pipeline.Fitter` with the photo segmentation the
    silhouette stage reads; fit many photos with one."""
    return Fitter(model, options, _segmentation())


def observe_with(
    photo, options: FitOptions, landmarks: np.ndarray | None = None, source: str = "file"
) -> Observation:
    """:func:`observe` with the detector and landmarker settings of ``options``."""
    return observe(
        photo,
        detector=options.detector,
        landmarker=options.landmarker,
        face_index=options.face_index,
        face_box=options.face_box,
        landmarks=landmarks,
        source=source,
    )


def fit(
    observation: Observation,
    model: MorphableModel,
    options: FitOptions = DEFAULT_OPTIONS,
    *,
    initial: Scene | None = None,
    progress: Progress | None = None,
    prepared: Fitter | None = None,
    shared: SharedWork | None = None,
) -> Reconstruction:
    """Fit ``model`` to an observed photo, from the affine start or from ``initial`` (a
    scene at the photo's resolution); ``prepared`` reuses a fitter of ``model``; ``shared``:
    the :class:`SharedWork` of ``observation`` its other fits use (its texture and fidelity
    then read the photo once for all of them).

    The fit runs on one BLAS thread whatever the process's setting: its matrix products (a
    population's shapes, the landmark solves) are small, OpenBLAS's extra threads spin
    between them on the cores the renders and other processes need, and one thread makes the
    fit's arithmetic the same on a machine of any number of cores."""
    from threadpoolctl import threadpool_limits

    if shared is not None:
        shared.check(observation)
    engine = prepared or fitter(model, options)
    with threadpool_limits(1, user_api="blas"):
        result = engine.fit(observation, initial, progress)
    return Reconstruction(model, observation, result, shared=shared)


def texture(
    reconstruction: Reconstruction,
    *,
    size: int = 512,
    method: str = "projection",
    glasses: bool = True,
) -> Reconstruction:
    """The reconstruction with its texture maps (texture/extract.py: the photo sampled on
    the fitted mesh, de-lit, completed), sampled from the photo shrunk to the resolution the
    atlas holds (texture_photo.py); ``method`` "projection" or "mls"; without ``glasses`` a
    frame of glasses in the photo is not looked for."""
    from ..texture.extract import extract_texture, prepared_atlas

    result, model = reconstruction.fit, reconstruction.model
    photo = reconstruction.observation.photo
    texels = prepared_atlas(model, size).texels
    density = texture_photo.pixels_per_texel(
        model, result.vertices, result.scene, texels.corner_uv, texels.shape
    )
    factor = texture_photo.texture_factor(density)
    copy, scene, landmarks = texture_photo.shrunk(photo, result.scene, result.landmarks, factor)
    shared = reconstruction.shared
    reading = None if shared is None else shared.reading(copy, landmarks, factor, glasses)
    maps = extract_texture(
        copy,
        model,
        result.vertices,
        scene,
        landmarks=landmarks,
        landmark_vertices=result.landmark_vertices,
        size=size,
        method=method,
        glasses=glasses,
        reading=reading,
    )
    frames = texture_photo.glasses_in_photo(maps.glasses, factor, photo.shape[:2])
    return replace(reconstruction, texture=replace(maps, glasses=frames))


def glasses_note(reconstruction: Reconstruction, photo_name: str, worn: bool | None = None):
    """The line that tells the user a frame of glasses was found in ``photo_name`` and kept off
    the skin (texture/glasses.py), with what the views do with it (``worn``: they wear it;
    None: no views, ``faceset fit``); None where the texture found no glasses."""
    maps = reconstruction.texture
    if maps is None or maps.glasses is None or not maps.glasses.detected:
        return None
    said = f"glasses found in {photo_name}: kept off the skin; "
    if worn is None:
        return said + "the texture shows the face without them (faceset make's views wear them)"
    if worn:
        return said + "the views wear them"
    return said + "the views show the face without them (spec glasses: worn draws them)"


def not_modelled_note(reconstruction: Reconstruction, photo_name: str) -> str | None:
    """The line that tells the user what of ``photo_name`` the views do not model, where the
    photo defeats the head's segmentation: other faces beside the fitted one (a couple, a
    crowd: they stay in the views' background as photographed, not turned with the head, and
    the head region keeps most of a neighbour's head off the texture, not all of it), and a
    person segmentation that did not hold the face (something over it, a hat, a hand or a
    mask: texture/segment.py), where the head's outline comes from colours alone and hair,
    ears and neck beyond the model may carry what covers them or the room. None where
    neither (or without mediapipe, where every photo takes the colour model)."""
    from ..texture.person import FALLBACK, available

    parts = []
    others = len(reconstruction.observation.candidates) - 1
    if others > 0:
        parts.append(
            f"{others} other face{'s' if others > 1 else ''}, left in the background as "
            "photographed (not turned with the head)"
        )
    maps = reconstruction.texture
    if maps is not None and maps.segmentation == FALLBACK and available():
        parts.append(
            "what covers the head (a hat, a hand, a mask?): the person segmentation did not "
            "hold the face, so the head's outline is from colours alone"
        )
    return f"not modelled in {photo_name}: " + "; ".join(parts) if parts else None


def bake(
    reconstruction: Reconstruction,
    *,
    identity: str,
    source: str,
    blendshapes: list[str],
    framing: float | str,
    fit: int = 0,
    photographed: bool = False,
) -> Reconstruction:
    """The reconstruction with its face asset (dataset/asset.py): the neutral face, the
    ``blendshapes``' deltas, the albedo and light, the photo's frame at ``framing``; the
    identity's ``fit``-th; ``photographed`` keeps the fitted expression."""
    from ..dataset.asset import build_asset

    if reconstruction.texture is None:
        raise ParameterError("bake needs the texture maps: texture(reconstruction) first")
    asset = build_asset(
        reconstruction.model,
        reconstruction.fit,
        reconstruction.texture,
        reconstruction.observation.photo,
        identity,
        source,
        blendshapes,
        framing,
        fit,
        photographed,
    )
    return replace(reconstruction, asset=asset)


def reconstruct(
    photo,
    model: MorphableModel,
    options: FitOptions = DEFAULT_OPTIONS,
    *,
    landmarks: np.ndarray | None = None,
    source: str = "file",
    texture_method: str = "projection",
    texture_size: int = 512,
    initial: Scene | None = None,
    progress: Progress | None = None,
) -> Reconstruction:
    """Observe, fit and texture one photo (``texture_method="none"``: no maps), as
    ``faceset fit`` does."""
    if texture_method not in TEXTURE_METHODS:
        raise ParameterError(
            f"the texture method must be one of {', '.join(TEXTURE_METHODS)}, got "
            f"{texture_method!r}"
        )
    observation = observe_with(photo, options, landmarks, source)
    result = fit(observation, model, options, initial=initial, progress=progress)
    if texture_method == "none":
        return result
    return texture(result, size=texture_size, method=texture_method)
