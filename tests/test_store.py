import shutil
from dataclasses import replace

import numpy as np
import pytest

from faceset.errors import FacesetError, ModelNotFoundError
from faceset.model import store
from faceset.model.fingerprint import fingerprint
from faceset.model.ict import load_ict_folder
from faceset.model.npz import save_npz

from .test_loaders import make_facex_folder


@pytest.fixture
def no_development_models(monkeypatch):
    monkeypatch.setattr(store, "development_dirs", lambda: [])


def test_synthetic_is_built_in():
    assert store.locate("synthetic").source == "built-in"
    assert store.load_model("synthetic").n_vertices > 1000


def test_path_env_and_cache(tmp_path, monkeypatch, synthetic, no_development_models):
    path = save_npz(synthetic.truncate(4), tmp_path / "small.npz")
    assert store.load_model(str(path)).n_shape_modes == 4
    monkeypatch.setenv(store.ENV_MODEL, str(path))
    assert store.locate(None).path == path
    monkeypatch.delenv(store.ENV_MODEL)
    save_npz(synthetic.truncate(2), store.installed_path("mine"))
    assert store.locate("mine").source == "cache"
    assert store.load_model("mine").n_shape_modes == 2
    assert "mine" in [r["name"] for r in store.list_models()]


def test_missing_model_says_how_to_get_one(no_development_models, tmp_path):
    with pytest.raises(ModelNotFoundError, match="faceset models install ict"):
        store.locate("ict")
    with pytest.raises(ModelNotFoundError, match="does not exist"):
        store.locate(str(tmp_path / "nope.npz"))
    row = {r["name"]: r for r in store.list_models()}["ict"]
    assert row["status"] == "not installed"


def test_install_from_folder_and_archive(tmp_path, no_development_models):
    folder, *_ = make_facex_folder(tmp_path / "repo")
    expected = fingerprint(load_ict_folder(folder, progress=False))
    target = store.install("ict", source=str(folder), expected=expected, progress=False)
    assert target == store.installed_path("ict") and target.is_file()
    model = store.load_model("ict")
    assert model.n_vertices == 16 and model.n_shape_modes == 3
    assert store.locate("ict").source == "cache"
    # an archive of the repository works the same way
    store.uninstall("ict")
    archive = shutil.make_archive(str(tmp_path / "ICT-FaceKit"), "zip", tmp_path / "repo")
    store.install("ict", source=archive, expected=expected, progress=False)
    assert store.load_model("ict").n_expressions == 2


def test_install_rejects_a_changed_model(tmp_path, no_development_models):
    folder, vertices, quads, deltas = make_facex_folder(tmp_path / "repo")
    expected = fingerprint(load_ict_folder(folder, progress=False))
    text = (folder / "identity001.obj").read_text().splitlines()
    text[5] = "v 9 9 9"
    (folder / "identity001.obj").write_text("\n".join(text) + "\n")
    with pytest.raises(FacesetError, match="does not match the published one"):
        store.install("ict", source=str(folder), expected=expected, progress=False)
    assert not store.installed_path("ict").exists()


def test_install_without_network_is_a_clear_error():
    with pytest.raises(FacesetError, match="cannot download .* --from ARCHIVE"):
        store.install("ict", source="http://127.0.0.1:9/ict.zip", progress=False)
    with pytest.raises(FacesetError, match="does not exist"):
        store.install("ict", source="/no/such/archive.zip", progress=False)
    with pytest.raises(FacesetError, match="cannot install"):
        store.install("synthetic")


def test_install_refuses_path_traversal(tmp_path):
    import zipfile

    archive = tmp_path / "evil.zip"
    with zipfile.ZipFile(archive, "w") as zf:
        zf.writestr("../escape.txt", "x")
    with pytest.raises(FacesetError, match="outside the target folder"):
        store.install("ict", source=str(archive), progress=False)
    assert not (tmp_path / "escape.txt").exists()


def test_ict_fingerprint_matches_the_shared_model(ict):
    """The pinned hash was taken from the converted ICT model; this keeps them in step."""
    from faceset.model.fingerprint import mismatch

    assert mismatch(fingerprint(ict), store.ICT_FINGERPRINT) is None
    # one vertex of one mode moved by 1 cm is caught; float16 rounding of the deltas is not
    changed = ict.shape_basis.copy()
    changed[0, 100] += 1.0
    assert mismatch(fingerprint(replace(ict, shape_basis=changed)), store.ICT_FINGERPRINT)
    rounded = ict.expression_basis.astype(np.float16).astype(np.float32) * np.float32(1 + 1e-7)
    assert (
        mismatch(fingerprint(replace(ict, expression_basis=rounded)), store.ICT_FINGERPRINT) is None
    )
    moved = ict.mean.copy()
    moved[5, 0] += 0.001
    assert "mean_sha256" in mismatch(fingerprint(replace(ict, mean=moved)), store.ICT_FINGERPRINT)


def test_installing_a_model_file_points_at_model_and_the_variable(tmp_path, synthetic):
    path = save_npz(synthetic.truncate(2), tmp_path / "model.npz")
    with pytest.raises(FacesetError, match=r"--model .*model\.npz or FACESET_MODEL="):
        store.install("ict", source=str(path))


def test_the_model_extent_is_printed_without_float_noise(synthetic):
    extent = store.describe(synthetic)["extent_cm"]
    assert all(repr(v) == repr(round(v, 2)) and len(repr(v).split(".")[-1]) <= 2 for v in extent)
