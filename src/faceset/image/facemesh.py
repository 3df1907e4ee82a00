"""The 68 landmarks from MediaPipe's 468-point face mesh model run by LiteRT
(``--landmarker facemesh``).

The model (``models/face_landmark.tflite``, Apache-2.0, Kartynnik et al. 2019) ships inside
faceset's own package; the runtime is Google's maintained TFLite interpreter, ``ai-edge-litert``
(wheels for every Python faceset supports, no protobuf pin, no second OpenCV). This is the
plain mesh: the attention variant that ``--landmarker mediapipe`` runs needs MediaPipe's custom
ops, which a plain TFLite runtime does not have.

The model regresses 468 surface points, (x, y, z) in the pixels of a 192 x 192 crop, from a
crop in which the face is upright and fills about two thirds of the side. MediaPipe builds that
crop from its own face detector; here it comes from faceset's detector box:

1. the first crop is the detector's box, squared, centred on it, ``FIRST_CROP_SCALE`` times
   its side, unrotated;
2. every further crop is MediaPipe's "landmarks to region" step (``face_landmark/
   face_landmarks_to_roi``): centred on the box of the previous mesh, rotated so that the eye
   line (mesh points 33 and 263) is horizontal, ``REGION_SCALE`` times the longer side of
   that box, squared. ``REFINEMENTS`` such rounds.

A crop is an affine map A from crop pixels to image pixels, p = c + s R(theta) (u - m), with
m the crop's centre; the mesh maps back to the image by the same A (z scaled by s). The
model's second output is a face-presence logit; below ``MIN_PRESENCE`` (after the sigmoid)
there is no face. The 468 points map to the 68 iBUG points as MediaPipe's attention mesh does
(``image.mesh.MESH_POINTS``: the first 468 points of both meshes are the same points), and the
fit uses the same model-vertex table and fixed jaw for both (``fitting.landmarks.FixedMarkup``).
"""

from __future__ import annotations

import functools
import importlib.resources

import cv2
import numpy as np

from ..errors import FacesetError
from ..native_stderr import quiet_native_stderr
from .detect import FaceBox
from .mesh import choose

INSTALL_HINT = "pip install ai-edge-litert (or: pip install 'faceset[facemesh]')"
MODEL_FILE = "face_landmark.tflite"
INPUT_SIDE = 192
FIRST_CROP_SCALE = 1.5  # the detector's box is about the face from brows to chin
REGION_SCALE = 1.5  # MediaPipe's face_landmarks_to_roi scale
REFINEMENTS = 2
MIN_PRESENCE = 0.5
EYE_CORNERS = (33, 263)  # the subject's right and left outer eye corner


def available() -> bool:
    """Whether the LiteRT runtime can be imported (the model ships with faceset)."""
    try:
        _interpreter_class()
    except FacesetError:
        return False
    return True


def _interpreter_class():
    try:
        from ai_edge_litert.interpreter import Interpreter
    except ImportError as exc:
        raise FacesetError(
            f"--landmarker facemesh needs ai-edge-litert ({exc}): {INSTALL_HINT}"
        ) from None
    return Interpreter


def model_path() -> str:
    """The bundled model file."""
    return str(importlib.resources.files(__package__) / "models" / MODEL_FILE)


@functools.cache
def _interpreter():
    Interpreter = _interpreter_class()
    with quiet_native_stderr():
        interpreter = Interpreter(model_path=model_path(), num_threads=1)
        interpreter.allocate_tensors()
    inputs = interpreter.get_input_details()[0]["index"]
    outputs = {d["name"]: d["index"] for d in interpreter.get_output_details()}
    points = next(i for n, i in outputs.items() if _size(interpreter, i) == 468 * 3)
    presence = next(i for n, i in outputs.items() if _size(interpreter, i) == 1)
    return interpreter, inputs, points, presence


def _size(interpreter, index: int) -> int:
    return int(np.prod(interpreter.get_tensor_details()[index]["shape"]))


