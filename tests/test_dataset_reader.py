"""The dataset folder read back (dataset/reader.py) and the face asset's versioned format
(dataset/asset.py), on a small dataset made with the synthetic model."""

from __future__ import annotations

import json

import numpy as np
import pyarrow.parquet as pq
import pytest

from faceset.dataset.asset import ASSET_FILE, ASSET_FORMAT, FORMAT_READERS, FaceAsset
from faceset.dataset.make import make_dataset
from faceset.dataset.reader import fit_folder, open_dataset
from faceset.dataset.spec import DatasetSpec
from faceset.errors import FacesetError
from faceset.image.io import read_image, write_image
from faceset.image.landmarks import write_landmarks
from faceset.scene import Pose

from .synthetic_faces import synthetic_photo

SPEC = {
    "size": 32,
    "poses": {"yaw": [-20, 20], "pitch": 0},
    "lights": {"azimuth": [0, 30], "elevation": 0},
    "fit": {"optimizer": "lm", "shape_modes": 10, "texture_size": 64},
    "model": "synthetic",
    "fits": 2,
}


@pytest.fixture(scope="module")
def dataset_dir(tmp_path_factory, synthetic):
    folder = tmp_path_factory.mktemp("reader")
    photo = synthetic_photo(synthetic, np.random.default_rng(5), size=192, pose=Pose(yaw=6.0))
    write_image(folder / "bea.png", photo.image)
    write_landmarks(folder / "bea.pts", photo.landmarks)
    out = folder / "out"
    make_dataset(folder / "bea.png", out, DatasetSpec.parse(SPEC), synthetic, quiet=True)
    return out


def test_the_reader_gives_what_make_wrote(dataset_dir):
    dataset = open_dataset(dataset_dir)
    manifest = pq.read_table(dataset_dir / "manifest.parquet").to_pylist()
    rows = dataset.rows()
    assert len(rows) == 4 and rows == manifest
    assert dataset.rows(["index", "yaw"]) == [{"index": r["index"], "yaw": r["yaw"]} for r in rows]
    assert sorted({r["yaw"] for r in rows}) == [-20.0, 20.0]
    assert dataset.identities == ("bea",)
    assert dataset.spec.data == DatasetSpec.parse(SPEC).data
    assert dataset.spec.data["fits"] == 2
    # the k-th fit lies in its own folder and came from its own seed
    first, second = dataset.fit("bea"), dataset.fit("bea", 1)
    assert dataset.fit_folder("bea", 1) == fit_folder(dataset_dir, "bea", 1)
    assert (dataset.fit_folder("bea", 1) / ASSET_FILE).is_file()
    assert dataset.fit_folder("bea", 1).parent == dataset.fit_folder("bea")
    assert first["model"] == second["model"] == "synthetic"
    assert abs(first["yaw"] - 6.0) < 4.0 and len(first["landmarks"]) == 68
    assert "psnr" in first["fidelity"]
    path = dataset.image_of(rows[3]["index"])
    assert path == dataset_dir / rows[3]["file_name"]
    assert read_image(path).shape == (32, 32, 3)
    assert dataset.image_of(10_000) is None


def test_the_reader_refuses_what_is_not_a_dataset_in_one_line(dataset_dir, tmp_path):
    with pytest.raises(FacesetError, match="not a finished faceset dataset") as info:
        open_dataset(tmp_path)
    assert "\n" not in str(info.value)
    with pytest.raises(FacesetError, match="no readable fit of 'zoe'"):
        open_dataset(dataset_dir).fit("zoe")


def _rewrite(path, out, meta_change, drop=()):
    """A copy of the asset at ``path`` in ``out`` with its meta changed and arrays dropped."""
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files if k not in drop}
    meta = json.loads(str(arrays.pop("meta")))
    meta_change(meta)
    np.savez_compressed(out, meta=np.array(json.dumps(meta)), **arrays)
    return out


def test_an_asset_records_its_format_and_is_read_back_whole(dataset_dir):
    path = fit_folder(dataset_dir, "bea") / ASSET_FILE
    with np.load(path) as data:
        assert json.loads(str(data["meta"]))["format"] == ASSET_FORMAT
    asset = FaceAsset.load(path)
    assert ASSET_FORMAT in FORMAT_READERS
    assert asset.opacity is not None and asset.inner is not None and asset.original is not None
    assert asset.opacity.dtype == np.float32 and 0.0 <= asset.opacity.min() <= 1.0


