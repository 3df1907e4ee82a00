"""MediaPipe's face mesh as the landmarker (``--landmarker mediapipe``): the point mapping, the
choice of face, the error without mediapipe, and a known pose recovered from renders (skipped
without mediapipe 0.10.14 or the ICT model)."""

import csv
import sys

import numpy as np
import pytest

from faceset import reconstruct as rc
from faceset.errors import FacesetError, ParameterError
from faceset.fitting.pipeline import FitOptions, Fitter
from faceset.image import mesh
from faceset.image.detect import FaceBox


def test_mesh_points_are_distinct_points_of_the_mesh():
    assert mesh.MESH_POINTS.shape == (68,)
    assert len(set(mesh.MESH_POINTS.tolist())) == 68
    assert mesh.MESH_POINTS.min() >= 0 and mesh.MESH_POINTS.max() < 468


def test_the_ict_table_lies_beside_the_ibug_vertices(ict):
    vertices = ict.data.landmark_vertices("mediapipe", ict.n_vertices)
    assert vertices is not None and vertices.shape == (68,)
    assert np.isin(vertices, ict.regions["face"]).all()
    # the same facial points up to how the two markups place them: within 1.5 cm (the
    # inter-ocular distance is 8.9 cm); a wrong or shifted index lands far away
    d = np.linalg.norm(ict.mean[vertices] - ict.mean[ict.landmarks], axis=1)
    assert d.max() < 1.5, f"point {d.argmax()} is {d.max():.2f} cm from its iBUG vertex"


def test_a_model_without_a_table_has_none(synthetic):
    assert synthetic.data.landmark_vertices("mediapipe", synthetic.n_vertices) is None


def _fake_mesh(x0, y0, side):
    rng = np.random.default_rng(0)
    return np.c_[rng.uniform(x0, x0 + side, 478), rng.uniform(y0, y0 + side, 478), np.zeros(478)]


def test_the_mesh_of_the_chosen_face_is_taken():
    left, right = _fake_mesh(10, 10, 50), _fake_mesh(200, 20, 80)
    got = mesh.choose([left, right], FaceBox(195, 15, 85, 85, "hog"))
    assert np.array_equal(got, right[mesh.MESH_POINTS, :2])
    assert mesh.choose([left, right], FaceBox(100, 300, 40, 40, "hog")) is None
    assert mesh.choose([], FaceBox(195, 15, 85, 85, "hog")) is None


def test_an_unknown_landmarker_is_refused():
    with pytest.raises(ParameterError, match="landmarker"):
        FitOptions(landmarker="openface")


def test_without_mediapipe_the_error_says_how_to_install_it(monkeypatch):
    # the import fails, also of the submodules an earlier test (the selfie segmentation) loaded
    for name in [m for m in sys.modules if m.split(".")[0] == "mediapipe"] + ["mediapipe"]:
        monkeypatch.setitem(sys.modules, name, None)
    mesh._solution.cache_clear()
    try:
        assert not mesh.available()
        with pytest.raises(FacesetError, match="pip install --no-deps mediapipe==0.10.14"):
            mesh.mesh_landmarks(np.zeros((64, 64, 3), np.uint8), FaceBox(0, 0, 64, 64, "hog"))
    finally:
        mesh._solution.cache_clear()


@pytest.fixture(scope="module")
def mediapipe_ready():
    if not mesh.available():
        pytest.skip(f"needs mediapipe 0.10.14 with its bundled face mesh: {mesh.INSTALL_HINT}")


def test_the_pose_of_a_render_is_recovered(ict, mediapipe_ready, tmp_path):
    """The astronaut photo fitted with the mesh's landmarks, its head rendered at known yaws
    lit as photographed, each render fitted again from the mesh's landmarks."""
    import skimage.data

    from faceset.dataset.make import make_dataset
    from faceset.dataset.spec import DatasetSpec
    from faceset.image.io import write_image

    photo = write_image(tmp_path / "astronaut.png", skimage.data.astronaut())
    spec = DatasetSpec.parse(
        {
            "size": 256,
            "poses": {"yaw": [-30, 0, 30], "pitch": 0},
            "lights": {"azimuth": None, "elevation": None},
            "background": {"type": "colour", "colour": [0.8, 0.8, 0.8]},
            "fit": {"optimizer": "lm", "landmarker": "mediapipe"},
        }
    )
    out = tmp_path / "set"
    make_dataset(photo, out, spec, ict, quiet=True)
    fitter = Fitter(ict, FitOptions(optimizer="lm", landmarker="mediapipe"))
    rows = list(csv.DictReader((out / "images/metadata.csv").read_text().splitlines()))
    assert len(rows) == 3
    for row in rows:
        result = fitter.fit(rc.observe(out / "images" / row["file_name"], landmarker="mediapipe"))
        assert result.landmarks_source == "mediapipe"
        assert abs(result.pose.yaw - float(row["yaw"])) < 4.0, (row["yaw"], result.pose.yaw)
        assert abs(result.pose.pitch) < 5.0
        assert result.nme < 0.06
