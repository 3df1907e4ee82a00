"""Several fits of one photo share the work on the photo alone (reconstruct/shared.py): made
once, and exactly what each fit made afresh."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from faceset import reconstruct as rc
from faceset.fitting.pipeline import FitOptions
from faceset.scene import Pose

from .synthetic_faces import synthetic_photo

OPTIONS = FitOptions(optimizer="lm", shape_modes=10)


@pytest.fixture(scope="module")
def observation(synthetic):
    photo = synthetic_photo(synthetic, np.random.default_rng(5), size=160, pose=Pose(yaw=6.0))
    return rc.observe(photo.image, landmarks=photo.landmarks)


def _counted(monkeypatch, module, name):
    """Replace ``module.name`` by a wrapper that counts its calls."""
    calls = []
    original = getattr(module, name)

    def counted(*args, **kwargs):
        calls.append(1)
        return original(*args, **kwargs)

    monkeypatch.setattr(module, name, counted)
    return calls


def test_the_shared_work_is_the_work_of_a_fresh_fit_exactly(synthetic, observation, tmp_path):
    """Two fits of one photo (two starting scales), textured and saved with one shared work and
    each alone: the maps, the glasses, the segmentation and every figure of fit.json's
    fidelity are the same, bit for bit, and the second fit with shared work differs from the
    first (so the comparison is not of one fit with itself)."""
    shared = rc.SharedWork(observation)
    first = rc.fit(observation, synthetic, OPTIONS)
    start = first.scene.replace(pose=replace(first.pose, yaw=first.pose.yaw + 8.0))
    second = rc.fit(observation, synthetic, OPTIONS, initial=start)
    assert not np.array_equal(first.fit.vertices, second.fit.vertices)
    for k, result in enumerate((first, second)):
        alone = rc.texture(result, size=128)
        together = rc.texture(replace(result, shared=shared), size=128)
        for name in ("texture", "albedo", "visibility", "opacity", "lit_opacity"):
            assert np.array_equal(getattr(alone.texture, name), getattr(together.texture, name))
        assert alone.texture.segmentation == together.texture.segmentation
        assert np.array_equal(alone.texture.glasses.mask, together.texture.glasses.mask)
        assert alone.texture.glasses.score == together.texture.glasses.score
        alone.save(tmp_path / f"alone{k}")
        together.save(tmp_path / f"together{k}")
        fidelity = [
            json.loads((tmp_path / f"{kind}{k}" / "fit.json").read_text())["fidelity"]
            for kind in ("alone", "together")
        ]
        assert fidelity[0] == fidelity[1]
        assert np.isfinite(fidelity[0]["identity_distance"])
    assert shared._readings and shared._descriptor is not None


def test_the_shared_work_of_another_observation_is_refused(synthetic, observation):
    other = rc.observe(observation.photo, landmarks=observation.landmarks + 1.0)
    with pytest.raises(ValueError, match="another observation"):
        rc.fit(other, synthetic, OPTIONS, shared=rc.SharedWork(observation))


def test_three_fits_in_make_segment_the_photo_once(synthetic, tmp_path, monkeypatch):
    """``faceset make`` with spec fits 3: the person segmentation, the glasses search and the
    photo's own face descriptor run once for the photo, the re-render's descriptor once a fit;
    one fit (fits 1) runs each once. ``workers`` 1: the fits one after the other in this
    process (with more, fit_processes.py spreads them, each process sharing its own)."""
    import faceset.texture.extract as extract
    import faceset.texture.fidelity as fidelity
    from faceset.dataset.make import make_dataset
    from faceset.dataset.spec import DatasetSpec
    from faceset.image.io import write_image
    from faceset.image.landmarks import write_landmarks

    photo = synthetic_photo(synthetic, np.random.default_rng(5), size=160, pose=Pose(yaw=6.0))
    write_image(tmp_path / "ada.png", photo.image)
    write_landmarks(tmp_path / "ada.pts", photo.landmarks)
    person = _counted(monkeypatch, extract, "person_probability")
    glasses = _counted(monkeypatch, extract, "find_glasses")
    descriptors = _counted(monkeypatch, fidelity, "face_descriptor")
    for fits in (3, 1):
        spec = DatasetSpec.parse(
            {
                "size": 32,
                "poses": {"yaw": [-20, 0, 20], "pitch": 0},
                "lights": {"azimuth": [0], "elevation": 0},
                "fit": {"optimizer": "lm", "shape_modes": 10, "texture_size": 128},
                "model": "synthetic",
                "fits": fits,
            }
        )
        report = make_dataset(
            tmp_path / "ada.png", tmp_path / f"out{fits}", spec, synthetic, workers=1
        )
        assert report.images == 3
        assert (len(person), len(glasses), len(descriptors)) == (1, 1, 1 + fits)
        person.clear(), glasses.clear(), descriptors.clear()
