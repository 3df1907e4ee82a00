"""The mouth's interior: lit through its opening (render/cavity.py) and coloured where the
photo does not show it (texture/mouth.py)."""

import cv2
import numpy as np
import pytest

from faceset.render import backends, light_vector, make_renderer
from faceset.render.cavity import cavity_depth, cavity_shading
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
    cavity (depth 1) it gets the light through an opening facing the camera, unshadowed,
    0.1 + 0.9 cos 60, whatever its normal; at depth 0 it is drawn as before, and half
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
    for depth, expected in ((0.0, 0.1), (1.0, opening)):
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
    blend = 0.8 * (0.5 * 0.1 + 0.5 * opening)
    assert np.abs(out.image[out.raster.mask] - blend).max() < 1e-4
    # the texture's de-lighting divides by the same factor
    d, s = cavity_shading(normal[None], np.array([0.5]), SIDE_LAMP.replace(shadows=False))
    assert d[0] == pytest.approx(np.full(3, 0.5 * 0.1 + 0.5 * opening), abs=1e-5)
    assert np.all(s == 0)


def test_cavity_depth_holds_the_mouth_not_the_eyes():
    """Inner vertices below the nose's base deepen from CAVITY_FRONT behind the inner lips
    over CAVITY_DEPTH; the eyes' inner parts above it and outer vertices stay 0."""
    marks = np.zeros((68, 3))
    marks[33] = (0.0, 0.0, 5.0)  # nose base at y = 0
    marks[60:68, 2] = 4.0  # inner lips at z = 4
    vertices = np.vstack(
        [
            marks,
            [[0.0, -2.0, 2.2], [0.0, -2.0, 1.0], [0.0, -2.0, 3.5]],  # 1.8, 3, 0.5 cm deep
            [[3.0, 2.0, 1.0]],  # an eye's socket, above the nose base
        ]
    )
    inner_vertices = [68, 69, 70, 71]
    triangles = np.array([[68, 69, 70], [71, 71, 71], [0, 1, 2]])
    inner = np.array([True, True, False])
    w = cavity_depth(vertices, triangles, inner, np.arange(68))
    assert w[inner_vertices] == pytest.approx([0.5, 1.0, 0.0, 0.0])
    assert np.all(w[:68] == 0)


# --- on the ICT model (skips without ../shared): a synthetic photo, its texture, open views

ICT_SIZE = 256  # texture tile
VIEW = 256  # pixels
LIPS_RGB = (0.72, 0.36, 0.36)
SKIN_RGB = (0.78, 0.60, 0.50)
SOFT = Lighting(
    ambient=(0.4, 0.4, 0.4),
    lights=(DirectionalLight(azimuth=0.0, elevation=0.0, intensity=(0.6, 0.6, 0.6)),),
    specular=0.0,
)


OPEN_MOUTH = {  # the jaw open, the lips drawn back from the teeth
    "jawOpen": 0.4,
    "mouthUpperUp_L": 0.6,
    "mouthUpperUp_R": 0.6,
    "mouthLowerDown_L": 0.6,
    "mouthLowerDown_R": 0.6,
}


def _scene(lighting):
    from faceset.scene import Pose

    camera = Camera(width=VIEW, height=VIEW, focal=VIEW * 100 / 12, distance=100)
    return Scene(pose=Pose(translation=(0.0, 3.4, 0.0)), camera=camera, lighting=lighting)


@pytest.fixture(scope="module")
def ict_mouth(ict):
    """The ICT surfaces, their atlas, a painted texture (skin, red lips, the model's painted
    eyes and mouth), the mouth's texel labels and the open mouth's vertices."""
    from faceset.texture.extract import prepared_atlas

    atlas = prepared_atlas(ict, ICT_SIZE)
    texture = np.broadcast_to(np.float32(SKIN_RGB), atlas.texels.shape + (3,)).copy()
    texture[atlas.part] = atlas.painted[atlas.part]
    texture[atlas.mouth == 4] = LIPS_RGB
    weights = np.zeros(ict.n_expressions, np.float32)
    for name, weight in OPEN_MOUTH.items():
        weights[list(ict.expression_names).index(name)] = weight
    return atlas, texture, ict.shape(expression=weights)


def _photo(ict, atlas, texture, vertices, lighting):
    """The painted head rendered as a photo, with its projected landmarks and the scene."""
    from faceset.geometry.projection import view

    scene = _scene(lighting)
    cavity = _corner_cavity(ict, atlas)
    renderer = make_renderer(atlas.surfaces.triangles, atlas.texels.corner_uv, cavity=cavity)
    photo = renderer.render(vertices[atlas.keep], scene, texture=texture, supersample=2)
    marks = view(vertices[ict.landmarks], scene.pose, scene.camera).xy
    return np.clip(photo.image, 0, 1), marks, scene


def _corner_cavity(ict, atlas):
    from faceset.texture.mouth import model_cavity

    return model_cavity(atlas.surfaces)[atlas.surfaces.triangles]


