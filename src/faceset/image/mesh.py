"""The 68 landmarks from MediaPipe's face mesh (the optional ``--landmarker mediapipe``).

MediaPipe's attention face mesh (``face_landmark_with_attention.tflite``, 478 points) places
every point on the 3D face surface, also where it is hidden, and is steadier than dlib's shape
predictor on turned faces (docs/fitting.md). Its points map to the 68 iBUG points; the jaw
points stay *fixed surface points* (the mesh's face oval), not dlib's silhouette, so the fit
does not slide them (the model data file's ``landmark_vertices.mediapipe``,
``fitting.landmarks.FixedMarkup``).

The model ships inside the ``mediapipe==0.10.14`` wheel on PyPI, so nothing is downloaded at
run time (the 1.2.x wheels bundle no models: their tasks fetch them from the network). That
wheel's declared dependencies clash with ours (``opencv-contrib-python`` beside our headless
OpenCV, ``protobuf<5``) and are not needed for the face mesh, so it is installed without
them::

    pip install --no-deps mediapipe==0.10.14 absl-py flatbuffers protobuf attrs

The mesh graph runs through mediapipe's ``SolutionBase`` with our own unpacking of the output
protos (its own ``packet_getter`` and option editing use protobuf APIs that protobuf 6+
removed): it runs with our protobuf 7 (and numpy 2).
"""

from __future__ import annotations

import atexit
import functools
import os

import numpy as np

from ..errors import FacesetError
from ..native_stderr import quiet_native_stderr
from ..released_import import import_released
from .box import FaceBox

__all__ = ["MediaPipeLandmarker", "available", "face_meshes", "ibug_points", "mesh_landmarks"]

MEDIAPIPE_VERSION = "0.10.14"
INSTALL_HINT = (
    f"pip install --no-deps mediapipe=={MEDIAPIPE_VERSION} absl-py flatbuffers protobuf attrs"
)
MAX_FACES = 5
MIN_OVERLAP = 0.3  # a mesh whose box overlaps the chosen face box less than this is another face

# Mesh point of each iBUG point. Jaw: the face-oval points nearest to dlib's jaw points on
# near-frontal photos (Pointing'04, |pan| <= 15); inside: the mesh points nearest to dlib's
# (brows, nose, eyes, outer lips) or by the mesh's topology (inner lips, whose closed-mouth
# points are ambiguous by distance).
MESH_POINTS = np.array(
    [
        127,
        234,
        93,
        132,
        172,
        136,
        149,
        148,
        152,
        400,
        378,
        365,
        397,
        361,
        323,
        454,
        356,  # jaw
        70,
        63,
        105,
        66,
        55,
        285,
        296,
        334,
        293,
        300,  # brows
        168,
        197,
        5,
        4,
        240,
        97,
        2,
        326,
        460,  # nose
        7,
        160,
        158,
        155,
        153,
        144,
        382,
        385,
        387,
        249,
        373,
        380,  # eyes
        61,
        39,
        37,
        0,
        267,
        269,
        291,
        405,
        314,
        17,
        84,
        181,  # outer lips
        78,
        82,
        13,
        312,
        308,
        317,
        14,
        87,  # inner lips
    ]
)


def available() -> bool:
    """Whether mediapipe (with its bundled face mesh) can be imported."""
    try:
        _graph_path()
    except FacesetError:
        return False
    return True


def _graph_path() -> str:
    try:
        with quiet_native_stderr():
            face_mesh = import_released("mediapipe.python.solutions.face_mesh")
    except ImportError as exc:
        raise FacesetError(
            f"--landmarker mediapipe needs mediapipe {MEDIAPIPE_VERSION} ({exc}): {INSTALL_HINT}"
        ) from None
    path = face_mesh._BINARYPB_FILE_PATH
    root = os.path.dirname(face_mesh.__file__)
    model = os.path.join(
        root, "..", "..", "modules", "face_landmark", "face_landmark_with_attention.tflite"
    )
    if not os.path.isfile(model):
        raise FacesetError(
            "this mediapipe bundles no face mesh model (releases after 0.10.14 download them "
            f"at run time): {INSTALL_HINT}"
        )
    return path


