"""The photo's frame meshed on the fitted head (dataset/meshing.py): at a turned pose the
head's surroundings follow the head and the room stays."""

from __future__ import annotations

import numpy as np

from faceset.dataset.meshing import ImageMesh
from faceset.geometry.projection import view
from faceset.scene import Camera, Pose

from .meshes import uv_sphere

SIZE = 96
CAMERA = Camera(
    width=SIZE, height=SIZE, focal=400.0, distance=100.0, projection="weak_perspective"
)  # 4 px per cm


def _blob(frame, channel, centre, sigma=1.5):
    rows, cols = np.mgrid[0:SIZE, 0:SIZE]
    frame[..., channel] += np.exp(
        -((cols - centre[0]) ** 2 + (rows - centre[1]) ** 2) / (2 * sigma**2)
    )


def _centroid(frame, channel):
    weights = frame[..., channel]
    rows, cols = np.mgrid[0:SIZE, 0:SIZE]
    return np.array([(weights * cols).sum(), (weights * rows).sum()]) / weights.sum()


def test_the_meshed_photo_turns_the_head_surroundings_with_it_and_leaves_the_room():
    vertices, triangles = uv_sphere(6.0, 48, 96)  # a head of radius 24 px at the centre
    fitted, turned = Pose(), Pose(yaw=30.0)
    mesh = ImageMesh.of(vertices, triangles, fitted, CAMERA)
    on_face = np.array([[2.0, 3.0, np.sqrt(36.0 - 13.0)]])  # a point of the visible surface
    face_before = view(on_face, fitted, CAMERA).xy[0]
    # beside the head on the side the turn brings forward (a limb point at depth 0 comes
    # toward the camera on one side and goes behind the head on the other)
    sides = np.array([[-6.0, 0.0, 0.0], [6.0, 0.0, 0.0]])
    forward = int(np.argmin(view(sides, turned, CAMERA).depth))
    limb = view(sides[forward : forward + 1], fitted, CAMERA).xy[0]
    outward = np.sign(limb[0] - (SIZE - 1) / 2)
    tuft = limb + [3.0 * outward, 0.0]  # 3 px beyond the outline: 0.75 cm
    frame = np.zeros((SIZE, SIZE, 3), np.float32)
    _blob(frame, 0, face_before)
    _blob(frame, 1, tuft)
    _blob(frame, 2, (3.0, 3.0))  # the room, two reaches (0.2 of the frame) from the head
    assert mesh.warp(frame, fitted) is frame  # the photo's own pose: the photo

    warped = mesh.warp(frame, turned)
    # the face's own pixels go where the turned surface point goes
    face_after = view(on_face, turned, CAMERA).xy[0]
    assert np.linalg.norm(face_after - face_before) > 8.0
    assert np.linalg.norm(_centroid(warped, 0) - face_after) < 1.0
    # the tuft rides on the outline point, in the image plane through it
    anchor = sides[forward] + [0.75 * outward, 0.0, 0.0]
    moved = view(anchor[None], turned, CAMERA).xy[0] - view(anchor[None], fitted, CAMERA).xy[0]
    assert np.linalg.norm(moved) > 3.0
    assert np.linalg.norm(_centroid(warped, 1) - (tuft + moved)) < 1.0
    # the room stays
    assert np.linalg.norm(_centroid(warped, 2) - (3.0, 3.0)) < 0.3


def test_a_head_outside_the_frame_leaves_the_frame_as_it_is():
    vertices, triangles = uv_sphere(6.0, 16, 32)
    away = Pose(translation=(100.0, 0.0, 0.0))  # 400 px to the right of a 96 px frame
    mesh = ImageMesh.of(vertices, triangles, away, CAMERA)
    frame = np.random.default_rng(0).uniform(0, 1, (SIZE, SIZE, 3)).astype(np.float32)
    assert np.allclose(mesh.warp(frame, away.replace(yaw=30.0)), frame, atol=1e-5)


