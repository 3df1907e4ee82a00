"""The mouth's interior: lit through its opening (render/cavity.py) and coloured where the
photo does not show it (texture/mouth.py)."""

import numpy as np
import pytest

from faceset.render import backends, light_vector, make_renderer
from faceset.render.cavity import CAVITY_LIGHT, cavity_depth, cavity_shading
from faceset.scene import Camera, DirectionalLight, Lighting, Scene

from .meshes import grid_plane

EVERY_BACKEND = pytest.mark.parametrize("backend", backends())
SIDE_LAMP = Lighting(
    ambient=(0.1, 0.1, 0.1),
    lights=(DirectionalLight(azimuth=60.0, elevation=0.0, intensity=(0.9, 0.9, 0.9)),),
    specular=0.0,
    shadows=True,
)


@EVERY_BACKEND
def test_a_cavity_is_lit_through_its_opening_not_by_its_normal(backend):
    """A plane turned away from a lamp at 60 degrees gets the ambient light alone; as a
    cavity (depth 1) it gets CAVITY_LIGHT of the light through an opening facing the camera,
    (0.1 + 0.9 cos 60) / 2, whatever its normal; at depth 0 it is drawn as before, and half
    way it is the blend of the two."""
    size = 32
    camera = Camera(width=size, height=size, focal=100.0, distance=100.0, projection="orthographic")
    vertices, triangles, uv = grid_plane(size - 1.0, 5)
    # turned 70 degrees about y, away from the lamp on the image's left: N . L < 0
    a = np.radians(70.0)
    turn = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    vertices = (vertices @ turn.T).astype(np.float32)
    normal = turn @ np.array([0.0, 0.0, 1.0])
    assert normal @ light_vector(60.0, 0.0) < 0
    scene = Scene(camera=camera, lighting=SIDE_LAMP)
    albedo = np.full((len(vertices), 3), 0.8, np.float32)
    opening = 0.1 + 0.9 * np.cos(np.radians(60.0))
    for depth, expected in ((0.0, 0.1), (1.0, CAVITY_LIGHT * opening)):
        cavity = np.full((len(triangles), 3), depth, np.float32)
        renderer = make_renderer(triangles, cavity=cavity, backend=backend)
        out = renderer.render(vertices, scene, colours=albedo)
        inside = out.raster.mask
        assert inside.sum() > 50
        assert np.abs(out.image[inside] - 0.8 * expected).max() < 1e-4
        images, _ = renderer.render_batch(vertices, [scene], colours=albedo)
        assert np.abs(images[0] - out.image).max() < 1e-6
    half = make_renderer(triangles, cavity=np.full((len(triangles), 3), 0.5, np.float32))
    out = half.render(vertices, scene, colours=albedo)
    blend = 0.8 * (0.5 * 0.1 + 0.5 * CAVITY_LIGHT * opening)
    assert np.abs(out.image[out.raster.mask] - blend).max() < 1e-4
    # the texture's de-lighting divides by the same factor
    d, s = cavity_shading(normal[None], np.array([0.5]), SIDE_LAMP.replace(shadows=False))
    assert d[0] == pytest.approx(np.full(3, 0.5 * 0.1 + 0.5 * CAVITY_LIGHT * opening), abs=1e-5)
    assert np.all(s == 0)


def test_cavity_depth_holds_the_mouth_not_the_eyes():
    """Inner vertices below the nose's base deepen from the inner lips' depth, eyes' inner
    parts above it and outer vertices stay 0."""
    marks = np.zeros((68, 3))
    marks[33] = (0.0, 0.0, 5.0)  # nose base at y = 0
    marks[60:68, 2] = 4.0  # inner lips at z = 4
    vertices = np.vstack(
        [
            marks,
            [[0.0, -2.0, 3.0], [0.0, -2.0, 1.0], [0.0, -2.0, -3.0]],  # mouth: 1, 3, 7 cm deep
            [[3.0, 2.0, 1.0]],  # an eye's socket, above the nose base
        ]
    )
    inner_vertices = [68, 69, 70, 71]
    triangles = np.array([[68, 69, 70], [71, 71, 71], [0, 1, 2]])
    inner = np.array([True, True, False])
    w = cavity_depth(vertices, triangles, inner, np.arange(68))
    assert w[inner_vertices] == pytest.approx([0.5, 1.0, 1.0, 0.0])
    assert np.all(w[:68] == 0)