@functools.cache
def _solution():
    graph = _graph_path()  # a clear error first when mediapipe is missing
    with quiet_native_stderr():
        from mediapipe.framework.formats import landmark_pb2
        from mediapipe.python._framework_bindings import _packet_getter
        from mediapipe.python.solution_base import SolutionBase

    class FaceMesh(SolutionBase):
        def _get_packet_content(self, packet_data_type, output_packet):
            if output_packet.is_empty():
                return None
            meshes = []
            for raw in _packet_getter._get_serialized_proto_list(output_packet):
                points = landmark_pb2.NormalizedLandmarkList()
                points.ParseFromString(raw)
                meshes.append(np.array([(p.x, p.y, p.z) for p in points.landmark]))
            return meshes

    with quiet_native_stderr():
        solution = FaceMesh(
            binary_graph_path=graph,
            side_inputs={
                "num_faces": MAX_FACES,
                "with_attention": True,
                "use_prev_landmarks": False,
            },
            outputs=["multi_face_landmarks"],
        )
    atexit.register(_close, solution)
    return solution


def _close(solution) -> None:
    with quiet_native_stderr():
        solution.close()


def face_meshes(rgb: np.ndarray) -> list[np.ndarray]:
    """Every face mesh MediaPipe finds: (478, 3) each, x and y in pixels (centres at
    integers), z in the same units (smaller is nearer the camera)."""
    h, w = rgb.shape[:2]
    rgb = np.ascontiguousarray(rgb[..., :3], dtype=np.uint8)
    solution = _solution()
    with quiet_native_stderr():
        found = solution.process({"image": rgb}).multi_face_landmarks or []
    return [m * np.array([w, h, w]) - np.array([0.5, 0.5, 0.0]) for m in found]


def overlap(a: FaceBox, b: FaceBox) -> float:
    """Intersection over union of two boxes."""
    x0, y0 = max(a.x, b.x), max(a.y, b.y)
    x1, y1 = min(a.x + a.width, b.x + b.width), min(a.y + a.height, b.y + b.height)
    inter = max(x1 - x0, 0.0) * max(y1 - y0, 0.0)
    union = a.width * a.height + b.width * b.height - inter
    return inter / union if union > 0 else 0.0


def ibug_points(mesh: np.ndarray) -> np.ndarray:
    """The 68 iBUG points (68, 2) of one mesh."""
    return np.asarray(mesh)[MESH_POINTS, :2].astype(np.float64)


def choose(meshes: list[np.ndarray], box: FaceBox) -> np.ndarray | None:
    """The 68 points of the mesh that is the face in ``box`` (None when none overlaps it)."""
    best, best_overlap = None, MIN_OVERLAP
    for mesh in meshes:
        points = ibug_points(mesh)
        lo, hi = points.min(axis=0), points.max(axis=0)
        o = overlap(FaceBox(lo[0], lo[1], *(hi - lo), "mesh"), box)
        if o >= best_overlap:
            best, best_overlap = points, o
    return best


def mesh_landmarks(rgb: np.ndarray, box: FaceBox) -> np.ndarray | None:
    """The 68 landmarks from MediaPipe's face mesh of the face in ``box``, or None when the
    mesh finds no face there. Raises FacesetError when mediapipe is not installed."""
    return choose(face_meshes(rgb), box)


class MediaPipeLandmarker:
    """MediaPipe's face mesh mapped to the 68 points (:func:`mesh_landmarks`): surface points
    (markup ``"mediapipe"``: the model's data file lists their vertices)."""

    name = "mediapipe"
    markup = "mediapipe"
    title = "MediaPipe's face mesh"

    def landmarks(self, rgb: np.ndarray, box: FaceBox) -> np.ndarray | None:
        return mesh_landmarks(rgb, box)
