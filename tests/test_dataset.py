"""faceset make: specs and views, the dataset on disk, labels, resume and engines (on the
synthetic model, with hand-made landmarks beside the photo, so no detector is needed)."""

from __future__ import annotations

import csv
import dataclasses
import json
import shutil
from pathlib import Path

import cv2
import numpy as np
import pyarrow.parquet as pq
import pytest
import yaml

from faceset import reconstruct as rc
from faceset.cli import main
from faceset.dataset import make as make_module
from faceset.dataset.asset import ASSET_FILE, ASSET_FORMAT, FaceAsset
from faceset.dataset.background import outline_normals, relit, removed_region
from faceset.dataset.chunk import LAMP_AMBIENT_SHARE, RenderSettings, render_chunk
from faceset.dataset.make import make_dataset
from faceset.dataset.spec import DatasetSpec
from faceset.dataset.views import Expression, View, read_views_csv, view_from_row, view_to_row
from faceset.errors import FacesetError, ParameterError
from faceset.fitting.pipeline import FitOptions, Fitter
from faceset.image.io import read_image, write_image
from faceset.image.landmarks import read_landmarks, write_landmarks
from faceset.image.observation import Observation
from faceset.scene import DirectionalLight, Lighting, Pose

from .synthetic_faces import synthetic_photo

SMALL = {
    "size": 48,
    "poses": {"yaw": [-20, 0, 20], "pitch": 0},
    "lights": {"azimuth": [0, 30], "elevation": 0},
    "expressions": ["neutral", "smile"],
    "fit": {"optimizer": "lm", "shape_modes": 10, "texture_size": 128},
    "model": "synthetic",
    "fits": 1,
}


# -- spec and views ---------------------------------------------------------------------------


def test_default_spec_follows_the_paper():
    views = DatasetSpec.parse().views()
    assert len(views) == 7 * 3 * 5 * 3  # yaw -30..30/10, pitch -10..10/10, lights 5 x 3
    assert sorted({v.yaw for v in views}) == [-30, -20, -10, 0, 10, 20, 30]
    assert sorted({v.pitch for v in views}) == [-10, 0, 10]
    assert sorted({v.light_azimuth for v in views}) == [-60, -30, 0, 30, 60]
    assert sorted({v.light_elevation for v in views}) == [-30, 0, 30]
    assert {v.expression.name for v in views} == {"neutral"}


def test_the_defaults_carry_what_makes_good_images_of_a_photo():
    """What validate used to set for itself is the default (docs/dataset.md, "Defaults"):
    the frame decided from the photo, the glasses as the photo shows them, three fits, and
    shadows and a relit frame only under a light the spec gives."""
    d = DatasetSpec.parse().data
    assert d["framing"] == "auto" and d["glasses"] == "worn" and d["fits"] == 3
    assert d["lights"]["shadows"] == "auto" and d["background"]["relit"] == "auto"
    assert d["poses"]["relative"] is False and d["lights"]["relative"] is False
    settings = RenderSettings.of(DatasetSpec.parse())
    photographed, given = View(yaw=20.0), View(yaw=20.0, light_azimuth=30.0, light_elevation=0.0)
    assert photographed.as_photographed and not given.as_photographed
    assert not settings.shadows_for(photographed) and settings.shadows_for(given)
    assert not settings.relit_for(photographed) and settings.relit_for(given)
    # a grid or random range of null lights: every view lit as photographed
    spec = DatasetSpec.parse(
        {"lights": {"azimuth": None, "elevation": None}, "random": {"count": 3, "azimuth": None}}
    )
    assert all(v.as_photographed for v in spec.views()) and len(spec.views()) == 21 + 3
    one = DatasetSpec.parse({"lights": {"azimuth": None, "elevation": 20}}).views()
    assert {(v.light_azimuth, v.light_elevation) for v in one} == {(0.0, 20.0)}  # a given light


@pytest.mark.parametrize(
    "data, message",
    [
        ({"sise": 64}, "unknown key 'sise'"),
        ({"poses": {"yaw": {"min": 10, "max": -10, "step": 5}}}, "below min"),
        ({"poses": {"yaw": {"min": -10, "max": 10, "step": 0}}}, "step must be positive"),
        ({"poses": {"yaww": 3}}, "unknown key 'poses.yaww'"),
        ({"poses": {"yaw": 120}}, "within +-90"),
        ({"lights": {"elevation": [100]}}, "elevation"),
        ({"size": 8}, "size must be in"),
        ({"format": "gif"}, "format must be one of"),
        ({"expressions": ["grin"]}, "unknown expression 'grin'"),
        ({"expressions": ["smile", "smile"]}, "distinct"),
        ({"random": {"count": 5, "yaw": [10, -10]}}, "below low"),
        ({"jitter": {"count": 2, "degrees": 90}}, "jitter.degrees"),
        ({"background": {"type": "folder", "folder": "/no/such/dir"}}, "not a folder"),
        ({"background": {"colour": [2, 0, 0]}}, "background.colour"),
        ({"degrade": {"jpeg": [0, 50]}}, "degrade.jpeg"),
        ({"outputs": ["depth", "albedo"]}, "outputs must be one of"),
        ({"fit": {"optimiser": "lm"}}, "spec: fit"),
        ({"fit": {"optimizer": "sgd"}}, "--optimizer"),
        ({"lights": {"shadows": "yes"}}, "lights.shadows must be true, false or auto"),
        ({"lights": {"ambient_share": 1.5}}, "lights.ambient_share must be a number in"),
        ({"lights": {"relative": 1}}, "lights.relative must be true or false"),
        ({"lights": {"specular": "shiny"}}, "lights.specular must be a number in"),
        ({"lights": {"specular": -0.1}}, "lights.specular must be a number in"),
        ({"lights": {"specular": True}}, "lights.specular must be a number in"),
        ({"background": {"relit": "yes"}}, "background.relit must be true, false or auto"),
        ({"framing": "tight"}, "framing must be a number in .1, 10., 'photo' or 'auto'"),
        ({"background": {"type": "colour", "relit": True}}, "needs background.type photo"),
    ],
)
def test_spec_errors_name_the_problem(data, message):
    with pytest.raises(ParameterError, match=message.replace("+", r"\+")):
        DatasetSpec.parse(data)


def test_spec_file_round_trip(tmp_path):
    data = {**SMALL, "random": {"count": 5}, "jitter": {"count": 2, "degrees": 3}}
    path = tmp_path / "spec.yaml"
    path.write_text(yaml.safe_dump(data))
    spec = DatasetSpec.load(path)
    again = DatasetSpec.parse(yaml.safe_load(spec.to_yaml()))
    assert again.views() == spec.views()
    (tmp_path / "bad.yaml").write_text("size: [1, 2\n")
    with pytest.raises(ParameterError, match="does not parse"):
        DatasetSpec.load(tmp_path / "bad.yaml")
    (tmp_path / "spec.json").write_text(json.dumps({"size": 64}))
    assert DatasetSpec.load(tmp_path / "spec.json").data["size"] == 64


def test_counts_of_grid_random_jitter_and_expressions():
    spec = DatasetSpec.parse(
        {**SMALL, "random": {"count": 4}, "jitter": {"count": 2, "degrees": 3}}
    )
    views = spec.views()
    base = 3 * 2 + 4
    assert len(views) == base * 3 * 2  # each base view + 2 jittered, under 2 expressions
    jitter = [v for v in views if v.kind == "jitter"]
    assert len(jitter) == base * 2 * 2
    bases = [v for v in views if v.kind != "jitter"]
    for v in jitter:
        centre = [b for b in bases if b.kind != "jitter"][v.group * 2]
        assert abs(v.yaw - centre.yaw) <= 3 and abs(v.pitch - centre.pitch) <= 3
    randoms = [v for v in views if v.kind == "random"]
    assert all(-30 <= v.yaw <= 30 and -10 <= v.pitch <= 10 for v in randoms)
    # the same seed gives the same views, another seed others
    assert DatasetSpec.parse(spec.data).views() == views
    other = DatasetSpec.parse({**spec.data, "seed": 1}).views()
    assert [v.yaw for v in other if v.kind == "random"] != [v.yaw for v in randoms]


