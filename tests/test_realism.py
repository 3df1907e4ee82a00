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


def _eared(model):
    """The synthetic head with ears: its sides pushed out at the ears' height, behind the jaw's
    ends (the plain synthetic head has none for texture/ears.py to find)."""
    from dataclasses import replace

    marks = model.mean[model.landmarks].astype(np.float64)
    brow_y, base_y = marks[17:27, 1].mean(), marks[33, 1]
    height = brow_y - base_y
    jaw_x, jaw_z = np.abs(marks[[0, 16], 0]).mean(), marks[[0, 16], 2].mean()
    x, y, z = model.mean.T.astype(np.float64)
    bump = (
        np.exp(-(((y - (brow_y + base_y) / 2) / (0.5 * height)) ** 2))
        * np.exp(-(((z - jaw_z + 0.2 * height) / (0.3 * height)) ** 2))
        * np.clip((np.abs(x) - 0.8 * jaw_x) / (0.2 * jaw_x), 0, 1)
    )
    mean = model.mean.copy()
    mean[:, 0] *= (1 + 0.25 * bump).astype(np.float32)
    return replace(model, mean=mean)


def test_hair_over_the_ear_leaves_the_ear_skin_and_to_the_photo(synthetic):
    """A turned head whose near ear the photo shows under dark hair: the ear's texels take the
    skin's colour, not the hair's (without the ear rule they are the hair's), and over the
    photo as photographed they are left to it (opacity near 0), and so under a given light;
    the same ear photographed bare keeps its own texels, drawn by the model."""
    from faceset.texture.ears import ear_texels, on_ears

    model = _eared(synthetic)
    photo, mask, scene, landmarks = _photo(model, _skin_texture(2), Pose(yaw=-40))
    clean = _extract(model, photo, scene, landmarks, glasses=False)
    texels = clean.texels
    points = texels.surface_points(model.mean, model.triangles)
    ears = ear_texels(texels, model, points) & (clean.visibility > 0.3)
    assert ears.sum() > 100
    # the hair: the photo's pixels that show the ear, painted dark brown
    raster = make_renderer(model.triangles).render(model.mean, scene).raster
    shown = np.einsum(
        "hwk,hwkc->hwc", raster.barycentric, model.mean[model.triangles[raster.triangle]]
    )
    hair = raster.mask & on_ears(model, shown)
    assert hair.sum() > 50
    covered = photo.copy()
    covered[hair] = (0.15, 0.1, 0.08)
    maps = _extract(model, covered, scene, landmarks, glasses=False)
    skin = np.median(clean.albedo[clean.texels.covered & (clean.visibility > 0.9)], axis=0)
    ear_albedo = maps.albedo[ears]
    assert (ear_albedo.max(axis=1) < 0.4).mean() < 0.05  # no hair left on the ear
    assert np.abs(np.median(ear_albedo, axis=0) - skin).max() < 0.08
    assert np.median(maps.opacity[ears]) < 0.2  # over the photo: its hair shows
    assert np.median(clean.opacity[ears]) > 0.8  # a bare ear is the model's
    assert np.percentile(maps.lit_opacity[ears], 75) < 0.2  # relit too
    assert np.percentile(clean.lit_opacity[ears], 5) > 0.95
    assert np.abs(np.median(clean.albedo[ears], axis=0) - skin).max() < 0.08


