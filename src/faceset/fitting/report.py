"""The pictures of a fit: the model over the photo (``overlay.png``), after each stage
(``stages.png``) and the stages' learning curves (``learning_curve.png``)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from ..geometry.projection import view
from ..geometry.window import ImageWindow
from ..image.box import FaceBox
from ..image.io import write_image
from ..model.morphable import MorphableModel
from ..render import make_renderer
from .appearance import transformed_colours
from .result import FitResult

__all__ = ["curve_panel", "learning_curves", "overlay", "render_fit", "stages_image"]

GREEN, RED = (40, 220, 40), (235, 40, 40)
INK, GRID, CURVE = (0, 0, 0), (225, 225, 225), (31, 119, 180)  # the curve: tab:blue
CURVE_PANEL = (288, 252)  # px (width, height) of one stage's panel of learning_curve.png


DISPLAY_SIZE = 1024  # px: the long side of overlay.png (a larger photo is shown downscaled)
PANEL_SIZE = 192  # px: the side of each panel of stages.png


def render_fit(model: MorphableModel, result: FitResult, scene=None, vertices=None):
    """The fitted model (its surfaces, coloured and lit as fitted) under ``scene`` (default:
    the fit's, at the photo's resolution): (premultiplied RGB in [0, 1], alpha)."""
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
    photo: np.ndarray,
    model: MorphableModel,
    result: FitResult,
    scene=None,
    landmarks=True,
    window: ImageWindow | None = None,
) -> np.ndarray:
    """The fitted head above the chin (MorphableModel.above_chin: the model's neck is not
    drawn over the person's collar) blended half over the photo, with the detected (green)
    and the reprojected (red) landmarks (like Fig 5.13b) and, for the final fit, their legend, drawn
    in ``window`` (default: the whole photo at most DISPLAY_SIZE px on its long side; the
    model is rendered at that size, not at the photo's). uint8 RGB."""
    height, width = photo.shape[:2]
    window = window or ImageWindow.fitting(0, 0, width, height, DISPLAY_SIZE)
    stage = scene or result.scene
    render, alpha = render_fit(
        model.above_chin(), result, stage.replace(camera=window.camera(stage.camera)), None
    )
    base = window.photo(photo).astype(np.float32) / 255.0
    mixed = base * (1 - 0.6 * alpha[..., None]) + 0.6 * render
    out = np.clip(mixed * 255, 0, 255).astype(np.uint8)
    if landmarks:
        r = max(1, int(round(min(height, width) / 200 * window.scale)))
        draw_landmarks(out, window.points(result.landmarks), GREEN, r)
        if scene is None:
            reprojected = result.reprojected
        else:
            shape = model.shape(scene.coefficients.shape, scene.coefficients.expression)
            reprojected = view(shape[result.landmark_vertices], scene.pose, scene.camera).xy
        draw_landmarks(out, window.points(reprojected), RED, r)
        if scene is None:
            draw_legend(out, r)
    return out


def _crop_box(shape: tuple[int, int], box: FaceBox, margin: float = 1.8) -> tuple[int, ...]:
    """(x0, y0, x1, y1): a square ``margin`` times the face box's side, within the photo."""
    side = margin * max(box.width, box.height)
    x0 = int(max(0, box.x + box.width / 2 - side / 2))
    y0 = int(max(0, box.y + box.height / 2 - side / 2))
    x1 = int(min(shape[1], x0 + side))
    y1 = int(min(shape[0], y0 + side))
    return x0, y0, x1, y1


def stages_image(photo: np.ndarray, model: MorphableModel, result: FitResult) -> np.ndarray:
    """The model over the photo's face at the start and after each stage (like Fig 6.5),
    each panel rendered at PANEL_SIZE px."""
    x0, y0, x1, y1 = _crop_box(photo.shape[:2], result.face_box)
    window = ImageWindow(x0, y0, x1, y1, PANEL_SIZE / max(x1 - x0, y1 - y0))
    panels = []
    for stage in result.stages:
        panel = overlay(photo, model, result, scene=stage.scene, window=window)
        if panel.shape[:2] != (PANEL_SIZE, PANEL_SIZE):  # a crop cut by the photo's border
            panel = cv2.resize(panel, (PANEL_SIZE, PANEL_SIZE), interpolation=cv2.INTER_AREA)
        outlined_text(panel, stage.name, (6, 18), 0.55)
        panels.append(panel)
    return np.concatenate(panels, axis=1)


def learning_curves(result: FitResult, path: Path) -> None:
    """Best cost per generation (or LM evaluation) for each stage (like Figs 5.4, 5.12): one
    ``CURVE_PANEL`` panel a stage with a curve, side by side, drawn with OpenCV (no plotting
    library to import for one small figure)."""
    stages = [s for s in result.stages if s.curve]
    panels = [curve_panel(s.curve, f"{s.name} ({s.seconds:.2f} s)") for s in stages]
    write_image(path, np.concatenate(panels or [curve_panel([], "no learning curve")], axis=1))


def nice_ticks(lo: float, hi: float, count: int = 5) -> np.ndarray:
    """At most ``count`` + 1 round values (steps of 1, 2, 2.5 or 5 times a power of ten) that
    lie in [lo, hi], for an axis from ``lo`` to ``hi``."""
    span = hi - lo
    if not np.isfinite(span) or span <= 0:
        return np.array([lo])
    power = 10.0 ** np.floor(np.log10(span / count))
    step = next(m * power for m in (1, 2, 2.5, 5, 10) if span / (m * power) <= count)
    first = np.ceil(lo / step - 1e-9) * step
    return np.arange(first, hi + 1e-9 * step, step) + 0.0  # + 0.0: no -0


def _tick_label(value: float, step: float) -> str:
    """A tick's value with as many decimals as the ``step`` between ticks needs."""
    power = np.floor(np.log10(step))
    decimals = max(0, int(-power) + bool(np.isclose(step / 10.0**power, 2.5)))
    return f"{value + 0.0:.{decimals}f}"


def curve_panel(curve, title: str) -> np.ndarray:
    """One stage's curve, RGB uint8 ``CURVE_PANEL`` (width, height): the cost against the
    generation or evaluation, round ticks on both axes with a light grid, the stage's
    ``title`` above."""
    width, height = CURVE_PANEL
    panel = np.full((height, width, 3), 255, np.uint8)
    font, small = cv2.FONT_HERSHEY_SIMPLEX, 0.36
    (tw, _), _ = cv2.getTextSize(title, font, 0.45, 1)
    cv2.putText(panel, title, ((width - tw) // 2, 16), font, 0.45, INK, 1, cv2.LINE_AA)
    x0, y0, x1, y1 = 62, 26, width - 10, height - 40  # the plot's box
    xlabel = "generation / evaluation"
    (lw, _), _ = cv2.getTextSize(xlabel, font, small, 1)
    cv2.putText(panel, xlabel, ((x0 + x1 - lw) // 2, height - 8), font, small, INK, 1, cv2.LINE_AA)
    label = np.full((14, 40, 3), 255, np.uint8)
    cv2.putText(label, "cost", (4, 11), font, small, INK, 1, cv2.LINE_AA)
    label = np.rot90(label)  # read bottom to top, as an axis label is
    top = (y0 + y1 - label.shape[0]) // 2
    panel[top : top + label.shape[0], 2 : 2 + label.shape[1]] = label
    values = np.asarray(curve, float)
    values = values[np.isfinite(values)]
    if len(values):
        lo, hi = float(values.min()), float(values.max())
        pad = 0.05 * (hi - lo) if hi > lo else max(abs(hi) * 0.05, 1e-6)
        lo, hi = lo - pad, hi + pad
        n = max(len(values) - 1, 1)

        def x_of(t):
            return x0 + (x1 - x0) * (np.asarray(t, float) + 0.05 * n) / (1.1 * n)

        def y_of(v):
            return y1 - (y1 - y0) * (np.asarray(v, float) - lo) / (hi - lo)

        xt = nice_ticks(0, len(values) - 1) if len(values) > 1 else np.array([0.0])
        yt = nice_ticks(lo, hi)
        for t in xt:
            x = int(round(float(x_of(t))))
            cv2.line(panel, (x, y0), (x, y1), GRID, 1)
            text = f"{t:.0f}"
            (w, _), _ = cv2.getTextSize(text, font, small, 1)
            cv2.putText(panel, text, (x - w // 2, y1 + 14), font, small, INK, 1, cv2.LINE_AA)
        step = float(yt[1] - yt[0]) if len(yt) > 1 else 1.0
        for v in yt:
            y = int(round(float(y_of(v))))
            cv2.line(panel, (x0, y), (x1, y), GRID, 1)
            text = _tick_label(float(v), step)
            (w, _), _ = cv2.getTextSize(text, font, small, 1)
            cv2.putText(panel, text, (x0 - 5 - w, y + 4), font, small, INK, 1, cv2.LINE_AA)
        points = np.stack([x_of(np.arange(len(values))), y_of(values)], axis=1)
        shift = 4  # subpixel bits of the polyline
        cv2.polylines(
            panel,
            [np.round(points * (1 << shift)).astype(np.int32)],
            False,
            CURVE,
            1,
            cv2.LINE_AA,
            shift,
        )
    cv2.rectangle(panel, (x0, y0), (x1, y1), INK, 1)
    return panel
