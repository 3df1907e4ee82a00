"""What the shape stage's coarse mesh costs the fit: its time against its error.

The Differential Evolution shape stage renders each population member from the fit's mesh
clustered on a grid of ``fitting.pipeline.SHAPE_CELL_PIXELS`` working pixels (0: the fit's
own mesh, 9,409 vertices and 18,461 triangles for the ICT face). For each development photo
(the first of several persons of photos-dev, observed once) and each seed, the default fit
(``de+lm``) is run with each cell size, in this process on one thread, the variants
alternating; it prints per variant the shape stage's CPU seconds and the whole fit's, the final
landmark NME, and the final image error (the Geman-McClure image error of the final fit
rendered from the fit's own mesh in the working view, appearance.py), as
the mean and standard deviation over the seeds averaged over the persons, and per person the
differences to the fit's own mesh.

    python bench/fit_shape_mesh.py [--persons 1,2,3,5,8] [--seeds 3] [--cells 0,1]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from common import shared_dir

from faceset import reconstruct as rc
from faceset.fitting import appearance as ap
from faceset.fitting import pipeline
from faceset.fitting.pipeline import FitOptions
from faceset.image.hsi import apply_colour_transform
from faceset.model.store import load_model

SHAPE_CPU: list[float] = []
_shape = pipeline.Fitter._shape


def _timed_shape(self, *args, **kwargs):
    start = time.process_time()
    try:
        return _shape(self, *args, **kwargs)
    finally:
        SHAPE_CPU.append(time.process_time() - start)


pipeline.Fitter._shape = _timed_shape


def image_error(fitter, observation, result, options: FitOptions) -> float:
    """E_I of the final fit: its face rendered from the fit's own mesh in the working view
    (the Geman-McClure error over the face mask, appearance.py), colour transform and light
    as fitted."""
    camera = result.scene.camera
    work = ap.working_view(
        observation.photo,
        camera,
        observation.landmarks,
        observation.box,
        options.work_size,
        options.diffusion,
    )
    scene = result.scene.replace(camera=work.camera)
    g = ap.gbuffer(fitter.fit_model, result.vertices[fitter.face_indices], scene, work)
    colours = apply_colour_transform(fitter.base_colours, scene.colour_transform)
    return ap.shaded_error(g, colours, scene.lighting)


def one_fit(fitter, observation, options: FitOptions, cell: float) -> dict:
    """One fit with the shape stage's mesh clustered at ``cell`` working pixels."""
    pipeline.SHAPE_CELL_PIXELS = cell
    start = time.process_time()
    result = fitter.fit(observation)
    fit_cpu = time.process_time() - start
    return {
        "shape s": SHAPE_CPU.pop(),
        "fit s": fit_cpu,
        "nme": result.nme,
        "image error": image_error(fitter, observation, result, options),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--persons", default="1,2,3,5,8")
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--cells", default="0,1")
    args = parser.parse_args()
    cells = [float(c) for c in args.cells.split(",")]
    model = load_model(shared_dir() / "models" / "ict-face-model-light")
    photos = shared_dir() / "data" / "photos-dev"
    default = FitOptions()
    rows: dict[tuple[str, float], list[dict]] = {}
    for person in args.persons.split(","):
        folder = photos / f"person{int(person):02d}"
        photo = sorted(folder.glob("img*.jpg"), key=lambda p: int(p.stem[3:].split("_")[0]))[0]
        observation = rc.observe_with(photo, default)
        name = f"{folder.name}/{photo.name}"
        for seed in range(args.seeds):
            options = FitOptions(seed=seed)
            fitter = rc.fitter(model, options)
            for cell in cells:
                rows.setdefault((name, cell), []).append(
                    one_fit(fitter, observation, options, cell)
                )
        print(name, "done", flush=True)
    keys = ["shape s", "fit s", "nme", "image error"]
    print(f"\n{'cell px':>7} " + " ".join(f"{k:>22}" for k in keys))
    names = sorted({n for n, _ in rows})
    for cell in cells:
        line = f"{cell:>7.2f}"
        for key in keys:
            means = [np.mean([r[key] for r in rows[n, cell]]) for n in names]
            spreads = [np.std([r[key] for r in rows[n, cell]]) for n in names]
            line += f" {np.mean(means):>12.4f} +- {np.mean(spreads):<7.4f}"
        print(line)
    print("\nper photo: mean over seeds (spread over seeds), each cell beside the fit's own mesh")
    for name in names:
        for key in ("nme", "image error"):
            text = f"{name:>22} {key:>12}"
            for cell in cells:
                values = [r[key] for r in rows[name, cell]]
                text += f"  {cell:g}: {np.mean(values):.4f} ({np.std(values):.4f})"
            print(text)
    first = cells[0]
    for cell in cells[1:]:
        ratio = np.mean([r["shape s"] for n in names for r in rows[n, cell]]) / np.mean(
            [r["shape s"] for n in names for r in rows[n, first]]
        )
        print(f"shape stage CPU, cell {cell:g} / cell {first:g}: {ratio:.2f}")


if __name__ == "__main__":
    main()
