"""The ears' colour (texture/ears.py, step 4) on synthetic photos whose truth is known: an
ear the photo does not show squarely takes the cheeks' colour, one it shows squarely keeps
the photo's."""

import numpy as np
import pytest

import faceset.texture.extract as extract
from faceset.scene import Pose
from faceset.texture.ears import ear_weight
from faceset.texture.hair import lab
from faceset.texture.opacity import face_texels

from .test_realism import _eared, _extract, _photo, _skin_texture

PINK = np.float32([0.95, 0.6, 0.65])  # lighter and pinker than the skin (test_realism.SKIN)


def _ear_texels(model, texels):
    """(H, W) bool: the whole ear's core (weight 1) and the face's cheek side (the face proper
    within the ear's height) of the atlas."""
    points = texels.surface_points(model.mean, model.triangles)
    return texels.covered & (ear_weight(model, points) >= 1.0), points


def _photo_with_pink_ears(model, pose, background=(0.3, 0.35, 0.4)):
    """A photo of the eared head whose whole ear (weight above 0.5) is painted pink."""
    photo, _, scene, landmarks = _photo(model, _skin_texture(3), pose, background=background)
    texels = extract.texel_map(model, 256)
    points = texels.surface_points(model.mean, model.triangles)
    paint = _skin_texture(3)
    pink = texels.covered & (ear_weight(model, points) > 0.5)
    paint[pink] = PINK
    photo, _, scene, landmarks = _photo(model, paint, pose, background=background)
    return photo, scene, landmarks


def _delta_e(albedo, where, colour) -> float:
    """Delta E (Lab) of the median albedo over ``where`` against an RGB ``colour``."""
    return float(np.linalg.norm(np.median(lab(albedo[where]), axis=0) - lab(colour[None])[0]))


def _cheek_skin(maps) -> np.ndarray:
    """The median albedo of the well seen face (RGB)."""
    return np.median(maps.albedo[maps.texels.covered & (maps.visibility > 0.9)], axis=0)


@pytest.fixture
def eared(synthetic):
    return _eared(synthetic)


def test_the_whole_ear_region_is_the_ear_not_the_face(eared):
    """The weight of step 3 covers the sides of the head beside the ear and next to nothing
    of the face proper (the landmarks' hull seen from the front: its edge by the jaw's ends
    at most half)."""
    texels = extract.texel_map(eared, 256)
    ears, points = _ear_texels(eared, texels)
    weight = ear_weight(eared, points)
    face = face_texels(texels, eared, points)
    assert ears.sum() > 200
    assert (weight[face] > 0.5).mean() < 0.03
    assert np.all((weight >= 0) & (weight <= 1))


def test_an_ear_seen_edge_on_takes_the_cheeks_colour(eared, monkeypatch):
    """A frontal photo sees the ears edge-on; painted pink there, the photo's ear de-lights
    pink. With the rule the whole ear's texels lie within 3 Delta E of the cheeks' skin;
    without it (ear_colour left out) they are the photo's pink, more than 10 away."""
    photo, scene, landmarks = _photo_with_pink_ears(eared, Pose(yaw=0))
    maps = _extract(eared, photo, scene, landmarks, glasses=False)
    ears, _ = _ear_texels(eared, maps.texels)
    seen = ears & (maps.visibility > 0)
    assert seen.sum() > 50  # the photo did sample the ear (edge-on)
    skin = _cheek_skin(maps)
    assert _delta_e(maps.albedo, ears, skin) < 3.0
    monkeypatch.setattr(extract, "ear_colour", lambda albedo, *args: albedo)
    without = _extract(eared, photo, scene, landmarks, glasses=False)
    assert _delta_e(without.albedo, seen, skin) > 10.0


def test_an_ear_hidden_by_the_background_takes_the_cheeks_colour(eared):
    """A head whose ears the photo shows as a white wall (the model's ears wider than the
    person's): the ear's texels are the cheeks' skin (within 3 Delta E), not the wall."""
    photo, _, scene, landmarks = _photo(eared, _skin_texture(4), Pose(yaw=-30))
    texels = extract.texel_map(eared, 256)
    from faceset.render import make_renderer

    raster = make_renderer(eared.triangles).render(eared.mean, scene).raster
    shown = np.einsum(
        "hwk,hwkc->hwc", raster.barycentric, eared.mean[eared.triangles[raster.triangle]]
    )
    wall = raster.mask & (ear_weight(eared, shown) > 0.5)
    assert wall.sum() > 50
    photo = photo.copy()
    photo[wall] = 0.97
    maps = _extract(eared, photo, scene, landmarks, glasses=False)
    ears, _ = _ear_texels(eared, texels)
    assert _delta_e(maps.albedo, ears, _cheek_skin(maps)) < 3.0


def test_an_ear_seen_squarely_keeps_the_photos_colour(eared, monkeypatch):
    """A head turned nearly to profile, so that the photo faces its near ear: where the photo
    is trusted fully on the ear (t = 1: seen squarely) the texels keep the photo's pink ear,
    far from the cheeks' colour, and so does the far ear through their mirror. Only the
    texels off the front of the ear count (there the hair test of step 2 would take the pink
    for hair: ears.on_ears)."""
    from faceset.texture.ears import ear_texels

    trusts = []

    def recorded(*args):
        trusts.append(ear_trust(*args))
        return trusts[-1]

    ear_trust = extract.ear_trust
    monkeypatch.setattr(extract, "ear_trust", recorded)
    photo, scene, landmarks = _photo_with_pink_ears(eared, Pose(yaw=-85))
    maps = _extract(eared, photo, scene, landmarks, glasses=False)
    ears, points = _ear_texels(eared, maps.texels)
    ears &= ~ear_texels(maps.texels, eared, points)
    trusted = ears & (trusts[0] >= 0.99)
    assert trusted.sum() > 100
    assert _delta_e(maps.albedo, trusted, PINK) < 3.0
    assert _delta_e(maps.albedo, trusted, _cheek_skin(maps)) > 10.0
