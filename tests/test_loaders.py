"""Each loader on small files written here in the exact layout of the real ones."""

import json

import h5py
import numpy as np
import pytest
import scipy.io

from faceset.errors import ModelFormatError
from faceset.model.bfm import load_bfm2009, load_bfm_h5
from faceset.model.ict import load_ict_folder
from faceset.model.npz import load_npz, save_npz
from faceset.model.obj import read_obj, write_obj


def quad_grid(n=4):
    """An n x n vertex grid of quads facing +z, with one UV per vertex."""
    s = np.linspace(-1, 1, n)
    x, y = np.meshgrid(s, s)
    vertices = np.stack([x.ravel(), y.ravel(), np.zeros(n * n)], 1).astype(np.float32)
    quads = [
        (i * n + j, i * n + j + 1, (i + 1) * n + j + 1, (i + 1) * n + j)
        for i in range(n - 1)
        for j in range(n - 1)
    ]
    uv = (vertices[:, :2] + 1) / 2
    return vertices, np.array(quads), uv


def write_quad_obj(path, vertices, quads=None, uv=None):
    lines = [f"v {x} {y} {z}" for x, y, z in vertices]
    if uv is not None:
        lines += [f"vt {u} {v}" for u, v in uv]
    if quads is not None:
        for q in quads:
            lines.append("f " + " ".join(f"{i + 1}/{i + 1}" for i in q))
    path.write_text("\n".join(lines) + "\n")


def make_facex_folder(root, n_identities=3, expressions=("jawOpen", "mouthSmile_L")):
    folder = root / "FaceXModel"
    folder.mkdir(parents=True)
    vertices, quads, uv = quad_grid()
    write_quad_obj(folder / "generic_neutral_mesh.obj", vertices, quads, uv)
    rng = np.random.default_rng(1)
    deltas = rng.normal(0, 0.1, (n_identities + len(expressions),) + vertices.shape)
    for i in range(n_identities):
        write_quad_obj(folder / f"identity{i:03d}.obj", vertices + deltas[i], quads, uv)
    for k, name in enumerate(expressions):
        write_quad_obj(folder / f"{name}.obj", vertices + deltas[n_identities + k], quads, uv)
    (folder / "vertex_indices.json").write_text(json.dumps({"expressions": list(expressions)}))
    return folder, vertices, quads, deltas


def test_ict_folder(tmp_path):
    folder, vertices, quads, deltas = make_facex_folder(tmp_path)
    model = load_ict_folder(tmp_path, progress=False)  # finds FaceXModel inside
    assert model.n_vertices == 16 and model.n_shape_modes == 3 and model.n_expressions == 2
    assert model.expression_names == ("jawOpen", "mouthSmile_L")
    assert len(model.triangles) == 2 * len(quads)
    assert np.allclose(model.shape_basis, deltas[:3], atol=1e-5)
    assert np.allclose(model.expression_basis, deltas[3:], atol=1e-5)
    # quad (a, b, c, d) splits into (a, b, c) and (a, c, d), UV corners alike
    a, b, c, d = quads[0]
    assert model.triangles[:2].tolist() == [[a, b, c], [a, c, d]]
    assert model.triangle_uv[:2].tolist() == [[a, b, c], [a, c, d]]
    assert model.landmarks is None  # not ICT's topology


def test_ict_folder_errors(tmp_path):
    folder, *_ = make_facex_folder(tmp_path)
    (folder / "mouthSmile_L.obj").unlink()
    with pytest.raises(ModelFormatError, match="lacks 1 morph targets"):
        load_ict_folder(folder, progress=False)
    with pytest.raises(ModelFormatError, match="no ICT-FaceKit"):
        load_ict_folder(tmp_path / "nowhere", progress=False)


