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
