"""What ``faceset fit`` draws: the overlay and stages at a display size (the same pixels as at
the photo's resolution where the photo is no larger), the OBJ writer's exact text."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from faceset.fitting import report
from faceset.fitting.pipeline import FitOptions, Fitter
from faceset.geometry.window import ImageWindow
from faceset.image.observation import Observation
from faceset.image.quality import psnr
from faceset.model.obj import read_obj, write_obj

from .synthetic_faces import synthetic_photo


def _fit(model, size: int, seed: int = 4):
    photo = synthetic_photo(model, np.random.default_rng(seed), size=size)
    fitter = Fitter(model, FitOptions(optimizer="lm", shape_modes=10))
    return photo.image, fitter.fit(Observation.given(photo.image, photo.landmarks))


def _full_resolution_overlay(photo, model, result) -> np.ndarray:
    """The overlay drawn at the photo's own resolution, without landmarks."""
    render, alpha = report.render_fit(model.above_chin(), result)
    base = photo.astype(np.float32) / 255.0
    mixed = base * (1 - 0.6 * alpha[..., None]) + 0.6 * render
    return np.clip(mixed * 255, 0, 255).astype(np.uint8)


@pytest.fixture(scope="module")
def small_fit(synthetic):
    return _fit(synthetic, 256)


def test_overlay_of_a_photo_within_the_display_size_is_the_full_resolution_one(
    synthetic, small_fit
):
    photo, result = small_fit
    got = report.overlay(photo, synthetic, result, landmarks=False)
    want = _full_resolution_overlay(photo, synthetic, result)
    assert got.shape == photo.shape
    assert np.array_equal(got, want)
    with_marks = report.overlay(photo, synthetic, result)
    assert (np.abs(with_marks.astype(int) - want).max(axis=2) > 0).sum() > 68  # drawn marks


def test_overlay_leaves_the_photo_under_the_models_neck_as_it_is(synthetic, small_fit):
    """The model's neck (below the chin) is not drawn over the photo: where only the neck
    covers a pixel the overlay is the photo; where the head covers it, it is not."""
    photo, result = small_fit
    got = report.overlay(photo, synthetic, result, landmarks=False)
    _, everything = report.render_fit(synthetic, result)
    _, head = report.render_fit(synthetic.above_chin(), result)
    neck_only = (everything > 0.99) & (head == 0)
    assert neck_only.sum() > 200
    assert np.array_equal(got[neck_only], photo[neck_only])
    on_head = head > 0.99
    assert (got != photo)[on_head].any(axis=1).mean() > 0.9  # the model drawn there


def test_overlay_of_a_large_photo_is_drawn_at_the_display_size(synthetic):
    photo, result = _fit(synthetic, 2048)
    got = report.overlay(photo, synthetic, result, landmarks=False)
    assert got.shape == (report.DISPLAY_SIZE, report.DISPLAY_SIZE, 3)
    full = _full_resolution_overlay(photo, synthetic, result)
    reference = cv2.resize(full, got.shape[1::-1], interpolation=cv2.INTER_AREA)
    # the same picture: the model drawn where the full-resolution one is, edges aside
    assert psnr(got / 255.0, reference / 255.0) > 35.0
    # a window shifted by a pixel of the display is measurably worse: the test can fail
    shifted = np.roll(reference, 2, axis=1)
    assert psnr(got / 255.0, shifted / 255.0) < psnr(got / 255.0, reference / 255.0) - 3


def test_display_window_maps_points_and_camera_alike(synthetic, small_fit):
    _, result = small_fit
    window = ImageWindow(10, 20, 110, 220, 0.5)
    camera = window.camera(result.scene.camera)
    assert (camera.height, camera.width) == window.shape == (100, 50)
    from faceset.geometry.projection import view

    vertices = result.vertices[result.landmark_vertices]
    in_photo = view(vertices, result.pose, result.scene.camera).xy
    in_window = view(vertices, result.pose, camera).xy
    assert np.allclose(window.points(in_photo), in_window, atol=1e-4)


def test_stages_are_panels_of_the_panel_size(synthetic, small_fit):
    photo, result = small_fit
    stages = report.stages_image(photo, synthetic, result)
    size = report.PANEL_SIZE
    assert stages.shape == (size, size * len(result.stages), 3)
    first, last = stages[:, :size], stages[:, -size:]
    assert np.abs(first.astype(int) - last).mean() > 0.5  # the stages differ


def _reference_obj(vertices, triangles, uv, triangle_uv, material_library, material) -> str:
    """The OBJ text written one row at a time (the format the vectorised writer keeps)."""
    lines = [f"mtllib {material_library}"] if material_library else []
    lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in np.asarray(vertices, dtype=float)]
    if uv is not None:
        lines += [f"vt {u:.6f} {v:.6f}" for u, v in np.asarray(uv, dtype=float)]
    if material:
        lines.append(f"usemtl {material}")
    t = np.asarray(triangles) + 1
    if uv is not None:
        tu = np.asarray(triangle_uv) + 1
        lines += [f"f {a}/{p} {b}/{q} {c}/{r}" for (a, b, c), (p, q, r) in zip(t, tu, strict=True)]
    else:
        lines += [f"f {a} {b} {c}" for a, b, c in t]
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("textured", [False, True])
def test_obj_writer_writes_the_row_by_row_text(tmp_path, synthetic, textured):
    rng = np.random.default_rng(0)
    vertices = synthetic.mean + rng.normal(0, 1e-3, synthetic.mean.shape).astype(np.float32)
    uv = synthetic.uv if textured else None
    tuv = synthetic.triangle_uv if textured else None
    lib, mat = ("m.mtl", "face") if textured else (None, None)
    path = write_obj(tmp_path / "m.obj", vertices, synthetic.triangles, uv, tuv, lib, mat)
    want = _reference_obj(vertices, synthetic.triangles, uv, tuv, lib, mat)
    assert path.read_text() == want
    mesh = read_obj(path)
    assert np.allclose(mesh.vertices, vertices, atol=1e-6)
    assert np.array_equal(mesh.polygons[:, :3], synthetic.triangles)  # (padded to quads)


