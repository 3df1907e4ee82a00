"""The dataset spec refuses unbounded work and hostile files before any work starts, with one
line naming the key and its limit, and never echoes a huge value."""

from __future__ import annotations

import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from faceset.dataset.spec import (
    DEFAULTS,
    MAX_IMAGES,
    MAX_SHOWN,
    DatasetSpec,
    parse_spec_text,
    read_spec_file,
)
from faceset.dataset.views import read_views_csv
from faceset.errors import FacesetError, ParameterError

ALIAS_BOMB = "\n".join(
    ['a: &a ["x","x","x","x","x","x","x","x","x"]']
    + [f"{b}: &{b} [{', '.join([f'*{a}'] * 9)}]" for a, b in zip("abcdefg", "bcdefgh", strict=True)]
    + ["size: *h"]
)


@pytest.mark.parametrize(
    "data, key",
    [
        ({"random": {"count": 10_000_000}}, "random.count"),
        ({"poses": {"yaw": {"min": -90, "max": 90, "step": 0.001}}}, "grid"),
        ({"degrade": {"blur": 1e9}}, "degrade.blur"),
        ({"degrade": {"noise": [0, math.inf]}}, "degrade.noise"),
        ({"fit": {"population": 1e9}}, "fit.population"),
        ({"fit": {"generations": -1}}, "fit.generations"),
        ({"size": 4096, "supersample": 4}, "size x supersample"),
        ({"size": math.nan}, "size"),
        ({"random": {"count": 3, "azimuth": [-1e308, 1e308]}}, "random.azimuth"),
        ({"views": [1, 2, "x"]}, "views[0]"),
        ({"camera": {"distance": math.nan}}, "camera.distance"),
        ({"jitter": {"count": 1000}, "random": {"count": 1000}}, "jitter.count"),
        ({"lights": {"ambient_share": math.inf}}, "lights.ambient_share"),
        ({"background": {"colour": [0.5, math.nan, 0.5]}}, "background.colour"),
    ],
)
def test_unbounded_values_are_refused_naming_the_key(data, key):
    with pytest.raises(ParameterError) as info:
        DatasetSpec.parse(data)
    message = str(info.value)
    assert key in message and "\n" not in message and len(message) < 300


def test_a_huge_value_is_not_echoed():
    with pytest.raises(ParameterError) as info:
        DatasetSpec.parse({"size": "x" * 10**6})
    assert len(str(info.value)) < 3 * MAX_SHOWN + 100 and "1000000 characters" in str(info.value)


def test_the_image_count_is_checked_before_the_views_are_made():
    # 100 x 50 x 30 grid views x 2 expressions: bounded by arithmetic, not by making them
    data = {
        "poses": {"yaw": {"min": -50, "max": 49, "step": 1}, "pitch": [0] * 50, "roll": 0},
        "lights": {"azimuth": [0] * 30, "elevation": 0},
        "expressions": ["neutral", "photo"],
    }
    with pytest.raises(ParameterError, match=f"more than the {MAX_IMAGES} limit"):
        DatasetSpec.parse(data)


def test_a_yaml_alias_bomb_is_refused_quickly(tmp_path):
    assert len(ALIAS_BOMB) < 600
    path = tmp_path / "bomb.yaml"
    path.write_text(ALIAS_BOMB)
    with pytest.raises(ParameterError, match="aliases"):
        read_spec_file(path)


def test_duplicate_keys_are_refused_in_yaml_and_json():
    with pytest.raises(ParameterError, match="duplicate key 'size' \\(line 2\\)"):
        parse_spec_text("size: 64\nsize: 128\n")
    with pytest.raises(ParameterError, match="duplicate key 'seed'"):
        parse_spec_text('{"seed": 1, "seed": 2}', ".json")
    with pytest.raises(ParameterError, match="duplicate key"):
        parse_spec_text("poses:\n  yaw: 0\n  yaw: 10\n")


def test_a_byte_order_mark_is_accepted(tmp_path):
    path = tmp_path / "spec.yaml"
    path.write_bytes(b"\xef\xbb\xbfsize: 64\n")
    assert DatasetSpec.load(path).data["size"] == 64
    views = tmp_path / "views.csv"
    views.write_bytes(b"\xef\xbb\xbfyaw,pitch\n10,5\n")
    assert read_views_csv(views)[0].yaw == 10


def test_duplicate_csv_columns_are_refused(tmp_path):
    views = tmp_path / "views.csv"
    views.write_text("yaw,pitch,yaw\n10,5,20\n")
    with pytest.raises(ParameterError, match="column 'yaw' appears twice"):
        read_views_csv(views)


# -- fuzz ---------------------------------------------------------------------------------------

SCALARS = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(10**12), max_value=10**12),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=20),
)
VALUES = st.recursive(
    SCALARS,
    lambda inner: st.one_of(
        st.lists(inner, max_size=4),
        st.dictionaries(st.sampled_from(["min", "max", "step", "count", "x"]), inner, max_size=3),
    ),
    max_leaves=8,
)
TOP_KEYS = sorted(DEFAULTS)
NESTED_KEYS = sorted({k for v in DEFAULTS.values() if isinstance(v, dict) for k in v})


@st.composite
def specs(draw):
    spec = {}
    for key in draw(st.lists(st.sampled_from(TOP_KEYS), max_size=4, unique=True)):
        if isinstance(DEFAULTS[key], dict) and draw(st.booleans()):
            inner = draw(st.lists(st.sampled_from(NESTED_KEYS), max_size=3, unique=True))
            spec[key] = {k: draw(VALUES) for k in inner}
        else:
            spec[key] = draw(VALUES)
    return spec


@settings(
    max_examples=300, deadline=2000, suppress_health_check=[HealthCheck.too_slow], database=None
)
@given(specs())
def test_fuzzed_specs_fail_with_one_line_or_parse(data):
    try:
        DatasetSpec.parse(data)
    except FacesetError as exc:
        message = str(exc)
        assert "\n" not in message and len(message) < 400, message


@settings(max_examples=200, deadline=2000, database=None)
@given(st.text(max_size=300))
def test_fuzzed_spec_texts_fail_with_one_line_or_parse(text):
    try:
        data = parse_spec_text(text)
        DatasetSpec.parse(data if isinstance(data, dict) else {"size": data})
    except FacesetError as exc:
        assert "\n" not in str(exc) and len(str(exc)) < 400
