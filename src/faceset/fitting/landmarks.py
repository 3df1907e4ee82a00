"""Landmark correspondence and the landmark cost E_marks (eq 5.1).

    E_marks = sum_k | L_img,k - proj(M_3d L_model,k) |^2

Here normalised by the inter-ocular distance (so costs compare across image sizes) and
weighted per point. The interior points (17-67) correspond to fixed model vertices. The jaw
points (0-16) lie on the visible outline, which moves over the mesh as the head turns, so
they *slide*: once the head turns more than ``FRONTAL_YAW``, each jaw point of the side
turning away from the camera takes the silhouette vertex of the lower face whose projection is
nearest to it (the contour fitting of eos / Zhu et al. 2015). The chin (point 8), the near
side and near-frontal faces keep the fixed vertices, which lie on the frontal outline: on
synthetic faces, sliding the chin too traded pitch for outline, and sliding both sides near
frontal fell into ICP-like local minima (docs/design.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..geometry.projection import view
from ..geometry.visibility import edge_adjacency, silhouette_vertices
from ..image.landmarks import inter_ocular
from ..model.morphable import MorphableModel
from ..scene import Camera, Pose

JAW = np.arange(17)
RIGHT_CONTOUR = np.arange(0, 8)  # the subject's right jaw (image left); 8 is the chin
LEFT_CONTOUR = np.arange(9, 17)
FRONTAL_YAW = 10.0
# Relative weight of the jaw points: they are the least precise of dlib's markup (ICT-FaceKit's
# README reports several times the residual on the jaw as inside the face).
JAW_WEIGHT = 0.5
# The jaw points never match vertices inside the hull of the interior landmarks (scaled by
# this about its centre): the nose's own outline would otherwise attract them.
INNER_SHRINK = 1.1


@dataclass(frozen=True)
class Correspondence:
    """Model vertex of each of the 68 landmarks and the weight of each."""

    vertices: np.ndarray  # (68,) int
    weights: np.ndarray  # (68,) float


class ContourMatcher:
    """Finds the silhouette vertices of a model's lower face for the sliding jaw points."""

    def __init__(self, model: MorphableModel):
        if model.landmarks is None:
            raise ValueError(f"model {model.name} has no 68-point landmarks")
        self.fixed = model.landmarks.astype(np.int64)
        mean = model.mean
        lm = mean[model.landmarks]
        ear_level = max(lm[0, 1], lm[16, 1]) + 1.0
        chin = lm[8, 1] - 2.0
        face = model.regions.get("face", np.arange(model.n_vertices))
        in_face = np.zeros(model.n_vertices, dtype=bool)
        in_face[face] = True
        candidate = in_face & (mean[:, 1] <= ear_level) & (mean[:, 1] >= chin)
        # not the inner face: the nose, mouth and eyes have silhouettes of their own
        inner = lm[17:]
        centre = inner[:, :2].mean(axis=0)
        hull = cv2.convexHull(((inner[:, :2] - centre) * INNER_SHRINK + centre).astype(np.float32))
        inside = np.array(
            [cv2.pointPolygonTest(hull, (float(x), float(y)), False) >= 0 for x, y in mean[:, :2]]
        )
        candidate &= ~inside
        # the silhouette is only needed near candidates: the triangles that touch one (every
        # edge with a candidate end has both its triangles among them), re-indexed
        triangles = model.triangles[np.all(in_face[model.triangles], axis=1)]
        near = triangles[np.any(candidate[triangles], axis=1)]
        self.vertices = np.unique(near)
        local = np.full(model.n_vertices, -1, dtype=np.int64)
        local[self.vertices] = np.arange(len(self.vertices))
        self.triangles = local[near]
        self.adjacency = edge_adjacency(self.triangles)
        self.candidate = candidate[self.vertices]

    @classmethod
    def from_arrays(cls, fixed, vertices, triangles, candidate) -> ContourMatcher:
        """A matcher from its saved arrays (no model needed: see dataset/asset.py)."""
        matcher = cls.__new__(cls)
        matcher.fixed = np.asarray(fixed, np.int64)
        matcher.vertices = np.asarray(vertices, np.int64)
        matcher.triangles = np.asarray(triangles, np.int64)
        matcher.adjacency = edge_adjacency(matcher.triangles)
        matcher.candidate = np.asarray(candidate, bool)
        return matcher

    def correspondence(
        self,
        vertices: np.ndarray,
        pose: Pose,
        camera: Camera,
        image_landmarks: np.ndarray | None = None,
        sliding: bool = True,
    ) -> Correspondence:
        """The landmark vertices for this pose: jaw points moved to the silhouette vertex
        nearest (in the image) to the image landmark when ``sliding``. Without
        ``image_landmarks`` (labelling a render) the targets are the fixed vertices' own
        projections: the jaw points move out to the visible outline."""
        chosen = self.fixed.copy()
        weights = np.ones(68)
        weights[JAW] = JAW_WEIGHT
        sides = []
        if pose.yaw > FRONTAL_YAW:  # turned toward the image left: the right cheek recedes
            sides.append(RIGHT_CONTOUR)
        if pose.yaw < -FRONTAL_YAW:
            sides.append(LEFT_CONTOUR)
        if sliding and sides:
            p = view(vertices[self.vertices], pose, camera)
            rim = silhouette_vertices(p.world, self.triangles, camera, adjacency=self.adjacency)
            rim = rim[self.candidate[rim]]
            if len(rim):
                slide = np.concatenate(sides)
                if image_landmarks is None:
                    targets = view(vertices[self.fixed[slide]], pose, camera).xy
                else:
                    targets = image_landmarks[slide]
                d = np.linalg.norm(p.xy[rim][None] - targets[:, None], axis=2)
                chosen[slide] = self.vertices[rim[np.argmin(d, axis=1)]]
        return Correspondence(vertices=chosen, weights=weights)


class FixedMarkup:
    """The correspondence of landmarks that are all fixed surface points (MediaPipe's mesh):
    the same vertices at every pose, the jaw at ``JAW_WEIGHT`` as in dlib's markup."""

    def __init__(self, vertices: np.ndarray):
        self.fixed = np.asarray(vertices, np.int64)

    def correspondence(self, vertices, pose, camera, image_landmarks=None, sliding=True):
        weights = np.ones(68)
        weights[JAW] = JAW_WEIGHT
        return Correspondence(vertices=self.fixed.copy(), weights=weights)


def landmark_residuals(
    projected_xy: np.ndarray, image_landmarks: np.ndarray, weights: np.ndarray
) -> np.ndarray:
    """Weighted residuals (136,) of eq 5.1 in units of the inter-ocular distance."""
    scale = max(inter_ocular(image_landmarks), 1e-6)
    return ((projected_xy - image_landmarks) * np.sqrt(weights)[:, None] / scale).ravel()


def nme(projected_xy: np.ndarray, image_landmarks: np.ndarray) -> float:
    """Landmark NME: mean point distance over the inter-ocular distance."""
    d = np.linalg.norm(projected_xy - image_landmarks, axis=1)
    return float(d.mean() / max(inter_ocular(image_landmarks), 1e-6))