def test_expressions_presets_scaled_and_custom():
    assert dict(Expression.parse("smile").weights) == {"mouthSmile_L": 0.8, "mouthSmile_R": 0.8}
    assert dict(Expression.parse("smile:0.5").weights) == {"mouthSmile_L": 0.4, "mouthSmile_R": 0.4}
    assert Expression.parse("jawOpen:0.7").weights == (("jawOpen", 0.7),)
    custom = Expression.parse({"name": "half", "weights": {"jawOpen": 0.3}})
    assert custom.name == "half" and custom.weights == (("jawOpen", 0.3),)
    with pytest.raises(ParameterError, match="eyeBlink_L"):
        Expression.parse("blink").check(("jawOpen", "mouthSmile_L"))
    photo = Expression.parse("photo")
    assert photo.photographed and photo.name == "photo" and photo.weights == ()
    assert not Expression.parse("neutral").photographed
    with pytest.raises(ParameterError, match="takes no weight"):
        Expression.parse("photo:0.5")
    assert view_from_row(view_to_row(View(expression=photo))).expression == photo


def test_controlled_views_csv(tmp_path):
    path = tmp_path / "views.csv"
    path.write_text(
        "yaw,pitch,light_azimuth,light_elevation,ambient,expression\n"
        "15,-5,20,10,0.3,smile\n-45,0,-60,0,,\n"
    )
    views = read_views_csv(path)
    assert views[0] == View(
        15, -5, 0, 20, 10, ambient=0.3, expression=Expression.parse("smile"), kind="controlled"
    )
    assert views[1].yaw == -45 and views[1].ambient is None
    spec = DatasetSpec.parse().with_views(views)
    assert spec.views() == views  # replaces the grid; survives the saved form
    assert DatasetSpec.parse(yaml.safe_load(spec.to_yaml())).views() == views
    path.write_text("yaw,pitch\nleft,0\n")
    with pytest.raises(ParameterError, match="views.csv row 2: yaw"):
        read_views_csv(path)
    path.write_text("yaw\n95\n")
    with pytest.raises(ParameterError, match="row 2"):
        read_views_csv(path)


# -- the dataset on disk ------------------------------------------------------------------------


@pytest.fixture(scope="module")
def photo_dir(tmp_path_factory, synthetic):
    """A synthetic frontal photo with its landmarks beside it."""
    folder = tmp_path_factory.mktemp("photos")
    rng = np.random.default_rng(3)
    photo = synthetic_photo(synthetic, rng, size=256, pose=Pose(yaw=4.0, pitch=-2.0))
    write_image(folder / "ada.png", photo.image)
    write_landmarks(folder / "ada.pts", photo.landmarks)
    return folder


@pytest.fixture(scope="module")
def made(tmp_path_factory, photo_dir, synthetic):
    out = tmp_path_factory.mktemp("made") / "out"
    spec = DatasetSpec.parse({**SMALL, "outputs": ["mask", "depth", "normals"]})
    report = make_dataset(photo_dir / "ada.png", out, spec, synthetic, quiet=True)
    return out, report


