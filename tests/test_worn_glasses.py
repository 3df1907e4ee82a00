"""Glasses worn by the rendered head: the painted frame of test_texture_glasses' synthetic photo
is traced, lifted onto the plane through the nose bridge, reproduces the photo at its own pose
and moves as points on that plane do when the head turns."""

import cv2
import numpy as np
import pytest

from faceset.dataset.asset import ASSET_FILE, FaceAsset
from faceset.dataset.make import make_dataset
from faceset.dataset.spec import DatasetSpec
from faceset.dataset.worn_glasses import WornGlasses
from faceset.errors import ParameterError
from faceset.geometry.projection import view
from faceset.image.io import read_image, write_image
from faceset.image.landmarks import write_landmarks
from faceset.render import make_renderer
from faceset.scene import Pose
from faceset.texture.glasses import find_glasses

from .test_texture_glasses import photos  # noqa: F401  (the fixture)


@pytest.fixture(scope="module")
def worn(photos):  # noqa: F811
    model, scene, landmarks, _, painted, frame = photos
    glasses = find_glasses(painted, landmarks)
    wearing = WornGlasses.of(
        glasses, painted, model.mean, model.landmarks, scene.pose, scene.camera
    )
    return glasses, wearing


def _distance_to(mask: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Each point's distance (px) to the nearest pixel of ``mask``."""
    distance = cv2.distanceTransform((~mask).astype(np.uint8), cv2.DIST_L2, 5)
    col = np.clip(np.rint(points[:, 0]).astype(int), 0, mask.shape[1] - 1)
    row = np.clip(np.rint(points[:, 1]).astype(int), 0, mask.shape[0] - 1)
    return distance[row, col]


def test_the_lenses_are_traced_on_the_painted_rims(photos, worn):  # noqa: F811
    """The painted rims are ellipses 0.42 x 0.30 eye distances about the eye centres: the
    traced outlines run along them and are strong there."""
    _, _, _, _, _, frame = photos
    glasses, _ = worn
    assert len(glasses.lenses) == 2 and glasses.bridge is not None
    for lens, strength in zip(glasses.lenses, glasses.strength, strict=True):
        off = _distance_to(frame, lens)
        assert np.median(off) <= 1.0 and np.percentile(off, 90) <= 2.0
        assert np.median(strength) > 0.8
    # the outlines start at their outer ends (the temples' hinges)
    left, right = glasses.lenses
    assert left[0, 0] == left[:, 0].min() and right[0, 0] == right[:, 0].max()


def _drawn(wearing, photo, scene, pose, face_depth=np.inf):
    camera = scene.camera
    image = np.zeros((camera.height, camera.width, 3), np.float32)
    alpha = np.zeros((camera.height, camera.width), np.float32)
    depth = np.full((camera.height, camera.width), face_depth, np.float32)  # a face over all
    layer = wearing.layer(photo.astype(np.float32) / 255, depth, scene.pose, pose, camera)
    if layer is not None:
        layer.over(image, alpha)
    return image, alpha


def test_at_the_photos_pose_the_frame_is_the_photos_own(photos, worn):  # noqa: F811
    model, scene, _, _, painted, frame = photos
    _, wearing = worn
    image, alpha = _drawn(wearing, painted, scene, scene.pose)
    opaque = alpha > 0.9
    assert (opaque & frame).sum() > 0.7 * frame.sum()
    # the photo's pixels where the frame is drawn: the painted frame's dark colour
    difference = np.abs(image[opaque & frame] - painted[opaque & frame] / 255.0).max(axis=1)
    assert np.median(difference) < 0.05


def test_a_turned_head_moves_the_frame_as_points_on_the_bridge_plane(photos, worn):  # noqa: F811
    """The painted rims' outer sides (where a rim runs up and down, so a sideways shift moves
    off it, and the skin lies deep behind the frame, unlike beside the nose): each pixel lifted
    onto z = z(landmark 27) along its viewing ray (solved here from the projection of three
    points on the plane) and turned with the head by 30 degrees lands on the drawn frame; the
    skin points under them, where a frame painted on the skin would go, do not."""
    model, scene, landmarks, _, painted, frame = photos
    _, wearing = worn
    turned = Pose(yaw=scene.pose.yaw + 30, translation=scene.pose.translation)
    _, alpha = _drawn(wearing, painted, scene, turned)
    drawn = alpha > 0.5
    rows, cols = np.nonzero(frame)
    left, right = landmarks[36:42].mean(axis=0), landmarks[42:48].mean(axis=0)
    half_width = int(0.42 * np.linalg.norm(right - left))  # the painted rims' half-axis
    sides = np.zeros(len(rows), bool)
    for centre, outward in ((left, -1), (right, 1)):
        sides |= (np.abs(cols - (centre[0] + outward * half_width)) <= 2) & (
            np.abs(rows - centre[1]) >= 3
        )
    rows, cols = rows[sides], cols[sides]
    assert len(rows) > 10
    z = float(model.mean[model.landmarks[27], 2])
    basis = np.array([[0.0, 0.0, z], [1.0, 0.0, z], [0.0, 1.0, z]])
    p0, px, py = view(basis, scene.pose, scene.camera).xy.astype(np.float64)
    pixels = np.column_stack([cols, rows]).astype(np.float64)
    xy = np.linalg.solve(np.column_stack([px - p0, py - p0]), (pixels - p0).T).T
    lifted = np.column_stack([xy, np.full(len(xy), z)])
    on_plane = _distance_to(drawn, view(lifted, turned, scene.camera).xy)
    assert np.mean(on_plane <= 1.5) > 0.8
    raster = make_renderer(model.triangles).render(model.mean, scene).raster
    tri, bary = raster.triangle[rows, cols], raster.barycentric[rows, cols]
    assert raster.mask[rows, cols].all()
    skin = np.einsum("nk,nkc->nc", bary, model.mean[model.triangles[tri]])
    on_skin = _distance_to(drawn, view(skin, turned, scene.camera).xy)
    assert np.mean(on_skin <= 1.5) < 0.2 and np.median(on_skin) >= 3.0


def test_the_face_in_front_hides_the_frame(photos, worn):  # noqa: F811
    _, scene, _, _, painted, _ = photos
    _, wearing = worn
    _, alpha = _drawn(wearing, painted, scene, scene.pose)
    assert alpha.sum() > 100
    _, hidden = _drawn(wearing, painted, scene, scene.pose, face_depth=0.0)
    assert hidden.sum() == 0


@pytest.mark.parametrize("rim_strength", [0.9, 0.2])
def test_the_temples_take_the_rims_colour_or_a_rimless_frames_bridge(rim_strength):
    """The temples' colour: the rims' where they show at least half strength; a rimless
    frame's rims are skin in the photo, so there the bridge's metal."""
    from faceset.dataset.worn_glasses import _frame_colour_point
    from faceset.texture.glasses import Glasses

    skin, rim, metal = (200, 160, 140), (40, 30, 30), (150, 150, 160)
    photo = np.full((100, 160, 3), skin, np.uint8)
    circle = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    lenses = tuple(
        np.column_stack([cx + 20 * np.cos(circle), 50 + 15 * np.sin(circle)]) for cx in (50, 110)
    )
    if rim_strength > 0.5:
        for lens in lenses:
            cv2.polylines(photo, [np.round(lens).astype(np.int32)], True, rim, 3)
    cv2.line(photo, (70, 48), (90, 48), metal, 3)
    strength = (np.full(24, rim_strength), np.full(24, rim_strength))
    glasses = Glasses(
        1.0,
        1.0,
        True,
        np.zeros(photo.shape[:2], bool),
        lenses,
        strength,
        np.array([[70.0, 48.0], [90.0, 48.0]]),
    )
    point = _frame_colour_point(glasses, photo, lambda xy: np.asarray(xy, float), 1.5)
    assert point[2] == 1.5
    x, y = np.round(point[:2]).astype(int)
    assert tuple(photo[y, x]) == (rim if rim_strength > 0.5 else metal)


def test_no_frame_without_glasses(photos):  # noqa: F811
    model, scene, landmarks, clean, _, _ = photos
    glasses = find_glasses(clean, landmarks)
    assert (
        WornGlasses.of(glasses, clean, model.mean, model.landmarks, scene.pose, scene.camera)
        is None
    )


def test_the_spec_knows_glasses():
    assert DatasetSpec.parse({}).data["glasses"] == "worn"  # as the photo shows them
    assert DatasetSpec.parse({"glasses": "removed"}).data["glasses"] == "removed"
    with pytest.raises(ParameterError, match="glasses"):
        DatasetSpec.parse({"glasses": "sunglasses"})


def test_a_dataset_wears_the_photos_glasses(tmp_path, photos, synthetic, capsys):  # noqa: F811
    """``faceset make`` on the photo with the painted frame: it says what it found, the face
    asset keeps the frame (saved and loaded), ``glasses: worn`` draws it at the photo's pose
    where the photo has it (dark) and ``removed`` leaves the skin there."""
    _, _, landmarks, _, painted, frame = photos
    write_image(tmp_path / "ann.png", painted)
    write_landmarks(tmp_path / "ann.pts", landmarks)
    base = {
        "size": 64,
        "poses": {"yaw": [0, 30], "pitch": 0, "relative": True},
        "lights": {"azimuth": 0, "elevation": 0, "relative": True},
        "fit": {"optimizer": "lm", "shape_modes": 10, "texture_size": 128},
    }
    images = {}
    for glasses in ("removed", "worn"):
        out = tmp_path / glasses
        make_dataset(
            tmp_path / "ann.png", out, DatasetSpec.parse({**base, "glasses": glasses}), synthetic
        )
        said = capsys.readouterr().err
        assert "ann: glasses found in ann.png" in said
        assert ("views wear them" in said) == (glasses == "worn")
        images[glasses] = [
            read_image(out / f"images/ann/{i:06d}.png").astype(float) for i in (0, 1)
        ]
    asset = FaceAsset.load(tmp_path / "worn/fits/ann" / ASSET_FILE)
    assert asset.glasses is not None and len(asset.glasses.triangles) > 100
    # the painted frame's pixels in the output frame of the photo's own pose
    height, width = asset.output_shape(64)
    camera = asset.camera(64)
    scale = camera.width / asset.frame_size[0]
    x0 = asset.frame_center[0] - asset.frame_size[0] / 2
    y0 = asset.frame_center[1] - asset.frame_size[1] / 2
    M = np.array([[scale, 0, (0.5 - x0) * scale - 0.5], [0, scale, (0.5 - y0) * scale - 0.5]])
    on_frame = cv2.warpAffine(frame.astype(np.float32), M, (width, height)) > 0.5
    worn, removed = (images[g][0].mean(axis=2) for g in ("worn", "removed"))
    assert on_frame.sum() > 20
    assert worn[on_frame].mean() < removed[on_frame].mean() - 25  # the dark frame is back
    assert (
        np.abs(worn - removed)[
            ~cv2.dilate(on_frame.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
        ].mean()
        < 2
    )
    # turned, the frame is drawn too, and not only where the photo's frame was
    turned = np.abs(images["worn"][1] - images["removed"][1]).max(axis=2) > 30
    assert turned.sum() > 20 and (turned & ~on_frame).sum() > 0.3 * turned.sum()


def test_fit_says_it_found_the_glasses_as_make_does(tmp_path, photos, synthetic, capsys):  # noqa: F811
    """``faceset fit`` on the photo with the painted frame prints make's glasses note; on the
    clean photo it prints none."""
    from faceset.cli import main
    from faceset.model.npz import save_npz

    _, _, landmarks, clean, painted, _ = photos
    model = save_npz(synthetic, tmp_path / "synthetic.npz")
    write_landmarks(tmp_path / "ann.pts", landmarks)
    said = {}
    for name, image in (("painted", painted), ("clean", clean)):
        photo = write_image(tmp_path / f"{name}.png", image)
        argv = ["-q", "fit", str(photo), "-o", str(tmp_path / name), "--model", str(model)]
        argv += ["--landmarks", str(tmp_path / "ann.pts"), "--optimizer", "lm", "--modes", "10"]
        code = main([*argv, "--texture-size", "128"])
        said[name] = capsys.readouterr().err
        assert code == 0, said[name]
    note = [line for line in said["painted"].splitlines() if "glasses found" in line]
    assert note == [
        "faceset: note: glasses found in painted.png: kept off the skin; the texture shows "
        "the face without them (faceset make's views wear them)"
    ]
    assert "glasses" not in said["clean"]
