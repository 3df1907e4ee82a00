"""Glasses worn by the rendered head (spec ``glasses: worn``): the frame traced in the photo
(texture/glasses.py, step 4) as a thin mesh in front of the eyes, turned with the head and
drawn over the face with a z-test.

The skin texture never holds the frame (texture/glasses.py finds it and keeps it off).
Painting the frame back onto the skin puts it on the cheeks and the nose of a turned head,
where a real frame, a centimetre in front of the face, is not. Here the frame is its own
surface:

- **The frame's plane**: the model-frame plane z = z_27 through the nose bridge's landmark
  (27, the top of the nose): glasses rest there, and the frame stands about the standard
  12 mm vertex distance in front of the corneas (on the ICT mean face the corneas' apex lies
  1.1 cm behind landmark 27).
- **Rims and bridge**: each traced lens outline and the bridge, lifted from the photo onto the
  plane (the pixel's viewing ray at the fitted pose meets the plane: a homography from plane to
  photo for any of the cameras, an affine map for weak perspective), as a ribbon
  ``RIM_WIDTH`` of the eye distance wide (the mask band the texture left out, so a trace a
  pixel off still carries the frame). The ribbon is textured by the photo itself: each vertex
  samples the pixel it covers at the fitted pose (a backward mapping, as the meshed photo's
  anchors do), so the input view shows the photo's own frame pixels and a turned view the same
  frame at its place in 3D. Its opacity is the trace's strength there (1 where a rim shows,
  near 0 along a rimless lens's edge, whose ribbon would carry a band of skin in front of the
  face); the bridge is opaque (the detection needs it).
- **Temples**: from each lens's outer end straight back to ``TEMPLE_BACK`` cm behind the jaw
  contour's top (landmarks 0 and 16, where the ear begins), ``TEMPLE_CLEARANCE`` cm outside
  the head's widest point at that height, as an opaque vertical ribbon ``TEMPLE_HEIGHT`` cm tall
  in the frame's colour (the median colour of the rims where they show, at least half
  strength; a rimless frame's bridge). The photo shows a temple end-on, so it has no texture
  of its own.

The frame keeps the photo's colours under every light (it is not relit: the pose experiments'
light stays the photo's own), and it stays rigid under expressions.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..geometry.projection import view
from ..render.raster import rasterize
from ..scene import Camera, Pose
from .meshing import source_maps

RIM_WIDTH = 0.06  # of the eye distance: the rims' and bridge's ribbon width
TEMPLE_BACK = 1.0  # cm behind landmarks 0 / 16: where the temples end (over the ear)
TEMPLE_CLEARANCE = 0.3  # cm outside the head's widest point near the temple's end
TEMPLE_HEIGHT = 0.3  # cm
NEARER = 0.05  # cm: the frame hides the face where it is at least this much nearer


@dataclass(frozen=True)
class WornGlasses:
    """The frame's mesh in the model's frame (see the module docstring)."""

    vertices: np.ndarray  # (G, 3) float32
    triangles: np.ndarray  # (F, 3) int32
    sources: np.ndarray  # (G, 3) float32: the points whose photo pixel each vertex shows
    opacity: np.ndarray  # (G,) float32

    def to_arrays(self) -> dict[str, np.ndarray]:
        return {
            "glasses_vertices": self.vertices,
            "glasses_triangles": self.triangles,
            "glasses_sources": self.sources,
            "glasses_opacity": self.opacity,
        }

    @classmethod
    def from_arrays(cls, arrays: dict) -> WornGlasses | None:
        """The frame of an asset's arrays (popped), or None where it has none."""
        if "glasses_vertices" not in arrays:
            return None
        return cls(
            arrays.pop("glasses_vertices"),
            arrays.pop("glasses_triangles"),
            arrays.pop("glasses_sources"),
            arrays.pop("glasses_opacity"),
        )

    @classmethod
    def of(
        cls,
        glasses,
        photo: np.ndarray,
        neutral: np.ndarray,
        landmark_vertices: np.ndarray,
        pose: Pose,
        camera: Camera,
    ) -> WornGlasses | None:
        """The frame of a detection ``glasses`` (texture/glasses.py) in ``photo`` (RGB, the
        fit's frame) of the head ``neutral`` (model frame) fitted at ``pose`` by ``camera``;
        None where no frame was traced."""
        if glasses is None or not glasses.detected or not glasses.lenses:
            return None
        marks = neutral[landmark_vertices]
        plane_z = float(marks[27, 2])
        to_plane = _photo_to_plane(plane_z, pose, camera)
        eye_distance = float(np.linalg.norm(marks[36:42].mean(0) - marks[42:48].mean(0)))
        half = RIM_WIDTH * eye_distance / 2
        parts = [
            (*_ribbon(to_plane(lens), plane_z, half, closed=True), np.tile(strength, 2))
            for lens, strength in zip(glasses.lenses, glasses.strength, strict=True)
        ]
        v, t, src = _ribbon(to_plane(glasses.bridge), plane_z, half, closed=False)
        parts.append((v, t, src, np.ones(len(v))))
        colour_point = _frame_colour_point(glasses, photo, to_plane, plane_z)
        for lens in glasses.lenses:
            hinge = np.append(to_plane(lens[:1])[0], plane_z)  # a lens outline starts outward
            v, t = _temple(hinge, _temple_end(hinge, neutral, marks))
            parts.append((v, t, np.repeat(colour_point[None], len(v), 0), np.ones(len(v))))
        vertices, triangles, sources, opacity, offset = [], [], [], [], 0
        for v, t, src, o in parts:
            vertices.append(v)
            triangles.append(t + offset)
            sources.append(src)
            opacity.append(o)
            offset += len(v)
        return cls(
            np.concatenate(vertices).astype(np.float32),
            np.concatenate(triangles).astype(np.int32),
            np.concatenate(sources).astype(np.float32),
            np.concatenate(opacity).astype(np.float32),
        )

    def layer(
        self, photo: np.ndarray, face_depth: np.ndarray, fitted: Pose, pose: Pose, camera: Camera
    ) -> Layer | None:
        """The frame at ``pose`` in front of the rendered face, whose z-buffer by ``camera``
        is ``face_depth`` (H, W; +inf where empty; Renderer.render_batch's), or None
        where none of it shows; ``photo`` is the fit's photo at ``camera``'s grid (the output
        frame at this resolution), ``fitted`` the pose it was taken at. The same under every
        light: made once per pose."""
        h, w = camera.height, camera.width
        at = view(self.vertices, pose, camera)
        frame = rasterize(at.xy, at.depth, self.triangles, h, w, camera.projection == "perspective")
        if not frame.mask.any():
            return None
        shown = frame.mask & (frame.depth < face_depth - NEARER)
        source = view(self.sources, fitted, camera).xy
        map_x, map_y = np.empty((h, w), np.float32), np.empty((h, w), np.float32)
        source_maps(frame.triangle, frame.barycentric, self.triangles, source, map_x, map_y)
        colour = cv2.remap(photo, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        corners = self.triangles[frame.triangle[shown]]
        opacity = np.einsum("nk,nk->n", frame.barycentric[shown], self.opacity[corners])
        return Layer(shown, colour[shown], opacity.astype(np.float32))


@dataclass(frozen=True)
class Layer:
    """What of the frame one view shows: its pixels, their colours and opacities."""

    shown: np.ndarray  # (H, W) bool
    colour: np.ndarray  # (n, 3) at the shown pixels
    opacity: np.ndarray  # (n,)

    def over(self, image: np.ndarray, alpha: np.ndarray) -> None:
        """Composite the frame over a render (``image`` (H, W, 3), coverage ``alpha``, both
        changed in place)."""
        o = self.opacity[:, None]
        image[self.shown] = (1.0 - o) * image[self.shown] + o * self.colour
        alpha[self.shown] = np.maximum(alpha[self.shown], self.opacity)


def _photo_to_plane(plane_z: float, pose: Pose, camera: Camera):
    """Photo pixels (N, 2) -> their rays' (X, Y) on the model-frame plane z = ``plane_z`` at
    ``pose``: the inverse of the plane's homography, from four of its points."""
    corners = np.array([[-5, -3], [5, -3], [5, 3], [-5, 3]], np.float64)
    on_plane = np.column_stack([corners, np.full(4, plane_z)])
    pixels = view(on_plane, pose, camera).xy.astype(np.float64)
    H = cv2.getPerspectiveTransform(pixels.astype(np.float32), corners.astype(np.float32))

    def to_plane(xy: np.ndarray) -> np.ndarray:
        p = np.asarray(xy, np.float64).reshape(-1, 1, 2)
        return cv2.perspectiveTransform(p, H)[:, 0]

    return to_plane


def _ribbon(points: np.ndarray, plane_z: float, half: float, closed: bool):
    """A ribbon 2 ``half`` wide in the plane about a polyline (K, 2) on it: vertices (2K, 3),
    triangles, and the vertices as their own sources."""
    k = len(points)
    ahead = (
        np.roll(points, -1, 0)
        if closed
        else np.vstack([points[1:], 2 * points[-1:] - points[-2:-1]])
    )
    behind = (
        np.roll(points, 1, 0) if closed else np.vstack([2 * points[:1] - points[1:2], points[:-1]])
    )
    tangent = ahead - behind
    tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-9)
    normal = np.column_stack([-tangent[:, 1], tangent[:, 0]])
    flat = np.concatenate([points - half * normal, points + half * normal])
    vertices = np.column_stack([flat, np.full(2 * k, plane_z)])
    i = np.arange(k if closed else k - 1)
    j = (i + 1) % k
    triangles = np.concatenate([np.stack([i, j, i + k], 1), np.stack([j, j + k, i + k], 1)])
    return vertices, triangles, vertices


