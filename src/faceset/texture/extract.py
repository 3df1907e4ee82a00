"""The photo onto the fitted face: a UV texture (the photo's own lighting), an albedo (the
photo divided by the fitted shading), the visibility of each texel and its opacity over the
photo's own frame (opacity.py).

``projection`` (default): each texel samples the photo where the photo sees it (projection.py),
de-lit by the fitted Stage II shading at its own normal, completed from the mirrored side and
then by a push-pull fill (fill.py): the unseen scalp from the photo's hair, the rest from its
skin (hair.py); clothing seen on the neck counts as unseen (clothing.py). ``mls``: the
dissertation's chapter 6 mapping, a Moving Least Squares warp from the landmarks' texture
positions to the photo's landmarks (mls.py), sampled by backward mapping. Either way the parts
that are not skin (eyeballs, teeth, mouth) take the photo where it saw them and keep the
model's painted colours where it did not; the mouth's interior where it did not is coloured
from the person's lips (mouth.py).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import cv2
import numpy as np

from ..image.io import to_float, to_uint8
from ..model.morphable import DEFAULT_SKIN, MorphableModel
from ..model.precomputed import cached_arrays, code_digest
from ..render import make_renderer, shading_terms
from ..scene import Lighting, Scene
from .atlas import TexelMap, texel_map
from .clothing import clothing_texels, collar_texels, neck_texels, under_jaw_texels
from .ears import ear_texels
from .fill import inpaint, mirror_texels, push_pull, symmetric_merge
from .glasses import Glasses, find_glasses
from .hair import beyond_outline, hair_beyond, hair_texels, scalp_and_cheeks
from .mls import mls_warp
from .mouth import mouth_interior, mouth_labels, texel_cavity
from .opacity import face_texels, lit_opacity, neck_fade, texture_opacity
from .person import FALLBACK, NETWORK, person_probability
from .projection import sample_photo
from .segment import head_region, trusted_person

METHODS = ("projection", "mls")
MIN_SHADING = 0.08  # de-lighting divides by at least this
# below this share of the fullest shading on the face, a texel's albedo (photo / shading)
# blends into that of the better-lit texels around it (push-pull; _trusted_albedo)
SHADING_TRUST = 0.5
ALBEDO_CLIP_PERCENT = 0.01  # of the seen texels' albedo values, at most this share clips at 1
MIN_SEEN_PART_TEXELS = 50  # fewer seen eye/mouth texels than this: use the painted colours
FRAME_GROW = 1  # texels of a 512 px tile: a glasses frame's texels grown by this (its halo)
INPAINT_RADIUS = 4.0  # texels of a 512 px tile: the neighbourhood a frame texel is painted from


@dataclass(frozen=True)
class FaceTexture:
    """A fitted face's texture maps, on the atlas of ``texels``."""

    texture: np.ndarray  # (H, W, 3) float32: the photo, as lit in the photo
    albedo: np.ndarray  # (H, W, 3) float32: the photo divided by the fitted shading
    visibility: np.ndarray  # (H, W) float32: how well the photo saw each texel (0: not at all)
    texels: TexelMap
    method: str
    lighting: Lighting  # the fitted light, rescaled so that albedo * shading = the photo
    glasses: Glasses | None = None  # what the photo showed of glasses (None: not looked for)
    opacity: np.ndarray | None = None  # (H, W) float32: the model's share over the photo's
    # own frame (opacity.py); None: opaque everywhere
    segmentation: str | None = None  # what found the head region: person.NETWORK (with the
    # colour model) or person.FALLBACK (the colour model alone); None: not segmented
    lit_opacity: np.ndarray | None = None  # (H, W) float32: the model's share over the frame
    # relit (opacity.lit_opacity); None: opaque everywhere


@dataclass(frozen=True)
class PreparedAtlas:
    """What depends only on the model and the atlas size, computed once per model."""

    surfaces: MorphableModel
    keep: np.ndarray  # surface vertices in the full model
    texels: TexelMap
    mirror: np.ndarray
    part: np.ndarray
    painted: np.ndarray
    scalp: np.ndarray
    cheeks: np.ndarray
    neck: np.ndarray
    opaque: np.ndarray  # the face proper and the inner parts: never the frame's (opacity.py)
    fade: np.ndarray  # the neck's fade toward its border (opacity.py)
    under_jaw: np.ndarray  # the jaw's lower edge, its underside and the throat (clothing.py)
    ears: np.ndarray  # the ears (ears.py)
    mouth: np.ndarray  # the mouth's parts and the lips, labelled (mouth.py)
    cavity: np.ndarray  # the mouth's cavity depth (render/cavity.py)