def test_the_room_outside_the_head_region_stays_put_while_the_hair_turns():
    """A striped wall behind a head with a tuft of hair beside it, the head region the head's
    disk grown by 4 px: turned 30 degrees, the wall more than a taper and an anchor cell from
    the region is left exactly as it was (without the region it is dragged along the outline),
    and the tuft inside the region still rides on the head."""
    from faceset.dataset.meshing import head_share

    vertices, triangles = uv_sphere(6.0, 48, 96)
    fitted, turned = Pose(), Pose(yaw=30.0)
    rows, cols = np.mgrid[0:SIZE, 0:SIZE]
    centre = (SIZE - 1) / 2
    radius = np.hypot(cols - centre, rows - centre)
    region = radius < 24 + 4
    frame = np.zeros((SIZE, SIZE, 3), np.float32)
    frame[..., 0] = 0.5 + 0.5 * np.sin(cols * 0.9) * np.cos(rows * 0.7)  # the wall's pattern
    sides = np.array([[-6.0, 0.0, 0.0], [6.0, 0.0, 0.0]])
    forward = int(np.argmin(view(sides, turned, CAMERA).depth))
    limb = view(sides[forward : forward + 1], fitted, CAMERA).xy[0]
    tuft = limb + [2.0 * np.sign(limb[0] - centre), 0.0]
    _blob(frame, 1, tuft, sigma=1.0)

    free = ImageMesh.of(vertices, triangles, fitted, CAMERA)
    bounded = ImageMesh.of(vertices, triangles, fitted, CAMERA, head_share(region, CAMERA))
    far = radius > 24 + 4 + 3 * 0.02 * SIZE + SIZE / 48 + 1  # beyond the taper and one cell
    dragged = np.abs(free.warp(frame, turned) - frame)[..., 0][far]
    kept = np.abs(bounded.warp(frame, turned) - frame)[..., 0][far]
    assert np.percentile(dragged, 90) > 0.1
    assert kept.max() < 1e-4
    anchor = sides[forward] + [0.5 * np.sign(limb[0] - centre), 0.0, 0.0]
    moved = view(anchor[None], turned, CAMERA).xy[0] - view(anchor[None], fitted, CAMERA).xy[0]
    assert np.linalg.norm(moved) > 3.0
    warped = bounded.warp(frame, turned)
    assert np.linalg.norm(_centroid(warped, 1) - (tuft + moved)) < 1.0


def test_hair_at_the_frames_top_edge_is_not_drawn_out_above_a_pitched_head():
    """A head close under the frame's top edge, turning about a neck below it, with hair over
    the scalp up to the edge (the head region, the head's disk grown by 8 px, reaches it):
    pitched +-30 degrees, the head moves away from the edge and the hair beside the head keeps
    its area (moved with the head, the room filling what it uncovers at the edge); held at
    the edge, the strip between edge and head was stretched over the gap, the hair drawn out
    toward the edge (a spike above the scalp in a real photo's views)."""
    from faceset.dataset.meshing import head_share

    vertices, triangles = uv_sphere(6.0, 48, 96)
    vertices = vertices + np.float32([0.0, 6.0, 0.0])  # turning about the neck, 6 cm under
    fitted = Pose(translation=(0.0, -1.5, 0.0))  # the top of the head 6 px under the edge
    centre = view(np.float32([[0.0, 6.0, 0.0]]), fitted, CAMERA).xy[0]
    assert 5 < centre[1] - 24 < 7
    rows, cols = np.mgrid[0:SIZE, 0:SIZE]
    radius = np.hypot(cols - centre[0], rows - centre[1])
    region = radius < 24 + 8
    assert region[0].any()  # the region reaches the top edge
    mesh = ImageMesh.of(vertices, triangles, fitted, CAMERA, head_share(region, CAMERA))
    frame = np.zeros((SIZE, SIZE, 3), np.float32)
    frame[..., 1] = region & (rows < centre[1] - 12)  # the hair over the scalp
    beside = radius > 24.5  # what the rendered head leaves visible
    hair = (frame[..., 1] > 0.5)[beside].sum()
    assert hair > 150
    room = np.zeros_like(frame)
    for pitch in (-30.0, 30.0):
        pose = fitted.replace(pitch=pitch)
        warped = mesh.warp(frame, pose, room)
        turned = view(np.float32([[0.0, 6.0, 0.0]]), pose, CAMERA).xy[0]
        assert turned[1] - centre[1] > 2.5  # the head moved away from the edge
        shown = (warped[..., 1] > 0.5)[np.hypot(cols - turned[0], rows - turned[1]) > 24.5]
        assert 0.7 * hair < shown.sum() < 1.15 * hair