def test_a_photo_the_segmentation_cannot_hold_still_gives_a_dataset_and_one_note(
    synthetic, tmp_path, monkeypatch, capsys
):
    """A person segmentation that misses the face (what a hat or a hand over it does): make
    still writes every view, and says in one line what it did not model; a photo it holds
    gets no such line."""
    import faceset.texture.extract as extract
    import faceset.texture.person as person
    from faceset.dataset.make import make_dataset
    from faceset.dataset.reader import open_dataset
    from faceset.dataset.spec import DatasetSpec
    from faceset.image.io import write_image
    from faceset.image.landmarks import write_landmarks

    from .synthetic_faces import synthetic_photo

    photo = synthetic_photo(synthetic, np.random.default_rng(5), size=160, pose=Pose(yaw=6.0))
    write_image(tmp_path / "ada.png", photo.image)
    write_landmarks(tmp_path / "ada.pts", photo.landmarks)
    spec = DatasetSpec.parse(
        {
            "size": 32,
            "poses": {"yaw": [-20, 20], "pitch": 0},
            "lights": {"azimuth": [0], "elevation": 0},
            "fit": {"optimizer": "lm", "shape_modes": 10, "texture_size": 128},
            "model": "synthetic",
            "fits": 1,
        }
    )
    monkeypatch.setattr(person, "available", lambda: True)
    rng = np.random.default_rng(0)

    def missing(image):  # a network that sees no person where the face is
        return rng.uniform(0.0, 0.05, image.shape[:2]).astype(np.float32)

    monkeypatch.setattr(extract, "person_probability", missing)
    report = make_dataset(tmp_path / "ada.png", tmp_path / "out", spec, synthetic)
    notes = [line for line in capsys.readouterr().err.splitlines() if "not modelled" in line]
    assert report.images == 2 and len(open_dataset(tmp_path / "out").rows()) == 2
    assert len(notes) == 1 and "person segmentation did not hold the face" in notes[0]

    def holding(image):
        return np.ones(image.shape[:2], np.float32)

    monkeypatch.setattr(extract, "person_probability", holding)
    make_dataset(tmp_path / "ada.png", tmp_path / "held", spec, synthetic)
    assert "not modelled" not in capsys.readouterr().err


def test_the_note_names_the_other_faces_of_a_crowd():
    """Three faces found: the note says two others stay in the background; one face: none."""
    from types import SimpleNamespace

    from faceset import reconstruct as rc
    from faceset.texture.person import NETWORK

    def reconstruction(faces):
        return SimpleNamespace(
            observation=SimpleNamespace(candidates=tuple(range(faces))),
            texture=SimpleNamespace(segmentation=NETWORK),
        )

    note = rc.not_modelled_note(reconstruction(3), "crowd.jpg")
    assert note.startswith("not modelled in crowd.jpg: 2 other faces")
    assert "\n" not in note
    assert rc.not_modelled_note(reconstruction(1), "one.jpg") is None


def disk_head(size: int, r: float):
    """A sphere's outline of radius ``r`` centred in a ``size`` square: each pixel's distance
    to the centre, the covered disk and the sphere's unit normals (the camera axis outside)."""
    rows, cols = np.mgrid[0:size, 0:size].astype(np.float32)
    dx, dy = cols - (size - 1) / 2, rows - (size - 1) / 2
    radius = np.hypot(dx, dy)
    normals = np.dstack([dx / r, dy / r, np.sqrt(np.clip(1 - (radius / r) ** 2, 0, 1))])
    normals /= np.linalg.norm(normals, axis=2, keepdims=True)
    return radius, radius < r, normals


SIDE_LAMP = Lighting(ambient=(0.1,) * 3, lights=(DirectionalLight(60.0, 0.0, (0.9,) * 3),))