def _metadata(out: Path) -> list[dict]:
    """images/metadata.csv, its file names relative to OUT (the manifest's)."""
    with open(out / "images/metadata.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    return [{**r, "file_name": f"images/{r['file_name']}"} for r in rows]


def test_layout_counts_and_labels(made):
    out, report = made
    assert report.images == report.rendered == 12
    # a spec without expression "photo" keeps the assets' keys of before it existed
    assert "photographed" not in json.loads((out / "fits/ada/make.json").read_text())
    rows = _metadata(out)
    assert [r["file_name"] for r in rows] == [f"images/ada/{i:06d}.png" for i in range(12)]
    assert list(rows[0]) == [
        "file_name",
        "identity",
        "yaw",
        "pitch",
        "roll",
        "light_azimuth",
        "light_elevation",
        "expression",
        "source",
        "seed",
    ]
    assert {float(r["yaw"]) for r in rows} == {-20.0, 0.0, 20.0}
    assert {r["expression"] for r in rows} == {"neutral", "smile"}
    assert {r["identity"] for r in rows} == {"ada"} and rows[0]["source"] == "ada.png"
    for r in rows:
        image = read_image(out / r["file_name"])
        assert image.shape == (48, 48, 3)
    manifest = pq.read_table(out / "manifest.parquet").to_pylist()
    assert [m["file_name"] for m in manifest] == [r["file_name"] for r in rows]
    assert all(np.shape(m["landmarks"]) == (68, 2) and len(m["face_box"]) == 4 for m in manifest)
    for name in ("mask_file", "depth_file", "normals_file"):
        assert (out / manifest[0][name]).is_file()
    for path in (
        "spec.yaml",
        "views.png",
        "contact_sheet.png",
        "contact_sheet.html",
        "fits/ada/fit.json",
        "fits/ada/face_asset.npz",
    ):
        assert (out / path).is_file(), path
    # torchvision's ImageFolder layout: one folder per identity, images only (and the
    # imagefolder metadata beside them)
    assert sorted(p.name for p in (out / "images").iterdir()) == ["ada", "metadata.csv"]


def test_labels_agree_with_the_render(made, synthetic):
    """The yaw a fit recovers from a render's own landmarks is its yaw label, and the mask,
    the face box and the landmarks lie on the rendered head."""
    out, _ = made
    manifest = pq.read_table(out / "manifest.parquet").to_pylist()
    fitter = Fitter(synthetic, FitOptions(optimizer="lm", shape_modes=10))
    for m in manifest:
        if m["light_azimuth"] != 0 or m["expression"] != "neutral":
            continue
        marks = np.array(m["landmarks"]).reshape(68, 2)
        image = read_image(out / m["file_name"])
        result = fitter.fit(Observation.given(image, marks))
        assert abs(result.pose.yaw - m["yaw"]) < 3.0, (m["yaw"], result.pose.yaw)
        mask = read_image(out / m["mask_file"])[..., 0] > 127
        mask = cv2.dilate(mask.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0  # outline points
        inside = mask[
            np.clip(marks[:, 1].round().astype(int), 0, 47),
            np.clip(marks[:, 0].round().astype(int), 0, 47),
        ]
        assert inside.mean() > 0.9
        x, y, w, h = m["face_box"]
        assert x > 0 and x + w < 48 and y > 0 and y + h < 48
    # turned heads: the receding jaw points lie on the outline, not inside the cheek
    turned = next(m for m in manifest if m["yaw"] == 20 and m["expression"] == "neutral")
    frontal = next(m for m in manifest if m["yaw"] == 0 and m["expression"] == "neutral")
    for m in (turned, frontal):
        marks = np.array(m["landmarks"]).reshape(68, 2)
        mask = read_image(out / m["mask_file"])[..., 0] > 127
        x, y = marks[3].round().astype(int)
        assert mask[y, max(x - 2, 0)] == 0 or x < 2, "jaw point 3 is not on the outline"


def test_the_photographed_expression_is_the_fitted_face(tmp_path, synthetic, made):
    """Expression ``photo`` renders the face as fitted, expression and all: its mesh is the
    fit's, its label the fitted weights, and at the photo's own pose and frame its landmarks
    are the fit's reprojected ones. The neutral face closes the mouth the photo opened (the
    fit's prior holds the jaw well below the photo's 1.0)."""
    rng = np.random.default_rng(5)
    jaw = np.zeros(synthetic.n_expressions, np.float32)
    jaw[synthetic.expression_names.index("jawOpen")] = 1.0
    photo = synthetic_photo(synthetic, rng, size=128, pose=Pose(yaw=0.0, pitch=0.0), expression=jaw)
    folder = tmp_path / "photos"
    folder.mkdir()
    write_image(folder / "ada.png", photo.image)
    write_landmarks(folder / "ada.pts", photo.landmarks)
    spec = DatasetSpec.parse(
        {
            **SMALL,
            "size": 128,
            "framing": "photo",
            "poses": {"yaw": 0, "pitch": 0, "relative": True},
            "lights": {"azimuth": 0, "elevation": 0},
            "expressions": ["neutral", "photo"],
        }
    )
    out = tmp_path / "out"
    make_dataset(folder / "ada.png", out, spec, synthetic, quiet=True)
    asset = FaceAsset.load(out / "fits/ada" / ASSET_FILE)
    fitted = np.load(out / "fits/ada/fit.npz")
    assert np.allclose(asset.vertices(photographed=True), fitted["vertices"], atol=1e-4)
    rows = {r["expression"]: r for r in pq.read_table(out / "manifest.parquet").to_pylist()}
    weights = {w["key"]: w["value"] for w in rows["photo"]["expression_weights"]}
    fit_scene = json.loads((out / "fits/ada/fit.json").read_text())["scene"]
    fitted_weights = fit_scene["coefficients"]["expression"]
    assert weights == pytest.approx(
        {
            name: round(w, 4)
            for name, w in zip(synthetic.expression_names, fitted_weights, strict=False)
            if w
        },
        abs=1e-6,  # float32
    )
    assert weights["jawOpen"] > 0.1
    assert rows["neutral"]["expression_weights"] == []
    marks = {k: np.reshape(r["landmarks"], (68, 2)) for k, r in rows.items()}
    reprojected = fitted["reprojected"]
    assert np.abs(marks["photo"] - reprojected).max() < 0.01
    assert np.abs(marks["neutral"] - reprojected).max() > 0.3  # the mouth closed
    assert json.loads((out / "fits/ada/make.json").read_text())["photographed"] is True
    # an asset made for a spec without "photo" has no fitted expression to render
    with pytest.raises(FacesetError, match="no photographed expression"):
        FaceAsset.load(made[0] / "fits/ada" / ASSET_FILE).vertices(photographed=True)


def test_expression_changes_the_mouth(made):
    out, _ = made
    rows = pq.read_table(out / "manifest.parquet").to_pylist()
    neutral = next(r for r in rows if r["expression"] == "neutral" and r["yaw"] == 0)
    smile = next(
        r
        for r in rows
        if r["expression"] == "smile"
        and r["yaw"] == 0
        and r["light_azimuth"] == neutral["light_azimuth"]
    )
    a = read_image(out / neutral["file_name"]).astype(float)
    b = read_image(out / smile["file_name"]).astype(float)
    diff = np.abs(a - b).sum(axis=2)
    assert diff.max() > 10 and diff[:16].max() < 3  # the mouth moved, not the top of the head
    width = [
        np.linalg.norm(np.subtract(*np.reshape(r["landmarks"], (68, 2))[[48, 54]]))
        for r in (neutral, smile)
    ]
    assert width[1] > width[0] + 0.5  # the mouth corners move apart


def test_shadows_darken_only_where_the_light_is_blocked(made):
    """lights.shadows: a side light casts shadows (some pixels darker, none brighter); a light
    from the camera's direction casts none that the camera can see (but along occluding
    edges, where the map's filter over the penumbra mixes in the occluder)."""
    out, _ = made
    asset = FaceAsset.load(next((out / "fits").rglob(ASSET_FILE)))
    base = RenderSettings(size=96, supersample=1, background="colour")
    shadowed = dataclasses.replace(base, shadows=True)

    def pixels(settings, azimuth):
        view = View(yaw=20.0, light_azimuth=azimuth, ambient=0.1, intensity=1.0)
        name, data = next(iter(render_chunk(asset, [(0, view)], settings).files.items()))
        return cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR).astype(int)

    side = pixels(shadowed, 75.0) - pixels(base, 75.0)
    assert (side < -10).any(axis=2).sum() > 20 and side.max() <= 1
    frontal = pixels(shadowed, 0.0) - pixels(base, 0.0)
    # only the filtered edges of the shadow map (the penumbra's width) can differ: a handful
    assert (np.abs(frontal).max(axis=2) > 2).mean() < 0.004


def test_a_given_light_is_one_lamp_and_the_photos_light_keeps_the_fitted_split(made):
    """lights.ambient_share auto (the default): a view with a given light gets ambient
    LAMP_AMBIENT_SHARE T and directional (1 - LAMP_AMBIENT_SHARE) T, T the fitted sum; a
    view lit as photographed renders exactly as with the fitted split (null)."""
    out, _ = made
    asset = FaceAsset.load(next((out / "fits").rglob(ASSET_FILE)))
    fitted = asset.lighting
    total = float(np.mean(np.add(fitted.ambient, fitted.lights[0].intensity)))
    settings = RenderSettings(size=64, supersample=1, background="colour")
    assert settings.ambient_share == "auto"
    lit, as_photographed = View(light_azimuth=45.0), View()
    result = render_chunk(asset, [(0, lit), (1, as_photographed)], settings)
    assert result.rows[0]["ambient"] == pytest.approx(LAMP_AMBIENT_SHARE * total, rel=1e-6)
    assert result.rows[0]["intensity"] == pytest.approx((1 - LAMP_AMBIENT_SHARE) * total, rel=1e-6)
    assert result.rows[1]["ambient"] == pytest.approx(float(np.mean(fitted.ambient)), rel=1e-6)
    fitted_split = render_chunk(
        asset, [(1, as_photographed)], dataclasses.replace(settings, ambient_share=None)
    )
    assert list(fitted_split.files.values())[0] == list(result.files.values())[1]
    assert abs(LAMP_AMBIENT_SHARE - float(np.mean(fitted.ambient)) / total) > 0.05


def test_ambient_share_redivides_the_fitted_light_and_keeps_the_exposure(made):
    """lights.ambient_share s: ambient s T, directional (1 - s) T with T the fitted sum; a
    side light then leaves the far cheek darker the harder the light, while a surface facing
    the light keeps its brightness."""
    out, _ = made
    asset = FaceAsset.load(next((out / "fits").rglob(ASSET_FILE)))
    fitted = asset.lighting
    total = np.add(fitted.ambient, fitted.lights[0].intensity)
    base = RenderSettings(size=96, supersample=1, background="colour")

    def render(share, azimuth):
        settings = dataclasses.replace(base, ambient_share=share)
        result = render_chunk(asset, [(0, View(light_azimuth=azimuth))], settings)
        data = next(iter(result.files.values()))
        image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR).astype(float)
        return image, result.rows[0]

    hard, row = render(0.0, 60.0)
    assert row["ambient"] == pytest.approx(0.0) and row["intensity"] == pytest.approx(
        float(np.mean(total)), rel=1e-6
    )
    soft, row = render(0.9, 60.0)
    assert row["ambient"] == pytest.approx(0.9 * float(np.mean(total)), rel=1e-6)
    face = np.abs(hard - soft).sum(axis=2) > 0
    # the light from the subject's left (image right): the image-left half turns away
    left, right = face[:, :48], face[:, 48:]
    assert left.any() and right.any()
    far = (hard[:, :48].sum(axis=2)[left].mean(), soft[:, :48].sum(axis=2)[left].mean())
    assert far[0] < far[1] - 30  # hard light: the far side much darker
    frontal_hard, _ = render(0.0, 0.0)
    frontal_soft, _ = render(0.9, 0.0)
    # per pixel hard / soft = (n . l) / (0.9 + 0.1 n . l): never above 1, 1 where the skin
    # faces the light (the same brightness under both splits), while the mean darkens with
    # the hard light's cosine falloff
    lit = (np.abs(frontal_hard - frontal_soft).sum(axis=2) > 0) & (frontal_soft.max(axis=2) < 250)
    hard, soft = frontal_hard.sum(axis=2)[lit], frontal_soft.sum(axis=2)[lit]
    assert np.all(hard <= soft + 3) and (hard / soft).max() > 0.95
    assert hard.mean() < soft.mean() - 30


def test_the_views_are_matte_unless_the_spec_keeps_the_fitted_specular_lobe(made):
    """lights.specular: 0 (the default) renders without eq 3.7's specular term, "fitted"
    keeps the fit's K_s and n, a number sets K_s; the highlight only ever adds light."""
    out, _ = made
    asset = FaceAsset.load(next((out / "fits").rglob(ASSET_FILE)))

    def lit(specular):  # the asset with this fitted K_s and a broad lobe, n = 5
        lighting = asset.lighting.replace(specular=specular, shininess=5.0)
        return dataclasses.replace(asset, scene=asset.scene.replace(lighting=lighting))

    shiny, dull = lit(0.5), lit(0.0)
    base = RenderSettings(size=64, supersample=1, background="colour")

    def render(asset, settings):
        data = next(iter(render_chunk(asset, [(0, View(yaw=10.0))], settings).files.values()))
        return cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR).astype(int)

    assert RenderSettings.of(DatasetSpec.parse(SMALL)).specular == 0.0
    fitted = DatasetSpec.parse({**SMALL, "lights": {**SMALL["lights"], "specular": "fitted"}})
    assert RenderSettings.of(fitted).specular is None
    matte, kept = render(shiny, base), render(shiny, dataclasses.replace(base, specular=None))
    assert np.array_equal(matte, render(dull, base))
    highlight = kept - matte
    assert highlight.min() >= -1 and (highlight.max(axis=2) > 5).sum() > 10 and highlight.max() > 15
    assert np.array_equal(render(dull, dataclasses.replace(base, specular=0.5)), kept)


