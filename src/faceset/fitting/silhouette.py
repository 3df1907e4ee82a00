"""The silhouette term: the fitted head's outline matched to the photo's head region.

The landmarks fix the face inside the jaw; the cheeks below the eyes, the jaw behind the jaw
points and the sides of the neck are only fixed by the model's prior, so the fitted outline
lies over the background where the model is wider than the person and inside the person where
it is narrower. With the pose fixed, the outline is fitted to the head region (a segmentation
of the photo, by the :class:`Segmentation` handed in: texture/segment.py's) by iterative
closest points along the outline's normal (the contour ICP of Zhu et al. 2015 and of eos's
``fit_shape_and_pose``, there on the jaw points):

1. The outline vertices: the occluding-contour vertices (geometry/visibility.py) of the skin
   (face, head and neck) below the eyes (model y under the eye landmarks') and above the
   shoulders (``NECK_LENGTH`` inter-ocular distances under the chin) that project onto
   the edge of the rendered head's mask (within ``ON_EDGE`` px: not the nose's or the
   chin's inner contours). Their outward image normal n_j is the gradient of the mask's
   signed distance, smoothed.
2. Each one's target: the head region's boundary nearest to x_j along n_j, within a band of
   ``SEARCH_BAND`` inter-ocular distances, y_j = x_j + s_j n_j. None where the band holds no
   boundary, where the target lies at the photo's border, where the boundary runs along the
   bottom (n_j pointing down: the neck's cut against the clothes) or where the region's
   inner side there is not skin (the median over ``INNER_DEPTHS`` inside the boundary of
   the distance from the cheeks' colour in the photo, more than ``SKIN_SIGMAS`` robust
   standard deviations: the :class:`Segmentation`'s skin model, texture/hair.py's in Lab;
   not at the boundary itself, where a fuzzy hair edge blends with the wall): hair against
   the wall (the person's outline there is the hair's, not the head's) or a collar.
3. The targets join the landmark least squares (linear_shape.py) as point-to-line terms,
   with the inner face held where the landmarks put it:

       E = sum_i w_i |x_i - L_i|^2 / iod^2
           + sum_j (lambda rho_j / M) (n_j . (x_j - y_j))^2 / iod^2
           + sum_k (mu / P) |X_k(alpha) - X_k(alpha_0)|^2 / iod_model^2
           + sigma^2 |alpha|^2,

   with the robust Geman-McClure weight rho_j = (1 + (s_j / c)^2)^-2 (c = ``ROBUST_SCALE``
   iod) and the whole outline weighing ``OUTLINE_WEIGHT`` (lambda, in landmarks) over its M
   points. X_k are the P model points (cm) of the inner face (the hull of the brows, eyes,
   nose and mouth, every ``INTERIOR_STRIDE``-th vertex) and alpha_0 the landmark solution:
   the shape modes are global, and without the hold (mu = ``HOLD_WEIGHT``) the outline moved
   the inner face too (its depth, which the landmarks do not see), which made the fits of
   one person's photos disagree (bench/texture.py's cross-view PSNR; docs/texture.md). The
   expression weights keep the landmark solution (an outline is no evidence of a smile or
   a blink). The jaw landmarks' sliding vertices are re-picked on the new shape; ``ROUNDS``
   rounds of (outline, targets, solve).

The head region is segmented once, seeded by the landmark fit's silhouette, and kept fixed
over the rounds: the fit never re-seeds the segmentation with its own outline (which could
only confirm itself). The texture and the asset segment again with the fitted silhouette.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import cv2
import numpy as np
from scipy.ndimage import map_coordinates

from ..geometry.projection import view
from ..geometry.visibility import edge_adjacency, silhouette_vertices
from ..image.face_mask import face_mask
from ..image.landmarks import inter_ocular
from ..model.morphable import MorphableModel
from ..render import make_renderer
from ..scene import Camera, Pose, Scene
from .linear_shape import LineTargets

SKIN_REGIONS = ("face", "head_and_neck")
# the neck's outline down to this many inter-ocular distances below the chin (ICT's neck
# widens into the shoulders below about 0.5; a collar lies lower still)
NECK_LENGTH = 0.5
ON_EDGE = 1.5  # px: a contour vertex this near the mask's edge is on the outline
NORMAL_SMOOTH = 2.0  # px: Gaussian sigma of the signed distance whose gradient is the normal
SEARCH_BAND = 0.3  # inter-ocular distances either side of the outline
ROBUST_SCALE = 0.2  # inter-ocular distances: Geman-McClure scale c
OUTLINE_WEIGHT = 30.0  # the whole outline weighs as much as this many landmarks
BORDER = 2.0  # px: targets nearer the photo's border than this are dropped
DOWN = 0.7  # outline normals with an image-down component above this are the neck's bottom
SKIN_SIGMAS = 4.0  # inner side farther than this from the cheeks' skin: hair or clothing
INNER_DEPTHS = (0.05, 0.1, 0.15, 0.2)  # iod inside the boundary where its inner side is read
ROUNDS = 3
OUTLINE_MODES = 70  # the shape modes the outline may move (the rest keep the landmark solution)
HOLD_WEIGHT = 300.0  # the inner face keeps its place with this weight (in landmarks)
INTERIOR_STRIDE = 4  # every 4th vertex of it is enough to hold it


class OutlineModel:
    """The vertices of a model's outline below the eyes and the mesh they are found on."""

    def __init__(self, model: MorphableModel):
        if model.landmarks is None:
            raise ValueError(f"model {model.name} has no 68-point landmarks")
        names = [r for r in SKIN_REGIONS if r in model.regions]
        skin = np.zeros(model.n_vertices, bool)
        for name in names:
            skin[model.regions[name]] = True
        if not names:
            skin[:] = True
        lm = model.mean[model.landmarks]
        eye_level = float(lm[36:48, 1].mean())
        neck_end = float(lm[8, 1] - NECK_LENGTH * np.linalg.norm(lm[36] - lm[45]))
        candidate = skin & (model.mean[:, 1] < eye_level) & (model.mean[:, 1] > neck_end)
        # the inner face (the hull of brows, eyes, nose and mouth, in front): held in place
        hull = cv2.convexHull(lm[17:, :2].astype(np.float32))
        front = skin & (model.mean[:, 2] > lm[:, 2].min() - 1.0)
        inside = np.array(
            [
                cv2.pointPolygonTest(hull, (float(x), float(y)), False) >= 0
                for x, y in model.mean[front, :2]
            ]
        )
        self.interior = np.flatnonzero(front)[inside][::INTERIOR_STRIDE]
        self.model_iod = float(np.linalg.norm(lm[36] - lm[45]))
        self.triangles = model.triangles[np.all(skin[model.triangles], axis=1)].astype(np.int64)
        self.adjacency = edge_adjacency(self.triangles)
        self.candidate = candidate
        self.renderer = make_renderer(self.triangles.astype(np.int32))

    def outline(self, vertices: np.ndarray, pose: Pose, camera: Camera):
        """(vertices (M,), their image points (M, 2), outward normals (M, 2)) of the posed
        head's outline below the eyes, and the rendered head's mask (H, W)."""
        mask = fill_holes(
            self.renderer.render(vertices, Scene(pose=pose, camera=camera)).alpha > 0.5
        )
        p = view(vertices, pose, camera)
        rim = silhouette_vertices(p.world, self.triangles, camera, adjacency=self.adjacency)
        rim = rim[self.candidate[rim]]
        sdf = signed_distance(mask)
        xy = p.xy[rim].astype(np.float64)
        on_edge = np.abs(_sample(sdf, xy)) <= ON_EDGE
        smooth = cv2.GaussianBlur(sdf, (0, 0), NORMAL_SMOOTH)
        grad = np.stack(
            [
                _sample(cv2.Sobel(smooth, cv2.CV_32F, 1, 0), xy[on_edge]),
                _sample(cv2.Sobel(smooth, cv2.CV_32F, 0, 1), xy[on_edge]),
            ],
            1,
        )
        norm = np.linalg.norm(grad, axis=1)
        ok = norm > 1e-6
        normals = grad[ok] / norm[ok, None]
        return rim[on_edge][ok], xy[on_edge][ok], normals, mask


