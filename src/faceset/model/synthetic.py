"""A small procedural morphable head, so the whole pipeline runs without downloaded models.

The head is a latitude-longitude grid over an ellipsoid (longitude theta = 0 at the front,
+x toward the subject's left), displaced along the surface normal by smooth facial features
(nose, brow ridge, eye sockets, cheekbones, lips, chin) and narrowed toward the jaw. It has

- per-corner UVs (u = longitude, v = latitude; the seam at the back needs no duplicated
  vertices), the face centred at u = 0.5;
- shape modes: orthonormalised smooth displacement fields (mostly left-right symmetric
  polynomials plus feature-size bumps) without rigid or scale motion (as after Procrustes
  alignment), scaled to decreasing standard deviations, so coefficients are ~N(0, 1) as in
  the real models;
- a colour model (skin, lips, brows, eyes, hair) with smooth colour modes;
- expression blendshapes with ICT's names (jawOpen, mouthSmile_L/R, browInnerUp_L/R);
- the 68 iBUG landmarks at anatomically placed points (nearest grid vertices);
- regions "face", "head_and_neck" and "narrow_face".

Everything is generated from fixed seeds: the same model every time.
"""

from __future__ import annotations

import numpy as np

from ..geometry.normals import triangle_normals
from ..geometry.visibility import edge_adjacency
from .morphable import MorphableModel

RADII = (7.6, 10.5, 9.8)  # half width (x), half height (y), half depth (z), cm
LATITUDES = (-62.0, 88.0)  # the grid's latitude range, degrees (open at the neck)
GRID = (72, 96)  # latitude rows x longitude columns

# The 68-point iBUG markup on the front of the face, (x, y) in cm (x < 0: subject's right).
_jaw = [(-6.9 * np.cos(s), 2.2 - 10.2 * np.sin(s)) for s in np.linspace(0, np.pi, 17)]
_right_brow = [(-5.0, 4.7), (-4.1, 5.2), (-3.1, 5.4), (-2.1, 5.3), (-1.2, 5.0)]
_nose = [(0.0, 3.2), (0.0, 2.1), (0.0, 1.0), (0.0, -0.2)]
_nostrils = [(-1.4, -1.3), (-0.7, -1.6), (0.0, -1.8), (0.7, -1.6), (1.4, -1.3)]
_right_eye = [(-4.4, 3.0), (-3.7, 3.4), (-2.7, 3.4), (-2.0, 3.0), (-2.7, 2.6), (-3.7, 2.6)]
_outer_mouth = [
    (-2.5, -4.3),
    (-1.6, -3.7),
    (-0.6, -3.4),
    (0.0, -3.5),
    (0.6, -3.4),
    (1.6, -3.7),
    (2.5, -4.3),
    (1.6, -4.9),
    (0.6, -5.3),
    (0.0, -5.3),
    (-0.6, -5.3),
    (-1.6, -4.9),
]
_inner_mouth = [
    (-1.9, -4.3),
    (-0.7, -4.0),
    (0.0, -4.0),
    (0.7, -4.0),
    (1.9, -4.3),
    (0.7, -4.6),
    (0.0, -4.6),
    (-0.7, -4.6),
]


def _mirror(points):
    return [(-x, y) for x, y in points]


LANDMARK_POSITIONS = np.array(
    _jaw
    + _right_brow
    + _mirror(_right_brow)[::-1]
    + _nose
    + _nostrils
    + _right_eye
    + [(2.0, 3.0), (2.7, 3.4), (3.7, 3.4), (4.4, 3.0), (3.7, 2.6), (2.7, 2.6)]
    + _outer_mouth
    + _inner_mouth
)


def _gauss(x, y, cx, cy, sx, sy):
    return np.exp(-0.5 * (((x - cx) / sx) ** 2 + ((y - cy) / sy) ** 2))


def _features(x, y, front):
    """Outward displacement (cm) of the facial features at front-projected (x, y)."""
    nose_profile = np.clip((3.6 - y) / 4.2, 0, 1) ** 1.5 * (y > -1.6)
    nose = 2.4 * nose_profile * np.exp(-0.5 * (x / (0.55 + 0.35 * nose_profile)) ** 2)
    nose += 0.9 * _gauss(x, y, 0.0, -0.9, 1.3, 0.6)  # nostril wings
    features = (
        nose
        - 0.9 * (_gauss(x, y, -3.2, 3.0, 1.1, 0.8) + _gauss(x, y, 3.2, 3.0, 1.1, 0.8))
        + 0.45 * _gauss(x, y, 0.0, 4.9, 4.0, 0.7)
        + 0.5 * (_gauss(x, y, -4.3, 0.8, 1.3, 1.2) + _gauss(x, y, 4.3, 0.8, 1.3, 1.2))
        + 0.55 * _gauss(x, y, 0.0, -3.6, 1.8, 0.45)
        + 0.5 * _gauss(x, y, 0.0, -5.0, 1.6, 0.5)
        - 0.35 * _gauss(x, y, 0.0, -4.3, 2.4, 0.2)
        + 0.6 * _gauss(x, y, 0.0, -7.6, 1.8, 1.0)
    )
    return features * front


