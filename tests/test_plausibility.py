"""A fit whose landmarks are not on a face says so: an upside-down photo (skimage's astronaut
turned by 180 degrees) gets a warning from ``faceset fit`` and no dataset from ``faceset make``
unless ``--allow-implausible``."""

from __future__ import annotations

import numpy as np
import pytest
import skimage.data

from faceset.cli import main
from faceset.fitting.plausibility import plausibility
from faceset.image.detect import FaceBox
from faceset.image.io import write_image
from faceset.image.landmarks import write_landmarks
from faceset.image.working import find_face_working, landmarks_working
from faceset.model.npz import save_npz

UPRIGHT = skimage.data.astronaut()
UPSIDE_DOWN = np.ascontiguousarray(UPRIGHT[::-1, ::-1])


def _flipped_face_box() -> FaceBox:
    """The astronaut's face box on the upside-down photo (where a detector would put it)."""
    b = find_face_working(UPRIGHT).box
    return FaceBox(512 - b.x - b.width, 512 - b.y - b.height, b.width, b.height, "given")


def test_an_upright_face_is_plausible():
    box = find_face_working(UPRIGHT).box
    check = plausibility(UPRIGHT, landmarks_working(UPRIGHT, box), nme=0.03)
    assert check.plausible, check.reasons
    assert check.scores[0] > 0.5 and max(check.scores[d] for d in (90, 180, 270)) < 0


@pytest.mark.parametrize(
    "box", [_flipped_face_box(), FaceBox(0, 0, 512, 512, "full image")], ids=["face", "full"]
)
def test_landmarks_on_an_upside_down_face_are_flagged(box):
    landmarks = landmarks_working(UPSIDE_DOWN, box)
    check = plausibility(UPSIDE_DOWN, landmarks, nme=0.03)
    assert not check.plausible
    assert "turned by 180 degrees" in check.reasons[0] and "upside down" in check.reasons[0]


def test_a_poor_residual_and_an_unlikely_shape_are_flagged():
    box = find_face_working(UPRIGHT).box
    landmarks = landmarks_working(UPRIGHT, box)
    check = plausibility(UPRIGHT, landmarks, nme=0.2, shape=np.full(40, 3.0))
    assert len(check.reasons) == 2
    assert "NME 0.200" in check.reasons[0] and "mean square coefficient 9.0" in check.reasons[1]


def _run(capsys, *argv):
    code = main(list(argv))
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_fit_warns_and_make_refuses_an_upside_down_photo(tmp_path, capsys, synthetic):
    photo = write_image(tmp_path / "upside" / "astronaut.png", UPSIDE_DOWN)
    write_landmarks(photo.with_suffix(".json"), landmarks_working(UPSIDE_DOWN, _flipped_face_box()))
    model = save_npz(synthetic, tmp_path / "synthetic.npz")
    fit = ["--model", str(model), "--optimizer", "lm", "--modes", "10", "--texture", "none"]
    code, _, err = _run(
        capsys,
        "-q",
        "fit",
        str(photo),
        "-o",
        str(tmp_path / "fit"),
        "--landmarks",
        str(photo.with_suffix(".json")),
        *fit,
    )
    assert code == 0
    warning = [line for line in err.splitlines() if line.startswith("faceset: warning:")]
    assert len(warning) == 1 and "does not look like a face" in warning[0], err
    spec = tmp_path / "spec.yaml"
    spec.write_text(
        f"size: 32\nmodel: {model}\nposes: {{yaw: 0, pitch: 0}}\n"
        "lights: {azimuth: 0, elevation: 0}\n"
        "fit: {optimizer: lm, shape_modes: 10, texture_size: 64}\n"
    )
    out = tmp_path / "dataset"
    code, _, err = _run(capsys, "-q", "make", str(photo), "-o", str(out), "--spec", str(spec))
    assert code == 1 and "Traceback" not in err
    assert err.count("\n") == 1 and "does not look like a face" in err
    assert "--allow-implausible" in err
    assert not (out / "metadata.csv").exists()
    code, made, err = _run(
        capsys,
        "-q",
        "make",
        str(photo),
        "-o",
        str(out),
        "--spec",
        str(spec),
        "--allow-implausible",
    )
    assert code == 0, err
    assert "made 1 images" in made and "made anyway" in err
