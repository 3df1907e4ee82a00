"""Texture extraction on synthetic renders with known textures and poses."""

import cv2
import numpy as np
import pytest

from faceset.geometry.normals import vertex_normals
from faceset.render import light_vector, make_renderer
from faceset.scene import Camera, DirectionalLight, Lighting, Pose, Scene
from faceset.texture.atlas import texel_map
from faceset.texture.extract import extract_texture
from faceset.texture.fill import mirror_texels, push_pull

SIZE = 256


def psnr(a, b, mask):
    mse = np.mean((a[mask] - b[mask]) ** 2)
    return 10 * np.log10(1.0 / max(mse, 1e-12))


def symmetric_texture(size=SIZE):
    """A smooth texture that is mirror-symmetric in u about 0.5 (the synthetic face's
    plane of symmetry): colour bands and blobs."""
    v, u = np.mgrid[0:size, 0:size] / (size - 1)
    du = np.abs(u - 0.5)
    r = 0.55 + 0.25 * np.sin(9 * du) * np.cos(5 * v)
    g = 0.45 + 0.2 * np.cos(7 * du + 3 * v)
    b = 0.35 + 0.15 * np.sin(4 * v) + 0.1 * np.exp(-((du - 0.08) ** 2 + (v - 0.6) ** 2) / 0.01)
    return np.stack([r, g, b], -1).astype(np.float32)


def render(model, texture, pose, lighting, size=384):
    texels = texel_map(model.surfaces(), SIZE)
    camera = Camera(width=size, height=size, focal=size * 100 / 28, distance=100)
    scene = Scene(pose=pose, camera=camera, lighting=lighting)
    image = (
        make_renderer(model.triangles, texels.corner_uv)
        .render(model.mean, scene, texture=texture, supersample=2, background=(0.2, 0.2, 0.2))
        .image
    )
    return image, scene


@pytest.fixture(scope="module")
def texture():
    return symmetric_texture()


def test_albedo_matches_the_known_texture_where_seen(synthetic, texture):
    light = DirectionalLight(azimuth=30, elevation=20, intensity=(0.5, 0.5, 0.5))
    lighting = Lighting(ambient=(0.5,) * 3, lights=(light,), specular=0.0)
    image, scene = render(synthetic, texture, Pose(yaw=15), lighting)
    maps = extract_texture(image, synthetic, synthetic.mean, scene, size=SIZE)
    seen = maps.visibility > 0.5
    assert seen.mean() > 0.15
    assert psnr(maps.albedo, texture, seen) >= 30.0
    # the lit texture is the photo itself: darker than the albedo where the light is weak
    assert maps.texture[seen].mean() < maps.albedo[seen].mean() + 0.05


def test_symmetric_fill_recovers_the_hidden_half(synthetic, texture):
    lighting = Lighting(ambient=(1.0,) * 3, lights=(), specular=0.0)
    image, scene = render(synthetic, texture, Pose(yaw=70), lighting)
    maps = extract_texture(image, synthetic, synthetic.mean, scene, size=SIZE)
    points = maps.texels.surface_points(synthetic.mean, synthetic.triangles)
    front = maps.texels.covered & (points[..., 2] > 4.0)  # the face, both cheeks
    hidden = front & (maps.visibility == 0)
    assert hidden.sum() > 500  # yaw 70 hides one cheek
    assert psnr(maps.texture, texture, hidden) >= 25.0


