import numpy as np
import pytest

from faceset.geometry import view
from faceset.render import (
    backends,
    light_vector,
    make_renderer,
    rasterize,
    sample_texture,
    sh_basis,
)
from faceset.render.composite import downsample, over
from faceset.scene import Camera, DirectionalLight, Lighting, Pose, Scene

from .meshes import grid_plane, uv_sphere

RADIUS = 5.0
ORTHO = Camera(width=128, height=128, focal=1000.0, distance=100.0, projection="orthographic")
SCALE = ORTHO.focal / ORTHO.distance  # pixels per cm
EVERY_BACKEND = pytest.mark.parametrize("backend", backends())


@pytest.fixture(scope="module")
def sphere():
    return uv_sphere(RADIUS, 96, 192)


def pixel_normals(camera: Camera):
    """The analytic unit normal of the centred sphere at each pixel (orthographic)."""
    rows, cols = np.mgrid[0 : camera.height, 0 : camera.width]
    cx, cy = camera.center
    x = (cols - cx) / SCALE
    y = -(rows - cy) / SCALE
    z2 = RADIUS**2 - x**2 - y**2
    inside = z2 > 0
    n = np.stack([x, y, np.sqrt(np.maximum(z2, 0))], axis=-1) / RADIUS
    return n, inside


def test_sphere_mask_area(sphere):
    vertices, triangles = sphere
    p = view(vertices, Pose(), ORTHO)
    raster = rasterize(p.xy, p.depth, triangles, 128, 128)
    expected = np.pi * (RADIUS * SCALE) ** 2
    assert raster.mask.sum() == pytest.approx(expected, rel=0.01)


def test_plane_depth_orthographic_and_perspective():
    tilt = lambda x, y: 0.3 * x - 0.2 * y + 1.0  # noqa: E731
    vertices, triangles, _ = grid_plane(8.0, 6, tilt)
    for projection in ("orthographic", "perspective"):
        camera = ORTHO.replace(projection=projection, focal=500.0, distance=40.0)
        p = view(vertices, Pose(), camera)
        raster = rasterize(
            p.xy, p.depth, triangles, 128, 128, perspective=projection == "perspective"
        )
        rows, cols = np.nonzero(raster.mask)
        cx, cy = camera.center
        # the ray from the camera (0, 0, D) through pixel (col, row) meets the plane
        # z = 0.3 x - 0.2 y + 1 at depth d with x = (col - cx) s, y = -(row - cy) s,
        # where s = d / f (perspective) or D / f (orthographic)
        a, b = (cols - cx) / camera.focal, -(rows - cy) / camera.focal
        if projection == "perspective":
            d = (camera.distance - 1.0) / (1.0 + 0.3 * a - 0.2 * b)
        else:
            x, y = a * camera.distance, b * camera.distance
            d = camera.distance - tilt(x, y)
        assert np.abs(raster.depth[rows, cols] - d).max() < 1e-3


@EVERY_BACKEND
def test_lambert_sphere_matches_closed_form(sphere, backend):
    vertices, triangles = sphere
    light = DirectionalLight(azimuth=30, elevation=20, intensity=(0.8, 0.8, 0.8))
    scene = Scene(camera=ORTHO, lighting=Lighting(ambient=(0.2,) * 3, lights=(light,), specular=0))
    out = make_renderer(triangles, backend=backend).render(
        vertices, scene, colours=np.ones_like(vertices)
    )
    n, inside = pixel_normals(ORTHO)
    expected = 0.2 + 0.8 * np.clip(n @ light_vector(30, 20), 0, None)
    interior = inside & (n[..., 2] > 0.3)
    error = np.abs(out.image[..., 0] - expected)[interior]
    assert error.mean() < 0.003 and error.max() < 0.03


@EVERY_BACKEND
def test_light_azimuth_positive_lights_the_subjects_right(sphere, backend):
    vertices, triangles = sphere
    light = DirectionalLight(azimuth=60, elevation=0, intensity=(1, 1, 1))
    scene = Scene(camera=ORTHO, lighting=Lighting(ambient=(0,) * 3, lights=(light,), specular=0))
    image = make_renderer(triangles, backend=backend).render(vertices, scene).image[..., 0]
    # the subject's right is the image's left
    assert image[:, :64].sum() > 3 * image[:, 64:].sum()