def test_relative_light_offsets_the_fitted_light_and_labels_the_direction_used(made):
    out, _ = made
    asset = FaceAsset.load(next((out / "fits").rglob(ASSET_FILE)))
    fitted = asset.lighting.lights[0]
    base = RenderSettings(size=64, supersample=1, background="colour")

    def render(settings, view):
        result = render_chunk(asset, [(0, view)], settings)
        return next(iter(result.files.values())), result.rows[0]

    relative = dataclasses.replace(base, relative_light=True)
    image, row = render(relative, View(yaw=20.0, light_elevation=-5.0))
    assert row["light_azimuth"] == pytest.approx(fitted.azimuth)
    assert row["light_elevation"] == pytest.approx(fitted.elevation - 5.0)
    same, _ = render(
        base, View(yaw=20.0, light_azimuth=fitted.azimuth, light_elevation=fitted.elevation - 5.0)
    )
    assert image == same
    frontal, row = render(base, View(yaw=20.0, light_azimuth=0.0, light_elevation=0.0))
    assert row["light_azimuth"] == 0.0 and frontal != image


def test_a_view_without_a_light_is_lit_by_the_fitted_light(made, tmp_path):
    """A controlled row without light columns renders as the fitted light, given explicitly
    with the fitted split of ambient and directional light, renders it (and is labelled with
    its direction), not as the camera direction does; under the defaults it casts no shadow
    map of its own (the photo's are in the texture)."""
    out, _ = made
    asset = FaceAsset.load(next((out / "fits").rglob(ASSET_FILE)))
    fitted = asset.lighting.lights[0]
    assert abs(fitted.azimuth) + abs(fitted.elevation) > 5  # the camera direction differs
    (tmp_path / "views.csv").write_text("yaw,pitch\n20,0\n")
    (row_view,) = read_views_csv(tmp_path / "views.csv")
    assert row_view.as_photographed
    settings = RenderSettings.of(DatasetSpec.parse({**SMALL, "background": {"type": "colour"}}))
    unlit = dataclasses.replace(settings, shadows=False, ambient_share=None)

    def render(settings, view):
        result = render_chunk(asset, [(0, view)], settings)
        data = next(iter(result.files.values()))
        return cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR), result.rows[0]

    default, row = render(settings, row_view)
    given = View(yaw=20.0, light_azimuth=fitted.azimuth, light_elevation=fitted.elevation)
    explicit, _ = render(unlit, given)
    assert row["light_azimuth"] == pytest.approx(fitted.azimuth)
    assert row["light_elevation"] == pytest.approx(fitted.elevation)
    np.testing.assert_array_equal(default, explicit)
    camera, _ = render(unlit, View(yaw=20.0, light_azimuth=0.0, light_elevation=0.0))
    assert np.abs(camera.astype(int) - default.astype(int)).mean() > 1.0


def test_relative_pose_offsets_the_fitted_pose_and_labels_the_pose_used(made):
    """With ``poses.relative`` a view's angles are added to the fitted pose (a light
    experiment's images keep the photo's pose): (0, 0, 0) renders the photo's own pose, the
    same image as that pose asked for absolutely, and the labels and landmarks say so."""
    out, _ = made
    asset = FaceAsset.load(next((out / "fits").rglob(ASSET_FILE)))
    fitted = asset.pose
    assert abs(fitted.yaw) + abs(fitted.pitch) > 1.0  # the test photo is not at (0, 0)
    base = RenderSettings(size=64, supersample=1, background="colour")

    def render(settings, view):
        result = render_chunk(asset, [(0, view)], settings)
        return next(iter(result.files.values())), result.rows[0]

    relative = dataclasses.replace(base, relative_pose=True)
    image, row = render(relative, View(pitch=5.0))
    assert (row["yaw"], row["pitch"], row["roll"]) == pytest.approx(
        (fitted.yaw, fitted.pitch + 5.0, fitted.roll)
    )
    same, same_row = render(base, View(yaw=fitted.yaw, pitch=fitted.pitch + 5.0, roll=fitted.roll))
    assert image == same and same_row["landmarks"] == row["landmarks"]
    frontal, row = render(base, View(pitch=5.0))
    assert row["yaw"] == 0.0 and frontal != image
    with pytest.raises(ParameterError, match="poses.relative must be true or false"):
        DatasetSpec.parse({"poses": {"relative": "yes"}})


def test_relit_plate_is_a_camera_facing_wall_under_the_views_light():
    """Eq 3.7's diffuse factor at N = +z, the view's over the photo's: unchanged under the
    photo's own light, the cosine of the angle to the camera axis on the direct part, the
    ambient alone from the side, per channel."""
    plate = np.full((4, 5, 3), 0.6, np.float32)
    photo = Lighting(ambient=(0.2, 0.2, 0.2), lights=(DirectionalLight(0.0, 0.0, (0.8,) * 3),))

    def lit_from(azimuth, elevation, intensity=(0.8, 0.8, 0.8)):
        view = photo.replace(lights=(DirectionalLight(azimuth, elevation, intensity),))
        return relit(plate, view, (0.0, 0.0))

    assert np.allclose(lit_from(0.0, 0.0), 0.6, atol=1e-6)
    assert np.allclose(lit_from(60.0, 0.0), 0.6 * (0.2 + 0.8 * 0.5), atol=1e-5)
    assert np.allclose(lit_from(0.0, -60.0), 0.6 * (0.2 + 0.8 * 0.5), atol=1e-5)
    assert np.allclose(lit_from(-120.0, 10.0), 0.6 * 0.2, atol=1e-6)
    # a coloured lamp lit the photo too: from the photo's direction the frame stays
    assert np.allclose(lit_from(0.0, 0.0, (0.8, 0.3, 2.0))[0, 0], 0.6, atol=1e-5)
    tinted = lit_from(90.0, 0.0, (0.8, 0.3, 2.0))[0, 0]
    assert np.allclose(tinted, 0.6 * 0.2 / (0.2 + np.array([0.8, 0.3, 2.0])), atol=1e-5)


def test_outline_normals_continue_the_head_and_turn_to_the_camera_with_distance():
    covered = np.zeros((60, 60), bool)
    covered[20:40, 20:40] = True
    normals = np.zeros((60, 60, 3), np.float32)
    normals[..., 0] = -1.0  # the head faces the image's left (-x)
    field = outline_normals(normals, covered)
    assert np.allclose(field[30, 30], [-1, 0, 0])  # its own normal
    assert field[30, 41, 0] < -0.95  # just beyond the outline: the outline's
    far = field[30, 59]  # 19 px out, reach 9 px: mostly the camera axis
    assert far[2] > 0.9 and far[0] < -0.05
    assert np.allclose(np.linalg.norm(field, axis=2), 1.0, atol=1e-5)
    side = Lighting(ambient=(0.2,) * 3, lights=(DirectionalLight(90.0, 0.0, (0.8,) * 3),))
    lit = relit(np.full((60, 60, 3), 0.1, np.float32), side, (0.0, 0.0), field)
    assert lit[30, 30] == pytest.approx([0.5] * 3)  # N . L from 0 to 1: (0.2 + 0.8) / 0.2
    assert lit[30, 59, 0] < 0.15  # the wall behind barely sees the side lamp
    hard = Lighting(ambient=(0.05,) * 3, lights=(DirectionalLight(10.0, 5.0, (0.95,) * 3),))
    same = relit(np.full((60, 60, 3), 0.1, np.float32), hard, (10.0, 5.0), field)
    assert np.allclose(same, 0.1, atol=1e-6)  # the photo's lamp, however hard: as photographed
    # a hard view lamp (ambient 0.05) over a photo lit half by ambient light from the camera:
    # where the photo's light grazed the frame (N . L_photo = 0) and the lamp faces it, the
    # gain is T / (s_photo T) = 2, not T / (0.05 T) = 20
    facing = hard.replace(lights=(DirectionalLight(90.0, 0.0, (0.95,) * 3),))
    plate = np.full((60, 60, 3), 0.04, np.float32)
    shared = relit(plate, facing, (0.0, 0.0), field, (0.5,) * 3)
    own = relit(plate, facing, (0.0, 0.0), field)
    assert shared[30, 30] == pytest.approx([0.08] * 3, abs=1e-5)
    assert own[30, 30] == pytest.approx([0.8] * 3, abs=1e-5)


