"""A face asset: everything needed to render one fitted person under new views, and nothing
more (no morphable model), so that worker processes and cluster nodes load it quickly.

Built from a fit (:class:`~faceset.fitting.pipeline.FitResult`) and its texture maps
(:class:`~faceset.texture.extract.FaceTexture`): the fitted identity's vertices at zero
expression, the deltas of the blendshapes the spec uses, the albedo on the UV atlas, the light
rescaled with the albedo, the fitted pose (translation, scale) and camera, the image frame
(a square around the face, or the photo's own rectangle: ``framing: photo``), and the
photo's background with the head removed (the "plate", ``background: photo``), and the frame
as photographed (head and all: ``background: original``, meshed on the head for turned views
by dataset/meshing.py), and the frame of the glasses the photo shows, as a mesh of its own
(dataset/worn_glasses.py, drawn with ``glasses: worn``).
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from ..atomic import atomic_path
from ..errors import FacesetError
from ..fitting.landmarks import ContourMatcher
from ..image.io import to_uint8
from ..model.morphable import LinearShape, MorphableModel, evaluate_shape
from ..render import make_renderer
from ..scene import Camera, Lighting, Pose, Scene, scene_from_dict, scene_to_dict
from ..texture.segment import head_region
from .worn_glasses import WornGlasses

ASSET_FILE = "face_asset.npz"
ASSET_FORMAT = 4  # the format this code writes (the file's meta and make's key), see load
PLATE_SIZE = 256  # the head-removed background is reconstructed at most this size
PLATE_MARGIN = 0.06  # the removed head region grows by this fraction of the frame's long side
MIN_BACKGROUND = 0.05  # less of the frame than this shows background: a flat plate
PHOTO_EDGE = 2  # photo pixels: the outermost rows and columns, not trusted past the photo
SQUARE_FRAMING = 2.0  # framing auto, a photo that is not a tight crop: twice the face's box
TIGHT_MARGIN = 0.1  # that square past the photo's edge by more of its side: a tight crop


@dataclass(frozen=True, eq=False)
class FaceAsset:
    """One person, ready to render (see the module docstring)."""

    identity: str
    source: str  # the photo it came from
    neutral: np.ndarray  # (N, 3) float32 full-model vertices, zero expression
    blendshapes: tuple[str, ...]
    deltas: np.ndarray  # (E, N, 3) float32 per-vertex offsets of those blendshapes
    keep: np.ndarray  # (S,) the vertices of the rendered surfaces
    triangles: np.ndarray  # (T, 3) into the kept vertices
    corner_uv: np.ndarray  # (T, 3, 2) atlas coordinates
    albedo: np.ndarray  # (H, W, 3) float32
    scene: Scene  # fitted pose and camera (photo pixels), the albedo's light
    frame_center: tuple[float, float]  # the output frame in photo pixels
    frame_size: tuple[float, float]  # its width and height
    plate: np.ndarray  # (Ph, Pw, 3) uint8: the frame of the photo with the head removed
    contour: ContourMatcher  # slides the jaw landmarks to the outline of turned heads
    inner: np.ndarray | None = None  # (T,) bool: triangles of inner parts (occlusion culling);
    # None: every triangle drawn (format 1 assets may lack it)
    original: np.ndarray | None = None  # (Ph, Pw, 3) uint8: the frame of the photo as it is;
    # None: not kept (format 1 assets may lack it)
    glasses: WornGlasses | None = None  # the photo's glasses frame (None: none found)
    fit: int = 0  # which of the identity's fits (spec ``fits``) it comes from
    photographed: np.ndarray | None = None  # (N, 3) float32: the face as fitted, expression
    # and all (expression ``photo``); None unless the spec renders it
    photographed_weights: tuple[tuple[str, float], ...] = ()  # its blendshape weights
    opacity: np.ndarray | None = None  # (H, W) float32: the albedo's opacity over the photo's
    # own frame (texture/opacity.py); None: opaque (format 1)
    lit_opacity: np.ndarray | None = None  # (H, W) float32: the same over the frame relit
    # (opacity.lit_opacity); None: opaque (formats 1-3)

    def texture_over(self, background: str, relit: bool = False) -> np.ndarray:
        """The texture to render over a ``background`` kind: over the photo as photographed
        (``original``, meshed on the head, not ``relit``) the albedo with its opacity as a
        fourth channel, so that what the photo did not see of the head shows the photo's own
        frame; over the frame ``relit`` the albedo with its opacity under a given light
        (``lit_opacity``: the photo's own neck below the chin and its hair over the ears show
        through); the albedo alone over anything else, the whole head drawn. A relit frame is
        a poor stand-in for the rest of the head: relit through the outline's normals, without
        cast shadows, the background the segmentation left off the head brightens beside a
        side-lit jaw, and recognition from such views is worse than with the head drawn whole
        (docs/validation.md)."""
        if background != "original":
            return self.albedo
        if relit:  # made once per worker by its caller (dataset/chunk.py render_texture)
            if self.lit_opacity is None:
                return self.albedo
            return np.dstack([self.albedo, self.lit_opacity]).astype(np.float32)
        return self.albedo if self.opacity is None else self._albedo_and_opacity

    @functools.cached_property
    def _albedo_and_opacity(self) -> np.ndarray:
        """(H, W, 4) float32, made once per asset (a copy of a full atlas is not free)."""
        return np.dstack([self.albedo, self.opacity]).astype(np.float32)

    @property
    def pose(self) -> Pose:
        return self.scene.pose

    @property
    def lighting(self) -> Lighting:
        return self.scene.lighting

    def vertices(
        self, weights: dict[str, float] | tuple = (), photographed: bool = False
    ) -> np.ndarray:
        """(N, 3) vertices under blendshape ``weights`` (name -> weight), from the neutral
        face or, with ``photographed``, from the face as photographed (expression ``photo``):
        eq 3.4 by :func:`~faceset.model.morphable.evaluate_shape`, with that face as the mean
        and the asset's blendshape deltas as the expression basis. The neutral face is the
        model's at the fitted identity, so these are the model's own vertices at the fitted
        identity and ``weights``, to the bit."""
        weights = dict(weights)
        unknown = [name for name in weights if name not in self.blendshapes]
        if unknown:
            raise FacesetError(f"face asset {self.identity} has no blendshape {unknown[0]!r}")
        base = self.neutral
        if photographed:
            if self.photographed is None:
                raise FacesetError(
                    f"face asset {self.identity} has no photographed "
                    "expression (made for a spec without 'photo')"
                )
            base = self.photographed
        shape = LinearShape(base, self.deltas[:0], self.deltas)
        w = [weights.get(name, 0.0) for name in self.blendshapes] if weights else None
        return evaluate_shape(shape, None, w)

    def photographed_offsets(self) -> np.ndarray | None:
        """(N, 3): the face as photographed less the neutral face (None: not kept)."""
        return None if self.photographed is None else self.photographed - self.neutral

    def output_shape(self, size: int) -> tuple[int, int]:
        """(height, width) of an output image whose longer side is ``size`` pixels."""
        w, h = self.frame_size
        s = size / max(w, h)
        return max(1, round(h * s)), max(1, round(w * s))

    def camera(
        self, size: int, projection: str | None = None, distance: float | None = None
    ) -> Camera:
        """The fitted camera cropped to the frame and scaled so that its longer side is
        ``size`` pixels, optionally with another projection or head distance (cm; the focal
        length follows, so that the face keeps its size in the frame)."""
        fitted = self.scene.camera
        height, width = self.output_shape(size)
        s = size / max(self.frame_size)
        x0 = self.frame_center[0] - self.frame_size[0] / 2
        y0 = self.frame_center[1] - self.frame_size[1] / 2
        cx, cy = fitted.center
        camera = Camera(
            width=width,
            height=height,
            focal=fitted.focal * s,
            distance=fitted.distance,
            projection=projection or fitted.projection,
            principal_point=((cx + 0.5 - x0) * s - 0.5, (cy + 0.5 - y0) * s - 0.5),
        )
        if distance is not None:
            tz = self.pose.translation[2]
            z_avg = fitted.distance - tz
            camera = camera.replace(focal=camera.focal * distance / z_avg, distance=distance + tz)
        return camera

    def plate_at(self, size: int) -> np.ndarray:
        """The head-removed background as float32 (height, width, 3) of ``output_shape``."""
        return self._at(self.plate, size)

    def original_at(self, size: int) -> np.ndarray:
        """The photo's frame as it is (head included) as float32 of ``output_shape``."""
        return self._at(self._original(), size)

    def original_in(self, camera: Camera) -> np.ndarray:
        """The photo's frame as it is, as float32 at ``camera``'s grid (an output camera or
        its supersampled one)."""
        return self._resized(self._original(), camera.height, camera.width)

    def _original(self) -> np.ndarray:
        if self.original is None:
            raise FacesetError(
                f"the face asset of {self.identity} predates background "
                "'original'; delete its fits/ folder to fit it again"
            )
        return self.original

    def _at(self, frame: np.ndarray, size: int) -> np.ndarray:
        return self._resized(frame, *self.output_shape(size))

    @staticmethod
    def _resized(frame: np.ndarray, height: int, width: int) -> np.ndarray:
        interpolation = cv2.INTER_AREA if height < len(frame) else cv2.INTER_LINEAR
        return (
            cv2.resize(frame, (width, height), interpolation=interpolation).astype(np.float32)
            / 255.0
        )

    def save(self, path: str | Path) -> Path:
        """Write the asset as one .npz (atomically), in format ``ASSET_FORMAT``, which holds
        the inner triangles and the photo's frame (an asset read from an older format may
        lack them and is made again from its fit instead)."""
        missing = [k for k in ("inner", "original") if getattr(self, k) is None]
        if missing:
            raise FacesetError(
                f"face asset {self.identity} lacks {', '.join(missing)}, which format "
                f"{ASSET_FORMAT} holds: make it again from its fit"
            )
        path = Path(path)
        meta = {
            "format": ASSET_FORMAT,
            "identity": self.identity,
            "source": self.source,
            "blendshapes": list(self.blendshapes),
            "scene": scene_to_dict(self.scene),
            "frame_center": list(self.frame_center),
            "frame_size": list(self.frame_size),
            "fit": self.fit,
            "photographed_weights": dict(self.photographed_weights),
        }
        c = self.contour
        with atomic_path(path) as tmp, open(tmp, "wb") as fh:
            np.savez_compressed(
                fh,
                meta=np.array(json.dumps(meta)),
                neutral=self.neutral,
                deltas=self.deltas,
                keep=self.keep,
                triangles=self.triangles,
                corner_uv=self.corner_uv,
                albedo=to_uint8(self.albedo),
                plate=self.plate,
                contour_fixed=c.fixed,
                contour_vertices=c.vertices,
                contour_triangles=c.triangles,
                contour_candidate=c.candidate,
                **({} if self.inner is None else {"inner": self.inner}),
                **({} if self.original is None else {"original": self.original}),
                **({} if self.photographed is None else {"photographed": self.photographed}),
                **({} if self.glasses is None else self.glasses.to_arrays()),
                **({} if self.opacity is None else {"opacity": to_uint8(self.opacity)}),
                **({} if self.lit_opacity is None else {"lit_opacity": to_uint8(self.lit_opacity)}),
            )
        return path

    @classmethod
    def load(cls, path: str | Path) -> FaceAsset:
        """Read a saved asset by the reader of its format (:data:`FORMAT_READERS`); a format
        this code does not read is refused in one line."""
        try:
            with np.load(path) as data:
                meta = json.loads(str(data["meta"]))
                arrays = {k: data[k] for k in data.files if k != "meta"}
        except (OSError, ValueError, KeyError) as exc:
            raise FacesetError(f"{path} is not a face asset: {exc}") from None
        version = asset_format(meta, arrays)
        if version not in FORMAT_READERS:
            newer = isinstance(version, int) and version > ASSET_FORMAT
            raise FacesetError(
                f"{path} is a face asset of format {version!r}, "
                + ("newer than this faceset reads" if newer else "which faceset never wrote")
                + f" (it reads formats {', '.join(map(str, sorted(FORMAT_READERS)))}): "
                + ("update faceset, or " if newer else "")
                + "delete its fits/ folder to fit it again"
            )
        try:
            return FORMAT_READERS[version](meta, arrays)
        except (KeyError, TypeError, ValueError) as exc:
            raise FacesetError(f"{path} is not a face asset of format {version}: {exc}") from None


