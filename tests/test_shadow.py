"""Cast shadows by shadow mapping (render/shadow.py): where they fall, how dark, how wide
their edge, and no self-shadowing of lit surfaces."""

import numpy as np
import pytest

from faceset.render import backends, make_renderer
from faceset.render.shadow import SHADOW_BOUNCE, SHADOW_PENUMBRA
from faceset.scene import Camera, DirectionalLight, Lighting, Scene

from .meshes import grid_plane, uv_sphere

CAMERA = Camera(width=96, height=96, focal=200.0, distance=100.0, projection="orthographic")
EVERY_BACKEND = pytest.mark.parametrize("backend", backends())
LIGHT = DirectionalLight(azimuth=45.0, elevation=0.0, intensity=(0.8, 0.8, 0.8))


def _ball_over_plane():
    """A 40 x 40 plane at z = 0 facing the camera and a ball of radius 4 at z = 8."""
    plane_v, plane_t, _ = grid_plane(40.0, 41)
    ball_v, ball_t = uv_sphere(4.0, 24, 48)
    ball_v = ball_v + np.float32([0.0, 0.0, 8.0])
    return np.concatenate([plane_v, ball_v]), np.concatenate([plane_t, ball_t + len(plane_v)])


def _render(vertices, triangles, shadows: bool, backend: str, camera: Camera = CAMERA):
    lighting = Lighting(ambient=(0.2, 0.2, 0.2), lights=(LIGHT,), specular=0.0, shadows=shadows)
    return make_renderer(triangles, backend=backend).render(
        vertices, Scene(camera=camera, lighting=lighting)
    )


def _column(x: float) -> int:  # image column of model x (2 px a unit, centre 47.5)
    return int(round(47.5 + 2 * x))


@EVERY_BACKEND
def test_the_ball_shadows_the_plane_where_the_light_says(backend):
    """Light from azimuth 45 (toward -x): the ball's shadow falls on the plane around
    x = +8 (8 cm up, 45 degrees), lit by the ambient term and the bounce share of the direct
    one; the plane away from it is fully lit, exactly as without shadows."""
    vertices, triangles = _ball_over_plane()
    shadowed = _render(vertices, triangles, True, backend).image[..., 0]
    plain = _render(vertices, triangles, False, backend).image[..., 0]
    albedo = 0.75
    lit_value = albedo * (0.2 + 0.8 * np.cos(np.radians(45)))
    rows = slice(44, 52)  # y within +-2 of 0
    in_shadow = shadowed[rows, _column(7.0) : _column(9.0)]
    direct = 0.8 * np.cos(np.radians(45))
    assert np.allclose(in_shadow, albedo * (0.2 + SHADOW_BOUNCE * direct), atol=1e-3)
    assert np.allclose(plain[rows, _column(7.0) : _column(9.0)], lit_value, atol=1e-3)
    far = (slice(10, 20), slice(_column(-18.0), _column(-10.0)))  # up and left: no shadow
    assert np.allclose(shadowed[far], lit_value, atol=1e-3)
    assert np.array_equal(shadowed[far], plain[far])


@EVERY_BACKEND
def test_lit_surfaces_do_not_shadow_themselves(backend):
    """A lone ball: wherever it faces the light by more than a grazing angle, the shadowed
    render equals the plain one (the depth bias holds off shadow acne)."""
    vertices, triangles = uv_sphere(10.0, 48, 96)
    shadowed = _render(vertices, triangles, True, backend)
    plain = _render(vertices, triangles, False, backend)
    mask = plain.raster.mask
    direct = plain.image[..., 0] - 0.75 * 0.2  # the directional part: 0.75 * 0.8 * cos
    facing = mask & (direct > 0.75 * 0.8 * 0.25)
    assert facing.sum() > 500
    assert np.abs(shadowed.image[facing] - plain.image[facing]).max() < 1e-4
    assert np.array_equal(
        shadowed.image[~facing & mask] <= plain.image[~facing & mask] + 1e-6,
        np.ones((~facing & mask).sum(), bool)[:, None].repeat(3, 1),
    )


@EVERY_BACKEND
def test_a_shadow_edge_fades_over_the_penumbra(backend):
    """A square 5 cm above a plane, lit from azimuth 45: its shadow's edge on the plane (at
    x = 5 + 2.5) fades from the shadow's level to fully lit over about the penumbra (10-90%
    of the step within 0.6-1.6 P; a hard 2 x 2 filtered edge is a map texel, 0.1 cm, wide)."""
    plane_v, plane_t, _ = grid_plane(40.0, 161)
    square_v, square_t, _ = grid_plane(5.0, 11)
    vertices = np.concatenate([plane_v, square_v + np.float32([0.0, 0.0, 5.0])])
    triangles = np.concatenate([plane_t, square_t + len(plane_v)])
    camera = Camera(width=400, height=400, focal=1000.0, distance=100.0, projection="orthographic")
    image = _render(vertices, triangles, True, backend, camera).image[..., 0]
    pixels_a_cm = 10.0  # focal / distance
    centre = 199.5 + pixels_a_cm * 7.5  # the edge: the square's right side, shifted by 5
    profile = image[195:205, int(centre - 15) : int(centre + 15)].mean(axis=0)
    low, high = profile[:5].mean(), profile[-5:].mean()
    assert high - low > 0.3  # a shadow and a lit plane on either side
    share = (profile - low) / (high - low)
    width = (np.argmax(share > 0.9) - np.argmax(share > 0.1)) / pixels_a_cm
    assert 0.6 * SHADOW_PENUMBRA <= width <= 1.6 * SHADOW_PENUMBRA


@EVERY_BACKEND
def test_the_bounced_light_draws_no_highlight(backend):
    """A specular lobe: in the ball's shadow on the plane the image is what a matte render
    gives there (the bounce is diffuse light), while the lit plane shows the highlight."""
    vertices, triangles = _ball_over_plane()
    renderer = make_renderer(triangles, backend=backend)

    def render(specular):
        lighting = Lighting(
            ambient=(0.2, 0.2, 0.2), lights=(LIGHT,), specular=specular, shadows=True
        )
        return renderer.render(vertices, Scene(camera=CAMERA, lighting=lighting)).image[..., 0]

    glossy, matte = render(0.5), render(0.0)
    rows = slice(44, 52)
    in_shadow = (rows, slice(_column(7.0), _column(9.0)))
    assert np.allclose(glossy[in_shadow], matte[in_shadow], atol=1e-6)
    lit = (slice(10, 20), slice(_column(-18.0), _column(-10.0)))
    assert (glossy[lit] - matte[lit]).min() > 1e-4  # the highlight (0.4% of the pixel here)