def test_direct_view_wins_over_the_mirror_where_seen(synthetic, texture):
    """An asymmetric face seen at yaw 20: wherever the photo saw a texel fully (facing above
    FULL_FACING) the albedo is that sample, not a blend with the other side's texel."""
    from faceset.geometry.normals import vertex_normals
    from faceset.geometry.projection import view

    v, u = np.mgrid[0:SIZE, 0:SIZE] / (SIZE - 1)
    asymmetric = texture.copy()
    asymmetric[..., 1] += 0.25 * np.sin(14 * u) * np.cos(9 * v)  # differs from its mirror
    lighting = Lighting(ambient=(1.0,) * 3, lights=(), specular=0.0)
    image, scene = render(synthetic, asymmetric, Pose(yaw=20), lighting)
    maps = extract_texture(image, synthetic, synthetic.mean, scene, size=SIZE)
    # each texel's facing (normal z in the camera frame; the camera is far): the texels seen
    # at 53-73 degrees (sides of the nose, cheeks), where a mirror blend would show
    world = view(synthetic.mean, scene.pose, scene.camera).world
    normals = vertex_normals(world, synthetic.triangles)
    texels = maps.texels
    facing = np.zeros(texels.shape)
    t, b = texels.triangle[texels.covered], texels.barycentric[texels.covered]
    facing[texels.covered] = np.einsum("mk,mk->m", b, normals[synthetic.triangles[t], 2])
    seen = (maps.visibility > 0) & (facing > 0.3) & (facing < 0.6)
    assert seen.mean() > 0.1
    assert psnr(maps.albedo, asymmetric, seen) >= 35.0  # 29.7 dB with the mirror blended


def test_the_far_side_outline_keeps_its_own_sample(synthetic, texture):
    """A face at yaw 30 whose texels seen at 76-84 degrees (facing 0.1-0.25: the far cheek's
    outline) are dark, like hair falling over it, where their mirrors (the near cheek) are
    light: the albedo there is the photo's dark sample (0.08), not a blend with the light
    mirror (0.39; with the direct view trusted only from facing 0.25, the median is 0.13)."""
    from faceset.geometry.normals import vertex_normals
    from faceset.geometry.projection import view

    pose = Pose(yaw=30)
    camera = Camera(width=768, height=768, focal=768 * 100 / 28, distance=100)
    world = view(synthetic.mean, pose, camera).world
    normals = vertex_normals(world, synthetic.triangles)
    texels = texel_map(synthetic.surfaces(), SIZE)
    facing = np.zeros(texels.shape)
    t, b = texels.triangle[texels.covered], texels.barycentric[texels.covered]
    facing[texels.covered] = np.einsum("mk,mk->m", b, normals[synthetic.triangles[t], 2])
    band = texels.covered & (facing > 0.1) & (facing < 0.25)
    dark = texture.copy()
    dark[band] = (0.1, 0.08, 0.06)
    lighting = Lighting(ambient=(1.0,) * 3, lights=(), specular=0.0)
    image, scene = render(synthetic, dark, pose, lighting, size=768)
    maps = extract_texture(image, synthetic, synthetic.mean, scene, size=SIZE)
    # the far side's outline: texels whose mirror the photo saw squarely (the near cheek)
    mirror = mirror_texels(texels, texels.surface_points(synthetic.mean, synthetic.triangles))
    mirror_facing = np.where(mirror >= 0, facing.ravel()[mirror], 0.0)
    seen = band & (facing > 0.15) & (mirror_facing > 0.5) & (maps.visibility > 0)
    assert seen.sum() > 100
    assert np.median(maps.albedo[seen].mean(axis=1)) < 0.1  # 0.13 with the ramp 0.05-0.25


def test_round_trip_keeps_a_sharp_photo_sharp(synthetic):
    """Fine detail (a pixel-scale noise pattern) survives photo -> texture -> re-render with
    the re-render's 2x2 supersampling: 25.1 dB here, 23.0 with a bilinear photo lookup."""
    rng = np.random.default_rng(0)
    detail = np.clip(0.5 + 0.2 * rng.standard_normal((SIZE, SIZE, 3)), 0, 1).astype(np.float32)
    lighting = Lighting(ambient=(1.0,) * 3, lights=(), specular=0.0)
    camera = Camera(width=160, height=160, focal=160 * 100 / 28, distance=100)
    scene = Scene(pose=Pose(yaw=10), camera=camera, lighting=lighting)
    texels = texel_map(synthetic, SIZE)
    photo = make_renderer(synthetic.triangles, texels.corner_uv).render(
        synthetic.mean, scene, texture=detail, background=(0.2, 0.2, 0.2)
    )
    maps = extract_texture(photo.image, synthetic, synthetic.mean, scene, size=SIZE)
    again = make_renderer(synthetic.triangles, maps.texels.corner_uv).render(
        synthetic.mean, scene.replace(lighting=maps.lighting), texture=maps.albedo, supersample=2
    )
    inside = photo.raster.mask & (again.alpha > 0.99)
    assert psnr(again.image, photo.image, inside) >= 24.0


