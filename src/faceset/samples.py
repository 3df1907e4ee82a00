"""Random faces of a morphable model, rendered for inspection (``faceset sample``, Fig 5.7b),
and the same face with increasing numbers of shape modes (Fig 3.5)."""

from __future__ import annotations

import csv
import io
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from .atomic import atomic_path, write_text
from .errors import ParameterError
from .geometry.projection import frame
from .geometry.rotation import rotation_matrix
from .image.io import write_image
from .image.sheet import contact_sheet
from .model.morphable import DEFAULT_SKIN, MorphableModel
from .render import make_renderer
from .scene import Coefficients, DirectionalLight, Lighting, Pose, Scene

# Skin tones between which faces of a model without a colour basis are drawn.
LIGHT_SKIN = np.array([0.90, 0.74, 0.64])
DARK_SKIN = np.array([0.42, 0.28, 0.20])
CSV_COLUMNS = (
    "file",
    "index",
    "yaw",
    "pitch",
    "roll",
    "light_azimuth",
    "light_elevation",
    "ambient",
    "light_intensity",
    "shape_modes",
    "skin_r",
    "skin_g",
    "skin_b",
)


@dataclass(frozen=True)
class SampleRanges:
    """Ranges (degrees) of the random poses and lights."""

    yaw: float = 40.0
    pitch: float = 15.0
    roll: float = 5.0
    light_azimuth: float = 60.0
    light_elevation: float = 40.0


def _skin_tone(rng: np.random.Generator) -> np.ndarray:
    t = rng.uniform(0.0, 1.0)
    return (1 - t) * LIGHT_SKIN + t * DARK_SKIN


def _colours(model: MorphableModel, beta: np.ndarray, skin: np.ndarray) -> np.ndarray:
    if model.colour_mean is not None:
        return model.colour(beta)
    colours = model.default_colours()
    is_skin = np.all(colours == np.float32(DEFAULT_SKIN), axis=1)
    colours[is_skin] = skin
    return colours


class SampleRenderer:
    """Renders faces of one model, framed on its face region."""

    def __init__(self, model: MorphableModel, size: int):
        if size < 16 or size > 4096:
            raise ParameterError(f"size must be between 16 and 4096 pixels, got {size}")
        self.model = model.surfaces()
        self.size = size
        face = self.model.regions.get("face")
        framed = self.model.mean if face is None else self.model.mean[face]
        self.camera, self.centre = frame(framed, size, size, fill=0.8)
        self.renderer = make_renderer(self.model.triangles, self.model.corner_uv)

    def render(self, alpha, beta, skin, pose: Pose, lighting: Lighting) -> np.ndarray:
        vertices = self.model.shape(alpha)
        colours = _colours(self.model, beta, skin)
        # rotate about the face centre: translate it to the origin first
        R = rotation_matrix(pose.yaw, pose.pitch, pose.roll)
        posed = pose.replace(translation=R @ self.centre)
        scene = Scene(
            pose=posed,
            camera=self.camera,
            lighting=lighting,
            coefficients=Coefficients(shape=alpha, colour=beta),
        )
        out = self.renderer.render(
            vertices, scene, colours=colours, supersample=2, background=(0.5, 0.5, 0.5)
        )
        return out.image


def parse_modes(text: str) -> list[int]:
    """``--modes``: one count ("40") or an increasing list ("5,10,20")."""
    try:
        modes = [int(part) for part in text.split(",") if part.strip()]
    except ValueError:
        raise ParameterError(
            f"--modes takes whole numbers like 40 or 5,10,20; got {text!r}"
        ) from None
    if not modes or any(m < 0 for m in modes):
        raise ParameterError(f"--modes needs non-negative counts, got {text!r}")
    return modes


def render_samples(
    model: MorphableModel,
    out_dir: str | Path,
    count: int,
    size: int = 256,
    seed: int = 0,
    modes: Sequence[int] | None = None,
    ranges: SampleRanges = SampleRanges(),
    progress: bool = True,
) -> list[dict]:
    """Render ``count`` random faces to ``out_dir``: PNGs, ``samples.csv`` (one row of
    parameters per image), ``coefficients.npz`` and ``contact_sheet.png``.

    With one mode count, faces use that many shape modes under random poses and lights.
    With several (``modes=[5, 10, 20, 30, 40, 50]``), each file shows one random face,
    frontal, with those numbers of modes side by side (Fig 3.5).
    """
    if count < 1:
        raise ParameterError(f"count must be at least 1, got {count}")
    modes = list(modes) if modes else [model.n_shape_modes]
    if max(modes) > model.n_shape_modes:
        raise ParameterError(
            f"model {model.name} has {model.n_shape_modes} shape modes, {max(modes)} asked"
        )
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    sampler = SampleRenderer(model, size)
    rng = np.random.default_rng(seed)
    rows, images, alphas, betas = [], [], [], []
    for index in tqdm(range(count), desc="rendering samples", unit="face", disable=not progress):
        alpha, beta = model.sample(rng, shape_modes=max(modes))
        skin = _skin_tone(rng)
        if len(modes) == 1:
            pose = Pose(
                yaw=rng.uniform(-ranges.yaw, ranges.yaw),
                pitch=rng.uniform(-ranges.pitch, ranges.pitch),
                roll=rng.uniform(-ranges.roll, ranges.roll),
            )
            light = DirectionalLight(
                azimuth=rng.uniform(-ranges.light_azimuth, ranges.light_azimuth),
                elevation=rng.uniform(-ranges.light_elevation, ranges.light_elevation),
                intensity=(rng.uniform(0.5, 0.8),) * 3,
            )
            lighting = Lighting(ambient=(rng.uniform(0.25, 0.45),) * 3, lights=(light,))
            image = sampler.render(alpha, beta, skin, pose, lighting)
            name = f"sample_{index:04d}.png"
        else:
            pose = Pose()
            lighting = Lighting(lights=(DirectionalLight(azimuth=20, elevation=20),))
            light = lighting.lights[0]
            image = np.concatenate(
                [sampler.render(alpha[:k], beta, skin, pose, lighting) for k in modes], axis=1
            )
            name = f"sample_{index:04d}_modes_{'-'.join(map(str, modes))}.png"
        write_image(out_dir / name, image)
        images.append(image)
        alphas.append(alpha)
        betas.append(beta)
        rows.append(
            {
                "file": name,
                "index": index,
                "yaw": round(pose.yaw, 3),
                "pitch": round(pose.pitch, 3),
                "roll": round(pose.roll, 3),
                "light_azimuth": round(light.azimuth, 3),
                "light_elevation": round(light.elevation, 3),
                "ambient": round(lighting.ambient[0], 4),
                "light_intensity": round(light.intensity[0], 4),
                "shape_modes": ",".join(map(str, modes)),
                "skin_r": round(skin[0], 4),
                "skin_g": round(skin[1], 4),
                "skin_b": round(skin[2], 4),
            }
        )
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=CSV_COLUMNS)
    writer.writeheader()
    writer.writerows(rows)
    write_text(out_dir / "samples.csv", buffer.getvalue())
    with atomic_path(out_dir / "coefficients.npz") as tmp, open(tmp, "wb") as fh:
        np.savez(fh, shape=np.array(alphas), colour=np.array(betas))
    columns = 1 if len(modes) > 1 else None
    write_image(out_dir / "contact_sheet.png", contact_sheet(images[:64], columns=columns))
    return rows