def test_npz_round_trip(tmp_path, synthetic):
    path = save_npz(synthetic, tmp_path / "m.npz")
    loaded = load_npz(path)
    assert loaded.name == "synthetic"
    for key in ("mean", "shape_basis", "expression_basis", "colour_mean", "colour_basis", "uv"):
        assert np.allclose(getattr(loaded, key), getattr(synthetic, key))
    assert np.array_equal(loaded.triangles, synthetic.triangles)
    assert np.array_equal(loaded.triangle_uv, synthetic.triangle_uv)
    assert np.array_equal(loaded.landmarks, synthetic.landmarks)
    assert loaded.expression_names == synthetic.expression_names
    assert {k: len(v) for k, v in loaded.regions.items()} == {
        k: len(v) for k, v in synthetic.regions.items()
    }


def test_npz_with_ict_layout(tmp_path):
    """The ICT npz keys: float16 deltas, padded polygons, geometry ranges."""
    vertices, quads, uv = quad_grid()
    faces = np.concatenate([quads, [[0, 1, 4, 4]]]).astype(np.int32)  # one triangle
    np.savez(
        tmp_path / "ict_like.npz",
        neutral=vertices,
        identity=np.ones((2, 16, 3), np.float16),
        expression=np.zeros((1, 16, 3), np.float16),
        expression_names=np.array(["jawOpen"]),
        faces=faces,
        face_uv=faces,
        uv=uv,
        landmarks68=np.arange(68, dtype=np.int32) % 16,
        geometry_names=np.array(["face", "back"]),
        geometry_vertex_range=np.array([[0, 8], [8, 16]], np.int32),
        geometry_face_range=np.array([[0, 5], [5, 10]], np.int32),
    )
    model = load_npz(tmp_path / "ict_like.npz")
    assert model.shape_basis.dtype == np.float32
    assert len(model.triangles) == 2 * 9 + 1
    assert model.triangles[-1].tolist() == [0, 1, 4]
    assert model.regions["back"].tolist() == list(range(8, 16))


def test_npz_errors(tmp_path):
    (tmp_path / "bad.npz").write_bytes(b"not a zip")
    with pytest.raises(ModelFormatError, match="cannot read"):
        load_npz(tmp_path / "bad.npz")
    np.savez(tmp_path / "other.npz", x=np.zeros(3))
    with pytest.raises(ModelFormatError, match="missing neutral"):
        load_npz(tmp_path / "other.npz")


def octahedron_mm():
    vertices = np.array(
        [[10, 0, 0], [-10, 0, 0], [0, 10, 0], [0, -10, 0], [0, 0, 10], [0, 0, -10]], float
    )
    # clockwise seen from outside: the loader must flip these
    outward = [
        (0, 2, 4),
        (2, 1, 4),
        (1, 3, 4),
        (3, 0, 4),
        (2, 0, 5),
        (1, 2, 5),
        (3, 1, 5),
        (0, 3, 5),
    ]
    clockwise = np.array([(a, c, b) for a, b, c in outward])
    return vertices, clockwise


def test_bfm2009(tmp_path):
    vertices, triangles = octahedron_mm()
    rng = np.random.default_rng(0)
    pcs, _ = np.linalg.qr(rng.normal(size=(18, 3)))
    ev = np.array([[30.0], [20.0], [10.0]])
    scipy.io.savemat(
        tmp_path / "01_MorphableModel.mat",
        {
            "shapeMU": vertices.reshape(-1, 1),
            "shapePC": pcs,
            "shapeEV": ev,
            "texMU": np.full((18, 1), 127.5),
            "texPC": pcs,
            "texEV": ev,
            "tl": triangles + 1,
        },
    )
    model = load_bfm2009(tmp_path / "01_MorphableModel.mat")
    assert np.allclose(model.mean, vertices / 10)  # mm -> cm
    assert np.allclose(model.shape_basis[1], (pcs[:, 1] * 20.0).reshape(6, 3) / 10, atol=1e-6)
    assert np.allclose(model.colour_mean, 0.5)
    assert np.allclose(model.colour_basis[0], (pcs[:, 0] * 30.0).reshape(6, 3) / 255, atol=1e-6)
    # re-oriented counter-clockwise from outside
    a, b, c = model.mean[model.triangles[0]]
    assert np.dot(np.cross(b - a, c - a), (a + b + c) / 3) > 0
    assert model.uv.shape == (6, 2) and model.landmarks is None