# the modules whose code computes a prepared atlas: a change to any rebuilds the disk cache
ATLAS_MODULES = (
    __name__,
    "faceset.texture.atlas",
    "faceset.texture.fill",
    "faceset.texture.hair",
    "faceset.texture.clothing",
    "faceset.texture.ears",
    "faceset.texture.opacity",
    "faceset.texture.mouth",
    "faceset.render.cavity",
    "faceset.render.lod",
    "faceset.render.raster",
)


@functools.lru_cache(maxsize=4)
def prepared_atlas(model: MorphableModel, size: int) -> PreparedAtlas:
    """The model's atlas at tile ``size`` with its model-only masks: computed once per model
    and kept on disk (model/precomputed.py)."""
    surfaces = model.surfaces()
    params = {"size": size, "code": code_digest(ATLAS_MODULES)}
    arrays = cached_arrays(model, "atlas", params, lambda: _atlas_arrays(surfaces, size))
    texels = TexelMap(
        size=int(arrays["size"]),
        tiles=int(arrays["tiles"]),
        triangle=arrays["triangle"],
        barycentric=arrays["barycentric"],
        corner_uv=arrays["corner_uv"],
    )
    return PreparedAtlas(
        surfaces,
        model.surface_indices(),
        texels,
        *(arrays[name] for name in PREPARED_MASKS),
    )


PREPARED_MASKS = (
    "mirror",
    "part",
    "painted",
    "scalp",
    "cheeks",
    "neck",
    "opaque",
    "fade",
    "under_jaw",
    "ears",
    "mouth",
    "cavity",
)


def _atlas_arrays(surfaces: MorphableModel, size: int) -> dict[str, np.ndarray]:
    """The arrays of a prepared atlas of the model's ``surfaces`` (PreparedAtlas)."""
    texels = texel_map(surfaces, size)
    points = texels.surface_points(surfaces.mean, surfaces.triangles)  # on the mean head
    mirror = mirror_texels(texels, points)
    part, painted = _painted_parts(surfaces, texels)
    scalp, cheeks = scalp_and_cheeks(texels, surfaces, points)
    neck = neck_texels(texels, surfaces, points) & ~scalp & ~part
    opaque = (face_texels(texels, surfaces, points) & ~neck) | part
    return {
        "size": np.int64(texels.size),
        "tiles": np.int64(texels.tiles),
        "triangle": texels.triangle,
        "barycentric": texels.barycentric,
        "corner_uv": texels.corner_uv,
        "mirror": mirror,
        "part": part,
        "painted": painted,
        "scalp": scalp & ~part,
        "cheeks": cheeks & ~part,
        "neck": neck,
        "opaque": opaque,
        "fade": neck_fade(texels, surfaces, points),
        "under_jaw": under_jaw_texels(texels, surfaces, points) & ~part,
        "ears": ear_texels(texels, surfaces, points) & ~scalp & ~part,
        "mouth": mouth_labels(surfaces, texels, points),
        "cavity": texel_cavity(surfaces, texels),
    }


def _painted_parts(model: MorphableModel, texels: TexelMap) -> tuple[np.ndarray, np.ndarray]:
    """Texels of the non-skin parts, and their painted colours from the model."""
    colours = model.default_colours() if model.colour_mean is None else model.colour()
    is_part = ~np.all(colours == np.float32(DEFAULT_SKIN), axis=1)
    if model.colour_mean is not None:
        is_part[:] = False  # a colour model paints nothing by name: everything is skin
    rows, cols = np.nonzero(texels.covered)
    corners = model.triangles[texels.triangle[rows, cols]]
    part = np.all(is_part[corners], axis=1)
    painted = np.zeros(texels.shape + (3,), np.float32)
    mask = np.zeros(texels.shape, bool)
    b = texels.barycentric[rows[part], cols[part]]
    painted[rows[part], cols[part]] = np.einsum("mk,mkc->mc", b, colours[corners[part]])
    mask[rows[part], cols[part]] = True
    return mask, painted


