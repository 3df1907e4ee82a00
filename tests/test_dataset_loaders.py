"""The dataset as its users load it: Hugging Face ``datasets`` (imagefolder, the Parquet shards,
the card's configs), torchvision's ImageFolder layout, the manifest's types, units, landmark
visibility and camera (a reprojection of the 3D landmarks gives the 2D labels)."""

from __future__ import annotations

import json

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from faceset.dataset import writer as writer_module
from faceset.dataset.chunk import landmarks_visible
from faceset.dataset.make import make_dataset
from faceset.dataset.spec import DatasetSpec
from faceset.errors import FacesetError, ParameterError
from faceset.geometry.rotation import rotation_matrix
from faceset.image.io import write_image
from faceset.image.landmarks import write_landmarks
from faceset.scene import Pose

from .synthetic_faces import synthetic_photo

SPEC = {
    "size": 48,
    "poses": {"yaw": [-20, 0, 20], "pitch": 0},
    "lights": {"azimuth": [0, 30], "elevation": 0},
    "expressions": ["neutral", "smile"],
    "fit": {"optimizer": "lm", "shape_modes": 10, "texture_size": 128},
    "model": "synthetic",
}
ROWS = 3 * 2 * 2


@pytest.fixture(scope="module")
def photos(tmp_path_factory, synthetic):
    """Two synthetic people, their landmarks beside their photos."""
    folder = tmp_path_factory.mktemp("people")
    for k, name in enumerate(("ada", "bo")):
        photo = synthetic_photo(
            synthetic, np.random.default_rng(10 + k), size=256, pose=Pose(yaw=3.0 * k)
        )
        write_image(folder / f"{name}.png", photo.image)
        write_landmarks(folder / f"{name}.pts", photo.landmarks)
    return folder


@pytest.fixture(scope="module")
def files_set(tmp_path_factory, photos, synthetic):
    out = tmp_path_factory.mktemp("files") / "out"
    spec = DatasetSpec.parse({**SPEC, "outputs": ["mask"]})
    make_dataset(photos, out, spec, synthetic, quiet=True)
    return out


@pytest.fixture(scope="module")
def parquet_set(tmp_path_factory, photos, synthetic):
    out = tmp_path_factory.mktemp("parquet") / "out"
    spec = DatasetSpec.parse({**SPEC, "layout": "parquet", "outputs": ["depth"]})
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(writer_module, "SHARD_ROWS", 10)  # 24 rows: shards of 10, 10 and 4
        make_dataset(photos, out, spec, synthetic, quiet=True)
    return out


def test_imagefolder_reads_the_images_and_nothing_else(files_set):
    datasets = pytest.importorskip("datasets")
    data = datasets.load_dataset("imagefolder", data_dir=str(files_set / "images"), split="train")
    assert data.num_rows == 2 * ROWS  # no fit picture, contact sheet, views.png or mask
    assert set(data.column_names) == {"image", *writer_module.METADATA_COLUMNS[1:]}
    assert {im.size for im in data["image"]} == {(48, 48)}
    assert sorted(set(data["identity"])) == ["ada", "bo"]


def test_the_card_loads_identity_as_a_class_label(files_set):
    datasets = pytest.importorskip("datasets")
    card = (files_set / "README.md").read_text()
    assert "consent" in card and "MIT" not in card  # the synthetic model is faceset's own
    assert "iBUG 300-W" in card  # the photos' landmarks: dlib's, with its terms
    data = datasets.load_dataset(str(files_set), split="train")
    assert data.num_rows == 2 * ROWS
    label = data.features["identity"]
    assert isinstance(label, datasets.ClassLabel) and label.names == ["ada", "bo"]
    assert [label.int2str(i) for i in data["identity"]][:ROWS] == ["ada"] * ROWS


def test_the_image_tree_is_torchvision_imagefolder(files_set):
    tree = files_set / "images"
    classes = sorted(p.name for p in tree.iterdir() if p.is_dir())
    assert classes == ["ada", "bo"]
    for name in classes:
        files = list((tree / name).iterdir())
        assert len(files) == ROWS and all(f.suffix == ".png" for f in files)


