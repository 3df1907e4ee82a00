"""What ``faceset fit`` writes: the fit as JSON + npz (reloadable), the overlay, the stages,
the learning curves, the fitted mesh and the landmarks (to correct and re-run)."""

from __future__ import annotations

import json
import os
from dataclasses import asdict
from pathlib import Path

import cv2
import numpy as np

from ..atomic import atomic_path, write_text
from ..figures import pyplot, save_figure
from ..geometry.projection import view
from ..image.detect import FaceBox
from ..image.io import write_image
from ..image.landmarks import write_landmarks
from ..model.morphable import MorphableModel
from ..model.obj import write_obj
from ..render import MeshRenderer
from ..scene import scene_from_dict, scene_to_dict
from .appearance import transformed_colours
from .pipeline import FitResult, StageRecord

FIT_JSON = "fit.json"
FIT_NPZ = "fit.npz"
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
    out = MeshRenderer(surfaces.triangles).render(
        vertices[keep], scene, colours=colours[keep], supersample=2
    )
    return out.image, out.alpha


def draw_landmarks(image: np.ndarray, points: np.ndarray, colour, radius: int = 2) -> None:
    for x, y in np.round(points).astype(int):
        cv2.circle(image, (int(x), int(y)), radius, colour, -1, lineType=cv2.LINE_AA)


def overlay(
    photo: np.ndarray, model: MorphableModel, result: FitResult, scene=None, landmarks=True
) -> np.ndarray:
    """The fitted model blended half over the photo, with the detected (green) and the
    reprojected (red) landmarks (like Fig 5.13b). uint8 RGB."""
    render, alpha = render_fit(model, result, scene)
    base = photo.astype(np.float32) / 255.0
    mixed = base * (1 - 0.6 * alpha[..., None]) + 0.6 * render
    out = np.clip(mixed * 255, 0, 255).astype(np.uint8)
    if landmarks:
        r = max(1, int(round(min(photo.shape[:2]) / 200)))
        draw_landmarks(out, result.landmarks, GREEN, r)
        if scene is None:
            draw_landmarks(out, result.reprojected, RED, r)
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
        cv2.putText(
            panel,
            stage.name,
            (6, 18),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.55,
            (255, 255, 255),
            2,
            cv2.LINE_AA,
        )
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


def _stage_json(s: StageRecord) -> dict:
    return {
        "name": s.name,
        "cost": None if np.isnan(s.cost) else s.cost,
        "seconds": s.seconds,
        "evaluations": s.evaluations,
        "scene": scene_to_dict(s.scene),
        "detail": s.detail,
    }


def save_texture(out: Path, model: MorphableModel, result: FitResult, maps, photo) -> dict:
    """texture.png, albedo.png, visibility.png, opacity.png and a textured OBJ (+ MTL); returns the
    re-render fidelity (PSNR, SSIM in the face mask)."""
    from ..texture.fidelity import fidelity
    from ..texture.gltf import write_glb

    write_image(out / "texture.png", maps.texture)
    write_image(out / "albedo.png", maps.albedo)
    write_image(out / "visibility.png", maps.visibility)
    if maps.opacity is not None:
        write_image(out / "opacity.png", maps.opacity)
    surfaces = model.surfaces()
    atlas_uv = maps.texels.corner_uv.reshape(-1, 2)
    corners = np.arange(len(atlas_uv)).reshape(-1, 3)
    write_text(out / "textured.mtl", "newmtl face\nKa 1 1 1\nKd 1 1 1\nmap_Kd albedo.png\n")
    vertices = result.vertices[model.surface_indices()]
    write_obj(
        out / "textured.obj",
        vertices,
        surfaces.triangles,
        atlas_uv,
        corners,
        material_library="textured.mtl",
        material="face",
    )
    write_glb(out / "face.glb", vertices, surfaces.triangles, maps.texels.corner_uv, maps.albedo)
    return fidelity(photo, model, result.vertices, result.scene, maps, result.landmarks)


def save_fit(
    result: FitResult, model: MorphableModel, photo: np.ndarray, out_dir, texture=None
) -> Path:
    """Write every output of ``faceset fit`` into ``out_dir`` (the texture maps too when
    ``texture``, a :class:`~faceset.texture.extract.FaceTexture`, is given)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    pose = result.scene.pose
    summary = {
        "model": result.model_name,
        "image_size": list(result.image_size),
        "face_box": asdict(result.face_box),
        "landmarks_source": result.landmarks_source,
        "landmarks": np.round(result.landmarks, 3).tolist(),
        "reprojected_landmarks": np.round(result.reprojected, 3).tolist(),
        "yaw": pose.yaw,
        "pitch": pose.pitch,
        "roll": pose.roll,
        "translation": list(pose.translation),
        "scale": list(pose.scale),
        "scene": scene_to_dict(result.scene),
        "landmark_nme": result.nme,
        "stages": [_stage_json(s) for s in result.stages],
        "messages": result.messages,
        "seconds": result.seconds,
    }
    if texture is not None:
        summary["texture"] = {
            "method": texture.method,
            "tile_size": texture.texels.size,
            "tiles": texture.texels.tiles,
            "segmentation": texture.segmentation,  # what found the head region (person.py)
            # the fitted light rescaled so that albedo.png times its shading is the photo
            "lighting": scene_to_dict(result.scene.replace(lighting=texture.lighting))["lighting"],
        }
        summary["fidelity"] = save_texture(out, model, result, texture, photo)
    write_text(out / FIT_JSON, json.dumps(summary, indent=1))
    curves = {f"curve_{s.name}": np.asarray(s.curve, float) for s in result.stages}
    with atomic_path(out / FIT_NPZ) as tmp, open(tmp, "wb") as fh:
        np.savez_compressed(
            fh,
            vertices=result.vertices,
            landmarks=result.landmarks,
            reprojected=result.reprojected,
            landmark_vertices=result.landmark_vertices,
            shape=np.asarray(result.scene.coefficients.shape),
            expression=np.asarray(result.scene.coefficients.expression),
            colour=np.asarray(result.scene.coefficients.colour),
            **curves,
        )
    write_landmarks(out / "landmarks.json", result.landmarks, source=result.landmarks_source)
    write_landmarks(out / "landmarks.pts", result.landmarks)
    write_image(out / "overlay.png", overlay(photo, model, result))
    write_image(out / "stages.png", stages_image(photo, model, result))
    learning_curves(result, out / "learning_curve.png")
    surfaces = model.surfaces()
    keep = model.surface_indices()
    write_obj(
        out / "mesh.obj",
        result.vertices[keep],
        surfaces.triangles,
        surfaces.uv,
        surfaces.triangle_uv,
    )
    return out


def load_fit(fit_dir: str | os.PathLike) -> FitResult:
    """Read a fit directory back (``FitResult.load``)."""
    fit_dir = Path(fit_dir)
    try:
        summary = json.loads((fit_dir / FIT_JSON).read_text())
        arrays = np.load(fit_dir / FIT_NPZ)
    except (OSError, ValueError) as exc:
        from ..errors import FacesetError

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
