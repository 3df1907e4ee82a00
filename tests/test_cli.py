import csv
import subprocess
import sys

import cv2
import pytest

from faceset.cli import main

from .conftest import shared_dir


def run(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_sample_writes_images_and_parameters(tmp_path, capsys):
    code, out, _ = run(
        capsys,
        "-q",
        "sample",
        "--model",
        "synthetic",
        "-o",
        str(tmp_path),
        "--count",
        "3",
        "--size",
        "64",
        "--seed",
        "5",
    )
    assert code == 0 and "wrote 3 renders" in out
    rows = list(csv.DictReader((tmp_path / "samples.csv").read_text().splitlines()))
    assert len(rows) == 3
    for row in rows:
        image = cv2.imread(str(tmp_path / row["file"]))
        assert image.shape == (64, 64, 3)
        assert image.std() > 5  # a face, not a blank
        assert -40 <= float(row["yaw"]) <= 40
    assert (tmp_path / "coefficients.npz").is_file()
    assert (tmp_path / "contact_sheet.png").is_file()


def test_sample_is_deterministic(tmp_path, capsys):
    for name in ("a", "b"):
        run(
            capsys,
            "-q",
            "sample",
            "--model",
            "synthetic",
            "-o",
            str(tmp_path / name),
            "--count",
            "2",
            "--size",
            "48",
            "--seed",
            "9",
        )
    a = (tmp_path / "a" / "sample_0001.png").read_bytes()
    assert a == (tmp_path / "b" / "sample_0001.png").read_bytes()


def test_sample_modes_side_by_side(tmp_path, capsys):
    code, *_ = run(
        capsys,
        "-q",
        "sample",
        "--model",
        "synthetic",
        "-o",
        str(tmp_path),
        "--count",
        "1",
        "--size",
        "48",
        "--modes",
        "0,5,23",
    )
    assert code == 0
    image = cv2.imread(str(tmp_path / "sample_0000_modes_0-5-23.png"))
    assert image.shape == (48, 3 * 48, 3)
    first, last = image[:, :48].astype(float), image[:, 96:].astype(float)
    assert abs(first - last).mean() > 0.5  # more modes change the face


@pytest.mark.parametrize(
    "argv, message",
    [
        (["sample", "-o", "X", "--modes", "a,b", "--model", "synthetic"], "--modes takes"),
        (["sample", "-o", "X", "--size", "8", "--model", "synthetic"], "size must be"),
        (["sample", "-o", "X", "--modes", "99", "--model", "synthetic"], "has 24 shape modes"),
        (["sample", "-o", "X", "--model", "/no/such/model.npz"], "does not exist"),
        (["models", "info", "nosuch"], "is not installed"),
        (
            [
                "validate",
                "--real",
                "X",
                "--labels",
                "X",
                "-o",
                "X",
                "--recognisers",
                "pca",
                "--model",
                "synthetic",
            ],
            "recognisers are eigenfaces, embedding (got pca)",
        ),
    ],
)
def test_bad_parameters_are_one_line_errors(tmp_path, capsys, argv, message):
    argv = [str(tmp_path / a) if a == "X" else a for a in argv]
    code, _, err = run(capsys, *argv)
    assert code == 1
    assert message in err and err.count("\n") == 1 and "Traceback" not in err


def test_argument_errors_exit_2(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["sample", "-o", "x", "--count", "0"])
    assert exc.value.code == 2
    assert "must be at least 1" in capsys.readouterr().err


def test_models_info_and_list(capsys):
    code, out, _ = run(capsys, "models", "info", "synthetic")
    assert code == 0 and "6,913 vertices" in out and "landmarks   68" in out
    code, out, _ = run(capsys, "models", "list")
    assert code == 0 and "synthetic" in out and "ict" in out


def test_models_info_ict(capsys, ict):
    code, out, _ = run(capsys, "models", "info", "ict")
    assert code == 0
    assert "26,719 vertices" in out and "100 modes" in out and "expressions 53" in out


def test_install_offline_message(capsys):
    code, _, err = run(
        capsys, "-q", "models", "install", "ict", "--from", "http://127.0.0.1:9/x.zip"
    )
    assert code == 1 and "cannot download" in err


def test_demo_with_the_synthetic_model(tmp_path, capsys):
    """The README's main job: the demo photo to a small dataset (5 poses x 3 lights x 3
    expressions) with its contact sheets."""
    code, out, _ = run(capsys, "-q", "demo", "--model", "synthetic", "-o", str(tmp_path))
    dataset = tmp_path / "dataset"
    assert code == 0 and "45 images of the astronaut" in out
    for name in ("contact_sheet.png", "contact_sheet.html", "views.png", "images/metadata.csv"):
        assert (dataset / name).is_file(), name
    assert len(list((dataset / "images" / "astronaut").glob("*.png"))) == 45


def test_console_script_runs():
    result = subprocess.run(
        [sys.executable, "-m", "faceset.cli", "--version"], capture_output=True, text=True
    )
    assert result.returncode == 0 and "faceset" in result.stdout


def test_fit_command_with_a_landmark_file(tmp_path, capsys, synthetic):
    import numpy as np

    from faceset.image.io import write_image
    from faceset.image.landmarks import write_landmarks
    from faceset.model.npz import save_npz

    from .synthetic_faces import synthetic_photo

    photo = synthetic_photo(synthetic, np.random.default_rng(8))
    write_image(tmp_path / "face.png", photo.image)
    write_landmarks(tmp_path / "face.pts", photo.landmarks)
    model = save_npz(synthetic, tmp_path / "synthetic.npz")
    argv = [
        "-q",
        "fit",
        str(tmp_path / "face.png"),
        "-o",
        str(tmp_path / "fit"),
        "--landmarks",
        str(tmp_path / "face.pts"),
        "--model",
        str(model),
        "--optimizer",
        "lm",
        "--modes",
        "20",
    ]
    code, out, err = run(capsys, *argv)
    assert code == 0, err
    assert "yaw" in out and (tmp_path / "fit" / "overlay.png").is_file()
    for name in ("texture.png", "albedo.png", "visibility.png", "opacity.png", "face.glb"):
        assert (tmp_path / "fit" / name).is_file(), name
    import json

    data = json.loads((tmp_path / "fit" / "fit.json").read_text())
    assert abs(data["yaw"] - photo.scene.pose.yaw) < 5
    assert data["landmarks_source"] == "file"
    # the landmarks.json a fit writes, passed back (corrected), keeps its markup: MediaPipe's
    # is fitted with MediaPipe's vertices and fixed jaw, not dlib's sliding one
    write_landmarks(tmp_path / "mesh.json", photo.landmarks, source="mediapipe")
    argv[argv.index("--landmarks") + 1] = str(tmp_path / "mesh.json")
    argv[argv.index("-o") + 1] = str(tmp_path / "fit2")
    code, _, err = run(capsys, *argv)
    assert code == 0, err
    again = json.loads((tmp_path / "fit2" / "fit.json").read_text())
    assert again["landmarks_source"] == "mediapipe"
    assert abs(again["yaw"] - photo.scene.pose.yaw) < 5


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--optimizer", "sgd"], "invalid choice"),
        (["--modes", "-3"], "--modes must be"),
        (["--face-box", "1,2,3"], "--face-box takes"),
        (["--landmarks", "missing.pts"], "cannot read landmarks"),
        (["--light-direction", "0,x"], "expected AZIMUTH,ELEVATION"),
        (["--light-direction", "0,100"], "elevation in [-90, 90]"),
        (["--ambient-share", "1.5"], "ambient share must be in [0, 1)"),
    ],
)
def test_fit_bad_options(tmp_path, capsys, argv, message):
    import numpy as np

    from faceset.image.io import write_image

    write_image(tmp_path / "p.png", np.full((64, 64, 3), 100, np.uint8))
    try:
        code, _, err = run(
            capsys,
            "fit",
            str(tmp_path / "p.png"),
            "-o",
            str(tmp_path / "o"),
            "--model",
            "synthetic",
            *argv,
        )
    except SystemExit as exc:  # argparse's own errors
        code, err = exc.code, capsys.readouterr().err
    assert code in (1, 2) and message in err and "Traceback" not in err