def test_relit_background_follows_the_light_behind_the_head(made):
    """With ``background.relit`` the plate keeps the photo's brightness under the photo's own
    light and falls to the fitted ambient's share of it when the lamp is behind the wall's
    plane (L . N < 0), while the face's pixels are the same as without it (the fitted split
    of the light: ``ambient_share`` null)."""
    out, _ = made
    asset = FaceAsset.load(next((out / "fits").rglob(ASSET_FILE)))
    base = RenderSettings(size=64, supersample=1, background="photo", ambient_share=None)
    relit_settings = dataclasses.replace(base, background_relit=True)

    def render(settings, view):
        result = render_chunk(asset, [(0, view)], settings)
        image = cv2.imdecode(np.frombuffer(next(iter(result.files.values())), np.uint8), 1)
        return image.astype(float)

    fitted = asset.lighting.lights[0]
    own_light = View(light_azimuth=fitted.azimuth, light_elevation=fitted.elevation)
    assert np.abs(render(relit_settings, own_light) - render(base, own_light)).max() <= 1
    side = View(light_azimuth=120.0)
    plain, dark = render(base, side), render(relit_settings, side)
    facing = max(
        0.0, float(np.cos(np.radians(fitted.azimuth)) * np.cos(np.radians(fitted.elevation)))
    )
    ambient, direct = np.mean(asset.lighting.ambient), np.mean(fitted.intensity)
    share = ambient / (ambient + direct * facing)
    assert share < 0.8  # the test photo's light is not all ambient
    corner = (slice(0, 6), slice(0, 6))  # the photo's frame, far from the head
    assert plain[corner].mean() > 20
    assert dark[corner].mean() == pytest.approx(plain[corner].mean() * share, abs=2.0)
    centre = (slice(28, 36), slice(28, 36))  # the face
    assert np.abs(dark[centre] - plain[centre]).max() <= 1


def test_original_background_keeps_the_photo_round_the_face_at_its_pose(made, monkeypatch):
    """``background: original``: behind a view at the photo's own pose lies the photo's frame
    as photographed (where the plate has the head inpainted away), and it is saved with the
    asset; an asset saved before it existed says how to mend it. Relit by a side light, the
    room just beside the head that the plate's margin filled is lit nearly as the wall, not
    as the head (which brightened it on the lamp's side: a halo)."""
    import faceset.dataset.chunk as chunk_module
    from faceset.dataset.background import removed_region
    from faceset.dataset.chunk import meshed_photo

    out, _ = made
    asset = FaceAsset.load(next((out / "fits").rglob(ASSET_FILE)))
    assert asset.original is not None and asset.original.shape == asset.plate.shape
    settings = RenderSettings(
        size=64, supersample=1, background="original", relative_pose=True, outputs=("mask",)
    )

    def render(settings, view):
        row = (result := render_chunk(asset, [(0, view)], settings)).rows[0]
        image, mask = (
            cv2.cvtColor(
                cv2.imdecode(np.frombuffer(result.files[row[k]], np.uint8), 1), cv2.COLOR_BGR2RGB
            ).astype(float)
            for k in ("file_name", "mask_file")
        )
        return image, mask[..., 0]

    fitted = asset.lighting.lights[0]
    image, mask = render(
        settings, View(light_azimuth=fitted.azimuth, light_elevation=fitted.elevation)
    )
    empty = mask == 0
    original, plate = asset.original_at(64) * 255, asset.plate_at(64) * 255
    assert empty.mean() > 0.3
    assert np.abs(image[empty] - original[empty]).max() <= 1
    assert np.abs(plate[empty] - original[empty]).max() > 40  # the head's pixels differ
    relit_settings = dataclasses.replace(settings, background_relit=True, relative_light=True)
    own, mask = render(relit_settings, View())  # the photo's own light: the frame unchanged
    empty = mask == 0  # relit, the whole head is drawn (no texture opacity)
    assert np.abs(own[empty] - original[empty]).max() <= 1
    side, _ = render(relit_settings, View(light_azimuth=90.0))  # the lamp toward image left
    ring = cv2.dilate((mask > 0).astype(np.uint8), np.ones((7, 7), np.uint8)).astype(bool) & empty
    columns = np.arange(64)[None, :]
    removed = cv2.resize(removed_region(asset.plate, asset.original).astype(np.uint8), (64, 64))
    margin = ring & (removed > 0)  # the room beside the head that the plate filled
    assert margin.sum() > 30

    def lamp_side(image):  # how much more the lamp's side brightens than the other
        change = image.sum(axis=2) - original.sum(axis=2)
        return change[margin & (columns < 32)].mean() - change[margin & (columns >= 32)].mean()

    meshed_photo.cache_clear()
    with monkeypatch.context() as patch:  # the plate's margin relit as the head: a halo
        patch.setattr(chunk_module, "head_core", lambda removed: removed)
        as_head, _ = render(relit_settings, View(light_azimuth=90.0))
    meshed_photo.cache_clear()
    assert lamp_side(as_head) > 20
    assert lamp_side(side) < 0.6 * lamp_side(as_head)
    with pytest.raises(FacesetError, match="predates background 'original'"):
        dataclasses.replace(asset, original=None).original_at(64)
    spec = DatasetSpec.parse({"background": {"type": "original", "relit": True}})
    assert (
        RenderSettings.of(spec).background_relit
        and RenderSettings.of(spec).background == "original"
    )


def test_an_original_background_turns_its_surroundings_with_the_head(
    made, photo_dir, synthetic, capsys
):
    out, _ = made  # its fit is reused: only the renders are new
    spec = DatasetSpec.parse(
        {
            **SMALL,
            "background": {"type": "original"},
            "outputs": ["mask"],
            "expressions": ["neutral"],
            "lights": {"azimuth": None, "elevation": None},  # as photographed: not relit
            "poses": {"yaw": [0, 25], "pitch": 0, "relative": True},
        }
    )
    target = out.parent / "original"
    shutil.copytree(out / "fits", target / "fits")
    make_dataset(photo_dir / "ada.png", target, spec, synthetic)
    assert "turn the head" not in capsys.readouterr().err  # no ghost to point out any more
    original = FaceAsset.load(target / "fits" / "ada" / ASSET_FILE).original_at(48)
    rows = pq.read_table(target / "manifest.parquet").to_pylist()
    still, turned = (read_image(target / r["file_name"]).astype(np.float32) / 255 for r in rows)
    mask = [read_image(target / r["mask_file"])[..., 0] == 0 for r in rows]  # no face
    assert np.abs(still - original)[mask[0]].max() < 1.5 / 255  # the photo's pose: the photo
    behind = np.abs(turned - original).max(axis=2)
    assert behind[0].max() < 1.5 / 255 and behind[-1].max() < 1.5 / 255  # the frame's edges stay
    assert behind[mask[0] & mask[1]].max() > 0.05  # and the head's surroundings moved,
    asset = FaceAsset.load(target / "fits" / "ada" / ASSET_FILE)
    region = cv2.resize(removed_region(asset.plate, asset.original).astype(np.uint8), (48, 48))
    room = cv2.dilate(region, np.ones((5, 5), np.uint8)) == 0
    assert room.sum() > 200 and behind[room].max() < 1.5 / 255  # the room beside them stays


