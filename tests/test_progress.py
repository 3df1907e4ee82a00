"""Progress on stderr during the fit, the texture and the writing of one photo; -q: none."""

from __future__ import annotations

import numpy as np

from faceset.cli import main
from faceset.progress import PhotoProgress


def test_progress_names_each_step_and_the_fit_stage(capsys):
    with PhotoProgress(False, "anna") as progress:
        progress.step("fitting")
        progress.fit_step("rigid", 3, 0.125)
        progress.step("texture")
        progress.step("writing")
    err = capsys.readouterr().err
    for text in ("anna: fitting", "rigid 3: 0.1250", "anna: texture", "anna: writing", "2/3"):
        assert text in err, text


def test_quiet_progress_writes_nothing(capsys):
    with PhotoProgress(True) as progress:
        progress.step("fitting")
        progress.fit_step("rigid", 1, 1.0)
    assert capsys.readouterr().err == ""


def test_fit_command_shows_its_steps_unless_quiet(tmp_path, capsys, synthetic):
    from faceset.image.io import write_image
    from faceset.image.landmarks import write_landmarks
    from faceset.model.npz import save_npz

    from .synthetic_faces import synthetic_photo

    photo = synthetic_photo(synthetic, np.random.default_rng(8), size=128)
    write_image(tmp_path / "face.png", photo.image)
    write_landmarks(tmp_path / "face.pts", photo.landmarks)
    model = save_npz(synthetic, tmp_path / "synthetic.npz")
    argv = ["fit", str(tmp_path / "face.png"), "-o", str(tmp_path / "fit")]
    argv += ["--landmarks", str(tmp_path / "face.pts"), "--model", str(model)]
    argv += ["--optimizer", "lm", "--modes", "10", "--texture-size", "64"]
    assert main(argv) == 0
    err = capsys.readouterr().err
    assert "fitting" in err and "texture" in err and "writing" in err
    assert main(["-q", *argv]) == 0
    assert capsys.readouterr().err == ""