def test_fit_no_face(tmp_path, capsys):
    import numpy as np

    from faceset.image.io import write_image

    write_image(tmp_path / "flat.png", np.full((80, 80, 3), 120, np.uint8))
    code, _, err = run(
        capsys,
        "-q",
        "fit",
        str(tmp_path / "flat.png"),
        "-o",
        str(tmp_path / "o"),
        "--model",
        "synthetic",
    )
    assert code == 1 and "no face found" in err and err.count("\n") == 1


@pytest.mark.skipif(shared_dir() is None, reason="needs ../shared (the ICT model and photos)")
@pytest.mark.parametrize("name, pan", [("person01146+0+0.jpg", 0), ("person01144+0-30.jpg", -30)])
def test_fit_real_photo(tmp_path, capsys, ict, name, pan):
    photo = shared_dir() / "data/pointing04-dev/Person01" / name
    code, out, err = run(capsys, "-q", "fit", str(photo), "-o", str(tmp_path), "--optimizer", "lm")
    assert code == 0, err
    import json

    data = json.loads((tmp_path / "fit.json").read_text())
    assert abs(data["yaw"] - pan) < 10  # the labels are nominal, several degrees off
    assert data["landmark_nme"] < 0.05


@pytest.mark.skipif(
    shared_dir() is None, reason="needs ../shared/data/bad-inputs and the ICT model"
)
def test_fit_bad_inputs_from_the_command_line(tmp_path, capsys, ict):
    import csv as csv_module

    folder = shared_dir() / "data" / "bad-inputs"
    for row in csv_module.DictReader((folder / "expect.csv").read_text().splitlines()):
        if row["file"] == "no_face.png":
            continue  # covered by the detector tests (the CNN fallback takes seconds)
        code, _, err = run(
            capsys,
            "-q",
            "fit",
            str(folder / row["file"]),
            "-o",
            str(tmp_path / row["file"]),
            "--optimizer",
            "lm",
        )
        outcome = "ok" if code == 0 else "error"
        assert row["expect"] in (outcome, "either"), f"{row['file']}: {err}"
        assert "Traceback" not in err
        if outcome == "error":
            assert err.strip().count("\n") == 0


