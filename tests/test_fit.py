"""The fit on synthetic ground truth (model faces rendered at known poses and lights)."""

import json

import numpy as np
import pytest

from faceset import reconstruct as rc
from faceset.fitting.pipeline import FitOptions, FitResult, Fitter
from faceset.image.observation import Observation
from faceset.render.shading import light_vector

from .synthetic_faces import synthetic_photo


def similarity_aligned_distance(a: np.ndarray, b: np.ndarray) -> float:
    """Mean vertex distance between a and b after the best similarity transform of a onto b."""
    ca, cb = a - a.mean(0), b - b.mean(0)
    u, s, vt = np.linalg.svd(ca.T @ cb)
    d = np.sign(np.linalg.det(u @ vt))
    D = np.diag([1, 1, d])
    R = u @ D @ vt
    scale = np.trace(np.diag(s) @ D) / np.sum(ca**2)
    return float(np.linalg.norm(scale * ca @ R - cb, axis=1).mean())


@pytest.fixture(scope="module")
def lm_fitter(synthetic):
    return Fitter(synthetic, FitOptions(optimizer="lm", shape_modes=30))


def test_pose_is_recovered_from_landmarks(synthetic, lm_fitter):
    rng = np.random.default_rng(11)
    errors = []
    for _ in range(16):
        photo = synthetic_photo(synthetic, rng)
        result = lm_fitter.fit(Observation.given(photo.image, photo.landmarks))
        truth, got = photo.scene.pose, result.pose
        errors += [
            abs(got.yaw - truth.yaw),
            abs(got.pitch - truth.pitch),
            abs(got.roll - truth.roll),
        ]
        assert np.sign(got.yaw) == np.sign(truth.yaw) or abs(truth.yaw) < 3
    assert np.median(errors) < 2.0, f"median pose error {np.median(errors):.2f} degrees"
    assert np.max(errors) < 10.0


def test_full_fit_recovers_light_and_shape(synthetic):
    # the faces are drawn from the first 10 modes; the fit uses those (the known-answer set-up)
    fitter = Fitter(synthetic, FitOptions(optimizer="de+lm", shape_modes=10, generations=25))
    rng = np.random.default_rng(3)
    light_errors, shape_ratio = [], []
    for _ in range(3):
        photo = synthetic_photo(synthetic, rng)
        result = fitter.fit(Observation.given(photo.image, photo.landmarks))
        truth = photo.scene.lighting.lights[0]
        got = result.scene.lighting.lights[0]
        cosine = light_vector(truth.azimuth, truth.elevation) @ light_vector(
            got.azimuth, got.elevation
        )
        light_errors.append(np.degrees(np.arccos(np.clip(cosine, -1, 1))))
        face = synthetic.regions["face"]
        # the fitted geometry includes the pose's per-axis scale, relative to its mean
        anisotropy = np.asarray(result.pose.scale) / np.cbrt(np.prod(result.pose.scale))
        fitted_shape = result.vertices[face] * anisotropy
        fitted = similarity_aligned_distance(fitted_shape, photo.vertices[face])
        mean = similarity_aligned_distance(synthetic.mean[face], photo.vertices[face])
        shape_ratio.append(fitted / mean)
        assert [s.name for s in result.stages] == [
            "start",
            "rigid",
            "colour",
            "light",
            "shape",
            "albedo",
        ]
        assert all(np.all(np.diff(s.curve) <= 1e-12) for s in result.stages if s.name != "rigid")
    assert max(light_errors) < 10.0, light_errors
    assert np.mean(shape_ratio) < 0.5, shape_ratio


def test_outputs_and_reload(tmp_path, synthetic, lm_fitter):
    photo = synthetic_photo(synthetic, np.random.default_rng(4))
    observation = Observation.given(photo.image, photo.landmarks)
    fitted = rc.fit(observation, synthetic, prepared=lm_fitter)
    result = fitted.fit
    fitted.save(tmp_path)
    for name in (
        "fit.json",
        "fit.npz",
        "overlay.png",
        "learning_curve.png",
        "stages.png",
        "mesh.obj",
        "landmarks.json",
    ):
        assert (tmp_path / name).is_file(), name
    data = json.loads((tmp_path / "fit.json").read_text())
    assert data["yaw"] == pytest.approx(result.pose.yaw)
    assert len(data["landmarks"]) == 68 and "landmark_nme" in data
    assert {s["name"] for s in data["stages"]} >= {"rigid", "colour", "light"}
    loaded = FitResult.load(tmp_path)
    assert loaded.pose == result.pose
    assert np.allclose(loaded.vertices, result.vertices)
    assert loaded.scene.lighting == result.scene.lighting