def asset_format(meta: dict, arrays: dict) -> object:
    """The format of a saved asset: the one its meta records, or, in files written before the
    format was recorded there, the one its arrays show (2 with the texture's opacity, else 1).

    1: opaque, the frame perhaps a square side; 2: with the texture's opacity; 3: the face as
    photographed stored as vertices (2 stored its offsets from the neutral face), every
    vertex evaluated by eq 3.4's one function, which rounds as the fit's own shapes do; 4:
    with the opacity over the frame relit."""
    if "format" in meta:
        return meta["format"]
    return 2 if "opacity" in arrays else 1


def _fields(meta: dict, arrays: dict) -> dict:
    """The fields every format stores the same way."""
    contour = ContourMatcher.from_arrays(
        arrays.pop("contour_fixed"),
        arrays.pop("contour_vertices"),
        arrays.pop("contour_triangles"),
        arrays.pop("contour_candidate"),
    )
    return dict(
        identity=meta["identity"],
        source=meta["source"],
        glasses=WornGlasses.from_arrays(arrays),
        fit=int(meta.get("fit", 0)),
        photographed_weights=tuple(meta.get("photographed_weights", {}).items()),
        blendshapes=tuple(meta["blendshapes"]),
        scene=scene_from_dict(meta["scene"]),
        frame_center=tuple(meta["frame_center"]),
        albedo=arrays.pop("albedo").astype(np.float32) / 255.0,
        contour=contour,
        neutral=arrays.pop("neutral"),
        deltas=arrays.pop("deltas"),
        keep=arrays.pop("keep"),
        triangles=arrays.pop("triangles"),
        corner_uv=arrays.pop("corner_uv"),
        plate=arrays.pop("plate"),
    )