def test_parquet_shards_load_with_their_features(parquet_set):
    datasets = pytest.importorskip("datasets")
    shards = sorted(p.name for p in (parquet_set / "data").iterdir())
    assert shards == [f"train-{k:05d}-of-00003.parquet" for k in range(3)]
    assert not (parquet_set / "images").exists()  # no image files at all
    data = datasets.load_dataset("parquet", data_dir=str(parquet_set / "data"), split="train")
    assert data.num_rows == 2 * ROWS
    assert isinstance(data.features["image"], datasets.Image)
    assert isinstance(data.features["depth"], datasets.Image)
    assert data.features["identity"].names == ["ada", "bo"]
    row = data[ROWS + 1]
    assert row["identity"] == 1 and row["image"].size == (48, 48)
    assert np.shape(row["landmarks"]) == (68, 2) and len(row["landmarks_visible"]) == 68
    # the card's config reads the shards, not the manifest beside them
    again = datasets.load_dataset(str(parquet_set), split="train")
    assert again.num_rows == 2 * ROWS and "image" in again.column_names
    assert (parquet_set / "contact_sheet.png").is_file()
    assert "data:image/png;base64," in (parquet_set / "contact_sheet.html").read_text()


def test_the_manifest_types_and_units(files_set):
    table = pq.read_table(files_set / "manifest.parquet")
    assert table.num_rows == 2 * ROWS
    types = {f.name: f.type for f in table.schema}
    assert types["landmarks"] == pa.list_(pa.list_(pa.float32(), 2), 68)
    assert types["landmarks_visible"] == pa.list_(pa.bool_(), 68)
    pairs = pa.list_(pa.struct([("key", pa.string()), ("value", pa.float32())]))
    assert types["expression_weights"] == pairs
    meta = json.loads(table.schema.metadata[b"faceset"])
    assert set(meta["units"]) == set(table.column_names)
    assert "cm" in meta["units"]["translation"] and "degrees" in meta["units"]["yaw"]
    rows = table.to_pylist()
    assert all(r["jpeg"] is None for r in rows)  # no degradation: null, not -1
    smile = next(r for r in rows if r["expression"] == "smile")
    weights = {w["key"]: w["value"] for w in smile["expression_weights"]}
    assert weights and all(w > 0 for w in weights.values())  # a smile's blendshapes, by name
    frontal = [r for r in rows if r["yaw"] == 0]
    assert all(all(r["landmarks_visible"]) for r in frontal)


def _reproject(row) -> np.ndarray:
    """The manifest's camera applied to its 3D landmarks (the equation in its metadata)."""
    X = np.array(row["landmarks_3d"], np.float64)
    world = X * np.array(row["scale"]) @ np.array(row["rotation"]).T + np.array(row["translation"])
    f, D = row["camera_focal"], row["camera_distance"]
    cx, cy = row["camera_center"]
    k = {
        "orthographic": np.full(len(X), f / D),
        "weak_perspective": np.full(len(X), f / (D - row["translation"][2])),
        "perspective": f / (D - world[:, 2]),
    }[row["camera_projection"]]
    return np.c_[cx + k * world[:, 0], cy - k * world[:, 1]]


def test_the_3d_landmarks_reproject_onto_the_2d_labels(files_set):
    rows = pq.read_table(files_set / "manifest.parquet").to_pylist()
    for row in rows:
        assert np.allclose(
            row["rotation"], rotation_matrix(row["yaw"], row["pitch"], row["roll"]), atol=1e-6
        )
        got = _reproject(row)
        assert np.abs(got - np.array(row["landmarks"])).max() < 0.01


def test_landmark_visibility_against_the_z_buffer():
    zbuffer = np.full((20, 20), np.inf, np.float32)
    zbuffer[5:15, 5:15] = 10.0  # a surface at depth 10 over the middle
    xy = np.array([[10, 10], [10, 10], [10, 10], [2, 2], [-3, 4], [10, 25]], float)
    depth = np.array([10.2, 10.4, 12.0, 50.0, 1.0, 1.0])
    seen = landmarks_visible(xy, depth, zbuffer)
    # on the surface (within the tolerance), behind it, over the background, off the image
    assert seen.tolist() == [True, True, False, True, False, False]
    # on a twice finer z-buffer the same pixel centres
    fine = np.kron(zbuffer, np.ones((2, 2), np.float32))
    assert landmarks_visible(xy, depth, fine, ss=2).tolist() == seen.tolist()


def test_a_folder_of_too_many_files_is_refused(monkeypatch, tmp_path, synthetic, photos):
    spec = DatasetSpec.parse({**SPEC, "random": {"count": 10_000}})
    with pytest.raises(FacesetError, match="layout: parquet"):
        make_dataset(photos / "ada.png", tmp_path / "out", spec, synthetic, quiet=True)
    assert not (tmp_path / "out").exists()
    with pytest.raises(ParameterError, match="layout"):
        DatasetSpec.parse({"layout": "zip"})