def _grid():
    rows, cols = GRID
    lat = np.radians(np.linspace(*LATITUDES, rows))
    lon = np.linspace(-np.pi, np.pi, cols, endpoint=False) + np.pi / cols
    phi, theta = np.meshgrid(lat, lon, indexing="ij")
    return phi.ravel(), theta.ravel()


def _surface(phi, theta, feature_scale=None):
    """Points of the head surface and the unit normals of the underlying ellipsoid."""
    ax, ay, az = RADII
    d = np.stack([np.sin(theta) * np.cos(phi), np.sin(phi), np.cos(theta) * np.cos(phi)], 1)
    base = d * np.array(RADII)
    y = base[:, 1]
    jaw = 1.0 - 0.22 * np.clip(-y / 8.0, 0, 1) ** 1.3
    base[:, 0] *= jaw
    base[:, 2] *= 1.0 - 0.08 * np.clip(-y / 8.0, 0, 1)
    normal = base / np.array([ax, ay, az]) ** 2
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    front = np.clip(np.cos(theta) * 1.6 - 0.3, 0, 1) ** 2
    features = _features(base[:, 0], y, front)
    if feature_scale is not None:
        features = features * feature_scale
    return base + normal * features[:, None], normal


def _topology():
    rows, cols = GRID
    # (i, j) -> (i, j + 1) runs toward +x at the front and (i + 1) upward, so these windings
    # are counter-clockwise seen from outside
    tris, tri_uv = [], []
    vid = lambda i, j: i * cols + (j % cols)  # noqa: E731
    uid = lambda i, j: i * (cols + 1) + j  # noqa: E731
    for i in range(rows - 1):
        for j in range(cols):
            a, b, c, d = vid(i, j), vid(i, j + 1), vid(i + 1, j + 1), vid(i + 1, j)
            ua, ub, uc, ud = uid(i, j), uid(i, j + 1), uid(i + 1, j + 1), uid(i + 1, j)
            tris += [(a, b, c), (a, c, d)]
            tri_uv += [(ua, ub, uc), (ua, uc, ud)]
    pole = rows * cols
    pole_uv = rows * (cols + 1)
    for j in range(cols):
        tris.append((vid(rows - 1, j), vid(rows - 1, j + 1), pole))
        tri_uv.append((uid(rows - 1, j), uid(rows - 1, j + 1), pole_uv + j))
    u = np.arange(cols + 1) / cols
    v = (np.arange(rows) / (rows - 1))[:, None] * np.ones(cols + 1) * 0.98
    uv = np.concatenate(
        [
            np.stack([np.broadcast_to(u, v.shape).ravel(), v.ravel()], 1),
            np.stack([(np.arange(cols) + 0.5) / cols, np.ones(cols)], 1),
        ]
    )
    return np.array(tris, np.int32), np.array(tri_uv, np.int32), uv.astype(np.float32)