def test_outputs_are_written_atomically_with_normal_permissions(tmp_path):
    import os

    from faceset.atomic import atomic_path, write_text

    write_text(tmp_path / "a.txt", "hello")
    assert (tmp_path / "a.txt").read_text() == "hello"
    mask = os.umask(0)
    os.umask(mask)
    assert (tmp_path / "a.txt").stat().st_mode & 0o777 == 0o666 & ~mask
    with pytest.raises(RuntimeError), atomic_path(tmp_path / "a.txt") as tmp:
        tmp.write_text("half")
        raise RuntimeError("interrupted")
    assert (tmp_path / "a.txt").read_text() == "hello"  # the old file is intact
    assert [p.name for p in tmp_path.iterdir()] == ["a.txt"]  # no temporary left behind


def test_demo_without_scikit_image_says_which_extra(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "skimage", None)
    monkeypatch.setitem(sys.modules, "skimage.data", None)
    code, _, err = run(capsys, "-q", "demo", "--model", "synthetic", "-o", str(tmp_path))
    assert code != 0 and "pip install 'faceset[demo]'" in err and "Traceback" not in err


def test_every_option_has_a_description():
    import argparse

    from faceset.cli import build_parser

    def options(parser, path):
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                for name, child in action.choices.items():
                    yield from options(child, f"{path} {name}")
            elif action.dest != "help" and not isinstance(action, argparse._VersionAction):
                yield path, action

    undescribed = [f"{p} {a.dest}" for p, a in options(build_parser(), "faceset") if not a.help]
    assert undescribed == []
    fit_help = build_parser()._subparsers._group_actions[0].choices["fit"].format_help()
    assert "(default: de+lm)" in " ".join(fit_help.split())


def test_quiet_silences_the_progress_bar_of_a_model_folder(tmp_path, capsys):
    from .test_loaders import make_facex_folder

    make_facex_folder(tmp_path / "model")
    code, _, err = run(capsys, "-q", "models", "info", str(tmp_path / "model"))
    assert code == 0 and "morph targets" not in err, err
    code, _, err = run(capsys, "models", "info", str(tmp_path / "model"))
    assert code == 0 and "reading ICT morph targets" in err


def test_a_folder_named_like_a_photo_is_a_clear_error(tmp_path, capsys):
    (tmp_path / "photo.jpg").mkdir()
    argv = ["fit", str(tmp_path / "photo.jpg"), "-o", str(tmp_path / "fit"), "--model", "synthetic"]
    code, _, err = run(capsys, *argv)
    assert (
        code == 1
        and err.strip()
        == f"faceset: error: {tmp_path / 'photo.jpg'}: is a folder, not an image file"
    )


def _small_make_spec(path, model) -> str:
    """A spec of one view, one fit, the fast optimiser: make's fitting in seconds."""
    path.write_text(
        f"size: 32\nmodel: {model}\nfits: 1\nposes: {{yaw: 0, pitch: 0}}\n"
        "lights: {azimuth: 0, elevation: 0}\n"
        "fit: {optimizer: lm, shape_modes: 10, texture_size: 64}\n"
    )
    return str(path)