@pytest.mark.parametrize("bands", [1, 7])
def test_fidelity_rerender_of_the_face_window_is_the_whole_photo_render(
    synthetic, small_fit, monkeypatch, bands
):
    """The re-render of the face's window, in one band or in several, is the render of the
    whole photo."""
    from faceset.render import make_renderer
    from faceset.texture import fidelity
    from faceset.texture.extract import extract_texture
    from faceset.texture.fidelity import rerender

    photo, result = small_fit
    maps = extract_texture(photo, synthetic, result.vertices, result.scene, size=128)
    base = photo.astype(np.float32) / 255.0
    if bands > 1:
        window, _ = rerender(synthetic, result.vertices, result.scene, maps, base)
        width, height = window.x1 - window.x0, window.y1 - window.y0
        monkeypatch.setattr(fidelity, "BAND_PIXELS", width * -(-height // bands))
    window, drawn = rerender(synthetic, result.vertices, result.scene, maps, base)
    got = base.copy()
    got[window.y0 : window.y1, window.x0 : window.x1] = drawn
    assert drawn.shape[0] * drawn.shape[1] < 0.5 * base.shape[0] * base.shape[1]  # a window
    whole = make_renderer(synthetic.surfaces().triangles, maps.texels.corner_uv).render(
        result.vertices[synthetic.surface_indices()],
        result.scene.replace(lighting=maps.lighting),
        texture=maps.albedo,
        supersample=2,
        background=base,
    )
    assert got.shape == whole.image.shape
    assert np.abs(got - base).max() > 0.1  # the face is drawn
    assert np.abs(got - whole.image).max() < 1e-4


def test_psnr_in_a_mask_is_exactly_that_of_the_whole_difference():
    """Only the mask's pixels are converted: the same float64 value, bit for bit, as the mean
    over the mask of the whole image's squared difference."""
    rng = np.random.default_rng(5)
    a = rng.random((90, 110, 3)).astype(np.float32)
    b = np.clip(a + rng.normal(0, 0.05, a.shape), 0, 1).astype(np.float32)
    mask = rng.random(a.shape[:2]) < 0.3
    whole = ((a.astype(np.float64) - b.astype(np.float64)) ** 2).mean(axis=2)[mask].mean()
    assert psnr(a, b, mask) == float(10.0 * np.log10(1.0 / whole))
    grey = ((a[..., 0].astype(np.float64) - b[..., 0]) ** 2)[mask].mean()
    assert psnr(a[..., 0], b[..., 0], mask) == float(10.0 * np.log10(1.0 / grey))


def test_fidelity_compares_the_window_as_over_the_whole_photo(synthetic, small_fit):
    """fidelity's PSNR and SSIM on the part of the photo around the re-render and the mask
    are those of the whole re-rendered photo."""
    from faceset.image.face_mask import face_mask
    from faceset.image.quality import ssim
    from faceset.texture.extract import extract_texture
    from faceset.texture.fidelity import fidelity, rerender

    photo, result = small_fit
    maps = extract_texture(photo, synthetic, result.vertices, result.scene, size=128)
    got = fidelity(photo, synthetic, result.vertices, result.scene, maps, result.landmarks)
    base = photo.astype(np.float32) / 255.0
    window, drawn = rerender(synthetic, result.vertices, result.scene, maps, photo)
    whole = base.copy()
    whole[window.y0 : window.y1, window.x0 : window.x1] = drawn
    mask = face_mask(result.landmarks, photo.shape[:2])
    assert got["psnr"] == psnr(whole, base, mask) < 60
    assert got["ssim"] == ssim(whole, base, mask) < 1


def test_ssim_in_a_mask_is_that_of_the_whole_image():
    from faceset.image.quality import ssim

    rng = np.random.default_rng(2)
    a = rng.random((120, 160, 3))
    b = np.clip(a + rng.normal(0, 0.1, a.shape), 0, 1)
    mask = np.zeros(a.shape[:2], bool)
    mask[40:70, 30:100] = True
    mask[10, 150] = True  # near the border: the crop is cut there
    whole = np.mean([_whole_image_ssim_map(a[..., k], b[..., k]) for k in range(3)], axis=0)[
        mask
    ].mean()
    assert ssim(a, b, mask) == pytest.approx(whole, abs=1e-12)
    # without the window's margin the crop's border would change the values (the test bites)
    tight = np.mean(
        [_whole_image_ssim_map(a[40:70, 30:100, k], b[40:70, 30:100, k]) for k in range(3)],
        axis=0,
    ).mean()
    inner = np.mean([_whole_image_ssim_map(a[..., k], b[..., k]) for k in range(3)], axis=0)
    assert abs(tight - inner[40:70, 30:100].mean()) > 1e-4


def _whole_image_ssim_map(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    def blur(v):
        return cv2.GaussianBlur(v, (11, 11), 1.5)

    c1, c2 = 0.01**2, 0.03**2
    mx, my = blur(x), blur(y)
    vx, vy, cxy = blur(x * x) - mx * mx, blur(y * y) - my * my, blur(x * y) - mx * my
    return ((2 * mx * my + c1) * (2 * cxy + c2)) / ((mx**2 + my**2 + c1) * (vx + vy + c2))