def test_bfm_h5(tmp_path):
    vertices, triangles = octahedron_mm()
    rng = np.random.default_rng(0)
    basis, _ = np.linalg.qr(rng.normal(size=(18, 4)))
    with h5py.File(tmp_path / "model2017.h5", "w") as fh:
        for group, mean, var in (
            ("shape", vertices.ravel(), [400.0, 100.0, 25.0, 4.0]),
            ("color", np.full(18, 0.25), [0.01, 0.004, 0.001, 0.0005]),
            ("expression", np.zeros(18), [9.0, 4.0, 1.0, 0.25]),
        ):
            fh[f"{group}/model/mean"] = mean
            fh[f"{group}/model/pcaBasis"] = basis
            fh[f"{group}/model/pcaVariance"] = np.array(var)
        fh["shape/representer/points"] = vertices.T
        fh["shape/representer/cells"] = triangles.T
    model = load_bfm_h5(tmp_path / "model2017.h5", landmarks=np.arange(68) % 6)
    assert model.n_shape_modes == 4 and model.n_expressions == 4
    assert np.allclose(model.shape_basis[0], (basis[:, 0] * 20.0).reshape(6, 3) / 10, atol=1e-6)
    assert np.allclose(model.expression_basis[2], (basis[:, 2] * 1.0).reshape(6, 3) / 10, atol=1e-6)
    assert np.allclose(model.colour_mean, 0.25)
    assert len(model.landmarks) == 68
    with pytest.raises(ModelFormatError, match="68"):
        load_bfm_h5(tmp_path / "model2017.h5", landmarks=[1, 2, 3])


def test_obj_round_trip_and_negative_indices(tmp_path):
    vertices, quads, uv = quad_grid(3)
    tris = np.array([[0, 1, 4], [0, 4, 3]])
    write_obj(tmp_path / "m.obj", vertices, tris, uv, tris)
    mesh = read_obj(tmp_path / "m.obj")
    assert np.allclose(mesh.vertices, vertices, atol=1e-6)
    assert mesh.polygons[:, :3].tolist() == tris.tolist()
    (tmp_path / "neg.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3 -2 -1\n")
    assert read_obj(tmp_path / "neg.obj").polygons[0].tolist() == [0, 1, 2, 2]
    (tmp_path / "bad.obj").write_text("v 0 0 0\nf 1 2 3\n")
    with pytest.raises(ModelFormatError, match="missing vertex"):
        read_obj(tmp_path / "bad.obj")


# -- hostile and damaged model files: one line naming the file and the problem ----------------


def tiny_arrays() -> dict:
    """The arrays of a small valid npz model (a 4 x 4 quad grid, 2 identity modes)."""
    vertices, quads, uv = quad_grid()
    rng = np.random.default_rng(3)
    return {
        "neutral": vertices,
        "identity": rng.normal(0, 0.1, (2,) + vertices.shape).astype(np.float32),
        "faces": quads.astype(np.int32),
        "face_uv": quads.astype(np.int32),
        "uv": uv.astype(np.float32),
        "landmarks68": (np.arange(68) % 16).astype(np.int32),
    }


def _npz(path, **arrays):
    np.savez(path, **arrays)
    return path


def _one_line_error(call, match):
    with pytest.raises(ModelFormatError, match=match) as info:
        call()
    assert "\n" not in str(info.value)
    return str(info.value)


def test_a_valid_tiny_npz_loads(tmp_path):
    model = load_npz(_npz(tmp_path / "ok.npz", **tiny_arrays()))
    assert model.n_vertices == 16 and len(model.landmarks) == 68


