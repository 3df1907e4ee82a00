"""The on-disk cache of model precomputations: cached equals fresh exactly; a cache file of
another model, of other code, or a corrupt one is rebuilt, never used."""

from __future__ import annotations

import numpy as np
import pytest

from faceset.model import precomputed
from faceset.model.synthetic import synthetic_model
from faceset.texture import extract

SIZE = 64


def _fresh(model) -> dict[str, np.ndarray]:
    return extract._atlas_arrays(model.surfaces(), SIZE)


def _atlas_file(model):
    params = {"size": SIZE, "code": precomputed.code_digest(extract.ATLAS_MODULES)}
    return precomputed.cache_path(model, "atlas", params)


def _as_arrays(atlas: extract.PreparedAtlas) -> dict[str, np.ndarray]:
    t = atlas.texels
    out = {
        "size": np.int64(t.size),
        "tiles": np.int64(t.tiles),
        "triangle": t.triangle,
        "barycentric": t.barycentric,
        "corner_uv": t.corner_uv,
    }
    out.update({name: getattr(atlas, name) for name in extract.PREPARED_MASKS})
    return out


def _assert_equal(got: dict, want: dict) -> None:
    assert sorted(got) == sorted(want)
    for name in want:
        assert np.asarray(got[name]).dtype == np.asarray(want[name]).dtype, name
        assert np.array_equal(got[name], want[name]), name


@pytest.fixture
def prepared():
    """prepared_atlas without its in-process memo: every call goes to the disk cache."""
    extract.prepared_atlas.cache_clear()
    yield lambda model: extract.prepared_atlas.__wrapped__(model, SIZE)
    extract.prepared_atlas.cache_clear()


def test_cached_atlas_equals_fresh_exactly(synthetic, prepared, monkeypatch):
    fresh = _fresh(synthetic)
    assert fresh["mirror"].max() >= 0 and fresh["scalp"].any()  # a non-trivial atlas
    first = prepared(synthetic)
    assert _atlas_file(synthetic).is_file()
    _assert_equal(_as_arrays(first), fresh)

    def no_recompute(*args):
        raise AssertionError("recomputed although a valid cache file is there")

    monkeypatch.setattr(extract, "_atlas_arrays", no_recompute)
    _assert_equal(_as_arrays(prepared(synthetic)), fresh)


def test_model_key_sees_every_array_and_region(synthetic):
    from dataclasses import replace

    key = precomputed.model_key(synthetic)
    assert precomputed.model_key(replace(synthetic)) == key  # a copy: the same key
    regions = dict(synthetic.regions)
    name = sorted(regions)[0]
    regions[name] = regions[name][1:]
    assert precomputed.model_key(replace(synthetic, regions=regions)) != key
    mean = synthetic.mean.copy()
    mean[0, 0] = np.nextafter(mean[0, 0], np.float32(np.inf))
    assert precomputed.model_key(replace(synthetic, mean=mean)) != key


def test_cache_of_another_model_is_rebuilt(synthetic, prepared):
    other = synthetic_model(shape_modes=8)
    assert precomputed.model_key(other) != precomputed.model_key(synthetic)
    prepared(synthetic)
    # the other model's file name holding this model's atlas: its stored key does not match
    _atlas_file(other).write_bytes(_atlas_file(synthetic).read_bytes())
    _assert_equal(_as_arrays(prepared(other)), _fresh(other))
    key = precomputed.precomputation_key(
        other, "atlas", {"size": SIZE, "code": precomputed.code_digest(extract.ATLAS_MODULES)}
    )
    with np.load(_atlas_file(other)) as stored:
        assert str(stored[precomputed.KEY_ENTRY]) == key  # replaced by the rebuilt one


@pytest.mark.parametrize("damage", ["truncated", "garbage", "missing_key"])
def test_corrupt_cache_file_is_rebuilt(synthetic, prepared, damage):
    prepared(synthetic)
    path = _atlas_file(synthetic)
    data = path.read_bytes()
    if damage == "truncated":
        path.write_bytes(data[: len(data) // 2])
    elif damage == "garbage":
        path.write_bytes(b"\x00" * 1000)
    else:
        np.savez(path, mirror=np.zeros(3))
    _assert_equal(_as_arrays(prepared(synthetic)), _fresh(synthetic))
    with np.load(path) as stored:  # the damaged file was replaced by a whole one
        assert precomputed.KEY_ENTRY in stored.files


def test_key_follows_model_params_and_code(synthetic, tmp_path, monkeypatch):
    calls = []

    def compute():
        calls.append(1)
        return {"x": np.arange(5, dtype=np.int16)}

    first = precomputed.cached_arrays(synthetic, "demo", {"n": 1}, compute)
    again = precomputed.cached_arrays(synthetic, "demo", {"n": 1}, compute)
    assert len(calls) == 1 and again["x"].dtype == np.int16
    assert np.array_equal(first["x"], again["x"])
    precomputed.cached_arrays(synthetic, "demo", {"n": 2}, compute)
    assert len(calls) == 2
    monkeypatch.setattr(precomputed, "FORMAT_VERSION", precomputed.FORMAT_VERSION + 1)
    precomputed.cached_arrays(synthetic, "demo", {"n": 1}, compute)
    assert len(calls) == 3
    module = tmp_path / "demo_module.py"
    module.write_text("A = 1\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    import demo_module  # noqa: F401  (code_digest reads imported modules)

    before = precomputed.code_digest(["demo_module"])
    module.write_text("A = 2\n")
    assert precomputed.code_digest(["demo_module"]) != before


def test_unwritable_cache_warns_and_computes(synthetic, tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    monkeypatch.setenv("FACESET_CACHE", str(blocker))
    with pytest.warns(UserWarning, match="cannot write the model cache"):
        out = precomputed.cached_arrays(synthetic, "demo", {}, lambda: {"x": np.ones(2)})
    assert np.array_equal(out["x"], np.ones(2))