def test_over_the_original_what_the_photo_did_not_see_shows_the_photo(made):
    """With the texture's opacity, a turned view over the photo as photographed draws the
    model where the photo saw it and where the frame behind is the room (the mask is
    fractional where the frame's head shows through: the unseen back and sides of the
    head); over a solid colour the whole head is drawn, over
    a relit original all of it but the photo's own neck and the unseen scalp (its opacity
    under a given light), and an asset saved before the opacities existed draws it whole
    over the original too."""
    out, _ = made
    asset = FaceAsset.load(next((out / "fits").rglob(ASSET_FILE)))
    assert asset.opacity is not None and asset.opacity.shape == asset.albedo.shape[:2]
    assert asset.texture_over("colour") is asset.albedo
    assert asset.texture_over("original").shape == asset.albedo.shape[:2] + (4,)
    assert asset.lit_opacity is not None and asset.lit_opacity.shape == asset.albedo.shape[:2]
    assert asset.texture_over("original", relit=True).shape == asset.albedo.shape[:2] + (4,)

    def mask(background: str, asset: FaceAsset, relit: bool = False) -> np.ndarray:
        settings = RenderSettings(
            size=64, supersample=2, background=background, background_relit=relit, outputs=("mask",)
        )
        result = render_chunk(asset, [(0, View(yaw=60.0))], settings)
        png = result.files[result.rows[0]["mask_file"]]
        return cv2.imdecode(np.frombuffer(png, np.uint8), 0).astype(float) / 255

    whole, over_photo = mask("colour", asset), mask("original", asset)
    head = whole > 0.99
    assert head.sum() > 300
    assert np.all(over_photo <= whole + 1 / 255)
    # the head's unseen side is the photo's where the frame turned with it holds the head;
    # where it uncovers the room the head is drawn (tests/test_realism.py)
    assert (over_photo[head] < 0.5).mean() > 0.01
    assert (over_photo[head] > 0.99).mean() > 0.5  # its face the model's
    relit = mask("original", asset, relit=True)
    assert np.all(relit <= whole + 1 / 255)
    assert (relit[head] > 0.99).mean() > (over_photo[head] > 0.99).mean() + 0.05
    rows = np.nonzero(head.any(axis=1))[0]
    top = head & (np.arange(64)[:, None] < rows.min() + 0.5 * (rows.max() - rows.min()))
    # above the chin what the photo saw is drawn under the lamp too (the unseen scalp is
    # the frame's hair: tests/test_realism.py)
    assert relit[top & (over_photo > 0.99)].min() > 0.99
    legacy = dataclasses.replace(asset, opacity=None, lit_opacity=None)
    assert np.array_equal(mask("original", legacy), whole)
    assert np.array_equal(mask("original", legacy, relit=True), whole)


def test_one_render_with_the_floored_opacity_is_the_lit_and_the_whole_head_renders(made):
    """The head drawn whole over the room behind it comes from the same render as the head
    with its opacity (render.composite.drawn_over_room on the floored texture): per pixel it
    equals the blend (1 - q) lit + q whole of a render with the texture's own opacity and a
    second render with the albedo alone, for the opacity as photographed and under a given
    light, at poses where much of the head is see-through: with no room the first, with all
    room the second."""
    from faceset.dataset.chunk import carried_texture, coarse_mesh, render_texture
    from faceset.render import make_renderer
    from faceset.render.composite import drawn_over_room

    out, _ = made
    asset = FaceAsset.load(next((out / "fits").rglob(ASSET_FILE)))
    camera = asset.camera(64).scaled(2)
    lod, occluders = coarse_mesh(asset, camera)
    renderer = make_renderer(lod.triangles, lod.corner_uv, occluders=occluders)
    vertices = asset.vertices()[asset.keep[lod.representatives]]
    light = Lighting(ambient=(0.3,) * 3, lights=(DirectionalLight(azimuth=40.0, elevation=20.0),))
    scenes = [
        asset.scene.replace(pose=Pose(yaw=y, pitch=p), camera=camera, lighting=light)
        for y, p in ((0.0, 0.0), (45.0, 20.0), (-60.0, -15.0))
    ]
    # the room's share: none on the left, all on the right, a ramp between
    room = np.broadcast_to(
        np.clip(np.linspace(-0.5, 1.5, camera.width), 0, 1), (camera.height, camera.width)
    )
    room = np.ascontiguousarray(room, np.float32)
    for relit_frame in (False, True):
        floored = renderer.render_batch(
            vertices, scenes, texture=carried_texture(asset, "original", relit_frame)
        )
        lit = renderer.render_batch(
            vertices, scenes, texture=render_texture(asset, "original", relit_frame)
        )
        whole = renderer.render_batch(vertices, scenes, texture=asset.albedo)
        see_through = 0
        for k in range(len(scenes)):
            image, carried = floored[0][k], floored[1][k]
            # no room behind: the render with the texture's opacity, exactly where it is 0
            # or 1 (a uint8 opacity is carried within half a step, 1 / 510, elsewhere)
            colour, coverage = drawn_over_room(image, carried)
            sure = (lit[1][k] < 1e-6) | (lit[1][k] > 1 - 1e-6)
            assert np.allclose(coverage, lit[1][k], atol=1 / 500)
            assert np.allclose(colour, lit[0][k], atol=1 / 500)
            assert np.allclose(coverage[sure], lit[1][k][sure], atol=1e-5)
            assert np.allclose(colour[sure], lit[0][k][sure], atol=1e-5)
            # all room: the albedo's render, the head drawn whole
            colour, coverage = drawn_over_room(image, carried, np.ones_like(room))
            assert np.allclose(colour, whole[0][k], atol=1e-5)
            assert np.array_equal(coverage, whole[1][k])
            colour, coverage = drawn_over_room(image, carried, room)
            blend = room[..., None] * whole[0][k] + (1 - room[..., None]) * lit[0][k]
            assert np.allclose(colour, blend, atol=1 / 500)
            assert np.allclose(coverage, room * whole[1][k] + (1 - room) * lit[1][k], atol=1 / 500)
            see_through += int(((whole[1][k] > 0) & (lit[1][k] < 0.5) & (room > 0.5)).sum())
        assert see_through > 200  # the two renders differ where the room is behind


@pytest.mark.parametrize("older", ["unrecorded", "previous"])
def test_a_new_asset_format_re_textures_the_saved_fit_and_renders_again(
    tmp_path, photo_dir, synthetic, made, monkeypatch, capsys, older
):
    """Fits made for an older face-asset format (the previous one, or one from before the
    key recorded it; or another framing) are re-textured and baked again, not fitted again,
    and the images the old assets rendered are rendered again."""
    reference, _ = made
    out = _with_reference_fits(tmp_path, reference)
    spec = DatasetSpec.parse({**SMALL, "outputs": ["mask", "depth", "normals"]})
    make_dataset(photo_dir / "ada.png", out, spec, synthetic, quiet=True)
    key_file, fit_npz = out / "fits/ada/make.json", out / "fits/ada/fit.npz"
    asset_file = out / "fits/ada" / ASSET_FILE
    key = json.loads(key_file.read_text())
    assert key["asset"] == ASSET_FORMAT
    if older == "unrecorded":
        key_file.write_text(json.dumps({k: v for k, v in key.items() if k != "asset"}))
    else:  # the fit folder as the previous format's make left it
        key_file.write_text(json.dumps({**key, "asset": ASSET_FORMAT - 1}))
        with np.load(asset_file) as data:
            arrays = {k: data[k] for k in data.files}
        meta = json.loads(str(arrays.pop("meta")))
        np.savez_compressed(
            asset_file, meta=np.array(json.dumps({**meta, "format": ASSET_FORMAT - 1})), **arrays
        )
        assert FaceAsset.load(asset_file) is not None  # still readable
    fitted = fit_npz.read_bytes()

    def no_fitting(*args, **kwargs):
        raise AssertionError("the saved fit should have been reused")

    monkeypatch.setattr(Fitter, "fit", no_fitting)
    report = make_dataset(photo_dir / "ada.png", out, spec, synthetic)
    assert "face asset made again" in capsys.readouterr().err
    assert report.rendered == report.images == 12
    assert json.loads(key_file.read_text()) == key and fit_npz.read_bytes() == fitted
    with np.load(asset_file) as data:
        assert json.loads(str(data["meta"]))["format"] == ASSET_FORMAT  # baked again
    _assert_same_images(out, reference)  # the same fit, the same texture: the same images
    photo_framing = DatasetSpec.parse({**SMALL, "framing": "photo"})
    other = tmp_path / "photo-framing"
    shutil.copytree(out / "fits", other / "fits")
    assert (
        make_dataset(photo_dir / "ada.png", other, photo_framing, synthetic, quiet=True).images
        == 12
    )
    assert json.loads((other / "fits/ada/make.json").read_text())["framing"] == "photo"


def test_a_folder_saved_before_a_key_existed_resumes(made, photo_dir, synthetic, tmp_path):
    """A spec.yaml without a key added since (its default the old behaviour) is the same
    spec: the run resumes (nothing to render) instead of refusing the folder; a saved value
    off today's default is still another spec."""
    out = tmp_path / "out"
    shutil.copytree(made[0], out)
    saved = yaml.safe_load((out / "spec.yaml").read_text())
    del saved["antialiasing"]
    (out / "spec.yaml").write_text(yaml.safe_dump(saved, sort_keys=False))
    spec = DatasetSpec.parse({**SMALL, "outputs": ["mask", "depth", "normals"]})
    assert make_dataset(photo_dir / "ada.png", out, spec, synthetic, quiet=True).rendered == 0
    saved["supersample"] = 1
    (out / "spec.yaml").write_text(yaml.safe_dump(saved, sort_keys=False))
    with pytest.raises(FacesetError, match="another spec"):
        make_dataset(photo_dir / "ada.png", out, spec, synthetic, quiet=True)