def _without_similarity(fields: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Fields with their similarity-motion part removed (3 translations, 3 rotations w x X and
    a scale X, in least squares), as Procrustes alignment leaves a real model's modes: a mode
    that partly rotates the head would make pose and shape ambiguous."""
    c = points - points.mean(axis=0)
    motions = [np.broadcast_to(np.eye(3)[k], c.shape) for k in range(3)]
    motions += [np.cross(np.eye(3)[k], c) for k in range(3)]
    motions.append(c)
    basis = np.stack([m.ravel() for m in motions], axis=1)  # (3N, 7)
    flat = fields.reshape(len(fields), -1).T  # (3N, M)
    coef, *_ = np.linalg.lstsq(basis, flat, rcond=None)
    return (flat - basis @ coef).T.reshape(fields.shape)


def _orthonormal_modes(fields: np.ndarray, sigmas: np.ndarray) -> np.ndarray:
    """PCA-like modes: orthonormalise the fields (SVD), then give mode k an RMS
    per-vertex displacement of sigma_k. An SVD's signs are arbitrary: each mode's is set so
    that it correlates positively with a ramp over its entries (not by its sum: modes without
    translation sum to zero, so a sign taken from that sum was rounding noise, flipped with the
    BLAS thread count, and zeroed a mode where the sum came out exactly 0). Only as many modes
    as the fields span: beyond them an SVD returns arbitrary directions of the null space."""
    m, n, c = fields.shape
    _, singular, vt = np.linalg.svd(fields.reshape(m, n * c), full_matrices=False)
    rank = int((singular > 1e-6 * singular[0]).sum())
    if rank < len(sigmas):
        raise ValueError(f"the shape fields span {rank} modes, {len(sigmas)} asked")
    modes = vt[: len(sigmas)]
    signs = np.where(modes @ np.linspace(1.0, 2.0, n * c) < 0, -1.0, 1.0)[:, None]
    modes = (modes * signs).reshape(-1, n, c)
    return (modes * (sigmas * np.sqrt(n))[:, None, None]).astype(np.float32)


def _shape_fields(points, normals, front, rng, count):
    x, y, z = (points / np.array(RADII)).T
    exponents = [
        (a, b, c) for a in range(4) for b in range(4) for c in range(4) if 0 < a + b + c <= 3
    ]
    # a scalar field even in x displaces the head symmetrically, an odd one asymmetrically
    even = [x**a * y**b * z**c for a, b, c in exponents if a % 2 == 0]
    odd = [x**a * y**b * z**c for a, b, c in exponents if a % 2 == 1]
    px, py = points[:, 0], points[:, 1]
    bumps = [
        _gauss(px, py, 0, 0.8, 0.8, 2.0),  # nose size
        _gauss(px, py, -3.2, 3.0, 1.2, 0.9) + _gauss(px, py, 3.2, 3.0, 1.2, 0.9),  # eye depth
        _gauss(px, py, 0, -4.3, 2.0, 0.8),  # lips
        _gauss(px, py, 0, -7.5, 2.0, 1.2),  # chin
        _gauss(px, py, -4.3, 0.8, 1.4, 1.3) + _gauss(px, py, 4.3, 0.8, 1.4, 1.3),  # cheekbones
    ]
    fields = []
    for k in range(count):
        symmetric = k % 5 != 4
        pool = even if symmetric else odd
        w = rng.standard_normal(len(pool))
        radial = sum(wi * m for wi, m in zip(w, pool, strict=True)) * 0.6
        radial += sum(rng.standard_normal() * b for b in bumps) * front * 0.5
        scale_x = rng.standard_normal() * 0.05 * points[:, 0] if symmetric else 0.0
        field = normals * radial[:, None]
        field[:, 0] += scale_x
        fields.append(field)
    return np.array(fields)


def _colours(points, phi, theta):
    px, py = points[:, 0], points[:, 1]
    front = np.cos(theta) > 0.2
    skin = np.array([0.80, 0.62, 0.52])
    colour = np.broadcast_to(skin, points.shape).copy()
    lips = (_gauss(px, py, 0, -4.3, 1.9, 0.55) * front)[:, None]
    colour = colour * (1 - 0.8 * lips) + np.array([0.72, 0.38, 0.38]) * 0.8 * lips
    brows = (_gauss(px, py, -3.1, 5.2, 1.5, 0.3) + _gauss(px, py, 3.1, 5.2, 1.5, 0.3)) * front
    colour = (
        colour * (1 - 0.8 * brows[:, None]) + np.array([0.25, 0.17, 0.12]) * 0.8 * brows[:, None]
    )
    for cx in (-3.2, 3.2):
        eye = (_gauss(px, py, cx, 3.0, 0.75, 0.28) * front)[:, None]
        colour = colour * (1 - eye) + np.array([0.92, 0.92, 0.90]) * eye
        iris = (_gauss(px, py, cx, 3.0, 0.25, 0.25) * front)[:, None]
        colour = colour * (1 - iris) + np.array([0.30, 0.20, 0.12]) * iris
    hair = np.clip((np.degrees(phi) - 38.0) / 10.0, 0, 1) + np.clip(-np.cos(theta) - 0.2, 0, 1)
    hair = np.clip(hair, 0, 1)[:, None] * (points[:, 1] > -2)[:, None]
    colour = colour * (1 - hair) + np.array([0.22, 0.15, 0.10]) * hair
    return np.clip(colour, 0, 1).astype(np.float32)


def _colour_modes(points, rng, count):
    x, y, _ = (points / np.array(RADII)).T
    fields = []
    for k in range(count):
        tone = rng.standard_normal(3) * (0.5 if k < 3 else 0.2)
        if k == 0:
            tone = np.array([1.0, 0.85, 0.75])  # overall brightness
        spatial = (
            np.ones_like(x) if k < 2 else 1.0 + rng.standard_normal(3) @ np.stack([x, y, x * x])
        )
        fields.append(spatial[:, None] * tone)
    return _orthonormal_modes(np.array(fields), 0.035 * 0.8 ** np.arange(count))


def _expressions(points, front):
    px, py = points[:, 0], points[:, 1]
    # the jaw moves everything below the mouth, round to the chin's underside
    lower = np.clip((-4.3 - py) / 2.0, 0, 1) * np.exp(-0.5 * (px / 4.5) ** 2)
    lower *= np.clip((points[:, 2] + 3.0) / 4.0, 0, 1)
    jaw = np.zeros_like(points)
    jaw[:, 1] = -1.2 * lower
    jaw[:, 2] = -0.3 * lower
    shapes = {"jawOpen": jaw}
    for name, side in (("mouthSmile_L", 1.0), ("mouthSmile_R", -1.0)):
        corner = _gauss(px, py, 2.5 * side, -4.3, 1.2, 0.9) * front
        d = np.zeros_like(points)
        d[:, 0] = 0.4 * side * corner
        d[:, 1] = 0.5 * corner
        shapes[name] = d
    for name, side in (("browInnerUp_L", 1.0), ("browInnerUp_R", -1.0)):
        brow = _gauss(px, py, 1.8 * side, 5.0, 1.2, 0.8) * front
        d = np.zeros_like(points)
        d[:, 1] = 0.5 * brow
        shapes[name] = d
    names = tuple(shapes)
    return names, np.array([shapes[n] for n in names], dtype=np.float32)


def _frontal_outline(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Vertices on the occluding contour of the frontal view, below the eyes and in front of
    the ears."""
    normals = triangle_normals(points, triangles)
    facing = normals[:, 2] > 0
    edges, faces = edge_adjacency(triangles)
    both = faces[:, 1] >= 0
    rim = np.unique(edges[both & (facing[faces[:, 0]] != facing[np.maximum(faces[:, 1], 0)])])
    return rim[(points[rim, 1] < 3.0) & (points[rim, 1] > -10.5)]


SHAPE_FIELDS = 30  # smooth random fields; less their similarity motions they span 24 modes


def synthetic_model(shape_modes: int = 24, colour_modes: int = 10) -> MorphableModel:
    """The procedural head model (deterministic), with up to 24 shape modes."""
    phi, theta = _grid()
    points, normals = _surface(phi, theta)
    top = np.array([[0.0, RADII[1], 0.0]])
    points = np.concatenate([points, top])
    normals = np.concatenate([normals, [[0.0, 1.0, 0.0]]])
    phi = np.append(phi, np.pi / 2)
    theta = np.append(theta, 0.0)
    triangles, triangle_uv, uv = _topology()
    front = np.clip(np.cos(theta) * 1.6 - 0.3, 0, 1) ** 2
    rng = np.random.default_rng(20120101)
    shape_basis = _orthonormal_modes(
        _without_similarity(_shape_fields(points, normals, front, rng, SHAPE_FIELDS), points),
        0.35 * 0.88 ** np.arange(shape_modes),
    )
    names, expression_basis = _expressions(points, front)
    # like ICT's face part, the face region wraps round the cheeks to the ears, so the jaw's
    # outline lies inside it for moderate head turns
    is_front = (points[:, 2] > -3.0) & (points[:, 1] > -10) & (points[:, 1] < 7.5)
    narrow = is_front & (np.abs(points[:, 0]) < 5.5) & (points[:, 1] > -9) & (points[:, 1] < 6.5)
    front_idx = np.flatnonzero(points[:, 2] > 0)
    distance = np.linalg.norm(points[front_idx, None, :2] - LANDMARK_POSITIONS[None, :, :], axis=2)
    landmarks = front_idx[np.argmin(distance, axis=0)].astype(np.int32)
    # the jaw points (0-16) sit on the outline of the frontal view, as dlib marks them
    outline = _frontal_outline(points, triangles)
    jaw = np.linalg.norm(points[outline, None, :2] - LANDMARK_POSITIONS[None, :17], axis=2)
    near = jaw.min(axis=0) < 1.0  # where the outline passes the target (not at the chin)
    landmarks[:17][near] = outline[np.argmin(jaw, axis=0)][near]
    return MorphableModel(
        name="synthetic",
        mean=points.astype(np.float32),
        shape_basis=shape_basis,
        triangles=triangles,
        expression_basis=expression_basis,
        expression_names=names,
        colour_mean=_colours(points, phi, theta),
        colour_basis=_colour_modes(points, rng, colour_modes),
        uv=uv,
        triangle_uv=triangle_uv,
        landmarks=landmarks,
        regions={
            "face": np.flatnonzero(is_front).astype(np.int32),
            "head_and_neck": np.flatnonzero(~is_front).astype(np.int32),
            "narrow_face": np.flatnonzero(narrow).astype(np.int32),
        },
    )
