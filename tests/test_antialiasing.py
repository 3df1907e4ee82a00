"""Edge antialiasing (``Renderer.render_batch(..., edge_antialiasing=f)``, spec
``antialiasing: edge``): supersampling's samples at the outline, one sample elsewhere."""

from __future__ import annotations

import numpy as np
import pytest

from faceset.dataset.asset import ASSET_FILE, FaceAsset
from faceset.dataset.chunk import RenderSettings, render_chunk, shrunk_over
from faceset.dataset.make import make_dataset
from faceset.dataset.reader import open_dataset
from faceset.dataset.spec import DatasetSpec
from faceset.dataset.worn_glasses import Layer
from faceset.errors import ParameterError
from faceset.image.io import read_image, to_float, write_image
from faceset.image.landmarks import write_landmarks
from faceset.image.quality import psnr
from faceset.render import backends, downsample, make_renderer, over
from faceset.scene import Camera, DirectionalLight, Lighting, Pose, Scene

from .synthetic_faces import synthetic_photo

EVERY_BACKEND = pytest.mark.parametrize("backend", backends())
# the synthetic scene below, shadows cast, against supersample 4 (the 4 x 4 reference): edge
# antialiasing measured 38.2-43.5 dB a view (supersample 2: 44.7-48.7, one sample: 34.5-39.1)
EDGE_PSNR_BOUND = 37.5
# at the outline's pixels edge antialiasing is supersample 2 (30.8-31.8 dB against the
# reference there), one sample a pixel 19.2-20.4 dB
OUTLINE_GAIN_DB = 8.0


def _scene(synthetic, backend, projection, shadows):
    renderer = make_renderer(synthetic.triangles, synthetic.corner_uv, backend=backend)
    rng = np.random.default_rng(0)  # a texture of 4 x 4 texel blocks: detail inside the face
    texture = np.kron(rng.integers(0, 256, (16, 24, 3)), np.ones((4, 4, 1))).astype(np.uint8)
    camera = Camera(width=64, height=64, focal=260.0, distance=60.0, projection=projection)
    scenes = [
        Scene(
            pose=Pose(yaw=yaw, pitch=pitch),
            camera=camera,
            lighting=Lighting(
                lights=(DirectionalLight(azimuth=azimuth, elevation=15.0),), shadows=shadows
            ),
        )
        for yaw, pitch, azimuth in ((-35.0, 5.0, 40.0), (0.0, -10.0, -30.0), (50.0, 0.0, 70.0))
    ]
    vertices = synthetic.shape()

    def supersampled(factor):
        images, alpha = renderer.render_batch(
            vertices, [s.replace(camera=camera.scaled(factor)) for s in scenes], texture=texture
        )
        return (
            np.stack([downsample(i, factor) for i in images]),
            np.stack([downsample(a, factor) for a in alpha]),
        )

    edge = renderer.render_batch(
        vertices,
        [s.replace(camera=camera.scaled(2)) for s in scenes],
        texture=texture,
        edge_antialiasing=2,
    )
    one = renderer.render_batch(vertices, scenes, texture=texture)
    return supersampled, edge, one


def _over_grey(rendered):
    return np.stack([over(i, a, (0.5, 0.5, 0.5)) for i, a in zip(*rendered, strict=True)])


@EVERY_BACKEND
@pytest.mark.parametrize("projection", ["weak_perspective", "perspective"])
def test_edge_antialiasing_is_supersampling_at_the_outline_and_one_sample_elsewhere(
    synthetic, backend, projection
):
    """Without shadows (whose maps follow the grid's width) every pixel is exactly one of
    the two: the box filter of the fine render where the pixel's centre and its 2 x 2 fine
    samples disagree on coverage, the output grid's own one-sample render elsewhere."""
    supersampled, edge, one = _scene(synthetic, backend, projection, shadows=False)
    fine_image, fine_alpha = supersampled(2)
    inside = (fine_alpha == 1.0) & (one[1] > 0)
    outside = (fine_alpha == 0.0) & (one[1] == 0)
    outline = ~(inside | outside)
    assert outline.sum(axis=(1, 2)).min() > 20 and inside.sum() > 10 * outline.sum()
    want_image = np.where(outline[..., None], fine_image, one[0])
    want_alpha = np.where(outline, fine_alpha, one[1])
    assert edge[0].shape == one[0].shape and edge[1].shape == one[1].shape
    assert np.abs(edge[0] - want_image).max() < 1e-5
    assert np.abs(edge[1] - want_alpha).max() < 1e-6
    # the outline's coverage is fractional, not the one sample's 0 or 1
    assert 0.0 < edge[1][outline].mean() < 1.0 and np.any(edge[1] != one[1])