@EVERY_BACKEND
def test_specular_highlight_at_the_mirror_point(sphere, backend):
    vertices, triangles = sphere
    light = DirectionalLight(azimuth=0, elevation=0, intensity=(1, 1, 1))
    lighting = Lighting(ambient=(0,) * 3, lights=(light,), specular=0.5, shininess=50)
    out = make_renderer(triangles, backend=backend).render(
        vertices, Scene(camera=ORTHO, lighting=lighting), colours=np.zeros_like(vertices)
    )
    row, col = np.unravel_index(np.argmax(out.image[..., 0]), (128, 128))
    assert abs(row - 63.5) <= 1 and abs(col - 63.5) <= 1
    assert out.image[..., 0].max() == pytest.approx(0.5, abs=0.02)


@EVERY_BACKEND
def test_spherical_harmonics_band_zero_is_uniform(sphere, backend):
    vertices, triangles = sphere
    sh = np.zeros((9, 3))
    sh[0] = 1.0 / 0.282095
    lighting = Lighting(lights=(), spherical_harmonics=sh, specular=0)
    colours = np.full_like(vertices, 0.6)
    out = make_renderer(triangles, backend=backend).render(
        vertices, Scene(camera=ORTHO, lighting=lighting), colours
    )
    assert np.allclose(out.image[out.raster.mask], 0.6, atol=1e-4)
    assert sh_basis(np.array([[0.0, 0.0, 1.0]]))[0, 2] == pytest.approx(0.488603)


@EVERY_BACKEND
def test_texture_maps_exactly_on_a_frontal_plane(backend):
    size = 32
    camera = Camera(width=size, height=size, focal=100.0, distance=100.0, projection="orthographic")
    # the plane spans pixel centres 0..31: side (size - 1) pixels = (size - 1) cm at 1 px/cm
    vertices, triangles, uv = grid_plane(size - 1.0, 5)
    rng = np.random.default_rng(0)
    texture = rng.random((size, size, 3)).astype(np.float32)
    lighting = Lighting(ambient=(1, 1, 1), lights=(), specular=0)
    out = make_renderer(triangles, uv[triangles], backend=backend).render(
        vertices, Scene(camera=camera, lighting=lighting), texture=texture
    )
    assert out.raster.mask.all()
    assert np.abs(out.image - texture).max() < 1e-4