@pytest.mark.parametrize(
    "change, match",
    [
        ({"identity": np.array([{"a": 1}], dtype=object)}, "Python objects"),
        ({"faces": np.array([[0, 1, 2]] * 9, np.int32)}, "faces must be \\(P, 4\\)"),
        ({"identity": np.zeros((2, 15, 3), np.float32)}, "identity has 15 along axis 1"),
        ({"neutral": np.full((16, 3), np.nan, np.float32)}, "NaN or infinite"),
        ({"identity": np.full((2, 16, 3), np.inf, np.float32)}, "NaN or infinite"),
        ({"face_uv": np.full((9, 4), 99, np.int32)}, "texture coordinate index \\(99\\)"),
        ({"landmarks68": np.arange(10, dtype=np.int32)}, "10 vertices, 68 needed"),
        ({"neutral": np.zeros((16, 2), np.float32)}, "neutral must be \\(N, 3\\)"),
        ({"faces": np.full((9, 4), 500, np.int32)}, "out of range"),
    ],
)
def test_damaged_npz_models_are_refused_at_load(tmp_path, change, match):
    arrays = {**tiny_arrays(), **change}
    if change.get("identity") is not None and change["identity"].dtype == object:
        path = tmp_path / "m.npz"
        np.savez(path, **{k: v for k, v in arrays.items()}, allow_pickle=True)
    else:
        path = _npz(tmp_path / "m.npz", **arrays)
    message = _one_line_error(lambda: load_npz(path), match)
    assert str(path) in message


def test_an_empty_npz_and_a_folder_are_refused(tmp_path):
    _npz(tmp_path / "empty.npz")
    _one_line_error(lambda: load_npz(tmp_path / "empty.npz"), "no arrays")
    (tmp_path / "dir.npz").mkdir()
    _one_line_error(lambda: load_npz(tmp_path / "dir.npz"), "is a folder")


def test_an_array_header_declaring_gigabytes_is_refused_before_loading(tmp_path):
    """An .npy header says (10^9, 3) float64 (24 GB); the data is not there at all."""
    import io
    import zipfile

    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        header, {"descr": "<f8", "fortran_order": False, "shape": (10**9, 3)}
    )
    path = tmp_path / "huge.npz"
    with zipfile.ZipFile(path, "w") as z:
        for name, value in tiny_arrays().items():
            if name == "identity":
                continue
            buffer = io.BytesIO()
            np.save(buffer, value)
            z.writestr(f"{name}.npy", buffer.getvalue())
        z.writestr("identity.npy", header.getvalue())  # the header alone, no data
    _one_line_error(lambda: load_npz(path), "declares shape \\(1000000000, 3\\)")


@pytest.mark.parametrize(
    "text, match",
    [
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf a/b 2 3\n", "line 4: a face corner"),
        ("v 0 0 0\nv 1 0 0\nv nan 1 0\nf 1 2 3\n", "NaN or infinite"),
        ("v 0 0 0\nv 1 0 0\nv 0 inf 0\nf 1 2 3\n", "NaN or infinite"),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/1 2/7 3/1\n", "missing texture coordinate"),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3 1 2\n", "triangles and quads"),
        ("v 0 0\n", "malformed vertex"),
    ],
)
def test_damaged_obj_files_are_refused(tmp_path, text, match):
    (tmp_path / "m.obj").write_text(text)
    _one_line_error(lambda: read_obj(tmp_path / "m.obj"), match)


def bfm2009_arrays() -> dict:
    """The arrays of a valid BFM 2009 ``.mat`` (an octahedron, three modes, 1-based faces)."""
    vertices, triangles = octahedron_mm()
    return {
        "shapeMU": vertices.reshape(-1, 1),
        "shapePC": np.eye(18)[:, :3],
        "shapeEV": np.ones((3, 1)),
        "texMU": np.full((18, 1), 127.5),
        "texPC": np.eye(18)[:, :3],
        "texEV": np.ones((3, 1)),
        "tl": triangles + 1,
    }


