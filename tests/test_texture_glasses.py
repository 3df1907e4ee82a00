"""Glasses on synthetic renders: dark frame lines painted over a textured face at known
places are found, and the texture under them comes back close to the clean face's."""

import dataclasses

import cv2
import numpy as np
import pytest

from faceset.geometry.projection import view
from faceset.render import make_renderer
from faceset.scene import Camera, DirectionalLight, Lighting, Pose, Scene
from faceset.texture.atlas import texel_map
from faceset.texture.extract import extract_texture
from faceset.texture.glasses import find_glasses

from .test_texture import SIZE, symmetric_texture


@pytest.fixture(scope="module")
def photos(synthetic):
    """A clean render of a textured face turned 10 degrees, and the same with a frame of
    glasses painted over it (two elliptic rims, the bridge and the temples, 2 px dark lines),
    with the landmarks and the painted pixels."""
    texels = texel_map(synthetic.surfaces(), SIZE)
    camera = Camera(width=256, height=256, focal=256 * 100 / 30, distance=100)
    light = DirectionalLight(azimuth=20, elevation=20, intensity=(0.5,) * 3)
    lighting = Lighting(ambient=(0.5,) * 3, lights=(light,), specular=0.0)
    scene = Scene(pose=Pose(yaw=10), camera=camera, lighting=lighting)
    clean = (
        make_renderer(synthetic.triangles, texels.corner_uv)
        .render(
            synthetic.mean,
            scene,
            texture=symmetric_texture(),
            supersample=2,
            background=(0.9, 0.9, 0.9),
        )
        .image
    )
    clean = (clean * 255).round().astype(np.uint8)
    landmarks = view(synthetic.mean[synthetic.landmarks], scene.pose, camera).xy
    frame = np.zeros(clean.shape[:2], np.uint8)
    left, right = landmarks[36:42].mean(axis=0), landmarks[42:48].mean(axis=0)
    d = np.linalg.norm(right - left)
    axes = (int(0.42 * d), int(0.3 * d))
    for centre, outward in ((left, -1), (right, 1)):
        c = tuple(int(v) for v in np.round(centre))
        cv2.ellipse(frame, c, axes, 0, 0, 360, 1, 2)
        cv2.line(
            frame, (c[0] + outward * axes[0], c[1]), (c[0] + outward * int(0.75 * d), c[1]), 1, 2
        )
    y = int(round((left[1] + right[1]) / 2))
    cv2.line(frame, (int(left[0]) + axes[0], y), (int(right[0]) - axes[0], y), 1, 2)
    painted = clean.copy()
    painted[frame > 0] = (25, 20, 20)
    return synthetic, scene, landmarks, clean, painted, frame.astype(bool)


def test_no_glasses_found_on_a_clean_face(photos):
    _, _, landmarks, clean, _, _ = photos
    glasses = find_glasses(clean, landmarks)
    assert not glasses.detected and not glasses.mask.any()


def test_a_line_across_the_nose_alone_is_not_glasses(photos):
    """A dark line over the nose bridge only (a crease, a shadow's edge, no rims under the
    eyes) scores on the bridge but is not taken for glasses."""
    _, _, landmarks, clean, _, _ = photos
    left, right = landmarks[36:42].mean(axis=0), landmarks[42:48].mean(axis=0)
    y = int(round((left[1] + right[1]) / 2))
    crease = clean.copy()
    cv2.line(crease, (int(landmarks[39, 0]), y), (int(landmarks[42, 0]), y), (25, 20, 20), 2)
    glasses = find_glasses(crease, landmarks)
    assert glasses.score > 2 * find_glasses(clean, landmarks).score  # the bridge responds
    assert not glasses.detected and not glasses.mask.any()


def test_painted_frame_is_found_and_masked(photos):
    _, _, landmarks, clean, painted, frame = photos
    glasses = find_glasses(painted, landmarks)
    assert glasses.detected
    assert glasses.score > 2 * find_glasses(clean, landmarks).score
    # most of the painted frame is masked (the eyes' and brows' margins are left out)...
    assert (glasses.mask & frame).sum() > 0.6 * frame.sum()
    # ...and the mask stays on it: little lies more than 2 px from a painted pixel
    near = cv2.dilate(frame.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
    assert (glasses.mask & ~near).sum() < 0.1 * glasses.mask.sum()


def test_texture_under_the_frame_is_the_clean_skin(photos):
    """Without reduction the frame is painted into the albedo; with it the texels under the
    frame come back close to the clean face's, and texels that see the eyes stay as they
    were."""
    model, scene, landmarks, clean, painted, _ = photos

    def albedo(photo, glasses):
        maps = extract_texture(
            photo,
            model,
            model.mean,
            scene,
            landmarks=landmarks,
            landmark_vertices=model.landmarks,
            size=SIZE,
            glasses=glasses,
        )
        return maps.albedo, maps

    reference, _ = albedo(clean, False)
    kept, _ = albedo(painted, False)
    reduced, maps = albedo(painted, True)
    assert maps.glasses is not None and maps.glasses.detected
    under = np.abs(kept - reference).max(axis=2) > 0.1
    assert under.sum() > 100
    before = np.abs(kept - reference)[under].mean()
    after = np.abs(reduced - reference)[under].mean()
    assert before > 0.15 and after < 0.25 * before
    # the eyes' own texels (their photo positions inside the eye outlines) are not touched
    texels = maps.texels
    points = texels.surface_points(model.mean, model.triangles)
    rows, cols = np.nonzero(texels.covered)
    xy = view(points[rows, cols], scene.pose, scene.camera).xy
    eyes = np.zeros(clean.shape[:2], np.uint8)
    for eye in (landmarks[36:42], landmarks[42:48]):
        cv2.fillPoly(eyes, [np.round(eye).astype(np.int32)], 1)
    col = np.clip(np.rint(xy[:, 0]).astype(int), 0, clean.shape[1] - 1)
    row = np.clip(np.rint(xy[:, 1]).astype(int), 0, clean.shape[0] - 1)
    in_eye = eyes[row, col].astype(bool) & (maps.visibility[rows, cols] > 0.5)
    assert in_eye.sum() > 20
    changed = np.abs(reduced - kept).max(axis=2)[rows, cols]
    assert changed[in_eye].max() < 0.02


def test_fidelity_leaves_the_removed_frame_out_and_records_it(photos):
    """The reduced texture does not reproduce the frame on purpose: PSNR and SSIM are taken
    without the frame's pixels (else the deliberate difference counts against the fit) and
    fit.json's fidelity says what was found."""
    from faceset.texture.fidelity import fidelity

    model, scene, landmarks, _, painted, frame = photos
    maps = extract_texture(
        painted,
        model,
        model.mean,
        scene,
        landmarks=landmarks,
        landmark_vertices=model.landmarks,
        size=SIZE,
    )
    measured = fidelity(painted, model, model.mean, scene, maps, landmarks)
    glasses = measured["glasses"]
    assert glasses["detected"] and glasses["frame_pixels"] == int(maps.glasses.mask.sum()) > 0
    unmasked = dataclasses.replace(maps, glasses=None)
    whole = fidelity(painted, model, model.mean, scene, unmasked, landmarks)
    assert "glasses" not in whole
    assert measured["mask_pixels"] < whole["mask_pixels"]
    assert measured["psnr"] > whole["psnr"] + 1.0
