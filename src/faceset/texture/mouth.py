"""The mouth's interior where the photo does not show it: teeth, gums and tongue, and the
socket, coloured from the person's own colours instead of whatever the fill reaches.

A model without a colour basis (ICT) has no albedo for the inside of the mouth: every colour
comes from the photo, and a closed-mouth photo shows none of it. Filled as the other inner
parts are (from the texels the photo saw of any of them: mostly the eyes' whites and irises),
the teeth came out blue-grey and the socket grey, and an open-mouth view was a dark blob with
fragments of teeth. So, for each of the three parts of the model data's ``mouth_parts``:

1. **The photo's own** where it shows the part: every seen texel keeps its sample (what the
   photo's own pose and expression draw of the mouth, the lips' gap of a closed mouth
   included, stays the photo's), and teeth with at least ``MIN_SEEN`` trusted seen texels
   (at 512 px a tile) fill their unseen texels from those alone (push-pull within the
   teeth's bounding box, fill.py), so a smile's teeth continue as the person's teeth. Seen
   teeth are trusted where their albedo is lighter than the lips' (a closed mouth fitted
   slightly open puts lip texels on the teeth, and a smile's dark gaps between them).
2. **Derived** where the photo does not show it (albedo, per channel; ``lips`` the median
   albedo of the seen lips, the outer-lip landmarks' region of the face):
   - teeth (fewer trusted seen texels than ``MIN_SEEN``): a warm off-white, ``TEETH`` scaled
     so that its lightness is ``TEETH_OVER_LIPS`` times the lips' (the photo's exposure, as
     de-lit; at most ``TEETH_MAX``);
   - gums and tongue: the lips darkened, ``GUMS`` x lips;
   - socket: the lips darkened to a red-brown, ``SOCKET`` x lips.
   The gums' and the socket's unseen texels are never continued from their seen ones: what a
   photo shows of them is the lips' inner edge (a closed mouth) or the front of a shadowed
   interior (an open one), and continued, a closed mouth's lip line coloured the whole
   socket the lips' pink.
   The texture (the photo's lighting) of a derived texel is its albedo lit as the lips were.
   Beside the part's seen texels a derived texel takes their colour by exp(-d / ``NEAR_SEEN``),
   d its distance from them in texels: the model's closed lips leave a gap through which a
   closed-mouth photo shows the dark line between the lips, and the texels just beyond what
   it saw there, drawn at the photo's own pose, were a dotted white line of derived teeth.
   Every unseen texel of the three parts, derived or continued, is darkened by its cavity
   depth w (render/cavity.py), times 1 - ``OCCLUDED`` w: the views light the interior
   through its opening without a visibility factor (the photo's seen interior carries its
   own occlusion), so the occlusion of what the photo did not show is in its albedo.
3. **De-lit as drawn**: a seen texel inside the cavity (render/cavity.py: depth w > 0) is
   divided by the cavity's shading (its own normal's and the light through the opening's,
   blended by w) instead of by its own normal's alone, so that a view at the photo's light
   draws the photo's mouth back.

Without the model's mouth parts (the synthetic head) nothing changes.
"""

from __future__ import annotations

import cv2
import numpy as np

from ..model.morphable import MorphableModel
from ..render.cavity import cavity_depth, cavity_shading
from ..scene import Lighting
from .atlas import TexelMap
from .fill import push_pull

PARTS = ("teeth", "gums", "socket")  # the label of part k is k + 1; the lips are LIPS
LIPS = len(PARTS) + 1
MIN_SEEN = 200  # trusted seen teeth texels (at 512 px a tile) to continue the photo's teeth
TEETH = (0.93, 0.88, 0.78)  # warm off-white (its chroma; the lightness follows the lips)
TEETH_OVER_LIPS = 1.5  # the teeth's lightness over the lips' (Rec. 601 luma of the albedo)
TEETH_MAX = 0.92  # the teeth's luma at most this
GUMS = (0.8, 0.8, 0.8)  # gums and tongue: the lips' albedo times this
SOCKET = (0.5, 0.4, 0.35)  # the socket: the lips' albedo times this (darker, browner)
NEAR_SEEN = 4.0  # texels (at 512 px a tile): a derived texel this near a seen one keeps 1/e
# of the seen colour
OCCLUDED = 0.5  # an unseen texel deep in the mouth (w = 1) keeps 1 - this of its colour
MIN_LIP_TEXELS = 20  # seen lip texels needed to derive from the lips (else the inner parts' fill)
LIP_FRONT = 1.0  # cm: lip texels lie at most this far behind the mouth's corners
LUMA = np.array([0.299, 0.587, 0.114], np.float32)