def _view(ict, atlas, albedo, vertices, lighting):
    """(image, part label of each pixel: 1 teeth, 2 gums, 3 socket, 4 lips, 0 else)."""
    scene = _scene(lighting)
    renderer = make_renderer(
        atlas.surfaces.triangles, atlas.texels.corner_uv, cavity=_corner_cavity(ict, atlas)
    )
    out = renderer.render(vertices[atlas.keep], scene, texture=albedo)
    tri = out.raster.triangle
    label = np.zeros(tri.shape, np.int8)
    # a pixel's part: the label of its triangle's texels (the atlas's labels at its UVs)
    uv = atlas.texels.corner_uv.mean(axis=1)
    h, w = atlas.texels.shape
    cols = np.clip(np.round(uv[:, 0] * (w - 1)).astype(int), 0, w - 1)
    rows = np.clip(np.round((1 - uv[:, 1]) * (h - 1)).astype(int), 0, h - 1)
    triangle_label = atlas.mouth[rows, cols]
    label[tri >= 0] = triangle_label[tri[tri >= 0]]
    return out.image, label


def _luma(rgb):
    return rgb @ np.array([0.299, 0.587, 0.114])


def test_a_closed_mouth_photo_opens_to_warm_teeth_and_a_dark_red_socket(ict, ict_mouth):
    """A closed-mouth photo (the neutral head) rendered with the mouth open: the teeth are a
    warm off-white lighter than the lips (not the eyes' blue-grey the fill reached before),
    no pixel of the mouth is bluer than it is red, and under a lamp from the side the mouth
    behind the teeth (tongue, gums and socket) is darker than the lips but keeps more than a
    fifth of their light (lit through the opening, not left to the ambient light in the
    lips' and teeth's shadow) and stays red-brown."""
    from faceset.texture.extract import extract_texture

    atlas, texture, opened = ict_mouth
    photo, marks, scene = _photo(ict, atlas, texture, ict.mean, SOFT)
    maps = extract_texture(
        photo, ict, ict.mean, scene, landmarks=marks, size=ICT_SIZE, segment=False, glasses=False
    )
    image, label = _view(ict, atlas, maps.albedo, opened, SOFT)
    teeth, lips = image[label == 1], image[label == 4]
    assert len(teeth) > 300 and len(lips) > 300 and (label == 2).sum() + (label == 3).sum() > 300
    tooth = np.median(teeth, axis=0)
    assert tooth[0] >= tooth[1] >= tooth[2] > 0.75 * tooth[0]  # warm off-white
    assert _luma(tooth) > 1.3 * _luma(np.median(lips, axis=0))
    mouth = image[(label >= 1) & (label <= 3)]
    assert (mouth[:, 2] > mouth[:, 0]).mean() < 0.01  # nothing blue
    side = SIDE_LAMP
    image, label = _view(ict, atlas, maps.albedo, opened, side)
    socket, lips = image[(label == 2) | (label == 3)], image[label == 4]
    socket_luma, lips_luma = np.median(_luma(socket)), np.median(_luma(lips))
    assert 0.2 * lips_luma < socket_luma < lips_luma
    assert np.median(socket[:, 0]) > np.median(socket[:, 2])  # red-brown, not grey-blue


def test_a_photo_showing_teeth_keeps_its_own_teeth(ict, ict_mouth):
    """An open-mouth photo with yellowish teeth: the teeth the photo saw keep their colour and
    the unseen ones continue it, as light as the seen ones but for their occlusion (not
    darkened by the empty tiles of the atlas), instead of the off-white derived for a closed
    mouth."""
    from faceset.texture.extract import extract_texture
    from faceset.texture.mouth import OCCLUDED, TEETH

    atlas, texture, opened = ict_mouth
    own = np.float32((0.80, 0.68, 0.42))
    texture = texture.copy()
    texture[atlas.mouth == 1] = own
    photo, marks, scene = _photo(ict, atlas, texture, opened, SOFT)
    maps = extract_texture(
        photo, ict, opened, scene, landmarks=marks, size=ICT_SIZE, segment=False, glasses=False
    )
    teeth = atlas.mouth == 1
    seen = teeth & (maps.visibility > 0)
    assert seen.sum() > 200 and (teeth & (maps.visibility == 0)).sum() > 200
    rendered_own = own * _luma(np.median(maps.albedo[seen], axis=0)) / _luma(own)
    unseen = teeth & (maps.visibility == 0)
    occlusion = 1 - OCCLUDED * atlas.cavity[unseen]
    continued = np.median(maps.albedo[unseen] / occlusion[:, None], axis=0)
    assert np.abs(continued - rendered_own).max() < 0.06
    assert continued[2] / continued[0] < 0.65 < TEETH[2] / TEETH[0]


def test_the_photo_s_own_mouth_comes_back_at_its_own_light(ict, ict_mouth):
    """An open-mouth photo lit from the side, with the mouth's interior lit through its
    opening: rendered again at the photo's scene from its texture, the socket, gums and
    teeth give the photo back (the seen interior is de-lit by the cavity's light, as drawn)."""
    from faceset.texture.extract import extract_texture

    atlas, texture, opened = ict_mouth
    lamp = Lighting(
        ambient=(0.3, 0.3, 0.3),
        lights=(DirectionalLight(azimuth=40.0, elevation=10.0, intensity=(0.7, 0.7, 0.7)),),
        specular=0.0,
    )
    photo, marks, scene = _photo(ict, atlas, texture, opened, lamp)
    maps = extract_texture(
        photo, ict, opened, scene, landmarks=marks, size=ICT_SIZE, segment=False, glasses=False
    )
    light_scale = maps.lighting.ambient[0] / lamp.ambient[0]
    image, label = _view(ict, atlas, maps.albedo, opened, maps.lighting)
    inside = (label >= 1) & (label <= 3)
    inside = cv2.erode(inside.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    assert inside.sum() > 300 and light_scale >= 1.0
    assert np.median(np.abs(image[inside] - photo[inside])) < 0.02
