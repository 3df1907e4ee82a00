"""The reconstruction chain (reconstruct/): the landmarker/detector registry, fitting from a
given scene, the fit folder's round trip and cache key, and the Python API's keywords."""

from __future__ import annotations

import dataclasses
import hashlib
import inspect
import json
import subprocess
import sys

import numpy as np
import pytest

import faceset
from faceset import reconstruct as rc
from faceset.errors import ParameterError
from faceset.fitting.pipeline import FitOptions
from faceset.image import registry
from faceset.image.io import write_image
from faceset.image.observation import Observation

from .synthetic_faces import synthetic_photo

OPTIONS = FitOptions(optimizer="lm", shape_modes=10)


def pose_error(a, b) -> float:
    return max(abs(a.yaw - b.yaw), abs(a.pitch - b.pitch), abs(a.roll - b.roll))


@pytest.fixture(scope="module")
def photos(synthetic):
    rng = np.random.default_rng(21)
    return [synthetic_photo(synthetic, rng) for _ in range(3)]


def test_an_unknown_name_lists_the_registered_ones(photos):
    with pytest.raises(ParameterError, match="unknown landmarker 'nope'.*dlib, mediapipe"):
        rc.observe(photos[0].image, landmarker="nope")
    with pytest.raises(ParameterError, match="unknown detector 'nope'.*hog, viola-jones, cnn"):
        FitOptions(detector="nope")
    with pytest.raises(ParameterError, match="unknown landmarker"):
        FitOptions(landmarker="openface")


class _Oracle:
    """A plug-in landmarker that marks the true landmarks of the photo it was given."""

    name, markup = "oracle", "ibug"
    truth: np.ndarray | None = None
    calls = 0

    def landmarks(self, rgb, box):
        type(self).calls += 1
        return type(self).truth


def test_a_registered_landmarker_is_used_by_the_fit(synthetic, photos):
    registry.register_landmarker("oracle")(_Oracle)
    try:
        assert "oracle" in registry.landmarker_names()
        for photo in photos:
            _Oracle.truth = photo.landmarks
            calls = _Oracle.calls
            options = dataclasses.replace(OPTIONS, landmarker="oracle", face_box="full")
            observation = rc.observe_with(photo.image, options)
            assert _Oracle.calls == calls + 1
            assert observation.source == "oracle" and observation.markup == "ibug"
            assert np.array_equal(observation.landmarks, photo.landmarks)
            result = rc.fit(observation, synthetic, options)
            assert result.fit.landmarks_source == "oracle"
            assert pose_error(result.pose, photo.scene.pose) < 3.0, (result.pose, photo.scene)
    finally:
        registry._LANDMARKERS.pop("oracle")
        registry._instance.cache_clear()
    with pytest.raises(ParameterError, match="unknown landmarker 'oracle'"):
        registry.landmarker("oracle")


def test_fitting_from_the_true_scene_recovers_it(synthetic, photos):
    fitter = rc.fitter(synthetic, OPTIONS)
    for photo in photos:
        observation = Observation.given(photo.image, photo.landmarks)
        free = fitter.fit(observation)
        started = fitter.fit(observation, photo.scene)
        # the rigid stage started where it was told
        assert started.stages[0].scene.pose == photo.scene.pose
        assert started.scene.camera == photo.scene.camera
        truth = photo.scene.pose
        assert pose_error(started.pose, truth) <= pose_error(free.pose, truth) + 0.25
        assert pose_error(started.pose, truth) < 2.0
    wrong = photos[0].scene.replace(camera=photos[0].scene.camera.replace(width=100))
    with pytest.raises(ParameterError, match="initial scene's camera is 100x"):
        fitter.fit(Observation.given(photos[0].image, photos[0].landmarks), wrong)