def _photographed_from_offsets(arrays: dict) -> np.ndarray | None:
    """Formats 1 and 2 stored the face as photographed as offsets from the neutral face: the
    vertices they rendered are their sum (the same float32 sum those formats' code made)."""
    offsets = arrays.pop("photographed", None)
    return None if offsets is None else arrays["neutral"] + offsets


def _read_format_1(meta: dict, arrays: dict) -> FaceAsset:
    """Format 1, before the texture's opacity: opaque; its oldest files may lack the inner
    triangles (every triangle drawn) and the photo's frame as it is, and give the frame as
    one side (a square) instead of its width and height."""
    if "frame_size" in meta:
        frame_size = (float(meta["frame_size"][0]), float(meta["frame_size"][1]))
    else:
        frame_size = (float(meta["frame_side"]), float(meta["frame_side"]))
    photographed = _photographed_from_offsets(arrays)
    return FaceAsset(
        **_fields(meta, arrays),
        frame_size=frame_size,
        inner=arrays.pop("inner", None),
        original=arrays.pop("original", None),
        photographed=photographed,
    )


def _read_format_2(meta: dict, arrays: dict) -> FaceAsset:
    """Format 2: format 1 with the texture's opacity over the photo's own frame
    (texture/opacity.py; absent: opaque), the inner triangles and the photo's frame as it
    is."""
    return _with_opacity(meta, arrays, _photographed_from_offsets(arrays))