def test_a_small_highlight_is_not_clipped(synthetic):
    """A bright spot (0.4 % of the seen texels) under a fitted light dimmer than the photo's:
    the light is scaled up so that the spot's albedo fits in [0, 1], and the spot re-renders
    as bright as in the photo (letting 0.5 % of the albedo clip rendered it at 0.6, not 0.85)."""
    texels = texel_map(synthetic, SIZE)
    points = texels.surface_points(synthetic.mean, synthetic.triangles)
    texture = np.full((SIZE, SIZE, 3), 0.45, np.float32)
    with np.errstate(invalid="ignore"):
        spot = np.hypot(points[..., 0] - 2.5, points[..., 1] - 1.0) < 0.9
    texture[texels.covered & spot & (points[..., 2] > 5)] = 0.95
    camera = Camera(width=256, height=256, focal=256 * 100 / 28, distance=100)
    scene = Scene(camera=camera, lighting=Lighting(ambient=(0.9,) * 3, lights=(), specular=0.0))
    photo = make_renderer(synthetic.triangles, texels.corner_uv).render(
        synthetic.mean, scene, texture=texture, background=(0.2, 0.2, 0.2)
    )
    fitted = scene.replace(lighting=Lighting(ambient=(0.6,) * 3, lights=(), specular=0.0))
    maps = extract_texture(photo.image, synthetic, synthetic.mean, fitted, size=SIZE)
    again = make_renderer(synthetic.triangles, maps.texels.corner_uv).render(
        synthetic.mean, fitted.replace(lighting=maps.lighting), texture=maps.albedo
    )
    bright = photo.raster.mask & (photo.image[..., 0] > 0.8)
    assert bright.sum() > 20
    assert np.abs(again.image[bright] - photo.image[bright]).mean() < 0.03


def test_creases_the_light_barely_reached_take_their_surroundings_albedo(synthetic):
    """A photo under soft light (ambient 0.45) de-lit by a hard fitted light (ambient 0.05, a
    lamp on the camera axis): wherever the surface turns from the camera the photo is brighter
    than the fitted shading, and photo / shading grows without bound there (23 % of the seen
    texels more than 1.5 times the median albedo, on a uniform skin). Weighted by the shading's
    trust, those texels take the albedo of the better-lit skin around them."""
    texels = texel_map(synthetic, SIZE)
    texture = np.full((SIZE, SIZE, 3), 0.45, np.float32)
    camera = Camera(width=256, height=256, focal=256 * 100 / 28, distance=100)
    soft = Lighting(ambient=(0.45,) * 3, lights=(DirectionalLight(0, 0, (0.5,) * 3),), specular=0.0)
    photo = make_renderer(synthetic.triangles, texels.corner_uv).render(
        synthetic.mean,
        Scene(camera=camera, lighting=soft),
        texture=texture,
        background=(0.2, 0.2, 0.2),
    )
    hard = Lighting(ambient=(0.05,) * 3, lights=(DirectionalLight(0, 0, (0.9,) * 3),), specular=0.0)
    maps = extract_texture(
        photo.image, synthetic, synthetic.mean, Scene(camera=camera, lighting=hard), size=SIZE
    )
    albedo = maps.albedo[maps.visibility > 0].mean(axis=1)
    assert np.mean(albedo > 1.5 * np.median(albedo)) < 0.02