def crop_transform(centre, side: float, angle: float) -> np.ndarray:
    """The 2 x 3 affine map A from crop pixels (u, v; centres at integers) to image pixels:
    p = centre + (side / INPUT_SIDE) R(angle) (u - m), m = (INPUT_SIDE - 1) / 2."""
    s = side / INPUT_SIDE
    c, n = np.cos(angle), np.sin(angle)
    linear = s * np.array([[c, -n], [n, c]])
    m = (INPUT_SIDE - 1) / 2.0
    offset = np.asarray(centre, dtype=np.float64) - linear @ np.array([m, m])
    return np.c_[linear, offset]


def run_crop(rgb: np.ndarray, transform: np.ndarray) -> tuple[np.ndarray, float]:
    """The mesh (468, 3) in image pixels of the crop ``transform`` (crop -> image), and the
    model's face-presence probability."""
    crop = cv2.warpAffine(
        rgb,
        transform,
        (INPUT_SIDE, INPUT_SIDE),
        flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
        borderMode=cv2.BORDER_REPLICATE,
    )
    interpreter, inputs, points, presence = _interpreter()
    interpreter.set_tensor(inputs, (crop[None].astype(np.float32) / 255.0))
    interpreter.invoke()
    raw = interpreter.get_tensor(points).reshape(468, 3).astype(np.float64)
    logit = float(interpreter.get_tensor(presence).ravel()[0])
    uv = raw[:, :2] - 0.5  # the model's pixel edges at integers; ours are centres
    mesh = np.empty_like(raw)
    mesh[:, :2] = uv @ transform[:, :2].T + transform[:, 2]
    mesh[:, 2] = raw[:, 2] * np.hypot(*transform[:, 0])
    return mesh, 1.0 / (1.0 + np.exp(-logit))


def region_of(mesh: np.ndarray) -> np.ndarray:
    """MediaPipe's next crop for a mesh: centred on the mesh's box in the eye-line frame,
    rotated by the eye line, REGION_SCALE times the box's longer side."""
    right, left = mesh[EYE_CORNERS[0], :2], mesh[EYE_CORNERS[1], :2]
    angle = float(np.arctan2(left[1] - right[1], left[0] - right[0]))
    c, n = np.cos(angle), np.sin(angle)
    upright = mesh[:, :2] @ np.array([[c, -n], [n, c]])  # points in the eye-line frame
    lo, hi = upright.min(axis=0), upright.max(axis=0)
    centre = np.array([[c, -n], [n, c]]) @ ((lo + hi) / 2)
    return crop_transform(centre, REGION_SCALE * float(np.max(hi - lo)), angle)


def face_mesh(rgb: np.ndarray, box: FaceBox) -> np.ndarray | None:
    """The mesh (468, 3) in image pixels of the face in ``box``, or None when the model sees
    no face in the crops."""
    rgb = np.ascontiguousarray(rgb[..., :3], dtype=np.uint8)
    centre = (box.x + (box.width - 1) / 2, box.y + (box.height - 1) / 2)
    transform = crop_transform(centre, FIRST_CROP_SCALE * max(box.width, box.height), 0.0)
    mesh = None
    for _ in range(1 + REFINEMENTS):
        candidate, presence = run_crop(rgb, transform)
        if presence < MIN_PRESENCE:
            break
        mesh = candidate
        transform = region_of(mesh)
    return mesh


def facemesh_landmarks(rgb: np.ndarray, box: FaceBox) -> np.ndarray | None:
    """The 68 landmarks of the face in ``box`` from the bundled face mesh model, or None when
    it finds no face there (or a face that is not the one in the box). Raises FacesetError
    when ai-edge-litert is not installed."""
    mesh = face_mesh(rgb, box)
    return None if mesh is None else choose([mesh], box)


class FaceMeshLandmarker:
    """The bundled face mesh model mapped to the 68 points (:func:`facemesh_landmarks`): the
    same surface points as MediaPipe's attention mesh (markup ``"mediapipe"``)."""

    name = "facemesh"
    markup = "mediapipe"
    title = "MediaPipe's face mesh (bundled, LiteRT)"

    def landmarks(self, rgb: np.ndarray, box: FaceBox) -> np.ndarray | None:
        return facemesh_landmarks(rgb, box)