@EVERY_BACKEND
def test_a_texture_s_fourth_channel_is_its_opacity(backend):
    """RGBA: the alpha channel scales the coverage and premultiplies the colour, in a single
    render and a batch alike; over a background the transparent half shows it."""
    size = 32
    camera = Camera(width=size, height=size, focal=100.0, distance=100.0, projection="orthographic")
    vertices, triangles, uv = grid_plane(size - 1.0, 5)
    rng = np.random.default_rng(1)
    colour = rng.random((size, size, 3)).astype(np.float32)
    opacity = np.where(np.arange(size)[None, :] < size // 2, 0.0, 0.75)  # left half clear
    rgba = np.dstack([colour, np.broadcast_to(opacity, (size, size))]).astype(np.float32)
    scene = Scene(camera=camera, lighting=Lighting(ambient=(1, 1, 1), lights=(), specular=0))
    renderer = make_renderer(triangles, uv[triangles], backend=backend)
    out = renderer.render(vertices, scene, texture=rgba)
    left, right = slice(0, size // 2 - 1), slice(size // 2 + 1, size)
    assert out.raster.mask.all()  # the geometry is all there; only its coverage is not
    assert np.abs(out.alpha[:, left]).max() < 1e-6
    assert np.abs(out.alpha[:, right] - 0.75).max() < 1e-5
    assert np.abs(out.image[:, right] - 0.75 * colour[:, right]).max() < 1e-4
    images, coverage = renderer.render_batch(vertices, [scene], texture=rgba)
    assert np.abs(images[0] - out.image).max() < 1e-6
    assert np.abs(coverage[0] - out.alpha).max() < 1e-6
    shown = renderer.render(vertices, scene, texture=rgba, background=(0.0, 1.0, 0.0)).image
    assert np.abs(shown[:, left] - (0.0, 1.0, 0.0)).max() < 1e-6


@EVERY_BACKEND
def test_a_uint8_texture_renders_exactly_as_its_float_conversion(synthetic, backend):
    """A uint8 texture is read as i / 255 inside the kernels: every pixel the same as the
    float32 texture ``astype(np.float32) / 255`` gives, single and batched, RGB and RGBA."""
    camera = Camera(width=48, height=48, focal=220.0, distance=60.0)
    rng = np.random.default_rng(3)
    renderer = make_renderer(synthetic.triangles, synthetic.corner_uv, backend=backend)
    scenes = [
        Scene(
            pose=Pose(yaw=float(yaw)),
            camera=camera,
            lighting=Lighting(lights=(DirectionalLight(azimuth=30.0),), specular=0.2),
        )
        for yaw in (-25, 0, 40)
    ]
    vertices = synthetic.shape()
    for channels in (3, 4):
        quantised = rng.integers(0, 256, (64, 96, channels), dtype=np.uint8)
        as_float = quantised.astype(np.float32) / 255.0
        for supersample in (1, 2):
            a = renderer.render(vertices, scenes[0], texture=quantised, supersample=supersample)
            b = renderer.render(vertices, scenes[0], texture=as_float, supersample=supersample)
            assert a.raster.mask.any()
            assert np.array_equal(a.image, b.image) and np.array_equal(a.alpha, b.alpha)
        batched = renderer.render_batch(vertices, scenes, texture=quantised, with_depth=True)
        reference = renderer.render_batch(vertices, scenes, texture=as_float, with_depth=True)
        assert all(np.array_equal(x, y) for x, y in zip(batched, reference, strict=True))
    # the texture is looked up, not ignored: another texture gives another image
    flipped = renderer.render(vertices, scenes[0], texture=quantised[::-1].copy())
    assert not np.array_equal(
        flipped.image, renderer.render(vertices, scenes[0], texture=quantised).image
    )


def test_sample_texture_bilinear():
    texture = np.arange(12, dtype=np.float32).reshape(2, 6, 1)
    # u = 0.1 is column 0.5; v = 1 is the top row
    assert sample_texture(texture, np.array([[0.1, 1.0]]))[0, 0] == pytest.approx(0.5)
    assert sample_texture(texture, np.array([[0.1, 0.5]]))[0, 0] == pytest.approx(3.5)


@EVERY_BACKEND
def test_supersampling_gives_fractional_edges_and_keeps_area(sphere, backend):
    vertices, triangles = sphere
    out = make_renderer(triangles, backend=backend).render(
        vertices, Scene(camera=ORTHO), supersample=4
    )
    alpha = out.alpha
    assert ((alpha > 0.05) & (alpha < 0.95)).sum() > 100
    assert alpha.sum() == pytest.approx(np.pi * (RADIUS * SCALE) ** 2, rel=0.005)
    assert out.image.shape == (128, 128, 3)


@EVERY_BACKEND
def test_compositing_over_a_background(sphere, backend):
    vertices, triangles = sphere
    out = make_renderer(triangles, backend=backend).render(
        vertices, Scene(camera=ORTHO), supersample=2, background=(0.0, 1.0, 0.0)
    )
    assert out.image[0, 0] == pytest.approx([0, 1, 0])
    assert out.image[64, 64, 1] < 1.0
    assert np.allclose(over(np.zeros((2, 2, 3)), np.zeros((2, 2)), (1, 0, 0))[..., 0], 1)
    assert downsample(np.ones((4, 4)), 2).shape == (2, 2)


@pytest.mark.parametrize("shape", [(256, 256, 3), (256, 256), (255, 259, 4), (9, 9)])
@pytest.mark.parametrize("factor", [2, 3])
def test_downsample_is_the_block_mean(shape, factor):
    image = np.random.default_rng(1).random(shape).astype(np.float32)
    h, w = shape[0] // factor, shape[1] // factor
    blocks = image[: h * factor, : w * factor].reshape((h, factor, w, factor) + shape[2:])
    want = blocks.mean(axis=(1, 3), dtype=np.float64)
    got = downsample(image, factor)
    assert got.shape == want.shape and got.dtype == np.float32
    assert np.abs(got - want).max() < 1e-7  # the float64 mean, rounded to float32


@EVERY_BACKEND
def test_back_face_culling_hides_the_inside(backend):
    vertices, triangles, _ = grid_plane(6.0, 4)
    renderer = make_renderer(triangles, cull_back=True, backend=backend)
    front = renderer.render(vertices, Scene(camera=ORTHO))
    back = renderer.render(vertices, Scene(camera=ORTHO, pose=Pose(yaw=180)))
    assert front.raster.mask.sum() > 1000 and back.raster.mask.sum() == 0


@EVERY_BACKEND
@pytest.mark.parametrize("projection", ["weak_perspective", "perspective"])
def test_the_raster_alone_is_the_renders(synthetic, backend, projection):
    """Renderer.raster: the buffers of a render (the same culling), without its shading."""
    surfaces = synthetic.surfaces()
    renderer = make_renderer(surfaces.triangles, backend=backend)
    camera = Camera(width=160, height=120, focal=600.0, projection=projection)
    scene = Scene(camera=camera, pose=Pose(yaw=35, pitch=-10))
    want = renderer.render(surfaces.mean, scene).raster
    got = renderer.raster(surfaces.mean, scene)
    assert 0.2 < want.mask.mean() < 0.9
    assert np.array_equal(got.depth, want.depth) and np.array_equal(got.triangle, want.triangle)
    # a render leaves the barycentrics of uncovered pixels unset
    assert np.array_equal(got.barycentric[want.mask], want.barycentric[want.mask])


@EVERY_BACKEND
def test_batch_equals_single(synthetic, backend):
    model = synthetic
    renderer = make_renderer(model.triangles, model.corner_uv, backend=backend)
    camera = Camera(width=96, height=96, focal=420.0, distance=100.0)
    rng = np.random.default_rng(3)
    scenes, shapes, colours = [], [], []
    for _ in range(5):
        alpha, beta = model.sample(rng)
        vertices, colour = model.instance(alpha, None, beta)
        shapes.append(vertices)
        colours.append(colour)
        light = DirectionalLight(azimuth=rng.uniform(-60, 60), elevation=rng.uniform(-30, 30))
        scenes.append(
            Scene(
                pose=Pose(yaw=rng.uniform(-40, 40)),
                camera=camera,
                lighting=Lighting(lights=(light,)),
            )
        )
    images, masks = renderer.render_batch(np.stack(shapes), scenes, colours=np.stack(colours))
    for b in range(5):
        single = renderer.render(shapes[b], scenes[b], colours=colours[b])
        assert np.abs(images[b] - single.image).max() < 1e-5
        assert (masks[b] > 0).sum() == single.raster.mask.sum() > 1000


@EVERY_BACKEND
def test_batch_of_one_shape_equals_single_with_anisotropic_scale(synthetic, backend):
    """A batch sharing one shape maps model-space normals by R S^-1 instead of recomputing
    them from each posed mesh: the same images, also under a per-axis scale."""
    model = synthetic
    renderer = make_renderer(model.triangles, model.corner_uv, backend=backend)
    camera = Camera(width=96, height=96, focal=420.0, distance=100.0)
    alpha, beta = model.sample(np.random.default_rng(4))
    vertices, colour = model.instance(alpha, None, beta)
    light = DirectionalLight(azimuth=40.0, elevation=20.0)
    scenes = [
        Scene(
            pose=Pose(yaw=yaw, pitch=pitch, scale=(1.0, 0.8, 1.3)),
            camera=camera,
            lighting=Lighting(lights=(light,), specular=0.3),
        )
        for yaw, pitch in ((-35, 5), (0, -10), (30, 15))
    ]
    images, _ = renderer.render_batch(vertices, scenes, colours=colour)
    for image, scene in zip(images, scenes, strict=True):
        single = renderer.render(vertices, scene, colours=colour)
        assert np.abs(image - single.image).max() < 1e-4
        assert single.raster.mask.sum() > 1000


@EVERY_BACKEND
def test_signs_on_a_face(synthetic, backend):
    """yaw > 0 moves the nose tip to the image's left; light azimuth > 0 lights the subject's
    right cheek (the image's left)."""
    camera = Camera(width=128, height=128, focal=128 * 100 / 26, distance=100)
    vertices = synthetic.mean
    frontal = view(vertices[synthetic.landmarks], Pose(), camera).xy
    turned = view(vertices[synthetic.landmarks], Pose(yaw=30), camera).xy
    assert turned[30, 0] < frontal[30, 0] - 5
    light = DirectionalLight(azimuth=60, elevation=0, intensity=(1, 1, 1))
    scene = Scene(camera=camera, lighting=Lighting(ambient=(0.1,) * 3, lights=(light,), specular=0))
    image = (
        make_renderer(synthetic.triangles, backend=backend).render(vertices, scene).image[..., 0]
    )
    right_cheek = np.round(frontal[[2, 3, 31]].mean(axis=0)).astype(int)  # subject's right
    left_cheek = np.round(frontal[[14, 13, 35]].mean(axis=0)).astype(int)
    assert right_cheek[0] < left_cheek[0]  # the subject's right is the image's left
    r = image[right_cheek[1] - 2 : right_cheek[1] + 3, right_cheek[0] - 2 : right_cheek[0] + 3]
    le = image[left_cheek[1] - 2 : left_cheek[1] + 3, left_cheek[0] - 2 : left_cheek[0] + 3]
    assert r.mean() > le.mean() + 0.2


def _nested_spheres(hole: bool):
    """An outer sphere (radius 10; optionally with a hole facing the camera) around an inner
    one (radius 5), the inner triangles last and in Morton order (render/occlusion.py)."""
    from faceset.render.occlusion import occlusion_order

    outer_v, outer_t = uv_sphere(10.0, 32, 64)
    inner_v, inner_t = uv_sphere(5.0, 32, 64)
    if hole:  # drop the outer triangles around the +z pole (toward the camera)
        centroids = outer_v[outer_t].mean(axis=1)
        outer_t = outer_t[centroids[:, 2] < 9.5]
    vertices = np.concatenate([outer_v, inner_v])
    triangles = np.concatenate([outer_t, inner_t + len(outer_v)])
    inner = np.arange(len(triangles)) >= len(outer_t)
    order, occluders = occlusion_order(vertices, triangles, inner)
    assert occluders == len(outer_t) and set(order[occluders:]) == set(np.flatnonzero(inner))
    return vertices, triangles[order], occluders


@EVERY_BACKEND
@pytest.mark.parametrize("hole", [False, True])
def test_occlusion_culling_changes_nothing_it_draws(hole, backend):
    """Culled and plain renders are identical, whether the inner sphere is hidden or shows
    through a hole; through the hole it does show (it is not culled away)."""
    vertices, triangles, occluders = _nested_spheres(hole)
    camera = Camera(width=96, height=96, focal=200.0, distance=100.0)
    scene = Scene(pose=Pose(yaw=10.0, pitch=-5.0), camera=camera, lighting=Lighting())
    culled = make_renderer(triangles, occluders=occluders, backend=backend).render(vertices, scene)
    plain = make_renderer(triangles, backend=backend).render(vertices, scene)
    assert np.array_equal(culled.image, plain.image)
    assert np.array_equal(culled.raster.triangle, plain.raster.triangle)
    shows = (culled.raster.triangle >= occluders).sum()
    assert (shows > 100) if hole else (shows == 0)


def test_occlusion_test_proves_the_enclosed_sphere_hidden():
    """After the outer sphere every run of the enclosed one is provably hidden; with the hole
    the runs behind it are not."""
    from faceset.render.raster import OCCLUSION_RUN, _run_hidden

    camera = Camera(width=96, height=96, focal=200.0, distance=100.0)
    for hole, expect_all_hidden in ((False, True), (True, False)):
        vertices, triangles, occluders = _nested_spheres(hole)
        p = view(vertices, Pose(), camera)
        ras = rasterize(p.xy, p.depth, triangles[:occluders], 96, 96, cull_back=True)
        hidden = [
            _run_hidden(
                p.xy,
                p.depth,
                triangles,
                first,
                min(first + OCCLUSION_RUN, len(triangles)),
                ras.depth,
            )
            for first in range(occluders, len(triangles), OCCLUSION_RUN)
        ]
        assert all(hidden) == expect_all_hidden
        assert np.mean(hidden) > 0.5  # even with the hole most of the sphere stays hidden


def test_every_backend_implements_the_interface_and_an_unknown_one_is_refused():
    """The factory makes a Renderer of each registered backend; an unknown name is a one-line
    error that lists the known ones."""
    from faceset.render import Renderer

    vertices, triangles, uv = grid_plane(6.0, 4)
    for backend in backends():
        assert isinstance(make_renderer(triangles, uv[triangles], backend=backend), Renderer)
    with pytest.raises(ValueError) as info:
        make_renderer(triangles, backend="opengl")
    message = str(info.value)
    assert "'opengl'" in message and "numba" in message and "\n" not in message
