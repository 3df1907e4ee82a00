"""Realism of the texture on synthetic photos whose truth is known: what lies in front of or
behind the head (a collar, a glasses frame, a second person) must not end up on it."""

import cv2
import numpy as np
import pytest

from faceset.geometry.projection import view
from faceset.render import make_renderer
from faceset.scene import Camera, DirectionalLight, Lighting, Pose, Scene
from faceset.texture.atlas import texel_map
from faceset.texture.extract import extract_texture

from .test_texture import SIZE

SKIN = np.float32([0.8, 0.6, 0.5])


def _skin_texture(seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.clip(SKIN + rng.normal(0, 0.02, (SIZE, SIZE, 3)), 0, 1).astype(np.float32)


def _photo(model, texture, pose: Pose, background=(0.3, 0.35, 0.4), size=256):
    """A softly lit render of ``model``'s mean head painted with ``texture``, its scene and
    its exact landmarks."""
    texels = texel_map(model, SIZE)
    light = DirectionalLight(azimuth=0, elevation=10, intensity=(0.3,) * 3)
    lighting = Lighting(ambient=(0.7,) * 3, lights=(light,), specular=0.0)
    camera = Camera(width=size, height=size, focal=size * 100 / 30, distance=100)
    scene = Scene(pose=pose, camera=camera, lighting=lighting)
    out = make_renderer(model.triangles, texels.corner_uv).render(
        model.mean, scene, texture=texture, supersample=2, background=background
    )
    landmarks = view(model.mean[model.landmarks], pose, camera).xy
    return out.image, out.raster.mask[1::2, 1::2], scene, landmarks


def _extract(model, photo, scene, landmarks, vertices=None, **options):
    return extract_texture(
        photo,
        model,
        model.mean if vertices is None else vertices,
        scene,
        landmarks=landmarks,
        landmark_vertices=model.landmarks,
        size=SIZE,
        **options,
    )


def test_a_bright_collar_band_leaves_no_band_colour_on_the_jaw(synthetic):
    """A head looking slightly up, photographed in front of a bright white collar band that
    covers everything below its jaw line: the texels under the jaw that the photo saw on the
    band take the skin's colour, not the band's (without the collar rule they are white)."""
    from faceset.texture.clothing import under_jaw_texels

    photo, _, scene, landmarks = _photo(synthetic, _skin_texture(), Pose(pitch=10))
    jaw = np.concatenate([landmarks[:17], [[255, 255], [0, 255]]])
    below = np.ones(photo.shape[:2], np.uint8)
    cv2.fillPoly(below, [np.round(landmarks[:17]).astype(np.int32)], 0)  # the face stays
    top = np.zeros_like(below)
    cv2.fillPoly(top, [np.round(jaw).astype(np.int32)], 1)
    band = (below & top).astype(bool) & (np.arange(256)[:, None] > landmarks[[2, 14], 1].min())
    collared = photo.copy()
    collared[band] = 0.97
    maps = _extract(synthetic, collared, scene, landmarks, glasses=False)
    texels = maps.texels
    points = texels.surface_points(synthetic.mean, synthetic.triangles)
    under = under_jaw_texels(texels, synthetic, points)
    # the under-jaw texels whose photo position lies on the band
    rows, cols = np.nonzero(under)
    xy = view(points[rows, cols], scene.pose, scene.camera).xy
    col = np.clip(np.rint(xy[:, 0]).astype(int), 0, 255)
    row = np.clip(np.rint(xy[:, 1]).astype(int), 0, 255)
    on_band = band[row, col] & (maps.visibility[rows, cols] > 0.3)
    assert on_band.sum() > 100
    colours = maps.albedo[rows[on_band], cols[on_band]]
    white = (colours.min(axis=1) > 0.85).mean()
    assert white < 0.02
    assert (
        np.abs(
            np.median(colours, axis=0) - np.median(maps.albedo[maps.visibility > 0.9], axis=0)
        ).max()
        < 0.08
    )


@pytest.fixture(scope="module")
def browed(synthetic):
    """A frontal textured head with dark brows, and the same wearing glasses whose top bar runs
    along the brows (two rounded-rectangle rims, 2 px dark lines, and the bridge)."""
    from .test_texture import symmetric_texture

    texture = symmetric_texture()
    photo, _, scene, landmarks = _photo(synthetic, texture, Pose(yaw=5))
    clean = (photo * 255).round().astype(np.uint8)
    frame = np.zeros(clean.shape[:2], np.uint8)
    left, right = landmarks[36:42].mean(axis=0), landmarks[42:48].mean(axis=0)
    d = np.linalg.norm(right - left)
    brow_y = landmarks[17:27, 1].mean()
    for centre, brow in ((left, landmarks[17:22]), (right, landmarks[22:27])):
        top = int(round(brow[:, 1].mean()))  # the bar on the brow's line
        bottom = int(round(centre[1] + 0.3 * d))
        x0, x1 = int(round(centre[0] - 0.42 * d)), int(round(centre[0] + 0.42 * d))
        cv2.rectangle(frame, (x0, top), (x1, bottom), 1, 2)
    cv2.line(
        frame,
        (int(left[0] + 0.42 * d), int(round(brow_y)) + 2),
        (int(right[0] - 0.42 * d), int(round(brow_y)) + 2),
        1,
        2,
    )
    painted = clean.copy()
    painted[frame > 0] = (25, 20, 20)
    return synthetic, scene, landmarks, clean, painted, frame.astype(bool)


def test_a_frame_across_the_brows_is_removed_whole(browed):
    """The texels that see the frame's top bar (on the brows) come back close to the clean
    head's, as the rims do: no half-removed frame."""
    model, scene, landmarks, clean, painted, frame = browed
    reference = _extract(model, clean, scene, landmarks, glasses=False)
    kept = _extract(model, painted, scene, landmarks, glasses=False)
    reduced = _extract(model, painted, scene, landmarks, glasses=True)
    assert reduced.glasses is not None and reduced.glasses.detected
    texels = reference.texels
    points = texels.surface_points(model.mean, model.triangles)
    rows, cols = np.nonzero(texels.covered)
    xy = view(points[rows, cols], scene.pose, scene.camera).xy
    col = np.clip(np.rint(xy[:, 0]).astype(int), 0, 255)
    row = np.clip(np.rint(xy[:, 1]).astype(int), 0, 255)
    bar_rows = np.zeros_like(frame)
    brow_top = int(round(landmarks[17:27, 1].mean()))
    bar_rows[brow_top - 2 : brow_top + 3] = True
    on_bar = (frame & bar_rows)[row, col] & (reference.visibility[rows, cols] > 0.5)
    painted_in = np.abs(kept.albedo - reference.albedo).max(axis=2)[rows, cols] > 0.1
    bar = on_bar & painted_in
    assert bar.sum() > 30
    before = np.abs(kept.albedo - reference.albedo)[rows[bar], cols[bar]].mean()
    after = np.abs(reduced.albedo - reference.albedo)[rows[bar], cols[bar]].mean()
    assert before > 0.15 and after < 0.3 * before


@pytest.mark.parametrize("segmenter", ["installed", "without mediapipe"])
def test_a_second_person_beside_the_head_leaves_no_trace_on_it(synthetic, segmenter, monkeypatch):
    """Two people side by side, the second one's head a dark blue beside the first's cheek and
    ear, and a fitted head a little wider than the person's (its outline over the second
    head): the first head's texture holds little of that colour, a fraction of what it holds
    when sampled without the head region."""
    import faceset.texture.extract as extract
    from faceset.texture.person import FALLBACK, NETWORK

    if segmenter == "without mediapipe":  # the colour model alone
        monkeypatch.setattr(extract, "person_probability", lambda photo: None)
    texture = _skin_texture(1)
    photo, mask, scene, landmarks = _photo(synthetic, texture, Pose(yaw=-15))
    other, other_mask, _, _ = _photo(
        synthetic,
        np.broadcast_to(np.float32([0.1, 0.15, 0.5]), texture.shape).copy(),
        Pose(yaw=20),
    )
    shift = int(0.55 * np.ptp(np.nonzero(mask)[1]))  # the second head overlaps the first's side
    other = np.roll(other, shift, axis=1)
    other_mask = np.roll(other_mask, shift, axis=1)
    behind = other_mask & ~mask
    photo = photo.copy()
    photo[behind] = other[behind]
    assert behind.sum() > 2000

    def blue(maps):
        albedo = maps.albedo[maps.texels.covered]
        return int((albedo[:, 2] > albedo[:, 0] + 0.15).sum())

    wide = (synthetic.mean * np.float32([1.12, 1.0, 1.0])).astype(np.float32)
    unsegmented = _extract(synthetic, photo, scene, landmarks, wide, glasses=False, segment=False)
    maps = _extract(synthetic, photo, scene, landmarks, wide, glasses=False)
    covered = int(maps.texels.covered.sum())
    expected = (FALLBACK,) if segmenter == "without mediapipe" else (NETWORK, FALLBACK)
    assert maps.segmentation in expected
    assert blue(unsegmented) > 0.01 * covered  # sampled blindly, the other head is on this one
    # the head region keeps most of the other head off (a sliver along the boundary between
    # the two heads, where both are a person and GrabCut's colours overlap, is left)
    assert blue(maps) < 0.25 * blue(unsegmented)