@dataclass(frozen=True)
class PhotoReading:
    """What the texture reads of the photo and its landmarks alone, the same for every fit of
    them: the person probability the head region trusts (segment.trusted_person; None: the
    colour model alone, or not segmented) and the glasses frame (glasses.py; None: not looked
    for)."""

    person: np.ndarray | None  # (H, W) float32
    glasses: Glasses | None


def read_photo_alone(
    photo: np.ndarray, landmarks: np.ndarray | None, *, segment: bool = True, glasses: bool = True
) -> PhotoReading:
    """:class:`PhotoReading` of an RGB uint8 or float ``photo`` with its ``landmarks`` (68, 2),
    as :func:`extract_texture` reads it with ``segment`` and ``glasses`` (nothing without
    landmarks)."""
    if landmarks is None:
        return PhotoReading(None, None)
    marks = np.asarray(landmarks, float)
    person = trusted_person(person_probability(to_uint8(photo)), marks) if segment else None
    return PhotoReading(person, find_glasses(photo, marks) if glasses else None)


def extract_texture(
    photo: np.ndarray,
    model: MorphableModel,
    vertices: np.ndarray,
    scene: Scene,
    *,
    landmarks: np.ndarray | None = None,
    landmark_vertices: np.ndarray | None = None,
    size: int = 512,
    method: str = "projection",
    segment: bool = True,
    glasses: bool = True,
    reading: PhotoReading | None = None,
) -> FaceTexture:
    """Texture maps of the surfaces of ``model`` fitted as ``vertices`` (full model) under
    ``scene`` (the photo's camera, pose and fitted light) from an RGB uint8 or float photo.

    ``mls`` needs the image ``landmarks`` and their model ``landmark_vertices``. With
    ``segment`` (and landmarks) only the photo's head region is sampled (segment.py). With
    ``glasses`` (and landmarks) a frame of glasses found in the photo is not sampled: its
    texels fill from the mirrored side and the surrounding skin (glasses.py). ``reading``:
    :func:`read_photo_alone` of this photo, landmarks and settings, made for an earlier fit
    of it (read here where None).
    """
    if method not in METHODS:
        raise ValueError(f"texture method must be one of {', '.join(METHODS)}")
    if reading is None:
        reading = read_photo_alone(photo, landmarks, segment=segment, glasses=glasses)
    person, frames = reading.person, reading.glasses
    del reading  # the caller's to keep (its person probability is photo-sized)
    photo8 = to_uint8(photo)  # a uint8 photo as it is (the float one rounds back to it)
    photo = to_float(photo)
    atlas = prepared_atlas(model, size)
    surfaces, keep, texels = atlas.surfaces, atlas.keep, atlas.texels
    verts = vertices[keep]
    raster = make_renderer(surfaces.triangles).raster(verts, scene)
    region, segmentation = None, None
    if segment and landmarks is not None:
        segmentation = FALLBACK if person is None else NETWORK
        region = head_region(photo8, np.asarray(landmarks, float), raster.mask, person)
    del person  # photo-sized, done with
    exclude = frames.mask if frames is not None and frames.detected else None
    sample = sample_photo(photo, texels, surfaces.triangles, verts, scene, raster, region, exclude)
    colour_seen, weight = sample.colour, sample.weight
    if method == "mls":
        if landmarks is None or landmark_vertices is None:
            raise ValueError("the MLS mapping needs the landmarks and their model vertices")
        colour_seen, weight = _mls_colour(
            photo, surfaces, texels, keep, landmarks, landmark_vertices
        )
    beyond = None  # the photo's hair outside the fitted outline, above the brows (hair.py)
    if region is not None:
        beyond = beyond_outline(photo, region, raster.mask, landmarks)
    del photo, photo8, raster, region  # photo-sized: the rest is in texture space
    covered = texels.covered
    diffuse, specular = shading_terms(sample.normal[covered], scene.lighting)
    albedo_seen = np.zeros_like(colour_seen)
    albedo_seen[covered] = (colour_seen[covered] - specular) / np.maximum(diffuse, MIN_SHADING)
    albedo_seen = _trusted_albedo(albedo_seen, diffuse, covered, covered & (weight > 0))
    # The fitted light's overall scale is arbitrary (the colour transform shares it): scale
    # the light up where the photo is brighter than the shading, so the albedo fits in [0, 1]
    # without clipping (clipping darkened highlights in the re-render) and albedo * shading
    # stays the photo; only the brightest ALBEDO_CLIP_PERCENT of the seen texels (stray
    # samples) may clip (a larger share clipped real highlights: docs/texture.md).
    seen_albedo = albedo_seen[covered][weight[covered] > 0]
    top = 100.0 - ALBEDO_CLIP_PERCENT
    light_scale = max(1.0, float(np.percentile(seen_albedo, top))) if seen_albedo.size else 1.0
    albedo_seen /= light_scale
    lighting = _scaled(scene.lighting, light_scale)
    # the texture and the albedo side by side (six channels): one merge and one fill for both
    maps, seen = symmetric_merge(
        np.concatenate([colour_seen, albedo_seen], axis=2), weight, atlas.mirror
    )
    # eyes, teeth and mouth: the photo where it saw them (the person's own eyes), the model's
    # painted colours elsewhere; the smooth fill is for skin only
    part = atlas.part
    known = seen > 0
    unknown = clothing_texels(maps[..., 3:], known & ~part, atlas.neck, atlas.cheeks)
    # hair over the ears or the wall past them: not the ear (ears.py), the same test
    unknown |= clothing_texels(maps[..., 3:], known & ~part, atlas.ears, atlas.cheeks)
    hidden = unknown.copy()  # what the photo's own pixels show there (opacity.lit_opacity)
    # the collar test on the photo's own colours: a jaw's underside the fitted light barely
    # reaches de-lights lighter than the cheeks, yet it is darker than them in the photo
    unknown |= collar_texels(maps[..., :3], known & ~part, atlas.under_jaw, atlas.cheeks)
    if sample.excluded is not None:
        # a glasses frame: its mirror lies under the other half of the frame (or behind the
        # other lens), so it fills from the skin around it
        unknown |= sample.excluded & ~part
    known &= ~unknown
    opacity = texture_opacity(
        texels, sample.facing, (weight > 0) & ~unknown, atlas.mirror, atlas.opaque, atlas.fade
    )
    lit = lit_opacity(
        texels, atlas.fade, weight > 0, hidden & (weight > 0), atlas.ears, atlas.scalp, opacity
    )
    skin_known = known & ~part
    hair = hair_texels(maps[..., 3:], skin_known, atlas.scalp, atlas.cheeks)
    skin_known &= ~hair
    maps = np.where(known[..., None], maps, push_pull(maps, skin_known))
    scalp = atlas.scalp & ~known
    if hair.any():
        # the unseen scalp continues the photo's hair (the rest of the unseen skin its skin)
        maps[scalp] = push_pull(maps, hair)[scalp]
    elif beyond is not None:
        # no hair seen on the scalp, but beyond the model's outline: short hair over a skull
        # the model draws lower than the person's
        seen_scalp = skin_known & atlas.scalp
        found = hair_beyond(
            maps[skin_known & atlas.cheeks, 3:],
            beyond,
            maps[seen_scalp, 3:],
            maps[seen_scalp, :3],
        )
        if found is not None:
            maps[scalp] = np.concatenate(found)
    unseen_part = part & ~known
    part_known = known & part
    if part_known.sum() >= MIN_SEEN_PART_TEXELS:
        # continue what the photo showed of the eyes (not a white painted sclera, which made
        # the eyes stare where the model's eyelids open wider than the person's)
        maps[unseen_part] = push_pull(maps, part_known)[unseen_part]
    else:
        maps[unseen_part] = np.tile(atlas.painted[unseen_part], 2)
    # the mouth's interior: its own seen colours, else the person's (mouth.py)
    maps = mouth_interior(
        maps, known, atlas.mouth, atlas.cavity, sample.normal, lighting, MIN_SHADING * light_scale
    )
    if sample.excluded is not None and sample.excluded.any():
        # the glasses frame: painted in from the texels around it, so that a brow crossed by
        # the frame's top bar carries on across it (fill.inpaint)
        scale = texels.size / 512
        grow = 2 * max(1, round(FRAME_GROW * scale)) + 1
        frame = cv2.dilate(sample.excluded.astype(np.uint8), np.ones((grow, grow), np.uint8))
        maps = inpaint(maps, frame.astype(bool) & covered & ~part, INPAINT_RADIUS * scale)
    texture, albedo = maps[..., :3], maps[..., 3:]
    return FaceTexture(
        texture=np.clip(texture, 0, 1),
        albedo=np.clip(albedo, 0, 1),
        visibility=weight.astype(np.float32),
        texels=texels,
        method=method,
        lighting=lighting,
        glasses=frames,
        opacity=opacity,
        segmentation=segmentation,
        lit_opacity=lit,
    )