def test_the_room_beside_the_head_is_relit_as_a_wall_and_the_hair_as_the_head():
    """Behind a disk-shaped head whose outline normals point outward, in a head region a ring
    round the disk (dark hair on a light wall): the ring is lit as the head (its normals
    continue the outline, off the camera axis) and the room beyond as a wall facing the
    camera, by one gain; without the region the room near the head swings round it too (the
    rays across a backdrop)."""
    from faceset.dataset.background import head_matte, outline_normals, relit

    radius, covered, normals = disk_head(64, 16)
    region = (radius < 22).astype(np.float32)
    frame = np.where((radius < 22)[..., None], 0.15, 0.9).astype(np.float32) * np.ones(3)
    field = outline_normals(normals, covered)
    ring = (radius > 17) & (radius < 21)
    room = radius > 24
    assert np.allclose(field[covered], normals[covered], atol=1e-5)
    assert np.median(field[ring][:, 2]) < 0.8  # (off the camera axis)
    assert np.median(field[room & (radius < 30)][:, 2]) < 0.95  # 18+ degrees off
    matte = head_matte(frame, region, region)
    assert np.all(matte[covered | ring] == 1.0) and np.all(matte[room] == 0.0)
    lit = relit(frame, SIDE_LAMP, (0.0, 0.0), field, None, matte)
    as_head = relit(frame, SIDE_LAMP, (0.0, 0.0), field)
    as_wall = relit(frame, SIDE_LAMP, (0.0, 0.0))
    assert np.allclose(lit[ring], as_head[ring]) and np.allclose(lit[room], as_wall[room])
    assert np.ptp(lit[room]) < 1e-6  # the wall: one gain
    assert np.ptp(as_head[room & (radius < 30)]) > 0.05  # unbounded: rays


