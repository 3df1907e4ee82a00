import csv
import subprocess
import sys
import textwrap

import cv2
import numpy as np
import pytest
from PIL import Image

from faceset.errors import FacesetError
from faceset.image.detect import find_face, parse_face_box
from faceset.image.hsi import apply_colour_transform, hsi_to_rgb, rgb_to_hsi
from faceset.image.io import (
    MAX_PIXELS,
    DownscaledWarning,
    ImageError,
    read_image,
    to_float,
    to_uint8,
)
from faceset.image.landmarks import (
    eye_alignment,
    inter_ocular,
    predict_landmarks,
    read_landmarks,
    write_landmarks,
)
from faceset.image.preprocess import anisotropic_diffusion
from faceset.image.sheet import contact_sheet
from faceset.image.working import (
    WORKING_SIDE,
    find_face_working,
    landmarks_working,
    working_copy,
)
from faceset.scene import ColourTransform

from .conftest import shared_dir


def test_read_image_conversions(tmp_path):
    rgb = (np.random.default_rng(0).random((40, 50, 3)) * 255).astype(np.uint8)
    Image.fromarray(rgb).save(tmp_path / "a.png")
    assert np.array_equal(read_image(tmp_path / "a.png"), rgb)
    grey16 = (np.arange(40 * 50).reshape(40, 50) * 30).astype(np.uint16)
    Image.fromarray(grey16).save(tmp_path / "g16.png")
    out = read_image(tmp_path / "g16.png")
    assert out.shape == (40, 50, 3) and out.dtype == np.uint8
    assert out[0, 0, 0] == 0 and out.max() == round(grey16.max() / 65535 * 255)
    rgba = np.dstack([rgb, np.zeros((40, 50), np.uint8)])  # fully transparent: white
    Image.fromarray(rgba, "RGBA").save(tmp_path / "t.png")
    assert (read_image(tmp_path / "t.png") == 255).all()


def test_exif_orientation_is_applied(tmp_path):
    rgb = np.zeros((40, 60, 3), np.uint8)
    rgb[:, :30] = 255  # left half white
    image = Image.fromarray(rgb)
    exif = image.getexif()
    exif[0x0112] = 6  # rotate 90 degrees clockwise to display
    image.save(tmp_path / "r.jpg", exif=exif.tobytes(), quality=95)
    out = read_image(tmp_path / "r.jpg")
    assert out.shape == (60, 40, 3)
    assert out[:30].mean() > 200 and out[30:].mean() < 50  # the white half is now on top


@pytest.mark.parametrize(
    "content, message",
    [(b"", "empty"), (b"hello, not an image", "not an image"), (None, "no such file")],
)
def test_unreadable_files(tmp_path, content, message):
    path = tmp_path / "x.jpg"
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(ImageError, match=message):
        read_image(path)


def test_a_folder_named_like_a_photo_says_it_is_a_folder(tmp_path):
    (tmp_path / "photo.jpg").mkdir()
    with pytest.raises(ImageError, match="is a folder"):
        read_image(tmp_path / "photo.jpg")


