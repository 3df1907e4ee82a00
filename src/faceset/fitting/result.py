"""The result of a fit (:class:`FitResult`, one :class:`StageRecord` per stage) and its
files: ``fit.json`` (the summary: pose, camera, light, colour, landmarks, per-stage costs and
times) and ``fit.npz`` (the vertices, landmarks, coefficients and learning curves), read back
by :func:`load_fit`. What else a reconstruction writes beside them is reconstruct/store.py's."""

from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from ..errors import FacesetError
from ..image.box import FaceBox
from ..scene import Pose, Scene, scene_from_dict, scene_to_dict

__all__ = ["FIT_JSON", "FIT_NPZ", "FitResult", "StageRecord", "load_fit"]

FIT_JSON = "fit.json"
FIT_NPZ = "fit.npz"


@dataclass
class StageRecord:
    """One stage's outcome: final cost, time, evaluations, learning curve and the scene."""

    name: str
    cost: float
    seconds: float
    evaluations: int
    curve: list[float]
    scene: Scene
    detail: dict = field(default_factory=dict)


@dataclass
class FitResult:
    """A fitted scene for one photo and how it was reached."""

    model_name: str
    image_size: tuple[int, int]  # (width, height)
    face_box: FaceBox
    landmarks: np.ndarray  # (68, 2) detected or given
    landmarks_source: str  # "dlib", "file" or a surface landmarker ("mediapipe", "facemesh")
    scene: Scene  # at the photo's resolution
    vertices: np.ndarray  # (N, 3) fitted vertices of the full model (model space)
    reprojected: np.ndarray  # (68, 2) the fitted model's landmarks in the photo
    landmark_vertices: np.ndarray  # (68,) full-model vertices used (jaw slid to the outline)
    nme: float
    stages: list[StageRecord]
    messages: list[str]
    seconds: float

    @property
    def pose(self) -> Pose:
        return self.scene.pose

    @classmethod
    def load(cls, fit_dir: str | os.PathLike) -> FitResult:
        """A fit written by ``faceset fit`` (``fit.json`` + ``fit.npz``)."""
        return load_fit(fit_dir)

    def summary(self) -> dict:
        """The fit's part of ``fit.json``: pose in degrees, camera, light, colour, the
        landmarks, the per-stage costs and times, the messages."""
        pose = self.scene.pose
        return {
            "model": self.model_name,
            "image_size": list(self.image_size),
            "face_box": asdict(self.face_box),
            "landmarks_source": self.landmarks_source,
            "landmarks": np.round(self.landmarks, 3).tolist(),
            "reprojected_landmarks": np.round(self.reprojected, 3).tolist(),
            "yaw": pose.yaw,
            "pitch": pose.pitch,
            "roll": pose.roll,
            "translation": list(pose.translation),
            "scale": list(pose.scale),
            "scene": scene_to_dict(self.scene),
            "landmark_nme": self.nme,
            "stages": [_stage_json(s) for s in self.stages],
            "messages": self.messages,
            "seconds": self.seconds,
        }

    def arrays(self) -> dict[str, np.ndarray]:
        """The fit's arrays, as ``fit.npz`` holds them."""
        curves = {f"curve_{s.name}": np.asarray(s.curve, float) for s in self.stages}
        return dict(
            vertices=self.vertices,
            landmarks=self.landmarks,
            reprojected=self.reprojected,
            landmark_vertices=self.landmark_vertices,
            shape=np.asarray(self.scene.coefficients.shape),
            expression=np.asarray(self.scene.coefficients.expression),
            colour=np.asarray(self.scene.coefficients.colour),
            **curves,
        )


def _stage_json(s: StageRecord) -> dict:
    return {
        "name": s.name,
        "cost": None if np.isnan(s.cost) else s.cost,
        "seconds": s.seconds,
        "evaluations": s.evaluations,
        "scene": scene_to_dict(s.scene),
        "detail": s.detail,
    }


def load_fit(fit_dir: str | os.PathLike) -> FitResult:
    """Read a fit directory back (``FitResult.load``)."""
    fit_dir = Path(fit_dir)
    try:
        summary = json.loads((fit_dir / FIT_JSON).read_text())
        arrays = np.load(fit_dir / FIT_NPZ)
    except (OSError, ValueError) as exc:
        raise FacesetError(f"{fit_dir} is not a fit directory: {exc}") from None
    with arrays:
        stages = [
            StageRecord(
                s["name"],
                float("nan") if s["cost"] is None else s["cost"],
                s["seconds"],
                s["evaluations"],
                list(arrays[f"curve_{s['name']}"]),
                scene_from_dict(s["scene"]),
                s.get("detail", {}),
            )
            for s in summary["stages"]
        ]
        return FitResult(
            model_name=summary["model"],
            image_size=tuple(summary["image_size"]),
            face_box=FaceBox(**summary["face_box"]),
            landmarks=arrays["landmarks"],
            landmarks_source=summary["landmarks_source"],
            scene=scene_from_dict(summary["scene"]),
            vertices=arrays["vertices"],
            reprojected=arrays["reprojected"],
            landmark_vertices=arrays["landmark_vertices"],
            nme=summary["landmark_nme"],
            stages=stages,
            messages=summary["messages"],
            seconds=summary["seconds"],
        )