def test_the_fit_folder_round_trip(tmp_path, synthetic, photos):
    photo = photos[1]
    observation = Observation.given(photo.image, photo.landmarks)
    made = rc.texture(rc.fit(observation, synthetic, OPTIONS), size=64)
    made = rc.bake(made, identity="ada", source="ada.png", blendshapes=["jawOpen"], framing=2.0)
    made.save(tmp_path / "a")
    loaded = rc.Reconstruction.load(tmp_path / "a", synthetic, photo.image)
    assert loaded.fit.scene == made.fit.scene
    for name, array in made.fit.arrays().items():
        assert np.array_equal(loaded.fit.arrays()[name], array), name
    assert np.array_equal(loaded.observation.landmarks, observation.landmarks)
    assert loaded.asset is not None and loaded.asset.blendshapes == ("jawOpen",)
    assert np.array_equal(loaded.asset.neutral, made.asset.neutral)
    # textured again from the loaded fit, the folder is written as it was
    rc.texture(loaded, size=64).save(tmp_path / "b")
    for name in ("fit.json", "landmarks.json", "landmarks.pts", "mesh.obj", "textured.obj"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name
    summary = json.loads((tmp_path / "a" / "fit.json").read_text())
    assert summary["texture"]["tile_size"] == 64 and "psnr" in summary["fidelity"]


def test_the_cache_key_is_the_same_for_the_same_inputs(tmp_path):
    photo = tmp_path / "ada.png"
    write_image(photo, np.full((64, 64, 3), 120, np.uint8))
    fit = {"optimizer": "lm", "texture": "projection", "texture_size": 64}
    key = rc.store.make_key([photo], "synthetic", fit, 2.0, ["jawOpen"], restart=1)
    # the key faceset make has always written: its fields in this order
    digest = hashlib.sha256(b".png" + photo.read_bytes()).hexdigest()
    from faceset.dataset.asset import ASSET_FORMAT

    expected = {
        "photos": digest,
        "model": "synthetic",
        "fit": fit,
        "framing": 2.0,
        "blendshapes": ["jawOpen"],
        "asset": ASSET_FORMAT,
        "restart": 1,
    }
    assert list(key.items()) == list(expected.items())
    assert rc.store.make_key([photo], "synthetic", fit, 2.0, ["jawOpen"], restart=1) == key
    # a corrected annotation beside the photo is a new input
    (tmp_path / "ada.pts").write_text("version: 1\n")
    assert rc.store.make_key([photo], "synthetic", fit, 2.0, ["jawOpen"], 1)["photos"] != digest
    # what the folder's key says is to be done
    folder = tmp_path / "fit"
    folder.mkdir()
    assert rc.store.state(folder, key) == "fit"
    rc.store.write_key(folder, key)
    (folder / rc.store.FIT_NPZ).write_bytes(b"")
    assert rc.store.state(folder, key) == "asset"
    assert rc.store.state(folder, {**key, "framing": 1.5}) == "asset"
    assert rc.store.state(folder, {**key, "fit": {**fit, "optimizer": "de"}}) == "fit"
    (folder / rc.store.ASSET_FILE).write_bytes(b"")
    assert rc.store.state(folder, key) == "current"
    assert rc.store.read_key(folder) == key


def test_the_api_takes_keywords_only_and_names_a_typo(photos):
    with pytest.raises(TypeError, match="optimiser"):
        faceset.fit(photos[0].image, model="synthetic", optimiser="lm")
    with pytest.raises(TypeError, match="positional"):
        faceset.fit(photos[0].image, "synthetic")
    with pytest.raises(TypeError, match="sepc"):
        faceset.make("photo.jpg", "out", sepc={})
    with pytest.raises(TypeError, match="recognizers"):
        faceset.validate("real", "labels.csv", "out", recognizers=("eigenfaces",))
    # the API's defaults are the fit's: one default each, whichever way it is called
    defaults = FitOptions()
    for name, parameter in inspect.signature(faceset.fit).parameters.items():
        if hasattr(defaults, name):
            assert parameter.default == getattr(defaults, name), name
            assert parameter.kind is inspect.Parameter.KEYWORD_ONLY, name


def test_the_api_fit_is_what_faceset_fit_writes(tmp_path, synthetic, photos):
    photo = photos[2]
    result = faceset.fit(
        photo.image,
        model=synthetic,
        landmarks=photo.landmarks,
        optimizer="lm",
        shape_modes=10,
        texture="none",
    )
    assert pose_error(result.pose, photo.scene.pose) < 3.0
    assert result.texture is None
    result.save(tmp_path)
    assert {"fit.json", "fit.npz", "overlay.png", "mesh.obj"} <= {
        p.name for p in tmp_path.iterdir()
    }
    assert not (tmp_path / "texture.png").exists()


def test_the_validate_function_survives_its_subpackage():
    import faceset.validate.experiment  # noqa: F401  (binds the subpackage's name once)

    assert faceset.validate.__name__ == "validate" and callable(faceset.validate)
    assert "recognisers" in inspect.signature(faceset.validate).parameters


def test_python_dash_m_runs_the_command():
    out = subprocess.run(
        [sys.executable, "-m", "faceset", "--version"], capture_output=True, text=True, check=True
    )
    assert out.stdout.strip() == f"faceset {faceset.__version__}"


def test_the_api_fits_save_writes_the_files_faceset_fit_writes(tmp_path, photos, capsys):
    """``faceset.fit(photo).save(DIR)`` and ``faceset fit photo -o DIR`` on the same photo,
    landmarks and seed write the same files: byte for byte, or, where a file records the
    fit's timings, the same less those."""
    from faceset.cli import main
    from faceset.image.landmarks import read_landmarks, write_landmarks

    photo = photos[1]
    write_image(tmp_path / "face.png", photo.image)
    write_landmarks(tmp_path / "face.pts", photo.landmarks)
    settings = {"optimizer": "lm", "shape_modes": 10, "texture_size": 64, "seed": 4}
    argv = ["-q", "fit", str(tmp_path / "face.png"), "-o", str(tmp_path / "cli")]
    argv += ["--landmarks", str(tmp_path / "face.pts"), "--model", "synthetic"]
    argv += ["--optimizer", "lm", "--modes", "10", "--texture-size", "64", "--seed", "4"]
    assert main(argv) == 0, capsys.readouterr().err
    result = faceset.fit(
        tmp_path / "face.png",
        model="synthetic",
        landmarks=read_landmarks(tmp_path / "face.pts"),
        **settings,
    )
    result.save(tmp_path / "api")
    cli = {p.name: p.read_bytes() for p in (tmp_path / "cli").iterdir()}
    api = {p.name: p.read_bytes() for p in (tmp_path / "api").iterdir()}
    assert sorted(api) == sorted(cli) and {"texture.png", "face.glb", "fit.npz"} <= set(api)
    # fit.json and the learning curves' titles say how long each stage took; fit.npz's zip
    # entries carry the time they were written
    timed = {"fit.json", "fit.npz", "learning_curve.png"}
    assert {name for name in api if api[name] != cli[name]} <= timed
    untimed = [_without_seconds(json.loads(files["fit.json"])) for files in (cli, api)]
    assert untimed[0] == untimed[1] and "scene" in untimed[0]
    arrays = [np.load(tmp_path / folder / "fit.npz") for folder in ("cli", "api")]
    assert sorted(arrays[0].files) == sorted(arrays[1].files)
    for name in arrays[0].files:
        assert np.array_equal(arrays[0][name], arrays[1][name]), name


def _without_seconds(record):
    """A JSON record less every entry that is a duration (a key ending in "seconds")."""
    if isinstance(record, dict):
        return {k: _without_seconds(v) for k, v in record.items() if not k.endswith("seconds")}
    if isinstance(record, list):
        return [_without_seconds(v) for v in record]
    return record
