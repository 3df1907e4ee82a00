"""The downstream head-pose estimator of faceset validate (validate/pose_estimator.py), on
synthetic-model faces rendered at known yaws: trained on some identities it predicts the yaw
of others; trained on shuffled labels it cannot."""

from __future__ import annotations

import numpy as np
import pytest

from faceset.scene import DirectionalLight, Pose
from faceset.validate.pose_estimator import (
    Sample,
    bias_by_yaw,
    features,
    held_out_errors,
    held_out_mae,
    real_on_synthetic,
)

from .synthetic_faces import synthetic_photo

YAWS = (-40, -30, -20, -10, 0, 10, 20, 30, 40)


@pytest.fixture(scope="module")
def rendered(synthetic):
    """Six synthetic identities, each rendered at every yaw of ``YAWS`` under one lamp."""
    samples = []
    for person in range(6):
        for yaw in YAWS:
            rng = np.random.default_rng(person)  # the same face at every yaw
            photo = synthetic_photo(
                synthetic,
                rng,
                size=128,
                noise=0.0,
                pose=Pose(yaw=float(yaw), pitch=0.0),
                light=DirectionalLight(azimuth=20.0, elevation=10.0, intensity=(0.6,) * 3),
            )
            samples.append(Sample(f"p{person}", float(yaw), features(photo.image, photo.landmarks)))
    return samples


def test_trained_on_other_identities_it_finds_the_yaw_and_shuffled_labels_do_not(rendered):
    shuffled = np.random.default_rng(0).permutation([s.yaw for s in rendered])
    noise = [Sample(s.identity, float(y), s.x) for s, y in zip(rendered, shuffled, strict=True)]
    mae = held_out_mae({"R": rendered, "shuffled": noise}, rendered)
    chance = float(np.mean(np.abs(YAWS)))  # always answering 0: 22.2 degrees
    assert mae["R"] < 6.0, mae
    assert mae["shuffled"] > 0.6 * chance, mae


def test_the_crop_follows_the_landmarks(synthetic):
    """The features of a face depend on the face, not on where it sits in the image."""
    rng = np.random.default_rng(4)
    photo = synthetic_photo(synthetic, rng, size=160, noise=0.0, pose=Pose(yaw=15.0))
    moved = np.roll(photo.image, (6, -9), axis=(0, 1))
    here = features(photo.image, photo.landmarks)
    there = features(moved, photo.landmarks + [-9, 6])
    other = features(photo.image, photo.landmarks + [-9, 6])
    assert np.abs(here - there).mean() < 0.2 * np.abs(here - other).mean()


def test_a_set_labelled_past_its_faces_turn_reads_the_photos_as_less_turned(rendered):
    """Faces labelled with twice the yaw they were rendered at (a set whose turned faces turn
    less than their labels): its estimator reads the true-labelled faces as more turned, so
    bias_by_yaw is positive at positive yaws and negative at negative ones, while the
    true-labelled set's is small; and the signed errors give held_out_mae's figure."""
    doubled = [Sample(s.identity, 2 * s.yaw, s.x) for s in rendered]
    errors = held_out_errors({"R": rendered, "doubled": doubled}, rendered)
    bias = {name: bias_by_yaw(e) for name, e in errors.items()}
    assert list(bias["R"]) == [f"{y:g}" for y in YAWS]
    assert bias["doubled"]["30"] > 15 and bias["doubled"]["-30"] < -15, bias["doubled"]
    assert max(abs(bias["R"][k]) for k in ("-30", "30")) < 8, bias["R"]
    mae = held_out_mae({"R": rendered}, rendered)["R"]
    assert mae == pytest.approx(np.mean([abs(e) for _, e in errors["R"]]))


def test_read_the_other_way_a_set_labelled_past_its_turn_shows_the_opposite_sign(rendered):
    """real_on_synthetic: the estimator of the true-labelled faces reading a set labelled at
    twice its turn finds it less turned than labelled (negative at positive yaws), the
    opposite sign of that set's own estimator reading the true faces; reading a set like its
    own, it stays near zero. Jitter-like labels (off the true yaws) join the nearest."""
    doubled = [Sample(s.identity, 2 * s.yaw, s.x) for s in rendered]
    own_way = bias_by_yaw(held_out_errors({"doubled": doubled}, rendered)["doubled"])
    other_way = real_on_synthetic(rendered, doubled)
    # the doubled set's labels 20 and 40 are faces turned 10 and 20 degrees
    assert own_way["30"] > 15 and other_way["20"] < -5 and other_way["40"] < -15, other_way
    assert own_way["-30"] < -15 and other_way["-20"] > 5 and other_way["-40"] > 15, other_way
    jittered = [Sample(s.identity, s.yaw + 1.5, s.x) for s in rendered]
    near = real_on_synthetic(rendered, jittered)
    assert set(near) == {f"{y:g}" for y in YAWS}
    assert max(abs(near[k]) for k in ("-30", "30")) < 8, near