def test_an_old_format_asset_is_read_by_its_own_reader(dataset_dir, tmp_path):
    """A format-1 file (written before the format was recorded in it, before the opacity, the
    inner triangles and the frame as photographed, with a square frame side): opaque, every
    triangle drawn, the same geometry and albedo."""
    path = fit_folder(dataset_dir, "bea") / ASSET_FILE
    current = FaceAsset.load(path)

    def to_format_1(meta):
        del meta["format"]
        meta["frame_side"] = meta.pop("frame_size")[0]

    old = _rewrite(path, tmp_path / "old.npz", to_format_1, ("opacity", "inner", "original"))
    asset = FaceAsset.load(old)
    assert asset.opacity is None and asset.inner is None and asset.original is None
    assert asset.frame_size == (current.frame_size[0],) * 2
    assert np.array_equal(asset.neutral, current.neutral)
    assert np.array_equal(asset.albedo, current.albedo)
    assert asset.texture_over("original") is asset.albedo  # no opacity: drawn whole
    with pytest.raises(FacesetError, match="predates background 'original'"):
        asset.original_at(32)
    with pytest.raises(FacesetError, match="lacks inner, original"):
        asset.save(tmp_path / "again.npz")  # never written as a format it does not fill
    # an unrecorded file with the opacity is format 2's
    unrecorded = _rewrite(path, tmp_path / "unrecorded.npz", lambda m: m.pop("format"))
    assert np.array_equal(FaceAsset.load(unrecorded).opacity, current.opacity)


@pytest.mark.parametrize(
    "version, words",
    [(ASSET_FORMAT + 1, "newer than this faceset reads"), (0, "which faceset never wrote")],
)
def test_an_unknown_asset_format_is_refused_in_one_line(dataset_dir, tmp_path, version, words):
    path = fit_folder(dataset_dir, "bea") / ASSET_FILE
    other = _rewrite(path, tmp_path / "other.npz", lambda m: m.update(format=version))
    with pytest.raises(FacesetError) as info:
        FaceAsset.load(other)
    message = str(info.value)
    assert words in message and f"format {version}" in message and "\n" not in message
    assert f"reads formats {', '.join(map(str, sorted(FORMAT_READERS)))}" in message


@pytest.fixture(scope="module")
def baked(synthetic):
    """A face asset of a synthetic photo with an open mouth, two blendshapes and the face as
    photographed, and the coefficients it was fitted with."""
    from faceset import reconstruct as rc
    from faceset.fitting.pipeline import FitOptions

    jaw = np.zeros(synthetic.n_expressions, np.float32)
    jaw[synthetic.expression_names.index("jawOpen")] = 0.8
    photo = synthetic_photo(
        synthetic, np.random.default_rng(8), size=128, pose=Pose(yaw=10.0), expression=jaw
    )
    observation = rc.observe(photo.image, landmarks=photo.landmarks)
    fitted = rc.fit(observation, synthetic, FitOptions(optimizer="lm", shape_modes=10))
    blendshapes = ["jawOpen", synthetic.expression_names[-1]]
    made = rc.bake(
        rc.texture(fitted, size=64),
        identity="cy",
        source="cy.png",
        blendshapes=blendshapes,
        framing=2.0,
        photographed=True,
    )
    return made.asset, fitted.fit


def test_asset_vertices_are_the_models_shape_to_the_bit(baked, synthetic, tmp_path):
    """The asset evaluates its faces with eq 3.4's one function: its neutral face under any
    blendshape weights is the model's shape at the fitted identity and those weights, and its
    face as photographed is the fit's own, bit for bit, also once saved and read back."""
    from faceset.model.morphable import evaluate_shape

    asset, fit = baked
    alpha = fit.scene.coefficients.shape
    index = [synthetic.expression_names.index(n) for n in asset.blendshapes]
    weights = {asset.blendshapes[0]: 0.7, asset.blendshapes[1]: 0.35}
    expected = evaluate_shape(synthetic, alpha, [0.7, 0.35], expressions=index)
    again = FaceAsset.load(asset.save(tmp_path / ASSET_FILE))
    for a in (asset, again):
        assert np.array_equal(a.vertices(weights), expected)
        assert np.array_equal(a.vertices(), evaluate_shape(synthetic, alpha))
        assert np.array_equal(a.vertices(photographed=True), fit.vertices)
        assert np.array_equal(
            a.vertices(photographed=True), synthetic.shape(alpha, fit.scene.coefficients.expression)
        )
    assert not np.allclose(expected, asset.vertices(), atol=1e-3)  # the weights move it
    with pytest.raises(FacesetError, match="no blendshape 'mouthSmile_X'"):
        asset.vertices({"mouthSmile_X": 1.0})


def test_a_format_2_asset_loads_and_renders_the_faces_it_rendered(baked, tmp_path):
    """Format 2 stored the face as photographed as offsets from the neutral face: its reader
    makes the same vertices that format's code rendered (neutral + offsets), and its other
    faces are the current format's."""
    asset, _ = baked
    path = asset.save(tmp_path / ASSET_FILE)
    offsets = asset.photographed - asset.neutral

    def to_format_2(meta):
        meta["format"] = 2

    old = _rewrite(path, tmp_path / "format2.npz", to_format_2, ("photographed",))
    with np.load(old) as data:
        arrays = {k: data[k] for k in data.files}
    np.savez_compressed(old, **arrays, photographed=offsets)
    loaded = FaceAsset.load(old)
    assert np.array_equal(loaded.vertices(photographed=True), asset.neutral + offsets)
    assert np.allclose(loaded.vertices(photographed=True), asset.photographed, atol=1e-5)
    weights = {asset.blendshapes[0]: 0.5}
    assert np.array_equal(loaded.vertices(weights), asset.vertices(weights))
    assert np.allclose(loaded.photographed_offsets(), offsets, atol=1e-5)