def _frame_colour_point(glasses, photo: np.ndarray, to_plane, plane_z: float) -> np.ndarray:
    """The point of the frame (on the plane) whose photo colour is nearest the median colour of
    the rims where they show at least half strength: the temples' colour. A rimless frame
    shows no rim: there the bridge's, the metal the detection rests on (along a rimless lens's
    edge the outline lies on skin)."""
    outline = np.concatenate(glasses.lenses)
    shows = np.concatenate(glasses.strength) >= 0.5
    if shows.any():
        outline = outline[shows]
    else:
        (x0, y0), (x1, y1) = glasses.bridge
        along = np.linspace(0.0, 1.0, 9)
        outline = np.column_stack([x0 + along * (x1 - x0), y0 + along * (y1 - y0)])
    xs, ys = outline[:, 0].astype(np.float32), outline[:, 1].astype(np.float32)
    colours = cv2.remap(
        np.ascontiguousarray(photo, np.float32),
        xs[None],
        ys[None],
        cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_REPLICATE,
    )[0]
    median = np.median(colours, axis=0)
    pick = outline[int(np.argmin(np.abs(colours - median).sum(axis=1)))]
    return np.append(to_plane(pick[None])[0], plane_z)


def _temple_end(hinge: np.ndarray, neutral: np.ndarray, marks: np.ndarray) -> np.ndarray:
    """Where a temple from ``hinge`` ends: above the ear, clear of the head's side."""
    side = np.sign(hinge[0]) or 1.0
    z = float(min(marks[0, 2], marks[16, 2])) - TEMPLE_BACK
    near = (np.abs(neutral[:, 1] - hinge[1]) < 1.0) & (neutral[:, 2] > z - 1.5)
    near &= neutral[:, 2] < hinge[2]
    near &= neutral[:, 0] * side > 0
    widest = float(np.max(np.abs(neutral[near, 0]))) if near.any() else abs(float(hinge[0]))
    return np.array([side * (max(widest, abs(float(hinge[0]))) + TEMPLE_CLEARANCE), hinge[1], z])


def _temple(hinge: np.ndarray, end: np.ndarray):
    """A vertical ribbon TEMPLE_HEIGHT tall from ``hinge`` to ``end``: vertices, triangles."""
    up = np.array([0.0, TEMPLE_HEIGHT / 2, 0.0])
    vertices = np.stack([hinge - up, end - up, end + up, hinge + up])
    return vertices, np.array([[0, 1, 2], [0, 2, 3]])