def _trusted_albedo(
    albedo: np.ndarray, diffuse: np.ndarray, covered: np.ndarray, seen: np.ndarray
) -> np.ndarray:
    """The de-lit albedo (H, W, 3) where the photo's light reached the surface, its
    surroundings' where it barely did; ``diffuse`` (M, 3) at the ``covered`` texels, ``seen``
    (H, W) the texels the photo saw.

    Dividing by a small shading multiplies every error of the fit there: at creases the light
    meets at grazing angles (the lips' edges, the nostrils, the eyelids' rims, under the jaw
    for a flash on the camera axis), a normal a few degrees off or a little bounced light turns
    into an albedo several times the skin's, which shows as a bright line wherever a view lights
    that crease better than the photo did. An error e in the photo becomes e / s in the albedo,
    so each seen texel is trusted in proportion to s^2 (inverse variance):
    t = min(1, s / (SHADING_TRUST s_full))^2, with s its diffuse shading (ambient +
    directional, the channels' mean) and s_full the fullest on the seen face (the 99th
    percentile); t weights it in a push-pull fill of the albedo (fill.py), so that at level 0
    the result is t * own + (1 - t) * the trusted neighbourhood's. Under soft light (an ambient
    share above SHADING_TRUST) every texel keeps its own. The square (rather than t linear
    in s) follows from the inverse variance; its effect on recognition: docs/validation.md.
    """
    shade = np.zeros(covered.shape, np.float32)
    shade[covered] = diffuse.mean(axis=1)
    if not seen.any():
        return albedo
    full = float(np.percentile(shade[seen], 99))
    trust = np.where(seen, np.clip(shade / max(SHADING_TRUST * full, 1e-9), 0.0, 1.0) ** 2, 0.0)
    if np.all(trust[seen] >= 1.0):
        return albedo  # soft light: every texel keeps its own (and the fill is 0.7 s at 512 px)
    out = albedo.copy()
    out[seen] = push_pull(albedo, trust)[seen]
    return out