def test_the_plates_margin_round_the_head_is_relit_as_the_wall_not_as_the_head():
    """The plate removes the head region grown by its margin; taken off again (head_core),
    the region is the head's own (the disk, to a pixel), and the room in the margin band
    (here of the hair's colour, so that only the region tells them apart) is not lit as the
    head, where with the grown region it was (a bright halo on the lit side)."""
    from faceset.dataset.asset import plate_margin
    from faceset.dataset.background import head_core, head_matte
    from faceset.dataset.meshing import head_share

    size = 256  # the plate's size
    camera = Camera(width=size, height=size, focal=800.0, distance=100.0)
    radius, covered, _ = disk_head(size, 60)
    head = radius < 66  # the model and the hair beyond it
    side = plate_margin((size, size))
    assert side >= 15
    removed = cv2.dilate(head.astype(np.uint8), np.ones((side, side), np.uint8)) > 0
    core = head_core(removed)
    assert (core ^ head).sum() <= 0.02 * head.sum()
    band = (radius > 66 + 4) & (radius < 66 + side // 2)  # the margin: the room
    assert band.sum() > 500
    frame = np.full((size, size, 3), 0.3, np.float32)
    region = head_share(removed, camera)
    grown = head_matte(frame, region, region)
    own = head_matte(frame, head_share(core, camera), region)
    assert np.median(grown[band]) > 0.5
    assert np.median(own[band]) < 0.2  # the softened edge of the head's own region


def test_the_wall_inside_a_soft_head_region_is_relit_as_the_wall_no_bright_rim():
    """A dark head (hair 0.15) on a white wall (0.9), its region softened as the frame's head
    share is (meshing.head_share): under a side lamp that darkens the wall, the wall's pixels
    that hold part of that share keep the wall's gain (lit by the share they glared in a
    bright rim along the outline on the lamp's side), the hair keeps the head's, and a pixel
    half hair, half wall is lit about half by each."""
    from faceset.dataset.background import head_matte, outline_normals, relit
    from faceset.dataset.meshing import head_share

    size = 128
    camera = Camera(width=size, height=size, focal=800.0, distance=100.0)
    radius, covered, normals = disk_head(size, 30)
    hair, wall = np.float32([0.15, 0.12, 0.1]), np.float32([0.9, 0.9, 0.88])
    person = radius < 40
    frame = np.where(person[..., None], hair, wall).astype(np.float32)
    edge = (radius >= 40) & (radius < 41)
    frame[edge] = 0.5 * hair + 0.5 * wall
    region = head_share(person, camera)
    field = outline_normals(normals, covered)
    matte = head_matte(frame, region, region)
    lit = relit(frame, SIDE_LAMP, (0.0, 0.0), field, (0.5,) * 3, matte)
    by_region = relit(frame, SIDE_LAMP, (0.0, 0.0), field, (0.5,) * 3, region)
    as_wall = relit(frame, SIDE_LAMP, (0.0, 0.0), None, (0.5,) * 3)
    rows, cols = np.mgrid[0:size, 0:size]
    lamp_side = cols < (size - 1) / 2 - 10  # the lamp (azimuth 60) lights the image's left
    rim = (radius > 41.5) & (radius < 44) & lamp_side
    assert region[rim].mean() > 0.1
    off = np.abs(lit[rim] / as_wall[rim] - 1)
    assert np.median(off) < 0.01 and off.max() < 0.06  # (the matte smoothed by a pixel)
    assert (by_region[rim] / as_wall[rim]).max() > 1.2  # by the share alone: a bright rim
    inner_hair = (radius > 30) & (radius < 34)
    assert np.allclose(matte[inner_hair], region[inner_hair], atol=1e-3)
    assert np.abs(matte[edge] / region[edge] - 0.5).max() < 0.15


def test_under_a_given_light_the_unseen_scalp_is_left_to_the_photos_hair(synthetic):
    """lit_opacity on the scalp is at most the opacity over the frame as photographed: with
    that opacity 0 (a scalp the photo did not see) the scalp's texels go to the frame (its
    hair), while the rest of a head the photo saw whole stays the model's; without the
    scalp rule (no scalp texels) the whole head is drawn."""
    from faceset.texture.atlas import texel_map
    from faceset.texture.hair import scalp_and_cheeks
    from faceset.texture.opacity import lit_opacity

    surfaces = synthetic.surfaces()
    texels = texel_map(surfaces, 128)
    points = texels.surface_points(surfaces.mean, surfaces.triangles)
    scalp, _ = scalp_and_cheeks(texels, surfaces, points)
    covered = texels.covered
    assert scalp.sum() > 0.05 * covered.sum()
    ones, none = np.ones(texels.shape, np.float32), np.zeros(texels.shape, bool)
    unseen_scalp = np.where(scalp, 0.0, 1.0).astype(np.float32)
    lit = lit_opacity(texels, ones, covered, none, none, scalp, unseen_scalp)
    inner = cv2.erode(scalp.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    away = cv2.dilate(scalp.astype(np.uint8), np.ones((9, 9), np.uint8)) == 0
    assert inner.sum() > 0 and lit[inner].max() < 0.05
    assert lit[covered & away].min() > 0.99
    whole = lit_opacity(texels, ones, covered, none, none, none, unseen_scalp)
    assert whole[covered].min() > 0.99


def test_the_frame_past_a_photos_dark_last_row_carries_on_its_clothes_not_the_row():
    """A photo whose last row is near black (Pointing'04's scan line), framed past its bottom
    edge: the frame as photographed continues the clothes above that row below the photo (the
    row replicated was a dark band, which a pitched head drew up into a wedge under the chin);
    inside the photo the frame is the photo's own, and the plate holds no dark band either."""
    from faceset.dataset.asset import frame_of, head_removed_plate, original_frame

    h, w = 120, 160
    photo = np.zeros((h, w, 3), np.uint8)
    photo[:] = (200, 200, 195)  # the wall
    photo[80:, 30:130] = (150, 120, 160)  # a sweater reaching the bottom edge
    photo[-1] = (30, 25, 25)  # the dark last row
    centre, frame_size = (80.0, 90.0), (100.0, 100.0)  # 40 photo rows past the bottom
    M, size, replicated = frame_of(photo, centre, frame_size)
    frame = original_frame(photo, centre, frame_size)
    below = np.rint(M @ [80.0, h + 10.0, 1.0]).astype(int)  # 10 rows past the photo
    sweater = frame[below[1] :, below[0] - 10 : below[0] + 10].reshape(-1, 3).astype(float)
    assert replicated[below[1], below[0]].max() < 40  # the row replicated: the dark band
    assert np.abs(sweater - (150, 120, 160)).max() < 12
    inside = np.rint(M @ [80.0, 100.0, 1.0]).astype(int)
    assert np.array_equal(frame[: inside[1]], replicated[: inside[1]])
    head = np.zeros((h, w), bool)
    head[20:70, 60:100] = True
    plate = head_removed_plate(photo, head, centre, frame_size)
    assert plate[below[1] :].min() > 100


def test_the_back_of_a_short_haired_head_turned_into_view_is_drawn_not_the_room(synthetic):
    """A photo of a dark head before a light wall whose head region is a little wider and
    softer than the head (short hair, nothing beyond the model; the segmentation's margin):
    turned by 40 degrees, the back of the head the photo did not see comes into view where
    the turned frame holds the wall, and there the head is drawn whole (room share above
    0.9; the turned frame's colour matte decides: with hair over the margin the share is
    lower, the frame's hair shows), while the face, whose pixels the turned frame carries
    with it, keeps the opacity under the light (share 0), and so does the neck below the
    plane through the chin and the nape (the body's frame behind it)."""
    from faceset.dataset.background import head_matte
    from faceset.dataset.chunk import NECK_RAMP, NeckPlane, room_behind
    from faceset.dataset.meshing import ImageMesh
    from faceset.render.composite import OPACITY_FLOOR, drawn_over_room
    from faceset.render.raster import rasterize

    camera = Camera(width=128, height=128, focal=128 * 100 / 30, distance=100)
    mean, triangles = synthetic.mean, synthetic.triangles

    def raster(pose):
        p = view(mean, pose, camera)
        return rasterize(p.xy, p.depth, triangles, 128, 128, True, cull_back=True)

    fitted, turned = Pose(), Pose(yaw=40.0)
    silhouette = raster(fitted).mask
    wall = np.full((128, 128, 3), 0.8, np.float32)
    # the head region a little wider than the head and softened (the segmentation's margin)
    grown = cv2.dilate(silhouette.astype(np.uint8), np.ones((5, 5), np.uint8))
    region = cv2.GaussianBlur(grown.astype(np.float32), (0, 0), 3.0)
    frame = ImageMesh.of(mean, triangles, fitted, camera, region, region).turned(turned)
    neck = NeckPlane.of(mean, synthetic.landmarks)
    assert neck is not None
    drawn = raster(turned)
    scene = Scene(pose=turned, camera=camera, lighting=Lighting())

    def room_before(dark: np.ndarray) -> np.ndarray:
        """The room's share behind the turned head of a photo dark (hair, skin) on ``dark``."""
        photo = np.where(dark[..., None], np.float32(0.15), wall)
        matte = head_matte(frame.warp(photo, wall), frame.head_share(), frame.region_share())
        return room_behind(matte, neck, drawn.depth, scene, camera)

    room = room_before(silhouette)
    # the truth: the head's own pixels turned with the frame, the wall behind the rest
    carried = frame.warp(silhouette.astype(np.float32), np.zeros((128, 128), np.float32))
    wall_behind = cv2.erode((carried < 0.05).astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    marks = view(mean[synthetic.landmarks], turned, camera).xy
    rows = np.arange(128)[:, None]
    uncovered = drawn.mask & wall_behind & (rows < marks[27, 1])  # above the nose bridge
    assert uncovered.sum() > 50  # the back of the head, in view
    assert room[uncovered].mean() > 0.95
    # the region's share alone, stretched across the gap, would leave it half seen through
    assert (1.0 - frame.head_share())[uncovered].mean() < 0.7
    # with hair over the region's margin the turned frame holds hair there, and it shows
    assert room_before(grown > 0)[uncovered].mean() < 0.85
    inner = cv2.convexHull(marks[17:].astype(np.int32))  # brows, eyes, nose, mouth
    face = cv2.fillConvexPoly(np.zeros((128, 128), np.uint8), inner, 1)
    face = (cv2.erode(face, np.ones((5, 5), np.uint8)) > 0) & drawn.mask
    assert room[face].max() < 0.1
    assert room[rows[:, 0] > marks[8, 1] + 1].max() == 0.0  # below the chin: the neck
    # and behind the jaw, where the surface point (the raster's barycentrics on the mesh)
    # lies below the plane through the chin and the nape
    points = np.einsum("hwk,hwkc->hwc", drawn.barycentric, mean[triangles[drawn.triangle]])
    height = (points - neck.point) @ neck.normal
    below = drawn.mask & wall_behind & (height < -0.2)
    assert below.sum() > 20 and room[below].max() == 0.0
    above = neck.above(drawn.depth, scene)  # its unprojection of the depth buffer
    ramp = np.clip(height / NECK_RAMP, 0, 1)
    assert np.abs(above - ramp)[drawn.mask].mean() < 0.05
    # drawn whole where the room is behind, with the lit opacity (here 0) elsewhere: one
    # render with the floored opacity, its shaded colour 0.5
    floor = np.float32(OPACITY_FLOOR)
    mask = drawn.mask.astype(np.float32)
    rendered = (floor * 0.5 * np.dstack([mask] * 3), floor * mask)
    colour, coverage = drawn_over_room(*rendered, room)
    assert coverage[uncovered].mean() > 0.95 and coverage[face].max() < 0.1
    assert np.allclose(colour[..., 0], 0.5 * coverage)


def test_short_hair_beyond_a_smaller_model_head_colours_its_unseen_scalp(synthetic, monkeypatch):
    """A frontal photo of a head whose hair lies wholly outside the fitted outline (a dark
    band above the scalp, as short hair over a skull the model draws lower): the scalp the
    model saw is skin, yet its unseen scalp takes the hair's colour, while the unseen neck
    stays skin; with the band skin-coloured (a bald head, its region a little wide) the
    unseen scalp stays skin."""
    import faceset.texture.extract as extract
    from faceset.texture.hair import scalp_and_cheeks

    monkeypatch.setattr(extract, "person_probability", lambda photo: None)
    hair = np.float32([0.12, 0.09, 0.07])
    photo, mask, scene, landmarks = _photo(synthetic, _skin_texture(2), Pose(pitch=-10))
    grown = cv2.dilate(mask.astype(np.uint8), np.ones((15, 15), np.uint8)).astype(bool)
    band = grown & ~mask & (np.arange(mask.shape[0])[:, None] < landmarks[17:27, 1].min())
    assert band.sum() > 200
    monkeypatch.setattr(extract, "head_region", lambda photo, marks, silhouette, person: grown)
    texels = texel_map(synthetic, SIZE)
    points = texels.surface_points(synthetic.mean, synthetic.triangles)
    scalp, _ = scalp_and_cheeks(texels, synthetic, points)

    def unseen_scalp_and_neck(colour):
        painted = photo.copy()
        painted[band] = colour
        maps = _extract(synthetic, painted, scene, landmarks, glasses=False)
        unseen = texels.covered & (maps.visibility == 0)
        with np.errstate(invalid="ignore"):
            neck = unseen & ~scalp & (points[..., 1] < -4)
        return maps.albedo[unseen & scalp].mean(axis=0), maps.albedo[neck].mean(axis=0)

    scalp_dark, neck_dark = unseen_scalp_and_neck(hair)
    scalp_bald, neck_bald = unseen_scalp_and_neck(photo[mask].mean(axis=0))
    assert scalp_dark.mean() < 0.5 * scalp_bald.mean()  # hair, not skin
    assert np.abs(neck_dark - neck_bald).max() < 0.02  # the neck stays skin
    # a bald head: skin all over (the unseen scalp continues the seen scalp's grazing ring,
    # de-lit a little lighter than the neck: 0.08 in red, where hair gives 0.6)
    assert np.abs(scalp_bald - neck_bald).max() < 0.1