def test_a_hard_light_fitted_right_keeps_the_albedo(synthetic, texture):
    """The trust only blends where the light barely reached: under a hard lamp the fit knows,
    the albedo where the surface faces the lamp is the texture itself."""
    light = DirectionalLight(azimuth=30, elevation=10, intensity=(0.95, 0.95, 0.95))
    lighting = Lighting(ambient=(0.05,) * 3, lights=(light,), specular=0.0)
    image, scene = render(synthetic, texture, Pose(), lighting)  # model space = camera space
    maps = extract_texture(image, synthetic, synthetic.mean, scene, size=SIZE)
    normals = maps.texels.surface_points(
        vertex_normals(synthetic.mean, synthetic.triangles), synthetic.triangles
    )
    with np.errstate(invalid="ignore"):
        facing = (normals @ light_vector(30, 10)) / np.linalg.norm(normals, axis=-1)
    lit = (maps.visibility > 0.5) & (facing > 0.7)
    assert lit.mean() > 0.05
    assert psnr(maps.albedo, texture, lit) >= 30.0


def test_push_pull_fills_smoothly():
    ramp = np.linspace(0, 1, 64, dtype=np.float32)
    image = np.repeat(ramp[None, :, None], 64, axis=0).repeat(3, axis=2)
    known = np.ones((64, 64), np.float32)
    known[20:40, 20:40] = 0
    filled = push_pull(image * known[..., None], known)
    assert np.abs(filled - image)[20:40, 20:40].max() < 0.08
    assert np.allclose(filled[known > 0], image[known > 0], atol=1e-5)


def test_mls_mapping_gives_a_texture(synthetic, texture):
    from faceset.geometry.projection import view

    lighting = Lighting(ambient=(1.0,) * 3, lights=(), specular=0.0)
    image, scene = render(synthetic, texture, Pose(), lighting)
    landmarks = view(synthetic.mean[synthetic.landmarks], scene.pose, scene.camera).xy
    maps = extract_texture(
        image,
        synthetic,
        synthetic.mean,
        scene,
        landmarks=landmarks,
        landmark_vertices=synthetic.landmarks,
        size=SIZE,
        method="mls",
    )
    inside = maps.visibility > 0
    assert inside.sum() > 1000
    assert psnr(maps.texture, texture, inside) >= 20.0


def test_head_region_follows_the_person_not_the_model(synthetic):
    from faceset.geometry.projection import view
    from faceset.texture.segment import head_region

    lighting = Lighting(ambient=(0.6,) * 3, lights=(DirectionalLight(azimuth=20),), specular=0.0)
    camera = Camera(width=256, height=256, focal=256 * 100 / 30, distance=100)
    scene = Scene(camera=camera, lighting=lighting)
    renderer = make_renderer(synthetic.triangles)
    vertices, colours = synthetic.instance()
    rng = np.random.default_rng(0)
    background = np.clip(0.8 + rng.normal(0, 0.03, (256, 256, 3)), 0, 1)  # a pale wall
    out = renderer.render(vertices, scene, colours=colours, background=background)
    truth = out.alpha > 0.5
    # the "fitted" model is 12% wider than the person: its silhouette covers wall too
    wide = renderer.render(vertices * np.array([1.12, 1.05, 1.0]), scene).raster.mask
    landmarks = view(vertices[synthetic.landmarks], scene.pose, camera).xy
    region = head_region((out.image * 255).astype(np.uint8), landmarks, wide)
    iou = (region & truth).sum() / (region | truth).sum()
    assert iou > 0.9, iou
    assert (region & wide & ~truth).sum() < 0.2 * (wide & ~truth).sum()


