"""Synthetic photos with known answers: model faces rendered at known poses and lights, with
the 68 landmarks a perfect detector would give (interior points at their vertices, the jaw on
the outline, as dlib marks it)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from faceset.fitting.landmarks import ContourMatcher
from faceset.geometry.projection import view
from faceset.model.morphable import MorphableModel
from faceset.render import make_renderer
from faceset.scene import Camera, DirectionalLight, Lighting, Pose, Scene


@dataclass
class SyntheticPhoto:
    image: np.ndarray  # uint8 RGB
    landmarks: np.ndarray
    scene: Scene
    vertices: np.ndarray
    alpha: np.ndarray


def synthetic_photo(
    model: MorphableModel,
    rng: np.random.Generator,
    size: int = 256,
    shape_modes: int = 10,
    noise: float = 0.5,
    pose: Pose | None = None,
    light: DirectionalLight | None = None,
    expression: np.ndarray | None = None,
) -> SyntheticPhoto:
    alpha, beta = model.sample(rng, shape_modes=shape_modes)
    vertices, colours = model.instance(alpha, expression, beta)
    if pose is None:
        pose = Pose(
            yaw=rng.uniform(-45, 45),
            pitch=rng.uniform(-20, 20),
            roll=rng.uniform(-10, 10),
            translation=(rng.uniform(-1, 1), rng.uniform(-1, 1), 0.0),
        )
    if light is None:
        light = DirectionalLight(
            azimuth=rng.uniform(-50, 50), elevation=rng.uniform(-30, 30), intensity=(0.6, 0.6, 0.6)
        )
    camera = Camera(width=size, height=size, focal=size * 100 / 30, distance=100)
    lighting = Lighting(ambient=(0.4,) * 3, lights=(light,), specular=0.05)
    scene = Scene(pose=pose, camera=camera, lighting=lighting)
    image = (
        make_renderer(model.triangles)
        .render(vertices, scene, colours=colours, supersample=2, background=(0.5, 0.5, 0.5))
        .image
    )
    face = np.sort(model.regions["face"])
    matcher = ContourMatcher(model.restrict("face"))
    fixed = view(vertices[model.landmarks], pose, camera).xy
    corr = matcher.correspondence(vertices[face], pose, camera, fixed)
    landmarks = view(vertices[face][corr.vertices], pose, camera).xy
    landmarks = landmarks + rng.normal(0, noise, landmarks.shape)
    return SyntheticPhoto((image * 255).round().astype(np.uint8), landmarks, scene, vertices, alpha)