def mouth_labels(model: MorphableModel, texels: TexelMap, points: np.ndarray) -> np.ndarray:
    """(H, W) int8 label of each texel: k + 1 for the mouth part ``PARTS[k]`` (the model data's
    ``mouth_parts``), ``LIPS`` for the lips (the face's texels within the outer-lip landmarks
    48-59 on the mean head ``points`` (H, W, 3) seen from the front, no farther back than
    ``LIP_FRONT`` behind the mouth's corners), 0 elsewhere (all 0 without mouth parts)."""
    labels = np.zeros(texels.shape, np.int8)
    names = model.data.mouth_parts
    if not names or model.landmarks is None:
        return labels
    vertex_part = np.zeros(model.n_vertices, np.int8)
    for k, role in enumerate(PARTS):
        prefix = names.get(role)
        for region, index in model.regions.items():
            if prefix is not None and region.startswith(prefix):
                vertex_part[index] = k + 1
    if not vertex_part.any():
        return labels
    rows, cols = np.nonzero(texels.covered)
    corners = model.triangles[texels.triangle[rows, cols]]
    labels[rows, cols] = vertex_part[corners[:, 0]]  # a triangle lies within one part
    face = model.regions.get("face")
    on_face = np.zeros(model.n_vertices, bool)
    on_face[np.arange(model.n_vertices) if face is None else face] = True
    marks = model.mean[model.landmarks]
    lips = on_face[corners].all(axis=1) & _inside(marks[48:60, :2], points[rows, cols, :2])
    lips &= points[rows, cols, 2] > marks[[48, 54], 2].mean() - LIP_FRONT
    labels[rows[lips], cols[lips]] = LIPS
    return labels


def _inside(polygon: np.ndarray, xy: np.ndarray, cell: float = 0.02) -> np.ndarray:
    """(M,) bool: which points ``xy`` (M, 2) lie inside ``polygon`` (K, 2), on a grid of
    ``cell`` (the polygon rasterised)."""
    low = polygon.min(axis=0)
    size = np.ceil((polygon.max(axis=0) - low) / cell).astype(int) + 1
    grid = np.zeros((size[1], size[0]), np.uint8)
    cv2.fillPoly(grid, [np.round((polygon - low) / cell).astype(np.int32)], 1)
    ij = np.round((xy - low) / cell).astype(np.int64)
    ok = (ij >= 0).all(axis=1) & (ij[:, 0] < size[0]) & (ij[:, 1] < size[1])
    out = np.zeros(len(xy), bool)
    out[ok] = grid[ij[ok, 1], ij[ok, 0]] > 0
    return out


def _box(region: np.ndarray) -> tuple[slice, slice]:
    """The bounding box of a (H, W) bool ``region``, as slices."""
    rows, cols = np.nonzero(region)
    return slice(rows.min(), rows.max() + 1), slice(cols.min(), cols.max() + 1)


def _filled_within(maps: np.ndarray, known: np.ndarray, region: np.ndarray) -> np.ndarray:
    """The push-pull fill (fill.py) of ``maps`` from the ``known`` texels over the bounding
    box of ``region`` alone: over the whole atlas the pyramid's coarsest cells hold tiles with
    no known texel, whose zeros the upsampling blends into the region (a part seen in a few
    specks filled darker than any of them)."""
    box = _box(region)
    # three channels at a time: OpenCV's area resampling of a box of any size takes at most 4
    channels = [np.ascontiguousarray(maps[box][..., c : c + 3]) for c in (0, 3)]
    return np.concatenate([push_pull(m, known[box]) for m in channels], axis=2)


