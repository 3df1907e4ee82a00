"""The light inside the mouth: a cavity lit through its opening, not by the lamp directly.

Eq 3.7 lights every surface point by its own normal, and a cast shadow keeps only the bounce
(render/shadow.py). Inside an open mouth both are wrong: the socket, the tongue and the back
teeth face every direction, most of them away from any lamp, and the lips, cheeks and front
teeth cast a shadow over all of it from every lamp that is not on the camera's axis; drawn
so, a lamp from the side left the socket between and behind the teeth at the ambient light
alone (black stripes across a grin), and a lamp in front lit its back wall as brightly as
the cheeks. What lights a real mouth's interior is the light that enters through its
opening, dimmed by how little of the outside each point inside sees (ambient occlusion,
Zhukov et al. 1998; the "bent normal" of Landis 2002: the mean unoccluded direction).

Every visible point of the interior is seen through the opening, so the opening's direction
is the view direction V (to within the head's yaw), and a point at cavity depth w in [0, 1]
is lit by

    D_c = (1 - w) D_c(N, shadowed) + w D_c(V, unshadowed)

with D_c(X) the ambient + diffuse factor of eq 3.7 at the unit direction X, and its specular
term scaled by (1 - w). The depth w grows from 0 at ``CAVITY_FRONT`` behind the inner
lips (the front teeth and the lips' inner side are lit as any surface) to 1 ``CAVITY_DEPTH``
further back: w = clip((z_lips - z - CAVITY_FRONT) / CAVITY_DEPTH, 0, 1) on the neutral head,
z_lips the mean depth of the inner-lip landmarks (60-67), for the vertices of the inner
parts below the nose's base (the mouth's: teeth, gums, tongue and socket; the eyes' inner
parts lie above it). The texture de-lights the photo's own mouth by the same light
(texture/mouth.py), so that a view at the photo's light gives the photo back.

How little of the outside a point inside sees (its occlusion) is in the albedo, not in this
light: the photo's own interior carries it as photographed, and the interior the photo did
not show is coloured darker (texture/mouth.py). A visibility factor V < 1 in the light would
have to be divided out of the photo's interior again, and where the photo shows the
interior well lit (the teeth behind the canines of a broad smile) the quotient exceeds 1 and
clips, each channel on its own: the round trip of a smile's mouth came out darker than the
photo and its teeth blue-grey (docs/realism.md).
"""

from __future__ import annotations

import numpy as np

from ..scene import Lighting
from .shading import shading_terms

CAVITY_FRONT = 0.8  # cm behind the inner lips: the front teeth, lit as any surface
CAVITY_DEPTH = 2.0  # cm further back, a point of the mouth is fully inside
NOSE_BASE = 33  # landmark: the mouth's inner parts lie below it, the eyes' above
INNER_LIPS = slice(60, 68)  # landmarks of the inner lips


def cavity_depth(
    vertices: np.ndarray, triangles: np.ndarray, inner: np.ndarray, landmarks: np.ndarray
) -> np.ndarray:
    """(N,) float32 cavity depth w of each vertex (module docstring): 0 off the mouth's inner
    parts, else clip((z_lips - z - CAVITY_FRONT) / CAVITY_DEPTH, 0, 1); ``vertices`` (N, 3)
    the neutral head, ``inner`` (T,) bool the inner parts' ``triangles`` (T, 3),
    ``landmarks`` (68,) the landmarks' vertices."""
    vertices = np.asarray(vertices, np.float64)
    marks = vertices[np.asarray(landmarks)]
    in_mouth = np.zeros(len(vertices), bool)
    in_mouth[np.unique(np.asarray(triangles)[np.asarray(inner, bool)])] = True
    in_mouth &= vertices[:, 1] < marks[NOSE_BASE, 1]
    z_lips = marks[INNER_LIPS, 2].mean()
    depth = np.clip((z_lips - vertices[:, 2] - CAVITY_FRONT) / CAVITY_DEPTH, 0.0, 1.0)
    return np.where(in_mouth, depth, 0.0).astype(np.float32)


def cavity_shading(
    normals: np.ndarray, depth: np.ndarray, lighting: Lighting, views: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Diffuse factors and specular terms (M, 3) of points at unit ``normals`` (M, 3) and
    cavity ``depth`` (M,) under ``lighting`` without cast shadows, lit as the renderer lights
    them (module docstring; ``views`` the unit directions to the viewer, default +z)."""
    normals = np.asarray(normals, np.float32).reshape(-1, 3)
    if views is None:
        views = np.broadcast_to(np.float32([0, 0, 1]), normals.shape)
    diffuse, specular = shading_terms(normals, lighting, views)
    opening, _ = shading_terms(views, lighting, views)
    w = np.asarray(depth, np.float32).reshape(-1, 1)
    return (1 - w) * diffuse + w * opening, (1 - w) * specular