def fill_holes(mask: np.ndarray) -> np.ndarray:
    """The mask with its holes (the skin's eye and mouth openings) filled: what the outer
    contours enclose."""
    m = np.ascontiguousarray(mask, np.uint8)
    contours, _ = cv2.findContours(m, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    filled = np.zeros_like(m)
    cv2.drawContours(filled, contours, -1, 1, thickness=cv2.FILLED)
    return filled.astype(bool) | mask


def signed_distance(mask: np.ndarray) -> np.ndarray:
    """(H, W) float32 distance to the mask's edge, positive outside, negative inside."""
    m = mask.astype(np.uint8)
    outside = cv2.distanceTransform(1 - m, cv2.DIST_L2, 5)
    inside = cv2.distanceTransform(m, cv2.DIST_L2, 5)
    return (outside - inside).astype(np.float32)


def _sample(image: np.ndarray, xy: np.ndarray, order: int = 1) -> np.ndarray:
    """Bilinear (order 1) samples of a (H, W) image at (x, y) points, edge values outside."""
    return map_coordinates(image, [xy[:, 1], xy[:, 0]], order=order, mode="nearest")


@dataclass(frozen=True)
class OutlineMatch:
    """The outline's vertices, their points and normals, and what each matched."""

    vertices: np.ndarray  # (M,) outline vertices
    points: np.ndarray  # (M, 2)
    normals: np.ndarray  # (M, 2) outward
    offset: np.ndarray  # (M,) px along the normal to the region's boundary (nan: no match)
    used: np.ndarray  # (M,) bool: matched and kept (the exclusions of step 2)

    def targets(self, iod: float, weight: float, robust_scale: float) -> LineTargets:
        """The kept matches as point-to-line targets with their robust weights (step 3): the
        whole outline weighs ``weight`` landmarks, Geman-McClure at ``robust_scale`` iod."""
        s = self.offset[self.used]
        rho = (1.0 + (s / (robust_scale * iod)) ** 2) ** -2
        w = weight * rho / max(len(s), 1)
        return LineTargets(
            self.vertices[self.used],
            self.points[self.used] + s[:, None] * self.normals[self.used],
            self.normals[self.used],
            w,
        )


def match_outline(
    vertices,
    points,
    normals,
    region: np.ndarray,
    photo: np.ndarray,
    landmarks: np.ndarray,
    skin_distance: SkinDistance,
) -> OutlineMatch:
    """Match each outline point to the boundary of the head ``region`` (H, W) bool along its
    normal (step 2 of the module docstring) in the RGB uint8 ``photo``; ``skin_distance``
    measures the region's inner side against the cheeks' colour (:class:`Segmentation`)."""
    iod = max(inter_ocular(landmarks), 1e-6)
    h, w = region.shape
    band = SEARCH_BAND * iod
    steps = np.arange(-band, band + 0.25, 0.5)
    rays = points[:, None, :] + steps[None, :, None] * normals[:, None, :]  # (M, S, 2)
    inside = _sample(region.astype(np.float32), rays.reshape(-1, 2)).reshape(len(points), -1)
    inside = inside > 0.5
    cross = inside[:, 1:] != inside[:, :-1]  # between samples k and k + 1
    mid = (steps[1:] + steps[:-1]) / 2
    dist = np.where(cross, np.abs(mid)[None], np.inf)
    best = np.argmin(dist, axis=1)
    found = np.isfinite(dist[np.arange(len(points)), best])
    offset = np.where(found, mid[best], np.nan)
    target = points + np.nan_to_num(offset)[:, None] * normals
    used = found.copy()
    used &= (target[:, 0] >= BORDER) & (target[:, 0] <= w - 1 - BORDER)
    used &= (target[:, 1] >= BORDER) & (target[:, 1] <= h - 1 - BORDER)
    used &= normals[:, 1] <= DOWN
    if used.any():
        cheeks = face_mask(landmarks, region.shape) & region
        cheeks[: int(max(0, landmarks[29, 1])), :] = False  # below the nose bridge's middle
        skin = photo[cheeks].astype(np.float32) / 255.0
        depth = np.asarray(INNER_DEPTHS) * iod
        inner = target[:, None, :] - depth[None, :, None] * normals[:, None, :]  # (M, D, 2)
        col = np.clip(np.rint(inner[..., 0]), 0, w - 1).astype(int)
        row = np.clip(np.rint(inner[..., 1]), 0, h - 1).astype(int)
        colour = photo[row, col].reshape(-1, 3).astype(np.float32) / 255.0
        distance = skin_distance(skin, colour).reshape(len(points), -1)
        used &= np.median(distance, axis=1) <= SKIN_SIGMAS
    return OutlineMatch(vertices, points, normals, offset, used)


# The photo's segmentation the silhouette term reads, handed in by the caller (the texture
# package's: reconstruct/fit.py), so that fitting does not depend on texture.
HeadRegion = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]
SkinDistance = Callable[[np.ndarray, np.ndarray], np.ndarray]