def test_rerun_skips_everything_and_changes_nothing(made, photo_dir, synthetic):
    out, _ = made
    before = {p: p.read_bytes() for p in (out / "images").rglob("*.png")}
    manifest = (out / "manifest.parquet").read_bytes()
    spec = DatasetSpec.parse({**SMALL, "outputs": ["mask", "depth", "normals"]})
    report = make_dataset(photo_dir / "ada.png", out, spec, synthetic, quiet=True)
    assert report.rendered == 0 and report.images == 12
    assert {p: p.read_bytes() for p in (out / "images").rglob("*.png")} == before
    assert (out / "manifest.parquet").read_bytes() == manifest
    with pytest.raises(FacesetError, match="another spec"):
        make_dataset(
            photo_dir / "ada.png",
            out,
            DatasetSpec.parse({**SMALL, "size": 64}),
            synthetic,
            quiet=True,
        )


def test_a_corrected_annotation_is_fitted_again(tmp_path, photo_dir, synthetic, made):
    reference, _ = made
    photos = tmp_path / "photos"
    shutil.copytree(photo_dir, photos)
    out = tmp_path / "out"
    shutil.copytree(reference / "fits", out / "fits")
    spec = DatasetSpec.parse({**SMALL, "poses": {"yaw": 0, "pitch": 0}})
    fit_json = out / "fits/ada/fit.json"
    before = fit_json.read_text()
    make_dataset(photos / "ada.png", out, spec, synthetic, quiet=True)  # same inputs: reused
    assert fit_json.read_text() == before
    marks = read_landmarks(photos / "ada.pts")
    marks[30] += (4.0, 0.0)
    write_landmarks(photos / "ada.pts", marks)
    shutil.copytree(out / "fits", tmp_path / "out3" / "fits")
    make_dataset(photos / "ada.png", tmp_path / "out3", spec, synthetic, quiet=True)
    refitted = json.loads((tmp_path / "out3/fits/ada/fit.json").read_text())
    assert refitted["landmarks"][30][0] == pytest.approx(marks[30][0], abs=0.01)


def _with_reference_fits(tmp_path: Path, reference: Path) -> Path:
    """A new output folder holding the reference run's fits, so that only rendering differs."""
    out = tmp_path / "out"
    shutil.copytree(reference / "fits", out / "fits")
    return out


def _assert_same_images(out: Path, reference: Path) -> None:
    for path in (reference / "images").rglob("*.png"):
        assert (out / path.relative_to(reference)).read_bytes() == path.read_bytes(), path


def test_several_fits_share_the_views(tmp_path, photo_dir, synthetic):
    """spec ``fits: 2``: the photo fitted with two Differential Evolution seeds, view i
    rendered from fit i mod 2 (the manifest's ``fit`` column), the second fit beside the
    first; a rerun fits and renders nothing again."""
    fit = {
        "optimizer": "de+lm",
        "shape_modes": 10,
        "population": 12,
        "generations": 10,
        "texture_size": 128,
    }
    spec = DatasetSpec.parse({**SMALL, "fits": 2, "fit": fit})
    out = tmp_path / "out"
    report = make_dataset(photo_dir / "ada.png", out, spec, synthetic, quiet=True)
    assert report.images == 12 and report.identities == ["ada"]
    first, second = (FaceAsset.load(out / "fits/ada" / sub / ASSET_FILE) for sub in ("", "fit1"))
    assert (first.fit, second.fit) == (0, 1)
    assert np.abs(first.neutral - second.neutral).max() > 0.01  # another seed, another shape
    rows = sorted(pq.read_table(out / "manifest.parquet").to_pylist(), key=lambda r: r["index"])
    assert [r["fit"] for r in rows] == [0, 1] * 6
    settings = RenderSettings.of(spec)
    for asset, index in ((first, 2), (second, 3)):
        view = spec.views()[index]
        result = render_chunk(asset, [(index, view)], settings)
        name = rows[index]["file_name"]
        assert result.files[name] == (out / name).read_bytes()
    fitted = (out / "fits/ada/fit1/fit.json").stat().st_mtime_ns
    again = make_dataset(photo_dir / "ada.png", out, spec, synthetic, quiet=True)
    assert again.rendered == 0 and again.images == 12
    assert (out / "fits/ada/fit1/fit.json").stat().st_mtime_ns == fitted
    with pytest.raises(ParameterError, match="fits"):
        DatasetSpec.parse({"fits": 0})


def test_interrupted_run_resumes_to_the_same_files(
    tmp_path, photo_dir, synthetic, made, monkeypatch
):
    reference, _ = made
    out = _with_reference_fits(tmp_path, reference)
    monkeypatch.setattr(make_module, "CHUNK_SIZE", 5)
    spec = DatasetSpec.parse({**SMALL, "outputs": ["mask", "depth", "normals"]})
    written = []
    real_write = make_module.DatasetWriter.write_chunk

    def write_then_stop(self, identity, chunk, result):
        real_write(self, identity, chunk, result)
        written.append(chunk)
        if len(written) == 2:
            raise KeyboardInterrupt

    monkeypatch.setattr(make_module.DatasetWriter, "write_chunk", write_then_stop)
    with pytest.raises(KeyboardInterrupt):
        make_dataset(photo_dir / "ada.png", out, spec, synthetic, quiet=True)
    assert len(_metadata(out)) == 10  # the manifest holds what was finished
    monkeypatch.setattr(make_module.DatasetWriter, "write_chunk", real_write)
    # a kill -9 mid-write leaves a temporary file; the next run removes it
    (out / "images/ada/.000011.png.x.tmp.png").write_bytes(b"partial")
    report = make_dataset(photo_dir / "ada.png", out, spec, synthetic, quiet=True)
    assert report.rendered == 2 and report.images == 12
    assert not list(out.rglob(".*.tmp*"))
    _assert_same_images(out, reference)
    assert _metadata(out) == _metadata(reference)


def test_worker_processes_write_the_same_files(tmp_path, photo_dir, synthetic, made, monkeypatch):
    reference, _ = made
    out = _with_reference_fits(tmp_path, reference)
    monkeypatch.setattr(make_module, "CHUNK_SIZE", 4)
    spec = DatasetSpec.parse({**SMALL, "outputs": ["mask", "depth", "normals"]})
    make_dataset(photo_dir / "ada.png", out, spec, synthetic, workers=2, quiet=True)
    _assert_same_images(out, reference)
    assert (
        pq.read_table(out / "manifest.parquet").to_pylist()
        == pq.read_table(reference / "manifest.parquet").to_pylist()
    )


def test_auto_workers_use_every_cpu_only_for_long_runs(monkeypatch):
    from faceset.dataset import engines

    monkeypatch.setattr(engines.os, "cpu_count", lambda: 4)
    assert engines.auto_workers("local", engines.AUTO_PROCESS_CHUNKS - 1) == 1
    assert engines.auto_workers("local", engines.AUTO_PROCESS_CHUNKS) == 4
    assert engines.auto_workers("ray", 1) == 4
    monkeypatch.setattr(engines.os, "cpu_count", lambda: None)
    assert engines.auto_workers("local", 100) == 1


def test_a_ray_worker_keeps_its_first_copy_of_the_last_few_assets(made):
    """Tasks bring fresh copies of an asset; the worker renders with the first it kept (its
    cached coarse mesh), and keeps no more than REMOTE_ASSETS_KEPT of them."""
    import numba

    from faceset.dataset import engines

    out, _ = made
    path = next((out / "fits").rglob(ASSET_FILE))
    settings = RenderSettings(size=32, supersample=1, background="colour")
    task = engines.Task("ada", 0, ((0, View()),))
    engines._REMOTE_ASSETS.clear()
    try:
        first = FaceAsset.load(path)
        engines._render_remote(first, "same", task, settings)
        engines._render_remote(FaceAsset.load(path), "same", task, settings)
        assert engines._REMOTE_ASSETS["same"] is first
        for k in range(engines.REMOTE_ASSETS_KEPT):
            engines._render_remote(first, f"other{k}", task, settings)
        assert len(engines._REMOTE_ASSETS) == engines.REMOTE_ASSETS_KEPT
        assert "same" not in engines._REMOTE_ASSETS  # the least recently used went first
    finally:
        engines._REMOTE_ASSETS.clear()
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)


