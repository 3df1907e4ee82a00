"""The ears' protrusion (texture/ear_shape.py): the tuck moves the ears only, continuously at
their root, and the scale measured from a photo's head region is the one that made it."""

import numpy as np
import pytest

from faceset.render import make_renderer
from faceset.scene import Camera, Lighting, Pose, Scene
from faceset.texture.ear_shape import MIN_SCALE, EarTuck, measure_tuck, tucked

from .test_realism import _eared


@pytest.fixture
def eared(synthetic):
    return _eared(synthetic)


def _scene(pose: Pose, size: int = 256) -> Scene:
    camera = Camera(width=size, height=size, focal=size * 100 / 30, distance=100)
    return Scene(pose=pose, camera=camera, lighting=Lighting())


def _edge_gradient(model, moved) -> float:
    """The largest change of the displacement along a mesh edge over the edge's length."""
    shift = np.linalg.norm(moved - model.mean, axis=1)
    t = model.triangles
    edges = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    jump = np.abs(shift[edges[:, 0]] - shift[edges[:, 1]])
    length = np.linalg.norm(model.mean[edges[:, 0]] - model.mean[edges[:, 1]], axis=1)
    return float((jump / np.maximum(length, 1e-9)).max())


def test_the_tuck_moves_the_ears_only_and_continuously(eared):
    """Scaled by the least scale: the ears come in; every vertex off the ears, the 68
    landmark vertices among them, stays exactly where it was, and nothing moves but x,
    inward; along the mesh's edges the displacement changes by well under the edge's length
    (a continuous root: no tear, no fold)."""
    moved = tucked(eared, eared.mean, EarTuck(MIN_SCALE))
    shift = np.linalg.norm(moved - eared.mean, axis=1)
    assert shift.max() > 0.1  # the ears did come in (cm)
    assert np.all(np.abs(moved[:, 0]) <= np.abs(eared.mean[:, 0]) + 1e-6)  # inward only
    assert np.array_equal(moved[:, 1:], eared.mean[:, 1:])
    assert np.array_equal(moved[eared.landmarks], eared.mean[eared.landmarks])
    assert (shift == 0).mean() > 0.9  # the head's other vertices, exactly
    assert _edge_gradient(eared, moved) < 0.5
    assert tucked(eared, eared.mean, EarTuck(1.0)) is eared.mean
    assert tucked(eared, eared.mean, None) is eared.mean


def test_the_tuck_of_the_ict_ears_is_continuous_at_their_root(ict):
    """On the ICT model's ears (weight 1 over the whole ear, fading over its root): the
    landmark vertices stay, the ears come in by up to half their protrusion and more, and
    the displacement's change along an edge stays under 0.75 of the edge's length."""
    moved = tucked(ict, ict.mean, EarTuck(MIN_SCALE))
    shift = np.linalg.norm(moved - ict.mean, axis=1)
    assert shift.max() > 0.8  # cm: the helix of an ear standing out about 1.7 cm
    assert np.array_equal(moved[ict.landmarks], ict.mean[ict.landmarks])
    assert (shift == 0).mean() > 0.9
    assert _edge_gradient(ict, moved) < 0.75


@pytest.mark.parametrize("truth", [0.5, 0.75])
def test_the_scale_is_the_one_the_photos_outline_shows(eared, truth):
    """A frontal photo whose head region is the outline of the head with its ears tucked by a
    known scale, against the untucked fit's outline: the measured scale is that one (within
    0.1); a region wider than the model (hair over the ears) leaves the ears (scale 1), and
    so does a photo turned beyond MAX_YAW."""
    scene = _scene(Pose(yaw=5))
    renderer = make_renderer(eared.triangles)
    mask = renderer.raster(eared.mean, scene).mask
    region = renderer.raster(tucked(eared, eared.mean, EarTuck(truth)), scene).mask
    assert (mask & ~region).sum() > 20  # the tuck shows in the outline
    assert abs(measure_tuck(eared, eared.mean, scene, region, mask).scale - truth) < 0.1
    import cv2

    hair = cv2.dilate(mask.astype(np.uint8), np.ones((9, 9), np.uint8)).astype(bool)
    assert measure_tuck(eared, eared.mean, scene, hair, mask).scale == 1.0
    turned = _scene(Pose(yaw=40))
    mask = renderer.raster(eared.mean, turned).mask
    region = renderer.raster(tucked(eared, eared.mean, EarTuck(truth)), turned).mask
    assert measure_tuck(eared, eared.mean, turned, region, mask).scale == 1.0


def test_the_texture_samples_a_person_with_closer_ears_on_tucked_ears(eared):
    """A frontal photo of a person whose ears lie closer to the skull than the model's (the
    eared head with its ears tucked by 0.5), textured with the untucked model: the texture
    measures about that tuck from the photo's head region and samples on it; the same photo
    of the model's own ears gives none."""
    from dataclasses import replace

    from .test_realism import _extract, _photo, _skin_texture

    person = replace(eared, mean=tucked(eared, eared.mean, EarTuck(0.5)))
    photo, _, scene, landmarks = _photo(person, _skin_texture(5), Pose(yaw=3))
    maps = _extract(eared, photo, scene, landmarks, glasses=False)
    assert abs(maps.ear_tuck.scale - 0.5) < 0.15
    photo, _, scene, landmarks = _photo(eared, _skin_texture(5), Pose(yaw=3))
    assert _extract(eared, photo, scene, landmarks, glasses=False).ear_tuck.scale > 0.9


def test_the_face_asset_is_the_tucked_head_with_its_landmarks_unmoved(eared):
    """Fitted, textured and baked from a photo of a person with closer ears: the face asset's
    neutral face is the fit's shape with the texture's tuck, its 68 landmark vertices (the
    views' labels) exactly the fit's, and the ears the tucked ones."""
    from dataclasses import replace

    from faceset import reconstruct as rc
    from faceset.fitting.pipeline import FitOptions
    from faceset.image.observation import Observation
    from faceset.model.morphable import evaluate_shape

    from .test_realism import _photo, _skin_texture

    person = replace(eared, mean=tucked(eared, eared.mean, EarTuck(0.5)))
    photo, _, _, landmarks = _photo(person, _skin_texture(6), Pose(yaw=3))
    fitted = rc.fit(Observation.given(photo, landmarks), eared, FitOptions(optimizer="lm"))
    made = rc.bake(
        rc.texture(fitted, size=128), identity="ada", source="a.png", blendshapes=[], framing=2.0
    )
    tuck = made.texture.ear_tuck
    assert tuck.scale < 0.85
    shape = evaluate_shape(eared, fitted.fit.scene.coefficients.shape)
    assert np.array_equal(made.asset.neutral, tucked(eared, shape, tuck))
    assert not np.array_equal(made.asset.neutral, shape)
    assert np.array_equal(made.asset.neutral[eared.landmarks], shape[eared.landmarks])