def test_white_eyes_and_teeth_before_a_pale_wall_are_sampled_not_taken_for_the_wall(
    synthetic, texture
):
    """The round trip of a synthetic head before a pale wall whose eyes and mouth interior
    are the wall's colour (a white sclera, white teeth): the texture rendered back at the
    photo's scene gives those pixels back. Left to GrabCut's colour model they were taken for
    the wall (6 dB there), unseen, and filled from the skin and gums around them: dark teeth
    in every view of a smiling photo."""
    from faceset.geometry.projection import view

    texels = texel_map(synthetic.surfaces(), SIZE)
    size = 384
    camera = Camera(width=size, height=size, focal=size * 100 / 28, distance=100)
    flat = Lighting(ambient=(1.0,) * 3, lights=(), specular=0.0)
    scene = Scene(pose=Pose(yaw=10), camera=camera, lighting=flat)
    renderer = make_renderer(synthetic.triangles, texels.corner_uv)
    rng = np.random.default_rng(0)
    wall = np.clip(0.9 + rng.normal(0, 0.02, (size, size, 3)), 0, 1)
    photo = renderer.render(
        synthetic.mean, scene, texture=texture, supersample=2, background=wall
    ).image
    marks = view(synthetic.mean[synthetic.landmarks], scene.pose, camera).xy
    parts = np.zeros((size, size), np.uint8)
    for polygon in (marks[36:42], marks[42:48], marks[60:68]):  # the eyes, the mouth inside
        cv2.fillPoly(parts, [np.round(polygon).astype(np.int32)], 1)
    parts = cv2.erode(parts, np.ones((3, 3), np.uint8)).astype(bool)
    photo[parts] = wall[parts]
    maps = extract_texture(
        photo, synthetic, synthetic.mean, scene, landmarks=marks, size=SIZE, glasses=False
    )
    back = renderer.render(
        synthetic.mean, scene, texture=maps.texture, supersample=2, background=wall
    ).image
    inner = cv2.erode(parts.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    assert inner.sum() > 300
    assert psnr(back, photo, inner) >= 30.0


def test_glb_export_round_trip(tmp_path, synthetic, texture):
    from faceset.texture.gltf import read_glb, write_glb

    texels = texel_map(synthetic, 64)
    path = write_glb(
        tmp_path / "face.glb",
        synthetic.mean,
        synthetic.triangles,
        texels.corner_uv,
        texture[:64, :64],
    )
    gltf, binary = read_glb(path)
    positions = gltf["accessors"][0]
    assert positions["count"] >= synthetic.n_vertices  # seams split vertices
    assert gltf["accessors"][3]["count"] == 3 * len(synthetic.triangles)
    view = gltf["bufferViews"][0]
    xyz = np.frombuffer(
        binary[view["byteOffset"] : view["byteOffset"] + view["byteLength"]], np.float32
    ).reshape(-1, 3)
    assert np.allclose(xyz.max(axis=0), synthetic.mean.max(axis=0) * 0.01, atol=1e-5)
    png = gltf["bufferViews"][4]
    assert binary[png["byteOffset"] : png["byteOffset"] + 4] == b"\x89PNG"


def two_heads(model, offset=11.0):
    """The model twice, one above the other, both copies on the same UV layout (as ICT's
    eyeballs share theirs with each other and with the face's tile)."""
    from dataclasses import replace

    n = model.n_vertices
    mean = np.concatenate([model.mean - [0, offset, 0], model.mean + [0, offset, 0]])
    return replace(
        model,
        name="two-heads",
        mean=mean,
        shape_basis=np.concatenate([model.shape_basis] * 2, axis=1),
        expression_basis=np.concatenate([model.expression_basis] * 2, axis=1),
        colour_mean=np.concatenate([model.colour_mean, 1.0 - model.colour_mean[:, ::-1]]),
        colour_basis=np.concatenate([model.colour_basis] * 2, axis=1),
        triangles=np.concatenate([model.triangles, model.triangles + n]),
        triangle_uv=np.concatenate([model.triangle_uv] * 2),
        landmarks=None,
        regions={},
    )


def test_atlas_packs_overlapping_charts_into_their_own_tiles(synthetic):
    single = texel_map(synthetic, 64)
    double = texel_map(two_heads(synthetic), 64)
    assert double.tiles == 2 * single.tiles
    t = len(synthetic.triangles)
    first = (double.triangle >= 0) & (double.triangle < t)
    second = double.triangle >= t
    # every triangle of both copies owns texels, as many as it did alone
    assert abs(int(first.sum()) - int(second.sum())) <= 0.01 * first.sum()
    assert abs(int(first.sum()) - int(single.covered.sum())) <= 0.01 * first.sum()
    assert len(np.unique(double.triangle[second])) >= 0.95 * len(np.unique(single.triangle))


def test_round_trip_of_overlapping_charts(synthetic):
    """Two differently coloured copies sharing one UV layout: each re-renders its own colours
    (an atlas that let one copy's texels stand for the other's would swap them)."""
    heads = two_heads(synthetic)
    camera = Camera(width=400, height=400, focal=400 * 100 / 48, distance=100)
    lighting = Lighting(ambient=(0.6,) * 3, lights=(DirectionalLight(azimuth=20),), specular=0.0)
    scene = Scene(camera=camera, lighting=lighting)
    photo = make_renderer(heads.triangles).render(
        heads.mean, scene, colours=heads.colour_mean, background=(0.2, 0.2, 0.2)
    )
    maps = extract_texture(photo.image, heads, heads.mean, scene, size=SIZE)
    again = make_renderer(heads.triangles, maps.texels.corner_uv).render(
        heads.mean, scene.replace(lighting=maps.lighting), texture=maps.albedo
    )
    inside = photo.alpha > 0.99
    assert psnr(again.image, photo.image, inside) >= 30.0


def _extracted_from_a_photo(model, texels, texture, pose: Pose):
    """The texture maps extracted from a flat-lit 256 px photo of ``model``'s mean face painted
    with ``texture`` (on ``texels``' atlas) at ``pose``, with its exact landmarks."""
    from faceset.geometry.projection import view

    lighting = Lighting(ambient=(1.0,) * 3, lights=(), specular=0.0)
    camera = Camera(width=256, height=256, focal=256 * 100 / 30, distance=100)
    scene = Scene(pose=pose, camera=camera, lighting=lighting)
    image = (
        make_renderer(model.triangles, texels.corner_uv)
        .render(model.mean, scene, texture=np.clip(texture, 0, 1), background=(0.9, 0.9, 0.9))
        .image
    )
    landmarks = view(model.mean[model.landmarks], scene.pose, camera).xy
    return extract_texture(
        image,
        model,
        model.mean,
        scene,
        landmarks=landmarks,
        landmark_vertices=model.landmarks,
        size=SIZE,
    )


def test_hair_continues_over_the_unseen_scalp(synthetic):
    """A frontal photo of a head with dark hair above the forehead and over the back: the back
    of the head, unseen, continues the hair; the unseen nape and neck stay skin."""
    from faceset.texture.hair import scalp_and_cheeks

    texels = texel_map(synthetic, SIZE)
    points = texels.surface_points(synthetic.mean, synthetic.triangles)
    y, z = points[..., 1], points[..., 2]
    with np.errstate(invalid="ignore"):
        painted_hair = texels.covered & ((y > 6.5) | ((z < 0) & (y > 3.0)))
    hair, skin = np.float32([0.15, 0.1, 0.07]), np.float32([0.8, 0.6, 0.5])
    rng = np.random.default_rng(0)
    texture = np.where(painted_hair[..., None], hair, skin) + rng.normal(0, 0.02, (SIZE, SIZE, 3))
    maps = _extracted_from_a_photo(synthetic, texels, texture, Pose(pitch=-10))
    unseen = texels.covered & (maps.visibility == 0)
    scalp, _ = scalp_and_cheeks(texels, synthetic, points)
    back_of_head = unseen & scalp & painted_hair
    with np.errstate(invalid="ignore"):
        neck = unseen & ~scalp & ~painted_hair & (y < -4)
    assert back_of_head.sum() > 500 and neck.sum() > 500
    assert np.abs(maps.texture[back_of_head].mean(axis=0) - hair).max() < 0.08
    assert np.abs(maps.texture[neck].mean(axis=0) - skin).max() < 0.08


def test_a_collar_on_the_neck_is_not_painted_onto_the_head(synthetic):
    """A turned photo with a blue collar on the side of the neck and a blue mark on one cheek:
    the collar counts as unseen and the neck takes the skin's colour; the mark, on the face,
    stays (only the neck's non-skin texels are clothing)."""
    from faceset.texture.clothing import neck_texels

    texels = texel_map(synthetic, SIZE)
    points = texels.surface_points(synthetic.mean, synthetic.triangles)
    x, y, z = points[..., 0], points[..., 1], points[..., 2]
    cheek = synthetic.mean[synthetic.landmarks[[2, 30]]].mean(axis=0)  # halfway to the nose
    with np.errstate(invalid="ignore"):
        collar = neck_texels(texels, synthetic, points)
        mark = texels.covered & (np.hypot(x - cheek[0], y - cheek[1]) < 1.0) & (z > 0)
    blue, skin = np.float32([0.1, 0.2, 0.8]), np.float32([0.8, 0.6, 0.5])
    texture = np.where((collar | mark)[..., None], blue, skin)
    texture = texture + np.random.default_rng(0).normal(0, 0.02, (SIZE, SIZE, 3))
    maps = _extracted_from_a_photo(synthetic, texels, texture, Pose(yaw=35))  # a neck side
    seen_collar = collar & (maps.visibility > 0.5)
    seen_mark = mark & (maps.visibility > 0.5)
    assert seen_collar.sum() > 200 and seen_mark.sum() > 20
    assert np.abs(maps.texture[seen_collar].mean(axis=0) - skin).max() < 0.1
    assert np.abs(maps.texture[seen_mark].mean(axis=0) - blue).max() < 0.1
    # over the photo's own frame the collar is the photo's, the mark the model's
    assert np.median(maps.opacity[seen_collar]) < 0.1
    assert np.median(maps.opacity[seen_mark]) > 0.99


def test_opacity_leaves_to_the_photo_what_it_did_not_see_of_the_head(synthetic):
    """A frontal photo: the face and what the photo saw squarely are the model's (opacity 1),
    the unseen back of the head and what it saw only edge-on are the photo frame's (0). A
    turned photo: the hidden cheek (the face) stays opaque, and so does what the photo saw of
    the other side through the mirror."""
    from faceset.texture.fill import mirror_texels
    from faceset.texture.opacity import FACING_FROM, face_texels, neck_fade

    texels = texel_map(synthetic, SIZE)
    points = texels.surface_points(synthetic.mean, synthetic.triangles)
    face = face_texels(texels, synthetic, points)
    core = face & (cv2.erode(face.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0)
    texture = np.broadcast_to(np.float32([0.8, 0.6, 0.5]), (SIZE, SIZE, 3))
    facing = _facing(synthetic, texels, Pose())
    maps = _extracted_from_a_photo(synthetic, texels, texture, Pose())
    outside = texels.covered & (cv2.dilate(face.astype(np.uint8), np.ones((9, 9), np.uint8)) == 0)
    unseen = outside & (maps.visibility == 0)
    fade = neck_fade(texels, synthetic, points)
    squarely = outside & (maps.visibility > 0) & (facing > 0.5)
    low_neck = outside & (maps.visibility > 0) & (fade < 0.2)  # seen, near the neck's border
    squarely &= fade > 0.999  # above the chin
    edge_on = outside & (maps.visibility > 0) & (facing > 0.0) & (facing < FACING_FROM)
    assert core.sum() > 1000 and unseen.sum() > 1000 and squarely.sum() > 300
    assert edge_on.sum() > 50 and low_neck.sum() > 50
    assert maps.opacity[core].min() > 0.999
    assert np.percentile(maps.opacity[unseen], 95) < 0.05
    assert np.percentile(maps.opacity[squarely], 5) > 0.95
    # the neck fades out toward its border: the photo's neck and collar show there
    assert np.percentile(maps.opacity[low_neck], 95) < 0.2
    assert np.all(maps.opacity[texels.covered] <= fade[texels.covered] + 1e-6)
    assert np.median(maps.opacity[edge_on]) < 0.3
    turned = _extracted_from_a_photo(synthetic, texels, texture, Pose(yaw=60))
    assert turned.opacity[core].min() > 0.999  # the hidden cheek too
    mirror = mirror_texels(texels, points)
    turned_facing = _facing(synthetic, texels, Pose(yaw=60)).ravel()
    mirror_facing = np.where(mirror >= 0, turned_facing[np.maximum(mirror, 0)], 0.0)
    through_mirror = outside & (turned.visibility == 0) & (mirror_facing > 0.5) & (fade > 0.999)
    assert through_mirror.sum() > 200
    assert np.percentile(turned.opacity[through_mirror], 10) > 0.9


def test_under_a_given_light_only_the_photos_own_neck_and_hidden_ears_show_through(synthetic):
    """The opacity over the frame relit: the head below the scalp is drawn whole (what the
    photo saw edge-on and what a turned photo saw only through the mirror are the model's,
    unlike over the frame as photographed) but for the neck below the chin where the photo
    itself saw it, which fades out toward the border (the photo's neck shows there); the neck
    near its border that the photo did not see (the room past a narrow neck) stays the
    model's; the scalp is at most its opacity over the frame as photographed (the unseen back
    of the head is the frame's hair)."""
    from faceset.texture.fill import mirror_texels
    from faceset.texture.hair import scalp_and_cheeks
    from faceset.texture.opacity import neck_fade

    texels = texel_map(synthetic, SIZE)
    points = texels.surface_points(synthetic.mean, synthetic.triangles)
    texture = np.broadcast_to(np.float32([0.8, 0.6, 0.5]), (SIZE, SIZE, 3))
    maps = _extracted_from_a_photo(synthetic, texels, texture, Pose())
    fade = neck_fade(texels, synthetic, points)
    covered = texels.covered
    above = covered & (fade > 0.999)
    seen_low = covered & (maps.visibility > 0) & (fade < 0.2)
    seen_low &= cv2.erode(seen_low.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    unseen_low = covered & (maps.visibility == 0) & (fade < 0.2)
    unseen_low &= cv2.erode(unseen_low.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    assert above.sum() > 5000 and seen_low.sum() > 50 and unseen_low.sum() > 50
    scalp, _ = scalp_and_cheeks(texels, synthetic, points)
    off_scalp = cv2.dilate(scalp.astype(np.uint8), np.ones((9, 9), np.uint8)) == 0
    inner_scalp = cv2.erode(scalp.astype(np.uint8), np.ones((9, 9), np.uint8)) > 0
    assert (above & off_scalp).sum() > 3000 and inner_scalp.sum() > 500
    assert maps.lit_opacity[above & off_scalp].min() > 0.999  # no ears nor hair: drawn
    assert np.all(maps.lit_opacity[inner_scalp] <= maps.opacity[inner_scalp] + 1e-5)
    assert (maps.opacity[above] < 0.05).mean() > 0.1  # over the photo, not all of it
    assert np.percentile(maps.lit_opacity[seen_low], 95) < 0.2
    assert np.percentile(maps.lit_opacity[unseen_low], 5) > 0.95
    turned = _extracted_from_a_photo(synthetic, texels, texture, Pose(yaw=60))
    mirror = mirror_texels(texels, points)
    turned_facing = _facing(synthetic, texels, Pose(yaw=60)).ravel()
    mirror_facing = np.where(mirror >= 0, turned_facing[np.maximum(mirror, 0)], 0.0)
    through_mirror = covered & (turned.visibility == 0) & (mirror_facing > 0.5)
    through_mirror &= cv2.erode(through_mirror.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    assert through_mirror.sum() > 200
    assert np.percentile(turned.lit_opacity[through_mirror & off_scalp], 5) > 0.95


def _facing(model, texels, pose: Pose) -> np.ndarray:
    """(H, W) each texel's normal towards a distant camera at ``pose`` (normal z)."""
    from faceset.geometry.projection import view

    camera = Camera(width=256, height=256, focal=256 * 100 / 30, distance=100)
    normals = vertex_normals(view(model.mean, pose, camera).world, model.triangles)
    facing = np.zeros(texels.shape)
    t, b = texels.triangle[texels.covered], texels.barycentric[texels.covered]
    facing[texels.covered] = np.einsum("mk,mk->m", b, normals[model.triangles[t], 2])
    return facing