def model_cavity(model: MorphableModel) -> np.ndarray:
    """(N,) float32 cavity depth of each vertex of ``model`` (render/cavity.py) on its mean
    head; 0 everywhere without landmarks."""
    if model.landmarks is None:
        return np.zeros(model.n_vertices, np.float32)
    return cavity_depth(model.mean, model.triangles, model.inner_triangles(), model.landmarks)


def texel_cavity(model: MorphableModel, texels: TexelMap) -> np.ndarray:
    """(H, W) float32 cavity depth of each texel (render/cavity.py) on the mean head."""
    out = np.zeros(texels.shape, np.float32)
    depth = model_cavity(model)
    rows, cols = np.nonzero(texels.covered)
    corners = model.triangles[texels.triangle[rows, cols]]
    out[rows, cols] = np.einsum("mk,mk->m", texels.barycentric[rows, cols], depth[corners])
    return out


def mouth_interior(
    maps: np.ndarray,
    known: np.ndarray,
    labels: np.ndarray,
    cavity: np.ndarray,
    normal: np.ndarray,
    lighting: Lighting,
    min_shading: float,
) -> np.ndarray:
    """``maps`` (H, W, 6: the texture, then the albedo) with the mouth's interior completed
    (module docstring); ``known`` (H, W) the texels the photo saw, ``labels`` of
    :func:`mouth_labels`, ``cavity`` of :func:`texel_cavity`, ``normal`` (H, W, 3) each
    texel's unit normal at the photo's pose, ``lighting`` the albedo's (the rescaled fitted
    light) and ``min_shading`` the least divisor of the de-lighting in its scale."""
    if not (labels > 0).any():
        return maps
    maps = maps.copy()
    inside = known & (labels > 0) & (labels < LIPS) & (cavity > 0)
    if inside.any():
        diffuse, specular = cavity_shading(normal[inside], cavity[inside], lighting)
        maps[inside, 3:] = (maps[inside, :3] - specular) / np.maximum(diffuse, min_shading)
    size = labels.shape[0]
    min_seen = max(1, round(MIN_SEEN * (size / 512) ** 2))
    lip_texels = known & (labels == LIPS)
    if lip_texels.sum() < MIN_LIP_TEXELS:
        return maps  # no lips seen: the inner parts' fill stays
    lips = np.median(maps[lip_texels, 3:], axis=0)
    lit_as_lips = np.median(maps[lip_texels, :3], axis=0) / np.maximum(lips, 1e-3)
    derived = {
        "teeth": np.asarray(TEETH, np.float32)
        * min(TEETH_MAX, TEETH_OVER_LIPS * float(LUMA @ lips))
        / float(LUMA @ np.asarray(TEETH, np.float32)),
        "gums": np.asarray(GUMS, np.float32) * lips,
        "socket": np.asarray(SOCKET, np.float32) * lips,
    }
    for k, role in enumerate(PARTS):
        part = labels == k + 1
        trusted = known & part
        if role == "teeth":
            trusted &= maps[..., 3:] @ LUMA > float(LUMA @ lips)
        unseen = part & ~known
        if not unseen.any():
            continue
        box = _box(part)
        if role == "teeth" and trusted.sum() >= min_seen:
            maps[unseen] = _filled_within(maps, trusted, part)[unseen[box]]
        else:
            albedo = np.clip(derived[role], 0.0, 1.0).astype(np.float32)
            colour = np.concatenate([albedo * lit_as_lips, albedo])
            seen = known & part
            if seen.any():
                # beside what the photo saw, its colour (a closed mouth's lip gap, drawn at
                # the photo's own pose, stays the photo's dark line, not a row of teeth)
                gap = cv2.distanceTransform((~seen[box]).astype(np.uint8), cv2.DIST_L2, 3)
                near = np.exp(-gap / (NEAR_SEEN * size / 512))[unseen[box]][:, None]
                own = _filled_within(maps, seen, part)[unseen[box]]
                maps[unseen] = near * own + (1.0 - near) * colour
            else:
                maps[unseen] = colour
        maps[unseen] *= (1.0 - OCCLUDED * cavity[unseen])[:, None]
    return maps