def test_photos_above_the_kept_size_are_downscaled_with_a_warning(tmp_path):
    side = int((MAX_PIXELS * 1.5) ** 0.5)  # 1.5 times the pixels kept
    image = np.zeros((side, side // 2 * 2, 3), np.uint8)
    image[:, : side // 2] = 200  # left half bright: the layout survives the downscale
    Image.fromarray(image).save(tmp_path / "big.png")
    with pytest.warns(DownscaledWarning, match="downscaled to"):
        out = read_image(tmp_path / "big.png")
    assert out.shape[0] * out.shape[1] <= MAX_PIXELS
    assert abs(out.shape[1] / out.shape[0] - image.shape[1] / image.shape[0]) < 1e-3
    half = out.shape[1] // 2
    assert out[:, : half - 2].min() == 200 and out[:, half + 2 :].max() == 0


def _astronaut_canvas(width: int, height: int, face_side: int) -> np.ndarray:
    """A mostly flat canvas with skimage's astronaut (a frontal face) scaled to face_side."""
    from skimage import data

    canvas = np.full((height, width, 3), 128, np.uint8)
    face = cv2.resize(data.astronaut(), (face_side, face_side), interpolation=cv2.INTER_CUBIC)
    y, x = (height - face_side) // 2, (width - face_side) // 2
    canvas[y : y + face_side, x : x + face_side] = face
    return canvas


MEMORY_PROBE = textwrap.dedent(
    """
    import resource, sys
    limit = int(sys.argv[2])
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    import warnings
    from faceset.errors import FacesetError
    from faceset.image.io import read_image
    from faceset.image.working import find_face_working, landmarks_working
    warnings.simplefilter("ignore")
    try:
        rgb = read_image(sys.argv[1])
        box = find_face_working(rgb).box
        marks = landmarks_working(rgb, box)
        print(f"ok {rgb.shape[1]}x{rgb.shape[0]} {box.x:.0f} {box.y:.0f} {box.width:.0f}")
    except FacesetError as exc:
        print(f"error: {exc}")
        sys.exit(1)
    """
)


@pytest.mark.parametrize("width, height, fmt", [(4000, 3000, "jpg"), (7000, 7000, "png")])
def test_large_photos_read_and_detect_within_two_gigabytes(tmp_path, width, height, fmt):
    """12 MP and 49 MP photos are read and searched in a process whose address space is
    limited to 2 GB (the detector on the full 12 MP photo alone needed more than 10 GB)."""
    face_side = height // 3
    path = tmp_path / f"big.{fmt}"
    Image.fromarray(_astronaut_canvas(width, height, face_side)).save(path)
    run = subprocess.run(
        [sys.executable, "-c", MEMORY_PROBE, str(path), str(2 * 2**30)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert run.returncode == 0, run.stdout + run.stderr
    lines = run.stdout.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("ok "), run.stdout + run.stderr
    kept_w, kept_h, x, y, box_w = [int(v) for v in lines[0].split()[1].split("x")] + [
        float(v) for v in lines[0].split()[2:]
    ]
    scale = kept_w / width
    assert kept_w * kept_h <= MAX_PIXELS and abs(kept_h - height * scale) < 2
    # the box lies on the astronaut's face, in the (kept) photo's pixels
    face_x0, face_y0 = (width - face_side) // 2 * scale, (height - face_side) // 2 * scale
    assert face_x0 < x < face_x0 + face_side * scale
    assert face_y0 < y < face_y0 + face_side * scale
    assert 0.15 * face_side * scale < box_w < face_side * scale


def test_working_copy_bounds_the_longest_side():
    small, scale = working_copy(np.zeros((3000, 4000, 3), np.uint8))
    assert small.shape == (768, 1024, 3) and scale == WORKING_SIDE / 4000
    same, one = working_copy(np.zeros((300, 400, 3), np.uint8))
    assert same.shape == (300, 400, 3) and one == 1.0


def _iou(a, b) -> float:
    x0, y0 = max(a.x, b.x), max(a.y, b.y)
    x1, y1 = min(a.x + a.width, b.x + b.width), min(a.y + a.height, b.y + b.height)
    inter = max(x1 - x0, 0) * max(y1 - y0, 0)
    return inter / (a.area + b.area - inter)


@pytest.mark.skipif(shared_dir() is None, reason="needs ../shared/data/photos-dev")
@pytest.mark.parametrize("name", ["person01/img2.jpg", "person01/img7.jpg", "person02/img54.jpg"])
def test_working_size_detection_matches_full_resolution(name):
    """Photos larger than the working size: the box found on the working copy overlaps the
    full-resolution one, the landmarks from one box are the full-resolution landmarks
    exactly (they are predicted on a crop at full resolution), and those from the working
    box differ from the full-resolution ones by a small fraction of the eye distance."""
    rgb = read_image(shared_dir() / "data/photos-dev" / name)
    assert max(rgb.shape[:2]) > WORKING_SIDE
    full_box = find_face(rgb).box
    full_marks = predict_landmarks(rgb, full_box)
    np.testing.assert_allclose(landmarks_working(rgb, full_box), full_marks, atol=1e-9)
    box = find_face_working(rgb).box
    assert _iou(box, full_box) > 0.75
    marks = landmarks_working(rgb, box)
    difference = np.linalg.norm(marks - full_marks, axis=1).mean() / inter_ocular(full_marks)
    assert difference < 0.015


def test_tiny_and_huge_images(tmp_path):
    Image.fromarray(np.zeros((1, 1, 3), np.uint8)).save(tmp_path / "one.png")
    with pytest.raises(ImageError, match="at least 32"):
        read_image(tmp_path / "one.png")
    # a PNG whose header declares 20000 x 20000 pixels; refused before decoding
    big = Image.new("1", (20000, 20000))
    big.save(tmp_path / "big.png", optimize=True)
    with pytest.raises(ImageError, match="MP"):
        read_image(tmp_path / "big.png")


@pytest.mark.skipif(shared_dir() is None, reason="needs ../shared/data/bad-inputs")
def test_bad_inputs_behave_as_expected():
    folder = shared_dir() / "data" / "bad-inputs"
    for row in csv.DictReader((folder / "expect.csv").read_text().splitlines()):
        path = folder / row["file"]
        try:
            rgb = read_image(path)
            find_face_working(rgb)
            outcome = "ok"
        except FacesetError as exc:
            assert "\n" not in str(exc)
            outcome = "error"
        assert row["expect"] in (outcome, "either"), f"{row['file']}: {outcome} ({row['why']})"


@pytest.mark.skipif(shared_dir() is None, reason="needs ../shared/data/bad-inputs")
def test_two_faces_uses_the_largest_and_says_so():
    rgb = read_image(shared_dir() / "data/bad-inputs/two_faces.jpg")
    detection = find_face(rgb)
    assert detection.box.area == max(c.area for c in detection.candidates)
    assert "using the largest" in detection.message
    other = find_face(rgb, face_index=1)
    assert other.box.area < detection.box.area
    with pytest.raises(FacesetError, match="numbered 0 to"):
        find_face(rgb, face_index=7)


@pytest.mark.skipif(shared_dir() is None, reason="needs ../shared/data/yaleb-dev")
def test_tight_crops_are_found_with_fallbacks():
    files = sorted((shared_dir() / "data/yaleb-dev").glob("*/*_P00A+0[01]0E+00.pgm"))
    assert files
    for path in files:
        detection = find_face(read_image(path))
        assert detection.box.width > 60  # a face-sized box on the 168 x 192 crop


def test_face_box_option():
    assert parse_face_box("full") == "full"
    assert parse_face_box("1,2,30,40") == (1.0, 2.0, 30.0, 40.0)
    with pytest.raises(FacesetError):
        parse_face_box("1,2,-3,4")
    rgb = np.zeros((64, 80, 3), np.uint8)
    assert find_face(rgb, face_box="full").box.width == 80
    with pytest.raises(FacesetError, match="outside"):
        find_face(rgb, face_box=(50, 0, 40, 10))


def test_no_face_is_a_clear_error():
    with pytest.raises(FacesetError, match="no face found"):
        find_face(np.full((120, 120, 3), 90, np.uint8))


@pytest.mark.parametrize("suffix", [".json", ".csv", ".pts"])
def test_landmark_files_round_trip(tmp_path, suffix):
    points = np.random.default_rng(0).random((68, 2)) * 300
    path = write_landmarks(tmp_path / f"l{suffix}", points)
    assert np.allclose(read_landmarks(path), points, atol=1e-3)


def test_landmark_formats_by_hand(tmp_path):
    lines = "\n".join(f"{i + 1} {2 * i + 1}" for i in range(68))
    (tmp_path / "a.pts").write_text(f"version: 1\nn_points: 68\n{{\n{lines}\n}}\n")
    pts = read_landmarks(tmp_path / "a.pts")
    assert pts[0].tolist() == [0.0, 0.0] and pts[3].tolist() == [3.0, 6.0]  # 1-based
    (tmp_path / "b.csv").write_text("".join(f"{i},{i * 2}\n" for i in range(68)))
    assert read_landmarks(tmp_path / "b.csv")[5].tolist() == [5.0, 10.0]
    (tmp_path / "c.json").write_text(str([[1, 2]] * 67).replace("'", ""))
    with pytest.raises(FacesetError, match="expected 68"):
        read_landmarks(tmp_path / "c.json")
    with pytest.raises(FacesetError, match="landmark files are"):
        read_landmarks(tmp_path / "d.txt")


def test_hsi_round_trip_and_known_values():
    rgb = np.random.default_rng(1).random((500, 3))
    assert np.abs(hsi_to_rgb(rgb_to_hsi(rgb)) - rgb).max() < 1e-9
    hsi = rgb_to_hsi(np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0], [1, 1, 0]]))
    assert hsi[:, 0] == pytest.approx([0, 120, 240, 60])
    assert hsi[:, 1] == pytest.approx([1, 1, 1, 1]) and hsi[:, 2] == pytest.approx(
        [1 / 3] * 3 + [2 / 3]
    )


def test_colour_transform():
    rgb = np.random.default_rng(2).random((50, 3)).astype(np.float32)
    assert np.allclose(apply_colour_transform(rgb, ColourTransform()), rgb)
    brighter = apply_colour_transform(rgb * 0.5, ColourTransform(intensity_gain=1.5))
    assert rgb_to_hsi(brighter)[:, 2] == pytest.approx(rgb_to_hsi(rgb * 0.5)[:, 2] * 1.5, abs=1e-4)
    shifted = apply_colour_transform(np.array([[0.8, 0.2, 0.2]]), ColourTransform(hue_offset=120))
    assert np.argmax(shifted[0]) == 1  # red turned green


def test_diffusion_smooths_noise_but_keeps_edges():
    rng = np.random.default_rng(0)
    step = np.zeros((64, 64), np.float32)
    step[:, 32:] = 200.0
    noisy = np.clip(step + rng.normal(0, 8, step.shape), 0, 255).astype(np.uint8)
    rgb = np.repeat(noisy[:, :, None], 3, axis=2)
    diffused = anisotropic_diffusion(rgb, 20)[:, :, 0].astype(float)
    blurred = cv2.GaussianBlur(rgb, (0, 0), 1.5)[:, :, 0].astype(float)
    flat = slice(4, 28)
    assert diffused[:, flat].std() < 0.6 * noisy[:, flat].std()  # noise is smoothed
    edge_diffused = diffused[:, 33].mean() - diffused[:, 30].mean()
    edge_blurred = blurred[:, 33].mean() - blurred[:, 30].mean()
    assert edge_diffused > edge_blurred  # the step stays sharper than under a Gaussian
    assert anisotropic_diffusion(rgb, 0) is rgb


def test_psnr_and_ssim():
    from faceset.image.quality import psnr, ssim

    rng = np.random.default_rng(0)
    a = cv2.GaussianBlur(rng.random((64, 64, 3)).astype(np.float64), (0, 0), 2)
    assert ssim(a, a) == pytest.approx(1.0) and psnr(a, a) > 100
    noisy = np.clip(a + rng.normal(0, 0.05, a.shape), 0, 1)
    assert psnr(a, noisy) == pytest.approx(10 * np.log10(1 / np.mean((a - noisy) ** 2)), abs=0.2)
    assert 0.2 < ssim(a, noisy) < 0.99
    mask = np.zeros((64, 64), bool)
    mask[:32] = True
    half = a.copy()
    half[32:] = 0
    assert psnr(a, half, mask) > 100 and ssim(a, half, mask) > ssim(a, half)


def test_eye_alignment_takes_the_eye_centres_to_their_targets_by_a_similarity():
    rng = np.random.default_rng(3)
    points = rng.uniform(0, 200, (68, 2))
    M = eye_alignment(points, (20.0, 24.0), (44.0, 30.0))
    eyes = np.array([points[36:42].mean(axis=0), points[42:48].mean(axis=0)])
    moved = eyes @ M[:, :2].T + M[:, 2]
    assert np.allclose(moved, [(20.0, 24.0), (44.0, 30.0)])
    linear = M[:, :2]
    assert np.allclose(linear.T @ linear, np.eye(2) * (linear[0] @ linear[0]))  # no shear
    assert np.linalg.det(linear) > 0  # no mirror


def test_contact_sheet_centres_images_of_different_sizes_in_equal_cells():
    tall, wide = np.zeros((6, 4, 3), np.float32), np.full((4, 6, 3), 0.5, np.float32)
    sheet = contact_sheet([tall, wide], columns=2, gap=1)
    assert sheet.shape == (6, 13, 3)  # two 6x6 cells and a gap
    assert (sheet[:, 1:5] == 0).all() and (sheet[:, 0] == 1).all()  # tall centred in cell 1
    assert (sheet[1:5, 7:13] == 0.5).all() and (sheet[0, 7:13] == 1).all()  # wide in cell 2


def test_to_float_is_the_inverse_of_to_uint8():
    """uint8 i reads as i / 255 and rounds back to i; a float image is left as it is."""
    pixels = np.arange(256, dtype=np.uint8).reshape(16, 16)
    as_float = to_float(pixels)
    assert as_float.dtype == np.float32 and as_float[0, 1] == np.float32(1 / 255)
    assert np.array_equal(to_uint8(as_float), pixels)
    already = np.linspace(0, 1, 5, dtype=np.float32)
    assert to_float(already) is already