@dataclass(frozen=True)
class Segmentation:
    """How the silhouette stage reads the photo.

    ``head_region(rgb, landmarks, seed_mask)``: the (H, W) bool head region of an RGB uint8
    photo, seeded by the rendered silhouette ``seed_mask``; ``skin_distance(skin, colours)``:
    the distance (M,) of RGB ``colours`` (M, 3) from the RGB ``skin`` samples (S, 3), in
    robust standard deviations."""

    head_region: HeadRegion
    skin_distance: SkinDistance


@dataclass(frozen=True)
class SilhouetteFit:
    """What the silhouette rounds did: the new coefficients and the outline before/after."""

    alpha: np.ndarray
    weights: np.ndarray
    rounds: int
    matched: int  # outline points matched in the last round
    distance_before: float  # mean |offset| of the matched points, inter-ocular distances
    distance_after: float


def fit_silhouette(
    model: MorphableModel,
    outline: OutlineModel,
    matcher,
    face_indices: np.ndarray,
    landmarks: np.ndarray,
    pose: Pose,
    camera: Camera,
    alpha: np.ndarray,
    weights: np.ndarray,
    region: np.ndarray,
    photo: np.ndarray,
    skin_distance: SkinDistance,
    rounds: int = ROUNDS,
    weight: float | None = None,
    robust_scale: float | None = None,
    modes: int | None = None,
    hold: float | None = None,
) -> SilhouetteFit:
    """Shape and expression (alpha, w) of the full ``model`` refitted at the fixed ``pose`` to
    the landmarks plus the outline's targets in the head ``region`` (module docstring), from
    the landmark solution (alpha, w). ``matcher`` gives the landmarks' vertices on the
    vertices ``face_indices`` of the full model (the fit's region). The first ``modes`` shape
    modes are refitted; the others and the expression weights keep the landmark solution.
    ``weight``, ``robust_scale``, ``modes`` and ``hold`` default to ``OUTLINE_WEIGHT``,
    ``ROBUST_SCALE``, ``OUTLINE_MODES`` and ``HOLD_WEIGHT``."""
    from .linear_shape import fit_shape_to_landmarks

    weight = OUTLINE_WEIGHT if weight is None else weight
    robust_scale = ROBUST_SCALE if robust_scale is None else robust_scale
    iod = max(inter_ocular(landmarks), 1e-6)
    k = min(OUTLINE_MODES if modes is None else modes, len(alpha))
    # the modes beyond k and the expressions stay as the landmarks fitted them: in the mean
    fixed = np.asarray(alpha, np.float32).copy()
    fixed[:k] = 0.0
    part = replace(model, mean=model.shape(fixed, weights), shape_basis=model.shape_basis[:k])
    none = np.zeros(0, np.int64)
    alpha = np.asarray(alpha, np.float32).copy()
    hold = HOLD_WEIGHT if hold is None else hold
    basis = part.shape_basis[:, outline.interior].reshape(k, -1).T.astype(np.float64)
    basis *= np.sqrt(hold / len(outline.interior)) / outline.model_iod
    held = (basis, basis @ alpha[:k].astype(np.float64))
    before = after = float("nan")
    matched = 0
    for round_ in range(rounds + 1):
        verts = model.shape(alpha, weights)
        vertex, points, normals, _ = outline.outline(verts, pose, camera)
        match = match_outline(vertex, points, normals, region, photo, landmarks, skin_distance)
        distance = (
            float(np.mean(np.abs(match.offset[match.used]))) / iod
            if match.used.any()
            else float("nan")
        )
        before = distance if round_ == 0 else before
        after, matched = distance, int(match.used.sum())
        if round_ == rounds or not match.used.any():
            break
        corr = matcher.correspondence(verts[face_indices], pose, camera, landmarks)
        alpha[:k], _ = fit_shape_to_landmarks(
            part,
            face_indices[corr.vertices],
            corr.weights,
            landmarks,
            pose,
            camera,
            k,
            none,
            match.targets(iod, weight, robust_scale),
            held if hold > 0 else None,
        )
    return SilhouetteFit(alpha, weights, round_, matched, before, after)
