"""The photo copy a texture is sampled from (reconstruct/texture_photo.py): its density, its
camera, and a texture from it against the texture from the full photo."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from faceset.geometry.projection import view
from faceset.reconstruct import texture_photo
from faceset.render import make_renderer
from faceset.scene import Camera, DirectionalLight, Lighting, Pose, Scene
from faceset.texture.atlas import texel_map
from faceset.texture.extract import extract_texture, prepared_atlas

TILE = 128


def _texture(size: int) -> np.ndarray:
    """A smooth colour pattern (bands and a blob) with detail a few texels wide."""
    v, u = np.mgrid[0:size, 0:size] / (size - 1)
    r = 0.55 + 0.25 * np.sin(40 * u) * np.cos(23 * v)
    g = 0.45 + 0.2 * np.cos(31 * u + 17 * v)
    b = 0.35 + 0.15 * np.sin(19 * v) + 0.1 * np.exp(-((u - 0.4) ** 2 + (v - 0.6) ** 2) / 0.01)
    return np.stack([r, g, b], -1).astype(np.float32)


def _scene(side: int) -> Scene:
    light = DirectionalLight(azimuth=20, elevation=15, intensity=(0.5, 0.5, 0.5))
    return Scene(
        pose=Pose(yaw=12, pitch=-4),
        camera=Camera(width=side, height=side - 40, focal=side * 100 / 26, distance=100),
        lighting=Lighting(ambient=(0.5,) * 3, lights=(light,), specular=0.0),
    )


@pytest.fixture(scope="module")
def photo(synthetic):
    """A textured render of the synthetic head, far denser than a TILE px atlas."""
    scene = _scene(900)
    texels = texel_map(synthetic.surfaces(), 256)
    image = (
        make_renderer(synthetic.triangles, texels.corner_uv)
        .render(
            synthetic.mean, scene, texture=_texture(256), supersample=2, background=(0.2, 0.2, 0.2)
        )
        .image
    )
    return (np.clip(image, 0, 1) * 255 + 0.5).astype(np.uint8), scene


def _density(model, scene) -> float:
    texels = prepared_atlas(model, TILE).texels
    return texture_photo.pixels_per_texel(model, model.mean, scene, texels.corner_uv, texels.shape)


def test_the_density_scales_with_the_camera(synthetic):
    near, far = _scene(900), _scene(450)
    scaled = far.replace(camera=far.camera.replace(focal=near.camera.focal / 2))
    assert _density(synthetic, near) > 3.0
    assert _density(synthetic, scaled) == pytest.approx(_density(synthetic, near) / 2, rel=1e-6)
    # a photo no denser than PIXELS_PER_TEXEL is used as it is
    assert texture_photo.texture_factor(texture_photo.PIXELS_PER_TEXEL * 1.99) == 1
    assert texture_photo.texture_factor(texture_photo.PIXELS_PER_TEXEL * 2.0) == 2
    assert texture_photo.texture_factor(0.0) == texture_photo.texture_factor(np.nan) == 1


def test_the_copy_is_the_block_mean_seen_by_the_copys_camera(synthetic, photo):
    image, scene = photo
    landmarks = view(synthetic.mean[synthetic.landmarks], scene.pose, scene.camera).xy
    copy, small, marks = texture_photo.shrunk(image, scene, landmarks, 3)
    h, w = image.shape[:2]
    assert copy.shape[:2] == (h // 3, w // 3) == (small.camera.height, small.camera.width)
    blocks = image[: h // 3 * 3, : w // 3 * 3].reshape(h // 3, 3, w // 3, 3, 3).mean(axis=(1, 3))
    assert np.abs(copy - blocks).max() <= 0.5 + 1e-9  # rounded to uint8
    # the copy's camera sees each vertex where the photo's pixel block holds it
    again = view(synthetic.mean, small.pose, small.camera).xy
    full = view(synthetic.mean, scene.pose, scene.camera).xy
    assert np.allclose(again, (full + 0.5) / 3 - 0.5, atol=1e-3)
    assert np.allclose(marks, (landmarks + 0.5) / 3 - 0.5)
    assert texture_photo.shrunk(image, scene, landmarks, 1) == (image, scene, landmarks)


def test_the_texture_of_the_copy_is_that_of_the_full_photo(synthetic, photo):
    """The albedo from the shrunk copy is within 37 dB of the full photo's, and on the texels
    that face the camera within 1.5 dB of the full photo's PSNR against the known texture."""
    image, scene = photo
    factor = texture_photo.texture_factor(_density(synthetic, scene))
    assert factor >= 2
    landmarks = view(synthetic.mean[synthetic.landmarks], scene.pose, scene.camera).xy
    full = extract_texture(image, synthetic, synthetic.mean, scene, size=TILE)
    truth = cv2.resize(_texture(256), full.visibility.shape[::-1], interpolation=cv2.INTER_AREA)

    def psnr(a, b, mask):
        return 10 * np.log10(1 / np.mean((a[mask] - b[mask]) ** 2))

    def from_copy(k):
        copy, small, _ = texture_photo.shrunk(image, scene, landmarks, k)
        maps = extract_texture(copy, synthetic, synthetic.mean, small, size=TILE)
        seen = (full.visibility > 0.5) & (maps.visibility > 0.5)
        assert seen.sum() > 0.9 * (full.visibility > 0.5).sum()
        facing = (full.visibility > 0.99) & (maps.visibility > 0.99)
        return psnr(full.albedo, maps.albedo, seen), psnr(truth, maps.albedo, facing), facing

    against_full, against_truth, facing = from_copy(factor)
    assert against_full >= 37.0
    assert against_truth >= psnr(truth, full.albedo, facing) - 1.5
    # a copy shrunk past the density blurs the detail: the test can fail
    blurred, blurred_truth, facing = from_copy(3 * factor)
    assert blurred < 35.0 and blurred_truth < psnr(truth, full.albedo, facing) - 3.0


def test_glasses_found_on_the_copy_are_mapped_to_the_photo():
    from faceset.texture.glasses import Glasses

    mask = np.zeros((10, 15), bool)
    mask[4, 6] = True
    lens = np.array([[6.0, 4.0], [0.0, 0.0]])
    found = Glasses(1.2, 1.1, True, mask, (lens, lens), (np.ones(2), np.ones(2)), lens)
    mapped = texture_photo.glasses_in_photo(found, 3, (31, 47))
    assert mapped.mask.shape == (31, 47) and mapped.mask.sum() == 9
    assert mapped.mask[12:15, 18:21].all()
    # the copy's pixel (6, 4) is the photo's block centred on (19, 13)
    assert np.allclose(mapped.lenses[0], [[19.0, 13.0], [1.0, 1.0]])
    assert np.allclose(mapped.bridge, mapped.lenses[1])
    assert texture_photo.glasses_in_photo(found, 1, (10, 15)) is found
    assert texture_photo.glasses_in_photo(None, 3, (31, 47)) is None