def _read_format_3(meta: dict, arrays: dict) -> FaceAsset:
    """Format 3: format 2 with the face as photographed stored as its vertices."""
    return _with_opacity(meta, arrays, arrays.pop("photographed", None))


def _read_format_4(meta: dict, arrays: dict) -> FaceAsset:
    """Format 4: format 3 with the opacity over the frame relit (absent: opaque)."""
    lit_opacity = _opacity(arrays.pop("lit_opacity", None))
    return _with_opacity(meta, arrays, arrays.pop("photographed", None), lit_opacity)


def _with_opacity(
    meta: dict,
    arrays: dict,
    photographed: np.ndarray | None,
    lit_opacity: np.ndarray | None = None,
) -> FaceAsset:
    """The asset of formats 2 to 4 (the face as ``photographed`` read by its format's rule;
    format 4's ``lit_opacity``)."""
    return FaceAsset(
        **_fields(meta, arrays),
        frame_size=(float(meta["frame_size"][0]), float(meta["frame_size"][1])),
        inner=arrays.pop("inner"),
        original=arrays.pop("original"),
        opacity=_opacity(arrays.pop("opacity", None)),
        lit_opacity=lit_opacity,
        photographed=photographed,
    )


def _opacity(stored: np.ndarray | None) -> np.ndarray | None:
    """The saved uint8 opacity as float32 in [0, 1]."""
    return None if stored is None else stored.astype(np.float32) / 255.0


# format -> reader; a new format: a reader here, ASSET_FORMAT raised (make re-textures and
# bakes the fits of older formats again: the format is part of its key)
FORMAT_READERS = {1: _read_format_1, 2: _read_format_2, 3: _read_format_3, 4: _read_format_4}


Frame = tuple[tuple[float, float], tuple[float, float]]  # centre, (width, height)