def test_make_fits_the_face_chosen_with_face_and_its_key_holds_the_choice(
    tmp_path, capsys, synthetic
):
    """Two faces in one photo (the astronaut, and beside her a copy at 3/4 size): make fits
    the one --face names; the choice is in the fit's key, so another choice fits again."""
    import json

    import numpy as np

    from faceset.image.io import write_image
    from faceset.model.npz import save_npz
    from faceset.reconstruct import store

    data = pytest.importorskip("skimage.data")
    big = data.astronaut()
    small = cv2.resize(big, (384, 384), interpolation=cv2.INTER_AREA)
    photo = np.full((512, 896, 3), 128, np.uint8)
    photo[:, :512] = big
    photo[64:448, 512:] = small
    path = write_image(tmp_path / "two" / "pair.png", photo)
    spec = _small_make_spec(tmp_path / "spec.yaml", save_npz(synthetic, tmp_path / "s.npz"))

    def make(out, *extra):
        argv = ["-q", "make", str(path), "-o", str(out), "--spec", spec, *extra]
        code, made, err = run(capsys, *argv)
        assert code == 0, err
        fit_dir = out / "fits" / "pair"
        box = json.loads((fit_dir / "fit.json").read_text())["face_box"]
        return made, box["x"] + box["width"] / 2, fit_dir

    made, centre, fit_dir = make(tmp_path / "right", "--face", "1")
    assert "made 1 images" in made and centre > 512  # the smaller face, on the right
    key = store.read_key(fit_dir)
    assert key["fit"]["face_index"] == 1
    other = {**key, "fit": {**key["fit"], "face_index": 0}}
    assert store.state(fit_dir, key) == "current" and store.state(fit_dir, other) == "fit"
    _, centre, _ = make(tmp_path / "left")
    assert centre < 512  # by default the largest
    argv = ["-q", "make", str(path), "-o", str(tmp_path / "none"), "--spec", spec, "--face", "5"]
    code, _, err = run(capsys, *argv)
    assert code == 1 and err.count("\n") == 1 and "numbered 0 to 1" in err


def test_make_with_fit_uses_the_fit_folder_and_fits_nothing(
    tmp_path, capsys, synthetic, monkeypatch
):
    """make --fit DIR textures and bakes the fit faceset fit wrote (no fit at all), and
    refuses, in one line, a folder of another photo or another model."""
    import json
    import shutil

    import numpy as np

    from faceset.fitting.pipeline import Fitter
    from faceset.image.io import write_image
    from faceset.image.landmarks import write_landmarks
    from faceset.model.npz import save_npz

    from .synthetic_faces import synthetic_photo

    photo = synthetic_photo(synthetic, np.random.default_rng(8))
    path = write_image(tmp_path / "in" / "face.png", photo.image)
    write_landmarks(tmp_path / "face.pts", photo.landmarks)
    model = save_npz(synthetic, tmp_path / "synthetic.npz")
    fit_dir = tmp_path / "fit"
    code, _, err = run(
        capsys,
        "-q",
        "fit",
        str(path),
        "-o",
        str(fit_dir),
        "--landmarks",
        str(tmp_path / "face.pts"),
        "--model",
        str(model),
        "--optimizer",
        "lm",
        "--modes",
        "10",
        "--texture",
        "none",
    )
    assert code == 0, err
    fitted = json.loads((fit_dir / "fit.json").read_text())

    def no_fit(*args, **kwargs):
        raise AssertionError("make fitted the photo again")

    monkeypatch.setattr(Fitter, "fit", no_fit)
    spec = _small_make_spec(tmp_path / "spec.yaml", model)
    out = tmp_path / "dataset"
    argv = ["-q", "make", str(path), "-o", str(out), "--spec", spec, "--fit", str(fit_dir)]
    code, made, err = run(capsys, *argv)
    assert code == 0, err
    assert "made 1 images" in made and len(list((out / "images").rglob("*.png"))) == 1
    again = json.loads((out / "fits" / "face" / "fit.json").read_text())
    assert [again[k] for k in ("yaw", "pitch", "roll")] == [
        fitted[k] for k in ("yaw", "pitch", "roll")
    ]
    assert (out / "fits" / "face" / "face_asset.npz").is_file()

    other = write_image(tmp_path / "other" / "face.png", photo.image[::-1].copy())
    argv[2], argv[4] = str(other), str(tmp_path / "d2")
    code, _, err = run(capsys, *argv)
    assert code == 1 and err.count("\n") == 1 and "the fit of another photo" in err
    moved = shutil.copytree(fit_dir, tmp_path / "fit2")
    (moved / "fit.json").write_text(json.dumps({**fitted, "model": "bfm"}))
    argv[2], argv[-1] = str(path), str(moved)
    code, _, err = run(capsys, *argv)
    assert code == 1 and err.count("\n") == 1 and "with model bfm" in err