def test_wrong_mat_and_h5_layouts_are_refused(tmp_path):
    good = bfm2009_arrays()
    for key, value in (
        ("shapeMU", np.zeros((17, 1))),
        ("shapePC", np.zeros((5, 3))),
        ("tl", np.full((8, 3), 99)),
        ("shapeMU", np.full((18, 1), np.nan)),
        ("tl", np.array([["a"]])),
    ):
        scipy.io.savemat(tmp_path / "bad.mat", {**good, key: value})
        _one_line_error(lambda: load_bfm2009(tmp_path / "bad.mat"), str(tmp_path / "bad.mat"))
    with h5py.File(tmp_path / "bad.h5", "w") as fh:
        fh["shape/model"] = np.zeros(3)  # a dataset where a group belongs
    _one_line_error(lambda: load_bfm_h5(tmp_path / "bad.h5"), "bad.h5")
    (tmp_path / "text.h5").write_text("not hdf5")
    _one_line_error(lambda: load_bfm_h5(tmp_path / "text.h5"), "cannot read")


# -- fuzz ----------------------------------------------------------------------------------------

from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from hypothesis.extra import numpy as hnp  # noqa: E402

ARRAYS = hnp.arrays(
    dtype=st.sampled_from([np.float32, np.float64, np.int32, np.int64, np.float16, np.bool_]),
    shape=hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=20),
)
FUZZ = settings(
    max_examples=120,
    deadline=3000,
    database=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)


@FUZZ
@given(replaced=st.dictionaries(st.sampled_from(sorted(tiny_arrays())), ARRAYS, max_size=3))
def test_fuzzed_npz_models_load_or_fail_in_one_line(tmp_path, replaced):
    path = _npz(tmp_path / "f.npz", **{**tiny_arrays(), **replaced})
    try:
        model = load_npz(path)
    except ModelFormatError as exc:
        assert "\n" not in str(exc) and str(path) in str(exc)
    else:
        assert np.isfinite(model.mean).all() and len(model.triangles)


OBJ_LINES = st.lists(
    st.one_of(
        st.builds(
            lambda xs: "v " + " ".join(xs),
            st.lists(st.sampled_from(["0", "1", "-1", "nan", "inf", "x", "1e40"]), max_size=4),
        ),
        st.builds(
            lambda xs: "vt " + " ".join(xs), st.lists(st.sampled_from(["0", "1"]), max_size=3)
        ),
        st.builds(
            lambda xs: "f " + " ".join(xs),
            st.lists(
                st.sampled_from(["1", "2", "3", "-1", "0", "9", "1/1", "2/2", "a/b", "1//1", "/"]),
                max_size=5,
            ),
        ),
        st.text(max_size=10),
    ),
    max_size=12,
)


@FUZZ
@given(lines=OBJ_LINES)
def test_fuzzed_obj_files_load_or_fail_in_one_line(tmp_path, lines):
    path = tmp_path / "f.obj"
    path.write_text("\n".join(lines), errors="replace")
    try:
        mesh = read_obj(path)
    except ModelFormatError as exc:
        assert "\n" not in str(exc)
    else:
        assert np.isfinite(mesh.vertices).all()


@FUZZ
@given(
    replaced=st.dictionaries(
        st.sampled_from(["shapeMU", "shapePC", "shapeEV", "texMU", "texPC", "texEV", "tl"]),
        hnp.arrays(
            dtype=st.sampled_from([np.float64, np.int32]),
            shape=hnp.array_shapes(min_dims=1, max_dims=2, min_side=1, max_side=20),
        ),
        max_size=2,
    )
)
def test_fuzzed_bfm2009_files_load_or_fail_in_one_line(tmp_path, replaced):
    good = bfm2009_arrays()
    scipy.io.savemat(tmp_path / "f.mat", {**good, **replaced})
    try:
        load_bfm2009(tmp_path / "f.mat")
    except ModelFormatError as exc:
        assert "\n" not in str(exc)