def tight_crop(landmarks: np.ndarray, photo_shape: tuple[int, int]) -> bool:
    """Is the photo a tight crop of the face: does the square frame of ``SQUARE_FRAMING``
    times the landmarks' bounding box reach past the photo's edge (``photo_shape`` (H, W)),
    on any side, by more than ``TIGHT_MARGIN`` of its side? A photo that shows the head with
    room round it is not (Pointing'04's 384 x 288 photos); a face cropped at the chin and the
    hairline is (Extended Yale B's 168 x 192 crops)."""
    h, w = photo_shape
    (cx, cy), (side, _) = face_frame(landmarks, SQUARE_FRAMING, photo_shape)
    overshoot = max(side / 2 - cx, cx + side / 2 - w, side / 2 - cy, cy + side / 2 - h)
    return overshoot > TIGHT_MARGIN * side


def face_frame(landmarks: np.ndarray, framing: float | str, photo_shape: tuple[int, int]) -> Frame:
    """The output frame, (centre, (width, height)) in photo pixels: a square about the centre
    of the landmarks' bounding box, ``framing`` times its larger side, or with ``framing ==
    "photo"`` the photo's own rectangle (``photo_shape`` (H, W)): every view then ends where
    the photo ends, as the images of a tight-cropped database do. ``"auto"``: the photo's
    rectangle for a :func:`tight_crop`, else the ``SQUARE_FRAMING`` square. A square framed
    past a tight crop's edge shows what the photo never held (its border pixels repeated, or
    ears and background the model invents) where the database's own images end."""
    if framing == "auto":
        framing = "photo" if tight_crop(landmarks, photo_shape) else SQUARE_FRAMING
    if framing == "photo":
        h, w = photo_shape
        return (w / 2, h / 2), (float(w), float(h))  # the frame's corner at (0, 0): x0 = 0
    lo, hi = landmarks.min(axis=0), landmarks.max(axis=0)
    centre = (lo + hi) / 2
    side = float(framing * max(hi - lo))
    return (float(centre[0]), float(centre[1])), (side, side)


def frame_of(photo: np.ndarray, centre, frame_size: tuple[float, float]):
    """The frame (``centre``, ``frame_size`` in photo pixels) of ``photo`` at most
    ``PLATE_SIZE`` pixels on its longer side: the affine map from photo to frame pixels, the
    frame's (width, height) and the crop (borders replicated where the frame leaves the
    photo)."""
    fw, fh = frame_size
    s = min(PLATE_SIZE, max(32, round(max(fw, fh)))) / max(fw, fh)
    size = (max(1, round(fw * s)), max(1, round(fh * s)))  # (width, height)
    x0, y0 = centre[0] - fw / 2, centre[1] - fh / 2
    M = np.array([[s, 0, (0.5 - x0) * s - 0.5], [0, s, (0.5 - y0) * s - 0.5]])
    crop = cv2.warpAffine(photo, M, size, flags=cv2.INTER_AREA, borderMode=cv2.BORDER_REPLICATE)
    return M, size, crop