@pytest.mark.parametrize("projection", ["weak_perspective", "perspective"])
def test_edge_antialiasing_stays_within_the_measured_psnr_of_the_4x_reference(
    synthetic, projection
):
    """Shadows cast, over mid grey, against supersample 4: every view within the measured
    bound, the outline's pixels as good as supersample 2 and far better than one sample a
    pixel (what the image would be without the edge pass)."""
    supersampled, edge, one = _scene(synthetic, "numba", projection, shadows=True)
    reference = supersampled(4)
    twice = supersampled(2)
    ref, ss2, edged, single = (_over_grey(x) for x in (reference, twice, edge, one))
    edge_db = [psnr(a, b) for a, b in zip(edged, ref, strict=True)]
    single_db = [psnr(a, b) for a, b in zip(single, ref, strict=True)]
    assert min(edge_db) >= EDGE_PSNR_BOUND
    assert np.mean(edge_db) > np.mean(single_db) + 2.0
    outline = (twice[1] > 0.0) & (twice[1] < 1.0)
    assert outline.sum() > 60
    at_outline = psnr(edged[outline], ref[outline])
    assert abs(at_outline - psnr(ss2[outline], ref[outline])) < 0.01
    assert at_outline > psnr(single[outline], ref[outline]) + OUTLINE_GAIN_DB


def test_edge_antialiasing_factor_is_checked(synthetic):
    renderer = make_renderer(synthetic.triangles, synthetic.corner_uv)
    scene = Scene(camera=Camera(width=63, height=64, focal=260.0, distance=60.0))
    with pytest.raises(ValueError, match="divide"):
        renderer.render_batch(synthetic.shape(), [scene], edge_antialiasing=2)
    with pytest.raises(ValueError, match="whole number"):
        renderer.render_batch(synthetic.shape(), [scene], edge_antialiasing=0)


def test_the_spec_s_antialiasing_key():
    assert DatasetSpec.parse({}).data["antialiasing"] == "supersample"
    spec = DatasetSpec.parse({"antialiasing": "edge"})
    assert RenderSettings.of(spec).antialiasing == "edge"
    for bad, words in (
        ({"antialiasing": "fxaa"}, "antialiasing must be one of supersample, edge"),
        ({"antialiasing": "edge", "supersample": 1}, "needs supersample 2 or more"),
    ):
        with pytest.raises(ParameterError, match=words) as error:
            DatasetSpec.parse(bad)
        assert "\n" not in str(error.value)


def test_a_fine_layer_over_a_coarse_image_is_the_box_filter_of_its_fine_composite():
    """shrunk_over (the worn glasses over an edge-antialiased render): on an image constant
    over each pixel's fine samples, the box filter of Layer.over on the fine grid."""
    rng = np.random.default_rng(1)
    shown = rng.random((16, 16)) < 0.4
    layer = Layer(
        shown,
        rng.random((int(shown.sum()), 3)).astype(np.float32),
        rng.random(int(shown.sum())).astype(np.float32),
    )
    image = rng.random((8, 8, 3)).astype(np.float32)
    alpha = np.ones((8, 8), np.float32)
    fine_image = np.kron(image, np.ones((2, 2, 1), np.float32))
    fine_alpha = np.ones((16, 16), np.float32)
    layer.over(fine_image, fine_alpha)
    shrunk_over(layer, image, alpha, 2)
    assert np.abs(image - downsample(fine_image, 2)).max() < 1e-6
    assert np.array_equal(alpha, np.ones((8, 8), np.float32))


def test_make_with_edge_antialiasing_labels_as_supersampling_and_looks_alike(tmp_path, synthetic):
    """render_chunk of the same views both ways: the label rows the same to the bit (the
    z-buffer the landmarks are tested against stays on the fine grid), the images close to
    the supersampled ones but not equal to them (37.8-42.6 dB), and closer than one sample a
    pixel is (31.3-35.1 dB)."""
    rng = np.random.default_rng(3)
    photo = synthetic_photo(synthetic, rng, size=256, pose=Pose(yaw=4.0, pitch=-2.0))
    write_image(tmp_path / "ada.png", photo.image)
    write_landmarks(tmp_path / "ada.pts", photo.landmarks)
    small = {
        "size": 48,
        "poses": {"yaw": [-30, 0, 30], "pitch": 0},
        "lights": {"azimuth": [0, 45], "elevation": 0},
        "fit": {"optimizer": "lm", "shape_modes": 10, "texture_size": 128},
        "model": "synthetic",
        "fits": 1,
    }
    spec = DatasetSpec.parse(small)
    make_dataset(tmp_path / "ada.png", tmp_path / "out", spec, synthetic, quiet=True)
    asset = FaceAsset.load(open_dataset(tmp_path / "out").fit_folder("ada") / ASSET_FILE)
    views = list(enumerate(spec.views()))
    results = {
        name: render_chunk(asset, views, RenderSettings.of(DatasetSpec.parse({**small, **extra})))
        for name, extra in (
            ("supersample", {}),
            ("edge", {"antialiasing": "edge"}),
            ("one", {"supersample": 1}),
        )
    }
    assert results["edge"].rows == results["supersample"].rows
    names = sorted(results["supersample"].files)
    assert names == sorted(results["edge"].files) and len(names) == len(views)

    def decoded(name, which):
        path = tmp_path / f"{which}.png"
        path.write_bytes(results[which].files[name])
        return to_float(read_image(path))

    for name in names:
        ss, edge, one = (decoded(name, w) for w in ("supersample", "edge", "one"))
        assert not np.array_equal(edge, ss)
        assert psnr(edge, ss) > 33.0
        assert psnr(edge, ss) > psnr(one, ss) + 1.5