def _scaled(lighting: Lighting, factor: float) -> Lighting:
    """The light with its diffuse part ``factor`` times as intense (ambient, directional and
    SH) and the same specular highlights (K_s divided by the factor)."""
    lights = tuple(
        light.replace(intensity=tuple(np.asarray(light.intensity) * factor))
        for light in lighting.lights
    )
    sh = lighting.spherical_harmonics
    return lighting.replace(
        ambient=tuple(np.asarray(lighting.ambient) * factor),
        lights=lights,
        spherical_harmonics=None if sh is None else (np.asarray(sh) * factor).tolist(),
        specular=lighting.specular / factor,
    )


def _mls_colour(photo, surfaces, texels: TexelMap, keep, landmarks, landmark_vertices):
    """The MLS warp (sec 6.3.4): handles at the landmark vertices' atlas positions (p) move to
    the photo's landmarks (q); each texel samples the photo at f(texel)."""
    local = np.full(keep.max() + 1, -1)
    local[keep] = np.arange(len(keep))
    vertex = local[np.asarray(landmark_vertices)]
    # the atlas position of a vertex: a corner of one of its triangles
    handles = np.zeros((len(vertex), 2))
    for k, v in enumerate(vertex):
        t, c = np.argwhere(surfaces.triangles == v)[0]
        u, w = texels.corner_uv[t, c]
        h, width = texels.shape
        handles[k] = (u * (width - 1), (1.0 - w) * (h - 1))
    colour = mls_warp(photo, handles, np.asarray(landmarks, float), texels.shape, "rigid")
    # only the face's tile, within the hull of the handles, is trusted
    hull = cv2.convexHull(handles.astype(np.float32))
    inside = np.zeros(texels.shape, np.uint8)
    cv2.fillConvexPoly(inside, np.round(hull[:, 0]).astype(np.int32), 1)
    weight = (inside.astype(bool) & texels.covered).astype(np.float32)
    return colour.astype(np.float32) * weight[..., None], weight