def beyond_photo(photo_shape: tuple[int, int], M: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """(H, W) bool of a frame (:func:`frame_of`'s ``M`` and ``size``): the pixels that the
    photo (``photo_shape`` (H, W)) does not hold, or holds only within ``PHOTO_EDGE`` pixels
    of its border. A photo's outermost rows are often not the picture (a scanner's dark line,
    a JPEG's edge blocks: Pointing'04's last row is near black), and the frame's border
    replicated past the photo repeats them over the whole strip (a dark band below the neck
    that a pitched head drew up into a wedge under the chin)."""
    h, w = photo_shape
    trusted = np.zeros((h, w), np.uint8)
    trusted[PHOTO_EDGE : h - PHOTO_EDGE, PHOTO_EDGE : w - PHOTO_EDGE] = 255
    inside = cv2.warpAffine(trusted, M, size, flags=cv2.INTER_LINEAR, borderValue=0)
    return inside < 255


def _inpaint_radius(size: tuple[int, int]) -> int:
    return max(3, max(size) // 40)


def original_frame(photo: np.ndarray, centre, frame_size: tuple[float, float]) -> np.ndarray:
    """The frame of ``photo`` as photographed (:func:`frame_of`), what the photo does not hold
    (:func:`beyond_photo`) filled by inpainting (Telea 2004) from the pixels inside it: the
    clothes, neck and wall at the photo's edge carry on past it."""
    M, size, crop = frame_of(photo, centre, frame_size)
    outside = beyond_photo(photo.shape[:2], M, size)
    if not outside.any() or outside.all():
        return crop
    return cv2.inpaint(crop, outside.astype(np.uint8), _inpaint_radius(size), cv2.INPAINT_TELEA)


def plate_margin(size: tuple[int, int]) -> int:
    """The side (odd, pixels) of the square the head region grows by in the head-removed plate
    of a frame of ``size`` (width, height): ``PLATE_MARGIN`` of its longer side."""
    return max(3, int(PLATE_MARGIN * max(size))) | 1


def head_removed_plate(
    photo: np.ndarray, head: np.ndarray, centre, frame_size: tuple[float, float]
) -> np.ndarray:
    """The frame of ``photo`` (uint8 RGB) with the ``head`` mask (H, W) removed and filled
    by inpainting (Telea 2004), at most ``PLATE_SIZE`` pixels on its longer side. Where the
    frame reaches beyond the photo (tight crops) that part is filled too (mirroring the photo
    there put mirrored faces beside the head); with almost nothing of the background seen, the
    plate is the median colour of the photo's border."""
    M, size, crop = frame_of(photo, centre, frame_size)
    hole = cv2.warpAffine(
        head.astype(np.uint8) * 255,
        M,
        size,
        flags=cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_REPLICATE,
    )
    grow = plate_margin(size)
    hole = cv2.dilate((hole > 0).astype(np.uint8), np.ones((grow, grow), np.uint8))
    hole[beyond_photo(photo.shape[:2], M, size)] = 1
    if (hole == 0).mean() < MIN_BACKGROUND:
        border = np.concatenate([photo[0], photo[-1], photo[:, 0], photo[:, -1]])
        return np.broadcast_to(np.median(border, axis=0).astype(np.uint8), crop.shape).copy()
    return cv2.inpaint(crop, hole, _inpaint_radius(size), cv2.INPAINT_TELEA)


def build_asset(
    model: MorphableModel,
    result,
    maps,
    photo: np.ndarray,
    identity: str,
    source: str,
    blendshapes: list[str],
    framing: float | str,
    fit: int = 0,
    photographed: bool = False,
) -> FaceAsset:
    """The face asset of one fit (``result``, the identity's ``fit``-th) and its texture
    ``maps`` on ``photo``; with ``photographed`` it keeps the fitted expression too
    (expression ``photo``)."""
    missing = [b for b in blendshapes if b not in model.expression_names]
    if missing:
        raise FacesetError(f"model {model.name} has no blendshape(s) {', '.join(missing)}")
    index = [model.expression_names.index(b) for b in blendshapes]
    coefficients = result.scene.coefficients
    neutral = evaluate_shape(model, coefficients.shape)
    deltas = model.expression_basis[np.asarray(index, np.int64)]
    face, fitted_weights = None, ()
    if photographed:  # the fit's own shape (fitting/pipeline.py), to the bit
        face = evaluate_shape(model, coefficients.shape, coefficients.expression)
        fitted = coefficients.expression
        fitted_weights = tuple(
            (model.expression_names[i], round(float(w), 4)) for i, w in enumerate(fitted) if w != 0
        )
    scene = result.scene.replace(lighting=maps.lighting)
    photo8 = to_uint8(photo)
    glasses = None
    if model.landmarks is not None:
        glasses = WornGlasses.of(
            maps.glasses, photo8, neutral, model.landmarks, scene.pose, scene.camera
        )
    silhouette = make_renderer(model.triangles).render(result.vertices, scene).alpha > 0
    head = head_region(photo8, result.landmarks, silhouette) | silhouette
    centre, frame_size = face_frame(result.reprojected, framing, photo.shape[:2])
    return FaceAsset(
        identity=identity,
        source=source,
        neutral=neutral,
        blendshapes=tuple(blendshapes),
        deltas=deltas,
        keep=model.surface_indices(),
        triangles=model.surfaces().triangles.astype(np.int32),
        corner_uv=maps.texels.corner_uv.astype(np.float32),
        albedo=maps.albedo,
        scene=scene,
        frame_center=centre,
        frame_size=frame_size,
        plate=head_removed_plate(photo8, head, centre, frame_size),
        contour=ContourMatcher(model),
        inner=model.surfaces().inner_triangles(),
        original=original_frame(photo8, centre, frame_size),
        glasses=glasses,
        fit=fit,
        photographed=face,
        photographed_weights=fitted_weights,
        opacity=maps.opacity,
        lit_opacity=maps.lit_opacity,
    )
