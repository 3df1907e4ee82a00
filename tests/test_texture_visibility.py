"""Which texels the photo sees (texture/projection.py) does not depend on the photo's size."""

import numpy as np
import pytest

from faceset.render import make_renderer
from faceset.scene import Camera, Lighting, Pose, Scene
from faceset.texture.atlas import texel_map
from faceset.texture.projection import sample_photo


def seen_texels(model, texels, size, pose):
    camera = Camera(width=size, height=size, focal=size * 100 / 28, distance=100)
    scene = Scene(pose=pose, camera=camera, lighting=Lighting())
    raster = make_renderer(model.triangles).raster(model.mean, scene)
    photo = np.full((size, size, 3), 0.5, np.float32)
    sample = sample_photo(photo, texels, model.triangles, model.mean, scene, raster)
    return sample.weight > 0


@pytest.mark.parametrize("pose", [Pose(), Pose(yaw=45), Pose(yaw=-30, pitch=-20)])
def test_a_small_photo_sees_the_texels_a_large_one_sees(synthetic, pose):
    # a 64 px photo reads its z-buffer up to 0.7 px from a texel's own position: on surfaces
    # seen at a grazing angle a fixed depth tolerance failed every other texel there (11-16 %
    # of the seen texels lost); the occluded ones (the far cheek, behind the nose) stay unseen
    texels = texel_map(synthetic.surfaces(), 256)
    reference = seen_texels(synthetic, texels, 768, pose)
    small = seen_texels(synthetic, texels, 64, pose)
    assert reference.sum() > 0.3 * texels.covered.sum()
    assert (reference & ~small).sum() / reference.sum() < 0.01
    assert (small & ~reference).sum() / reference.sum() < 0.01