def test_poor_landmarks_give_a_warning(synthetic, lm_fitter):
    photo = synthetic_photo(synthetic, np.random.default_rng(5))
    scrambled = photo.landmarks[np.random.default_rng(0).permutation(68)]
    result = lm_fitter.fit(Observation.given(photo.image, scrambled))
    assert any("poorly" in m for m in result.messages)


def test_known_light_keeps_its_parts_and_fits_the_rest():
    from faceset.fitting.appearance import KnownLight, light_bounds

    v = np.array([0.2, 0.2, 0.3, 0.6, 0.6, 0.9, 20.0, -10.0, 0.1, 8.0])  # share 0.25 per channel
    cases = [
        (KnownLight(), 10),
        (KnownLight((20.0, -10.0)), 8),
        (KnownLight(None, 0.25), 7),
        (KnownLight((20.0, -10.0), 0.25), 5),
    ]
    for known, size in cases:
        free = known.free(v)
        assert free.shape == (size,)
        assert np.allclose(known.full(free), v)
        assert np.allclose(known.full(np.stack([free, free])), [v, v])  # populations
        lower, upper = known.bounds()
        assert lower.shape == upper.shape == (size,) and np.all(lower < upper)
    assert np.allclose(KnownLight().bounds(), light_bounds())
    both = KnownLight((20.0, -10.0), 0.25)
    assert np.allclose(both.free(v)[:3], [0.8, 0.8, 1.2])  # the summed intensities T


def test_a_known_light_is_kept_and_the_fit_prefers_the_true_one(synthetic):
    rng = np.random.default_rng(8)
    for _ in range(2):
        photo = synthetic_photo(synthetic, rng)
        truth = photo.scene.lighting
        lamp = truth.lights[0]
        share = truth.ambient[0] / (truth.ambient[0] + lamp.intensity[0])  # 0.4
        costs = {}
        for name, direction in (
            ("true", (lamp.azimuth, lamp.elevation)),
            ("mirrored", (-lamp.azimuth, -lamp.elevation)),
        ):
            options = FitOptions(
                optimizer="lm", shape_modes=10, light_direction=direction, ambient_share=share
            )
            result = Fitter(synthetic, options).fit(Observation.given(photo.image, photo.landmarks))
            got = result.scene.lighting
            assert (got.lights[0].azimuth, got.lights[0].elevation) == pytest.approx(direction)
            total = np.add(got.ambient, got.lights[0].intensity)
            assert np.allclose(got.ambient, share * total)
            assert [s.name for s in result.stages][-2:] == ["light", "known light"]
            costs[name] = result.stages[-1].cost
            if name == "true":
                assert np.allclose(total, 1.0, atol=0.2), total  # the photo's T is 1
        assert costs["true"] < costs["mirrored"], costs


def test_fit_options_refuse_a_bad_known_light():
    from faceset.errors import ParameterError

    assert FitOptions(light_direction=[10, "20"]).light_direction == (10.0, 20.0)
    bad_options = [{"light_direction": d} for d in ((0, 95), (200, 0), "up", (1, 2, 3))]
    bad_options += [{"ambient_share": s} for s in (1.0, -0.1, "x")]
    for bad in bad_options:
        with pytest.raises(ParameterError):
            FitOptions(**bad)


def test_picture_labels_read_on_light_and_dark_photos():
    from faceset.fitting.report import GREEN, RED, draw_legend, outlined_text

    for background in (0, 255):
        image = np.full((40, 120, 3), background, np.uint8)
        outlined_text(image, "light", (4, 26), 0.55)
        values = image.reshape(-1, 3).sum(axis=1)
        assert (values < 150).sum() > 100 and (values > 650).sum() > 100  # outline, letters
    legend = np.full((300, 400, 3), 255, np.uint8)
    draw_legend(legend, 2)
    lower = legend[200:]
    assert (lower == GREEN).all(axis=2).any() and (lower == RED).all(axis=2).any()


def _blas_threads() -> int:
    from threadpoolctl import threadpool_info

    return max(pool["num_threads"] for pool in threadpool_info() if pool["user_api"] == "blas")


def test_the_fit_runs_on_one_blas_thread_and_restores_the_processs(synthetic):
    """Whatever the process's BLAS threads, a fit multiplies on one (its arithmetic then does
    not depend on the machine's cores); the process's own count is back afterwards."""
    from threadpoolctl import threadpool_limits

    photo = synthetic_photo(synthetic, np.random.default_rng(1), size=128)
    observation = Observation.given(photo.image, photo.landmarks)
    engine = rc.fitter(synthetic, FitOptions(optimizer="lm", shape_modes=10))
    during = []
    fit = engine.fit

    def recorded(*args, **kwargs):
        during.append(_blas_threads())
        return fit(*args, **kwargs)

    engine.fit = recorded
    with threadpool_limits(2, user_api="blas"):
        assert _blas_threads() == 2
        rc.fit(observation, synthetic, prepared=engine)
        assert during == [1]
        assert _blas_threads() == 2
