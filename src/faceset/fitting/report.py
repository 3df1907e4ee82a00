"""The pictures of a fit: the model over the photo (``overlay.png``), after each stage
(``stages.png``) and the stages' learning curves (``learning_curve.png``)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from ..figures import pyplot, save_figure
from ..geometry.projection import view
from ..image.box import FaceBox
from ..model.morphable import MorphableModel
from ..render import make_renderer
from .appearance import transformed_colours
from .result import FitResult

__all__ = ["learning_curves", "overlay", "render_fit", "stages_image"]

GREEN, RED = (40, 220, 40), (235, 40, 40)


def render_fit(model: MorphableModel, result: FitResult, scene=None, vertices=None):
    """The fitted model (its surfaces, coloured and lit as fitted) at the photo's resolution:
    (premultiplied RGB in [0, 1], alpha)."""
    scene = scene or result.scene
    surfaces = model.surfaces()
    if vertices is None:
        vertices = model.shape(scene.coefficients.shape, scene.coefficients.expression)
    keep = model.surface_indices()
    colours = model.colour(scene.coefficients.colour or None)
    colours = transformed_colours(colours, scene.colour_transform.as_vector())
    out = make_renderer(surfaces.triangles).render(
        vertices[keep], scene, colours=colours[keep], supersample=2
    )
    return out.image, out.alpha


def draw_landmarks(image: np.ndarray, points: np.ndarray, colour, radius: int = 2) -> None:
    for x, y in np.round(points).astype(int):
        cv2.circle(image, (int(x), int(y)), radius, colour, -1, lineType=cv2.LINE_AA)


def outlined_text(image: np.ndarray, text: str, origin, scale: float) -> None:
    """White text with a black outline, readable on light and dark photos alike."""
    thickness = max(1, int(round(3.5 * scale)))
    step = thickness  # the outline: the text in black, shifted around the white one
    x, y = origin
    shifts = [(dx, dy) for dx in (-step, 0, step) for dy in (-step, 0, step) if dx or dy]
    for (dx, dy), colour in [*((d, (0, 0, 0)) for d in shifts), ((0, 0), (255, 255, 255))]:
        cv2.putText(
            image,
            text,
            (x + dx, y + dy),
            cv2.FONT_HERSHEY_SIMPLEX,
            scale,
            colour,
            thickness,
            cv2.LINE_AA,
        )


def draw_legend(image: np.ndarray, radius: int) -> None:
    """The key of the two landmark sets, at the image's bottom left."""
    scale = max(0.4, min(image.shape[:2]) / 700)
    line = int(round(28 * scale))
    x = line // 2
    entries = ((GREEN, "detected landmarks"), (RED, "the fitted model's landmarks"))
    for k, (colour, text) in enumerate(entries):
        y = image.shape[0] - line * (len(entries) - k) + line // 2
        cv2.circle(image, (x, y), radius + 2, (0, 0, 0), -1, lineType=cv2.LINE_AA)
        cv2.circle(image, (x, y), radius + 1, colour, -1, lineType=cv2.LINE_AA)
        outlined_text(image, text, (x + line // 2 + radius, y + int(round(7 * scale))), scale)


def overlay(
    photo: np.ndarray, model: MorphableModel, result: FitResult, scene=None, landmarks=True
) -> np.ndarray:
    """The fitted model blended half over the photo, with the detected (green) and the
    reprojected (red) landmarks (like Fig 5.13b) and, for the final fit, their legend.
    uint8 RGB."""
    render, alpha = render_fit(model, result, scene)
    base = photo.astype(np.float32) / 255.0
    mixed = base * (1 - 0.6 * alpha[..., None]) + 0.6 * render
    out = np.clip(mixed * 255, 0, 255).astype(np.uint8)
    if landmarks:
        r = max(1, int(round(min(photo.shape[:2]) / 200)))
        draw_landmarks(out, result.landmarks, GREEN, r)
        if scene is None:
            draw_landmarks(out, result.reprojected, RED, r)
            draw_legend(out, r)
        else:
            s = scene
            lm = view(
                model.shape(s.coefficients.shape, s.coefficients.expression)[
                    result.landmark_vertices
                ],
                s.pose,
                s.camera,
            ).xy
            draw_landmarks(out, lm, RED, r)
    return out


def _crop(image: np.ndarray, box: FaceBox, margin: float = 1.8) -> np.ndarray:
    side = margin * max(box.width, box.height)
    x0 = int(max(0, box.x + box.width / 2 - side / 2))
    y0 = int(max(0, box.y + box.height / 2 - side / 2))
    x1 = int(min(image.shape[1], x0 + side))
    y1 = int(min(image.shape[0], y0 + side))
    return image[y0:y1, x0:x1]


def stages_image(photo: np.ndarray, model: MorphableModel, result: FitResult) -> np.ndarray:
    """The model over the photo's face at the start and after each stage (like Fig 6.5)."""
    panels = []
    for stage in result.stages:
        panel = _crop(overlay(photo, model, result, scene=stage.scene), result.face_box)
        panel = cv2.resize(panel, (192, 192), interpolation=cv2.INTER_AREA)
        outlined_text(panel, stage.name, (6, 18), 0.55)
        panels.append(panel)
    return np.concatenate(panels, axis=1)


def learning_curves(result: FitResult, path: Path) -> None:
    """Best cost per generation (or LM evaluation) for each stage (like Figs 5.4, 5.12)."""
    plt = pyplot()
    stages = [s for s in result.stages if s.curve]
    fig, axes = plt.subplots(1, max(len(stages), 1), figsize=(3.2 * max(len(stages), 1), 2.8))
    axes = np.atleast_1d(axes)
    for ax, stage in zip(axes, stages, strict=False):
        ax.plot(np.arange(len(stage.curve)), stage.curve, color="tab:blue")
        ax.set_title(f"{stage.name} ({stage.seconds:.2f} s)")
        ax.set_xlabel("generation / evaluation")
        ax.set_ylabel("cost")
        ax.grid(alpha=0.3)
    save_figure(fig, path)
