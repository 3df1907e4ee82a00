"""The bundled face mesh model run by LiteRT (``--landmarker facemesh``): the crop geometry, the
bundled model file, the error without the runtime, and landmarks and poses on real photos
(skipped without ai-edge-litert or ../shared). Runs without the dev extra: it needs only
``pip install '.[facemesh]' pytest``."""

import sys

import numpy as np
import pytest

from faceset.errors import FacesetError
from faceset.image import facemesh
from faceset.image.detect import FaceBox

from .conftest import shared_dir


def test_the_crop_transform_maps_the_crop_onto_the_box():
    t = facemesh.crop_transform((100.0, 50.0), 96.0, 0.0)
    m = (facemesh.INPUT_SIDE - 1) / 2
    assert np.allclose(t @ [m, m, 1], [100, 50])
    # one crop pixel is side / 192 image pixels, along x then y
    assert np.allclose(t @ [m + 2, m, 1], [101, 50])
    assert np.allclose(t @ [m, m + 2, 1], [100, 51])
    r = facemesh.crop_transform((0.0, 0.0), 192.0, np.pi / 2)
    assert np.allclose(r @ [m + 1, m, 1], [0, 1])  # the crop's x axis along the image's y


def _upright_mesh(rng):
    mesh = np.c_[rng.uniform(-40, 40, (468, 2)), rng.uniform(-5, 5, 468)]
    mesh[facemesh.EYE_CORNERS[0], :2] = (-30, -10)  # subject's right eye: the image's left
    mesh[facemesh.EYE_CORNERS[1], :2] = (30, -10)
    return mesh


@pytest.mark.parametrize("roll", [0.0, 25.0, -40.0])
def test_the_next_crop_is_upright_and_centred_on_the_mesh(roll):
    mesh = _upright_mesh(np.random.default_rng(1))
    a = np.radians(roll)
    R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    moved = mesh.copy()
    moved[:, :2] = mesh[:, :2] @ R.T + (300, 200)
    t = facemesh.region_of(moved)
    # the crop's axes are the eye line's: its linear part is s R(roll)
    s = np.hypot(*t[:, 0])
    assert np.allclose(t[:, :2] / s, R, atol=1e-9)
    lo, hi = mesh[:, :2].min(axis=0), mesh[:, :2].max(axis=0)
    assert np.isclose(s * facemesh.INPUT_SIDE, facemesh.REGION_SCALE * np.max(hi - lo))
    m = (facemesh.INPUT_SIDE - 1) / 2
    assert np.allclose(t @ [m, m, 1], R @ ((lo + hi) / 2) + (300, 200))


def test_the_model_ships_with_faceset():
    import hashlib
    from pathlib import Path

    data = Path(facemesh.model_path()).read_bytes()
    assert hashlib.sha256(data).hexdigest() == (
        "1055cb9d4a9ca8b8c688902a3a5194311138ba256bcc94e336d8373a5f30c814"
    )


def test_without_the_runtime_the_error_says_how_to_install_it(monkeypatch):
    monkeypatch.setitem(sys.modules, "ai_edge_litert", None)
    monkeypatch.setitem(sys.modules, "ai_edge_litert.interpreter", None)
    facemesh._interpreter.cache_clear()
    try:
        assert not facemesh.available()
        with pytest.raises(FacesetError, match="pip install ai-edge-litert"):
            facemesh.facemesh_landmarks(np.zeros((64, 64, 3), np.uint8), FaceBox(0, 0, 64, 64))
    finally:
        facemesh._interpreter.cache_clear()


@pytest.fixture(scope="module")
def runtime():
    if not facemesh.available():
        pytest.skip(f"needs the LiteRT runtime: {facemesh.INSTALL_HINT}")


def _pointing04(pan: int):
    """A Pointing'04 development photo (series 1, tilt 0) and its pan label."""
    import csv

    shared = shared_dir()
    root = shared / "data" / "pointing04-dev" if shared else None
    if root is None or not (root / "labels.csv").is_file():
        pytest.skip("needs ../shared/data/pointing04-dev (absent on a fresh clone)")
    from faceset.image.io import read_image

    for row in csv.DictReader((root / "labels.csv").read_text().splitlines()):
        if row["series"] == "1" and float(row["tilt_deg"]) == 0 and float(row["pan_deg"]) == pan:
            return read_image(root / row["path"])
    pytest.skip(f"no series-1 photo at pan {pan}")


def test_no_face_in_noise(runtime):
    noise = np.random.default_rng(0).integers(0, 256, (240, 240, 3), dtype=np.uint8)
    assert facemesh.face_mesh(noise, FaceBox(40, 40, 160, 160)) is None


def test_a_rolled_photo_gives_the_rolled_landmarks(runtime):
    """The refinement turns the crop with the eye line: the landmarks of the photo turned by
    30 degrees are the upright photo's landmarks turned, within 3% of the eye distance (a
    crop that stayed upright gives a mesh several times further off)."""
    import cv2

    from faceset.image.detect import find_face

    rgb = _pointing04(0)
    box = find_face(rgb).box
    upright = facemesh.facemesh_landmarks(rgb, box)
    h, w = rgb.shape[:2]
    centre = (box.x + box.width / 2, box.y + box.height / 2)
    M = cv2.getRotationMatrix2D(centre, 30, 1.0)
    turned = cv2.warpAffine(rgb, M, (w, h), borderMode=cv2.BORDER_REPLICATE)
    got = facemesh.facemesh_landmarks(turned, box)
    want = upright @ M[:, :2].T + M[:, 2]
    iod = np.linalg.norm(upright[36] - upright[45])
    assert np.linalg.norm(got - want, axis=1).mean() / iod < 0.03


@pytest.mark.parametrize("pan", [-30, 0, 30])
def test_the_pose_of_a_photo_is_recovered(ict, runtime, pan):
    from faceset import reconstruct as rc
    from faceset.fitting.pipeline import FitOptions

    options = FitOptions(optimizer="lm", landmarker="facemesh")
    result = rc.fit(rc.observe_with(_pointing04(pan), options), ict, options).fit
    assert result.landmarks_source == "facemesh"
    # the nominal labels are several degrees off for some subjects (docs/fitting.md)
    assert abs(result.pose.yaw - pan) < 10.0, result.pose.yaw
    assert result.nme < 0.06


def test_a_facemesh_landmark_file_is_fitted_as_the_mesh_markup(tmp_path):
    from faceset.image.landmarks import read_marked_landmarks, write_landmarks

    points = np.random.default_rng(2).uniform(0, 100, (68, 2))
    write_landmarks(tmp_path / "landmarks.json", points, source="facemesh")
    got, markup = read_marked_landmarks(tmp_path / "landmarks.json")
    assert markup == "facemesh" and np.allclose(got, points, atol=1e-3)  # 3 decimals