def test_ray_engine_writes_the_same_files(tmp_path, photo_dir, synthetic, made):
    pytest.importorskip("ray", reason="the Ray engine needs the cluster extra (ray)")
    reference, _ = made
    out = _with_reference_fits(tmp_path, reference)
    spec = DatasetSpec.parse({**SMALL, "outputs": ["mask", "depth", "normals"]})
    make_dataset(photo_dir / "ada.png", out, spec, synthetic, engine="ray", workers=2, quiet=True)
    _assert_same_images(out, reference)
    assert _metadata(out) == _metadata(reference)


def test_backgrounds_and_degradations(tmp_path, photo_dir, synthetic, made):
    reference, _ = made
    backgrounds = tmp_path / "backgrounds"
    write_image(backgrounds / "stripes.png", np.tile(np.uint8([[0], [255]]), (40, 80)))
    for kind, extra in (
        ("random", {}),
        ("folder", {"folder": str(backgrounds)}),
        ("colour", {"colour": [0, 0, 1]}),
    ):
        out = tmp_path / kind
        shutil.copytree(reference / "fits", out / "fits")
        data = {
            **SMALL,
            "background": {"type": kind, **extra},
            "degrade": {"noise": [0.0, 0.05], "jpeg": [30, 60], "blur": [0, 1]},
        }
        make_dataset(photo_dir / "ada.png", out, DatasetSpec.parse(data), synthetic, quiet=True)
        corners = [read_image(p)[1, 1].astype(int) for p in sorted((out / "images/ada").iterdir())]
        if kind == "random":
            assert len({tuple(c // 16) for c in corners}) > 3  # a colour per image
        if kind == "colour":
            assert all(c[2] > 150 and c[0] < 100 for c in corners)
        rows = pq.read_table(out / "manifest.parquet").to_pylist()
        assert all(30 <= r["jpeg"] <= 60 and 0 <= r["noise"] <= 0.05 for r in rows)
        assert len({r["noise"] for r in rows}) > 1


def test_photo_framing_ends_every_view_where_the_photo_ends(tmp_path, photo_dir, synthetic):
    """``framing: photo``: the views keep a tight crop's own rectangle (its aspect, longer side
    ``size``), and a view at the fitted pose puts the landmarks where the photo has them."""
    photo = read_image(photo_dir / "ada.png")
    marks = read_landmarks(photo_dir / "ada.pts")
    lo = np.floor(marks.min(axis=0)).astype(int) - 8
    hi = np.ceil(marks.max(axis=0)).astype(int) + 8
    lo[1] -= 20  # a portrait crop: 20 px more above the brows
    crop = photo[lo[1] : hi[1], lo[0] : hi[0]]
    folder = tmp_path / "crop"
    write_image(folder / "ada.png", crop)
    write_landmarks(folder / "ada.pts", marks - lo)
    spec = DatasetSpec.parse(
        {
            **SMALL,
            "framing": "photo",
            "expressions": ["neutral"],
            "lights": {"azimuth": 0, "elevation": 0},
        }
    )
    out = tmp_path / "out"
    make_dataset(folder / "ada.png", out, spec, synthetic, quiet=True)
    h, w = crop.shape[:2]
    expected = (48, round(w * 48 / h)) if h >= w else (round(h * 48 / w), 48)
    assert expected[0] != expected[1]
    for path in (out / "images/ada").iterdir():
        assert read_image(path).shape[:2] == expected
    asset = FaceAsset.load(out / "fits/ada" / ASSET_FILE)
    pose = asset.pose
    view = View(yaw=pose.yaw, pitch=pose.pitch, roll=pose.roll)
    settings = dataclasses.replace(RenderSettings.of(spec), outputs=())
    row = render_chunk(asset, [(0, view)], settings).rows[0]
    rendered = np.reshape(row["landmarks"], (68, 2))
    scale = 48 / max(h, w)
    expected_marks = (marks[17:] - lo + 0.5) * scale - 0.5  # pixel centres, scaled
    error = np.linalg.norm(rendered[17:] - expected_marks, axis=1)
    assert np.median(error) < 0.5, np.median(error)


def test_framing_auto_takes_a_tight_crops_frame_and_a_square_for_a_wide_photo():
    """``framing: auto``: a photo the square of twice the face's box reaches past by more
    than a tenth of its side is framed by itself; the same face in a photo with room round it
    gets that square."""
    from faceset.dataset.asset import SQUARE_FRAMING, face_frame, tight_crop

    marks = np.array([[30, 30], [90, 30], [90, 100], [30, 100]] * 17, float)  # 60 x 70 box
    tight, wide = (120, 110), (300, 300)  # (H, W): the face filling it, the face with room
    assert tight_crop(marks, tight) and not tight_crop(marks + 90, wide)
    assert face_frame(marks, "auto", tight) == ((55.0, 60.0), (110.0, 120.0))
    assert face_frame(marks + 90, "auto", wide) == ((150.0, 155.0), (140.0, 140.0))
    assert face_frame(marks + 90, "auto", wide) == face_frame(marks + 90, SQUARE_FRAMING, wide)
    # the 140 px square past the left edge by 7 px (a twentieth): not tight; by 21: tight
    assert not tight_crop(marks + [3, 100], wide) and tight_crop(marks + [-11, 100], wide)


def test_folder_of_identities_and_the_command_line(tmp_path, photo_dir, capsys):
    folder = tmp_path / "people"
    (folder / "bob").mkdir(parents=True)
    for target in (folder / "ada.png", folder / "bob" / "one.png"):
        shutil.copy(photo_dir / "ada.png", target)
        shutil.copy(photo_dir / "ada.pts", target.with_suffix(".pts"))
    (folder / "notes.txt").write_text("not a photo")
    spec = tmp_path / "spec.yaml"
    spec.write_text(
        yaml.safe_dump(
            {**SMALL, "expressions": ["neutral"], "lights": {"azimuth": 0, "elevation": 0}}
        )
    )
    out = tmp_path / "out"
    assert main(["-q", "make", str(folder), "-o", str(out), "--spec", str(spec)]) == 0
    rows = _metadata(out)
    assert sorted({r["identity"] for r in rows}) == ["ada", "bob"] and len(rows) == 6
    assert "made 6 images of 2 identities" in capsys.readouterr().out
    assert main(["-q", "make", str(tmp_path / "nothing.png"), "-o", str(out)]) == 1
    assert "does not exist" in capsys.readouterr().err
    assert (
        main(
            [
                "-q",
                "make",
                str(folder),
                "-o",
                str(tmp_path / "o2"),
                "--spec",
                str(tmp_path / "missing.yaml"),
            ]
        )
        == 1
    )
    assert "cannot read spec" in capsys.readouterr().err


def test_fit_of_a_real_render_recovers_its_yaw_label(tmp_path, ict):
    """On a real photo with the ICT model: the yaw that ``faceset fit`` (dlib detection and
    landmarks, no help) recovers from each rendered image, lit as photographed, is its label,
    within 3.5 degrees (a sign or axis error is 40 degrees off). Measured: -19.7 / 1.2 / 21.3
    for -20 / 0 / 20 in front of the meshed photo (the default background). Under a lamp from
    the camera the refit turns further: -21.8 / -0.2 / 24.1 with the default one lamp
    (ambient share 0.1), -19.8 / 0.7 / 22.4 with the fitted split."""
    from .conftest import shared_dir

    photo = shared_dir() / "data/pointing04-dev/Person01/person01146+0+0.jpg"
    if not photo.is_file():
        pytest.skip("needs ../shared/data/pointing04-dev")
    spec = DatasetSpec.parse(
        {
            "size": 256,
            "poses": {"yaw": [-20, 0, 20], "pitch": 0},
            "lights": {"azimuth": None, "elevation": None},
            "fit": {"optimizer": "lm"},
        }
    )
    out = tmp_path / "out"
    make_dataset(photo, out, spec, ict, quiet=True)
    fitter = Fitter(ict, FitOptions(optimizer="lm"))
    for row in _metadata(out):
        result = fitter.fit(rc.observe(out / row["file_name"]))
        assert abs(result.pose.yaw - float(row["yaw"])) < 3.5, (row["yaw"], result.pose.yaw)
